//! Inputs of a simulation: material (its laws in a file each: `contact`, `bond`, `crushing`),
//! particles, walls, time step. SI units throughout.

pub mod bond;
pub mod contact;
pub mod crushing;
pub mod material;

pub use bond::ParallelBond;
pub use contact::{ContactLaw, LinearContact};
pub use crushing::Crushing;
pub use material::Material;

use glam::DVec3;

/// The ranges the kernels hold (f32 arithmetic, positions in 64-bit fixed point of 2^-52 m, so
/// within ±2048 m) and that a rock mechanics model can mean. Inputs outside them are refused
/// before a run, naming the field, so that nothing turns into NaN or infinity on the GPU.
pub mod limits {
    /// Positions and wall points [m]: the fixed-point range is ±2048 m; the rest is room to move.
    pub const POSITION: f64 = 1000.0;
    /// Particle radii [m].
    pub const RADIUS: (f64, f64) = (1e-6, 10.0);
    /// Moduli: E_c, E_pb [Pa].
    pub const MODULUS: (f64, f64) = (1e3, 1e14);
    /// Stiffness ratios k_n/k_s.
    pub const STIFFNESS_RATIO: (f64, f64) = (1e-3, 1e3);
    /// Strengths: S̄n, S̄s, σ_crush [Pa] (1e30 is "never breaks" and still finite in f32).
    pub const STRENGTH: (f64, f64) = (1e-3, 1e30);
    /// Density ρ [kg/m³].
    pub const DENSITY: (f64, f64) = (1.0, 1e5);
    /// Wall stiffness [N/m].
    pub const WALL_STIFFNESS: (f64, f64) = (1e-3, 1e15);
    /// Speeds [m/s], angular speeds [rad/s], accelerations [m/s²], strain rates [1/s].
    pub const SPEED: f64 = 1e4;
    pub const SPIN: f64 = 1e7;
    pub const GRAVITY: f64 = 1e4;
    pub const STRAIN_RATE: f64 = 1e4;
    /// Time steps [s].
    pub const TIME_STEP: (f64, f64) = (1e-15, 1.0);
}

/// A number short: 1e13 rather than 10000000000000.
fn short(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A field outside what the model allows: its full path (e.g. `material.bond.modulus`) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Invalid {
    pub field: String,
    pub message: String,
}

impl Invalid {
    pub fn new(field: &str, message: impl Into<String>) -> Invalid {
        Invalid {
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// `v` must be finite and > 0.
    pub fn positive(field: &str, v: f64) -> Result<(), Invalid> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Invalid::new(field, format!("must be a finite number > 0 (got {v})")))
        }
    }

    /// `v` must be finite, > 0 and in [lo, hi]: the range the kernels' f32 and the physics
    /// hold (`limits`).
    pub fn bounded(field: &str, v: f64, (lo, hi): (f64, f64)) -> Result<(), Invalid> {
        Invalid::positive(field, v)?;
        if v < lo || v > hi {
            return Err(Invalid::new(
                field,
                format!("must be in [{}, {}] (got {})", short(lo), short(hi), short(v)),
            ));
        }
        Ok(())
    }

    /// Every component of `v` finite and within ±`max`.
    pub fn within(field: &str, v: [f64; 3], max: f64) -> Result<(), Invalid> {
        if v.iter().all(|x| x.is_finite() && x.abs() <= max) {
            Ok(())
        } else {
            Err(Invalid::new(
                field,
                format!("must be three finite numbers within ±{} (got {v:?})", short(max)),
            ))
        }
    }

    /// `v` must be finite and in [lo, hi].
    pub fn range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(Invalid::new(field, format!("must be in [{lo}, {hi}] (got {v})")))
        }
    }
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
