//! Position precision (SPEC §14): 64-bit fixed-point arithmetic in WGSL against Rust's i64, exact
//! overlaps far from the origin, and a quasi-static press that matches the f64 twin.

use crate::common::*;
use glam::DVec3;
use spall::engine::layout::*;
use spall::model::*;
use spall::pack::Pcg32;
use spall::Simulation;

#[test]
fn fixed_point_arithmetic_matches_i64() {
    let g = gpu();
    let mut rng = Pcg32::new(3);
    let n = 4096u32;
    let mut input: Vec<f32> = Vec::new();
    let mut a_v = Vec::new();
    for _ in 0..n {
        // a position near +-0.2 m and an increment from 1e-13 m to 1e-4 m, either sign
        let a = to_fixed(rng.range(-0.2, 0.2));
        let dx = 10f64.powf(rng.range(-13.0, -4.0)) * if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
        input.push(f32::from_bits(a.0 as u32));
        input.push(f32::from_bits(a.1));
        input.push(dx as f32);
        a_v.push(a);
    }
    let body = "let a = I64(bitcast<i32>(input[3u*i]), bitcast<u32>(input[3u*i+1u]));
        let d = i64_from_f32(input[3u*i+2u] * POS_SCALE);
        let s = i64_add(a, d);
        let t = i64_sub(s, a);
        let w = mul_wide(bitcast<u32>(input[3u*i+1u]), bitcast<u32>(input[3u*i+1u]) >> 3u);
        output[6u*i] = bitcast<f32>(d.hi); output[6u*i+1u] = bitcast<f32>(d.lo);
        output[6u*i+2u] = bitcast<f32>(t.hi); output[6u*i+3u] = bitcast<f32>(t.lo);
        output[6u*i+4u] = bitcast<f32>(w.x); output[6u*i+5u] = bitcast<f32>(w.y);";
    let out = run_prelude_kernel(&g, body, &input, n, 6 * n as usize);
    for k in 0..n as usize {
        let dx = input[3 * k + 2] as f64;
        let want = (dx * POS_SCALE).round() as i64;
        let got = ((out[6 * k].to_bits() as i32 as i64) << 32) | out[6 * k + 1].to_bits() as i64;
        // f32 x 2^52 is exact; rounding to the nearest unit
        assert!((got - want).abs() <= 1, "increment {dx:e}: {got} vs {want}");
        let back = ((out[6 * k + 2].to_bits() as i32 as i64) << 32) | out[6 * k + 3].to_bits() as i64;
        assert_eq!(back, got, "(a + d) - a == d exactly");
        let lo = a_v[k].1 as u64;
        let prod = lo * (lo >> 3);
        let wide = ((out[6 * k + 4].to_bits() as u64) << 32) | out[6 * k + 5].to_bits() as u64;
        assert_eq!(wide, prod, "mul_wide");
    }
}

#[test]
fn overlap_is_exact_far_from_the_origin() {
    // spheres of radius 0.4-1.3 mm near (0.1, -0.07, 0.05) m with overlaps from 1e-9 to 1e-5 m
    let g = gpu();
    let mut rng = Pcg32::new(5);
    let n = 2048u32;
    let mut input: Vec<f32> = Vec::new();
    let mut exact = Vec::new();
    for _ in 0..n {
        let ra = rng.range(0.4e-3, 1.3e-3) as f32;
        let rb = rng.range(0.4e-3, 1.3e-3) as f32;
        let u = 10f64.powf(rng.range(-9.0, -5.0));
        let dir = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize();
        let xa = DVec3::new(0.1 + rng.range(0.0, 0.01), -0.07 + rng.range(0.0, 0.01), 0.05);
        let xb = xa + dir * (ra as f64 + rb as f64 - u);
        let (ah, al) = to_fixed3(xa);
        let (bh, bl) = to_fixed3(xb);
        for k in 0..3 {
            input.push(f32::from_bits(ah[k] as u32));
            input.push(f32::from_bits(al[k]));
            input.push(f32::from_bits(bh[k] as u32));
            input.push(f32::from_bits(bl[k]));
        }
        input.push(ra);
        input.push(rb);
        let (pa, pb) = (from_fixed3(ah, al), from_fixed3(bh, bl));
        exact.push(ra as f64 + rb as f64 - (pb - pa).length());
    }
    let body = "let o = 14u * i;
        var ah: vec3<i32>; var al: vec3<u32>; var bh: vec3<i32>; var bl: vec3<u32>;
        for (var k = 0u; k < 3u; k++) {
            ah[k] = bitcast<i32>(input[o + 4u*k]); al[k] = bitcast<u32>(input[o + 4u*k + 1u]);
            bh[k] = bitcast<i32>(input[o + 4u*k + 2u]); bl[k] = bitcast<u32>(input[o + 4u*k + 3u]);
        }
        let fd = fixed_diff(bh, bl, ah, al);
        let c = i64_add(radius_units(input[o + 12u]), radius_units(input[o + 13u]));
        output[i] = -gap_exact(fd.x, fd.y, fd.z, c, length(fd.approx));";
    let out = run_prelude_kernel(&g, body, &input, n, n as usize);
    let mut worst: f64 = 0.0;
    let mut worst_abs: f64 = 0.0;
    for (u, e) in out.iter().zip(&exact) {
        worst = worst.max((*u as f64 - e).abs() / e);
        worst_abs = worst_abs.max((*u as f64 - e).abs());
    }
    eprintln!("overlap error, worst of {n}: {worst:e} relative, {worst_abs:e} m");
    // plain f32 coordinates would be off by ~1e-9 m: 100% at the smallest overlaps
    assert!(worst_abs < 1e-11, "overlap absolute error {worst_abs:e} m");
    assert!(worst < 5e-3, "overlap relative error {worst:e}");
}

#[test]
fn quasi_static_press_far_from_origin_matches_twin() {
    // two spheres at x ~ 0.1 m (f32 ulp 7.5e-9 m) pressed together at 1e-4 m/s with dt = 1e-7 s:
    // 1e-11 m per step, lost entirely by f32 coordinates
    let r = 1e-3;
    let dt = 1e-7;
    let v = 1e-4;
    let steps = 100_000u64;
    let mut a = ParticleInit::new(DVec3::new(0.1, 0.02, -0.03), r);
    a.group = 1;
    let mut b = ParticleInit::new(DVec3::new(0.1 + 2.0 * r, 0.02, -0.03), r);
    b.group = 2;
    let cfg = SimConfig {
        material: Material::linear(7e9, 2.5, 0.5, 2650.0, 0.7),
        time_step: TimeStep::Fixed(dt),
        steps_per_submit: 2000,
        groups: vec![
            GroupMotion::Free,
            GroupMotion::Driven(DVec3::ZERO),
            GroupMotion::Driven(DVec3::new(-v, 0.0, 0.0)),
        ],
        ..Default::default()
    };
    let mut sim = Simulation::new(gpu(), &[a, b], &[], cfg).unwrap();
    let mut twin = spall::cpu::CpuSim::of(&sim).unwrap();
    sim.step(steps).unwrap();
    for _ in 0..steps {
        twin.step();
    }
    let f_gpu = sim.forces().unwrap()[0].force.x.abs();
    let f_twin = twin.forces[0].force.x.abs();
    // closed form: K (v t) with K = 4 R E_c / 2, the last force computed before the last move
    // (radii are f32: 2 R32 - 2 R is an initial overlap of 9.5e-11 m)
    let r32 = (r as f32) as f64;
    let k = 4.0 * r32 * 7e9 / 2.0;
    let v32 = (v as f32) as f64;
    let dt32 = (dt as f32) as f64;
    let f_exact = k * (2.0 * (r32 - r) + v32 * dt32 * (steps - 1) as f64);
    eprintln!("normal force: gpu {f_gpu:.9} twin {f_twin:.9} closed form {f_exact:.9} N");
    assert!(rel(f_gpu, f_twin) < 1e-4, "gpu {f_gpu} vs twin {f_twin}");
    assert!(rel(f_twin, f_exact) < 1e-6, "twin {f_twin} vs closed form {f_exact}");
}
