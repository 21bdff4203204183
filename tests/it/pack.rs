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
