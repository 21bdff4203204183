//! The triaxial programme as a user runs it: a small Castlegate cylinder generated first, a UCS
//! and a confined test on it, each with its history and Appendix C's properties, and the
//! Mohr–Coulomb fit over them; bad programmes refused by name.

use crate::common::{spall_cmd, temp_dir};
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
            // proportional control lags the dilating specimen: measured 30% high at the end at
            // 20/s here (12% at 5/s); 40% allowed, where a servo that lost the wall (σ_lateral
            // near 0, or runaway) fails
            let worst = rows.iter().map(|r| (r[7] - s3).abs() / s3).fold(0.0, f64::max);
            assert!(worst < 0.4, "σ3 {s3}: the lateral stress strayed by {worst}");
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
    assert!(phi > 0.0 && phi < 90.0 && c.is_finite() && r2 > 0.0 && r2 <= 1.0, "{mc}");
    let peaks_csv = std::fs::read_to_string(out.join("peaks.csv")).unwrap();
    assert_eq!(peaks_csv.lines().count(), 4);
    assert!(!out.join("INCOMPLETE").exists());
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
}
