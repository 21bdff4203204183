//! Host side of the rock model: choosing which contacts get parallel bonds (SPEC §5, §9.5) and
//! drawing crushing strengths (SPEC §6). Every random choice comes from a seeded `Pcg32`, on
//! data in the caller's particle order, so the result does not depend on the GPU's storage order.

use crate::model::{BondInit, Material};
use crate::pack::Pcg32;
use glam::DVec3;
use std::collections::HashMap;

/// Random streams derived from the scenario seed, one per kind of choice.
pub const STREAM_BONDS: u64 = 0xB0D5;
pub const STREAM_CRUSH: u64 = 0xC5A5;

/// Generator for one stream of a seed.
pub fn stream(seed: u64, which: u64) -> Pcg32 {
    Pcg32::new(seed ^ which.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Pairs (i < j) of spheres whose surfaces are at most `gap` apart (overlapping pairs included),
/// sorted. A hash grid of cells 2 R_max + gap makes it O(N).
pub fn contact_pairs(pos: &[DVec3], radius: &[f64], gap: f64) -> Vec<(u32, u32)> {
    let rmax = radius.iter().cloned().fold(0.0, f64::max);
    let cell = (2.0 * rmax + gap).max(1e-12);
    let key = |p: DVec3| -> (i64, i64, i64) {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<u32>> = HashMap::new();
    for (i, p) in pos.iter().enumerate() {
        grid.entry(key(*p)).or_default().push(i as u32);
    }
    let mut out = Vec::new();
    for (i, p) in pos.iter().enumerate() {
        let (cx, cy, cz) = key(*p);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = grid.get(&(cx + dx, cy + dy, cz + dz)) {
                        for &j in list {
                            let j = j as usize;
                            if j <= i {
                                continue;
                            }
                            let d = (pos[j] - *p).length();
                            if d - radius[i] - radius[j] <= gap {
                                out.push((i as u32, j as u32));
                            }
                        }
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Bonds on exactly round(λ × contacts) of the given pairs, chosen uniformly at random (partial
/// Fisher-Yates shuffle), each with α drawn uniformly from (α_min, α_max]. Sorted by pair.
pub fn choose_bonds(pairs: &[(u32, u32)], fraction: f64, alpha: [f64; 2], rng: &mut Pcg32) -> Vec<BondInit> {
    let n = pairs.len();
    let k = ((fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    let mut idx: Vec<usize> = (0..n).collect();
    for t in 0..k {
        let r = t + (rng.next_f64() * (n - t) as f64) as usize;
        idx.swap(t, r.min(n - 1));
    }
    let mut chosen: Vec<usize> = idx[..k].to_vec();
    chosen.sort_unstable();
    chosen
        .into_iter()
        .map(|c| BondInit {
            i: pairs[c].0,
            j: pairs[c].1,
            alpha: alpha[1] - rng.next_f64() * (alpha[1] - alpha[0]),
        })
        .collect()
}

/// The bonds a material asks for on particles at these positions: λ of the contacts within
/// `bond_gap`, seeded.
pub fn bonds_for(mat: &Material, pos: &[DVec3], radius: &[f64], seed: u64) -> Vec<BondInit> {
    if mat.bonded_fraction <= 0.0 {
        return Vec::new();
    }
    let pairs = contact_pairs(pos, radius, mat.bond_gap);
    choose_bonds(
        &pairs,
        mat.bonded_fraction,
        mat.bond_radius_multiplier,
        &mut stream(seed, STREAM_BONDS),
    )
}

/// Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error < 1e-13).
pub fn gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return std::f64::consts::PI / ((std::f64::consts::PI * x).sin() * gamma(1.0 - x));
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (k, g) in G.iter().enumerate().skip(1) {
        a += g / (x + k as f64);
    }
    (2.0 * std::f64::consts::PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
}

/// Crushing strengths of particles with these radii (caller's order), per SPEC §6: the mean for
/// every particle; or Weibull with modulus m and that mean, σ = σ_mean / Γ(1 + 1/m) (-ln U)^(1/m);
/// with the size effect scaled by (D / D_mean)^(-3/m), D_mean the mean diameter.
pub fn crushing_strengths(mat: &Material, radius: &[f64], seed: u64) -> Vec<f64> {
    let mean = mat.crushing_strength;
    let Some(m) = mat.crushing_weibull_modulus else {
        return vec![mean; radius.len()];
    };
    let mut rng = stream(seed, STREAM_CRUSH);
    let scale = mean / gamma(1.0 + 1.0 / m);
    let d_mean = 2.0 * radius.iter().sum::<f64>() / radius.len().max(1) as f64;
    radius
        .iter()
        .map(|r| {
            let u = 1.0 - rng.next_f64(); // (0, 1]
            let mut s = scale * (-u.ln()).powf(1.0 / m);
            if mat.crushing_size_effect {
                s *= (2.0 * r / d_mean).powf(-3.0 / m);
            }
            s
        })
        .collect()
}

/// Maximum-likelihood Weibull fit of positive samples: (modulus m, scale λ). Newton iterations
/// on the profile likelihood equation Σ x^m ln x / Σ x^m - 1/m - mean(ln x) = 0.
pub fn weibull_fit(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let ln: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let mean_ln = ln.iter().sum::<f64>() / n;
    // work with x / max for range safety
    let xmax = x.iter().cloned().fold(0.0, f64::max);
    let y: Vec<f64> = x.iter().map(|v| v / xmax).collect();
    let lny: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mean_lny = mean_ln - xmax.ln();
    let mut m = 1.0;
    for _ in 0..100 {
        let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for (v, l) in y.iter().zip(&lny) {
            let p = v.powf(m);
            s0 += p;
            s1 += p * l;
            s2 += p * l * l;
        }
        let f = s1 / s0 - 1.0 / m - mean_lny;
        let df = (s2 * s0 - s1 * s1) / (s0 * s0) + 1.0 / (m * m);
        let step = f / df;
        m = (m - step).max(m / 10.0);
        if step.abs() < 1e-12 * m {
            break;
        }
    }
    let s0: f64 = y.iter().map(|v| v.powf(m)).sum();
    let scale = xmax * (s0 / n).powf(1.0 / m);
    (m, scale)
}
