//! Twin of `shaders/laws/linear.wgsl`: the linear contact law with slip (SPEC §4).

use glam::DVec3;

/// What the law returns for one contact.
pub struct LawOut {
    /// Force on the second body (B, or the wall).
    pub force: DVec3,
    /// New shear history.
    pub shear: DVec3,
    /// Strain energy of the contact.
    pub energy: f64,
    /// The shear force was capped at μ F_n this step.
    pub slipped: bool,
}

/// The law's parameters (`LinearContact` in `shaders/laws/linear.wgsl`).
#[derive(Clone, Copy, Debug)]
pub struct Linear {
    pub modulus: f64,
    pub stiffness_ratio: f64,
    pub friction: f64,
}

/// Series stiffness of two springs (3.24); none for two springs of no stiffness (not 0/0).
pub fn series(a: f64, b: f64) -> f64 {
    if a + b > 0.0 {
        a * b / (a + b)
    } else {
        0.0
    }
}

impl Linear {
    /// Normal stiffness of one particle of radius r with stiffness factor f.
    pub fn particle_normal_stiffness(&self, r: f64, f: f64) -> f64 {
        4.0 * self.modulus * r * f
    }

    /// (k_n, k_s) of a ball-ball contact.
    pub fn pair_stiffness(&self, ra: f64, fa: f64, rb: f64, fb: f64) -> (f64, f64) {
        let kn = series(self.particle_normal_stiffness(ra, fa), self.particle_normal_stiffness(rb, fb));
        (kn, kn / self.stiffness_ratio)
    }

    /// (k_n, k_s) of a ball-wall contact.
    pub fn wall_stiffness(&self, r: f64, f: f64, wall_kn: f64, wall_ks: f64) -> (f64, f64) {
        let kp = self.particle_normal_stiffness(r, f);
        (series(kp, wall_kn), series(kp / self.stiffness_ratio, wall_ks))
    }

    /// (translational, rotational) stiffness of a particle without contacts (SPEC §7).
    pub fn free_stiffness(&self, r: f64, f: f64) -> (f64, f64) {
        let kp = self.particle_normal_stiffness(r, f);
        (kp * (1.0 + 1.0 / self.stiffness_ratio), kp / self.stiffness_ratio * r * r)
    }
}

/// A stored shear vector carried onto the new contact plane keeping its magnitude (3.7), then
/// rotated about the new normal by the mean spin (3.8-3.9) (`rotate_shear` of the prelude).
pub fn rotate_shear(v: DVec3, n: DVec3, spin_n: DVec3, dt: f64) -> DVec3 {
    let mag0 = v.length();
    let mut fs = v - v.dot(n) * n;
    let mag1 = fs.length();
    if mag1 > 0.0 {
        fs *= mag0 / mag1;
    }
    fs + spin_n.cross(fs) * dt
}

/// `contact_force`: the force of a contact with unit normal n, overlap u > 0, relative velocity
/// v_rel of the second body at the contact point, mean normal spin spin_n, old shear force.
#[allow(clippy::too_many_arguments)]
pub fn contact_force(n: DVec3, u: f64, kn: f64, ks: f64, mu: f64, v_rel: DVec3, spin_n: DVec3, shear: DVec3, dt: f64) -> LawOut {
    let fn_mag = kn * u;
    let mut fs = rotate_shear(shear, n, spin_n, dt);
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
