//! An undamped, frictionless elastic gas: energy conserved over 1e4 steps, linear momentum to
//! round-off while no wall is touched.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;

#[test]
fn elastic_gas_conserves_energy_and_momentum() {
    let n = 1200;
    let (mut ps, side) = dense_cube(n, 0.4e-3, 1.3e-3, 0.3, 11);
    let mut rng = Pcg32::new(12);
    let margin = 2e-3;
    for p in ps.iter_mut() {
        p.pos += DVec3::splat(0.05 + margin);
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 3.0;
    }
    let lo = DVec3::splat(0.05);
    let walls = box_walls(lo, lo + DVec3::splat(side + 2.0 * margin), 2e7);
    let cfg = SimConfig {
        material: Material::linear(7e9, 1.0, 0.0, 2650.0, 0.0),
        time_step: TimeStep::Fixed(1.5e-8),
        steps_per_submit: 200,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &walls, cfg).unwrap();
    let momentum = |sim: &Simulation| -> (DVec3, f64) {
        let ps = sim.particles().unwrap();
        let p: DVec3 = ps.iter().map(|q| q.mass * q.vel).sum();
        let scale: f64 = ps.iter().map(|q| q.mass * q.vel.length()).sum();
        (p, scale)
    };
    let (p0, scale) = momentum(&sim);
    let (k0, s0) = sim.energy().unwrap();
    // 200 steps: particles travel < 1e-5 m, far from the walls 2 mm away
    sim.step(200).unwrap();
    let walls_touched: f64 = sim.walls().unwrap().iter().map(|w| w.stiffness).sum();
    assert_eq!(walls_touched, 0.0, "no wall is touched yet");
    let (p1, _) = momentum(&sim);
    let contacts = sim.contacts().unwrap().len();
    assert!(contacts > 20, "collisions happen: {contacts} contacts");
    let listed_early = assert_lists_complete(&sim);
    eprintln!("momentum drift {:e} of {:e}", (p1 - p0).length(), scale);
    assert!((p1 - p0).length() < 1e-6 * scale, "momentum drift {:e}", (p1 - p0).length());

    sim.step(9800).unwrap();
    // 10,000 steps at 3 m/s: the lists were rebuilt many times, and none lost a contact
    let rebuilds = sim.ctrl().unwrap().rebuilds;
    let pairs = listed_early + assert_lists_complete(&sim);
    eprintln!("{rebuilds} rebuilds; {pairs} overlapping pairs and wall contacts (steps 200 and 10,000) all listed");
    assert!(rebuilds >= 5 && pairs > 20, "{rebuilds} rebuilds, {pairs} contacts");
    let (k1, s1) = sim.energy().unwrap();
    let e0 = k0 + s0;
    let e1 = k1 + s1;
    eprintln!("energy: start {e0:.9e} J, end {e1:.9e} J (kinetic {k1:.6e}, strain {s1:.6e})");
    assert!(rel(e1, e0) < 0.005, "energy drift {}", rel(e1, e0));
}
