//! Materials of the bonded-particle rock model (SPEC §4-§7, §13): a contact law, optionally
//! parallel bonds and grain crushing, and the particles' density, damping and size range. A
//! scenario names a built-in material (`castlegate`, `sws`) and overrides it field by field, or
//! gives the fields directly:
//!
//! ```json
//! "material": { "base": "castlegate", "bond": { "gap": 2e-5 }, "crushing": null }
//! "material": { "contact": { "linear": { "modulus": 7e9, "stiffness_ratio": 2.5, "friction": 0.5 } },
//!               "density": 2650, "damping": 0.7 }
//! ```

use super::bond::ParallelBond;
use super::contact::{ContactLaw, LinearContact};
use super::crushing::Crushing;
use super::Invalid;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// The law of ball-ball and ball-wall contacts (SPEC §4).
    pub contact: ContactLaw,
    /// Parallel bonds (SPEC §5); none: an unbonded material.
    pub bond: Option<ParallelBond>,
    /// Grain crushing (SPEC §6); none: off.
    pub crushing: Option<Crushing>,
    /// ρ [kg/m³].
    pub density: f64,
    /// Local damping coefficient (SPEC §7; 0.7 by default).
    pub damping: f64,
    /// R_min, R_max [m] of generated specimens (radius uniform in between).
    pub radius: [f64; 2],
}

impl Default for Material {
    fn default() -> Self {
        Material {
            contact: ContactLaw::default(),
            bond: None,
            crushing: None,
            density: 2650.0,
            damping: 0.7,
            radius: [4e-4, 1.3e-3],
        }
    }
}

impl Material {
    /// Castlegate sandstone, thesis Table 5.1 (SPEC §13).
    pub fn castlegate() -> Material {
        Material {
            contact: ContactLaw::Linear(LinearContact {
                modulus: 7e9,
                stiffness_ratio: 0.2,
                friction: 1.5,
            }),
            bond: Some(ParallelBond {
                modulus: 20e9,
                stiffness_ratio: 0.2,
                normal_strength: 400e6,
                shear_strength: 900e6,
                bonded_fraction: 0.3,
                radius_multiplier: [0.0, 1.0],
                ..ParallelBond::default()
            }),
            crushing: Some(Crushing {
                strength: 60e6,
                ..Crushing::default()
            }),
            density: 2650.0,
            radius: [4e-4, 1.3e-3],
            ..Material::default()
        }
    }

    /// Saltwash South sandstone, thesis Table 4.1 (SPEC §13). E_c depends on the confinement in
    /// the thesis and is given only in a figure: 4 GPa here is a starting value, not a calibration.
    pub fn sws() -> Material {
        Material {
            contact: ContactLaw::Linear(LinearContact {
                modulus: 4e9,
                stiffness_ratio: 1.0,
                friction: 0.5,
            }),
            bond: Some(ParallelBond {
                modulus: 7e9,
                stiffness_ratio: 1.0,
                normal_strength: 60e6,
                shear_strength: 96e6,
                bonded_fraction: 0.4,
                radius_multiplier: [0.0, 1.0],
                ..ParallelBond::default()
            }),
            crushing: None,
            density: 2650.0,
            radius: [3.15e-4, 1.5e-3],
            ..Material::default()
        }
    }

    /// A built-in material by name.
    pub fn named(name: &str) -> Option<Material> {
        match name {
            "castlegate" => Some(Material::castlegate()),
            "sws" => Some(Material::sws()),
            _ => None,
        }
    }

    /// Names of the built-in materials.
    pub const NAMES: [&'static str; 2] = ["castlegate", "sws"];

    /// A material with only its contact law: the linear law with E_c, k_n/k_s and μ, density ρ
    /// and local damping (kernel tests and benchmarks).
    pub fn linear(modulus: f64, stiffness_ratio: f64, friction: f64, density: f64, damping: f64) -> Material {
        Material {
            contact: ContactLaw::Linear(LinearContact {
                modulus,
                stiffness_ratio,
                friction,
            }),
            density,
            damping,
            ..Material::default()
        }
    }

    /// Refuses what the laws and kernels cannot use; `path` names the material (`material`).
    pub fn validate(&self, path: &str) -> Result<(), Invalid> {
        self.contact.validate(&format!("{path}.contact"))?;
        use super::limits::{DENSITY, RADIUS};
        Invalid::bounded(&format!("{path}.density"), self.density, DENSITY)?;
        Invalid::range(&format!("{path}.damping"), self.damping, 0.0, 1.0)?;
        Invalid::bounded(&format!("{path}.radius[0]"), self.radius[0], RADIUS)?;
        Invalid::range(&format!("{path}.radius[1]"), self.radius[1], self.radius[0], RADIUS.1)?;
        if let Some(b) = &self.bond {
            b.validate(&format!("{path}.bond"))?;
        }
        if let Some(c) = &self.crushing {
            c.validate(&format!("{path}.crushing"))?;
        }
        Ok(())
    }

    /// μ of ball-ball contacts.
    pub fn friction(&self) -> f64 {
        self.contact.friction()
    }

    /// Bonds break (a bonded material whose bonds break in tension or shear).
    pub fn bonds_break(&self) -> bool {
        self.bond.is_some_and(|b| b.breaking)
    }

    /// λ: the fraction of contacts bonded when bonds are installed (0 when unbonded).
    pub fn bonded_fraction(&self) -> f64 {
        self.bond.map_or(0.0, |b| b.bonded_fraction)
    }
}
