//! CPU f64 twins of the kernels, written line for line like the WGSL over slices: the oracle of
//! the tests. Integer kernels (binning, neighbour lists) reproduce the GPU's f32 decisions exactly;
//! force and motion kernels run in f64.

pub mod bond;
pub mod contact;
pub mod grid;
pub mod integrate;
pub mod laws;

use crate::engine::layout::*;
use glam::DVec3;

#[derive(Clone, Debug)]
pub struct CpuParticle {
    pub pos: DVec3,
    /// f32 position the GPU would bin with (hi part), kept for the integer kernels.
    pub radius: f64,
    pub mass: f64,
    pub inertia: f64,
    pub vel: DVec3,
    pub spin: DVec3,
    pub stiffness_factor: f64,
    pub flags: u32,
    pub crush_strength: f64,
    pub crush_porosity: f64,
}

#[derive(Clone, Debug)]
pub struct CpuWall {
    pub kind: u32,
    pub point: DVec3,
    pub n: DVec3,
    pub radius: f64,
    pub vel: DVec3,
    pub radial_vel: f64,
    pub normal_stiffness: f64,
    pub shear_stiffness: f64,
    pub friction: f64,
}

/// Neighbour lists in the GPU's CSR form, with f64 shear history.
#[derive(Clone, Debug, Default)]
pub struct Lists {
    pub start: Vec<u32>,
    pub id: Vec<u32>,
    pub shear: Vec<DVec3>,
}

/// Per-particle output of the force kernel.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuForce {
    pub force: DVec3,
    pub moment: DVec3,
    pub energy: f64,
    pub critical_dt: f64,
    /// Sum of |contact force| on the particle: the scale for relative comparisons.
    pub force_scale: f64,
    /// Contacts that slipped this step.
    pub sliding: u32,
    /// Largest normal contact force (crushing).
    pub load: f64,
    /// Sum of |moment| contributions: the scale for moment comparisons.
    pub moment_scale: f64,
}

/// Bond references per particle (CSR, as on the GPU: bond index | B_END_BIT).
#[derive(Clone, Debug, Default)]
pub struct BondRefs {
    pub start: Vec<u32>,
    pub refs: Vec<u32>,
}

/// Whole-simulation twin: the same cycle as `Simulation::step` in f64.
pub struct CpuSim {
    pub particles: Vec<CpuParticle>,
    pub walls: Vec<CpuWall>,
    pub params: GpuParams,
    pub lists: Lists,
    pub refpos: Vec<DVec3>,
    pub wall_ref: Vec<(DVec3, f64)>,
    pub forces: Vec<CpuForce>,
    pub wall_sums: Vec<[f64; 4]>,
    /// Δt of the next integration and of the last one (the shear increment's interval).
    pub dt: f64,
    pub dt_prev: f64,
    /// The GPU measures the critical step every steps_per_submit-th step (and on a submission's
    /// last step): the twin on the former.
    pub steps_per_submit: u32,
    pub steps: u64,
    pub time: f64,
    pub rebuild: bool,
    pub rebuilds: u32,
    pub bonds: Vec<bond::CpuBond>,
    pub bond_out: Vec<bond::BondOut>,
    pub bond_refs: BondRefs,
    /// Breaks and crushes so far: (step, kind, bond or particle index), in the GPU's storage order.
    pub events: Vec<(u32, u32, usize)>,
    /// GPU step counter at the start (events carry it).
    pub gpu_step: u32,
    /// FIRE state (used when params.minimise is set).
    pub fire: integrate::Fire,
}

pub(crate) fn v3(a: [f32; 3]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

impl CpuSim {
    /// From the GPU's own input arrays (so both start from identical numbers).
    pub fn from_gpu(ps: &[GpuParticle], ws: &[GpuWall], params: &GpuParams, dt0: f64, steps_per_submit: u32) -> CpuSim {
        let particles = ps
            .iter()
            .map(|p| CpuParticle {
                pos: from_fixed3(p.pos_hi, p.pos_lo),
                radius: p.radius as f64,
                mass: p.mass as f64,
                inertia: p.inertia as f64,
                vel: v3(p.vel),
                spin: v3(p.spin),
                stiffness_factor: p.stiffness_factor as f64,
                flags: p.flags,
                crush_strength: p.crush_strength as f64,
                crush_porosity: p.crush_porosity as f64,
            })
            .collect::<Vec<_>>();
        let walls = ws
            .iter()
            .map(|w| CpuWall {
                kind: w.kind,
                point: from_fixed3(w.p_hi, w.p_lo),
                n: v3(w.n),
                radius: from_fixed(w.radius_hi, w.radius_lo),
                vel: v3(w.vel),
                radial_vel: w.radial_vel as f64,
                normal_stiffness: w.normal_stiffness as f64,
                shear_stiffness: w.shear_stiffness as f64,
                friction: w.friction as f64,
            })
            .collect::<Vec<_>>();
        let n = particles.len();
        CpuSim {
            refpos: vec![DVec3::ZERO; n],
            wall_ref: walls.iter().map(|w| (w.point, w.radius)).collect(),
            forces: vec![CpuForce::default(); n],
            wall_sums: vec![[0.0; 4]; walls.len()],
            particles,
            walls,
            params: *params,
            lists: Lists {
                start: vec![0; n + 1],
                ..Default::default()
            },
            dt: dt0,
            dt_prev: dt0,
            steps_per_submit: steps_per_submit.max(1),
            steps: 0,
            time: 0.0,
            rebuild: true,
            rebuilds: 0,
            bonds: Vec::new(),
            bond_out: Vec::new(),
            bond_refs: BondRefs {
                start: vec![0; n + 1],
                refs: Vec::new(),
            },
            events: Vec::new(),
            gpu_step: 0,
            fire: integrate::Fire::default(),
        }
    }

    /// A twin of a simulation's current state, from the GPU's own arrays and parameters (so both
    /// continue from identical numbers): mid-run, with the GPU's lists, shear histories and build
    /// positions.
    pub fn of(sim: &crate::engine::Simulation) -> crate::error::Result<CpuSim> {
        let ps = sim.raw_particles()?;
        let ws = sim.raw_walls()?;
        let c = sim.ctrl()?;
        let mut twin = CpuSim::from_gpu(&ps, &ws, sim.params(), c.dt as f64, sim.config().steps_per_submit);
        twin.dt_prev = c.dt_prev as f64;
        twin.fire = integrate::Fire {
            alpha: c.fire_alpha as f64,
            count: c.fire_count,
            mix: c.fire_mix as f64,
        };
        if sim.lists_are_current() {
            let (start, entries) = sim.neighbor_lists()?;
            twin.lists = Lists {
                start,
                id: entries.iter().map(|e| e.id).collect(),
                shear: entries.iter().map(|e| DVec3::from_array(e.shear.map(|v| v as f64))).collect(),
            };
            let rp = sim.raw_refpos()?;
            twin.refpos = rp.iter().map(|r| DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64)).collect();
            twin.wall_ref = ws
                .iter()
                .map(|w| (DVec3::from_array(w.ref_p.map(|v| v as f64)), w.ref_radius as f64))
                .collect();
            twin.rebuild = false;
        }
        if sim.n_bonds() == 0 {
            return Ok(twin);
        }
        let out = sim.raw_bond_out()?;
        let (start, refs) = sim.bond_refs()?;
        Ok(twin.with_bonds(&sim.raw_bonds()?, &out, BondRefs { start, refs }, c.step))
    }

    /// Adds the GPU's bonds, their current outputs and the per-particle references.
    pub fn with_bonds(mut self, bonds: &[GpuBond], out: &[[f32; 4]], refs: BondRefs, gpu_step: u32) -> CpuSim {
        self.bonds = bonds.iter().map(bond::CpuBond::from_gpu).collect();
        let v = |a: [f32; 4]| v3([a[0], a[1], a[2]]);
        self.bond_out = out
            .chunks(3)
            .map(|c| bond::BondOut {
                force: v(c[0]),
                kt: c[0][3] as f64,
                moment_a: v(c[1]),
                kr_a: c[1][3] as f64,
                moment_b: v(c[2]),
                kr_b: c[2][3] as f64,
            })
            .collect();
        self.bond_refs = refs;
        self.gpu_step = gpu_step;
        self
    }

    /// One step of SPEC §3 (the same order as the GPU); every `steps_per_submit`-th step is a
    /// sums step, as on the GPU (which also makes the last step of a submission one).
    pub fn step(&mut self) {
        self.step_with((self.steps + 1).is_multiple_of(self.steps_per_submit as u64));
    }

    /// One step; `sums`: the last step of a GPU submission (critical Δt, crush recovery).
    pub fn step_with(&mut self, sums_step: bool) {
        if self.rebuild {
            self.rebuild = false;
            let new = grid::build_lists(&self.particles, &self.walls, &self.params, &self.lists);
            self.lists = new;
            for (r, p) in self.refpos.iter_mut().zip(&self.particles) {
                *r = p.pos;
            }
            for (r, w) in self.wall_ref.iter_mut().zip(&self.walls) {
                *r = (w.point, w.radius);
            }
            self.rebuilds += 1;
        }
        let step = self.gpu_step.wrapping_add(self.steps as u32);
        if !self.bonds.is_empty() {
            let breaking = self.params.model_flags & MODEL_BOND_BREAKING != 0;
            for (k, mode, _) in bond::bond_forces(&mut self.bonds, &mut self.bond_out, &self.particles, breaking, self.dt_prev, step) {
                self.events.push((step, mode, k));
            }
        }
        let (forces, sums) = contact::contact_forces(
            &self.particles,
            &self.walls,
            &self.params,
            &mut self.lists,
            self.dt_prev,
            (&self.bond_refs, &self.bond_out),
        );
        self.forces = forces;
        self.wall_sums = sums;
        if self.params.model_flags & MODEL_CRUSHING != 0 {
            for i in bond::crush_update(&mut self.particles, &self.forces, &self.params, sums_step) {
                self.events.push((step, EVENT_CRUSH, i));
            }
        }
        let dt = self.dt;
        let fire = if self.params.minimise != 0 {
            integrate::fire_update(&self.particles, &self.forces, &self.params, &mut self.fire);
            Some(&self.fire)
        } else {
            None
        };
        let moved = integrate::integrate(&mut self.particles, &self.forces, &self.params, &self.refpos, dt, fire);
        self.dt_prev = dt;
        self.steps += 1;
        if sums_step {
            if let Some(next) = integrate::next_dt(&self.params, &self.forces) {
                self.dt = next;
            }
        }
        self.time += dt;
        let half = 0.5 * self.params.skin as f64;
        let mut wall_moved = false;
        for (w, r) in self.walls.iter_mut().zip(&self.wall_ref) {
            w.point += w.vel * dt;
            w.radius += w.radial_vel * dt;
            if (w.point - r.0).length() + (w.radius - r.1).abs() > half {
                wall_moved = true;
            }
        }
        self.rebuild = moved || wall_moved;
    }
}
