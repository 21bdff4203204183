// Per-step control on the GPU (one thread): time step, time and step counters, wall motion, the
// rebuild decision, and the final reduction of the wall sums.
//
// When a neighbour rebuild is needed (a particle or wall moved more than half the skin), step_end
// halts the submission (ctrl.halt = HALT_REBUILD): the remaining steps of the submission return at
// once, and the host records the rebuild before the next step. Rebuilds are rare, so this costs
// far less than dispatching the rebuild kernels conditionally every step.

@compute @workgroup_size(1)
fn step_end() {
    if (frozen()) { return; }
    let dt = ctrl.dt;
    ctrl.dt_prev = dt;
    // a sums step measured the critical step: the next time step follows from it (SPEC §7)
    let bits = atomicLoad(&ctrl.dt_min_bits);
    if (bits != 0x7F800000u) {
        let crit = bitcast<f32>(bits);
        ctrl.dt_crit = crit;
        if (params.dt_fixed == 0.0) { ctrl.dt = min(params.dt_safety * crit, params.dt_max); }
        atomicStore(&ctrl.dt_min_bits, 0x7F800000u);
    }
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
        let moved = length(approx_pos(wall.p_hi, wall.p_lo) - wall.ref_p)
            + abs(i64_to_f32(I64(wall.radius_hi, wall.radius_lo)) * POS_UNIT - wall.ref_radius);
        if (wall.enabled != 0u && moved > half) { atomicMax(&ctrl.rebuild, 1u); }
    }
    if (atomicLoad(&ctrl.rebuild) != 0u) { ctrl.halt = HALT_REBUILD; }
    if (atomicLoad(&ctrl.fault) != NO_FAULT) {
        ctrl.halt = HALT_FAULT;
        ctrl.fault_step = ctrl.step;
    }
}

// wall_sums[w] = sum over the force kernel's workgroups of their partial sums, in order.
@compute @workgroup_size(MAX_WALLS)
fn wall_reduce(@builtin(local_invocation_index) w: u32) {
    if (w >= params.n_walls) { return; }
    let groups = (params.n_particles + WG - 1u) / WG;
    var s = vec4<f32>(0.0);
    for (var g = 0u; g < groups; g++) {
        s = s + wall_sums[MAX_WALLS + g * MAX_WALLS + w];
    }
    wall_sums[w] = s;
}
