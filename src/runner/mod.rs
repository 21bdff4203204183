//! Runners: one per kind of scenario, each running a resolved scenario on the engine and writing
//! its results into an output folder (summary.json, history.csv, particles.csv, ...).
//! - `run`: particles and walls, optionally bonded, stepped with or without a wall servo;
//! - `generate`: a specimen generation (SPEC §9), writing specimen.spall.
//! What they share lives here: options, checkpoints tied to their scenario, summary files.

mod generate;
pub mod history;
mod run;

pub use generate::run_generate;
pub use run::{run, RunSummary};

use crate::error::Result;
use crate::Simulation;
use glam::DVec3;
use std::path::Path;

pub struct RunOptions<'a> {
    pub out: &'a Path,
    pub force: bool,
    pub adapter: Option<&'a str>,
    pub quiet: bool,
    /// Continue from this checkpoint (written by an earlier run of the same scenario).
    pub resume: Option<&'a Path>,
    /// Start even when particles overlap by more than `MAX_START_OVERLAP` of a radius.
    pub allow_overlap: bool,
}

/// The largest overlap two particles may start with, as a fraction of the smaller radius,
/// unless the user says they mean it (`--allow-overlap`): more is a packing that will blow apart.
pub const MAX_START_OVERLAP: f64 = 0.25;

/// Refuses a packing whose particles overlap by more than `MAX_START_OVERLAP` of the smaller
/// radius, naming the worst pair.
pub(crate) fn check_start_overlaps(particles: &[crate::model::ParticleInit]) -> Result<()> {
    let pos: Vec<DVec3> = particles.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = particles.iter().map(|p| p.radius).collect();
    let worst = crate::rock::contact_pairs(&pos, &rad, 0.0)
        .into_iter()
        .map(|(i, j)| {
            let (i, j) = (i as usize, j as usize);
            let u = rad[i] + rad[j] - (pos[j] - pos[i]).length();
            (u / rad[i].min(rad[j]), u, i, j)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        Some((frac, u, i, j)) if frac > MAX_START_OVERLAP => Err(crate::Error::input(
            "particles",
            format!(
                "particles {i} and {j} overlap by {u:.3e} m at the start, {:.0}% of the smaller radius (at most {:.0}%); such a packing blows apart. Pass --allow-overlap if you mean it",
                100.0 * frac,
                100.0 * MAX_START_OVERLAP
            ),
        )),
        _ => Ok(()),
    }
}

/// CRC-32 of a file's bytes and its length: ties a checkpoint to the scenario text that wrote it.
pub(crate) fn file_hash(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    Ok(format!("{:08x}-{}", crc32fast::hash(&bytes), bytes.len()))
}

/// Ties a checkpoint's info to the scenario writing it (its path, and the hash `load_checkpoint`
/// checks).
pub(crate) fn tag(info: &mut serde_json::Value, scenario: &Path, hash: &str) {
    info["scenario"] = scenario.display().to_string().into();
    info["scenario_hash"] = hash.into();
}

/// A checkpoint to resume `scenario` (whose text hashes to `hash`) from: a run's, or with
/// `generation` a generation's.
pub(crate) fn load_checkpoint(p: &Path, scenario: &Path, hash: &str, generation: bool) -> Result<crate::state::State> {
    let st = crate::state::State::load(p)?;
    if st.header.kind != "checkpoint" {
        return Err(crate::Error::CheckpointMismatch {
            path: p.to_path_buf(),
            message: format!("a {} file, not a checkpoint", st.header.kind),
        });
    }
    if st.header.info.get("generation").is_some() != generation {
        let (is, not) = if generation { ("run", "generation") } else { ("generation", "run") };
        return Err(crate::Error::CheckpointMismatch {
            path: p.to_path_buf(),
            message: format!("a {is}'s checkpoint, not a {not}'s checkpoint"),
        });
    }
    if st.header.info["scenario_hash"].as_str() != Some(hash) {
        return Err(crate::Error::CheckpointMismatch {
            path: p.to_path_buf(),
            message: format!("written by another scenario, or {} changed since", scenario.display()),
        });
    }
    Ok(st)
}

/// Counts of the log so far: (broken in tension, broken in shear, crushed).
pub(crate) fn damage(sim: &Simulation) -> (usize, usize, usize) {
    use crate::engine::EventKind;
    let ev = sim.events();
    let count = |k: EventKind| ev.iter().filter(|e| e.kind == k).count();
    (count(EventKind::Tension), count(EventKind::Shear), count(EventKind::Crush))
}

pub(crate) fn f3(v: DVec3) -> String {
    format!("{:.9e},{:.9e},{:.9e}", v.x, v.y, v.z)
}

/// summary.json's text: never an empty file in place of a summary.
pub(crate) fn summary_text(doc: &serde_json::Value) -> Result<String> {
    serde_json::to_string_pretty(doc).map_err(|e| crate::Error::corrupt("summary.json", format!("cannot be written: {e}")))
}
