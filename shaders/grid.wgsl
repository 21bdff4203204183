// Binning into a uniform grid and counting sort of particle indices by cell (SPEC §3.1).
// Cell order within a cell depends on atomics; neighbour lists are sorted by id afterwards,
// so nothing downstream depends on it.

fn cell_index_of(p: vec3<f32>) -> u32 {
    let dims = vec3<f32>(params.grid_dims);
    let c = clamp(floor((p - params.grid_origin) / params.cell_size), vec3<f32>(0.0), dims - vec3<f32>(1.0));
    let ci = vec3<u32>(c);
    return (ci.z * params.grid_dims.y + ci.y) * params.grid_dims.x + ci.x;
}

@compute @workgroup_size(WG)
fn cell_clear(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let c = (wid.y * nwg.x + wid.x) * WG + lid;
    if (c <= params.n_cells) {
        atomicStore(&cell_start[c], 0u);
        if (c < params.n_cells) { atomicStore(&cell_cursor[c], 0u); }
    }
}

@compute @workgroup_size(WG)
fn cell_count(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    if (i >= params.n_particles) { return; }
    let p = particles[i];
    // the position of this build, kept for the skin check and read by the neighbour search
    let x = approx_pos(p.pos_hi, p.pos_lo);
    refpos[i] = vec4<f32>(x, p.radius);
    if ((p.flags & FLAG_REMOVED) != 0u) { cell_of[i] = 0xFFFFFFFFu; return; }
    let c = cell_index_of(x);
    cell_of[i] = c;
    atomicAdd(&cell_start[c], 1u);
}

@compute @workgroup_size(WG)
fn cell_scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    if (i >= params.n_particles) { return; }
    let c = cell_of[i];
    if (c == 0xFFFFFFFFu) { return; }
    let slot = atomicLoad(&cell_start[c]) + atomicAdd(&cell_cursor[c], 1u);
    // the position travels with the index: the neighbour search then reads each cell's
    // candidates from one contiguous run of memory
    sorted[slot] = vec4<f32>(refpos[i].xyz, bitcast<f32>(i));
}
