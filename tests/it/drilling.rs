//! The main job as a user runs it: the quick base case (the Castlegate slab its scenario makes
//! first, taken from scenarios/data here to save the minutes of generation; σH 50, σh 20,
//! σv 30 MPa, a hole drilled by a stiffness ramp and removal, back to rest), its
//! breakout analysis and pictures; `spall analyze` redoing the analysis from the run folder;
//! bad drilling input refused by name.

use crate::common::{shipped_specimen, spall_cmd, temp_dir, with_shipped_specimen};
use serde_json::Value;

#[test]
fn the_quick_base_case_drills_breaks_across_sigma_h_and_analyses_itself() {
    let dir = temp_dir("drilling");
    let out = dir.path().join("out");
    let scenario = with_shipped_specimen(dir.path(), "drilling-quick.json", "castlegate-slab-quick");
    let o = spall_cmd()
        .arg("run")
        .arg(&scenario)
        .args(["--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["results"];
    // the far field held by the servo at the end, within its 1%
    for k in 0..3 {
        let f = r["far_field_ratio"][k].as_f64().unwrap();
        assert!((f - 1.0).abs() <= 0.011, "far field {k}: {f}");
    }
    assert!(r["drilled"].as_u64().unwrap() > 50);
    let b = &r["breakout"];
    let dirs = b["directions"].as_array().unwrap();
    assert_eq!(dirs.len(), 4);
    let dmg = |d: &Value| {
        ["crushed", "broken_tension", "broken_shear"]
            .iter()
            .map(|k| d[k].as_u64().unwrap())
            .sum::<u64>()
    };
    // Kirsch's hoop stress at the wall is 3σH - σh = 130 MPa across σh (θ 90°, 270°) and
    // 3σh - σH = 10 MPa along σH: the damage is where the stress is
    let (across, along) = (dmg(&dirs[0]) + dmg(&dirs[1]), dmg(&dirs[2]) + dmg(&dirs[3]));
    assert!(across > 0 && across > 2 * along, "damage across σh {across}, along σH {along}");
    let (lh, lhh) = (
        b["length_sigma_h"].as_f64().unwrap(),
        0.5 * (dirs[2]["length"].as_f64().unwrap() + dirs[3]["length"].as_f64().unwrap()),
    );
    assert!(lh > 0.006 && lh >= lhh, "L along σh {lh}, along σH {lhh}");
    // more damage within ±30° of θ = ±90° than within ±30° of 0° and 180° (the rose's 10° bins)
    let rose: Vec<(f64, u64)> = b["rose"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x[0].as_f64().unwrap(), x[1].as_u64().unwrap()))
        .collect();
    let within = |c: f64| -> u64 {
        rose.iter()
            .filter(|(t, _)| {
                let mid = t + 5.0;
                let off = (mid - c).rem_euclid(360.0);
                off.min(360.0 - off) <= 30.0
            })
            .map(|x| x.1)
            .sum()
    };
    let (at_h, at_hh) = (within(90.0) + within(270.0), within(0.0) + within(180.0));
    assert!(at_h > at_hh, "±30° of σh: {at_h}, of σH: {at_hh}");
    // the hole is empty: its grains were removed (a few loose grains may move in afterwards)
    let fin = r["drilled"].as_u64().unwrap();
    let ps = std::fs::read_to_string(out.join("vtk/series.pvd")).unwrap();
    let last = ps
        .lines()
        .rfind(|l| l.contains("part=\"0\""))
        .unwrap()
        .split("file=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .to_string();
    let vtu = std::fs::read_to_string(out.join("vtk").join(&last)).unwrap();
    let n_live = r["particles"].as_u64().unwrap();
    assert!(
        vtu.contains(&format!("NumberOfPoints=\"{n_live}\"")),
        "the last VTU holds the live particles"
    );
    let block = |name: &str| -> Vec<Vec<f64>> {
        vtu.split(&format!("Name=\"{name}\""))
            .nth(1)
            .unwrap()
            .split("</DataArray>")
            .next()
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split_whitespace().filter_map(|x| x.parse().ok()).collect::<Vec<f64>>())
            .filter(|v| !v.is_empty())
            .collect()
    };
    let (pos, rad) = (block("position"), block("radius"));
    assert_eq!(pos.len() as u64, n_live);
    let c = r["hole_center"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect::<Vec<_>>();
    let a = r["hole_radius"].as_f64().unwrap();
    // grains wholly inside the drilled radius: only fragments spalled in from the wall (measured
    // 8 of 150), as the summary counts them
    let inside = pos
        .iter()
        .zip(&rad)
        .filter(|(p, r)| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() + r[0] < a)
        .count();
    assert_eq!(inside as u64, r["grains_in_hole"].as_u64().unwrap());
    assert!(
        (inside as f64) <= 0.1 * fin as f64,
        "{inside} grains inside the hole after drilling {fin}"
    );
    for line in ps.lines().filter(|l| l.contains("file=")) {
        let f = line.split("file=\"").nth(1).unwrap().split('"').next().unwrap();
        assert!(out.join("vtk").join(f).exists(), "{f}");
    }
    assert!(vtu.contains("Name=\"mean_stress\""));
    assert!(stdout.contains("report:") && stdout.contains("report.html") && stdout.contains("cross_section.png"));
    let kind = b["kind"].as_str().unwrap();
    assert!(["uniform", "V-shaped", "fracture-like"].contains(&kind), "{kind}");
    // the damage in damage.csv is the breakout's; the rose bins all of it that lies within the
    // analysis' extent from the axis (measured 384 of 459 rows)
    let csv = std::fs::read_to_string(out.join("damage.csv")).unwrap();
    assert!(csv.starts_with("kind,x,y,z,r,theta_deg\n"), "{}", &csv[..40.min(csv.len())]);
    let extent = b["geometry"]["extent"].as_f64().unwrap();
    let near = csv
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(4).unwrap().parse::<f64>().unwrap() < extent)
        .count() as u64;
    let rose: u64 = b["rose"].as_array().unwrap().iter().map(|x| x[1].as_u64().unwrap()).sum();
    assert_eq!(
        near,
        rose,
        "{} rows, {near} within {extent} m, {rose} in the rose",
        csv.lines().count() - 1
    );
    assert!(rose > 0);
    for png in ["cross_section.png", "damage_rose.png", "porosity_map.png"] {
        assert_eq!(&std::fs::read(out.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
    // report.html: one page, every picture inlined, the breakout's type and length in it
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 5, "five pictures inlined");
    assert!(!html.contains("not available"));
    assert!(html.contains(&format!("<tr><th>type</th><td>{kind}</td></tr>")));
    // spall analyze on the folder: the same breakout, from the saved states
    let o = spall_cmd().arg("analyze").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again: Value = serde_json::from_str(&std::fs::read_to_string(out.join("analysis/breakout.json")).unwrap()).unwrap();
    assert_eq!(&again, b, "the analysis from final.spall is the run's");

    // --resume from the last checkpoint the run wrote (in the equilibrium, every 5,000 steps)
    // into a copy of the folder: the same end, bitwise
    let copy = dir.path().join("copy");
    assert!(std::process::Command::new("cp")
        .arg("-r")
        .arg(&out)
        .arg(&copy)
        .status()
        .unwrap()
        .success());
    let ck: Value = {
        let o = spall_cmd()
            .arg("run")
            .arg(&scenario)
            .args(["--quiet", "--out"])
            .arg(&copy)
            .arg("--resume")
            .arg(copy.join("checkpoint.spall"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(copy.join("summary.json")).unwrap()).unwrap()
    };
    let rc = &ck["results"];
    let from = rc["resumed_from_step"].as_u64().expect("it says where it resumed");
    assert!(from > r["steps_loading"].as_u64().unwrap(), "resumed at {from}");
    assert_eq!(&rc["breakout"], b, "the resumed run ends with the same breakout");
    for k in ["walls_final", "unbalanced_ratio_final", "steps_equilibrium", "particles"] {
        assert_eq!(rc[k], r[k], "{k}");
    }
    // a run that blows up (E_c raised a thousand times on the made specimen: the time step is
    // then thirty times its critical one until its next refresh) stops with the guard's
    // error, where and when, and no summary of a completed run
    let blow = dir.path().join("blow.json");
    std::fs::write(
        &blow,
        format!(
            r#"{{ "drilling": {{ "specimen": "{}", "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006,
                 "material": {{ "contact_modulus": 7e12 }} }} }}"#,
            shipped_specimen("castlegate-slab-quick").display()
        ),
    )
    .unwrap();
    let o = spall_cmd()
        .args(["run", "--quiet", "--out"])
        .arg(dir.path().join("blow"))
        .arg(&blow)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "it blew up and said so");
    assert!(err.contains("blew up at step") && err.contains("particle"), "{err}");
    assert!(!dir.path().join("blow/summary.json").exists());
    let strip = |t: String| t.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect::<Vec<_>>();
    assert_eq!(
        strip(std::fs::read_to_string(copy.join("history.csv")).unwrap()),
        strip(std::fs::read_to_string(out.join("history.csv")).unwrap()),
        "the same history but its wall-clock column"
    );
}

#[test]
fn bad_drilling_input_is_refused_by_name() {
    let dir = temp_dir("drilling-bad");
    let slab = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-slab-quick.json");
    let cyl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-cylinder-small.json");
    let check = |body: &str| {
        let f = dir.path().join("bad.json");
        std::fs::write(&f, format!(r#"{{ "drilling": {{ {body} }} }}"#)).unwrap();
        let o = spall_cmd().arg("check").arg(&f).output().unwrap();
        assert!(!o.status.success(), "{body}");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let g = |p: &std::path::Path| format!(r#""specimen": {{ "generate": "{}" }}"#, p.display());
    // the slab is 48 mm across: a 13 mm hole leaves less than a hole radius to the walls
    let e = check(&format!(r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.013"#, g(&slab)));
    assert!(e.contains("drilling.hole_radius: the hole (radius 0.013 m"), "{e}");
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "flaws": [{{ "theta_deg": 90, "length": -1, "width": 0.002 }}]"#,
        g(&slab)
    ));
    assert!(e.contains("drilling.flaws[0].length"), "{e}");
    let e = check(&format!(r#"{}, "stress": [50e6, -20e6, 30e6], "hole_radius": 0.006"#, g(&slab)));
    assert!(e.contains("drilling.stress[1]: must be in [0, 1000000000] (got -20000000)"), "{e}");
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "ramp_stages": 0"#,
        g(&slab)
    ));
    assert!(e.contains("drilling.ramp_stages: must be in [1, 1000] (got 0)"), "{e}");
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "ramp_steps": 10, "ramp_stages": 1000"#,
        g(&slab)
    ));
    assert!(e.contains("drilling.ramp_steps: 10 steps cannot hold 1000 stages"), "{e}");
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "hole_center": [1, 0]"#,
        g(&slab)
    ));
    assert!(e.contains("drilling.hole_center: (1e0, 0e0) m is outside the slab"), "{e}");
    // a flaw 5 m wide reaches far beyond the 48 mm slab, though it is only 1 mm long
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "flaws": [{{ "theta_deg": 0, "length": 0.001, "width": 5 }}]"#,
        g(&slab)
    ));
    assert!(e.contains("drilling.hole_radius: the hole (radius 0.006 m, flaws to 2.500"), "{e}");
    let e = check(&format!(r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006"#, g(&cyl)));
    assert!(
        e.contains("drilling.specimen.generate") && e.contains("does not generate a box"),
        "{e}"
    );
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "material": {{ "contact_modulus": 7e9, "frction": 1 }}"#,
        g(&slab)
    ));
    assert!(e.contains("unknown field `frction`"), "{e}");
}

/// Opt-in (`cargo test --release --test it report_renders -- --ignored`, needs `chromium`): the
/// quick base case's report.html rendered by headless Chromium, and the screenshot looked at:
/// the page is not blank and the cross-section's yellow grains are on it (the inlined pictures
/// decode). `SPALL_REPORT=dir` takes a run folder's report instead of running the case; the
/// screenshot is kept as `SPALL_SHOT` when given.
#[test]
#[ignore]
fn report_renders_in_headless_chromium() {
    let dir = temp_dir("report-shot");
    let report = match std::env::var("SPALL_REPORT") {
        Ok(d) => std::path::PathBuf::from(d).join("report.html"),
        Err(_) => {
            let out = dir.path().join("out");
            let o = spall_cmd()
                .args(["run", "scenarios/drilling-quick.json", "--quiet", "--out"])
                .arg(&out)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            out.join("report.html")
        }
    };
    let shot = std::env::var("SPALL_SHOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| dir.path().join("shot.png"));
    let o = std::process::Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1100,2400",
        ])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", report.canonicalize().unwrap().display()))
        .output()
        .expect("chromium is installed (apt-get install chromium)");
    assert!(shot.exists(), "no screenshot: {}", String::from_utf8_lossy(&o.stderr));
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(ch).collect();
    let ink = px.iter().filter(|p| p[..3].iter().any(|&c| c < 200)).count() as f64 / px.len() as f64;
    let yellow = px.iter().filter(|p| p[0] > 200 && p[1] > 170 && p[1] < 220 && p[2] < 90).count();
    eprintln!(
        "{}: {}x{}, {:.1}% ink, {yellow} yellow pixels",
        shot.display(),
        info.width,
        info.height,
        100.0 * ink
    );
    assert!(ink > 0.05, "the page is blank ({:.2}% ink)", 100.0 * ink);
    assert!(
        yellow > 10_000,
        "the cross-section's grains are not on the page ({yellow} yellow pixels)"
    );
}
