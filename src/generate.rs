//! Specimen generation (SPEC §9, thesis 4.2.1 and B.1), on the GPU engine:
//! 1. N particles at random, at half their radius (radii uniform in [R_min, R_max]; N from the
//!    box, or the square prism around a cylinder, and a target porosity). A cylinder keeps those
//!    inside it and gets its cylinder wall and two platens now: it grows in them instead of being
//!    cut from a loaded block (SPEC §9 step 6; see `generate` for why).
//! 2-3. The radii grow together, frictionless, in the fixed walls, with the packing brought to
//!    its energy minimum by FIRE (`Simulation::set_minimiser`) at every size: first well past
//!    jamming (20 σ0), then back down until it rests with its walls at 0.2-1.1 σ0 (`grow`).
//!    The packing densifies evenly rather than from the walls inward, and what comes back down
//!    is a jammed contact network rather than one that creeps.
//! 4. The floaters of that frictionless packing at rest (fewer than 3 contacts, walls included)
//!    are its rattlers: removed at once. The material's μ is set now, not after the bonds as in
//!    SPEC §9 (see `generate` for the measurements that made us change that), and a slow servo
//!    takes the walls to σ0 while any further floaters are removed, round after round.
//! 5. Parallel bonds on exactly λ of the ball-ball contacts, α drawn per bond.
//! 6. Cycling under servo until equilibrium: unbalanced-force ratio ≤ the limit (0.01, the
//!    thesis' criterion) and every wall stress within 1% of σ0.
//! Every random choice comes from the seed. The result is a `Simulation` in that state, ready to
//! save as a specimen file.

use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::measure;
use crate::model::*;
use crate::servo::{AxialControl, BoxServo, CylinderServo, ServoSettings, WallServo};
use crate::Simulation;
use glam::DVec3;
use std::time::Instant;

/// Largest radius scale the growth may reach: the porosity asked for may be a little below the
/// one at which the packing jams.
const SCALE_MAX: f64 = 1.1;
/// Growth: largest change of ln(radius) per update.
const GROWTH_MAX: f64 = 0.01;
/// Growth: a packing whose walls carry less than this fraction of σ0 is loose.
const LOOSE: f64 = 0.05;
/// Growth: a packing is at rest at this unbalanced-force ratio...
const REST: f64 = 0.05;
/// ...or after this many chunks of 10 servo intervals.
const REST_CHUNKS: u32 = 20;
/// Growth: the radii first grow until the relaxed walls carry this many times σ0 (see `grow`).
const COMPRESS: f64 = 20.0;
/// Growth: a stress that changed by at most this fraction over a chunk is steady.
const STEADY: f64 = 0.01;
/// Growth: the radii shrink until the packing rests with its walls in this band of σ0; the
/// servo then takes it to σ0, with friction (see `generate`). Not above σ0: unloading a packing
/// with friction opens its weakest contacts, and the floaters then cascade (measured on a 48 mm
/// cube handed over at 1.97 σ0: 298, 306, 462 floaters per round, 40% of the particles gone).
const HANDOVER: [f64; 2] = [0.2, 1.1];
/// Floater removal: at most this many rounds before the bonds, and as many after them.
const ROUNDS: u32 = 50;
/// Generation's servo: integral gain per check (see `settle`).
const INTEGRAL: f64 = 0.3;

/// The specimen's shape.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// A box with its minimum corner at the origin [m].
    Box { size: [f64; 3] },
    /// A cylinder along z with its base centre at the origin [m], cut from a box around it.
    Cylinder { radius: f64, height: f64 },
}

/// What to generate.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct GenerateSpec {
    pub material: Material,
    pub shape: Shape,
    /// Porosity the particles would have at full size in the initial box: sets N.
    pub porosity: f64,
    /// σ0 [Pa]: the isotropic stress the specimen is brought to (0.2 MPa for Castlegate,
    /// 20 kPa for SWS in the thesis).
    pub isotropic_stress: f64,
    pub seed: u64,
    /// Equilibrium: unbalanced-force ratio at most this (0.01).
    pub equilibrium_ratio: f64,
    /// Give up (with an error) after this many steps in all.
    pub max_steps: u64,
    pub servo: ServoSettings,
    /// Wall normal stiffness [N/m]; none: the stiffest particle's (4 R_max E_c).
    pub wall_stiffness: Option<f64>,
}

impl GenerateSpec {
    pub fn new(material: Material, shape: Shape, isotropic_stress: f64, seed: u64) -> GenerateSpec {
        GenerateSpec {
            material,
            shape,
            porosity: 0.35,
            isotropic_stress,
            seed,
            equilibrium_ratio: 0.01,
            max_steps: 200_000,
            servo: ServoSettings {
                relax: 0.5,
                max_speed: 1.0,
                interval: 20,
            },
            wall_stiffness: None,
        }
    }
}

/// What generation produced (the closing numbers of the run).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct GenerateReport {
    pub particles_placed: usize,
    pub particles: usize,
    pub floaters_removed: usize,
    pub contacts: usize,
    pub bonds: usize,
    pub bonded_fraction: f64,
    /// Porosity of the specimen (its box or cylinder, overlaps subtracted).
    pub porosity: f64,
    pub coordination: f64,
    pub mechanical_coordination: f64,
    /// Wall stresses at the end [Pa]: box σx, σy, σz; cylinder radial, axial, axial.
    pub stress: [f64; 3],
    pub unbalanced_ratio: f64,
    pub steps: u64,
    pub seconds: f64,
    /// Steps spent in each phase.
    pub phases: Vec<(String, u64)>,
    /// Specimen dimensions at the end: box size, or cylinder (radius, height, 0) [m].
    pub dimensions: [f64; 3],
    /// The grown radii over the drawn ones (U(R_min, R_max)): the growth stops at σ0, which
    /// the porosity asked for only estimates.
    pub radius_scale: f64,
    /// The stress inside the specimen, away from its walls (see `Interior`); none for a specimen
    /// too small to have such an interior.
    pub interior: Option<Interior>,
}

/// Stress in the interior of a specimen: the largest sphere about its centre whose surface stays
/// `INTERIOR_MARGIN` mean grain diameters from every wall. A flat wall orders and loosens the
/// grains next to it, and that layer carries less of the load parallel to the wall (measured on
/// the 80 mm drilling cube: the 2 mm next to each wall 18-22% less than the walls' stress), so
/// the interior carries a little more than the walls (~4δ/side, δ ≈ 0.4 mm): the figure a user
/// compares with the wall stress before taking the walls' stress for the rock's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interior {
    /// The sphere's centre and radius [m].
    pub center: [f64; 3],
    pub radius: f64,
    /// Particles whose centres lie in it.
    pub particles: usize,
    pub porosity: f64,
    /// The normal components σxx, σyy, σzz of its average stress (3.48) [Pa], compression
    /// positive.
    pub stress: [f64; 3],
    /// The wall stress each is compared with: a box's σx, σy, σz; a cylinder's radial, radial,
    /// axial.
    pub walls: [f64; 3],
}

impl Interior {
    /// stress / walls - 1, per component.
    pub fn excess(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| self.stress[k] / self.walls[k] - 1.0)
    }
}

/// The interior sphere keeps this many mean grain diameters from every wall...
pub const INTERIOR_MARGIN: f64 = 4.0;
/// ...and has at least this many in radius (~100 Castlegate grains), or there is none: a smaller
/// sphere's average is noise (the 18 mm cube's would be 2.5 mm with 10 grains: -19%, +5%, -39%
/// against the walls).
pub const INTERIOR_MIN_RADIUS: f64 = 3.0;

/// The interior sphere of a specimen whose walls are at `extent` (see `extent`), grains of mean
/// diameter `d`: None if its radius would be under `INTERIOR_MIN_RADIUS` diameters.
pub fn interior_sphere(shape: &Shape, extent: (DVec3, DVec3, f64), d: f64) -> Option<(DVec3, f64)> {
    let (a, b, rc) = extent;
    let (center, half) = match shape {
        Shape::Box { .. } => (0.5 * (a + b), 0.5 * (b - a).min_element()),
        Shape::Cylinder { .. } => (0.5 * (a + b), rc.min(0.5 * (b.z - a.z))),
    };
    let radius = half - INTERIOR_MARGIN * d;
    (radius >= INTERIOR_MIN_RADIUS * d).then_some((center, radius))
}

/// Generation's progress callback: phase name and steps so far.
pub type ProgressFn<'a> = &'a mut dyn FnMut(&str, u64);

/// Checkpoints of a generation in progress: one is handed to `write` at the first resume point
/// after `every_steps` steps or `every_seconds` of wall clock since the last (either; none:
/// never). `generate_from` continues from any of them bitwise as if never interrupted.
pub struct Checkpoints<'a> {
    pub every_steps: Option<u64>,
    pub every_seconds: Option<f64>,
    /// Receives each checkpoint: a state file of kind "checkpoint" whose info holds the
    /// generation's own state under "generation" (the CLI adds its own keys and saves it).
    pub write: &'a mut dyn FnMut(crate::state::State) -> Result<()>,
}

/// Where a generation stands, at one of its resume points (the loop heads of the growth and of
/// each servo phase). Floats are finite, so JSON (with serde_json's float_roundtrip) keeps them
/// bitwise.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "phase")]
pub enum At {
    /// Growth stage 0 (past jamming) or 1 (down to σ0), about to apply and relax scale `s`.
    Growth(GrowState),
    /// The floater rounds under the slow servo (rattlers out, friction on), in `round` with the
    /// servo's integral offsets; `removed` so far, rattlers included.
    Floaters {
        scale: f64,
        removed: usize,
        round: u32,
        offset: [f64; 3],
    },
    /// The bonded specimen's equilibrium, after `late` rounds of late floaters; `pairs` contacts
    /// the bonds were drawn from.
    Equilibrium {
        scale: f64,
        removed: usize,
        pairs: usize,
        late: u32,
        offset: [f64; 3],
    },
}

/// The growth's state at the head of its loop (see `grow`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GrowState {
    pub stage: usize,
    pub s: f64,
    /// The bracket: largest s read below the stage's target, smallest read above (f64::MAX:
    /// none yet).
    pub lo: f64,
    pub hi: f64,
    /// The last loaded reading (s, p), for the secant stiffness.
    pub last: Option<(f64, f64)>,
    /// The scale the radii have now (none: not applied in this stage yet).
    pub applied: Option<f64>,
}

impl GrowState {
    fn stage(stage: usize, s: f64) -> GrowState {
        GrowState {
            stage,
            s,
            lo: 0.0,
            hi: f64::MAX,
            last: None,
            applied: None,
        }
    }
}

/// What a generation checkpoint holds besides the simulation (its info's "generation").
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Resume {
    spec: GenerateSpec,
    steps: u64,
    phases: Vec<(String, u64)>,
    seconds: f64,
    at: At,
}

/// The section holding the drawn full-size radii.
const RADII_SECTION: &str = "generation_radii";

struct Run<'a> {
    spec: &'a GenerateSpec,
    steps: u64,
    phases: Vec<(String, u64)>,
    progress: ProgressFn<'a>,
    ckpt: Option<Checkpoints<'a>>,
    /// Steps and time at the last checkpoint (or the start).
    ckpt_steps: u64,
    ckpt_time: Instant,
    /// Wall-clock seconds of the runs this one continues, and this run's start.
    seconds_before: f64,
    t0: Instant,
    /// The drawn radii at full size (saved with each checkpoint).
    full: Vec<f64>,
}

impl Run<'_> {
    fn spend(&mut self, phase: &str, k: u64) -> Result<()> {
        self.steps += k;
        match self.phases.last_mut() {
            Some((p, n)) if p == phase => *n += k,
            _ => self.phases.push((phase.to_string(), k)),
        }
        (self.progress)(phase, self.steps);
        if self.steps > self.spec.max_steps {
            return Err(Error::NotConverged {
                stage: format!("generation ({phase})"),
                message: format!(
                    "no equilibrium within max_steps = {}; raise max_steps or the servo speed",
                    self.spec.max_steps
                ),
            });
        }
        Ok(())
    }

    fn seconds(&self) -> f64 {
        self.seconds_before + self.t0.elapsed().as_secs_f64()
    }

    /// At a resume point: hands a checkpoint to the writer when one is due.
    fn checkpoint(&mut self, sim: &Simulation, at: At) -> Result<()> {
        let seconds = self.seconds();
        let Some(c) = self.ckpt.as_mut() else {
            return Ok(());
        };
        let due = c.every_steps.is_some_and(|n| self.steps >= self.ckpt_steps + n)
            || c.every_seconds.is_some_and(|t| self.ckpt_time.elapsed().as_secs_f64() >= t);
        if !due {
            return Ok(());
        }
        let resume = Resume {
            spec: self.spec.clone(),
            steps: self.steps,
            phases: self.phases.clone(),
            seconds,
            at,
        };
        let info = serde_json::json!({ "generation": resume });
        let mut st = crate::state::State::of(&sim, "checkpoint", info)?;
        st.header.sections.push((RADII_SECTION.into(), 8 * self.full.len() as u64));
        st.data.push(self.full.iter().flat_map(|r| r.to_le_bytes()).collect());
        (c.write)(st)?;
        self.ckpt_steps = self.steps;
        self.ckpt_time = Instant::now();
        Ok(())
    }
}

/// Mean |resultant| over mean |contact force| of the live particles (SPEC §10).
pub fn unbalanced_ratio(sim: &Simulation) -> Result<f64> {
    let ps = sim.particles()?;
    let fs = sim.forces()?;
    let res: Vec<DVec3> = fs.iter().zip(&ps).filter(|(_, p)| !p.removed).map(|(f, _)| f.force).collect();
    let forces: Vec<DVec3> = crate::measure::pair_contacts(sim)?.iter().map(|c| c.force_on_j).collect();
    Ok(measure::unbalanced_force_ratio(&res, &forces))
}

/// Live particles with fewer than 3 contacts (ball-ball, ball-wall and intact bonds; a bond
/// where the surfaces do not touch is a connection of its own).
pub fn floaters(sim: &Simulation) -> Result<Vec<u32>> {
    use crate::engine::layout::{BOND_INTACT, WALL_BIT};
    let mut count = vec![0usize; sim.n_particles()];
    let mut touching = std::collections::BTreeSet::new();
    for c in sim.contacts()? {
        count[c.i as usize] += 1;
        if c.j & WALL_BIT == 0 {
            count[c.j as usize] += 1;
            touching.insert((c.i.min(c.j), c.i.max(c.j)));
        }
    }
    for b in sim.bonds()? {
        if b.state == BOND_INTACT && !touching.contains(&(b.i.min(b.j), b.i.max(b.j))) {
            count[b.i as usize] += 1;
            count[b.j as usize] += 1;
        }
    }
    let ps = sim.particles()?;
    Ok((0..count.len())
        .filter(|&i| !ps[i].removed && count[i] < 3)
        .map(|i| i as u32)
        .collect())
}

/// Floaters out, round after round, each after the packing has come to rest, from `round`
/// (with the servo's `offset`, both 0 but on resume); `removed` counts those out so far.
/// Returns the total removed.
fn remove_floaters(
    sim: &mut Simulation,
    ctl: &WallServo,
    run: &mut Run,
    scale: f64,
    mut removed: usize,
    (round, mut offset): (u32, [f64; 3]),
) -> Result<usize> {
    // each round comes to rest before the count: removing from a packing in motion cascades
    // (measured: all of 5,000 particles gone in 20 rounds of 500 steps)
    for round in round..ROUNDS {
        let at = |offset: [f64; 3]| At::Floaters {
            scale,
            removed,
            round,
            offset,
        };
        settle(sim, ctl, run, "floaters", run.spec.isotropic_stress, (0.02, 0.05), offset, &at)?;
        offset = [0.0; 3];
        let f = floaters(sim)?;
        if debug() {
            eprintln!(
                "floaters: {} of {} live",
                f.len(),
                sim.particles()?.iter().filter(|p| !p.removed).count()
            );
        }
        if f.is_empty() {
            break;
        }
        removed += f.len();
        sim.remove_particles(&f)?;
    }
    Ok(removed)
}

/// Cycles under servo until the ratio and the stresses are reached (checked every 10 intervals;
/// `limits` = (ratio, band of σ0)). The servo's targets carry an integral term, `INTEGRAL` × the
/// error per check, at most half of σ0, starting from `offset`: a packing this close to jamming
/// creeps, and the proportional servo alone then holds it short of σ0 for good (measured on
/// 6,700 Castlegate particles: at 0.75-0.8 σ0 for 7e4 steps). Each check is a resume point,
/// described by `at(offset)`.
#[allow(clippy::too_many_arguments)]
fn settle(
    sim: &mut Simulation,
    ctl: &WallServo,
    run: &mut Run,
    phase: &str,
    target: f64,
    (ratio, band): (f64, f64),
    mut offset: [f64; 3],
    at: &dyn Fn([f64; 3]) -> At,
) -> Result<([f64; 3], f64)> {
    let chunk = 10 * run.spec.servo.interval as u64;
    loop {
        run.checkpoint(sim, at(offset))?;
        let s = ctl.with_targets([0, 1, 2].map(|a| target + offset[a]))?.run(sim, chunk)?;
        run.spend(phase, chunk)?;
        let r = unbalanced_ratio(sim)?;
        if debug() {
            eprintln!("{phase} {}: stress {s:?} ratio {r:.4} offset {offset:?}", run.steps);
        }
        if r <= ratio && s.iter().all(|v| (v - target).abs() <= band * target) {
            return Ok((s, r));
        }
        for a in 0..3 {
            offset[a] = (offset[a] + INTEGRAL * (target - s[a])).clamp(-0.5 * target, 0.5 * target);
        }
    }
}

/// SPALL_DEBUG set: generation prints its progress in detail.
fn debug() -> bool {
    std::env::var_os("SPALL_DEBUG").is_some()
}

/// SPALL_DEBUG: the stress profile of a box specimen at a stage of its generation (`label`):
/// the normal components in boxes inset from its walls (by R_max and by 0.1-0.3 of its size)
/// against the wall stresses, and their porosity. With SPALL_PROFILE_SAVE=DIR, the state is also
/// saved there as `label.spall` (a state file `Simulation::restore` takes), to study the stage.
fn profile(sim: &Simulation, shape: &Shape, ctl: &WallServo, label: &str) -> Result<()> {
    if !debug() || !matches!(shape, Shape::Box { .. }) {
        return Ok(());
    }
    let ws = sim.walls()?;
    let wall = ctl.read(&ws)?;
    let (lo, hi, _) = extent(shape, &ws);
    let grains = crate::measure::grains(sim)?;
    let pairs = crate::measure::pair_contacts(sim)?;
    let res: Vec<DVec3> = sim.forces()?.iter().map(|f| f.force).collect();
    let side = (hi - lo).min_element();
    let r_max = sim.config().material.radius[1];
    // each normal component in `region` over the walls', in %, and its porosity
    let excess = |region: measure::Region| {
        let m = measure::measure_region(&region, &grains, &pairs, &res);
        let e = [0, 1, 2].map(|a| 100.0 * (m.stress.col(a)[a] / wall[a] - 1.0));
        (format!("{:+.1} {:+.1} {:+.1}%", e[0], e[1], e[2]), m.porosity)
    };
    let mut line = format!("profile {label}: walls {:.4e} {:.4e} {:.4e};", wall[0], wall[1], wall[2]);
    for d in [r_max, 0.1 * side, 0.2 * side, 0.3 * side] {
        let (e, n) = excess(measure::Region::Box {
            min: lo + DVec3::splat(d),
            max: hi - DVec3::splat(d),
        });
        line += &format!(" inset {:.1}mm: {e} n {n:.3} |", d * 1e3);
    }
    for f in [0.3, 0.4] {
        let (e, _) = excess(measure::Region::Sphere {
            center: 0.5 * (lo + hi),
            radius: f * side,
        });
        line += &format!(" sphere r = {f} side: {e} |");
    }
    eprintln!("{line}");
    if let Some(dir) = std::env::var_os("SPALL_PROFILE_SAVE") {
        let st = crate::state::State::of(&sim, "checkpoint", serde_json::json!({}))?;
        st.save(&std::path::Path::new(&dir).join(format!("{}.spall", label.replace(' ', "_"))))?;
    }
    Ok(())
}

/// Where a specimen's walls are now: a box's (lo, hi corners, 0), or a cylinder's (lo, hi on its
/// axis at the platens, radius).
fn extent(shape: &Shape, ws: &[crate::engine::WallState]) -> (DVec3, DVec3, f64) {
    match shape {
        Shape::Box { .. } => (
            DVec3::new(ws[0].point.x, ws[2].point.y, ws[4].point.z),
            DVec3::new(ws[1].point.x, ws[3].point.y, ws[5].point.z),
            0.0,
        ),
        Shape::Cylinder { .. } => (
            DVec3::new(0.0, 0.0, ws[1].point.z),
            DVec3::new(0.0, 0.0, ws[2].point.z),
            ws[0].radius,
        ),
    }
}

/// The walls of a specimen: a box [lo, hi], or a cylinder of `radius` along z from lo.z to hi.z.
fn walls_for(shape: &Shape, lo: DVec3, hi: DVec3, radius: f64, kw: f64) -> Vec<WallInit> {
    match shape {
        Shape::Box { .. } => box_walls(lo, hi, kw),
        Shape::Cylinder { .. } => vec![
            WallInit::cylinder(DVec3::ZERO, DVec3::Z, radius, kw),
            WallInit::plane(DVec3::new(0.0, 0.0, lo.z), -DVec3::Z, kw),
            WallInit::plane(DVec3::new(0.0, 0.0, hi.z), DVec3::Z, kw),
        ],
    }
}

/// Phase 2: the radii grow together, frictionless, inside the fixed walls, with the packing
/// relaxed to its energy minimum by FIRE at every size (the radius expansion of Potyondy &
/// Cundall 2004, as a compress-and-minimise jamming protocol). The radii first grow past
/// jamming, until the relaxed walls carry at least `COMPRESS` × σ0, then shrink until the
/// packing rests with its walls in the `HANDOVER` band of σ0 (the servo takes over).
/// Growing straight to σ0 does not work: a frictionless packing that close to jamming keeps
/// rearranging into denser ones and its stress keeps decaying (measured: 1,151 Castlegate
/// particles under FIRE, the stress falling from 3.4e5 to 1.8e5 Pa at a fixed size, over and
/// over for 1.7e5 steps, at porosity 0.46 instead of the thesis' 0.34), while a packing
/// decompressed from well above jamming keeps its contact network, and its stress is close to
/// linear in the radius scale s, p ≈ M ln(s / s_J), down to a few σ0.
///
/// Each change of s stops every particle; the packing then cycles until it carries no load or
/// comes to rest (unbalanced ratio ≤ `REST` with a steady stress, or `REST_CHUNKS` chunks)
/// before the stress is read. The change is a Newton step towards the stage's target (20 σ0,
/// then σ0), Δln s = (target − p) / M (a half step while compressing), M the secant stiffness of
/// the last two loaded readings kept within [M_a/50, M_a] of the affine stiffness
/// M_a = Σ_c k_n l_c² / (3V) of the live ball-ball contacts, at most `GROWTH_MAX`; while
/// decompressing, also inside the bracket of the largest s read below σ0 and the smallest read
/// above. While compressing, a packing above the target that is still relaxing relaxes on at
/// the same size.
/// The head of each pass of its loop is a resume point: `from` is where it starts (stage 0 at
/// s = 0.5 but on resume).
/// Returns s.
fn grow(sim: &mut Simulation, run: &mut Run, vol: f64, ctl: &WallServo, from: GrowState) -> Result<f64> {
    let spec = run.spec;
    let sigma0 = spec.isotropic_stress;
    let law = spec.material.contact;
    let chunk = 10 * spec.servo.interval as u64;
    let debug = debug();
    let full = run.full.clone();
    let mut g = from;
    for (stage, target) in [COMPRESS * sigma0, sigma0].into_iter().enumerate().skip(from.stage) {
        if stage != from.stage {
            g = GrowState::stage(stage, g.s);
        }
        let decompress = stage == 1;
        loop {
            run.checkpoint(sim, At::Growth(g))?;
            let GrowState {
                s,
                mut lo,
                mut hi,
                mut last,
                applied,
                ..
            } = g;
            let radii: Vec<f64> = full.iter().map(|r| r * s).collect();
            if applied != Some(s) {
                sim.set_radii(&radii, true)?;
            }
            g.applied = Some(s);
            let (mut ratio, mut k, mut steady) = (f64::INFINITY, 0, false);
            let mut sig;
            let mut p_last = f64::NAN;
            loop {
                sim.step(chunk)?;
                run.spend("growth", chunk)?;
                k += 1;
                sig = ctl.read(&sim.walls()?)?;
                let p = (sig[0] + sig[1] + sig[2]) / 3.0;
                if p < LOOSE * sigma0 {
                    break;
                }
                ratio = unbalanced_ratio(sim)?;
                // at rest, and the stress no longer drifting (a packing below jamming relaxes
                // with a small unbalanced force while its stress decays steadily)
                steady = (p - p_last).abs() <= STEADY * p_last;
                p_last = p;
                if (ratio <= REST && steady) || k >= REST_CHUNKS {
                    break;
                }
            }
            let p = (sig[0] + sig[1] + sig[2]) / 3.0;
            if debug {
                eprintln!(
                    "growth {}: s {s:.6} sig {:.4e} {:.4e} {:.4e} ratio {ratio:.3} ({k} chunks) [{lo:.6}, {}]",
                    run.steps,
                    sig[0],
                    sig[1],
                    sig[2],
                    if hi < f64::MAX { format!("{hi:.6}") } else { "-".into() }
                );
            }
            if decompress && ratio <= REST && steady && (HANDOVER[0] * sigma0..=HANDOVER[1] * sigma0).contains(&p) {
                // at rest in the `HANDOVER` band of σ0: the rest is the servo's, with friction
                // (see `generate`)
                return Ok(s);
            }
            if !decompress {
                if steady && ratio <= REST && p >= target {
                    // jammed well above σ0: now down to it
                    profile(sim, &spec.shape, ctl, "jammed")?;
                    break;
                }
                if p >= target {
                    // above the target but still relaxing: relax on at this size
                    continue;
                }
            }
            if p < target {
                lo = lo.max(s);
            } else {
                hi = hi.min(s);
            }
            let loaded = p >= LOOSE * sigma0;
            // the affine stiffness, when the contacts carry load (no readback while loose)
            let mut m = 0.0;
            if loaded {
                for c in sim.contacts()? {
                    if c.j & crate::engine::layout::WALL_BIT == 0 {
                        let (ra, rb) = (radii[c.i as usize], radii[c.j as usize]);
                        m += law.pair_affine_stiffness(ra, rb);
                    }
                }
                m /= 3.0 * vol;
            }
            let m_est = match last {
                Some((s1, p1)) if loaded && s != s1 => ((p - p1) / (s / s1).ln()).clamp(0.02 * m, m),
                _ => m,
            };
            last = if loaded { Some((s, p)) } else { None };
            // loose: the contacts are passing collisions, their stiffness says nothing
            let dl = if !loaded || m == 0.0 {
                GROWTH_MAX
            } else {
                let gain = if decompress { 1.0 } else { 0.5 };
                (gain * (target - p) / m_est).clamp(-GROWTH_MAX, GROWTH_MAX)
            };
            let mut next = (s * dl.exp()).min(SCALE_MAX);
            if decompress && (next >= hi || next <= lo) && lo > 0.0 && hi < f64::MAX {
                next = (lo * hi).sqrt();
            }
            if s >= SCALE_MAX && next >= s {
                let stage = if decompress {
                    "σ0"
                } else {
                    "the compression past jamming (20 σ0)"
                };
                return Err(Error::NotConverged {
                    stage: "generation".into(),
                    message: format!(
                        "the radii grew to {SCALE_MAX} × the drawn ones and the walls carry {p:.4e} Pa, under the {target:.4e} Pa of {stage}; lower the porosity (more particles)"
                    ),
                });
            }
            if hi / lo - 1.0 < 1e-7 {
                // the packing rearranged under the bracket: start it again from here
                (lo, hi) = (0.0, f64::MAX);
            }
            g = GrowState {
                stage,
                s: next,
                lo,
                hi,
                last,
                applied: Some(s),
            };
        }
    }
    unreachable!("the decompression stage returns")
}

/// Generates a specimen; `gpu` is cloned for each stage's simulation.
pub fn generate(gpu: &Gpu, spec: &GenerateSpec, progress: ProgressFn) -> Result<(Simulation, GenerateReport)> {
    generate_from(gpu, spec, progress, None, None)
}

/// `generate`, handing checkpoints to `checkpoints` as it goes, and continuing from `resume`
/// (one of those checkpoints) when given: the result is then bitwise the one a run never
/// interrupted gives. A checkpoint of another spec is refused.
pub fn generate_from<'a>(
    gpu: &Gpu,
    spec: &'a GenerateSpec,
    progress: ProgressFn<'a>,
    checkpoints: Option<Checkpoints<'a>>,
    resume: Option<&crate::state::State>,
) -> Result<(Simulation, GenerateReport)> {
    let mat = &spec.material;
    let [r0, r1] = mat.radius;
    if !(r0 > 0.0 && r1 >= r0) {
        return Err(Error::input(
            "material.radius",
            format!("must satisfy 0 < R_min <= R_max (got {:?})", mat.radius),
        ));
    }
    if !(spec.porosity > 0.0 && spec.porosity < 0.9) {
        return Err(Error::input("generate.porosity", format!("must be in (0, 0.9) (got {})", spec.porosity)));
    }
    if !(spec.isotropic_stress > 0.0) {
        return Err(Error::input(
            "generate.isotropic_stress",
            format!("must be > 0 (got {})", spec.isotropic_stress),
        ));
    }
    // placement: in the box, or in the square prism around the cylinder
    let (lo, hi) = match spec.shape {
        Shape::Box { size } => (DVec3::ZERO, DVec3::from_array(size)),
        Shape::Cylinder { radius, height } => (DVec3::new(-radius, -radius, 0.0), DVec3::new(radius, radius, height)),
    };
    let ext = hi - lo;
    if ext.min_element() < 4.0 * r1 {
        return Err(Error::input(
            "generate.shape",
            format!("the specimen ({:?} m) must be at least 4 R_max = {} m across", ext.to_array(), 4.0 * r1),
        ));
    }
    let prism = ext.x * ext.y * ext.z;
    let kw = spec.wall_stiffness.unwrap_or(mat.contact.particle_normal_stiffness(r1));
    let (radius, vol) = match spec.shape {
        Shape::Box { .. } => (0.0, prism),
        Shape::Cylinder { radius, height } => (radius, std::f64::consts::PI * radius * radius * height),
    };
    let servo_for = |settings: ServoSettings| -> Result<WallServo> {
        Ok(match spec.shape {
            Shape::Box { .. } => WallServo::Box(BoxServo::new(0, [spec.isotropic_stress; 3], settings)?),
            Shape::Cylinder { .. } => WallServo::Cylinder(CylinderServo::new(
                0,
                [1, 2],
                spec.isotropic_stress,
                AxialControl::Stress(spec.isotropic_stress),
                settings,
            )?),
        })
    };
    let settings = spec.servo;
    let sigma0 = spec.isotropic_stress;
    let now = Instant::now();
    let mut run = Run {
        spec,
        steps: 0,
        phases: Vec::new(),
        progress,
        ckpt: checkpoints,
        ckpt_steps: 0,
        ckpt_time: now,
        seconds_before: 0.0,
        t0: now,
        full: Vec::new(),
    };

    let (mut sim, mut at) = match resume {
        Some(st) => {
            let bad = |m: String| Error::corrupt("checkpoint", m);
            let r: Resume = serde_json::from_value(st.header.info["generation"].clone())
                .map_err(|e| bad(format!("not a generation checkpoint ({e})")))?;
            let same = serde_json::to_value(&r.spec).ok() == serde_json::to_value(spec).ok();
            if !same {
                return Err(bad(
                    "written by a generation of another specimen (material, shape, stress, seed or settings differ)".into(),
                ));
            }
            let radii = st.section(RADII_SECTION)?;
            run.full = radii.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
            (run.steps, run.phases, run.seconds_before) = (r.steps, r.phases, r.seconds);
            run.ckpt_steps = r.steps;
            (Simulation::restore(gpu.clone(), st)?, r.at)
        }
        None => {
            // N for the target porosity: E[r^3] of the uniform radius distribution
            let mean_r3 = if r1 > r0 {
                (r1.powi(4) - r0.powi(4)) / (4.0 * (r1 - r0))
            } else {
                r0.powi(3)
            };
            let n = ((1.0 - spec.porosity) * prism / (4.0 / 3.0 * std::f64::consts::PI * mean_r3)).round() as usize;
            // 1: random placement at half size (the packer only separates the few overlaps); a
            // cylinder keeps those inside it, and grows in its own walls, so it is never cut from
            // a loaded block (measured: cutting a 1,000-particle block left the cylinder wall
            // without load, and 1e5 steps of servo did not bring the packing back to rest)
            let half = crate::pack::dense_box(n, 0.5 * r0, 0.5 * r1, ext, spec.seed ^ 0x6E0E_5A7E);
            let half: Vec<ParticleInit> = half
                .into_iter()
                .map(|p| ParticleInit::new(p.pos + lo, p.radius))
                .filter(|p| match spec.shape {
                    Shape::Box { .. } => true,
                    Shape::Cylinder { radius, .. } => p.pos.truncate().length() + p.radius <= radius,
                })
                .collect();
            run.full = half.iter().map(|p| 2.0 * p.radius).collect();
            // created at the largest size the growth may reach, so that the grid fits it
            let particles: Vec<ParticleInit> = half.iter().map(|p| ParticleInit::new(p.pos, p.radius * 2.0 * SCALE_MAX)).collect();
            let walls = walls_for(&spec.shape, lo, hi, radius, kw);
            // frictionless until σ0 is reached and the rattlers are out (the friction then goes
            // on: see below)
            let mut frictionless = Material {
                bond: None,
                crushing: None,
                ..mat.clone()
            };
            frictionless.contact.set_friction(0.0);
            let cfg = SimConfig {
                material: frictionless,
                time_step: TimeStep::Auto { safety: 0.8, max: 1e-3 },
                steps_per_submit: spec.servo.interval,
                seed: spec.seed,
                ..Default::default()
            };
            let mut sim = Simulation::new(gpu.clone(), &particles, &walls, cfg)?;
            sim.set_minimiser(true)?;
            (sim, At::Growth(GrowState::stage(0, 0.5)))
        }
    };
    // near the target: a tenth of the speed, so the servo does not stir the packing
    let slow = servo_for(ServoSettings {
        max_speed: 0.1 * settings.max_speed,
        ..settings
    })?;

    // 2: growth in the fixed walls, past jamming and back to rest in the `HANDOVER` band of
    // σ0. Not to σ0 itself: that close to jamming the frictionless packing keeps rearranging
    // into denser ones, so that its stress at a fixed size decays and radius control thrashes
    // (measured on a 48 mm cube, 21,800 particles: 395 kPa at s = 0.990859, 45 kPa at the same s
    // 2.6e4 steps later, 4.6 MPa at s = 0.991877); under a servo at σ0 it kept rearranging too
    // (18 mm cube: ratio 0.02-0.2 for 1e5 steps).
    if let At::Growth(g) = at {
        let scale = grow(&mut sim, &mut run, vol, &servo_for(settings)?, g)?;
        profile(&sim, &spec.shape, &slow, "handover")?;
        // 4: the floaters of the frictionless packing at rest: rattlers, carrying nothing
        let rattlers = floaters(&sim)?;
        sim.remove_particles(&rattlers)?;
        // then the friction (SPEC §9 sets it after the bonds): a frictionless packing this close
        // to jamming does not stay jammed once its rattlers are gone (measured on 1,151
        // Castlegate particles: 207 rattlers out at ratio 0.009, then the wall stress decayed 1%
        // per 200 steps while the packing flowed, the ratio rising to 0.2-0.6); friction holds
        // the contact network
        sim.set_minimiser(false)?;
        sim.set_friction(mat.friction())?;
        at = At::Floaters {
            scale,
            removed: rattlers.len(),
            round: 0,
            offset: [0.0; 3],
        };
    }
    // 4 (cont.): floaters out, repeatedly
    if let At::Floaters {
        scale,
        removed,
        round,
        offset,
    } = at
    {
        let removed = remove_floaters(&mut sim, &slow, &mut run, scale, removed, (round, offset))?;
        profile(&sim, &spec.shape, &slow, "floaters out")?;
        // a compact simulation of the kept particles at their positions, walls where they are
        let ws = sim.walls()?;
        let kept: Vec<ParticleInit> = sim
            .particles()?
            .iter()
            .filter(|p| !p.removed)
            .map(|p| ParticleInit::new(p.pos, p.radius))
            .collect();
        let (lo, hi, radius) = extent(&spec.shape, &ws);
        let walls = walls_for(&spec.shape, lo, hi, radius, kw);
        let final_cfg = SimConfig {
            material: mat.clone(),
            ..sim.config().clone()
        };
        sim = Simulation::new(gpu.clone(), &kept, &walls, final_cfg)?;
        // 5: bonds on λ of the contacts (the friction is already on)
        let pairs: Vec<(u32, u32)> = {
            let pos: Vec<DVec3> = kept.iter().map(|p| p.pos).collect();
            let rad: Vec<f64> = kept.iter().map(|p| p.radius).collect();
            crate::rock::contact_pairs(&pos, &rad, mat.bond.map_or(0.0, |b| b.gap))
        };
        let bonds = match mat.bond.filter(|b| b.bonded_fraction > 0.0) {
            Some(b) => {
                let mut brng = crate::rock::stream(spec.seed, crate::rock::STREAM_BONDS);
                crate::rock::choose_bonds(&pairs, b.bonded_fraction, b.radius_multiplier, &mut brng)
            }
            None => Vec::new(),
        };
        sim.install_bonds(&bonds)?;
        at = At::Equilibrium {
            scale,
            removed,
            pairs: pairs.len(),
            late: 0,
            offset: [0.0; 3],
        };
    }
    let At::Equilibrium {
        scale,
        mut removed,
        pairs,
        mut late,
        mut offset,
    } = at
    else {
        unreachable!("the floater phase ends in the equilibrium phase")
    };
    // 6: equilibrium at σ0; stiffening and friction rearrange a few grains: any new floater goes
    // too, round after round
    let (stress, ratio) = loop {
        let at = |offset: [f64; 3]| At::Equilibrium {
            scale,
            removed,
            pairs,
            late,
            offset,
        };
        let (stress, ratio) = settle(
            &mut sim,
            &slow,
            &mut run,
            "equilibrium",
            sigma0,
            (spec.equilibrium_ratio, 0.01),
            offset,
            &at,
        )?;
        offset = [0.0; 3];
        let f = floaters(&sim)?;
        if f.is_empty() {
            break (stress, ratio);
        }
        if debug() {
            eprintln!("late floaters (round {late}): {}", f.len());
        }
        if late + 1 == ROUNDS {
            return Err(Error::NotConverged {
                stage: "generation".into(),
                message: format!("{} floaters are left after {ROUNDS} rounds of removal at equilibrium", f.len()),
            });
        }
        removed += f.len();
        sim.remove_particles(&f)?;
        late += 1;
    };

    profile(&sim, &spec.shape, &slow, "equilibrium")?;
    // the report
    let (a, b, rc) = extent(&spec.shape, &sim.walls()?);
    let (region, dimensions) = match spec.shape {
        Shape::Box { .. } => (measure::Region::Box { min: a, max: b }, (b - a).to_array()),
        Shape::Cylinder { .. } => (measure::Region::cylinder(a, rc, b.z - a.z), [rc, b.z - a.z, 0.0]),
    };
    let grains = crate::measure::grains(&sim)?;
    let contacts = crate::measure::pair_contacts(&sim)?;
    let cp: Vec<(usize, usize)> = contacts.iter().map(|c| (c.i, c.j)).collect();
    let porosity = measure::porosity(&region, &grains, &cp);
    let (coordination, mech) = measure::coordination_of(&grains, &cp);
    let m = spec.material.radius;
    let interior = match interior_sphere(&spec.shape, (a, b, rc), (m[0] + m[1]) * scale) {
        Some((center, radius)) => {
            let res: Vec<DVec3> = sim.forces()?.iter().map(|f| f.force).collect();
            let sphere = measure::Region::Sphere { center, radius };
            let mm = measure::measure_region(&sphere, &grains, &contacts, &res);
            Some(Interior {
                center: center.to_array(),
                radius,
                particles: mm.particles,
                porosity: mm.porosity,
                stress: [0, 1, 2].map(|k| mm.stress.col(k)[k]),
                walls: match spec.shape {
                    Shape::Box { .. } => stress,
                    Shape::Cylinder { .. } => [stress[0], stress[0], stress[1]],
                },
            })
        }
        None => None,
    };
    let report = GenerateReport {
        particles_placed: run.full.len(),
        particles: grains.iter().filter(|g| !g.removed).count(),
        floaters_removed: removed,
        contacts: cp.len(),
        bonds: sim.n_bonds(),
        bonded_fraction: if pairs == 0 { 0.0 } else { sim.n_bonds() as f64 / pairs as f64 },
        porosity,
        coordination,
        mechanical_coordination: mech,
        stress,
        unbalanced_ratio: ratio,
        steps: run.steps,
        seconds: run.seconds(),
        phases: run.phases,
        dimensions,
        radius_scale: scale,
        interior,
    };
    Ok((sim, report))
}
