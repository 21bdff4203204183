//! Local damping and the critical time step against closed forms.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::Simulation;

#[test]
fn local_damping_scales_a_constant_force_by_one_minus_alpha() {
    // a free sphere under gravity: F and v have the same sign, so the damped force is F (1 - alpha)
    let alpha = 0.7;
    let g = -9.81;
    let dt = 1e-5;
    let p = ParticleInit::new(DVec3::new(0.1, 0.2, 0.3), 1e-3);
    let cfg = SimConfig {
        material: Material {
            damping: alpha,
            ..Default::default()
        },
        gravity: DVec3::new(0.0, 0.0, g),
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 100,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[p], &[], cfg).unwrap();
    let steps = 1000;
    sim.step(steps).unwrap();
    let v = sim.particles().unwrap()[0].vel.z;
    // the first step starts from v = 0, where sign(v) = 0: undamped
    let expect = g * dt + g * (1.0 - alpha) * dt * (steps - 1) as f64;
    assert!(rel(v, expect) < 1e-5, "v {v} vs {expect}");
}

#[test]
fn automatic_time_step_is_safety_times_the_critical_step() {
    // two equal spheres in contact: per particle k_t = Kn + Ks, k_r = Ks l^2 (l = R - U/2)
    let r = 1e-3;
    let e_c = 7e9;
    let ratio = 2.5;
    let safety = 0.8;
    let u = 2e-6;
    let a = ParticleInit::new(DVec3::new(0.1, 0.0, 0.0), r);
    let b = ParticleInit::new(DVec3::new(0.1 + 2.0 * r - u, 0.0, 0.0), r);
    let cfg = SimConfig {
        material: Material::linear(e_c, ratio, 0.5, 2650.0, 0.7),
        time_step: TimeStep::Auto { safety, max: 1.0 },
        steps_per_submit: 1,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    sim.step(1).unwrap();
    let c = sim.ctrl().unwrap();
    let r32 = (r as f32) as f64;
    let (m, i) = sphere_mass_inertia(r32, 2650.0);
    let kn = 4.0 * r32 * e_c / 2.0;
    let ks = kn / ratio;
    let l = r32 - u / 2.0;
    let crit = (m / (kn + ks)).sqrt().min((i / (ks * l * l)).sqrt());
    eprintln!("critical step {:.6e} (closed form {crit:.6e}), next dt {:.6e}", c.dt_crit, c.dt);
    assert!(rel(c.dt_crit as f64, crit) < 1e-4, "critical {} vs {crit}", c.dt_crit);
    assert!(rel(c.dt as f64, safety * crit) < 1e-4, "dt {} vs {}", c.dt, safety * crit);
}
