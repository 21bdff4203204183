//! The closed forms (Kirsch, Zoback, Risnes) against hand-computed values and their own
//! equilibrium; the macro-property extraction on synthetic curves with known answers.

use crate::common::rel;
use spall::analytic::{Kirsch, Risnes};
use spall::macroprops::{mohr_coulomb, Curve};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

#[test]
fn kirsch_matches_hand_values_and_zoback_at_the_wall() {
    // σH 40, σh 20, σv 30 MPa, ν 0.25, a = 1: by hand
    let k = Kirsch::dry(1.0, 40.0, 20.0, 30.0, 0.25);
    let w0 = k.wall(0.0);
    let w90 = k.wall(FRAC_PI_2);
    assert!((w0.tt - 20.0).abs() < 1e-12 && (w90.tt - 100.0).abs() < 1e-12, "{w0:?} {w90:?}");
    assert!((w0.zz - 20.0).abs() < 1e-12 && (w90.zz - 40.0).abs() < 1e-12);
    assert_eq!(w0.rr, 0.0);
    // r = 2a: q = 1/4; σrr = 30·3/4 ± 10·3/16, σθθ = 30·5/4 ∓ 10·19/16, τ(45°) = -10·21/16
    let p0 = k.at(2.0, 0.0);
    let p90 = k.at(2.0, FRAC_PI_2);
    for (got, want) in [
        (p0.rr, 24.375),
        (p0.tt, 25.625),
        (p90.rr, 20.625),
        (p90.tt, 49.375),
        (k.at(2.0, FRAC_PI_4).rt, -13.125),
    ] {
        assert!((got - want).abs() < 1e-12, "{got} against {want}");
    }
    // the full field at r = a is Zoback's, and far away the applied stresses
    for t in [0.0, 0.3, 1.0, FRAC_PI_2, 2.5] {
        let (a, b) = (k.at(1.0, t), k.wall(t));
        assert!((a.tt - b.tt).abs() < 1e-12 && (a.rr - b.rr).abs() < 1e-12 && (a.zz - b.zz).abs() < 1e-12 && a.rt.abs() < 1e-12);
    }
    let far = k.at(1e4, 0.0);
    assert!(rel(far.rr, 40.0) < 1e-6 && rel(far.tt, 20.0) < 1e-6);
    // equilibrium in polar form, by central differences: ∂σrr/∂r + ∂τ/(r∂θ) + (σrr - σθθ)/r = 0
    // and ∂τ/∂r + ∂σθθ/(r∂θ) + 2τ/r = 0
    let h = 1e-5;
    for (r, t) in [(1.3, 0.2), (2.0, 1.1), (3.7, 2.9)] {
        let d_r = |f: &dyn Fn(spall::analytic::Polar) -> f64| (f(k.at(r + h, t)) - f(k.at(r - h, t))) / (2.0 * h);
        let d_t = |f: &dyn Fn(spall::analytic::Polar) -> f64| (f(k.at(r, t + h)) - f(k.at(r, t - h))) / (2.0 * h);
        let p = k.at(r, t);
        let e1 = d_r(&|p| p.rr) + d_t(&|p| p.rt) / r + (p.rr - p.tt) / r;
        let e2 = d_r(&|p| p.rt) + d_t(&|p| p.tt) / r + 2.0 * p.rt / r;
        assert!(e1.abs() < 1e-6 && e2.abs() < 1e-6, "equilibrium at ({r}, {t}): {e1:e}, {e2:e}");
    }
    // a pressure in the hole and a pore pressure: A.1-A.2 (effective stresses)
    let k = Kirsch { p_w: 12.0, p_o: 10.0, ..k };
    let w = k.wall(0.0);
    assert!((w.tt - (60.0 - 40.0 - 20.0 - 2.0)).abs() < 1e-12 && (w.rr - 2.0).abs() < 1e-12);
    assert!((k.at(1.0, 0.0).tt - w.tt).abs() < 1e-12);
}

#[test]
fn risnes_plastic_radius_and_profiles() {
    // C 1 MPa, φ 30°: α 60°, tan α = √3, t = 2; σr = √3 ((r/Ri)² - 1) in the plastic ring. With
    // the outer boundary far away the elastic zone gives σθ = 2σro - σr at R_c, and the yield
    // condition σθ = 3σr + 2√3 then puts σr(R_c) = (2σro - 2√3)/4: for σro 25 MPa, 11.63397 MPa
    // and R_c/R_i = √(1 + 11.63397/√3) = 2.77792
    let s3 = 3f64.sqrt();
    let far = Risnes::new(8e-3, 80.0, 25.0, 1.0, 30f64.to_radians());
    assert!(
        (far.r_c / 8e-3 - (1.0 + (50.0 - 2.0 * s3) / 4.0 / s3).sqrt()).abs() < 1e-5,
        "{}",
        far.r_c / 8e-3
    );
    // the thesis' disk (R_o 80 mm): continuity and the yield condition at R_c, the boundary values
    let d = Risnes::new(8e-3, 80e-3, 25.0, 1.0, 30f64.to_radians());
    assert!(d.r_c > 8e-3 && d.r_c < 80e-3);
    let (inside, outside) = (d.at(d.r_c * (1.0 - 1e-9)), d.at(d.r_c * (1.0 + 1e-9)));
    assert!(
        (inside.0 - outside.0).abs() < 1e-6 && (inside.1 - outside.1).abs() < 1e-6,
        "{inside:?} {outside:?}"
    );
    assert!((outside.1 - (3.0 * outside.0 + 2.0 * s3)).abs() < 1e-6, "yield at R_c");
    assert!(d.at(8e-3).0.abs() < 1e-12 && (d.at(80e-3).0 - 25.0).abs() < 1e-9);
    assert!((d.at(8e-3).1 - 2.0 * s3).abs() < 1e-9, "σθ at the hole is the UCS 2C tan α");
    // an outer stress too low to yield the hole: no plastic ring, the Lamé cylinder
    // (σθ at the hole 2σro Ro²/(Ro² - Ri²) = 3.0303 < 2√3)
    let e = Risnes::new(8e-3, 80e-3, 1.5, 1.0, 30f64.to_radians());
    assert_eq!(e.r_c, 8e-3);
    assert!((e.at(8e-3).1 - 3.0 * 100.0 / 99.0).abs() < 1e-12 && e.at(8e-3).0.abs() < 1e-12);
}

/// σ3 5 MPa; E 10 GPa to ε 0.004, a parabolic cap to the peak 55 MPa at 0.006, a linear fall
/// at 15 GPa to 25 MPa at 0.008, flat after; radial strain -0.2 ε to 0.005, then at the slope
/// r' that gives ψ = 10°: sin ψ = -(1 + 2r')/(1 - r').
fn synthetic() -> Curve {
    let e = 10e9;
    let s = 10f64.to_radians().sin();
    let r1 = -(1.0 + s) / (2.0 - s);
    let mut c = Curve {
        confinement: 5e6,
        ..Default::default()
    };
    for k in 0..=2000 {
        let x = 0.02 * k as f64 / 2000.0;
        let sig = if x <= 0.004 {
            5e6 + e * x
        } else if x <= 0.006 {
            45e6 + e * (x - 0.004) - e / (2.0 * 0.002) * (x - 0.004).powi(2)
        } else if x <= 0.008 {
            55e6 - 15e9 * (x - 0.006)
        } else {
            25e6
        };
        let er = if x <= 0.005 { -0.2 * x } else { -0.2 * 0.005 + r1 * (x - 0.005) };
        c.axial_strain.push(x);
        c.radial_strain.push(er);
        c.axial_stress.push(sig);
    }
    c
}

#[test]
fn macro_properties_of_a_synthetic_curve_are_its_own() {
    let p = synthetic().properties().unwrap();
    eprintln!("{p:?}");
    assert!(rel(p.peak, 55e6) < 1e-9 && (p.peak_strain - 0.006).abs() < 1e-12);
    assert!(rel(p.young, 10e9) < 1e-9, "E {}", p.young);
    assert!(rel(p.poisson, 0.2) < 1e-9, "ν {}", p.poisson);
    assert!(rel(p.residual.unwrap(), 25e6) < 1e-9);
    assert!(rel(p.post_peak_modulus.unwrap(), 15e9) < 1e-9, "{:?}", p.post_peak_modulus);
    assert!((p.dilation_angle - 10.0).abs() < 1e-6, "ψ {}", p.dilation_angle);
    // stopped at the peak: no residual and no post-peak modulus, the rest as before
    let mut c = synthetic();
    for v in [&mut c.axial_strain, &mut c.radial_strain, &mut c.axial_stress] {
        v.truncate(620);
    }
    let q = c.properties().unwrap();
    assert!(q.residual.is_none() && q.post_peak_modulus.is_none());
    assert!(rel(q.young, 10e9) < 1e-9);
    // too short, or never above its start: nothing
    assert!(Curve {
        axial_strain: vec![0.0; 5],
        radial_strain: vec![0.0; 5],
        axial_stress: vec![1.0; 5],
        confinement: 0.0
    }
    .properties()
    .is_none());
}

#[test]
fn mohr_coulomb_from_peaks() {
    // σ1 = 20 MPa + 4 σ3: tan(π/4 + φ/2) = 2, φ = 2 atan 2 - 90° = 36.870°, C = 20 / (2·2) = 5 MPa
    let mc = mohr_coulomb(&[(0.0, 20e6), (5e6, 40e6), (10e6, 60e6)]).unwrap();
    assert!((mc.friction_angle - (2.0 * 2f64.atan().to_degrees() - 90.0)).abs() < 1e-9);
    assert!(rel(mc.cohesion, 5e6) < 1e-12 && (mc.r_squared - 1.0).abs() < 1e-12);
    // the thesis' Castlegate line (C.4): slope 6.28, intercept 21.54 MPa -> φ 46.5°, C 4.3 MPa
    // (6.28 is the thesis' slope, not 2π)
    #[allow(clippy::approx_constant)]
    let mc = mohr_coulomb(&[(0.0, 21.54e6), (2.41e6, 21.54e6 + 6.28 * 2.41e6), (7.58e6, 21.54e6 + 6.28 * 7.58e6)]).unwrap();
    assert!(
        (mc.friction_angle - 46.5).abs() < 0.05 && (mc.cohesion / 1e6 - 4.3).abs() < 0.01,
        "{mc:?}"
    );
    // scatter lowers R²; one confinement, or a slope below 1, fits nothing
    let noisy = mohr_coulomb(&[(0.0, 21e6), (5e6, 41e6), (10e6, 59e6), (15e6, 81e6)]).unwrap();
    assert!(noisy.r_squared < 1.0 && noisy.r_squared > 0.99);
    assert!(mohr_coulomb(&[(1e6, 2e6)]).is_none());
    assert!(mohr_coulomb(&[(1e6, 2e6), (1e6, 3e6)]).is_none());
    assert!(mohr_coulomb(&[(0.0, 2e6), (1e6, 2.5e6)]).is_none());
}
