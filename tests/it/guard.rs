//! The run guard from the library: a state that goes non-finite stops the run in the step it
//! happens in, with an error that names the particle; the simulation stays stopped.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::Simulation;

#[test]
fn nan_velocities_stop_the_run() {
    // the library takes what it is given (scenarios validate first): a modulus of 1e-300 is 0
    // in f32, two overlapping particles then get 0/0 stiffnesses and NaN forces
    let mut a = ParticleInit::new(DVec3::new(0.0, 0.0, 0.0), 1e-3);
    a.vel = DVec3::new(0.01, 0.0, 0.0);
    let b = ParticleInit::new(DVec3::new(1.9e-3, 0.0, 0.0), 1e-3);
    let cfg = SimConfig {
        material: Material::linear(1e-300, 1.0, 0.5, 2650.0, 0.7),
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
