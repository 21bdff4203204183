//! The `triaxial` kind (SPEC §11; thesis 4.3, B.2, Appendix C): a cylinder specimen
//! consolidated to each confinement σ3 and loaded by its platens at a constant axial strain rate
//! while the cylinder wall's servo holds σ3 (at σ3 = 0 the wall is taken away: a UCS). Each test
//! writes its history into a folder of its own; the programme's summary.json holds every test's
//! macro-properties (Appendix C) and, over two or more confinements, the Mohr–Coulomb fit.

use super::{damage, summary_text, RunOptions};
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::macroprops::{mohr_coulomb, Curve, MohrCoulomb, Properties};
use crate::output::{OutDir, Progress};
use crate::scenario::TriaxialJob;
use crate::servo::{AxialControl, CylinderServo};
use crate::Simulation;
use glam::DVec3;
use std::f64::consts::PI;
use std::time::Instant;

/// The kinetic energy a quasi-static test may carry, as a fraction of its strain energy.
pub const QUASI_STATIC_RATIO: f64 = 0.01;

/// The stress step a quasi-static test's platens may send through it, as a fraction of its
/// peak deviator. Platens closing at speed v on a specimen of bulk density ρ and modulus E send
/// a step of ρcv = v √(Eρ) through it with each wave transit, and the stress-strain curve rises
/// in stairs of that height: on the 100 mm SWS cylinder at 10/s (v 1 m/s) they were 2.2 MPa,
/// 11% of the peak deviator (ρcv 2.4 MPa), while the kinetic energy stayed at 0.5% of the
/// strain energy. The ratio is also the wave's transit time over the time the loading takes to
/// reach the peak elastically.
pub const QUASI_STATIC_WAVE: f64 = 0.05;

/// The integral gain on the lateral wall's target while loading, per history row.
pub const LATERAL_INTEGRAL: f64 = 0.5;

/// One test of the programme.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TestResult {
    pub confinement: f64,
    pub folder: String,
    pub consolidation_steps: u64,
    pub loading_steps: u64,
    pub wall_clock_s: f64,
    /// Why the loading ended: "axial strain" (the set maximum) or "residual" (the deviator
    /// fell `stop_after_drop` below its peak).
    pub stopped_at: String,
    pub axial_strain_final: f64,
    /// Appendix C's properties of the curve; `None` when it has no peak above its start.
    pub properties: Option<Properties>,
    /// The largest kinetic over strain energy while loading (after the first tenth of the
    /// strain to the peak), and whether it stayed under `QUASI_STATIC_RATIO`.
    pub kinetic_to_strain_max: f64,
    /// The platens' wave step ρcv over the peak deviator (`QUASI_STATIC_WAVE`), with ρ the
    /// specimen's bulk density (its grains' masses, scaled ones included, over its volume) and
    /// c = √(E/ρ) of the measured E. A quasi-static test stays under both `QUASI_STATIC_RATIO`
    /// and `QUASI_STATIC_WAVE`.
    #[serde(default)]
    pub wave_step_ratio: f64,
    /// The largest |σ_bottom - σ_top| of the platens over the peak deviator, over the same
    /// range: the wave seen, with the grains' own noise (0.027–0.061 on the 426-grain Castlegate
    /// cylinder at 10/s and 40/s, whatever the rate; 0.11 at 400/s). Reported, not judged.
    #[serde(default)]
    pub platen_difference_max: f64,
    pub quasi_static: bool,
    /// The largest |σ_lateral - σ3| / σ3 while loading: how well the wall's servo held the
    /// confinement (it lags when the specimen dilates fast); 0 for a UCS.
    pub lateral_stress_error_max: f64,
    pub bonds_broken_tension: usize,
    pub bonds_broken_shear: usize,
    pub particles_crushed: usize,
    /// Density scaling: the factor on every mass (1: none) and the time step of the loading.
    pub mass_scale: f64,
    pub time_step: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TriaxialSummary {
    pub scenario: String,
    pub adapter: String,
    pub particles: usize,
    pub specimen_radius_m: f64,
    pub specimen_height_m: f64,
    pub tests: Vec<TestResult>,
    /// Over the tests' peaks, with at least two confinements.
    pub mohr_coulomb: Option<MohrCoulomb>,
    pub wall_clock_s: f64,
}

/// Radial strain from the particles (compression positive): the least-squares u_r = -ε_r r of
/// the radial displacements from the start `p0` about the axis through `c` along z, over the
/// grains of the core (`core`: within 85% of the radius and the middle 60% of the height at the
/// start), as a strain gauge away from the platens would read it; the grains of the surface of
/// an unconfined specimen come loose and would read the spalling, not the strain.
fn particle_radial_strain(ps: &[crate::engine::ParticleState], p0: &[DVec3], c: DVec3, core: &[bool]) -> f64 {
    let rho = |p: DVec3| ((p.x - c.x).powi(2) + (p.y - c.y).powi(2)).sqrt();
    let (mut num, mut den) = (0.0, 0.0);
    for ((p, q), _) in ps.iter().zip(p0).zip(core).filter(|((p, _), k)| !p.removed && **k) {
        let r0 = rho(*q);
        num += (rho(p.pos) - r0) * r0;
        den += r0 * r0;
    }
    if den > 0.0 {
        -num / den
    } else {
        0.0
    }
}

/// Runs the programme; writes OUT/summary.json, OUT/peaks.csv and OUT/<test>/history.csv.
pub fn run_triaxial(job: &TriaxialJob, opt: &RunOptions) -> Result<TriaxialSummary> {
    let t = &job.scenario.triaxial;
    // a resumed programme keeps the tests it finished (OUT/progress.json, tied to the scenario's
    // text) and runs the others, on the specimen it made
    let hash = super::file_hash(&job.file)?;
    // or, interrupted while it made its specimen, the generation's checkpoint
    let generation = match opt.resume {
        Some(p) if p.extension().is_some_and(|e| e == "spall") => super::specimen_resume(p, job.source.generation())?,
        _ => None,
    };
    let done: Vec<TestResult> = match opt.resume {
        Some(p) if generation.is_none() => finished_tests(p, &hash, &job.file)?,
        _ => Vec::new(),
    };
    let gpu = crate::gpu::Gpu::new(opt.adapter)?;
    let adapter = gpu.describe();
    let out = OutDir::open(opt.out, opt.force || opt.resume.is_some())?;
    let start = Instant::now();
    // the specimen: the file named, or made first into OUT/specimen (or made already, resuming)
    let made = out.path.join("specimen/specimen.spall");
    let (specimen, cylinder, platens) = match (&job.source, opt.resume.is_some() && generation.is_none() && made.exists()) {
        (crate::scenario::SpecimenSource::Generate(_), true) => {
            let st = crate::state::State::load(&made)?;
            let (c, p) = crate::scenario::cylinder_walls(&st)
                .ok_or_else(|| Error::corrupt(made.display().to_string(), "it has no cylinder wall and two platens"))?;
            (std::borrow::Cow::Owned(st), c, p)
        }
        _ => super::hollow::cylinder_state(&out, opt, &job.source, generation)?,
    };
    let spec = Specimen {
        state: &specimen,
        cylinder,
        platens,
    };
    let mut tests = Vec::new();
    let mut curves = Vec::new();
    let mut geometry = (0usize, 0.0, 0.0);
    for (k, &s3) in t.confining.iter().enumerate() {
        let folder = format!("test{k}-s3-{:.3}MPa", s3 / 1e6);
        if let Some(r) = done.get(k).filter(|r| r.confinement == s3 && r.folder == folder) {
            // finished before the interruption: its result, and its curve from its history
            if !opt.quiet {
                eprintln!("σ3 {:.3} MPa: kept from the interrupted run", s3 / 1e6);
            }
            curves.push((s3, kept_curve(&out.path.join(&folder).join("history.csv"))?));
            tests.push(r.clone());
            continue;
        }
        let dir = OutDir::open(&out.path.join(&folder), opt.force || opt.resume.is_some())?;
        let (r, rows) = run_one(job, &spec, &gpu, s3, &dir, opt.quiet, &folder, &mut geometry)?;
        dir.close()?;
        curves.push((s3, rows));
        if !opt.quiet {
            say_test(&r);
        }
        tests.push(r);
        let progress = serde_json::json!({ "scenario": job.file.display().to_string(), "scenario_hash": hash, "tests": tests });
        out.write("progress.json", summary_text(&progress)?.as_bytes())?;
    }
    if geometry.0 == 0 {
        // every test was kept: the specimen's size from the specimen itself
        let sim = Simulation::restore(gpu.clone(), spec.state)?;
        let w = sim.walls()?;
        geometry = (
            sim.particles()?.iter().filter(|p| !p.removed).count(),
            w[cylinder].radius,
            (w[platens[1]].point - w[platens[0]].point).dot(w[platens[1]].normal).abs(),
        );
    }
    let peaks: Vec<(f64, f64)> = tests.iter().filter_map(|r| r.properties.map(|p| (r.confinement, p.peak))).collect();
    let mc = mohr_coulomb(&peaks);
    write_peaks(&out, &tests)?;
    plot_programme(&out, &curves, &peaks, mc.as_ref())?;
    let summary = TriaxialSummary {
        scenario: job.file.display().to_string(),
        adapter,
        particles: geometry.0,
        specimen_radius_m: geometry.1,
        specimen_height_m: geometry.2,
        tests,
        mohr_coulomb: mc,
        wall_clock_s: start.elapsed().as_secs_f64(),
    };
    super::write_programme_summary(&out, "completed", &job.scenario, &summary)?;
    out.close()?;
    Ok(summary)
}

/// The tests an interrupted programme finished, from its progress.json at `p`, written by the
/// scenario `file` whose text hashes to `hash`.
fn finished_tests(p: &std::path::Path, hash: &str, file: &std::path::Path) -> Result<Vec<TestResult>> {
    let bad = |m: String| Error::CheckpointMismatch {
        path: p.to_path_buf(),
        message: m,
    };
    let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not a programme's progress.json: {e}")))?;
    if v["scenario_hash"].as_str() != Some(hash) {
        return Err(bad(format!("written by another scenario, or {} changed since", file.display())));
    }
    serde_json::from_value(v["tests"].clone()).map_err(|e| bad(format!("unreadable tests: {e}")))
}

/// OUT/peaks.csv: each test's macro-properties, a row a confinement.
fn write_peaks(out: &OutDir, tests: &[TestResult]) -> Result<()> {
    let mut f = out.create("peaks.csv")?;
    f.line("confinement,peak,peak_strain,young,poisson,residual,post_peak_modulus,dilation_angle")?;
    for r in tests {
        let opt_f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6e}"));
        match &r.properties {
            Some(p) => f.line(&format!(
                "{:.6e},{:.6e},{:.6e},{:.6e},{:.6},{},{},{:.4}",
                r.confinement,
                p.peak,
                p.peak_strain,
                p.young,
                p.poisson,
                opt_f(p.residual),
                opt_f(p.post_peak_modulus),
                p.dilation_angle
            ))?,
            None => f.line(&format!("{:.6e},,,,,,,", r.confinement))?,
        }
    }
    f.finish()
}

/// A finished test's curve (axial strain, deviator, volumetric strain) from its history.
fn kept_curve(hist: &std::path::Path) -> Result<Vec<[f64; 3]>> {
    let text = std::fs::read_to_string(hist).map_err(|e| Error::io(hist, e))?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<f64> = l.split(',').filter_map(|v| v.parse().ok()).collect();
            (c.len() >= 9).then(|| [c[2], c[8], c[5]])
        })
        .collect())
}

/// A test's result on the terminal, with a warning where its confinement strayed or it was
/// not quasi-static.
fn say_test(r: &TestResult) {
    let s3 = r.confinement;
    match &r.properties {
        Some(p) => eprintln!(
            "σ3 {:.3} MPa: peak σ1 {:.3} MPa at ε_a {:.4}, E {:.3} GPa, ν {:.3}, stopped at {} ({} steps)",
            s3 / 1e6,
            p.peak / 1e6,
            p.peak_strain,
            p.young / 1e9,
            p.poisson,
            r.stopped_at,
            r.loading_steps
        ),
        None => eprintln!("σ3 {:.3} MPa: no peak above the start", s3 / 1e6),
    }
    if r.lateral_stress_error_max > 0.05 {
        eprintln!(
            "warning: σ3 {:.3} MPa: the wall's servo let the confinement stray by up to {:.1}% while loading (the specimen dilating faster than it follows); lower triaxial.strain_rate",
            s3 / 1e6,
            100.0 * r.lateral_stress_error_max
        );
    }
    if !r.quasi_static {
        eprintln!(
            "warning: σ3 {:.3} MPa was not quasi-static: kinetic energy reached {:.3} of the strain energy (at most {QUASI_STATIC_RATIO}) and the platens' wave steps {:.3} of the peak deviator (at most {QUASI_STATIC_WAVE}); lower triaxial.strain_rate",
            s3 / 1e6,
            r.kinetic_to_strain_max,
            r.wave_step_ratio
        );
    }
}

/// The specimen a programme tests, and its walls.
struct Specimen<'a> {
    state: &'a crate::state::State,
    cylinder: usize,
    platens: [usize; 2],
}

impl Specimen<'_> {
    /// The platens' distance apart.
    fn height(&self, w: &[crate::engine::WallState]) -> f64 {
        let [b, top] = self.platens;
        (w[top].point - w[b].point).dot(w[top].normal).abs()
    }
}

/// One test at σ3 into `dir`; `geometry` gets the specimen's particles, radius and height.
#[allow(clippy::too_many_arguments)]
fn run_one(
    job: &TriaxialJob,
    spec: &Specimen,
    gpu: &Gpu,
    s3: f64,
    dir: &OutDir,
    quiet: bool,
    label: &str,
    geometry: &mut (usize, f64, f64),
) -> Result<(TestResult, Vec<[f64; 3]>)> {
    let t = &job.scenario.triaxial;
    let t0 = Instant::now();
    let mut sim = Simulation::restore(gpu.clone(), spec.state)?;
    sim.set_steps_per_submit(t.steps_per_submit);
    if let Some(m) = &t.material {
        apply_material(&mut sim, m)?;
    }
    let mass_scale = density_scaling(&mut sim, t)?;
    let w = sim.walls()?;
    *geometry = (
        sim.particles()?.iter().filter(|p| !p.removed).count(),
        w[spec.cylinder].radius,
        spec.height(&w),
    );
    let consolidation_steps = if s3 > 0.0 {
        let mut progress = Progress::budget(&format!("{label}: consolidation"), t.consolidation_steps, quiet);
        consolidate(&mut sim, spec, t, s3, &mut progress)?
    } else {
        let mut progress = Progress::budget(&format!("{label}: platens relaxing"), t.consolidation_steps, quiet);
        relax_platens(&mut sim, spec, t, &mut progress)?
    };
    let l = load(&mut sim, spec, t, (s3, geometry.1), dir, quiet, label)?;
    let properties = l.curve.properties();
    // the largest kinetic over strain energy from a tenth of the strain to the peak
    let from = 0.1 * l.peak_strain;
    let ratio = l
        .energies
        .iter()
        .filter(|(ea, _, se)| *ea >= from && *ea <= l.peak_strain && *se > 0.0)
        .map(|(_, ke, se)| ke / se)
        .fold(0.0, f64::max);
    let peak_deviator = properties.as_ref().map_or(0.0, |p| p.peak - s3);
    let platens = if peak_deviator > 0.0 {
        l.platen_difference
            .iter()
            .filter(|(ea, _)| *ea >= from && *ea <= l.peak_strain)
            .map(|(_, d)| d / peak_deviator)
            .fold(0.0, f64::max)
    } else {
        0.0
    };
    let wave = match &properties {
        Some(p) if peak_deviator > 0.0 && p.young > 0.0 => {
            let (_, radius, height) = *geometry;
            let mass: f64 = sim.particles()?.iter().filter(|p| !p.removed).map(|p| p.mass).sum();
            let rho = mass / (PI * radius * radius * height);
            t.strain_rate * height * (p.young * rho).sqrt() / peak_deviator
        }
        _ => 0.0,
    };
    let (bt, bs, cr) = damage(&sim);
    plot_test(dir, s3, &l.rows)?;
    Ok((
        TestResult {
            confinement: s3,
            folder: label.to_string(),
            consolidation_steps,
            loading_steps: l.steps,
            wall_clock_s: t0.elapsed().as_secs_f64(),
            stopped_at: l.stopped_at.to_string(),
            axial_strain_final: *l.curve.axial_strain.last().unwrap_or(&0.0),
            properties,
            kinetic_to_strain_max: ratio,
            wave_step_ratio: wave,
            platen_difference_max: platens,
            quasi_static: ratio <= QUASI_STATIC_RATIO && wave <= QUASI_STATIC_WAVE,
            lateral_stress_error_max: l.lateral_error,
            bonds_broken_tension: bt,
            bonds_broken_shear: bs,
            particles_crushed: cr,
            mass_scale,
            time_step: l.dt,
        },
        l.rows,
    ))
}

/// Density scaling: every mass scaled for the time step asked, from the step the specimen has;
/// returns the factor (1: none).
fn density_scaling(sim: &mut Simulation, t: &crate::scenario::TriaxialSpec) -> Result<f64> {
    let dt_own = sim.ctrl()?.dt as f64;
    if t.density_scaling.is_some() && !(dt_own > 0.0) {
        return Err(Error::corrupt(
            "the specimen",
            format!("its time step is {dt_own} s: density scaling needs one"),
        ));
    }
    let mass_scale = match &t.density_scaling {
        Some(d) if d.time_step > dt_own => (d.time_step / dt_own).powi(2),
        _ => 1.0,
    };
    if mass_scale > 1.0 {
        sim.scale_masses(mass_scale)?;
    }
    Ok(mass_scale)
}

/// Consolidation to σ3 all round, wall and platens under the servo, until each holds σ3 within
/// the tolerance; returns the steps.
fn consolidate(sim: &mut Simulation, spec: &Specimen, t: &crate::scenario::TriaxialSpec, s3: f64, progress: &mut Progress) -> Result<u64> {
    let servo = CylinderServo::new(spec.cylinder, spec.platens, s3, AxialControl::Stress(s3), t.servo)?;
    let chunk = 10 * t.servo.interval as u64;
    let tol = (t.consolidation_tolerance * s3).max(1e3);
    let mut steps = 0;
    loop {
        let r = servo.run(sim, chunk)?;
        steps += chunk;
        progress.update(steps);
        if (r.radial_stress - s3).abs() <= tol && r.platen_stress.iter().all(|p| (p - s3).abs() <= tol) {
            return Ok(steps);
        }
        if steps >= t.consolidation_steps {
            return Err(Error::NotConverged {
                stage: format!("triaxial consolidation to σ3 = {s3:e} Pa"),
                message: format!(
                    "after {steps} steps the wall holds {:.4e} Pa and the platens {:.4e}, {:.4e} Pa (tolerance {tol:.3e} Pa): raise triaxial.consolidation_steps or the servo's max_speed",
                    r.radial_stress, r.platen_stress[0], r.platen_stress[1]
                ),
            });
        }
    }
}

/// A UCS has no lateral wall: it goes, and the platens let the specimen relax from its
/// generation stress to (nearly) none before the loading starts; returns the steps.
fn relax_platens(sim: &mut Simulation, spec: &Specimen, t: &crate::scenario::TriaxialSpec, progress: &mut Progress) -> Result<u64> {
    let (c, [b, top]) = (spec.cylinder, spec.platens);
    // the platen stresses over the specimen's own cross-section (the wall's radius is not the
    // specimen's once the wall has gone)
    let cap = PI * sim.walls()?[c].radius.powi(2);
    sim.set_wall_enabled(c, false)?;
    let servo = CylinderServo::new(c, [b, top], 0.0, AxialControl::Stress(0.0), t.servo)?;
    let chunk = 10 * t.servo.interval as u64;
    let tol = 1e3_f64.max(t.consolidation_tolerance * 1e5);
    let mut steps = 0;
    loop {
        servo.run(sim, chunk)?;
        sim.set_wall_radial_velocity(c, 0.0)?;
        steps += chunk;
        progress.update(steps);
        let w = sim.walls()?;
        let worst = [b, top].iter().map(|&p| (w[p].normal_force / cap).abs()).fold(0.0, f64::max);
        if worst <= tol {
            break;
        }
        if steps >= t.consolidation_steps {
            return Err(Error::NotConverged {
                stage: "UCS: relaxing the platens".into(),
                message: format!(
                    "after {steps} steps the platens still carry {worst:.4e} Pa (tolerance {tol:.3e} Pa): raise triaxial.consolidation_steps"
                ),
            });
        }
    }
    for p in [b, top] {
        sim.set_wall_velocity(p, DVec3::ZERO)?;
    }
    Ok(steps)
}

/// What a test's loading leaves: its curve, its history's rows (axial strain, deviator,
/// volumetric strain), the energies (axial strain, kinetic, strain) and why it stopped.
struct Loading {
    curve: Curve,
    rows: Vec<[f64; 3]>,
    energies: Vec<(f64, f64, f64)>,
    /// (axial strain, |σ_bottom - σ_top|) of each row.
    platen_difference: Vec<(f64, f64)>,
    lateral_error: f64,
    steps: u64,
    peak_strain: f64,
    stopped_at: &'static str,
    dt: f64,
}

/// The grains of the specimen's core as made: within 0.85 of its radius of the axis and 0.3 of
/// the platens' gap of mid-height. Their radial motion is the UCS's radial strain, which has no
/// wall to read it from.
fn core_grains(p0: &[DVec3], axis_point: DVec3, r_spec: f64, (zb, zt): (f64, f64)) -> Vec<bool> {
    p0.iter()
        .map(|p| {
            let rho = ((p.x - axis_point.x).powi(2) + (p.y - axis_point.y).powi(2)).sqrt();
            rho <= 0.85 * r_spec && (p.z - 0.5 * (zb + zt)).abs() <= 0.3 * (zt - zb)
        })
        .collect()
}

/// Runs `steps` steps of loading: with σ3 > 0 the cylinder servo holds `target` on the wall and
/// drives the platens at the strain rate; unconfined, the platens move at the strain rate of the
/// specimen's present height and nothing holds the sides.
fn advance(sim: &mut Simulation, spec: &Specimen, t: &crate::scenario::TriaxialSpec, s3: f64, target: f64) -> Result<()> {
    let (c, [b, top]) = (spec.cylinder, spec.platens);
    if s3 > 0.0 {
        let servo = CylinderServo::new(c, [b, top], target.max(0.0), AxialControl::StrainRate(t.strain_rate), t.servo)?;
        return servo.run(sim, t.history_every).map(|_| ());
    }
    let w = sim.walls()?;
    let h = spec.height(&w);
    for p in [b, top] {
        sim.set_wall_velocity(p, w[p].normal * (-t.strain_rate * 0.5 * h))?;
    }
    sim.step(t.history_every)
}

/// One history row's measurements, from the walls and the particles.
struct Row {
    /// Axial strain, from the platens' gap.
    axial: f64,
    /// Radial strain: the wall's for a triaxial, the core grains' for a UCS.
    radial: f64,
    /// Radial strain of the core grains, both kinds.
    radial_particles: f64,
    axial_stress: f64,
    lateral_stress: f64,
    /// |σ_bottom − σ_top|: how far the two platens disagree.
    platen_difference: f64,
    kinetic: f64,
    strain_energy: f64,
}

/// What the loading measures against: the specimen as it was when the loading began.
struct Reference<'a, 's> {
    spec: &'a Specimen<'s>,
    h0: f64,
    rc0: f64,
    axis_point: DVec3,
    p0: Vec<DVec3>,
    core: Vec<bool>,
    area_ucs: f64,
}

impl Reference<'_, '_> {
    fn measure(&self, sim: &Simulation, s3: f64) -> Result<Row> {
        let (c, [b, top]) = (self.spec.cylinder, self.spec.platens);
        let w = sim.walls()?;
        let h = self.spec.height(&w);
        let ps = sim.particles()?;
        let radial_particles = particle_radial_strain(&ps, &self.p0, self.axis_point, &self.core);
        let confined = s3 > 0.0;
        let area = if confined { PI * w[c].radius * w[c].radius } else { self.area_ucs };
        // the particles already read, the bonds' energy once (`Simulation::energy` adds it)
        let (kinetic, se) = crate::engine::energy_of(&ps, &sim.forces()?);
        Ok(Row {
            axial: (self.h0 - h) / self.h0,
            radial: if confined {
                -(w[c].radius - self.rc0) / self.rc0
            } else {
                radial_particles
            },
            radial_particles,
            axial_stress: 0.5 * (w[b].normal_force + w[top].normal_force) / area,
            lateral_stress: if confined {
                w[c].normal_force / (2.0 * PI * w[c].radius * h)
            } else {
                0.0
            },
            platen_difference: (w[b].normal_force - w[top].normal_force).abs() / area,
            kinetic,
            strain_energy: se + sim.bond_energy()?,
        })
    }
}

impl Loading {
    /// Records a row: the curve, the rows for the plots, the peak so far.
    fn record(&mut self, r: &Row, s3: f64, peak_dev: &mut f64) {
        let (ea, er, sa) = (r.axial, r.radial, r.axial_stress);
        self.curve.axial_strain.push(ea);
        self.curve.radial_strain.push(er);
        self.curve.axial_stress.push(sa);
        self.rows.push([ea, sa - s3, ea + 2.0 * er]);
        self.energies.push((ea, r.kinetic, r.strain_energy));
        self.platen_difference.push((ea, r.platen_difference));
        if sa - s3 > *peak_dev {
            *peak_dev = sa - s3;
            self.peak_strain = ea;
        }
    }
}

/// The loading: the platens at the strain rate, the wall's servo holding σ3 (none for a UCS),
/// a history row every `history_every` steps into `dir`, until the set axial strain or the
/// residual; `r_spec` is the specimen's radius as made.
fn load(
    sim: &mut Simulation,
    spec: &Specimen,
    t: &crate::scenario::TriaxialSpec,
    (s3, r_spec): (f64, f64),
    dir: &OutDir,
    quiet: bool,
    label: &str,
) -> Result<Loading> {
    let (c, [b, top]) = (spec.cylinder, spec.platens);
    let w = sim.walls()?;
    let axis_point = w[c].point;
    let p0: Vec<DVec3> = sim.particles()?.iter().map(|p| p.pos).collect();
    let (zb, zt) = (w[b].point.z.min(w[top].point.z), w[b].point.z.max(w[top].point.z));
    let core = core_grains(&p0, axis_point, r_spec, (zb, zt));
    let reference = Reference {
        spec,
        h0: spec.height(&w),
        rc0: w[c].radius,
        axis_point,
        p0,
        core,
        area_ucs: PI * r_spec * r_spec,
    };
    let mut hist = dir.create("history.csv")?;
    hist.line("step,time,axial_strain,radial_strain,radial_strain_particles,volumetric_strain,axial_stress,lateral_stress,deviator,bonds_broken_tension,bonds_broken_shear,crushed,kinetic_energy,strain_energy,platen_difference")?;
    let mut l = Loading {
        curve: Curve {
            confinement: s3,
            ..Default::default()
        },
        rows: Vec::new(),
        energies: Vec::new(),
        platen_difference: Vec::new(),
        lateral_error: 0.0,
        steps: 0,
        peak_strain: 0.0,
        stopped_at: "",
        dt: sim.ctrl()?.dt as f64,
    };
    let mut peak_dev = f64::MIN;
    let time0 = sim.time()?;
    // the loading takes axial_strain_max / rate of simulated time: a budget of 3x that in steps
    let budget = (3.0 * t.axial_strain_max / t.strain_rate / l.dt).ceil() as u64 + t.history_every;
    let mut progress = Progress::budget(label, budget, quiet);
    // the wall's servo is proportional: while the specimen dilates it lags and the lateral
    // stress runs above σ3 by the wall's speed over the gain. An integral term on its target,
    // `LATERAL_INTEGRAL` × the error per row (at most half of σ3), takes the lag out
    let mut offset = 0.0;
    l.stopped_at = loop {
        advance(sim, spec, t, s3, s3 + offset)?;
        l.steps += t.history_every;
        let r = reference.measure(sim, s3)?;
        let (ea, sa, sl) = (r.axial, r.axial_stress, r.lateral_stress);
        if s3 > 0.0 {
            l.lateral_error = l.lateral_error.max((sl - s3).abs() / s3);
            offset = (offset + LATERAL_INTEGRAL * (s3 - sl)).clamp(-0.5 * s3, 0.5 * s3);
        }
        let (bt, bs, cr) = damage(sim);
        hist.line(&format!(
            "{},{:.9e},{ea:.9e},{:.9e},{:.9e},{:.9e},{sa:.9e},{sl:.9e},{:.9e},{bt},{bs},{cr},{:.9e},{:.9e},{:.9e}",
            l.steps,
            sim.time()? - time0,
            r.radial,
            r.radial_particles,
            ea + 2.0 * r.radial,
            sa - s3,
            r.kinetic,
            r.strain_energy,
            r.platen_difference
        ))?;
        hist.flush()?;
        l.record(&r, s3, &mut peak_dev);
        progress.update(l.steps.min(budget));
        if ea >= t.axial_strain_max {
            break "axial strain";
        }
        // past a peak (one clear of the start: the first rows may settle) the deviator has
        // fallen by the set fraction: the residual is reached
        let clear = l.peak_strain >= 0.05 * t.axial_strain_max;
        if clear && ea > l.peak_strain && peak_dev > 0.0 && sa - s3 <= (1.0 - t.stop_after_drop) * peak_dev {
            break "residual";
        }
        if l.steps >= budget {
            return Err(Error::NotConverged {
                stage: format!("triaxial loading at σ3 = {s3:e} Pa"),
                message: format!(
                    "{} steps reached an axial strain of {ea:.4e} of {:.4e}: the platens are not shortening the specimen",
                    l.steps, t.axial_strain_max
                ),
            });
        }
    };
    hist.finish()?;
    Ok(l)
}

/// A programme's material edit on its specimen.
pub fn apply_material(sim: &mut Simulation, m: &crate::scenario::MaterialEdit) -> Result<()> {
    if let Some(e) = m.contact_modulus {
        sim.set_contact_modulus(e)?;
    }
    if let Some(mu) = m.friction {
        sim.set_friction(mu)?;
    }
    if let Some(r) = m.contact_stiffness_ratio {
        sim.set_contact_stiffness_ratio(r)?;
    }
    let no_bonds = |what: &str| Error::Usage(format!("material.{what}: the specimen's material has no parallel bonds"));
    if m.bonded_fraction.is_some() || m.bond_radius_multiplier.is_some() {
        let model = sim
            .config()
            .material
            .bond
            .ok_or_else(|| no_bonds("bonded_fraction / bond_radius_multiplier"))?;
        let fraction = m.bonded_fraction.unwrap_or(model.bonded_fraction);
        let alpha = m.bond_radius_multiplier.unwrap_or(model.radius_multiplier);
        let ps = sim.particles()?;
        // the live grains' contacts (a removed grain sits where it was taken out)
        let live: Vec<usize> = (0..ps.len()).filter(|&k| !ps[k].removed).collect();
        let pos: Vec<DVec3> = live.iter().map(|&k| ps[k].pos).collect();
        let rad: Vec<f64> = live.iter().map(|&k| ps[k].radius).collect();
        let pairs: Vec<(u32, u32)> = crate::rock::contact_pairs(&pos, &rad, model.gap)
            .into_iter()
            .map(|(a, b)| (live[a as usize] as u32, live[b as usize] as u32))
            .collect();
        let mut rng = crate::rock::stream(sim.config().seed, crate::rock::STREAM_REBOND);
        let bonds = crate::rock::choose_bonds_nested(&pairs, fraction, alpha, &mut rng);
        sim.replace_bonds(&bonds, fraction, alpha)?;
    }
    if m.bond_modulus.is_some() || m.bond_stiffness_ratio.is_some() {
        sim.config()
            .material
            .bond
            .ok_or_else(|| no_bonds("bond_modulus / bond_stiffness_ratio"))?;
        sim.set_bond_stiffness(m.bond_modulus, m.bond_stiffness_ratio)?;
    }
    if let (Some(n), Some(s)) = (m.bond_normal_strength, m.bond_shear_strength) {
        sim.set_bond_strengths(n, s)?;
    }
    if let Some(f) = m.bond_strength_scale {
        let b = sim.config().material.bond.ok_or_else(|| no_bonds("bond_strength_scale"))?;
        sim.set_bond_strengths(f * b.normal_strength, f * b.shear_strength)?;
    }
    if let Some(c) = m.crushing_strength {
        if sim.config().material.crushing.is_none() {
            return Err(Error::Usage(
                "material.crushing_strength: the specimen's material has no crushing".into(),
            ));
        }
        sim.set_crush_strengths(c)?;
    }
    if m.crushing_porosity_min.is_some() || m.crushing_porosity_radius.is_some() {
        let cur = sim
            .config()
            .material
            .crushing
            .ok_or_else(|| Error::Usage("material.crushing_porosity_min / _radius: the specimen's material has no crushing".into()))?;
        sim.set_crushing_recovery(
            m.crushing_porosity_min.unwrap_or(cur.porosity_min),
            m.crushing_porosity_radius.unwrap_or(cur.porosity_radius),
        )?;
    }
    Ok(())
}

/// MPa and percent, the units a lab sheet uses.
fn mpa_pct(rows: &[[f64; 3]], col: usize) -> Vec<(f64, f64)> {
    rows.iter()
        .map(|r| (100.0 * r[0], if col == 1 { r[1] / 1e6 } else { 100.0 * r[col] }))
        .collect()
}

/// One test's plot: the deviator and the volumetric strain against the axial strain.
fn plot_test(dir: &OutDir, s3: f64, rows: &[[f64; 3]]) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let title = if s3 > 0.0 {
        format!("triaxial at σ3 = {:.2} MPa", s3 / 1e6)
    } else {
        "UCS (σ3 = 0)".to_string()
    };
    let c = Chart::new(format!("{title}: deviator"), "axial strain ε_a [%]", "deviator σ1 - σ3 [MPa]")
        .with(Series::new("σ1 - σ3", mpa_pct(rows, 1), Mark::Line, 0))
        .legend(Corner::LowerRight);
    crate::plot::write(dir, "stress_strain.png", &c)?;
    let c = Chart::new(
        format!("{title}: volumetric strain"),
        "axial strain ε_a [%]",
        "volumetric strain ε_v [%] (compression +)",
    )
    .with(Series::new("ε_v = ε_a + 2 ε_r", mpa_pct(rows, 2), Mark::Line, 1))
    .legend(Corner::LowerLeft);
    crate::plot::write(dir, "volumetric_strain.png", &c)
}

/// The programme's plots: every test's deviator and volumetric strain, and the peaks with the
/// Mohr–Coulomb line.
fn plot_programme(out: &OutDir, curves: &[(f64, Vec<[f64; 3]>)], peaks: &[(f64, f64)], mc: Option<&MohrCoulomb>) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let label = |s3: f64| format!("σ3 = {:.2} MPa", s3 / 1e6);
    let mut c = Chart::new("deviator against axial strain", "axial strain ε_a [%]", "deviator σ1 - σ3 [MPa]").legend(Corner::LowerRight);
    let mut v = Chart::new(
        "volumetric against axial strain",
        "axial strain ε_a [%]",
        "volumetric strain ε_v [%] (compression +)",
    )
    .legend(Corner::LowerLeft);
    for (k, (s3, rows)) in curves.iter().enumerate() {
        c.series.push(Series::new(label(*s3), mpa_pct(rows, 1), Mark::Line, k));
        v.series.push(Series::new(label(*s3), mpa_pct(rows, 2), Mark::Line, k));
    }
    crate::plot::write(out, "stress_strain.png", &c)?;
    crate::plot::write(out, "volumetric_strain.png", &v)?;
    let pts: Vec<(f64, f64)> = peaks.iter().map(|(s3, p)| (s3 / 1e6, p / 1e6)).collect();
    let mut m = Chart::new(
        "peak strength against confinement",
        "confining stress σ3 [MPa]",
        "peak axial stress σ1 [MPa]",
    )
    .with(Series::new("peaks", pts, Mark::Dots, 0))
    .legend(Corner::LowerRight);
    if let Some(mc) = mc {
        let top = peaks.iter().map(|p| p.0).fold(0.0, f64::max) * 1.1;
        let line = (0..=20)
            .map(|i| top * i as f64 / 20.0)
            .map(|s| (s / 1e6, (mc.intercept + mc.slope * s) / 1e6))
            .collect();
        m.series.push(Series::new(
            format!(
                "Mohr–Coulomb: φ {:.1}°, c {:.2} MPa, R² {:.3}",
                mc.friction_angle,
                mc.cohesion / 1e6,
                mc.r_squared
            ),
            line,
            Mark::Dashed,
            1,
        ));
    }
    crate::plot::write(out, "peaks.png", &m)
}
