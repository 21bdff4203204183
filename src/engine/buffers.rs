//! The simulation's GPU buffers, described once: `BUFFERS` gives each its binding (its index),
//! its WGSL name (also its section name in state files), its label and whether a state file
//! keeps it. Bind groups, the byte count and snapshot/restore all read this table; a test checks
//! it against the prelude's bindings.

use super::layout::*;
use crate::error::{Error, Result};
use crate::gpu::Gpu;

/// Every buffer of a simulation; the discriminant is its binding in group 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Buf {
    Params,
    Particles,
    Fm,
    Refpos,
    Ctrl,
    Walls,
    WallSums,
    CellOf,
    CellStart,
    CellCursor,
    Sorted,
    NbrStart,
    Nbr,
    OldStart,
    OldNbr,
    ScanBlocks,
    Bonds,
    BondOut,
    BondRefs,
    Events,
}

pub struct BufferSpec {
    pub buf: Buf,
    /// The variable's name in `shaders/shared/prelude.wgsl`, and the state-file section.
    pub name: &'static str,
    pub label: &'static str,
    /// Kept in state files (all but the uniform, which is saved as `params`, and scratch).
    pub saved: bool,
}

const fn b(buf: Buf, name: &'static str, label: &'static str, saved: bool) -> BufferSpec {
    BufferSpec { buf, name, label, saved }
}

/// The buffer table, in binding order.
pub const BUFFERS: [BufferSpec; 20] = [
    b(Buf::Params, "params", "params", false),
    b(Buf::Particles, "particles", "particles", true),
    b(Buf::Fm, "fm", "force+moment", true),
    b(Buf::Refpos, "refpos", "reference positions", true),
    b(Buf::Ctrl, "ctrl", "ctrl", true),
    b(Buf::Walls, "walls", "walls", true),
    b(Buf::WallSums, "wall_sums", "wall sums", true),
    b(Buf::CellOf, "cell_of", "cell of particle", true),
    b(Buf::CellStart, "cell_start", "cell start", true),
    b(Buf::CellCursor, "cell_cursor", "cell cursor", true),
    b(Buf::Sorted, "sorted", "particles sorted by cell", true),
    b(Buf::NbrStart, "nbr_start", "neighbour start", true),
    b(Buf::Nbr, "nbr", "neighbour entries", true),
    b(Buf::OldStart, "old_start", "old neighbour start", true),
    b(Buf::OldNbr, "old_nbr", "old neighbour entries", true),
    b(Buf::ScanBlocks, "scan_blocks", "scan block sums", false),
    b(Buf::Bonds, "bonds", "bonds", true),
    b(Buf::BondOut, "bond_out", "bond forces", true),
    b(Buf::BondRefs, "bond_refs", "bond references", true),
    b(Buf::Events, "events", "event log", true),
];

/// The 64-bit views of `shaders/shared/loads64.wgsl`: (binding, the buffer it views, its WGSL
/// name). They follow the table's bindings.
pub const VIEWS64: [(u32, Buf, &str); 5] = [
    (20, Buf::Particles, "particles64"),
    (21, Buf::Nbr, "nbr64"),
    (22, Buf::Sorted, "sorted64"),
    (23, Buf::Fm, "fm64"),
    (24, Buf::Refpos, "refpos64"),
];

/// The buffer bound at `binding`: the table's, or the one a 64-bit view views.
pub fn buffer_at(binding: u32) -> Buf {
    match BUFFERS.get(binding as usize) {
        Some(spec) => spec.buf,
        None => VIEWS64
            .iter()
            .find(|v| v.0 == binding)
            .map(|v| v.1)
            .unwrap_or_else(|| panic!("no buffer at binding {binding}")),
    }
}

impl Buf {
    pub fn spec(self) -> &'static BufferSpec {
        &BUFFERS[self as usize]
    }
}

/// The buffers, indexed by `Buf`.
pub struct Buffers(Vec<wgpu::Buffer>);

impl Buffers {
    /// Buffers of the given sizes in bytes (`sizes[b]` for `Buf` b; the uniform is sized by
    /// `GpuParams`).
    pub fn new(gpu: &Gpu, sizes: impl Fn(Buf) -> u64) -> Result<Buffers> {
        let mut v = Vec::with_capacity(BUFFERS.len());
        for s in &BUFFERS {
            v.push(if s.buf == Buf::Params {
                uniform_buffer(gpu)
            } else {
                storage_buffer(gpu, s.label, sizes(s.buf))?
            });
        }
        Ok(Buffers(v))
    }

    pub fn get(&self, b: Buf) -> &wgpu::Buffer {
        &self.0[b as usize]
    }

    /// Replaces a buffer (grown lists, installed bonds).
    pub fn replace(&mut self, b: Buf, buffer: wgpu::Buffer) {
        self.0[b as usize] = buffer;
    }

    /// Bytes of all buffers.
    pub fn total_bytes(&self) -> u64 {
        self.0.iter().map(|b| b.size()).sum()
    }
}

/// The uniform block of the parameters.
pub fn uniform_buffer(gpu: &Gpu) -> wgpu::Buffer {
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("params"),
        size: std::mem::size_of::<GpuParams>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A storage buffer of at least `bytes` (rounded up to 16), refused when it would exceed the
/// adapter's binding limit.
pub fn storage_buffer(gpu: &Gpu, name: &str, bytes: u64) -> Result<wgpu::Buffer> {
    let bytes = bytes.max(16).next_multiple_of(16);
    let limit = gpu.limits.max_storage_buffer_binding_size;
    if bytes > limit {
        return Err(Error::BufferTooLarge {
            name: name.into(),
            bytes,
            limit,
        });
    }
    Ok(gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(name),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    }))
}

/// Bytes of the wall-sum buffer for `groups` workgroups of the particle dispatch: the wall
/// totals, each workgroup's wall partials, then each workgroup's FIRE partials (fire.wgsl).
pub fn wall_sums_bytes(groups: u32) -> u64 {
    16 * (MAX_WALLS as u64 * (1 + groups as u64) + groups as u64)
}
