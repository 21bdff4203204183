//! Twin of contact.wgsl in f64: the pair loop over ball-ball and ball-wall contacts and the
//! gather in list order; the law is `cpu::laws::linear`.

use super::bond::BondOut;
use super::{BondRefs, CpuForce, CpuParticle, CpuWall, Lists};
use crate::engine::layout::*;
use glam::DVec3;

use super::laws::linear::Linear;
pub use super::laws::linear::{contact_force, series, LawOut};

/// contact_forces: per particle, in list order; returns forces and per-wall (force, stiffness).
pub fn contact_forces(
    ps: &[CpuParticle],
    ws: &[CpuWall],
    params: &GpuParams,
    lists: &mut Lists,
    dt: f64,
    bonds: (&BondRefs, &[BondOut]),
) -> (Vec<CpuForce>, Vec<[f64; 4]>) {
    let law = Linear {
        modulus: params.contact_modulus as f64,
        stiffness_ratio: params.stiffness_ratio as f64,
        friction: params.friction as f64,
    };
    let mut out = vec![CpuForce::default(); ps.len()];
    let mut sums = vec![[0.0f64; 4]; ws.len()];
    // the GPU updates each copy of a pair's history; the twin does the same, per list entry
    for i in 0..ps.len() {
        let me = &ps[i];
        let mut f = DVec3::ZERO;
        let mut mom = DVec3::ZERO;
        let mut energy = 0.0;
        let mut kt = 0.0;
        let mut kr = 0.0;
        let mut scale = 0.0;
        let mut sliding = 0;
        let mut load: f64 = 0.0;
        let mut mscale = 0.0;
        let (s, e) = (lists.start[i] as usize, lists.start[i + 1] as usize);
        if me.flags & FLAG_REMOVED == 0 {
            for k in s..e {
                let id = lists.id[k];
                if id & WALL_BIT == 0 {
                    let j = id as usize;
                    let (a, b) = (i.min(j), i.max(j));
                    let (pa, pb) = (&ps[a], &ps[b]);
                    let d = pb.pos - pa.pos;
                    let dist = d.length();
                    let u = pa.radius + pb.radius - dist;
                    if u <= 0.0 || dist == 0.0 {
                        lists.shear[k] = DVec3::ZERO;
                        continue;
                    }
                    let n = d / dist;
                    let (kn, ks) = law.pair_stiffness(pa.radius, pa.stiffness_factor, pb.radius, pb.stiffness_factor);
                    let ra = (pa.radius - 0.5 * u) * n;
                    let rb = -(pb.radius - 0.5 * u) * n;
                    let v_rel = (pb.vel + pb.spin.cross(rb)) - (pa.vel + pa.spin.cross(ra));
                    let spin_n = 0.5 * (pa.spin + pb.spin).dot(n) * n;
                    let o = contact_force(n, u, kn, ks, law.friction, v_rel, spin_n, lists.shear[k], dt);
                    lists.shear[k] = o.shear;
                    let (lever, fi) = if i == a { (ra, -o.force) } else { (rb, o.force) };
                    f += fi;
                    mom += lever.cross(fi);
                    mscale += lever.length() * fi.length();
                    energy += 0.5 * o.energy;
                    kt += kn + ks;
                    kr += ks * lever.dot(lever);
                    load = load.max(kn * u);
                    scale += o.force.length();
                    sliding += o.slipped as u32;
                } else {
                    let w = (id & 0xFF) as usize;
                    let wall = &ws[w];
                    let (n, u, wall_vel) = if wall.kind == WALL_PLANE {
                        (wall.n, me.radius - (wall.point - me.pos).dot(wall.n), wall.vel)
                    } else {
                        let q = me.pos - wall.point;
                        let radial = q - q.dot(wall.n) * wall.n;
                        let rl = radial.length();
                        if rl == 0.0 {
                            lists.shear[k] = DVec3::ZERO;
                            continue;
                        }
                        let n = radial / rl;
                        (n, me.radius - (wall.radius - rl), wall.vel + wall.radial_vel * n)
                    };
                    if u <= 0.0 {
                        lists.shear[k] = DVec3::ZERO;
                        continue;
                    }
                    let (kn, ks) = law.wall_stiffness(me.radius, me.stiffness_factor, wall.normal_stiffness, wall.shear_stiffness);
                    let lever = (me.radius - 0.5 * u) * n;
                    let v_rel = wall_vel - (me.vel + me.spin.cross(lever));
                    let spin_n = 0.5 * me.spin.dot(n) * n;
                    let o = contact_force(n, u, kn, ks, wall.friction, v_rel, spin_n, lists.shear[k], dt);
                    lists.shear[k] = o.shear;
                    let fi = -o.force;
                    f += fi;
                    mom += lever.cross(fi);
                    mscale += lever.length() * fi.length();
                    energy += o.energy;
                    kt += kn + ks;
                    kr += ks * lever.dot(lever);
                    load = load.max(kn * u);
                    scale += o.force.length();
                    sliding += o.slipped as u32;
                    if wall.kind == WALL_CYLINDER {
                        sums[w][0] += o.force.dot(n);
                        sums[w][1] += o.force.dot(wall.n);
                    } else {
                        sums[w][0] += o.force.x;
                        sums[w][1] += o.force.y;
                        sums[w][2] += o.force.z;
                    }
                    sums[w][3] += kn;
                }
            }
        }
        let (refs, bout) = bonds;
        if !bout.is_empty() {
            for q in refs.start[i]..refs.start[i + 1] {
                let r = refs.refs[q as usize];
                let o = &bout[(r & !B_END_BIT) as usize];
                if r & B_END_BIT != 0 {
                    f += o.force;
                    mom += o.moment_b;
                    kr += o.kr_b;
                    mscale += o.moment_b.length();
                } else {
                    f -= o.force;
                    mom += o.moment_a;
                    kr += o.kr_a;
                    mscale += o.moment_a.length();
                }
                scale += o.force.length();
                kt += o.kt;
            }
        }
        if kt == 0.0 {
            (kt, kr) = law.free_stiffness(me.radius, me.stiffness_factor);
        }
        let mut crit = (me.mass / kt).sqrt();
        if kr > 0.0 {
            crit = crit.min((me.inertia / kr).sqrt());
        }
        if me.flags & (FLAG_DRIVEN | FLAG_REMOVED) != 0 {
            crit = f64::INFINITY;
        }
        out[i] = CpuForce {
            force: f,
            moment: mom,
            energy,
            critical_dt: crit,
            force_scale: scale,
            sliding,
            load,
            moment_scale: mscale,
        };
    }
    (out, sums)
}
