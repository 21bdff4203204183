//! Parallel bonds (SPEC §5; thesis 3.26-3.32): elastic beams of radius R̄ = α min(R_A, R_B)
//! between particles, with normal and shear stiffness per unit area k̄n = E_pb / (R_A + R_B),
//! k̄s = k̄n / (k̄n/k̄s), that break once their peak tensile stress reaches S̄n or their peak
//! shear stress S̄s. WGSL: `shaders/laws/parallel_bond.wgsl`; twin: `src/cpu/laws/parallel_bond.rs`.

use super::Invalid;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParallelBond {
    /// E_pb [Pa]: k̄n = E_pb / (R_A + R_B) (3.32).
    pub modulus: f64,
    /// k̄n/k̄s.
    pub stiffness_ratio: f64,
    /// S̄n [Pa]: tensile strength.
    pub normal_strength: f64,
    /// S̄s [Pa]: shear strength.
    pub shear_strength: f64,
    /// λ: fraction of the contacts that get a bond when bonds are installed.
    pub bonded_fraction: f64,
    /// α range: each bond's radius multiplier is drawn uniformly from (min, max].
    pub radius_multiplier: [f64; 2],
    /// Pairs whose surfaces are at most this far apart [m] count as contacts when bonds are
    /// installed (0: touching or overlapping only).
    pub gap: f64,
    /// Bonds break in tension or shear (off: the elastic verification runs).
    pub breaking: bool,
}

impl Default for ParallelBond {
    fn default() -> Self {
        ParallelBond {
            modulus: 0.0,
            stiffness_ratio: 1.0,
            normal_strength: 0.0,
            shear_strength: 0.0,
            bonded_fraction: 0.0,
            radius_multiplier: [0.0, 1.0],
            gap: 0.0,
            breaking: true,
        }
    }
}

impl ParallelBond {
    /// Refuses what the law cannot use; `path` names the object (e.g. `material.bond`). With
    /// λ = 0 only λ and the gap are checked.
    pub fn validate(&self, path: &str) -> Result<(), Invalid> {
        Invalid::range(&format!("{path}.bonded_fraction"), self.bonded_fraction, 0.0, 1.0)?;
        Invalid::range(&format!("{path}.gap"), self.gap, 0.0, 1e3)?;
        if self.bonded_fraction == 0.0 {
            // no bonds will be installed: the rest may stay unset
            return Ok(());
        }
        use super::limits::{MODULUS, STIFFNESS_RATIO, STRENGTH};
        Invalid::bounded(&format!("{path}.modulus"), self.modulus, MODULUS)?;
        Invalid::bounded(&format!("{path}.stiffness_ratio"), self.stiffness_ratio, STIFFNESS_RATIO)?;
        Invalid::bounded(&format!("{path}.normal_strength"), self.normal_strength, STRENGTH)?;
        Invalid::bounded(&format!("{path}.shear_strength"), self.shear_strength, STRENGTH)?;
        let [a0, a1] = self.radius_multiplier;
        Invalid::range(&format!("{path}.radius_multiplier[0]"), a0, 0.0, 10.0)?;
        Invalid::range(&format!("{path}.radius_multiplier[1]"), a1, a0, 10.0)?;
        Invalid::positive(&format!("{path}.radius_multiplier[1]"), a1)
    }

    /// k̄n [Pa/m] of a bond between radii ra and rb.
    pub fn normal_stiffness(&self, ra: f64, rb: f64) -> f64 {
        self.modulus / (ra + rb)
    }

    /// k̄s [Pa/m] for a bond of normal stiffness kn.
    pub fn shear_stiffness(&self, kn: f64) -> f64 {
        kn / self.stiffness_ratio
    }
}
