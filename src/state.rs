//! State files: specimens and checkpoints share one format (SPEC §9, issue "specimens ...").
//!
//! Layout, little-endian:
//! ```text
//! magic      8 bytes  "SPALLST\0"
//! version    u32      FORMAT_VERSION
//! header_len u64
//! header     JSON     format version, kind, material, seed, counts, the simulation's host
//!                     state, free-form info (generation report, runner state), and the list
//!                     of binary sections with their byte lengths
//! sections   bytes    the GPU buffers and host arrays, in the header's order
//! checksum   u32      CRC-32 (IEEE) of every byte before it
//! ```
//! Files are written to a temporary name and renamed, so a crash never leaves half a file under
//! the real name. A file with another magic, another version, a wrong length or checksum is
//! refused with an error that says which.

use crate::error::{Error, Result};
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"SPALLST\0";
/// 2: materials as laws (`contact`, `bond`, `crushing`) instead of one flat list of fields.
pub const FORMAT_VERSION: u32 = 2;

/// What a state file holds.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Header {
    /// "specimen" (a generated sample to load) or "checkpoint" (a run to resume).
    pub kind: String,
    pub format_version: u32,
    pub spall_version: String,
    pub material: crate::model::Material,
    pub seed: u64,
    pub particles: usize,
    pub bonds: usize,
    pub walls: usize,
    pub steps: u64,
    /// The simulation's host-side state (`Simulation::restore` reads it).
    pub sim: serde_json::Value,
    /// Anything else the writer wants back: generation report, runner and servo state.
    pub info: serde_json::Value,
    /// Binary sections: name and length in bytes, in file order.
    pub sections: Vec<(String, u64)>,
}

/// A state in memory: header and the bytes of each section.
#[derive(Clone, Debug)]
pub struct State {
    pub header: Header,
    pub data: Vec<Vec<u8>>,
}

/// Bytes after the header's length field: the magic (8), the version (4), the length (8).
const HEAD: usize = 20;
/// Bytes of the trailing checksum.
const SUM: usize = 4;

impl State {
    /// A section's bytes by name.
    /// A simulation's snapshot as a state of this kind, with the writer's `info`.
    pub fn of(sim: &crate::engine::Simulation, kind: &str, info: serde_json::Value) -> Result<State> {
        let snap = sim.snapshot()?;
        let (names, data): (Vec<String>, Vec<Vec<u8>>) = snap.sections.into_iter().unzip();
        let cfg = sim.config();
        Ok(State {
            header: Header {
                kind: kind.into(),
                format_version: FORMAT_VERSION,
                spall_version: env!("CARGO_PKG_VERSION").into(),
                material: cfg.material.clone(),
                seed: cfg.seed,
                particles: sim.n_particles(),
                bonds: sim.n_bonds(),
                walls: sim.n_walls(),
                steps: sim.steps_done(),
                sim: snap.host,
                info,
                sections: names.into_iter().zip(data.iter().map(|d| d.len() as u64)).collect(),
            },
            data,
        })
    }

    pub fn section(&self, name: &str) -> Result<&[u8]> {
        self.header
            .sections
            .iter()
            .position(|(n, _)| n == name)
            .map(|k| self.data[k].as_slice())
            .ok_or_else(|| Error::corrupt("state file", format!("no section '{name}'")))
    }

    /// The whole file as bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut header = self.header.clone();
        header.sections = self
            .header
            .sections
            .iter()
            .zip(&self.data)
            .map(|((n, _), d)| (n.clone(), d.len() as u64))
            .collect();
        let json = serde_json::to_vec(&header).expect("a header serializes");
        let mut out = Vec::with_capacity(json.len() + self.data.iter().map(|d| d.len()).sum::<usize>() + 32);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u64).to_le_bytes());
        out.extend_from_slice(&json);
        for d in &self.data {
            out.extend_from_slice(d);
        }
        let sum = crc32fast::hash(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Parses a file's bytes; `what` names it in errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<State> {
        let bad = |msg: String| Error::corrupt(what.to_string(), msg);
        if bytes.len() < HEAD + SUM || &bytes[..8] != MAGIC {
            return Err(bad("not a spall specimen or checkpoint file (bad magic bytes)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != FORMAT_VERSION {
            return Err(bad(format!("format version {version}; this spall reads version {FORMAT_VERSION}")));
        }
        // every length is checked against the file before it is used (no overflow, no slice
        // past the end)
        let hlen = u64::from_le_bytes(bytes[12..HEAD].try_into().unwrap());
        let header_end = (HEAD as u64)
            .checked_add(hlen)
            .filter(|&e| e.checked_add(SUM as u64).is_some_and(|end| end <= bytes.len() as u64));
        let Some(header_end) = header_end.map(|e| e as usize) else {
            return Err(bad(format!(
                "truncated: the header needs {hlen} bytes after the first {HEAD}, the file has {}",
                bytes.len()
            )));
        };
        let header: Header = serde_json::from_slice(&bytes[HEAD..header_end]).map_err(|e| bad(format!("unreadable header: {e}")))?;
        let sum_at = bytes.len() - SUM;
        let body = header.sections.iter().try_fold(0u64, |acc, s| acc.checked_add(s.1));
        if body.and_then(|b| b.checked_add(header_end as u64)) != Some(sum_at as u64) {
            return Err(bad(format!(
                "truncated or padded: {} bytes, not what the header's sections describe",
                bytes.len()
            )));
        }
        let stored = u32::from_le_bytes(bytes[sum_at..].try_into().unwrap());
        if crc32fast::hash(&bytes[..sum_at]) != stored {
            return Err(bad("corrupted: the checksum does not match the contents".into()));
        }
        let mut data = Vec::with_capacity(header.sections.len());
        let mut at = header_end;
        for (_, len) in &header.sections {
            data.push(bytes[at..at + *len as usize].to_vec());
            at += *len as usize;
        }
        Ok(State { header, data })
    }

    /// Writes the file atomically: a temporary file beside it, renamed into place; on any
    /// error the temporary file is removed and an earlier file of that name is left as it was.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::output::write_atomic(path, &self.to_bytes())
    }

    pub fn load(path: &Path) -> Result<State> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        State::from_bytes(&bytes, &path.display().to_string())
    }
}

impl crate::engine::snapshot::SnapshotSource for State {
    fn host(&self) -> &serde_json::Value {
        &self.header.sim
    }
    fn section(&self, name: &str) -> Result<&[u8]> {
        State::section(self, name)
    }
}
