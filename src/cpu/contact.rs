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
        let mut acc = Sum::default();
        let (s, e) = (lists.start[i] as usize, lists.start[i + 1] as usize);
        if me.flags & FLAG_REMOVED == 0 {
            for k in s..e {
                let id = lists.id[k];
                let shear = &mut lists.shear[k];
                if id & WALL_BIT == 0 {
                    pair_contact(&law, ps, i, id as usize, shear, dt, &mut acc);
                } else {
                    let w = (id & 0xFF) as usize;
                    wall_contact(&law, me, &ws[w], shear, dt, &mut acc, &mut sums[w]);
                }
            }
        }
        let (refs, bout) = bonds;
        if !bout.is_empty() {
            for q in refs.start[i]..refs.start[i + 1] {
                let r = refs.refs[q as usize];
                acc.bond(&bout[(r & !B_END_BIT) as usize], r & B_END_BIT != 0);
            }
        }
        out[i] = acc.finish(&law, me);
    }
    (out, sums)
}

/// What one particle's contacts and bonds add up to, in list order.
#[derive(Default)]
struct Sum {
    force: DVec3,
    moment: DVec3,
    energy: f64,
    /// translational and rotational stiffness (the critical time step)
    kt: f64,
    kr: f64,
    force_scale: f64,
    sliding: u32,
    load: f64,
    moment_scale: f64,
}

impl Sum {
    /// A contact's force `fi` on the particle at `lever` from its centre, with `energy` the
    /// particle's share of the contact's strain energy.
    #[allow(clippy::too_many_arguments)]
    fn contact(&mut self, o: &LawOut, fi: DVec3, lever: DVec3, kn: f64, ks: f64, u: f64, energy: f64) {
        self.force += fi;
        self.moment += lever.cross(fi);
        self.moment_scale += lever.length() * fi.length();
        self.energy += energy;
        self.kt += kn + ks;
        self.kr += ks * lever.dot(lever);
        self.load = self.load.max(kn * u);
        self.force_scale += o.force.length();
        self.sliding += o.slipped as u32;
    }

    /// A bond's force and moment on its end `b` (or `a`).
    fn bond(&mut self, o: &BondOut, b: bool) {
        if b {
            self.force += o.force;
            self.moment += o.moment_b;
            self.kr += o.kr_b;
            self.moment_scale += o.moment_b.length();
        } else {
            self.force -= o.force;
            self.moment += o.moment_a;
            self.kr += o.kr_a;
            self.moment_scale += o.moment_a.length();
        }
        self.force_scale += o.force.length();
        self.kt += o.kt;
    }

    /// The particle's loads and its critical time step (a free particle's from its own
    /// stiffness; a driven or removed one has none).
    fn finish(self, law: &Linear, me: &CpuParticle) -> CpuForce {
        let (mut kt, mut kr) = (self.kt, self.kr);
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
        CpuForce {
            force: self.force,
            moment: self.moment,
            energy: self.energy,
            critical_dt: crit,
            force_scale: self.force_scale,
            sliding: self.sliding,
            load: self.load,
            moment_scale: self.moment_scale,
        }
    }
}

/// Particle `i`'s contact with particle `j`, evaluated from the lower index's side (as the
/// kernel does, so that both copies of the pair see the same numbers); a pair apart has its
/// shear history cleared.
fn pair_contact(law: &Linear, ps: &[CpuParticle], i: usize, j: usize, shear: &mut DVec3, dt: f64, acc: &mut Sum) {
    let (a, b) = (i.min(j), i.max(j));
    let (pa, pb) = (&ps[a], &ps[b]);
    let d = pb.pos - pa.pos;
    let dist = d.length();
    let u = pa.radius + pb.radius - dist;
    if u <= 0.0 || dist == 0.0 {
        *shear = DVec3::ZERO;
        return;
    }
    let n = d / dist;
    let (kn, ks) = law.pair_stiffness(pa.radius, pa.stiffness_factor, pb.radius, pb.stiffness_factor);
    let ra = (pa.radius - 0.5 * u) * n;
    let rb = -(pb.radius - 0.5 * u) * n;
    let v_rel = (pb.vel + pb.spin.cross(rb)) - (pa.vel + pa.spin.cross(ra));
    let spin_n = 0.5 * (pa.spin + pb.spin).dot(n) * n;
    let o = contact_force(n, u, kn, ks, law.friction, v_rel, spin_n, *shear, dt);
    *shear = o.shear;
    let (lever, fi) = if i == a { (ra, -o.force) } else { (rb, o.force) };
    acc.contact(&o, fi, lever, kn, ks, u, 0.5 * o.energy);
}

/// Particle `me`'s contact with a plane or cylinder wall; adds the wall's share to `sum`
/// (a cylinder's radial and axial force, a plane's x, y, z, and the normal stiffness).
fn wall_contact(law: &Linear, me: &CpuParticle, wall: &CpuWall, shear: &mut DVec3, dt: f64, acc: &mut Sum, sum: &mut [f64; 4]) {
    let (n, u, wall_vel) = if wall.kind == WALL_PLANE {
        (wall.n, me.radius - (wall.point - me.pos).dot(wall.n), wall.vel)
    } else {
        let q = me.pos - wall.point;
        let radial = q - q.dot(wall.n) * wall.n;
        let rl = radial.length();
        if rl == 0.0 {
            *shear = DVec3::ZERO;
            return;
        }
        let n = radial / rl;
        (n, me.radius - (wall.radius - rl), wall.vel + wall.radial_vel * n)
    };
    if u <= 0.0 {
        *shear = DVec3::ZERO;
        return;
    }
    let (kn, ks) = law.wall_stiffness(me.radius, me.stiffness_factor, wall.normal_stiffness, wall.shear_stiffness);
    let lever = (me.radius - 0.5 * u) * n;
    let v_rel = wall_vel - (me.vel + me.spin.cross(lever));
    let spin_n = 0.5 * me.spin.dot(n) * n;
    let o = contact_force(n, u, kn, ks, wall.friction, v_rel, spin_n, *shear, dt);
    *shear = o.shear;
    acc.contact(&o, -o.force, lever, kn, ks, u, o.energy);
    if wall.kind == WALL_CYLINDER {
        sum[0] += o.force.dot(n);
        sum[1] += o.force.dot(wall.n);
    } else {
        sum[0] += o.force.x;
        sum[1] += o.force.y;
        sum[2] += o.force.z;
    }
    sum[3] += kn;
}
