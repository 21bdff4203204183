//! The `generate` kind: a specimen generation (SPEC §9), checkpointed, writing specimen.spall.

use super::{f3, load_checkpoint, resume_hash, summary_text, tag, RunOptions};
use crate::error::Result;
use crate::gpu::Gpu;
use crate::output::{OutDir, Progress};

/// Runs a `generate` scenario: makes the specimen and writes specimen.spall (the state file
/// later scenarios load with `"particles": { "specimen": ... }`), summary.json with the
/// generation report, particles.csv and bonds.csv.
pub fn run_generate(job: &crate::scenario::GenerateJob, opt: &RunOptions) -> Result<crate::generate::GenerateReport> {
    let (sc, spec, file) = (&job.scenario, &job.spec, &job.file);
    let scenario_hash = resume_hash(file)?;
    // a checkpoint is read before anything in the output folder changes
    let resume = opt.resume.map(|p| load_checkpoint(p, file, &scenario_hash, true)).transpose()?;
    // the adapter first: a machine without one leaves the folder as it was
    let gpu = Gpu::new(opt.adapter)?;
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let adapter = gpu.describe();
    let name = if sc.name.is_empty() {
        "generate".to_string()
    } else {
        sc.name.clone()
    };
    let mut progress = Progress::budget(&name, spec.max_steps, opt.quiet);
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
    let (sim, report) = match crate::generate::generate_from(&gpu, spec, &mut report_phase, checkpoints, resume.as_ref()) {
        Ok(r) => r,
        Err(e) => {
            let doc = serde_json::json!({
                "spall_version": env!("CARGO_PKG_VERSION"),
                "status": "failed",
                "error": e.to_string(),
                "inputs": sc,
                "material": spec.material,
                "adapter": adapter,
            });
            out.write("summary.json", summary_text(&doc)?.as_bytes())?;
            out.close()?;
            return Err(e);
        }
    };
    let info = serde_json::json!({ "scenario": file.display().to_string(), "generation": report, "inputs": sc });
    crate::state::State::of(&sim, "specimen", info)?.save(&out.path.join("specimen.spall"))?;
    out.wrote("specimen.spall");
    let ps = sim.particles()?;
    let mut f = out.create("particles.csv")?;
    f.line("id,x,y,z,radius")?;
    // the floaters removed are not part of the specimen (nor of the report's count): left out;
    // ids stay the particles' indices, as bonds.csv names them
    for (i, p) in ps.iter().enumerate().filter(|(_, p)| !p.removed) {
        f.line(&format!("{i},{},{:.9e}", f3(p.pos), p.radius))?;
    }
    f.finish()?;
    let mut f = out.create("bonds.csv")?;
    f.line("bond,i,j,radius")?;
    for (k, b) in sim
        .bonds()?
        .iter()
        .enumerate()
        .filter(|(_, b)| b.state != crate::engine::layout::BOND_REMOVED)
    {
        f.line(&format!("{k},{},{},{:.6e}", b.i, b.j, b.radius))?;
    }
    f.finish()?;
    let doc = serde_json::json!({
        "spall_version": env!("CARGO_PKG_VERSION"),
        "status": "completed",
        "inputs": sc,
        "material": spec.material,
        "adapter": adapter,
        "specimen": out.path.join("specimen.spall").display().to_string(),
        "results": report,
    });
    out.write("summary.json", summary_text(&doc)?.as_bytes())?;
    out.close()?;
    Ok(report)
}
