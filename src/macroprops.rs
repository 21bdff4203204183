//! Macro-properties from laboratory curves (thesis Appendix C): Young's modulus and Poisson's
//! ratio at 50% of the peak (C.1–C.2), peak and residual strength, the post-peak modulus (the
//! tangent halfway between peak and residual), the dilation angle at the peak (C.5), and over
//! several confinements the Mohr–Coulomb friction angle and cohesion from the line of peak σ1
//! against σ3 (C.3–C.4), with the fit's R².
//!
//! Conventions: compression positive for stresses and strains (axial strain grows as the
//! specimen shortens; a radial strain < 0 is expansion). Tangents are least-squares slopes over
//! a window of the curve around the point, so that DEM noise does not decide them.

/// One triaxial (or UCS) curve: axial strain, radial strain, axial stress σ1 [Pa], at the
/// confinement σ3.
#[derive(Clone, Debug, Default)]
pub struct Curve {
    pub axial_strain: Vec<f64>,
    pub radial_strain: Vec<f64>,
    pub axial_stress: Vec<f64>,
    pub confinement: f64,
}

/// What `Curve::properties` derives.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Properties {
    /// Peak σ1 [Pa] and the axial strain at it.
    pub peak: f64,
    pub peak_strain: f64,
    /// E [Pa] and ν, tangents at 50% of the peak on the rising branch.
    pub young: f64,
    pub poisson: f64,
    /// The residual strength [Pa]: the mean σ1 over the last tenth of the curve, once it has
    /// fallen below the peak by 10%; `None` before that (the test stopped on or near the peak).
    pub residual: Option<f64>,
    /// |dσ1/dε_a| [Pa] halfway between the peak and the residual.
    pub post_peak_modulus: Option<f64>,
    /// ψ [degrees] at the peak: sin ψ = -(ε̇1 + 2 ε̇3) / (ε̇1 - ε̇3), the strain rates there
    /// being plastic (σ̇1 = 0 at the peak).
    pub dilation_angle: f64,
}

/// Least-squares slope of y against x over indices [lo, hi).
fn slope(x: &[f64], y: &[f64], lo: usize, hi: usize) -> f64 {
    let n = (hi - lo) as f64;
    let (mx, my) = (x[lo..hi].iter().sum::<f64>() / n, y[lo..hi].iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for k in lo..hi {
        sxy += (x[k] - mx) * (y[k] - my);
        sxx += (x[k] - mx) * (x[k] - mx);
    }
    sxy / sxx
}

/// The window of `half` points each side of k, within [0, n).
fn window(k: usize, half: usize, n: usize) -> (usize, usize) {
    let lo = k.saturating_sub(half);
    let hi = (k + half + 1).min(n);
    (lo, hi.max(lo + 2).min(n))
}

impl Curve {
    /// The properties; `None` for a curve too short (under 8 points) or without a peak above its
    /// start.
    pub fn properties(&self) -> Option<Properties> {
        let (ea, er, s) = (&self.axial_strain, &self.radial_strain, &self.axial_stress);
        let n = s.len();
        if n < 8 || ea.len() != n || er.len() != n {
            return None;
        }
        let (ip, &peak) = s.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
        if ip == 0 || !(peak > s[0]) {
            return None;
        }
        let half = (n / 40).max(2);
        // 50% of the peak's rise above the start (σ3 under confinement) on the rising branch
        let target = s[0] + 0.5 * (peak - s[0]);
        let k50 = (0..=ip).find(|&k| s[k] >= target)?;
        let (lo, hi) = window(k50, half, ip + 1);
        let young = slope(ea, s, lo, hi);
        let poisson = -slope(ea, er, lo, hi);
        // ψ from the strain-rate ratio at the peak
        let (lo, hi) = window(ip, half, n);
        let r = slope(ea, er, lo, hi);
        let dilation_angle = (-(1.0 + 2.0 * r) / (1.0 - r)).clamp(-1.0, 1.0).asin().to_degrees();
        // residual: the last tenth, once the curve fell 10% below the peak after it
        let tail = n - (n / 10).max(2);
        let residual = (tail > ip && s[tail..].iter().all(|&v| v < peak - 0.1 * (peak - s[0])))
            .then(|| s[tail..].iter().sum::<f64>() / (n - tail) as f64);
        let post_peak_modulus = residual.and_then(|res| {
            let mid = 0.5 * (peak + res);
            let k = (ip..n).find(|&k| s[k] <= mid)?;
            let (lo, hi) = window(k, half, n);
            Some(slope(ea, s, lo.max(ip), hi).abs())
        });
        Some(Properties {
            peak,
            peak_strain: ea[ip],
            young,
            poisson,
            residual,
            post_peak_modulus,
            dilation_angle,
        })
    }
}

/// The Mohr–Coulomb envelope through (σ3, σ1 peak) points (C.3–C.4).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MohrCoulomb {
    /// φ [degrees] from the slope tan²(π/4 + φ/2).
    pub friction_angle: f64,
    /// C [Pa] from the intercept 2 C tan(π/4 + φ/2) (the UCS of the envelope).
    pub cohesion: f64,
    pub slope: f64,
    pub intercept: f64,
    /// The least-squares fit's coefficient of determination.
    pub r_squared: f64,
}

/// The least-squares line σ1 = slope σ3 + intercept through at least two confinements; `None`
/// for fewer, for all at one σ3, or for a slope ≤ 1 (no friction angle).
pub fn mohr_coulomb(points: &[(f64, f64)]) -> Option<MohrCoulomb> {
    if points.len() < 2 {
        return None;
    }
    let x: Vec<f64> = points.iter().map(|p| p.0).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let m = slope(&x, &y, 0, x.len());
    let b = my - m * mx;
    if !(m > 1.0) {
        return None;
    }
    let ss_res: f64 = x.iter().zip(&y).map(|(a, c)| (c - (m * a + b)).powi(2)).sum();
    let ss_tot: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    let k = m.sqrt(); // tan(π/4 + φ/2)
    Some(MohrCoulomb {
        friction_angle: (2.0 * k.atan() - std::f64::consts::FRAC_PI_2).to_degrees(),
        cohesion: b / (2.0 * k),
        slope: m,
        intercept: b,
        r_squared: if ss_tot > 0.0 { 1.0 - ss_res / ss_tot } else { 1.0 },
    })
}
