//! Cylinder and plane walls against closed forms and the CPU twin.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;

#[test]
fn shrinking_cylinder_presses_a_fixed_sphere_with_k_times_overlap() {
    let r = 1e-3;
    let e_c = 7e9;
    let kw = 5e7;
    let rc0 = 0.02;
    let v = 1e-3; // radius shrinks at 1 mm/s
    let dt = 1e-7;
    let steps = 2000u64;
    // sphere touching the wall at the start, 0.1 m from the origin along x
    let axis_point = DVec3::new(0.1, -0.05, 0.0);
    let mut p = ParticleInit::new(axis_point + DVec3::new(rc0 - r, 0.0, 0.003), r);
    p.group = 1;
    let mut cyl = WallInit::cylinder(axis_point, DVec3::Z, rc0, kw);
    cyl.radial_velocity = -v;
    let cfg = SimConfig {
        material: Material::linear(e_c, 2.5, 0.5, 2650.0, 0.7),
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 500,
        groups: vec![GroupMotion::Free, GroupMotion::Driven(DVec3::ZERO)],
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[p], &[cyl], cfg).unwrap();
    sim.step(steps).unwrap();
    let w = sim.walls().unwrap()[0];
    let kp = 4.0 * (r as f32) as f64 * e_c;
    let k = kp * kw / (kp + kw);
    // the force of the last step used the radius after steps - 1 moves; the f32 radius adds
    // R32 - R = 4.7e-11 m of overlap from the start
    let u = (v as f32 as f64) * (dt as f32 as f64) * (steps - 1) as f64 + ((r as f32) as f64 - r);
    let expect = k * u;
    eprintln!(
        "cylinder: axial force {:?}, radial {:.9} vs K U {:.9}, stiffness {} vs {}",
        w.force, w.normal_force, expect, w.stiffness, k
    );
    // exact to two units of the integer gap's resolution, 2^-31 of the distance from the axis
    // (9e-12 m here; f32 geometry would be off by ~1e-9 m, 0.5% of this overlap)
    let resolution = 2.0 * rc0 * 2f64.powi(-31);
    assert!(
        (w.normal_force - expect).abs() < k * resolution,
        "radial force {} vs {}",
        w.normal_force,
        expect
    );
    // frictionless: no axial force
    assert!(w.force.length() < 1e-6 * expect);
    assert!(rel(w.stiffness, k) < 1e-6);
    assert!(rel(w.radius, rc0 - v * dt * steps as f64) < 1e-9, "wall radius {}", w.radius);
}

#[test]
fn packing_in_a_cylinder_matches_the_twin() {
    let (ps, side) = dense_cube(3000, 0.4e-3, 1.3e-3, 0.5, 31);
    let c = DVec3::splat(side / 2.0);
    let rc = side / 2.0;
    let mut rng = Pcg32::new(32);
    let mut inside: Vec<ParticleInit> = ps
        .into_iter()
        .filter(|p| ((p.pos - c) * DVec3::new(1.0, 1.0, 0.0)).length() + p.radius < rc * 1.002)
        .collect();
    for p in inside.iter_mut() {
        p.radius *= 1.002;
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.05;
    }
    let mut cyl = WallInit::cylinder(c, DVec3::Z, rc, 2e7);
    cyl.friction = 0.3;
    cyl.radial_velocity = -0.2;
    let mut top = WallInit::plane(DVec3::new(0.0, 0.0, side), DVec3::Z, 2e7);
    top.velocity = DVec3::new(0.0, 0.0, -0.2);
    // an oblique plane through one corner region, f32 geometry
    let oblique = WallInit::plane(c + DVec3::new(0.0, 0.0, -side / 2.0), DVec3::new(0.3, 0.2, -1.0), 2e7);
    let cfg = SimConfig {
        material: Material::linear(7e9, 2.5, 0.4, 2650.0, 0.7),
        time_step: TimeStep::Fixed(2e-8),
        steps_per_submit: 25,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &inside, &[cyl, top, oblique], cfg).unwrap();
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    sim.step(50).unwrap();
    for _ in 0..50 {
        twin.step();
    }
    let walls = sim.walls().unwrap();
    for (k, (g, t)) in walls.iter().zip(&twin.wall_sums).enumerate() {
        // a cylinder's sums are (radial, axial, 0); the GPU reading puts the axial part on the axis
        let tf = if k == 0 {
            DVec3::new(0.0, 0.0, t[1])
        } else {
            DVec3::new(t[0], t[1], t[2])
        };
        if k == 0 {
            assert!(
                rel(g.normal_force, t[0]) < 1e-4,
                "cylinder radial force {} vs {}",
                g.normal_force,
                t[0]
            );
        }
        eprintln!("wall {k}: gpu {:?} k {:.4e}; twin {tf:?} k {:.4e}", g.force, g.stiffness, t[3]);
        assert!(t[3] > 0.0, "wall {k} is touched");
        assert!(
            (g.force - tf).length() < 1e-3 * tf.length().max(1e-3 * g.normal_force.abs()),
            "wall {k} force"
        );
        assert!(rel(g.stiffness, t[3]) < 1e-4, "wall {k} stiffness");
    }
    let f = sim.forces_storage().unwrap();
    let mut worst: f64 = 0.0;
    for (g, t) in f.iter().zip(&twin.forces) {
        if t.force_scale > 0.0 {
            worst = worst.max((g.force - t.force).length() / t.force_scale);
        }
    }
    eprintln!("worst particle force difference after 50 steps: {worst:e}");
    assert!(worst < 1e-3, "{worst:e}");
}
