//! Dense random packings made on the host: random points in a cube, radii uniform in
//! [r_min, r_max], then overlaps relaxed by iterative pairwise separation while the radii grow
//! to full size (a collective-rearrangement scheme in the spirit of Jodrey & Tory, 1985). Fast
//! (O(N) per sweep) and deterministic for a seed; used by `spall bench`, tests and scenarios.

use crate::model::ParticleInit;
use glam::DVec3;

/// Small, fast, seedable generator: PCG-XSH-RR 64/32 (O'Neill 2014) from `rand_pcg`, seeded as
/// the reference `pcg32_srandom(0x853c49e6748fea9b ^ seed, seed)`, with spall's own 53-bit
/// uniform floats on top, so every stream is the one spall has always drawn.
#[derive(Clone, Debug)]
pub struct Pcg32(rand_pcg::Pcg32);

/// The generator of one stream of a seed (bond choice, crushing strengths, ...): seeds differ
/// per stream by a multiple of the golden ratio.
pub fn stream(seed: u64, which: u64) -> Pcg32 {
    Pcg32::new(seed ^ which.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

impl Pcg32 {
    pub fn new(seed: u64) -> Self {
        Pcg32(rand_pcg::Pcg32::new(0x853c_49e6_748f_ea9b ^ seed, seed))
    }
    pub fn next_u32(&mut self) -> u32 {
        rand_core::Rng::next_u32(&mut self.0)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() >> 5) as u64;
        let lo = (self.next_u32() >> 6) as u64;
        ((hi << 26) | lo) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next_f64()
    }
}

/// Side of the cube that holds `n` spheres with radii U(r_min, r_max) at solid fraction `phi`.
pub fn cube_side(n: usize, r_min: f64, r_max: f64, phi: f64) -> f64 {
    // E[R^3] for R ~ U(a, b) = (b^4 - a^4) / (4 (b - a))
    let er3 = if (r_max - r_min).abs() < 1e-15 {
        r_min.powi(3)
    } else {
        (r_max.powi(4) - r_min.powi(4)) / (4.0 * (r_max - r_min))
    };
    let v = n as f64 * 4.0 / 3.0 * std::f64::consts::PI * er3;
    (v / phi).cbrt()
}

/// A dense random packing of `n` spheres in the cube [0, L]^3 (L from `cube_side`), with the
/// largest remaining overlap below `tol` × r_min. Returns the particles and L.
pub fn dense_cube(n: usize, r_min: f64, r_max: f64, phi: f64, seed: u64) -> (Vec<ParticleInit>, f64) {
    let side = cube_side(n, r_min, r_max, phi);
    (dense_box(n, r_min, r_max, DVec3::splat(side), seed), side)
}

/// A dense random packing of `n` spheres in the box [0, size] (radii U(r_min, r_max)), with the
/// largest remaining overlap below 5e-3 r_min: random placement, the radii grown from 0.6 to
/// full size over 100 Gauss-Seidel sweeps that separate every overlap, then sweeps until the
/// overlaps are gone.
pub fn dense_box(n: usize, r_min: f64, r_max: f64, size: DVec3, seed: u64) -> Vec<ParticleInit> {
    let mut rng = Pcg32::new(seed);
    let radii: Vec<f64> = (0..n).map(|_| rng.range(r_min, r_max)).collect();
    let mut pos: Vec<DVec3> = (0..n)
        .map(|i| {
            let r = radii[i];
            DVec3::new(rng.range(r, size.x - r), rng.range(r, size.y - r), rng.range(r, size.z - r))
        })
        .collect();
    let cell = 2.0 * r_max;
    let dims = [0, 1, 2].map(|k| ((size[k] / cell).floor() as usize).max(1));
    let cells = [0, 1, 2].map(|k| size[k] / dims[k] as f64);
    let mut heads = vec![usize::MAX; dims[0] * dims[1] * dims[2]];
    let mut next = vec![usize::MAX; n];
    let idx = |p: DVec3| -> (usize, usize, usize) {
        let f = |v: f64, k: usize| ((v / cells[k]).floor().max(0.0) as usize).min(dims[k] - 1);
        (f(p.x, 0), f(p.y, 1), f(p.z, 2))
    };
    let grow_sweeps = 100;
    let max_sweeps = 2000;
    let tol = 5e-3 * r_min;
    for sweep in 0..max_sweeps {
        let scale = if sweep < grow_sweeps {
            0.6 + 0.4 * (sweep + 1) as f64 / grow_sweeps as f64
        } else {
            1.0
        };
        heads.iter_mut().for_each(|h| *h = usize::MAX);
        for i in 0..n {
            let (x, y, z) = idx(pos[i]);
            let c = (z * dims[1] + y) * dims[0] + x;
            next[i] = heads[c];
            heads[c] = i;
        }
        // Gauss-Seidel: each overlap is relaxed at once, in a fixed order (deterministic)
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let (x, y, z) = idx(pos[i]);
            let ri = radii[i] * scale;
            for cz in z.saturating_sub(1)..=(z + 1).min(dims[2] - 1) {
                for cy in y.saturating_sub(1)..=(y + 1).min(dims[1] - 1) {
                    for cx in x.saturating_sub(1)..=(x + 1).min(dims[0] - 1) {
                        let mut j = heads[(cz * dims[1] + cy) * dims[0] + cx];
                        while j != usize::MAX {
                            if j != i {
                                let d = pos[j] - pos[i];
                                let dist2 = d.length_squared();
                                let rr = ri + radii[j] * scale;
                                if dist2 < rr * rr {
                                    let dist = dist2.sqrt();
                                    let ov = rr - dist;
                                    worst = worst.max(ov);
                                    let dir = if dist > 1e-12 { d / dist } else { DVec3::X };
                                    // heavier (bigger) spheres move less
                                    let wi = radii[j].powi(3) / (radii[i].powi(3) + radii[j].powi(3));
                                    pos[i] -= dir * ov * wi * 1.02;
                                    pos[j] += dir * ov * (1.0 - wi) * 1.02;
                                }
                            }
                            j = next[j];
                        }
                    }
                }
            }
            // box faces
            for k in 0..3 {
                let lo = ri - pos[i][k];
                if lo > 0.0 {
                    worst = worst.max(lo);
                    pos[i][k] += lo;
                }
                let hi = pos[i][k] + ri - size[k];
                if hi > 0.0 {
                    worst = worst.max(hi);
                    pos[i][k] -= hi;
                }
            }
        }
        if sweep >= grow_sweeps && worst < tol {
            break;
        }
    }
    (0..n).map(|i| ParticleInit::new(pos[i], radii[i])).collect()
}

/// A dense packing of about `n` spheres for large n: m^3 copies of one `dense_cube` tile of at
/// most `tile_max` spheres side by side (each tile lies inside its own cube, so the copies do
/// not overlap). Returns the particles and the side of the whole cube.
pub fn tiled_cube(n: usize, r_min: f64, r_max: f64, phi: f64, seed: u64, tile_max: usize) -> (Vec<ParticleInit>, f64) {
    if n <= tile_max {
        return dense_cube(n, r_min, r_max, phi, seed);
    }
    let m = ((n as f64 / tile_max as f64).cbrt().ceil() as usize).max(1);
    let per = n.div_ceil(m * m * m);
    let (tile, side) = dense_cube(per, r_min, r_max, phi, seed);
    let mut out = Vec::with_capacity(per * m * m * m);
    for z in 0..m {
        for y in 0..m {
            for x in 0..m {
                let off = DVec3::new(x as f64, y as f64, z as f64) * side;
                out.extend(tile.iter().map(|p| ParticleInit::new(p.pos + off, p.radius)));
            }
        }
    }
    (out, side * m as f64)
}
