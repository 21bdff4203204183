//! Runners: one per kind of scenario, each running a resolved scenario on the engine and writing
//! its results into an output folder (summary.json, history.csv, particles.csv, ...).
//! - `run`: particles and walls, optionally bonded, stepped with or without a wall servo;
//! - `generate`: a specimen generation (SPEC §9), writing specimen.spall;
//! - `triaxial`: the compression programme on a cylinder specimen (SPEC §11);
//! - `wellbore`: the elastic wellbore in a slab against Kirsch;
//! - `hollow_disk`, `twc`: Risnes' disk and the thick-walled cylinder test (hollow.rs);
//! - `drilling`: the main job, a hole drilled in a slab and its breakout (drilling.rs).
//!
//! What they share lives here: options, checkpoints tied to their scenario, summary files.

mod drilling;
mod generate;
pub mod history;
mod hollow;
mod run;
mod triaxial;
mod wellbore;

pub use drilling::{analyze_dir, breakout_of, run_drilling, DrillingSummary, Field};
pub use generate::run_generate;
pub use hollow::{run_hollow_disk, run_twc, HollowDiskSummary, Ring, TwcStage, TwcSummary};
pub use run::{run, RunSummary};
pub use triaxial::{apply_material, run_triaxial, TestResult, TriaxialSummary, QUASI_STATIC_RATIO, QUASI_STATIC_WAVE};
pub use wellbore::{run_wellbore, RingSector, WellboreSummary};

use crate::error::Result;
use crate::Simulation;
use glam::DVec3;
use std::path::Path;

#[derive(Clone, Copy)]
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
fn check_start_overlaps(pos: &[DVec3], rad: &[f64]) -> Result<()> {
    let worst = crate::rock::contact_pairs(pos, rad, 0.0)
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

/// The start-overlap check of a run's packing (a scenario's particles, or a specimen's live
/// ones: a generated specimen overlaps by a few percent of a radius at most); `check` and `run`
/// both make it.
pub fn check_packing(res: &crate::scenario::Resolved) -> Result<()> {
    let live: Vec<&crate::model::ParticleInit> = match &res.specimen {
        None => res.particles.iter().collect(),
        Some(st) => {
            let raw: Vec<crate::engine::layout::GpuParticle> = bytemuck::pod_collect_to_vec(st.section("particles")?);
            let order: Vec<u32> = bytemuck::pod_collect_to_vec(st.section("order")?);
            let mut gone = vec![false; res.particles.len()];
            for (k, &u) in order.iter().enumerate() {
                if let (Some(g), Some(p)) = (gone.get_mut(u as usize), raw.get(k)) {
                    *g = p.flags & crate::engine::layout::FLAG_REMOVED != 0;
                }
            }
            res.particles.iter().zip(&gone).filter(|(_, g)| !**g).map(|(p, _)| p).collect()
        }
    };
    let pos: Vec<DVec3> = live.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = live.iter().map(|p| p.radius).collect();
    check_start_overlaps(&pos, &rad).map_err(|e| match e {
        crate::Error::Input { field, message } => crate::Error::scenario(res.file.display().to_string(), field, message),
        e => e,
    })?;
    // a wall facing the wrong way or set inside the packing: the particles behind it would be
    // thrown out at once (a specimen's walls are its own, checked when it was made)
    if res.specimen.is_none() {
        for (k, w) in res.walls.iter().enumerate() {
            let overlap = |x: DVec3, r: f64| match w.shape {
                crate::model::WallShape::Plane { point, normal } => r - (point - x).dot(normal),
                crate::model::WallShape::Cylinder { point, axis, radius } => {
                    let q = x - point;
                    r - (radius - (q - q.dot(axis) * axis).length())
                }
            };
            let worst = live
                .iter()
                .enumerate()
                .map(|(i, p)| (overlap(p.pos, p.radius) / p.radius, i))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((frac, i)) = worst.filter(|w| w.0 > MAX_START_OVERLAP) {
                return Err(crate::Error::scenario(
                    res.file.display().to_string(),
                    format!("walls[{k}]"),
                    format!(
                        "particle {i} starts {:.0}% of its radius into this wall (at most {:.0}%): is the wall inside the packing or its normal the wrong way round (it points away from the particles)? Pass --allow-overlap if you mean it",
                        100.0 * frac,
                        100.0 * MAX_START_OVERLAP
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The kinetic energy no run of this start can reach without blowing up, and the speed it is
/// built on. Every speed the scenario puts in (the fastest particle's translation plus its spin
/// at the surface, driven walls and groups, the servo's wall speed limit, a fall through the
/// whole ±2048 m position range) plus three times the elastic rebound speed v_e = R √(k_n / m)
/// of the stiffest particle: the speed a full radius of overlap gives back as it springs apart
/// (two spheres started at one spot leave at v_e), three times over for a grain pressed by
/// several neighbours at once. Every particle at that speed, spinning at it too (I ≤ 0.4 m R²):
/// KE ≤ 1.4 · ½ M v_b².
pub fn kinetic_energy_bound(sim: &crate::Simulation, res: &crate::scenario::Resolved) -> Result<(f64, f64)> {
    let mat = &sim.config().material;
    let ps = sim.particles()?;
    let live = || ps.iter().filter(|p| !p.removed);
    let v_e = live()
        .map(|p| p.radius * (mat.contact.particle_normal_stiffness(p.radius) / p.mass).sqrt())
        .fold(0.0, f64::max);
    let mut v_in = live().map(|p| p.vel.length() + p.spin.length() * p.radius).fold(0.0, f64::max);
    for w in sim.raw_walls()? {
        let v = DVec3::from_array(w.vel.map(|v| v as f64)).length() + (w.radial_vel as f64).abs();
        v_in = v_in.max(v);
    }
    for g in res.scenario.groups.values() {
        if let Some(v) = g.velocity {
            v_in = v_in.max(DVec3::from_array(v).length());
        }
    }
    if let Some(s) = &res.scenario.servo {
        v_in = v_in.max(s.settings.max_speed);
    }
    let fall = (2.0 * sim.config().gravity.length() * 2.0 * crate::engine::layout::FAULT_POSITION as f64).sqrt();
    let v_b = v_in + fall + 3.0 * v_e;
    let mass: f64 = live().map(|p| p.mass).sum();
    Ok((1.4 * 0.5 * mass * v_b * v_b, v_b))
}

/// The run guard's energy check: with kinetic energy `ke` at `step` beyond `bound` (from
/// `kinetic_energy_bound`: every particle below its one-radius-per-step limit and still more
/// energy than the scenario can give), the run has gone unstable; the error names the fastest
/// particle.
pub fn kinetic_energy_fault(sim: &crate::Simulation, ke: f64, (bound, v_b): (f64, f64), step: u64) -> Result<Option<crate::Error>> {
    if ke <= bound {
        return Ok(None);
    }
    let fastest = sim
        .particles()?
        .into_iter()
        .enumerate()
        .max_by(|a, b| a.1.vel.length().total_cmp(&b.1.vel.length()))
        .map(|(i, p)| (i, p.pos.to_array(), p.vel.to_array()))
        .unwrap_or_default();
    Ok(Some(crate::Error::Blowup {
        step,
        particle: fastest.0,
        what: format!(
            "is the fastest of particles whose kinetic energy {ke:.3e} J is beyond the {bound:.3e} J this scenario can give them (every particle at {v_b:.3e} m/s)"
        ),
        position: fastest.1,
        velocity: fastest.2,
    }))
}

/// CRC-32 of a file's bytes and its length: ties a checkpoint to the scenario text that wrote it.
pub(crate) fn file_hash(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    Ok(format!("{:08x}-{}", crc32fast::hash(&bytes), bytes.len()))
}

/// The fields of a scenario that a resumed run may change: its name, its step budget and its
/// checkpoint cadence, at the top level or in its kind's section.
const BUDGET_KEYS: &[&str] = &["name", "max_steps", "checkpoint_every", "checkpoint_minutes"];

/// What ties a generation's or a drilling's checkpoint to its scenario: a CRC-32 of the
/// scenario's JSON (keys sorted) without the `BUDGET_KEYS`, so that a run stopped by its step
/// budget resumes after the user raised `max_steps`, as its error asks. A file that is not JSON
/// hashes as its bytes.
pub(crate) fn resume_hash(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
    let Ok(mut v) = serde_json::from_str::<serde_json::Value>(text.strip_prefix('\u{feff}').unwrap_or(&text)) else {
        return file_hash(path);
    };
    if let Some(top) = v.as_object_mut() {
        for k in BUDGET_KEYS {
            top.remove(*k);
        }
        for section in top.values_mut().filter_map(|s| s.as_object_mut()) {
            for k in BUDGET_KEYS.iter().filter(|k| **k != "name") {
                section.remove(*k);
            }
        }
    }
    let canon = serde_json::to_string(&v).map_err(|e| crate::Error::corrupt(path.display().to_string(), e.to_string()))?;
    Ok(format!("r1-{:08x}-{}", crc32fast::hash(canon.as_bytes()), canon.len()))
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
    check_checkpoint(&st, p, scenario, hash, generation)?;
    Ok(st)
}

/// `load_checkpoint`'s checks on a state file `p` already read.
fn check_checkpoint(st: &crate::state::State, p: &Path, scenario: &Path, hash: &str, generation: bool) -> Result<()> {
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
    // the hash the run writes, or the bytes' hash that earlier builds wrote
    let stored = st.header.info["scenario_hash"].as_str();
    if stored != Some(hash) && stored != Some(file_hash(scenario)?.as_str()) {
        return Err(crate::Error::CheckpointMismatch {
            path: p.to_path_buf(),
            message: format!("written by another scenario, or {} changed since", scenario.display()),
        });
    }
    Ok(())
}

/// When a run writes OUT/checkpoint.spall: at the points the run offers one, once `every`
/// steps or `minutes` have passed since the last. Each is tied to the scenario `file` by its
/// `resume_hash`.
pub(crate) struct Checkpoints<'a> {
    path: std::path::PathBuf,
    file: &'a Path,
    hash: &'a str,
    every: Option<u64>,
    minutes: f64,
    last: std::time::Instant,
    next: Option<u64>,
}

impl Checkpoints<'_> {
    /// From step `step`, at the cadence (`every` steps, `minutes`) of the scenario's section.
    pub(crate) fn new<'a>(
        out: &crate::output::OutDir,
        file: &'a Path,
        hash: &'a str,
        (every, minutes): (Option<u64>, f64),
        step: u64,
    ) -> Checkpoints<'a> {
        Checkpoints {
            path: out.path.join("checkpoint.spall"),
            file,
            hash,
            every,
            minutes,
            last: std::time::Instant::now(),
            next: every.map(|n| step + n),
        }
    }

    /// The step cadence counted again from `step` (a new phase counting its steps from 0); the
    /// minutes go on from the last checkpoint.
    pub(crate) fn count_from(&mut self, step: u64) {
        self.next = self.every.map(|n| step + n);
    }

    /// Writes the checkpoint at `step` if one is due; `info` says where the run is.
    pub(crate) fn offer(&mut self, sim: &Simulation, step: u64, info: impl FnOnce() -> serde_json::Value) -> Result<()> {
        let by_steps = self.next.is_some_and(|n| step >= n);
        let by_time = self.minutes > 0.0 && self.last.elapsed().as_secs_f64() >= 60.0 * self.minutes;
        if by_steps || by_time {
            let mut info = info();
            tag(&mut info, self.file, self.hash);
            crate::state::State::of(sim, "checkpoint", info)?.save(&self.path)?;
            self.last = std::time::Instant::now();
            self.next = self.every.map(|n| step + n);
        }
        Ok(())
    }
}

/// What `--resume` names for a programme that makes its specimen first or reads it: a
/// checkpoint of the run itself, or of the generation that makes its specimen.
pub(crate) enum Resume<'a> {
    Run(Box<crate::state::State>),
    Generation(&'a Path),
}

impl<'a> Resume<'a> {
    /// The checkpoint `--resume` names (none: a fresh start), read and checked before anything
    /// in the output folder changes: a generation's of `g`, or one of the run of `file`, whose
    /// `resume_hash` is `hash`.
    pub(crate) fn of(
        opt: &RunOptions<'a>,
        file: &Path,
        hash: &str,
        g: Option<&crate::scenario::GenerateJob>,
    ) -> Result<Option<Resume<'a>>> {
        let Some(p) = opt.resume else { return Ok(None) };
        Ok(Some(match specimen_resume(p, g)? {
            Some(g) => Resume::Generation(g),
            None => Resume::Run(Box::new(load_checkpoint(p, file, hash, false)?)),
        }))
    }

    /// The generation's checkpoint, if that is what it is.
    pub(crate) fn generation(&self) -> Option<&'a Path> {
        match self {
            Resume::Generation(g) => Some(g),
            Resume::Run(_) => None,
        }
    }
}

/// How a box specimen is brought to equilibrium under its servo: the unbalanced ratio at most
/// `ratio` with the walls within 1% of their targets (and 1 kPa), within `max_steps` in all;
/// `stage` names it in the error, which asks to raise `budget` (the scenario's field).
pub(crate) struct Equilibrium<'a> {
    pub ratio: f64,
    pub max_steps: u64,
    pub stage: &'a str,
    pub budget: &'a str,
}

/// The servo run to `eq` from step `from` of this equilibrium, in chunks of 10 servo intervals
/// (at least 500 steps), each ending with the check, the progress and a checkpoint when one is
/// due (`info` of the steps says where the run is). Returns the steps (from 0) and the walls'
/// stresses at the end.
pub(crate) fn equilibrate(
    sim: &mut Simulation,
    servo: &crate::servo::BoxServo,
    eq: &Equilibrium,
    from: u64,
    ck: &mut Checkpoints,
    info: &dyn Fn(u64) -> serde_json::Value,
    progress: &mut crate::output::Progress,
) -> Result<(u64, [f64; 3])> {
    let chunk = (10 * servo.settings.interval as u64).max(500);
    let mut steps = from;
    loop {
        let r = servo.run(sim, chunk)?;
        steps += chunk;
        progress.update(steps.min(eq.max_steps));
        let held = (0..3).all(|k| (r.stress[k] - servo.targets[k]).abs() <= (0.01 * servo.targets[k]).max(1e3));
        let u = crate::generate::unbalanced_ratio(sim)?;
        if held && u <= eq.ratio {
            return Ok((steps, r.stress));
        }
        if steps >= eq.max_steps {
            return Err(crate::Error::NotConverged {
                stage: eq.stage.into(),
                message: format!(
                    "after {steps} steps the walls hold {:.4e}, {:.4e}, {:.4e} Pa (targets {:?}) and the unbalanced ratio is {u:.4} (at most {}): raise {}",
                    r.stress[0], r.stress[1], r.stress[2], servo.targets, eq.ratio, eq.budget
                ),
            });
        }
        ck.offer(sim, steps, || info(steps))?;
    }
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

/// A programme's summary.json: spall's version, the status, the inputs as resolved and the
/// results.
pub(crate) fn write_programme_summary(
    out: &crate::output::OutDir,
    status: &str,
    inputs: &impl serde::Serialize,
    results: &impl serde::Serialize,
) -> Result<()> {
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "status": status,
        "inputs": inputs,
        "results": results,
    });
    out.write("summary.json", summary_text(&doc)?.as_bytes())
}

/// A programme's specimen made first by its generate scenario, into OUT/specimen, and read back.
/// With `resume`, a checkpoint of that generation (`specimen_resume`), the generation continues
/// from it; if it had finished (OUT/specimen holds its specimen and no INCOMPLETE marker: the
/// programme was interrupted after it), its specimen is taken as it is.
pub(crate) fn generated_specimen(
    out: &crate::output::OutDir,
    opt: &RunOptions,
    g: &crate::scenario::GenerateJob,
    resume: Option<&Path>,
) -> Result<crate::state::State> {
    let dir = out.path.join("specimen");
    let made = dir.join("specimen.spall");
    if resume.is_some() && made.exists() && !dir.join(crate::output::INCOMPLETE).exists() {
        if !opt.quiet {
            eprintln!("the specimen: {} (made before the interruption)", made.display());
        }
        return crate::state::State::load(&made);
    }
    let gopt = RunOptions { out: &dir, resume, ..*opt };
    run_generate(g, &gopt)?;
    crate::state::State::load(&made)
}

/// A box programme's specimen (the elastic wellbore's and the drilling's slab) on the adapter,
/// checked to be a box of six walls: the file's state, or made first by its generate scenario (continued from `generation`, a
/// checkpoint of it) as `generated_specimen` makes it.
pub(crate) fn box_specimen(
    gpu: crate::gpu::Gpu,
    out: &crate::output::OutDir,
    opt: &RunOptions,
    specimen: &std::result::Result<Box<crate::state::State>, Box<crate::scenario::GenerateJob>>,
    generation: Option<&Path>,
) -> Result<Simulation> {
    let generated;
    let state = match specimen {
        Ok(st) => st.as_ref(),
        Err(g) => {
            generated = generated_specimen(out, opt, g, generation)?;
            &generated
        }
    };
    crate::scenario::box_extent(state).ok_or_else(|| crate::error::Error::corrupt("the specimen", "it is not a box of six walls"))?;
    Simulation::restore(gpu, state)
}

/// Switches off what the run leaves out: bond breakage (`breakage` false) and grain crushing
/// (`crushing` false), by strengths no stress reaches.
pub(crate) fn switch_off_failure(sim: &mut Simulation, breakage: bool, crushing: bool) -> Result<()> {
    if !breakage && sim.n_bonds() > 0 {
        sim.set_bond_strengths(1e30, 1e30)?;
    }
    if !crushing && sim.config().material.crushing.is_some() {
        sim.set_crush_strengths(1e30)?;
    }
    Ok(())
}

/// Whether `--resume` names a checkpoint of the generation `g` that makes a programme's specimen
/// first (OUT/specimen/checkpoint.spall, as an interrupted run leaves it): then it is returned,
/// checked against `g`'s scenario, for `generated_specimen` to continue, and the programme
/// starts afresh once the specimen is made. None: not a generation's checkpoint (the
/// programme's own, if anything). Refused: a generation's checkpoint for a programme that reads
/// its specimen from a file, or one of another generation.
pub(crate) fn specimen_resume<'a>(p: &'a Path, g: Option<&crate::scenario::GenerateJob>) -> Result<Option<&'a Path>> {
    let st = crate::state::State::load(p)?;
    if st.header.kind != "checkpoint" || st.header.info.get("generation").is_none() {
        return Ok(None);
    }
    let Some(g) = g else {
        return Err(crate::Error::CheckpointMismatch {
            path: p.to_path_buf(),
            message: "a generation's checkpoint, but this run reads its specimen from a file".into(),
        });
    };
    check_checkpoint(&st, p, &g.file, &resume_hash(&g.file)?, true)?;
    Ok(Some(p))
}
