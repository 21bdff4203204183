//! What the host reads back from the GPU, decoded into the caller's particle and bond order:
//! particles, forces, walls, neighbour lists, live contacts, bonds, the event log, energies.

use super::buffers::Buf;
use super::layout::*;
use super::Simulation;
use crate::error::{Error, Result};
use glam::DVec3;
use std::mem::size_of;

/// Particle state read back from the GPU (positions as f64 = hi + lo).
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleState {
    pub pos: DVec3,
    pub radius: f64,
    pub vel: DVec3,
    pub spin: DVec3,
    pub mass: f64,
    pub inertia: f64,
    pub group: u32,
    /// Crushed (SPEC §6), and the current stiffness factor (1; 0.5 after crushing, recovering).
    pub crushed: bool,
    pub stiffness_factor: f64,
    /// Removed from the simulation (e.g. a floater taken out during generation).
    pub removed: bool,
}

/// A parallel bond as read back (the caller's particle indices; force and moments act on `j`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondState {
    pub i: u32,
    pub j: u32,
    /// `BOND_INTACT`, `BOND_TENSION` or `BOND_SHEAR`.
    pub state: u32,
    /// R̄ [m].
    pub radius: f64,
    /// Normal force [N], compression positive.
    pub normal_force: f64,
    pub shear_force: DVec3,
    pub twisting_moment: f64,
    pub bending_moment: DVec3,
    pub energy: f64,
    /// Step at which it broke (broken bonds only).
    pub broke_at: u32,
}

/// What an event was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A bond broke in tension (σ_max ≥ S̄n).
    Tension,
    /// A bond broke in shear (τ_max ≥ S̄s).
    Shear,
    /// A particle crushed (σ_ch ≥ σ_crush).
    Crush,
}

/// One entry of the break/crush log (caller's indices).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Event {
    pub step: u32,
    pub time: f64,
    pub kind: EventKind,
    /// Bond: index into `bonds()`; crush: the particle.
    pub id: u32,
    /// Bond: its two particles; crush: the particle twice.
    pub particles: (u32, u32),
    pub pos: DVec3,
    /// The stress that did it [Pa] (σ_max, τ_max or σ_ch).
    pub stress: f64,
    /// Bond: the other peak stress; crush: the particle's strength [Pa].
    pub other: f64,
}

/// Force and moment on a particle from the last step, with its strain-energy share and
/// critical time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleForce {
    pub force: DVec3,
    pub moment: DVec3,
    pub strain_energy: f64,
    pub critical_dt: f64,
}

/// A wall's state and the sums of the particles' action on it over the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallState {
    pub point: DVec3,
    pub radius: f64,
    /// Total force the particles exert on the wall [N] (a cylinder: its axial part only; the
    /// radial forces cancel around it).
    pub force: DVec3,
    /// Sum of the normal forces the particles exert on the wall [N]: along the outward normal of
    /// a plane, radially outward on a cylinder. Compression positive.
    pub normal_force: f64,
    /// Sum of the normal stiffnesses of its contacts [N/m].
    pub stiffness: f64,
    /// A plane's outward normal, a cylinder's axis.
    pub normal: DVec3,
    pub is_cylinder: bool,
}

/// One live contact (overlap > 0) as read back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactInfo {
    pub i: u32,
    /// Other particle, or `WALL_BIT | wall`.
    pub j: u32,
    pub overlap: f64,
    pub shear: DVec3,
}

impl Simulation {
    /// The GPU's wall array.
    pub fn raw_walls(&self) -> Result<Vec<GpuWall>> {
        self.gpu.read_pod(self.bufs.get(Buf::Walls), 0, self.n_walls as usize)
    }

    /// Positions of the last neighbour build (storage order).
    pub fn raw_refpos(&self) -> Result<Vec<[f32; 4]>> {
        self.gpu.read_pod(self.bufs.get(Buf::Refpos), 0, self.n as usize)
    }

    /// Each bond's action as the last step left it (BOND_OUT_VEC4S vec4s per bond, storage order).
    pub fn raw_bond_out(&self) -> Result<Vec<[f32; 4]>> {
        self.gpu
            .read_pod(self.bufs.get(Buf::BondOut), 0, BOND_OUT_VEC4S as usize * self.n_bonds as usize)
    }

    pub fn ctrl(&self) -> Result<GpuCtrl> {
        Ok(self.gpu.read_pod::<GpuCtrl>(self.bufs.get(Buf::Ctrl), 0, 1)?[0])
    }

    /// Simulated time [s].
    pub fn time(&self) -> Result<f64> {
        let c = self.ctrl()?;
        Ok((((c.time_hi as i64) << 32) | c.time_lo as i64) as f64 / TIME_SCALE)
    }

    /// The GPU's particle array in storage order (see `storage_order`).
    pub fn raw_particles(&self) -> Result<Vec<GpuParticle>> {
        self.gpu.read_pod(self.bufs.get(Buf::Particles), 0, self.n as usize)
    }

    /// Storage index -> the caller's particle index. `raw_particles`, `neighbor_lists`,
    /// `twin` and `forces_storage` use storage order; everything else the caller's order.
    pub fn storage_order(&self) -> &[u32] {
        &self.order
    }

    /// The caller's index of a particle -> its storage index.
    pub fn storage_index(&self, user: usize) -> usize {
        self.user_to_gpu[user] as usize
    }

    /// The storage index of the caller's particle `u`, refused by name when there is none (the
    /// edits that take the caller's indices).
    pub(crate) fn checked_storage_index(&self, u: u32) -> Result<usize> {
        self.user_to_gpu
            .get(u as usize)
            .map(|&k| k as usize)
            .ok_or_else(|| Error::Usage(format!("particle {u} does not exist ({} particles)", self.n)))
    }

    fn to_user<T: Clone>(&self, v: Vec<T>) -> Vec<T> {
        self.user_to_gpu.iter().map(|&k| v[k as usize].clone()).collect()
    }

    /// Particle states in the caller's order.
    pub fn particles(&self) -> Result<Vec<ParticleState>> {
        Ok(self.to_user(self.particles_storage()?))
    }

    fn particles_storage(&self) -> Result<Vec<ParticleState>> {
        Ok(self
            .raw_particles()?
            .iter()
            .map(|p| ParticleState {
                pos: from_fixed3(p.pos_hi, p.pos_lo),
                radius: p.radius as f64,
                vel: DVec3::from_array(p.vel.map(|v| v as f64)),
                spin: DVec3::from_array(p.spin.map(|v| v as f64)),
                mass: p.mass as f64,
                inertia: p.inertia as f64,
                group: (p.flags >> GROUP_SHIFT) & 0xFF,
                crushed: p.flags & FLAG_CRUSHED != 0,
                stiffness_factor: p.stiffness_factor as f64,
                removed: p.flags & FLAG_REMOVED != 0,
            })
            .collect())
    }

    /// Forces and moments of the last step, in the caller's order.
    pub fn forces(&self) -> Result<Vec<ParticleForce>> {
        Ok(self.to_user(self.forces_storage()?))
    }

    /// Forces and moments of the last step, in storage order.
    pub fn forces_storage(&self) -> Result<Vec<ParticleForce>> {
        let raw: Vec<[f32; 4]> = self.gpu.read_pod(self.bufs.get(Buf::Fm), 0, 2 * self.n as usize)?;
        Ok(raw
            .chunks(2)
            .map(|c| ParticleForce {
                force: DVec3::new(c[0][0] as f64, c[0][1] as f64, c[0][2] as f64),
                moment: DVec3::new(c[1][0] as f64, c[1][1] as f64, c[1][2] as f64),
                strain_energy: c[0][3] as f64,
                critical_dt: c[1][3] as f64,
            })
            .collect())
    }

    /// Walls with the sums of the last step of the last `step` call.
    pub fn walls(&self) -> Result<Vec<WallState>> {
        let nw = self.n_walls as usize;
        let w: Vec<GpuWall> = self.gpu.read_pod(self.bufs.get(Buf::Walls), 0, nw)?;
        let s: Vec<[f32; 4]> = self.gpu.read_pod(self.bufs.get(Buf::WallSums), 0, nw)?;
        Ok((0..nw)
            .map(|k| {
                let n = DVec3::from_array(w[k].n.map(|v| v as f64));
                let (force, normal_force) = if w[k].kind == WALL_CYLINDER {
                    (n * s[k][1] as f64, s[k][0] as f64)
                } else {
                    let f = DVec3::new(s[k][0] as f64, s[k][1] as f64, s[k][2] as f64);
                    (f, f.dot(n))
                };
                WallState {
                    point: from_fixed3(w[k].p_hi, w[k].p_lo),
                    radius: from_fixed(w[k].radius_hi, w[k].radius_lo),
                    force,
                    normal_force,
                    stiffness: s[k][3] as f64,
                    normal: n,
                    is_cylinder: w[k].kind == WALL_CYLINDER,
                }
            })
            .collect())
    }

    /// Neighbour lists as (start offsets, entries), for inspection and tests.
    pub fn neighbor_lists(&self) -> Result<(Vec<u32>, Vec<NbrEntry>)> {
        let start: Vec<u32> = self.gpu.read_pod(self.bufs.get(Buf::NbrStart), 0, self.n as usize + 1)?;
        let total = start[self.n as usize] as usize;
        let mut entries: Vec<NbrEntry> = self.gpu.read_pod(self.bufs.get(Buf::Nbr), 0, total)?;
        for e in entries.iter_mut() {
            e.id &= !HIST_BIT;
        }
        Ok((start, entries))
    }

    /// Live contacts (overlap > 0), ball-ball once per pair, and ball-wall, with the caller's
    /// particle indices.
    pub fn contacts(&self) -> Result<Vec<ContactInfo>> {
        let (start, entries) = self.neighbor_lists()?;
        let ps = self.particles_storage()?;
        let walls: Vec<GpuWall> = self.gpu.read_pod(self.bufs.get(Buf::Walls), 0, self.n_walls as usize)?;
        let mut out = Vec::new();
        for i in 0..self.n as usize {
            for e in &entries[start[i] as usize..start[i + 1] as usize] {
                let overlap = if e.id & WALL_BIT == 0 {
                    let j = e.id as usize;
                    if j < i {
                        continue;
                    }
                    ps[i].radius + ps[j].radius - (ps[j].pos - ps[i].pos).length()
                } else {
                    let w = &walls[(e.id & 0xFF) as usize];
                    wall_overlap(w, ps[i].pos, ps[i].radius)
                };
                if overlap > 0.0 {
                    let j = if e.id & WALL_BIT == 0 { self.order[e.id as usize] } else { e.id };
                    out.push(ContactInfo {
                        i: self.order[i],
                        j,
                        overlap,
                        shear: DVec3::from_array(e.shear.map(|v| v as f64)),
                    });
                }
            }
        }
        Ok(out)
    }

    /// Kinetic (translation + rotation) and strain energy [J] (contacts and bonds).
    pub fn energy(&self) -> Result<(f64, f64)> {
        let (k, s) = energy_of(&self.particles()?, &self.forces()?);
        Ok((k, s + self.bond_energy()?))
    }

    /// Strain energy stored in the intact bonds [J].
    pub fn bond_energy(&self) -> Result<f64> {
        Ok(self.raw_bonds()?.iter().map(|b| b.energy as f64).sum())
    }

    /// The GPU's bond array in storage order.
    pub fn raw_bonds(&self) -> Result<Vec<GpuBond>> {
        if self.n_bonds == 0 {
            return Ok(Vec::new());
        }
        self.gpu.read_pod(self.bufs.get(Buf::Bonds), 0, self.n_bonds as usize)
    }

    /// Bond references per particle in storage order: (CSR start, bond index | B_END_BIT).
    pub fn bond_refs(&self) -> Result<(Vec<u32>, Vec<u32>)> {
        let n = self.n as usize;
        let all: Vec<u32> = self
            .gpu
            .read_pod(self.bufs.get(Buf::BondRefs), 0, n + 1 + 2 * self.n_bonds as usize)?;
        Ok((all[..=n].to_vec(), all[n + 1..].to_vec()))
    }

    /// Bonds in the order they were installed (the caller's bond and particle indices).
    pub fn bonds(&self) -> Result<Vec<BondState>> {
        let raw = self.raw_bonds()?;
        let mut out = vec![None; raw.len()];
        for (k, b) in raw.iter().enumerate() {
            let (i, j) = self.bond_pairs[k];
            out[self.bond_user[k] as usize] = Some(BondState {
                i,
                j,
                state: b.state,
                radius: b.radius as f64,
                normal_force: b.fnorm as f64,
                shear_force: DVec3::from_array(b.fs.map(|v| v as f64)),
                twisting_moment: b.mtwist as f64,
                bending_moment: DVec3::from_array(b.ms.map(|v| v as f64)),
                energy: b.energy as f64,
                broke_at: b.step,
            });
        }
        Ok(out.into_iter().map(|b| b.unwrap()).collect())
    }

    /// Copies the log entries the GPU appended since the last drain (the count comes with the
    /// control block every submission, so nothing stalls when nothing happened).
    pub(super) fn drain_events(&mut self, n_events: u32) -> Result<()> {
        let n_events = n_events.min(self.params.event_capacity);
        if n_events <= self.events_drained {
            return Ok(());
        }
        let size = size_of::<GpuEvent>() as u64;
        let raw: Vec<GpuEvent> = self.gpu.read_pod(
            self.bufs.get(Buf::Events),
            self.events_drained as u64 * size,
            (n_events - self.events_drained) as usize,
        )?;
        let corrupt = |id: u32| Error::corrupt("event log", format!("an entry names bond or particle {id}, which does not exist"));
        let mut batch = Vec::with_capacity(raw.len());
        for e in &raw {
            let kind_code = e.code >> EVENT_KIND_SHIFT;
            let id = e.code & !(3 << EVENT_KIND_SHIFT);
            let (kind, id, particles) = match kind_code {
                BOND_TENSION | BOND_SHEAR => {
                    let kind = if kind_code == BOND_TENSION {
                        EventKind::Tension
                    } else {
                        EventKind::Shear
                    };
                    let k = id as usize;
                    match (self.bond_user.get(k), self.bond_pairs.get(k)) {
                        (Some(&u), Some(&pair)) => (kind, u, pair),
                        _ => return Err(corrupt(id)),
                    }
                }
                _ => {
                    let u = *self.order.get(id as usize).ok_or_else(|| corrupt(id))?;
                    (EventKind::Crush, u, (u, u))
                }
            };
            batch.push(Event {
                step: e.step,
                time: e.time as f64,
                kind,
                id,
                particles,
                pos: DVec3::from_array(e.pos.map(|v| v as f64)),
                stress: e.value as f64,
                other: e.other as f64,
            });
        }
        // concurrent appends land in any order: sort for a deterministic log
        batch.sort_by_key(|a| (a.step, a.kind, a.id));
        self.events.extend(batch);
        self.events_drained = n_events;
        Ok(())
    }

    /// Every bond break and crushing so far, sorted by step, kind and id.
    pub fn events(&self) -> &[Event] {
        &self.events
    }
}

/// Kinetic (translation + rotation) and strain energy [J] of read-back states and forces.
pub fn energy_of(ps: &[ParticleState], fs: &[ParticleForce]) -> (f64, f64) {
    let ke: f64 = ps
        .iter()
        .map(|p| 0.5 * p.mass * p.vel.length_squared() + 0.5 * p.inertia * p.spin.length_squared())
        .sum();
    let se: f64 = fs.iter().map(|f| f.strain_energy).sum();
    (ke, se)
}

/// Overlap of a sphere with a wall (f64, host side).
pub fn wall_overlap(w: &GpuWall, x: DVec3, r: f64) -> f64 {
    let p = from_fixed3(w.p_hi, w.p_lo);
    let n = DVec3::from_array(w.n.map(|v| v as f64));
    if w.kind == WALL_PLANE {
        r - (p - x).dot(n)
    } else {
        let q = x - p;
        let radial = q - q.dot(n) * n;
        r - (from_fixed(w.radius_hi, w.radius_lo) - radial.length())
    }
}
