// Parallel bonds (SPEC §5), one thread per bond: the kinematics of its two particles, the law
// (shaders/laws/parallel_bond.wgsl), the break check against its strengths, and its action on
// both particles in bond_out (BOND_OUT_VEC4S per bond), which contact_forces gathers per particle
// in a fixed order (deterministic, no float atomics).
//
// The contact-point velocity (3.11) uses lever arms at the half step the velocities belong to
// (x - v Δt/2): with whole-step lever arms, a rigidly spinning pair shows a spurious relative
// velocity ω × (ω × d) Δt/2 that loads the bond a little every step (measured: 2e-4 S̄n A after
// 10^4 steps of a pair turning at 540 rad/s; 1e-6 with half-step arms).

@compute @workgroup_size(WG)
fn bond_forces(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let k = (wid.y * nwg.x + wid.x) * WG + lid;
    if (k >= params.n_bonds || frozen()) { return; }
    let b = bonds[k];
    if (b.state != BOND_INTACT) { return; }
    let pa = particles[b.a];
    let pb = particles[b.b];
    let fd = fixed_diff(pb.pos_hi, pb.pos_lo, pa.pos_hi, pa.pos_lo);
    let dist = max(length(fd.approx), 1e-30);
    let n = fd.approx / dist;
    let sec = bond_section(b.radius);
    // |x_B - x_A| - d0, exact up to the gap's 2^-31 relative resolution
    let stretch = gap_exact(fd.x, fd.y, fd.z, I64(b.rest_hi, b.rest_lo), dist);
    // contact point halfway across the gap between the surfaces (3.1 with U = -gap)
    let gap = dist - pa.radius - pb.radius;
    let ra = (pa.radius + 0.5 * gap) * n;       // A centre -> contact point
    let rb = ra - dist * n;                      // B centre -> contact point
    let dt = ctrl.dt_prev;
    // lever arms at the half step of the velocities
    let dv = pb.vel - pa.vel;
    let dm = fd.approx - 0.5 * dt * dv;
    let nm = dm / max(length(dm), 1e-30);
    let ram = (pa.radius + 0.5 * gap) * nm;
    let rbm = ram - length(dm) * nm;
    let v_rel = dv + cross(pb.spin, rbm) - cross(pa.spin, ram);
    let spin_n = 0.5 * dot(pa.spin + pb.spin, n) * n;
    let dth = (pb.spin - pa.spin) * dt;
    let load = bond_update(b, sec, stretch, n, v_rel, spin_n, dth, dt);
    let peak = bond_peak_stresses(sec, load);
    let sigma = peak.x;
    let tau = peak.y;
    bonds[k].fnorm = load.fnorm;
    bonds[k].fs = load.fs;
    bonds[k].mtwist = load.mtwist;
    bonds[k].ms = load.ms;
    let slot = BOND_OUT_VEC4S * k;
    if ((params.model_flags & MODEL_BOND_BREAKING) != 0u && (sigma >= b.sn || tau >= b.ss)) {
        // broken: the stored values are the ones that broke it; from this step on it carries nothing
        var mode = BOND_SHEAR;
        var value = tau;
        var other = sigma;
        if (sigma >= b.sn) { mode = BOND_TENSION; value = sigma; other = tau; }
        bonds[k].state = mode;
        bonds[k].step = ctrl.step;
        bonds[k].energy = 0.0;
        bond_out[slot] = vec4<f32>(0.0);
        bond_out[slot + 1u] = vec4<f32>(0.0);
        bond_out[slot + 2u] = vec4<f32>(0.0);
        log_event(mode, k, value, other, approx_pos(pa.pos_hi, pa.pos_lo) + ra);
        return;
    }
    bonds[k].energy = bond_energy(b, sec, load);
    let force = load.fnorm * n + load.fs;        // on B
    let mb = load.mtwist * n + load.ms;          // on B
    let stiff = bond_stiffness(b, sec, ra, rb);
    bond_out[slot] = vec4<f32>(force, stiff.x);
    bond_out[slot + 1u] = vec4<f32>(cross(ra, -force) - mb, stiff.y);
    bond_out[slot + 2u] = vec4<f32>(cross(rb, force) + mb, stiff.z);
}
