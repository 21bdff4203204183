#![allow(dead_code)]
use spall::gpu::Gpu;

/// The spall command, run from the project root as a user would.
pub fn spall_cmd() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_spall"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A fresh temporary folder, removed with everything in it when the guard drops.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("spall-{name}-"))
        .tempdir()
        .expect("a temporary folder")
}

/// Opens the default adapter (lavapipe on CI).
pub fn gpu() -> Gpu {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("spall-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    Gpu::new(None).expect("a GPU adapter (install mesa-vulkan-drivers for lavapipe)")
}

/// A quartz-like material for kernel tests: E_c 7 GPa, kn/ks 2.5, ρ 2650, local damping 0.7.
pub fn quartz(friction: f64) -> spall::model::Material {
    spall::model::Material::linear(7e9, 2.5, friction, 2650.0, 0.7)
}

/// A state file's sections (every GPU buffer and the host's), in file order: two runs that are
/// bitwise one give equal sections (the cell-sorted scratch copy is saved in canonical order).
pub fn sections(st: spall::state::State) -> Vec<(String, Vec<u8>)> {
    let names = st.header.sections.iter().map(|s| s.0.clone());
    names.zip(st.data).collect()
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Runs `body` (WGSL statements over `input: array<f32>`, `output: array<f32>`, index `i`)
/// after the engine's prelude, one invocation per index, and returns `output`.
pub fn run_prelude_kernel(gpu: &Gpu, body: &str, input: &[f32], n: u32, out_len: usize) -> Vec<f32> {
    use spall::engine::layout::GpuParams;
    let code = format!(
        "{}\n@group(1) @binding(0) var<storage, read_write> input: array<f32>;\n@group(1) @binding(1) var<storage, read_write> output: array<f32>;\n@compute @workgroup_size(64) fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {{ _ = params.n_particles; let i = gid.x; if (i >= {n}u) {{ return; }} {body} }}",
        spall::shaders::prelude()
    );
    let dev = &gpu.device;
    let m = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("probe"),
        source: wgpu::ShaderSource::Wgsl(code.into()),
    });
    let p = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("probe"),
        layout: None,
        module: &m,
        entry_point: Some("probe"),
        compilation_options: Default::default(),
        cache: None,
    });
    use wgpu::util::DeviceExt;
    let params = GpuParams::default();
    let ub = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let ib = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(input),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let ob = dev.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (out_len * 4) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bg0 = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &p.get_bind_group_layout(0),
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: ub.as_entire_binding(),
        }],
    });
    let bg1 = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &p.get_bind_group_layout(1),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: ib.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: ob.as_entire_binding(),
            },
        ],
    });
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&p);
        pass.set_bind_group(0, &bg0, &[]);
        pass.set_bind_group(1, &bg1, &[]);
        pass.dispatch_workgroups(n.div_ceil(64), 1, 1);
    }
    gpu.queue.submit([enc.finish()]);
    gpu.read_pod(&ob, 0, out_len).unwrap()
}

/// Every overlapping pair (and particle-wall contact) found by brute force, O(N²) in f64 from
/// the particles' positions, is in the GPU's neighbour lists: the binning and the rebuild
/// trigger lost none. Returns the number of pairs checked.
pub fn assert_lists_complete(sim: &spall::Simulation) -> usize {
    use std::collections::HashSet;
    let ps = sim.particles().unwrap();
    let walls = sim.raw_walls().unwrap();
    let listed: HashSet<(u32, u32)> = sim
        .contacts()
        .unwrap()
        .iter()
        .map(|c| {
            if c.j & spall::engine::layout::WALL_BIT == 0 {
                (c.i.min(c.j), c.i.max(c.j))
            } else {
                (c.i, c.j)
            }
        })
        .collect();
    let mut found = 0;
    for i in 0..ps.len() {
        for j in i + 1..ps.len() {
            if ps[i].radius + ps[j].radius - (ps[j].pos - ps[i].pos).length() > 0.0 {
                found += 1;
                assert!(
                    listed.contains(&(i as u32, j as u32)),
                    "particles {i} and {j} overlap but are not listed"
                );
            }
        }
        for (k, w) in walls.iter().enumerate() {
            if spall::engine::wall_overlap(w, ps[i].pos, ps[i].radius) > 0.0 {
                found += 1;
                let id = spall::engine::layout::WALL_BIT | k as u32;
                assert!(listed.contains(&(i as u32, id)), "particle {i} touches wall {k} but is not listed");
            }
        }
    }
    found
}

/// A specimen shipped in scenarios/data: what its generate scenario (`scenarios/generate-NAME.json`)
/// makes on lavapipe, bitwise (checked by the opt-in `shipped_specimens_are_what_their_scenarios_make`).
pub fn shipped_specimen(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/data/{name}.spall"))
}

/// The shipped scenario `scenarios/NAME` with its specimen taken from the shipped file
/// `scenarios/data/SPECIMEN.spall` instead of being generated first: the same run as a user's,
/// without the minutes its generation takes on lavapipe. Written into `dir`; returns its path.
pub fn with_shipped_specimen(dir: &std::path::Path, scenario: &str, specimen: &str) -> std::path::PathBuf {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(scenario);
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&src).unwrap()).unwrap();
    let kind = v
        .as_object_mut()
        .unwrap()
        .values_mut()
        .find(|k| k.get("specimen").is_some())
        .unwrap_or_else(|| panic!("{scenario} names no specimen"));
    let file = shipped_specimen(specimen);
    assert!(file.exists(), "{}", file.display());
    kind["specimen"] = serde_json::Value::String(file.display().to_string());
    let p = dir.join(scenario);
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    p
}
