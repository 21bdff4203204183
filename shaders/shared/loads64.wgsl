// Loads of the hot paths over 64-bit views of the same buffers (adapters with SHADER_INT64).
// On CPU adapters every loaded component costs a per-lane insert, whatever its width, so two
// 32-bit words per component halve that cost (measured on lavapipe: docs/performance.md). The
// functions and what they return are those of loads32.wgsl, bit for bit.

@group(0) @binding(20) var<storage, read_write> particles64: array<u64>;  // particles, 10 per particle
@group(0) @binding(21) var<storage, read_write> nbr64: array<u64>;        // nbr, 2 per entry
@group(0) @binding(22) var<storage, read_write> sorted64: array<u64>;     // sorted, 2 per entry
@group(0) @binding(23) var<storage, read_write> fm64: array<u64>;         // fm, 4 per particle
@group(0) @binding(24) var<storage, read_write> refpos64: array<u64>;     // refpos, 2 per particle

fn lo32(x: u64) -> u32 { return u32(x & 0xFFFFFFFFlu); }
fn hi32(x: u64) -> u32 { return u32(x >> 32u); }
fn lo_f32(x: u64) -> f32 { return bitcast<f32>(lo32(x)); }
fn hi_f32(x: u64) -> f32 { return bitcast<f32>(hi32(x)); }

// words (a.lo, a.hi, b.lo) as three u32
fn words3(a: u64, b: u64) -> vec3<u32> {
    return vec3<u32>(lo32(a), hi32(a), lo32(b));
}

fn load_particle(i: u32) -> Particle {
    let b = PARTICLE_U64S * i;
    let w0 = particles64[b];
    let w1 = particles64[b + 1u];
    let w2 = particles64[b + 2u];
    let w3 = particles64[b + 3u];
    let w4 = particles64[b + 4u];
    let w5 = particles64[b + 5u];
    let w6 = particles64[b + 6u];
    let w7 = particles64[b + 7u];
    let w8 = particles64[b + 8u];
    var p: Particle;
    p.pos_hi = bitcast<vec3<i32>>(words3(w0, w1));
    p.radius = hi_f32(w1);
    p.pos_lo = words3(w2, w3);
    p.mass = hi_f32(w3);
    p.vel = bitcast<vec3<f32>>(words3(w4, w5));
    p.inertia = hi_f32(w5);
    p.spin = bitcast<vec3<f32>>(words3(w6, w7));
    p.stiffness_factor = hi_f32(w7);
    p.flags = lo32(w8);
    p.crush_strength = hi_f32(w8);
    return p;
}

fn load_pos(j: u32) -> PosRadius {
    let b = PARTICLE_U64S * j;
    let w0 = particles64[b];
    let w1 = particles64[b + 1u];
    let w2 = particles64[b + 2u];
    let w3 = particles64[b + 3u];
    return PosRadius(bitcast<vec3<i32>>(words3(w0, w1)), words3(w2, w3), hi_f32(w1));
}

fn load_motion(j: u32) -> Motion {
    let b = PARTICLE_U64S * j + 4u;
    let w4 = particles64[b];
    let w5 = particles64[b + 1u];
    let w6 = particles64[b + 2u];
    let w7 = particles64[b + 3u];
    return Motion(bitcast<vec3<f32>>(words3(w4, w5)), bitcast<vec3<f32>>(words3(w6, w7)), hi_f32(w7));
}

fn entry_id_z(k: u32) -> vec2<u32> {
    let w = nbr64[2u * k + 1u];
    return vec2<u32>(hi32(w), lo32(w));
}

fn entry_shear(k: u32, id_z: vec2<u32>) -> vec3<f32> {
    let w = nbr64[2u * k];
    return bitcast<vec3<f32>>(vec3<u32>(lo32(w), hi32(w), id_z.y));
}

fn load_force_moment(i: u32) -> ForceMoment {
    let b = 4u * i;
    let f = bitcast<vec3<f32>>(words3(fm64[b], fm64[b + 1u]));
    let m = bitcast<vec3<f32>>(words3(fm64[b + 2u], fm64[b + 3u]));
    return ForceMoment(f, m);
}

fn load_refpos_xyz(i: u32) -> vec3<f32> {
    return bitcast<vec3<f32>>(words3(refpos64[2u * i], refpos64[2u * i + 1u]));
}

fn load_sorted(k: u32) -> SortedEntry {
    let a = sorted64[2u * k];
    let b = sorted64[2u * k + 1u];
    return SortedEntry(bitcast<vec3<f32>>(words3(a, b)), hi32(b));
}
