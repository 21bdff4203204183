//! Closed-form checks of the contact law: head-on collision, sliding-to-rolling on a wall.

use crate::common::*;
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
        material: Material::linear(e_c, 1.0, 0.5, rho, 0.0),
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

#[test]
fn sliding_sphere_starts_rolling_at_five_sevenths() {
    // a sphere launched sliding (no spin) on a plane wall with friction mu under gravity:
    // rolling starts at t = 2 v0 / (7 mu g) with v = 5/7 v0
    let r = 1e-3;
    let e_c = 7e8;
    let rho = 2650.0;
    let mu = 0.3;
    let g = 9.81;
    let v0 = 0.05;
    let (m, _) = sphere_mass_inertia(r, rho);
    let kp = 4.0 * r * e_c;
    let kw = 1e6;
    let kn = kp * kw / (kp + kw);
    let u_eq = m * g / kn;
    let mut p = ParticleInit::new(DVec3::new(0.1, 0.05, r - u_eq), r);
    p.vel = DVec3::new(v0, 0.0, 0.0);
    let mut floor = WallInit::plane(DVec3::ZERO, -DVec3::Z, kw);
    floor.friction = mu;
    let dt = 2e-7;
    let cfg = SimConfig {
        material: Material::linear(e_c, 1.0, 0.5, rho, 0.0),
        gravity: DVec3::new(0.0, 0.0, -g),
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 10,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[p], &[floor], cfg).unwrap();
    let t_roll = 2.0 * v0 / (7.0 * mu * g);
    let mut t = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    let mut t_found = None;
    while t < 2.0 * t_roll {
        sim.step(10).unwrap();
        t += 10.0 * dt;
        let s = &sim.particles().unwrap()[0];
        let slip = s.vel.x - s.spin.y * r; // contact-point velocity relative to the floor
        if let Some((t0, s0)) = prev {
            if s0 > 0.0 && slip <= 0.0 && t_found.is_none() {
                t_found = Some(t0 + (t - t0) * s0 / (s0 - slip));
            }
        }
        prev = Some((t, slip));
    }
    let s = &sim.particles().unwrap()[0];
    let t_found = t_found.expect("the sphere never stopped slipping");
    eprintln!(
        "rolling from t = {t_found:.6e} s (closed form {t_roll:.6e}), v = {:.6} (5/7 v0 = {:.6})",
        s.vel.x,
        v0 * 5.0 / 7.0
    );
    assert!(rel(t_found, t_roll) < 0.02, "t_roll {t_found} vs {t_roll}");
    assert!(rel(s.vel.x, v0 * 5.0 / 7.0) < 0.02, "v {} vs {}", s.vel.x, v0 * 5.0 / 7.0);
    assert!(rel(s.spin.y * r, v0 * 5.0 / 7.0) < 0.02, "rolling without slip");
}
