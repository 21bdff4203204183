//! Runs a resolved scenario on the engine and writes its results (summary.json, history.csv,
//! particles.csv) into an output folder.

use crate::engine::layout::WALL_BIT;
use crate::error::Result;
use crate::gpu::Gpu;
use crate::output::{OutDir, Progress};
use crate::scenario::Resolved;
use crate::Simulation;
use glam::DVec3;
use std::path::Path;
use std::time::Instant;

pub struct RunOptions<'a> {
    pub out: &'a Path,
    pub force: bool,
    pub adapter: Option<&'a str>,
    pub quiet: bool,
    /// Continue from this checkpoint (written by an earlier run of the same scenario).
    pub resume: Option<&'a Path>,
}

/// FNV-1a of a file's bytes: ties a checkpoint to the scenario text that wrote it.
fn file_hash(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    Ok(format!("{h:016x}"))
}

/// Ties a checkpoint's info to the scenario writing it (its path, and the hash `load_checkpoint`
/// checks).
fn tag(info: &mut serde_json::Value, scenario: &Path, hash: &str) {
    info["scenario"] = scenario.display().to_string().into();
    info["scenario_hash"] = hash.into();
}

/// A checkpoint to resume `scenario` (whose text hashes to `hash`) from: a run's, or with
/// `generation` a generation's.
fn load_checkpoint(p: &Path, scenario: &Path, hash: &str, generation: bool) -> Result<crate::state::State> {
    let st = crate::state::State::load(p)?;
    if st.header.kind != "checkpoint" {
        return Err(crate::Error::Invalid(format!(
            "{}: a {} file, not a checkpoint",
            p.display(),
            st.header.kind
        )));
    }
    if st.header.info.get("generation").is_some() != generation {
        let (is, not) = if generation { ("run", "generation") } else { ("generation", "run") };
        return Err(crate::Error::Invalid(format!(
            "{}: a {is}'s checkpoint, not a {not}'s checkpoint",
            p.display()
        )));
    }
    if st.header.info["scenario_hash"].as_str() != Some(hash) {
        return Err(crate::Error::Invalid(format!(
            "{}: written by another scenario, or {} changed since",
            p.display(),
            scenario.display()
        )));
    }
    Ok(st)
}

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
    pub particles: usize,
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
    pub strain_energy_final_j: f64,
    pub bonds_installed: usize,
    pub bonds_broken_tension: usize,
    pub bonds_broken_shear: usize,
    pub particles_crushed: usize,
}

/// Counts of the log so far: (broken in tension, broken in shear, crushed).
fn damage(sim: &Simulation) -> (usize, usize, usize) {
    use crate::engine::EventKind;
    let ev = sim.events();
    let count = |k: EventKind| ev.iter().filter(|e| e.kind == k).count();
    (count(EventKind::Tension), count(EventKind::Shear), count(EventKind::Crush))
}

fn f3(v: DVec3) -> String {
    format!("{:.9e},{:.9e},{:.9e}", v.x, v.y, v.z)
}

/// Runs `res` and writes its outputs; returns the summary.
pub fn run(res: &Resolved, opt: &RunOptions) -> Result<RunSummary> {
    // a checkpoint is read before anything in the output folder changes
    let scenario_hash = file_hash(&res.file)?;
    let resume = opt
        .resume
        .map(|p| load_checkpoint(p, &res.file, &scenario_hash, false))
        .transpose()?;
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let gpu = Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let sc = &res.scenario;
    let mut start_step = 0u64;
    let mut sim = if let Some(st) = &resume {
        start_step = st.header.info["done"].as_u64().unwrap_or(0);
        Simulation::restore(gpu, st)?
    } else if let Some(st) = &res.specimen {
        let mut sim = Simulation::restore(gpu, st)?;
        sim.set_steps_per_submit(sc.steps_per_submit);
        sim
    } else {
        Simulation::new(gpu, &res.particles, &res.walls, res.config.clone())?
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

    let groups_tracked: Vec<(String, u32)> = sc
        .output
        .group_forces
        .iter()
        .map(|g| (g.clone(), res.group_names.iter().position(|n| n == g).unwrap_or(0) as u32))
        .collect();
    let group_of: Vec<u32> = res.particles.iter().map(|p| p.group).collect();
    // the history an interrupted run left (read before the new one is opened)
    let old_history = match &resume {
        None => None,
        Some(_) => {
            let old = [".history.csv.tmp", "history.csv"]
                .iter()
                .map(|f| out.path.join(f))
                .find(|p| p.exists())
                .ok_or_else(|| crate::Error::Invalid(format!("{}: no history.csv to continue", out.path.display())))?;
            Some((std::fs::read_to_string(&old).map_err(|e| crate::Error::io(&old, e))?, old))
        }
    };
    let mut hist = out.create("history.csv")?;
    let mut header = vec!["step".to_string(), "time".into(), "kinetic_energy".into(), "strain_energy".into()];
    if sim.n_bonds() > 0 || mat.crushing.is_some() {
        for c in ["bonds_intact", "broken_tension", "broken_shear", "crushed"] {
            header.push(c.into());
        }
    }
    for w in 0..sim.n_walls() {
        for c in ["x", "y", "z", "radius", "fx", "fy", "fz", "stiffness"] {
            header.push(format!("wall{w}_{c}"));
        }
    }
    for (g, _) in &groups_tracked {
        for c in ["fx", "fy", "fz"] {
            header.push(format!("group_{g}_{c}"));
        }
    }
    for &t in &sc.output.track {
        for c in ["x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"] {
            header.push(format!("p{t}_{c}"));
        }
    }
    for (name, _) in &res.regions {
        for c in [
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
        ] {
            header.push(format!("{name}_{c}"));
        }
    }
    if servo.is_some() {
        for c in ["servo_s1", "servo_s2", "servo_s3"] {
            header.push(c.into());
        }
    }
    let header_line = header.join(",");
    hist.line(&header_line)?;
    if let Some((text, old)) = &old_history {
        // the rows up to the checkpoint
        let mut lines = text.lines();
        if lines.next() != Some(header_line.as_str()) {
            return Err(crate::Error::Invalid(format!(
                "{}: its columns are not this scenario's",
                old.display()
            )));
        }
        for l in lines {
            match l.split(',').next().and_then(|v| v.parse::<u64>().ok()) {
                Some(step) if step <= start_step => hist.line(l)?,
                _ => break,
            }
        }
    }
    let write_row = |hist: &mut crate::output::AtomicFile, sim: &Simulation, step: u64, servo_reading: Option<[f64; 3]>| -> Result<()> {
        let ps = sim.particles()?;
        let fs = sim.forces()?;
        let (ke, se) = crate::engine::energy_of(&ps, &fs);
        let mut row = format!("{step},{:.9e},{ke:.9e},{:.9e}", sim.time()?, se + sim.bond_energy()?);
        if sim.n_bonds() > 0 || mat.crushing.is_some() {
            let (t, sh, c) = damage(sim);
            row += &format!(",{},{t},{sh},{c}", sim.n_bonds() - t - sh);
        }
        for w in sim.walls()? {
            row += &format!(",{},{:.9e},{},{:.9e}", f3(w.point), w.radius, f3(w.force), w.stiffness);
        }
        for (_, gi) in &groups_tracked {
            let total: DVec3 = fs.iter().zip(&group_of).filter(|(_, g)| *g == gi).map(|(f, _)| f.force).sum();
            row += &format!(",{}", f3(total));
        }
        for &t in &sc.output.track {
            row += &format!(",{},{},{}", f3(ps[t].pos), f3(ps[t].vel), f3(ps[t].spin));
        }
        if !res.regions.is_empty() {
            let grains = crate::measure::grains(sim)?;
            let pairs = crate::measure::pair_contacts(sim)?;
            let resultants: Vec<DVec3> = fs.iter().map(|f| f.force).collect();
            for (_, region) in &res.regions {
                let m = crate::measure::measure_region(region, &grains, &pairs, &resultants);
                let s = m.stress;
                row += &format!(
                    ",{},{:.6},{:.4},{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                    m.particles,
                    m.porosity,
                    m.coordination,
                    m.mechanical_coordination,
                    s.x_axis.x,
                    s.y_axis.y,
                    s.z_axis.z,
                    s.y_axis.x,
                    s.z_axis.y,
                    s.x_axis.z,
                    m.unbalanced_ratio
                );
            }
        }
        if let Some(r) = servo_reading {
            row += &format!(",{:.6e},{:.6e},{:.6e}", r[0], r[1], r[2]);
        } else if servo.is_some() {
            row += ",,,";
        }
        hist.line(&row)
    };
    if resume.is_none() {
        write_row(&mut hist, &sim, 0, None)?;
    }

    let mut progress = Progress::new(if sc.name.is_empty() { "run" } else { &sc.name }, sc.steps, opt.quiet);
    let start = Instant::now();
    let mut last_checkpoint = start;
    let mut done = start_step;
    while done < sc.steps {
        let k = (sc.steps - done).min(sc.output.history_every);
        let reading = match &servo {
            Some(s) => Some(s.run(&mut sim, k)?),
            None => {
                sim.step(k)?;
                None
            }
        };
        done += k;
        write_row(&mut hist, &sim, done, reading)?;
        hist.flush()?;
        let by_steps = sc.checkpoint_every.is_some_and(|every| done % every == 0);
        let by_time = sc
            .checkpoint_minutes
            .is_some_and(|m| m > 0.0 && last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m);
        if (by_steps || by_time) && done < sc.steps {
            last_checkpoint = Instant::now();
            let mut info = serde_json::json!({ "done": done });
            tag(&mut info, &res.file, &scenario_hash);
            sim.snapshot("checkpoint", info)?.save(&out.path.join("checkpoint.spall"))?;
        }
        progress.update(done);
    }
    let wall = start.elapsed().as_secs_f64();
    hist.finish()?;

    let ctrl = sim.ctrl()?;
    let contacts = sim.contacts()?;
    let (ke, se) = sim.energy()?;
    if sc.output.particles {
        let ps = sim.particles()?;
        let mut f = out.create("particles.csv")?;
        f.line("id,x,y,z,radius,vx,vy,vz,wx,wy,wz,group,crushed,stiffness_factor")?;
        for (i, p) in ps.iter().enumerate() {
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
            for (k, b) in sim.bonds()?.iter().enumerate() {
                let state = ["intact", "tension", "shear", "removed"][b.state.min(3) as usize];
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
    let (broken_t, broken_s, crushed) = damage(&sim);
    let n = sim.n_particles();
    let summary = RunSummary {
        scenario: res.file.display().to_string(),
        adapter,
        particles: n,
        walls: sim.n_walls(),
        steps: sim.steps_done(),
        simulated_time_s: sim.time()?,
        time_step_initial_s: dt0,
        time_step_final_s: ctrl.dt_prev as f64,
        critical_time_step_s: ctrl.dt_crit as f64,
        wall_clock_s: wall,
        steps_per_s: (sc.steps - start_step) as f64 / wall,
        particle_updates_per_s: n as f64 * (sc.steps - start_step) as f64 / wall,
        contacts_final: contacts.iter().filter(|c| c.j & WALL_BIT == 0).count(),
        neighbour_rebuilds: ctrl.rebuilds,
        list_overflows_recovered: sim.overflows_recovered,
        gpu_bytes: sim.gpu_bytes(),
        gpu_bytes_per_particle: sim.gpu_bytes() as f64 / n as f64,
        kinetic_energy_final_j: ke,
        strain_energy_final_j: se,
        bonds_installed: sim.n_bonds(),
        bonds_broken_tension: broken_t,
        bonds_broken_shear: broken_s,
        particles_crushed: crushed,
    };
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "inputs": sc,
        "material": mat,
        "resumed_from_step": start_step,
        "results": summary,
    });
    out.write("summary.json", serde_json::to_string_pretty(&doc).unwrap_or_default().as_bytes())?;
    Ok(summary)
}

/// Runs a `generate` scenario: makes the specimen and writes specimen.spall (the state file
/// later scenarios load with `"particles": { "specimen": ... }`), summary.json with the
/// generation report, particles.csv and bonds.csv.
pub fn run_generate(
    job: &(crate::scenario::GenerateScenario, crate::generate::GenerateSpec, std::path::PathBuf),
    opt: &RunOptions,
) -> Result<crate::generate::GenerateReport> {
    let (sc, spec, file) = job;
    let scenario_hash = file_hash(file)?;
    // a checkpoint is read before anything in the output folder changes
    let resume = opt.resume.map(|p| load_checkpoint(p, file, &scenario_hash, true)).transpose()?;
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let gpu = Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let name = if sc.name.is_empty() {
        "generate".to_string()
    } else {
        sc.name.clone()
    };
    let mut progress = Progress::new(&name, spec.max_steps, opt.quiet);
    let mut phase = String::new();
    let quiet = opt.quiet;
    let mut report_phase = |p: &str, steps: u64| {
        if p != phase && !quiet {
            eprintln!("{name}: {p} (from step {steps})");
            phase = p.to_string();
        }
        progress.update(steps.min(spec.max_steps));
    };
    // checkpoints: every 10 minutes unless the scenario says otherwise
    let minutes = match (sc.checkpoint_every, sc.checkpoint_minutes) {
        (None, None) => Some(10.0),
        (_, m) => m.filter(|m| *m > 0.0),
    };
    let ck_path = out.path.join("checkpoint.spall");
    let mut write = |mut st: crate::state::State| -> Result<()> {
        tag(&mut st.header.info, file, &scenario_hash);
        st.save(&ck_path)
    };
    let checkpoints = (sc.checkpoint_every.is_some() || minutes.is_some()).then(|| crate::generate::Checkpoints {
        every_steps: sc.checkpoint_every,
        every_seconds: minutes.map(|m| 60.0 * m),
        write: &mut write,
    });
    let (sim, report) = crate::generate::generate_from(&gpu, spec, &mut report_phase, checkpoints, resume.as_ref())?;
    let info = serde_json::json!({ "scenario": file.display().to_string(), "generation": report, "inputs": sc });
    sim.snapshot("specimen", info)?.save(&out.path.join("specimen.spall"))?;
    let ps = sim.particles()?;
    let mut f = out.create("particles.csv")?;
    f.line("id,x,y,z,radius")?;
    for (i, p) in ps.iter().enumerate() {
        f.line(&format!("{i},{},{:.9e}", f3(p.pos), p.radius))?;
    }
    f.finish()?;
    let mut f = out.create("bonds.csv")?;
    f.line("bond,i,j,radius")?;
    for (k, b) in sim.bonds()?.iter().enumerate() {
        f.line(&format!("{k},{},{},{:.6e}", b.i, b.j, b.radius))?;
    }
    f.finish()?;
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "inputs": sc,
        "material": spec.material,
        "adapter": adapter,
        "specimen": out.path.join("specimen.spall").display().to_string(),
        "results": report,
    });
    out.write("summary.json", serde_json::to_string_pretty(&doc).unwrap_or_default().as_bytes())?;
    Ok(report)
}
