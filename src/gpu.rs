//! GPU context: adapter choice, device with the limits a run needs, readback helpers.

use crate::error::{Error, Result};
pub use crate::shaders::LoadWidth;

use std::sync::{Arc, Mutex};

/// Storage buffers the busiest kernel binds at once with the 32-bit loads, which every adapter
/// can run (from naga's analysis of the shaders): what an adapter must allow.
pub fn storage_buffers_needed() -> Result<u32> {
    crate::engine::kernels::storage_buffers_needed(LoadWidth::W32)
}

/// The load width spall uses on an adapter with these features and limits: 64-bit where it has
/// 64-bit integers in shaders and binds enough storage buffers for the 64-bit views.
fn best_loads(features: wgpu::Features, limits: &wgpu::Limits) -> LoadWidth {
    let fits =
        crate::engine::kernels::storage_buffers_needed(LoadWidth::W64).is_ok_and(|n| limits.max_storage_buffers_per_shader_stage >= n);
    if features.contains(wgpu::Features::SHADER_INT64) && fits {
        LoadWidth::W64
    } else {
        LoadWidth::W32
    }
}

/// The load width asked for by `SPALL_LOADS` (32 or 64), if set.
fn loads_from_env() -> Result<Option<LoadWidth>> {
    match std::env::var("SPALL_LOADS").ok().filter(|s| !s.is_empty()).as_deref() {
        None => Ok(None),
        Some("32") => Ok(Some(LoadWidth::W32)),
        Some("64") => Ok(Some(LoadWidth::W64)),
        Some(v) => Err(Error::Usage(format!(
            "SPALL_LOADS is '{v}': allowed are 32 (one 32-bit word per loaded component, every adapter) \
             and 64 (64-bit loads, adapters with SHADER_INT64); unset, spall picks 64 where it can"
        ))),
    }
}

/// One adapter as `spall adapters` reports it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterReport {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub max_storage_buffers_per_stage: u32,
    pub max_storage_binding_bytes: u64,
    pub max_buffer_bytes: u64,
    pub max_workgroups_per_dimension: u32,
    pub shader_f64: bool,
    pub float32_atomics: bool,
    pub timestamp_query: bool,
    pub shader_int64: bool,
    /// The load width spall uses on it (32 or 64 bits).
    pub loads: u32,
    pub usable: bool,
}

/// A device and its queue. Clones share the device and its compiled kernels.
#[derive(Clone)]
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// How the kernels load the hot state (the same bits either way).
    pub loads: LoadWidth,
    /// The engine's pipelines, compiled on first use and shared by every simulation on this device.
    kernels: Arc<Mutex<Option<Arc<crate::engine::kernels::Kernels>>>>,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

fn report(a: &wgpu::Adapter) -> AdapterReport {
    let info = a.get_info();
    let l = a.limits();
    let f = a.features();
    AdapterReport {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info).trim().to_string(),
        max_storage_buffers_per_stage: l.max_storage_buffers_per_shader_stage,
        max_storage_binding_bytes: l.max_storage_buffer_binding_size,
        max_buffer_bytes: l.max_buffer_size,
        max_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
        shader_f64: f.contains(wgpu::Features::SHADER_F64),
        float32_atomics: f.contains(wgpu::Features::SHADER_FLOAT32_ATOMIC),
        timestamp_query: f.contains(wgpu::Features::TIMESTAMP_QUERY),
        shader_int64: f.contains(wgpu::Features::SHADER_INT64),
        loads: best_loads(f, &l).bits(),
        usable: storage_buffers_needed().is_ok_and(|n| l.max_storage_buffers_per_shader_stage >= n),
    }
}

/// Every adapter wgpu can see, fastest kind first.
pub fn list_adapters() -> Vec<AdapterReport> {
    let inst = instance();
    let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters.iter().map(report).collect()
}

const NO_ADAPTER_HINT: &str = "no GPU adapter found. On a machine without a GPU install a software Vulkan \
driver (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`, which provides lavapipe)";

impl Gpu {
    /// Opens the adapter whose name contains `selector` (case-insensitive), or the environment
    /// variable `SPALL_ADAPTER` when `selector` is None, or else the fastest one, with the widest
    /// loads it runs (or those `SPALL_LOADS` asks for).
    pub fn new(selector: Option<&str>) -> Result<Gpu> {
        Gpu::open(selector, loads_from_env()?)
    }

    /// As `new`, with the load width given (None: the widest the adapter runs).
    pub fn open(selector: Option<&str>, loads: Option<LoadWidth>) -> Result<Gpu> {
        let env = std::env::var("SPALL_ADAPTER").ok().filter(|s| !s.is_empty());
        let wanted = selector.map(str::to_string).or(env);
        let inst = instance();
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        if adapters.is_empty() {
            return Err(Error::NoAdapter(NO_ADAPTER_HINT.to_string()));
        }
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let needed = storage_buffers_needed()?;
        let adapter = match &wanted {
            Some(w) => {
                let wl = w.to_lowercase();
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                match adapters.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&wl)) {
                    Some(a) => a,
                    None => {
                        return Err(Error::NoAdapter(format!(
                            "no adapter's name contains '{w}' (from --adapter or SPALL_ADAPTER); available: {}",
                            names.join(", ")
                        )))
                    }
                }
            }
            None => {
                let usable = adapters
                    .iter()
                    .position(|a| a.limits().max_storage_buffers_per_shader_stage >= needed);
                match usable {
                    Some(i) => adapters.swap_remove(i),
                    None => adapters.swap_remove(0),
                }
            }
        };
        let info = adapter.get_info();
        let al = adapter.limits();
        if al.max_storage_buffers_per_shader_stage < needed {
            return Err(Error::AdapterLacks {
                adapter: info.name.clone(),
                what: format!(
                    "it binds at most {} storage buffers per shader stage; spall's kernels need {}",
                    al.max_storage_buffers_per_shader_stage, needed
                ),
            });
        }
        let best = best_loads(adapter.features(), &al);
        let loads = loads.unwrap_or(best);
        if loads == LoadWidth::W64 && best != LoadWidth::W64 {
            return Err(Error::AdapterLacks {
                adapter: info.name.clone(),
                what: "64-bit loads (SPALL_LOADS=64) need SHADER_INT64 and enough storage buffers per stage; \
                       unset SPALL_LOADS or set it to 32"
                    .into(),
            });
        }
        let needed = crate::engine::kernels::storage_buffers_needed(loads)?;
        let required_features = match loads {
            LoadWidth::W64 => wgpu::Features::SHADER_INT64,
            LoadWidth::W32 => wgpu::Features::empty(),
        };
        let required_limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: needed.max(wgpu::Limits::default().max_storage_buffers_per_shader_stage),
            max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
            max_buffer_size: al.max_buffer_size,
            max_compute_workgroups_per_dimension: al.max_compute_workgroups_per_dimension,
            max_bind_groups: al.max_bind_groups.min(4),
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("spall device"),
            required_features,
            required_limits: required_limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::Device(format!("{} ({:?}): {e}", info.name, info.backend)))?;
        Ok(Gpu {
            device,
            queue,
            info,
            limits: required_limits,
            loads,
            kernels: Arc::new(Mutex::new(None)),
        })
    }

    /// The engine's kernels on this device, compiled on the first call.
    pub fn kernels(&self) -> Result<Arc<crate::engine::kernels::Kernels>> {
        let mut slot = self.kernels.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(k) = slot.as_ref() {
            return Ok(k.clone());
        }
        let k = Arc::new(crate::engine::kernels::Kernels::compile(self)?);
        *slot = Some(k.clone());
        Ok(k)
    }

    /// A one-line description: name, backend, type, driver version, load width. The driver's
    /// version is part of it because two versions of one driver can differ by 2× in speed (Mesa
    /// 22.3 and 25.0's lavapipe on the same machine: docs/performance.md) and may round floats
    /// differently, so a figure or a bitwise comparison names the one it ran on.
    pub fn describe(&self) -> String {
        let driver = if self.info.driver_info.trim().is_empty() {
            self.info.driver.trim()
        } else {
            self.info.driver_info.trim()
        };
        let driver = if driver.is_empty() { String::new() } else { format!("{driver}, ") };
        format!(
            "{} ({:?}, {:?}, {driver}{}-bit loads)",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            self.loads.bits()
        )
    }

    /// Copies `size` bytes of `buffer` from `offset` into host memory (blocks).
    pub fn read_bytes(&self, buffer: &wgpu::Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        if size == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback staging"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        enc.copy_buffer_to_buffer(buffer, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| Error::Readback(e.to_string()))?
            .map_err(|e| Error::Readback(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| Error::Readback(format!("{e:?}")))?.to_vec();
        staging.unmap();
        Ok(data)
    }

    pub fn read_pod<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer, offset: u64, count: usize) -> Result<Vec<T>> {
        let bytes = self.read_bytes(buffer, offset, (count * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}
