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
//! checksum   u64      FNV-1a 64 of every byte before it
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

fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

impl State {
    /// A section's bytes by name.
    pub fn section(&self, name: &str) -> Result<&[u8]> {
        self.header
            .sections
            .iter()
            .position(|(n, _)| n == name)
            .map(|k| self.data[k].as_slice())
            .ok_or_else(|| Error::Invalid(format!("state file has no section '{name}'")))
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
        let sum = fnv1a(&out, FNV_OFFSET);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Parses a file's bytes; `what` names it in errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<State> {
        let bad = |msg: String| Error::Invalid(format!("{what}: {msg}"));
        if bytes.len() < 20 || &bytes[..8] != MAGIC {
            return Err(bad("not a spall specimen or checkpoint file (bad magic bytes)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != FORMAT_VERSION {
            return Err(bad(format!("format version {version}; this spall reads version {FORMAT_VERSION}")));
        }
        let hlen = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
        if 20 + hlen > bytes.len() {
            return Err(bad(format!(
                "truncated: the header needs {} bytes, the file has {}",
                20 + hlen,
                bytes.len()
            )));
        }
        let header: Header = serde_json::from_slice(&bytes[20..20 + hlen]).map_err(|e| bad(format!("unreadable header: {e}")))?;
        let body: u64 = header.sections.iter().map(|s| s.1).sum();
        let expect = 20 + hlen as u64 + body + 8;
        if bytes.len() as u64 != expect {
            return Err(bad(format!(
                "truncated or padded: {} bytes, the header describes {expect}",
                bytes.len()
            )));
        }
        let sum_at = bytes.len() - 8;
        let stored = u64::from_le_bytes(bytes[sum_at..].try_into().unwrap());
        if fnv1a(&bytes[..sum_at], FNV_OFFSET) != stored {
            return Err(bad("corrupted: the checksum does not match the contents".into()));
        }
        let mut data = Vec::with_capacity(header.sections.len());
        let mut at = 20 + hlen;
        for (_, len) in &header.sections {
            data.push(bytes[at..at + *len as usize].to_vec());
            at += *len as usize;
        }
        Ok(State { header, data })
    }

    /// Writes the file atomically (temporary name, then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, self.to_bytes()).map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    }

    pub fn load(path: &Path) -> Result<State> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        State::from_bytes(&bytes, &path.display().to_string())
    }
}
