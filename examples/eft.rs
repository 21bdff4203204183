// probe: are error-free transformations preserved by the adapter's compiler?
fn main() {
    let gpu = spall::gpu::Gpu::new(None).unwrap();
    let dev = &gpu.device;
    let src = r#"
@group(0) @binding(0) var<storage, read_write> io: array<f32>;
@group(0) @binding(1) var<uniform> one: vec4<f32>;
fn two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    return vec2<f32>(s, e);
}
fn two_sum_opaque(a: f32, b: f32) -> vec2<f32> {
    let s = (a + b) * one.x;
    let bb = (s - a) * one.x;
    let e = ((a - (s - bb) * one.x) * one.x) + (b - bb) * one.x;
    return vec2<f32>(s, e);
}
@compute @workgroup_size(1)
fn main() {
    let a = io[0];
    let b = io[1];
    let t = two_sum(a, b);
    io[2] = t.x; io[3] = t.y;
    let u = two_sum_opaque(a, b);
    io[4] = u.x; io[5] = u.y;
    let c = io[6];
    let d = io[7];
    io[8] = c * d;            // product
    io[9] = fma(c, d, -c * d); // fma error term
}
"#;
    let m = dev.create_shader_module(wgpu::ShaderModuleDescriptor { label: None, source: wgpu::ShaderSource::Wgsl(src.into()) });
    let p = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor { label: None, layout: None, module: &m, entry_point: Some("main"), compilation_options: Default::default(), cache: None });
    let data: [f32; 12] = [0.1, 1e-10, 0., 0., 0., 0., 1.0000001, 1.0000001, 0., 0., 0., 0.];
    use wgpu::util::DeviceExt;
    let buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::cast_slice(&data), usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC });
    let u = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::cast_slice(&[1.0f32, 1.0, 1.0, 1.0]), usage: wgpu::BufferUsages::UNIFORM });
    let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor { label: None, layout: &p.get_bind_group_layout(0), entries: &[wgpu::BindGroupEntry { binding: 0, resource: buf.as_entire_binding() }, wgpu::BindGroupEntry { binding: 1, resource: u.as_entire_binding() }] });
    let mut enc = dev.create_command_encoder(&Default::default());
    { let mut pass = enc.begin_compute_pass(&Default::default()); pass.set_pipeline(&p); pass.set_bind_group(0, &bg, &[]); pass.dispatch_workgroups(1, 1, 1); }
    gpu.queue.submit([enc.finish()]);
    let out: Vec<f32> = gpu.read_pod(&buf, 0, 12).unwrap();
    println!("two_sum {:e} {:e}; opaque {:e} {:e}; prod {:e} fma-err {:e}", out[2], out[3], out[4], out[5], out[8], out[9]);
    let exact = 1.0000001f32 as f64 * 1.0000001f32 as f64 - (1.0000001f32 * 1.0000001f32) as f64;
    println!("expected e = {:e}, fma err = {:e}", (0.1f64 + 1e-10f32 as f64) - (0.1f32 + 1e-10f32) as f64 - (0.1f64 - 0.1f32 as f64), exact);
}
