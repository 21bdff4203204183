//! The compiled kernels: one pipeline per entry point (and per override variant), each with a
//! bind-group layout of exactly the bindings it uses (naga's analysis of the module), compiled
//! once per device and shared by every simulation on it (`Gpu::kernels`).

use super::buffers::{buffer_at, Buf, Buffers};
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::shaders::LoadWidth;
use std::collections::{BTreeSet, HashMap};

/// Every pipeline of the engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    CopyOld,
    CellClear,
    CellCount,
    ScanCellsBlockSums,
    ScanCellsBlockOffsets,
    ScanCellsApply,
    CellScatter,
    NbrCount,
    ScanNbrBlockSums,
    ScanNbrBlockOffsets,
    ScanNbrApply,
    NbrFill,
    RebuildFinish,
    ContactForces,
    ContactSums,
    BondForces,
    CrushUpdate,
    CrushSums,
    Integrate,
    StepEnd,
    FirePower,
    FireCtrl,
    WallReduce,
}

/// A pipeline: its module (`crate::shaders`), entry point and override constants.
pub struct KernelSpec {
    pub kernel: Kernel,
    pub module: &'static str,
    pub entry: &'static str,
    pub constants: &'static [(&'static str, f64)],
}

const SUMS: &[(&str, f64)] = &[("WITH_SUMS", 1.0)];
const CELLS: &[(&str, f64)] = &[("SCAN_CELLS", 1.0)];

const fn k(kernel: Kernel, module: &'static str, entry: &'static str, constants: &'static [(&'static str, f64)]) -> KernelSpec {
    KernelSpec {
        kernel,
        module,
        entry,
        constants,
    }
}

/// The table every pipeline is built from, in `Kernel` order.
pub const KERNELS: [KernelSpec; 23] = [
    k(Kernel::CopyOld, "nbr", "copy_old", &[]),
    k(Kernel::CellClear, "grid", "cell_clear", &[]),
    k(Kernel::CellCount, "grid", "cell_count", &[]),
    k(Kernel::ScanCellsBlockSums, "scan", "scan_block_sums", CELLS),
    k(Kernel::ScanCellsBlockOffsets, "scan", "scan_block_offsets", CELLS),
    k(Kernel::ScanCellsApply, "scan", "scan_apply", CELLS),
    k(Kernel::CellScatter, "grid", "cell_scatter", &[]),
    k(Kernel::NbrCount, "nbr", "nbr_count", &[]),
    k(Kernel::ScanNbrBlockSums, "scan", "scan_block_sums", &[]),
    k(Kernel::ScanNbrBlockOffsets, "scan", "scan_block_offsets", &[]),
    k(Kernel::ScanNbrApply, "scan", "scan_apply", &[]),
    k(Kernel::NbrFill, "nbr", "nbr_fill", &[]),
    k(Kernel::RebuildFinish, "nbr", "rebuild_finish", &[]),
    k(Kernel::ContactForces, "contact", "contact_forces", &[]),
    k(Kernel::ContactSums, "contact", "contact_forces", SUMS),
    k(Kernel::BondForces, "bond", "bond_forces", &[]),
    k(Kernel::CrushUpdate, "crush", "crush_update", &[]),
    k(Kernel::CrushSums, "crush", "crush_update", SUMS),
    k(Kernel::Integrate, "integrate", "integrate", &[]),
    k(Kernel::StepEnd, "step", "step_end", &[]),
    k(Kernel::FirePower, "fire", "fire_power", &[]),
    k(Kernel::FireCtrl, "fire", "fire_ctrl", &[]),
    k(Kernel::WallReduce, "step", "wall_reduce", &[]),
];

impl Kernel {
    pub fn spec(self) -> &'static KernelSpec {
        let s = &KERNELS[self as usize];
        debug_assert_eq!(s.kernel, self);
        s
    }
}

/// The bindings each kernel uses with loads of `width`, from naga's analysis of its module (no
/// device needed).
pub fn bindings_per_kernel(width: LoadWidth) -> Result<Vec<BTreeSet<u32>>> {
    let mut checked = HashMap::new();
    for src in crate::shaders::all_with(width) {
        checked.insert(src.name, crate::shaders::validate(&src)?);
    }
    KERNELS
        .iter()
        .map(|s| {
            let c = &checked[s.module];
            let used = crate::shaders::bindings_used(c, s.entry).ok_or_else(|| Error::Shader {
                name: s.module.into(),
                message: format!("no entry point '{}'", s.entry),
            })?;
            Ok(used.into_iter().map(|(b, _)| b).collect())
        })
        .collect()
}

/// The most storage buffers one kernel binds with loads of `width`: what an adapter must allow
/// per shader stage to run them.
pub fn storage_buffers_needed(width: LoadWidth) -> Result<u32> {
    type Needed = std::sync::OnceLock<std::result::Result<u32, (String, String)>>;
    static NEEDED: [Needed; 2] = [Needed::new(), Needed::new()];
    let slot = &NEEDED[(width == LoadWidth::W64) as usize];
    let r = slot.get_or_init(|| match bindings_per_kernel(width) {
        Ok(per) => Ok(per
            .iter()
            .map(|set| set.iter().filter(|&&b| b != Buf::Params as u32).count() as u32)
            .max()
            .unwrap_or(0)),
        Err(Error::Shader { name, message }) => Err((name, message)),
        Err(e) => Err(("(all)".into(), e.to_string())),
    });
    r.clone().map_err(|(name, message)| Error::Shader { name, message })
}

/// Compiled pipelines with their bind-group layouts; no state.
pub struct Kernels {
    pipelines: Vec<wgpu::ComputePipeline>,
    layouts: Vec<wgpu::BindGroupLayout>,
    bindings: Vec<BTreeSet<u32>>,
}

fn layout_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    let ty = if binding == Buf::Params as u32 {
        wgpu::BufferBindingType::Uniform
    } else {
        wgpu::BufferBindingType::Storage { read_only: false }
    };
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Kernels {
    /// Compiles every kernel on `gpu`'s device.
    pub fn compile(gpu: &Gpu) -> Result<Kernels> {
        let dev = &gpu.device;
        let bindings = bindings_per_kernel(gpu.loads)?;
        let mut modules = HashMap::new();
        for src in crate::shaders::all_with(gpu.loads) {
            // SAFETY: spall's own shaders, validated by naga in bindings_per_kernel. Every loop is
            // bounded by construction (list and cell ranges, fixed trip counts), so wgpu's injected
            // loop counters are not needed; integer divisions have constant non-zero divisors;
            // buffer indices are in range by construction, and the Vulkan backend's robust buffer
            // access still confines any access to its binding. wgpu's checks cost ~2x on CPU
            // adapters.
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
        let mut pipelines = Vec::with_capacity(KERNELS.len());
        let mut layouts = Vec::with_capacity(KERNELS.len());
        for (s, used) in KERNELS.iter().zip(&bindings) {
            let entries: Vec<wgpu::BindGroupLayoutEntry> = used.iter().map(|&b| layout_entry(b)).collect();
            let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(s.entry),
                entries: &entries,
            });
            let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(s.entry),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            pipelines.push(dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(s.entry),
                layout: Some(&pl),
                module: &modules[s.module],
                entry_point: Some(s.entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: s.constants,
                    ..Default::default()
                },
                cache: None,
            }));
            layouts.push(layout);
        }
        Ok(Kernels {
            pipelines,
            layouts,
            bindings,
        })
    }

    pub fn pipeline(&self, k: Kernel) -> &wgpu::ComputePipeline {
        &self.pipelines[k as usize]
    }

    /// One bind group per kernel over `bufs`, each with the bindings that kernel uses.
    pub fn bind_groups(&self, gpu: &Gpu, bufs: &Buffers) -> BindGroups {
        let groups = KERNELS
            .iter()
            .zip(&self.bindings)
            .zip(&self.layouts)
            .map(|((s, used), layout)| {
                let entries: Vec<wgpu::BindGroupEntry> = used
                    .iter()
                    .map(|&b| wgpu::BindGroupEntry {
                        binding: b,
                        resource: bufs.get(buffer_at(b)).as_entire_binding(),
                    })
                    .collect();
                gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(s.entry),
                    layout,
                    entries: &entries,
                })
            })
            .collect();
        BindGroups(groups)
    }
}

/// The bind groups of one simulation's buffers, per kernel.
pub struct BindGroups(Vec<wgpu::BindGroup>);

/// Records dispatches of kernels with their bind groups.
pub struct Encoder<'a, 'p> {
    pub pass: &'a mut wgpu::ComputePass<'p>,
    pub kernels: &'a Kernels,
    pub groups: &'a BindGroups,
}

impl Encoder<'_, '_> {
    /// Dispatches `k` over (x, y) workgroups.
    pub fn dispatch(&mut self, k: Kernel, x: u32, y: u32) {
        self.pass.set_pipeline(self.kernels.pipeline(k));
        self.pass.set_bind_group(0, &self.groups.0[k as usize], &[]);
        self.pass.dispatch_workgroups(x, y, 1);
    }
}
