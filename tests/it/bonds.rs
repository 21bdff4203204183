//! Parallel bonds (SPEC §5) against beam theory: a bonded pair pulled, sheared, bent and twisted
//! until it breaks, and rigid-body motion of a pair and of a cluster (objectivity).

use crate::common::*;
use glam::DVec3;
use spall::engine::layout::*;
use spall::engine::EventKind;
use spall::model::*;
use spall::Simulation;
use std::f64::consts::PI;

const RA: f64 = 1e-3;
const RB: f64 = 1.2e-3;
const ALPHA: f64 = 0.8;
const E_PB: f64 = 20e9;
const BOND_RATIO: f64 = 0.5; // k̄n/k̄s: k̄s = 2 k̄n
const SN: f64 = 400e6;
const SS: f64 = 900e6;
const DT: f64 = 1e-7;
const U0: f64 = 1e-6;

fn material() -> Material {
    Material {
        bond: Some(ParallelBond {
            modulus: E_PB,
            stiffness_ratio: BOND_RATIO,
            normal_strength: SN,
            shear_strength: SS,
            ..ParallelBond::default()
        }),
        ..Material::linear(7e9, 1.0, 0.5, 2650.0, 0.0)
    }
}

/// Bond geometry: R̄, A, I, J, k̄n, k̄s.
fn geometry() -> (f64, f64, f64, f64, f64, f64) {
    let r = ALPHA * RA.min(RB);
    let kn = E_PB / (RA + RB);
    (r, PI * r * r, PI * r.powi(4) / 4.0, PI * r.powi(4) / 2.0, kn, kn / BOND_RATIO)
}

/// An oblique bond direction and a tangent to it.
fn axes() -> (DVec3, DVec3) {
    (DVec3::new(1.0, 2.0, 2.0) / 3.0, DVec3::new(2.0, -1.0, 0.0) / 5f64.sqrt())
}

/// A fixed particle A and a particle B driven with velocity `v` and spin `w`, overlapping by U0,
/// bonded with α = ALPHA; A sits 0.1-0.3 m from the origin (fixed-point positions).
fn pair(v: DVec3, w: DVec3) -> Simulation {
    let (n, _) = axes();
    let xa = DVec3::new(0.1, 0.2, 0.3);
    let mut a = ParticleInit::new(xa, RA);
    a.group = 1;
    let mut b = ParticleInit::new(xa + (RA + RB - U0) * n, RB);
    b.group = 2;
    let cfg = SimConfig {
        material: material(),
        time_step: TimeStep::Fixed(DT),
        steps_per_submit: 100,
        groups: vec![GroupMotion::Free, GroupMotion::Driven(DVec3::ZERO), GroupMotion::DrivenSpin(v, w)],
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    sim.install_bonds(&[BondInit { i: 0, j: 1, alpha: ALPHA }]).unwrap();
    sim
}

/// Steps until the bond breaks (at most `limit` steps); returns the bond at its break.
fn run_to_break(sim: &mut Simulation, limit: u64) -> spall::engine::BondState {
    while sim.steps_done() < limit {
        sim.step(50).unwrap();
        let b = sim.bonds().unwrap()[0];
        if b.state != BOND_INTACT {
            return b;
        }
    }
    panic!("the bond did not break within {limit} steps");
}

fn f32x(x: f64) -> f64 {
    x as f32 as f64
}

#[test]
fn pulled_pair_has_slope_kn_a_and_breaks_in_tension_at_sn_a() {
    let (_, area, _, _, kn, _) = geometry();
    let (n, _) = axes();
    // break after ~4000 steps
    let rate = SN / kn / 4000.0;
    let v = rate / DT;
    let mut sim = pair(v * n, DVec3::ZERO);
    // slope between steps 1000 and 3000 (the contact opened after ~100 steps)
    sim.step(1000).unwrap();
    let f1 = sim.forces().unwrap()[1].force.dot(n);
    sim.step(2000).unwrap();
    let f2 = sim.forces().unwrap()[1].force.dot(n);
    // the driven velocity travels in f32: the displacement per step is v32 * dt32 per component
    let vn = DVec3::new(f32x(v * n.x), f32x(v * n.y), f32x(v * n.z)).dot(n);
    let dx = vn * f32x(DT) * 2000.0;
    let slope = -(f2 - f1) / dx;
    eprintln!("pull: slope {slope:.6e} vs kn A {:.6e} ({:.2e})", kn * area, rel(slope, kn * area));
    assert!(rel(slope, kn * area) < 0.005, "slope {slope} vs {}", kn * area);
    assert!(sim.contacts().unwrap().is_empty(), "the contact opened");
    let b = run_to_break(&mut sim, 6000);
    assert_eq!(b.state, BOND_TENSION);
    let ev = sim.events();
    assert_eq!(ev.len(), 1, "one break logged: {ev:?}");
    assert_eq!(ev[0].kind, EventKind::Tension);
    assert_eq!((ev[0].particles, ev[0].id), ((0, 1), 0));
    let force = -b.normal_force;
    eprintln!(
        "pull: broke at step {} with F = {force:.4} N vs Sn A = {:.4} N; σ = {:.5e} (logged {:.5e})",
        ev[0].step,
        SN * area,
        force / area,
        ev[0].stress
    );
    assert!(rel(force, SN * area) < 0.005);
    assert!(ev[0].stress >= SN * (1.0 - 1e-6) && rel(ev[0].stress, SN) < 0.005);
    // the displacement at the break: stretch = F / (k̄n A)
    let stretch = vn * f32x(DT) * ev[0].step as f64;
    assert!(rel(stretch, SN / kn) < 0.005, "stretch at break {stretch} vs {}", SN / kn);
    // the location is the contact point
    let xc = DVec3::new(0.1, 0.2, 0.3) + (RA + 0.5 * stretch - 0.5 * U0) * n;
    assert!((ev[0].pos - xc).length() < 1e-6, "break at {:?} vs {xc:?}", ev[0].pos);
    // a broken bond carries nothing
    sim.step(2).unwrap();
    assert!(sim.forces().unwrap()[1].force.length() == 0.0);
    assert_eq!(sim.events().len(), 1, "logged once");
}

#[test]
fn sheared_pair_breaks_in_shear_at_ss_a() {
    let (_, area, _, _, _, ks) = geometry();
    let (_, t) = axes();
    let rate = SS / ks / 4000.0;
    let mut sim = pair(rate / DT * t, DVec3::ZERO);
    let b = run_to_break(&mut sim, 6000);
    let ev = sim.events()[0];
    let fs = b.shear_force.length();
    let disp = rate * ev.step as f64;
    eprintln!(
        "shear: broke at step {} with |Fs| = {fs:.4} N vs Ss A = {:.4} N; displacement {disp:.5e} vs Ss/ks {:.5e}; σ {:.3e}",
        ev.step,
        SS * area,
        SS / ks,
        ev.other
    );
    assert_eq!(b.state, BOND_SHEAR);
    assert_eq!(ev.kind, EventKind::Shear);
    assert!(rel(fs, SS * area) < 0.01);
    assert!(rel(disp, SS / ks) < 0.01);
    assert!(b.twisting_moment.abs() < 1e-6 * SS * area * RA);
}

#[test]
fn bent_pair_breaks_in_tension_at_sn_i_over_r() {
    let (r, _, inertia, _, kn, _) = geometry();
    let (n, t) = axes();
    // relative rotation about the tangent t, about the contact point: no relative translation
    let theta = SN / (kn * r);
    let w = theta / 4000.0 / DT;
    let v = (w * t).cross((RB - 0.5 * U0) * n);
    let mut sim = pair(v, w * t);
    // B turns about the current contact point (its material there stays at rest: the centre
    // distance and the contact point's velocity stay zero), so the velocity follows the rotation
    let xa = DVec3::new(0.1, 0.2, 0.3);
    let b = loop {
        let xb = sim.particles().unwrap()[1].pos;
        let d = xb - xa;
        let gap = d.length() - RA - RB;
        let xc = xa + (RA + 0.5 * gap) * d.normalize();
        sim.set_group_motion(2, (w * t).cross(xb - xc), w * t).unwrap();
        sim.step(20).unwrap();
        let b = sim.bonds().unwrap()[0];
        if b.state != BOND_INTACT {
            break b;
        }
        assert!(sim.steps_done() < 6000, "the bond did not break");
    };
    let ev = sim.events()[0];
    let m = b.bending_moment.length();
    let angle = f32x(w) * f32x(DT) * ev.step as f64;
    eprintln!(
        "bend: broke at step {} with |Ms| = {m:.6e} vs Sn I/R̄ = {:.6e}; angle {angle:.5e} vs {theta:.5e}; |Fs| {:.3e}",
        ev.step,
        SN * inertia / r,
        b.shear_force.length()
    );
    assert_eq!(b.state, BOND_TENSION);
    assert_eq!(ev.kind, EventKind::Tension);
    assert!(rel(m, SN * inertia / r) < 0.01);
    assert!(rel(angle, theta) < 0.01);
    assert!(b.shear_force.length() < 1e-3 * SS * PI * r * r, "pure rotation: no shear force");
}

#[test]
fn twisted_pair_breaks_in_shear_at_ss_j_over_r() {
    let (r, _, _, polar, _, ks) = geometry();
    let (n, _) = axes();
    let theta = SS / (ks * r);
    let w = theta / 4000.0 / DT;
    let mut sim = pair(DVec3::ZERO, w * n);
    let b = run_to_break(&mut sim, 6000);
    let ev = sim.events()[0];
    let m = b.twisting_moment.abs();
    let w32 = DVec3::new(f32x(w * n.x), f32x(w * n.y), f32x(w * n.z)).dot(n);
    let angle = w32 * f32x(DT) * ev.step as f64;
    eprintln!(
        "twist: broke at step {} with |Mn| = {m:.6e} vs Ss J/R̄ = {:.6e}; angle {angle:.5e} vs {theta:.5e}",
        ev.step,
        SS * polar / r
    );
    assert_eq!(b.state, BOND_SHEAR);
    assert_eq!(ev.kind, EventKind::Shear);
    assert!(rel(m, SS * polar / r) < 0.01);
    assert!(rel(angle, theta) < 0.01);
    assert!(b.bending_moment.length() < 1e-4 * m);
}

/// Runs a free bonded set in rigid motion (translation + spin) for 10^4 steps and returns the
/// largest bond force and moment seen, relative to Sn A and Sn I / R̄.
fn rigid_motion(ps: &mut [ParticleInit], bonds: &[BondInit], omega: DVec3, vel: DVec3) -> (f64, f64, f64) {
    let c = ps.iter().map(|p| p.pos).sum::<DVec3>() / ps.len() as f64;
    for p in ps.iter_mut() {
        p.vel = vel + omega.cross(p.pos - c);
        p.spin = omega;
    }
    let cfg = SimConfig {
        material: material(),
        time_step: TimeStep::Fixed(DT),
        steps_per_submit: 500,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), ps, &[], cfg).unwrap();
    sim.install_bonds(bonds).unwrap();
    let (mut fmax, mut mmax) = (0.0f64, 0.0f64);
    let r = ALPHA * RA;
    let (area, inertia) = (PI * r * r, PI * r.powi(4) / 4.0);
    for _ in 0..20 {
        sim.step(500).unwrap();
        for b in sim.bonds().unwrap() {
            assert_eq!(b.state, BOND_INTACT);
            fmax = fmax.max(b.normal_force.abs()).max(b.shear_force.length());
            mmax = mmax.max(b.twisting_moment.abs()).max(b.bending_moment.length());
        }
    }
    let turned = omega.length() * DT * 1e4;
    (fmax / (SN * area), mmax / (SN * inertia / r), turned)
}

#[test]
fn rigid_motion_of_a_bonded_pair_loads_no_bond() {
    let xa = DVec3::new(0.1, 0.2, 0.3);
    let (n, _) = axes();
    // 1e-9 m apart: the bond carries everything, there is no contact
    let mut ps = vec![ParticleInit::new(xa, RA), ParticleInit::new(xa + (2.0 * RA + 1e-9) * n, RA)];
    let bonds = [BondInit { i: 0, j: 1, alpha: ALPHA }];
    let (f, m, turned) = rigid_motion(&mut ps, &bonds, DVec3::new(300.0, -200.0, 400.0), DVec3::new(1.0, -0.5, 0.3));
    // the centripetal force m ω² r is 1e-5 of Sn A here; a shear increment that missed the rigid
    // rotation would reach Sn A within ~100 steps
    eprintln!("rigid pair: turned {turned:.2} rad; max force {f:.2e} Sn A, max moment {m:.2e} Sn I/R̄");
    assert!(turned > 0.5);
    assert!(f < 1e-4 && m < 1e-4, "force {f:.3e}, moment {m:.3e}");
}

#[test]
fn rigid_motion_of_a_bonded_cluster_loads_no_bond() {
    // 4 x 4 x 4 simple cubic cluster, every neighbour pair bonded
    let mut ps = Vec::new();
    let s = 2.0 * RA + 1e-9;
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                ps.push(ParticleInit::new(
                    DVec3::new(0.05, 0.07, 0.09) + s * DVec3::new(i as f64, j as f64, k as f64),
                    RA,
                ));
            }
        }
    }
    let pos: Vec<DVec3> = ps.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = ps.iter().map(|p| p.radius).collect();
    let pairs = spall::rock::contact_pairs(&pos, &rad, 1e-8);
    assert_eq!(pairs.len(), 144);
    let bonds: Vec<BondInit> = pairs.iter().map(|&(i, j)| BondInit { i, j, alpha: ALPHA }).collect();
    let (f, m, turned) = rigid_motion(&mut ps, &bonds, DVec3::new(150.0, 200.0, -100.0), DVec3::new(-0.7, 0.4, 1.1));
    eprintln!("rigid cluster of 64: turned {turned:.2} rad; max force {f:.2e} Sn A, max moment {m:.2e} Sn I/R̄");
    assert!(turned > 0.25);
    assert!(f < 1e-4 && m < 1e-4, "force {f:.3e}, moment {m:.3e}");
}

#[test]
fn the_event_log_holds_every_break_and_crush_when_all_happen_at_once() {
    // the log's capacity is one event per bond and per particle (each breaks or crushes once):
    // a block whose every bond breaks and every grain crushes in the first step fills it exactly
    // a simple cubic lattice of 8 x 8 x 6 spheres overlapping their neighbours by 5% of R: every
    // grain in contact
    let r = 1e-3;
    let mut ps = Vec::new();
    let mut rng = spall::pack::Pcg32::new(4);
    for k in 0..8 * 8 * 6 {
        let at = DVec3::new((k % 8) as f64, ((k / 8) % 8) as f64, (k / 64) as f64);
        let mut p = ParticleInit::new(DVec3::splat(0.05) + at * 1.95 * r, r);
        // random velocities: every bond is stretched, sheared or bent at once
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        ps.push(p);
    }
    let base = Material::castlegate();
    let mat = Material {
        bond: Some(ParallelBond {
            gap: 5e-5,
            bonded_fraction: 1.0,
            ..base.bond.unwrap()
        }),
        crushing: Some(Crushing {
            strength: 1.0,
            ..base.crushing.unwrap()
        }),
        ..base
    };
    let pos: Vec<DVec3> = ps.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = ps.iter().map(|p| p.radius).collect();
    let bonds = spall::rock::bonds_for(&mat, &pos, &rad, 3);
    let cfg = SimConfig {
        material: mat,
        time_step: TimeStep::Fixed(1e-8),
        steps_per_submit: 10,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &[], cfg).unwrap();
    sim.install_bonds(&bonds).unwrap();
    sim.set_bond_strengths(1.0, 1.0).unwrap();
    let capacity = sim.params().event_capacity as usize;
    assert_eq!(capacity, ps.len() + bonds.len());
    sim.step(20).unwrap();
    let crushed = sim.particles().unwrap().iter().filter(|p| p.crushed).count();
    let broken = sim
        .bonds()
        .unwrap()
        .iter()
        .filter(|b| b.state != spall::engine::layout::BOND_INTACT)
        .count();
    let ev = sim.events();
    eprintln!(
        "{} events: {broken} of {} bonds broke, {crushed} of {} grains crushed (capacity {capacity})",
        ev.len(),
        bonds.len(),
        ps.len()
    );
    assert_eq!(
        (broken, crushed),
        (bonds.len(), ps.len()),
        "every bond broke and every grain crushed"
    );
    assert_eq!(ev.len(), capacity, "the log is full and lost nothing");
    let mut ids: Vec<(bool, u32)> = ev.iter().map(|e| (e.kind == spall::engine::EventKind::Crush, e.id)).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), capacity, "each bond and grain once");
    // and nothing more comes: stepping on adds no event
    sim.step(20).unwrap();
    assert_eq!(sim.events().len(), capacity);
}
