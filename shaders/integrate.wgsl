// Local damping and leapfrog integration (SPEC §7, thesis 3.17-3.23). Velocities live at half
// steps, positions at whole steps, in fixed point. Flags a neighbour rebuild when a
// particle has moved more than half the skin since the last build, and a fault (the run
// guard: step_end halts) when its velocity or spin is not finite or it moved more than its own
// radius in one step.

fn damp(f: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    // each component reduced by alpha |F_i| sign(v_i)
    return f - params.damping * abs(f) * sign(v);
}

@compute @workgroup_size(WG)
fn integrate(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    if (i >= params.n_particles || frozen()) { return; }
    var p = load_particle(i);
    if ((p.flags & FLAG_REMOVED) != 0u) { return; }
    let dt = ctrl.dt;
    var back = vec3<f32>(0.0);
    if ((p.flags & FLAG_DRIVEN) != 0u) {
        p.vel = params.group_velocity[group_of(p.flags)].xyz;
        p.spin = params.group_spin[group_of(p.flags)].xyz;
    } else if (params.minimise != 0u) {
        // FIRE (fire.wgsl): undamped, v mixed towards the force; uphill: half a step back, stop
        let fmi = load_force_moment(i);
        let f = fmi.f + p.mass * params.gravity;
        let m = fmi.m;
        if (ctrl.fire_count == 0u) {
            back = -0.5 * dt * p.vel;
            p.vel = vec3<f32>(0.0);
        }
        let a = ctrl.fire_alpha;
        p.vel = (1.0 - a) * (p.vel + f / p.mass * dt) + a * ctrl.fire_mix * f;
        p.spin = p.spin + damp(m, p.spin) / p.inertia * dt;
    } else {
        let fmi = load_force_moment(i);
        let f = fmi.f + p.mass * params.gravity;
        let m = fmi.m;
        p.vel = p.vel + damp(f, p.vel) / p.mass * dt;
        p.spin = p.spin + damp(m, p.spin) / p.inertia * dt;
    }
    // x += v dt in fixed point
    let np = advance(p.pos_hi, p.pos_lo, p.vel * dt + back);
    p.pos_hi = np.hi;
    p.pos_lo = np.lo;
    // the run guard: a blow-up is caught in the step it happens in
    let bad = non_finite(p.vel) || non_finite(p.spin);
    if (bad || length(p.vel * dt + back) > p.radius) {
        atomicMin(&ctrl.fault, i);
        atomicMax(&ctrl.fault_kind, select(FAULT_RUNAWAY, FAULT_NON_FINITE, bad));
    }
    // only what changed: the radius, mass, inertia and flags stay
    particles[i].pos_hi = p.pos_hi;
    particles[i].pos_lo = p.pos_lo;
    particles[i].vel = p.vel;
    particles[i].spin = p.spin;
    // out of the fixed-point range (less a margin), from the integer part alone: a float
    // comparison here could change how the compiler evaluates `moved` below
    if (any(abs(p.pos_hi) > vec3<i32>(FAULT_POSITION_HI))) {
        atomicMin(&ctrl.fault, i);
        atomicMax(&ctrl.fault_kind, FAULT_OUT_OF_RANGE);
    }
    let moved = approx_pos(p.pos_hi, p.pos_lo) - load_refpos_xyz(i);
    let half = 0.5 * params.skin;
    if (dot(moved, moved) > half * half) { atomicMax(&ctrl.rebuild, 1u); }
}
