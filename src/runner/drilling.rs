//! The `drilling` kind (SPEC §11; thesis 5.3, 6.2), the main job: a slab under σH (x), σh (y)
//! and σv (z) by the box servo; a hole along z drilled by ramping the stiffness of the grains
//! inside (and of their bonds) to zero, then removing them with their contacts and bonds; cycled
//! to equilibrium with the far-field stresses held; the breakout analysed (src/breakout.rs) and
//! drawn. The run folder keeps the state before drilling (before.spall) and at the end
//! (final.spall), from which `spall analyze` redoes the analysis and the pictures.

use super::{damage, equilibrate, Checkpoints, Equilibrium, Resume, RunOptions};
use crate::breakout::{Breakout, Damage, DamageKind, Geometry};
use crate::engine::EventKind;
use crate::error::{Error, Result};
use crate::measure::{Grain, Region};
use crate::output::{OutDir, Progress};
use crate::scenario::DrillingJob;
use crate::servo::BoxServo;
use crate::Simulation;
use glam::{DVec2, DVec3};
use std::f64::consts::PI;
use std::time::Instant;

#[derive(Clone, Debug, serde::Serialize)]
pub struct DrillingSummary {
    pub scenario: String,
    pub adapter: String,
    pub particles: usize,
    pub drilled: usize,
    pub flaw_grains: usize,
    pub hole_radius: f64,
    pub hole_center: [f64; 2],
    pub slab: [f64; 3],
    pub applied: [f64; 3],
    pub walls_final: [f64; 3],
    pub far_field_ratio: [f64; 3],
    pub steps_loading: u64,
    pub steps_ramp: u64,
    pub steps_equilibrium: u64,
    /// Whether the end reached the equilibrium ratio within max_steps, and the ratio there.
    pub equilibrium_reached: bool,
    pub unbalanced_ratio_final: f64,
    /// Damage before drilling (loading the slab), not counted in the breakout.
    pub damage_before_drilling: [usize; 3],
    /// Live grains lying wholly inside the drilled radius at the end: spalled off the wall into
    /// the hole (the drilled grains themselves are all gone).
    pub grains_in_hole: usize,
    /// The step a resumed run continued from.
    pub resumed_from_step: Option<u64>,
    /// Particle-updates per second of the drilling's steps (ramp and equilibrium, this
    /// process's): live particles × steps / their wall-clock.
    pub particle_updates_per_s: f64,
    pub breakout: Breakout,
    pub wall_clock_s: f64,
}

/// The grains and contacts of a state, for porosity.
pub struct Field {
    pub grains: Vec<Grain>,
    pub pairs: Vec<(usize, usize)>,
}

impl Field {
    pub fn of(sim: &Simulation) -> Result<Field> {
        let grains = crate::measure::grains(sim)?;
        let pairs = crate::measure::pair_contacts(sim)?.iter().map(|p| (p.i, p.j)).collect();
        Ok(Field { grains, pairs })
    }

    pub fn porosity(&self, r: &Region) -> f64 {
        crate::measure::porosity(r, &self.grains, &self.pairs)
    }
}

/// The breakout of a state `now` against the field before drilling, from the log's events
/// after the first `events_from`.
pub fn breakout_of(now: &Simulation, before: &Field, g: &Geometry, events_from: usize) -> Result<(Breakout, Field, Vec<Damage>)> {
    let field = Field::of(now)?;
    let damage: Vec<Damage> = now.events()[events_from.min(now.events().len())..]
        .iter()
        .map(|e| Damage {
            pos: e.pos,
            kind: match e.kind {
                EventKind::Tension => DamageKind::Tension,
                EventKind::Shear => DamageKind::Shear,
                EventKind::Crush => DamageKind::Crush,
            },
        })
        .collect();
    let b = crate::breakout::analyze(g, &damage, &|r| field.porosity(r), &|r| before.porosity(r));
    Ok((b, field, damage))
}

/// The analysis geometry of a drilling job on a slab [lo, hi].
fn geometry(job: &DrillingJob, lo: DVec3, hi: DVec3, r_max: f64) -> Geometry {
    let d = &job.scenario.drilling;
    let center = d.hole_center.map_or(0.5 * (lo + hi).truncate(), DVec2::from_array);
    let room = (center.x - lo.x).min(hi.x - center.x).min(center.y - lo.y).min(hi.y - center.y);
    Geometry {
        center,
        radius: d.hole_radius,
        // σH along x: the σh springline is the y axis
        sigma_h_azimuth: 0.5 * PI,
        z: [lo.z, hi.z],
        bin: d.analysis.bin.unwrap_or(2.0 * r_max),
        sector_deg: d.analysis.sector_deg.unwrap_or(20.0),
        extent: d.analysis.extent.unwrap_or((4.0 * d.hole_radius).min(room)),
        window: (1.25 * d.analysis.extent.unwrap_or(4.0 * d.hole_radius)).min(room - r_max),
    }
}

/// The grains to drill: centres within the hole's radius of its axis, or in a flaw's slot.
fn hole_grains(sim: &Simulation, job: &DrillingJob, c: DVec2) -> Result<(Vec<u32>, usize)> {
    let d = &job.scenario.drilling;
    let ps = sim.particles()?;
    let (mut hole, mut flaws) = (Vec::new(), 0);
    for (i, p) in ps.iter().enumerate().filter(|(_, p)| !p.removed) {
        let q = DVec2::new(p.pos.x, p.pos.y) - c;
        let r = q.length();
        if r < d.hole_radius {
            hole.push(i as u32);
            continue;
        }
        let in_flaw = d.flaws.iter().any(|f| {
            let t = f.theta_deg.to_radians();
            let along = q.dot(DVec2::new(t.cos(), t.sin()));
            let across = q.perp_dot(DVec2::new(t.cos(), t.sin())).abs();
            along > 0.0 && r <= d.hole_radius + f.length && across <= 0.5 * f.width
        });
        if in_flaw {
            hole.push(i as u32);
            flaws += 1;
        }
    }
    Ok((hole, flaws))
}

/// A history row's plot data: (step, broken in tension, in shear, crushed, unbalanced ratio).
type RowData = (u64, usize, usize, usize, f64);

/// One history row: where the run is and what it has broken.
struct History {
    file: crate::output::AtomicFile,
    start: Instant,
    rows: Vec<RowData>,
}

impl History {
    /// Writes the row; returns the unbalanced-force ratio it read (the particles and forces
    /// are read back once for the row).
    fn row(&mut self, sim: &Simulation, stage: &str, step: u64, servo: &BoxServo) -> Result<f64> {
        let w = sim.walls()?;
        let s = servo.read(&w)?.stress;
        let (bt, bs, cr) = damage(sim);
        let (ps, fs) = (sim.particles()?, sim.forces()?);
        let (ke, _) = crate::engine::energy_of(&ps, &fs);
        let u = crate::generate::unbalanced_ratio_of(sim, &ps, &fs)?;
        self.file.line(&format!(
            "{step},{stage},{:.9e},{:.6e},{:.6e},{:.6e},{u:.6e},{bt},{bs},{cr},{ke:.9e},{:.2}",
            sim.time()?,
            s[0],
            s[1],
            s[2],
            self.start.elapsed().as_secs_f64()
        ))?;
        self.rows.push((step, bt, bs, cr, u));
        self.file.flush()?;
        Ok(u)
    }
}

/// Where a drilling run is: what a checkpoint holds besides the simulation's state.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct At {
    /// "ramp" (its first `ramp_done` decrements made) or "equilibrium" (the hole removed).
    stage: String,
    ramp_done: u32,
    /// Steps since the specimen was restored, and those of the loading and of the equilibrium.
    step: u64,
    loading: u64,
    eq_steps: u64,
    /// The event log's length when drilling began.
    events_from: usize,
    hole: Vec<u32>,
    flaw_grains: usize,
    before_damage: [usize; 3],
    geometry: Geometry,
}

/// The rows of an interrupted run's history.csv up to `step`, and their plot data.
fn old_history(out: &OutDir, step: u64) -> Result<Vec<(String, RowData)>> {
    let p = [".history.csv.tmp", "history.csv"]
        .iter()
        .map(|f| out.path.join(f))
        .find(|p| p.exists())
        .ok_or_else(|| Error::corrupt(out.path.display().to_string(), "no history.csv to continue"))?;
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let num = |k: usize| c.get(k).and_then(|v| v.parse::<f64>().ok());
        let (Some(st), Some(u), Some(bt), Some(bs), Some(cr)) = (num(0), num(6), num(7), num(8), num(9)) else {
            return Err(Error::corrupt(p.display().to_string(), format!("an unreadable row: {line}")));
        };
        if st as u64 > step {
            break;
        }
        rows.push((line.to_string(), (st as u64, bt as usize, bs as usize, cr as usize, u)));
    }
    Ok(rows)
}

/// The slab made ready for the loading: the specimen (made first if need be, or its generation
/// continued from `generation`, a checkpoint of it) with the run's material edits.
fn prepare(
    job: &DrillingJob,
    opt: &RunOptions,
    gpu: &crate::gpu::Gpu,
    out: &OutDir,
    generation: Option<&std::path::Path>,
) -> Result<Simulation> {
    let d = &job.scenario.drilling;
    let mut sim = super::box_specimen(gpu.clone(), out, opt, &job.specimen, generation)?;
    sim.set_steps_per_submit(d.steps_per_submit);
    if let Some(m) = &d.material {
        super::triaxial::apply_material(&mut sim, m)?;
    }
    super::switch_off_failure(&mut sim, d.breakage, d.crushing)?;
    Ok(sim)
}

/// The slab brought to the far field by the servo from step `from` of the loading, a
/// checkpoint offered after each check; returns the loading's steps.
fn load(sim: &mut Simulation, servo: &BoxServo, job: &DrillingJob, from: u64, ck: &mut Checkpoints, quiet: bool) -> Result<u64> {
    let d = &job.scenario.drilling;
    let eq = Equilibrium {
        ratio: d.equilibrium_ratio,
        max_steps: d.max_steps,
        stage: "drilling: the far-field stresses",
        budget: "drilling.max_steps",
    };
    let mut progress = Progress::budget("drilling: loading", d.max_steps, quiet);
    let info = |steps: u64| serde_json::json!({ "drilling_loading": { "step": steps } });
    Ok(equilibrate(sim, servo, &eq, from, ck, &info, &mut progress)?.0)
}

/// The loaded slab made ready to drill: the history's "loaded" row, the hole's grains chosen,
/// before.spall written.
fn begin_drilling(sim: &Simulation, job: &DrillingJob, out: &OutDir, hist: &mut History, servo: &BoxServo, loading: u64) -> Result<At> {
    hist.row(sim, "loaded", loading, servo)?;
    let w = sim.walls()?;
    let (lo, hi) = (
        DVec3::new(w[0].point.x, w[2].point.y, w[4].point.z),
        DVec3::new(w[1].point.x, w[3].point.y, w[5].point.z),
    );
    let r_max = sim.particles()?.iter().filter(|p| !p.removed).map(|p| p.radius).fold(0.0, f64::max);
    let geometry = geometry(job, lo, hi, r_max);
    let (hole, flaw_grains) = hole_grains(sim, job, geometry.center)?;
    let bd = damage(sim);
    let at = At {
        stage: "ramp".into(),
        ramp_done: 0,
        step: loading,
        loading,
        eq_steps: 0,
        events_from: sim.events().len(),
        hole,
        flaw_grains,
        before_damage: [bd.0, bd.1, bd.2],
        geometry,
    };
    let info = serde_json::json!({ "drilling": { "geometry": at.geometry, "events_from": at.events_from, "stress": job.scenario.drilling.stress } });
    crate::state::State::of(sim, "specimen", info)?.save(&out.path.join("before.spall"))?;
    out.wrote("before.spall");
    Ok(at)
}

/// A drilling run at the start of its ramp, or where its checkpoint left it.
struct Started<'a> {
    sim: Simulation,
    at: At,
    hist: History,
    /// The step a resumed run continued from.
    resumed_from: Option<u64>,
    ck: Checkpoints<'a>,
    /// Whether the drilling begins now (not resumed inside it): its first snapshot is due.
    drill_begins: bool,
}

/// The run's start: from its drilling checkpoint; or the slab (made first, its generation
/// continued, or from a checkpoint of its loading) brought to the far field and made ready to
/// drill.
fn start_run<'a>(
    job: &'a DrillingJob,
    opt: &RunOptions,
    gpu: &crate::gpu::Gpu,
    out: &OutDir,
    servo: &BoxServo,
    resume: Option<Resume>,
    hash: &'a str,
) -> Result<Started<'a>> {
    let d = &job.scenario.drilling;
    let history_head = "step,stage,time,sigma_x,sigma_y,sigma_z,unbalanced_ratio,bonds_broken_tension,bonds_broken_shear,crushed,kinetic_energy,wall_clock_s";
    // history.csv: from the start, or with an interrupted run's rows up to `step` (read before
    // the file is made anew: its temporary file first); the loading writes none
    let history = |step: Option<u64>| -> Result<History> {
        let old = step.map(|s| old_history(out, s)).transpose()?.unwrap_or_default();
        let mut hist = History {
            file: out.create("history.csv")?,
            start: Instant::now(),
            rows: Vec::new(),
        };
        hist.file.line(history_head)?;
        for (line, row) in old {
            hist.file.line(&line)?;
            hist.rows.push(row);
        }
        Ok(hist)
    };
    Ok(match resume {
        Some(Resume::Run(st)) if st.header.info.get("drilling").is_some() => {
            let at: At = serde_json::from_value(st.header.info["drilling"].clone())
                .map_err(|e| Error::corrupt("the checkpoint", format!("not a drilling run's: {e}")))?;
            let hist = history(Some(at.step))?;
            if !opt.quiet {
                eprintln!("drilling: resumed at step {} ({})", at.step, at.stage);
            }
            let ck = Checkpoints::new(out, &job.file, hash, (d.checkpoint_every, d.checkpoint_minutes), at.step);
            let resumed = Some(at.step);
            Started {
                sim: Simulation::restore(gpu.clone(), st.as_ref())?,
                at,
                hist,
                resumed_from: resumed,
                ck,
                drill_begins: false,
            }
        }
        resume => {
            // a fresh start, or one from a checkpoint of the loading or of the slab's generation
            let (mut sim, from, resumed) = match resume {
                Some(Resume::Run(st)) => {
                    let from = st.header.info["drilling_loading"]["step"]
                        .as_u64()
                        .ok_or_else(|| Error::corrupt("the checkpoint", "not a drilling run's"))?;
                    if !opt.quiet {
                        eprintln!("drilling: resumed at step {from} (loading)");
                    }
                    let mut sim = Simulation::restore(gpu.clone(), st.as_ref())?;
                    sim.set_steps_per_submit(d.steps_per_submit);
                    (sim, from, Some(from))
                }
                Some(Resume::Generation(g)) => (prepare(job, opt, gpu, out, Some(g))?, 0, None),
                None => (prepare(job, opt, gpu, out, None)?, 0, None),
            };
            let mut hist = history(None)?;
            if !opt.quiet && from == 0 {
                eprintln!("drilling: the slab to σH, σh, σv = {:?} Pa", d.stress);
            }
            let mut ck = Checkpoints::new(out, &job.file, hash, (d.checkpoint_every, d.checkpoint_minutes), from);
            let loading = load(&mut sim, servo, job, from, &mut ck, opt.quiet)?;
            let at = begin_drilling(&sim, job, out, &mut hist, servo, loading)?;
            Started {
                sim,
                at,
                hist,
                resumed_from: resumed,
                ck,
                drill_begins: true,
            }
        }
    })
}

/// What a drilling run writes while it steps: the ParaView series with its interval in steps
/// (`vtk_every`; once per step at most) and its checkpoints.
struct Outputs<'a> {
    vtk: Option<(crate::vtk::Series, u64)>,
    next: u64,
    last: Option<u64>,
    ck: Checkpoints<'a>,
}

impl Outputs<'_> {
    /// A ParaView snapshot at `step` if one is due (or `force`d) and none was written there.
    fn snapshot(&mut self, sim: &Simulation, step: u64, force: bool) -> Result<()> {
        if let Some((v, every)) = self.vtk.as_mut() {
            if (force || step >= self.next) && self.last != Some(step) {
                let ps = sim.particles()?;
                let stress = crate::vtk::particle_stresses(&ps, &crate::measure::pair_contacts(sim)?);
                v.write(step, sim.time()?, &ps, Some(&stress), sim.events())?;
                self.next = step + *every;
                self.last = Some(step);
            }
        }
        Ok(())
    }

    fn checkpoint(&mut self, sim: &Simulation, at: &At) -> Result<()> {
        self.ck.offer(sim, at.step, || serde_json::json!({ "drilling": at }))
    }
}

/// The drilling's stepping, shared by its two stages.
struct Stepping<'r, 'a> {
    sim: &'r mut Simulation,
    at: &'r mut At,
    hist: &'r mut History,
    outs: &'r mut Outputs<'a>,
    servo: &'r BoxServo,
    progress: &'r mut Progress,
}

impl Stepping<'_, '_> {
    /// The ramp, from where it stands: the hole's grains and bonds lose their stiffness in
    /// `ramp_stages` equal decrements (the bonds' from `base_bonds`, before drilling); then the
    /// grains go, with their contacts and bonds.
    fn ramp(&mut self, d: &crate::scenario::DrillingSpec, base_bonds: &[crate::engine::layout::GpuBond], quiet: bool) -> Result<()> {
        if !quiet && self.at.ramp_done == 0 {
            eprintln!(
                "drilling: {} grains in the hole ({} in flaws), stiffness ramped to 0 over {} steps",
                self.at.hole.len(),
                self.at.flaw_grains,
                d.ramp_steps
            );
        }
        let per = d.ramp_steps / d.ramp_stages as u64;
        for k in self.at.ramp_done + 1..=d.ramp_stages {
            let f = 1.0 - k as f64 / d.ramp_stages as f64;
            self.sim.set_stiffness_factors(&self.at.hole, f)?;
            self.sim.scale_bond_stiffness(&self.at.hole, base_bonds, f)?;
            if per > 0 {
                self.servo.run(self.sim, per)?;
                self.at.step += per;
            }
            self.at.ramp_done = k;
            self.hist.row(self.sim, "ramp", self.at.step, self.servo)?;
            self.outs.snapshot(self.sim, self.at.step, false)?;
            self.outs.checkpoint(self.sim, self.at)?;
            self.progress.update(self.at.step - self.at.loading);
        }
        self.sim.remove_particles(&self.at.hole)?;
        self.at.stage = "equilibrium".into();
        Ok(())
    }

    /// Cycles with the far field held until the walls hold it within 1% (or 1 kPa) and the
    /// unbalanced-force ratio is at most `equilibrium_ratio`, or `max_steps` are spent; returns
    /// whether it was reached and the stresses the walls held last.
    fn equilibrium(&mut self, d: &crate::scenario::DrillingSpec) -> Result<(bool, [f64; 3])> {
        let chunk = d.history_every.max(10 * d.servo.interval as u64);
        let mut held = self.servo.read(&self.sim.walls()?)?.stress;
        while self.at.eq_steps < d.max_steps {
            let r = self.servo.run(self.sim, chunk)?;
            self.at.eq_steps += chunk;
            self.at.step += chunk;
            held = r.stress;
            let u = self.hist.row(self.sim, "equilibrium", self.at.step, self.servo)?;
            self.outs.snapshot(self.sim, self.at.step, false)?;
            self.progress.update(self.at.step - self.at.loading);
            let ok = (0..3).all(|k| (r.stress[k] - d.stress[k]).abs() <= (0.01 * d.stress[k]).max(1e3));
            if ok && u <= d.equilibrium_ratio {
                return Ok((true, held));
            }
            self.outs.checkpoint(self.sim, self.at)?;
        }
        Ok((false, held))
    }
}

/// OUT/final.spall: the drilled slab with what the breakout analysis needs to be run again
/// (`spall analyze`): the hole's geometry, the first event after drilling began, the stresses.
fn save_final(sim: &Simulation, at: &At, stress: [f64; 3], out: &OutDir) -> Result<()> {
    let info = serde_json::json!({ "drilling": { "geometry": at.geometry, "events_from": at.events_from, "stress": stress } });
    crate::state::State::of(sim, "specimen", info)?.save(&out.path.join("final.spall"))?;
    out.wrote("final.spall");
    Ok(())
}

/// The slab's size between its box walls (x, y, z).
fn slab_size(sim: &Simulation) -> Result<[f64; 3]> {
    let w = sim.walls()?;
    Ok([
        w[1].point.x - w[0].point.x,
        w[3].point.y - w[2].point.y,
        w[5].point.z - w[4].point.z,
    ])
}

/// The grains left wholly inside the hole's radius: the drilled ones fallen back, or spalled
/// in from the wall.
fn grains_in_hole(now: &Field, g: &Geometry, hole_radius: f64) -> usize {
    now.grains
        .iter()
        .filter(|q| !q.removed && (DVec2::new(q.pos.x, q.pos.y) - g.center).length() + q.radius < hole_radius)
        .count()
}

pub fn run_drilling(job: &DrillingJob, opt: &RunOptions) -> Result<DrillingSummary> {
    let d = &job.scenario.drilling;
    // a checkpoint is read before anything in the output folder changes
    let hash = super::resume_hash(&job.file)?;
    let resume = Resume::of(opt, &job.file, &hash, job.specimen.as_ref().err().map(|g| g.as_ref()))?;
    let gpu = crate::gpu::Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let start = Instant::now();
    let servo = BoxServo::new(0, d.stress, d.servo)?;
    let Started {
        mut sim,
        mut at,
        mut hist,
        resumed_from,
        ck,
        drill_begins,
    } = start_run(job, opt, &gpu, &out, &servo, resume, &hash)?;
    sim.set_steps_per_submit(d.steps_per_submit);
    // the state before drilling, for the porosity it started from and the bonds' own stiffness
    let before_path = out.path.join("before.spall");
    let (before, base_bonds) = {
        let b = Simulation::restore(gpu.clone(), &crate::state::State::load(&before_path)?)?;
        (Field::of(&b)?, b.raw_bonds()?)
    };
    let mut outs = Outputs {
        vtk: match d.vtk_every {
            Some(every) => Some((crate::vtk::Series::resume(&out.path.join("vtk"), at.step)?, every)),
            None => None,
        },
        next: 0,
        last: None,
        ck,
    };
    if drill_begins {
        outs.snapshot(&sim, at.step, true)?;
    }
    let (t_drill, step_drill) = (Instant::now(), at.step);
    let mut progress = Progress::budget("drilling", d.ramp_steps + d.max_steps, opt.quiet);
    let mut stepping = Stepping {
        sim: &mut sim,
        at: &mut at,
        hist: &mut hist,
        outs: &mut outs,
        servo: &servo,
        progress: &mut progress,
    };
    if stepping.at.stage == "ramp" {
        stepping.ramp(d, &base_bonds, opt.quiet)?;
    }
    let (reached, held) = stepping.equilibrium(d)?;
    hist.file.finish()?;
    let drill_rate = {
        let live = sim.particles()?.iter().filter(|p| !p.removed).count() as f64;
        live * (at.step - step_drill) as f64 / t_drill.elapsed().as_secs_f64().max(1e-9)
    };
    outs.snapshot(&sim, at.step, true)?;
    // the last row read it, at this step
    let u_final = match hist.rows.last() {
        Some(r) if r.0 == at.step => r.4,
        _ => crate::generate::unbalanced_ratio(&sim)?,
    };
    if !reached && !opt.quiet {
        eprintln!(
            "warning: drilling: no equilibrium in {} steps (unbalanced ratio {u_final:.4}, at most {}): the breakout may still be growing; raise drilling.max_steps",
            d.max_steps, d.equilibrium_ratio
        );
    }
    let g = at.geometry;
    save_final(&sim, &at, d.stress, &out)?;
    let (breakout, now, dmg) = breakout_of(&sim, &before, &g, at.events_from)?;
    write_analysis(&out, &sim, &now, &before, &breakout, &dmg, d.stress)?;
    let summary = DrillingSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles: now.grains.iter().filter(|g| !g.removed).count(),
        drilled: at.hole.len(),
        flaw_grains: at.flaw_grains,
        hole_radius: d.hole_radius,
        hole_center: g.center.to_array(),
        slab: slab_size(&sim)?,
        applied: d.stress,
        walls_final: held,
        far_field_ratio: [0, 1, 2].map(|k| held[k] / d.stress[k]),
        steps_loading: at.loading,
        steps_ramp: d.ramp_steps / d.ramp_stages as u64 * d.ramp_stages as u64,
        steps_equilibrium: at.eq_steps,
        equilibrium_reached: reached,
        unbalanced_ratio_final: u_final,
        damage_before_drilling: at.before_damage,
        resumed_from_step: resumed_from,
        grains_in_hole: grains_in_hole(&now, &g, d.hole_radius),
        particle_updates_per_s: drill_rate,
        breakout,
        wall_clock_s: start.elapsed().as_secs_f64(),
    };
    super::write_programme_summary(
        &out,
        if reached { "completed" } else { "completed without equilibrium" },
        &job.scenario,
        &summary,
    )?;
    plot_history(&out, &hist.rows, at.loading, at.loading + summary.steps_ramp)?;
    report(&out, job, &summary)?;
    out.close()?;
    Ok(summary)
}

/// The history's plots: damage against step, and the unbalanced-force ratio.
fn plot_history(out: &OutDir, rows: &[RowData], ramp_from: u64, ramp_to: u64) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let col = |f: fn(&RowData) -> f64| rows.iter().map(|r| (r.0 as f64, f(r))).collect::<Vec<_>>();
    let c = Chart::new(
        format!("damage while drilling (ramp: steps {ramp_from}–{ramp_to}, then removal)"),
        "step",
        "count",
    )
    .with(Series::new("bonds broken in tension", col(|r| r.1 as f64), Mark::Line, 1))
    .with(Series::new("bonds broken in shear", col(|r| r.2 as f64), Mark::Line, 0))
    .with(Series::new("crushed grains", col(|r| r.3 as f64), Mark::Line, 6))
    .legend(Corner::UpperLeft);
    crate::plot::write(out, "damage_history.png", &c)?;
    let c = Chart::new("unbalanced-force ratio", "step", "mean |resultant| / mean contact force")
        .with(Series::new("ratio", col(|r| r.4), Mark::Line, 0))
        .with(Series::new(
            "equilibrium (0.01)",
            vec![
                (rows.first().map_or(0.0, |r| r.0 as f64), 0.01),
                (rows.last().map_or(1.0, |r| r.0 as f64), 0.01),
            ],
            Mark::Dashed,
            1,
        ))
        .legend(Corner::UpperRight);
    crate::plot::write(out, "unbalanced_ratio.png", &c)
}

/// report.html: inputs, pictures, the breakout's metrics, timings.
fn report(out: &OutDir, job: &DrillingJob, s: &DrillingSummary) -> Result<()> {
    use crate::report::{Block, Report};
    let b = &s.breakout;
    let f = |v: f64, d: usize| format!("{v:.d$}");
    let mpa = |v: f64| format!("{:.1} MPa", v / 1e6);
    let mut blocks = vec![
        Block::Paragraph(format!(
            "{}: {} on {}, {:.1} s.",
            job.scenario.name, s.scenario, s.adapter, s.wall_clock_s
        )),
        Block::Heading("Breakout".into()),
        Block::Table(vec![
            ("type".into(), b.kind.clone()),
            ("L along σh (mean of both sides)".into(), format!("{:.2} mm, L/r {:.2}", 1e3 * b.length_sigma_h, b.length_over_radius_sigma_h)),
            ("width along σh".into(), format!("{:.2} mm", 1e3 * b.width_sigma_h)),
            ("crushed grains".into(), b.crushed.to_string()),
            ("bonds broken in tension / shear".into(), format!("{} / {}", b.broken_tension, b.broken_shear)),
            ("angular uniformity (least / most damaged octant)".into(), f(b.metrics.angular_uniformity, 3)),
            ("dilatancy (zone porosity − initial, σh)".into(), format!("{:+.4}", b.metrics.dilatancy)),
            ("crushed grains per broken bond (σh zones)".into(), f(b.metrics.crushed_per_broken_bond, 2)),
            ("aspect ((L − r) / width)".into(), f(b.metrics.aspect, 2)),
        ]),
        Block::Grid(
            ["springline", "θ", "L [mm]", "L/r", "width [mm]", "porosity", "initial", "crushed", "tension", "shear"]
                .iter()
                .map(|x| x.to_string())
                .collect(),
            b.directions
                .iter()
                .map(|d| {
                    vec![
                        d.springline.clone(),
                        format!("{:.0}°", d.theta_deg),
                        f(1e3 * d.length, 2),
                        f(d.length_over_radius, 2),
                        f(1e3 * d.width, 2),
                        f(d.porosity, 3),
                        f(d.initial_porosity, 3),
                        d.crushed.to_string(),
                        d.broken_tension.to_string(),
                        d.broken_shear.to_string(),
                    ]
                })
                .collect(),
        ),
        Block::Image {
            file: "cross_section.png".into(),
            caption: "The slab at mid-depth (Fig. 5.4's colours): intact grains yellow, crushed black; bonds broken in tension red, in shear blue (the whole thickness projected).".into(),
        },
        Block::Image {
            file: "porosity_map.png".into(),
            caption: "Porosity now minus before drilling, through the slab's thickness.".into(),
        },
        Block::Image {
            file: "damage_rose.png".into(),
            caption: "Damage against θ from σH.".into(),
        },
        Block::Image {
            file: "damage_history.png".into(),
            caption: "Damage while the hole was drilled and the slab came back to rest.".into(),
        },
        Block::Image {
            file: "unbalanced_ratio.png".into(),
            caption: "The unbalanced-force ratio (equilibrium at 0.01).".into(),
        },
        Block::Heading("Run".into()),
        Block::Table(vec![
            ("particles (after drilling)".into(), s.particles.to_string()),
            ("drilled (in flaws)".into(), format!("{} ({})", s.drilled, s.flaw_grains)),
            ("slab".into(), format!("{:.1} × {:.1} × {:.1} mm", 1e3 * s.slab[0], 1e3 * s.slab[1], 1e3 * s.slab[2])),
            ("hole".into(), format!("radius {:.2} mm at ({:.1}, {:.1}) mm", 1e3 * s.hole_radius, 1e3 * s.hole_center[0], 1e3 * s.hole_center[1])),
            ("σH, σh, σv applied".into(), format!("{}, {}, {}", mpa(s.applied[0]), mpa(s.applied[1]), mpa(s.applied[2]))),
            ("held at the end (ratio)".into(), format!("{:.4}, {:.4}, {:.4}", s.far_field_ratio[0], s.far_field_ratio[1], s.far_field_ratio[2])),
            ("steps: loading, ramp, to rest".into(), format!("{}, {}, {}", s.steps_loading, s.steps_ramp, s.steps_equilibrium)),
            ("equilibrium".into(), format!("{} (ratio {:.4})", if s.equilibrium_reached { "reached" } else { "NOT reached" }, s.unbalanced_ratio_final)),
            ("damage before drilling (tension, shear, crushed)".into(), format!("{:?}", s.damage_before_drilling)),
            ("wall clock".into(), format!("{:.1} s", s.wall_clock_s)),
            ("throughput while drilling".into(), format!("{:.3e} particle-updates/s", s.particle_updates_per_s)),
        ]),
        Block::Heading("Inputs".into()),
        Block::Pre(serde_json::to_string_pretty(&job.scenario).unwrap_or_default()),
    ];
    if !s.equilibrium_reached {
        blocks.insert(
            1,
            Block::Paragraph("Warning: the slab did not come to rest within max_steps; the breakout may still have been growing.".into()),
        );
    }
    crate::report::write(
        out,
        &Report {
            title: format!("spall drilling: {}", b.kind),
            blocks,
        },
    )
}

/// damage.csv, breakout.json and the pictures of an analysis.
pub(crate) fn write_analysis(
    out: &OutDir,
    sim: &Simulation,
    now: &Field,
    before: &Field,
    b: &Breakout,
    dmg: &[Damage],
    stress: [f64; 3],
) -> Result<()> {
    let mut f = out.create("damage.csv")?;
    f.line("kind,x,y,z,r,theta_deg")?;
    for d in dmg {
        let q = DVec2::new(d.pos.x, d.pos.y) - b.geometry.center;
        f.line(&format!(
            "{},{:.6e},{:.6e},{:.6e},{:.6e},{:.2}",
            match d.kind {
                DamageKind::Tension => "tension",
                DamageKind::Shear => "shear",
                DamageKind::Crush => "crush",
            },
            d.pos.x,
            d.pos.y,
            d.pos.z,
            q.length(),
            q.y.atan2(q.x).to_degrees().rem_euclid(360.0)
        ))?;
    }
    f.finish()?;
    let text = serde_json::to_string_pretty(b).map_err(|e| Error::corrupt("breakout.json", e.to_string()))?;
    out.write("breakout.json", text.as_bytes())?;
    crate::picture::cross_section(out, "cross_section.png", sim, &b.geometry, stress)?;
    crate::picture::rose(out, "damage_rose.png", b)?;
    crate::picture::porosity_map(out, "porosity_map.png", now, before, &b.geometry)?;
    Ok(())
}

/// `spall analyze`: the breakout of a drilling run folder redone from its states, at the end
/// (final.spall) or at a checkpoint (`state`), into `out`.
pub fn analyze_dir(
    dir: &std::path::Path,
    state: Option<&std::path::Path>,
    out: &std::path::Path,
    force: bool,
    adapter: Option<&str>,
) -> Result<Breakout> {
    let before_path = dir.join("before.spall");
    let before_st = crate::state::State::load(&before_path)?;
    let info = &before_st.header.info["drilling"];
    let bad = |m: &str| Error::corrupt(before_path.display().to_string(), m.to_string());
    let g: Geometry = serde_json::from_value(info["geometry"].clone()).map_err(|_| bad("no drilling geometry in its info"))?;
    let events_from = info["events_from"].as_u64().ok_or_else(|| bad("no event count in its info"))? as usize;
    let stress: [f64; 3] = serde_json::from_value(info["stress"].clone()).map_err(|_| bad("no stresses in its info"))?;
    let now_path = state.map_or_else(|| dir.join("final.spall"), |p| p.to_path_buf());
    let now_st = crate::state::State::load(&now_path)?;
    let gpu = crate::gpu::Gpu::new(adapter)?;
    let before = Field::of(&Simulation::restore(gpu.clone(), &before_st)?)?;
    let sim = Simulation::restore(gpu, &now_st)?;
    let outdir = OutDir::open(out, force)?;
    let (b, now, dmg) = breakout_of(&sim, &before, &g, events_from)?;
    write_analysis(&outdir, &sim, &now, &before, &b, &dmg, stress)?;
    outdir.close()?;
    Ok(b)
}
