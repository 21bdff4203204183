// Neighbour candidates with a Verlet skin, as a CSR list per particle (full list: each pair
// appears in both particles' lists, sorted by id; walls follow as WALL_BIT | index). Shear
// history is carried over from the previous lists by pair key (SPEC §3.1).

// Saves the current lists as the "old" lists the new build takes its history from.
@compute @workgroup_size(WG)
fn copy_old(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    let n = params.n_particles;
    if (i >= n) { return; }
    let s = nbr_start[i];
    let e = nbr_start[i + 1u];
    old_start[i] = s;
    if (i == n - 1u) { old_start[n] = e; }
    for (var k = s; k < e; k++) { old_nbr[k] = nbr[k]; }
}

fn wall_gap_approx(w: Wall, x: vec3<f32>, r: f32) -> f32 {
    let p = approx_pos(w.p_hi, w.p_lo);
    if (w.kind == WALL_PLANE) {
        return dot(p - x, w.n) - r;
    }
    let q = x - p;
    let radial = q - dot(q, w.n) * w.n;
    return i64_to_f32(I64(w.radius_hi, w.radius_lo)) * POS_UNIT - length(radial) - r;
}

// Visits the candidates of particle i in cell order; writes their ids from `base` when `write`.
fn enumerate(i: u32, write: bool, base: u32) -> u32 {
    let me = refpos[i];
    let xi = me.xyz;
    let pre = me.w + params.max_radius + params.skin;
    var count = 0u;
    let dims = vec3<i32>(params.grid_dims);
    let c = vec3<i32>(clamp(floor((xi - params.grid_origin) / params.cell_size),
                            vec3<f32>(0.0), vec3<f32>(params.grid_dims) - vec3<f32>(1.0)));
    let lo = max(c - vec3<i32>(1), vec3<i32>(0));
    let hi = min(c + vec3<i32>(1), dims - vec3<i32>(1));
    for (var z = lo.z; z <= hi.z; z++) {
        for (var y = lo.y; y <= hi.y; y++) {
            for (var x = lo.x; x <= hi.x; x++) {
                let cell = u32((z * dims.y + y) * dims.x + x);
                let s = atomicLoad(&cell_start[cell]);
                let e = atomicLoad(&cell_start[cell + 1u]);
                for (var k = s; k < e; k++) {
                    let q = load_sorted(k);
                    let d = q.pos - xi;
                    let d2 = dot(d, d);
                    // prefilter with the largest radius, then the candidate's own
                    if (d2 >= pre * pre) { continue; }
                    let j = q.id;
                    if (j == i) { continue; }
                    let cut = me.w + refpos[j].w + params.skin;
                    if (d2 < cut * cut) {
                        if (write) { nbr[base + count].id = j; }
                        count++;
                    }
                }
            }
        }
    }
    for (var w = 0u; w < params.n_walls; w++) {
        let wall = walls[w];
        if (wall.enabled == 0u) { continue; }
        if (wall_gap_approx(wall, xi, me.w) < params.skin) {
            if (write) { nbr[base + count].id = WALL_BIT | w; }
            count++;
        }
    }
    return count;
}

@compute @workgroup_size(WG)
fn nbr_count(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    if (i >= params.n_particles) { return; }
    if ((particles[i].flags & FLAG_REMOVED) != 0u) { nbr_start[i] = 0u; return; }
    nbr_start[i] = enumerate(i, false, 0u);
}

@compute @workgroup_size(WG)
fn nbr_fill(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    let n = params.n_particles;
    if (i >= n) { return; }
    let total = nbr_start[n];
    if (total > params.nbr_capacity) {
        // The lists do not fit: freeze everything; the host grows the buffers and redoes the build.
        atomicMax(&ctrl.overflow, total);
        return;
    }
    let s = nbr_start[i];
    let e = nbr_start[i + 1u];
    if (e == s) { return; }
    let written = enumerate(i, true, s);
    // insertion sort of the segment by id: a deterministic order whatever the cell order was
    for (var a = s + 1u; a < e; a++) {
        let key = nbr[a].id;
        var b = a;
        while (b > s && nbr[b - 1u].id > key) {
            nbr[b].id = nbr[b - 1u].id;
            b--;
        }
        nbr[b].id = key;
    }
    // history by pair key from the old (sorted) list
    var o = old_start[i];
    let oe = old_start[i + 1u];
    for (var a = s; a < e; a++) {
        let key = nbr[a].id;
        while (o < oe && (old_nbr[o].id & ~HIST_BIT) < key) { o++; }
        var h = vec3<f32>(0.0);
        var flag = 0u;
        if (o < oe && old_nbr[o].id == (key | HIST_BIT)) {
            h = old_nbr[o].shear;
            flag = HIST_BIT;
        }
        nbr[a].shear = h;
        nbr[a].id = key | flag;
    }
    if (written != e - s) { atomicMax(&ctrl.overflow, 0xFFFFFFFFu); }
}

@compute @workgroup_size(1)
fn rebuild_finish() {
    if (atomicLoad(&ctrl.overflow) != 0u) { ctrl.halt = HALT_OVERFLOW; return; }
    atomicStore(&ctrl.rebuild, 0u);
    for (var w = 0u; w < params.n_walls; w++) {
        walls[w].ref_p = approx_pos(walls[w].p_hi, walls[w].p_lo);
        walls[w].ref_radius = i64_to_f32(I64(walls[w].radius_hi, walls[w].radius_lo)) * POS_UNIT;
    }
    ctrl.rebuilds += 1u;
    ctrl.nbr_total = nbr_start[params.n_particles];
}
