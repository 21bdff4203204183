//! The host packing generator: dense, overlap-free within its tolerance, deterministic.

use spall::pack::{cube_side, dense_cube, tiled_cube, Pcg32};

#[test]
fn dense_cube_reaches_its_solid_fraction_without_overlaps() {
    let (ps, side) = dense_cube(3000, 0.4e-3, 1.3e-3, 0.5, 4);
    assert_eq!(ps.len(), 3000);
    let v: f64 = ps.iter().map(|p| 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3)).sum();
    let phi = v / side.powi(3);
    assert!((phi - 0.5).abs() < 0.02, "solid fraction {phi}");
    let mut worst: f64 = 0.0;
    for i in 0..ps.len() {
        for k in 0..3 {
            worst = worst.max(ps[i].radius - ps[i].pos[k]).max(ps[i].pos[k] + ps[i].radius - side);
        }
        for j in i + 1..ps.len() {
            worst = worst.max(ps[i].radius + ps[j].radius - (ps[i].pos - ps[j].pos).length());
        }
    }
    assert!(worst < 5e-3 * 0.4e-3, "largest overlap {worst:e} m");
    assert_eq!(dense_cube(3000, 0.4e-3, 1.3e-3, 0.5, 4).0, ps, "deterministic");
}

#[test]
fn tiled_cube_copies_tiles_side_by_side() {
    let (ps, side) = tiled_cube(2000, 0.4e-3, 1.3e-3, 0.4, 2, 300);
    // 2000 / 300 -> 2^3 tiles of 250
    assert_eq!(ps.len(), 2000);
    assert!((side - 2.0 * cube_side(250, 0.4e-3, 1.3e-3, 0.4)).abs() < 1e-12);
    assert!(ps.iter().all(|p| (0..3).all(|k| p.pos[k] > 0.0 && p.pos[k] < side)));
}

#[test]
fn pcg_is_uniform() {
    let mut r = Pcg32::new(42);
    let n = 100_000;
    let mean: f64 = (0..n).map(|_| r.next_f64()).sum::<f64>() / n as f64;
    assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
}

/// The reference PCG32 (pcg32_srandom_r / pcg32_random_r of the PCG paper's C code), written out:
/// the stream `Pcg32` must reproduce bit for bit, since seeds pick packings, bonds and strengths.
struct ReferencePcg {
    state: u64,
    inc: u64,
}

impl ReferencePcg {
    fn new(initstate: u64, initseq: u64) -> Self {
        let mut r = ReferencePcg {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        r.next();
        r.state = r.state.wrapping_add(initstate);
        r.next();
        r
    }
    fn next(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }
}

#[test]
fn pcg_is_the_reference_stream() {
    // the PCG paper's demo: pcg32_srandom(42, 54) starts 0xa15c02b7 0x7b47f409 0xba1d3330
    let mut demo = ReferencePcg::new(42, 54);
    assert_eq!([demo.next(), demo.next(), demo.next()], [0xa15c_02b7, 0x7b47_f409, 0xba1d_3330]);
    for seed in [0u64, 1, 3, 42, 0xB0D5 ^ 0x9E37_79B9_7F4A_7C15, u64::MAX] {
        let mut ours = Pcg32::new(seed);
        let mut reference = ReferencePcg::new(0x853c_49e6_748f_ea9b ^ seed, seed);
        for _ in 0..1000 {
            assert_eq!(ours.next_u32(), reference.next(), "seed {seed}");
        }
    }
}
