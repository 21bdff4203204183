//! Twins of bond.wgsl and crush.wgsl in f64: the loops; the laws are `cpu::laws`.

use super::laws::{crushing, parallel_bond as laws};
use super::{CpuForce, CpuParticle};
use crate::engine::layout::*;
use glam::DVec3;
use std::f64::consts::PI;

#[derive(Clone, Debug)]
pub struct CpuBond {
    pub a: usize,
    pub b: usize,
    pub state: u32,
    pub radius: f64,
    pub rest: f64,
    pub kn: f64,
    pub ks: f64,
    pub sn: f64,
    pub ss: f64,
    pub fnorm: f64,
    pub mtwist: f64,
    pub fs: DVec3,
    pub ms: DVec3,
    pub energy: f64,
    pub step: u32,
}

impl CpuBond {
    pub fn from_gpu(b: &GpuBond) -> CpuBond {
        CpuBond {
            a: b.a as usize,
            b: b.b as usize,
            state: b.state,
            radius: b.radius as f64,
            rest: from_fixed(b.rest_hi, b.rest_lo),
            kn: b.kn as f64,
            ks: b.ks as f64,
            sn: b.sn as f64,
            ss: b.ss as f64,
            fnorm: b.fnorm as f64,
            mtwist: b.mtwist as f64,
            fs: super::v3(b.fs),
            ms: super::v3(b.ms),
            energy: b.energy as f64,
            step: b.step,
        }
    }
}

/// A bond's action: force on B (and the translational stiffness), moments on A and on B (with
/// their rotational stiffnesses). Zero for broken bonds.
#[derive(Clone, Copy, Debug, Default)]
pub struct BondOut {
    pub force: DVec3,
    pub kt: f64,
    pub moment_a: DVec3,
    pub kr_a: f64,
    pub moment_b: DVec3,
    pub kr_b: f64,
}

/// bond_forces: updates every intact bond; returns the new breaks as (bond, kind, value).
pub fn bond_forces(
    bonds: &mut [CpuBond],
    out: &mut [BondOut],
    ps: &[CpuParticle],
    breaking: bool,
    dt: f64,
    step: u32,
) -> Vec<(usize, u32, f64)> {
    let mut broke = Vec::new();
    for (k, b) in bonds.iter_mut().enumerate() {
        if b.state != BOND_INTACT {
            continue;
        }
        let (pa, pb) = (&ps[b.a], &ps[b.b]);
        let d = pb.pos - pa.pos;
        let dist = d.length().max(1e-30);
        let n = d / dist;
        let sec = laws::section(b.radius);
        let stretch = dist - b.rest;
        let gap = dist - pa.radius - pb.radius;
        let ra = (pa.radius + 0.5 * gap) * n;
        let rb = ra - dist * n;
        let dv = pb.vel - pa.vel;
        let dm = d - 0.5 * dt * dv;
        let nm = dm / dm.length().max(1e-30);
        let ram = (pa.radius + 0.5 * gap) * nm;
        let rbm = ram - dm.length() * nm;
        let v_rel = dv + pb.spin.cross(rbm) - pa.spin.cross(ram);
        let spin_n = 0.5 * (pa.spin + pb.spin).dot(n) * n;
        let dth = (pb.spin - pa.spin) * dt;
        let old = laws::Load {
            fnorm: b.fnorm,
            fs: b.fs,
            mtwist: b.mtwist,
            ms: b.ms,
        };
        let load = laws::update(b.kn, b.ks, &old, &sec, stretch, n, v_rel, spin_n, dth, dt);
        let (sigma, tau) = laws::peak_stresses(&sec, &load);
        b.fnorm = load.fnorm;
        b.fs = load.fs;
        b.mtwist = load.mtwist;
        b.ms = load.ms;
        if breaking && (sigma >= b.sn || tau >= b.ss) {
            let (mode, value) = if sigma >= b.sn { (BOND_TENSION, sigma) } else { (BOND_SHEAR, tau) };
            b.state = mode;
            b.step = step;
            b.energy = 0.0;
            out[k] = BondOut::default();
            broke.push((k, mode, value));
            continue;
        }
        b.energy = laws::energy(b.kn, b.ks, &sec, &load);
        let force = load.fnorm * n + load.fs;
        let mb = load.mtwist * n + load.ms;
        let (kt, kr_a, kr_b) = laws::stiffness(b.kn, b.ks, &sec, ra, rb);
        out[k] = BondOut {
            force,
            kt,
            moment_a: ra.cross(-force) - mb,
            kr_a,
            moment_b: rb.cross(force) + mb,
            kr_b,
        };
    }
    broke
}

/// Volume of a sphere (radius r, centre at distance d) inside a sphere of radius big.
pub fn volume_inside(big: f64, r: f64, d: f64) -> f64 {
    if d >= big + r {
        return 0.0;
    }
    let small = big.min(r);
    if d <= (big - r).abs() {
        return 4.0 / 3.0 * PI * small.powi(3);
    }
    let t = big + r - d;
    PI * t * t * (d * d + 2.0 * d * r - 3.0 * r * r + 2.0 * d * big + 6.0 * r * big - 3.0 * big * big) / (12.0 * d)
}

/// Local porosity of a sphere of `crush_radius` diameters around particle i (brute force).
pub fn local_porosity(ps: &[CpuParticle], i: usize, params: &GpuParams) -> f64 {
    let rs = params.crush_radius as f64 * 2.0 * ps[i].radius;
    let solid: f64 = ps
        .iter()
        .filter(|p| p.flags & FLAG_REMOVED == 0)
        .map(|p| volume_inside(rs, p.radius, (p.pos - ps[i].pos).length()))
        .sum();
    1.0 - solid / (4.0 / 3.0 * PI * rs.powi(3))
}

/// crush_update: returns the particles that crushed this step.
pub fn crush_update(ps: &mut [CpuParticle], forces: &[CpuForce], params: &GpuParams, sums: bool) -> Vec<usize> {
    let mut crushed = Vec::new();
    for i in 0..ps.len() {
        let p = &ps[i];
        if p.flags & FLAG_REMOVED != 0 {
            continue;
        }
        if p.flags & FLAG_CRUSHED == 0 {
            let sigma = crushing::crush_stress(forces[i].load, p.radius);
            if sigma >= p.crush_strength {
                crushed.push(i);
            }
        } else if sums {
            let n = local_porosity(ps, i, params);
            ps[i].stiffness_factor = crushing::crush_recovery(p.crush_porosity, n, params.crush_n_min as f64);
        }
    }
    // the GPU measures n0 of a new crush at positions no thread changes in that kernel: the same
    for &i in &crushed {
        let n0 = local_porosity(ps, i, params);
        let p = &mut ps[i];
        p.flags |= FLAG_CRUSHED;
        p.stiffness_factor = crushing::CRUSHED_FACTOR;
        p.crush_porosity = n0;
    }
    crushed
}
