// FIRE energy minimisation (Bitzek et al. 2006, PRL 97 170201; the semi-implicit form of
// Guénolé et al. 2020) for specimen generation, in place of local damping: a frictionless
// packing near jamming relaxes under damped dynamics only as fast as its softest modes allow,
// and FIRE moves along the force with inertia and stops every particle the moment the system
// goes uphill. Δt stays the engine's (it is at the stability limit of the stiffest contact).
//
// fire_power: per-workgroup partial sums of (F·v, F·F, v·v) over the free particles, after the
// force kernel; fire_ctrl: one thread, the total and the FIRE state in ctrl (fire_count,
// fire_alpha, fire_mix = |v|/|F|). integrate reads that state when params.minimise is set. The
// mixing uses |v| from before the step's velocity update (Guénolé et al. take it after), so
// that one reduction per step serves both the power test and the mixing.

// FIRE_DELAY (N_min: steps downhill before α starts to shrink), FIRE_ALPHA0 (α_start) and
// FIRE_F_ALPHA (f_α) come from src/engine/layout.rs.

var<workgroup> psum: array<vec4<f32>, WG>;

// Partials live in wall_sums after the wall totals and the wall partials of every workgroup of
// the (2-D) particle dispatch.
fn fire_base() -> u32 {
    let groups = max((params.n_particles + WG - 1u) / WG, 1u);
    let rows = (groups + params.dispatch_x - 1u) / params.dispatch_x;
    return MAX_WALLS * (1u + rows * params.dispatch_x);
}

@compute @workgroup_size(WG)
fn fire_power(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    var s = vec4<f32>(0.0);
    if (i < params.n_particles) {
        let p = particles[i];
        if ((p.flags & (FLAG_REMOVED | FLAG_DRIVEN)) == 0u) {
            let f = fm[2u * i].xyz + p.mass * params.gravity;
            s = vec4<f32>(dot(f, p.vel), dot(f, f), dot(p.vel, p.vel), 0.0);
        }
    }
    psum[lid] = s;
    // deterministic tree reduction over the workgroup
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        workgroupBarrier();
        if (lid < stride) { psum[lid] = psum[lid] + psum[lid + stride]; }
    }
    let g = wid.y * nwg.x + wid.x;
    if (lid == 0u && g < (params.n_particles + WG - 1u) / WG && !frozen()) {
        wall_sums[fire_base() + g] = psum[0];
    }
}

@compute @workgroup_size(1)
fn fire_ctrl() {
    if (frozen()) { return; }
    let groups = (params.n_particles + WG - 1u) / WG;
    let base = fire_base();
    var s = vec4<f32>(0.0);
    for (var g = 0u; g < groups; g++) { s = s + wall_sums[base + g]; }
    if (s.x > 0.0) {
        // downhill
        ctrl.fire_count = ctrl.fire_count + 1u;
        if (ctrl.fire_count > FIRE_DELAY) { ctrl.fire_alpha = ctrl.fire_alpha * FIRE_F_ALPHA; }
        ctrl.fire_mix = select(0.0, sqrt(s.z / s.y), s.y > 0.0);
    } else {
        // uphill (or at rest): integrate steps back half a step and stops every particle
        ctrl.fire_count = 0u;
        ctrl.fire_alpha = FIRE_ALPHA0;
        ctrl.fire_mix = 0.0;
    }
}
