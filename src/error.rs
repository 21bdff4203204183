//! The library's error type: every failure names what went wrong and where.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No adapter could be found or none matched the requested name.
    #[error("{0}")]
    NoAdapter(String),
    /// The adapter lacks a feature or limit spall needs.
    #[error("adapter '{adapter}' cannot run spall: {what}")]
    AdapterLacks { adapter: String, what: String },
    /// The device could not be created.
    #[error("could not open the GPU device: {0}")]
    Device(String),
    /// A WGSL shader failed to parse or validate.
    #[error("shader '{name}' is invalid: {message}")]
    Shader { name: String, message: String },
    /// A scenario file is malformed or a value is out of range.
    #[error("{file}: {field}: {message}")]
    Scenario { file: String, field: String, message: String },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// A particle CSV is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Csv { path: PathBuf, line: usize, message: String },
    /// The output folder holds earlier results.
    #[error("output folder {} already holds results ({what}); pass --force to overwrite them or choose another --out", path.display())]
    OutputExists { path: PathBuf, what: String },
    /// The library was asked for something it cannot do: an index out of range, sizes that do
    /// not match, bonds installed twice, a minimiser the state has no room for.
    #[error("{0}")]
    Usage(String),
    /// An input of a model, a generation or a command outside what it allows: the field's full
    /// path and the allowed range.
    #[error("{field}: {message}")]
    Input { field: String, message: String },
    /// A state file, checkpoint or earlier output is unreadable or inconsistent with itself.
    #[error("{what}: {message}")]
    Corrupt { what: String, message: String },
    /// A checkpoint that is not this run's: another scenario, another kind of job.
    #[error("{}: {message}", path.display())]
    CheckpointMismatch { path: PathBuf, message: String },
    /// The simulation blew up: a particle's velocity or spin went non-finite, or it moved more
    /// than its radius in one step. The simulation stays frozen at that step.
    #[error("the simulation blew up at step {step}: particle {particle} {what} (position {position:?} m, velocity {velocity:?} m/s). Likely causes: a time step above the critical one, a modulus, density or radius out of physical range, or particles overlapping at the start")]
    Blowup {
        step: u64,
        particle: usize,
        what: String,
        position: [f64; 3],
        velocity: [f64; 3],
    },
    /// An iterative procedure (specimen generation) did not reach its goal within its budget.
    #[error("{stage}: {message}")]
    NotConverged { stage: String, message: String },
    /// A GPU buffer would exceed what the adapter allows.
    #[error("buffer '{name}' needs {bytes} bytes but the adapter allows at most {limit} per binding (reduce the particle count or use an adapter with larger limits)")]
    BufferTooLarge { name: String, bytes: u64, limit: u64 },
    /// Reading results back from the GPU failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    pub fn corrupt(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Corrupt {
            what: what.into(),
            message: message.into(),
        }
    }
    pub fn input(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Input {
            field: field.into(),
            message: message.into(),
        }
    }
    pub fn scenario(file: impl Into<String>, field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Scenario {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<crate::model::Invalid> for Error {
    fn from(e: crate::model::Invalid) -> Self {
        Error::Input {
            field: e.field,
            message: e.message,
        }
    }
}
