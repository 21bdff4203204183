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

#[test]
fn the_critical_step_is_refreshed_every_steps_per_submit_steps_when_rebuilds_cut_submissions() {
    // a loose packing between walls that move in slowly, with a skin so small that the walls
    // call for a neighbour rebuild every few steps: every submission of a long `step` call is
    // cut short by a rebuild halt before its last (sums) step. The contact modulus is then
    // raised 4x, which halves the critical step of these free particles (one rigid contact each,
    // SPEC §7); the next time step must follow within steps_per_submit steps, not at the end of
    // the call.
    let (ps, side) = spall::pack::dense_cube(300, 0.4e-3, 1.3e-3, 0.45, 3);
    let e_c = 7e9;
    let mat = Material::linear(e_c, 2.5, 0.5, 2650.0, 0.7);
    let kw = mat.contact.particle_normal_stiffness(1.3e-3);
    let mut walls = box_walls(DVec3::ZERO, DVec3::splat(side), kw);
    for (k, w) in walls.iter_mut().enumerate() {
        let axis = [DVec3::X, DVec3::Y, DVec3::Z][k / 2];
        w.velocity = axis * if k % 2 == 0 { 0.02 } else { -0.02 };
    }
    let spb = 40u64;
    let cfg = SimConfig {
        material: mat,
        time_step: TimeStep::Auto { safety: 0.5, max: 1.0 },
        steps_per_submit: spb as u32,
        skin: Some(2e-8),
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &walls, cfg).unwrap();
    sim.step(5 * spb).unwrap();
    let d0 = sim.next_dt();
    sim.set_contact_modulus(4.0 * e_c).unwrap();
    let (t0, rb0) = (sim.time().unwrap(), sim.ctrl().unwrap().rebuilds);
    sim.step(3 * spb).unwrap();
    let elapsed = sim.time().unwrap() - t0;
    let rebuilds = sim.ctrl().unwrap().rebuilds - rb0;
    eprintln!(
        "dt before {d0:.4e} s, after {:.4e} s; {rebuilds} rebuilds in {} steps; elapsed {:.3} steps of the old dt",
        sim.next_dt(),
        3 * spb,
        elapsed / d0
    );
    assert!(
        rebuilds as u64 >= 3 * spb / 10,
        "the skin should force a rebuild every few steps ({rebuilds})"
    );
    // the refresh at step 6 spb sets dt/2 for the last 2 spb steps: spb d0 + 2 spb d0/2 = 2 spb d0
    // (3 spb d0 if no step of the call refreshed it before the last)
    assert!(
        rel(sim.next_dt(), 0.5 * d0) < 0.05,
        "dt {} after the modulus x4, before {d0}",
        sim.next_dt()
    );
    assert!(
        elapsed < 2.1 * spb as f64 * d0,
        "the new dt came late: {:.3} spb of the old dt",
        elapsed / (spb as f64 * d0)
    );
    assert!(
        elapsed > 1.9 * spb as f64 * d0,
        "{:.3} spb of the old dt",
        elapsed / (spb as f64 * d0)
    );
}
