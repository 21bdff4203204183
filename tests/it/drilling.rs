//! The main job as a user runs it: the quick base case (a Castlegate slab made first, σH 50,
//! σh 20, σv 30 MPa, a hole drilled by a stiffness ramp and removal, back to rest), its
//! breakout analysis and pictures; `spall analyze` redoing the analysis from the run folder;
//! bad drilling input refused by name.

use crate::common::{spall_cmd, temp_dir};
use serde_json::Value;

#[test]
fn the_quick_base_case_drills_breaks_across_sigma_h_and_analyses_itself() {
    let dir = temp_dir("drilling");
    let out = dir.path().join("out");
    let o = spall_cmd()
        .args(["run", "scenarios/drilling-base-quick.json", "--quiet", "--out"])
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
    let dmg = |d: &Value| ["crushed", "broken_tension", "broken_shear"].iter().map(|k| d[k].as_u64().unwrap()).sum::<u64>();
    // Kirsch's hoop stress at the wall is 3σH - σh = 130 MPa across σh (θ 90°, 270°) and
    // 3σh - σH = 10 MPa along σH: the damage is where the stress is
    let (across, along) = (dmg(&dirs[0]) + dmg(&dirs[1]), dmg(&dirs[2]) + dmg(&dirs[3]));
    assert!(across > 0 && across > 2 * along, "damage across σh {across}, along σH {along}");
    let (lh, lhh) = (
        b["length_sigma_h"].as_f64().unwrap(),
        0.5 * (dirs[2]["length"].as_f64().unwrap() + dirs[3]["length"].as_f64().unwrap()),
    );
    assert!(lh > 0.006 && lh >= lhh, "L along σh {lh}, along σH {lhh}");
    let kind = b["kind"].as_str().unwrap();
    assert!(["uniform", "V-shaped", "fracture-like"].contains(&kind), "{kind}");
    // the damage in damage.csv is the breakout's, the rose holds it all
    let csv = std::fs::read_to_string(out.join("damage.csv")).unwrap();
    let rose: u64 = b["rose"].as_array().unwrap().iter().map(|x| x[1].as_u64().unwrap()).sum();
    assert!(csv.lines().count() as u64 > rose, "{} rows, {rose} in the rose", csv.lines().count());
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
    let e = check(&format!(r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "ramp_stages": 0"#, g(&slab)));
    assert!(e.contains("drilling.ramp_stages: must be in [1, 1000] (got 0)"), "{e}");
    let e = check(&format!(r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006"#, g(&cyl)));
    assert!(e.contains("drilling.specimen.generate") && e.contains("does not generate a box"), "{e}");
    let e = check(&format!(
        r#"{}, "stress": [50e6, 20e6, 30e6], "hole_radius": 0.006, "material": {{ "contact_modulus": 7e9, "frction": 1 }}"#,
        g(&slab)
    ));
    assert!(e.contains("unknown field `frction`"), "{e}");
}
