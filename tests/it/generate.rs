//! Specimen generation (SPEC §9): a bonded Castlegate specimen of 5,000 particles (and a small
//! cylinder) reaches its isotropic stress in equilibrium with no floaters and the asked bonded
//! fraction; the stress across slabs through it equals the wall stress (statics), the layer along
//! the walls carries less of the load parallel to them, and beyond it the stress is uniform: the
//! interior sphere's equals the slabs' cores'.

use crate::common::*;
use spall::generate::{generate, GenerateSpec, Shape};
use spall::measure::{measure_region, Region};
use spall::model::Material;

fn side() -> f64 {
    std::env::var("SPALL_GEN_SIDE").ok().and_then(|s| s.parse().ok()).unwrap_or(0.033)
}

/// At least `min` particles, in equilibrium (ratio ≤ 0.01) at σ0 = 0.2 MPa within 1%, bonded
/// fraction 0.3 within 1%, and no floaters (every particle has at least 3 contacts; walls and
/// bonds count). The report's figures are what the generator loops on: each acceptance is also
/// recomputed here from the particles, walls and bonds alone, in f64, by brute force.
fn assert_specimen(sim: &spall::Simulation, r: &spall::generate::GenerateReport, min: usize) {
    assert!(r.particles >= min, "{} particles", r.particles);
    assert!(r.unbalanced_ratio <= 0.01, "unbalanced ratio {}", r.unbalanced_ratio);
    for v in r.stress {
        assert!(rel(v, 0.2e6) <= 0.01, "stress {:?}", r.stress);
    }
    assert!(
        (r.bonded_fraction - 0.3).abs() < 0.01 * 0.3,
        "bonded fraction {}",
        r.bonded_fraction
    );
    assert_eq!(
        spall::generate::floaters(sim).unwrap().len(),
        0,
        "floaters by the generator's count"
    );

    use spall::engine::layout::{BOND_INTACT, BOND_REMOVED, WALL_CYLINDER};
    let ps = sim.particles().unwrap();
    let walls = sim.raw_walls().unwrap();
    let bonds = sim.bonds().unwrap();
    let live: Vec<usize> = (0..ps.len()).filter(|&i| !ps[i].removed).collect();
    assert_eq!(live.len(), r.particles, "live particles against the report");
    // floaters: distinct touching or bonded neighbours, plus walls touched, at least 3 each
    let mut partners: Vec<std::collections::BTreeSet<usize>> = vec![Default::default(); ps.len()];
    let mut pairs = 0;
    for (a, &i) in live.iter().enumerate() {
        for &j in &live[a + 1..] {
            if ps[i].radius + ps[j].radius - (ps[j].pos - ps[i].pos).length() > 0.0 {
                partners[i].insert(j);
                partners[j].insert(i);
                pairs += 1;
            }
        }
    }
    let intact: Vec<_> = bonds.iter().filter(|b| b.state == BOND_INTACT).collect();
    assert_eq!(intact.len(), r.bonds, "intact bonds against the report");
    // bonds may break while the bonded specimen settles, but a fresh specimen is barely damaged
    let broken = bonds.iter().filter(|b| b.state != BOND_INTACT && b.state != BOND_REMOVED).count();
    assert_eq!(broken, r.bonds_broken, "bonds broken in bonds.csv against the report");
    assert!(
        r.bonds_broken * 100 <= r.bonds,
        "{} of {} bonds broke in generation",
        r.bonds_broken,
        r.bonds
    );
    for b in &intact {
        assert!(
            !ps[b.i as usize].removed && !ps[b.j as usize].removed,
            "a bond to a removed particle"
        );
        partners[b.i as usize].insert(b.j as usize);
        partners[b.j as usize].insert(b.i as usize);
    }
    let lone: Vec<usize> = live
        .iter()
        .copied()
        .filter(|&i| {
            let touched = walls
                .iter()
                .filter(|w| spall::engine::wall_overlap(w, ps[i].pos, ps[i].radius) > 0.0)
                .count();
            partners[i].len() + touched < 3
        })
        .collect();
    assert!(
        lone.is_empty(),
        "{} particles with fewer than 3 contacts by brute force: {lone:?}",
        lone.len()
    );
    // λ: bonds over the contacts, counted here (the generator bonds λ of the contacts it counts
    // at bonding; the packing settles after, so the pairs touching now differ by a few percent)
    let lambda = intact.len() as f64 / pairs.max(1) as f64;
    eprintln!("brute force: {pairs} touching pairs, λ = {lambda:.4} over them");
    assert!((lambda - 0.3).abs() < 0.05 * 0.3, "bonds over touching pairs {lambda}");
    // the walls' stresses from the overlaps: F = Σ k δ, k_n = 4 E_c R f in series with the wall's
    let e_c = match sim.config().material.contact {
        spall::model::ContactLaw::Linear(l) => l.modulus,
    };
    let force = |w: &spall::engine::layout::GpuWall| -> f64 {
        live.iter()
            .map(|&i| {
                let d = spall::engine::wall_overlap(w, ps[i].pos, ps[i].radius);
                let kp = 4.0 * e_c * ps[i].radius * ps[i].stiffness_factor;
                let kw = w.normal_stiffness as f64;
                if d > 0.0 {
                    kp * kw / (kp + kw) * d
                } else {
                    0.0
                }
            })
            .sum()
    };
    let ws = sim.walls().unwrap();
    let sigma: Vec<f64> = if walls[0].kind == WALL_CYLINDER {
        // the cylinder (radius a) and two platens (lowest and highest along the axis)
        let a = ws[0].radius;
        let h = (ws[2].point - ws[1].point).dot(ws[1].normal).abs();
        let pi = std::f64::consts::PI;
        vec![
            force(&walls[0]) / (2.0 * pi * a * h),
            force(&walls[1]) / (pi * a * a),
            force(&walls[2]) / (pi * a * a),
        ]
    } else {
        let span = |k: usize| (ws[2 * k + 1].point - ws[2 * k].point)[k].abs();
        (0..6)
            .map(|k| force(&walls[k]) / (span((k / 2 + 1) % 3) * span((k / 2 + 2) % 3)))
            .collect()
    };
    eprintln!("wall stresses from the overlaps: {sigma:.5?}");
    for s in &sigma {
        assert!(rel(*s, 0.2e6) <= 0.01, "a wall's stress from its overlaps: {sigma:?}");
    }
}

/// A shipped specimen (scenarios/data/NAME.spall) loaded, with the report of the generation
/// that made it, which its header carries.
fn shipped_with_report(g: &spall::gpu::Gpu, name: &str) -> (spall::Simulation, spall::generate::GenerateReport) {
    let st = spall::state::State::load(&shipped_specimen(name)).unwrap();
    let r = serde_json::from_value(st.header.info["generation"].clone()).expect("a generation report in its header");
    (spall::Simulation::restore(g.clone(), &st).unwrap(), r)
}

/// The 33 mm cube of seed 3 (5,632 particles) is shipped as scenarios/data/castlegate-cube-33mm.spall,
/// with its generation report, and measured here as loaded: its generation takes 6–7 minutes on
/// lavapipe, a third of CI's budget. That the file is, bitwise, what its scenario makes with
/// today's generator is the opt-in `shipped_specimens_are_what_their_scenarios_make`; generation
/// itself runs in CI in the cylinder, cut, thesis-order, resume and CLI tests. SPALL_GEN_SIDE or
/// SPALL_GEN_SEED generates the cube here instead, of that side or seed.
#[test]
fn bonded_cube_of_5000_particles_reaches_its_stress_in_equilibrium() {
    let g = gpu();
    let s = side();
    let seed = std::env::var("SPALL_GEN_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    let (sim, r) = if std::env::var_os("SPALL_GEN_SIDE").is_none() && std::env::var_os("SPALL_GEN_SEED").is_none() {
        shipped_with_report(&g, "castlegate-cube-33mm")
    } else {
        let spec = GenerateSpec::new(Material::castlegate(), Shape::Box { size: [s, s, s] }, 0.2e6, seed);
        let mut last = String::new();
        let mut progress = |phase: &str, steps: u64| {
            if phase != last {
                eprintln!("  {phase} from step {steps}");
                last = phase.to_string();
            }
        };
        generate(&g, &spec, &mut progress).unwrap()
    };
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    // measured (33 mm, lavapipe, alone): seed 3, 7,093 placed, 5,632 kept, porosity 0.416,
    // coordination 5.29, 53,600 steps, 393 s (the shipped file)
    let min = if s >= 0.032 { 5000 } else { 300 };
    assert_specimen(&sim, &r, min);

    let ws = sim.walls().unwrap();
    let lo = glam::DVec3::new(ws[0].point.x, ws[2].point.y, ws[4].point.z);
    let hi = glam::DVec3::new(ws[1].point.x, ws[3].point.y, ws[5].point.z);
    let grains = spall::measure::grains(&sim).unwrap();
    let pairs = spall::measure::pair_contacts(&sim).unwrap();
    let res: Vec<glam::DVec3> = sim.forces().unwrap().iter().map(|f| f.force).collect();
    let wall = (r.stress[0] + r.stress[1] + r.stress[2]) / 3.0;
    let normal = |m: &spall::measure::RegionMeasure| [m.stress.x_axis.x, m.stress.y_axis.y, m.stress.z_axis.z];

    // statics: a slab across the whole specimen, away from the walls normal to it, carries the
    // wall's stress normal to it exactly, whatever the fabric (measured: 0.03%, 0.07%, 0.34%)
    for a in 0..3 {
        let (mut min, mut max) = (lo, hi);
        min[a] = lo[a] + 0.25 * (hi[a] - lo[a]);
        max[a] = lo[a] + 0.75 * (hi[a] - lo[a]);
        let m = measure_region(&Region::Box { min, max }, &grains, &pairs, &res);
        let v = normal(&m)[a];
        eprintln!("mid slab {a}: σ normal {v:.5e} against {:.5e} at the walls", r.stress[a]);
        assert!(
            rel(v, r.stress[a]) <= 0.01,
            "mid slab normal to axis {a}: {v} against {}",
            r.stress[a]
        );
    }

    // the wall layer: the 2 mm along the walls parallel to each axis, in the mid slab, carries
    // less than the walls' stress along it (the rest of the slab carries more, the total being
    // the walls'); measured (33 mm, seed 3): 14.5%, 16.2%, 12.1% less, the rest of the slab
    // +4.2%, +4.7%, +3.1%; after the fixed-cadence time step (2026-12-20), 21.9%, 18.9%,
    // 15.7% less with the rest +6.4%, +5.1%, +4.7% (80 mm drilling cube: 18-22% less)
    let layer = 2e-3;
    let size = hi - lo;
    let mut core = [0.0; 3];
    for a in 0..3 {
        let (mut min, mut max) = (lo, hi);
        min[a] = lo[a] + 0.25 * (hi[a] - lo[a]);
        max[a] = lo[a] + 0.75 * (hi[a] - lo[a]);
        let slab = measure_region(&Region::Box { min, max }, &grains, &pairs, &res);
        for b in (0..3).filter(|&b| b != a) {
            min[b] += layer;
            max[b] -= layer;
        }
        let inner = measure_region(&Region::Box { min, max }, &grains, &pairs, &res);
        let area = size[(a + 1) % 3] * size[(a + 2) % 3];
        let inner_area = (size[(a + 1) % 3] - 2.0 * layer) * (size[(a + 2) % 3] - 2.0 * layer);
        let sl = normal(&slab)[a];
        core[a] = normal(&inner)[a];
        let in_layer = (sl * area - core[a] * inner_area) / (area - inner_area);
        eprintln!(
            "axis {a}: wall layer {:+.1}%, the rest {:+.1}% against the walls",
            100.0 * (in_layer / r.stress[a] - 1.0),
            100.0 * (core[a] / r.stress[a] - 1.0)
        );
        let deficit = 1.0 - in_layer / r.stress[a];
        assert!(
            // measured 12% to 22% (seed 3, lavapipe, two engine baselines; the 80 mm cube 18% to
            // 22%): 9% to 25% holds another seed's or adapter's fabric; a layer carrying the full
            // stress (0) or none (1) fails
            (0.09..=0.25).contains(&deficit),
            "axis {a}: the wall layer carries {in_layer} against {} at the walls",
            r.stress[a]
        );
    }

    // the interior sphere of the report: about the centre, 4 mean diameters from the walls
    let interior = r.interior.expect("a 33 mm cube has an interior sphere");
    eprintln!("{}", serde_json::to_string(&interior).unwrap());
    let sphere = measure_region(
        &Region::Sphere {
            center: glam::DVec3::from_array(interior.center),
            radius: interior.radius,
        },
        &grains,
        &pairs,
        &res,
    );
    assert_eq!(normal(&sphere), interior.stress);
    assert!(interior.radius > 0.25 * s && interior.radius < 0.35 * s, "r = {}", interior.radius);
    let d = interior.stress;
    // beyond the wall layer the stress is uniform: the sphere carries what the slabs' cores
    // carry, within 5% per component (measured: r = 9.8 mm, 678 particles, +1.3%, -2.0%, -1.5%)
    for a in 0..3 {
        assert!(
            rel(d[a], core[a]) <= 0.05,
            "interior sphere: σ {d:?} against {core:?} in the slabs beyond the wall layers"
        );
    }
    // against the walls: measured (33 mm, seed 3) +5.6%, +2.6%, +1.5% (mean +3.3%), porosity
    // 0.376 (0.420 over the whole cube, its wall layers looser). The wall layers alone put the
    // interior ~4δ/side ≈ 5% over the walls here (δ ≈ 0.4 mm), so the 5% per component
    // is not a property of a cube this small: asserted within 5% on the mean and 10% per
    // component; the full-size drilling cube (tests/it/full_size.rs, opt-in) meets it per component.
    let mean = (d[0] + d[1] + d[2]) / 3.0;
    assert!(
        rel(mean, wall) <= 0.05,
        "interior sphere: mean stress {mean} against {wall} at the walls"
    );
    for v in d {
        assert!(rel(v, wall) <= 0.10, "interior sphere: stress {d:?} against {wall} at the walls");
    }
}

/// The shipped scenarios/data/castlegate-cylinder-small.spall (R 7 mm, 18 mm high, seed 3), with
/// its generation report, measured as loaded: the laboratory programme's test generates it in CI
/// and checks that the file is, bitwise, what it made, so the 40 s of its generation run once.
#[test]
fn bonded_cylinder_grows_in_its_own_walls_to_its_stress() {
    let (sim, r) = shipped_with_report(&gpu(), "castlegate-cylinder-small");
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    // stresses: radial and both platens
    assert_specimen(&sim, &r, 300);
    // 7 mm of radius is less than the 4 mean diameters (6.8 mm) of wall layer and 3 of sphere
    assert_eq!(r.interior, None);
    // every particle inside the cylinder wall and between the platens
    let ws = sim.walls().unwrap();
    assert!(ws[0].is_cylinder);
    for p in sim.particles().unwrap().iter().filter(|p| !p.removed) {
        let out = p.pos.truncate().length() + p.radius - ws[0].radius;
        assert!(out < 0.01 * p.radius, "a particle {out} m through the cylinder wall");
        assert!(p.pos.z > ws[1].point.z && p.pos.z < ws[2].point.z);
    }
}

/// The floaters of a packing at rest are peeled off repeatedly: a grain left with fewer than 3
/// contacts once the grains around it are out goes too, while a plain count finds only the first.
/// A tetrahedron of touching grains (3 contacts each) stays; P touches two of its grains and Q;
/// Q touches P, R and S; R and S touch Q alone. R and S go first, then Q (down to 1), then P.
#[test]
fn peeling_floaters_takes_out_what_loses_its_third_contact() {
    use glam::DVec3;
    use spall::model::ParticleInit;
    let mm = |x: f64, y: f64, z: f64| DVec3::new(x, y, z) * 1e-3;
    let a = 1.9;
    let tetra = [
        mm(0.0, 0.0, 0.0),
        mm(a, 0.0, 0.0),
        mm(0.5 * a, a * 3f64.sqrt() / 2.0, 0.0),
        mm(0.5 * a, a / (2.0 * 3f64.sqrt()), a * (2.0f64 / 3.0).sqrt()),
    ];
    let p = mm(0.95, -1.2, -0.9);
    let q = p + mm(0.0, -0.8, -0.6) * 1.8;
    let pts: Vec<DVec3> = tetra
        .into_iter()
        .chain([p, q, q + mm(1.8, 0.0, 0.0), q - mm(1.8, 0.0, 0.0)])
        .collect();
    // radius 1 mm: touching below 2 mm between centres; the pairs as designed
    let touching: Vec<(usize, usize)> = (0..8)
        .flat_map(|i| (i + 1..8).map(move |j| (i, j)))
        .filter(|&(i, j)| (pts[j] - pts[i]).length() < 2e-3)
        .collect();
    assert_eq!(
        touching,
        [
            (0, 1),
            (0, 2),
            (0, 3),
            (0, 4),
            (1, 2),
            (1, 3),
            (1, 4),
            (2, 3),
            (4, 5),
            (5, 6),
            (5, 7)
        ]
    );
    let ps: Vec<ParticleInit> = pts.iter().map(|&x| ParticleInit::new(x, 1e-3)).collect();
    let cfg = spall::SimConfig {
        material: quartz(0.0),
        time_step: spall::TimeStep::Fixed(1e-12),
        ..Default::default()
    };
    let mut sim = spall::Simulation::new(gpu(), &ps, &[], cfg).unwrap();
    sim.step(1).unwrap(); // the contact lists; a step of 1e-12 s moves nothing
    assert_eq!(spall::generate::floaters(&sim).unwrap(), [6, 7], "a plain count: R and S");
    assert_eq!(spall::generate::peel_floaters(&sim).unwrap(), [4, 5, 6, 7], "peeled: P, Q, R and S");
    // a cut specimen's rule: Q and R cemented by a bond stay, and so P keeps its third contact;
    // S, which touches Q alone, goes (a bond counts as a link in the plain rules: no change there)
    let cfg = spall::SimConfig {
        material: spall::model::Material {
            bond: Material::castlegate().bond,
            ..quartz(0.0)
        },
        time_step: spall::TimeStep::Fixed(1e-12),
        ..Default::default()
    };
    let mut sim = spall::Simulation::new(gpu(), &ps, &[], cfg).unwrap();
    sim.install_bonds(&[spall::model::BondInit { i: 5, j: 6, alpha: 0.5 }]).unwrap();
    sim.step(1).unwrap();
    assert_eq!(spall::generate::cut_floaters(&sim).unwrap(), [7], "cemented: S alone");
    assert_eq!(spall::generate::peel_floaters(&sim).unwrap(), [4, 5, 6, 7]);
}

/// The thesis' order (SPEC §9 step 5): the floaters of the frictionless packing are peeled off
/// and the bonds go on before the friction, with no floater rounds under the servo in between;
/// the specimen then meets every acceptance of the default order.
#[test]
fn generation_in_the_thesis_order_bonds_the_frictionless_packing() {
    let mut spec = GenerateSpec::new(Material::castlegate(), Shape::Box { size: [0.01; 3] }, 0.2e6, 3);
    spec.friction_after_bonds = true;
    let (sim, r) = generate(&gpu(), &spec, &mut |_: &str, _: u64| {}).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    // measured (seed 3, lavapipe): 197 placed, 148 kept, 95 bonds, 36,600 steps of growth, 9 s
    assert_specimen(&sim, &r, 100);
    let phases: Vec<&str> = r.phases.iter().map(|(p, _)| p.as_str()).collect();
    assert_eq!(
        phases,
        ["growth", "equilibrium"],
        "no floater rounds between the growth and the bonds"
    );
    let mut default = spec.clone();
    default.friction_after_bonds = false;
    let (_, d) = generate(&gpu(), &default, &mut |_: &str, _: u64| {}).unwrap();
    assert!(d.phases.iter().any(|(p, _)| p == "floaters"), "the default order: {:?}", d.phases);
}

/// Every GPU buffer and the host state of a
/// simulation: equal for two runs that are bitwise one.
fn fingerprint(sim: &spall::Simulation) -> (String, Vec<(String, Vec<u8>)>) {
    let st = spall::state::State::of(sim, "specimen", serde_json::Value::Null).unwrap();
    (st.header.sim.to_string(), sections(st))
}

#[test]
fn generation_resumed_from_its_checkpoints_ends_bitwise_as_never_interrupted() {
    use spall::generate::{generate_from, Checkpoints};
    let g = gpu();
    let spec = GenerateSpec::new(Material::castlegate(), Shape::Box { size: [0.012; 3] }, 0.2e6, 7);
    let (plain, r0) = generate(&g, &spec, &mut |_: &str, _: u64| {}).unwrap();
    let mut cks = Vec::new();
    let mut keep = |st: spall::state::State| {
        cks.push(st);
        Ok(())
    };
    let every = Checkpoints {
        every_steps: Some(200),
        every_seconds: None,
        write: &mut keep,
    };
    let (sim, r1) = generate_from(&g, &spec, &mut |_: &str, _: u64| {}, Some(every), None).unwrap();
    eprintln!("{}", serde_json::to_string(&r0).unwrap());
    assert_specimen(&sim, &r1, 150);
    // checkpointing changes nothing
    assert!(
        fingerprint(&plain) == fingerprint(&sim),
        "a checkpointed generation differs from a plain one"
    );
    let same_report = |a: &spall::generate::GenerateReport, b: &spall::generate::GenerateReport| {
        let strip = |r: &spall::generate::GenerateReport| {
            let mut v = serde_json::to_value(r).unwrap();
            v["seconds"] = serde_json::Value::Null;
            v
        };
        strip(a) == strip(b)
    };
    assert!(same_report(&r0, &r1));

    // the last checkpoint of each growth stage, of the floater rounds and of the equilibrium
    let at = |st: &spall::state::State| st.header.info["generation"]["at"].clone();
    let pick = |phase: &str, stage: Option<u64>| {
        cks.iter()
            .rposition(|st| at(st)["phase"] == phase && stage.is_none_or(|k| at(st)["stage"] == k))
            .unwrap_or_else(|| panic!("no checkpoint in {phase} {stage:?} ({} in all)", cks.len()))
    };
    let chosen = [
        pick("growth", Some(0)),
        pick("growth", Some(1)),
        pick("floaters", None),
        pick("equilibrium", None),
    ];
    let want = fingerprint(&plain);
    for k in chosen {
        let st = spall::state::State::from_bytes(&cks[k].to_bytes(), "checkpoint").unwrap();
        eprintln!("resuming from step {}: {}", st.header.info["generation"]["steps"], at(&st));
        let (sim, r) = generate_from(&g, &spec, &mut |_: &str, _: u64| {}, None, Some(&st)).unwrap();
        assert!(
            fingerprint(&sim) == want,
            "resumed from {} at step {}: the specimen differs from the uninterrupted one",
            at(&st),
            st.header.steps
        );
        assert!(same_report(&r, &r0), "resumed from {}: report {r:?} against {r0:?}", at(&st));
    }
    // a checkpoint of another specimen is refused
    let other = GenerateSpec::new(Material::castlegate(), Shape::Box { size: [0.012; 3] }, 0.2e6, 8);
    let e = generate_from(&g, &other, &mut |_: &str, _: u64| {}, None, Some(&cks[chosen[2]]))
        .err()
        .expect("another spec's checkpoint");
    assert!(e.to_string().contains("another specimen"), "{e}");
}

/// Opt-in (`cargo test --release --test it shipped_specimens -- --ignored`; 5 to 20 minutes on
/// lavapipe): each specimen shipped in scenarios/data is, bitwise, what its generate scenario
/// makes now. The tests that drill, load or collapse those specimens take them from there; a
/// change to generation that changes them means re-making them (copy OUT/specimen.spall).
#[test]
#[ignore]
fn shipped_specimens_are_what_their_scenarios_make() {
    let dir = temp_dir("shipped");
    for name in [
        "castlegate-cube-33mm",
        "castlegate-cylinder-small",
        "castlegate-slab-quick",
        "sws-disk-quick",
        "sws-twc-quick",
    ] {
        let out = dir.path().join(name);
        let o = spall_cmd()
            .args(["run", "--quiet", "--out"])
            .arg(&out)
            .arg(format!("scenarios/generate-{name}.json"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let made = spall::state::State::load(&out.join("specimen.spall")).unwrap();
        let shipped = spall::state::State::load(&shipped_specimen(name)).unwrap();
        assert!(
            sections(made) == sections(shipped),
            "scenarios/data/{name}.spall is not what scenarios/generate-{name}.json makes"
        );
    }
}

/// The cut test's specimen: the shipped small cylinder's size, from a block 2 R_max wider (a
/// 62-grain cut of a 5 × 10 mm cylinder did not come to rest in 200,000 steps).
fn cut_spec() -> GenerateSpec {
    let mut spec = GenerateSpec::new(
        Material::castlegate(),
        Shape::Cylinder {
            radius: 0.007,
            height: 0.018,
        },
        0.2e6,
        3,
    );
    spec.block_margin = Some(0.0026);
    spec
}

/// The generation checkpoint of `cut_spec()`'s block at its bonding (`At::Bond`): 1,257 grains
/// kept of 1,688 placed, after growth and floater rounds (48,800 steps, 150 s of the 250 s the
/// whole generation took on lavapipe). The file is, bitwise, what today's generator writes there:
/// the opt-in `the_shipped_cut_block_is_the_generations_checkpoint`.
const CUT_BLOCK: &str = "castlegate-cut-block-small";

/// A cylinder cut from the interior of a bonded block (SPEC §9 step 6): the grains kept lie
/// wholly inside the asked cylinder, the block's bonds among them are kept, the cut specimen
/// comes to rest at σ0 in its own cylinder wall and platens (the block's z walls) with the
/// asked bonded fraction; the grains it keeps below 3 contacts with no bond (loose) are
/// recounted here by brute force against the report, which counts the grains cut away too.
/// The block's growth is shipped (`CUT_BLOCK`): the generation resumes at its bonding, which a
/// resumed generation does bitwise as one never interrupted (the resume test), and bonds the
/// block, brings it to rest at σ0, cuts and settles the cylinder here.
#[test]
fn a_cylinder_cut_from_a_bonded_block_rests_at_its_stress() {
    let (radius, height) = (0.007, 0.018);
    let spec = cut_spec();
    let block = spall::state::State::load(&shipped_specimen(CUT_BLOCK)).unwrap();
    assert_eq!(
        block.header.info["generation"]["at"]["phase"], "bond",
        "the shipped block is not at its bonding"
    );
    let (sim, r) = spall::generate::generate_from(&gpu(), &spec, &mut |_: &str, _: u64| {}, None, Some(&block)).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!(
        r.particles >= 150 && r.cut_away > r.particles,
        "{} kept, {} cut away",
        r.particles,
        r.cut_away
    );
    // λ of the cut: its intact bonds over its contacts, as bonding counts them. The cut keeps
    // its cemented surface grains and peels the uncemented ones, so its λ is the block's 0.3
    // or more (measured: 0.357, 202 bonds on 272 grains)
    assert!((0.3..0.4).contains(&r.bonded_fraction), "bonded fraction {}", r.bonded_fraction);
    assert!(r.unbalanced_ratio <= 0.01, "unbalanced ratio {}", r.unbalanced_ratio);
    for v in r.stress {
        assert!(rel(v, 0.2e6) <= 0.01, "stress {:?}", r.stress);
    }
    use spall::engine::layout::BOND_INTACT;
    let ps = sim.particles().unwrap();
    // the block's side walls, out of every contact; its z walls the platens; the cylinder's
    let raw = sim.raw_walls().unwrap();
    assert_eq!(raw.iter().map(|w| w.enabled).collect::<Vec<_>>(), [0, 0, 0, 0, 1, 1, 1]);
    let all = sim.walls().unwrap();
    let ws = [all[6], all[4], all[5]];
    assert!(ws[0].is_cylinder);
    // inside the asked cylinder (the walls close on the cut's rough surface a little)
    assert!(ws[0].radius <= radius && ws[2].point.z - ws[1].point.z <= height, "{ws:?}");
    assert!(ws[1].point.z >= 0.0 && ws[2].point.z <= height, "{ws:?}");
    let live: Vec<usize> = (0..ps.len()).filter(|&i| !ps[i].removed).collect();
    assert_eq!(live.len(), r.particles);
    for &i in &live {
        let p = &ps[i];
        let out = p.pos.truncate().length() + p.radius - ws[0].radius;
        assert!(out < 0.01 * p.radius, "a particle {out} m through the cylinder wall");
        assert!(p.pos.z > ws[1].point.z && p.pos.z < ws[2].point.z);
    }
    let bonds: Vec<_> = sim.bonds().unwrap().into_iter().filter(|b| b.state == BOND_INTACT).collect();
    assert_eq!(bonds.len(), r.bonds);
    assert!(r.bonds > 0);
    let mut partners: Vec<std::collections::BTreeSet<usize>> = vec![Default::default(); ps.len()];
    let mut cemented = vec![false; ps.len()];
    for (a, &i) in live.iter().enumerate() {
        for &j in &live[a + 1..] {
            if ps[i].radius + ps[j].radius - (ps[j].pos - ps[i].pos).length() > 0.0 {
                partners[i].insert(j);
                partners[j].insert(i);
            }
        }
    }
    for b in &bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        assert!(!ps[i].removed && !ps[j].removed, "a bond to a removed particle");
        partners[i].insert(j);
        partners[j].insert(i);
        cemented[i] = true;
        cemented[j] = true;
    }
    let lone: Vec<usize> = live
        .iter()
        .copied()
        .filter(|&i| {
            let touched = raw[4..]
                .iter()
                .filter(|w| spall::engine::wall_overlap(w, ps[i].pos, ps[i].radius) > 0.0)
                .count();
            !cemented[i] && partners[i].len() + touched < 3
        })
        .collect();
    // the cut keeps its loose grains (fewer than 3 contacts, no bond) and counts them
    assert_eq!(lone.len(), r.loose, "loose grains by brute force against the report");
    assert_eq!(spall::generate::cut_floaters(&sim).unwrap().len(), r.loose);
    assert!(r.loose * 4 < r.particles, "{} of {} grains loose", r.loose, r.particles);
}

/// Opt-in (`cargo test --release --test it the_shipped_cut_block -- --ignored`; about 2.5
/// minutes on lavapipe): the shipped cut block (`CUT_BLOCK`) is, bitwise, the checkpoint today's
/// generator writes at the block's bonding. A change to generation that changes it means
/// re-making it: SPALL_WRITE_CUT_BLOCK=1 writes the new one over the shipped file.
#[test]
#[ignore]
fn the_shipped_cut_block_is_the_generations_checkpoint() {
    use spall::generate::{generate_from, Checkpoints};
    let spec = cut_spec();
    let mut at_bond = None;
    let mut keep = |st: spall::state::State| {
        if st.header.info["generation"]["at"]["phase"] == "bond" {
            at_bond = Some(st);
        }
        Ok(())
    };
    // a checkpoint at every resume point, the bonding's among them
    let every = Checkpoints {
        every_steps: Some(1),
        every_seconds: None,
        write: &mut keep,
    };
    let _ = generate_from(&gpu(), &spec, &mut |_: &str, _: u64| {}, Some(every), None).unwrap();
    let made = at_bond.expect("no checkpoint at the block's bonding");
    let path = shipped_specimen(CUT_BLOCK);
    if std::env::var_os("SPALL_WRITE_CUT_BLOCK").is_some() {
        made.save(&path).unwrap();
        return;
    }
    let shipped = spall::state::State::load(&path).unwrap();
    // the sections bitwise; the header's info but for the seconds the generation had taken
    let info = |st: &spall::state::State| {
        let mut v = st.header.info.clone();
        v["generation"]["seconds"] = serde_json::Value::Null;
        v
    };
    assert!(info(&made) == info(&shipped), "the shipped cut block's generation state differs");
    assert!(
        sections(made) == sections(shipped),
        "scenarios/data/{CUT_BLOCK}.spall is not what the generator writes at the block's bonding"
    );
}
