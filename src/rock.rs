//! Host side of the rock model: choosing which contacts get parallel bonds (SPEC §5, §9.5); the
//! crushing strengths are drawn by the crushing model (`model::crushing`). Every random choice comes from a seeded `Pcg32`, on
//! data in the caller's particle order, so the result does not depend on the GPU's storage order.

use crate::model::{BondInit, Material};
use crate::pack::Pcg32;
use glam::DVec3;
use std::collections::HashMap;

/// Random streams derived from the scenario seed, one per kind of choice.
pub const STREAM_BONDS: u64 = 0xB0D5;
/// A calibration's new bond network on a made specimen (`choose_bonds_nested`).
pub const STREAM_REBOND: u64 = 0xB0D6;
pub use crate::model::crushing::STREAM_CRUSH;

pub use crate::pack::stream;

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

/// Bonds for a calibration's new network on a made packing: each pair draws a rank key u and
/// a fraction v once, in pair order; the round(λ × pairs) pairs of lowest u are bonded, with
/// α = α_max − v (α_max − α_min). Unlike `choose_bonds` the draws do not depend on λ or α, so
/// a larger λ bonds a superset of the pairs and a wider α range widens every bond the same
/// way: the response moves smoothly with the parameters instead of resampling the network.
pub fn choose_bonds_nested(pairs: &[(u32, u32)], fraction: f64, alpha: [f64; 2], rng: &mut Pcg32) -> Vec<BondInit> {
    let draws: Vec<(f64, f64)> = pairs.iter().map(|_| (rng.next_f64(), rng.next_f64())).collect();
    let n = pairs.len();
    let k = ((fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| draws[a].0.total_cmp(&draws[b].0).then(a.cmp(&b)));
    let mut chosen: Vec<usize> = idx[..k].to_vec();
    chosen.sort_unstable();
    chosen
        .into_iter()
        .map(|c| BondInit {
            i: pairs[c].0,
            j: pairs[c].1,
            alpha: alpha[1] - draws[c].1 * (alpha[1] - alpha[0]),
        })
        .collect()
}

/// The bonds a material asks for on particles at these positions: λ of the contacts within
/// `bond_gap`, seeded.
pub fn bonds_for(mat: &Material, pos: &[DVec3], radius: &[f64], seed: u64) -> Vec<BondInit> {
    let Some(bond) = mat.bond.filter(|b| b.bonded_fraction > 0.0) else {
        return Vec::new();
    };
    let pairs = contact_pairs(pos, radius, bond.gap);
    choose_bonds(
        &pairs,
        bond.bonded_fraction,
        bond.radius_multiplier,
        &mut stream(seed, STREAM_BONDS),
    )
}
