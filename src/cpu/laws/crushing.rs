//! Twin of `shaders/laws/crushing.wgsl`: grain crushing (SPEC §6).

/// Stiffness factor of a particle just crushed.
pub const CRUSHED_FACTOR: f64 = 0.5;

/// σ_ch = F_n,max / D².
pub fn crush_stress(load: f64, r: f64) -> f64 {
    load / (4.0 * r * r)
}

/// The stiffness factor of a crushed particle at local porosity n (n0 at the crush).
pub fn crush_recovery(n0: f64, n: f64, n_min: f64) -> f64 {
    let span = n0 - n_min;
    let gain = if span > 0.0 { ((n0 - n) / span).clamp(0.0, 1.0) } else { 1.0 };
    CRUSHED_FACTOR + 0.5 * gain
}
