//! Specimen generation (SPEC §9, thesis 4.2.1 and B.1) on the GPU engine, as phases that one
//! driver runs in order (`generate_from`), each from its resume point to the next one's:
//! 1. `place`: N particles at random at half their drawn radius (radii uniform in
//!    [R_min, R_max], N from the volume and the target porosity); a cylinder keeps those inside
//!    it and grows in its own walls.
//! 2. `grow_phase`: the radii grow together, frictionless, in the fixed walls, the packing
//!    relaxed to its energy minimum by FIRE at every size: past jamming (20 σ0), then back down
//!    until it rests with its walls at 0.2-1.1 σ0; its rattlers go and the friction goes on.
//! 3. `floaters_phase`: rounds of rest under a slow servo at σ0, removing the floaters (fewer
//!    than 3 contacts, walls included); a compact simulation of the kept particles.
//! 4. `bond_phase`: parallel bonds on exactly λ of the ball-ball contacts, α drawn per bond.
//! 5. `equilibrium_phase`: cycling under servo to equilibrium (unbalanced-force ratio ≤ 0.01,
//!    the thesis' criterion, and every wall within 1% of σ0), late floaters removed.
//! 6. `report`: porosity, coordination, the interior sphere's stress against the walls'.
//!
//! Every random choice comes from the seed. What was measured on the way to this protocol, and
//! where it departs from SPEC §9 and why, is in docs/generation.md.

mod phases;

use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::measure;
use crate::model::*;
use crate::servo::{AxialControl, BoxServo, CylinderServo, ServoSettings, WallServo};
use crate::Simulation;
use glam::DVec3;
use phases::*;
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
/// Growth: the radii first grow until the relaxed walls carry this many times σ0.
const COMPRESS: f64 = 20.0;
/// Growth: a stress that changed by at most this fraction over a chunk is steady.
const STEADY: f64 = 0.01;
/// Growth: the radii shrink until the packing rests with its walls in this band of σ0; the
/// servo then takes it to σ0, with friction. Not above σ0: unloading a frictional packing
/// cascades its floaters (docs/generation.md, "Grow").
const HANDOVER: [f64; 2] = [0.2, 1.1];
/// Growth: a decompression read in the `HANDOVER` band this many times in a row without coming
/// to rest is handed over restless: a frictionless packing this close to jamming can rearrange
/// at a fixed size for good, and friction and the servo bring it to rest instead
/// (docs/generation.md, "Grow").
const RESTLESS: u32 = 3;
/// Floater removal: at most this many rounds before the bonds, and as many after them.
const ROUNDS: u32 = 50;
/// Floater removal cascades when a round removes more than `CASCADE` times the fewest an
/// earlier round removed, and more than `CASCADE_MIN`: the packing is creeping, each removal
/// feeds it, and the rounds before the bonds stop (docs/generation.md, "Floaters").
const CASCADE: usize = 2;
const CASCADE_MIN: usize = 50;
/// Late floaters (after the bonds) stall when this many rounds in a row find no fewer than the
/// fewest an earlier round found, more than `CASCADE_MIN` each: the rounds stop, and those
/// floaters stay in the specimen as loose grains (the report's `loose`; docs/generation.md,
/// "Equilibrium").
const STALL: u32 = 3;
/// Generation's servo: integral gain per check (see `settle`).
const INTEGRAL: f64 = 0.3;

/// The specimen's shape.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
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
    /// The thesis' order (SPEC §9 step 5): the floaters of the frictionless packing at rest are
    /// peeled off at once, the bonds go on its contacts and only then the friction, with no
    /// cycling in between. Off (the default): the friction goes on once the rattlers are out,
    /// and rounds of rest under the servo at σ0 remove further floaters before the bonds
    /// (docs/generation.md, "Deviations").
    #[serde(default)]
    pub friction_after_bonds: bool,
    /// A cylinder cut from the interior of a block (SPEC §9 step 6): the block is a box this much
    /// [m] wider than the cylinder on every side, made as a bonded specimen at rest at σ0; the
    /// grains wholly inside the cylinder are kept with their bonds, the cut's floaters peeled
    /// off, and the cylinder comes to equilibrium at σ0 in a cylinder wall and two platens.
    /// None: the cylinder grows in its own walls, whose looser layer it keeps
    /// (docs/generation.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block_margin: Option<f64>,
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
            friction_after_bonds: false,
            block_margin: None,
        }
    }
}

/// What generation produced (the closing numbers of the run).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct GenerateReport {
    pub particles_placed: usize,
    pub particles: usize,
    pub floaters_removed: usize,
    /// Grains of the block left outside a cylinder cut from it (0 for a specimen grown in its
    /// own walls).
    #[serde(default)]
    pub cut_away: usize,
    /// Grains kept with fewer than 3 contacts (walls and bonds count) and no intact bond: a
    /// cut specimen keeps them, as the thesis' cut does; a specimen grown in its own walls has
    /// none (it removes them).
    #[serde(default)]
    pub loose: usize,
    pub contacts: usize,
    /// Intact bonds of the specimen's particles.
    pub bonds: usize,
    /// Bonds installed that went with a late floater removed after bonding.
    pub bonds_removed: usize,
    /// Bonds installed that broke while the bonded specimen settled to equilibrium (in
    /// bonds.csv with their mode): damage the specimen starts with.
    #[serde(default)]
    pub bonds_broken: usize,
    /// λ: bonds installed over the contacts at bonding.
    pub bonded_fraction: f64,
    /// Porosity of the specimen (its box or cylinder, overlaps subtracted).
    pub porosity: f64,
    pub coordination: f64,
    pub mechanical_coordination: f64,
    /// The bonded network: clusters, the largest one's share of the grains, bonds per grain.
    #[serde(default)]
    pub bonded_clusters: crate::measure::BondedClusters,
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
/// `INTERIOR_MARGIN` mean grain diameters from every wall. The layer along a flat wall carries
/// less of the load parallel to it, so the interior carries a little more than the walls
/// (docs/generation.md, "Report"): the figure a user compares with the wall stress before taking
/// the walls' stress for the rock's.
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
/// sphere's average is noise.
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

/// Where a generation stands, at one of its resume points (the start of each phase, and the
/// loop heads of the growth and of each servo phase). Floats are finite, so JSON (with serde_json's float_roundtrip) keeps them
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
        /// The fewest floaters an earlier round removed (absent: no round yet, or a checkpoint
        /// written before it was kept).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        fewest: Option<usize>,
    },
    /// The compact specimen of the kept particles, friction on, about to be bonded.
    Bond { scale: f64, removed: usize },
    /// The bonded specimen's equilibrium, after `late` rounds of late floaters; `pairs` contacts
    /// the bonds were drawn from.
    Equilibrium {
        scale: f64,
        removed: usize,
        pairs: usize,
        late: u32,
        offset: [f64; 3],
        /// The fewest late floaters a round found, and the rounds since in a row that found no
        /// fewer (absent: none yet, or a checkpoint written before they were kept).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        fewest: Option<usize>,
        #[serde(default, skip_serializing_if = "is_zero")]
        stalled: u32,
    },
}

fn is_zero(n: &u32) -> bool {
    *n == 0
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
    /// Readings in a row in the `HANDOVER` band without rest (absent from checkpoints written
    /// before it existed: 0).
    #[serde(default)]
    pub restless: u32,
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
            restless: 0,
        }
    }
}

/// How the decompression hands the packing to the servo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Handover {
    /// At rest in the band: its rattlers are counted at once.
    AtRest,
    /// In the band `RESTLESS` readings in a row without rest: rattlers are counted only once
    /// friction and the servo have brought it to rest.
    Restless,
}

/// The decompression's decision on a reading of mean wall stress `p` (σ0 `sigma0`), at rest or
/// not, after `restless` readings in a row in the band without rest: the handover, if any, and
/// the new count.
pub(super) fn handover(p: f64, sigma0: f64, at_rest: bool, restless: u32) -> (Option<Handover>, u32) {
    if !(HANDOVER[0] * sigma0..=HANDOVER[1] * sigma0).contains(&p) {
        return (None, 0);
    }
    if at_rest {
        return (Some(Handover::AtRest), 0);
    }
    let n = restless + 1;
    (if n >= RESTLESS { Some(Handover::Restless) } else { None }, n)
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
        let mut st = crate::state::State::of(sim, "checkpoint", info)?;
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
    unbalanced_ratio_of(sim, &sim.particles()?, &sim.forces()?)
}

/// `unbalanced_ratio` from the particles and forces a caller has read back already.
pub fn unbalanced_ratio_of(sim: &Simulation, ps: &[crate::engine::ParticleState], fs: &[crate::engine::ParticleForce]) -> Result<f64> {
    let res: Vec<DVec3> = fs.iter().zip(ps).filter(|(_, p)| !p.removed).map(|(f, _)| f.force).collect();
    let forces: Vec<DVec3> = crate::measure::pair_contacts(sim)?.iter().map(|c| c.force_on_j).collect();
    Ok(measure::unbalanced_force_ratio(&res, &forces))
}

/// Live particles with fewer than 3 contacts (ball-ball, ball-wall and intact bonds; a bond
/// where the surfaces do not touch is a connection of its own).
pub fn floaters(sim: &Simulation) -> Result<Vec<u32>> {
    let g = contact_graph(sim)?;
    let ps = sim.particles()?;
    Ok((0..ps.len())
        .filter(|&i| !ps[i].removed && g.walls[i] + g.links[i].len() < 3)
        .map(|i| i as u32)
        .collect())
}

/// The loose grains of a cut specimen (SPEC §9 step 6): as [`floaters`], but a grain that holds
/// an intact bond is cemented to its neighbour and is not one. A core cut from bonded rock
/// keeps its cemented surface grains whatever their contacts; the ≥ 3-contact rule alone eats
/// the cut surface layer by layer (docs/generation.md, "A cylinder cut from a block").
pub fn cut_floaters(sim: &Simulation) -> Result<Vec<u32>> {
    let g = contact_graph(sim)?;
    let ps = sim.particles()?;
    Ok((0..ps.len())
        .filter(|&i| !ps[i].removed && g.walls[i] + g.links[i].len() < 3 && g.bonded[i].is_empty())
        .map(|i| i as u32)
        .collect())
}

/// The cylinder wall of a cylinder cut from a block: the seventh, after the block's six (whose
/// z walls become its platens).
const CUT_WALL: usize = 6;

/// Which floaters a stage of a generation takes out.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rule {
    /// Those below 3 contacts now ([`floaters`]): a specimen grown in its own walls (the default
    /// baseline).
    Count,
    /// The whole cascade at once ([`peel_floaters`]): the block a cylinder is cut from, whose
    /// rounds would otherwise drip a few floaters each for dozens of rounds.
    Peel,
    /// The cylinder cut from it: at the cut, the cascade, keeping cemented grains
    /// (`phases::cut_cylinder`); after it, none: a cut keeps every grain, as the thesis' does
    /// (its loose grains, [`cut_floaters`], are counted in the report).
    Cut,
}

fn floaters_by(sim: &Simulation, rule: Rule) -> Result<Vec<u32>> {
    match rule {
        Rule::Count => floaters(sim),
        Rule::Peel => peel_floaters(sim),
        Rule::Cut => Ok(Vec::new()),
    }
}

/// The generation walls' normal stiffness: as given, or a largest grain's.
fn wall_stiffness(spec: &GenerateSpec) -> f64 {
    spec.wall_stiffness
        .unwrap_or(spec.material.contact.particle_normal_stiffness(spec.material.radius[1]))
}

/// The floaters of a packing that does not move: particles with fewer than 3 contacts (walls
/// and intact bonds count) are taken out of the contact graph, and their neighbours recounted,
/// until none is left (SPEC §9 step 4, "repeatedly", without cycling in between).
pub fn peel_floaters(sim: &Simulation) -> Result<Vec<u32>> {
    let ps = sim.particles()?;
    let out: Vec<bool> = ps.iter().map(|p| p.removed).collect();
    let g = contact_graph(sim)?;
    let peeled = peel(&g, false, out.clone());
    Ok((0..ps.len()).filter(|&i| peeled[i] && !out[i]).map(|i| i as u32).collect())
}

/// A simulation's contact graph.
struct Graph {
    /// Each particle's touching or bonded (intact) neighbours, once each (a bond whose surfaces
    /// do not touch is a connection of its own).
    links: Vec<Vec<u32>>,
    /// Each particle's neighbours through an intact bond.
    bonded: Vec<Vec<u32>>,
    /// The number of walls each particle touches.
    walls: Vec<usize>,
}

fn contact_graph(sim: &Simulation) -> Result<Graph> {
    use crate::engine::layout::{BOND_INTACT, WALL_BIT};
    let n = sim.n_particles();
    let mut links: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut bonded: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut walls = vec![0usize; n];
    let mut touching = std::collections::BTreeSet::new();
    let bonds = sim.bonds()?;
    for b in bonds.iter().filter(|b| b.state == BOND_INTACT) {
        bonded[b.i as usize].push(b.j);
        bonded[b.j as usize].push(b.i);
    }
    let pairs = sim
        .contacts()?
        .into_iter()
        .map(|c| (c.i, c.j))
        .chain(bonds.iter().filter(|b| b.state == BOND_INTACT).map(|b| (b.i, b.j)));
    for (i, j) in pairs {
        if j & WALL_BIT != 0 {
            walls[i as usize] += 1;
        } else if touching.insert((i.min(j), i.max(j))) {
            links[i as usize].push(j);
            links[j as usize].push(i);
        }
    }
    Ok(Graph { links, bonded, walls })
}

/// Peels a contact graph: from `out` (particles already out), takes out every particle with
/// fewer than 3 neighbours in or walls (and, `cemented`, no bonded neighbour in), round after
/// round in index order (deterministic), until none is left; returns who is out.
fn peel(g: &Graph, cemented: bool, mut out: Vec<bool>) -> Vec<bool> {
    let n = g.links.len();
    let live = |v: &Vec<u32>, out: &[bool]| v.iter().filter(|&&j| !out[j as usize]).count();
    let mut count: Vec<usize> = (0..n).map(|i| g.walls[i] + live(&g.links[i], &out)).collect();
    let mut bonds: Vec<usize> = (0..n).map(|i| if cemented { live(&g.bonded[i], &out) } else { 0 }).collect();
    loop {
        let round: Vec<usize> = (0..n).filter(|&i| !out[i] && count[i] < 3 && bonds[i] == 0).collect();
        if round.is_empty() {
            return out;
        }
        for &i in &round {
            out[i] = true;
        }
        for &i in &round {
            for &j in &g.links[i] {
                count[j as usize] = count[j as usize].saturating_sub(1);
            }
            if cemented {
                for &j in &g.bonded[i] {
                    bonds[j as usize] = bonds[j as usize].saturating_sub(1);
                }
            }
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
        let st = crate::state::State::of(sim, "checkpoint", serde_json::json!({}))?;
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

/// Generates a specimen; `gpu` is cloned for each stage's simulation.
pub fn generate(gpu: &Gpu, spec: &GenerateSpec, progress: ProgressFn) -> Result<(Simulation, GenerateReport)> {
    generate_from(gpu, spec, progress, None, None)
}

/// The generation settings a specimen cannot be made from, refused by field.
fn check(spec: &GenerateSpec) -> Result<()> {
    let mat = &spec.material;
    let [r0, r1] = mat.radius;
    if !(r0 > 0.0 && r1 >= r0) {
        return Err(Error::input(
            "material.radius",
            format!("must satisfy 0 < R_min <= R_max (got {:?})", mat.radius),
        ));
    }
    if !(spec.porosity > 0.0 && spec.porosity < 0.9) {
        return Err(Error::input(
            "generate.porosity",
            format!("must be in (0, 0.9) (got {})", spec.porosity),
        ));
    }
    if !(spec.isotropic_stress > 0.0) {
        return Err(Error::input(
            "generate.isotropic_stress",
            format!("must be > 0 (got {})", spec.isotropic_stress),
        ));
    }
    Ok(())
}

/// The most grains a generation places (a 1e8-grain box is ~40 GB of GPU state; the GPU's
/// storage bindings hold 4 GiB at most, 128 MiB on lavapipe).
pub const MAX_PLACED: f64 = 5e7;

/// E[r³] of radii uniform in [r0, r1].
pub(crate) fn mean_cube(r0: f64, r1: f64) -> f64 {
    if r1 > r0 {
        (r1.powi(4) - r0.powi(4)) / (4.0 * (r1 - r0))
    } else {
        r0.powi(3)
    }
}

/// How many grains the generation of `spec` places: its placement box (a box; a cylinder's
/// square prism, or the block it is cut from) at the target porosity.
pub fn placed_estimate(spec: &GenerateSpec) -> f64 {
    let [r0, r1] = spec.material.radius;
    let ext = match (spec.shape, spec.block_margin) {
        (Shape::Box { size }, _) => DVec3::from_array(size),
        (Shape::Cylinder { radius, height }, None) => DVec3::new(2.0 * radius, 2.0 * radius, height),
        (Shape::Cylinder { radius, height }, Some(m)) => DVec3::new(2.0 * (radius + m), 2.0 * (radius + m), height + 2.0 * m),
    };
    (1.0 - spec.porosity) * ext.x * ext.y * ext.z / (4.0 / 3.0 * std::f64::consts::PI * mean_cube(r0, r1))
}

/// The block a cylinder is cut from: a box around it, `block_margin` wider on every side, made
/// as a bonded specimen at rest at σ0 in this setup; then the cylinder is cut from it
/// (phases::cut_cylinder) and comes to rest in its own walls. `None` for a specimen grown in its
/// own walls.
fn block_setup<'g>(gpu: &'g Gpu, spec: &GenerateSpec) -> Result<Option<Setup<'g>>> {
    Ok(match (spec.shape, spec.block_margin) {
        (Shape::Cylinder { radius, height }, Some(m)) => {
            if !(m >= 0.0 && m.is_finite()) {
                return Err(Error::input("generate.block_margin", format!("must be >= 0 (got {m})")));
            }
            if spec.friction_after_bonds {
                return Err(Error::input(
                    "generate.block_margin",
                    "a cylinder is cut from its block in the default order only: leave out friction_after_bonds",
                ));
            }
            // the block about the cylinder's place (axis on z, base at z = 0), with the
            // cylinder's wall in it, out of every contact until the cut (its z walls become the
            // platens)
            let side = 2.0 * (radius + m);
            let cylinder = walls_for(&spec.shape, DVec3::ZERO, DVec3::new(0.0, 0.0, height), radius, wall_stiffness(spec));
            Some(Setup::new(
                gpu,
                spec,
                Shape::Box {
                    size: [side, side, height + 2.0 * m],
                },
                (DVec3::new(-radius - m, -radius - m, -m), [0, 0, 0]),
                cylinder[..1].to_vec(),
            )?)
        }
        (Shape::Box { .. }, Some(_)) => {
            return Err(Error::input("generate.block_margin", "only a cylinder is cut from a block"));
        }
        _ => None,
    })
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
    check(spec)?;
    let block = block_setup(gpu, spec)?;
    let index = if block.is_some() { [CUT_WALL, 4, 5] } else { [0, 1, 2] };
    let setup = Setup::new(gpu, spec, spec.shape, (DVec3::ZERO, index), Vec::new())?;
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
    // the stage's setup: the block's until the cylinder's walls take over
    let stage = |sim: &Simulation| -> Result<&Setup> {
        Ok(match &block {
            Some(b) if sim.raw_walls()?[CUT_WALL].enabled == 0 => b,
            _ => &setup,
        })
    };
    let (mut sim, mut at) = match resume {
        Some(st) => resume_from(gpu, spec, &mut run, st)?,
        None => place(block.as_ref().unwrap_or(&setup), &mut run)?,
    };
    // the driver: each phase runs from its resume point to the next phase's, where a checkpoint
    // is taken when one is due
    let settled = loop {
        run.checkpoint(&sim, at.clone())?;
        at = match at {
            At::Growth(g) => grow_phase(stage(&sim)?, &mut sim, &mut run, g)?,
            At::Floaters {
                scale,
                removed,
                round,
                offset,
                fewest,
            } => {
                let (next, compact) = floaters_phase(stage(&sim)?, &mut sim, &mut run, scale, removed, (round, offset, fewest))?;
                sim = compact;
                next
            }
            At::Bond { scale, removed } => bond_phase(&mut sim, &run, scale, removed)?,
            At::Equilibrium {
                scale,
                removed,
                pairs,
                late,
                offset,
                fewest,
                stalled,
            } => {
                let set = stage(&sim)?;
                let settled = equilibrium_phase(set, &mut sim, &mut run, (scale, removed, pairs), (late, offset, (fewest, stalled)))?;
                if set.rule != Rule::Peel {
                    break settled;
                }
                // the bonded block is at rest at σ0: the cylinder is cut from it
                profile(&sim, &set.shape, &set.slow, "block")?;
                let (pairs, floaters) = cut_cylinder(&setup, &mut sim, spec)?;
                if debug() {
                    eprintln!(
                        "cut: {} grains kept, {floaters} floaters of the cut peeled off",
                        sim.particles()?.iter().filter(|p| !p.removed).count()
                    );
                }
                At::Equilibrium {
                    scale,
                    removed: settled.removed + floaters,
                    pairs,
                    late: 0,
                    offset: [0.0; 3],
                    fewest: None,
                    stalled: 0,
                }
            }
        };
    };
    profile(&sim, &spec.shape, &setup.slow, "equilibrium")?;
    let report = report(&sim, &setup, &run, settled)?;
    Ok((sim, report))
}

/// What a generation knows before it starts and keeps to the end: where it places, the walls'
/// stiffness, the specimen's volume, its servos; for a stage of `shape` (a cylinder cut from a
/// block has two: the block's box, then the cylinder).
struct Setup<'g> {
    gpu: &'g Gpu,
    shape: Shape,
    /// The floaters this stage takes out.
    rule: Rule,
    /// This stage's walls: the first of a box's six; a cylinder's wall and platens.
    index: [usize; 3],
    /// The walls after its own, disabled.
    extra: Vec<WallInit>,
    /// The placement box (a cylinder's square prism), its extent and volume.
    lo: DVec3,
    hi: DVec3,
    ext: DVec3,
    prism: f64,
    /// The walls' stiffness, a cylinder's radius (0 for a box), the specimen's volume.
    kw: f64,
    radius: f64,
    vol: f64,
    /// The servo at σ0, and the same at a tenth of its speed (near the target).
    servo: WallServo,
    slow: WallServo,
}

impl<'g> Setup<'g> {
    /// A stage of `shape`: a box from `origin`; its walls at `index` (a box's six, a cylinder's
    /// wall and two platens: a cut cylinder's are the block's two z walls and a seventh), and
    /// `extra` walls after its own, out of every contact until they take over (the block's:
    /// the cut cylinder's wall).
    fn new(
        gpu: &'g Gpu,
        spec: &GenerateSpec,
        shape: Shape,
        (origin, index): (DVec3, [usize; 3]),
        extra: Vec<WallInit>,
    ) -> Result<Setup<'g>> {
        let [_, r1] = spec.material.radius;
        // placement: in the box, or in the square prism around the cylinder
        let (lo, hi) = match shape {
            Shape::Box { size } => (origin, origin + DVec3::from_array(size)),
            Shape::Cylinder { radius, height } => (DVec3::new(-radius, -radius, 0.0), DVec3::new(radius, radius, height)),
        };
        let ext = hi - lo;
        if ext.min_element() < 4.0 * r1 {
            return Err(Error::input(
                "generate.shape",
                format!(
                    "the specimen ({:?} m) must be at least 4 R_max = {} m across",
                    ext.to_array(),
                    4.0 * r1
                ),
            ));
        }
        let prism = ext.x * ext.y * ext.z;
        let kw = wall_stiffness(spec);
        let (radius, vol) = match shape {
            Shape::Box { .. } => (0.0, prism),
            Shape::Cylinder { radius, height } => (radius, std::f64::consts::PI * radius * radius * height),
        };
        let servo_for = |settings: ServoSettings| -> Result<WallServo> {
            Ok(match shape {
                Shape::Box { .. } => WallServo::Box(BoxServo::new(index[0], [spec.isotropic_stress; 3], settings)?),
                Shape::Cylinder { .. } => WallServo::Cylinder(CylinderServo::new(
                    index[0],
                    [index[1], index[2]],
                    spec.isotropic_stress,
                    AxialControl::Stress(spec.isotropic_stress),
                    settings,
                )?),
            })
        };
        let settings = spec.servo;
        Ok(Setup {
            gpu,
            shape,
            index,
            extra,
            rule: match (shape, spec.block_margin) {
                (_, None) => Rule::Count,
                (Shape::Box { .. }, Some(_)) => Rule::Peel,
                (Shape::Cylinder { .. }, Some(_)) => Rule::Cut,
            },
            lo,
            hi,
            ext,
            prism,
            kw,
            radius,
            vol,
            servo: servo_for(settings)?,
            // near the target: a tenth of the speed, so the servo does not stir the packing
            slow: servo_for(ServoSettings {
                max_speed: 0.1 * settings.max_speed,
                ..settings
            })?,
        })
    }
}

impl Setup<'_> {
    /// This stage's walls for a specimen [lo, hi] (a cylinder: of `radius`), then the extra.
    fn walls(&self, lo: DVec3, hi: DVec3, radius: f64) -> Vec<WallInit> {
        let mut w = walls_for(&self.shape, lo, hi, radius, self.kw);
        w.extend(self.extra.iter().cloned());
        w
    }

    /// A simulation of this stage: its extra walls out of every contact.
    fn simulation(&self, particles: &[ParticleInit], walls: &[WallInit], cfg: SimConfig) -> Result<Simulation> {
        let mut sim = Simulation::new(self.gpu.clone(), particles, walls, cfg)?;
        for k in walls.len() - self.extra.len()..walls.len() {
            sim.set_wall_enabled(k, false)?;
        }
        Ok(sim)
    }

    /// This stage's own walls among a simulation's, in `walls_for`'s order.
    fn own(&self, ws: &[crate::engine::WallState]) -> Vec<crate::engine::WallState> {
        match self.shape {
            Shape::Box { .. } => ws[self.index[0]..self.index[0] + 6].to_vec(),
            Shape::Cylinder { .. } => self.index.iter().map(|&k| ws[k]).collect(),
        }
    }
}

/// The end of the equilibrium phase: the walls' stresses, the ratio, and what the report counts.
struct Settled {
    stress: [f64; 3],
    ratio: f64,
    scale: f64,
    removed: usize,
    pairs: usize,
}

/// Continues a generation from a checkpoint of the same specimen.
fn resume_from(gpu: &Gpu, spec: &GenerateSpec, run: &mut Run, st: &crate::state::State) -> Result<(Simulation, At)> {
    let bad = |m: String| Error::corrupt("checkpoint", m);
    let r: Resume =
        serde_json::from_value(st.header.info["generation"].clone()).map_err(|e| bad(format!("not a generation checkpoint ({e})")))?;
    // the step budget may have been raised since (the error that stops a generation asks for it)
    let unbudgeted = |s: &GenerateSpec| serde_json::to_value(GenerateSpec { max_steps: 0, ..s.clone() }).ok();
    let same = unbudgeted(&r.spec) == unbudgeted(spec);
    if !same {
        return Err(bad(
            "written by a generation of another specimen (material, shape, stress, seed or settings differ)".into(),
        ));
    }
    let radii = st.section(RADII_SECTION)?;
    if radii.len() % 8 != 0 {
        return Err(bad(format!("the drawn radii are {} bytes, not a whole number of f64", radii.len())));
    }
    run.full = radii.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
    (run.steps, run.phases, run.seconds_before) = (r.steps, r.phases, r.seconds);
    run.ckpt_steps = r.steps;
    Ok((Simulation::restore(gpu.clone(), st)?, r.at))
}

#[cfg(test)]
mod tests {
    use super::{handover, peel, Graph, GrowState, Handover};

    /// The decompression's handover on readings at σ0 0.2 MPa: at rest in the band at once;
    /// restless in it on the third reading in a row and not before; a reading out of the band,
    /// at rest or not, starts the count again.
    #[test]
    fn a_decompression_restless_in_the_band_is_handed_over_on_its_third_reading() {
        let s0 = 2e5;
        assert_eq!(handover(0.5 * s0, s0, true, 0), (Some(Handover::AtRest), 0));
        assert_eq!(handover(0.5 * s0, s0, true, 2), (Some(Handover::AtRest), 0));
        assert_eq!(handover(0.5 * s0, s0, false, 0), (None, 1));
        assert_eq!(handover(0.7 * s0, s0, false, 1), (None, 2));
        assert_eq!(handover(0.4 * s0, s0, false, 2), (Some(Handover::Restless), 3));
        assert_eq!(handover(1.2 * s0, s0, false, 2), (None, 0));
        assert_eq!(handover(0.1 * s0, s0, true, 2), (None, 0));
        // the band's edges are in it
        assert_eq!(handover(0.2 * s0, s0, true, 0).0, Some(Handover::AtRest));
        assert_eq!(handover(1.1 * s0, s0, true, 0).0, Some(Handover::AtRest));
    }

    /// The floater rounds stop on a cascade: more than twice the fewest an earlier round
    /// removed, and more than 50; never on the first round, nor on a small count's noise.
    #[test]
    fn floater_rounds_stop_on_a_round_past_twice_the_fewest_and_fifty() {
        use super::phases::floater_round;
        let cascading = |n, fewest| floater_round(n, fewest).0;
        assert!(!cascading(30_360, None), "the first round");
        assert!(!cascading(1_137, Some(30_360)));
        assert!(!cascading(112, Some(56)), "twice the fewest is not yet a cascade");
        assert!(cascading(113, Some(56)));
        assert!(!cascading(40, Some(1)), "a small count's noise (33 mm cube: 35, 6, 1, 4)");
        assert!(cascading(51, Some(1)));
        assert!(!cascading(50, Some(1)));
        // the full-size slab (2026-12-22): 56 at the fewest, then 60, 76, 96, 94, 112, 127
        let seq = [1_137, 460, 238, 164, 148, 106, 70, 57, 57, 56, 60, 60, 76, 96, 94, 112, 127];
        let mut fewest = None;
        let stop = seq.iter().position(|&n| {
            let (c, next) = floater_round(n, fewest);
            fewest = next;
            c
        });
        assert_eq!(stop, Some(16), "stops on the round of 127");
    }

    /// Late floaters stall on the third round in a row that finds no fewer than the fewest,
    /// more than 50 each; a fall starts the count again, and small counts never stall.
    #[test]
    fn late_floaters_stall_on_three_rounds_in_a_row_without_a_fall() {
        use super::phases::late_count;
        let run = |seq: &[usize]| {
            let (mut fewest, mut stalled) = (None, 0);
            seq.iter().position(|&n| {
                (fewest, stalled) = late_count(n, fewest, stalled);
                stalled >= super::STALL
            })
        };
        // the full-size slab (2026-12-22)
        assert_eq!(run(&[769, 498, 454, 520, 532, 539, 560]), Some(5));
        assert_eq!(run(&[769, 498, 454, 520, 453, 532, 539]), None, "a fall starts it again");
        assert_eq!(run(&[769, 498, 454, 520, 453, 532, 539, 600]), Some(7));
        assert_eq!(run(&[20, 3, 20, 20, 20, 20, 3, 1]), None, "a cut block's drip of 3-20 a round");
        assert_eq!(run(&[100, 51, 51, 51, 51]), Some(4));
    }

    /// A growth checkpoint written before the restless count existed resumes with the count at 0.
    #[test]
    fn a_growth_state_without_a_restless_count_reads_as_zero() {
        let g: GrowState =
            serde_json::from_str(r#"{"stage":1,"s":0.99256,"lo":0.99,"hi":0.993,"last":[0.99256,1.1e5],"applied":0.99256}"#).unwrap();
        assert_eq!(g.restless, 0);
        assert_eq!(g.last, Some((0.99256, 1.1e5)));
    }

    /// A hand-made graph: a triangle 0-1-2 with a wall each (3 or more links each), grain 3 touching 0
    /// and bonded to 4, grain 4 touching 3 alone. The plain peel takes 4 (1 link), then 3 (down
    /// to 1); the cemented peel keeps both (they hold a bond), and takes 5, which touches 3 alone.
    #[test]
    fn a_cemented_peel_keeps_bonded_grains_and_peels_the_rest() {
        let links: Vec<Vec<u32>> = vec![vec![1, 2, 3], vec![0, 2], vec![0, 1], vec![0, 4, 5], vec![3], vec![3]];
        let bonded: Vec<Vec<u32>> = vec![vec![], vec![], vec![], vec![4], vec![3], vec![]];
        let g = Graph {
            links,
            bonded,
            walls: vec![1, 1, 1, 0, 0, 0],
        };
        let out = |v: Vec<bool>| (0..v.len()).filter(|&i| v[i]).collect::<Vec<_>>();
        assert_eq!(out(peel(&g, false, vec![false; 6])), [3, 4, 5]);
        assert_eq!(out(peel(&g, true, vec![false; 6])), [5]);
        // already out: a cemented grain whose partner is out is cemented no more
        let mut gone = vec![false; 6];
        gone[4] = true;
        assert_eq!(out(peel(&g, true, gone)), [3, 4, 5]);
    }
}
