//! Servo-controlled walls: a box reaches three different stresses and holds them.

mod common;
use common::*;
use glam::DVec3;
use spall::model::*;
use spall::servo::{BoxServo, ServoSettings};
use spall::Simulation;

#[test]
fn box_reaches_and_holds_three_different_stresses() {
    let (ps, side) = spall::pack::dense_cube(1500, 0.4e-3, 1.3e-3, 0.56, 17);
    let e_c = 1e8;
    let walls = box_walls(DVec3::ZERO, DVec3::splat(side), 4.0 * 1.3e-3 * e_c);
    let cfg = SimConfig {
        // sigma1/sigma3 = 3 needs a friction angle above ~30 degrees: mu = 1 (Castlegate has 1.5)
        material: Material {
            contact_modulus: e_c,
            stiffness_ratio: 2.5,
            friction: 1.0,
            density: 2650.0,
            damping: 0.7,
            ..Material::default()
        },
        time_step: TimeStep::Auto { safety: 0.8, max: 1e-4 },
        steps_per_submit: 20,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &walls, cfg).unwrap();
    let p = 50e3;
    // a cohesionless packing of rolling spheres fails in shear near sigma1/sigma3 = 2.5 whatever
    // mu (measured: (3, 2, 1) p yields); (3, 2, 1) p is for bonded specimens (issue 4)
    let targets = [1.3 * p, 1.15 * p, 1.0 * p];
    let servo = BoxServo::new(
        0,
        targets,
        ServoSettings {
            relax: 0.5,
            max_speed: 0.2,
            interval: 20,
        },
    )
    .unwrap();
    // reach
    let mut reached = None;
    for k in 0..2000 {
        let r = servo.run(&mut sim, 20).unwrap();
        if (0..3).all(|a| rel(r.stress[a], targets[a]) < 0.01) {
            reached = Some(k);
            break;
        }
    }
    let reached = reached.expect("the servo never reached its targets");
    eprintln!("targets reached after {} steps", (reached + 1) * 20);
    // hold for 1e4 steps
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let r = servo.run(&mut sim, 20).unwrap();
        for a in 0..3 {
            worst = worst.max(rel(r.stress[a], targets[a]));
        }
    }
    let r = servo.read(&sim.walls().unwrap()).unwrap();
    eprintln!(
        "held for 1e4 steps: worst deviation {:.3}%, final stresses {:?} Pa, box {:?}",
        worst * 100.0,
        r.stress,
        r.size
    );
    // the packing creeps under the deviatoric load; the servo follows (0.93% measured on
    // lavapipe; a 1.5% band leaves room for the rearrangement noise of 1,500 particles)
    assert!(worst < 0.015, "stress left the 1.5% band: {:.3}%", worst * 100.0);
    // opposite walls agree
    for a in 0..3 {
        assert!(rel(r.wall_stress[2 * a], r.wall_stress[2 * a + 1]) < 0.02, "{:?}", r.wall_stress);
    }
}

#[test]
fn servo_settings_are_validated() {
    assert!(BoxServo::new(
        0,
        [1.0; 3],
        ServoSettings {
            relax: 0.0,
            ..Default::default()
        }
    )
    .is_err());
    assert!(BoxServo::new(
        0,
        [1.0; 3],
        ServoSettings {
            interval: 0,
            ..Default::default()
        }
    )
    .is_err());
    assert!(BoxServo::new(0, [-1.0, 1.0, 1.0], ServoSettings::default()).is_err());
}
