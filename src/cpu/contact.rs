//! Twin of contact.wgsl in f64: linear law with slip, ball-wall contacts, gather in list order.

use super::bond::BondOut;
use super::{BondRefs, CpuForce, CpuParticle, CpuWall, Lists};
use crate::engine::layout::*;
use glam::DVec3;

pub struct LawOut {
    pub force: DVec3,
    pub shear: DVec3,
    pub energy: f64,
    pub slipped: bool,
}

/// linear_law
#[allow(clippy::too_many_arguments)]
pub fn linear_law(n: DVec3, u: f64, kn: f64, ks: f64, mu: f64, v_rel: DVec3, spin_n: DVec3, shear: DVec3, dt: f64) -> LawOut {
    let fn_mag = kn * u;
    let mut fs = shear;
    let mag0 = fs.length();
    fs -= fs.dot(n) * n;
    let mag1 = fs.length();
    if mag1 > 0.0 {
        fs *= mag0 / mag1;
    }
    fs += spin_n.cross(fs) * dt;
    let vs = v_rel - v_rel.dot(n) * n;
    fs -= ks * vs * dt;
    let lim = mu * fn_mag;
    let m = fs.length();
    let mut slipped = false;
    if m > lim {
        slipped = true;
        fs = if m > 0.0 { fs * (lim / m) } else { DVec3::ZERO };
    }
    let mut e = 0.5 * fn_mag * u;
    if ks > 0.0 {
        e += 0.5 * fs.dot(fs) / ks;
    }
    LawOut {
        force: fn_mag * n + fs,
        shear: fs,
        energy: e,
        slipped,
    }
}

fn series(a: f64, b: f64) -> f64 {
    a * b / (a + b)
}

/// contact_forces: per particle, in list order; returns forces and per-wall (force, stiffness).
pub fn contact_forces(
    ps: &[CpuParticle],
    ws: &[CpuWall],
    params: &GpuParams,
    lists: &mut Lists,
    dt: f64,
    bonds: (&BondRefs, &[BondOut]),
) -> (Vec<CpuForce>, Vec<[f64; 4]>) {
    let e4 = 4.0 * params.contact_modulus as f64;
    let ratio = params.stiffness_ratio as f64;
    let mu = params.friction as f64;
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
                    let ka = e4 * pa.radius * pa.stiffness_factor;
                    let kb = e4 * pb.radius * pb.stiffness_factor;
                    let kn = series(ka, kb);
                    let ks = kn / ratio;
                    let ra = (pa.radius - 0.5 * u) * n;
                    let rb = -(pb.radius - 0.5 * u) * n;
                    let v_rel = (pb.vel + pb.spin.cross(rb)) - (pa.vel + pa.spin.cross(ra));
                    let spin_n = 0.5 * (pa.spin + pb.spin).dot(n) * n;
                    let o = linear_law(n, u, kn, ks, mu, v_rel, spin_n, lists.shear[k], dt);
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
                    let kp = e4 * me.radius * me.stiffness_factor;
                    let kn = series(kp, wall.normal_stiffness);
                    let ks = series(kp / ratio, wall.shear_stiffness);
                    let lever = (me.radius - 0.5 * u) * n;
                    let v_rel = wall_vel - (me.vel + me.spin.cross(lever));
                    let spin_n = 0.5 * me.spin.dot(n) * n;
                    let o = linear_law(n, u, kn, ks, wall.friction, v_rel, spin_n, lists.shear[k], dt);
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
            let kp = e4 * me.radius * me.stiffness_factor;
            kt = kp * (1.0 + 1.0 / ratio);
            kr = kp / ratio * me.radius * me.radius;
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
