//! The `wellbore` kind (SPEC §11; thesis 5.3.1): the elastic wellbore. A slab under σH, σh, σv
//! held by the box servo, bonds unbreakable and crushing off, brought to equilibrium; a hole
//! drilled along z through its centre (the particles inside removed); equilibrium again with the
//! far-field stresses held; then the average stress (SPEC §10) in sectors of rings around the
//! hole, in polar components, beside Kirsch's field averaged over the same sectors.

use super::hollow::polar;
use super::{equilibrate, Checkpoints, Equilibrium, Resume, RunOptions};
use crate::analytic::{Kirsch, Polar};
use crate::error::{Error, Result};
use crate::measure::{average_stress, porosity, Region};
use crate::output::Progress;
use crate::scenario::WellboreJob;
use crate::servo::BoxServo;
use crate::Simulation;
use glam::{DMat3, DVec3};
use std::f64::consts::PI;
use std::time::Instant;

/// One sector of one ring.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RingSector {
    pub ring: usize,
    pub r_in: f64,
    pub r_out: f64,
    pub theta_deg: f64,
    pub particles: usize,
    pub porosity: f64,
    pub measured: Polar,
    /// Kirsch's field averaged over the sector (area-weighted).
    pub kirsch: Polar,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct WellboreSummary {
    pub scenario: String,
    pub adapter: String,
    pub particles: usize,
    pub drilled: usize,
    pub hole_radius: f64,
    pub slab: [f64; 3],
    pub applied: [f64; 3],
    /// The walls' stresses at the end, and their ratio to the applied ones.
    pub walls_final: [f64; 3],
    pub far_field_ratio: [f64; 3],
    pub steps_before_drilling: u64,
    pub steps_after_drilling: u64,
    pub unbalanced_ratio_final: f64,
    pub rings: Vec<RingSector>,
    /// σθθ measured over Kirsch's, each ring at θ = 0° (σH's azimuth, both sides) and 90°.
    pub ratio_tt_0deg: Vec<f64>,
    pub ratio_tt_90deg: Vec<f64>,
    pub wall_clock_s: f64,
}

/// Where a wellbore run is, as its checkpoints record it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(tag = "phase", rename_all = "snake_case")]
enum At {
    /// Bringing the slab to the far field, `step` steps in.
    Loading { step: u64 },
    /// Drilled after `before` steps (`drilled` grains of the slab [lo, hi] as it stood), back to
    /// equilibrium `step` steps in.
    Drilled {
        before: u64,
        drilled: usize,
        lo: [f64; 3],
        hi: [f64; 3],
        step: u64,
    },
}

/// The slab made ready: the specimen (made first if need be, or its generation continued from
/// `generation`, a checkpoint of it), elastic: bonds that do not break, grains that do not crush.
fn prepare(
    job: &WellboreJob,
    opt: &RunOptions,
    gpu: crate::gpu::Gpu,
    out: &crate::output::OutDir,
    generation: Option<&std::path::Path>,
) -> Result<Simulation> {
    let mut sim = super::box_specimen(gpu, out, opt, &job.specimen, generation)?;
    if let Some(m) = &job.scenario.wellbore.material {
        super::triaxial::apply_material(&mut sim, m)?;
    }
    super::switch_off_failure(&mut sim, false, false)?;
    Ok(sim)
}

/// Drills the hole: the particles whose centres lie within `radius` of the slab's axis (along
/// z) go. Returns how many, and the slab's corners as the walls stand.
fn drill(sim: &mut Simulation, radius: f64) -> Result<(usize, DVec3, DVec3)> {
    let walls = sim.walls()?;
    let (lo, hi) = (
        DVec3::new(walls[0].point.x, walls[2].point.y, walls[4].point.z),
        DVec3::new(walls[1].point.x, walls[3].point.y, walls[5].point.z),
    );
    let inside = super::hollow::drill_along_z(sim, 0.5 * (lo + hi), radius)?;
    Ok((inside.len(), lo, hi))
}

/// Kirsch's stresses averaged over the sector r1..r2, θ0 ± half (area weights r dr dθ), each in
/// polar components of the sector's own axes (θ0), as the measurement is.
fn kirsch_sector(k: &Kirsch, r1: f64, r2: f64, theta0: f64, half: f64) -> Polar {
    let n = 32;
    let (mut acc, mut w) = (DMat3::ZERO, 0.0);
    for i in 0..n {
        let r = r1 + (i as f64 + 0.5) / n as f64 * (r2 - r1);
        for j in 0..n {
            let t = theta0 - half + (j as f64 + 0.5) / n as f64 * 2.0 * half;
            let p = k.at(r, t);
            // back to Cartesian at θ, so that sectors average tensors, not components
            let (c, s) = (t.cos(), t.sin());
            let m = DMat3::from_cols(
                DVec3::new(
                    p.rr * c * c + p.tt * s * s - 2.0 * p.rt * s * c,
                    (p.rr - p.tt) * s * c + p.rt * (c * c - s * s),
                    0.0,
                ),
                DVec3::new(
                    (p.rr - p.tt) * s * c + p.rt * (c * c - s * s),
                    p.rr * s * s + p.tt * c * c + 2.0 * p.rt * s * c,
                    0.0,
                ),
                DVec3::new(0.0, 0.0, p.zz),
            );
            acc += m * r;
            w += r;
        }
    }
    polar(&(acc * (1.0 / w)), theta0)
}

/// Runs the elastic wellbore; writes OUT/summary.json, OUT/rings.csv and the ring plots, and
/// checkpoints (OUT/checkpoint.spall) that `--resume` continues from, as it does a checkpoint of
/// the slab's generation.
pub fn run_wellbore(job: &WellboreJob, opt: &RunOptions) -> Result<WellboreSummary> {
    let w = &job.scenario.wellbore;
    // a checkpoint is read before anything in the output folder changes
    let hash = super::resume_hash(&job.file)?;
    let resume = Resume::of(opt, &job.file, &hash, job.specimen.as_ref().err().map(|g| g.as_ref()))?;
    let gpu = crate::gpu::Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let out = crate::output::OutDir::open(opt.out, opt.force || resume.is_some())?;
    let start = Instant::now();
    let (mut sim, at) = match resume {
        Some(Resume::Run(st)) => {
            let at: At = serde_json::from_value(st.header.info["wellbore"].clone())
                .map_err(|e| Error::corrupt("the checkpoint", format!("not an elastic wellbore's: {e}")))?;
            if !opt.quiet {
                eprintln!("wellbore: resumed at {at:?}");
            }
            (Simulation::restore(gpu, st.as_ref())?, at)
        }
        r => (
            prepare(job, opt, gpu, &out, r.and_then(|r| r.generation()))?,
            At::Loading { step: 0 },
        ),
    };
    sim.set_steps_per_submit(w.steps_per_submit);
    let servo = BoxServo::new(0, w.stress, w.servo)?;
    // the checkpoints' cadence from `step` of an equilibrium
    let checkpoints = |step| Checkpoints::new(&out, &job.file, &hash, (w.checkpoint_every, w.checkpoint_minutes), step);
    let eq = |stage| Equilibrium {
        ratio: w.equilibrium_ratio,
        max_steps: w.max_steps,
        stage,
        budget: "wellbore.max_steps",
    };
    let (before, drilled, lo, hi, from) = match at {
        At::Loading { step } => {
            if !opt.quiet && step == 0 {
                eprintln!("wellbore: to σH, σh, σv = {:?} Pa", w.stress);
            }
            let mut progress = Progress::budget("wellbore: loading", w.max_steps, opt.quiet);
            let info = |step| serde_json::json!({ "wellbore": At::Loading { step } });
            let (before, _) = equilibrate(
                &mut sim,
                &servo,
                &eq("wellbore: the far-field stresses"),
                step,
                &mut checkpoints(step),
                &info,
                &mut progress,
            )?;
            let (drilled, lo, hi) = drill(&mut sim, w.hole_radius)?;
            if !opt.quiet {
                eprintln!(
                    "wellbore: drilled {drilled} particles (r < {} m), back to equilibrium",
                    w.hole_radius
                );
            }
            (before, drilled, lo, hi, 0)
        }
        At::Drilled {
            before,
            drilled,
            lo,
            hi,
            step,
        } => (before, drilled, DVec3::from(lo), DVec3::from(hi), step),
    };
    let mut progress = Progress::budget("wellbore: equilibrium after drilling", w.max_steps, opt.quiet);
    let info = |step| serde_json::json!({ "wellbore": At::Drilled { before, drilled, lo: lo.to_array(), hi: hi.to_array(), step } });
    let (after, held) = equilibrate(
        &mut sim,
        &servo,
        &eq("wellbore: equilibrium after drilling"),
        from,
        &mut checkpoints(from),
        &info,
        &mut progress,
    )?;
    let (rings, kirsch, particles) = ring_sectors(&sim, w, lo, hi)?;
    let ratio_at = |deg: [f64; 2]| tt_ratios(&rings, w.rings, deg);
    write_rings(&out, &rings)?;
    plot_rings(&out, &rings, &kirsch, w.hole_radius, w.rings)?;
    let summary = WellboreSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles,
        drilled,
        hole_radius: w.hole_radius,
        slab: (hi - lo).to_array(),
        applied: w.stress,
        walls_final: held,
        far_field_ratio: [0, 1, 2].map(|k| held[k] / w.stress[k]),
        steps_before_drilling: before,
        steps_after_drilling: after,
        unbalanced_ratio_final: crate::generate::unbalanced_ratio(&sim)?,
        ratio_tt_0deg: ratio_at([0.0, 180.0]),
        ratio_tt_90deg: ratio_at([90.0, 270.0]),
        rings,
        wall_clock_s: start.elapsed().as_secs_f64(),
    };
    super::write_programme_summary(&out, "completed", &job.scenario, &summary)?;
    out.close()?;
    Ok(summary)
}

/// The rings' plots: σθθ and σrr against r at θ = 0° and 90° (each the mean of the sectors
/// either side of the hole), and σθθ against θ on the first ring, beside Kirsch's field.
pub(crate) fn plot_rings(out: &crate::output::OutDir, rings: &[RingSector], kirsch: &Kirsch, a: f64, n: usize) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let mpa = 1e-6;
    let mm = 1e3;
    let mean = |k: usize, deg: [f64; 2], f: fn(&Polar) -> f64| {
        let sel: Vec<&RingSector> = rings.iter().filter(|r| r.ring == k && deg.contains(&r.theta_deg)).collect();
        let r = 0.5 * (sel[0].r_in + sel[0].r_out);
        (r * mm, sel.iter().map(|s| f(&s.measured)).sum::<f64>() / sel.len() as f64 * mpa)
    };
    let r_end = rings.iter().map(|r| r.r_out).fold(a, f64::max);
    let curve = |theta: f64, f: fn(&Polar) -> f64| -> Vec<(f64, f64)> {
        (0..=60)
            .map(|i| a + (r_end - a) * i as f64 / 60.0)
            .map(|r| (r * mm, f(&kirsch.at(r, theta)) * mpa))
            .collect()
    };
    let tt: fn(&Polar) -> f64 = |p| p.tt;
    let rr: fn(&Polar) -> f64 = |p| p.rr;
    for (name, what, f) in [("sigma_tt_r.png", "σθθ", tt), ("sigma_rr_r.png", "σrr", rr)] {
        let c = Chart::new(
            format!("{what} against distance from the axis"),
            "r [mm]",
            format!("{what} [MPa] (compression +)"),
        )
        .with(Series::new(
            "measured, θ = 0° (σH's azimuth)",
            (0..n).map(|k| mean(k, [0.0, 180.0], f)).collect(),
            Mark::Dots,
            0,
        ))
        .with(Series::new("Kirsch, θ = 0°", curve(0.0, f), Mark::Dashed, 0))
        .with(Series::new(
            "measured, θ = 90°",
            (0..n).map(|k| mean(k, [90.0, 270.0], f)).collect(),
            Mark::Dots,
            1,
        ))
        .with(Series::new("Kirsch, θ = 90°", curve(0.5 * PI, f), Mark::Dashed, 1))
        .legend(Corner::UpperRight);
        crate::plot::write(out, name, &c)?;
    }
    let first: Vec<&RingSector> = rings.iter().filter(|r| r.ring == 0).collect();
    if let Some(r0) = first.first() {
        let rm = 0.5 * (r0.r_in + r0.r_out);
        let m: Vec<(f64, f64)> = first.iter().map(|s| (s.theta_deg, s.measured.tt * mpa)).collect();
        let k: Vec<(f64, f64)> = first.iter().map(|s| (s.theta_deg, s.kirsch.tt * mpa)).collect();
        let line: Vec<(f64, f64)> = (0..=72)
            .map(|i| 5.0 * i as f64)
            .map(|d: f64| (d, kirsch.at(rm, d.to_radians()).tt * mpa))
            .collect();
        let c = Chart::new(
            format!("σθθ around the hole, ring {:.1}–{:.1} mm", r0.r_in * mm, r0.r_out * mm),
            "θ from σH [degrees]",
            "σθθ [MPa] (compression +)",
        )
        .with(Series::new("measured (sector)", m, Mark::Dots, 0))
        .with(Series::new("Kirsch, sector mean", k, Mark::Dots, 1))
        .with(Series::new(format!("Kirsch at r = {:.1} mm", rm * mm), line, Mark::Dashed, 1))
        .legend(Corner::LowerRight);
        crate::plot::write(out, "sigma_tt_theta.png", &c)?;
    }
    Ok(())
}

/// The slab's rings about the hole (centred between `lo` and `hi`) in eight 45° sectors of
/// `sector_deg` each: porosity and average stress in polar components beside Kirsch's. Returns
/// them, the Kirsch solution and the live particles.
fn ring_sectors(sim: &Simulation, w: &crate::scenario::WellboreSpec, lo: DVec3, hi: DVec3) -> Result<(Vec<RingSector>, Kirsch, usize)> {
    let c = 0.5 * (lo + hi);
    let grains = crate::measure::grains(sim)?;
    let pairs = crate::measure::pair_contacts(sim)?;
    let ij: Vec<(usize, usize)> = pairs.iter().map(|p| (p.i, p.j)).collect();
    let r_max = grains.iter().map(|g| g.radius).fold(0.0, f64::max);
    let width = w.ring_width.unwrap_or(2.0 * r_max);
    let kirsch = Kirsch::dry(w.hole_radius, w.stress[0], w.stress[1], w.stress[2], w.poisson);
    let half = 0.5 * w.sector_deg.to_radians();
    let mut rings = Vec::new();
    for k in 0..w.rings {
        let (r1, r2) = (w.hole_radius + k as f64 * width, w.hole_radius + (k + 1) as f64 * width);
        for s in 0..8 {
            let t0 = s as f64 * PI / 4.0;
            let region = Region::Annulus {
                center: DVec3::new(c.x, c.y, 0.0),
                r_in: r1,
                r_out: r2,
                theta: [t0 - half, t0 + half],
                z: [lo.z, hi.z],
            };
            let n = porosity(&region, &grains, &ij);
            let st = average_stress(&region, &grains, &pairs, n);
            rings.push(RingSector {
                ring: k,
                r_in: r1,
                r_out: r2,
                theta_deg: s as f64 * 45.0,
                particles: grains.iter().filter(|g| !g.removed && region.contains(g.pos)).count(),
                porosity: n,
                measured: polar(&st, t0),
                kirsch: kirsch_sector(&kirsch, r1, r2, t0, half),
            });
        }
    }
    Ok((rings, kirsch, grains.iter().filter(|g| !g.removed).count()))
}

/// σθθ measured over Kirsch's, ring by ring, averaged over the sectors at the angles `deg`.
fn tt_ratios(rings: &[RingSector], n_rings: usize, deg: [f64; 2]) -> Vec<f64> {
    (0..n_rings)
        .map(|k| {
            let sel: Vec<&RingSector> = rings.iter().filter(|r| r.ring == k && deg.contains(&r.theta_deg)).collect();
            let m: f64 = sel.iter().map(|r| r.measured.tt).sum::<f64>() / sel.len() as f64;
            let a: f64 = sel.iter().map(|r| r.kirsch.tt).sum::<f64>() / sel.len() as f64;
            m / a
        })
        .collect()
}

/// rings.csv: each ring sector's porosity and stress beside Kirsch's.
fn write_rings(out: &crate::output::OutDir, rings: &[RingSector]) -> Result<()> {
    let mut f = out.create("rings.csv")?;
    f.line("ring,r_in,r_out,theta_deg,particles,porosity,srr,stt,srt,szz,kirsch_srr,kirsch_stt,kirsch_srt,kirsch_szz")?;
    for r in rings {
        f.line(&format!(
            "{},{:.6e},{:.6e},{},{},{:.5},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.ring,
            r.r_in,
            r.r_out,
            r.theta_deg,
            r.particles,
            r.porosity,
            r.measured.rr,
            r.measured.tt,
            r.measured.rt,
            r.measured.zz,
            r.kirsch.rr,
            r.kirsch.tt,
            r.kirsch.rt,
            r.kirsch.zz
        ))?;
    }
    f.finish()
}
