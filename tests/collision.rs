//! Closed-form checks of the contact law: head-on collision, sliding-to-rolling on a wall.

mod common;
use common::*;
use glam::DVec3;
use spall::model::*;
use spall::Simulation;

#[test]
fn head_on_collision_duration_and_restitution() {
    let r = 1e-3;
    let e_c = 7e9;
    let rho = 2650.0;
    let (m, _) = sphere_mass_inertia(r, rho);
    let k = 4.0 * r * e_c / 2.0; // two equal particle springs in series
    let m_star = m / 2.0;
    let t_contact = std::f64::consts::PI * (m_star / k).sqrt();
    let dt = t_contact / 400.0;
    let v0 = 0.05;
    let gap0 = 2.0 * v0 * 20.0 * dt; // 20 steps before touching
    let mut a = ParticleInit::new(DVec3::new(0.1 - r - gap0 / 2.0, 0.02, -0.03), r);
    a.vel = DVec3::new(v0, 0.0, 0.0);
    let mut b = ParticleInit::new(DVec3::new(0.1 + r + gap0 / 2.0, 0.02, -0.03), r);
    b.vel = DVec3::new(-v0, 0.0, 0.0);
    let cfg = SimConfig {
        material: Material { contact_modulus: e_c, stiffness_ratio: 1.0, friction: 0.5, density: rho, damping: 0.0 },
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 1,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    let mut prev_gap = f64::NAN;
    let mut t_in = None;
    let mut t_out = None;
    let mut t = 0.0;
    for _ in 0..3000 {
        sim.step(1).unwrap();
        t += dt;
        let p = sim.particles().unwrap();
        let gap = (p[1].pos - p[0].pos).length() - 2.0 * r;
        if prev_gap.is_finite() {
            if prev_gap > 0.0 && gap <= 0.0 && t_in.is_none() {
                t_in = Some(t - dt * gap / (gap - prev_gap));
            }
            if prev_gap <= 0.0 && gap > 0.0 && t_in.is_some() {
                t_out = Some(t - dt * gap / (gap - prev_gap));
                break;
            }
        }
        prev_gap = gap;
    }
    let duration = t_out.unwrap() - t_in.unwrap();
    // positions are sampled at whole steps, so the crossing estimate is good to ~dt^2
    assert!(rel(duration, t_contact) < 0.01, "duration {duration} vs {t_contact}");
    sim.step(10).unwrap();
    let p = sim.particles().unwrap();
    let e = (p[1].vel.x - p[0].vel.x) / (2.0 * v0);
    assert!((e - 1.0).abs() < 0.005, "restitution {e}");
    // momentum is conserved exactly in a pair evaluated by both particles with the same numbers
    assert!((p[0].vel.x + p[1].vel.x).abs() < 1e-9, "momentum {}", p[0].vel.x + p[1].vel.x);
}
