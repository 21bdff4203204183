//! The full-size drilling cube, as a user generates it: `spall run
//! scenarios/generate-castlegate-cube.json`. 80 mm, ~80,000 particles, ~48 minutes on lavapipe
//! with 2 cores, so it is not in the default suite: run it with
//! `cargo test --release --test it full_size -- --ignored` (SPALL_FULL_OUT=DIR keeps its results,
//! default target/full-size-cube).
//!
//! Asserts what the issue asks of a packing held isotropically by servo: the stress in an
//! interior sphere equals the wall stress within 5% per component. The sphere is the report's
//! `interior` one: about the centre, its surface 4 mean grain diameters from every wall. The
//! 5,000-particle cube of `tests/it/generate.rs` is too small for this: its wall layers (the 2 mm
//! next to each wall carry ~20% less than the walls' stress parallel to them) put its interior
//! ~4δ/side ≈ 5% over the walls (δ ≈ 0.4 mm), before any fluctuation.

use std::path::PathBuf;
use std::process::Command;

#[test]
#[ignore = "48 minutes on lavapipe: run with --ignored"]
fn full_size_cube_interior_carries_the_wall_stress_within_5_percent() {
    let out = std::env::var_os("SPALL_FULL_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/full-size-cube"));
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/generate-castlegate-cube.json");
    let o = Command::new(env!("CARGO_BIN_EXE_spall"))
        .args(["run", "--force", "--out"])
        .arg(&out)
        .arg(&scenario)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    eprintln!("{text}");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &summary["results"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert!(f(&r["particles"]) >= 75_000.0, "{} particles", r["particles"]);
    assert!(f(&r["unbalanced_ratio"]) <= 0.01);
    let walls: Vec<f64> = r["stress"].as_array().unwrap().iter().map(f).collect();
    for w in &walls {
        assert!((w / 0.2e6 - 1.0).abs() <= 0.01, "wall stresses {walls:?}");
    }
    let interior = &r["interior"];
    let stress: Vec<f64> = interior["stress"].as_array().unwrap().iter().map(f).collect();
    // measured (seed 1, lavapipe): r = 33.2 mm, 24,834 particles: +3.3%, +3.2%, +4.2%
    assert!(f(&interior["radius"]) > 0.03, "interior sphere r = {}", interior["radius"]);
    for k in 0..3 {
        let e = stress[k] / walls[k] - 1.0;
        assert!(
            e.abs() <= 0.05,
            "interior sphere: σ {stress:?} against {walls:?} at the walls ({:+.1}% on axis {k})",
            100.0 * e
        );
    }
    // and the README's command prints it
    assert!(text.contains("interior sphere (r = "), "{text}");
}
