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
    eprintln!(
        "contact duration {duration:.9e} s, closed form {t_contact:.9e} s: {:.3e} off",
        rel(duration, t_contact)
    );
    // the contact begins and ends at the first step after each crossing, so the duration is
    // the closed form's to within a step (measured 9.6e-4 short, 0.39 of one of the 400 steps)
    assert!(rel(duration, t_contact) < 2.5e-3, "duration {duration} vs {t_contact}");
    sim.step(10).unwrap();
    let p = sim.particles().unwrap();
    let e = (p[1].vel.x - p[0].vel.x) / (2.0 * v0);
    eprintln!("restitution {e:.9}");
    // undamped: elastic to 1e-6 (measured 1 + 9.8e-7)
    assert!((e - 1.0).abs() < 1e-4, "restitution {e}");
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

#[test]
fn a_contacts_shear_force_turns_with_a_rigidly_rotating_pair() {
    use std::f64::consts::FRAC_PI_2;
    // two spheres R 1 mm overlapping by 10 µm along x, each in a group of its own; B is first
    // slid 0.1 µm along y (a shear force of k_s · 0.1 µm, 1% of the normal force, well within
    // friction), then the pair turns rigidly by 90° about z in 1,000 steps: prescribed
    // velocities (the chord of each step's arc) and spins. The relative velocity at the
    // contact point is then zero, so the shear force may only turn with the pair (3.7), keeping
    // its magnitude: from -y it ends along +x
    let (r, u, dt) = (1e-3, 1e-5, 1e-7);
    let c = DVec3::new(0.1, 0.2, 0.3);
    let d = 2.0 * r - u;
    let mut a = ParticleInit::new(c - 0.5 * d * DVec3::X, r);
    a.group = 1;
    let mut b = ParticleInit::new(c + 0.5 * d * DVec3::X, r);
    b.group = 2;
    let cfg = SimConfig {
        material: Material::linear(7e9, 1.0, 1.0, 2650.0, 0.0),
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 1,
        groups: vec![
            GroupMotion::Free,
            GroupMotion::Driven(DVec3::ZERO),
            GroupMotion::Driven(DVec3::ZERO),
        ],
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    let v_slide = 0.01;
    sim.set_group_velocity(2, DVec3::new(0.0, v_slide, 0.0)).unwrap();
    sim.step(100).unwrap();
    sim.set_group_velocity(2, DVec3::ZERO).unwrap();
    sim.step(1).unwrap();
    let s0 = sim.contacts().unwrap()[0].shear;
    let ks = 0.5 * 4.0 * r * 7e9;
    eprintln!("shear after the slide: {s0:?} (k_s · 0.1 µm = {:.4e} N)", ks * 1e-7);
    assert!(rel(s0.length(), ks * 1e-7) < 1e-3 && s0.y < 0.0, "{s0:?}");

    let steps = 1000;
    let theta = FRAC_PI_2 / steps as f64;
    // each step moves along a chord of its arc, whose part along the tangent is sin θ of the arm:
    // the spin that matches it is sin θ / Δt (θ / Δt would leave a tangential slip of θ³/6 per
    // step, 1.3% of this shear force over the turn)
    let w = DVec3::new(0.0, 0.0, theta.sin() / dt);
    // positions as they now are (B moved 0.1 µm along y): turn about their midpoint
    let ps = sim.particles().unwrap();
    let mid = 0.5 * (ps[0].pos + ps[1].pos);
    let arm = [ps[0].pos - mid, ps[1].pos - mid];
    let rot = |k: u64, v: DVec3| glam::DQuat::from_rotation_z(theta * k as f64) * v;
    for k in 0..steps {
        for (g, a) in arm.iter().enumerate() {
            let v = (rot(k + 1, *a) - rot(k, *a)) / dt;
            sim.set_group_motion(g + 1, v, w).unwrap();
        }
        sim.step(1).unwrap();
    }
    let ps = sim.particles().unwrap();
    let n = (ps[1].pos - ps[0].pos).normalize();
    assert!((n - DVec3::Y).length() < 1e-4, "the pair turned by 90°: normal {n:?}");
    // the shear read back is the last step's, computed before its move: at (steps - 1) θ
    let s = sim.contacts().unwrap()[0].shear;
    let want = rot(steps - 1, s0);
    eprintln!("shear after the quarter turn: {s:?}, the turned initial one {want:?}");
    // measured 8e-4 of the magnitude: the prescribed velocities (16 m/s) are f32, 1e-6 m/s
    // apart, a slip of k_s · 1e-6 m/s · Δt per step, at most 1.4e-3 N (1e-3) over the turn;
    // allowed 3e-3. A law that did not turn the shear would leave it along the new normal,
    // projected out (an error of 1)
    assert!((s - want).length() < 3e-3 * s0.length(), "{s:?} against {want:?}");

    // friction lowered (set_friction) to 0.002: the next step slips the shear force down to
    // μ F_n = 0.002 · k_n u = 0.28 N
    sim.set_group_motion(1, DVec3::ZERO, DVec3::ZERO).unwrap();
    sim.set_group_motion(2, DVec3::ZERO, DVec3::ZERO).unwrap();
    sim.set_friction(0.002).unwrap();
    sim.step(1).unwrap();
    let c = sim.contacts().unwrap()[0];
    let f_n = ks * c.overlap;
    eprintln!(
        "after set_friction(0.002): |shear| {:.6e} N against μ F_n {:.6e} N",
        c.shear.length(),
        0.002 * f_n
    );
    assert!(rel(c.shear.length(), 0.002 * f_n) < 1e-4, "{}", c.shear.length());
    // along the turned shear, now at the full 90° (1e-5: f32 directions)
    assert!(c.shear.normalize().dot(rot(steps, s0).normalize()) > 1.0 - 1e-5);
}

#[test]
fn particles_far_beyond_the_grid_still_collide() {
    // the grid is sized for the start (here 2.5 mm of packing): particles that leave it are
    // binned into its edge cells. Two spheres fly out along x at 40 and 41 m/s and meet 20 mm
    // beyond the grid's last cell; undamped linear contacts between equal masses swap their
    // velocities (restitution 1), which they only do if the edge cells found the contact
    let r = 1e-3;
    let mut fast = ParticleInit::new(DVec3::new(0.0, 0.01, 0.01), r);
    fast.vel = DVec3::new(41.0, 0.0, 0.0);
    let mut slow = ParticleInit::new(DVec3::new(2.5e-3, 0.01, 0.01), r);
    slow.vel = DVec3::new(40.0, 0.0, 0.0);
    let cfg = SimConfig {
        material: Material::linear(7e9, 1.0, 0.0, 2650.0, 0.0),
        time_step: TimeStep::Fixed(1e-7),
        steps_per_submit: 100,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[fast, slow], &[], cfg).unwrap();
    let (dims, cell) = sim.grid();
    let edge = sim.params().grid_origin[0] as f64 + dims[0] as f64 * cell;
    sim.step(6000).unwrap();
    let ps = sim.particles().unwrap();
    let (v0, v1) = (ps[0].vel.x, ps[1].vel.x);
    eprintln!(
        "grid ends at x = {edge:.4} m; after: x = {:.4}, {:.4} m, v = {v0:.6}, {v1:.6} m/s",
        ps[0].pos.x, ps[1].pos.x
    );
    // they met at about x = 2.5 mm + 40 m/s · 0.5 mm / (1 m/s) = 22.5 mm
    assert!(ps[0].pos.x > edge + 0.015, "the collision was beyond the grid");
    // the contact lasts ~20 steps, its start and end between steps: measured 1.1e-3 m/s off a
    // full swap (0.1% of the 1 m/s closing speed), allowed 3e-3; a missed contact is 1 m/s off
    assert!(
        (v0 - 40.0).abs() < 3e-3 && (v1 - 41.0).abs() < 3e-3,
        "velocities swapped: {v0}, {v1}"
    );
}
