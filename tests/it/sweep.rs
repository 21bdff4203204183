//! Sweeps as a user runs them: a 3-point grid gives 3 folders and a 3-row table; points checked
//! before anything runs (a misspelt field named); the Slurm files parse (`bash -n`), run one
//! array task as Slurm would, and gather a table from fake results.

use crate::common::{spall_cmd, temp_dir};

fn sweep_file(dir: &std::path::Path, name: &str, grid: &str) -> std::path::PathBuf {
    let f = dir.join(name);
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/collision.json");
    std::fs::write(
        &f,
        format!(r#"{{ "name": "s", "base": "{}", "grid": {{ {grid} }} }}"#, base.display()),
    )
    .unwrap();
    f
}

fn table(path: &std::path::Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let mut rows = vec![h];
    rows.extend(r.records().map(|x| x.unwrap().iter().map(str::to_string).collect()));
    rows
}

#[test]
fn a_three_point_sweep_gives_three_folders_and_a_three_row_table() {
    let dir = temp_dir("sweep");
    let f = sweep_file(dir.path(), "damping.json", r#""material.damping": [0.0, 0.3, 0.7]"#);
    let out = dir.path().join("out");
    let o = spall_cmd()
        .args(["sweep", "--jobs", "2", "--out"])
        .arg(&out)
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for k in 0..3 {
        assert!(out.join(format!("point-{k:03}/summary.json")).exists());
    }
    let t = table(&out.join("table.csv"));
    assert_eq!(t.len(), 4, "a header and three rows");
    let col = |name: &str| {
        t[0].iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}: {:?}", t[0]))
    };
    let (d, ke, st) = (col("material.damping"), col("kinetic_energy_final_j"), col("status"));
    let damping: Vec<f64> = t[1..].iter().map(|r| r[d].parse().unwrap()).collect();
    assert_eq!(damping, [0.0, 0.3, 0.7]);
    assert!(t[1..].iter().all(|r| r[st] == "completed"));
    // the physics is in the table: more local damping, less kinetic energy left after the bounce
    let k: Vec<f64> = t[1..].iter().map(|r| r[ke].parse().unwrap()).collect();
    assert!(k[0] > k[1] && k[1] > k[2], "{k:?}");
    assert!(std::fs::read_to_string(out.join("table.md")).unwrap().lines().count() == 5);
    // a second sweep into the same folder is refused without --force
    let o = spall_cmd().args(["sweep", "--out"]).arg(&out).arg(&f).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--force"));
}

#[test]
fn a_sweep_over_a_misspelt_field_is_refused_before_it_runs() {
    let dir = temp_dir("sweep-bad");
    let f = sweep_file(dir.path(), "bad.json", r#""material.contact.linear.frction": [0.1, 0.2]"#);
    let out = dir.path().join("out");
    let o = spall_cmd().args(["sweep", "--out"]).arg(&out).arg(&f).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("material.contact.linear.frction: unknown field `frction`") && e.contains("point-000"),
        "{e}"
    );
    assert!(!out.join("point-000/summary.json").exists(), "nothing ran");
    let f = sweep_file(dir.path(), "empty.json", r#""seed": []"#);
    let o = spall_cmd()
        .args(["sweep", "--out"])
        .arg(dir.path().join("o2"))
        .arg(&f)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("grid.seed: must be a non-empty list"));
}

#[test]
fn the_slurm_files_parse_run_a_task_and_gather() {
    let dir = temp_dir("sweep-slurm");
    let f = sweep_file(dir.path(), "s.json", r#""material.damping": [0.0, 0.7], "seed": [1, 2]"#);
    let (out, slurm) = (dir.path().join("out"), dir.path().join("slurm"));
    let o = spall_cmd()
        .args(["sweep", "--out"])
        .arg(&out)
        .arg("--emit-slurm")
        .arg(&slurm)
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for s in ["run.sbatch", "gather.sbatch", "submit.sh"] {
        let o = std::process::Command::new("bash").arg("-n").arg(slurm.join(s)).output().unwrap();
        assert!(o.status.success(), "{s}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let run = std::fs::read_to_string(slurm.join("run.sbatch")).unwrap();
    assert!(run.contains("#SBATCH --array=0-3") && run.contains("--gres=gpu:1"), "{run}");
    // array task 2 as Slurm would start it (the #SBATCH lines are comments to bash)
    let o = std::process::Command::new("bash")
        .arg(slurm.join("run.sbatch"))
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SPALL", env!("CARGO_BIN_EXE_spall"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("point-002/summary.json").exists() && !out.join("point-001/summary.json").exists());
    // fake results for point 0, then the gather step
    std::fs::write(
        out.join("point-000/summary.json"),
        r#"{ "status": "completed", "results": { "steps": 7, "kinetic_energy_final_j": 1.5,
             "breakout": { "kind": "V-shaped", "length_sigma_h": 0.0123456 }, "rose": [[0, 3], [10, 4]] } }"#,
    )
    .unwrap();
    let o = std::process::Command::new("bash")
        .arg(slurm.join("gather.sbatch"))
        .env("SPALL", env!("CARGO_BIN_EXE_spall"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = table(&out.join("table.csv"));
    assert_eq!(t.len(), 5);
    let col = |name: &str| t[0].iter().position(|h| h == name).unwrap();
    assert_eq!(
        (t[1][col("steps")].as_str(), t[1][col("kinetic_energy_final_j")].as_str()),
        ("7", "1.5")
    );
    assert_eq!((t[1][col("material.damping")].as_str(), t[1][col("seed")].as_str()), ("0.0", "1"));
    assert_eq!(t[2][col("status")], "not run");
    assert_eq!(t[3][col("status")], "completed");
    assert_eq!(t[4][col("seed")], "2");
    assert_eq!(
        (t[1][col("breakout.kind")].as_str(), t[1][col("rose[1][1]")].as_str()),
        ("V-shaped", "4")
    );
    // the table to read has the scalars to 4 figures, the lists only in table.csv
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    let lines: Vec<&str> = md.lines().collect();
    let head: Vec<&str> = lines[0].trim_matches('|').split('|').map(str::trim).collect();
    assert!(
        head.contains(&"breakout.length_sigma_h") && !head.iter().any(|h| h.contains('[')),
        "{head:?}"
    );
    let row: Vec<&str> = lines[2].trim_matches('|').split('|').map(str::trim).collect();
    let at = |name: &str| row[head.iter().position(|h| *h == name).unwrap()];
    assert_eq!(
        (at("breakout.kind"), at("breakout.length_sigma_h"), at("steps")),
        ("V-shaped", "0.01235", "7")
    );
    assert!(md.contains("4 columns of lists"), "{md}");
}

#[test]
fn a_shipped_sweep_named_relative_to_the_working_folder_plans_its_points() {
    // scenarios/sweep-sws-ec.json as a user names it from the repository: its base is a
    // triaxial whose specimen is generated from a file beside it. Each point's scenario is
    // written elsewhere, so that path must not stay relative (it did, and every point failed
    // its check)
    let dir = temp_dir("sweep-shipped");
    let (out, slurm) = (dir.path().join("out"), dir.path().join("slurm"));
    let o = spall_cmd()
        .args(["sweep", "scenarios/sweep-sws-ec.json", "--out"])
        .arg(&out)
        .arg("--emit-slurm")
        .arg(&slurm)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for k in 0..3 {
        let sc = std::fs::read_to_string(out.join(format!("point-{k:03}/scenario.json"))).unwrap();
        let v: serde_json::Value = serde_json::from_str(&sc).unwrap();
        let g = v["triaxial"]["specimen"]["generate"].as_str().unwrap();
        assert!(std::path::Path::new(g).is_absolute() && std::path::Path::new(g).exists(), "{g}");
        assert!(v["triaxial"]["material"]["contact_modulus"].as_f64().unwrap() > 0.0);
        let c = spall_cmd()
            .arg("check")
            .arg(out.join(format!("point-{k:03}/scenario.json")))
            .output()
            .unwrap();
        assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    }
    // a point's own paths are the sweep file's: the Chapter 6 sweep's porosity point names the
    // slab generation beside it; its λ points re-bond the base's slab
    let out = dir.path().join("ch6");
    let o = spall_cmd()
        .args(["sweep", "scenarios/sweep-drilling-chapter6.json", "--out"])
        .arg(&out)
        .arg("--emit-slurm")
        .arg(dir.path().join("ch6-slurm"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let point = |k: usize| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(format!("point-{k:03}/scenario.json"))).unwrap()).unwrap()
    };
    for (k, lambda) in [(7, 0.2), (8, 0.45)] {
        assert_eq!(point(k)["drilling"]["material"]["bonded_fraction"].as_f64(), Some(lambda));
    }
    {
        let v = point(9);
        let g = v["drilling"]["specimen"]["generate"].as_str().unwrap();
        assert!(
            std::path::Path::new(g).is_absolute() && g.ends_with("generate-castlegate-slab-narrow-psd.json"),
            "{g}"
        );
        assert!(std::path::Path::new(g).exists(), "{g}");
    }
}
