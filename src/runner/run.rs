//! The `run` kind: particles and walls from a scenario (or a specimen), bonded when the material
//! asks, stepped with or without a wall servo, with a history row every `history_every` steps,
//! checkpoints, and the final particles, bonds and events.

use super::history::{History, Row};
use super::{
    check_packing, damage, f3, file_hash, kinetic_energy_bound, kinetic_energy_fault, load_checkpoint, summary_text, tag, RunOptions,
};
use crate::engine::layout::{BOND_REMOVED, WALL_BIT};
use crate::error::Result;
use crate::gpu::Gpu;
use crate::output::{OutDir, Progress};
use crate::scenario::Resolved;
use crate::Simulation;
use glam::DVec3;
use std::time::Instant;

/// The walls' servo a scenario asks for.
fn servo_of(spec: &crate::scenario::ServoSpec) -> Result<crate::servo::WallServo> {
    use crate::scenario::ServoKind;
    use crate::servo::{BoxServo, CylinderServo, WallServo};
    Ok(match &spec.kind {
        ServoKind::Box { first_wall, stress } => WallServo::Box(BoxServo::new(*first_wall, *stress, spec.settings)?),
        ServoKind::Cylinder {
            wall,
            platens,
            pressure,
            axial,
        } => WallServo::Cylinder(CylinderServo::new(*wall, *platens, *pressure, *axial, spec.settings)?),
    })
}

/// What a run measured (also in summary.json).
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub adapter: String,
    /// Live particles (removed ones are left out here and in particles.csv).
    pub particles: usize,
    pub particles_removed: usize,
    pub walls: usize,
    pub steps: u64,
    pub simulated_time_s: f64,
    pub time_step_initial_s: f64,
    pub time_step_final_s: f64,
    pub critical_time_step_s: f64,
    pub wall_clock_s: f64,
    pub steps_per_s: f64,
    pub particle_updates_per_s: f64,
    pub contacts_final: usize,
    pub neighbour_rebuilds: u32,
    pub list_overflows_recovered: u32,
    pub gpu_bytes: u64,
    pub gpu_bytes_per_particle: f64,
    pub kinetic_energy_final_j: f64,
    /// The run guard's bound (`kinetic_energy_bound`).
    pub kinetic_energy_bound_j: f64,
    pub strain_energy_final_j: f64,
    pub bonds_installed: usize,
    pub bonds_broken_tension: usize,
    pub bonds_broken_shear: usize,
    pub particles_crushed: usize,
}

/// Runs `res` and writes its outputs; returns the summary.
pub fn run(res: &Resolved, opt: &RunOptions) -> Result<RunSummary> {
    // a checkpoint is read before anything in the output folder changes
    let scenario_hash = file_hash(&res.file)?;
    let resume = opt
        .resume
        .map(|p| load_checkpoint(p, &res.file, &scenario_hash, false))
        .transpose()?;
    // a packing that would blow apart is refused before anything is written (a specimen file
    // is checked as a scenario's packing is: a generated one overlaps by a few percent at most)
    if resume.is_none() && !opt.allow_overlap {
        check_packing(res)?;
    }
    // the adapter first: a machine without one leaves the folder as it was
    let gpu = Gpu::new(opt.adapter)?;
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let adapter = gpu.describe();
    let sc = &res.scenario;
    let (mut sim, start_step) = start_simulation(res, gpu, resume.as_ref())?;
    // where this run began on the simulation's clock (a specimen carries its generation's
    // steps and time; a checkpoint says where its run began)
    let origin = match &resume {
        Some(st) => (
            st.header.info["origin_step"].as_u64().unwrap_or(0),
            st.header.info["origin_time"].as_f64().unwrap_or(0.0),
        ),
        None => (sim.steps_done(), sim.time()?),
    };
    let dt0 = sim.ctrl()?.dt as f64;
    let mat = sim.config().material.clone();
    // parallel bonds on λ of the contacts of the initial packing (SPEC §9.5)
    if resume.is_none() && res.specimen.is_none() && mat.bonded_fraction() > 0.0 {
        let pos: Vec<DVec3> = res.particles.iter().map(|p| p.pos).collect();
        let rad: Vec<f64> = res.particles.iter().map(|p| p.radius).collect();
        let bonds = crate::rock::bonds_for(&mat, &pos, &rad, res.config.seed);
        sim.install_bonds(&bonds)?;
    }
    let servo = sc.servo.as_ref().map(servo_of).transpose()?;
    let (ke_bound, v_bound) = kinetic_energy_bound(&sim, res)?;

    // the history an interrupted run left (read before the new one is opened)
    let old_history = resume.as_ref().map(|_| read_old_history(&out)).transpose()?;
    let mut hist = out.create("history.csv")?;
    // bonds that went with particles removed before the run (a specimen's late floaters)
    let bonds_gone = if sim.n_bonds() == 0 {
        0
    } else {
        sim.bonds()?.iter().filter(|b| b.state == BOND_REMOVED).count()
    };
    let history = history_columns(res, &sim, servo.is_some(), (origin.1, bonds_gone));
    let header_line = history.header();
    hist.line(&header_line)?;
    if let Some((text, old)) = &old_history {
        copy_rows(&mut hist, text, old, &header_line, start_step)?;
    }
    // a row, and the kinetic energy it read
    let write_row = |hist: &mut crate::output::AtomicFile, sim: &Simulation, step: u64, servo_reading: Option<[f64; 3]>| -> Result<f64> {
        let row = Row::read(sim, step, servo_reading)?;
        hist.line(&history.row(&row)?)?;
        Ok(crate::engine::energy_of(&row.particles, &row.forces).0)
    };
    if resume.is_none() {
        write_row(&mut hist, &sim, 0, None)?;
    }

    let mut progress = Progress::new(if sc.name.is_empty() { "run" } else { &sc.name }, sc.steps, opt.quiet);
    let start = Instant::now();
    let mut done = start_step;
    let mut last_checkpoint = start;
    let stepped = (|| -> Result<()> {
        while done < sc.steps {
            let k = (sc.steps - done).min(sc.output.history_every);
            let reading = match &servo {
                Some(s) => Some(s.run(&mut sim, k)?),
                None => sim.step(k).map(|_| None)?,
            };
            done += k;
            check_time_step(res, &sim)?;
            let ke = write_row(&mut hist, &sim, done, reading)?;
            hist.flush()?;
            if let Some(e) = kinetic_energy_fault(&sim, ke, (ke_bound, v_bound), sim.steps_done() - origin.0)? {
                return Err(e);
            }
            let by_steps = sc.checkpoint_every.is_some_and(|every| done % every == 0);
            let by_time = sc
                .checkpoint_minutes
                .is_some_and(|m| m > 0.0 && last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m);
            if (by_steps || by_time) && done < sc.steps {
                last_checkpoint = Instant::now();
                let mut info = serde_json::json!({ "done": done, "origin_step": origin.0, "origin_time": origin.1 });
                tag(&mut info, &res.file, &scenario_hash);
                crate::state::State::of(&sim, "checkpoint", info)?.save(&out.path.join("checkpoint.spall"))?;
            }
            progress.update(done);
        }
        Ok(())
    })();
    if let Err(e) = stepped {
        // the run guard (or anything else) stopped it: what it has is a failed result
        hist.finish()?;
        write_failed(&out, &e, &sim, done, sc, &mat, (start_step, origin.0))?;
        out.close()?;
        return Err(e);
    }
    let wall = start.elapsed().as_secs_f64();
    hist.finish()?;

    write_final_state(&out, &sim, res)?;
    let summary = summarize(res, &sim, adapter, (origin, start_step, bonds_gone), (dt0, wall, ke_bound))?;
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "status": "completed",
        "inputs": sc,
        "material": mat,
        "resumed_from_step": start_step,
        "results": summary,
    });
    out.write("summary.json", summary_text(&doc)?.as_bytes())?;
    out.close()?;
    Ok(summary)
}

/// The run's summary, from the simulation at its end: the run began at `origin` (step, time)
/// of the simulation's clock, resumed at `start_step` of its own, with `bonds_gone` removed
/// before it; `dt0` its first time step, `wall` its seconds, `ke_bound` the guard's bound.
fn summarize(
    res: &Resolved,
    sim: &Simulation,
    adapter: String,
    (origin, start_step, bonds_gone): ((u64, f64), u64, usize),
    (dt0, wall, ke_bound): (f64, f64, f64),
) -> Result<RunSummary> {
    let ctrl = sim.ctrl()?;
    let contacts = sim.contacts()?;
    let (ke, se) = sim.energy()?;
    let (broken_t, broken_s, crushed) = damage(sim);
    let n = sim.n_particles();
    let removed = sim.particles()?.iter().filter(|p| p.removed).count();
    Ok(RunSummary {
        scenario: res.file.display().to_string(),
        adapter,
        particles: n - removed,
        particles_removed: removed,
        walls: sim.n_walls(),
        steps: sim.steps_done() - origin.0,
        simulated_time_s: sim.time()? - origin.1,
        time_step_initial_s: dt0,
        time_step_final_s: ctrl.dt_prev as f64,
        critical_time_step_s: ctrl.dt_crit as f64,
        wall_clock_s: wall,
        steps_per_s: (res.scenario.steps - start_step) as f64 / wall,
        particle_updates_per_s: n as f64 * (res.scenario.steps - start_step) as f64 / wall,
        contacts_final: contacts.iter().filter(|c| c.j & WALL_BIT == 0).count(),
        neighbour_rebuilds: ctrl.rebuilds,
        list_overflows_recovered: sim.overflows_recovered,
        gpu_bytes: sim.gpu_bytes(),
        gpu_bytes_per_particle: sim.gpu_bytes() as f64 / n as f64,
        kinetic_energy_final_j: ke,
        kinetic_energy_bound_j: ke_bound,
        strain_energy_final_j: se,
        bonds_installed: sim.n_bonds() - bonds_gone,
        bonds_broken_tension: broken_t,
        bonds_broken_shear: broken_s,
        particles_crushed: crushed,
    })
}

/// The run's simulation, and the steps of the run it had done: from the checkpoint resumed,
/// the specimen, or the scenario's particles and walls.
fn start_simulation(res: &Resolved, gpu: Gpu, resume: Option<&crate::state::State>) -> Result<(Simulation, u64)> {
    Ok(if let Some(st) = resume {
        let done = st.header.info["done"]
            .as_u64()
            .ok_or_else(|| crate::Error::corrupt("checkpoint", "it does not say how many steps of the run were done (\"done\")"))?;
        (Simulation::restore(gpu, st)?, done)
    } else if let Some(st) = &res.specimen {
        let mut sim = Simulation::restore(gpu, st)?;
        sim.set_steps_per_submit(res.scenario.steps_per_submit);
        (sim, 0)
    } else {
        (Simulation::new(gpu, &res.particles, &res.walls, res.config.clone())?, 0)
    })
}

/// The history an interrupted run left in `out` (its unfinished file, or its last), and where.
fn read_old_history(out: &OutDir) -> Result<(String, std::path::PathBuf)> {
    let old = [".history.csv.tmp", "history.csv"]
        .iter()
        .map(|f| out.path.join(f))
        .find(|p| p.exists())
        .ok_or_else(|| crate::Error::corrupt(out.path.display().to_string(), "no history.csv to continue"))?;
    Ok((std::fs::read_to_string(&old).map_err(|e| crate::Error::io(&old, e))?, old))
}

/// The rows of an interrupted run's history `text` (read from `old`) up to the checkpoint's
/// step, into the new history; refused when its columns are not `header`.
fn copy_rows(hist: &mut crate::output::AtomicFile, text: &str, old: &std::path::Path, header: &str, upto: u64) -> Result<()> {
    let mut lines = text.lines();
    if lines.next() != Some(header) {
        return Err(crate::Error::corrupt(
            old.display().to_string(),
            "its columns are not this scenario's",
        ));
    }
    for l in lines {
        match l.split(',').next().and_then(|v| v.parse::<u64>().ok()) {
            Some(step) if step <= upto => hist.line(l)?,
            _ => break,
        }
    }
    Ok(())
}

/// A fixed step beyond twice the critical one is past the stability limit of the stiffest
/// particle's springs: the run stops before it blows up.
fn check_time_step(res: &Resolved, sim: &Simulation) -> Result<()> {
    if let (crate::model::TimeStep::Fixed(dt), crit) = (res.config.time_step, sim.critical_dt()) {
        if crit > 0.0 && dt > 2.0 * crit {
            return Err(crate::Error::input(
                "time_step.fixed",
                format!("{dt:e} s is more than twice the critical time step {crit:.3e} s of this packing (SPEC §7): use {{\"auto\": ..}} or at most {crit:.3e} s"),
            ));
        }
    }
    Ok(())
}

/// e9 of three components (the history's and particles.csv's vectors).
fn e9(v: DVec3) -> [String; 3] {
    [format!("{:.9e}", v.x), format!("{:.9e}", v.y), format!("{:.9e}", v.z)]
}

/// The columns of a run's history.csv, each with what it reads.
/// `t0` is the simulated time the run began at (a specimen's generation took the time before),
/// `gone` the bonds removed with their particles before it.
fn history_columns<'a>(res: &'a Resolved, sim: &Simulation, servo: bool, (t0, gone): (f64, usize)) -> History<'a> {
    let sc = &res.scenario;
    let mut h = History::default();
    h.column(["step", "time", "kinetic_energy", "strain_energy"], move |r| {
        let (ke, se) = crate::engine::energy_of(&r.particles, &r.forces);
        Ok(vec![
            r.step.to_string(),
            format!("{:.9e}", r.sim.time()? - t0),
            format!("{ke:.9e}"),
            format!("{:.9e}", se + r.sim.bond_energy()?),
        ])
    });
    if sim.n_bonds() > 0 || sim.config().material.crushing.is_some() {
        h.column(["bonds_intact", "broken_tension", "broken_shear", "crushed"], move |r| {
            let (t, sh, c) = damage(r.sim);
            Ok(vec![
                (r.sim.n_bonds() - gone - t - sh).to_string(),
                t.to_string(),
                sh.to_string(),
                c.to_string(),
            ])
        });
    }
    for w in 0..sim.n_walls() {
        h.prefixed(
            &format!("wall{w}"),
            &["x", "y", "z", "radius", "fx", "fy", "fz", "stiffness"],
            move |r| {
                let wall = r.sim.walls()?[w];
                let mut v = e9(wall.point).to_vec();
                v.push(format!("{:.9e}", wall.radius));
                v.extend(e9(wall.force));
                v.push(format!("{:.9e}", wall.stiffness));
                Ok(v)
            },
        );
    }
    for g in &sc.output.group_forces {
        let gi = res.group_names.iter().position(|n| n == g).unwrap_or(0) as u32;
        let group_of: Vec<u32> = res.particles.iter().map(|p| p.group).collect();
        h.prefixed(&format!("group_{g}"), &["fx", "fy", "fz"], move |r| {
            let total: DVec3 = r
                .forces
                .iter()
                .zip(&group_of)
                .filter(|(_, g)| **g == gi)
                .map(|(f, _)| f.force)
                .sum();
            Ok(e9(total).to_vec())
        });
    }
    for &t in &sc.output.track {
        h.prefixed(&format!("p{t}"), &["x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"], move |r| {
            let p = &r.particles[t];
            Ok([e9(p.pos), e9(p.vel), e9(p.spin)].concat())
        });
    }
    for (name, region) in &res.regions {
        let cols = [
            "particles",
            "porosity",
            "coordination",
            "mech_coordination",
            "sxx",
            "syy",
            "szz",
            "sxy",
            "syz",
            "szx",
            "unbalanced",
        ];
        h.prefixed(name, &cols, move |r| {
            let (grains, pairs) = r.contacts()?;
            let resultants: Vec<DVec3> = r.forces.iter().map(|f| f.force).collect();
            let m = crate::measure::measure_region(region, grains, pairs, &resultants);
            let s = m.stress;
            let mut v = vec![
                m.particles.to_string(),
                format!("{:.6}", m.porosity),
                format!("{:.4}", m.coordination),
                format!("{:.4}", m.mechanical_coordination),
            ];
            for x in [
                s.x_axis.x,
                s.y_axis.y,
                s.z_axis.z,
                s.y_axis.x,
                s.z_axis.y,
                s.x_axis.z,
                m.unbalanced_ratio,
            ] {
                v.push(format!("{x:.6e}"));
            }
            Ok(v)
        });
    }
    if servo {
        h.column(["servo_s1", "servo_s2", "servo_s3"], |r| {
            Ok(match r.servo {
                Some(s) => s.iter().map(|x| format!("{x:.6e}")).collect(),
                None => vec![String::new(); 3],
            })
        });
    }
    h
}

/// summary.json of a run that stopped with an error: the error, where it stopped, the inputs.
fn write_failed(
    out: &OutDir,
    e: &crate::Error,
    sim: &Simulation,
    history_to: u64,
    sc: &crate::scenario::Scenario,
    mat: &crate::model::Material,
    (start_step, origin_step): (u64, u64),
) -> Result<()> {
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "status": "failed",
        "error": e.to_string(),
        "steps_done": sim.steps_done() - origin_step,
        "history_rows_to_step": history_to,
        "inputs": sc,
        "material": mat,
        "resumed_from_step": start_step,
    });
    out.write("summary.json", summary_text(&doc)?.as_bytes())
}

/// The final state: particles.csv (unless the scenario says not), and with bonds or crushing
/// events.csv (every break and crush in step order) and bonds.csv.
fn write_final_state(out: &OutDir, sim: &Simulation, res: &Resolved) -> Result<()> {
    let sc = &res.scenario;
    let mat = &sim.config().material;
    if sc.output.particles {
        let ps = sim.particles()?;
        let mut f = out.create("particles.csv")?;
        f.line("id,x,y,z,radius,vx,vy,vz,wx,wy,wz,group,crushed,stiffness_factor")?;
        // removed particles (floaters, cut-outs) are not part of the specimen: left out, as in
        // the summary's count; ids stay the particles' indices, as bonds and events name them
        for (i, p) in ps.iter().enumerate().filter(|(_, p)| !p.removed) {
            f.line(&format!(
                "{i},{},{:.9e},{},{},{},{},{}",
                f3(p.pos),
                p.radius,
                f3(p.vel),
                f3(p.spin),
                res.group_names[p.group as usize],
                p.crushed as u8,
                p.stiffness_factor
            ))?;
        }
        f.finish()?;
    }
    if sim.n_bonds() > 0 || mat.crushing.is_some() {
        // every bond break and crushing, in step order (SPEC §12's damage)
        let mut f = out.create("events.csv")?;
        f.line("step,time,kind,id,i,j,x,y,z,stress,other")?;
        for e in sim.events() {
            let kind = match e.kind {
                crate::engine::EventKind::Tension => "tension",
                crate::engine::EventKind::Shear => "shear",
                crate::engine::EventKind::Crush => "crush",
            };
            f.line(&format!(
                "{},{:.9e},{kind},{},{},{},{},{:.6e},{:.6e}",
                e.step,
                e.time,
                e.id,
                e.particles.0,
                e.particles.1,
                f3(e.pos),
                e.stress,
                e.other
            ))?;
        }
        f.finish()?;
        if sim.n_bonds() > 0 {
            let mut f = out.create("bonds.csv")?;
            f.line("bond,i,j,state,radius,normal_force,sx,sy,sz,twisting_moment,mx,my,mz,broke_at")?;
            // a bond that went with a removed particle is left out with it
            for (k, b) in sim.bonds()?.iter().enumerate().filter(|(_, b)| b.state != BOND_REMOVED) {
                let state = ["intact", "tension", "shear"][b.state.min(2) as usize];
                f.line(&format!(
                    "{k},{},{},{state},{:.6e},{:.6e},{},{:.6e},{},{}",
                    b.i,
                    b.j,
                    b.radius,
                    b.normal_force,
                    f3(b.shear_force),
                    b.twisting_moment,
                    f3(b.bending_moment),
                    if b.state == 0 { String::new() } else { b.broke_at.to_string() }
                ))?;
            }
            f.finish()?;
        }
    }
    Ok(())
}
