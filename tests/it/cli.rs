//! The command line as a user runs it: scenarios run and write their results, earlier results
//! are not overwritten without --force, the same scenario gives bitwise the same output.

use crate::common::{spall_cmd as spall, temp_dir};
use std::path::Path;

fn run(scenario: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    spall()
        .args(["run", scenario, "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn run_writes_results_and_refuses_to_overwrite() {
    let out_dir = temp_dir("collision");
    let out = out_dir.path().join("out");
    let o = run("scenarios/collision.json", &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &summary["results"];
    assert_eq!(r["particles"], 2);
    assert_eq!(r["steps"], 6000);
    assert!(r["particle_updates_per_s"].as_f64().unwrap() > 0.0);
    assert!(r["adapter"].as_str().unwrap().len() > 3);
    // the guard's bound is in the summary (README): for these spheres (R 1 mm, E_c 7 GPa,
    // ±0.05 m/s, see guard.rs) 1.4 · ½ (2m) (0.05 + 3 v_e)² = 352.8 J, far above what they carry
    let bound = r["kinetic_energy_bound_j"].as_f64().unwrap();
    assert!((bound - 352.8).abs() < 0.1, "{bound}");
    // undamped and elastic: the spheres leave with the kinetic energy they came with,
    // 2 · ½ m v² = (4/3 π R³ ρ) v² = 2.7751e-8 J
    let m = 4.0 / 3.0 * std::f64::consts::PI * 1e-9 * 2650.0;
    let ke = r["kinetic_energy_final_j"].as_f64().unwrap();
    eprintln!(
        "kinetic energy after the collision {ke:.6e} J, before {:.6e} J",
        m * 0.05f64.powi(2)
    );
    // measured 6e-6 relative
    assert!((ke / (m * 0.05f64.powi(2)) - 1.0).abs() < 1e-4, "{ke}");
    assert_eq!(summary["inputs"]["time_step"]["fixed"], 5e-9);
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let header = hist.lines().next().unwrap();
    assert!(header.starts_with("step,time,kinetic_energy,strain_energy,p0_x"), "{header}");
    assert_eq!(hist.lines().count(), 1 + 1 + 6000 / 50);
    // the spheres bounced: their velocities reversed
    let parts = std::fs::read_to_string(out.join("particles.csv")).unwrap();
    let vx0: f64 = parts.lines().nth(1).unwrap().split(',').nth(5).unwrap().parse().unwrap();
    assert!(vx0 < -0.049, "particle 0 bounced back: vx = {vx0}");

    // a second run into the same folder is refused and leaves the results alone
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let o = run("scenarios/collision.json", &out, &[]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("already holds results") && msg.contains("--force"), "{msg}");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before);
    // --force overwrites
    let o = run("scenarios/collision.json", &out, &["--force"]);
    assert!(o.status.success());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn same_scenario_twice_gives_identical_state() {
    let a_dir = temp_dir("det-a");
    let a = a_dir.path().join("out");
    let b_dir = temp_dir("det-b");
    let b = b_dir.path().join("out");
    for out in [&a, &b] {
        let o = run("scenarios/platens.json", out, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let pa = std::fs::read(a.join("particles.csv")).unwrap();
    let pb = std::fs::read(b.join("particles.csv")).unwrap();
    assert_eq!(pa, pb, "bitwise identical final state");
    // the top platen was driven into the grains: the history reports a force on it
    let hist = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let header: Vec<&str> = hist.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "group_top_fz").unwrap();
    let last: f64 = hist.lines().last().unwrap().split(',').nth(col).unwrap().parse().unwrap();
    assert!(last > 0.1, "the grains push the top platen up: {last} N");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn bad_scenario_and_missing_file_fail_clearly() {
    let o = spall()
        .args(["run", "scenarios/does-not-exist.json", "--quiet", "--out"])
        .arg(temp_dir("missing").path().join("out"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("scenarios/does-not-exist.json") && msg.contains("No such file"),
        "{msg}"
    );
    let o = spall()
        .args([
            "check",
            "scenarios/collision.json",
            "scenarios/platens.json",
            "scenarios/compress-box.json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn adapters_lists_the_software_adapter() {
    let o = spall().args(["adapters", "--json"]).output().unwrap();
    assert!(o.status.success());
    let list: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(!list.as_array().unwrap().is_empty());
    let o = spall()
        .args(["--adapter", "no-such-gpu", "bench", "--particles", "100", "--steps", "1"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("no adapter's name contains 'no-such-gpu'"), "{msg}");
}

#[test]
fn region_measurements_go_into_the_history() {
    let out_dir = temp_dir("regions");
    let out = out_dir.path().join("out");
    let o = run("scenarios/compress-box.json", &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let header: Vec<&str> = hist.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = hist.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"))];
    for region in ["core", "inner"] {
        let n = col(&format!("{region}_porosity"));
        assert!(n > 0.3 && n < 0.55, "{region} porosity {n}");
        assert!(col(&format!("{region}_particles")) > 100.0);
        assert!(col(&format!("{region}_coordination")) > 1.0);
        // compressed by the walls: the diagonal stresses are compressive (positive)
        for s in ["sxx", "syy", "szz"] {
            assert!(col(&format!("{region}_{s}")) > 0.0, "{region} {s}");
        }
        // still being compressed at 20/s: out of balance by about a tenth (measured on
        // lavapipe: core 0.113, inner 0.148); half to twice that, where a ratio that lost its
        // contact forces (0, or infinite) or its residuals (0) falls outside
        let u = col(&format!("{region}_unbalanced"));
        assert!(u > 0.05 && u < 0.3, "{region} unbalanced ratio {u}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Writes `text` as a scenario in `dir` (paths in it relative to the project's scenarios/).
fn scenario_file(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        text.replace("data/", &format!("{}/scenarios/data/", env!("CARGO_MANIFEST_DIR"))),
    )
    .unwrap();
    p
}

#[test]
fn a_run_that_blows_up_stops_with_an_error_and_a_failed_summary() {
    let dir = temp_dir("blowup");
    // compress-box.json with a fixed step ~50x the critical one (issue: ended with exit 0 and a
    // kinetic energy of 1.2e21 J); measured on lavapipe: stopped at step 5, particle moving at
    // ~900 m/s
    let text = std::fs::read_to_string("scenarios/compress-box.json").unwrap().replace(
        r#""time_step": { "auto": { "safety": 0.8, "max": 1e-6 } }"#,
        r#""time_step": { "fixed": 5e-7 }"#,
    );
    assert!(text.contains("5e-7"));
    let s = scenario_file(dir.path(), "blowup.json", &text);
    let out = dir.path().join("out");
    let o = run(s.to_str().unwrap(), &out, &[]);
    assert!(!o.status.success(), "a blow-up must not exit 0");
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("the simulation blew up at step") && msg.contains("moved more than its radius"),
        "{msg}"
    );
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    let step = summary["steps_done"].as_u64().unwrap();
    assert!(step > 0 && step < 100, "stopped within the first submission: step {step}");
    assert!(out.join("history.csv").exists(), "what it has is written");

    // a modulus the kernels' f32 turns into 0 (0/0 stiffnesses, NaN velocities: the issue's
    // case) is refused before the run; the guard's NaN path is tested from the library
    // (guard::nan_velocities_stop_the_run)
    let text = std::fs::read_to_string("scenarios/compress-box.json")
        .unwrap()
        .replace("\"modulus\": 7e9", "\"modulus\": 1e-300");
    let s = scenario_file(dir.path(), "nan.json", &text);
    let o = run(s.to_str().unwrap(), &dir.path().join("out-nan"), &[]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("material.contact.linear.modulus: must be in [1000, 1e14] (got 1e-300)"),
        "{msg}"
    );
}

#[test]
fn particles_starting_on_top_of_each_other_are_refused_unless_allowed() {
    let dir = temp_dir("overlap");
    let text = r#"{
  "material": { "contact": { "linear": { "modulus": 7e9 } } },
  "particles": { "list": [ { "pos": [0, 0, 0], "radius": 0.001 }, { "pos": [0.0001, 0, 0], "radius": 0.001 } ] },
  "time_step": { "fixed": 1e-9 },
  "steps": 10
}"#;
    let s = scenario_file(dir.path(), "overlap.json", text);
    let o = run(s.to_str().unwrap(), &dir.path().join("out"), &[]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("particles 0 and 1 overlap by 1.900e-3 m at the start, 190% of the smaller radius (at most 25%)")
            && msg.contains("--allow-overlap"),
        "{msg}"
    );
    // allowed: it runs (and the guard stops it if it blows apart)
    let o = run(s.to_str().unwrap(), &dir.path().join("out2"), &["--allow-overlap"]);
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(!msg.contains("--allow-overlap"), "{msg}");
    // 10 steps of 1 ns push the pair apart far slower than the guard's limit
    assert!(o.status.success(), "{msg}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("out2/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["results"]["steps"], 10, "{summary}");
}

#[test]
fn a_fixed_step_over_twice_the_critical_one_is_refused_at_the_first_row() {
    // collision.json's spheres (R 1 mm, ρ 2650, E_c 7 GPa, kn/ks 1), free: the critical step is
    // the rotational one, sqrt(I / k_r) = sqrt(0.4 m R² / (k_s R²)) = sqrt(0.4 · 1.110e-5 kg /
    // 2.8e7 N/m) = 3.982e-7 s; 1.5e-6 s is 3.8 times that. One step per row: the check comes
    // after step 1, long before the spheres meet
    let dir = temp_dir("unstable-dt");
    let text = std::fs::read_to_string("scenarios/collision.json")
        .unwrap()
        .replace(r#""time_step": { "fixed": 5e-9 }"#, r#""time_step": { "fixed": 1.5e-6 }"#)
        .replace(r#""steps_per_submit": 100"#, r#""steps_per_submit": 1"#)
        .replace(r#""history_every": 50"#, r#""history_every": 1"#);
    assert!(text.contains("1.5e-6") && text.contains(r#""history_every": 1,"#), "{text}");
    let s = scenario_file(dir.path(), "dt.json", &text);
    let out = dir.path().join("out");
    let o = run(s.to_str().unwrap(), &out, &[]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("time_step.fixed: 1.5e-6 s is more than twice the critical time step 3.982e-7 s of this packing"),
        "{msg}"
    );
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        (summary["status"].as_str(), summary["steps_done"].as_u64()),
        (Some("failed"), Some(1))
    );
}

#[test]
fn a_forced_run_marks_the_folder_incomplete_until_it_ends() {
    let dir = temp_dir("stale");
    let out = dir.path().join("out");
    let o = run("scenarios/collision.json", &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("INCOMPLETE").exists(), "a finished run leaves no marker");
    // a second run over it with --force, killed as soon as it has started: the earlier results
    // are still there, and marked
    let mut child = spall()
        .args(["run", "scenarios/compress-box.json", "--quiet", "--force", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !out.join("INCOMPLETE").exists() && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let marker = std::fs::read_to_string(out.join("INCOMPLETE")).expect("the marker stays after a kill");
    assert!(marker.contains("incomplete or an earlier run's"), "{marker}");
    assert!(out.join("summary.json").exists());
    // the next run that ends clears the marker and the files it did not write (an events.csv of
    // an earlier bonded run here)
    std::fs::write(out.join("events.csv"), "step,time,kind\n").unwrap();
    let o = run("scenarios/collision.json", &out, &["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("INCOMPLETE").exists());
    assert!(!out.join("events.csv").exists(), "a stale result file is left beside new ones");
    assert!(out.join("particles.csv").exists() && out.join("history.csv").exists());
}

#[test]
fn a_specimen_file_with_particles_on_top_of_each_other_is_refused() {
    // a state file (of kind specimen) holding two spheres 0.1 mm apart, R 1 mm
    let dir = temp_dir("spec-overlap");
    let ps = [
        spall::ParticleInit::new(glam::DVec3::ZERO, 1e-3),
        spall::ParticleInit::new(glam::DVec3::new(1e-4, 0.0, 0.0), 1e-3),
    ];
    let cfg = spall::SimConfig {
        material: spall::Material::linear(7e9, 1.0, 0.5, 2650.0, 0.7),
        time_step: spall::TimeStep::Fixed(1e-9),
        ..Default::default()
    };
    let sim = spall::Simulation::new(crate::common::gpu(), &ps, &[], cfg).unwrap();
    let spec = dir.path().join("spec.spall");
    spall::state::State::of(&sim, "specimen", serde_json::json!({}))
        .unwrap()
        .save(&spec)
        .unwrap();
    let text = format!(r#"{{ "particles": {{ "specimen": "{}" }}, "steps": 10 }}"#, spec.display());
    let s = scenario_file(dir.path(), "run.json", &text);
    let o = run(s.to_str().unwrap(), &dir.path().join("out"), &[]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("particles 0 and 1 overlap by 1.900e-3 m at the start") && msg.contains("--allow-overlap"),
        "{msg}"
    );
    assert!(!dir.path().join("out").join("summary.json").exists());
}

#[test]
fn every_shipped_scenario_passes_the_check_and_the_bonded_one_runs() {
    let shipped: Vec<_> = std::fs::read_dir("scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    assert!(shipped.len() >= 8, "{shipped:?}");
    for s in &shipped {
        let o = spall().arg("check").arg(s).output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && out.contains(": ok ("),
            "{}: {out}{}",
            s.display(),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // bonded-ucs.json as shipped, its first 3,000 steps (of 12,000): the platens load the block
    // along z, equal and opposite, and the bonds are all accounted for
    let dir = temp_dir("shipped-ucs");
    let text = std::fs::read_to_string("scenarios/bonded-ucs.json")
        .unwrap()
        .replace("\"steps\": 12000", "\"steps\": 3000");
    assert!(text.contains("\"steps\": 3000"));
    let s = scenario_file(dir.path(), "ucs.json", &text);
    let out = dir.path().join("out");
    let o = run(s.to_str().unwrap(), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let header: Vec<&str> = hist.lines().next().unwrap().split(',').collect();
    let row = |line: &str| -> Vec<f64> { line.split(',').map(|v| v.parse().unwrap()).collect() };
    let (first, last) = (row(hist.lines().nth(1).unwrap()), row(hist.lines().last().unwrap()));
    let col = |r: &[f64], name: &str| r[header.iter().position(|h| *h == name).unwrap()];
    let (f0, f1) = (col(&last, "wall0_fz"), col(&last, "wall1_fz"));
    // measured on lavapipe: -533 N and +487 N (still loading: the platens' forces differ by
    // the block's inertia, 9%); equal within 25%
    eprintln!("platen forces after 3,000 steps: {f0:.1} N, {f1:.1} N");
    assert!(f0 < -100.0 && f1 > 100.0 && crate::common::rel(-f0, f1) < 0.25, "{f0}, {f1}");
    assert!(col(&last, "core_szz") > 5.0 * col(&last, "core_sxx").abs(), "loaded along z");
    let bonds = |r: &[f64]| col(r, "bonds_intact") + col(r, "broken_tension") + col(r, "broken_shear");
    assert_eq!(bonds(&first), bonds(&last));
    assert!(col(&first, "bonds_intact") > 2000.0);
}

/// A lattice of 4 x 4 x 4 spheres of 0.5 mm pressed 1 µm into each other, as a peers' packing CSV.
fn write_lattice_packing(path: &std::path::Path) {
    let mut s = String::from("x,y,z,radius\n");
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                let p = |n: i32| 0.5e-3 + n as f64 * 0.999e-3;
                s.push_str(&format!("{:.9e},{:.9e},{:.9e},5e-4\n", p(i), p(j), p(k)));
            }
        }
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn bench_runs_a_peer_script_back_to_back_and_reports_the_ratio() {
    // a stand-in for shared/peers/compare-liggghts.sh: records its arguments and prints one
    // result line per run as the real script does
    let dir = temp_dir("peers");
    let peers = dir.path();
    write_lattice_packing(&peers.join("lattice.csv"));
    let script = r#"#!/usr/bin/env bash
echo "$@" > "$(dirname "$0")/args.txt"
echo 'log noise that is not a result'
echo '{"peer": "liggghts", "version": "stand-in", "mpi_ranks": 2, "particle_updates_per_s": 1000.0, "contacts_start": 144, "contacts_end": 100, "bonds": 0}'
"#;
    std::fs::write(peers.join("compare-liggghts.sh"), script).unwrap();
    let bench = |extra: &[&str]| {
        spall()
            .args(["bench", "--steps", "20", "--compare", "liggghts", "--peers"])
            .arg(peers)
            .arg("--packing")
            .arg(peers.join("lattice.csv"))
            .args(extra)
            .output()
            .unwrap()
    };
    let o = bench(&["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(std::fs::read_to_string(peers.join("args.txt")).unwrap().trim(), "lattice.csv 20");
    let runs = v["peers"].as_array().unwrap();
    assert_eq!(runs.len(), 1, "{v}");
    assert_eq!(runs[0]["particle_updates_per_s"].as_f64(), Some(1000.0));
    // 144 touching pairs of the lattice (3 x 4 x 4 along each axis), all kept at the start
    assert_eq!(v["particles"].as_u64(), Some(64));
    assert_eq!(v["contacts_start"].as_u64(), Some(144), "{v}");
    assert!(v["contact_modulus_from"].as_str().unwrap().starts_with("Hertz-matched"), "{v}");
    // E_c = E* √(U/R*) / 3 for equal overlaps U = 1 µm, R* = 0.25 mm: 7e9/1.875 · √0.004 / 3
    let e_c = v["contact_modulus"].as_f64().unwrap();
    let expect = 7e9 / 1.875 * (1e-6f64 / 0.25e-3).sqrt() / 3.0;
    assert!((e_c / expect - 1.0).abs() < 1e-6, "E_c {e_c} vs {expect}");
    // the text report gives the ratio
    let text = String::from_utf8_lossy(&bench(&[]).stdout).to_string();
    assert!(text.contains("spall/peer"), "{text}");
}

#[test]
fn bench_refuses_a_peer_it_cannot_run_and_a_bad_modulus() {
    let dir = temp_dir("peers-bad");
    let packing = dir.path().join("lattice.csv");
    write_lattice_packing(&packing);
    let err = |args: &[&std::ffi::OsStr]| {
        let o = spall().arg("bench").args(args).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let compare = |peers: &std::path::Path| {
        let args = [
            os("--steps"),
            os("2"),
            os("--compare"),
            os("liggghts"),
            os("--peers"),
            peers.into(),
            os("--packing"),
            packing.clone().into(),
        ];
        err(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>())
    };
    // no script in the peers' folder
    let msg = compare(dir.path());
    assert!(msg.contains("no peer script at") && msg.contains("compare-liggghts.sh"), "{msg}");
    // a packing outside the peers' folder
    let peers = temp_dir("peers-other");
    std::fs::write(peers.path().join("compare-liggghts.sh"), "exit 0\n").unwrap();
    let msg = compare(peers.path());
    assert!(msg.contains("--compare needs --packing to be one of the packings in"), "{msg}");
    // a comparison needs a packing
    let msg = err(&[&os("--compare"), &os("liggghts")]);
    assert!(msg.contains("--packing"), "{msg}");
    let msg = err(&[&os("--contact-modulus"), &os("0"), &os("--steps"), &os("1")]);
    assert!(msg.contains("--contact-modulus must be in [1e3, 1e13] Pa (got 0)"), "{msg}");
}
