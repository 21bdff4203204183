//! GPU kernels against the CPU f64 twin on a random dense packing with many contacts, some of
//! them sliding: neighbour lists exactly, forces/moments within 1e-5 relative after one step,
//! trajectories close after 100 steps.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;

fn packing(n: usize, seed: u64) -> (Vec<ParticleInit>, f64) {
    let (mut ps, side) = dense_cube(n, 0.4e-3, 1.3e-3, 0.58, seed);
    let mut rng = Pcg32::new(seed + 1);
    for p in ps.iter_mut() {
        p.radius *= 1.003; // overlaps of ~0.3%: many contacts
        p.pos += DVec3::splat(0.1); // away from the origin, where f32 is coarse
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.05;
        p.spin = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 50.0;
    }
    (ps, side)
}

fn setup() -> Simulation {
    let (ps, side) = packing(2500, 7);
    let lo = DVec3::splat(0.1);
    let walls = box_walls(lo, lo + DVec3::splat(side), 1e7);
    let cfg = SimConfig {
        material: quartz(0.3),
        time_step: TimeStep::Fixed(2e-8),
        steps_per_submit: 50,
        ..Default::default()
    };
    Simulation::new(gpu(), &ps, &walls, cfg).unwrap()
}

#[test]
fn gpu_matches_cpu_twin() {
    let mut sim = setup();
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    sim.step(1).unwrap();
    twin.step();

    // integer kernels: identical lists
    let (start, entries) = sim.neighbor_lists().unwrap();
    let ids: Vec<u32> = entries.iter().map(|e| e.id).collect();
    assert_eq!(start, twin.lists.start, "neighbour offsets");
    assert_eq!(ids, twin.lists.id, "neighbour ids");

    // the twin works in the GPU's storage order
    let f = sim.forces_storage().unwrap();
    let contacts: usize = twin.lists.shear.iter().filter(|s| s.length() > 0.0).count() / 2;
    let sliding: u32 = twin.forces.iter().map(|c| c.sliding).sum();
    assert!(contacts > 2500, "many contacts: {contacts}");
    assert!(sliding > 20, "some sliding contacts: {sliding}");
    let mut worst_f: f64 = 0.0;
    let mut worst_m: f64 = 0.0;
    for (g, c) in f.iter().zip(&twin.forces) {
        if c.force_scale == 0.0 {
            assert_eq!(g.force, DVec3::ZERO);
            continue;
        }
        worst_f = worst_f.max((g.force - c.force).length() / c.force_scale);
        let mscale = c.force_scale * 1.3e-3;
        worst_m = worst_m.max((g.moment - c.moment).length() / mscale);
    }
    assert!(worst_f < 1e-5, "force relative error {worst_f:e}");
    assert!(worst_m < 1e-5, "moment relative error {worst_m:e}");

    // wall sums
    let ws = sim.walls().unwrap();
    // the packing touches its walls: a twin that lost the wall contacts (stiffness 0) fails
    assert!(
        twin.wall_sums.iter().filter(|c| c[3] > 0.0).count() >= 2,
        "walls in contact: {:?}",
        twin.wall_sums
    );
    for (g, c) in ws.iter().zip(&twin.wall_sums) {
        let scale = (c[0].abs() + c[1].abs() + c[2].abs()).max(1e-9);
        assert!((g.force - DVec3::new(c[0], c[1], c[2])).length() / scale < 1e-5);
        // both zero (a wall no particle touches) or equal within f32 summation
        assert!(
            (g.stiffness == 0.0 && c[3] == 0.0) || rel(g.stiffness, c[3]) < 1e-5,
            "wall stiffness {} on the GPU, {} in the twin",
            g.stiffness,
            c[3]
        );
    }

    // 100 steps: trajectories stay close
    sim.step(99).unwrap();
    for _ in 0..99 {
        twin.step();
    }
    let ps_user = sim.particles().unwrap();
    let ps: Vec<_> = sim.storage_order().iter().map(|&u| ps_user[u as usize].clone()).collect();
    let mut worst_x: f64 = 0.0;
    let mut worst_v: f64 = 0.0;
    let mut vmax: f64 = 0.0;
    for (g, c) in ps.iter().zip(&twin.particles) {
        worst_x = worst_x.max((g.pos - c.pos).length());
        worst_v = worst_v.max((g.vel - c.vel).length());
        vmax = vmax.max(c.vel.length());
    }
    eprintln!("after 100 steps: |dx| max {worst_x:e} m, |dv| max {worst_v:e} m/s of {vmax:e}");
    // 100 steps of a stiff packing moved particles by ~1e-5 m; f32 forces keep them within
    // 2e-9 m of the f64 twin
    assert!(worst_x < 2e-9, "positions differ by {worst_x:e} m");
    assert!(worst_v < 1e-4 * vmax, "velocities differ by {worst_v:e} m/s");
}

/// 5,000 pairs of touching spheres scattered through a 0.4 m box: a grid of 80,000 cells (8 per
/// particle, the most the grid takes), whose scan takes the path for more than 65,536 entries
/// (each thread of the block-offset pass sums several blocks).
fn scattered_pairs() -> Vec<ParticleInit> {
    let mut rng = Pcg32::new(31);
    let mut ps = Vec::new();
    for _ in 0..5000 {
        let c = DVec3::new(rng.range(0.1, 0.5), rng.range(0.1, 0.5), rng.range(0.1, 0.5));
        let d = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize();
        for s in [-1.0, 1.0] {
            let mut p = ParticleInit::new(c + s * 0.99e-3 * d, 1e-3);
            p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.5;
            ps.push(p);
        }
    }
    ps
}

#[test]
fn a_grid_of_many_cells_and_a_two_dimensional_dispatch_give_the_same_lists_and_run() {
    let ps = scattered_pairs();
    let cfg = SimConfig {
        material: quartz(0.3),
        time_step: TimeStep::Fixed(2e-8),
        steps_per_submit: 50,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &[], cfg.clone()).unwrap();
    let n_cells: u32 = sim.grid().0.iter().product();
    assert!(n_cells > 65_536, "{n_cells} cells");
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    sim.step(1).unwrap();
    twin.step();
    let (start, entries) = sim.neighbor_lists().unwrap();
    assert_eq!(start, twin.lists.start, "neighbour offsets over {n_cells} cells");
    assert_eq!(entries.iter().map(|e| e.id).collect::<Vec<_>>(), twin.lists.id, "neighbour ids");
    assert!(assert_lists_complete(&sim) >= 5000, "every pair touches and is listed");

    // the same run with at most 64 workgroups per dimension: the particle kernels run as 64 x 3
    // and the cell kernels as 64 x 20 workgroups, the index taken from both dimensions
    let mut g = gpu();
    g.limits.max_compute_workgroups_per_dimension = 64;
    let mut two_d = Simulation::new(g, &ps, &[], cfg).unwrap();
    two_d.step(1).unwrap();
    sim.step(499).unwrap();
    two_d.step(499).unwrap();
    let (a, b) = (sim.particles().unwrap(), two_d.particles().unwrap());
    let bits = |p: &spall::engine::ParticleState| {
        (
            p.pos.to_array().map(f64::to_bits),
            p.vel.to_array().map(f64::to_bits),
            p.spin.to_array().map(f64::to_bits),
        )
    };
    assert!(
        a.iter().zip(&b).all(|(x, y)| bits(x) == bits(y)),
        "the 2-D dispatch changed the run"
    );
    assert_eq!(sim.contacts().unwrap(), two_d.contacts().unwrap());
    let moved = a.iter().zip(&ps).map(|(p, q)| (p.pos - q.pos).length()).fold(0.0, f64::max);
    assert!(moved > 1e-6, "the pairs moved apart: {moved}");
}

#[test]
fn grains_of_no_stiffness_touch_without_a_nan() {
    // two overlapping grains whose stiffness factors are 0 (a drilling ramp's end): the series
    // stiffness 0·0/(0+0) was NaN on the GPU and in the twin; now they exert no force, and a
    // grain of full stiffness beside one of none feels none either (k_a·0/(k_a+0) = 0)
    let r = 1e-3;
    let c = DVec3::splat(0.05);
    let ps = vec![
        ParticleInit::new(c, r),
        ParticleInit::new(c + DVec3::new(1.9 * r, 0.0, 0.0), r),
        ParticleInit::new(c + DVec3::new(3.8 * r, 0.0, 0.0), r),
    ];
    let cfg = SimConfig {
        material: quartz(0.3),
        time_step: TimeStep::Fixed(1e-8),
        steps_per_submit: 10,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &ps, &[], cfg).unwrap();
    sim.set_stiffness_factors(&[0, 1], 0.0).unwrap();
    sim.step(20).unwrap();
    for (k, p) in sim.particles().unwrap().iter().enumerate() {
        assert!(p.vel.is_finite() && p.pos.is_finite(), "particle {k}: {:?} {:?}", p.pos, p.vel);
        assert_eq!(p.vel, DVec3::ZERO, "particle {k} felt a force: {:?}", p.vel);
    }
    assert_eq!(spall::cpu::laws::linear::series(0.0, 0.0), 0.0);
    assert_eq!(spall::cpu::laws::linear::series(2.0, 0.0), 0.0);
    assert_eq!(spall::cpu::laws::linear::series(2.0, 2.0), 1.0);
    // and the factor is range-checked
    assert!(sim.set_stiffness_factors(&[0], 1.5).is_err());
}
