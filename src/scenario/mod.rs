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

/// What a scenario file asks for: a file with a `generate` section makes a specimen, any other
/// runs particles and walls.
pub enum Job {
    Run(Box<Resolved>),
    Generate(Box<GenerateJob>),
}

/// Reads and validates a scenario file of either kind.
pub fn load_job(path: &Path) -> Result<Job> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_job(&text, path)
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
fn from_json<T: serde::de::DeserializeOwned>(value: serde_json::Value, file: &str) -> Result<T> {
    let mut track = serde_path_to_error::Track::new();
    T::deserialize(serde_path_to_error::Deserializer::new(value, &mut track)).map_err(|e| {
        let path = track.path().to_string();
        let field = if path.is_empty() || path == "." {
            "(schema)".to_string()
        } else {
            path
        };
        Error::scenario(file, field, e.to_string())
    })
}
