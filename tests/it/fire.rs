//! FIRE minimisation (shaders/fire.wgsl) against its CPU f64 twin on a random jammed packing with
//! random velocities, through downhill steps and its first uphill reset; and as a minimiser: a
//! jammed frictionless packing in fixed walls comes to rest at its energy minimum.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;

fn setup(n: usize, seed: u64, overlap: f64) -> Simulation {
    let (mut ps, side) = dense_cube(n, 0.4e-3, 1.3e-3, 0.58, seed);
    let mut rng = Pcg32::new(seed + 1);
    for p in ps.iter_mut() {
        p.radius *= 1.0 + overlap;
        p.pos += DVec3::splat(0.1);
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.05;
    }
    let lo = DVec3::splat(0.1);
    let walls = box_walls(lo, lo + DVec3::splat(side), 1e7);
    let cfg = SimConfig {
        material: quartz(0.0),
        time_step: TimeStep::Auto { safety: 0.8, max: 1e-3 },
        steps_per_submit: 50,
        ..Default::default()
    };
    Simulation::new(gpu(), &ps, &walls, cfg).unwrap()
}

fn storage_particles(sim: &Simulation) -> Vec<spall::engine::ParticleState> {
    let ps = sim.particles().unwrap();
    sim.storage_order().iter().map(|&u| ps[u as usize].clone()).collect()
}

#[test]
fn fire_matches_its_cpu_twin() {
    // the first step that goes uphill after the start (a jammed packing overshoots its minimum)
    let fresh = || {
        let mut sim = setup(1000, 11, 0.05);
        sim.set_minimiser(true).unwrap();
        sim
    };
    let mut probe = fresh();
    let mut first_uphill = None;
    for step in 1..=3000 {
        probe.step(1).unwrap();
        if step > 1 && probe.ctrl().unwrap().fire_count == 0 {
            first_uphill = Some(step);
            break;
        }
    }
    let first_uphill = first_uphill.expect("FIRE went uphill within 3,000 steps");
    let mut sim = fresh();
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    let start: Vec<DVec3> = twin.particles.iter().map(|p| p.pos).collect();
    assert_eq!(twin.params.minimise, 1);
    // from a fresh start (α = α_start) through downhill steps and the first uphill reset
    let mut uphill = 0;
    let mut downhill = 0;
    let mut worst_v: f64 = 0.0;
    let mut worst_x: f64 = 0.0;
    let c0 = sim.ctrl().unwrap();
    assert_eq!((c0.fire_alpha, c0.fire_count), (0.1, 0), "a fresh FIRE start");
    for step in 0..first_uphill + 30 {
        sim.step(1).unwrap();
        // one step per submission: each is a sums step on the GPU (Δt follows the contacts)
        twin.step_with(true);
        let c = sim.ctrl().unwrap();
        assert_eq!(c.fire_count, twin.fire.count, "step {step}: FIRE count");
        assert!(
            rel(c.fire_alpha as f64, twin.fire.alpha) < 1e-5,
            "step {step}: α {} vs {}",
            c.fire_alpha,
            twin.fire.alpha
        );
        if twin.fire.count == 0 {
            uphill += 1;
        } else {
            downhill += 1;
            assert!(
                rel(c.fire_mix as f64, twin.fire.mix) < 1e-4,
                "step {step}: |v|/|F| {} vs {}",
                c.fire_mix,
                twin.fire.mix
            );
        }
        let ps = storage_particles(&sim);
        let vmax = twin.particles.iter().map(|p| p.vel.length()).fold(0.0, f64::max);
        for (g, t) in ps.iter().zip(&twin.particles) {
            worst_v = worst_v.max((g.vel - t.vel).length() / vmax.max(1e-30));
            worst_x = worst_x.max((g.pos - t.pos).length());
        }
    }
    let moved = twin
        .particles
        .iter()
        .zip(&start)
        .map(|(p, s)| (p.pos - s).length())
        .fold(0.0, f64::max);
    eprintln!(
        "FIRE twin: {downhill} steps downhill, {uphill} uphill (first at step {first_uphill}); |dv|/vmax {worst_v:e}, |dx| {worst_x:e} m of {moved:e} m moved"
    );
    assert!(
        uphill >= 2 && downhill >= 50,
        "both branches exercised: {downhill} down, {uphill} up"
    );
    assert!(worst_v < 1e-3, "velocities differ by {worst_v:e} of the largest");
    // f32 forces against f64 over ~300 steps of large motion (measured: 5e-9 m of 1.5e-3 m moved)
    assert!(worst_x < 2e-5 * moved, "positions differ by {worst_x:e} m of {moved:e} m moved");
}

fn ratio(sim: &Simulation) -> f64 {
    spall::generate::unbalanced_ratio(sim).unwrap()
}

#[test]
fn fire_brings_a_jammed_packing_to_its_minimum() {
    // a frictionless packing jammed by 5% overlaps, in fixed walls
    let steps = 8000;
    let mut runs = Vec::new();
    for minimise in [false, true] {
        let mut sim = setup(1000, 11, 0.05);
        sim.set_minimiser(minimise).unwrap();
        sim.step(1).unwrap();
        let e0 = sim.energy().unwrap().1;
        let r0 = ratio(&sim);
        sim.step(steps).unwrap();
        let (k, e) = sim.energy().unwrap();
        let r = ratio(&sim);
        eprintln!("minimise {minimise}: ratio {r0:.3e} -> {r:.3e}, strain energy {e0:.4e} -> {e:.4e} J, kinetic {k:.3e} J");
        assert!(e < 0.5 * e0, "the strain energy fell: {e0} -> {e}");
        runs.push((r, k, e));
    }
    let (fire, k, e) = runs[1];
    let damped = runs[0].0;
    // measured (lavapipe): FIRE at the f32 floor, 1.2e-7, from step 7,500 on, with 2e-9 J of
    // kinetic energy. Local damping gets there too on this well-jammed packing (ratio 5e-6 after
    // 8,000 steps; 2e-4 to 1e-2 between 5,000 and 10,000 when stepped 500 at a time), but not on
    // packings near jamming, where generation needs FIRE (src/generate.rs).
    // so the threshold sits below what damping reaches: 1e-6, 8x FIRE's measured floor and 5x
    // below damping's 5e-6; and FIRE must beat damping on the same packing by 5x (measured 40x)
    assert!(fire <= 1e-6, "FIRE reached its minimum: ratio {fire:e} after {steps} steps");
    assert!(fire < 0.2 * damped, "FIRE {fire:e} against local damping {damped:e}");
    assert!(k <= 1e-9 * e, "FIRE at rest: kinetic {k:e} J against {e:e} J strained");
}
