// Grain crushing (SPEC §6), one thread per particle, after contact_forces: the law is
// shaders/laws/crushing.wgsl (crush_stress, crush_recovery); this file measures the local
// porosity n0 of a sphere of `crush_radius` diameters around a particle when it crushes, and on
// every sums step (every steps_per_submit-th step, and a submission's last) again for the recovery
// of crushed particles.
//
// The local porosity counts each particle by its volume inside the sphere (exact sphere-sphere
// lens volumes) and leaves contact overlaps out (they are ~1e-3 of the volume and cancel in
// n0 - n). Candidates come from the grid cells of the last neighbour build, read at their current
// positions; the search range covers the skin they may have moved since.
//
// Two pipelines (src/engine/kernels.rs): override WITH_SUMS, set on the sums step.

override WITH_SUMS: bool = false;

// Volume of a sphere of radius r at distance d from the centre of a sphere of radius big that
// lies inside the latter.
fn volume_inside(big: f32, r: f32, d: f32) -> f32 {
    if (d >= big + r) { return 0.0; }
    let small = min(big, r);
    if (d <= abs(big - r)) { return 4.0 / 3.0 * PI * small * small * small; }
    let t = big + r - d;
    return PI * t * t * (d * d + 2.0 * d * r - 3.0 * r * r + 2.0 * d * big + 6.0 * r * big - 3.0 * big * big) / (12.0 * d);
}

fn local_porosity(i: u32) -> f32 {
    let me_hi = particles[i].pos_hi;
    let me_lo = particles[i].pos_lo;
    let x = approx_pos(me_hi, me_lo);
    let rs = params.crush_radius * 2.0 * particles[i].radius;
    let reach = rs + params.max_radius + params.skin;
    let dims = vec3<i32>(params.grid_dims);
    let top = vec3<f32>(params.grid_dims) - vec3<f32>(1.0);
    let lo = vec3<i32>(clamp(floor((x - reach - params.grid_origin) / params.cell_size), vec3<f32>(0.0), top));
    let hi = vec3<i32>(clamp(floor((x + reach - params.grid_origin) / params.cell_size), vec3<f32>(0.0), top));
    // volumes summed as integers (units of 2^-24 of the sphere's volume): the cell lists hold
    // their particles in an order set by atomics, and an integer sum does not depend on it
    let vs = 4.0 / 3.0 * PI * rs * rs * rs;
    var solid = 0u;
    for (var cz = lo.z; cz <= hi.z; cz++) {
        for (var cy = lo.y; cy <= hi.y; cy++) {
            for (var cx = lo.x; cx <= hi.x; cx++) {
                let cell = u32((cz * dims.y + cy) * dims.x + cx);
                let s = atomicLoad(&cell_start[cell]);
                let e = atomicLoad(&cell_start[cell + 1u]);
                for (var k = s; k < e; k++) {
                    let j = bitcast<u32>(sorted[k].w);
                    // only position and radius: other threads write their own flags and factor
                    let fd = fixed_diff(particles[j].pos_hi, particles[j].pos_lo, me_hi, me_lo);
                    solid += u32(round(volume_inside(rs, particles[j].radius, length(fd.approx)) / vs * 16777216.0));
                }
            }
        }
    }
    return 1.0 - f32(solid) / 16777216.0;
}

@compute @workgroup_size(WG)
fn crush_update(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    if (i >= params.n_particles || frozen()) { return; }
    let flags = particles[i].flags;
    if ((flags & FLAG_REMOVED) != 0u) { return; }
    if ((flags & FLAG_CRUSHED) == 0u) {
        let r = particles[i].radius;
        let sigma = crush_stress(particles[i].load, r);
        let strength = particles[i].crush_strength;
        if (sigma >= strength) {
            let n0 = local_porosity(i);
            particles[i].flags = flags | FLAG_CRUSHED;
            particles[i].stiffness_factor = CRUSHED_FACTOR;
            particles[i].crush_porosity = n0;
            log_event(EVENT_CRUSH, i, sigma, strength, approx_pos(particles[i].pos_hi, particles[i].pos_lo));
        }
    } else if (WITH_SUMS) {
        particles[i].stiffness_factor = crush_recovery(particles[i].crush_porosity, local_porosity(i), params.crush_n_min);
    }
}
