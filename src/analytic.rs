//! Closed-form solutions the DEM is verified against (thesis Appendix A): Kirsch's stresses
//! around a circular hole in an elastic plate under unequal far-field stresses (with Zoback's
//! wall stresses, A.1–A.3, as its r = a case), and Risnes' elastic–plastic thick-walled disk
//! (A.4–A.11, dry: no flow, no pore pressure), whose plastic radius follows from the continuity of
//! the radial stress and of the Mohr–Coulomb yield condition at its edge.
//!
//! Conventions: compression positive; θ is measured from the azimuth of σ_H (the x axis of a
//! drilling slab), r from the hole's axis; the hole is along z.

use std::f64::consts::PI;

/// Stresses in polar components around a hole [Pa].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Polar {
    pub rr: f64,
    pub tt: f64,
    pub rt: f64,
    pub zz: f64,
}

/// A circular hole of radius `a` under far-field σ_H (along θ = 0), σ_h and σ_v (along the hole),
/// a pressure `p_w` in the hole and a pore pressure `p_o` (effective stresses are returned:
/// total minus p_o), in a medium of Poisson's ratio ν under plane strain along the hole.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Kirsch {
    pub a: f64,
    pub sigma_h_max: f64,
    pub sigma_h_min: f64,
    pub sigma_v: f64,
    pub p_w: f64,
    pub p_o: f64,
    pub nu: f64,
}

impl Kirsch {
    /// A dry open hole (p_w = p_o = 0).
    pub fn dry(a: f64, sigma_h_max: f64, sigma_h_min: f64, sigma_v: f64, nu: f64) -> Kirsch {
        Kirsch {
            a,
            sigma_h_max,
            sigma_h_min,
            sigma_v,
            p_w: 0.0,
            p_o: 0.0,
            nu,
        }
    }

    /// The stresses at radius r ≥ a and azimuth θ [rad].
    pub fn at(&self, r: f64, theta: f64) -> Polar {
        let (mean, dev) = (
            0.5 * (self.sigma_h_max + self.sigma_h_min),
            0.5 * (self.sigma_h_max - self.sigma_h_min),
        );
        let q = (self.a / r).powi(2);
        let (c2, s2) = ((2.0 * theta).cos(), (2.0 * theta).sin());
        // total stresses (Kirsch 1898; e.g. Jaeger, Cook & Zimmerman, Fundamentals of Rock
        // Mechanics, 8.4), the hole pressure acting as a Lamé term
        let rr = mean * (1.0 - q) + dev * (1.0 - 4.0 * q + 3.0 * q * q) * c2 + self.p_w * q;
        let tt = mean * (1.0 + q) - dev * (1.0 + 3.0 * q * q) * c2 - self.p_w * q;
        let rt = -dev * (1.0 + 2.0 * q - 3.0 * q * q) * s2;
        // plane strain: ε_zz = 0 adds ν times the in-plane perturbation (its trace -4 dev q cos 2θ)
        let zz = self.sigma_v - 2.0 * self.nu * (self.sigma_h_max - self.sigma_h_min) * q * c2;
        Polar {
            rr: rr - self.p_o,
            tt: tt - self.p_o,
            rt,
            zz: zz - self.p_o,
        }
    }

    /// Zoback's wall stresses (A.1–A.3): the field at r = a.
    pub fn wall(&self, theta: f64) -> Polar {
        let dp = self.p_w - self.p_o;
        let c2 = (2.0 * theta).cos();
        Polar {
            tt: self.sigma_h_min + self.sigma_h_max - 2.0 * (self.sigma_h_max - self.sigma_h_min) * c2 - 2.0 * self.p_o - dp,
            rr: dp,
            rt: 0.0,
            zz: self.sigma_v - 2.0 * self.nu * (self.sigma_h_max - self.sigma_h_min) * c2 - self.p_o,
        }
    }
}

/// Risnes' thick-walled disk (inner radius R_i, outer R_o) under an outer radial stress σ_ro and
/// an empty hole, of a Mohr–Coulomb material (cohesion C, friction angle φ): a plastic ring
/// R_i ≤ r ≤ R_c where the yield condition σ_θ = tan²α σ_r + 2C tan α holds, an elastic
/// thick-walled cylinder beyond.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Risnes {
    pub r_i: f64,
    pub r_o: f64,
    pub sigma_ro: f64,
    pub cohesion: f64,
    /// φ [radians].
    #[serde(rename = "friction_angle_rad")]
    pub friction_angle: f64,
    /// R_c: where the plastic zone ends (R_i when the whole disk is elastic).
    pub r_c: f64,
}

impl Risnes {
    /// α = π/4 + φ/2 (A.11).
    fn alpha(phi: f64) -> f64 {
        PI / 4.0 + phi / 2.0
    }

    /// The radial stress in the plastic zone (A.7 with P_i = 0 and no flow).
    fn plastic_rr(r_i: f64, c: f64, phi: f64, r: f64) -> f64 {
        let ta = Self::alpha(phi).tan();
        let t = ta * ta - 1.0;
        2.0 * c * ta / t * ((r / r_i).powf(t) - 1.0)
    }

    /// The elastic zone's σ_θ at its inner radius r_c, its radial stress there being σ_rc
    /// (A.5 with R_i → R_c, σ_ri → σ_rc).
    fn elastic_tt_at_inner(r_c: f64, r_o: f64, sigma_ro: f64, sigma_rc: f64) -> f64 {
        sigma_ro + (sigma_ro - sigma_rc) * (r_c * r_c + r_o * r_o) / (r_o * r_o - r_c * r_c)
    }

    /// Solves for R_c: the elastic solution from R_c out must meet the yield condition at R_c with
    /// the plastic zone's radial stress there (bisection; the residual grows with R_c).
    pub fn new(r_i: f64, r_o: f64, sigma_ro: f64, cohesion: f64, friction_angle: f64) -> Risnes {
        let ta = Self::alpha(friction_angle).tan();
        let excess = |r_c: f64| {
            let src = Self::plastic_rr(r_i, cohesion, friction_angle, r_c);
            Self::elastic_tt_at_inner(r_c, r_o, sigma_ro, src) - (ta * ta * src + 2.0 * cohesion * ta)
        };
        let mut r_c = r_i;
        if excess(r_i) > 0.0 {
            let (mut lo, mut hi) = (r_i, r_o * (1.0 - 1e-12));
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if excess(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            r_c = 0.5 * (lo + hi);
        }
        Risnes {
            r_i,
            r_o,
            sigma_ro,
            cohesion,
            friction_angle,
            r_c,
        }
    }

    /// (σ_r, σ_θ) at radius r in [R_i, R_o].
    pub fn at(&self, r: f64) -> (f64, f64) {
        let ta = Self::alpha(self.friction_angle).tan();
        if r < self.r_c {
            let sr = Self::plastic_rr(self.r_i, self.cohesion, self.friction_angle, r);
            (sr, ta * ta * sr + 2.0 * self.cohesion * ta)
        } else {
            let src = if self.r_c > self.r_i {
                Self::plastic_rr(self.r_i, self.cohesion, self.friction_angle, self.r_c)
            } else {
                0.0
            };
            let (rc2, ro2) = (self.r_c * self.r_c, self.r_o * self.r_o);
            let k = (self.sigma_ro - src) * rc2 / (ro2 - rc2);
            let q = ro2 / (r * r);
            (self.sigma_ro + k * (1.0 - q), self.sigma_ro + k * (1.0 + q))
        }
    }
}
