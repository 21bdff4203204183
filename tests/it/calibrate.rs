//! `spall calibrate` end to end on the small Castlegate cylinder (scenarios/data, 426 grains):
//! the synthetic-truth recovery, an unreachable target, and bad calibration files. Each run is
//! a UCS and a test at σ3 = 2.41 MPa, loaded fast (40/s, to 0.8% axial strain): about 16 s on
//! lavapipe.

use crate::common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn specimen() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/data/castlegate-cylinder-small.spall")
}

fn base(dir: &Path, confining: &str) -> PathBuf {
    let p = dir.join("base.json");
    std::fs::write(
        &p,
        format!(
            r#"{{ "name": "calibration base",
                 "triaxial": {{ "specimen": "{}", "confining": {confining}, "strain_rate": 40,
                                "axial_strain_max": 0.008, "stop_after_drop": 0.1, "history_every": 20 }} }}"#,
            specimen().display()
        ),
    )
    .unwrap();
    p
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

fn test_at(s: &Value, s3: f64) -> &Value {
    s["results"]["tests"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["confinement"].as_f64() == Some(s3))
        .unwrap()
}

#[test]
fn calibration_recovers_a_synthetic_truth_from_parameters_30_to_50_percent_off() {
    let dir = temp_dir("calibrate-truth");
    let b = base(dir.path(), "[0, 2.41e6]");
    // the truth: the specimen's own Castlegate parameters (E_c 7 GPa, k_n/k_s 0.2, S̄n 400 MPa)
    let truth_out = dir.path().join("truth");
    let o = spall_cmd()
        .arg("run")
        .arg(&b)
        .arg("--quiet")
        .arg("--out")
        .arg(&truth_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = json(&truth_out.join("summary.json"));
    let e_true = test_at(&truth, 2.41e6)["properties"]["young"].as_f64().unwrap();
    let nu_true = test_at(&truth, 2.41e6)["properties"]["poisson"].as_f64().unwrap();
    let ucs_true = test_at(&truth, 0.0)["properties"]["peak"].as_f64().unwrap();
    eprintln!("truth: E {e_true:.4e} Pa, ν {nu_true:.4}, UCS {ucs_true:.4e} Pa");
    // from E_c 36% low, k_n/k_s 50% high, strengths 35% low
    let f = dir.path().join("truth-cal.json");
    std::fs::write(
        &f,
        format!(
            r#"{{ "name": "synthetic truth", "base": "base.json", "material_name": "truth-calibrated",
                 "targets": [
                   {{ "property": "young", "confinement": 2.41e6, "value": {e_true}, "tolerance": 0.03 }},
                   {{ "property": "poisson", "confinement": 2.41e6, "value": {nu_true}, "tolerance": 0.02 }},
                   {{ "property": "ucs", "value": {ucs_true}, "tolerance": 0.05 }} ],
                 "parameters": {{
                   "contact_modulus": {{ "range": [1e9, 3e10], "start": 4.5e9 }},
                   "contact_stiffness_ratio": {{ "range": [0.05, 2.0], "start": 0.3 }},
                   "bond_strength_scale": {{ "range": [0.2, 5.0], "start": 0.65 }} }},
                 "budget": {{ "runs": 14 }} }}"#
        ),
    )
    .unwrap();
    let out = dir.path().join("cal");
    let o = spall_cmd().arg("calibrate").arg(&f).arg("--out").arg(&out).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    eprintln!("{stderr}\n{stdout}");
    assert!(o.status.success(), "{stderr}");
    // while a run goes on, each test it finishes is said, with the one at the start's peak
    let start_ucs = json(&out.join("runs/run-000/summary.json"))["results"]["tests"][0]["properties"]["peak"]
        .as_f64()
        .unwrap();
    let line = format!("run-000: test 1 done (σ3 0.00 MPa: peak {:.2} MPa at", start_ucs / 1e6);
    assert!(stderr.contains(&line), "no '{line}' in:\n{stderr}");
    assert!(stderr.contains("run-000: test 2 done (σ3 2.41 MPa: peak "), "{stderr}");
    assert_eq!(stderr.matches("run-000: test ").count(), 2, "{stderr}");
    let s = json(&out.join("summary.json"));
    let r = &s["results"];
    assert_eq!(r["status"], "converged");
    let runs = r["runs"].as_u64().unwrap();
    assert!((2..=14).contains(&runs), "{runs} runs");
    // the achieved values, against the measured truth
    let achieved = |k: usize| r["targets"][k]["achieved"].as_f64().unwrap();
    assert!((achieved(0) / e_true - 1.0).abs() <= 0.03, "E {} vs {e_true}", achieved(0));
    assert!((achieved(1) - nu_true).abs() <= 0.02, "ν {} vs {nu_true}", achieved(1));
    assert!((achieved(2) / ucs_true - 1.0).abs() <= 0.05, "UCS {} vs {ucs_true}", achieved(2));
    // E_c, which alone sets E, comes back to the truth's 7 GPa from 36% low (measured 7.33 GPa,
    // +4.7%). The other two are not identifiable on this 410-grain specimen and are not asserted:
    // ν is within its 0.02 at k_n/k_s 0.3 (the truth's 0.2), and the strengths move the UCS
    // little here (× 0.65 → × 0.57 took it from 3.99 to 3.85 MPa, the truth's 3.73 at × 1), so
    // the run that meets it stops at × 0.57
    let ec = r["parameters"][0][1].as_f64().unwrap();
    assert!(rel(ec, 7e9) < 0.1, "E_c {ec}");
    // the log: one row per run, and the plot
    let rows = std::fs::read_to_string(out.join("iterations.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows as u64, runs);
    assert!(std::fs::read(out.join("convergence.png")).unwrap().starts_with(b"\x89PNG"));
    // the material file: the specimen's material with the calibrated E_c, usable by path and by name
    let m = json(&out.join("material.json"));
    assert_eq!(m["name"], "truth-calibrated");
    assert_eq!(m["material"]["contact"]["linear"]["modulus"].as_f64(), Some(ec));
    assert_eq!(
        m["calibration"]["specimen"].as_str(),
        Some(specimen().display().to_string().as_str())
    );
    std::fs::create_dir_all(dir.path().join("materials")).unwrap();
    std::fs::copy(out.join("material.json"), dir.path().join("materials/truth-calibrated.json")).unwrap();
    for name in [out.join("material.json").display().to_string(), "truth-calibrated".into()] {
        let g = dir.path().join("gen.json");
        std::fs::write(
            &g,
            format!(
                r#"{{ "material": "{name}", "generate": {{ "shape": {{ "cylinder": {{ "radius": 0.007, "height": 0.018 }} }}, "isotropic_stress": 2e5 }} }}"#
            ),
        )
        .unwrap();
        let o = spall_cmd().arg("check").arg(&g).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    }
    // deterministic: resumed, it makes the same decisions from the same runs, bitwise; its last
    // run, interrupted after its first test, keeps that test and runs only the second
    let last = out.join(format!("runs/run-{:03}", runs - 1));
    let mut prog = json(&last.join("progress.json"));
    assert_eq!(prog["tests"].as_array().unwrap().len(), 2);
    prog["tests"].as_array_mut().unwrap().truncate(1);
    std::fs::write(last.join("progress.json"), prog.to_string()).unwrap();
    std::fs::remove_file(last.join("summary.json")).unwrap();
    let o = spall_cmd()
        .arg("calibrate")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .arg("--resume")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let name = format!("run-{:03}", runs - 1);
    assert!(
        stderr.contains(&format!("{name}: 1 test(s) kept from the interrupted attempt")),
        "{stderr}"
    );
    assert_eq!(stderr.matches(&format!("{name}: test 2 done")).count(), 1, "{stderr}");
    assert_eq!(
        stderr.matches(": test ").count(),
        1,
        "only the interrupted run's second test runs:\n{stderr}"
    );
    let again = json(&out.join("summary.json"));
    assert_eq!(again["results"]["parameters"], r["parameters"]);
    assert_eq!(again["results"]["runs"], r["runs"]);
}

#[test]
fn an_unreachable_target_ends_with_a_report_naming_it_and_the_closest_value() {
    let dir = temp_dir("calibrate-unreachable");
    base(dir.path(), "[2.41e6]");
    let f = dir.path().join("cal.json");
    std::fs::write(
        &f,
        r#"{ "base": "base.json",
             "targets": [ { "property": "young", "value": 100e9, "tolerance": 0.05 } ],
             "parameters": { "contact_modulus": { "range": [2e9, 1e10] } },
             "budget": { "runs": 10 } }"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = spall_cmd().arg("calibrate").arg(&f).arg("--out").arg(&out).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(!o.status.success(), "a missed target fails the command: {stdout}");
    assert!(
        stdout.contains("not reachable") && stdout.contains("closest value reached"),
        "{stdout}"
    );
    assert!(stderr.contains("young") && stderr.contains("missed"), "{stderr}");
    let s = json(&out.join("summary.json"));
    let r = &s["results"];
    assert_eq!(s["status"], "missed");
    assert_eq!(r["targets"][0]["status"], "not reachable");
    // the start, then E_c at the upper end of its range: no loop
    assert_eq!(r["runs"].as_u64(), Some(2), "{}", r);
    // the second run went to the end of E_c's range
    let log = std::fs::read_to_string(out.join("iterations.csv")).unwrap();
    let last = log.lines().nth(2).unwrap();
    assert_eq!(last.split(',').nth(2).unwrap().parse::<f64>().unwrap(), 1e10, "{log}");
    assert!(r["targets"][0]["note"]
        .as_str()
        .unwrap()
        .contains("contact_modulus at the upper end"));
}

#[test]
fn a_target_that_does_not_respond_to_its_parameter_is_reported_flat_after_two_runs() {
    // the quick cylinder's bonds do not percolate (0.72 per grain): with strengths ×4 none
    // breaks before 0.8% strain, and ×16 leaves the UCS where it was (measured 5.060 MPa both)
    let dir = temp_dir("calibrate-flat");
    base(dir.path(), "[0]");
    let f = dir.path().join("cal.json");
    std::fs::write(
        &f,
        r#"{ "base": "base.json",
             "targets": [ { "property": "ucs", "value": 30e6, "tolerance": 0.05 } ],
             "parameters": { "bond_strength_scale": { "range": [1, 64], "start": 4 } },
             "budget": { "runs": 10 } }"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = spall_cmd().arg("calibrate").arg(&f).arg("--out").arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "a missed target fails the command: {stdout}");
    let s = json(&out.join("summary.json"));
    let r = &s["results"];
    assert_eq!(r["targets"][0]["status"], "not reachable", "{r}");
    let note = r["targets"][0]["note"].as_str().unwrap();
    assert!(note.contains("does not respond to bond_strength_scale"), "{note}");
    assert!(note.contains("closest value reached"), "{note}");
    // the start and one Newton step (×4, the largest): then no chase, no joint stage
    assert_eq!(r["runs"].as_u64(), Some(2), "{r}");
    assert_eq!(r["stopped"], "no target is left that the parameters can reach", "{r}");
}

#[test]
fn a_calibration_on_two_seeds_makes_two_packings_and_judges_their_mean() {
    // the base makes a small cylinder, once per seed (OUT/specimen-seed-S); every run is made on
    // both and judged on the means, φ on one fit through both specimens' peaks. The starts
    // default to the generated material's values (Castlegate: E_c 7 GPa, not the range's
    // middle), and an OUT given relative to the working folder still reaches the specimens
    let dir = temp_dir("calibrate-generated");
    std::fs::write(
        dir.path().join("gen.json"),
        r#"{ "seed": 3, "material": "castlegate",
             "generate": { "shape": { "cylinder": { "radius": 0.005, "height": 0.012 } }, "isotropic_stress": 2e5 } }"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("base.json"),
        r#"{ "triaxial": { "specimen": { "generate": "gen.json" }, "confining": [0, 2.41e6], "strain_rate": 40,
                          "axial_strain_max": 0.004, "history_every": 20 } }"#,
    )
    .unwrap();
    let cal = |seeds: &str| {
        format!(
            r#"{{ "base": "base.json", "seeds": {seeds},
                 "targets": [ {{ "property": "young", "confinement": 2.41e6, "value": 2e9, "tolerance": 1 }},
                              {{ "property": "friction_angle", "value": 30, "tolerance": 45 }} ],
                 "parameters": {{ "contact_modulus": {{ "range": [1e9, 1e11] }} }},
                 "budget": {{ "runs": 2 }} }}"#
        )
    };
    // a command refused with an error holding every `want`
    let refused = |args: &[&str], want: &[&str]| {
        let o = spall_cmd().current_dir(dir.path()).args(args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && want.iter().all(|w| e.contains(w)), "{args:?}: {e}");
    };
    // a seed twice is refused by name; `spall run --seed` refuses a test, which has no seed
    std::fs::write(dir.path().join("twice.json"), cal("[3, 5, 3]")).unwrap();
    refused(&["check", "twice.json"], &["seeds[2]", "appears twice"]);
    refused(&["run", "base.json", "--seed", "4", "--out", "nope"], &["--seed", "triaxial"]);
    assert!(!dir.path().join("nope").exists());
    let collision = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios/collision.json")
        .display()
        .to_string();
    refused(
        &[
            "run",
            &collision,
            "--seed",
            "2",
            "--resume",
            "nope/checkpoint.spall",
            "--out",
            "nope",
        ],
        &["--seed", "with --resume"],
    );
    assert!(!dir.path().join("nope").exists());

    // (seed 4 does not make this 10 × 12 mm cylinder: its late floaters go in 7 rounds, 141 grains
    // to about 80, and the rest never comes to rest)
    std::fs::write(dir.path().join("cal.json"), cal("[3, 5]")).unwrap();
    let o = spall_cmd().current_dir(dir.path()).args(["check", "cal.json"]).output().unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("on the mean of 2 packings: seeds [3, 5]"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let o = spall_cmd()
        .current_dir(dir.path())
        .args(["calibrate", "cal.json", "--out", "out", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("out");
    // two packings: the seed recorded in each generation's summary, different specimens
    let mut grains = Vec::new();
    for seed in [3, 5] {
        let g = json(&out.join(format!("specimen-seed-{seed}/summary.json")));
        assert_eq!(g["inputs"]["seed"].as_u64(), Some(seed), "{}", g["inputs"]);
        grains.push(std::fs::read(out.join(format!("specimen-seed-{seed}/specimen.spall"))).unwrap());
    }
    assert_ne!(grains[0], grains[1], "the two seeds made the same specimen");
    let s = json(&out.join("summary.json"));
    let r = &s["results"];
    assert_eq!(r["status"], "converged", "{r}");
    assert_eq!(r["runs"].as_u64(), Some(1), "{r}");
    assert_eq!(r["specimens"].as_u64(), Some(2), "{r}");
    assert_eq!(r["parameters"][0][1].as_f64(), Some(7e9), "the start is the specimen's E_c: {r}");
    // the means, from the two runs' own summaries
    let runs: Vec<Value> = [3, 5]
        .iter()
        .map(|seed| json(&out.join(format!("runs/run-000-seed-{seed}/summary.json"))))
        .collect();
    let e: Vec<f64> = runs
        .iter()
        .map(|s| test_at(s, 2.41e6)["properties"]["young"].as_f64().unwrap())
        .collect();
    let got = r["targets"][0]["achieved"].as_f64().unwrap();
    eprintln!("E on the two packings {e:?}, mean {got}");
    assert!(rel(got, 0.5 * (e[0] + e[1])) < 1e-12, "E {got} against {e:?}");
    let sd = r["targets"][0]["spread"].as_f64().unwrap();
    assert!(rel(sd, (e[0] - e[1]).abs() / 2f64.sqrt()) < 1e-9, "sd {sd} against {e:?}");
    // φ: the least-squares line σ1 = m σ3 + b through all four peaks, tan²(45° + φ/2) = m
    let pts: Vec<(f64, f64)> = runs
        .iter()
        .flat_map(|s| [0.0, 2.41e6].map(|c| (c, test_at(s, c)["properties"]["peak"].as_f64().unwrap())))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let m = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let phi = 2.0 * m.sqrt().atan().to_degrees() - 90.0;
    let got = r["targets"][1]["achieved"].as_f64().unwrap();
    eprintln!("peaks {pts:?}: φ {got} against {phi} by hand");
    assert!((got - phi).abs() < 1e-6, "φ {got} against {phi}");
    let own: Vec<f64> = runs
        .iter()
        .map(|s| s["results"]["mohr_coulomb"]["friction_angle"].as_f64().unwrap())
        .collect();
    assert!(
        own.iter().all(|&f| (f - got).abs() > 1e-9),
        "the pooled fit is one specimen's own: {own:?}"
    );
    // the log has the spread, the material file both specimens and their seeds
    let head = std::fs::read_to_string(out.join("iterations.csv")).unwrap();
    assert!(head.lines().next().unwrap().contains("young_at_s3_2.41_MPa_sd"), "{head}");
    let mat = json(&out.join("material.json"));
    assert_eq!(mat["calibration"]["seeds"], serde_json::json!([3, 5]));
    assert_eq!(mat["calibration"]["specimens"].as_array().map(|a| a.len()), Some(2));
    // resumed, it reads both specimens' runs again and runs nothing: the same result, bitwise
    let stamp = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let before = stamp(&out.join("runs/run-000-seed-5/summary.json"));
    let o = spall_cmd()
        .current_dir(dir.path())
        .args(["calibrate", "cal.json", "--out", "out", "--quiet", "--resume"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = json(&out.join("summary.json"));
    assert_eq!(again["results"]["targets"], r["targets"]);
    assert_eq!(stamp(&out.join("runs/run-000-seed-5/summary.json")), before, "a run was made again");
    // a cluster's round needs the specimens first: the error says how to make each
    refused(
        &["calibrate", "cal.json", "--out", "elsewhere", "--emit-slurm", "slurm"],
        &["--emit-slurm", "--seed 3", "--resume --emit-slurm"],
    );
}

#[test]
fn bad_calibrations_are_refused_by_name() {
    let dir = temp_dir("calibrate-bad");
    base(dir.path(), "[0, 2.41e6]");
    // `spall check` on a calibration file of the base and `fields`: (passed, stdout, stderr)
    let checked = |fields: &str| -> (bool, String, String) {
        let f = dir.path().join("cal.json");
        std::fs::write(&f, format!(r#"{{ "base": "base.json", {fields} }}"#)).unwrap();
        let o = spall_cmd().arg("check").arg(&f).output().unwrap();
        let txt = |b: &[u8]| String::from_utf8_lossy(b).to_string();
        (o.status.success(), txt(&o.stdout), txt(&o.stderr))
    };
    let check = |targets: &str, params: &str| -> String {
        let (ok, _, e) = checked(&format!(r#""targets": [{targets}], "parameters": {{ {params} }}"#));
        assert!(!ok, "accepted: {targets} / {params}");
        e
    };
    let ok_t = r#"{ "property": "ucs", "value": 5e6, "tolerance": 0.05 }"#;
    let ok_p = r#""bond_strength_scale": { "range": [0.5, 2] }"#;
    let e = check(r#"{ "property": "strength", "value": 5e6, "tolerance": 0.05 }"#, ok_p);
    assert!(
        e.contains("targets[0].property") && e.contains("unknown property 'strength'"),
        "{e}"
    );
    let e = check(r#"{ "property": "ucs", "value": 5e6, "tolerance": 0 }"#, ok_p);
    assert!(e.contains("targets[0].tolerance") && e.contains("must be in (0, 1]"), "{e}");
    // a tolerance as wide as the quantity, and values no rock has
    let e = check(r#"{ "property": "ucs", "value": 5e6, "tolerance": 1e9 }"#, ok_p);
    assert!(e.contains("targets[0].tolerance: 1000000000 must be in (0, 1]"), "{e}");
    let e = check(r#"{ "property": "friction_angle", "value": 200, "tolerance": 2 }"#, ok_p);
    assert!(
        e.contains("targets[0].value: 200 is not a value of friction_angle (between 0 and 90)"),
        "{e}"
    );
    let e = check(
        r#"{ "property": "poisson", "confinement": 2.41e6, "value": -3, "tolerance": 0.03 }"#,
        ok_p,
    );
    assert!(
        e.contains("targets[0].value: -3 is not a value of poisson (between -1 and 0.5)"),
        "{e}"
    );
    let e = check(
        r#"{ "property": "poisson", "confinement": 2.41e6, "value": 0.2, "tolerance": 0.9 }"#,
        ok_p,
    );
    assert!(e.contains("targets[0].tolerance: 0.9 must be in (0, 0.5]"), "{e}");
    // a range beyond what the parameter may be is refused by the calibration's own field, not
    // by the run it would make
    let e = check(ok_t, r#""bonded_fraction": { "range": [0.5, 1.5] }"#);
    assert!(
        e.contains("parameters.bonded_fraction.range: [0.5, 1.5] goes outside what bonded_fraction may be, [1e-3, 1e0]"),
        "{e}"
    );
    let e = check(ok_t, r#""friction": { "range": [0.1, 500] }"#);
    assert!(e.contains("parameters.friction.range") && e.contains("goes outside"), "{e}");
    let e = check(r#"{ "property": "ucs", "value": 5e6, "tolerance": -0.1 }"#, ok_p);
    assert!(e.contains("targets[0].tolerance"), "{e}");
    let e = check(ok_t, r#""contact_modulus": { "range": [5e9, 5e9] }"#);
    assert!(e.contains("parameters.contact_modulus.range") && e.contains("is empty"), "{e}");
    let e = check(ok_t, r#""contact_modulus": { "range": [0, 5e9] }"#);
    assert!(e.contains("parameters.contact_modulus.range") && e.contains("> 0"), "{e}");
    let e = check(ok_t, r#""stiffness": { "range": [1, 2] }"#);
    assert!(e.contains("parameters.stiffness") && e.contains("unknown parameter"), "{e}");
    let e = check(ok_t, r#""friction": { "range": [0.5, 2], "start": 3 }"#);
    assert!(e.contains("parameters.friction.start") && e.contains("outside the range"), "{e}");
    let e = check(
        r#"{ "property": "young", "confinement": 5e6, "value": 5e9, "tolerance": 0.05 }"#,
        ok_p,
    );
    assert!(
        e.contains("targets[0].confinement") && e.contains("not one of the base's confining"),
        "{e}"
    );
    let e = check(r#"{ "property": "young", "value": 5e9, "tolerance": 0.05 }"#, ok_p);
    assert!(e.contains("targets[0].confinement") && e.contains("say which test"), "{e}");
    let e = check(ok_t, "");
    assert!(e.contains("parameters") && e.contains("at least one parameter"), "{e}");
    // seeds need a base that generates its specimen: this one names a file
    let (ok, _, e) = checked(&format!(r#""seeds": [1, 2], "targets": [{ok_t}], "parameters": {{ {ok_p} }}"#));
    assert!(!ok && e.contains("seeds") && e.contains("generates its specimen"), "{e}");
    // the file's own one-to-one pairs: each names a target and a parameter of the file, each
    // parameter once, with a prior the thesis' order gives or the file does
    let pairs = |pairs: &str| -> (bool, String, String) {
        checked(&format!(
            r#""targets": [{ok_t}, {{ "property": "young", "confinement": 2.41e6, "value": 5e9, "tolerance": 0.1 }}],
               "parameters": {{ {ok_p}, "bonded_fraction": {{ "range": [0.2, 0.9] }}, "contact_modulus": {{ "range": [1e9, 5e10] }} }},
               "pairs": [{pairs}]"#
        ))
    };
    let (ok, _, e) = pairs(r#"{ "property": "cohesion", "parameter": "bonded_fraction" }"#);
    assert!(
        !ok && e.contains("pairs[0].property") && e.contains("'cohesion' is not a target"),
        "{e}"
    );
    let (ok, _, e) = pairs(r#"{ "property": "ucs", "parameter": "friction" }"#);
    assert!(
        !ok && e.contains("pairs[0].parameter") && e.contains("'friction' is not one of"),
        "{e}"
    );
    let (ok, _, e) = pairs(
        r#"{ "property": "ucs", "parameter": "bonded_fraction" }, { "property": "young", "confinement": 2.41e6, "parameter": "bonded_fraction" }"#,
    );
    assert!(
        !ok && e.contains("pairs[1].parameter") && e.contains("serves ucs at σ3 = 0 MPa already"),
        "{e}"
    );
    let (ok, _, e) = pairs(r#"{ "property": "young", "confinement": 2.41e6, "parameter": "bond_strength_scale" }"#);
    assert!(!ok && e.contains("pairs[0].sensitivity") && e.contains("missing"), "{e}");
    let (ok, _, e) = pairs(r#"{ "property": "ucs", "parameter": "bonded_fraction", "sensitivity": 0 }"#);
    assert!(!ok && e.contains("pairs[0].sensitivity") && e.contains("not 0"), "{e}");
    let (ok, _, e) = pairs("");
    assert!(!ok && e.contains("pairs") && e.contains("empty"), "{e}");
    let pairing = |how: &str| -> String {
        let (ok, _, e) = checked(&format!(r#""targets": [{ok_t}], "parameters": {{ {ok_p} }}, {how}"#));
        assert!(!ok, "accepted: {how}");
        e
    };
    let e = pairing(r#""pairing": "guessed""#);
    assert!(
        e.contains("pairing") && e.contains("'guessed'") && e.contains("\"measured\""),
        "{e}"
    );
    let e = pairing(r#""pairing": "measured", "pairs": [{ "property": "ucs", "parameter": "bond_strength_scale" }]"#);
    assert!(e.contains("pairing") && e.contains("one or the other"), "{e}");
    // a good list is taken in its order, the rest of the targets left to the joint stage
    let (ok, out, e) = pairs(r#"{ "property": "ucs", "parameter": "bonded_fraction", "sensitivity": 2 }"#);
    assert!(ok, "{e}");
    assert!(
        out.contains("one to one, in order: ucs at σ3 = 0 MPa ← bonded_fraction (the file's order)"),
        "{out}"
    );
    // a good one passes the same check
    let (ok, out, e) = checked(&format!(r#""targets": [{ok_t}], "parameters": {{ {ok_p} }}"#));
    assert!(ok, "{e}");
    assert!(out.contains("a calibration of 1 parameters to 1 targets"), "{out}");
    assert!(
        out.contains("one to one, in order: ucs at σ3 = 0 MPa ← bond_strength_scale (the thesis' order)"),
        "{out}"
    );
}

#[test]
fn material_edits_change_the_bond_network_and_stiffness_of_a_made_specimen() {
    use spall::scenario::MaterialEdit;
    let st = spall::state::State::load(&specimen()).unwrap();
    let gpu = gpu();
    let mut sim = spall::Simulation::restore(gpu.clone(), &st).unwrap();
    let before = sim.bonds().unwrap();
    assert_eq!(before.len(), 303, "the shipped cylinder's bonds");
    // k̄n doubles with Ē_pb; k̄s follows the new ratio
    let raw0 = sim.raw_bonds().unwrap();
    spall::runner::apply_material(
        &mut sim,
        &MaterialEdit {
            bond_modulus: Some(40e9),
            bond_stiffness_ratio: Some(0.5),
            bond_strength_scale: Some(0.5),
            contact_stiffness_ratio: Some(1.0),
            ..Default::default()
        },
    )
    .unwrap();
    let raw1 = sim.raw_bonds().unwrap();
    for (a, b) in raw0.iter().zip(&raw1) {
        assert!(rel(b.kn as f64, 2.0 * a.kn as f64) < 1e-6, "{} vs {}", b.kn, a.kn);
        assert!(rel(b.ks as f64, b.kn as f64 / 0.5) < 1e-6);
        assert!(rel(b.sn as f64, 200e6) < 1e-6 && rel(b.ss as f64, 450e6) < 1e-6);
    }
    assert_eq!(sim.params().stiffness_ratio, 1.0);
    let m = &sim.config().material;
    assert_eq!((m.bond.unwrap().modulus, m.bond.unwrap().normal_strength), (40e9, 200e6));
    // a new network: λ of the contacts, nested in λ, force-free
    let pairs = {
        let ps: Vec<_> = sim.particles().unwrap().into_iter().filter(|p| !p.removed).collect();
        let pos: Vec<_> = ps.iter().map(|p| p.pos).collect();
        let rad: Vec<_> = ps.iter().map(|p| p.radius).collect();
        spall::rock::contact_pairs(&pos, &rad, st.header.material.bond.unwrap().gap).len()
    };
    let mut sets = Vec::new();
    for lambda in [0.3, 0.5] {
        let mut s = spall::Simulation::restore(gpu.clone(), &st).unwrap();
        spall::runner::apply_material(
            &mut s,
            &MaterialEdit {
                bonded_fraction: Some(lambda),
                ..Default::default()
            },
        )
        .unwrap();
        let b = s.bonds().unwrap();
        assert_eq!(b.len(), (lambda * pairs as f64).round() as usize, "λ {lambda} of {pairs} contacts");
        assert!(s.bond_energy().unwrap().abs() < 1e-18, "new bonds start free of force");
        assert_eq!(s.config().material.bond.unwrap().bonded_fraction, lambda);
        s.step(50).unwrap();
        sets.push(
            b.iter()
                .map(|b| (b.i.min(b.j), b.i.max(b.j)))
                .collect::<std::collections::BTreeSet<_>>(),
        );
    }
    assert!(sets[0].is_subset(&sets[1]), "a larger λ bonds a superset of the pairs");
    // no bond left is refused, naming why
    let mut s = spall::Simulation::restore(gpu.clone(), &st).unwrap();
    let e = s.replace_bonds(&[], 0.0, [0.0, 1.0]).unwrap_err().to_string();
    assert!(e.contains("leaves no bond"), "{e}");
}

/// `"pairing": "measured"`: a first round moves each parameter alone by ×2 from the start; its
/// table (OUT/sensitivity.csv) pairs each target with the parameter that moved it most, and the
/// summary names the pairs taken. A UCS programme (one test a run, about 8 s on lavapipe) with
/// E at σ3 = 0 and the UCS as targets, E_c and the strengths free, four runs: the start, the
/// two measuring runs and one step.
#[test]
fn measured_pairing_pairs_each_target_with_what_moved_it_most() {
    let dir = temp_dir("calibrate-measured");
    base(dir.path(), "[0]");
    let f = dir.path().join("measured.json");
    std::fs::write(
        &f,
        r#"{ "base": "base.json", "pairing": "measured",
             "targets": [ { "property": "young", "confinement": 0, "value": 9e9, "tolerance": 0.03 },
                          { "property": "ucs", "value": 30e6, "tolerance": 0.03 } ],
             "parameters": { "contact_modulus": { "range": [1e9, 3e10] },
                             "bond_strength_scale": { "range": [0.2, 5.0] } },
             "budget": { "runs": 4 } }"#,
    )
    .unwrap();
    let o = spall_cmd().arg("check").arg(&f).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("measured: a first round of 2 runs"));
    let out = dir.path().join("cal");
    let o = spall_cmd().arg("calibrate").arg(&f).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stderr}");
    let s = json(&out.join("summary.json"));
    let r = &s["results"];
    assert_eq!(r["runs"].as_u64(), Some(4), "{stderr}");
    // the measuring round: runs 1 and 2, each one parameter doubled from the specimen's value
    let csv = std::fs::read_to_string(out.join("iterations.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[1][1], "measure contact_modulus");
    assert_eq!(rows[2][1], "measure bond_strength_scale");
    let num = |row: usize, col: usize| rows[row][col].parse::<f64>().unwrap();
    assert!((num(1, 2) / num(0, 2) - 2.0).abs() < 1e-9 && num(1, 3) == num(0, 3));
    assert!((num(2, 3) / num(0, 3) - 2.0).abs() < 1e-9 && num(2, 2) == num(0, 2));
    // the table: per target, per parameter, d ln(value)/d ln(p) and that in tolerances, from
    // those runs' values (iterations.csv: E at column 4, the UCS at 6)
    let sens = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let table: Vec<Vec<f64>> = sens
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect())
        .collect();
    let l2 = 2f64.ln();
    for (t, col) in [(0usize, 4usize), (1, 6)] {
        for j in 0..2 {
            let want = (num(1 + j, col) / num(0, col)).ln() / l2;
            assert!((table[t][2 * j] - want).abs() <= 1e-4 * want.abs().max(1e-3), "{sens}");
            assert!(
                (table[t][2 * j + 1] - want.abs() / 0.03).abs() <= 1e-3 * want.abs().max(1e-3) / 0.03,
                "{sens}"
            );
        }
    }
    // a stiffer contact makes a stiffer rock
    assert!(table[0][0] > 0.0, "{sens}");
    // the pairs: greedy on the table, largest effect first, one parameter each
    let effect = |t: usize, j: usize| table[t][2 * j + 1];
    let (t0, j0) = [(0, 0), (0, 1), (1, 0), (1, 1)]
        .into_iter()
        .fold((0, 0), |b, c| if effect(c.0, c.1) > effect(b.0, b.1) { c } else { b });
    let mut want: Vec<(usize, usize)> = vec![(t0, j0), (1 - t0, 1 - j0)];
    want.retain(|&(t, j)| effect(t, j) * l2 >= 0.25);
    want.sort();
    let names = ["contact_modulus", "bond_strength_scale"];
    let labels = ["young at σ3 = 0 MPa", "ucs at σ3 = 0 MPa"];
    let text: Vec<String> = want.iter().map(|&(t, j)| format!("{} ← {}", labels[t], names[j])).collect();
    assert_eq!(
        r["one_to_one"].as_str().unwrap(),
        format!("{} (measured order)", text.join(", ")),
        "{sens}"
    );
    // the step after the round moves the first pair's parameter
    assert!(rows[3][1].starts_with(&format!("one-to-one {}", names[want[0].1])), "{csv}");
}
