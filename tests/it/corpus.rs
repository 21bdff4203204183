//! A bad-input corpus, generated: every shipped scenario mutated field by field (each number
//! set to values out of any range, to the wrong type, removed; an unknown key added to each
//! object), and the particle CSV mutated cell by cell, each run through `spall check` as a user
//! would. None may panic; each either passes (a value that is valid there) or exits non-zero
//! with an error that names the file and the field (a path that is the mutated one, a part of
//! it, or under it), or for a CSV the file and the line. The accepted mutants of the small
//! scenarios are then run, a few hundred steps: each ends with finite results or stops with a
//! clear error, never exit 0 with NaN. The state-file corpus is state.rs's fuzz test.

use crate::common::{spall_cmd, temp_dir};
use serde_json::{json, Value};
use std::path::Path;

/// Every leaf (number, string, bool) and object by path, in the notation errors use.
fn paths(v: &Value, p: &str, out: &mut Vec<(String, bool)>) {
    match v {
        Value::Object(m) => {
            out.push((p.to_string(), true));
            for (k, w) in m {
                paths(w, &if p.is_empty() { k.clone() } else { format!("{p}.{k}") }, out);
            }
        }
        Value::Array(a) => {
            for (i, w) in a.iter().enumerate() {
                paths(w, &format!("{p}[{i}]"), out);
            }
        }
        _ => out.push((p.to_string(), false)),
    }
}

/// The path split into keys and indices.
fn parts(p: &str) -> Vec<String> {
    p.split(['.', '[', ']']).filter(|s| !s.is_empty()).map(str::to_string).collect()
}

fn at<'v>(v: &'v mut Value, p: &str) -> &'v mut Value {
    parts(p).iter().fold(v, |v, k| match v {
        Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        other => &mut other[k.as_str()],
    })
}

/// The field path an error names: the text between "FILE: " and the next ": ".
fn named_path<'e>(err: &'e str, file: &str) -> Option<&'e str> {
    let rest = &err[err.find(&format!("{file}: "))? + file.len() + 2..];
    Some(&rest[..rest.find(": ")?])
}

/// `a` is `b`, a part of it, or under it (paths compared key by key).
fn related(a: &str, b: &str) -> bool {
    let (a, b) = (parts(a), parts(b));
    let n = a.len().min(b.len());
    n > 0 && a[..n] == b[..n]
}

struct Outcome {
    refused: usize,
    accepted: Vec<std::path::PathBuf>,
}

fn check(files: &[(std::path::PathBuf, String)], out: &mut Outcome, wrong: &mut Vec<String>) {
    for (f, mutated) in files {
        let o = spall_cmd().arg("check").arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        match o.status.code() {
            Some(0) => out.accepted.push(f.clone()),
            Some(1) => {
                out.refused += 1;
                let ok = match named_path(&err, &name) {
                    Some(p) => related(p, mutated) || mutated.is_empty() && p == "(schema)",
                    // a group taken away: the CSV line that names it is blamed, by file and line
                    None => mutated.starts_with("groups") && err.contains(".csv:") && err.contains("is not defined under \"groups\""),
                };
                if !ok {
                    wrong.push(format!("{name} ({mutated}): {}", err.lines().next().unwrap_or("")));
                }
            }
            c => wrong.push(format!("{name} ({mutated}): exit {c:?}, {err}")),
        }
    }
}

#[test]
fn generated_bad_scenarios_are_refused_by_name_and_never_panic() {
    let dir = temp_dir("corpus");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/data");
    let mut files = Vec::new();
    let bad: [Value; 7] = [json!(-1), json!(0), json!(1e308), json!("x"), Value::Null, json!([]), json!({})];
    for src in [
        "collision",
        "platens",
        "compress-box",
        "bonded-ucs",
        "generate-castlegate-small",
        "generate-castlegate-cylinder-small",
    ] {
        let text = std::fs::read_to_string(format!("scenarios/{src}.json")).unwrap();
        let mut base: Value = serde_json::from_str(&text).unwrap();
        // the dense boxes smaller, so that each check takes milliseconds
        if let Some(c) = base.pointer_mut("/particles/dense_box/count") {
            *c = json!(300);
        }
        let mut all = Vec::new();
        paths(&base, "", &mut all);
        for (k, (p, object)) in all.iter().enumerate() {
            let mut variants: Vec<(Value, String)> = Vec::new();
            if *object {
                // an unknown key in every object
                let mut v = base.clone();
                at(&mut v, p)["frist_wall"] = json!(6);
                let key = if p.is_empty() {
                    "frist_wall".to_string()
                } else {
                    format!("{p}.frist_wall")
                };
                variants.push((v, key));
            } else {
                for b in &bad {
                    let mut v = base.clone();
                    *at(&mut v, p) = b.clone();
                    variants.push((v, p.clone()));
                }
            }
            if !p.is_empty() && !p.ends_with(']') {
                // the key removed
                let mut v = base.clone();
                let (parent, key) = p.rsplit_once('.').unwrap_or(("", p));
                at(&mut v, parent).as_object_mut().unwrap().remove(key);
                // without "generate" the file is a run scenario, and its particles are missing
                let blame = if p == "generate" { "particles".to_string() } else { p.clone() };
                variants.push((v, blame));
            }
            for (j, (v, blame)) in variants.into_iter().enumerate() {
                let f = dir.path().join(format!("{src}-{k}-{j}.json"));
                let text = serde_json::to_string_pretty(&v).unwrap();
                std::fs::write(&f, text.replace("data/", &format!("{}/", data.display()))).unwrap();
                files.push((f, blame));
            }
        }
    }
    let mut out = Outcome {
        refused: 0,
        accepted: Vec::new(),
    };
    let mut wrong = Vec::new();
    check(&files, &mut out, &mut wrong);
    for f in &out.accepted {
        let text = std::fs::read_to_string(f).unwrap();
        if text.contains("1e308") {
            let (_, blame) = files.iter().find(|(g, _)| g == f).unwrap();
            eprintln!("  accepted 1e308 at {blame}");
        }
    }
    eprintln!(
        "{} mutated scenarios: {} refused by name, {} accepted as valid",
        files.len(),
        out.refused,
        out.accepted.len()
    );
    assert!(files.len() >= 150, "{} cases", files.len());
    assert!(
        wrong.is_empty(),
        "{} errors that panic or blame no or the wrong field:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    // most mutants are wrong somewhere: a corpus mostly accepted tests nothing
    assert!(out.refused * 10 >= files.len() * 7, "{} of {} refused", out.refused, files.len());

    // the accepted mutants of the two small scenarios run (300 steps): finite results, or a
    // clear stop with a failed summary; never exit 0 with a NaN
    let mut ran = (0, 0);
    for f in out.accepted.iter().filter(|f| {
        let n = f.file_name().unwrap().to_string_lossy();
        n.starts_with("collision-") || n.starts_with("platens-")
    }) {
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
        if v["steps"].as_u64().is_some_and(|s| s > 300) {
            v["steps"] = json!(300);
        }
        std::fs::write(f, serde_json::to_string(&v).unwrap()).unwrap();
        let o = spall_cmd()
            .args(["run", "--quiet", "--out"])
            .arg(f.with_extension("out"))
            .arg(f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let summary = std::fs::read_to_string(f.with_extension("out").join("summary.json")).unwrap_or_default();
        match o.status.code() {
            Some(0) => {
                ran.0 += 1;
                // every result a number (serde_json writes a NaN or an infinity as null)
                let doc: Value = serde_json::from_str(&summary).unwrap();
                let results = doc["results"].as_object().expect("a completed run's results");
                for (k, v) in results {
                    assert!(!v.is_null(), "{}: exit 0 with {k} = null", f.display());
                }
            }
            Some(1) => {
                ran.1 += 1;
                assert!(err.starts_with("error: ") && err.len() > 30, "{}: {err}", f.display());
                eprintln!("  stopped: {}", err.lines().next().unwrap_or(""));
            }
            c => panic!("{}: exit {c:?}: {err}", f.display()),
        }
    }
    eprintln!(
        "accepted small mutants run: {} completed with finite results, {} stopped with an error",
        ran.0, ran.1
    );
}

#[test]
fn generated_bad_particle_csvs_name_the_line() {
    let dir = temp_dir("csv-corpus");
    let original = std::fs::read_to_string("scenarios/data/column.csv").unwrap();
    let lines: Vec<&str> = original.lines().collect();
    let scenario = std::fs::read_to_string("scenarios/platens.json").unwrap();
    let mut files = Vec::new();
    let mut write = |k: usize, csv: String, line: usize| {
        let c = dir.path().join(format!("c{k}.csv"));
        std::fs::write(&c, csv).unwrap();
        let s = dir.path().join(format!("csv-{k}.json"));
        std::fs::write(&s, scenario.replace("data/column.csv", c.to_str().unwrap())).unwrap();
        files.push((s, c, line));
    };
    let cells = ["x", "nan", "inf", "-inf", "1e308", "", "-1", "0", "1,2", "\"3"];
    let mut k = 0;
    // a cell of the header, of the first rows and of the last, in every column
    for row in [0, 1, 2, lines.len() - 1] {
        for col in 0..5 {
            for (c, cell) in cells.iter().enumerate() {
                if (row + col + c) % 2 == 1 && row > 0 {
                    continue; // half the combinations in data rows: enough to cover each kind
                }
                let mut rows: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
                let mut f: Vec<String> = rows[row].split(',').map(str::to_string).collect();
                f[col] = cell.to_string();
                rows[row] = f.join(",");
                write(k, rows.join("\n") + "\n", row + 1);
                k += 1;
            }
        }
    }
    // rows cut short or grown, an empty file, a header only, a byte-order mark (valid)
    let cut = lines[3].rsplit_once(',').unwrap().0.to_string();
    write(k, [lines[0], lines[1], lines[2], &cut].join("\n") + "\n", 4);
    write(k + 1, String::new(), 1);
    write(k + 2, format!("{}\n", lines[0]), 1);
    write(k + 3, format!("\u{feff}{original}"), 0);
    let (mut refused, mut accepted, mut wrong) = (0, 0, Vec::new());
    for (s, c, line) in &files {
        let o = spall_cmd().arg("check").arg(s).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        match o.status.code() {
            Some(0) => accepted += 1,
            Some(1) => {
                refused += 1;
                // "FILE.csv:LINE: message"
                let named = format!("{}:{line}:", c.display());
                let blames_file = err.contains(&format!("{}:", c.display()));
                // a moved position can put two particles on top of each other, or one behind a wall: the
                // check names them
                let overlap = err.contains("overlap by") && err.contains("at the start") || err.contains("of its radius into this wall");
                // a damaged header shows in its own line or as the first row no longer fitting it
                let first_row = *line == 1 && err.contains(&format!("{}:2:", c.display()));
                if !(overlap || blames_file && (err.contains(&named) || first_row)) {
                    wrong.push(format!("{} (line {line}): {}", c.display(), err.lines().next().unwrap_or("")));
                }
            }
            code => wrong.push(format!("{}: exit {code:?} {err}", c.display())),
        }
    }
    eprintln!(
        "{} mutated CSVs: {refused} refused naming file and line, {accepted} accepted",
        files.len()
    );
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert!(files.len() >= 100 && refused * 2 >= files.len(), "{refused} of {}", files.len());
}
