//! The laboratory programme as a user runs it: the triaxial set on a small Castlegate cylinder
//! generated first (a UCS and confined tests, each with its history and Appendix C's
//! properties, and the Mohr–Coulomb fit over them), the quick elastic wellbore against Kirsch;
//! bad programmes refused by name.

use crate::common::{rel, sections, shipped_specimen, spall_cmd, temp_dir, with_shipped_specimen};
use serde_json::Value;

#[test]
fn a_quick_programme_generates_its_specimen_and_derives_ordered_properties() {
    let dir = temp_dir("triaxial");
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let sc = dir.path().join("tri.json");
    std::fs::write(
        &sc,
        format!(
            r#"{{ "name": "quick", "triaxial": {{
                 "specimen": {{ "generate": "{}" }}, "confining": [0, 2.41e6, 5.17e6],
                 "strain_rate": 20, "axial_strain_max": 0.012, "history_every": 100 }} }}"#,
            data.join("generate-castlegate-cylinder-small.json").display()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = spall_cmd().args(["run", "--quiet", "--out"]).arg(&out).arg(&sc).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    assert!(out.join("specimen/specimen.spall").exists(), "the specimen was generated first");
    // and it is, bitwise, the shipped scenarios/data/castlegate-cylinder-small.spall that the
    // generation test measures: CI's check that generation still makes it
    let state = |p: &std::path::Path| sections(spall::state::State::load(p).unwrap());
    assert!(
        state(&out.join("specimen/specimen.spall")) == state(&shipped_specimen("castlegate-cylinder-small")),
        "generate-castlegate-cylinder-small.json no longer makes the shipped specimen: copy OUT/specimen/specimen.spall over it"
    );
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &summary["results"];
    let tests = r["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 3);
    let mut peaks = Vec::new();
    for t in tests {
        let s3 = t["confinement"].as_f64().unwrap();
        let p = &t["properties"];
        let (peak, e, nu) = (
            p["peak"].as_f64().unwrap(),
            p["young"].as_f64().unwrap(),
            p["poisson"].as_f64().unwrap(),
        );
        assert!(peak > s3 && e > 0.0 && e.is_finite(), "σ3 {s3}: {p}");
        if let Some(res) = p["residual"].as_f64() {
            assert!(res < peak && res >= 0.0, "residual {res} below the peak {peak}");
        }
        // confined, the specimen behaves as a rock: 0 < ν < 0.5 (measured 0.29 and 0.21). The
        // unconfined one of 410 grains, whose bonds do not percolate (0.72 per grain), dilates
        // from the start: its ν is reported but not bounded
        if s3 > 0.0 {
            assert!(nu > 0.0 && nu < 0.5, "σ3 {s3}: ν {nu}");
        }
        assert!(t["kinetic_to_strain_max"].as_f64().unwrap().is_finite());
        // each test wrote its history: rows to at least the peak, strains growing
        let hist = std::fs::read_to_string(out.join(t["folder"].as_str().unwrap()).join("history.csv")).unwrap();
        let rows: Vec<Vec<f64>> = hist
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() > 20);
        assert!(rows.windows(2).all(|w| w[1][2] > w[0][2]), "axial strain grows row by row");
        if s3 > 0.0 {
            // the wall's servo holds σ3 while loading, and the summary says how well. Its
            // proportional control alone lagged the dilating specimen (32% high at 20/s); with
            // the integral term on its target, measured 6.5%, 2.4%, 1.6% at σ3 2.41, 5.17,
            // 7.58 MPa. 15% allowed, where a servo that lost the wall (σ_lateral near 0, or
            // runaway) fails
            let worst = rows.iter().map(|r| (r[7] - s3).abs() / s3).fold(0.0, f64::max);
            assert!(worst < 0.15, "σ3 {s3}: the lateral stress strayed by {worst}");
            assert!((t["lateral_stress_error_max"].as_f64().unwrap() - worst).abs() < 1e-6);
        }
        peaks.push((s3, peak));
    }
    // the peak rises with confinement, and the fit is reported
    assert!(peaks.windows(2).all(|w| w[1].1 > w[0].1), "{peaks:?}");
    let mc = &r["mohr_coulomb"];
    let (phi, c, r2) = (
        mc["friction_angle"].as_f64().unwrap(),
        mc["cohesion"].as_f64().unwrap(),
        mc["r_squared"].as_f64().unwrap(),
    );
    // the fit is the least-squares line σ1 = m σ3 + b through the summary's own peaks, done
    // again here by hand: tan²(45° + φ/2) = m, c = b / (2 √m), R² = 1 − SS_res / SS_tot
    let n = peaks.len() as f64;
    let (mx, my) = (
        peaks.iter().map(|p| p.0).sum::<f64>() / n,
        peaks.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let m = peaks.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / peaks.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let b = my - m * mx;
    let ss_res: f64 = peaks.iter().map(|p| (p.1 - (m * p.0 + b)).powi(2)).sum();
    let ss_tot: f64 = peaks.iter().map(|p| (p.1 - my).powi(2)).sum();
    let phi_hand = 2.0 * m.sqrt().atan().to_degrees() - 90.0;
    assert!((phi - phi_hand).abs() < 1e-9, "φ {phi} against {phi_hand} by hand");
    assert!(
        rel(c, b / (2.0 * m.sqrt())) < 1e-9,
        "c {c} against {} by hand",
        b / (2.0 * m.sqrt())
    );
    assert!(
        (r2 - (1.0 - ss_res / ss_tot)).abs() < 1e-9,
        "R² {r2} against {} by hand",
        1.0 - ss_res / ss_tot
    );
    assert!(phi > 0.0 && phi < 90.0 && r2 > 0.0 && r2 <= 1.0, "{mc}");
    let peaks_csv = std::fs::read_to_string(out.join("peaks.csv")).unwrap();
    assert_eq!(peaks_csv.lines().count(), 4);
    assert!(!out.join("INCOMPLETE").exists());
    for png in ["stress_strain.png", "volumetric_strain.png", "peaks.png"] {
        assert_eq!(&std::fs::read(out.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }

    // an interrupted programme resumed: progress.json cut back to the first two tests, the
    // third's folder gone; --resume keeps the two, runs the third on the specimen it made, and
    // ends where the uninterrupted run did, bitwise
    let copy = dir.path().join("resumed");
    assert!(std::process::Command::new("cp")
        .arg("-r")
        .arg(&out)
        .arg(&copy)
        .status()
        .unwrap()
        .success());
    let mut prog: Value = serde_json::from_str(&std::fs::read_to_string(copy.join("progress.json")).unwrap()).unwrap();
    assert_eq!(prog["tests"].as_array().unwrap().len(), 3);
    prog["tests"].as_array_mut().unwrap().truncate(2);
    std::fs::write(copy.join("progress.json"), prog.to_string()).unwrap();
    std::fs::remove_dir_all(copy.join(tests[2]["folder"].as_str().unwrap())).unwrap();
    std::fs::remove_file(copy.join("summary.json")).unwrap();
    let o = spall_cmd()
        .args(["run", "--out"])
        .arg(&copy)
        .arg("--resume")
        .arg(copy.join("progress.json"))
        .arg(&sc)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("kept from the interrupted run").count(), 2, "{err}");
    let again: Value = serde_json::from_str(&std::fs::read_to_string(copy.join("summary.json")).unwrap()).unwrap();
    for k in 0..3 {
        assert_eq!(again["results"]["tests"][k]["properties"], tests[k]["properties"], "test {k}");
    }
    assert_eq!(again["results"]["mohr_coulomb"], r["mohr_coulomb"]);
    assert_eq!(again["results"]["particles"], r["particles"]);

    // the same specimen file, one test, density-scaled to twice its time step: the masses go up
    // 4 times, the loading takes about half the steps, and the summary says so
    let dt = tests[1]["time_step"].as_f64().unwrap();
    assert_eq!(tests[1]["mass_scale"].as_f64().unwrap(), 1.0);
    let sc2 = dir.path().join("tri-scaled.json");
    std::fs::write(
        &sc2,
        format!(
            r#"{{ "triaxial": {{ "specimen": "{}", "confining": [2.41e6],
                 "strain_rate": 20, "axial_strain_max": 0.012, "history_every": 100,
                 "density_scaling": {{ "time_step": {} }} }} }}"#,
            out.join("specimen/specimen.spall").display(),
            2.0 * dt
        ),
    )
    .unwrap();
    let out2 = dir.path().join("out-scaled");
    let o = spall_cmd().args(["run", "--quiet", "--out"]).arg(&out2).arg(&sc2).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s2: Value = serde_json::from_str(&std::fs::read_to_string(out2.join("summary.json")).unwrap()).unwrap();
    let t2 = &s2["results"]["tests"][0];
    let (scale, dt2) = (t2["mass_scale"].as_f64().unwrap(), t2["time_step"].as_f64().unwrap());
    assert!((scale - 4.0).abs() < 0.4, "mass scale {scale}");
    assert!((dt2 / dt - 2.0).abs() < 0.2, "time step {dt2} against {dt}");
    let (n1, n2) = (tests[1]["loading_steps"].as_f64().unwrap(), t2["loading_steps"].as_f64().unwrap());
    assert!(n2 < 0.7 * n1, "loading steps {n2} scaled against {n1}");
    assert!(t2["kinetic_to_strain_max"].as_f64().unwrap().is_finite());
}

/// A test loaded so fast that its platens send stress steps through the specimen is flagged,
/// and a slow one is not: the wave step ρcv = v √(Eρ) over the peak deviator, with v the
/// platens' closing speed, ρ the bulk density and E the measured modulus.
#[test]
fn a_test_loaded_too_fast_for_its_stress_waves_is_flagged_and_a_slow_one_is_not() {
    let dir = temp_dir("waves");
    let specimen = crate::common::shipped_specimen("castlegate-cylinder-small");
    let run = |rate: f64, strain: f64| -> (Value, String) {
        let sc = dir.path().join(format!("r{rate}.json"));
        std::fs::write(
            &sc,
            format!(
                r#"{{ "name": "rate {rate}", "triaxial": {{ "specimen": "{}", "confining": [2.41e6],
                     "strain_rate": {rate}, "axial_strain_max": {strain}, "history_every": 20 }} }}"#,
                specimen.display()
            ),
        )
        .unwrap();
        let out = dir.path().join(format!("o{rate}"));
        let o = spall_cmd().args(["run", "--out"]).arg(&out).arg(&sc).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{stderr}");
        let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        (s["results"].clone(), stderr)
    };
    // measured 2026-12-22: at 400/s the wave step is 0.53 of the peak deviator (kinetic energy
    // 0.18 of the strain energy); at 10/s to 0.4%, 0.039 (kinetic 0.0007)
    let (fast, fast_err) = run(400.0, 0.008);
    let (slow, slow_err) = run(10.0, 0.004);
    let (f, s) = (&fast["tests"][0], &slow["tests"][0]);
    let num = |t: &Value, k: &str| t[k].as_f64().unwrap_or_else(|| panic!("{k}: {t}"));
    let prop = |t: &Value, k: &str| t["properties"][k].as_f64().unwrap();
    assert_eq!(f["quasi_static"], false, "{f}");
    assert!(num(f, "wave_step_ratio") > 0.05, "{f}");
    assert!(fast_err.contains("wave steps"), "the warning says why: {fast_err}");
    assert_eq!(s["quasi_static"], true, "{s}");
    assert!(num(s, "wave_step_ratio") < 0.05, "{s}");
    assert!(!slow_err.contains("not quasi-static"), "{slow_err}");
    // the step against a hand estimate: the shipped cylinder's porosity is 0.468 (grains of
    // 2650 kg/m³), its height the summary's; within 10% (the porosity is that of the whole
    // cylinder at its walls, the height the one before consolidation)
    for (t, rate, r) in [(f, 400.0, &fast), (s, 10.0, &slow)] {
        let rho = 2650.0 * (1.0 - 0.468);
        let h = r["specimen_height_m"].as_f64().unwrap();
        let expect = rate * h * (prop(t, "young") * rho).sqrt() / (prop(t, "peak") - 2.41e6);
        let got = num(t, "wave_step_ratio");
        assert!(
            (got / expect - 1.0).abs() < 0.1,
            "rate {rate}: wave step ratio {got}, hand estimate {expect}"
        );
    }
    // the platens' measured difference is reported beside it
    assert!(num(f, "platen_difference_max") > 0.0 && num(s, "platen_difference_max") > 0.0);
}

#[test]
fn bad_programmes_are_refused_by_name() {
    let dir = temp_dir("triaxial-bad");
    let spec = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-cylinder-small.json");
    let cube = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-small.json");
    let check = |body: &str| {
        let f = dir.path().join("bad.json");
        std::fs::write(&f, format!(r#"{{ "triaxial": {{ {body} }} }}"#)).unwrap();
        let o = spall_cmd().arg("check").arg(&f).output().unwrap();
        assert!(!o.status.success(), "{body}");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let g = format!(r#""specimen": {{ "generate": "{}" }}"#, spec.display());
    let e = check(&format!(r#"{g}, "confining": [0, -1e6]"#));
    assert!(
        e.contains("triaxial.confining[1]: must be in [0, 1000000000] (got -1000000)"),
        "{e}"
    );
    let e = check(&format!(r#"{g}, "confining": []"#));
    assert!(e.contains("triaxial.confining: give at least one"), "{e}");
    let e = check(&format!(r#"{g}, "confining": [0], "strain_rate": 0"#));
    assert!(e.contains("triaxial.strain_rate: must be in"), "{e}");
    let e = check(&format!(r#"{g}, "confining": [0], "confinment": 5"#));
    assert!(e.contains("unknown field `confinment`"), "{e}");
    let e = check(&format!(r#""specimen": {{ "generate": "{}" }}, "confining": [0]"#, cube.display()));
    assert!(
        e.contains("triaxial.specimen.generate") && e.contains("not a generate scenario with a cylinder shape"),
        "{e}"
    );
    let e = check(r#""specimen": "no-such.spall", "confining": [0]"#);
    assert!(e.contains("triaxial.specimen") && e.contains("no-such.spall"), "{e}");
    // a misspelt specimen object says which key and what the two forms are
    let e = check(&format!(r#""specimen": {{ "generat": "{}" }}, "confining": [0]"#, spec.display()));
    assert!(
        e.contains(r#"triaxial.specimen: unknown field `generat`: expected a specimen file's path, or {"generate": "file.json"}"#),
        "{e}"
    );
    let e = check(r#""specimen": 5, "confining": [0]"#);
    assert!(
        e.contains("triaxial.specimen: expected a specimen file's path") && e.contains("found 5"),
        "{e}"
    );
}

#[test]
fn bad_wellbores_are_refused_by_name() {
    let dir = temp_dir("wellbore-bad");
    let slab = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-slab-quick.json");
    let cyl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-cylinder-small.json");
    let check = |body: &str| {
        let f = dir.path().join("bad.json");
        std::fs::write(&f, format!(r#"{{ "wellbore": {{ {body} }} }}"#)).unwrap();
        let o = spall_cmd().arg("check").arg(&f).output().unwrap();
        assert!(!o.status.success(), "{body}");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let g = |p: &std::path::Path| format!(r#""specimen": {{ "generate": "{}" }}"#, p.display());
    // the slab is 48 mm across: a 13 mm hole leaves its walls within 2 radii of the axis
    let e = check(&format!(r#"{}, "stress": [40e6, 20e6, 30e6], "hole_radius": 0.013"#, g(&slab)));
    assert!(
        e.contains("wellbore.hole_radius: 0.013 m is more than a quarter of the slab's smaller side 0.048 m"),
        "{e}"
    );
    let e = check(&format!(r#"{}, "stress": [40e6, -20e6, 30e6], "hole_radius": 0.006"#, g(&slab)));
    assert!(
        e.contains("wellbore.stress[1]: must be in [0, 1000000000] (got -20000000) (σh)"),
        "{e}"
    );
    let e = check(&format!(r#"{}, "stress": [40e6, 20e6, 30e6], "hole_radius": 0.006"#, g(&cyl)));
    assert!(
        e.contains("wellbore.specimen.generate") && e.contains("does not generate a box"),
        "{e}"
    );
    let e = check(&format!(r#"{}, "stress": [40e6, 20e6], "hole_radius": 0.006"#, g(&slab)));
    assert!(e.contains("wellbore.stress: invalid length 2"), "{e}");
    // rings that leave the slab: 50 of 1 m from a 6 mm hole, in a slab 24 mm from axis to wall
    let e = check(&format!(
        r#"{}, "stress": [40e6, 20e6, 30e6], "hole_radius": 0.006, "ring_width": 1, "rings": 50"#,
        g(&slab)
    ));
    assert!(
        e.contains("wellbore.ring_width: 50 ring(s) of 1 m from the hole's wall (0.006 m) reach 50.006 m, beyond half the slab's smaller side (0.024 m)"),
        "{e}"
    );
    let e = check(&format!(
        r#"{}, "stress": [40e6, 20e6, 30e6], "hole_radius": 0.006, "material": {{ "friction": -1 }}"#,
        g(&slab)
    ));
    assert!(e.contains("wellbore.material.friction: must be in [0, 100] (got -1)"), "{e}");
}

#[test]
fn the_quick_elastic_wellbore_holds_its_far_field_and_concentrates_stress_across_sigma_h() {
    // scenarios/wellbore-elastic-quick.json as shipped, on the 48 x 48 x 8 mm Castlegate slab it
    // makes first (about 2,800 grains; shipped in scenarios/data, 2 to 9 minutes saved on
    // lavapipe), σH 40, σh 20, σv 30 MPa, a 6 mm hole
    let dir = temp_dir("wellbore");
    let out = dir.path().join("out");
    let scenario = with_shipped_specimen(dir.path(), "wellbore-elastic-quick.json", "castlegate-slab-quick");
    // with a checkpoint every 1,000 steps, the last of the loading and of the equilibrium after
    // the drilling kept
    let (o, file, kept) = run_keeping_checkpoints(&scenario, "wellbore", &out, |w| w["phase"].as_str().map(String::from));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["results"];
    // the far field: the walls hold the applied stresses within the servo's 1% (measured 0.993,
    // 1.0005, 0.9997), in equilibrium
    for k in 0..3 {
        let f = r["far_field_ratio"][k].as_f64().unwrap();
        assert!((f - 1.0).abs() <= 0.011, "far field {k}: {f}");
    }
    assert!(r["unbalanced_ratio_final"].as_f64().unwrap() <= 0.01);
    assert!(r["drilled"].as_u64().unwrap() > 50);
    // Kirsch's concentration lies across σH: σθθ at 90° is several times σθθ at 0° on the
    // first two rings (Kirsch, averaged over them: 2.9 and 2.1; measured 3.9 and 1.6). A hole
    // 7 grains in radius, 10 to 25 grains per sector, cannot match the values themselves to 20%
    // (measured ratios 0.45 to 1.35): that is the full-size case's target, not this one's
    let rings = r["rings"].as_array().unwrap();
    let tt = |ring: u64, deg: [f64; 2]| -> f64 {
        let v: Vec<f64> = rings
            .iter()
            .filter(|x| x["ring"] == ring && deg.contains(&x["theta_deg"].as_f64().unwrap()))
            .map(|x| x["measured"]["tt"].as_f64().unwrap())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    for ring in 0..2 {
        let (across, along) = (tt(ring, [90.0, 270.0]), tt(ring, [0.0, 180.0]));
        assert!(
            across > 1.3 * along && along > 0.0,
            "ring {ring}: σθθ {across} at 90°, {along} at 0°"
        );
    }
    let csv = std::fs::read_to_string(out.join("rings.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 8);
    // resumed from either (measured: 10,500 steps of loading, 4,000 after the drilling), it
    // ends as the run above
    let phases: Vec<&str> = kept.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(phases, ["loading", "drilled"]);
    for (_, ck) in &kept {
        resumes_to_the_same_end(&file, ck, &out, "rings.csv");
    }
}

/// A programme's `scenario` with a checkpoint every 1,000 steps (a copy beside it: the
/// checkpoints change nothing else) run into `out`; each new checkpoint is copied to
/// `ck-<class>.spall` beside the scenario, where `class` of its info names it (none: not kept),
/// so that the last checkpoint of each class stays. Returns the run's output, the copy of the
/// scenario that resumes, and the classes kept with their copies.
fn run_keeping_checkpoints(
    scenario: &std::path::Path,
    kind: &str,
    out: &std::path::Path,
    class: impl Fn(&Value) -> Option<String>,
) -> (std::process::Output, std::path::PathBuf, Vec<(String, std::path::PathBuf)>) {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(scenario).unwrap()).unwrap();
    v[kind]["checkpoint_every"] = 1000.into();
    let file = scenario.with_file_name(format!("{kind}-ck.json"));
    std::fs::write(&file, v.to_string()).unwrap();
    let mut child = spall_cmd()
        .args(["run", "--quiet", "--out"])
        .arg(out)
        .arg(&file)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let ck = out.join("checkpoint.spall");
    let (mut seen, mut kept) = (None, Vec::<(String, std::path::PathBuf)>::new());
    let mut poll = || {
        let Ok(t) = std::fs::metadata(&ck).and_then(|m| m.modified()) else {
            return;
        };
        if Some(t) == seen {
            return;
        }
        seen = Some(t);
        // each checkpoint is written whole, then renamed into place: a read gets one whole
        let bytes = std::fs::read(&ck).unwrap();
        let info = spall::state::State::from_bytes(&bytes, "checkpoint").unwrap().header.info;
        if let Some(c) = class(&info[kind]) {
            let copy = scenario.with_file_name(format!("ck-{c}.spall"));
            std::fs::write(&copy, &bytes).unwrap();
            if !kept.iter().any(|(k, _)| *k == c) {
                kept.push((c, copy));
            }
        }
    };
    while child.try_wait().unwrap().is_none() {
        poll();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    (child.wait_with_output().unwrap(), file, kept)
}

/// The run of `file` resumed from the checkpoint `ck` (into a folder of its own) ends as the
/// run `reference` never interrupted: the table `csv` byte for byte, the summary's results (less
/// its clock and file) equal.
fn resumes_to_the_same_end(file: &std::path::Path, ck: &std::path::Path, reference: &std::path::Path, csv: &str) {
    let out = ck.with_extension("resumed");
    let o = spall_cmd()
        .args(["run", "--quiet", "--out"])
        .arg(&out)
        .arg("--resume")
        .arg(ck)
        .arg(file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&out, csv), read(reference, csv), "{}: {csv}", ck.display());
    let results = |d: &std::path::Path| -> Value {
        let mut r: Value = serde_json::from_str::<Value>(&read(d, "summary.json")).unwrap()["results"].clone();
        for k in ["wall_clock_s", "scenario"] {
            r.as_object_mut().unwrap().remove(k);
        }
        r
    };
    assert_eq!(results(&out), results(reference), "{}", ck.display());
}

#[test]
fn the_quick_hollow_disk_builds_its_radial_stress_from_the_hole_to_the_outer_wall() {
    // scenarios/hollow-disk-sws-quick.json as shipped, on the SWS disk R 24 mm, 8 mm high it
    // makes first (about 1,300 grains kept; shipped in scenarios/data), 25 MPa on its wall, a
    // 4 mm hole drilled
    let dir = temp_dir("hollow-disk");
    let out = dir.path().join("out");
    let scenario = with_shipped_specimen(dir.path(), "hollow-disk-sws-quick.json", "sws-disk-quick");
    // with a checkpoint every 1,000 steps, the last after the drilling kept
    let (o, file, kept) = run_keeping_checkpoints(&scenario, "hollow_disk", &out, |h| {
        (h["phase"] == "drilled").then(|| "drilled".to_string())
    });
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["results"];
    // the wall holds the outer stress within the servo's 1% (measured 0.992), in equilibrium
    let held = r["outer_stress_ratio"].as_f64().unwrap();
    assert!((held - 1.0).abs() <= 0.011, "outer stress {held}");
    assert!(r["unbalanced_ratio_final"].as_f64().unwrap() <= 0.01);
    let rings = r["rings"].as_array().unwrap();
    assert!(rings.len() >= 4, "{} rings", rings.len());
    let get = |k: usize, f: &str| rings[k]["measured"][f].as_f64().unwrap();
    let n = rings.len();
    let outer = 25e6;
    // σr rises from near the free hole towards the outer stress (measured 8.5, 11.2, 17.3, 19.8,
    // 23.0 MPa; Risnes at the rings' mid radii 1.1 to 21 MPa): the first ring, 4 to 6.9 mm,
    // averages over grains up to 2 diameters from the wall
    assert!(get(0, "rr") < 0.5 * outer, "σr at the hole {}", get(0, "rr"));
    assert!(get(n - 1, "rr") > 0.8 * outer, "σr outside {}", get(n - 1, "rr"));
    for k in 1..n {
        assert!(
            get(k, "rr") > get(k - 1, "rr"),
            "σr rises ring by ring: {} then {}",
            get(k - 1, "rr"),
            get(k, "rr")
        );
    }
    // the hoop stress carries the load around the hole: σθ above σr on every ring, and above
    // the outer stress beyond the damaged first rings (measured 34–36 MPa against 25)
    for k in 0..n {
        assert!(get(k, "tt") > get(k, "rr"), "ring {k}: σθ {} σr {}", get(k, "tt"), get(k, "rr"));
    }
    assert!(get(n - 1, "tt") > 1.2 * outer, "σθ outside {}", get(n - 1, "tt"));
    // the damaged ring at the hole has fewer contacts per grain (thesis Fig. 4.11; measured
    // 3.6 against 5.1): bonds broke there (measured 359 in tension, 242 in shear)
    let c = |k: usize| rings[k]["coordination"].as_f64().unwrap();
    assert!(c(0) < c(n - 1) - 0.5, "coordination {} at the hole, {} outside", c(0), c(n - 1));
    assert!(r["bonds_broken_tension"].as_u64().unwrap() + r["bonds_broken_shear"].as_u64().unwrap() > 0);
    // Risnes' plastic radius lies inside the disk
    let rc = r["analytic"]["r_c"].as_f64().unwrap();
    assert!(rc > 0.004 && rc < 0.024, "R_c {rc}");
    // ...and is the scenario's: Risnes' solution for its hole, its disk's radius, its outer
    // stress and its c and φ, which every ring's analytic stresses are taken from
    let a = &r["analytic"];
    let f = |k: &str| a[k].as_f64().unwrap();
    assert_eq!((f("r_i"), f("sigma_ro"), f("cohesion")), (0.004, outer, 0.65e6), "{a}");
    assert!((f("friction_angle_rad") - 33f64.to_radians()).abs() < 1e-15, "{a}");
    let risnes = spall::analytic::Risnes::new(0.004, f("r_o"), outer, 0.65e6, 33f64.to_radians());
    assert_eq!(risnes.r_c, rc);
    for ring in rings {
        let g = |k: &str| ring[k].as_f64().unwrap();
        let (ar, at) = risnes.at(0.5 * (g("r_in") + g("r_out")));
        assert!(rel(g("analytic_rr"), ar) < 1e-12 && rel(g("analytic_tt"), at) < 1e-12, "{ring}");
    }
    let csv = std::fs::read_to_string(out.join("rings.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + n);
    for png in ["stress_profile.png", "coordination_profile.png"] {
        let b = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{png}");
    }
    // resumed from it (measured: 10,000 steps to the outer stress, 40,500 after the drilling),
    // it ends as the run above
    assert_eq!(kept.len(), 1);
    let info = spall::state::State::load(&kept[0].1).unwrap().header.info;
    assert_eq!(info["hollow_disk"]["before"], r["steps_before_drilling"]);
    resumes_to_the_same_end(&file, &kept[0].1, &out, "rings.csv");
}

#[test]
fn the_quick_twc_raises_its_pressure_until_the_hollow_cylinder_collapses() {
    // scenarios/twc-sws-quick.json as shipped, on the SWS blank R 12 mm, 16 mm high it makes
    // first (shipped in scenarios/data), a 4.25 mm hole drilled, then the outer and axial
    // pressure raised in 2 MPa stages
    let dir = temp_dir("twc");
    let out = dir.path().join("out");
    let scenario = with_shipped_specimen(dir.path(), "twc-sws-quick.json", "sws-twc-quick");
    // with a checkpoint every 1,000 steps, the last of each count of stages done kept
    let (o, file, kept) = run_keeping_checkpoints(&scenario, "twc", &out, |t| {
        t["stages"].as_array().map(|s| format!("stages{}", s.len()))
    });
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["results"];
    let stages = r["stages"].as_array().unwrap();
    let f = |k: usize, name: &str| stages[k][name].as_f64().unwrap();
    // every stage before the last was held: the walls at its pressure within 2%
    for (k, stage) in stages.iter().enumerate().take(stages.len() - 1) {
        assert_eq!(stage["held"], true, "stage {k}");
        let p = f(k, "pressure");
        assert!((f(k, "radial_stress") - p).abs() <= 0.02 * p + 1e4, "stage {k}: {stage}");
        assert!((f(k, "axial_stress") - p).abs() <= 0.02 * p + 1e4, "stage {k}: {stage}");
    }
    // the specimen compacts stage by stage
    for k in 1..stages.len() {
        assert!(f(k, "volumetric_strain") > f(k - 1, "volumetric_strain"), "stage {k}");
    }
    let p = r["collapse_pressure"].as_f64().expect("the hollow cylinder collapses below 40 MPa");
    let by = r["collapse_by"].as_str().unwrap();
    assert!(by == "pressure not held" || by == "volumetric strain jump", "{by}");
    // the collapse pressure is the last stage held, and bonds broke on the way
    assert_eq!(p, f(stages.len() - 2, "pressure"));
    let last = stages.len() - 1;
    assert!(f(last, "bonds_broken_tension") + f(last, "bonds_broken_shear") > 0.0);
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + stages.len());
    assert_eq!(&std::fs::read(out.join("pressure_volumetric.png")).unwrap()[1..4], b"PNG");
    // resumed inside its last stage (measured: 5,000, 3,500, 3,500, 2,500 and 36,500 steps),
    // with the stages before it in the checkpoint, it ends as the run above
    let done = stages.len() - 1;
    let (_, ck) = kept
        .iter()
        .find(|(k, _)| *k == format!("stages{done}"))
        .expect("a checkpoint in the last stage");
    let info = spall::state::State::load(ck).unwrap().header.info;
    assert_eq!(info["twc"]["stages"].as_array().unwrap()[..], stages[..done]);
    resumes_to_the_same_end(&file, ck, &out, "stages.csv");
}

#[test]
fn bad_hollow_cylinders_are_refused_by_name() {
    let dir = temp_dir("hollow-bad");
    let cyl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-sws-disk-quick.json");
    let slab = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-slab-quick.json");
    let check = |kind: &str, body: &str| {
        let f = dir.path().join("bad.json");
        std::fs::write(&f, format!(r#"{{ "{kind}": {{ {body} }} }}"#)).unwrap();
        let o = spall_cmd().arg("check").arg(&f).output().unwrap();
        assert!(!o.status.success(), "{body}");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let g = |p: &std::path::Path| format!(r#""specimen": {{ "generate": "{}" }}"#, p.display());
    // the disk is 24 mm in radius: a 12 mm hole leaves too thin a wall
    let e = check(
        "hollow_disk",
        &format!(r#"{}, "outer_stress": 25e6, "hole_radius": 0.012"#, g(&cyl)),
    );
    assert!(
        e.contains("hollow_disk.hole_radius: 0.012 m is more than 0.4 of the specimen's radius 0.024 m"),
        "{e}"
    );
    let e = check("hollow_disk", &format!(r#"{}, "outer_stress": -1, "hole_radius": 0.004"#, g(&cyl)));
    assert!(e.contains("hollow_disk.outer_stress: must be in"), "{e}");
    let e = check(
        "hollow_disk",
        &format!(
            r#"{}, "outer_stress": 25e6, "hole_radius": 0.004, "ring_width": 0.5, "rings": 200"#,
            g(&cyl)
        ),
    );
    assert!(
        e.contains("hollow_disk.ring_width: 200 ring(s) of 0.5 m from the hole's wall (0.004 m) reach 100.004 m, beyond the disk's radius (0.024 m)"),
        "{e}"
    );
    let e = check(
        "hollow_disk",
        &format!(
            r#"{}, "outer_stress": 25e6, "hole_radius": 0.004, "analytic": {{ "cohesion": 1e6, "friction_angle": 95 }}"#,
            g(&cyl)
        ),
    );
    assert!(
        e.contains("hollow_disk.analytic.friction_angle: must be in [0, 80] (got 95)"),
        "{e}"
    );
    let e = check(
        "hollow_disk",
        &format!(r#"{}, "outer_stress": 25e6, "hole_radius": 0.004"#, g(&slab)),
    );
    assert!(
        e.contains("hollow_disk.specimen.generate") && e.contains("not a generate scenario with a cylinder shape"),
        "{e}"
    );
    let e = check(
        "twc",
        &format!(r#"{}, "hole_radius": 0.004, "max_pressure": 1e5, "pressure_step": 1e6"#, g(&cyl)),
    );
    assert!(e.contains("twc.max_pressure: must be in [1000000, 1000000000] (got 100000)"), "{e}");
    let e = check(
        "twc",
        &format!(
            r#"{}, "hole_radius": 0.004, "max_pressure": 4e7, "collapse_strain_jump": 1"#,
            g(&cyl)
        ),
    );
    assert!(e.contains("twc.collapse_strain_jump: must be in"), "{e}");
    let e = check("twc", &format!(r#"{}, "hole_radius": 0.004, "max_presure": 4e7"#, g(&cyl)));
    assert!(e.contains("unknown field `max_presure`"), "{e}");
}
