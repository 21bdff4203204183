//! The run guard from the library: a state that goes non-finite stops the run in the step it
//! happens in, with an error that names the particle; the simulation stays stopped.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::Simulation;

#[test]
fn nan_velocities_stop_the_run() {
    // the library takes what it is given (scenarios validate first): a modulus of 1e300 is
    // infinite in f32, two overlapping particles then get inf/inf stiffnesses and NaN forces
    // (a modulus of 0 no longer does: two springs of no stiffness in series give none)
    let mut a = ParticleInit::new(DVec3::new(0.0, 0.0, 0.0), 1e-3);
    a.vel = DVec3::new(0.01, 0.0, 0.0);
    let b = ParticleInit::new(DVec3::new(1.9e-3, 0.0, 0.0), 1e-3);
    let cfg = SimConfig {
        material: Material::linear(1e300, 1.0, 0.5, 2650.0, 0.7),
        time_step: TimeStep::Fixed(1e-8),
        steps_per_submit: 20,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    let e = sim.step(100).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, spall::Error::Blowup { step: 1, .. }), "{msg}");
    assert!(msg.contains("non-finite velocity or spin"), "{msg}");
    // it stays stopped: no step runs after the fault
    assert_eq!(sim.steps_done(), 1);
    assert!(sim.step(10).is_err());
    assert_eq!(sim.steps_done(), 1);
}

#[test]
fn a_runaway_particle_stops_the_run_and_a_slow_one_does_not() {
    let fast = |speed: f64| {
        let mut p = ParticleInit::new(DVec3::ZERO, 1e-3);
        p.vel = DVec3::new(speed, 0.0, 0.0);
        let cfg = SimConfig {
            material: Material::linear(7e9, 1.0, 0.5, 2650.0, 0.0),
            time_step: TimeStep::Fixed(1e-6),
            steps_per_submit: 10,
            ..Default::default()
        };
        let mut sim = Simulation::new(gpu(), &[p], &[], cfg).unwrap();
        sim.step(30).map(|_| sim.steps_done())
    };
    // 1 m/s × 1 µs = 1 µm per step: a thousandth of the radius
    assert_eq!(fast(1.0).unwrap(), 30);
    // 2000 m/s × 1 µs = 2 mm per step: twice the radius
    let e = fast(2000.0).unwrap_err().to_string();
    assert!(
        e.contains("blew up at step 1: particle 0 moved more than its radius (1.000e-3 m) in one step"),
        "{e}"
    );
}

#[test]
fn a_particle_leaving_the_fixed_point_range_stops_the_run() {
    // positions are 64-bit fixed point within ±2048 m; a particle drifting out would wrap
    let mut p = ParticleInit::new(DVec3::new(1999.95, 0.0, 0.0), 1.0);
    p.vel = DVec3::new(1e4, 0.0, 0.0);
    let cfg = SimConfig {
        material: Material::linear(7e9, 1.0, 0.5, 2650.0, 0.0),
        time_step: TimeStep::Fixed(1e-5),
        steps_per_submit: 10,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[p], &[], cfg).unwrap();
    let e = sim.step(20).unwrap_err().to_string();
    assert!(
        e.contains("blew up at step 1: particle 0 left the ±2000 m that positions are held in"),
        "{e}"
    );
}

#[test]
fn the_kinetic_energy_bound_is_the_scenarios_speeds_plus_three_rebounds() {
    // collision.json: two spheres R 1 mm, ρ 2650 kg/m³, E_c 7 GPa at ±0.05 m/s, no walls, no
    // gravity. k_n = 4 R E_c, m = 4/3 π R³ ρ: v_e = R √(k_n/m) = √(3 E_c / (π ρ)) = 1588.2 m/s,
    // v_b = 0.05 + 3 v_e, KE ≤ 1.4 · ½ (2m) v_b²
    let res = spall::scenario::load(std::path::Path::new("scenarios/collision.json")).unwrap();
    let sim = Simulation::new(gpu(), &res.particles, &res.walls, res.config.clone()).unwrap();
    let (bound, v_b) = spall::runner::kinetic_energy_bound(&sim, &res).unwrap();
    let v_e = (3.0 * 7e9 / (std::f64::consts::PI * 2650.0)).sqrt();
    let m = 4.0 / 3.0 * std::f64::consts::PI * 1e-9 * 2650.0;
    let want_v = 0.05 + 3.0 * v_e;
    // f32 masses and velocities on the GPU: a relative 1e-6 is 10x their rounding
    assert!(rel(v_b, want_v) < 1e-6, "{v_b} vs {want_v}");
    assert!(rel(bound, 1.4 * 0.5 * 2.0 * m * want_v * want_v) < 1e-5, "{bound}");
    // below the bound nothing is said; above it the run stops, naming the fastest particle
    let guard = |ke| spall::runner::kinetic_energy_fault(&sim, ke, (bound, v_b), 7).unwrap();
    assert!(guard(0.999 * bound).is_none());
    let e = guard(1.001 * bound).expect("a kinetic energy over the bound stops the run");
    let msg = e.to_string();
    assert!(matches!(e, spall::Error::Blowup { step: 7, .. }), "{msg}");
    assert!(msg.contains("beyond the") && msg.contains("this scenario can give them"), "{msg}");
    // a driven wall's speed raises it: a platen at 3 m/s
    let mut walls = res.walls.clone();
    let mut platen = spall::WallInit::plane(DVec3::new(0.2, 0.0, 0.0), DVec3::X, 1e7);
    platen.velocity = DVec3::new(-3.0, 0.0, 0.0);
    walls.push(platen);
    let sim = Simulation::new(gpu(), &res.particles, &walls, res.config.clone()).unwrap();
    let (_, v_w) = spall::runner::kinetic_energy_bound(&sim, &res).unwrap();
    assert!(rel(v_w, 3.0 + 3.0 * v_e) < 1e-6, "{v_w}");
}
