//! The hollow-cylinder kinds (SPEC §11): Risnes' hollow disk (thesis 4.4) and the thick-walled
//! cylinder test (thesis 4.5). Both drill a hole along a cylinder specimen's axis and hold its
//! outer wall by servo; the disk measures the stress and coordination profiles around the hole
//! at one outer stress, the TWC raises the outer and axial pressure together until the
//! specimen collapses.

use super::{damage, Checkpoints, Resume, RunOptions};
use crate::analytic::{Polar, Risnes};
use crate::error::{Error, Result};
use crate::measure::{average_stress, porosity, Region};
use crate::output::{OutDir, Progress};
use crate::scenario::{HollowDiskJob, SpecimenSource, TwcJob};
use crate::servo::{AxialControl, CylinderServo};
use crate::Simulation;
use glam::{DMat3, DVec3};
use std::f64::consts::PI;
use std::time::Instant;

/// A cylinder specimen restored on the adapter, with its cylinder wall and platens.
pub(crate) struct CylinderSpecimen {
    pub sim: Simulation,
    pub cylinder: usize,
    pub platens: [usize; 2],
}

/// The specimen state a programme's source names: the file, or generated first into
/// OUT/specimen; with its cylinder wall and platens (bottom, top).
pub(crate) fn cylinder_state<'a>(
    out: &OutDir,
    opt: &RunOptions,
    source: &'a SpecimenSource,
    resume: Option<&std::path::Path>,
) -> Result<(std::borrow::Cow<'a, crate::state::State>, usize, [usize; 2])> {
    Ok(match source {
        SpecimenSource::File { state, cylinder, platens } => (std::borrow::Cow::Borrowed(state.as_ref()), *cylinder, *platens),
        SpecimenSource::Generate(g) => {
            let generated = super::generated_specimen(out, opt, g, resume)?;
            let (c, p) = crate::scenario::cylinder_walls(&generated)
                .ok_or_else(|| Error::corrupt("the generated specimen", "it has no cylinder wall and two platens"))?;
            (std::borrow::Cow::Owned(generated), c, p)
        }
    })
}

/// The specimen of `cylinder_state`, restored on the adapter.
pub(crate) fn cylinder_specimen(
    gpu: crate::gpu::Gpu,
    out: &OutDir,
    opt: &RunOptions,
    source: &SpecimenSource,
    resume: Option<&std::path::Path>,
) -> Result<CylinderSpecimen> {
    let (state, cylinder, platens) = cylinder_state(out, opt, source, resume)?;
    Ok(CylinderSpecimen {
        sim: Simulation::restore(gpu, state.as_ref())?,
        cylinder,
        platens,
    })
}

/// Removes the live particles whose centres lie within `radius` of the vertical axis through
/// `axis` (x, y): the hole's drilling by removal. Returns their ids.
pub(crate) fn drill_along_z(sim: &mut Simulation, axis: DVec3, radius: f64) -> Result<Vec<u32>> {
    let ps = sim.particles()?;
    let inside: Vec<u32> = (0..ps.len())
        .filter(|&i| !ps[i].removed && ((ps[i].pos.x - axis.x).powi(2) + (ps[i].pos.y - axis.y).powi(2)).sqrt() < radius)
        .map(|i| i as u32)
        .collect();
    sim.remove_particles(&inside)?;
    Ok(inside)
}

/// Servo the cell until the wall and the platens hold their targets (within `tol` of each, and
/// 10 kPa) and the unbalanced ratio is at most `ratio`, from step `from` of this hold, checking
/// every `10 × interval` steps (at least 500) and offering a checkpoint after each check that
/// fails (`info` of the steps says where the run is); returns the steps (from 0) and the last
/// reading, and whether it held in `max_steps`.
pub(crate) fn hold_cylinder(
    sim: &mut Simulation,
    servo: &CylinderServo,
    (tol, ratio, max_steps): (f64, f64, u64),
    from: u64,
    ck: &mut Checkpoints,
    info: &dyn Fn(u64) -> serde_json::Value,
) -> Result<(u64, crate::servo::CylinderReading, bool)> {
    let chunk = (10 * servo.settings.interval as u64).max(500);
    let mut steps = from;
    loop {
        let r = servo.run(sim, chunk)?;
        steps += chunk;
        let near = |v: f64, t: f64| (v - t).abs() <= (tol * t).max(1e4);
        let axial_ok = match servo.axial {
            AxialControl::Stress(t) => r.platen_stress.iter().all(|&p| near(p, t)),
            AxialControl::StrainRate(_) => true,
        };
        if near(r.radial_stress, servo.pressure) && axial_ok && crate::generate::unbalanced_ratio(sim)? <= ratio {
            return Ok((steps, r, true));
        }
        if steps >= max_steps {
            return Ok((steps, r, false));
        }
        ck.offer(sim, steps, || info(steps))?;
    }
}

/// Where a programme's `--resume` starts it: on its specimen (made first, its generation
/// continued, or read), or from its own checkpoint, whose info's `key` says where it was.
/// A cylinder programme as it opens: its checkpoint read (`--resume`) before anything in the
/// output folder changes, the folder opened, and the specimen on the adapter with where the
/// programme's own checkpoint left it (`None`: from the start).
struct CylinderRun<T> {
    hash: String,
    adapter: String,
    out: OutDir,
    start: Instant,
    specimen: CylinderSpecimen,
    at: Option<T>,
}

/// Opens a cylinder programme run by `file`; `key` is its checkpoints' info key.
fn open_cylinder_run<T: serde::de::DeserializeOwned>(
    file: &std::path::Path,
    opt: &RunOptions,
    source: &SpecimenSource,
    key: &str,
) -> Result<CylinderRun<T>> {
    let hash = super::resume_hash(file)?;
    let resume = Resume::of(opt, file, &hash, source.generation())?;
    let gpu = crate::gpu::Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let out = OutDir::open(opt.out, opt.force || resume.is_some())?;
    let start = Instant::now();
    let (specimen, at) = match resume {
        Some(Resume::Run(st)) => {
            let at: T = serde_json::from_value(st.header.info[key].clone())
                .map_err(|e| Error::corrupt("the checkpoint", format!("not a {key} run's: {e}")))?;
            let (cylinder, platens) = crate::scenario::cylinder_walls(&st)
                .ok_or_else(|| Error::corrupt("the checkpoint", "it has no cylinder wall and two platens"))?;
            let sim = Simulation::restore(gpu, st.as_ref())?;
            (CylinderSpecimen { sim, cylinder, platens }, Some(at))
        }
        r => (cylinder_specimen(gpu, &out, opt, source, r.and_then(|r| r.generation()))?, None),
    };
    Ok(CylinderRun {
        hash,
        adapter,
        out,
        start,
        specimen,
        at,
    })
}

/// Where a hollow disk is, as its checkpoints record it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(tag = "phase", rename_all = "snake_case")]
enum DiskAt {
    /// The wall going to the outer stress, `step` steps in.
    Loading { step: u64 },
    /// Drilled (`drilled` grains) after `before` steps, back to equilibrium `step` steps in.
    Drilled { before: u64, drilled: usize, step: u64 },
}

/// The polar components of a Cartesian stress in the axes of azimuth θ (z the axis).
pub(crate) fn polar(s: &DMat3, theta: f64) -> Polar {
    let er = DVec3::new(theta.cos(), theta.sin(), 0.0);
    let et = DVec3::new(-theta.sin(), theta.cos(), 0.0);
    Polar {
        rr: er.dot(*s * er),
        tt: et.dot(*s * et),
        rt: er.dot(*s * et),
        zz: s.col(2)[2],
    }
}

/// One ring of the hollow disk's profile: the means over its eight 45° sectors, each sector's
/// average stress (SPEC §10) taken in its own polar axes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Ring {
    pub r_in: f64,
    pub r_out: f64,
    pub particles: usize,
    pub porosity: f64,
    /// Contacts per grain of the grains whose centres lie in the ring (contacts with grains
    /// anywhere counted), as the thesis' Fig. 4.11.
    pub coordination: f64,
    pub measured: Polar,
    /// Risnes' (σ_r, σ_θ) at the ring's mid radius.
    pub analytic_rr: f64,
    pub analytic_tt: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct HollowDiskSummary {
    pub scenario: String,
    pub adapter: String,
    pub particles: usize,
    pub drilled: usize,
    pub hole_radius: f64,
    pub outer_radius: f64,
    pub height: f64,
    pub outer_stress: f64,
    /// The wall's radial stress at the end over the applied.
    pub outer_stress_ratio: f64,
    pub steps_before_drilling: u64,
    pub steps_after_drilling: u64,
    pub unbalanced_ratio_final: f64,
    pub analytic: Risnes,
    /// Where the measured σθ peaks (the plastic zone's edge in the thesis' reading).
    pub measured_peak_tt_radius: f64,
    pub bonds_broken_tension: usize,
    pub bonds_broken_shear: usize,
    pub particles_crushed: usize,
    pub rings: Vec<Ring>,
    pub wall_clock_s: f64,
}

/// Runs Risnes' hollow disk; writes OUT/summary.json, OUT/rings.csv and the profile plots.
pub fn run_hollow_disk(job: &HollowDiskJob, opt: &RunOptions) -> Result<HollowDiskSummary> {
    let h = &job.scenario.hollow_disk;
    let CylinderRun {
        hash,
        adapter,
        out,
        start,
        specimen: CylinderSpecimen {
            mut sim,
            cylinder: c,
            platens,
        },
        at,
    } = open_cylinder_run(&job.file, opt, &job.source, "hollow_disk")?;
    let at = at.unwrap_or(DiskAt::Loading { step: 0 });
    sim.set_steps_per_submit(h.steps_per_submit);
    // the platens stay where they are (plane strain), the wall goes to the outer stress
    let servo = CylinderServo::new(c, platens, h.outer_stress, AxialControl::StrainRate(0.0), h.servo)?;
    let hold = (0.01, h.equilibrium_ratio, h.max_steps);
    let step = match at {
        DiskAt::Loading { step } | DiskAt::Drilled { step, .. } => step,
    };
    let mut ck = Checkpoints::new(&out, &job.file, &hash, (h.checkpoint_every, h.checkpoint_minutes), step);
    let (before, drilled, from) = match at {
        DiskAt::Loading { step } => {
            if !opt.quiet {
                eprintln!("hollow disk: the wall to {:.3e} Pa, the platens fixed", h.outer_stress);
            }
            let info = |step| serde_json::json!({ "hollow_disk": DiskAt::Loading { step } });
            let (before, r, ok) = hold_cylinder(&mut sim, &servo, hold, step, &mut ck, &info)?;
            not_held(ok, "hollow disk: the outer stress", before, &r, h.outer_stress)?;
            let w = sim.walls()?;
            let drilled = drill_along_z(&mut sim, w[c].point, h.hole_radius)?.len();
            if !opt.quiet {
                eprintln!(
                    "hollow disk: drilled {drilled} particles (r < {} m), back to equilibrium",
                    h.hole_radius
                );
            }
            ck.count_from(0);
            (before, drilled, 0)
        }
        DiskAt::Drilled { before, drilled, step } => {
            if !opt.quiet {
                eprintln!("hollow disk: resumed {step} steps after the drilling");
            }
            (before, drilled, step)
        }
    };
    let info = |step| serde_json::json!({ "hollow_disk": DiskAt::Drilled { before, drilled, step } });
    let (after, held, ok) = hold_cylinder(&mut sim, &servo, hold, from, &mut ck, &info)?;
    not_held(ok, "hollow disk: equilibrium after drilling", after, &held, h.outer_stress)?;

    let Profile {
        rings,
        risnes,
        r_o,
        z,
        particles,
    } = disk_profile(&sim, c, platens, h)?;
    let peak_r = rings
        .iter()
        .max_by(|a, b| a.measured.tt.total_cmp(&b.measured.tt))
        .map(|r| 0.5 * (r.r_in + r.r_out))
        .unwrap_or(0.0);
    write_rings(&out, &rings)?;
    plot_disk(&out, &rings, &risnes, h.analytic.is_some())?;
    let (bt, bs, cr) = damage(&sim);
    let summary = HollowDiskSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles,
        drilled,
        hole_radius: h.hole_radius,
        outer_radius: r_o,
        height: z[1] - z[0],
        outer_stress: h.outer_stress,
        outer_stress_ratio: held.radial_stress / h.outer_stress,
        steps_before_drilling: before,
        steps_after_drilling: after,
        unbalanced_ratio_final: crate::generate::unbalanced_ratio(&sim)?,
        analytic: risnes,
        measured_peak_tt_radius: peak_r,
        bonds_broken_tension: bt,
        bonds_broken_shear: bs,
        particles_crushed: cr,
        rings,
        wall_clock_s: start.elapsed().as_secs_f64(),
    };
    super::write_programme_summary(&out, "completed", &job.scenario, &summary)?;
    out.close()?;
    Ok(summary)
}

/// The hollow disk's measured profiles beside Risnes' (or Lamé's) solution.
struct Profile {
    rings: Vec<Ring>,
    risnes: Risnes,
    /// The wall's radius.
    r_o: f64,
    /// The platens' heights (bottom, top).
    z: [f64; 2],
    /// Grains left.
    particles: usize,
}

/// Measures the rings around the drilled disk: in each, the stress and porosity of eight 45°
/// sectors averaged, and the coordination of its grains.
fn disk_profile(sim: &Simulation, c: usize, platens: [usize; 2], h: &crate::scenario::HollowDiskSpec) -> Result<Profile> {
    let w = sim.walls()?;
    let axis = w[c].point;
    let (r_o, z) = (
        w[c].radius,
        [
            w[platens[0]].point.z.min(w[platens[1]].point.z),
            w[platens[0]].point.z.max(w[platens[1]].point.z),
        ],
    );
    let grains = crate::measure::grains(sim)?;
    let pairs = crate::measure::pair_contacts(sim)?;
    let ij: Vec<(usize, usize)> = pairs.iter().map(|p| (p.i, p.j)).collect();
    let mut contacts_of = vec![0usize; grains.len()];
    for &(i, j) in &ij {
        contacts_of[i] += 1;
        contacts_of[j] += 1;
    }
    let r_max = grains.iter().filter(|g| !g.removed).map(|g| g.radius).fold(0.0, f64::max);
    let width = h.ring_width.unwrap_or(2.0 * r_max);
    let n_rings = h.rings.unwrap_or(((0.9 * r_o - h.hole_radius) / width).floor().max(1.0) as usize);
    let strength = h.analytic.unwrap_or(crate::scenario::Strength {
        cohesion: 1e15,
        friction_angle: 30.0,
    });
    let risnes = Risnes::new(
        h.hole_radius,
        r_o,
        h.outer_stress,
        strength.cohesion,
        strength.friction_angle.to_radians(),
    );
    let mut rings = Vec::new();
    for k in 0..n_rings {
        let (r1, r2) = (h.hole_radius + k as f64 * width, h.hole_radius + (k + 1) as f64 * width);
        let (mut acc, mut n_acc, mut np) = (Polar::default(), 0.0, 0);
        for s in 0..8 {
            let t0 = s as f64 * PI / 4.0;
            let region = Region::Annulus {
                center: DVec3::new(axis.x, axis.y, 0.0),
                r_in: r1,
                r_out: r2,
                theta: [t0 - PI / 8.0, t0 + PI / 8.0],
                z,
            };
            let n = porosity(&region, &grains, &ij);
            let p = polar(&average_stress(&region, &grains, &pairs, n), t0);
            acc = Polar {
                rr: acc.rr + p.rr / 8.0,
                tt: acc.tt + p.tt / 8.0,
                rt: acc.rt + p.rt / 8.0,
                zz: acc.zz + p.zz / 8.0,
            };
            n_acc += n / 8.0;
            np += grains.iter().filter(|g| !g.removed && region.contains(g.pos)).count();
        }
        let inring: Vec<usize> = (0..grains.len())
            .filter(|&i| {
                let g = &grains[i];
                let rho = ((g.pos.x - axis.x).powi(2) + (g.pos.y - axis.y).powi(2)).sqrt();
                !g.removed && rho >= r1 && rho < r2
            })
            .collect();
        let coordination = if inring.is_empty() {
            0.0
        } else {
            inring.iter().map(|&i| contacts_of[i]).sum::<usize>() as f64 / inring.len() as f64
        };
        let (ar, at) = risnes.at(0.5 * (r1 + r2));
        rings.push(Ring {
            r_in: r1,
            r_out: r2,
            particles: np,
            porosity: n_acc,
            coordination,
            measured: acc,
            analytic_rr: ar,
            analytic_tt: at,
        });
    }
    Ok(Profile {
        rings,
        risnes,
        r_o,
        z,
        particles: grains.iter().filter(|g| !g.removed).count(),
    })
}

fn write_rings(out: &OutDir, rings: &[Ring]) -> Result<()> {
    let mut f = out.create("rings.csv")?;
    f.line("r_in,r_out,r_mid,particles,porosity,coordination,srr,stt,srt,szz,analytic_srr,analytic_stt")?;
    for r in rings {
        f.line(&format!(
            "{:.6e},{:.6e},{:.6e},{},{:.5},{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.r_in,
            r.r_out,
            0.5 * (r.r_in + r.r_out),
            r.particles,
            r.porosity,
            r.coordination,
            r.measured.rr,
            r.measured.tt,
            r.measured.rt,
            r.measured.zz,
            r.analytic_rr,
            r.analytic_tt
        ))?;
    }
    f.finish()
}

fn not_held(ok: bool, stage: &str, steps: u64, r: &crate::servo::CylinderReading, target: f64) -> Result<()> {
    if ok {
        return Ok(());
    }
    Err(Error::NotConverged {
        stage: stage.into(),
        message: format!(
            "after {steps} steps the wall holds {:.4e} Pa (target {target:.4e} Pa) and the platens {:.4e}, {:.4e} Pa, or the unbalanced ratio is above its limit: raise max_steps or the servo's max_speed",
            r.radial_stress, r.platen_stress[0], r.platen_stress[1]
        ),
    })
}

fn plot_disk(out: &OutDir, rings: &[Ring], risnes: &Risnes, plastic: bool) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let (mm, mpa) = (1e3, 1e-6);
    let mid = |r: &Ring| 0.5 * (r.r_in + r.r_out) * mm;
    let line = |f: fn((f64, f64)) -> f64| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|i| risnes.r_i + (risnes.r_o - risnes.r_i) * i as f64 / 100.0)
            .map(|r| (r * mm, f(risnes.at(r)) * mpa))
            .collect()
    };
    let name = if plastic { "Risnes" } else { "Lamé (elastic)" };
    let c = Chart::new("stresses around the hole", "r [mm]", "stress [MPa] (compression +)")
        .with(Series::new(
            "σr measured",
            rings.iter().map(|r| (mid(r), r.measured.rr * mpa)).collect(),
            Mark::Dots,
            0,
        ))
        .with(Series::new(format!("σr {name}"), line(|p| p.0), Mark::Dashed, 0))
        .with(Series::new(
            "σθ measured",
            rings.iter().map(|r| (mid(r), r.measured.tt * mpa)).collect(),
            Mark::Dots,
            1,
        ))
        .with(Series::new(format!("σθ {name}"), line(|p| p.1), Mark::Dashed, 1))
        .legend(Corner::LowerRight);
    crate::plot::write(out, "stress_profile.png", &c)?;
    let c = Chart::new("coordination number around the hole", "r [mm]", "contacts per grain")
        .with(Series::new(
            "coordination",
            rings.iter().map(|r| (mid(r), r.coordination)).collect(),
            Mark::Line,
            2,
        ))
        .legend(Corner::LowerRight);
    crate::plot::write(out, "coordination_profile.png", &c)
}

/// One stage of the TWC test.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TwcStage {
    pub pressure: f64,
    pub radial_stress: f64,
    pub axial_stress: f64,
    pub axial_strain: f64,
    /// Of the outer wall (the lab's LVDTs on the outer surface); compression positive.
    pub radial_strain: f64,
    pub volumetric_strain: f64,
    pub steps: u64,
    pub held: bool,
    pub bonds_broken_tension: usize,
    pub bonds_broken_shear: usize,
    pub particles_crushed: usize,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TwcSummary {
    pub scenario: String,
    pub adapter: String,
    pub particles: usize,
    pub drilled: usize,
    pub hole_radius: f64,
    pub outer_radius: f64,
    pub height: f64,
    /// The highest stage pressure held before the collapse (`None`: no collapse up to
    /// max_pressure)...
    pub collapse_pressure: Option<f64>,
    /// ...and what showed it: "pressure not held" or "volumetric strain jump".
    pub collapse_by: Option<String>,
    pub stages: Vec<TwcStage>,
    pub wall_clock_s: f64,
}

/// Where a TWC test is, as its checkpoints record it: drilled (`drilled` grains, the specimen
/// then `h0` high and of radius `r0`), the stages done, and `step` steps into the next.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct TwcAt {
    drilled: usize,
    h0: f64,
    r0: f64,
    stages: Vec<TwcStage>,
    step: u64,
}

/// Whether the newest stage's volumetric strain increment (to `latest` from the last of
/// `done`, the stages before it) is more than `factor` × the elastic stages' mean increment. The
/// elastic stages are the first third of the increments so far (at least two), the first one,
/// from no pressure to the first stage, left out; until there is one increment beyond them, no.
fn volumetric_jump(done: &[f64], latest: f64, factor: f64) -> bool {
    let dv: Vec<f64> = std::iter::once(0.0)
        .chain(done.iter().copied())
        .chain(std::iter::once(latest))
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1] - w[0])
        .collect();
    let n_el = (dv.len() / 3).max(2);
    if dv.len() <= n_el + 1 {
        return false;
    }
    let elastic = dv[1..=n_el].iter().sum::<f64>() / n_el as f64;
    elastic > 0.0 && *dv.last().unwrap() > factor * elastic
}

/// A stage's row of stages.csv.
fn stage_line(st: &TwcStage) -> String {
    format!(
        "{:.6e},{:.6e},{:.6e},{:.9e},{:.9e},{:.9e},{},{},{},{},{}",
        st.pressure,
        st.radial_stress,
        st.axial_stress,
        st.axial_strain,
        st.radial_strain,
        st.volumetric_strain,
        st.steps,
        st.held,
        st.bonds_broken_tension,
        st.bonds_broken_shear,
        st.particles_crushed
    )
}

/// The platens' distance apart along their normal.
fn platen_gap(w: &[crate::engine::WallState], platens: [usize; 2]) -> f64 {
    (w[platens[1]].point - w[platens[0]].point).dot(w[platens[1]].normal).abs()
}

/// A new TWC: drills the hole along the cylinder wall `c`'s axis and records the specimen's
/// height and radius, which the stages' strains are taken against.
fn drill_twc(sim: &mut Simulation, t: &crate::scenario::TwcSpec, (c, platens): (usize, [usize; 2]), quiet: bool) -> Result<TwcAt> {
    let w = sim.walls()?;
    let drilled = drill_along_z(sim, w[c].point, t.hole_radius)?.len();
    if !quiet {
        eprintln!(
            "twc: drilled {drilled} particles (r < {} m); pressure in steps of {:.3e} Pa to {:.3e} Pa",
            t.hole_radius, t.pressure_step, t.max_pressure
        );
    }
    Ok(TwcAt {
        drilled,
        h0: platen_gap(&w, platens),
        r0: w[c].radius,
        stages: Vec::new(),
        step: 0,
    })
}

/// Runs the TWC test; writes OUT/summary.json, OUT/stages.csv and the pressure–strain plot.
pub fn run_twc(job: &TwcJob, opt: &RunOptions) -> Result<TwcSummary> {
    let t = &job.scenario.twc;
    let CylinderRun {
        hash,
        adapter,
        out,
        start,
        specimen: CylinderSpecimen {
            mut sim,
            cylinder: c,
            platens,
        },
        at,
    } = open_cylinder_run::<TwcAt>(&job.file, opt, &job.source, "twc")?;
    sim.set_steps_per_submit(t.steps_per_submit);
    let mut at = match at {
        Some(at) => {
            if !opt.quiet {
                eprintln!("twc: resumed in stage {}, {} steps in", at.stages.len() + 1, at.step);
            }
            at
        }
        None => drill_twc(&mut sim, t, (c, platens), opt.quiet)?,
    };
    let n_stages = (t.max_pressure / t.pressure_step).round().max(1.0) as usize;
    let mut progress = Progress::new("twc", n_stages as u64, opt.quiet);
    let mut f = out.create("stages.csv")?;
    f.line("pressure,radial_stress,axial_stress,axial_strain,radial_strain,volumetric_strain,steps,held,bonds_broken_tension,bonds_broken_shear,crushed")?;
    for st in &at.stages {
        f.line(&stage_line(st))?;
    }
    let mut ck = Checkpoints::new(&out, &job.file, &hash, (t.checkpoint_every, t.checkpoint_minutes), at.step);
    let mut collapse = None;
    for k in at.stages.len() + 1..=n_stages {
        let p = (k as f64 * t.pressure_step).min(t.max_pressure);
        let servo = CylinderServo::new(c, platens, p, AxialControl::Stress(p), t.servo)?;
        let info = |step| serde_json::json!({ "twc": TwcAt { step, ..at.clone() } });
        let (steps, r, held) = hold_cylinder(
            &mut sim,
            &servo,
            (0.02, t.equilibrium_ratio, t.stage_steps),
            at.step,
            &mut ck,
            &info,
        )?;
        at.step = 0;
        ck.count_from(0);
        let w = sim.walls()?;
        let (ea, er) = ((at.h0 - platen_gap(&w, platens)) / at.h0, (at.r0 - w[c].radius) / at.r0);
        let (bt, bs, cr) = damage(&sim);
        let st = TwcStage {
            pressure: p,
            radial_stress: r.radial_stress,
            axial_stress: r.axial_stress,
            axial_strain: ea,
            radial_strain: er,
            volumetric_strain: ea + 2.0 * er,
            steps,
            held,
            bonds_broken_tension: bt,
            bonds_broken_shear: bs,
            particles_crushed: cr,
        };
        f.line(&stage_line(&st))?;
        f.flush()?;
        progress.update(k as u64);
        // the collapse: a stage the servo could not hold, or a volumetric strain increment far
        // beyond the elastic stages'
        let done: Vec<f64> = at.stages.iter().map(|s| s.volumetric_strain).collect();
        let jump = volumetric_jump(&done, st.volumetric_strain, t.collapse_strain_jump);
        let held_p = at.stages.last().map_or(0.0, |s| s.pressure);
        at.stages.push(st);
        if !held {
            collapse = Some((held_p, "pressure not held"));
            break;
        }
        if jump {
            collapse = Some((held_p, "volumetric strain jump"));
            break;
        }
    }
    f.finish()?;
    plot_twc(&out, &at.stages, collapse.map(|c| c.0))?;
    let summary = TwcSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles: sim.particles()?.iter().filter(|p| !p.removed).count(),
        drilled: at.drilled,
        hole_radius: t.hole_radius,
        outer_radius: at.r0,
        height: at.h0,
        collapse_pressure: collapse.map(|c| c.0),
        collapse_by: collapse.map(|c| c.1.to_string()),
        stages: at.stages,
        wall_clock_s: start.elapsed().as_secs_f64(),
    };
    if !opt.quiet {
        match collapse {
            Some((p, by)) => eprintln!("twc: collapsed above {p:.3e} Pa ({by})"),
            None => eprintln!("twc: no collapse up to {:.3e} Pa", t.max_pressure),
        }
    }
    super::write_programme_summary(&out, "completed", &job.scenario, &summary)?;
    out.close()?;
    Ok(summary)
}

fn plot_twc(out: &OutDir, stages: &[TwcStage], collapse: Option<f64>) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let pts: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
        .chain(
            stages
                .iter()
                .map(|s| (100.0 * s.volumetric_strain, 0.5 * (s.radial_stress + s.axial_stress) * 1e-6)),
        )
        .collect();
    let mut c = Chart::new(
        "thick-walled cylinder: pressure against volumetric strain",
        "volumetric strain ε_v [%] (compression +)",
        "pressure [MPa]",
    )
    .with(Series::new("mean of the wall and platen stresses", pts.clone(), Mark::Line, 0))
    .with(Series::new("", pts, Mark::Dots, 0))
    .legend(Corner::LowerRight);
    if let Some(p) = collapse {
        let x1 = stages.iter().map(|s| 100.0 * s.volumetric_strain).fold(0.0, f64::max);
        c.series.push(Series::new(
            format!("collapse, {:.2} MPa", p * 1e-6),
            vec![(0.0, p * 1e-6), (x1, p * 1e-6)],
            Mark::Dashed,
            1,
        ));
    }
    crate::plot::write(out, "pressure_volumetric.png", &c)
}

#[cfg(test)]
mod tests {
    use super::volumetric_jump;

    #[test]
    fn the_collapse_is_an_increment_beyond_the_elastic_stages() {
        // increments 1e-4 each (the first, from no pressure, 5e-4 and left out of the mean)
        let el = [5e-4, 6e-4, 7e-4];
        // two elastic increments and none beyond them: too early to tell, whatever comes (a
        // factor under 2 would see this one's jump if it joined the elastic window)
        assert!(!volumetric_jump(&el[..2], 1.0, 1.5));
        // the fourth stage's increment against the mean of increments 2-3 (1e-4), factor 5
        assert!(!volumetric_jump(&el, 7e-4 + 4.9e-4, 5.0));
        assert!(volumetric_jump(&el, 7e-4 + 5.1e-4, 5.0));
        // with more stages the elastic part grows to a third of the increments: 9 stages, the
        // increments after the first 1, 2, 3, then 4 (e-4), so the elastic mean is 2e-4 (a
        // window of 2 would give 1.5e-4, of 4 2.5e-4, shifted by one 3e-4); the 10th's 1e-3 is
        // 5x that mean
        let done = [5e-4, 6e-4, 8e-4, 1.1e-3, 1.5e-3, 1.9e-3, 2.3e-3, 2.7e-3, 3.1e-3];
        assert!(volumetric_jump(&done, 4.1e-3, 4.9));
        assert!(!volumetric_jump(&done, 4.1e-3, 5.1));
        // a specimen that contracts no more (elastic mean 0) has no jump to measure against
        assert!(!volumetric_jump(&[5e-4, 5e-4, 5e-4], 1.0, 5.0));
    }
}
