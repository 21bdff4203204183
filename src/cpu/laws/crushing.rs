//! Twin of `shaders/laws/crushing.wgsl`: grain crushing (SPEC §6).

/// Stiffness factor of a particle just crushed.
pub const CRUSHED_FACTOR: f64 = 0.5;

/// σ_ch = F_n,max / D².
pub fn crush_stress(load: f64, r: f64) -> f64 {
    load / (4.0 * r * r)
}

/// The stiffness factor of a crushed particle at local porosity n (n0 at the crush); one that
/// crushed at n0 ≤ n_min stays at the crushed factor (a crush is never undone, SPEC §6).
pub fn crush_recovery(n0: f64, n: f64, n_min: f64) -> f64 {
    let span = n0 - n_min;
    let gain = if span > 0.0 { ((n0 - n) / span).clamp(0.0, 1.0) } else { 0.0 };
    CRUSHED_FACTOR + 0.5 * gain
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovery_is_linear_in_porosity_and_never_undoes_a_crush() {
        // crushed at n0 0.35, n_min 0.2: half-way down the factor is 0.75, at n_min 1
        assert_eq!(crush_recovery(0.35, 0.35, 0.2), 0.5);
        assert!((crush_recovery(0.35, 0.275, 0.2) - 0.75).abs() < 1e-12);
        assert_eq!(crush_recovery(0.35, 0.1, 0.2), 1.0);
        assert_eq!(crush_recovery(0.35, 0.5, 0.2), 0.5);
        // crushed where the porosity was already at or below n_min: it stays crushed (the gain
        // was 1 here, which undid the crush at the next sums step)
        assert_eq!(crush_recovery(0.2, 0.15, 0.2), 0.5);
        assert_eq!(crush_recovery(0.15, 0.1, 0.2), 0.5);
    }
}
