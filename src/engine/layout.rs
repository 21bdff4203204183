//! The GPU contract: the constants every kernel shares with the host (written into each WGSL
//! module by `wgsl_constants`, never copied by hand) and the `#[repr(C)]` mirrors of the WGSL
//! structs in `shaders/shared/prelude.wgsl` (keep the field lists in sync; the test
//! `struct_layouts_match_wgsl` compares every field's name and offset and every size with
//! naga's layout, so any drift fails).

use bytemuck::{Pod, Zeroable};

/// Workgroup size of the per-particle (and per-bond) kernels.
pub const WG: u32 = 64;
/// Workgroup size of the scan kernels.
pub const SCAN_WG: u32 = 64;
/// Elements each scan thread sums.
pub const SCAN_PER_THREAD: u32 = 16;
/// Elements per scan block (SCAN_WG × SCAN_PER_THREAD).
pub const SCAN_BLOCK: u32 = SCAN_WG * SCAN_PER_THREAD;
/// Most walls a simulation can have.
pub const MAX_WALLS: usize = 8;
/// Most particle groups.
pub const MAX_GROUPS: usize = 16;
/// Neighbour entries with this bit refer to a wall (low bits: the wall's index).
pub const WALL_BIT: u32 = 0x8000_0000;
/// Neighbour entries with this bit hold a non-zero shear history (masked off in readbacks).
pub const HIST_BIT: u32 = 0x4000_0000;
/// The particle (or wall) index of a neighbour entry.
pub const ID_MASK: u32 = 0x3FFF_FFFF;
/// Particle flags: velocity prescribed by its group (fixed = driven at zero).
pub const FLAG_DRIVEN: u32 = 1;
/// Particle flags: not part of the simulation any more.
pub const FLAG_REMOVED: u32 = 2;
/// Particle flags: crushed once (SPEC §6): stiffness factor 0.5, recovering.
pub const FLAG_CRUSHED: u32 = 4;
/// `GpuParams::model_flags`: bonds break in tension or shear.
pub const MODEL_BOND_BREAKING: u32 = 1;
/// `GpuParams::model_flags`: grain crushing on.
pub const MODEL_CRUSHING: u32 = 2;
pub const BOND_INTACT: u32 = 0;
pub const BOND_TENSION: u32 = 1;
pub const BOND_SHEAR: u32 = 2;
/// A bond whose particle was removed (carries nothing; not a break).
pub const BOND_REMOVED: u32 = 3;
/// Event kind of a crushed particle (bond breaks use BOND_TENSION and BOND_SHEAR).
pub const EVENT_CRUSH: u32 = 3;
/// An event's code is kind << EVENT_KIND_SHIFT | bond or particle index.
pub const EVENT_KIND_SHIFT: u32 = 30;
/// Bond reference of the particle that is the bond's B end.
pub const B_END_BIT: u32 = 0x8000_0000;
/// A particle's group sits in `flags >> GROUP_SHIFT`.
pub const GROUP_SHIFT: u32 = 8;
/// `GpuCtrl::halt`: the neighbour lists did not fit; the host grows them.
pub const HALT_OVERFLOW: u32 = 1;
/// `GpuCtrl::halt`: neighbours must be rebuilt before the next step.
pub const HALT_REBUILD: u32 = 2;
/// `GpuCtrl::halt`: a particle's state went non-finite or ran away (`GpuCtrl::fault`): the run
/// stops.
pub const HALT_FAULT: u32 = 4;
/// `GpuCtrl::fault` when no particle is at fault.
pub const NO_FAULT: u32 = u32::MAX;
/// `GpuCtrl::fault_kind` (the worst kind seen in the step wins; the particle named is the
/// lowest index at fault): a particle moved more than its radius in one step.
pub const FAULT_RUNAWAY: u32 = 1;
/// `GpuCtrl::fault_kind`: a velocity or spin component is NaN or infinite.
pub const FAULT_NON_FINITE: u32 = 3;
/// `GpuCtrl::fault_kind`: a particle left the range the fixed-point positions hold (±2048 m),
/// less a margin: beyond `FAULT_POSITION` m from the origin on some axis.
pub const FAULT_OUT_OF_RANGE: u32 = 2;
/// The position beyond which a particle is out of range [m]...
pub const FAULT_POSITION: f32 = 2000.0;
/// ...as the high word of the fixed-point position: 2000 m × 2^52 / 2^32.
pub const FAULT_POSITION_HI: i32 = 2000 << 20;
pub const WALL_PLANE: u32 = 0;
pub const WALL_CYLINDER: u32 = 1;
/// FIRE's α_start (Bitzek et al. 2006); the kernels get it in f32.
pub const FIRE_ALPHA0: f64 = 0.1;
/// FIRE's N_min: steps downhill before α starts to shrink.
pub const FIRE_DELAY: u32 = 5;
/// FIRE's f_α; the kernels get it in f32.
pub const FIRE_F_ALPHA: f64 = 0.99;
/// vec4s of `bond_out` per bond: force on B (+ k_t), moment on A (+ k_r), moment on B (+ k_r).
pub const BOND_OUT_VEC4S: u32 = 3;
/// Bytes of one bond's `bond_out` entry.
pub const BOND_OUT_BYTES: u64 = BOND_OUT_VEC4S as u64 * 16;
/// 64-bit words of one `GpuParticle` (the 64-bit views of shaders/shared/loads64.wgsl).
pub const PARTICLE_U64S: u32 = (std::mem::size_of::<GpuParticle>() / 8) as u32;
const _: () = assert!(std::mem::size_of::<GpuParticle>().is_multiple_of(16));
/// `GpuCtrl::dt_min_bits` when no critical step was measured (+inf).
pub const EMPTY_DT_BITS: u32 = 0x7F80_0000;

/// Every integer constant the kernels share with the host, by its WGSL name. `wgsl_constants`
/// writes them at the head of every module, so WGSL and Rust cannot disagree.
pub const SHARED_U32: [(&str, u32); 36] = [
    ("WG", WG),
    ("SCAN_WG", SCAN_WG),
    ("SCAN_PER_THREAD", SCAN_PER_THREAD),
    ("SCAN_BLOCK", SCAN_BLOCK),
    ("MAX_WALLS", MAX_WALLS as u32),
    ("MAX_GROUPS", MAX_GROUPS as u32),
    ("WALL_BIT", WALL_BIT),
    ("HIST_BIT", HIST_BIT),
    ("ID_MASK", ID_MASK),
    ("FLAG_DRIVEN", FLAG_DRIVEN),
    ("FLAG_REMOVED", FLAG_REMOVED),
    ("FLAG_CRUSHED", FLAG_CRUSHED),
    ("GROUP_SHIFT", GROUP_SHIFT),
    ("HALT_OVERFLOW", HALT_OVERFLOW),
    ("HALT_REBUILD", HALT_REBUILD),
    ("HALT_FAULT", HALT_FAULT),
    ("NO_FAULT", NO_FAULT),
    ("FAULT_NON_FINITE", FAULT_NON_FINITE),
    ("FAULT_RUNAWAY", FAULT_RUNAWAY),
    ("FAULT_OUT_OF_RANGE", FAULT_OUT_OF_RANGE),
    ("MODEL_BOND_BREAKING", MODEL_BOND_BREAKING),
    ("MODEL_CRUSHING", MODEL_CRUSHING),
    ("BOND_INTACT", BOND_INTACT),
    ("BOND_TENSION", BOND_TENSION),
    ("BOND_SHEAR", BOND_SHEAR),
    ("BOND_REMOVED", BOND_REMOVED),
    ("EVENT_CRUSH", EVENT_CRUSH),
    ("EVENT_KIND_SHIFT", EVENT_KIND_SHIFT),
    ("B_END_BIT", B_END_BIT),
    ("WALL_PLANE", WALL_PLANE),
    ("WALL_CYLINDER", WALL_CYLINDER),
    ("FIRE_DELAY", FIRE_DELAY),
    ("BOND_OUT_VEC4S", BOND_OUT_VEC4S),
    ("WALL_SLOTS", WG * MAX_WALLS as u32),
    ("EMPTY_DT_BITS", EMPTY_DT_BITS),
    ("PARTICLE_U64S", PARTICLE_U64S),
];

/// Every signed integer constant the kernels share with the host, by its WGSL name.
pub const SHARED_I32: [(&str, i32); 1] = [("FAULT_POSITION_HI", FAULT_POSITION_HI)];

/// Every float constant the kernels share with the host, by its WGSL name.
pub const SHARED_F32: [(&str, f32); 6] = [
    ("POS_SCALE", POS_SCALE as f32),
    ("POS_UNIT", (1.0 / POS_SCALE) as f32),
    ("TIME_SCALE", TIME_SCALE as f32),
    ("TWO32", 4294967296.0),
    ("FIRE_ALPHA0", FIRE_ALPHA0 as f32),
    ("FIRE_F_ALPHA", FIRE_F_ALPHA as f32),
];

/// The WGSL declarations of `SHARED_U32`, `SHARED_I32` and `SHARED_F32`, which head every module
/// (`crate::shaders`). Floats are written with enough digits to round-trip exactly.
pub fn wgsl_constants() -> String {
    let mut s = String::from("// generated from src/engine/layout.rs (SHARED_U32, SHARED_F32): do not copy by hand\n");
    for (name, v) in SHARED_U32 {
        s += &format!("const {name}: u32 = {v}u;\n");
    }
    for (name, v) in SHARED_I32 {
        s += &format!("const {name}: i32 = {v}i;\n");
    }
    for (name, v) in SHARED_F32 {
        let mut t = format!("{:?}", v as f64);
        if !t.contains('.') && !t.contains('e') {
            t += ".0";
        }
        s += &format!("const {name}: f32 = {t};\n");
    }
    s
}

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
    pub max_radius: f32,
    pub n_bonds: u32,
    pub model_flags: u32,
    pub crush_radius: f32,
    pub crush_n_min: f32,
    pub event_capacity: u32,
    /// Non-zero: FIRE minimisation instead of local damping (`fire.wgsl`).
    pub minimise: u32,
    pub group_velocity: [[f32; 4]; MAX_GROUPS],
    pub group_spin: [[f32; 4]; MAX_GROUPS],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuParticle {
    /// Position = (hi * 2^32 + lo) * 2^-52 m, per component.
    pub pos_hi: [i32; 3],
    pub radius: f32,
    pub pos_lo: [u32; 3],
    pub mass: f32,
    pub vel: [f32; 3],
    pub inertia: f32,
    pub spin: [f32; 3],
    pub stiffness_factor: f32,
    pub flags: u32,
    /// σ_crush [Pa].
    pub crush_strength: f32,
    /// Local porosity when it crushed.
    pub crush_porosity: f32,
    /// Largest normal contact force of the last step [N] (written when crushing is on).
    pub load: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuBond {
    pub a: u32,
    pub b: u32,
    pub state: u32,
    pub radius: f32,
    pub rest_hi: i32,
    pub rest_lo: u32,
    pub kn: f32,
    pub ks: f32,
    pub sn: f32,
    pub ss: f32,
    /// Normal force, compression positive.
    pub fnorm: f32,
    pub mtwist: f32,
    pub fs: [f32; 3],
    pub energy: f32,
    pub ms: [f32; 3],
    pub step: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuEvent {
    pub code: u32,
    pub step: u32,
    pub value: f32,
    pub other: f32,
    pub pos: [f32; 3],
    pub time: f32,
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
    pub p_hi: [i32; 3],
    pub kind: u32,
    pub p_lo: [u32; 3],
    pub normal_stiffness: f32,
    pub n: [f32; 3],
    pub shear_stiffness: f32,
    pub vel: [f32; 3],
    pub friction: f32,
    pub radius_hi: i32,
    pub radius_lo: u32,
    pub radial_vel: f32,
    pub enabled: u32,
    pub ref_p: [f32; 3],
    pub ref_radius: f32,
    /// Axis of the normal (plane) or axis (cylinder): 0-2 for x, y, z (+16 if negative), 3 oblique.
    pub axis: u32,
    pub _w0: u32,
    pub _w1: u32,
    pub _w2: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuCtrl {
    pub rebuild: u32,
    pub overflow: u32,
    pub dt_min_bits: u32,
    pub n_events: u32,
    pub step: u32,
    pub rebuilds: u32,
    pub dt: f32,
    pub dt_prev: f32,
    pub time_hi: i32,
    pub time_lo: u32,
    pub nbr_total: u32,
    pub halt: u32,
    pub dt_crit: f32,
    /// FIRE state (`fire.wgsl`): α, steps downhill in a row (0: uphill this step), |v|/|F|.
    pub fire_alpha: f32,
    pub fire_count: u32,
    pub fire_mix: f32,
    /// The lowest storage index of a particle whose state went non-finite or ran away
    /// (`NO_FAULT`: none), what happened to it (`FAULT_*`), and the step it happened in.
    pub fault: u32,
    pub fault_kind: u32,
    pub fault_step: u32,
    pub _c0: u32,
}

/// Fixed-point units per metre of positions (2^52).
pub const POS_SCALE: f64 = 4503599627370496.0;
/// Fixed-point units per second of the time (2^56).
pub const TIME_SCALE: f64 = 72057594037927936.0;

/// Metres to fixed point (hi, lo), rounded to the nearest unit (2.2e-16 m).
pub fn to_fixed(x: f64) -> (i32, u32) {
    let v = (x * POS_SCALE).round() as i64;
    ((v >> 32) as i32, v as u32)
}

/// Fixed point (hi, lo) to metres.
pub fn from_fixed(hi: i32, lo: u32) -> f64 {
    (((hi as i64) << 32) | lo as i64) as f64 / POS_SCALE
}

pub fn to_fixed3(v: glam::DVec3) -> ([i32; 3], [u32; 3]) {
    let (a, b, c) = (to_fixed(v.x), to_fixed(v.y), to_fixed(v.z));
    ([a.0, b.0, c.0], [a.1, b.1, c.1])
}

pub fn from_fixed3(hi: [i32; 3], lo: [u32; 3]) -> glam::DVec3 {
    glam::DVec3::new(from_fixed(hi[0], lo[0]), from_fixed(hi[1], lo[1]), from_fixed(hi[2], lo[2]))
}

/// The f32 position the kernels bin with (`approx_pos`), computed the same way.
pub fn approx_pos(hi: [i32; 3], lo: [u32; 3]) -> [f32; 3] {
    let a = 4294967296.0f32 * 2.220_446e-16_f32;
    let u = 2.220_446e-16_f32;
    [0, 1, 2].map(|k| hi[k] as f32 * a + lo[k] as f32 * u)
}

/// Byte offset of a field in one of the mirrored structs, for partial writes by the host.
#[macro_export]
macro_rules! gpu_offset {
    ($ty:ty, $field:ident) => {
        ::std::mem::offset_of!($ty, $field) as u64
    };
}
