//! What a scenario file may say: every object is closed to unknown keys.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub material: MaterialSpec,
    pub particles: ParticleSource,
    #[serde(default)]
    pub groups: BTreeMap<String, GroupSpec>,
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    #[serde(default)]
    pub gravity: [f64; 3],
    #[serde(default)]
    pub time_step: Option<TimeStepSpec>,
    #[serde(default)]
    pub skin: Option<f64>,
    pub steps: u64,
    #[serde(default = "default_spb")]
    pub steps_per_submit: u32,
    #[serde(default)]
    pub output: OutputSpec,
    /// Host servo control of the walls (SPEC §8).
    #[serde(default)]
    pub servo: Option<ServoSpec>,
    /// Write a checkpoint every this many steps (a multiple of output.history_every).
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// Write a checkpoint at the first history row after this many minutes since the last.
    #[serde(default)]
    pub checkpoint_minutes: Option<f64>,
}

/// `"material": "castlegate"`, or an object of `Material` fields, optionally with
/// `"base": "castlegate"` whose fields it overrides.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum MaterialSpec {
    Named(String),
    Fields(serde_json::Map<String, serde_json::Value>),
}

impl<'de> Deserialize<'de> for MaterialSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::String(s) => Ok(MaterialSpec::Named(s)),
            serde_json::Value::Object(m) => Ok(MaterialSpec::Fields(m)),
            v => Err(serde::de::Error::custom(format!(
                "expected a material's name (\"castlegate\") or an object of its fields, found {v}"
            ))),
        }
    }
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec::Fields(Default::default())
    }
}

/// Servo control in a scenario.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    #[serde(flatten)]
    pub kind: ServoKind,
    #[serde(default)]
    pub settings: crate::servo::ServoSettings,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ServoKind {
    /// Six box walls from `first_wall` (order x-, x+, y-, y+, z-, z+), stresses σx, σy, σz [Pa].
    Box {
        #[serde(default)]
        first_wall: usize,
        stress: [f64; 3],
    },
    /// A cylinder wall at a confining pressure and two platens.
    Cylinder {
        wall: usize,
        platens: [usize; 2],
        pressure: f64,
        axial: crate::servo::AxialControl,
    },
}

/// A `generate` scenario (SPEC §9): makes a specimen file instead of running a test.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateScenario {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub material: MaterialSpec,
    pub generate: GenerateSection,
    /// Write a checkpoint (OUT/checkpoint.spall) at the first resume point after this many
    /// steps since the last...
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// ...or this many minutes (default 10, when neither is given; 0: none).
    #[serde(default)]
    pub checkpoint_minutes: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSection {
    pub shape: crate::generate::Shape,
    /// σ0 [Pa].
    pub isotropic_stress: f64,
    #[serde(default)]
    pub porosity: Option<f64>,
    #[serde(default)]
    pub equilibrium_ratio: Option<f64>,
    #[serde(default)]
    pub max_steps: Option<u64>,
    #[serde(default)]
    pub servo: Option<crate::servo::ServoSettings>,
    #[serde(default)]
    pub wall_stiffness: Option<f64>,
    /// Bonds on the frictionless packing, then the friction (the thesis' order).
    #[serde(default)]
    pub friction_after_bonds: Option<bool>,
    /// A cylinder cut from a block this much wider on every side [m].
    #[serde(default)]
    pub block_margin: Option<f64>,
}

fn default_spb() -> u32 {
    100
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum ParticleSource {
    /// A specimen (or checkpoint) file: particles, bonds and walls as they were saved.
    Specimen(PathBuf),
    Csv(PathBuf),
    List(Vec<ParticleSpec>),
    DenseBox(DenseBoxSpec),
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    pub pos: [f64; 3],
    pub radius: f64,
    #[serde(default)]
    pub vel: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    #[serde(default)]
    pub group: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenseBoxSpec {
    pub count: usize,
    pub radius: [f64; 2],
    #[serde(default = "default_phi")]
    pub solid_fraction: f64,
    #[serde(default)]
    pub origin: [f64; 3],
}

fn default_phi() -> f64 {
    0.5
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    /// Fixed in place (velocity zero).
    #[serde(default)]
    pub fixed: bool,
    /// Driven at this velocity [m/s].
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum WallGeometry {
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
    },
    Cylinder {
        point: [f64; 3],
        axis: [f64; 3],
        radius: f64,
    },
    Box {
        min: [f64; 3],
        max: [f64; 3],
    },
    /// A box around the particles' bounding box, `margin` [m] beyond it on every side.
    BoxFit {
        margin: f64,
    },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    #[serde(flatten)]
    pub geometry: WallGeometry,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub radial_velocity: f64,
    /// Box only: the walls move inward at this strain rate [1/s] (each at rate × half-size); one
    /// number for every axis or one per axis, `[x, y, z]`.
    #[serde(default)]
    pub strain_rate: StrainRate,
    /// Box only: the axes whose pair of walls is made, e.g. "z" for two platens (default "xyz").
    #[serde(default)]
    pub faces: Option<String>,
    #[serde(default)]
    pub stiffness: Option<f64>,
    #[serde(default)]
    pub shear_stiffness: Option<f64>,
    #[serde(default)]
    pub friction: f64,
}

#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum StrainRate {
    Same(f64),
    PerAxis([f64; 3]),
}

impl<'de> Deserialize<'de> for StrainRate {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        let axes = v.as_array().filter(|a| a.len() == 3).and_then(|a| {
            let f: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
            (f.len() == 3).then(|| [f[0], f[1], f[2]])
        });
        match (v.as_f64(), axes) {
            (Some(r), _) => Ok(StrainRate::Same(r)),
            (_, Some(a)) => Ok(StrainRate::PerAxis(a)),
            _ => Err(serde::de::Error::custom(format!(
                "expected a strain rate [1/s]: one number, or one per axis [x, y, z]; found {v}"
            ))),
        }
    }
}

impl Default for StrainRate {
    fn default() -> Self {
        StrainRate::Same(0.0)
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum TimeStepSpec {
    Fixed(f64),
    Auto { safety: f64, max: f64 },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    #[serde(default = "default_history")]
    pub history_every: u64,
    /// Particle indices whose position, velocity and spin go into the history.
    #[serde(default)]
    pub track: Vec<usize>,
    /// Groups whose total force goes into the history.
    #[serde(default)]
    pub group_forces: Vec<String>,
    /// Write the final state as particles.csv.
    #[serde(default = "yes")]
    pub particles: bool,
    /// Regions whose porosity, coordination, average stress and unbalanced-force ratio go into
    /// the history (SPEC §10).
    #[serde(default)]
    pub regions: Vec<RegionSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    pub name: String,
    #[serde(flatten)]
    pub shape: RegionShape,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum RegionShape {
    Sphere { center: [f64; 3], radius: f64 },
    Box { min: [f64; 3], max: [f64; 3] },
}

fn default_history() -> u64 {
    100
}
fn yes() -> bool {
    true
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            history_every: 100,
            track: Vec::new(),
            group_forces: Vec::new(),
            particles: true,
            regions: Vec::new(),
        }
    }
}

/// A triaxial (or, at σ3 = 0, unconfined) compression programme on a cylinder specimen (SPEC
/// §11; thesis 4.3, B.2): for each confinement, the specimen is consolidated to σ3 by the
/// cylinder wall's servo and the platens, then loaded by the platens at a constant axial strain
/// rate while the wall holds σ3. At σ3 = 0 the lateral wall is taken away: a UCS has none.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriaxialScenario {
    #[serde(default)]
    pub name: String,
    pub triaxial: TriaxialSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriaxialSpec {
    /// The cylinder specimen: a file (`spall run` of a `generate` scenario with a cylinder
    /// shape writes one), or `{"generate": "file.json"}` to make it first; paths relative to the
    /// scenario file.
    pub specimen: SpecimenSpec,
    /// σ3 [Pa] of each test, run in this order; 0 is a UCS.
    pub confining: Vec<f64>,
    /// Axial strain rate of the platens [1/s], of the height after consolidation.
    #[serde(default = "default_axial_rate")]
    pub strain_rate: f64,
    /// The test ends at this axial strain...
    #[serde(default = "default_axial_max")]
    pub axial_strain_max: f64,
    /// ...or once the deviator σ1 - σ3 has fallen this fraction below its peak (the residual
    /// reached).
    #[serde(default = "default_drop")]
    pub stop_after_drop: f64,
    /// Consolidation to σ3: the stresses within this fraction of σ3 (and 1 kPa)...
    #[serde(default = "default_consolidation_tolerance")]
    pub consolidation_tolerance: f64,
    /// ...within this many steps, or the test stops with an error.
    #[serde(default = "default_consolidation_steps")]
    pub consolidation_steps: u64,
    /// Steps between history rows (and platen updates).
    #[serde(default = "default_triaxial_rows")]
    pub history_every: u64,
    #[serde(default = "default_steps_per_submit")]
    pub steps_per_submit: u32,
    /// The cylinder wall's servo.
    #[serde(default)]
    pub servo: crate::servo::ServoSettings,
    /// Micro-parameters changed on the specimen before its tests (a sweep or a calibration
    /// varies them without generating a new specimen).
    #[serde(default)]
    pub material: Option<MaterialEdit>,
    /// Density scaling (SPEC §7): masses scaled so that the time step reaches this [s]. The
    /// summary reports the mass factor and the time step; the kinetic-to-strain energy check
    /// says whether the test stayed quasi-static with the heavier grains.
    #[serde(default)]
    pub density_scaling: Option<DensityScaling>,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityScaling {
    /// The time step to reach [s]; masses are scaled by (Δt_target / Δt)², never below 1.
    pub time_step: f64,
}

/// The micro-parameters a programme may change on a made specimen; the rest (sizes, density,
/// the bond network and the bonds' stiffness) are the specimen's. Changing E_c after the bonds
/// are installed changes the locked-in contact forces with it, which the thesis' regeneration
/// for each E_c does not: the consolidation to σ3 re-balances them before loading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialEdit {
    /// E_c [Pa].
    #[serde(default)]
    pub contact_modulus: Option<f64>,
    /// k_n/k_s of every contact.
    #[serde(default)]
    pub contact_stiffness_ratio: Option<f64>,
    /// μ between grains.
    #[serde(default)]
    pub friction: Option<f64>,
    /// Ē_pb [Pa] and k̄n/k̄s of every bond.
    #[serde(default)]
    pub bond_modulus: Option<f64>,
    #[serde(default)]
    pub bond_stiffness_ratio: Option<f64>,
    /// λ and the α range [α_min, α_max]: either takes the specimen's bonds out and installs a
    /// new network on its contacts (`rock::choose_bonds_nested`, seeded by the specimen's seed),
    /// force-free; the consolidation to σ3 loads it.
    #[serde(default)]
    pub bonded_fraction: Option<f64>,
    #[serde(default)]
    pub bond_radius_multiplier: Option<[f64; 2]>,
    /// Both bond strengths times this factor (after `bond_normal_strength` and
    /// `bond_shear_strength` when given): the thesis' 30% / 50% / 150% strengths.
    #[serde(default)]
    pub bond_strength_scale: Option<f64>,
    /// S̄n and S̄s [Pa] of every bond.
    #[serde(default)]
    pub bond_normal_strength: Option<f64>,
    #[serde(default)]
    pub bond_shear_strength: Option<f64>,
    /// σ_crush [Pa] of every grain.
    #[serde(default)]
    pub crushing_strength: Option<f64>,
    /// The crushing recovery's n_min (default 0.2) and local-porosity sphere radius in grain
    /// diameters (default 1.5), SPEC §6.
    #[serde(default)]
    pub crushing_porosity_min: Option<f64>,
    #[serde(default)]
    pub crushing_porosity_radius: Option<f64>,
}

fn default_axial_rate() -> f64 {
    1.0
}
fn default_axial_max() -> f64 {
    0.02
}
fn default_drop() -> f64 {
    0.3
}
fn default_consolidation_tolerance() -> f64 {
    0.02
}
fn default_consolidation_steps() -> u64 {
    200_000
}
fn default_triaxial_rows() -> u64 {
    200
}
fn default_steps_per_submit() -> u32 {
    100
}

/// Where a programme's specimen comes from.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum SpecimenSpec {
    File(PathBuf),
    Generate(GenerateRef),
}

impl<'de> Deserialize<'de> for SpecimenSpec {
    /// A path, or `{"generate": path}`; anything else is refused saying which of the two it
    /// is not (serde's own untagged error names neither).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let forms = "a specimen file's path, or {\"generate\": \"file.json\"}";
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::String(s) => Ok(SpecimenSpec::File(PathBuf::from(s))),
            serde_json::Value::Object(m) => {
                if let Some(k) = m.keys().find(|k| k.as_str() != "generate") {
                    return Err(D::Error::custom(format!("unknown field `{k}`: expected {forms}")));
                }
                match m.get("generate") {
                    Some(serde_json::Value::String(g)) => Ok(SpecimenSpec::Generate(GenerateRef {
                        generate: PathBuf::from(g),
                    })),
                    Some(v) => Err(D::Error::custom(format!(
                        "generate: expected a generate scenario's path, found {v}"
                    ))),
                    None => Err(D::Error::custom(format!("an empty object: expected {forms}"))),
                }
            }
            v => Err(D::Error::custom(format!("expected {forms}, found {v}"))),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateRef {
    /// A `generate` scenario with a cylinder shape, run into OUT/specimen first.
    pub generate: PathBuf,
}

/// The elastic wellbore (SPEC §11; thesis 5.3.1): a slab specimen under σH (x), σh (y) and σv
/// (z, along the hole) held by the box servo, its bonds made unbreakable and crushing off, a hole
/// drilled along z through its centre; once in equilibrium the stresses on rings of sectors
/// around the hole against Kirsch's field (Appendix A).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WellboreScenario {
    #[serde(default)]
    pub name: String,
    pub wellbore: WellboreSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WellboreSpec {
    /// A box (slab) specimen, or `{"generate": "file.json"}` with a box shape.
    pub specimen: SpecimenSpec,
    /// σH, σh, σv [Pa], along x, y and z (the hole's axis).
    pub stress: [f64; 3],
    /// The hole's radius [m]; at most a quarter of the slab's smaller side.
    pub hole_radius: f64,
    /// Micro-parameters changed on the slab before loading (breakage and crushing stay off).
    #[serde(default)]
    pub material: Option<MaterialEdit>,
    /// Width of each measurement ring [m] (default: the largest particle diameter)...
    #[serde(default)]
    pub ring_width: Option<f64>,
    /// ...and how many, from the hole's wall outward.
    #[serde(default = "default_rings")]
    pub rings: usize,
    /// Angular width of each ring's sectors [degrees], centred on 0°, 45°, ... 315°.
    #[serde(default = "default_sector")]
    pub sector_deg: f64,
    /// Poisson's ratio for Kirsch's σzz only (σrr, σθθ do not depend on it): Table 6.1's 0.17
    /// for Castlegate by default.
    #[serde(default = "default_poisson")]
    pub poisson: f64,
    /// Equilibrium: the unbalanced-force ratio at most this, and the wall stresses within 1%.
    #[serde(default = "default_eq_ratio")]
    pub equilibrium_ratio: f64,
    /// Steps allowed for each equilibrium (before and after drilling).
    #[serde(default = "default_wellbore_steps")]
    pub max_steps: u64,
    #[serde(default = "default_steps_per_submit")]
    pub steps_per_submit: u32,
    #[serde(default)]
    pub servo: crate::servo::ServoSettings,
    /// Checkpoints (OUT/checkpoint.spall, for `--resume`) every this many steps...
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// ...and every this many minutes (0: never).
    #[serde(default = "default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
}

fn default_rings() -> usize {
    4
}
fn default_sector() -> f64 {
    30.0
}
fn default_eq_ratio() -> f64 {
    0.01
}
fn default_wellbore_steps() -> u64 {
    300_000
}
fn default_poisson() -> f64 {
    0.17
}

/// A Mohr–Coulomb strength for an analytical comparison (Risnes' plastic zone).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Strength {
    /// C [Pa].
    pub cohesion: f64,
    /// φ [degrees].
    pub friction_angle: f64,
}

/// Risnes' hollow disk (SPEC §11; thesis 4.4): a cylinder specimen, its platens fixed, the
/// cylinder wall servoed to the outer radial stress; a hole drilled along the axis by removal;
/// cycled to equilibrium with the outer stress held; then σr, σθ, the coordination number and
/// the porosity on rings around the hole, beside Risnes' elastic–plastic solution (A.4–A.11).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HollowDiskScenario {
    #[serde(default)]
    pub name: String,
    pub hollow_disk: HollowDiskSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HollowDiskSpec {
    /// A cylinder specimen, or `{"generate": "file.json"}` with a cylinder shape.
    pub specimen: SpecimenSpec,
    /// σ_ro [Pa] on the cylinder wall.
    pub outer_stress: f64,
    /// R_i [m]; at most 0.4 of the specimen's radius.
    pub hole_radius: f64,
    /// C and φ of the analytical solution's plastic zone (the thesis: 0.65 MPa and 33° for
    /// SWS); without them the comparison is with the elastic thick-walled cylinder (Lamé).
    #[serde(default)]
    pub analytic: Option<Strength>,
    /// Width of each measurement ring [m] (default: the largest particle diameter)...
    #[serde(default)]
    pub ring_width: Option<f64>,
    /// ...and how many, from the hole outward (default: as many as fit inside 90% of the radius).
    #[serde(default)]
    pub rings: Option<usize>,
    #[serde(default = "default_eq_ratio")]
    pub equilibrium_ratio: f64,
    /// Steps allowed for each equilibrium (before and after drilling).
    #[serde(default = "default_wellbore_steps")]
    pub max_steps: u64,
    #[serde(default = "default_steps_per_submit")]
    pub steps_per_submit: u32,
    #[serde(default)]
    pub servo: crate::servo::ServoSettings,
    /// Checkpoints (OUT/checkpoint.spall, for `--resume`) every this many steps...
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// ...and every this many minutes (0: never).
    #[serde(default = "default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
}

/// The thick-walled cylinder test (SPEC §11; thesis 4.5): a hollow cylinder, its hole drilled
/// first, then the outer and the axial pressure raised together in stages, each held to
/// equilibrium, until the specimen collapses: the pressure stops rising, or the volumetric
/// strain jumps.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwcScenario {
    #[serde(default)]
    pub name: String,
    pub twc: TwcSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwcSpec {
    /// A cylinder specimen, or `{"generate": "file.json"}` with a cylinder shape.
    pub specimen: SpecimenSpec,
    /// The hole's radius [m] (the thesis: 9.05 mm in a 25.55 mm radius specimen).
    pub hole_radius: f64,
    /// The pressure added at each stage [Pa]...
    #[serde(default = "default_twc_step")]
    pub pressure_step: f64,
    /// ...up to this pressure, where the test stops if nothing collapsed [Pa].
    pub max_pressure: f64,
    /// A stage's equilibrium: the walls within 2% of the stage's pressure (and 10 kPa) and the
    /// unbalanced-force ratio at most this...
    #[serde(default = "default_twc_ratio")]
    pub equilibrium_ratio: f64,
    /// ...within this many steps; a stage the servo cannot hold in them is the collapse.
    #[serde(default = "default_twc_stage_steps")]
    pub stage_steps: u64,
    /// A stage whose volumetric strain increment is this many times the mean of the first
    /// elastic stages' is the collapse too (the lab's "volumetric strain sharply increased").
    #[serde(default = "default_twc_jump")]
    pub collapse_strain_jump: f64,
    #[serde(default = "default_steps_per_submit")]
    pub steps_per_submit: u32,
    #[serde(default)]
    pub servo: crate::servo::ServoSettings,
    /// Checkpoints (OUT/checkpoint.spall, for `--resume`) every this many steps of a stage...
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// ...and every this many minutes (0: never).
    #[serde(default = "default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
}

fn default_twc_step() -> f64 {
    1e6
}
fn default_twc_ratio() -> f64 {
    0.02
}
fn default_twc_stage_steps() -> u64 {
    100_000
}
fn default_twc_jump() -> f64 {
    5.0
}

/// The main job (SPEC §11; thesis chapters 5–6): a slab under σH (x), σh (y), σv (z, the hole's
/// axis) held by the box servo; a hole drilled along z by ramping the stiffness of the grains
/// inside (and of their bonds) to zero, then removing them; cycled to equilibrium with the
/// far-field stresses held; the breakout analysed (SPEC §12).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrillingScenario {
    #[serde(default)]
    pub name: String,
    pub drilling: DrillingSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrillingSpec {
    /// A box (slab) specimen, or `{"generate": "file.json"}` with a box shape.
    pub specimen: SpecimenSpec,
    /// σH, σh, σv [Pa], along x, y and z.
    pub stress: [f64; 3],
    /// The hole's radius [m] (the thesis: 12.5 mm).
    pub hole_radius: f64,
    /// The hole's axis (x, y) [m]; default the slab's centre.
    #[serde(default)]
    pub hole_center: Option<[f64; 2]>,
    /// Steps over which the hole's grains (and their bonds) lose their stiffness...
    #[serde(default = "default_ramp_steps")]
    pub ramp_steps: u64,
    /// ...in this many equal decrements.
    #[serde(default = "default_ramp_stages")]
    pub ramp_stages: u32,
    /// Pre-existing flaws: slots of grains removed with the hole, at given angles on its wall.
    #[serde(default)]
    pub flaws: Vec<Flaw>,
    /// Bonds break (tension, shear) and grains crush; either off makes them unbreakable.
    #[serde(default = "default_true")]
    pub breakage: bool,
    #[serde(default = "default_true")]
    pub crushing: bool,
    /// Micro-parameters changed on the specimen before loading.
    #[serde(default)]
    pub material: Option<MaterialEdit>,
    /// Equilibrium before drilling and at the end: unbalanced-force ratio at most this...
    #[serde(default = "default_eq_ratio")]
    pub equilibrium_ratio: f64,
    /// ...within this many steps (each; at the end the run reports that it was not reached).
    #[serde(default = "default_drilling_steps")]
    pub max_steps: u64,
    /// Steps between history rows.
    #[serde(default = "default_drilling_rows")]
    pub history_every: u64,
    #[serde(default = "default_steps_per_submit")]
    pub steps_per_submit: u32,
    #[serde(default)]
    pub servo: crate::servo::ServoSettings,
    /// The analysis' radial bin (default a grain diameter), sector half-width and extent
    /// (default 4 hole radii, within the slab).
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// ParaView snapshots (OUT/vtk: particles .vtu, broken bonds .vtp, series.pvd) about every
    /// this many steps, and at the stages' ends; none by default.
    #[serde(default)]
    pub vtk_every: Option<u64>,
    /// Checkpoints (OUT/checkpoint.spall, for `--resume`) every this many steps...
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// ...and every this many minutes (0: never).
    #[serde(default = "default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
}

fn default_checkpoint_minutes() -> f64 {
    10.0
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    #[serde(default)]
    pub bin: Option<f64>,
    #[serde(default)]
    pub sector_deg: Option<f64>,
    #[serde(default)]
    pub extent: Option<f64>,
}

/// A slot cut into the hole's wall before it is drilled: the grains whose centres lie within
/// `length` of the wall radially and `width` / 2 of the ray at `theta_deg` (from x).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flaw {
    pub theta_deg: f64,
    pub length: f64,
    pub width: f64,
}

fn default_true() -> bool {
    true
}
fn default_ramp_steps() -> u64 {
    20_000
}
fn default_ramp_stages() -> u32 {
    20
}
fn default_drilling_steps() -> u64 {
    500_000
}
fn default_drilling_rows() -> u64 {
    1000
}
