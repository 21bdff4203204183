//! A bonded, crushable specimen driven from a scenario file as a user runs it: bonds on exactly
//! λ of the contacts, breaks and crushes logged to events.csv in step order, the same run twice
//! gives bitwise the same files.

use crate::common::{spall_cmd, temp_dir};
use std::path::Path;

const SCENARIO: &str = r#"{
  "name": "small bonded block",
  "seed": 4,
  "material": { "base": "castlegate", "bond": { "gap": 2e-5 },
                "crushing": { "strength": 3e7, "weibull_modulus": 3 } },
  "particles": { "dense_box": { "count": 800, "radius": [0.0004, 0.0013], "solid_fraction": 0.55 } },
  "walls": [ { "box_fit": { "margin": 0 }, "faces": "z", "strain_rate": [0, 0, 60], "stiffness": 3.64e7 } ],
  "time_step": { "auto": { "safety": 0.8, "max": 1e-6 } },
  "steps": 3000,
  "steps_per_submit": 100,
  "output": { "history_every": 500 }
}"#;

fn run(scenario: &Path, out: &Path) {
    let o = spall_cmd()
        .args(["run", "--quiet", "--out"])
        .arg(out)
        .arg(scenario)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bonded_scenario_logs_damage_deterministically() {
    let scratch = temp_dir("bonded");
    let dir = scratch.path().to_path_buf();
    let file = dir.join("bonded.json");
    std::fs::write(&file, SCENARIO).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    run(&file, &a);
    run(&file, &b);
    for f in ["events.csv", "bonds.csv", "particles.csv", "history.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between runs"
        );
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    let r = &summary["results"];
    // exactly round(λ × pairs within the bond gap)
    let res = spall::scenario::load(&file).unwrap();
    let pos: Vec<_> = res.particles.iter().map(|p| p.pos).collect();
    let rad: Vec<_> = res.particles.iter().map(|p| p.radius).collect();
    let pairs = spall::rock::contact_pairs(&pos, &rad, 2e-5).len();
    let bonds = r["bonds_installed"].as_u64().unwrap() as usize;
    assert_eq!(bonds, (0.3 * pairs as f64).round() as usize, "{pairs} pairs");
    assert_eq!(summary["material"]["bond"]["normal_strength"], 400e6);
    let (t, s, c) = (
        r["bonds_broken_tension"].as_u64().unwrap() as usize,
        r["bonds_broken_shear"].as_u64().unwrap() as usize,
        r["particles_crushed"].as_u64().unwrap() as usize,
    );
    eprintln!("{bonds} bonds of {pairs} pairs; broken {t} tension + {s} shear, {c} crushed");
    assert!(t + s > 0 && c > 0, "damage happened");
    let events = std::fs::read_to_string(a.join("events.csv")).unwrap();
    let rows: Vec<Vec<&str>> = events.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), t + s + c);
    assert_eq!(rows.iter().filter(|r| r[2] == "crush").count(), c);
    let steps: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(steps.windows(2).all(|w| w[0] <= w[1]), "events in step order");
    let bonds_csv = std::fs::read_to_string(a.join("bonds.csv")).unwrap();
    assert_eq!(bonds_csv.lines().count(), 1 + bonds);
    assert_eq!(bonds_csv.lines().filter(|l| l.contains(",shear,")).count(), s);
    let hist = std::fs::read_to_string(a.join("history.csv")).unwrap();
    assert!(hist
        .lines()
        .next()
        .unwrap()
        .contains("bonds_intact,broken_tension,broken_shear,crushed"));
    let _ = std::fs::remove_dir_all(&dir);
}
