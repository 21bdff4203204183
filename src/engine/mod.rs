//! The GPU simulation: state buffers, compiled pipelines, and `step(n)` = the cycle of SPEC §3.
//!
//! A submission (`step`), in order:
//! 1. Rebuild, when the previous submission asked for one (or at the start): save old lists,
//!    bin into the grid (count, scan, scatter), count candidates, scan, fill sorted lists and
//!    carry shear history over by pair key.
//! 2. Many steps, each: `contact_forces` (ball-ball and ball-wall laws, per-particle gather; the
//!    last step of the submission also sums wall forces/stiffnesses and the critical Δt),
//!    `integrate` (local damping, leapfrog in fixed-point positions), `step_end` (Δt, time, wall
//!    motion, and a halt when some particle or wall moved more than half the skin).
//! 3. One small readback of the control block: steps done, halts (rebuild needed, list overflow).
//! On overflow the lists grow and the rebuild is redone from the saved old lists: a contact is
//! never dropped and the result is the same as with large buffers from the start.

pub mod layout;

use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::model::{sphere_mass_inertia, BondInit, GroupMotion, ParticleInit, SimConfig, TimeStep, WallInit, WallShape};
use glam::DVec3;
use layout::*;
use std::mem::size_of;

struct Pipelines {
    copy_old: wgpu::ComputePipeline,
    cell_clear: wgpu::ComputePipeline,
    cell_count: wgpu::ComputePipeline,
    scan_cells: [wgpu::ComputePipeline; 3],
    cell_scatter: wgpu::ComputePipeline,
    nbr_count: wgpu::ComputePipeline,
    scan_nbr: [wgpu::ComputePipeline; 3],
    nbr_fill: wgpu::ComputePipeline,
    rebuild_finish: wgpu::ComputePipeline,
    contact_forces: wgpu::ComputePipeline,
    contact_sums: wgpu::ComputePipeline,
    bond_forces: wgpu::ComputePipeline,
    crush_update: wgpu::ComputePipeline,
    crush_sums: wgpu::ComputePipeline,
    integrate: wgpu::ComputePipeline,
    step_end: wgpu::ComputePipeline,
    fire_power: wgpu::ComputePipeline,
    fire_ctrl: wgpu::ComputePipeline,
    wall_reduce: wgpu::ComputePipeline,
    layout0: wgpu::BindGroupLayout,
}

fn storage_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: false },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Pipelines {
    fn new(gpu: &Gpu) -> Result<Pipelines> {
        let dev = &gpu.device;
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.extend((1..=N_STORAGE).map(storage_entry));
        let layout0 = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("state"),
            entries: &entries,
        });
        let pl0 = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("state layout"),
            bind_group_layouts: &[Some(&layout0)],
            immediate_size: 0,
        });
        let mut modules = std::collections::HashMap::new();
        for src in crate::shaders::all() {
            // validate first so that a broken shader reports naga's message, not a device error
            crate::shaders::validate(&src)?;
            // SAFETY: spall's own shaders, validated by naga above. Every loop is bounded by
            // construction (list and cell ranges, fixed trip counts), so wgpu's injected loop
            // counters are not needed; integer divisions have constant non-zero divisors; buffer
            // indices are in range by construction, and the Vulkan backend's robust buffer access
            // still confines any access to its binding. wgpu's checks cost ~2x on CPU adapters.
            let m = unsafe {
                dev.create_shader_module_trusted(
                    wgpu::ShaderModuleDescriptor {
                        label: Some(src.name),
                        source: wgpu::ShaderSource::Wgsl(src.code.into()),
                    },
                    wgpu::ShaderRuntimeChecks {
                        bounds_checks: false,
                        force_loop_bounding: false,
                        int_div_checks: false,
                        ..wgpu::ShaderRuntimeChecks::checked()
                    },
                )
            };
            modules.insert(src.name, m);
        }
        let make = |module: &str, entry: &str, layout: &wgpu::PipelineLayout| {
            dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(layout),
                module: &modules[module],
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        Ok(Pipelines {
            copy_old: make("nbr", "copy_old", &pl0),
            cell_clear: make("grid", "cell_clear", &pl0),
            cell_count: make("grid", "cell_count", &pl0),
            scan_cells: [
                make("scan_cells", "scan_cells_block_sums", &pl0),
                make("scan_cells", "scan_cells_block_offsets", &pl0),
                make("scan_cells", "scan_cells_apply", &pl0),
            ],
            cell_scatter: make("grid", "cell_scatter", &pl0),
            nbr_count: make("nbr", "nbr_count", &pl0),
            scan_nbr: [
                make("scan_nbr", "scan_nbr_block_sums", &pl0),
                make("scan_nbr", "scan_nbr_block_offsets", &pl0),
                make("scan_nbr", "scan_nbr_apply", &pl0),
            ],
            nbr_fill: make("nbr", "nbr_fill", &pl0),
            rebuild_finish: make("nbr", "rebuild_finish", &pl0),
            contact_forces: make("contact", "contact_forces", &pl0),
            contact_sums: make("contact_sums", "contact_forces", &pl0),
            bond_forces: make("bond", "bond_forces", &pl0),
            crush_update: make("crush", "crush_update", &pl0),
            crush_sums: make("crush_sums", "crush_update", &pl0),
            integrate: make("integrate", "integrate", &pl0),
            step_end: make("step", "step_end", &pl0),
            fire_power: make("fire", "fire_power", &pl0),
            fire_ctrl: make("fire", "fire_ctrl", &pl0),
            wall_reduce: make("step", "wall_reduce", &pl0),
            layout0,
        })
    }
}

/// The simulation's GPU buffers.
struct Buffers {
    params: wgpu::Buffer,
    particles: wgpu::Buffer,
    fm: wgpu::Buffer,
    refpos: wgpu::Buffer,
    ctrl: wgpu::Buffer,
    walls: wgpu::Buffer,
    wall_sums: wgpu::Buffer,
    cell_of: wgpu::Buffer,
    cell_start: wgpu::Buffer,
    cell_cursor: wgpu::Buffer,
    sorted: wgpu::Buffer,
    nbr_start: wgpu::Buffer,
    nbr: wgpu::Buffer,
    old_start: wgpu::Buffer,
    old_nbr: wgpu::Buffer,
    scan_blocks: wgpu::Buffer,
    bonds: wgpu::Buffer,
    bond_out: wgpu::Buffer,
    bond_refs: wgpu::Buffer,
    events: wgpu::Buffer,
}

impl Buffers {
    fn all_sizes(&self) -> u64 {
        [
            &self.params,
            &self.particles,
            &self.fm,
            &self.refpos,
            &self.ctrl,
            &self.walls,
            &self.wall_sums,
            &self.cell_of,
            &self.cell_start,
            &self.cell_cursor,
            &self.sorted,
            &self.nbr_start,
            &self.nbr,
            &self.old_start,
            &self.old_nbr,
            &self.scan_blocks,
            &self.bonds,
            &self.bond_out,
            &self.bond_refs,
            &self.events,
        ]
        .iter()
        .map(|b| b.size())
        .sum()
    }
}

/// Particle state read back from the GPU (positions as f64 = hi + lo).
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleState {
    pub pos: DVec3,
    pub radius: f64,
    pub vel: DVec3,
    pub spin: DVec3,
    pub mass: f64,
    pub inertia: f64,
    pub group: u32,
    /// Crushed (SPEC §6), and the current stiffness factor (1; 0.5 after crushing, recovering).
    pub crushed: bool,
    pub stiffness_factor: f64,
    /// Removed from the simulation (e.g. a floater taken out during generation).
    pub removed: bool,
}

/// A parallel bond as read back (the caller's particle indices; force and moments act on `j`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondState {
    pub i: u32,
    pub j: u32,
    /// `BOND_INTACT`, `BOND_TENSION` or `BOND_SHEAR`.
    pub state: u32,
    /// R̄ [m].
    pub radius: f64,
    /// Normal force [N], compression positive.
    pub normal_force: f64,
    pub shear_force: DVec3,
    pub twisting_moment: f64,
    pub bending_moment: DVec3,
    pub energy: f64,
    /// Step at which it broke (broken bonds only).
    pub broke_at: u32,
}

/// What an event was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A bond broke in tension (σ_max ≥ S̄n).
    Tension,
    /// A bond broke in shear (τ_max ≥ S̄s).
    Shear,
    /// A particle crushed (σ_ch ≥ σ_crush).
    Crush,
}

/// One entry of the break/crush log (caller's indices).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Event {
    pub step: u32,
    pub time: f64,
    pub kind: EventKind,
    /// Bond: index into `bonds()`; crush: the particle.
    pub id: u32,
    /// Bond: its two particles; crush: the particle twice.
    pub particles: (u32, u32),
    pub pos: DVec3,
    /// The stress that did it [Pa] (σ_max, τ_max or σ_ch).
    pub stress: f64,
    /// Bond: the other peak stress; crush: the particle's strength [Pa].
    pub other: f64,
}

/// Force and moment on a particle from the last step, with its strain-energy share and
/// critical time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleForce {
    pub force: DVec3,
    pub moment: DVec3,
    pub strain_energy: f64,
    pub critical_dt: f64,
}

/// A wall's state and the sums of the particles' action on it over the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallState {
    pub point: DVec3,
    pub radius: f64,
    /// Total force the particles exert on the wall [N] (a cylinder: its axial part only; the
    /// radial forces cancel around it).
    pub force: DVec3,
    /// Sum of the normal forces the particles exert on the wall [N]: along the outward normal of
    /// a plane, radially outward on a cylinder. Compression positive.
    pub normal_force: f64,
    /// Sum of the normal stiffnesses of its contacts [N/m].
    pub stiffness: f64,
    /// A plane's outward normal, a cylinder's axis.
    pub normal: DVec3,
    pub is_cylinder: bool,
}

/// One live contact (overlap > 0) as read back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactInfo {
    pub i: u32,
    /// Other particle, or `WALL_BIT | wall`.
    pub j: u32,
    pub overlap: f64,
    pub shear: DVec3,
}

pub struct Simulation {
    pub gpu: Gpu,
    pipes: Pipelines,
    bufs: Buffers,
    bind0: wgpu::BindGroup,
    params: GpuParams,
    config: SimConfig,
    n: u32,
    n_walls: u32,
    nbr_capacity: u32,
    disp: (u32, u32),
    cell_disp: (u32, u32),
    steps: u64,
    gpu_step: u32,
    /// Storage index -> the caller's particle index, and back.
    order: Vec<u32>,
    user_to_gpu: Vec<u32>,
    /// A rebuild is recorded before the next step (at the start, and after a rebuild halt).
    need_rebuild: bool,
    /// The next rebuild keeps the saved old lists (after an overflow).
    recovering: bool,
    /// Steps the last submission ran before a rebuild halt (sizes the next submission).
    last_interval: u64,
    /// Number of list overflows recovered so far.
    pub overflows_recovered: u32,
    n_bonds: u32,
    bond_disp: (u32, u32),
    /// Bonds in storage order -> the caller's bond index, and each bond's caller particle ids.
    bond_user: Vec<u32>,
    bond_pairs: Vec<(u32, u32)>,
    /// Events drained from the GPU log so far (sorted by step, kind, id within each drain).
    events_drained: u32,
    events: Vec<Event>,
    /// Δt of the next step, as the last control-block readback gave it.
    next_dt: f64,
}

/// The host side of a simulation's state, as saved in state files.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct HostState {
    config: SimConfig,
    n: u32,
    n_walls: u32,
    nbr_capacity: u32,
    disp: (u32, u32),
    cell_disp: (u32, u32),
    steps: u64,
    gpu_step: u32,
    need_rebuild: bool,
    recovering: bool,
    last_interval: u64,
    overflows_recovered: u32,
    n_bonds: u32,
    bond_disp: (u32, u32),
    events_drained: u32,
}

/// GPU buffers saved in a state file, by name (all but the scan scratch).
const SAVED_BUFFERS: [&str; 18] = [
    "particles",
    "fm",
    "refpos",
    "ctrl",
    "walls",
    "wall_sums",
    "cell_of",
    "cell_start",
    "cell_cursor",
    "sorted",
    "nbr_start",
    "nbr",
    "old_start",
    "old_nbr",
    "bonds",
    "bond_out",
    "bond_refs",
    "events",
];

fn u32s(bytes: &[u8]) -> Vec<u32> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// Storage bindings of the state bind group (1..=N_STORAGE; 0 is the uniform).
const N_STORAGE: u32 = crate::gpu::STORAGE_BUFFERS_NEEDED;

/// Stages of a neighbour rebuild, in order.
pub const REBUILD_STAGES: [&str; 9] = [
    "copy_old",
    "cell_clear",
    "cell_count",
    "scan_cells",
    "cell_scatter",
    "nbr_count",
    "scan_nbr",
    "nbr_fill",
    "finish",
];

/// The uniform grid of the neighbour search: cells of at least 2 R_max + skin over the particles'
/// bounding box with a margin, coarsened when it would exceed 8 cells per particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub origin: [f32; 3],
    pub cell: f32,
    pub dims: [u32; 3],
}

impl Grid {
    pub fn for_particles(particles: &[ParticleInit], skin: f64) -> Grid {
        let rmax = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
        let mut lo = DVec3::splat(f64::MAX);
        let mut hi = DVec3::splat(f64::MIN);
        for p in particles {
            lo = lo.min(p.pos);
            hi = hi.max(p.pos);
        }
        let mut cell = 2.0 * rmax + skin;
        let ext = (hi - lo) * 1.1 + DVec3::splat(2.0 * cell);
        let origin = (lo + hi) * 0.5 - ext * 0.5;
        let max_cells = (8 * particles.len() as u64).max(4096);
        let mut dims;
        loop {
            dims = (ext / cell).ceil().max(DVec3::ONE);
            if (dims.x * dims.y * dims.z) as u64 <= max_cells {
                break;
            }
            cell *= 1.26;
        }
        Grid {
            origin: [origin.x as f32, origin.y as f32, origin.z as f32],
            cell: cell as f32,
            dims: [dims.x as u32, dims.y as u32, dims.z as u32],
        }
    }
    pub fn n_cells(&self) -> u32 {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// Particle indices sorted along a Morton (Z-order) curve of their grid cells, ties by index.
fn morton_order(particles: &[ParticleInit], grid: &Grid) -> Vec<u32> {
    fn spread(v: u32) -> u64 {
        let mut x = v as u64 & 0x1F_FFFF;
        x = (x | x << 32) & 0x1F_0000_0000_FFFF;
        x = (x | x << 16) & 0x1F_0000_FF00_00FF;
        x = (x | x << 8) & 0x100F_00F0_0F00_F00F;
        x = (x | x << 4) & 0x10C3_0C30_C30C_30C3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let o = DVec3::new(grid.origin[0] as f64, grid.origin[1] as f64, grid.origin[2] as f64);
    let c = grid.cell as f64;
    let mut keys: Vec<(u64, u32)> = particles
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = ((p.pos - o) / c).max(DVec3::ZERO);
            let key = spread(q.x as u32) | spread(q.y as u32) << 1 | spread(q.z as u32) << 2;
            (key, i as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// A storage buffer of at least `bytes` (rounded up to 16), refused when it would exceed the
/// adapter's binding limit.
fn storage_buffer(gpu: &Gpu, name: &str, bytes: u64) -> Result<wgpu::Buffer> {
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
fn wall_sums_bytes(groups: u32) -> u64 {
    16 * (MAX_WALLS as u64 * (1 + groups as u64) + groups as u64)
}

fn dispatch_2d(groups: u32) -> (u32, u32) {
    if groups <= 65535 {
        (groups.max(1), 1)
    } else {
        (65535, groups.div_ceil(65535))
    }
}

impl Simulation {
    /// Creates a simulation on `gpu` from particles and walls.
    pub fn new(gpu: Gpu, particles: &[ParticleInit], walls: &[WallInit], config: SimConfig) -> Result<Simulation> {
        if particles.is_empty() {
            return Err(Error::Invalid("a simulation needs at least one particle".into()));
        }
        if walls.len() > MAX_WALLS {
            return Err(Error::Invalid(format!(
                "{} walls given; at most {MAX_WALLS} are supported",
                walls.len()
            )));
        }
        if config.groups.len() > MAX_GROUPS {
            return Err(Error::Invalid(format!(
                "{} groups given; at most {MAX_GROUPS} are supported",
                config.groups.len()
            )));
        }
        let n = particles.len() as u32;
        let mat = &config.material;
        let rmin = particles.iter().map(|p| p.radius).fold(f64::MAX, f64::min);
        if !(rmin > 0.0) {
            return Err(Error::Invalid("every particle radius must be > 0".into()));
        }
        let skin = config.skin.unwrap_or(0.1 * rmin);
        let grid = Grid::for_particles(particles, skin);
        let (origin, cell) = (grid.origin, grid.cell);
        let dims = grid.dims;
        let grid_dims = dims;
        let n_cells = grid_dims[0] * grid_dims[1] * grid_dims[2];
        let particle_groups = n.div_ceil(WG);
        let disp = dispatch_2d(particle_groups);
        let cell_disp = dispatch_2d((n_cells + 1).div_ceil(WG));
        let n_blocks_cells = n_cells.div_ceil(SCAN_BLOCK);
        let n_blocks_nbr = n.div_ceil(SCAN_BLOCK);
        let force_groups = disp.0 * disp.1;

        let (dt_fixed, dt_safety, dt_max) = match config.time_step {
            TimeStep::Fixed(dt) => (dt, 0.8, dt),
            TimeStep::Auto { safety, max } => (0.0, safety, max),
        };
        let mut group_velocity = [[0f32; 4]; MAX_GROUPS];
        let mut group_spin = [[0f32; 4]; MAX_GROUPS];
        for (g, m) in config.groups.iter().enumerate() {
            let (v, w) = match m {
                GroupMotion::Free => continue,
                GroupMotion::Driven(v) => (*v, DVec3::ZERO),
                GroupMotion::DrivenSpin(v, w) => (*v, *w),
            };
            group_velocity[g] = [v.x as f32, v.y as f32, v.z as f32, 1.0];
            group_spin[g] = [w.x as f32, w.y as f32, w.z as f32, 1.0];
        }
        let nbr_capacity = ((config.initial_entries_per_particle * n as f64).ceil() as u32).max(64);
        let params = GpuParams {
            n_particles: n,
            n_walls: walls.len() as u32,
            n_cells,
            dispatch_x: disp.0,
            grid_origin: origin,
            cell_size: cell,
            grid_dims,
            nbr_capacity,
            contact_modulus: mat.contact_modulus as f32,
            stiffness_ratio: mat.stiffness_ratio as f32,
            friction: mat.friction as f32,
            damping: mat.damping as f32,
            gravity: [config.gravity.x as f32, config.gravity.y as f32, config.gravity.z as f32],
            skin: skin as f32,
            dt_fixed: dt_fixed as f32,
            dt_safety: dt_safety as f32,
            dt_max: dt_max as f32,
            n_blocks_cells,
            n_blocks_nbr,
            max_radius: particles.iter().map(|p| p.radius as f32).fold(0.0, f32::max),
            n_bonds: 0,
            model_flags: (if mat.bond_breaking { MODEL_BOND_BREAKING } else { 0 }) | (if mat.crushing { MODEL_CRUSHING } else { 0 }),
            crush_radius: mat.crushing_porosity_radius as f32,
            crush_n_min: mat.crushing_porosity_min as f32,
            event_capacity: if mat.crushing { n } else { 0 },
            minimise: 0,
            group_velocity,
            group_spin,
        };

        // particles are stored in the order of a Morton curve through the grid, so that the
        // neighbours a kernel reads sit close in memory; `order` maps storage to the caller's ids
        let order = morton_order(particles, &grid);
        let mut user_to_gpu = vec![0u32; particles.len()];
        for (k, &u) in order.iter().enumerate() {
            user_to_gpu[u as usize] = k as u32;
        }
        let radii: Vec<f64> = particles.iter().map(|p| p.radius).collect();
        let strengths = if mat.crushing {
            crate::rock::crushing_strengths(mat, &radii, config.seed)
        } else {
            vec![0.0; particles.len()]
        };
        let gp: Vec<GpuParticle> = order
            .iter()
            .map(|&u| (&particles[u as usize], strengths[u as usize]))
            .map(|(p, strength)| {
                let (m, inertia) = sphere_mass_inertia(p.radius, mat.density);
                let (pos_hi, pos_lo) = to_fixed3(p.pos);
                let mut flags = (p.group & 0xFF) << GROUP_SHIFT;
                if matches!(
                    config.groups.get(p.group as usize),
                    Some(GroupMotion::Driven(_) | GroupMotion::DrivenSpin(..))
                ) {
                    flags |= FLAG_DRIVEN;
                }
                GpuParticle {
                    pos_hi,
                    radius: p.radius as f32,
                    pos_lo,
                    mass: m as f32,
                    vel: [p.vel.x as f32, p.vel.y as f32, p.vel.z as f32],
                    inertia: inertia as f32,
                    spin: [p.spin.x as f32, p.spin.y as f32, p.spin.z as f32],
                    stiffness_factor: 1.0,
                    flags,
                    crush_strength: strength as f32,
                    crush_porosity: 0.0,
                    load: 0.0,
                }
            })
            .collect();
        let gw: Vec<GpuWall> = walls.iter().map(gpu_wall).collect();
        // initial Δt for the first shear increment: the fixed step or the free-particle estimate
        let dt0 = match config.time_step {
            TimeStep::Fixed(dt) => dt as f32,
            TimeStep::Auto { safety, max } => {
                let mut c = f64::MAX;
                for p in &gp {
                    let kp = 4.0 * mat.contact_modulus * p.radius as f64;
                    let kt = kp * (1.0 + 1.0 / mat.stiffness_ratio);
                    c = c.min((p.mass as f64 / kt).sqrt());
                }
                (safety * c).min(max) as f32
            }
        };
        let ctrl = GpuCtrl {
            rebuild: 0,
            dt_min_bits: 0x7F80_0000,
            dt: dt0,
            dt_prev: dt0,
            ..Default::default()
        };

        let dev = &gpu.device;
        let make = |name: &str, bytes: u64| storage_buffer(&gpu, name, bytes);
        let nb = n as u64;
        let entry = size_of::<NbrEntry>() as u64;
        let bufs = Buffers {
            params: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("params"),
                size: size_of::<GpuParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            particles: make("particles", nb * size_of::<GpuParticle>() as u64)?,
            fm: make("force+moment", nb * 32)?,
            refpos: make("reference positions", nb * 16)?,
            ctrl: make("ctrl", size_of::<GpuCtrl>() as u64)?,
            walls: make("walls", (MAX_WALLS * size_of::<GpuWall>()) as u64)?,
            wall_sums: make("wall sums", wall_sums_bytes(force_groups))?,
            cell_of: make("cell of particle", nb * 4)?,
            cell_start: make("cell start", (n_cells as u64 + 1) * 4)?,
            cell_cursor: make("cell cursor", n_cells as u64 * 4)?,
            sorted: make("particles sorted by cell", nb * 16)?,
            nbr_start: make("neighbour start", (nb + 1) * 4)?,
            nbr: make("neighbour entries", nbr_capacity as u64 * entry)?,
            old_start: make("old neighbour start", (nb + 1) * 4)?,
            old_nbr: make("old neighbour entries", nbr_capacity as u64 * entry)?,
            scan_blocks: make("scan block sums", n_blocks_cells.max(n_blocks_nbr) as u64 * 4)?,
            bonds: make("bonds", 16)?,
            bond_out: make("bond forces", 16)?,
            bond_refs: make("bond references", (nb + 1) * 4)?,
            events: make("event log", params.event_capacity as u64 * size_of::<GpuEvent>() as u64)?,
        };
        let q = &gpu.queue;
        q.write_buffer(&bufs.params, 0, bytemuck::bytes_of(&params));
        q.write_buffer(&bufs.particles, 0, bytemuck::cast_slice(&gp));
        q.write_buffer(&bufs.ctrl, 0, bytemuck::bytes_of(&ctrl));
        if !gw.is_empty() {
            q.write_buffer(&bufs.walls, 0, bytemuck::cast_slice(&gw));
        }
        let pipes = Pipelines::new(&gpu)?;
        let bind0 = Self::bind_group(&gpu, &pipes, &bufs);
        Ok(Simulation {
            gpu,
            pipes,
            bufs,
            bind0,
            params,
            config,
            n,
            n_walls: walls.len() as u32,
            nbr_capacity,
            disp,
            cell_disp,
            steps: 0,
            gpu_step: 0,
            order,
            user_to_gpu,
            need_rebuild: true,
            recovering: false,
            last_interval: u64::MAX,
            overflows_recovered: 0,
            n_bonds: 0,
            bond_disp: (0, 0),
            bond_user: Vec::new(),
            bond_pairs: Vec::new(),
            events_drained: 0,
            events: Vec::new(),
            next_dt: dt0 as f64,
        })
    }

    fn bind_group(gpu: &Gpu, pipes: &Pipelines, b: &Buffers) -> wgpu::BindGroup {
        let list = [
            &b.params,
            &b.particles,
            &b.fm,
            &b.refpos,
            &b.ctrl,
            &b.walls,
            &b.wall_sums,
            &b.cell_of,
            &b.cell_start,
            &b.cell_cursor,
            &b.sorted,
            &b.nbr_start,
            &b.nbr,
            &b.old_start,
            &b.old_nbr,
            &b.scan_blocks,
            &b.bonds,
            &b.bond_out,
            &b.bond_refs,
            &b.events,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = list
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: buf.as_entire_binding(),
            })
            .collect();
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("state"),
            layout: &pipes.layout0,
            entries: &entries,
        })
    }

    /// Records a neighbour rebuild (SPEC §3.1).
    fn encode_rebuild(&self, pass: &mut wgpu::ComputePass, keep_old: bool) {
        self.encode_rebuild_stages(pass, keep_old, usize::MAX);
    }

    /// The rebuild's first `stages` stages (all of them for usize::MAX); see `REBUILD_STAGES`.
    fn encode_rebuild_stages(&self, pass: &mut wgpu::ComputePass, keep_old: bool, stages: usize) {
        let p = &self.pipes;
        let (px, py) = self.disp;
        let (nbc, nbn) = (self.params.n_blocks_cells, self.params.n_blocks_nbr);
        let seq: [(&wgpu::ComputePipeline, u32, u32, usize); 13] = [
            (&p.copy_old, px, py, 0),
            (&p.cell_clear, self.cell_disp.0, self.cell_disp.1, 1),
            (&p.cell_count, px, py, 2),
            (&p.scan_cells[0], nbc, 1, 3),
            (&p.scan_cells[1], 1, 1, 3),
            (&p.scan_cells[2], nbc, 1, 3),
            (&p.cell_scatter, px, py, 4),
            (&p.nbr_count, px, py, 5),
            (&p.scan_nbr[0], nbn, 1, 6),
            (&p.scan_nbr[1], 1, 1, 6),
            (&p.scan_nbr[2], nbn, 1, 6),
            (&p.nbr_fill, px, py, 7),
            (&p.rebuild_finish, 1, 1, 8),
        ];
        for (pipe, x, y, stage) in seq {
            if stage >= stages || (stage == 0 && keep_old) {
                continue;
            }
            pass.set_pipeline(pipe);
            pass.dispatch_workgroups(x, y, 1);
        }
    }

    /// Records one step (SPEC §3 items 2-8; the rebuild is recorded apart).
    fn encode_step(&self, pass: &mut wgpu::ComputePass, sums: bool) {
        let p = &self.pipes;
        if self.n_bonds > 0 {
            pass.set_pipeline(&p.bond_forces);
            pass.dispatch_workgroups(self.bond_disp.0, self.bond_disp.1, 1);
        }
        pass.set_pipeline(if sums { &p.contact_sums } else { &p.contact_forces });
        pass.dispatch_workgroups(self.disp.0, self.disp.1, 1);
        if self.params.model_flags & MODEL_CRUSHING != 0 {
            pass.set_pipeline(if sums { &p.crush_sums } else { &p.crush_update });
            pass.dispatch_workgroups(self.disp.0, self.disp.1, 1);
        }
        if self.params.minimise != 0 {
            pass.set_pipeline(&p.fire_power);
            pass.dispatch_workgroups(self.disp.0, self.disp.1, 1);
            pass.set_pipeline(&p.fire_ctrl);
            pass.dispatch_workgroups(1, 1, 1);
        }
        pass.set_pipeline(&p.integrate);
        pass.dispatch_workgroups(self.disp.0, self.disp.1, 1);
        pass.set_pipeline(&p.step_end);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// Advances `steps` steps, up to `steps_per_submit` per GPU submission.
    pub fn step(&mut self, steps: u64) -> Result<()> {
        let mut remaining = steps;
        while remaining > 0 {
            let spb = self.config.steps_per_submit.max(1) as u64;
            // after a rebuild halt, size the submission to the observed rebuild interval
            let k = remaining.min(spb).min(self.last_interval.saturating_add(8).max(8));
            let before = self.gpu_step;
            let mut enc = self
                .gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("steps"),
                    timestamp_writes: None,
                });
                pass.set_bind_group(0, &self.bind0, &[]);
                if self.need_rebuild {
                    self.encode_rebuild(&mut pass, self.recovering);
                }
                for s in 0..k {
                    self.encode_step(&mut pass, s + 1 == k);
                }
                pass.set_pipeline(&self.pipes.wall_reduce);
                pass.dispatch_workgroups(1, 1, 1);
            }
            self.gpu.queue.submit([enc.finish()]);
            let c = self.ctrl()?;
            self.next_dt = c.dt as f64;
            self.drain_events(c.n_events)?;
            let done = c.step.wrapping_sub(before) as u64;
            self.gpu_step = c.step;
            self.steps += done;
            remaining -= done.min(remaining);
            self.need_rebuild = false;
            self.recovering = false;
            match c.halt {
                // a submission that ran through: let the next ones grow back towards steps_per_submit
                0 => self.last_interval = self.last_interval.saturating_mul(2),
                HALT_OVERFLOW => {
                    self.grow_lists(c.overflow)?;
                    self.need_rebuild = true;
                    self.recovering = true;
                    self.clear_halt();
                }
                _ => {
                    self.need_rebuild = true;
                    self.last_interval = done;
                    self.clear_halt();
                }
            }
        }
        Ok(())
    }

    fn clear_halt(&self) {
        // ctrl.overflow = 0 and ctrl.halt = 0 (byte offsets 4 and 44 of GpuCtrl)
        self.gpu.queue.write_buffer(&self.bufs.ctrl, 4, bytemuck::cast_slice(&[0u32]));
        self.gpu.queue.write_buffer(&self.bufs.ctrl, 44, bytemuck::cast_slice(&[0u32]));
    }

    /// After an overflow: larger neighbour lists, keeping the saved old lists, then the
    /// interrupted rebuild runs again from the same state.
    fn grow_lists(&mut self, needed: u32) -> Result<()> {
        let needed = if needed == u32::MAX {
            self.nbr_capacity as u64 * 2
        } else {
            needed as u64
        };
        let new_cap = (needed + needed / 8 + 1024).min(u32::MAX as u64 / 2) as u32;
        let bytes = new_cap as u64 * size_of::<NbrEntry>() as u64;
        let nbr = storage_buffer(&self.gpu, "neighbour entries", bytes)?;
        let old = storage_buffer(&self.gpu, "old neighbour entries", bytes)?;
        let dev = &self.gpu.device;
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("grow lists") });
        enc.copy_buffer_to_buffer(&self.bufs.old_nbr, 0, &old, 0, self.bufs.old_nbr.size());
        self.gpu.queue.submit([enc.finish()]);
        self.bufs.nbr = nbr;
        self.bufs.old_nbr = old;
        self.nbr_capacity = new_cap;
        self.params.nbr_capacity = new_cap;
        self.gpu.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
        self.bind0 = Self::bind_group(&self.gpu, &self.pipes, &self.bufs);
        self.overflows_recovered += 1;
        Ok(())
    }

    /// Wall-clock seconds per dispatch of each stage, measured by dispatching it `reps` times in
    /// one submission. The rebuild's stages are timed as differences of growing prefixes.
    /// The state changes: profile at the end of a run, not in the middle of one.
    pub fn profile(&mut self, reps: u32) -> Result<Vec<(String, f64)>> {
        let time = |sim: &Simulation, f: &dyn Fn(&mut wgpu::ComputePass)| -> Result<f64> {
            let mut enc = sim
                .gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("profile"),
                    timestamp_writes: None,
                });
                pass.set_bind_group(0, &sim.bind0, &[]);
                for _ in 0..reps {
                    f(&mut pass);
                }
            }
            let t = std::time::Instant::now();
            sim.gpu.queue.submit([enc.finish()]);
            sim.ctrl()?;
            Ok(t.elapsed().as_secs_f64() / reps as f64)
        };
        let mut out = Vec::new();
        let d = self.disp;
        let mut stages = vec![
            ("contact_forces", &self.pipes.contact_forces, d),
            ("contact_sums", &self.pipes.contact_sums, d),
            ("integrate", &self.pipes.integrate, d),
        ];
        if self.n_bonds > 0 {
            stages.push(("bond_forces", &self.pipes.bond_forces, self.bond_disp));
        }
        if self.params.model_flags & MODEL_CRUSHING != 0 {
            stages.push(("crush_update", &self.pipes.crush_update, d));
            stages.push(("crush_sums", &self.pipes.crush_sums, d));
        }
        for (name, pipe, dd) in stages {
            out.push((
                name.to_string(),
                time(self, &|pass| {
                    pass.set_pipeline(pipe);
                    pass.dispatch_workgroups(dd.0, dd.1, 1);
                })?,
            ));
        }
        let mut prev = 0.0;
        for (k, name) in REBUILD_STAGES.iter().enumerate() {
            let t = time(self, &|pass| self.encode_rebuild_stages(pass, true, k + 1))?;
            out.push((format!("rebuild:{name}"), t - prev));
            prev = t;
        }
        self.need_rebuild = true;
        Ok(out)
    }

    /// Asks for a neighbour rebuild before the next step.
    pub fn force_rebuild(&mut self) {
        self.need_rebuild = true;
    }

    /// Δt of the next step (no readback: the last `step` brought it back).
    pub fn next_dt(&self) -> f64 {
        self.next_dt
    }

    pub fn ctrl(&self) -> Result<GpuCtrl> {
        Ok(self.gpu.read_pod::<GpuCtrl>(&self.bufs.ctrl, 0, 1)?[0])
    }

    pub fn n_particles(&self) -> usize {
        self.n as usize
    }
    pub fn n_walls(&self) -> usize {
        self.n_walls as usize
    }
    /// Steps done since creation.
    pub fn steps_done(&self) -> u64 {
        self.steps
    }
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    pub fn skin(&self) -> f64 {
        self.params.skin as f64
    }
    /// Capacity of the neighbour lists (entries).
    pub fn list_capacity(&self) -> u32 {
        self.nbr_capacity
    }
    /// Bytes of all GPU buffers.
    pub fn gpu_bytes(&self) -> u64 {
        self.bufs.all_sizes()
    }

    /// Simulated time [s].
    pub fn time(&self) -> Result<f64> {
        let c = self.ctrl()?;
        Ok((((c.time_hi as i64) << 32) | c.time_lo as i64) as f64 / TIME_SCALE)
    }

    /// The GPU's particle array in storage order (see `storage_order`).
    pub fn raw_particles(&self) -> Result<Vec<GpuParticle>> {
        self.gpu.read_pod(&self.bufs.particles, 0, self.n as usize)
    }

    /// Storage index -> the caller's particle index. `raw_particles`, `neighbor_lists`,
    /// `twin` and `forces_storage` use storage order; everything else the caller's order.
    pub fn storage_order(&self) -> &[u32] {
        &self.order
    }

    /// The caller's index of a particle -> its storage index.
    pub fn storage_index(&self, user: usize) -> usize {
        self.user_to_gpu[user] as usize
    }

    fn to_user<T: Clone>(&self, v: Vec<T>) -> Vec<T> {
        self.user_to_gpu.iter().map(|&k| v[k as usize].clone()).collect()
    }

    /// Particle states in the caller's order.
    pub fn particles(&self) -> Result<Vec<ParticleState>> {
        Ok(self.to_user(self.particles_storage()?))
    }

    fn particles_storage(&self) -> Result<Vec<ParticleState>> {
        Ok(self
            .raw_particles()?
            .iter()
            .map(|p| ParticleState {
                pos: from_fixed3(p.pos_hi, p.pos_lo),
                radius: p.radius as f64,
                vel: DVec3::from_array(p.vel.map(|v| v as f64)),
                spin: DVec3::from_array(p.spin.map(|v| v as f64)),
                mass: p.mass as f64,
                inertia: p.inertia as f64,
                group: (p.flags >> GROUP_SHIFT) & 0xFF,
                crushed: p.flags & FLAG_CRUSHED != 0,
                stiffness_factor: p.stiffness_factor as f64,
                removed: p.flags & FLAG_REMOVED != 0,
            })
            .collect())
    }

    /// Forces and moments of the last step, in the caller's order.
    pub fn forces(&self) -> Result<Vec<ParticleForce>> {
        Ok(self.to_user(self.forces_storage()?))
    }

    /// Forces and moments of the last step, in storage order.
    pub fn forces_storage(&self) -> Result<Vec<ParticleForce>> {
        let raw: Vec<[f32; 4]> = self.gpu.read_pod(&self.bufs.fm, 0, 2 * self.n as usize)?;
        Ok(raw
            .chunks(2)
            .map(|c| ParticleForce {
                force: DVec3::new(c[0][0] as f64, c[0][1] as f64, c[0][2] as f64),
                moment: DVec3::new(c[1][0] as f64, c[1][1] as f64, c[1][2] as f64),
                strain_energy: c[0][3] as f64,
                critical_dt: c[1][3] as f64,
            })
            .collect())
    }

    /// Walls with the sums of the last step of the last `step` call.
    pub fn walls(&self) -> Result<Vec<WallState>> {
        let nw = self.n_walls as usize;
        let w: Vec<GpuWall> = self.gpu.read_pod(&self.bufs.walls, 0, nw)?;
        let s: Vec<[f32; 4]> = self.gpu.read_pod(&self.bufs.wall_sums, 0, nw)?;
        Ok((0..nw)
            .map(|k| {
                let n = DVec3::from_array(w[k].n.map(|v| v as f64));
                let (force, normal_force) = if w[k].kind == WALL_CYLINDER {
                    (n * s[k][1] as f64, s[k][0] as f64)
                } else {
                    let f = DVec3::new(s[k][0] as f64, s[k][1] as f64, s[k][2] as f64);
                    (f, f.dot(n))
                };
                WallState {
                    point: from_fixed3(w[k].p_hi, w[k].p_lo),
                    radius: from_fixed(w[k].radius_hi, w[k].radius_lo),
                    force,
                    normal_force,
                    stiffness: s[k][3] as f64,
                    normal: n,
                    is_cylinder: w[k].kind == WALL_CYLINDER,
                }
            })
            .collect())
    }

    fn check_wall(&self, w: usize) -> Result<()> {
        if w >= self.n_walls as usize {
            return Err(Error::Invalid(format!("wall {w} does not exist ({} walls)", self.n_walls)));
        }
        Ok(())
    }

    /// Sets a wall's translation velocity (applies from the next step).
    pub fn set_wall_velocity(&mut self, w: usize, v: DVec3) -> Result<()> {
        self.check_wall(w)?;
        let off = (w * size_of::<GpuWall>()) as u64 + WALL_VEL_OFFSET;
        self.gpu
            .queue
            .write_buffer(&self.bufs.walls, off, bytemuck::cast_slice(&[v.x as f32, v.y as f32, v.z as f32]));
        Ok(())
    }

    /// Sets a cylinder wall's radial velocity (applies from the next step).
    pub fn set_wall_radial_velocity(&mut self, w: usize, v: f64) -> Result<()> {
        self.check_wall(w)?;
        let off = (w * size_of::<GpuWall>()) as u64 + WALL_RADIAL_VEL_OFFSET;
        self.gpu
            .queue
            .write_buffer(&self.bufs.walls, off, bytemuck::cast_slice(&[v as f32]));
        Ok(())
    }

    /// Sets the prescribed velocity of a driven group.
    pub fn set_group_velocity(&mut self, g: usize, v: DVec3) -> Result<()> {
        self.set_group_motion(
            g,
            v,
            DVec3::from_array(
                self.params
                    .group_spin
                    .get(g)
                    .map_or([0.0; 3], |w| [w[0], w[1], w[2]])
                    .map(|x| x as f64),
            ),
        )
    }

    /// Sets the prescribed velocity and angular velocity of a driven group.
    pub fn set_group_motion(&mut self, g: usize, v: DVec3, w: DVec3) -> Result<()> {
        if g >= MAX_GROUPS {
            return Err(Error::Invalid(format!("group {g} out of range (at most {MAX_GROUPS})")));
        }
        self.params.group_velocity[g] = [v.x as f32, v.y as f32, v.z as f32, 1.0];
        self.params.group_spin[g] = [w.x as f32, w.y as f32, w.z as f32, 1.0];
        self.gpu.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
        Ok(())
    }

    /// Neighbour lists as (start offsets, entries), for inspection and tests.
    pub fn neighbor_lists(&self) -> Result<(Vec<u32>, Vec<NbrEntry>)> {
        let start: Vec<u32> = self.gpu.read_pod(&self.bufs.nbr_start, 0, self.n as usize + 1)?;
        let total = start[self.n as usize] as usize;
        let mut entries: Vec<NbrEntry> = self.gpu.read_pod(&self.bufs.nbr, 0, total)?;
        for e in entries.iter_mut() {
            e.id &= !HIST_BIT;
        }
        Ok((start, entries))
    }

    /// Particles as measurement grains (caller's order).
    pub fn grains(&self) -> Result<Vec<crate::measure::Grain>> {
        Ok(self
            .particles()?
            .iter()
            .map(|p| crate::measure::Grain {
                pos: p.pos,
                radius: p.radius,
                vel: p.vel,
                removed: p.removed,
            })
            .collect())
    }

    /// Ball-ball contact forces of the current state, recomputed on the host in f64 from the
    /// read-back geometry and shear histories (caller's indices): for averaged stresses and the
    /// unbalanced-force ratio. An intact bond adds its force to its pair's contact, or counts as
    /// a contact of its own where the surfaces do not touch. Ball-wall contacts are in `walls()`.
    pub fn pair_contacts(&self) -> Result<Vec<crate::measure::PairContact>> {
        let (start, entries) = self.neighbor_lists()?;
        let raw = self.raw_particles()?;
        // intact bonds by storage pair: (contact point, force on the second particle)
        let mut bonded = std::collections::BTreeMap::new();
        for b in self.raw_bonds()? {
            if b.state != BOND_INTACT {
                continue;
            }
            let (pa, pb) = (&raw[b.a as usize], &raw[b.b as usize]);
            let (xa, xb) = (from_fixed3(pa.pos_hi, pa.pos_lo), from_fixed3(pb.pos_hi, pb.pos_lo));
            let d = xb - xa;
            let dist = d.length().max(1e-300);
            let n = d / dist;
            let gap = dist - pa.radius as f64 - pb.radius as f64;
            let point = xa + (pa.radius as f64 + 0.5 * gap) * n;
            let force = b.fnorm as f64 * n + DVec3::from_array(b.fs.map(|v| v as f64));
            bonded.insert((b.a as usize, b.b as usize), (point, force));
        }
        let e4 = 4.0 * self.params.contact_modulus as f64;
        let mut out = Vec::new();
        for i in 0..self.n as usize {
            for e in &entries[start[i] as usize..start[i + 1] as usize] {
                if e.id & WALL_BIT != 0 || (e.id as usize) < i {
                    continue;
                }
                let j = e.id as usize;
                let (a, b) = (&raw[i], &raw[j]);
                let (xa, xb) = (from_fixed3(a.pos_hi, a.pos_lo), from_fixed3(b.pos_hi, b.pos_lo));
                let (ra, rb) = (a.radius as f64, b.radius as f64);
                let d = xb - xa;
                let dist = d.length();
                let u = ra + rb - dist;
                if u <= 0.0 || dist == 0.0 {
                    continue;
                }
                let n = d / dist;
                let (ka, kb) = (e4 * ra * a.stiffness_factor as f64, e4 * rb * b.stiffness_factor as f64);
                let kn = ka * kb / (ka + kb);
                let shear = DVec3::from_array(e.shear.map(|v| v as f64));
                let bond = bonded.remove(&(i, j)).map_or(DVec3::ZERO, |b| b.1);
                out.push(crate::measure::PairContact {
                    i: self.order[i] as usize,
                    j: self.order[j] as usize,
                    point: xa + (ra - 0.5 * u) * n,
                    force_on_j: kn * u * n + shear + bond,
                });
            }
        }
        for ((a, b), (point, force)) in bonded {
            out.push(crate::measure::PairContact {
                i: self.order[a] as usize,
                j: self.order[b] as usize,
                point,
                force_on_j: force,
            });
        }
        Ok(out)
    }

    /// Live contacts (overlap > 0), ball-ball once per pair, and ball-wall, with the caller's
    /// particle indices.
    pub fn contacts(&self) -> Result<Vec<ContactInfo>> {
        let (start, entries) = self.neighbor_lists()?;
        let ps = self.particles_storage()?;
        let walls: Vec<GpuWall> = self.gpu.read_pod(&self.bufs.walls, 0, self.n_walls as usize)?;
        let mut out = Vec::new();
        for i in 0..self.n as usize {
            for e in &entries[start[i] as usize..start[i + 1] as usize] {
                let overlap = if e.id & WALL_BIT == 0 {
                    let j = e.id as usize;
                    if j < i {
                        continue;
                    }
                    ps[i].radius + ps[j].radius - (ps[j].pos - ps[i].pos).length()
                } else {
                    let w = &walls[(e.id & 0xFF) as usize];
                    wall_overlap(w, ps[i].pos, ps[i].radius)
                };
                if overlap > 0.0 {
                    let j = if e.id & WALL_BIT == 0 { self.order[e.id as usize] } else { e.id };
                    out.push(ContactInfo {
                        i: self.order[i],
                        j,
                        overlap,
                        shear: DVec3::from_array(e.shear.map(|v| v as f64)),
                    });
                }
            }
        }
        Ok(out)
    }

    /// Kinetic (translation + rotation) and strain energy [J] (contacts and bonds).
    pub fn energy(&self) -> Result<(f64, f64)> {
        let (k, s) = energy_of(&self.particles()?, &self.forces()?);
        Ok((k, s + self.bond_energy()?))
    }

    /// Strain energy stored in the intact bonds [J].
    pub fn bond_energy(&self) -> Result<f64> {
        Ok(self.raw_bonds()?.iter().map(|b| b.energy as f64).sum())
    }

    /// The GPU's current input arrays and parameters, to start a CPU twin from the same numbers.
    pub fn twin(&self) -> Result<crate::cpu::CpuSim> {
        let ps = self.raw_particles()?;
        let ws: Vec<GpuWall> = self.gpu.read_pod(&self.bufs.walls, 0, self.n_walls as usize)?;
        let c = self.ctrl()?;
        let mut twin = crate::cpu::CpuSim::from_gpu(&ps, &ws, &self.params, c.dt as f64, self.config.steps_per_submit);
        twin.dt_prev = c.dt_prev as f64;
        twin.fire = crate::cpu::integrate::Fire {
            alpha: c.fire_alpha as f64,
            count: c.fire_count,
            mix: c.fire_mix as f64,
        };
        if !self.need_rebuild {
            // mid-run: the twin continues from the GPU's lists, shear histories and build positions
            let (start, entries) = self.neighbor_lists()?;
            twin.lists = crate::cpu::Lists {
                start,
                id: entries.iter().map(|e| e.id).collect(),
                shear: entries.iter().map(|e| DVec3::from_array(e.shear.map(|v| v as f64))).collect(),
            };
            let rp: Vec<[f32; 4]> = self.gpu.read_pod(&self.bufs.refpos, 0, self.n as usize)?;
            twin.refpos = rp.iter().map(|r| DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64)).collect();
            twin.wall_ref = ws
                .iter()
                .map(|w| (DVec3::from_array(w.ref_p.map(|v| v as f64)), w.ref_radius as f64))
                .collect();
            twin.rebuild = false;
        }
        if self.n_bonds == 0 {
            return Ok(twin);
        }
        let out: Vec<[f32; 4]> = self.gpu.read_pod(&self.bufs.bond_out, 0, 3 * self.n_bonds as usize)?;
        let (start, refs) = self.bond_refs()?;
        Ok(twin.with_bonds(&self.raw_bonds()?, &out, crate::cpu::BondRefs { start, refs }, c.step))
    }

    /// Installs parallel bonds (SPEC §5) between pairs of particles (the caller's indices) at
    /// their current positions, with the material's stiffnesses and strengths. The bond's rest
    /// length is the current centre distance, so it starts free of force. Bonds are installed
    /// once per simulation; afterwards they only break.
    pub fn install_bonds(&mut self, bonds: &[BondInit]) -> Result<()> {
        if self.n_bonds > 0 {
            return Err(Error::Invalid("bonds are already installed in this simulation".into()));
        }
        if bonds.is_empty() {
            return Ok(());
        }
        let mat = self.config.material.clone();
        if !(mat.bond_modulus > 0.0)
            || !(mat.bond_normal_strength > 0.0)
            || !(mat.bond_shear_strength > 0.0)
            || !(mat.bond_stiffness_ratio > 0.0)
        {
            return Err(Error::Invalid(
                "bonds need material.bond_modulus, bond_stiffness_ratio, bond_normal_strength and bond_shear_strength > 0".into(),
            ));
        }
        let raw = self.raw_particles()?;
        let mut list: Vec<(u32, u32, usize, GpuBond)> = Vec::with_capacity(bonds.len());
        for (k, b) in bonds.iter().enumerate() {
            if b.i as usize >= self.n as usize || b.j as usize >= self.n as usize || b.i == b.j {
                return Err(Error::Invalid(format!(
                    "bond {k}: particles ({}, {}) must be two different indices below {}",
                    b.i, b.j, self.n
                )));
            }
            if !(b.alpha > 0.0) || !b.alpha.is_finite() {
                return Err(Error::Invalid(format!("bond {k}: radius multiplier must be > 0 (got {})", b.alpha)));
            }
            let (mut a, mut c) = (self.user_to_gpu[b.i as usize], self.user_to_gpu[b.j as usize]);
            if a > c {
                std::mem::swap(&mut a, &mut c);
            }
            let (pa, pb) = (&raw[a as usize], &raw[c as usize]);
            let d = (from_fixed3(pb.pos_hi, pb.pos_lo) - from_fixed3(pa.pos_hi, pa.pos_lo)).length();
            let (rest_hi, rest_lo) = to_fixed(d);
            let (ra, rb) = (pa.radius as f64, pb.radius as f64);
            let kn = mat.bond_modulus / (ra + rb);
            list.push((
                a,
                c,
                k,
                GpuBond {
                    a,
                    b: c,
                    radius: (b.alpha * ra.min(rb)) as f32,
                    rest_hi,
                    rest_lo,
                    kn: kn as f32,
                    ks: (kn / mat.bond_stiffness_ratio) as f32,
                    sn: mat.bond_normal_strength as f32,
                    ss: mat.bond_shear_strength as f32,
                    ..Default::default()
                },
            ));
        }
        // storage order of the bonds follows their first particle: neighbouring bonds read
        // neighbouring particles
        list.sort_by_key(|e| (e.0, e.1, e.2));
        for w in list.windows(2) {
            if (w[0].0, w[0].1) == (w[1].0, w[1].1) {
                return Err(Error::Invalid(format!(
                    "particles {} and {} are bonded twice",
                    self.order[w[0].0 as usize], self.order[w[0].1 as usize]
                )));
            }
        }
        let nb = list.len();
        let n = self.n as usize;
        let mut count = vec![0u32; n + 1];
        for e in &list {
            count[e.0 as usize] += 1;
            count[e.1 as usize] += 1;
        }
        let mut refs = vec![0u32; n + 1 + 2 * nb];
        let mut acc = 0;
        for i in 0..n {
            refs[i] = acc;
            acc += count[i];
        }
        refs[n] = acc;
        let mut fill: Vec<u32> = refs[..n].to_vec();
        for (k, e) in list.iter().enumerate() {
            refs[n + 1 + fill[e.0 as usize] as usize] = k as u32;
            fill[e.0 as usize] += 1;
            refs[n + 1 + fill[e.1 as usize] as usize] = k as u32 | B_END_BIT;
            fill[e.1 as usize] += 1;
        }
        let gb: Vec<GpuBond> = list.iter().map(|e| e.3).collect();
        let capacity = self.params.event_capacity + nb as u32;
        let bonds = storage_buffer(&self.gpu, "bonds", (nb * size_of::<GpuBond>()) as u64)?;
        let bond_out = storage_buffer(&self.gpu, "bond forces", (nb * 48) as u64)?;
        let bond_refs = storage_buffer(&self.gpu, "bond references", (refs.len() * 4) as u64)?;
        let events = storage_buffer(&self.gpu, "event log", capacity as u64 * size_of::<GpuEvent>() as u64)?;
        let q = &self.gpu.queue;
        q.write_buffer(&bonds, 0, bytemuck::cast_slice(&gb));
        q.write_buffer(&bond_refs, 0, bytemuck::cast_slice(&refs));
        let mut enc = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("bonds") });
        enc.copy_buffer_to_buffer(&self.bufs.events, 0, &events, 0, self.bufs.events.size());
        q.submit([enc.finish()]);
        self.bufs.bonds = bonds;
        self.bufs.bond_out = bond_out;
        self.bufs.bond_refs = bond_refs;
        self.bufs.events = events;
        self.n_bonds = nb as u32;
        self.bond_disp = dispatch_2d((nb as u32).div_ceil(WG));
        self.bond_user = list.iter().map(|e| e.2 as u32).collect();
        self.bond_pairs = list.iter().map(|e| (self.order[e.0 as usize], self.order[e.1 as usize])).collect();
        self.params.n_bonds = nb as u32;
        self.params.event_capacity = capacity;
        self.gpu.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
        self.bind0 = Self::bind_group(&self.gpu, &self.pipes, &self.bufs);
        Ok(())
    }

    /// Sets the strengths S̄n, S̄s [Pa] of every bond (calibration, tests). Takes effect from the
    /// next step; broken bonds stay broken.
    pub fn set_bond_strengths(&mut self, normal: f64, shear: f64) -> Result<()> {
        let mut raw = self.raw_bonds()?;
        for b in raw.iter_mut() {
            b.sn = normal as f32;
            b.ss = shear as f32;
        }
        if !raw.is_empty() {
            self.gpu.queue.write_buffer(&self.bufs.bonds, 0, bytemuck::cast_slice(&raw));
        }
        Ok(())
    }

    /// Sets every particle's radius (the caller's order), with mass and moment of inertia from
    /// the material's density: radius expansion during specimen generation. Radii may not exceed
    /// the largest radius the simulation was created with (its grid is sized for that).
    /// With `stop`, every velocity and spin is zeroed as well (quasi-static growth).
    pub fn set_radii(&mut self, radii: &[f64], stop: bool) -> Result<()> {
        if radii.len() != self.n as usize {
            return Err(Error::Invalid(format!("{} radii given for {} particles", radii.len(), self.n)));
        }
        let cap = self.params.max_radius as f64 * (1.0 + 1e-6);
        if let Some(r) = radii.iter().find(|r| !(**r > 0.0 && **r <= cap)) {
            return Err(Error::Invalid(format!(
                "radius {r} out of range: radii must be > 0 and at most the creation maximum {cap}"
            )));
        }
        let mut raw = self.raw_particles()?;
        for (k, p) in raw.iter_mut().enumerate() {
            let r = radii[self.order[k] as usize];
            let (m, i) = sphere_mass_inertia(r, self.config.material.density);
            p.radius = r as f32;
            p.mass = m as f32;
            p.inertia = i as f32;
            if stop {
                p.vel = [0.0; 3];
                p.spin = [0.0; 3];
            }
        }
        self.gpu.queue.write_buffer(&self.bufs.particles, 0, bytemuck::cast_slice(&raw));
        self.need_rebuild = true;
        Ok(())
    }

    /// Steps recorded per GPU submission from now on.
    pub fn set_steps_per_submit(&mut self, n: u32) {
        self.config.steps_per_submit = n.max(1);
    }

    /// FIRE minimisation (`shaders/fire.wgsl`; Bitzek et al. 2006) instead of local damping, from
    /// the next step on: the free particles move undamped, their velocities are mixed towards the
    /// force, and every one stops (half a step back) the moment the total power F·v turns
    /// negative. Meant for relaxing a packing to its energy minimum (specimen generation), not
    /// for dynamics. Switching it on starts the FIRE state afresh.
    pub fn set_minimiser(&mut self, on: bool) -> Result<()> {
        if on && self.bufs.wall_sums.size() < wall_sums_bytes(self.disp.0 * self.disp.1) {
            return Err(Error::Invalid(
                "this simulation was restored from a state file older than the FIRE minimiser; it cannot minimise".into(),
            ));
        }
        self.params.minimise = on as u32;
        self.gpu.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
        // fire_alpha = α_start, fire_count, fire_mix (byte offsets 52, 56, 60 of GpuCtrl)
        let fresh = [crate::cpu::integrate::FIRE_ALPHA0 as f32, 0.0, 0.0];
        self.gpu.queue.write_buffer(&self.bufs.ctrl, 52, bytemuck::cast_slice(&fresh));
        Ok(())
    }

    /// Ball-ball friction μ from the next step on (generation runs frictionless, then sets it).
    pub fn set_friction(&mut self, mu: f64) -> Result<()> {
        if !(mu >= 0.0 && mu.is_finite()) {
            return Err(Error::Invalid(format!("friction must be finite and >= 0 (got {mu})")));
        }
        self.params.friction = mu as f32;
        self.config.material.friction = mu;
        self.gpu.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
        Ok(())
    }

    /// Takes particles (the caller's indices) out of the simulation: they stop moving and
    /// interacting from the next step on.
    pub fn remove_particles(&mut self, ids: &[u32]) -> Result<()> {
        if ids.is_empty() {
            return Ok(());
        }
        let mut raw = self.raw_particles()?;
        for &u in ids {
            let k = *self
                .user_to_gpu
                .get(u as usize)
                .ok_or_else(|| Error::Invalid(format!("particle {u} does not exist ({} particles)", self.n)))?;
            let p = &mut raw[k as usize];
            p.flags |= FLAG_REMOVED;
            p.vel = [0.0; 3];
            p.spin = [0.0; 3];
        }
        self.gpu.queue.write_buffer(&self.bufs.particles, 0, bytemuck::cast_slice(&raw));
        // their bonds go with them (state BOND_REMOVED, no event)
        if self.n_bonds > 0 {
            let mut bonds = self.raw_bonds()?;
            let zero = [0u8; 48];
            for (k, b) in bonds.iter_mut().enumerate() {
                let gone = raw[b.a as usize].flags & FLAG_REMOVED != 0 || raw[b.b as usize].flags & FLAG_REMOVED != 0;
                if gone && b.state == BOND_INTACT {
                    b.state = BOND_REMOVED;
                    self.gpu.queue.write_buffer(&self.bufs.bond_out, 48 * k as u64, &zero);
                }
            }
            self.gpu.queue.write_buffer(&self.bufs.bonds, 0, bytemuck::cast_slice(&bonds));
        }
        self.need_rebuild = true;
        Ok(())
    }

    /// Number of installed bonds (intact or broken).
    pub fn n_bonds(&self) -> usize {
        self.n_bonds as usize
    }

    /// The GPU's bond array in storage order.
    pub fn raw_bonds(&self) -> Result<Vec<GpuBond>> {
        if self.n_bonds == 0 {
            return Ok(Vec::new());
        }
        self.gpu.read_pod(&self.bufs.bonds, 0, self.n_bonds as usize)
    }

    /// Bond references per particle in storage order: (CSR start, bond index | B_END_BIT).
    pub fn bond_refs(&self) -> Result<(Vec<u32>, Vec<u32>)> {
        let n = self.n as usize;
        let all: Vec<u32> = self.gpu.read_pod(&self.bufs.bond_refs, 0, n + 1 + 2 * self.n_bonds as usize)?;
        Ok((all[..=n].to_vec(), all[n + 1..].to_vec()))
    }

    /// Bonds in the order they were installed (the caller's bond and particle indices).
    pub fn bonds(&self) -> Result<Vec<BondState>> {
        let raw = self.raw_bonds()?;
        let mut out = vec![None; raw.len()];
        for (k, b) in raw.iter().enumerate() {
            let (i, j) = self.bond_pairs[k];
            out[self.bond_user[k] as usize] = Some(BondState {
                i,
                j,
                state: b.state,
                radius: b.radius as f64,
                normal_force: b.fnorm as f64,
                shear_force: DVec3::from_array(b.fs.map(|v| v as f64)),
                twisting_moment: b.mtwist as f64,
                bending_moment: DVec3::from_array(b.ms.map(|v| v as f64)),
                energy: b.energy as f64,
                broke_at: b.step,
            });
        }
        Ok(out.into_iter().map(|b| b.unwrap()).collect())
    }

    /// Copies the log entries the GPU appended since the last drain (the count comes with the
    /// control block every submission, so nothing stalls when nothing happened).
    fn drain_events(&mut self, n_events: u32) -> Result<()> {
        let n_events = n_events.min(self.params.event_capacity);
        if n_events <= self.events_drained {
            return Ok(());
        }
        let size = size_of::<GpuEvent>() as u64;
        let raw: Vec<GpuEvent> = self.gpu.read_pod(
            &self.bufs.events,
            self.events_drained as u64 * size,
            (n_events - self.events_drained) as usize,
        )?;
        let mut batch: Vec<Event> = raw
            .iter()
            .map(|e| {
                let kind_code = e.code >> EVENT_KIND_SHIFT;
                let id = e.code & !(3 << EVENT_KIND_SHIFT);
                let (kind, id, particles) = match kind_code {
                    BOND_TENSION | BOND_SHEAR => {
                        let kind = if kind_code == BOND_TENSION {
                            EventKind::Tension
                        } else {
                            EventKind::Shear
                        };
                        (kind, self.bond_user[id as usize], self.bond_pairs[id as usize])
                    }
                    _ => {
                        let u = self.order[id as usize];
                        (EventKind::Crush, u, (u, u))
                    }
                };
                Event {
                    step: e.step,
                    time: e.time as f64,
                    kind,
                    id,
                    particles,
                    pos: DVec3::from_array(e.pos.map(|v| v as f64)),
                    stress: e.value as f64,
                    other: e.other as f64,
                }
            })
            .collect();
        // concurrent appends land in any order: sort for a deterministic log
        batch.sort_by(|a, b| (a.step, a.kind, a.id).cmp(&(b.step, b.kind, b.id)));
        self.events.extend(batch);
        self.events_drained = n_events;
        Ok(())
    }

    /// Every bond break and crushing so far, sorted by step, kind and id.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    fn buffer_named(&self, name: &str) -> &wgpu::Buffer {
        let b = &self.bufs;
        match name {
            "particles" => &b.particles,
            "fm" => &b.fm,
            "refpos" => &b.refpos,
            "ctrl" => &b.ctrl,
            "walls" => &b.walls,
            "wall_sums" => &b.wall_sums,
            "cell_of" => &b.cell_of,
            "cell_start" => &b.cell_start,
            "cell_cursor" => &b.cell_cursor,
            "sorted" => &b.sorted,
            "nbr_start" => &b.nbr_start,
            "nbr" => &b.nbr,
            "old_start" => &b.old_start,
            "old_nbr" => &b.old_nbr,
            "bonds" => &b.bonds,
            "bond_out" => &b.bond_out,
            "bond_refs" => &b.bond_refs,
            "events" => &b.events,
            _ => unreachable!("unknown buffer {name}"),
        }
    }

    /// Everything needed to continue this simulation bitwise as if never interrupted: every
    /// GPU buffer (lists with their shear histories, bonds, logs, control block) and the host
    /// state (storage order, rebuild and submission-size state, drained events). Take it
    /// between `step` calls.
    pub fn snapshot(&self, kind: &str, info: serde_json::Value) -> Result<crate::state::State> {
        let host = HostState {
            config: self.config.clone(),
            n: self.n,
            n_walls: self.n_walls,
            nbr_capacity: self.nbr_capacity,
            disp: self.disp,
            cell_disp: self.cell_disp,
            steps: self.steps,
            gpu_step: self.gpu_step,
            need_rebuild: self.need_rebuild,
            recovering: self.recovering,
            last_interval: self.last_interval,
            overflows_recovered: self.overflows_recovered,
            n_bonds: self.n_bonds,
            bond_disp: self.bond_disp,
            events_drained: self.events_drained,
        };
        let mut sections = vec![
            ("params".to_string(), bytemuck::bytes_of(&self.params).to_vec()),
            ("order".to_string(), bytemuck::cast_slice(&self.order).to_vec()),
            ("bond_user".to_string(), bytemuck::cast_slice(&self.bond_user).to_vec()),
            (
                "bond_pairs".to_string(),
                bytemuck::cast_slice(&self.bond_pairs.iter().flat_map(|p| [p.0, p.1]).collect::<Vec<u32>>()).to_vec(),
            ),
            (
                "event_log".to_string(),
                serde_json::to_vec(&self.events).map_err(|e| Error::Invalid(e.to_string()))?,
            ),
        ];
        for name in SAVED_BUFFERS {
            let buf = self.buffer_named(name);
            sections.push((name.to_string(), self.gpu.read_bytes(buf, 0, buf.size())?));
        }
        let (names, data): (Vec<String>, Vec<Vec<u8>>) = sections.into_iter().unzip();
        Ok(crate::state::State {
            header: crate::state::Header {
                kind: kind.into(),
                format_version: crate::state::FORMAT_VERSION,
                spall_version: env!("CARGO_PKG_VERSION").into(),
                material: self.config.material.clone(),
                seed: self.config.seed,
                particles: self.n as usize,
                bonds: self.n_bonds as usize,
                walls: self.n_walls as usize,
                steps: self.steps,
                sim: serde_json::to_value(&host).map_err(|e| Error::Invalid(e.to_string()))?,
                info,
                sections: names.into_iter().zip(data.iter().map(|d| d.len() as u64)).collect(),
            },
            data,
        })
    }

    /// A simulation continued from a state file's contents (see `snapshot`).
    pub fn restore(gpu: Gpu, state: &crate::state::State) -> Result<Simulation> {
        let bad = |m: String| Error::Invalid(format!("state file: {m}"));
        let host: HostState =
            serde_json::from_value(state.header.sim.clone()).map_err(|e| bad(format!("unreadable simulation state: {e}")))?;
        let pb = state.section("params")?;
        if pb.len() != size_of::<GpuParams>() {
            return Err(bad(format!(
                "params are {} bytes, this build expects {}",
                pb.len(),
                size_of::<GpuParams>()
            )));
        }
        let params: GpuParams = bytemuck::pod_read_unaligned(pb);
        let order = u32s(state.section("order")?);
        if order.len() != host.n as usize {
            return Err(bad(format!("{} particles in the order map, {} in the state", order.len(), host.n)));
        }
        let mut user_to_gpu = vec![0u32; order.len()];
        for (k, &u) in order.iter().enumerate() {
            *user_to_gpu
                .get_mut(u as usize)
                .ok_or_else(|| bad(format!("order map entry {u} out of range")))? = k as u32;
        }
        let bond_user = u32s(state.section("bond_user")?);
        let bp = u32s(state.section("bond_pairs")?);
        let bond_pairs: Vec<(u32, u32)> = bp.chunks(2).map(|c| (c[0], c[1])).collect();
        let events: Vec<Event> =
            serde_json::from_slice(state.section("event_log")?).map_err(|e| bad(format!("unreadable event log: {e}")))?;
        let cb = state.section("ctrl")?;
        if cb.len() < size_of::<GpuCtrl>() {
            return Err(bad("the control block is truncated".into()));
        }
        let next_dt = bytemuck::pod_read_unaligned::<GpuCtrl>(&cb[..size_of::<GpuCtrl>()]).dt as f64;
        if params.minimise != 0 {
            if (state.section("wall_sums")?.len() as u64) < wall_sums_bytes(host.disp.0 * host.disp.1) {
                return Err(bad("it minimises (FIRE) but its wall-sum block has no room for FIRE's sums".into()));
            }
        }
        let make = |name: &str| -> Result<wgpu::Buffer> {
            let bytes = state.section(name)?;
            let b = storage_buffer(&gpu, name, bytes.len() as u64)?;
            gpu.queue.write_buffer(&b, 0, bytes);
            Ok(b)
        };
        let n = host.n as u64;
        let n_blocks = params.n_blocks_cells.max(params.n_blocks_nbr) as u64;
        let scan_blocks = storage_buffer(&gpu, "scan block sums", n_blocks * 4)?;
        let uniform = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: size_of::<GpuParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        gpu.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
        let bufs = Buffers {
            params: uniform,
            particles: make("particles")?,
            fm: make("fm")?,
            refpos: make("refpos")?,
            ctrl: make("ctrl")?,
            walls: make("walls")?,
            wall_sums: make("wall_sums")?,
            cell_of: make("cell_of")?,
            cell_start: make("cell_start")?,
            cell_cursor: make("cell_cursor")?,
            sorted: make("sorted")?,
            nbr_start: make("nbr_start")?,
            nbr: make("nbr")?,
            old_start: make("old_start")?,
            old_nbr: make("old_nbr")?,
            scan_blocks,
            bonds: make("bonds")?,
            bond_out: make("bond_out")?,
            bond_refs: make("bond_refs")?,
            events: make("events")?,
        };
        if bufs.particles.size() < n * size_of::<GpuParticle>() as u64 {
            return Err(bad("the particle array is shorter than the particle count".into()));
        }
        let pipes = Pipelines::new(&gpu)?;
        let bind0 = Self::bind_group(&gpu, &pipes, &bufs);
        Ok(Simulation {
            gpu,
            pipes,
            bufs,
            bind0,
            params,
            config: host.config,
            n: host.n,
            n_walls: host.n_walls,
            nbr_capacity: host.nbr_capacity,
            disp: host.disp,
            cell_disp: host.cell_disp,
            steps: host.steps,
            gpu_step: host.gpu_step,
            order,
            user_to_gpu,
            need_rebuild: host.need_rebuild,
            recovering: host.recovering,
            last_interval: host.last_interval,
            overflows_recovered: host.overflows_recovered,
            n_bonds: host.n_bonds,
            bond_disp: host.bond_disp,
            bond_user,
            bond_pairs,
            events_drained: host.events_drained,
            events,
            next_dt,
        })
    }

    /// Grid dimensions and cell size (for reports).
    pub fn grid(&self) -> ([u32; 3], f64) {
        (self.params.grid_dims, self.params.cell_size as f64)
    }
}

/// Kinetic (translation + rotation) and strain energy [J] of read-back states and forces.
pub fn energy_of(ps: &[ParticleState], fs: &[ParticleForce]) -> (f64, f64) {
    let ke: f64 = ps
        .iter()
        .map(|p| 0.5 * p.mass * p.vel.length_squared() + 0.5 * p.inertia * p.spin.length_squared())
        .sum();
    let se: f64 = fs.iter().map(|f| f.strain_energy).sum();
    (ke, se)
}

/// Overlap of a sphere with a wall (f64, host side).
pub fn wall_overlap(w: &GpuWall, x: DVec3, r: f64) -> f64 {
    let p = from_fixed3(w.p_hi, w.p_lo);
    let n = DVec3::from_array(w.n.map(|v| v as f64));
    if w.kind == WALL_PLANE {
        r - (p - x).dot(n)
    } else {
        let q = x - p;
        let radial = q - q.dot(n) * n;
        r - (from_fixed(w.radius_hi, w.radius_lo) - radial.length())
    }
}

fn gpu_wall(w: &WallInit) -> GpuWall {
    let (kind, point, n, radius) = match w.shape {
        WallShape::Plane { point, normal } => (WALL_PLANE, point, normal.normalize(), 0.0),
        WallShape::Cylinder { point, axis, radius } => (WALL_CYLINDER, point, axis.normalize(), radius),
    };
    let (p_hi, p_lo) = to_fixed3(point);
    let (rh, rl) = to_fixed(radius);
    let axis_of = |v: DVec3| -> u32 {
        for k in 0..3 {
            if v[k].abs() == 1.0 && v[(k + 1) % 3] == 0.0 && v[(k + 2) % 3] == 0.0 {
                return k as u32 | if v[k] < 0.0 && kind == WALL_PLANE { 16 } else { 0 };
            }
        }
        3
    };
    let approx = approx_pos(p_hi, p_lo);
    GpuWall {
        p_hi,
        kind,
        p_lo,
        normal_stiffness: w.normal_stiffness as f32,
        n: [n.x as f32, n.y as f32, n.z as f32],
        shear_stiffness: w.shear_stiffness as f32,
        vel: [w.velocity.x as f32, w.velocity.y as f32, w.velocity.z as f32],
        friction: w.friction as f32,
        radius_hi: rh,
        radius_lo: rl,
        radial_vel: w.radial_velocity as f32,
        enabled: 1,
        ref_p: approx,
        ref_radius: radius as f32,
        axis: axis_of(n),
        _pad: [0; 3],
    }
}
