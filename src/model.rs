//! Inputs of a simulation: material, particles, walls, time step. SI units throughout.

use glam::DVec3;

/// Material of a bonded-particle rock model (SPEC §4-§6, §13). Field names follow the thesis'
/// symbols: see each field. A scenario names a built-in material (`castlegate`, `sws`) and
/// overrides it field by field, or gives the fields directly.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// E_c [Pa]: particle normal stiffness kn = 4 R E_c (3.32).
    pub contact_modulus: f64,
    /// kn/ks of a particle.
    pub stiffness_ratio: f64,
    /// μ of ball-ball contacts.
    pub friction: f64,
    /// ρ [kg/m³].
    pub density: f64,
    /// Local damping coefficient (SPEC §7; 0.7 by default).
    pub damping: f64,
    /// R_min, R_max [m] of generated specimens (radius uniform in between).
    pub radius: [f64; 2],
    /// E_pb [Pa]: parallel-bond stiffness k̄n = E_pb / (R_A + R_B) (3.32).
    pub bond_modulus: f64,
    /// k̄n/k̄s of a parallel bond.
    pub bond_stiffness_ratio: f64,
    /// S̄n [Pa]: tensile strength of a bond.
    pub bond_normal_strength: f64,
    /// S̄s [Pa]: shear strength of a bond.
    pub bond_shear_strength: f64,
    /// λ: fraction of the contacts that get a bond when bonds are installed.
    pub bonded_fraction: f64,
    /// α range: each bond's radius multiplier is drawn uniformly from (min, max] (R̄ = α min(R_A, R_B)).
    pub bond_radius_multiplier: [f64; 2],
    /// Pairs whose surfaces are at most this far apart [m] count as contacts when bonds are
    /// installed (0: touching or overlapping only).
    pub bond_gap: f64,
    /// Bonds break in tension or shear (off: the elastic verification runs).
    pub bond_breaking: bool,
    /// Grain crushing on (SPEC §6).
    pub crushing: bool,
    /// σ_crush [Pa]: mean crushing strength (of the reference diameter with a size effect).
    pub crushing_strength: f64,
    /// Weibull modulus m of the crushing strengths; none: every particle has the mean.
    pub crushing_weibull_modulus: Option<f64>,
    /// Size effect σ ∝ (D / D_mean)^(-3/m) on the Weibull strengths.
    pub crushing_size_effect: bool,
    /// n_min: local porosity at which a crushed particle's stiffness has recovered fully.
    pub crushing_porosity_min: f64,
    /// Radius of the local-porosity sphere around a crushed particle, in its diameters.
    pub crushing_porosity_radius: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            contact_modulus: 7e9,
            stiffness_ratio: 1.0,
            friction: 0.5,
            density: 2650.0,
            damping: 0.7,
            radius: [4e-4, 1.3e-3],
            bond_modulus: 0.0,
            bond_stiffness_ratio: 1.0,
            bond_normal_strength: 0.0,
            bond_shear_strength: 0.0,
            bonded_fraction: 0.0,
            bond_radius_multiplier: [0.0, 1.0],
            bond_gap: 0.0,
            bond_breaking: true,
            crushing: false,
            crushing_strength: 0.0,
            crushing_weibull_modulus: None,
            crushing_size_effect: false,
            crushing_porosity_min: 0.2,
            crushing_porosity_radius: 1.5,
        }
    }
}

impl Material {
    /// Castlegate sandstone, thesis Table 5.1 (SPEC §13).
    pub fn castlegate() -> Material {
        Material {
            contact_modulus: 7e9,
            stiffness_ratio: 0.2,
            friction: 1.5,
            density: 2650.0,
            radius: [4e-4, 1.3e-3],
            bond_modulus: 20e9,
            bond_stiffness_ratio: 0.2,
            bond_normal_strength: 400e6,
            bond_shear_strength: 900e6,
            bonded_fraction: 0.3,
            bond_radius_multiplier: [0.0, 1.0],
            crushing: true,
            crushing_strength: 60e6,
            ..Material::default()
        }
    }

    /// Saltwash South sandstone, thesis Table 4.1 (SPEC §13). E_c depends on the confinement in
    /// the thesis and is given only in a figure: 4 GPa here is a starting value, not a calibration.
    pub fn sws() -> Material {
        Material {
            contact_modulus: 4e9,
            stiffness_ratio: 1.0,
            friction: 0.5,
            density: 2650.0,
            radius: [3.15e-4, 1.5e-3],
            bond_modulus: 7e9,
            bond_stiffness_ratio: 1.0,
            bond_normal_strength: 60e6,
            bond_shear_strength: 96e6,
            bonded_fraction: 0.4,
            bond_radius_multiplier: [0.0, 1.0],
            crushing: false,
            ..Material::default()
        }
    }

    /// A built-in material by name.
    pub fn named(name: &str) -> Option<Material> {
        match name {
            "castlegate" => Some(Material::castlegate()),
            "sws" => Some(Material::sws()),
            _ => None,
        }
    }

    /// Names of the built-in materials.
    pub const NAMES: [&'static str; 2] = ["castlegate", "sws"];
}

/// A parallel bond to install between particles `i` and `j` (the caller's indices) with radius
/// multiplier `alpha`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BondInit {
    pub i: u32,
    pub j: u32,
    pub alpha: f64,
}

/// One particle at the start.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleInit {
    pub pos: DVec3,
    pub radius: f64,
    pub vel: DVec3,
    pub spin: DVec3,
    /// Group index (0 = the default group).
    pub group: u32,
}

impl ParticleInit {
    pub fn new(pos: DVec3, radius: f64) -> Self {
        ParticleInit {
            pos,
            radius,
            vel: DVec3::ZERO,
            spin: DVec3::ZERO,
            group: 0,
        }
    }
}

/// How a group's particles move.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum GroupMotion {
    /// Newton's laws (the default).
    Free,
    /// Velocity prescribed (zero for a fixed group), spin zero.
    Driven(DVec3),
    /// Velocity and angular velocity prescribed.
    DrivenSpin(DVec3, DVec3),
}

#[derive(Clone, Debug, PartialEq)]
pub enum WallShape {
    /// Plane through `point` with outward unit `normal` (the particles are on the other side).
    Plane { point: DVec3, normal: DVec3 },
    /// Cylinder with axis through `point` along unit `axis`, particles inside.
    Cylinder { point: DVec3, axis: DVec3, radius: f64 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct WallInit {
    pub shape: WallShape,
    pub velocity: DVec3,
    /// Cylinders only: rate of change of the radius [m/s].
    pub radial_velocity: f64,
    /// Wall normal stiffness [N/m], in series with the particle's.
    pub normal_stiffness: f64,
    /// Wall shear stiffness [N/m].
    pub shear_stiffness: f64,
    /// Wall friction (0: frictionless, the default).
    pub friction: f64,
}

impl WallInit {
    pub fn plane(point: DVec3, normal: DVec3, stiffness: f64) -> Self {
        WallInit {
            shape: WallShape::Plane {
                point,
                normal: normal.normalize(),
            },
            velocity: DVec3::ZERO,
            radial_velocity: 0.0,
            normal_stiffness: stiffness,
            shear_stiffness: stiffness,
            friction: 0.0,
        }
    }
    pub fn cylinder(point: DVec3, axis: DVec3, radius: f64, stiffness: f64) -> Self {
        WallInit {
            shape: WallShape::Cylinder {
                point,
                axis: axis.normalize(),
                radius,
            },
            velocity: DVec3::ZERO,
            radial_velocity: 0.0,
            normal_stiffness: stiffness,
            shear_stiffness: stiffness,
            friction: 0.0,
        }
    }
}

/// Six walls enclosing the box [lo, hi], outward normals.
pub fn box_walls(lo: DVec3, hi: DVec3, stiffness: f64) -> Vec<WallInit> {
    vec![
        WallInit::plane(DVec3::new(lo.x, 0.0, 0.0), -DVec3::X, stiffness),
        WallInit::plane(DVec3::new(hi.x, 0.0, 0.0), DVec3::X, stiffness),
        WallInit::plane(DVec3::new(0.0, lo.y, 0.0), -DVec3::Y, stiffness),
        WallInit::plane(DVec3::new(0.0, hi.y, 0.0), DVec3::Y, stiffness),
        WallInit::plane(DVec3::new(0.0, 0.0, lo.z), -DVec3::Z, stiffness),
        WallInit::plane(DVec3::new(0.0, 0.0, hi.z), DVec3::Z, stiffness),
    ]
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TimeStep {
    /// A fixed Δt [s].
    Fixed(f64),
    /// Δt = safety × the critical step (SPEC §7), capped at `max`.
    Auto { safety: f64, max: f64 },
}

/// Everything besides particles and walls.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SimConfig {
    pub material: Material,
    pub gravity: DVec3,
    pub time_step: TimeStep,
    /// Verlet skin [m]; None: 0.1 × the smallest radius.
    pub skin: Option<f64>,
    /// Steps recorded in one GPU submission.
    pub steps_per_submit: u32,
    /// Initial neighbour-entry capacity per particle. Small on purpose: the first build
    /// overflows and sizes the lists to what they need plus 1/8 (grown again on overflow).
    pub initial_entries_per_particle: f64,
    /// Motion of each group (index = group id); missing groups are free.
    pub groups: Vec<GroupMotion>,
    /// Seed of every random choice (crushing strengths here; bond choice in `rock`).
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            material: Material::default(),
            gravity: DVec3::ZERO,
            time_step: TimeStep::Auto { safety: 0.8, max: 1e-3 },
            skin: None,
            steps_per_submit: 100,
            initial_entries_per_particle: 2.0,
            groups: Vec::new(),
            seed: 0,
        }
    }
}

/// Mass and moment of inertia of a sphere.
pub fn sphere_mass_inertia(radius: f64, density: f64) -> (f64, f64) {
    let m = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    (m, 0.4 * m * radius * radius)
}
