//! Twin of `shaders/laws/parallel_bond.wgsl`: the parallel-bond law (SPEC §5, thesis 3.26-3.31).

use super::linear::rotate_shear;
use glam::DVec3;
use std::f64::consts::PI;

/// Cross-section of a bond of radius R̄: area A, moment of inertia I, polar moment J.
#[derive(Clone, Copy, Debug)]
pub struct Section {
    pub radius: f64,
    pub area: f64,
    pub inertia: f64,
    pub polar: f64,
}

pub fn section(r: f64) -> Section {
    let inertia = 0.25 * PI * r.powi(4);
    Section {
        radius: r,
        area: PI * r * r,
        inertia,
        polar: 2.0 * inertia,
    }
}

/// A bond's stiffnesses per unit area (k̄n, k̄s) and its load (its action on B).
#[derive(Clone, Copy, Debug, Default)]
pub struct Load {
    pub fnorm: f64,
    pub fs: DVec3,
    pub mtwist: f64,
    pub ms: DVec3,
}

/// `bond_update`: the new load after one interval dt from the old one.
#[allow(clippy::too_many_arguments)]
pub fn update(kn: f64, ks: f64, old: &Load, s: &Section, stretch: f64, n: DVec3, v_rel: DVec3, spin_n: DVec3, dth: DVec3, dt: f64) -> Load {
    let (kna, ksa) = (kn * s.area, ks * s.area);
    let fnorm = -kna * stretch;
    let vs = v_rel - v_rel.dot(n) * n;
    let fs = rotate_shear(old.fs, n, spin_n, dt) - ksa * vs * dt;
    let tw = dth.dot(n);
    let mtwist = old.mtwist - ks * s.polar * tw;
    let ms = rotate_shear(old.ms, n, spin_n, dt) - kn * s.inertia * (dth - tw * n);
    Load { fnorm, fs, mtwist, ms }
}

/// `bond_peak_stresses`: (σ_max, τ_max) on the bond's periphery (3.30).
pub fn peak_stresses(s: &Section, l: &Load) -> (f64, f64) {
    let sigma = -l.fnorm / s.area + l.ms.length() * s.radius / s.inertia;
    let tau = l.fs.length() / s.area + l.mtwist.abs() * s.radius / s.polar;
    (sigma, tau)
}

/// `bond_energy`: strain energy stored in the bond.
pub fn energy(kn: f64, ks: f64, s: &Section, l: &Load) -> f64 {
    let (kna, ksa) = (kn * s.area, ks * s.area);
    0.5 * (l.fnorm * l.fnorm / kna + l.fs.dot(l.fs) / ksa + l.mtwist * l.mtwist / (ks * s.polar) + l.ms.dot(l.ms) / (kn * s.inertia))
}

/// `bond_stiffness`: (k_t, k_r,A, k_r,B) for the critical time step.
pub fn stiffness(kn: f64, ks: f64, s: &Section, ra: DVec3, rb: DVec3) -> (f64, f64, f64) {
    let (kna, ksa) = (kn * s.area, ks * s.area);
    let rot = ks * s.polar + kn * s.inertia;
    (kna + ksa, rot + ksa * ra.dot(ra), rot + ksa * rb.dot(rb))
}
