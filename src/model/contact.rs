//! Contact laws between particles, and between particles and walls (SPEC §4). Each law has its
//! parameters here (with `validate`, its stiffness and its GPU form), its WGSL functions in
//! `shaders/laws/`, and its f64 twin in `src/cpu/laws/`; `ContactLaw` registers them
//! (docs/adding-a-law.md).

use super::Invalid;
use crate::engine::layout::GpuParams;

/// The contact law of a material, by name in scenario files: `"contact": { "linear": { .. } }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ContactLaw {
    /// Linear springs with Coulomb slip (thesis 3.1-3.16, 3.24-3.25, 3.32).
    Linear(LinearContact),
}

impl Default for ContactLaw {
    fn default() -> Self {
        ContactLaw::Linear(LinearContact::default())
    }
}

impl ContactLaw {
    /// The law's WGSL functions (`shaders/laws/`), which the contact kernel is built with.
    pub fn wgsl(&self) -> &'static str {
        match self {
            ContactLaw::Linear(_) => crate::shaders::LAW_LINEAR,
        }
    }

    /// Refuses parameters outside what the law and the kernels' f32 allow; `path` names the
    /// law's object in errors (e.g. `material.contact.linear`).
    pub fn validate(&self, path: &str) -> Result<(), Invalid> {
        match self {
            ContactLaw::Linear(l) => l.validate(&format!("{path}.linear")),
        }
    }

    /// Writes the law's parameters into the kernels' parameter block.
    pub fn write_gpu(&self, p: &mut GpuParams) {
        match self {
            ContactLaw::Linear(l) => l.write_gpu(p),
        }
    }

    /// The law as the kernels run it (its parameters rounded to f32), for host-side recomputes
    /// that must agree with them.
    pub fn as_run(&self) -> ContactLaw {
        match self {
            ContactLaw::Linear(l) => ContactLaw::Linear(l.as_run()),
        }
    }

    /// μ of ball-ball contacts.
    pub fn friction(&self) -> f64 {
        match self {
            ContactLaw::Linear(l) => l.friction,
        }
    }

    pub fn set_friction(&mut self, mu: f64) {
        match self {
            ContactLaw::Linear(l) => l.friction = mu,
        }
    }

    /// k_n/k_s of every contact.
    pub fn set_stiffness_ratio(&mut self, r: f64) {
        match self {
            ContactLaw::Linear(l) => l.stiffness_ratio = r,
        }
    }

    /// E_c [Pa], the modulus the contact stiffnesses scale with.
    pub fn set_modulus(&mut self, e: f64) {
        match self {
            ContactLaw::Linear(l) => l.modulus = e,
        }
    }

    /// Normal stiffness [N/m] of one particle of radius r at small overlaps, its own spring (a
    /// wall's stiffness defaults to the stiffest particle's): 4 R E_c for the linear law.
    pub fn particle_normal_stiffness(&self, r: f64) -> f64 {
        match self {
            ContactLaw::Linear(l) => 4.0 * r * l.modulus,
        }
    }

    /// Normal force [N] of a ball-ball contact of overlap u between radii ra and rb with
    /// stiffness factors fa and fb (crushing).
    pub fn pair_normal_force(&self, u: f64, ra: f64, fa: f64, rb: f64, fb: f64) -> f64 {
        match self {
            ContactLaw::Linear(l) => l.pair_normal_stiffness(ra, fa, rb, fb) * u,
        }
    }

    /// Σ k_n l² of an intact pair of radii ra and rb, l = ra + rb: its share of the affine bulk
    /// stiffness of a packing (specimen generation).
    pub fn pair_affine_stiffness(&self, ra: f64, rb: f64) -> f64 {
        match self {
            ContactLaw::Linear(l) => 4.0 * l.modulus * ra * rb * (ra + rb),
        }
    }

    /// The smallest free-particle time step √(m / k_t) of these radii at density ρ (the first
    /// step's estimate, before any contact is measured; SPEC §7).
    pub fn free_time_step(&self, mass_and_radius: impl Iterator<Item = (f64, f64)>) -> f64 {
        match self {
            ContactLaw::Linear(l) => {
                let mut c = f64::MAX;
                for (m, r) in mass_and_radius {
                    let kp = 4.0 * l.modulus * r;
                    let kt = kp * (1.0 + 1.0 / l.stiffness_ratio);
                    c = c.min((m / kt).sqrt());
                }
                c
            }
        }
    }
}

/// The linear contact law (SPEC §4): k_n = 4 R E_c per particle, in series between two
/// particles (or a particle and a wall); k_s = k_n / (k_n/k_s); the shear force capped at μ F_n.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearContact {
    /// E_c [Pa]: a particle's normal stiffness k_n = 4 R E_c (3.32).
    pub modulus: f64,
    /// k_n/k_s of a particle.
    pub stiffness_ratio: f64,
    /// μ of ball-ball contacts.
    pub friction: f64,
}

impl Default for LinearContact {
    fn default() -> Self {
        LinearContact {
            modulus: 7e9,
            stiffness_ratio: 1.0,
            friction: 0.5,
        }
    }
}

impl LinearContact {
    pub fn validate(&self, path: &str) -> Result<(), Invalid> {
        Invalid::bounded(&format!("{path}.modulus"), self.modulus, super::limits::MODULUS)?;
        Invalid::bounded(
            &format!("{path}.stiffness_ratio"),
            self.stiffness_ratio,
            super::limits::STIFFNESS_RATIO,
        )?;
        Invalid::range(&format!("{path}.friction"), self.friction, 0.0, 100.0)
    }

    pub fn write_gpu(&self, p: &mut GpuParams) {
        p.contact_modulus = self.modulus as f32;
        p.stiffness_ratio = self.stiffness_ratio as f32;
        p.friction = self.friction as f32;
    }

    pub fn as_run(&self) -> LinearContact {
        LinearContact {
            modulus: self.modulus as f32 as f64,
            stiffness_ratio: self.stiffness_ratio as f32 as f64,
            friction: self.friction as f32 as f64,
        }
    }

    /// k_n = 4 R E_c of one particle with stiffness factor f.
    pub fn particle_normal_stiffness(&self, r: f64, f: f64) -> f64 {
        4.0 * self.modulus * r * f
    }

    /// k_n of a ball-ball contact: the two particles' springs in series (3.24).
    pub fn pair_normal_stiffness(&self, ra: f64, fa: f64, rb: f64, fb: f64) -> f64 {
        let (ka, kb) = (self.particle_normal_stiffness(ra, fa), self.particle_normal_stiffness(rb, fb));
        crate::cpu::laws::linear::series(ka, kb)
    }
}
