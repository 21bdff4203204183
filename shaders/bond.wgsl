// Parallel bonds (SPEC §5, thesis 3.26-3.31), one thread per bond. Each intact bond updates its
// force and moments from the relative motion of its two particles, checks the beam-theory peak
// stresses (3.30) against its strengths, and writes its action on both particles to bond_out,
// which contact_forces gathers per particle in a fixed order (deterministic, no float atomics).
//
// Normal force: from the change of the centre distance since installation, in exact integers
// (gap_exact): the increment form -k̄n A ΔU_n integrated without drift. Shear force and bending
// moment: incremental, rotated with the contact plane like the contact shear force; twisting
// moment: an incremental scalar about the normal.
// The contact-point velocity (3.11) uses lever arms at the half step the velocities belong to
// (x - v Δt/2): with whole-step lever arms, a rigidly spinning pair shows a spurious relative
// velocity ω × (ω × d) Δt/2 that loads the bond a little every step (measured: 2e-4 S̄n A after
// 10^4 steps of a pair turning at 540 rad/s; 1e-6 with half-step arms).
// Sign convention: fnorm > 0 is compression (F̄n < 0 in the thesis), so σ_max = -fnorm/A + |M_s| R̄/I.

@compute @workgroup_size(64)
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
    let r = b.radius;
    let area = PI * r * r;
    let inertia = 0.25 * PI * r * r * r * r;
    let polar = 2.0 * inertia;
    let kna = b.kn * area;
    let ksa = b.ks * area;
    // |x_B - x_A| - d0, exact up to the gap's 2^-31 relative resolution
    let stretch = gap_exact(fd.x, fd.y, fd.z, I64(b.rest_hi, b.rest_lo), dist);
    let fnorm = -kna * stretch;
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
    let vs = v_rel - dot(v_rel, n) * n;
    let fs = rotate_shear(b.fs, n, spin_n, dt) - ksa * vs * dt;
    let dth = (pb.spin - pa.spin) * dt;
    let tw = dot(dth, n);
    let mtwist = b.mtwist - b.ks * polar * tw;
    let ms = rotate_shear(b.ms, n, spin_n, dt) - b.kn * inertia * (dth - tw * n);
    // peak stresses on the bond periphery (3.30)
    let sigma = -fnorm / area + length(ms) * r / inertia;
    let tau = length(fs) / area + abs(mtwist) * r / polar;
    bonds[k].fnorm = fnorm;
    bonds[k].fs = fs;
    bonds[k].mtwist = mtwist;
    bonds[k].ms = ms;
    if ((params.model_flags & MODEL_BOND_BREAKING) != 0u && (sigma >= b.sn || tau >= b.ss)) {
        // broken: the stored values are the ones that broke it; from this step on it carries nothing
        var mode = BOND_SHEAR;
        var value = tau;
        var other = sigma;
        if (sigma >= b.sn) { mode = BOND_TENSION; value = sigma; other = tau; }
        bonds[k].state = mode;
        bonds[k].step = ctrl.step;
        bonds[k].energy = 0.0;
        bond_out[3u * k] = vec4<f32>(0.0);
        bond_out[3u * k + 1u] = vec4<f32>(0.0);
        bond_out[3u * k + 2u] = vec4<f32>(0.0);
        log_event(mode, k, value, other, approx_pos(pa.pos_hi, pa.pos_lo) + ra);
        return;
    }
    bonds[k].energy = 0.5 * (fnorm * fnorm / kna + dot(fs, fs) / ksa
                             + mtwist * mtwist / (b.ks * polar) + dot(ms, ms) / (b.kn * inertia));
    let force = fnorm * n + fs;                  // on B
    let mb = mtwist * n + ms;                    // on B
    // stiffnesses for the critical time step (SPEC §7): translation k̄ A, rotation k̄ J/I plus the
    // shear spring's lever
    let kt = kna + ksa;
    let kr_a = b.ks * polar + b.kn * inertia + ksa * dot(ra, ra);
    let kr_b = b.ks * polar + b.kn * inertia + ksa * dot(rb, rb);
    bond_out[3u * k] = vec4<f32>(force, kt);
    bond_out[3u * k + 1u] = vec4<f32>(cross(ra, -force) - mb, kr_a);
    bond_out[3u * k + 2u] = vec4<f32>(cross(rb, force) + mb, kr_b);
}
