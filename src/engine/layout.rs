//! `#[repr(C)]` mirrors of the WGSL structs in `shaders/shared/prelude.wgsl` (keep in sync; the
//! test `layout_matches_wgsl` compares every size with naga's layout).

use bytemuck::{Pod, Zeroable};

/// Workgroup size of the per-particle kernels (`WG` in the prelude).
pub const WG: u32 = 64;
/// Elements per scan block (`SCAN_BLOCK`).
pub const SCAN_BLOCK: u32 = 1024;
/// Most walls a simulation can have (`MAX_WALLS`).
pub const MAX_WALLS: usize = 8;
/// Most particle groups (`MAX_GROUPS`).
pub const MAX_GROUPS: usize = 16;
/// Neighbour entries with this bit refer to a wall (`WALL_BIT`).
pub const WALL_BIT: u32 = 0x8000_0000;
pub const FLAG_DRIVEN: u32 = 1;
pub const FLAG_REMOVED: u32 = 2;
pub const GROUP_SHIFT: u32 = 8;
pub const WALL_PLANE: u32 = 0;
pub const WALL_CYLINDER: u32 = 1;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuParams {
    pub n_particles: u32,
    pub n_walls: u32,
    pub n_cells: u32,
    pub dispatch_x: u32,
    pub grid_origin: [f32; 3],
    pub cell_size: f32,
    pub grid_dims: [u32; 3],
    pub nbr_capacity: u32,
    pub contact_modulus: f32,
    pub stiffness_ratio: f32,
    pub friction: f32,
    pub damping: f32,
    pub gravity: [f32; 3],
    pub skin: f32,
    pub dt_fixed: f32,
    pub dt_safety: f32,
    pub dt_max: f32,
    pub n_blocks_cells: u32,
    pub n_blocks_nbr: u32,
    /// Always 1.0: an opaque factor that keeps compilers from simplifying error-free sums.
    pub one: f32,
    pub _pad: [u32; 2],
    pub group_velocity: [[f32; 4]; MAX_GROUPS],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuParticle {
    pub pos_hi: [f32; 3],
    pub radius: f32,
    pub pos_lo: [f32; 3],
    pub mass: f32,
    pub vel: [f32; 3],
    pub inertia: f32,
    pub spin: [f32; 3],
    pub stiffness_factor: f32,
    pub flags: u32,
    pub _pad: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct NbrEntry {
    pub shear: [f32; 3],
    pub id: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuWall {
    pub p_hi: [f32; 3],
    pub kind: u32,
    pub p_lo: [f32; 3],
    pub normal_stiffness: f32,
    pub n: [f32; 3],
    pub shear_stiffness: f32,
    pub vel: [f32; 3],
    pub friction: f32,
    pub radius_hi: f32,
    pub radius_lo: f32,
    pub radial_vel: f32,
    pub enabled: u32,
    pub ref_p: [f32; 3],
    pub ref_radius: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuCtrl {
    pub rebuild: u32,
    pub overflow: u32,
    pub dt_min_bits: u32,
    pub recover: u32,
    pub step: u32,
    pub rebuilds: u32,
    pub dt: f32,
    pub dt_crit: f32,
    pub time_hi: f32,
    pub time_lo: f32,
    pub nbr_total: u32,
    pub _pad: u32,
}

/// Splits an f64 into a two-float (hi, lo) with hi + lo == x to ~1e-16 relative.
pub fn split_f64(x: f64) -> (f32, f32) {
    let hi = x as f32;
    let lo = (x - hi as f64) as f32;
    (hi, lo)
}

/// Offset of `GpuWall::vel` in bytes (written by the host to steer walls).
pub const WALL_VEL_OFFSET: u64 = 48;
/// Offset of `GpuWall::radial_vel` in bytes.
pub const WALL_RADIAL_VEL_OFFSET: u64 = 72;
