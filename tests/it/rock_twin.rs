//! The bond and crushing kernels against their CPU f64 twins on a bonded block of 2,500
//! particles, the twin started with the GPU at step 0 (its own lists and histories): lists after
//! 20 steps, forces and moments after 21, and the sets of broken bonds and crushed particles
//! after 70 steps in which hundreds of bonds break.

use crate::common::*;
use glam::DVec3;
use spall::engine::layout::*;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;
use std::f64::consts::PI;

fn peak_stresses(b: &GpuBond) -> (f64, f64) {
    let r = b.radius as f64;
    let (area, inertia) = (PI * r * r, PI * r.powi(4) / 4.0);
    let ms = DVec3::from_array(b.ms.map(|v| v as f64)).length();
    let fs = DVec3::from_array(b.fs.map(|v| v as f64)).length();
    (
        -(b.fnorm as f64) / area + ms * r / inertia,
        fs / area + (b.mtwist as f64).abs() * r / (2.0 * inertia),
    )
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * p) as usize]
}

#[test]
fn bonded_block_matches_cpu_twin() {
    let (mut ps, side) = dense_cube(2500, 0.4e-3, 1.3e-3, 0.58, 11);
    let mut rng = Pcg32::new(12);
    for p in ps.iter_mut() {
        p.radius *= 1.003;
        p.pos += DVec3::splat(0.1);
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.05;
        p.spin = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 50.0;
    }
    let lo = DVec3::splat(0.1);
    let walls = box_walls(lo, lo + DVec3::splat(side), 1e7);
    let base = Material::castlegate();
    let mat = Material {
        bond: Some(ParallelBond {
            bonded_fraction: 0.5,
            gap: 5e-5,
            ..base.bond.unwrap()
        }),
        crushing: Some(Crushing {
            strength: 6e7,
            weibull_modulus: Some(3.0),
            porosity_min: 0.3,
            ..base.crushing.unwrap()
        }),
        ..base
    };
    let cfg = SimConfig {
        material: mat.clone(),
        time_step: TimeStep::Fixed(2e-8),
        steps_per_submit: 50,
        seed: 5,
        ..Default::default()
    };
    let pos: Vec<DVec3> = ps.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = ps.iter().map(|p| p.radius).collect();
    let bonds = spall::rock::bonds_for(&mat, &pos, &rad, 5);
    let mut sim = Simulation::new(gpu(), &ps, &walls, cfg).unwrap();
    sim.install_bonds(&bonds).unwrap();
    assert!(bonds.len() > 2000, "{} bonds", bonds.len());
    // load the bonds without breaking them, then set strengths that the growing stresses reach.
    // The twin starts here, at step 0: it builds its own neighbour lists and shear histories
    sim.set_bond_strengths(1e30, 1e30).unwrap();
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    assert!(twin.rebuild, "no lists yet: the twin builds its own");
    sim.step(20).unwrap();
    for k in 0..20 {
        twin.step_with(k == 19);
    }
    let (start, entries) = sim.neighbor_lists().unwrap();
    assert_eq!(start, twin.lists.start, "neighbour offsets after 20 steps");
    assert_eq!(entries.iter().map(|e| e.id).collect::<Vec<_>>(), twin.lists.id, "neighbour ids");
    let (sig, tau): (Vec<f64>, Vec<f64>) = sim.raw_bonds().unwrap().iter().map(peak_stresses).unzip();
    let (sn, ss) = (percentile(sig, 0.9), percentile(tau, 0.9));
    sim.set_bond_strengths(2.0 * sn, 2.0 * ss).unwrap();
    for b in twin.bonds.iter_mut() {
        (b.sn, b.ss) = ((2.0 * sn) as f32 as f64, (2.0 * ss) as f32 as f64);
    }

    let crushed0 = twin.particles.iter().filter(|p| p.flags & FLAG_CRUSHED != 0).count();
    sim.step(1).unwrap();
    twin.step_with(true);
    let f = sim.forces_storage().unwrap();
    let (mut worst_f, mut worst_m): (f64, f64) = (0.0, 0.0);
    for (g, c) in f.iter().zip(&twin.forces) {
        if c.force_scale > 0.0 {
            worst_f = worst_f.max((g.force - c.force).length() / c.force_scale);
        }
        if c.moment_scale > 0.0 {
            worst_m = worst_m.max((g.moment - c.moment).length() / c.moment_scale);
        }
    }
    eprintln!("one step: force error {worst_f:.2e}, moment error {worst_m:.2e} (relative to the sums of magnitudes)");
    assert!(worst_f < 1e-5 && worst_m < 1e-5);

    // steps 22..=70: sums steps at the run's 50th step (every steps_per_submit-th) and the last
    sim.step(49).unwrap();
    for k in 0..49u64 {
        twin.step_with(k == 48 || (21 + k + 1) % 50 == 0);
    }
    let gb = sim.raw_bonds().unwrap();
    let broken_gpu: Vec<usize> = (0..gb.len()).filter(|&k| gb[k].state != BOND_INTACT).collect();
    let broken_twin: Vec<usize> = (0..gb.len()).filter(|&k| twin.bonds[k].state != BOND_INTACT).collect();
    let mode_mismatch = broken_gpu
        .iter()
        .filter(|&&k| twin.bonds[k].state != BOND_INTACT && twin.bonds[k].state != gb[k].state)
        .count();
    let differ =
        broken_gpu.iter().filter(|k| !broken_twin.contains(k)).count() + broken_twin.iter().filter(|k| !broken_gpu.contains(k)).count();
    let gp = sim.raw_particles().unwrap();
    let crushed_gpu: Vec<usize> = (0..gp.len()).filter(|&i| gp[i].flags & FLAG_CRUSHED != 0).collect();
    let crushed_twin: Vec<usize> = (0..gp.len()).filter(|&i| twin.particles[i].flags & FLAG_CRUSHED != 0).collect();
    let cdiffer =
        crushed_gpu.iter().filter(|i| !crushed_twin.contains(i)).count() + crushed_twin.iter().filter(|i| !crushed_gpu.contains(i)).count();
    let factor_err = (0..gp.len())
        .map(|i| (gp[i].stiffness_factor as f64 - twin.particles[i].stiffness_factor).abs())
        .fold(0.0, f64::max);
    assert!(factor_err < 1e-4, "stiffness factors (recovery) differ by {factor_err:e}");
    let tension = broken_gpu.iter().filter(|&&k| gb[k].state == BOND_TENSION).count();
    eprintln!(
        "50 steps: {} bonds broke on the GPU ({tension} in tension), {} in the twin, {differ} differ, {mode_mismatch} in another mode; crushed {} (GPU, {crushed0} at the start) vs {} (twin), {cdiffer} differ",
        broken_gpu.len(),
        broken_twin.len(),
        crushed_gpu.len(),
        crushed_twin.len()
    );
    assert!(
        broken_gpu.len() >= 100 && tension > 10 && broken_gpu.len() - tension > 10,
        "both modes occur"
    );
    assert!(crushed_gpu.len() > crushed0 + 10, "particles crushed during the comparison");
    // f32 against f64: only a bond or grain right at its threshold may decide differently
    assert!(differ <= broken_gpu.len() / 200 + 1, "{differ} broken bonds differ");
    assert!(mode_mismatch == 0);
    assert!(cdiffer <= crushed_gpu.len() / 200 + 1, "{cdiffer} crushed particles differ");
    // the log holds every break and crush exactly once
    let ev = sim.events();
    let breaks = ev.iter().filter(|e| e.kind != spall::engine::EventKind::Crush).count();
    assert_eq!(breaks, broken_gpu.len());
    assert_eq!(ev.len() - breaks, crushed_gpu.len());
}
