//! The spall command line: run a scenario, benchmark, list adapters.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "spall", version, about = "GPU discrete element method for rock (WGSL through wgpu)")]
struct Cli {
    /// Use the adapter whose name contains this text (default: $SPALL_ADAPTER, else the fastest)
    #[arg(long, global = true)]
    adapter: Option<String>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario file and write summary.json, history.csv and particles.csv into --out
    Run(RunArgs),
    /// Throughput benchmark: a dense packing compressed between six walls
    Bench(BenchArgs),
    /// List every adapter with its backend, type, and the features and limits spall needs
    Adapters(AdaptersArgs),
    /// Run a sweep: a base scenario and variations of its fields, a folder per point, one table
    Sweep(SweepArgs),
    /// Calibrate micro-parameters to target macro-properties (triaxial runs on one specimen)
    Calibrate(CalibrateArgs),
    /// Analyse the breakout of a drilling run folder (at its end, or at --state, e.g. a checkpoint)
    Analyze(AnalyzeArgs),
    /// Validate scenario files without running them
    Check(CheckArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    scenario: PathBuf,
    /// Output folder (default: out/<the scenario file's name without .json>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite earlier results in the output folder
    #[arg(long)]
    force: bool,
    /// No progress output
    #[arg(long)]
    quiet: bool,
    /// Continue from a checkpoint the same scenario wrote (OUT/checkpoint.spall)
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Start even when particles overlap by more than a quarter of a radius
    #[arg(long)]
    allow_overlap: bool,
    /// Replace the scenario's own seed (a generation or a run scenario): another packing of the
    /// same specimen; the summary records the seed used
    #[arg(long)]
    seed: Option<u64>,
}

#[derive(clap::Args)]
struct BenchArgs {
    #[arg(long, default_value_t = 20_000)]
    particles: usize,
    #[arg(long, default_value_t = 500)]
    steps: u64,
    /// Use this packing (CSV x,y,z,radius) instead of a generated one
    #[arg(long)]
    packing: Option<PathBuf>,
    #[arg(long, default_value_t = 200)]
    steps_per_submit: u32,
    /// Print one JSON object instead of text
    #[arg(long)]
    json: bool,
    /// Also time each kernel stage alone
    #[arg(long)]
    profile: bool,
    /// Bond this fraction of the contacts (Castlegate parallel bonds) after the warm-up
    #[arg(long, default_value_t = 0.0)]
    bonded_fraction: f64,
    /// Contact modulus E_c [Pa] (default: 7 GPa; on a packing, the modulus whose linear forces
    /// on its overlaps sum to the peers' Hertz forces, so that it keeps its contacts)
    #[arg(long)]
    contact_modulus: Option<f64>,
    /// Then run this CPU code on the same packing and steps, and print the ratio
    #[arg(long, value_enum, requires = "packing")]
    compare: Option<spall::bench::Peer>,
    /// The folder of the peers' scripts and packings
    #[arg(long, default_value = "../shared/peers")]
    peers: PathBuf,
}

#[derive(clap::Args)]
struct AdaptersArgs {
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// The sweep file (omit with --gather)
    sweep: Option<PathBuf>,
    /// Output folder (default: out/<the sweep file's name without .json>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Points run at a time (child processes)
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Write the points and a Slurm job-array script into this folder instead of running
    #[arg(long)]
    emit_slurm: Option<PathBuf>,
    /// Only gather the table of the points already run under this folder
    #[arg(long)]
    gather: Option<PathBuf>,
    /// Overwrite an earlier sweep's table and points
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct CalibrateArgs {
    calibration: PathBuf,
    /// Output folder (default: out/<the calibration file's name without .json>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Runs of a round at a time (child processes)
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Overwrite an earlier calibration there
    #[arg(long)]
    force: bool,
    /// Continue an interrupted calibration in --out, reusing the runs it finished
    #[arg(long)]
    resume: bool,
    /// Write the next round's runs and a Slurm job array into this folder instead of running
    /// them; the array's last step resumes the calibration
    #[arg(long)]
    emit_slurm: Option<PathBuf>,
    /// No progress output
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct AnalyzeArgs {
    dir: PathBuf,
    /// The state to analyse (default DIR/final.spall)
    #[arg(long)]
    state: Option<PathBuf>,
    /// Where the analysis goes (default DIR/analysis)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an earlier analysis there
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct CheckArgs {
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Accept particles that start overlapping by more than a quarter of a radius (as `run`)
    #[arg(long)]
    allow_overlap: bool,
}

fn main() -> ExitCode {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // Mesa warns on every start without it
        let d = std::env::temp_dir().join("spall-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    let cli = Cli::parse();
    match real_main(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn real_main(cli: Cli) -> spall::Result<()> {
    match cli.cmd {
        Cmd::Run(a) => cmd_run(a, cli.adapter),
        Cmd::Bench(a) => cmd_bench(a, cli.adapter),
        Cmd::Adapters(a) => cmd_adapters(a),
        Cmd::Sweep(a) => cmd_sweep(a, cli.adapter),
        Cmd::Calibrate(a) => cmd_calibrate(a, cli.adapter),
        Cmd::Analyze(a) => cmd_analyze(a, cli.adapter),
        Cmd::Check(a) => cmd_check(a),
    }
}

/// `spall run`: a scenario of any kind, run and reported in a line.
fn cmd_run(
    RunArgs {
        scenario,
        out,
        force,
        quiet,
        resume,
        allow_overlap,
        seed,
    }: RunArgs,
    adapter: Option<String>,
) -> spall::Result<()> {
    let job = match seed {
        None => spall::scenario::load_job(&scenario)?,
        Some(seed) => spall::scenario::load_job_with_seed(&scenario, seed)?,
    };
    if let (Some(s), Some(_), spall::scenario::Job::Run(_)) = (seed, &resume, &job) {
        // a generation's checkpoint records its seed and refuses another; a run's does not
        return Err(spall::Error::input(
            "--seed",
            format!(
                "{s} with --resume: a run resumed from its checkpoint goes on with the particles it started with; resume it without --seed"
            ),
        ));
    }
    let out =
        out.unwrap_or_else(|| PathBuf::from("out").join(scenario.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "run".into())));
    let opt = spall::runner::RunOptions {
        out: &out,
        force,
        adapter: adapter.as_deref(),
        quiet,
        resume: resume.as_deref(),
        allow_overlap,
    };
    let res = match job {
        spall::scenario::Job::Run(res) => res,
        spall::scenario::Job::Generate(g) => return report_generate(&scenario, &out, &spall::runner::run_generate(&g, &opt)?),
        spall::scenario::Job::Wellbore(w) => return report_wellbore(&scenario, &out, &spall::runner::run_wellbore(&w, &opt)?),
        spall::scenario::Job::Triaxial(t) => return report_triaxial(&scenario, &out, &spall::runner::run_triaxial(&t, &opt)?),
        spall::scenario::Job::HollowDisk(h) => return report_hollow_disk(&scenario, &out, &spall::runner::run_hollow_disk(&h, &opt)?),
        spall::scenario::Job::Twc(t) => return report_twc(&scenario, &out, &spall::runner::run_twc(&t, &opt)?),
        spall::scenario::Job::Drilling(d) => return report_drilling(&scenario, &out, &spall::runner::run_drilling(&d, &opt)?),
    };
    let s = spall::runner::run(&res, &opt)?;
    println!(
        "{}: {} particles, {} steps in {:.2} s on {} ({:.3e} particle-updates/s); results in {}",
        scenario.display(),
        s.particles,
        s.steps,
        s.wall_clock_s,
        s.adapter,
        s.particle_updates_per_s,
        out.display()
    );
    Ok(())
}

/// `spall bench`: throughput on a synthetic or given packing, beside a peer CPU code on request.
fn cmd_bench(
    BenchArgs {
        particles,
        steps,
        packing,
        steps_per_submit,
        json,
        profile,
        bonded_fraction,
        contact_modulus,
        compare,
        peers,
    }: BenchArgs,
    adapter: Option<String>,
) -> spall::Result<()> {
    if !(0.0..=1.0).contains(&bonded_fraction) {
        return Err(spall::Error::Usage(format!(
            "--bonded-fraction must be in [0, 1] (got {bonded_fraction})"
        )));
    }
    if let Some(e) = contact_modulus {
        if !(e.is_finite() && (1e3..=1e13).contains(&e)) {
            return Err(spall::Error::Usage(format!(
                "--contact-modulus must be in [1e3, 1e13] Pa (got {e})"
            )));
        }
    }
    let r = spall::bench::run(&spall::bench::BenchOptions {
        particles,
        steps,
        packing: packing.clone(),
        adapter,
        steps_per_submit,
        profile,
        bonded_fraction,
        contact_modulus,
        ..Default::default()
    })?;
    let peer_runs = match (compare, &packing) {
        (Some(peer), Some(p)) => spall::bench::run_peer(peer, &peers, p, steps)?,
        _ => Vec::new(),
    };
    let n = r.particles.max(1) as f64;
    if json {
        let mut v = serde_json::to_value(&r).unwrap_or_default();
        if !peer_runs.is_empty() {
            v["peers"] = serde_json::Value::Array(peer_runs.clone());
        }
        println!("{}", serde_json::to_string(&v).unwrap_or_default());
    } else {
        println!("adapter            {}", r.adapter);
        println!("packing            {} ({:.1} s)", r.packing, r.packing_seconds);
        println!("particles          {}", r.particles);
        println!("contact modulus    {:.4e} Pa ({})", r.contact_modulus, r.contact_modulus_from);
        println!(
            "contacts           {} at start, {} at end ({:.2} -> {:.2} per particle)",
            r.contacts_start,
            r.contacts_end,
            2.0 * r.contacts_start as f64 / n,
            2.0 * r.contacts_end as f64 / n
        );
        println!(
            "list entries       {:.2} per particle at start, {:.2} at end (both ends of a pair, and walls)",
            r.entries_start as f64 / n,
            r.entries_end as f64 / n
        );
        if r.bonds > 0 {
            println!(
                "bonds              {} ({:.2} per particle; {} broke during the run)",
                r.bonds,
                2.0 * r.bonds as f64 / n,
                r.bonds_broken
            );
        }
        println!(
            "steps              {} (dt {:.4e} s, {} neighbour rebuilds)",
            r.steps, r.time_step_s, r.neighbour_rebuilds
        );
        println!("seconds            {:.3}", r.seconds);
        println!("particle-updates/s {:.3e}", r.particle_updates_per_s);
        println!(
            "GPU memory         {:.1} MiB ({:.0} B/particle)",
            r.gpu_bytes as f64 / 1048576.0,
            r.gpu_bytes_per_particle
        );
        for (s, t) in &r.stage_seconds {
            println!("  {s:<16} {:.3} ms per dispatch", t * 1e3);
        }
        for p in &peer_runs {
            let num = |keys: &[&str]| keys.iter().find_map(|k| p.get(*k).and_then(|x| x.as_f64()));
            let show = |keys: &[&str]| num(keys).map_or("-".to_string(), |v| format!("{v:.0}"));
            let ups = num(&["particle_updates_per_s"]).unwrap_or(f64::NAN);
            let ranks = num(&["mpi_ranks", "workers"]).unwrap_or(1.0);
            println!(
                "peer               {} {}, {ranks} {}: {ups:.3e} particle-updates/s, contacts {} -> {}, bonds {}; spall/peer {:.2}",
                p.get("peer").and_then(|x| x.as_str()).unwrap_or("peer"),
                p.get("version").and_then(|x| x.as_str()).unwrap_or(""),
                if p.get("mpi_ranks").is_some() { "MPI ranks" } else { "workers" },
                show(&["contacts_start"]),
                show(&["contacts_end"]),
                show(&["bonds", "bonds_created"]),
                r.particle_updates_per_s / ups
            );
        }
    }
    Ok(())
}

/// `spall adapters`: what wgpu finds, with the limits spall needs.
fn cmd_adapters(AdaptersArgs { json }: AdaptersArgs) -> spall::Result<()> {
    let list = spall::gpu::list_adapters();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&list).map_err(|e| spall::Error::Usage(e.to_string()))?
        );
    } else if list.is_empty() {
        println!("no adapters found (install mesa-vulkan-drivers for the software adapter lavapipe)");
    } else {
        if let Ok(n) = spall::gpu::storage_buffers_needed() {
            let wide = spall::engine::kernels::storage_buffers_needed(spall::gpu::LoadWidth::W64).unwrap_or(n);
            println!("spall's busiest kernel binds {n} storage buffers ({wide} with 64-bit loads)");
        }
        for a in list {
            println!(
                "{} [{} {}] driver: {}\n  storage buffers/stage {}, storage binding {} MiB, buffer {} MiB, workgroups/dim {}, f64 {}, f32 atomics {}, timestamps {}, int64 {} ({}-bit loads){}",
                a.name,
                a.backend,
                a.device_type,
                a.driver,
                a.max_storage_buffers_per_stage,
                a.max_storage_binding_bytes >> 20,
                a.max_buffer_bytes >> 20,
                a.max_workgroups_per_dimension,
                a.shader_f64,
                a.float32_atomics,
                a.timestamp_query,
                a.shader_int64,
                a.loads,
                if a.usable { "" } else { "  (too few storage buffers: unusable)" }
            );
        }
    }
    Ok(())
}

/// `spall sweep`: plan the points, run them (or write Slurm files), gather the table.
fn cmd_sweep(
    SweepArgs {
        sweep,
        out,
        jobs,
        emit_slurm,
        gather,
        force,
    }: SweepArgs,
    adapter: Option<String>,
) -> spall::Result<()> {
    if let Some(dir) = gather {
        let n = spall::sweep::gather(&dir, &[])?;
        println!("{n} points gathered into {}", dir.join("table.csv").display());
        return Ok(());
    }
    let sweep = sweep.ok_or_else(|| spall::Error::input("sweep", "give a sweep file (or --gather FOLDER)"))?;
    let out =
        out.unwrap_or_else(|| PathBuf::from("out").join(sweep.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "sweep".into())));
    let plan = spall::sweep::plan(&sweep, &out, force)?;
    spall::sweep::write_fields(&plan)?;
    let exe = std::env::current_exe().map_err(|e| spall::Error::io("spall", e))?;
    if let Some(dir) = emit_slurm {
        spall::sweep::emit_slurm(&plan, &exe, &dir)?;
        println!(
            "{} points written under {}; submit with {}",
            plan.points.len(),
            out.display(),
            dir.join("submit.sh").display()
        );
        return Ok(());
    }
    let mut extra = Vec::new();
    if let Some(a) = &adapter {
        extra.extend(["--adapter".to_string(), a.clone()]);
    }
    let failed = spall::sweep::run(&plan, &exe, jobs, &extra)?;
    let n = spall::sweep::gather(&out, &plan.fields)?;
    println!("{n} points; table in {} and table.md", out.join("table.csv").display());
    if !failed.is_empty() {
        return Err(spall::Error::input(
            "sweep",
            format!(
                "{} of {} points failed: {}",
                failed.len(),
                n,
                failed.iter().map(|f| f.0.as_str()).collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    Ok(())
}

/// `spall calibrate`: micro-parameters to target macro-properties.
fn cmd_calibrate(
    CalibrateArgs {
        calibration,
        out,
        jobs,
        force,
        resume,
        emit_slurm,
        quiet,
    }: CalibrateArgs,
    adapter: Option<String>,
) -> spall::Result<()> {
    let cal = spall::calibrate::load(&calibration)?;
    let out = out.unwrap_or_else(|| {
        PathBuf::from("out").join(
            calibration
                .file_stem()
                .map(|s| s.to_os_string())
                .unwrap_or_else(|| "calibration".into()),
        )
    });
    let opt = spall::calibrate::CalibrateOptions {
        out: &out,
        jobs,
        force,
        resume,
        adapter: adapter.as_deref(),
        emit_slurm: emit_slurm.as_deref(),
        quiet,
    };
    let Some(s) = spall::calibrate::run(&cal, &opt)? else {
        return Ok(());
    };
    report_calibration(&calibration, &s)?;
    Ok(())
}

/// `spall analyze`: the breakout analysis of a run folder or checkpoint.
fn cmd_analyze(AnalyzeArgs { dir, state, out, force }: AnalyzeArgs, adapter: Option<String>) -> spall::Result<()> {
    let out = out.unwrap_or_else(|| dir.join("analysis"));
    let b = spall::runner::analyze_dir(&dir, state.as_deref(), &out, force, adapter.as_deref())?;
    report_breakout(&b);
    println!("analysis in {}", out.display());
    Ok(())
}

/// `spall check`: every file checked as `run` would before it writes anything.
fn cmd_check(CheckArgs { scenarios, allow_overlap }: CheckArgs) -> spall::Result<()> {
    // every file is checked, each error printed; any error fails the command. The
    // checks are the ones `run` makes before it writes anything
    let mut failed = 0;
    for s in &scenarios {
        if spall::calibrate::is_calibration_file(s) {
            match spall::calibrate::load(s) {
                Ok(c) => {
                    let seeds = match c.seeds.as_slice() {
                        [] => String::new(),
                        [one] => format!(", on the packing of seed {one}"),
                        many => format!(", on the mean of {} packings: seeds {many:?}", many.len()),
                    };
                    println!(
                        "{}: ok (a calibration of {} parameters to {} targets{seeds})",
                        s.display(),
                        c.params.len(),
                        c.targets.len()
                    );
                    println!("  one to one, in order: {}", c.pairing_text());
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    failed += 1;
                }
            }
            continue;
        }
        // a sweep file: its points planned into a scratch folder, each checked
        if spall::sweep::is_sweep_file(s) {
            match tempfile::tempdir()
                .map_err(|e| spall::Error::io(s, e))
                .and_then(|d| spall::sweep::plan(s, d.path(), false))
            {
                Ok(p) => println!("{}: ok (a sweep of {} points over {:?})", s.display(), p.points.len(), p.fields),
                Err(e) => {
                    eprintln!("error: {e}");
                    failed += 1;
                }
            }
            continue;
        }
        let job = spall::scenario::load_job(s).and_then(|j| match j {
            spall::scenario::Job::Run(r) if !allow_overlap => spall::runner::check_packing(&r).map(|_| spall::scenario::Job::Run(r)),
            j => Ok(j),
        });
        match job {
            Ok(spall::scenario::Job::Run(r)) => println!(
                "{}: ok ({} particles, {} walls, {} steps)",
                s.display(),
                r.particles.len(),
                r.walls.len(),
                r.scenario.steps
            ),
            Ok(spall::scenario::Job::Generate(g)) => println!("{}: ok (generates a {:?} specimen)", s.display(), g.spec.shape),
            Ok(spall::scenario::Job::Wellbore(w)) => println!(
                "{}: ok (elastic wellbore, hole radius {} m, σH σh σv {:?} Pa)",
                s.display(),
                w.scenario.wellbore.hole_radius,
                w.scenario.wellbore.stress
            ),
            Ok(spall::scenario::Job::Triaxial(t)) => println!(
                "{}: ok (triaxial at σ3 = {:?} Pa on {})",
                s.display(),
                t.scenario.triaxial.confining,
                match &t.source {
                    spall::scenario::SpecimenSource::File { state, .. } => format!("a specimen of {} particles", state.header.particles),
                    spall::scenario::SpecimenSource::Generate(g) => format!("a generated {:?}", g.spec.shape),
                }
            ),
            Ok(spall::scenario::Job::HollowDisk(h)) => println!(
                "{}: ok (hollow disk, hole radius {} m, outer stress {} Pa)",
                s.display(),
                h.scenario.hollow_disk.hole_radius,
                h.scenario.hollow_disk.outer_stress
            ),
            Ok(spall::scenario::Job::Drilling(d)) => println!(
                "{}: ok (drilling, hole radius {} m, σH σh σv {:?} Pa)",
                s.display(),
                d.scenario.drilling.hole_radius,
                d.scenario.drilling.stress
            ),
            Ok(spall::scenario::Job::Twc(t)) => println!(
                "{}: ok (thick-walled cylinder, hole radius {} m, pressure to {} Pa)",
                s.display(),
                t.scenario.twc.hole_radius,
                t.scenario.twc.max_pressure
            ),
            Err(e) => {
                eprintln!("error: {e}");
                failed += 1;
            }
        }
    }
    if failed > 0 {
        return Err(spall::Error::input(
            "check",
            format!("{failed} of {} scenario files have errors", scenarios.len()),
        ));
    }
    Ok(())
}

/// The end of `spall calibrate`: the parameters, each target's outcome and the material file;
/// an error naming the targets missed, so that the command fails when any was.
fn report_calibration(calibration: &std::path::Path, s: &spall::calibrate::CalibrationSummary) -> spall::Result<()> {
    println!(
        "{}: {} after {} runs{} ({:.0} s on {}): {}",
        calibration.display(),
        s.status,
        s.runs,
        if s.specimens > 1 {
            format!(" on {} specimens each", s.specimens)
        } else {
            String::new()
        },
        s.wall_clock_s,
        s.adapter,
        s.stopped
    );
    for (n, v) in &s.parameters {
        println!("  {n:<24} {v:.5e}");
    }
    for t in &s.targets {
        println!(
            "  {:<32} target {:.4e}, achieved {}, {}{}",
            t.target,
            t.value,
            t.achieved.map_or("none".into(), |a| format!(
                "{a:.4e}{} (ratio {:.3})",
                t.spread.map_or(String::new(), |sd| format!(", sd {sd:.3e} over the specimens")),
                a / t.value
            )),
            t.status,
            if t.note.is_empty() {
                String::new()
            } else {
                format!(": {}", t.note)
            }
        );
    }
    println!("material file {}", s.material_file);
    if s.status != "converged" {
        let missed: Vec<String> = s
            .targets
            .iter()
            .filter(|t| t.status != "within")
            .map(|t| format!("{} ({})", t.target, t.status))
            .collect();
        return Err(spall::Error::input(
            "calibration",
            format!("{} of {} targets missed: {}", missed.len(), s.targets.len(), missed.join(", ")),
        ));
    }
    Ok(())
}

/// The line a generation prints: the specimen's counts, packing and bonded network.
fn report_generate(scenario: &std::path::Path, out: &std::path::Path, r: &spall::generate::GenerateReport) -> spall::Result<()> {
    println!(
        "{}: {} particles ({} floaters removed{}), {} bonds ({:.3} of the contacts, {:.2} per grain, the largest bonded cluster {:.0}% of the grains), porosity {:.4}, coordination {:.3}, unbalanced ratio {:.4}, {} steps in {:.1} s; specimen in {}",
        scenario.display(),
        r.particles,
        r.floaters_removed,
        if r.cut_away > 0 {
            format!(", cut from a block of {} grains; {} loose grains kept", r.particles_placed, r.loose)
        } else {
            String::new()
        },
        r.bonds,
        r.bonded_fraction,
        r.bonded_clusters.bonds_per_grain,
        100.0 * r.bonded_clusters.largest_fraction,
        r.porosity,
        r.coordination,
        r.unbalanced_ratio,
        r.steps,
        r.seconds,
        out.join("specimen.spall").display()
    );
    if let Some(i) = &r.interior {
        let over = i.excess().map(|e| 100.0 * e);
        println!(
            "interior sphere (r = {:.1} mm, {} particles): σxx, σyy, σzz {:+.1}%, {:+.1}%, {:+.1}% over the walls'",
            i.radius * 1e3,
            i.particles,
            over[0],
            over[1],
            over[2]
        );
    }
    Ok(())
}

/// The elastic wellbore's lines: the far field and σθθ over Kirsch by ring.
fn report_wellbore(scenario: &std::path::Path, out: &std::path::Path, s: &spall::runner::WellboreSummary) -> spall::Result<()> {
    let f = |v: &[f64]| v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
    println!(
        "elastic wellbore: {} particles, {} drilled; far field {:.4}, {:.4}, {:.4} of the applied; σθθ / Kirsch by ring at 0°: {}; at 90°: {}",
        s.particles,
        s.drilled,
        s.far_field_ratio[0],
        s.far_field_ratio[1],
        s.far_field_ratio[2],
        f(&s.ratio_tt_0deg),
        f(&s.ratio_tt_90deg)
    );

    report_done(scenario, out, s.wall_clock_s, &s.adapter)
}

/// The triaxial programme's lines: each test's properties and the Mohr–Coulomb fit.
fn report_triaxial(scenario: &std::path::Path, out: &std::path::Path, s: &spall::runner::TriaxialSummary) -> spall::Result<()> {
    for r in &s.tests {
        match &r.properties {
            Some(p) => println!(
                "σ3 {:7.3} MPa: peak σ1 {:8.3} MPa at ε_a {:.4}, E {:.3} GPa, ν {:.3}, residual {}",
                r.confinement / 1e6,
                p.peak / 1e6,
                p.peak_strain,
                p.young / 1e9,
                p.poisson,
                p.residual.map_or("not reached".to_string(), |v| format!("{:.3} MPa", v / 1e6))
            ),
            None => println!("σ3 {:7.3} MPa: no peak", r.confinement / 1e6),
        }
    }
    if let Some(mc) = &s.mohr_coulomb {
        println!(
            "Mohr-Coulomb over {} tests: φ {:.1}°, c {:.3} MPa (R² {:.4})",
            s.tests.len(),
            mc.friction_angle,
            mc.cohesion / 1e6,
            mc.r_squared
        );
    }

    report_done(scenario, out, s.wall_clock_s, &s.adapter)
}

/// Risnes' disk's lines: the outer stress held and the profile beside the analytical one.
fn report_hollow_disk(scenario: &std::path::Path, out: &std::path::Path, s: &spall::runner::HollowDiskSummary) -> spall::Result<()> {
    println!(
        "hollow disk: {} particles, {} drilled; outer stress {:.4} of the applied; σθ peaks at r = {:.2} mm (analytical plastic radius {:.2} mm)",
        s.particles,
        s.drilled,
        s.outer_stress_ratio,
        1e3 * s.measured_peak_tt_radius,
        1e3 * s.analytic.r_c
    );
    for r in &s.rings {
        println!(
            "  r {:6.2}-{:6.2} mm: σr {:8.3} MPa (analytical {:8.3}), σθ {:8.3} MPa ({:8.3}), coordination {:.2}",
            1e3 * r.r_in,
            1e3 * r.r_out,
            r.measured.rr / 1e6,
            r.analytic_rr / 1e6,
            r.measured.tt / 1e6,
            r.analytic_tt / 1e6,
            r.coordination
        );
    }
    report_done(scenario, out, s.wall_clock_s, &s.adapter)
}

/// The TWC's line: the collapse pressure.
fn report_twc(scenario: &std::path::Path, out: &std::path::Path, s: &spall::runner::TwcSummary) -> spall::Result<()> {
    match s.collapse_pressure {
        Some(p) => println!(
            "thick-walled cylinder: {} particles, {} drilled; collapse above {:.3} MPa ({}), after {} stages",
            s.particles,
            s.drilled,
            p / 1e6,
            s.collapse_by.as_deref().unwrap_or(""),
            s.stages.len()
        ),
        None => println!(
            "thick-walled cylinder: {} particles, {} drilled; no collapse in {} stages",
            s.particles,
            s.drilled,
            s.stages.len()
        ),
    }
    report_done(scenario, out, s.wall_clock_s, &s.adapter)
}

/// The breakout's lines.
fn report_breakout(b: &spall::breakout::Breakout) {
    println!(
        "breakout: {} ({} crushed, {} bonds broken in tension, {} in shear); along σh L {:.2} mm = {:.2} r, width {:.2} mm",
        b.kind,
        b.crushed,
        b.broken_tension,
        b.broken_shear,
        1e3 * b.length_sigma_h,
        b.length_over_radius_sigma_h,
        1e3 * b.width_sigma_h
    );
    for d in &b.directions {
        println!(
            "  {} at {:5.1}°: L {:.2} mm ({:.2} r), width {:.2} mm, porosity {:.3} (before {:.3}), crushed {}, broken {} / {}",
            d.springline,
            d.theta_deg,
            1e3 * d.length,
            d.length_over_radius,
            1e3 * d.width,
            d.porosity,
            d.initial_porosity,
            d.crushed,
            d.broken_tension,
            d.broken_shear
        );
    }
    println!(
        "  type metrics: angular uniformity {:.2}, dilatancy {:+.4}, crushed per broken bond {:.2}, aspect {:.2}",
        b.metrics.angular_uniformity, b.metrics.dilatancy, b.metrics.crushed_per_broken_bond, b.metrics.aspect
    );
}

/// The drilling job's lines.
fn report_drilling(scenario: &std::path::Path, out: &std::path::Path, s: &spall::runner::DrillingSummary) -> spall::Result<()> {
    println!(
        "drilling: {} particles, {} drilled; far field {:.4}, {:.4}, {:.4} of the applied; {} (unbalanced ratio {:.4})",
        s.particles,
        s.drilled,
        s.far_field_ratio[0],
        s.far_field_ratio[1],
        s.far_field_ratio[2],
        if s.equilibrium_reached {
            "in equilibrium"
        } else {
            "NOT in equilibrium"
        },
        s.unbalanced_ratio_final
    );
    report_breakout(&s.breakout);
    println!(
        "picture: {}; report: {}; summary: {} ({:.3e} particle-updates/s while drilling)",
        out.join("cross_section.png").display(),
        out.join("report.html").display(),
        out.join("summary.json").display(),
        s.particle_updates_per_s
    );
    report_done(scenario, out, s.wall_clock_s, &s.adapter)
}

/// A programme's last line: how long, where, and where its results are.
fn report_done(scenario: &std::path::Path, out: &std::path::Path, seconds: f64, adapter: &str) -> spall::Result<()> {
    println!("{}: {seconds:.1} s on {adapter}; results in {}", scenario.display(), out.display());
    Ok(())
}
