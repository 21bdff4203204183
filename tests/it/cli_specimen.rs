//! Specimens and checkpoints as a user runs them: a `generate` scenario writes a specimen, a run
//! loads it under servo and writes checkpoints, a run resumed from its last checkpoint ends with
//! bitwise the same files as one never interrupted, and a damaged checkpoint is refused without
//! touching the results. A drilling run on the specimen resumes from its loading, and from the
//! generation of its slab when it makes the slab first.

use crate::common::{sections, spall_cmd, temp_dir};
use std::path::Path;
use std::process::Output;

fn run(args: &[&str], scenario: &Path, out: &Path) -> Output {
    spall_cmd()
        .args(["run", "--quiet", "--out"])
        .arg(out)
        .args(args)
        .arg(scenario)
        .output()
        .unwrap()
}

#[test]
fn generate_load_checkpoint_resume() {
    let scratch = temp_dir("spec");
    let dir = scratch.path().to_path_buf();
    let gen = dir.join("gen.json");
    std::fs::write(
        &gen,
        r#"{ "name": "small cube", "seed": 3, "material": "castlegate",
             "generate": { "shape": { "box": { "size": [0.018, 0.018, 0.018] } }, "isotropic_stress": 2e5 },
             "checkpoint_every": 2000 }"#,
    )
    .unwrap();
    let gout = dir.join("gen");
    let o = run(&[], &gen, &gout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(gout.join("summary.json")).unwrap()).unwrap();
    let r = &summary["results"];
    eprintln!("generated: {}", serde_json::to_string(r).unwrap());
    assert!(r["unbalanced_ratio"].as_f64().unwrap() <= 0.01);
    assert!((r["bonded_fraction"].as_f64().unwrap() - 0.3).abs() < 0.003);
    // the bonded network is reported: bonds per grain is the bond count over the grains', and
    // the largest cluster a share of the grains
    let bc = &r["bonded_clusters"];
    let per = r["bonds"].as_f64().unwrap() / r["particles"].as_f64().unwrap();
    assert!((bc["bonds_per_grain"].as_f64().unwrap() - per).abs() < 1e-12, "{bc}");
    let largest = bc["largest_fraction"].as_f64().unwrap();
    assert!(largest > 0.0 && largest <= 1.0 && bc["clusters"].as_u64().unwrap() >= 1, "{bc}");
    let specimen = gout.join("specimen.spall");
    assert!(specimen.exists());
    // the generation resumed from its last checkpoint ends with the same specimen
    let state_of = |p: &Path| sections(spall::state::State::load(p).unwrap());
    let first = state_of(&specimen);
    // the particles the summary counts are the rows of particles.csv (removed floaters are in
    // neither), and nothing is marked incomplete
    let rows = std::fs::read_to_string(gout.join("particles.csv")).unwrap().lines().count() - 1;
    assert_eq!(
        rows as u64,
        r["particles"].as_u64().unwrap(),
        "particles.csv rows against the summary"
    );
    assert!(!gout.join("INCOMPLETE").exists());
    let csvs: Vec<Vec<u8>> = ["particles.csv", "bonds.csv"]
        .iter()
        .map(|f| std::fs::read(gout.join(f)).unwrap())
        .collect();
    let gck = gout.join("checkpoint.spall");
    let info = spall::state::State::load(&gck).unwrap().header.info;
    eprintln!(
        "resuming the generation at step {}: {}",
        info["generation"]["steps"], info["generation"]["at"]
    );
    let o = run(&["--resume", gck.to_str().unwrap()], &gen, &gout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(state_of(&specimen) == first, "the resumed generation's specimen differs");
    for (f, want) in ["particles.csv", "bonds.csv"].iter().zip(&csvs) {
        assert!(
            &std::fs::read(gout.join(f)).unwrap() == want,
            "{f} differs after the resumed generation"
        );
    }

    // a generation stopped by its step budget resumes once the budget is raised, as its error
    // asks: the scenario's name, max_steps and checkpoint cadence may change, nothing else
    let raised = dir.join("gen-raised.json");
    std::fs::write(
        &raised,
        std::fs::read_to_string(&gen)
            .unwrap()
            .replace("\"small cube\"", "\"small cube, more steps\"")
            .replace("\"isotropic_stress\": 2e5 }", "\"isotropic_stress\": 2e5, \"max_steps\": 300000 }")
            .replace("\"checkpoint_every\": 2000", "\"checkpoint_every\": 4000"),
    )
    .unwrap();
    assert_ne!(std::fs::read(&raised).unwrap(), std::fs::read(&gen).unwrap());
    let rout = dir.join("gen-raised");
    let o = run(&["--resume", gck.to_str().unwrap()], &raised, &rout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        state_of(&rout.join("specimen.spall")) == first,
        "the raised budget's specimen differs"
    );
    let stressed = dir.join("gen-stressed.json");
    std::fs::write(&stressed, std::fs::read_to_string(&gen).unwrap().replace("2e5", "3e5")).unwrap();
    let o = run(&["--resume", gck.to_str().unwrap()], &stressed, &dir.join("gen-stressed"));
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("written by another scenario"));

    // a run on the specimen: the box servo takes it to (0.6, 0.4, 0.2) MPa, checkpoints every 200
    let sc = dir.join("load.json");
    std::fs::write(
        &sc,
        format!(
            r#"{{ "particles": {{ "specimen": "{}" }}, "steps": 1000, "steps_per_submit": 20,
                 "servo": {{ "box": {{ "stress": [6e5, 4e5, 2e5] }}, "settings": {{ "interval": 20, "max_speed": 0.05 }} }},
                 "checkpoint_every": 200, "output": {{ "history_every": 100 }} }}"#,
            specimen.display()
        ),
    )
    .unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = run(&[], &sc, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let ck = b.join("checkpoint.spall");
    // two identical runs write byte-identical checkpoints
    assert!(
        std::fs::read(a.join("checkpoint.spall")).unwrap() == std::fs::read(&ck).unwrap(),
        "two identical runs wrote different checkpoints"
    );
    // the run counts its own steps and time, not the generation's before it
    let sa: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(sa["results"]["steps"], 1000);
    let t = sa["results"]["simulated_time_s"].as_f64().unwrap();
    let dt = sa["results"]["time_step_final_s"].as_f64().unwrap();
    assert!(t > 900.0 * dt && t < 1100.0 * dt, "simulated time {t} s for 1000 steps of {dt} s");
    let header = spall::state::State::load(&ck).unwrap().header;
    assert_eq!(header.kind, "checkpoint");
    assert_eq!(header.info["done"], 800);
    // b resumes from its last checkpoint (step 800) and must end exactly as a
    let o = run(&["--resume", ck.to_str().unwrap()], &sc, &b);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["history.csv", "particles.csv", "bonds.csv", "events.csv"] {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        assert!(x.is_ok() == y.is_ok(), "{f} exists in one run only");
        if let (Ok(x), Ok(y)) = (x, y) {
            assert!(x == y, "{f}: the resumed run differs from the uninterrupted one");
        }
    }
    let hist = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let last: Vec<&str> = hist.lines().last().unwrap().split(',').collect();
    let n = last.len();
    let s: Vec<f64> = last[n - 3..].iter().map(|v| v.parse().unwrap()).collect();
    eprintln!("servo stresses at the end: {s:?}");
    // each wall at its own target after 1,000 steps (measured 1.1%, 0.9% and 3.1% off)
    for (v, t) in s.iter().zip([6e5, 4e5, 2e5]) {
        assert!((v / t - 1.0).abs() < 0.05, "servo stresses {s:?} against (0.6, 0.4, 0.2) MPa");
    }

    // a damaged checkpoint is refused and the results stay as they were
    let bytes = std::fs::read(&ck).unwrap();
    let bad = dir.join("bad.spall");
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    let before = std::fs::read(b.join("history.csv")).unwrap();
    let o = run(&["--resume", bad.to_str().unwrap()], &sc, &b);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("bad.spall") && msg.contains("truncated"), "{msg}");
    assert_eq!(std::fs::read(b.join("history.csv")).unwrap(), before);
    // and a checkpoint of another scenario too
    let other = dir.join("other.json");
    std::fs::write(&other, std::fs::read_to_string(&sc).unwrap().replace("1000", "1200")).unwrap();
    let o = run(&["--resume", ck.to_str().unwrap()], &other, &dir.join("c"));
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("written by another scenario"));
    // a run's checkpoint does not continue a generation
    let o = run(&["--resume", ck.to_str().unwrap()], &gen, &dir.join("d"));
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a generation's checkpoint"));
    a_drilling_resumes_its_loading_and_its_slabs_generation(&dir, &gen, &gout);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The summary.json of a run folder.
fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A drilling run on the cube `gen` made (into `gout`) ends the same when it was interrupted in
/// its loading and resumed from the checkpoint there, and when its slab is generated first and
/// the run resumes from that generation's checkpoint: finished (the specimen is taken as it
/// is) or not (the generation continues, to the same specimen).
fn a_drilling_resumes_its_loading_and_its_slabs_generation(dir: &Path, gen: &Path, gout: &Path) {
    let body = r#""stress": [10e6, 5e6, 7e6], "hole_radius": 0.003, "ramp_steps": 2000, "max_steps": 50000,
                  "history_every": 500, "checkpoint_every": 500"#;
    let file = dir.join("drill.json");
    let specimen = gout.join("specimen.spall");
    std::fs::write(
        &file,
        format!(r#"{{ "drilling": {{ "specimen": "{}", {body} }} }}"#, specimen.display()),
    )
    .unwrap();
    let reference = dir.join("drill");
    let o = run(&[], &file, &reference);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = summary(&reference)["results"].clone();
    let loading = want["steps_loading"].as_u64().unwrap();
    assert!(loading >= 1500, "the loading takes {loading} steps: too few for checkpoints in it");
    let same = |got: &serde_json::Value, what: &str| {
        for k in [
            "breakout",
            "walls_final",
            "unbalanced_ratio_final",
            "steps_loading",
            "steps_equilibrium",
            "particles",
        ] {
            assert_eq!(got[k], want[k], "{what}: {k}");
        }
    };
    // interrupted at its first checkpoint, which falls in the loading (every 500 steps)
    let cut = dir.join("drill-cut");
    let mut child = spall_cmd().args(["run", "--quiet", "--out"]).arg(&cut).arg(&file).spawn().unwrap();
    let ck = cut.join("checkpoint.spall");
    while !ck.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first checkpoint");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let info = spall::state::State::load(&ck).unwrap().header.info;
    let from = info["drilling_loading"]["step"].as_u64().expect("a checkpoint of the loading");
    assert!(
        from >= 500 && from < loading,
        "checkpoint at step {from} of a {loading}-step loading"
    );
    assert!(cut.join("INCOMPLETE").exists() && !cut.join("summary.json").exists());
    let o = run(&["--resume", ck.to_str().unwrap()], &file, &cut);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = summary(&cut)["results"].clone();
    assert_eq!(got["resumed_from_step"], from);
    same(&got, "resumed in the loading");

    // the slab generated first by `gen`, into OUT/specimen: a folder left with the generation
    // finished (a copy of gout), then one left inside it (the marker on, the specimen not made)
    let generated = dir.join("drill-gen.json");
    std::fs::write(
        &generated,
        format!(
            r#"{{ "drilling": {{ "specimen": {{ "generate": "{}" }}, {body} }} }}"#,
            gen.display()
        ),
    )
    .unwrap();
    for finished in [true, false] {
        let out = dir.join(format!("drill-gen-{finished}"));
        std::fs::create_dir_all(&out).unwrap();
        assert!(std::process::Command::new("cp")
            .arg("-r")
            .arg(gout)
            .arg(out.join("specimen"))
            .status()
            .unwrap()
            .success());
        if !finished {
            std::fs::remove_file(out.join("specimen/specimen.spall")).unwrap();
            std::fs::write(out.join("specimen/INCOMPLETE"), "interrupted\n").unwrap();
        }
        let gck = out.join("specimen/checkpoint.spall");
        let o = run(&["--resume", gck.to_str().unwrap()], &generated, &out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let state_of = |p: &Path| sections(spall::state::State::load(p).unwrap());
        assert!(
            state_of(&out.join("specimen/specimen.spall")) == state_of(&specimen),
            "finished {finished}: the specimen differs from the generation's own"
        );
        let got = summary(&out)["results"].clone();
        same(&got, &format!("the slab's generation resumed, finished {finished}"));
    }
    // a generation's checkpoint does not resume a drilling that reads its slab from a file, nor
    // a triaxial set that does, nor one whose cylinder another generation makes
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for (scenario, out, why) in [
        (file.clone(), "drill-x", "reads its specimen from a file"),
        (
            scenarios.join("triaxial-castlegate-small-fast.json"),
            "tri-x",
            "reads its specimen from a file",
        ),
        (
            scenarios.join("triaxial-castlegate-quick.json"),
            "tri-y",
            "written by another scenario",
        ),
    ] {
        let o = run(
            &["--resume", gout.join("checkpoint.spall").to_str().unwrap()],
            &scenario,
            &dir.join(out),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(why), "{}: {err}", scenario.display());
    }
    // a loading that runs out of steps says which budget to raise
    let short = dir.join("drill-short.json");
    std::fs::write(
        &short,
        std::fs::read_to_string(&file)
            .unwrap()
            .replace("\"max_steps\": 50000", "\"max_steps\": 500"),
    )
    .unwrap();
    let o = run(&[], &short, &dir.join("drill-short"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("raise drilling.max_steps"), "{err}");
    assert!(
        !dir.join("tri-x").exists() && !dir.join("tri-y").exists(),
        "refused before any folder is made"
    );
}

#[test]
fn a_generation_out_of_steps_says_where_it_stood_and_writes_no_specimen() {
    // seed 4 of this 10 × 12 mm cylinder settles its bonded specimen from step 38,200 and,
    // losing late floaters round after round, never comes to rest (measured: still circling at
    // 200,000); with 45,000 steps allowed it runs out in the equilibrium. The error says how far
    // from rest it was and how many grains were left, and no specimen is written
    let scratch = temp_dir("spec-steps");
    let gen = scratch.path().join("gen.json");
    std::fs::write(
        &gen,
        r#"{ "seed": 3, "material": "castlegate",
             "generate": { "shape": { "cylinder": { "radius": 0.005, "height": 0.012 } }, "isotropic_stress": 2e5,
                           "max_steps": 45000 } }"#,
    )
    .unwrap();
    let out = scratch.path().join("out");
    let o = run(&["--seed", "4"], &gen, &out);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{e}");
    for want in [
        "generation (equilibrium)",
        "max_steps = 45000",
        "the unbalanced ratio was",
        "(at most 0.01)",
        "grains left",
        "try another seed or a larger specimen",
    ] {
        assert!(e.contains(want), "no '{want}' in: {e}");
    }
    assert!(!out.join("specimen.spall").exists());
}
