//! Twin of integrate.wgsl and step_dt in f64.

use super::{CpuForce, CpuParticle};
use crate::engine::layout::*;
use glam::DVec3;

/// step_end's choice of the next Δt after a sums step: None when fixed.
pub fn next_dt(params: &GpuParams, forces: &[CpuForce]) -> Option<f64> {
    if params.dt_fixed > 0.0 {
        return None;
    }
    let crit = forces.iter().map(|f| f.critical_dt).fold(f64::INFINITY, f64::min);
    if !crit.is_finite() {
        return None;
    }
    Some((params.dt_safety as f64 * crit).min(params.dt_max as f64))
}

fn damp(f: DVec3, v: DVec3, alpha: f64) -> DVec3 {
    let s = |x: f64| {
        if x > 0.0 {
            1.0
        } else if x < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    f - alpha * DVec3::new(f.x.abs() * s(v.x), f.y.abs() * s(v.y), f.z.abs() * s(v.z))
}

/// FIRE's α_start, N_min and f_α: the values the kernels get (src/engine/layout.rs), in f64.
pub use crate::engine::layout::{FIRE_ALPHA0, FIRE_DELAY, FIRE_F_ALPHA};

/// The FIRE state of fire.wgsl (`GpuCtrl::fire_*`); the default is a fresh start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fire {
    pub alpha: f64,
    /// Steps downhill in a row; 0: the last step went uphill.
    pub count: u32,
    /// |v| / |F| over the free particles.
    pub mix: f64,
}

impl Default for Fire {
    fn default() -> Fire {
        Fire {
            alpha: FIRE_ALPHA0,
            count: 0,
            mix: 0.0,
        }
    }
}

/// fire_power and fire_ctrl: the FIRE state for this step's forces.
pub fn fire_update(ps: &[CpuParticle], forces: &[CpuForce], params: &GpuParams, fire: &mut Fire) {
    let g = DVec3::new(params.gravity[0] as f64, params.gravity[1] as f64, params.gravity[2] as f64);
    let (mut p, mut ff, mut vv) = (0.0, 0.0, 0.0);
    for (q, f) in ps.iter().zip(forces) {
        if q.flags & (FLAG_REMOVED | FLAG_DRIVEN) == 0 {
            let f = f.force + q.mass * g;
            p += f.dot(q.vel);
            ff += f.dot(f);
            vv += q.vel.dot(q.vel);
        }
    }
    if p > 0.0 {
        fire.count += 1;
        if fire.count > FIRE_DELAY {
            fire.alpha *= FIRE_F_ALPHA;
        }
        fire.mix = if ff > 0.0 { (vv / ff).sqrt() } else { 0.0 };
    } else {
        *fire = Fire::default();
    }
}

/// integrate: returns whether some particle moved more than half the skin since the last build.
/// With `fire` (params.minimise), the free particles take FIRE's step instead of the damped one.
pub fn integrate(ps: &mut [CpuParticle], forces: &[CpuForce], params: &GpuParams, refpos: &[DVec3], dt: f64, fire: Option<&Fire>) -> bool {
    let g = DVec3::new(params.gravity[0] as f64, params.gravity[1] as f64, params.gravity[2] as f64);
    let alpha = params.damping as f64;
    let half = 0.5 * params.skin as f64;
    let mut moved = false;
    for (i, p) in ps.iter_mut().enumerate() {
        if p.flags & FLAG_REMOVED != 0 {
            continue;
        }
        if p.flags & FLAG_DRIVEN != 0 {
            let gv = params.group_velocity[((p.flags >> GROUP_SHIFT) & 0xFF) as usize];
            p.vel = DVec3::new(gv[0] as f64, gv[1] as f64, gv[2] as f64);
            let gw = params.group_spin[((p.flags >> GROUP_SHIFT) & 0xFF) as usize];
            p.spin = DVec3::new(gw[0] as f64, gw[1] as f64, gw[2] as f64);
        } else if let Some(fire) = fire {
            let f = forces[i].force + p.mass * g;
            if fire.count == 0 {
                p.pos -= 0.5 * dt * p.vel;
                p.vel = DVec3::ZERO;
            }
            p.vel = (1.0 - fire.alpha) * (p.vel + f / p.mass * dt) + fire.alpha * fire.mix * f;
            p.spin += damp(forces[i].moment, p.spin, alpha) / p.inertia * dt;
        } else {
            let f = forces[i].force + p.mass * g;
            p.vel += damp(f, p.vel, alpha) / p.mass * dt;
            p.spin += damp(forces[i].moment, p.spin, alpha) / p.inertia * dt;
        }
        p.pos += p.vel * dt;
        if (p.pos - refpos[i]).length() > half {
            moved = true;
        }
    }
    moved
}
