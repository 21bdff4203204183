//! Parameter sweeps (SPEC §11): a base scenario and variations of any of its fields (a grid: every
//! combination of the values listed per field; or a list of points), one run per point in its own
//! folder, and one table of every point's derived results (CSV and Markdown). Points run N at a
//! time as child `spall run` processes, or are written out with a Slurm job-array script whose
//! last step gathers the table, for a cluster.
//!
//! A sweep file:
//! ```json
//! { "name": "friction", "base": "compress-box.json",
//!   "grid": { "material.contact.linear.friction": [0.3, 0.5, 0.7], "seed": [1, 2] } }
//! ```
//! or `"points": [ { "material.density": 2000 }, { "material.density": 2650 } ]`. Field paths are
//! dotted, `[k]` for list entries (`walls[0].stiffness`). Each point is written as an ordinary
//! scenario file (OUT/point-NNN/scenario.json, its relative paths made absolute) and checked
//! before anything runs: an unknown or misspelt field is refused by name.

use crate::error::{Error, Result};
use serde_json::Value;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    #[serde(default)]
    pub name: String,
    /// The base scenario, relative to the sweep file.
    pub base: PathBuf,
    /// Every combination of these values (in the order given, the last field varying fastest).
    #[serde(default)]
    pub grid: serde_json::Map<String, Value>,
    /// Or (and) these points, each a set of field values.
    #[serde(default)]
    pub points: Vec<serde_json::Map<String, Value>>,
}

/// One point: its folder name and the values set.
#[derive(Clone, Debug)]
pub struct Point {
    pub name: String,
    pub values: Vec<(String, Value)>,
    pub scenario: PathBuf,
}

/// A sweep made concrete: the points' scenario files written under `out`.
pub struct Plan {
    pub out: PathBuf,
    pub points: Vec<Point>,
    /// The varied fields, in table order.
    pub fields: Vec<String>,
}

/// The keys whose string values are paths, relative to the scenario that holds them.
const PATH_KEYS: &[&str] = &["csv", "specimen", "generate"];

fn absolutize(v: &mut Value, base: &Path, key: Option<&str>) {
    match v {
        Value::Object(m) => {
            for (k, w) in m.iter_mut() {
                absolutize(w, base, Some(k));
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|w| absolutize(w, base, key)),
        Value::String(s) if key.is_some_and(|k| PATH_KEYS.contains(&k)) && Path::new(s.as_str()).is_relative() => {
            *s = base.join(s.as_str()).display().to_string();
        }
        _ => {}
    }
}

/// Sets the field at a dotted path, creating objects on the way; the error names the path.
fn set(root: &mut Value, path: &str, value: Value, file: &str) -> Result<()> {
    let bad = |m: String| Error::scenario(file, path, m);
    let mut parts: Vec<(String, Option<usize>)> = Vec::new();
    for p in path.split('.') {
        if p.is_empty() {
            return Err(bad("an empty part in the field's path".into()));
        }
        match p.split_once('[') {
            Some((k, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse::<usize>().ok())
                    .ok_or_else(|| bad(format!("'{p}': an index is written [k]")))?;
                parts.push((k.to_string(), Some(i)));
            }
            None => parts.push((p.to_string(), None)),
        }
    }
    let mut v = root;
    let n = parts.len();
    for (k, (key, idx)) in parts.into_iter().enumerate() {
        let last = k + 1 == n;
        let obj = v
            .as_object_mut()
            .ok_or_else(|| bad(format!("'{key}' is under a value that is not an object")))?;
        if last && idx.is_none() {
            obj.insert(key, value);
            return Ok(());
        }
        let next = obj.entry(key.clone()).or_insert_with(|| {
            if idx.is_some() {
                Value::Array(vec![])
            } else {
                Value::Object(Default::default())
            }
        });
        v = match idx {
            Some(i) => {
                let len = next.as_array().map_or(0, |a| a.len());
                let a = next.as_array_mut().ok_or_else(|| bad(format!("'{key}' is not a list")))?;
                let e = a.get_mut(i).ok_or_else(|| bad(format!("'{key}' has {len} entries, no [{i}]")))?;
                if last {
                    *e = value;
                    return Ok(());
                }
                e
            }
            None => next,
        };
    }
    Ok(())
}

/// The folder a file's relative paths are relative to, made absolute where it exists.
fn folder_of(file: &Path) -> std::path::PathBuf {
    let dir = file.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf())
}

/// A sweep's (or calibration's) base scenario, named relative to `file`, with its relative paths
/// made absolute: the points' scenarios live elsewhere, and their paths must not depend on
/// where spall runs.
pub fn load_base(file: &Path, base: &Path) -> Result<Value> {
    let fname = file.display().to_string();
    let dir = file.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let base_path = dir.join(base);
    let base_text =
        std::fs::read_to_string(&base_path).map_err(|e| Error::scenario(&fname, "base", format!("{}: {e}", base_path.display())))?;
    let mut v: Value = serde_json::from_str(base_text.strip_prefix('\u{feff}').unwrap_or(&base_text))
        .map_err(|e| Error::scenario(base_path.display().to_string(), "(syntax)", e.to_string()))?;
    absolutize(&mut v, &folder_of(&base_path), None);
    Ok(v)
}

/// One point: the base with `values` set, written as OUT/<name>/scenario.json and checked as
/// `spall check` would before anything runs (an error names the field in `fname`, the file
/// that asked for the point, whose folder `dir` the values' relative paths are relative to: a
/// point's `"drilling.specimen.generate": "slab.json"`). A folder that already holds this very
/// scenario and its summary.json is left as it is (a resumed calibration reuses the run).
pub fn write_point(base: &Value, values: Vec<(String, Value)>, out: &Path, name: &str, fname: &str, dir: &Path) -> Result<Point> {
    let mut v = base.clone();
    for (path, val) in &values {
        let mut val = val.clone();
        let key = path.rsplit('.').next().map(|k| k.split('[').next().unwrap_or(k));
        absolutize(&mut val, dir, key);
        set(&mut v, path, val, fname)?;
    }
    let pdir = out.join(name);
    std::fs::create_dir_all(&pdir).map_err(|e| Error::io(&pdir, e))?;
    let scenario = pdir.join("scenario.json");
    let text = serde_json::to_string_pretty(&v).map_err(|e| Error::scenario(fname, "(sweep)", e.to_string()))?;
    if std::fs::read_to_string(&scenario).ok().as_deref() != Some(text.as_str()) {
        let _ = std::fs::remove_file(pdir.join("summary.json"));
        crate::output::write_atomic(&scenario, text.as_bytes())?;
    }
    crate::scenario::load_job(&scenario).map_err(|e| match e {
        Error::Scenario { field, message, .. } => Error::scenario(
            fname,
            field.clone(),
            format!(
                "{message} (at {name}: {})",
                values.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", ")
            ),
        ),
        e => e,
    })?;
    Ok(Point {
        name: name.to_string(),
        values,
        scenario,
    })
}

/// Whether `path` holds a sweep (a JSON object with a `base`, and no calibration `targets`), not
/// a scenario.
pub fn is_sweep_file(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(t.strip_prefix('\u{feff}').unwrap_or(&t)).ok())
        .is_some_and(|v| v.get("base").is_some() && v.get("targets").is_none())
}

/// Reads a sweep file and writes every point's scenario under `out` (refusing a folder that
/// holds a table unless `force`), each checked as `spall check` would.
pub fn plan(file: &Path, out: &Path, force: bool) -> Result<Plan> {
    let fname = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    let sw: SweepFile = serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text))
        .map_err(|e| Error::scenario(&fname, "(sweep)", e.to_string()))?;
    let base = load_base(file, &sw.base)?;
    // the points: the grid's combinations, then the listed ones
    let mut sets: Vec<Vec<(String, Value)>> = Vec::new();
    let mut fields: Vec<String> = Vec::new();
    if !sw.grid.is_empty() {
        let axes: Vec<(String, Vec<Value>)> = sw
            .grid
            .iter()
            .map(|(k, v)| match v {
                Value::Array(a) if !a.is_empty() => Ok((k.clone(), a.clone())),
                _ => Err(Error::scenario(&fname, format!("grid.{k}"), "must be a non-empty list of values")),
            })
            .collect::<Result<_>>()?;
        let total: usize = axes.iter().map(|a| a.1.len()).product();
        if total > 100_000 {
            return Err(Error::scenario(&fname, "grid", format!("{total} points: at most 100000")));
        }
        for mut k in 0..total {
            let mut set = vec![(String::new(), Value::Null); axes.len()];
            for (a, (name, vals)) in axes.iter().enumerate().rev() {
                set[a] = (name.clone(), vals[k % vals.len()].clone());
                k /= vals.len();
            }
            sets.push(set);
        }
        fields.extend(axes.iter().map(|a| a.0.clone()));
    }
    for p in &sw.points {
        for k in p.keys() {
            if !fields.contains(k) {
                fields.push(k.clone());
            }
        }
        sets.push(p.iter().map(|(k, v)| (k.clone(), v.clone())).collect());
    }
    if sets.is_empty() {
        return Err(Error::scenario(&fname, "grid", "give a grid of values or a list of points"));
    }
    if out.join("table.csv").exists() && !force {
        return Err(Error::OutputExists {
            path: out.to_path_buf(),
            what: "table.csv".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let dir = folder_of(file);
    let mut points = Vec::new();
    for (k, values) in sets.into_iter().enumerate() {
        points.push(write_point(&base, values, out, &format!("point-{k:03}"), &fname, &dir)?);
    }
    Ok(Plan {
        out: out.to_path_buf(),
        points,
        fields,
    })
}

/// Runs every point as `exe run <scenario> --out <folder>`, `jobs` at a time; returns the points
/// that failed with their messages (a failed point is a row of the table too).
pub fn run(plan: &Plan, exe: &Path, jobs: usize, extra: &[String]) -> Result<Vec<(String, String)>> {
    run_with(plan, exe, jobs, extra, Say::Points, false)
}

/// How much `run_with` says on stderr while its points run.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Say {
    /// Nothing but the points that failed.
    Failures,
    /// Each point's start and end.
    Points,
    /// Each test a programme finishes (a calibration's runs take many minutes each).
    Tests,
}

/// `run`, saying on stderr what `say` asks for. With `resume`, a programme point interrupted
/// earlier (its progress.json written by the same scenario text) keeps the tests it finished.
pub fn run_with(plan: &Plan, exe: &Path, jobs: usize, extra: &[String], say: Say, resume: bool) -> Result<Vec<(String, String)>> {
    let jobs = jobs.max(1);
    let mut failed = Vec::new();
    let mut queue = plan.points.iter();
    let mut running: Vec<(&Point, std::process::Child, usize)> = Vec::new();
    let mut polls = 0u64;
    loop {
        while running.len() < jobs {
            let Some(p) = queue.next() else { break };
            let dir = plan.out.join(&p.name);
            let log = std::fs::File::create(dir.join("log.txt")).map_err(|e| Error::io(dir.join("log.txt"), e))?;
            // the point runs whole (--force), or, resumed, goes on from the tests an interrupted
            // attempt of the same scenario finished; any other attempt's list is not this one's
            let progress = dir.join("progress.json");
            let kept = if resume { kept_tests(&progress, &p.scenario) } else { 0 };
            if kept == 0 {
                let _ = std::fs::remove_file(&progress);
            } else if say != Say::Failures {
                eprintln!("{}: {kept} test(s) kept from the interrupted attempt", p.name);
            }
            let mut cmd = std::process::Command::new(exe);
            cmd.arg("run").arg(&p.scenario).arg("--out").arg(&dir).args(["--force", "--quiet"]);
            if kept > 0 {
                cmd.arg("--resume").arg(&progress);
            }
            let child = cmd
                .args(extra)
                .stdout(log.try_clone().map_err(|e| Error::io(&dir, e))?)
                .stderr(log)
                .spawn()
                .map_err(|e| Error::io(exe, e))?;
            if say == Say::Points {
                eprintln!("{}: started ({})", p.name, describe(&p.values));
            }
            running.push((p, child, kept));
        }
        if running.is_empty() {
            break;
        }
        // wait for the first to end, saying the tests finished meanwhile every 10 s
        let k = loop {
            if let Some(k) = running.iter_mut().position(|(_, c, _)| matches!(c.try_wait(), Ok(Some(_)))) {
                break k;
            }
            polls += 1;
            if say == Say::Tests && polls.is_multiple_of(200) {
                for (p, _, seen) in running.iter_mut() {
                    *seen = say_tests(&plan.out.join(&p.name), &p.name, *seen);
                }
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let (p, mut c, seen) = running.remove(k);
        let status = c.wait().map_err(|e| Error::io(exe, e))?;
        if say == Say::Tests {
            say_tests(&plan.out.join(&p.name), &p.name, seen);
        }
        if status.success() {
            if say == Say::Points {
                eprintln!("{}: done", p.name);
            }
        } else {
            let log = std::fs::read_to_string(plan.out.join(&p.name).join("log.txt")).unwrap_or_default();
            let msg = log.lines().rfind(|l| l.starts_with("error:")).unwrap_or("failed").to_string();
            eprintln!("{}: {msg}", p.name);
            failed.push((p.name.clone(), msg));
        }
    }
    Ok(failed)
}

/// A programme's progress.json at `path`, if there is a readable one.
fn read_progress(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// How many tests the programme progress file at `progress` holds, if the scenario file
/// `scenario` wrote it as it is now (0 for none, another scenario's, or an unreadable one).
fn kept_tests(progress: &Path, scenario: &Path) -> usize {
    let Ok(hash) = crate::runner::file_hash(scenario) else { return 0 };
    read_progress(progress)
        .filter(|v| v["scenario_hash"].as_str() == Some(hash.as_str()))
        .and_then(|v| v["tests"].as_array().map(Vec::len))
        .unwrap_or(0)
}

/// Says on stderr each test of a programme's DIR/progress.json after the first `seen`; returns
/// how many it holds (a run without one, or not a programme, holds none).
fn say_tests(dir: &Path, name: &str, seen: usize) -> usize {
    let Some(tests) = read_progress(&dir.join("progress.json")).and_then(|v| v["tests"].as_array().cloned()) else {
        return seen;
    };
    for (k, t) in tests.iter().enumerate().skip(seen) {
        let mpa = |v: &Value| v.as_f64().map_or("?".to_string(), |x| format!("{:.2}", x / 1e6));
        let pct = t["properties"]["peak_strain"]
            .as_f64()
            .map_or("?".to_string(), |x| format!("{:.2}%", 100.0 * x));
        let secs = t["wall_clock_s"].as_f64().map_or("?".to_string(), |x| format!("{x:.0} s"));
        eprintln!(
            "{name}: test {} done (σ3 {} MPa: peak {} MPa at {pct}, {secs})",
            k + 1,
            mpa(&t["confinement"]),
            mpa(&t["properties"]["peak"])
        );
    }
    tests.len().max(seen)
}

fn describe(values: &[(String, Value)]) -> String {
    values.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", ")
}

/// Every number of a summary's results, flattened to dotted names (lists by index).
fn flatten(v: &Value, prefix: &str, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, w) in m {
                flatten(w, &if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, out);
            }
        }
        Value::Array(a) => {
            for (i, w) in a.iter().enumerate() {
                flatten(w, &format!("{prefix}[{i}]"), out);
            }
        }
        Value::Number(n) => out.push((prefix.to_string(), n.to_string())),
        Value::Bool(b) => out.push((prefix.to_string(), b.to_string())),
        // a drilling's breakout type, say
        Value::String(t) => out.push((prefix.to_string(), t.clone())),
        Value::Null => {}
    }
}

/// One point's row of the table: its folder's name, the varied fields' values, its status and
/// its flattened results (column, value).
type Row = (String, Vec<String>, String, Vec<(String, String)>);

/// Gathers the table from the point folders under `out` (each with scenario.json and, once run,
/// summary.json): OUT/table.csv and OUT/table.md, a row per point, the varied fields first (read
/// back from each point's scenario), then status, then every derived number.
pub fn gather(out: &Path, fields: &[String]) -> Result<usize> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| Error::io(out, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("point-")))
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(Error::input("--gather", format!("{} holds no point-NNN folders", out.display())));
    }
    // the varied fields: as given, or (gathering alone) from sweep.json written beside the points
    let fields: Vec<String> = if fields.is_empty() {
        std::fs::read_to_string(out.join("sweep.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Vec<String>>(&t).ok())
            .unwrap_or_default()
    } else {
        fields.to_vec()
    };
    let mut rows: Vec<Row> = Vec::new();
    let mut columns: Vec<String> = Vec::new();
    for d in &dirs {
        let name = d.file_name().unwrap().to_string_lossy().to_string();
        let sc: Value = std::fs::read_to_string(d.join("scenario.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(Value::Null);
        let vals: Vec<String> = fields
            .iter()
            .map(|f| crate::scenario::value_at(&sc, f).map_or(String::new(), |v| v.to_string()))
            .collect();
        let summary: Option<Value> = std::fs::read_to_string(d.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let (status, results) = match &summary {
            None => ("not run".to_string(), Vec::new()),
            Some(s) => {
                let mut r = Vec::new();
                flatten(&s["results"], "", &mut r);
                (s["status"].as_str().unwrap_or("unknown").to_string(), r)
            }
        };
        for (c, _) in &results {
            if !columns.contains(c) {
                columns.push(c.clone());
            }
        }
        rows.push((name, vals, status, results));
    }
    let mut csv = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["point".to_string()];
    header.extend(fields.iter().cloned());
    header.push("status".into());
    header.extend(columns.iter().cloned());
    let err = |e: csv::Error| Error::corrupt("table.csv", e.to_string());
    csv.write_record(&header).map_err(err)?;
    // the table to read: the scalar results only (a drilling's rose, profiles and per-direction
    // figures flatten into hundreds of columns, which stay in table.csv), to 4 figures
    let scalars: Vec<usize> = (0..columns.len()).filter(|&k| !columns[k].contains('[')).collect();
    let md_header: Vec<&str> = header[..fields.len() + 2]
        .iter()
        .map(String::as_str)
        .chain(scalars.iter().map(|&k| columns[k].as_str()))
        .collect();
    let mut md = format!("| {} |\n|{}|\n", md_header.join(" | "), vec!["---"; md_header.len()].join("|"));
    for (name, vals, status, results) in &rows {
        let mut rec = vec![name.clone()];
        rec.extend(vals.iter().cloned());
        rec.push(status.clone());
        for c in &columns {
            rec.push(results.iter().find(|(k, _)| k == c).map_or(String::new(), |(_, v)| v.clone()));
        }
        csv.write_record(&rec).map_err(err)?;
        let head = fields.len() + 2;
        let cells: Vec<String> = rec[..head]
            .iter()
            .cloned()
            .chain(scalars.iter().map(|&k| figures(&rec[head + k])))
            .collect();
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    let dropped = columns.len() - scalars.len();
    if dropped > 0 {
        md.push_str(&format!(
            "\n{dropped} columns of lists (profiles, roses, per-direction figures) are in table.csv.\n"
        ));
    }
    let bytes = csv.into_inner().map_err(|e| Error::corrupt("table.csv", e.to_string()))?;
    crate::output::write_atomic(&out.join("table.csv"), &bytes)?;
    crate::output::write_atomic(&out.join("table.md"), md.as_bytes())?;
    Ok(rows.len())
}

/// A number to 4 significant figures for reading (integers as they are); anything else as it is.
fn figures(v: &str) -> String {
    match v.parse::<f64>() {
        Ok(x) if x.is_finite() && x != 0.0 && !v.chars().all(|c| c.is_ascii_digit() || c == '-') => {
            let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
            if (1e-3..1e6).contains(&x.abs()) {
                format!("{x:.digits$}")
            } else {
                format!("{x:.3e}")
            }
        }
        _ => v.to_string(),
    }
}

/// Writes the Slurm files for a planned sweep: run.sbatch (a job array, one point per task, one
/// GPU each), gather.sbatch (the table) and submit.sh (submits both, the gather after the array).
pub fn emit_slurm(plan: &Plan, exe: &Path, dir: &Path) -> Result<()> {
    let out = std::fs::canonicalize(&plan.out).map_err(|e| Error::io(&plan.out, e))?;
    let then = format!("\"$SPALL\" sweep --gather {}", quote(&out));
    emit_slurm_then(plan, exe, dir, "the table of every point's results", &then)
}

/// A path quoted for bash.
pub fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// The Slurm scripts of a plan whose array is followed by `then` (a bash line; `$SPALL` is
/// spall), once every task has ended whatever their end: a sweep's gather step, or a
/// calibration's next round.
pub fn emit_slurm_then(plan: &Plan, exe: &Path, dir: &Path, what: &str, then: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let out = std::fs::canonicalize(&plan.out).map_err(|e| Error::io(&plan.out, e))?;
    let q = |p: &Path| quote(p);
    let names: Vec<String> = plan.points.iter().map(|p| q(&out.join(&p.name))).collect();
    let run = format!(
        r#"#!/bin/bash
#SBATCH --job-name=spall-sweep
#SBATCH --array=0-{last}
#SBATCH --gres=gpu:1
#SBATCH --output={log}/slurm-%A_%a.out
# one sweep point per array task: spall run on the point's scenario into its folder
set -euo pipefail
SPALL="${{SPALL:-{exe}}}"
POINTS=({points})
P="${{POINTS[$SLURM_ARRAY_TASK_ID]}}"
"$SPALL" run "$P/scenario.json" --out "$P" --force --quiet
"#,
        last = plan.points.len() - 1,
        log = out.display(),
        exe = exe.display(),
        points = names.join(" ")
    );
    let gather = format!(
        r#"#!/bin/bash
#SBATCH --job-name=spall-sweep-then
#SBATCH --output={log}/slurm-then-%j.out
# {what}, once the array has ended (failed points are rows too)
set -euo pipefail
SPALL="${{SPALL:-{exe}}}"
{then}
"#,
        log = out.display(),
        exe = exe.display(),
    );
    let submit = r#"#!/bin/bash
# submits the sweep's array, then its gather step to run after every task (whatever their end)
set -euo pipefail
cd "$(dirname "$0")"
jid=$(sbatch --parsable run.sbatch)
sbatch --dependency=afterany:"${jid%%;*}" gather.sbatch
echo "submitted array $jid and its gather step"
"#
    .to_string();
    for (name, text) in [("run.sbatch", run), ("gather.sbatch", gather), ("submit.sh", submit)] {
        crate::output::write_atomic(&dir.join(name), text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(dir.join(name), std::fs::Permissions::from_mode(0o755));
        }
    }
    Ok(())
}

/// Records the varied fields beside the points, for a later `--gather`.
pub fn write_fields(plan: &Plan) -> Result<()> {
    let text = serde_json::to_string(&plan.fields).map_err(|e| Error::corrupt("sweep.json", e.to_string()))?;
    crate::output::write_atomic(&plan.out.join("sweep.json"), text.as_bytes())
}
