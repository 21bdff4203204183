// Ball-ball and ball-wall linear contacts with slip (SPEC §4, thesis 3.1-3.16, 3.24-3.25), and the
// per-particle force/moment gather in neighbour-list order (no float atomics: deterministic).
// Each pair is evaluated by both of its particles with the same canonical order (A = lower id),
// so both copies of its shear history evolve bitwise identically.
//
// The law itself is shaders/laws/linear.wgsl (contact_law, pair_stiffness, wall_stiffness,
// free_stiffness, contact_force); this file owns the pair loop and the gather.
//
// Two pipelines (src/engine/kernels.rs): override WITH_SUMS = false for ordinary steps, true for a
// sums step (every steps_per_submit-th step of the run and the last step of a submission), which
// also reduces the wall force/stiffness sums and the critical time step over the workgroup (tree
// order: deterministic) for the host.

override WITH_SUMS: bool = false;

var<workgroup> wsum: array<vec4<f32>, WALL_SLOTS>;   // WG * MAX_WALLS: per-thread wall force (xyz) + stiffness (w)
var<workgroup> dtmin: array<f32, WG>;

// A contact ended (no overlap): its history goes (SPEC §4: no tension, history ends).
fn end_history(k: u32, raw: u32) {
    nbr[k].shear = vec3<f32>(0.0);
    nbr[k].id = raw & ~HIST_BIT;
}

@compute @workgroup_size(WG)
fn contact_forces(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = (wid.y * nwg.x + wid.x) * WG + lid;
    let nw = params.n_walls;
    if (WITH_SUMS) {
        for (var w = 0u; w < MAX_WALLS; w++) { wsum[lid * MAX_WALLS + w] = vec4<f32>(0.0); }
    }
    var crit = 3.0e38;
    let valid = i < params.n_particles && !frozen();
    if (valid) {
        let me = load_particle(i);
        var f = vec3<f32>(0.0);
        var mom = vec3<f32>(0.0);
        var energy = 0.0;
        var kt = 0.0;       // translational stiffness sum (normal + shear)
        var kr = 0.0;       // rotational stiffness sum
        var load = 0.0;     // largest normal contact force (crushing, SPEC §6)
        let dt = ctrl.dt_prev;   // the interval the half-step velocities act over
        let law = contact_law();
        let s = nbr_start[i];
        let e = nbr_start[i + 1u];
        let me_units = radius_units(me.radius);
        if ((me.flags & FLAG_REMOVED) == 0u) {
            // particles first (the list is sorted: walls come last), then walls: two loops keep
            // SIMD lanes from stepping through the wall code for particle entries
            var k = s;
            for (; k < e; k++) {
                let id_z = entry_id_z(k);
                let raw = id_z.x;
                if ((raw & WALL_BIT) != 0u) { break; }
                // HIST_BIT: the entry holds a non-zero shear history; entries without it need
                // no history read (most candidates are not in contact)
                let has_hist = (raw & HIST_BIT) != 0u;
                {
                    let j = raw & ID_MASK;
                    // only the neighbour's position and radius first: most candidates are apart
                    let o = load_pos(j);
                    let o_hi = o.hi;
                    let o_lo = o.lo;
                    let o_r = o.radius;
                    let i_is_a = i < j;
                    let a_hi = select(o_hi, me.pos_hi, i_is_a);
                    let a_lo = select(o_lo, me.pos_lo, i_is_a);
                    let b_hi = select(me.pos_hi, o_hi, i_is_a);
                    let b_lo = select(me.pos_lo, o_lo, i_is_a);
                    let ra_ = select(o_r, me.radius, i_is_a);
                    let rb_ = select(me.radius, o_r, i_is_a);
                    let rsum = ra_ + rb_;
                    let fd = fixed_diff(b_hi, b_lo, a_hi, a_lo);
                    let d2 = dot(fd.approx, fd.approx);
                    if (d2 >= rsum * rsum * 1.000001 || d2 == 0.0) {
                        if (has_hist) { end_history(k, raw); }
                        continue;
                    }
                    let dist = sqrt(d2);
                    let n = fd.approx / dist;
                    // overlap U = R_A + R_B - |x_B - x_A| from exact integers (SPEC §14)
                    let c = i64_add(radius_units(ra_), radius_units(rb_));
                    let u = -gap_exact(fd.x, fd.y, fd.z, c, dist);
                    if (u <= 0.0) {
                        if (has_hist) { end_history(k, raw); }
                        continue;
                    }
                    let om = load_motion(j);
                    let o_vel = om.vel;
                    let o_spin = om.spin;
                    let o_sf = om.stiffness_factor;
                    let va = select(o_vel, me.vel, i_is_a);
                    let vb = select(me.vel, o_vel, i_is_a);
                    let wa = select(o_spin, me.spin, i_is_a);
                    let wb = select(me.spin, o_spin, i_is_a);
                    let sfa = select(o_sf, me.stiffness_factor, i_is_a);
                    let sfb = select(me.stiffness_factor, o_sf, i_is_a);
                    let stiff = pair_stiffness(law, ra_, sfa, rb_, sfb);
                    let kn = stiff.x;
                    let ks = stiff.y;
                    let ra = (ra_ - 0.5 * u) * n;     // A centre -> contact point
                    let rb = -(rb_ - 0.5 * u) * n;    // B centre -> contact point
                    let v_rel = (vb + cross(wb, rb)) - (va + cross(wa, ra));
                    let spin_n = 0.5 * dot(wa + wb, n) * n;
                    var old_shear = vec3<f32>(0.0);
                    if (has_hist) { old_shear = entry_shear(k, id_z); }
                    let out = contact_force(n, u, kn, ks, law.friction, v_rel, spin_n, old_shear, dt);
                    nbr[k].shear = out.shear;
                    if (!has_hist) { nbr[k].id = raw | HIST_BIT; }
                    let lever = select(rb, ra, i_is_a);
                    let fi = select(out.force, -out.force, i_is_a);
                    f += fi;
                    mom += cross(lever, fi);
                    energy += 0.5 * out.energy;
                    kt += kn + ks;
                    kr += ks * dot(lever, lever);
                    load = max(load, kn * u);
                }
            }
            for (; k < e; k++) {
                let id_z = entry_id_z(k);
                let raw = id_z.x;
                let has_hist = (raw & HIST_BIT) != 0u;
                {
                    let w = raw & 0xFFu;
                    let wall = walls[w];
                    var n: vec3<f32>;
                    var u: f32;
                    var wall_vel = wall.vel;
                    if (wall.kind == WALL_PLANE) {
                        n = wall.n;
                        // U = R - n.(p - x)
                        let fd = fixed_diff(wall.p_hi, wall.p_lo, me.pos_hi, me.pos_lo);
                        if ((wall.axis & 0xFu) < 3u) {
                            let ax = wall.axis & 3u;
                            var proj = fd.z;
                            if (ax == 0u) { proj = fd.x; } else if (ax == 1u) { proj = fd.y; }
                            if ((wall.axis & 16u) != 0u) { proj = i64_neg(proj); }
                            u = i64_to_f32(i64_sub(me_units, proj)) * POS_UNIT;
                        } else {
                            u = me.radius - dot(fd.approx, n);
                        }
                    } else {
                        let fd = fixed_diff(me.pos_hi, me.pos_lo, wall.p_hi, wall.p_lo);
                        let q = fd.approx;
                        let radial = q - dot(q, wall.n) * wall.n;
                        let r2 = dot(radial, radial);
                        if (r2 == 0.0) { if (has_hist) { end_history(k, raw); } continue; }
                        let rl = sqrt(r2);
                        n = radial / rl;
                        let rc = I64(wall.radius_hi, wall.radius_lo);
                        if ((wall.axis & 0xFu) < 3u) {
                            // U = R - (R_c - r) = r - (R_c - R), exact for an axis along x, y or z
                            let ax = wall.axis & 3u;
                            var rx = fd.x;
                            var ry = fd.y;
                            var rz = fd.z;
                            if (ax == 0u) { rx = I64(0, 0u); } else if (ax == 1u) { ry = I64(0, 0u); } else { rz = I64(0, 0u); }
                            u = gap_exact(rx, ry, rz, i64_sub(rc, me_units), rl);
                        } else {
                            u = me.radius - (i64_to_f32(rc) * POS_UNIT - rl);
                        }
                        wall_vel = wall_vel + wall.radial_vel * n;
                    }
                    if (u <= 0.0) { if (has_hist) { end_history(k, raw); } continue; }
                    let stiff = wall_stiffness(law, me.radius, me.stiffness_factor, wall.normal_stiffness, wall.shear_stiffness);
                    let kn = stiff.x;
                    let ks = stiff.y;
                    let lever = (me.radius - 0.5 * u) * n;
                    let v_rel = wall_vel - (me.vel + cross(me.spin, lever));
                    let spin_n = 0.5 * dot(me.spin, n) * n;
                    var old_shear = vec3<f32>(0.0);
                    if (has_hist) { old_shear = entry_shear(k, id_z); }
                    let out = contact_force(n, u, kn, ks, wall.friction, v_rel, spin_n, old_shear, dt);
                    nbr[k].shear = out.shear;
                    if (!has_hist) { nbr[k].id = raw | HIST_BIT; }
                    let fi = -out.force;
                    f += fi;
                    mom += cross(lever, fi);
                    energy += out.energy;
                    kt += kn + ks;
                    kr += ks * dot(lever, lever);
                    load = max(load, kn * u);
                    if (WITH_SUMS) {
                        let slot = lid * MAX_WALLS + w;
                        // a cylinder's vector sum cancels around it: its slot holds the radial
                        // (outward) and axial force sums instead
                        var add = vec4<f32>(out.force, kn);
                        if (wall.kind == WALL_CYLINDER) { add = vec4<f32>(dot(out.force, n), dot(out.force, wall.n), 0.0, kn); }
                        wsum[slot] = wsum[slot] + add;
                    }
                }
            }
        }
        // parallel bonds (SPEC §5): their forces and moments were computed once per bond by
        // bond_forces; gathered here in the fixed order of the particle's bond references
        if (params.n_bonds > 0u) {
            let bs = bond_refs[i];
            let be = bond_refs[i + 1u];
            let base = params.n_particles + 1u;
            for (var q = bs; q < be; q++) {
                let r = bond_refs[base + q];
                let k = BOND_OUT_VEC4S * (r & ~B_END_BIT);
                let fk = bond_out[k];
                if ((r & B_END_BIT) != 0u) {
                    let mk = bond_out[k + 2u];
                    f += fk.xyz;
                    mom += mk.xyz;
                    kr += mk.w;
                } else {
                    let mk = bond_out[k + 1u];
                    f -= fk.xyz;
                    mom += mk.xyz;
                    kr += mk.w;
                }
                kt += fk.w;
            }
        }
        if ((params.model_flags & MODEL_CRUSHING) != 0u) { particles[i].load = load; }
        if (WITH_SUMS) {
            // critical time step of this particle (SPEC §7); a free particle counts as one
            // contact with a rigid neighbour so that the estimate exists before any contact forms
            if (kt == 0.0) {
                let stiff = free_stiffness(law, me.radius, me.stiffness_factor);
                kt = stiff.x;
                kr = stiff.y;
            }
            crit = sqrt(me.mass / kt);
            if (kr > 0.0) { crit = min(crit, sqrt(me.inertia / kr)); }
            if ((me.flags & (FLAG_DRIVEN | FLAG_REMOVED)) != 0u) { crit = 3.0e38; }
        }
        fm[2u * i] = vec4<f32>(f, energy);
        fm[2u * i + 1u] = vec4<f32>(mom, crit);
    }
    if (WITH_SUMS) {
        dtmin[lid] = crit;
        // deterministic tree reductions over the workgroup
        for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
            workgroupBarrier();
            if (lid < stride) {
                dtmin[lid] = min(dtmin[lid], dtmin[lid + stride]);
                for (var w = 0u; w < nw; w++) {
                    wsum[lid * MAX_WALLS + w] = wsum[lid * MAX_WALLS + w] + wsum[(lid + stride) * MAX_WALLS + w];
                }
            }
        }
        if (lid == 0u) {
            let g = wid.y * nwg.x + wid.x;
            for (var w = 0u; w < nw; w++) {
                wall_sums[MAX_WALLS + g * MAX_WALLS + w] = wsum[w];
            }
            if (dtmin[0] < 3.0e38) { atomicMin(&ctrl.dt_min_bits, bitcast<u32>(dtmin[0])); }
        }
    }
}
