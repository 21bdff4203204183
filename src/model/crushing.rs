//! Grain crushing (SPEC §6; thesis 5.1): a particle crushes once when σ_ch = F_n,max / D²
//! reaches its strength, its stiffness halves, and it recovers as its neighbourhood compacts.
//! WGSL: `shaders/laws/crushing.wgsl`; twin: `src/cpu/laws/crushing.rs`. The strengths are drawn
//! here, on the host, from the scenario's seed.

use super::Invalid;

/// The random stream of the crushing strengths (`rock::stream`).
pub const STREAM_CRUSH: u64 = 0xC5A5;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Crushing {
    /// σ_crush [Pa]: mean crushing strength (of the mean diameter, with a size effect).
    pub strength: f64,
    /// Weibull modulus m of the strengths; none: every particle has the mean.
    pub weibull_modulus: Option<f64>,
    /// Size effect σ ∝ (D / D_mean)^(-3/m) on the Weibull strengths.
    pub size_effect: bool,
    /// n_min: local porosity at which a crushed particle's stiffness has recovered fully.
    pub porosity_min: f64,
    /// Radius of the local-porosity sphere around a crushed particle, in its diameters.
    pub porosity_radius: f64,
}

impl Default for Crushing {
    fn default() -> Self {
        Crushing {
            strength: 0.0,
            weibull_modulus: None,
            size_effect: false,
            porosity_min: 0.2,
            porosity_radius: 1.5,
        }
    }
}

impl Crushing {
    /// Refuses what the law cannot use; `path` names the object (e.g. `material.crushing`).
    pub fn validate(&self, path: &str) -> Result<(), Invalid> {
        Invalid::bounded(&format!("{path}.strength"), self.strength, super::limits::STRENGTH)?;
        if let Some(w) = self.weibull_modulus {
            Invalid::range(&format!("{path}.weibull_modulus"), w, 0.1, 1e3)?;
        }
        Invalid::range(&format!("{path}.porosity_min"), self.porosity_min, 0.0, 0.99)?;
        Invalid::range(&format!("{path}.porosity_radius"), self.porosity_radius, 0.5, 10.0)
    }

    /// Crushing strengths of particles with these radii (caller's order): the mean for every
    /// particle; or Weibull with modulus m and that mean, σ = σ_mean / Γ(1 + 1/m) (-ln U)^(1/m);
    /// with the size effect scaled by (D / D_mean)^(-3/m), D_mean the mean diameter.
    pub fn strengths(&self, radius: &[f64], seed: u64) -> Vec<f64> {
        let mean = self.strength;
        let Some(m) = self.weibull_modulus else {
            return vec![mean; radius.len()];
        };
        let mut rng = crate::pack::stream(seed, STREAM_CRUSH);
        let scale = mean / gamma(1.0 + 1.0 / m);
        let d_mean = 2.0 * radius.iter().sum::<f64>() / radius.len().max(1) as f64;
        radius
            .iter()
            .map(|r| {
                let u = 1.0 - rng.next_f64(); // (0, 1]
                let mut s = scale * (-u.ln()).powf(1.0 / m);
                if self.size_effect {
                    s *= (2.0 * r / d_mean).powf(-3.0 / m);
                }
                s
            })
            .collect()
    }
}

/// Γ(x) for x > 0 (`libm::tgamma`, within an ulp or two).
pub fn gamma(x: f64) -> f64 {
    libm::tgamma(x)
}

/// Maximum-likelihood Weibull fit of positive samples: (modulus m, scale λ). Newton iterations
/// on the profile likelihood equation Σ x^m ln x / Σ x^m - 1/m - mean(ln x) = 0.
pub fn weibull_fit(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let ln: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let mean_ln = ln.iter().sum::<f64>() / n;
    // work with x / max for range safety
    let xmax = x.iter().cloned().fold(0.0, f64::max);
    let y: Vec<f64> = x.iter().map(|v| v / xmax).collect();
    let lny: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mean_lny = mean_ln - xmax.ln();
    let mut m = 1.0;
    for _ in 0..100 {
        let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for (v, l) in y.iter().zip(&lny) {
            let p = v.powf(m);
            s0 += p;
            s1 += p * l;
            s2 += p * l * l;
        }
        let f = s1 / s0 - 1.0 / m - mean_lny;
        let df = (s2 * s0 - s1 * s1) / (s0 * s0) + 1.0 / (m * m);
        let step = f / df;
        m = (m - step).max(m / 10.0);
        if step.abs() < 1e-12 * m {
            break;
        }
    }
    let s0: f64 = y.iter().map(|v| v.powf(m)).sum();
    let scale = xmax * (s0 / n).powf(1.0 / m);
    (m, scale)
}
