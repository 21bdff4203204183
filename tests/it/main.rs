//! The integration tests, in one binary so that the suite links wgpu once: each module is one
//! area (the file names say which). Opt-in long runs are `#[ignore]`d: `full_size` is run with
//! `cargo test --release --test it full_size -- --ignored`.

mod common;

mod analytic;
mod bonds;
mod calibrate;
mod cli;
mod cli_bonded;
mod cli_specimen;
mod collision;
mod conservation;
mod corpus;
mod crushing;
mod drilling;
mod fire;
mod full_size;
mod generate;
mod guard;
mod history;
mod lab;
mod measure;
mod motion;
mod pack;
mod precision;
mod rock_twin;
mod scenario_errors;
mod servo;
mod shaders;
mod state;
mod sweep;
mod twin;
mod walls;
