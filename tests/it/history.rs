//! Contact history across rebuilds, list overflow recovery, determinism.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::Simulation;

#[test]
fn shear_force_survives_a_forced_rebuild_exactly() {
    let r = 1e-3;
    let make = || {
        let mut a = ParticleInit::new(DVec3::new(0.1, 0.02, -0.03), r);
        a.group = 1;
        let mut b = ParticleInit::new(DVec3::new(0.1 + 2.0 * r - 1e-6, 0.02, -0.03), r);
        b.group = 2;
        let cfg = SimConfig {
            material: Material::linear(7e9, 2.5, 0.5, 2650.0, 0.7),
            time_step: TimeStep::Fixed(1e-7),
            steps_per_submit: 50,
            groups: vec![
                GroupMotion::Free,
                GroupMotion::Driven(DVec3::ZERO),
                GroupMotion::Driven(DVec3::new(0.0, 1e-3, 5e-4)),
            ],
            ..Default::default()
        };
        Simulation::new(gpu(), &[a, b], &[], cfg).unwrap()
    };
    let mut plain = make();
    let mut rebuilt = make();
    for sim in [&mut plain, &mut rebuilt] {
        sim.step(100).unwrap();
        sim.set_group_velocity(2, DVec3::ZERO).unwrap();
    }
    let before = plain.contacts().unwrap();
    assert_eq!(before.len(), 1);
    assert!(before[0].shear.length() > 1e-3, "the contact is sheared: {:?}", before[0].shear);
    rebuilt.force_rebuild();
    let rebuilds0 = rebuilt.ctrl().unwrap().rebuilds;
    plain.step(5).unwrap();
    rebuilt.step(5).unwrap();
    assert_eq!(rebuilt.ctrl().unwrap().rebuilds, rebuilds0 + 1, "a rebuild happened");
    assert_eq!(plain.ctrl().unwrap().rebuilds, rebuilds0, "no rebuild in the other run");
    let (_, a) = plain.neighbor_lists().unwrap();
    let (_, b) = rebuilt.neighbor_lists().unwrap();
    assert_eq!(a, b, "shear history bitwise identical across the rebuild");
    assert!(a[0].shear.iter().any(|&s| s != 0.0));
}

fn compressed_box(entries_per_particle: f64) -> Simulation {
    let (mut ps, side) = dense_cube(3000, 0.4e-3, 1.3e-3, 0.5, 21);
    let mut rng = Pcg32::new(22);
    for p in ps.iter_mut() {
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.1;
    }
    let mut walls = box_walls(DVec3::ZERO, DVec3::splat(side), 1e7);
    for (k, w) in walls.iter_mut().enumerate() {
        let axis = [DVec3::X, DVec3::Y, DVec3::Z][k / 2];
        w.velocity = axis * if k % 2 == 0 { 3.0 } else { -3.0 };
    }
    let cfg = SimConfig {
        time_step: TimeStep::Auto { safety: 0.5, max: 1e-6 },
        steps_per_submit: 64,
        initial_entries_per_particle: entries_per_particle,
        ..Default::default()
    };
    Simulation::new(gpu(), &ps, &walls, cfg).unwrap()
}

#[test]
fn same_input_gives_bitwise_the_same_run() {
    let mut a = compressed_box(16.0);
    let mut b = compressed_box(16.0);
    a.step(1500).unwrap();
    b.step(1500).unwrap();
    assert!(a.ctrl().unwrap().rebuilds > 1, "the run rebuilt its lists");
    assert_eq!(a.raw_particles().unwrap(), b.raw_particles().unwrap());
    assert_eq!(a.neighbor_lists().unwrap(), b.neighbor_lists().unwrap());
}

#[test]
fn small_buffers_overflow_and_give_the_same_result() {
    let mut small = compressed_box(0.5);
    let mut large = compressed_box(16.0);
    small.step(1500).unwrap();
    large.step(1500).unwrap();
    assert!(small.overflows_recovered >= 1, "the small lists overflowed");
    assert_eq!(large.overflows_recovered, 0);
    assert_eq!(small.raw_particles().unwrap(), large.raw_particles().unwrap());
    assert_eq!(small.neighbor_lists().unwrap(), large.neighbor_lists().unwrap());
    assert_eq!(small.time().unwrap(), large.time().unwrap());
}

#[test]
fn a_buffer_beyond_the_adapter_limit_is_refused_by_name() {
    // an adapter that allows 1 MiB per binding (lavapipe allows 128 MiB, real GPUs more: the
    // limit is lowered so that the check runs everywhere, on 13,108 particles)
    let mut g = gpu();
    g.limits.max_storage_buffer_binding_size = 1 << 20;
    let limit = g.limits.max_storage_buffer_binding_size;
    let n = (limit / 80 + 1) as usize; // the particle array is 80 B per particle
    let side = (n as f64).cbrt().ceil() as usize;
    let ps: Vec<ParticleInit> = (0..n)
        .map(|k| {
            ParticleInit::new(
                DVec3::new((k % side) as f64, ((k / side) % side) as f64, (k / side / side) as f64) * 2e-3,
                9e-4,
            )
        })
        .collect();
    match Simulation::new(g, &ps, &[], SimConfig::default()) {
        Err(spall::Error::BufferTooLarge { name, bytes, limit: l }) => {
            assert_eq!(name, "particles");
            assert!(bytes > l);
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a {n}-particle simulation fit in {limit} B bindings"),
    }
}
