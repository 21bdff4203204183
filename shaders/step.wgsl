// Per-step control on the GPU (one thread): rebuild decision with indirect dispatch arguments,
// wall motion, time and step counters, and the final reduction of the wall sums.

@group(1) @binding(0) var<storage, read_write> indirect: array<u32>;

const INDIRECT_ENTRIES: u32 = 7u;      // keep in sync with src/engine/mod.rs
const INDIRECT_ACTIVE: u32 = 32u;      // offset (in u32) of the active arguments
const INDIRECT_COPY_OLD: u32 = 6u;     // entry of copy_old, skipped when recovering

@compute @workgroup_size(1)
fn step_begin() {
    let rb = atomicLoad(&ctrl.rebuild) != 0u && !frozen();
    let rec = atomicLoad(&ctrl.recover) != 0u;
    for (var e = 0u; e < INDIRECT_ENTRIES; e++) {
        var on = rb;
        if (e == INDIRECT_COPY_OLD && rec) { on = false; }
        for (var k = 0u; k < 3u; k++) {
            var v = indirect[3u * e + k];
            if (!on && k == 0u) { v = 0u; }
            indirect[INDIRECT_ACTIVE + 3u * e + k] = v;
        }
    }
    if (rb) {
        atomicStore(&ctrl.rebuild, 0u);
        atomicStore(&ctrl.recover, 0u);
    }
}

@compute @workgroup_size(1)
fn step_end() {
    if (frozen()) { return; }
    let dt = step_dt();
    ctrl.dt = dt;
    ctrl.dt_crit = bitcast<f32>(atomicLoad(&ctrl.dt_min_bits));
    atomicStore(&ctrl.dt_min_bits, 0x7F800000u);
    let t = i64_add(I64(ctrl.time_hi, ctrl.time_lo), i64_from_f32(dt * TIME_SCALE));
    ctrl.time_hi = t.hi;
    ctrl.time_lo = t.lo;
    ctrl.step += 1u;
    let half = 0.5 * params.skin;
    for (var w = 0u; w < params.n_walls; w++) {
        var wall = walls[w];
        let np = advance(wall.p_hi, wall.p_lo, wall.vel * dt);
        wall.p_hi = np.hi;
        wall.p_lo = np.lo;
        let r = i64_add(I64(wall.radius_hi, wall.radius_lo), i64_from_f32(wall.radial_vel * dt * POS_SCALE));
        wall.radius_hi = r.hi;
        wall.radius_lo = r.lo;
        walls[w] = wall;
    let moved = length(approx_pos(wall.p_hi, wall.p_lo) - wall.ref_p) + abs(i64_to_f32(I64(wall.radius_hi, wall.radius_lo)) * POS_UNIT - wall.ref_radius);
        if (wall.enabled != 0u && moved > half) { atomicMax(&ctrl.rebuild, 1u); }
    }
}

// wall_sums[w] = sum over the force kernel's workgroups of their partial sums, in order.
@compute @workgroup_size(8)
fn wall_reduce(@builtin(local_invocation_index) w: u32) {
    if (w >= params.n_walls) { return; }
    let groups = (params.n_particles + WG - 1u) / WG;
    var s = vec4<f32>(0.0);
    for (var g = 0u; g < groups; g++) {
        s = s + wall_sums[MAX_WALLS + g * MAX_WALLS + w];
    }
    wall_sums[w] = s;
}
