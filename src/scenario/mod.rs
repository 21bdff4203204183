//! Scenario files (`scenarios/*.json`), in three rooms: `schema` (what a file may say, every
//! object closed to unknown keys), `validate` (values against their allowed ranges, errors that
//! name the file, the field's full path and the range) and `resolve` (into engine inputs). A file
//! is parsed once, into JSON, then read with its path tracked, so a wrong type or an unknown key
//! deep inside names where it is (`walls[0].box.min`).
//!
//! ```json
//! {
//!   "name": "two-sphere collision",
//!   "seed": 1,
//!   "material": { "contact": { "linear": { "modulus": 7e9, "stiffness_ratio": 1.0, "friction": 0.5 } },
//!                 "density": 2650, "damping": 0.7 },        // or "castlegate", or { "base": .., .. }
//!   "particles": { "csv": "pack.csv" }                 // x,y,z,radius[,vx,vy,vz][,group]
//!              | { "list": [ { "pos": [x,y,z], "radius": r, "vel": [..], "group": "top" } ] }
//!              | { "dense_box": { "count": 5000, "radius": [4e-4, 1.3e-3], "solid_fraction": 0.5,
//!                                 "origin": [0,0,0] } },
//!   "groups": { "top": { "velocity": [0, 0, -0.01] }, "bottom": { "fixed": true } },
//!   "walls": [ { "plane": { "point": [..], "normal": [..] }, "velocity": [..], "stiffness": 1e8 },
//!              { "cylinder": { "point": [..], "axis": [..], "radius": 0.025 }, "radial_velocity": 0 },
//!              { "box": { "min": [..], "max": [..] }, "strain_rate": 20, "stiffness": 1e8 },
//!              { "box_fit": { "margin": 0 }, "strain_rate": 20 } ],   // around the particles
//!   "gravity": [0, 0, -9.81],
//!   "time_step": { "fixed": 1e-7 } | { "auto": { "safety": 0.8, "max": 1e-5 } },
//!   "skin": 4e-5,
//!   "steps": 10000,
//!   "steps_per_submit": 100,
//!   "output": { "history_every": 100, "track": [0, 17], "group_forces": ["top"] }
//! }
//! ```
//! Units are SI. Wall stiffness defaults to the stiffest particle's normal stiffness.

mod resolve;
mod schema;
mod validate;

pub use resolve::{read_particle_csv, state_particles, Resolved};
pub use schema::*;
pub(crate) use validate::edit_limit;
pub use validate::{box_extent, cylinder_walls};

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use validate::Ctx;

/// A `generate` scenario with its resolved generation settings.
pub struct GenerateJob {
    pub scenario: GenerateScenario,
    pub spec: crate::generate::GenerateSpec,
    /// The scenario file (checkpoints are tied to its text).
    pub file: PathBuf,
}

/// A `triaxial` scenario with its specimen read and checked, or the generation that makes it.
pub struct TriaxialJob {
    pub scenario: TriaxialScenario,
    pub source: SpecimenSource,
    pub file: PathBuf,
}

pub enum SpecimenSource {
    /// A specimen file, with its cylinder wall and two platens (bottom, top) among its walls.
    File {
        state: Box<crate::state::State>,
        cylinder: usize,
        platens: [usize; 2],
    },
    /// A cylinder generation to run first.
    Generate(Box<GenerateJob>),
}

impl SpecimenSource {
    /// The generation that makes the specimen first, if it is made.
    pub fn generation(&self) -> Option<&GenerateJob> {
        match self {
            SpecimenSource::File { .. } => None,
            SpecimenSource::Generate(g) => Some(g),
        }
    }
}

/// A `wellbore` scenario with its slab specimen read, or the generation that makes it.
pub struct WellboreJob {
    pub scenario: WellboreScenario,
    /// The specimen file's state, or the box generation to run first.
    pub specimen: std::result::Result<Box<crate::state::State>, Box<GenerateJob>>,
    pub file: PathBuf,
}

/// A `hollow_disk` scenario with its cylinder specimen read, or the generation that makes it.
pub struct HollowDiskJob {
    pub scenario: HollowDiskScenario,
    pub source: SpecimenSource,
    pub file: PathBuf,
}

/// A `twc` scenario with its cylinder specimen read, or the generation that makes it.
pub struct TwcJob {
    pub scenario: TwcScenario,
    pub source: SpecimenSource,
    pub file: PathBuf,
}

/// A `drilling` scenario with its slab specimen read, or the generation that makes it.
pub struct DrillingJob {
    pub scenario: DrillingScenario,
    pub specimen: std::result::Result<Box<crate::state::State>, Box<GenerateJob>>,
    pub file: PathBuf,
}

/// What a scenario file asks for: a file with a `generate` section makes a specimen, one with a
/// `triaxial` section runs the compression programme on one, one with a `wellbore` section the
/// elastic wellbore, `hollow_disk` Risnes' disk, `twc` the thick-walled cylinder test; any other
/// runs particles and walls.
pub enum Job {
    Run(Box<Resolved>),
    Generate(Box<GenerateJob>),
    Triaxial(Box<TriaxialJob>),
    Wellbore(Box<WellboreJob>),
    HollowDisk(Box<HollowDiskJob>),
    Twc(Box<TwcJob>),
    Drilling(Box<DrillingJob>),
}

/// Reads and validates a scenario file of either kind.
pub fn load_job(path: &Path) -> Result<Job> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_job(&text, path)
}

/// Reads a scenario file with its seed replaced by `seed` (`spall run --seed`): another packing
/// of the same specimen. Only the kinds with a seed of their own take one (a generation and a
/// run scenario); a test on a generated specimen takes its seed from its generation's file.
pub fn load_job_with_seed(path: &Path, seed: u64) -> Result<Job> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    // the kind as the file says it, checked as it is
    let kind = match parse_job(&text, path)? {
        Job::Run(_) | Job::Generate(_) => None,
        Job::Triaxial(_) => Some("triaxial"),
        Job::Wellbore(_) => Some("wellbore"),
        Job::HollowDisk(_) => Some("hollow_disk"),
        Job::Twc(_) => Some("twc"),
        Job::Drilling(_) => Some("drilling"),
    };
    if let Some(kind) = kind {
        return Err(Error::input(
            "--seed",
            format!(
                "{seed}: a {kind} scenario has no seed of its own (a generation or a run scenario has): give the seed to the generation that makes its specimen"
            ),
        ));
    }
    let mut value = json_of(&text, &file)?;
    if let Some(obj) = value.as_object_mut() {
        obj.insert("seed".into(), serde_json::Value::from(seed));
    }
    parse_job(&value.to_string(), path)
}

/// Parses and validates scenario text of either kind; `path` names it in errors and anchors
/// relative paths.
pub fn parse_job(text: &str, path: &Path) -> Result<Job> {
    let file = path.display().to_string();
    let value = json_of(text, &file)?;
    if value.get("generate").is_some() {
        let g: GenerateScenario = from_json(value, &file)?;
        let spec = validate::generate_spec(&Ctx { file: &file }, &g)?;
        return Ok(Job::Generate(Box::new(GenerateJob {
            scenario: g,
            spec,
            file: path.to_path_buf(),
        })));
    }
    if value.get("wellbore").is_some() {
        let w: WellboreScenario = from_json(value, &file)?;
        return Ok(Job::Wellbore(Box::new(validate::wellbore(&Ctx { file: &file }, w, path)?)));
    }
    if value.get("drilling").is_some() {
        let d: DrillingScenario = from_json(value, &file)?;
        return Ok(Job::Drilling(Box::new(validate::drilling(&Ctx { file: &file }, d, path)?)));
    }
    if value.get("hollow_disk").is_some() {
        let h: HollowDiskScenario = from_json(value, &file)?;
        return Ok(Job::HollowDisk(Box::new(validate::hollow_disk(&Ctx { file: &file }, h, path)?)));
    }
    if value.get("twc").is_some() {
        let t: TwcScenario = from_json(value, &file)?;
        return Ok(Job::Twc(Box::new(validate::twc(&Ctx { file: &file }, t, path)?)));
    }
    if value.get("triaxial").is_some() {
        let t: TriaxialScenario = from_json(value, &file)?;
        return Ok(Job::Triaxial(Box::new(validate::triaxial(&Ctx { file: &file }, t, path)?)));
    }
    let scenario: Scenario = from_json(value, &file)?;
    Ok(Job::Run(Box::new(resolve::resolve(scenario, path)?)))
}

/// Reads and validates a `run` scenario file.
pub fn load(path: &Path) -> Result<Resolved> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

/// Parses and validates `run` scenario text; `path` names it in errors and anchors relative paths.
pub fn parse(text: &str, path: &Path) -> Result<Resolved> {
    let file = path.display().to_string();
    let scenario: Scenario = from_json(json_of(text, &file)?, &file)?;
    resolve::resolve(scenario, path)
}

/// The text as JSON; a syntax error names its line and column. A UTF-8 byte-order mark is
/// skipped.
fn json_of(text: &str, file: &str) -> Result<serde_json::Value> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    serde_json::from_str(text).map_err(|e| {
        let msg = e.to_string();
        // serde_json's message ends with its own "at line L column C": keep it once
        let msg = match msg.rfind(" at line ") {
            Some(k) => msg[..k].to_string(),
            None => msg,
        };
        Error::scenario(file, "(syntax)", format!("{msg} (line {}, column {})", e.line(), e.column()))
    })
}

/// JSON into a schema type, an error naming the full path of the field it is about.
fn from_json<T: serde::de::DeserializeOwned + serde::Serialize>(value: serde_json::Value, file: &str) -> Result<T> {
    let mut track = serde_path_to_error::Track::new();
    let parsed = T::deserialize(serde_path_to_error::Deserializer::new(&value, &mut track)).map_err(|e| {
        let path = track.path().to_string();
        let msg = e.to_string();
        let path = if path.is_empty() || path == "." { String::new() } else { path };
        let field = match msg.strip_prefix("missing field `").and_then(|m| m.split_once('`')) {
            // the missing field's own path
            Some((name, _)) if path.is_empty() => name.to_string(),
            Some((name, _)) => match value_at(&value, &path).and_then(|v| v.as_object()) {
                // within a flattened object (a wall's geometry, a servo's kind, a region's
                // shape) the field is its one object's when not one the outer object requires
                Some(m) if flattened_outer_fields(&path).is_some_and(|own| !own.contains(&name)) => {
                    let objects: Vec<(&String, &serde_json::Value)> = m.iter().filter(|(_, v)| v.is_object()).collect();
                    match objects.as_slice() {
                        [(k, v)] if v.get(name).is_none() && m.get(name).is_none() => format!("{path}.{k}.{name}"),
                        _ => format!("{path}.{name}"),
                    }
                }
                _ => format!("{path}.{name}"),
            },
            None => refine_path(&value, &path, &msg),
        };
        Error::scenario(file, if field.is_empty() { "(schema)".to_string() } else { field }, msg)
    })?;
    // serde reads a struct from an array of its fields in order too (`"output": []` would be
    // the defaults): an object of the schema's must be written as one
    let back = serde_json::to_value(&parsed).map_err(|e| Error::scenario(file, "(schema)", e.to_string()))?;
    if let Some(path) = array_for_object(&value, &back, String::new()) {
        return Err(Error::scenario(file, path, "expected an object { .. }, found an array".to_string()));
    }
    Ok(parsed)
}

/// The required fields of the outer object at `path` when it is one with a flattened inner
/// object (its geometry, kind or shape); `None` for any other path.
fn flattened_outer_fields(path: &str) -> Option<&'static [&'static str]> {
    let last = path.rsplit('.').next().unwrap_or(path);
    let indexed = |name: &str| last.starts_with(&format!("{name}[")) && last.ends_with(']');
    if path == "servo" || indexed("walls") && !path.contains('.') {
        Some(&[])
    } else if indexed("regions") && path.starts_with("output.") {
        Some(&["name"])
    } else {
        None
    }
}

/// The path of an object (`{..}`) of the schema written in `input` as an array.
fn array_for_object(input: &serde_json::Value, parsed: &serde_json::Value, path: String) -> Option<String> {
    use serde_json::Value;
    let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
    match (input, parsed) {
        (Value::Array(_), Value::Object(_)) => Some(if path.is_empty() { "(schema)".to_string() } else { path }),
        (Value::Object(a), Value::Object(b)) => a.iter().find_map(|(k, v)| b.get(k).and_then(|w| array_for_object(v, w, join(k)))),
        (Value::Array(a), Value::Array(b)) => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (v, w))| array_for_object(v, w, format!("{path}[{i}]"))),
        _ => None,
    }
}

/// A type error's path made exact. Within a flattened object (a wall's geometry, a servo's
/// kind) serde knows only the object's path: when exactly one value under it is the one the
/// message names ("invalid type: string \"x\"", "invalid length 2"), that value's path is the
/// field's.
fn refine_path(root: &serde_json::Value, path: &str, msg: &str) -> String {
    use serde_json::Value;
    let Some(at) = value_at(root, path) else { return path.to_string() };
    if !matches!(at, Value::Object(_)) {
        return path.to_string();
    }
    let describe = |v: &Value| -> Vec<String> {
        match v {
            Value::String(s) => vec![format!("invalid type: string {s:?}")],
            Value::Bool(b) => vec![format!("invalid type: boolean `{b}`")],
            Value::Null => vec!["invalid type: null".to_string(), "invalid type: unit".to_string()],
            Value::Number(n) => {
                let mut d = vec![
                    format!("invalid type: floating point `{n}`"),
                    format!("invalid type: integer `{n}`"),
                ];
                if let Some(f) = n.as_f64() {
                    d.push(format!("invalid type: floating point `{f}`"));
                    d.push(format!("invalid value: floating point `{f}`"));
                }
                d.push(format!("invalid value: integer `{n}`"));
                d
            }
            Value::Array(a) => vec![format!("invalid length {}", a.len()), "invalid type: sequence".to_string()],
            Value::Object(_) => vec!["invalid type: map".to_string()],
        }
    };
    let mut hits = Vec::new();
    fn walk(v: &Value, p: String, f: &dyn Fn(&Value) -> Vec<String>, msg: &str, hits: &mut Vec<String>) {
        if f(v).iter().any(|d| msg.starts_with(d.as_str())) {
            hits.push(p.clone());
        }
        match v {
            Value::Object(m) => m.iter().for_each(|(k, w)| walk(w, format!("{p}.{k}"), f, msg, hits)),
            Value::Array(a) => a.iter().enumerate().for_each(|(i, w)| walk(w, format!("{p}[{i}]"), f, msg, hits)),
            _ => {}
        }
    }
    if let Value::Object(m) = at {
        for (k, w) in m {
            let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
            walk(w, p, &describe, msg, &mut hits);
        }
    }
    match hits.as_slice() {
        [one] => one.clone(),
        _ => path.to_string(),
    }
}

/// The value at a path as serde_path_to_error writes it (`a.b[2].c`).
pub fn value_at<'v>(root: &'v serde_json::Value, path: &str) -> Option<&'v serde_json::Value> {
    let mut v = root;
    if path.is_empty() {
        return Some(v);
    }
    for part in path.split('.') {
        let (key, idx) = match part.find('[') {
            Some(k) => (&part[..k], Some(&part[k..])),
            None => (part, None),
        };
        if !key.is_empty() {
            v = v.get(key)?;
        }
        if let Some(idx) = idx {
            for i in idx.split(['[', ']']).filter(|s| !s.is_empty()) {
                v = v.get(i.parse::<usize>().ok()?)?;
            }
        }
    }
    Some(v)
}
