//! spall: a GPU-accelerated 3D discrete element method for rock.
//!
//! Data flows one way: scenario -> runner -> engine -> kernels; results come back as readbacks.

// Input checks are written `!(x > 0.0)` on purpose: unlike `x <= 0.0`, they refuse NaN too.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

pub mod analytic;
pub mod bench;
pub mod breakout;
pub mod calibrate;
pub mod cpu;
pub mod engine;
pub mod error;
pub mod generate;
pub mod gpu;
pub mod macroprops;
pub mod measure;
pub mod model;
pub mod output;
pub mod pack;
pub mod picture;
pub mod plot;
pub mod report;
pub mod rock;
pub mod runner;
pub mod scenario;
pub mod servo;
pub mod shaders;
pub mod state;
pub mod sweep;
pub mod vtk;

pub use engine::Simulation;
pub use error::{Error, Result};
pub use model::{Material, ParticleInit, SimConfig, TimeStep, WallInit, WallShape};
