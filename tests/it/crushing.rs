//! Grain crushing (SPEC §6): a particle squeezed between two walls crushes when F/D² reaches its
//! strength, its stiffness halves, it is logged once; Weibull strengths have the asked mean and
//! modulus.

use crate::common::*;
use glam::DVec3;
use spall::engine::EventKind;
use spall::model::crushing::weibull_fit;
use spall::model::*;
use spall::Simulation;

const R: f64 = 1e-3;
const E_C: f64 = 7e9;
const KW: f64 = 1e12;
const STRENGTH: f64 = 60e6;
const V: f64 = 0.1; // each wall moves in at 0.1 m/s: 1e-8 m per step
const DT: f64 = 1e-7;

/// The particles (all held fixed, group 1) between two walls closing in along x on the grain
/// of radius R at `x`, with `crushing` or none.
fn between_walls(x: DVec3, mut ps: Vec<ParticleInit>, crushing: Option<Crushing>) -> Simulation {
    for p in ps.iter_mut() {
        p.group = 1;
    }
    let mut lo = WallInit::plane(x - R * DVec3::X, -DVec3::X, KW);
    lo.velocity = V * DVec3::X;
    let mut hi = WallInit::plane(x + R * DVec3::X, DVec3::X, KW);
    hi.velocity = -V * DVec3::X;
    let cfg = SimConfig {
        material: Material {
            crushing,
            ..Material::linear(E_C, 1.0, 0.5, 2650.0, 0.7)
        },
        time_step: TimeStep::Fixed(DT),
        steps_per_submit: 50,
        groups: vec![GroupMotion::Free, GroupMotion::Driven(DVec3::ZERO)],
        ..Default::default()
    };
    Simulation::new(gpu(), &ps, &[lo, hi], cfg).unwrap()
}

fn squeeze(crushing: bool) -> Simulation {
    let x = DVec3::new(0.1, 0.2, 0.3);
    let c = crushing.then_some(Crushing {
        strength: STRENGTH,
        ..Crushing::default()
    });
    between_walls(x, vec![ParticleInit::new(x, R)], c)
}

fn series(a: f64, b: f64) -> f64 {
    a * b / (a + b)
}

/// Force on the low wall after `sim` reaches `step`, and the slope dF/dU over the next 200 steps.
fn slope_at(sim: &mut Simulation, step: u64) -> f64 {
    sim.step(step - sim.steps_done()).unwrap();
    let f1 = sim.walls().unwrap()[0].force.x.abs();
    sim.step(200).unwrap();
    let f2 = sim.walls().unwrap()[0].force.x.abs();
    (f2 - f1) / ((V as f32 as f64) * (DT as f32 as f64) * 200.0)
}

#[test]
fn squeezed_particle_crushes_at_its_strength_once_and_its_stiffness_halves() {
    let kp = 4.0 * (R as f32 as f64) * E_C;
    let k = series(kp, KW);
    let k_crushed = series(0.5 * kp, KW);
    let d2 = 4.0 * R * R;
    let crush_step = STRENGTH * d2 / k / 1e-8; // ~857
    let mut sim = squeeze(true);
    let before = slope_at(&mut sim, 300);
    assert!(sim.events().is_empty(), "not yet crushed");
    // run past the crush
    sim.step(crush_step as u64 + 50 - sim.steps_done()).unwrap();
    let ev = sim.events().to_vec();
    assert_eq!(ev.len(), 1, "{ev:?}");
    assert_eq!(ev[0].kind, EventKind::Crush);
    let increment = k * 1e-8 / d2;
    eprintln!(
        "crush at step {} (expected ~{crush_step:.1}): σ_ch {:.6e} vs strength {:.6e} (one step adds {increment:.3e})",
        ev[0].step, ev[0].stress, ev[0].other
    );
    assert!(ev[0].stress >= STRENGTH * (1.0 - 1e-6));
    assert!(
        ev[0].stress - STRENGTH <= 1.01 * increment,
        "crushed when it first reached the strength"
    );
    assert!(rel(ev[0].other, STRENGTH) < 1e-6);
    let p = &sim.particles().unwrap()[0];
    assert!(p.crushed && p.stiffness_factor == 0.5, "{p:?}");
    let at = sim.steps_done() + 50;
    let after = slope_at(&mut sim, at);
    eprintln!(
        "stiffness: before {before:.6e} (K {k:.6e}), after {after:.6e} (K/2 in series {k_crushed:.6e}); ratio {:.5}",
        after / before
    );
    assert!(rel(before, k) < 1e-3);
    assert!(rel(after, k_crushed) < 1e-3);
    // a particle crushes once: far beyond its strength now, still one event, factor stays 0.5
    sim.step(2000).unwrap();
    assert_eq!(sim.events().len(), 1);
    assert_eq!(sim.particles().unwrap()[0].stiffness_factor, 0.5);
}

#[test]
fn crushing_can_be_switched_off() {
    let mut sim = squeeze(false);
    sim.step(2000).unwrap();
    assert!(sim.events().is_empty());
    assert!(!sim.particles().unwrap()[0].crushed);
}

#[test]
fn weibull_strengths_have_the_asked_mean_and_modulus() {
    let m = 3.0;
    let mat = Crushing {
        strength: STRENGTH,
        weibull_modulus: Some(m),
        ..Crushing::default()
    };
    let n = 100_000;
    let s = mat.strengths(&vec![R; n], 42);
    let mean = s.iter().sum::<f64>() / n as f64;
    let (m_fit, _) = weibull_fit(&s);
    eprintln!("Weibull: mean {mean:.5e} vs {STRENGTH:.5e}, modulus {m_fit:.4} vs {m}");
    assert!(rel(mean, STRENGTH) < 0.02);
    assert!(rel(m_fit, m) < 0.02);
    // the same seed gives the same draws, another seed others
    assert_eq!(s, mat.strengths(&vec![R; n], 42));
    assert_ne!(s[..10], mat.strengths(&vec![R; n], 43)[..10]);
    // size effect: σ ∝ D^(-3/m); half of the particles twice the size of the other half
    let mat = Crushing { size_effect: true, ..mat };
    let radii: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { R } else { 2.0 * R }).collect();
    let s = mat.strengths(&radii, 7);
    let small = s.iter().step_by(2).sum::<f64>() / (n / 2) as f64;
    let large = s.iter().skip(1).step_by(2).sum::<f64>() / (n / 2) as f64;
    eprintln!(
        "size effect: large/small {:.4} vs 2^(-3/m) {:.4}",
        large / small,
        2f64.powf(-3.0 / m)
    );
    assert!(rel(large / small, 2f64.powf(-3.0 / m)) < 0.02);
}

#[test]
fn gamma_function_is_right() {
    use spall::model::crushing::gamma;
    assert!(rel(gamma(1.0), 1.0) < 1e-12);
    assert!(rel(gamma(5.0), 24.0) < 1e-12);
    assert!(rel(gamma(0.5), std::f64::consts::PI.sqrt()) < 1e-12);
    assert!(rel(gamma(1.0 + 1.0 / 3.0), 0.892_979_511_569_249_2) < 1e-12);
}

/// Volume of a sphere of radius `a` at distance `d` from the centre inside a sphere of radius
/// `rs` (the lens of two spheres, e.g. Weisstein, "Sphere-Sphere Intersection").
fn inside(rs: f64, a: f64, d: f64) -> f64 {
    use std::f64::consts::PI;
    if d >= rs + a {
        0.0
    } else if d <= (rs - a).abs() {
        4.0 / 3.0 * PI * rs.min(a).powi(3)
    } else {
        PI * (rs + a - d).powi(2) * (d * d + 2.0 * d * a - 3.0 * a * a + 2.0 * d * rs + 6.0 * a * rs - 3.0 * rs * rs) / (12.0 * d)
    }
}

/// The squeezed grain of `squeeze` with six small fixed neighbours in its mid-plane (out of reach
/// of the walls and of the grain: no contacts), four wholly inside its porosity sphere (3R) and
/// two cut by it; crushed, the walls stopped.
fn crushed_with_neighbours(porosity_min: f64) -> (Simulation, Vec<DVec3>, DVec3) {
    let x = DVec3::new(0.1, 0.2, 0.3);
    let mut ps = vec![ParticleInit::new(x, R)];
    let mut at = Vec::new();
    for (k, d) in [2.0, 2.0, 2.0, 2.0, 2.8, 2.8].iter().enumerate() {
        let a = 0.7 + k as f64 * std::f64::consts::FRAC_PI_3;
        at.push(x + d * R * DVec3::new(0.0, a.cos(), a.sin()));
    }
    for &p in &at {
        ps.push(ParticleInit::new(p, 0.5 * R));
    }
    let crushing = Crushing {
        strength: STRENGTH,
        porosity_min,
        ..Crushing::default()
    };
    let mut sim = between_walls(x, ps, Some(crushing));
    sim.step(1000).unwrap();
    assert_eq!(sim.events().len(), 1, "the grain crushed (and only it)");
    assert_eq!(sim.events()[0].particles.0, 0);
    sim.set_wall_velocity(0, DVec3::ZERO).unwrap();
    sim.set_wall_velocity(1, DVec3::ZERO).unwrap();
    (sim, at, x)
}

/// n = 1 - Σ V_inside / V_sphere around the grain, for neighbours of radius `a` at `at`.
fn porosity(x: DVec3, at: &[DVec3], a: f64) -> f64 {
    let rs = 1.5 * 2.0 * R;
    let vs = 4.0 / 3.0 * std::f64::consts::PI * rs.powi(3);
    let solid = inside(rs, R, 0.0) + at.iter().map(|p| inside(rs, a, (*p - x).length())).sum::<f64>();
    1.0 - solid / vs
}

#[test]
fn a_crushed_grain_recovers_its_stiffness_as_its_neighbourhood_densifies() {
    // n_min 0.80: the recovery law, factor = 0.5 + 0.5 clamp((n0 - n) / (n0 - n_min), 0, 1)
    let n_min = 0.80;
    let (mut sim, at, x) = crushed_with_neighbours(n_min);
    let n0 = porosity(x, &at, 0.5 * R);
    sim.step(50).unwrap();
    let f = sim.particles().unwrap()[0].stiffness_factor;
    eprintln!("crushed at n0 = {n0:.5}: factor {f}");
    assert_eq!(f, 0.5, "nothing moved since the crush: no recovery yet");
    // the neighbours grow (0.5 R -> 0.75 R, then 1 R): the grain's neighbourhood densifies
    for (a, step) in [(0.75 * R, 1), (R, 2)] {
        let mut radii = vec![R; 7];
        for r in radii.iter_mut().skip(1) {
            *r = a;
        }
        sim.set_radii(&radii, true).unwrap();
        sim.step(50).unwrap();
        let n = porosity(x, &at, a);
        let want = 0.5 + 0.5 * ((n0 - n) / (n0 - n_min)).clamp(0.0, 1.0);
        let got = sim.particles().unwrap()[0].stiffness_factor;
        eprintln!("growth {step}: n = {n:.5}, factor {got:.6} against the law's {want:.6}");
        // f32 volumes and the 2^-24 integer sum: 1e-5 in n, 1e-4 in the factor (the span is 0.14)
        assert!((got - want).abs() < 1e-4, "factor {got} against {want}");
        assert!(got > 0.5 && (step == 1) == (got < 1.0), "partly recovered, then fully: {got}");
    }
    // and the neighbours taken away: looser than at the crush, the factor falls back to 0.5
    sim.remove_particles(&[1, 2, 3, 4, 5, 6]).unwrap();
    sim.step(50).unwrap();
    let p = &sim.particles().unwrap();
    assert!(p[1..].iter().all(|q| q.removed));
    assert_eq!(p[0].stiffness_factor, 0.5, "looser than at the crush: no recovery");
}

#[test]
fn a_grain_crushed_at_or_below_the_recovered_porosity_stays_crushed() {
    // n0 (0.94) below n_min (0.99): the span is empty. The gain was 1 there, which gave the
    // grain its full stiffness back at the next sums step and undid the crush; a crush is never
    // undone (SPEC §6), so the factor stays 0.5
    let (mut sim, at, x) = crushed_with_neighbours(0.99);
    assert!(porosity(x, &at, 0.5 * R) < 0.99);
    sim.step(50).unwrap();
    assert_eq!(sim.particles().unwrap()[0].stiffness_factor, 0.5);
    assert_eq!(sim.events().len(), 1, "and it does not crush again");
}
