//! State files (specimens, checkpoints): a run resumed from a checkpoint is bitwise identical
//! to one never interrupted; damaged files are refused with an error that says what is wrong.

use crate::common::*;
use glam::DVec3;
use spall::model::*;
use spall::pack::{dense_cube, Pcg32};
use spall::state::State;
use spall::Simulation;

fn bonded_block() -> Simulation {
    bonded_block_on(gpu())
}

fn bonded_block_on(gpu: spall::gpu::Gpu) -> Simulation {
    let (mut ps, side) = dense_cube(1000, 0.4e-3, 1.3e-3, 0.58, 21);
    let mut rng = Pcg32::new(22);
    for p in ps.iter_mut() {
        p.radius *= 1.003;
        p.pos += DVec3::splat(0.05);
        p.vel = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.05;
    }
    let lo = DVec3::splat(0.05);
    let mut walls = box_walls(lo, lo + DVec3::splat(side), 3e7);
    for (k, w) in walls.iter_mut().enumerate() {
        let axis = [DVec3::X, DVec3::Y, DVec3::Z][k / 2];
        w.velocity = axis * if k % 2 == 0 { 0.2 } else { -0.2 };
    }
    let base = Material::castlegate();
    let mat = Material {
        bond: Some(ParallelBond {
            gap: 5e-5,
            normal_strength: 2e6,
            shear_strength: 4e6,
            ..base.bond.unwrap()
        }),
        crushing: Some(Crushing {
            strength: 3e7,
            weibull_modulus: Some(3.0),
            ..base.crushing.unwrap()
        }),
        ..base
    };
    let pos: Vec<DVec3> = ps.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = ps.iter().map(|p| p.radius).collect();
    let bonds = spall::rock::bonds_for(&mat, &pos, &rad, 9);
    let cfg = SimConfig {
        material: mat,
        time_step: TimeStep::Auto { safety: 0.8, max: 1e-6 },
        steps_per_submit: 40,
        seed: 9,
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu, &ps, &walls, cfg).unwrap();
    sim.install_bonds(&bonds).unwrap();
    sim
}

fn fingerprint(sim: &Simulation) -> (Vec<u8>, Vec<u8>, String, u64, f64) {
    let ps = sim.raw_particles().unwrap();
    let bs = sim.raw_bonds().unwrap();
    (
        bytemuck::cast_slice(&ps).to_vec(),
        bytemuck::cast_slice(&bs).to_vec(),
        format!("{:?}", sim.events()),
        sim.steps_done(),
        sim.time().unwrap(),
    )
}

#[test]
fn resumed_run_is_bitwise_identical() {
    // the same step calls as the interrupted run: a submission ends where the checkpoint is
    // taken, and sums steps (Δt refresh, crush recovery) fall at submission ends
    let mut a = bonded_block();
    a.step(350).unwrap();
    a.step(350).unwrap();
    let straight = fingerprint(&a);

    let mut b = bonded_block();
    b.step(350).unwrap();
    let bytes = spall::state::State::of(&b, "checkpoint", serde_json::json!({ "note": "test" }))
        .unwrap()
        .to_bytes();
    drop(b);
    let state = State::from_bytes(&bytes, "mem").unwrap();
    assert_eq!(state.header.kind, "checkpoint");
    assert_eq!(state.header.info["note"], "test");
    let mut c = Simulation::restore(gpu(), &state).unwrap();
    c.step(350).unwrap();
    let resumed = fingerprint(&c);
    let (t, s, cr) = {
        use spall::engine::EventKind::*;
        let ev = c.events();
        (
            ev.iter().filter(|e| e.kind == Tension).count(),
            ev.iter().filter(|e| e.kind == Shear).count(),
            ev.iter().filter(|e| e.kind == Crush).count(),
        )
    };
    eprintln!(
        "700 steps: {t} tension + {s} shear breaks, {cr} crushed; {} bytes of state",
        bytes.len()
    );
    assert!(t + s > 10 && cr > 10, "damage happened on both sides of the checkpoint");
    assert!(straight.0 == resumed.0, "particles differ");
    assert!(straight.1 == resumed.1, "bonds differ");
    if straight.2 != resumed.2 {
        let (x, y) = (a.events(), c.events());
        let k = x.iter().zip(y).position(|(p, q)| p != q).unwrap_or(x.len().min(y.len()));
        panic!(
            "event logs differ: {} vs {} events, first difference at {k}: {:?} vs {:?}",
            x.len(),
            y.len(),
            x.get(k),
            y.get(k)
        );
    }
    assert_eq!((straight.3, straight.4), (resumed.3, resumed.4));
}

#[test]
fn the_64_bit_loads_give_the_bits_of_the_32_bit_loads() {
    // the same run (bonds breaking, grains crushing, walls closing in, rebuilds, then FIRE)
    // with each load width: every particle, bond and event bitwise the same
    use spall::gpu::LoadWidth;
    let g = gpu();
    let int64 = g.device.features().contains(wgpu::Features::SHADER_INT64);
    if g.info.name.contains("llvmpipe") {
        assert!(int64, "lavapipe has SHADER_INT64");
        assert_eq!(
            g.loads,
            LoadWidth::W64,
            "the widest loads are the default where the adapter has them"
        );
    }
    if !int64 {
        eprintln!("{} has no SHADER_INT64: only the 32-bit loads run here", g.info.name);
        return;
    }
    let run = |w: LoadWidth| {
        let g = spall::gpu::Gpu::open(None, Some(w)).unwrap();
        assert_eq!(g.loads, w);
        let mut sim = bonded_block_on(g);
        sim.step(500).unwrap();
        sim.set_minimiser(true).unwrap();
        sim.step(100).unwrap();
        (fingerprint(&sim), sim.contacts().unwrap().len())
    };
    let (narrow, c32) = run(LoadWidth::W32);
    let (wide, c64) = run(LoadWidth::W64);
    assert!(
        narrow.2.len() > 100 && c32 > 1000,
        "damage and contacts happened: {} {c32}",
        narrow.2.len()
    );
    assert!(narrow.0 == wide.0, "particles differ between the load widths");
    assert!(narrow.1 == wide.1, "bonds differ between the load widths");
    assert_eq!(narrow.2, wide.2, "event logs differ between the load widths");
    assert_eq!((narrow.3, narrow.4, c32), (wide.3, wide.4, c64));
}

#[test]
fn damaged_state_files_are_refused() {
    let mut sim = bonded_block();
    sim.step(10).unwrap();
    let bytes = spall::state::State::of(&sim, "specimen", serde_json::Value::Null)
        .unwrap()
        .to_bytes();
    assert!(State::from_bytes(&bytes, "ok.spall").is_ok());
    let err = |b: &[u8]| State::from_bytes(b, "f.spall").unwrap_err().to_string();
    let e = err(&bytes[..bytes.len() - 100]);
    assert!(e.contains("f.spall: truncated"), "{e}");
    let mut flipped = bytes.clone();
    let k = bytes.len() / 2;
    flipped[k] ^= 0x10;
    let e = err(&flipped);
    assert!(e.contains("corrupted: the checksum"), "{e}");
    // a file of the format before materials became laws (version 1) is refused by name
    let mut v1 = bytes.clone();
    v1[8] = 1;
    let e = err(&v1);
    assert!(e.contains("format version 1; this spall reads version 2"), "{e}");
    let e = err(b"x,y,z,radius\n0,0,0,1\n");
    assert!(e.contains("not a spall specimen or checkpoint file"), "{e}");
    // on disk: a missing file names its path
    let e = State::load(std::path::Path::new("/nonexistent/specimen.spall"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/specimen.spall"), "{e}");
}

/// Every number in a JSON value, by its path.
fn numbers(v: &serde_json::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        serde_json::Value::Number(_) => out.push(path.clone()),
        serde_json::Value::Array(a) => {
            for (k, x) in a.iter().enumerate() {
                path.push(k.to_string());
                numbers(x, path, out);
                path.pop();
            }
        }
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                path.push(k.clone());
                numbers(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at_path<'a>(v: &'a mut serde_json::Value, path: &[String]) -> &'a mut serde_json::Value {
    path.iter().fold(v, |v, k| match v {
        serde_json::Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        other => &mut other[k.as_str()],
    })
}

/// Random mutations of a real specimen file, as a damaged disk or a careless edit makes them:
/// flipped bytes, truncations, and (with the checksum made right again, so that the parser gets
/// past it) numbers of the header and the simulation's host state set to other values, sections
/// cut, grown or overwritten. Each is read and restored; none may panic, and each is either
/// refused with an error that says what (the expected outcome, counted) or restores (a change
/// that leaves a consistent state, e.g. a step count).
#[test]
fn mutated_state_files_are_refused_without_a_panic() {
    let sim = bonded_block();
    let original = State::of(&sim, "specimen", serde_json::json!({ "note": "fuzz" })).unwrap();
    let bytes = original.to_bytes();
    let g = sim.gpu.clone();
    drop(sim);
    let mut rng = Pcg32::new(2024);
    let pick = |rng: &mut Pcg32, n: usize| ((rng.next_f64() * n as f64) as usize).min(n.saturating_sub(1));
    let values: [f64; 9] = [0.0, 1.0, -1.0, 2.0, 40.0, 65536.0, 4294967296.0, 1e300, 0.5];
    let (mut refused, mut accepted) = (0usize, 0usize);
    let cases = 240;
    for case in 0..cases {
        let mutated: Vec<u8> = match case % 6 {
            0 => {
                let mut b = bytes.clone();
                let k = pick(&mut rng, b.len());
                b[k] ^= 1 << pick(&mut rng, 8);
                b
            }
            1 => bytes[..pick(&mut rng, bytes.len())].to_vec(),
            2 | 3 => {
                // a number of the host state (case 2) or of the header (case 3)
                let st = original.clone();
                let mut header = serde_json::to_value(&st.header).unwrap();
                let mut paths = Vec::new();
                let root: &mut serde_json::Value = if case % 6 == 2 { &mut header["sim"] } else { &mut header };
                numbers(root, &mut Vec::new(), &mut paths);
                let path = &paths[pick(&mut rng, paths.len())];
                *at_path(root, path) = serde_json::json!(values[pick(&mut rng, values.len())]);
                // written as a file would be, even where the value does not fit the field
                let json = serde_json::to_vec(&header).unwrap();
                let mut b = Vec::new();
                b.extend_from_slice(spall::state::MAGIC);
                b.extend_from_slice(&spall::state::FORMAT_VERSION.to_le_bytes());
                b.extend_from_slice(&(json.len() as u64).to_le_bytes());
                b.extend_from_slice(&json);
                for d in &st.data {
                    b.extend_from_slice(d);
                }
                let sum = crc32fast::hash(&b);
                b.extend_from_slice(&sum.to_le_bytes());
                b
            }
            4 => {
                // a section cut short or grown
                let mut st = original.clone();
                let k = pick(&mut rng, st.data.len());
                let len = st.data[k].len();
                let new_len = if rng.next_f64() < 0.5 {
                    pick(&mut rng, len + 1)
                } else {
                    len + 1 + pick(&mut rng, 64)
                };
                st.data[k].resize(new_len, 0xAB);
                st.to_bytes()
            }
            _ => {
                // a section's bytes overwritten (order maps, bond tables, event log, GPU buffers)
                let mut st = original.clone();
                let k = pick(&mut rng, st.data.len());
                for _ in 0..8 {
                    if !st.data[k].is_empty() {
                        let at = pick(&mut rng, st.data[k].len());
                        st.data[k][at] = (rng.next_u32() & 0xFF) as u8;
                    }
                }
                st.to_bytes()
            }
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let st = State::from_bytes(&mutated, "mutated.spall")?;
            let sim = Simulation::restore(g.clone(), &st)?;
            // the host-side decoding of what it restored (not stepped: a file edited with its
            // checksum made right can hold neighbour lists that would loop for billions of
            // iterations; the checksum is the guard against damage, not against such edits)
            sim.particles()?;
            sim.bonds()?;
            spall::scenario::state_particles(&st).map(|_| ())
        }));
        match outcome {
            Err(_) => panic!("case {case} (kind {}) panicked", case % 6),
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.len() > 10, "case {case}: an error that says nothing: {msg}");
                refused += 1;
            }
            Ok(Ok(())) => accepted += 1,
        }
    }
    eprintln!("{cases} mutated state files: {refused} refused, {accepted} restored");
    assert!(refused >= cases / 3, "{refused} of {cases} refused");
}

#[test]
fn the_cell_sorted_scratch_is_saved_in_id_order_within_each_cell() {
    // on lavapipe the scatter's atomics happen to come in id order, so two runs' checkpoints
    // agree with or without this; on a GPU they do not. Three cells holding 3, 0 and 2 entries,
    // out of order: each cell's run comes out by id, its position with it, the cells in place
    let start: Vec<u32> = vec![0, 3, 3, 5];
    let entry = |id: u32| {
        let mut e = Vec::new();
        for v in [id as f32 * 10.0, 1.0, 2.0] {
            e.extend_from_slice(&v.to_le_bytes());
        }
        e.extend_from_slice(&id.to_le_bytes());
        e
    };
    let sorted: Vec<u8> = [2u32, 0, 1, 4, 3].iter().flat_map(|&i| entry(i)).collect();
    let mut sections = vec![
        (
            "cell_start".to_string(),
            start.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
        ),
        ("sorted".to_string(), sorted),
    ];
    spall::engine::snapshot::canonical_cell_order(&mut sections);
    let want: Vec<u8> = [0u32, 1, 2, 3, 4].iter().flat_map(|&i| entry(i)).collect();
    assert_eq!(sections[1].1, want);
}
