//! The `wellbore` kind (SPEC §11; thesis 5.3.1): the elastic wellbore. A slab under σH, σh, σv
//! held by the box servo, bonds unbreakable and crushing off, brought to equilibrium; a hole
//! drilled along z through its centre (the particles inside removed); equilibrium again with the
//! far-field stresses held; then the average stress (SPEC §10) in sectors of rings around the
//! hole, in polar components, beside Kirsch's field averaged over the same sectors.

use super::hollow::polar;
use super::RunOptions;
use crate::analytic::{Kirsch, Polar};
use crate::error::{Error, Result};
use crate::measure::{average_stress, porosity, Region};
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

/// Servo to the targets until they hold within 1% (and 1 kPa) with the unbalanced ratio at most
/// `ratio`; returns the steps taken and the last reading's stresses.
pub(crate) fn equilibrate(sim: &mut Simulation, servo: &BoxServo, ratio: f64, max_steps: u64, stage: &str) -> Result<(u64, [f64; 3])> {
    let chunk = (10 * servo.settings.interval as u64).max(500);
    let mut steps = 0;
    loop {
        let r = servo.run(sim, chunk)?;
        steps += chunk;
        let held = (0..3).all(|k| (r.stress[k] - servo.targets[k]).abs() <= (0.01 * servo.targets[k]).max(1e3));
        let u = crate::generate::unbalanced_ratio(sim)?;
        if held && u <= ratio {
            return Ok((steps, r.stress));
        }
        if steps >= max_steps {
            return Err(Error::NotConverged {
                stage: stage.into(),
                message: format!(
                    "after {steps} steps the walls hold {:.4e}, {:.4e}, {:.4e} Pa (targets {:?}) and the unbalanced ratio is {u:.4} (at most {ratio}): raise wellbore.max_steps",
                    r.stress[0], r.stress[1], r.stress[2], servo.targets
                ),
            });
        }
    }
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

pub fn run_wellbore(job: &WellboreJob, opt: &RunOptions) -> Result<WellboreSummary> {
    let w = &job.scenario.wellbore;
    let (gpu, adapter, out, resume) = super::start_programme("an elastic wellbore", opt, job.specimen.as_ref().err().map(|g| g.as_ref()))?;
    let start = Instant::now();
    let generated;
    let state = match &job.specimen {
        Ok(st) => st.as_ref(),
        Err(g) => {
            generated = super::generated_specimen(&out, opt, g, resume)?;
            &generated
        }
    };
    crate::scenario::box_extent(state).ok_or_else(|| Error::corrupt("the specimen", "it is not a box of six walls"))?;
    let mut sim = Simulation::restore(gpu, state)?;
    sim.set_steps_per_submit(w.steps_per_submit);
    // elastic: bonds that do not break, grains that do not crush
    if sim.n_bonds() > 0 {
        sim.set_bond_strengths(1e30, 1e30)?;
    }
    if sim.config().material.crushing.is_some() {
        sim.set_crush_strengths(1e30)?;
    }
    let servo = BoxServo::new(0, w.stress, w.servo)?;
    if !opt.quiet {
        eprintln!("wellbore: to σH, σh, σv = {:?} Pa", w.stress);
    }
    let (before, _) = equilibrate(
        &mut sim,
        &servo,
        w.equilibrium_ratio,
        w.max_steps,
        "wellbore: the far-field stresses",
    )?;
    // drill: the particles whose centres lie within the hole's radius of the slab's axis
    let walls = sim.walls()?;
    let (lo, hi) = (
        DVec3::new(walls[0].point.x, walls[2].point.y, walls[4].point.z),
        DVec3::new(walls[1].point.x, walls[3].point.y, walls[5].point.z),
    );
    let c = 0.5 * (lo + hi);
    let ps = sim.particles()?;
    let inside: Vec<u32> = (0..ps.len())
        .filter(|&i| !ps[i].removed && ((ps[i].pos.x - c.x).powi(2) + (ps[i].pos.y - c.y).powi(2)).sqrt() < w.hole_radius)
        .map(|i| i as u32)
        .collect();
    sim.remove_particles(&inside)?;
    if !opt.quiet {
        eprintln!(
            "wellbore: drilled {} particles (r < {} m), back to equilibrium",
            inside.len(),
            w.hole_radius
        );
    }
    let (after, held) = equilibrate(
        &mut sim,
        &servo,
        w.equilibrium_ratio,
        w.max_steps,
        "wellbore: equilibrium after drilling",
    )?;

    // the rings
    let grains = crate::measure::grains(&sim)?;
    let pairs = crate::measure::pair_contacts(&sim)?;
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
    // σθθ ratios at 0° (and 180°) and 90° (and 270°), by ring
    let ratio_at = |deg: [f64; 2]| -> Vec<f64> {
        (0..w.rings)
            .map(|k| {
                let sel: Vec<&RingSector> = rings.iter().filter(|r| r.ring == k && deg.contains(&r.theta_deg)).collect();
                let m: f64 = sel.iter().map(|r| r.measured.tt).sum::<f64>() / sel.len() as f64;
                let a: f64 = sel.iter().map(|r| r.kirsch.tt).sum::<f64>() / sel.len() as f64;
                m / a
            })
            .collect()
    };
    let mut f = out.create("rings.csv")?;
    f.line("ring,r_in,r_out,theta_deg,particles,porosity,srr,stt,srt,szz,kirsch_srr,kirsch_stt,kirsch_srt,kirsch_szz")?;
    for r in &rings {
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
    f.finish()?;
    plot_rings(&out, &rings, &kirsch, w.hole_radius, w.rings)?;
    let summary = WellboreSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles: grains.iter().filter(|g| !g.removed).count(),
        drilled: inside.len(),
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
