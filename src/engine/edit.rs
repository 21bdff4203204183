//! Host changes to a simulation between steps: wall and group motion, radii (generation),
//! friction, removed particles, the FIRE minimiser.

use super::buffers::{wall_sums_bytes, Buf};
use super::layout::*;
use super::Simulation;
use crate::error::{Error, Result};
use crate::gpu_offset;
use crate::model::sphere_mass_inertia;
use glam::DVec3;
use std::mem::size_of;

impl Simulation {
    fn check_wall(&self, w: usize) -> Result<()> {
        if w >= self.n_walls as usize {
            return Err(Error::Usage(format!("wall {w} does not exist ({} walls)", self.n_walls)));
        }
        Ok(())
    }

    /// Writes `bytes` at `field` (a byte offset in `GpuWall`) of wall `w`.
    fn write_wall(&self, w: usize, field: u64, bytes: &[u8]) -> Result<()> {
        self.check_wall(w)?;
        let off = (w * size_of::<GpuWall>()) as u64 + field;
        self.gpu.queue.write_buffer(self.bufs.get(Buf::Walls), off, bytes);
        Ok(())
    }

    /// Sets a wall's translation velocity (applies from the next step).
    pub fn set_wall_velocity(&mut self, w: usize, v: DVec3) -> Result<()> {
        self.write_wall(
            w,
            gpu_offset!(GpuWall, vel),
            bytemuck::cast_slice(&[v.x as f32, v.y as f32, v.z as f32]),
        )
    }

    /// Takes a wall out of (or back into) every contact from the next step: a UCS has no
    /// lateral wall. Its contacts end at the rebuild this asks for.
    pub fn set_wall_enabled(&mut self, w: usize, on: bool) -> Result<()> {
        self.write_wall(w, gpu_offset!(GpuWall, enabled), bytemuck::cast_slice(&[on as u32]))?;
        self.need_rebuild = true;
        Ok(())
    }

    /// Puts wall `w` where `init` says, at rest (its shape, stiffness and friction too), and in
    /// or out of every contact from the next step, which rebuilds the lists: a cylinder cut from
    /// a block gets its cylinder wall and platens where its box walls were (generation). The
    /// wall's contacts so far end at that rebuild.
    pub fn replace_wall(&mut self, w: usize, init: &crate::model::WallInit, enabled: bool) -> Result<()> {
        self.check_wall(w)?;
        let mut g = super::gpu_wall(init);
        g.enabled = enabled as u32;
        let off = (w * size_of::<GpuWall>()) as u64;
        self.gpu.queue.write_buffer(self.bufs.get(Buf::Walls), off, bytemuck::bytes_of(&g));
        self.need_rebuild = true;
        Ok(())
    }

    /// Sets every particle's crushing strength [Pa] (1e30: crushing off, as for an elastic
    /// wellbore; a particle crushed already stays crushed).
    pub fn set_crush_strengths(&mut self, strength: f64) -> Result<()> {
        if !(strength > 0.0 && strength <= 1e30) {
            return Err(Error::Usage(format!("crushing strength must be in (0, 1e30] Pa (got {strength})")));
        }
        let mut raw = self.raw_particles()?;
        for p in raw.iter_mut() {
            p.crush_strength = strength as f32;
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Particles), 0, bytemuck::cast_slice(&raw));
        Ok(())
    }

    /// Sets a cylinder wall's radial velocity (applies from the next step).
    pub fn set_wall_radial_velocity(&mut self, w: usize, v: f64) -> Result<()> {
        self.write_wall(w, gpu_offset!(GpuWall, radial_vel), bytemuck::cast_slice(&[v as f32]))
    }

    /// Sets the prescribed velocity of a driven group.
    pub fn set_group_velocity(&mut self, g: usize, v: DVec3) -> Result<()> {
        self.set_group_motion(
            g,
            v,
            DVec3::from_array(
                self.params
                    .group_spin
                    .get(g)
                    .map_or([0.0; 3], |w| [w[0], w[1], w[2]])
                    .map(|x| x as f64),
            ),
        )
    }

    /// Sets the prescribed velocity and angular velocity of a driven group.
    pub fn set_group_motion(&mut self, g: usize, v: DVec3, w: DVec3) -> Result<()> {
        if g >= MAX_GROUPS {
            return Err(Error::Usage(format!("group {g} out of range (at most {MAX_GROUPS})")));
        }
        self.params.group_velocity[g] = [v.x as f32, v.y as f32, v.z as f32, 1.0];
        self.params.group_spin[g] = [w.x as f32, w.y as f32, w.z as f32, 1.0];
        self.write_params();
        Ok(())
    }

    /// Sets every particle's radius (the caller's order), with mass and moment of inertia from
    /// the material's density: radius expansion during specimen generation. Radii may not exceed
    /// the largest radius the simulation was created with (its grid is sized for that).
    /// With `stop`, every velocity and spin is zeroed as well (quasi-static growth).
    pub fn set_radii(&mut self, radii: &[f64], stop: bool) -> Result<()> {
        if radii.len() != self.n as usize {
            return Err(Error::Usage(format!("{} radii given for {} particles", radii.len(), self.n)));
        }
        let cap = self.params.max_radius as f64 * (1.0 + 1e-6);
        if let Some(r) = radii.iter().find(|r| !(**r > 0.0 && **r <= cap)) {
            return Err(Error::Usage(format!(
                "radius {r} out of range: radii must be > 0 and at most the creation maximum {cap}"
            )));
        }
        let mut raw = self.raw_particles()?;
        for (k, p) in raw.iter_mut().enumerate() {
            let r = radii[self.order[k] as usize];
            let (m, i) = sphere_mass_inertia(r, self.config.material.density);
            p.radius = r as f32;
            p.mass = m as f32;
            p.inertia = i as f32;
            if stop {
                p.vel = [0.0; 3];
                p.spin = [0.0; 3];
            }
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Particles), 0, bytemuck::cast_slice(&raw));
        self.need_rebuild = true;
        Ok(())
    }

    /// Steps recorded per GPU submission from now on.
    pub fn set_steps_per_submit(&mut self, n: u32) {
        self.config.steps_per_submit = n.max(1);
    }

    /// FIRE minimisation (`shaders/fire.wgsl`; Bitzek et al. 2006) instead of local damping, from
    /// the next step on: the free particles move undamped, their velocities are mixed towards the
    /// force, and every one stops (half a step back) the moment the total power F·v turns
    /// negative. Meant for relaxing a packing to its energy minimum (specimen generation), not
    /// for dynamics. Switching it on starts the FIRE state afresh.
    pub fn set_minimiser(&mut self, on: bool) -> Result<()> {
        if on && self.bufs.get(Buf::WallSums).size() < wall_sums_bytes(self.disp.0 * self.disp.1) {
            return Err(Error::Usage(
                "this simulation was restored from a state file older than the FIRE minimiser; it cannot minimise".into(),
            ));
        }
        self.params.minimise = on as u32;
        self.write_params();
        // fire_alpha = α_start, fire_count = 0, fire_mix = 0 (consecutive fields of GpuCtrl)
        let fresh = [FIRE_ALPHA0 as f32, 0.0, 0.0];
        self.gpu.queue.write_buffer(
            self.bufs.get(Buf::Ctrl),
            gpu_offset!(GpuCtrl, fire_alpha),
            bytemuck::cast_slice(&fresh),
        );
        Ok(())
    }

    /// The crushing recovery's n_min and local-porosity sphere radius (in diameters) from the
    /// next step on (SPEC §6; a programme's material edit).
    pub fn set_crushing_recovery(&mut self, porosity_min: f64, porosity_radius: f64) -> Result<()> {
        if !(0.0..=0.99).contains(&porosity_min) || !(0.5..=10.0).contains(&porosity_radius) {
            return Err(Error::Usage(format!(
                "crushing recovery: porosity_min must be in [0, 0.99] and porosity_radius in [0.5, 10] (got {porosity_min}, {porosity_radius})"
            )));
        }
        let Some(c) = self.config.material.crushing.as_mut() else {
            return Err(Error::Usage("crushing recovery: the material has no crushing".into()));
        };
        c.porosity_min = porosity_min;
        c.porosity_radius = porosity_radius;
        self.params.crush_n_min = porosity_min as f32;
        self.params.crush_radius = porosity_radius as f32;
        self.write_params();
        Ok(())
    }

    /// The contact modulus E_c from the next step on (a programme's material edit: the same
    /// specimen tested with stiffer or softer grains; the critical time step follows at its
    /// next refresh, walls keep their stiffness).
    pub fn set_contact_modulus(&mut self, e: f64) -> Result<()> {
        if !(e > 0.0 && e <= 1e13) {
            return Err(Error::Usage(format!("contact modulus must be in (0, 1e13] Pa (got {e})")));
        }
        self.params.contact_modulus = e as f32;
        self.config.material.contact.set_modulus(e);
        self.write_params();
        Ok(())
    }

    /// k_n/k_s of every contact from the next step on (calibration of ν: the same specimen with
    /// softer or stiffer shear springs).
    pub fn set_contact_stiffness_ratio(&mut self, r: f64) -> Result<()> {
        if !(r > 0.0 && r <= 1e6) {
            return Err(Error::Usage(format!("a contact stiffness ratio must be in (0, 1e6] (got {r})")));
        }
        self.params.stiffness_ratio = r as f32;
        self.config.material.contact.set_stiffness_ratio(r);
        self.write_params();
        Ok(())
    }

    /// Ball-ball friction μ from the next step on (generation runs frictionless, then sets it).
    pub fn set_friction(&mut self, mu: f64) -> Result<()> {
        if !(mu >= 0.0 && mu.is_finite()) {
            return Err(Error::Usage(format!("friction must be finite and >= 0 (got {mu})")));
        }
        self.params.friction = mu as f32;
        self.config.material.contact.set_friction(mu);
        self.write_params();
        Ok(())
    }

    /// Density scaling (SPEC §7): every particle's mass and moment of inertia times `factor`
    /// (≥ 1), so that the critical time step grows by √factor at its next refresh. For
    /// quasi-static runs only: inertia grows with it, which the run's kinetic-to-strain energy
    /// check sees.
    pub fn scale_masses(&mut self, factor: f64) -> Result<()> {
        if !(1.0..=1e12).contains(&factor) {
            return Err(Error::Usage(format!("a mass scale must be in [1, 1e12] (got {factor})")));
        }
        let mut raw = self.raw_particles()?;
        for p in raw.iter_mut() {
            p.mass = (p.mass as f64 * factor) as f32;
            p.inertia = (p.inertia as f64 * factor) as f32;
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Particles), 0, bytemuck::cast_slice(&raw));
        Ok(())
    }

    /// Sets the stiffness factor of particles (the caller's indices) from the next step on: their
    /// contact springs scale with it (SPEC §6's crushed grains use 0.5; a drilling ramp takes the
    /// grains of the hole down to 0). A factor must be in [0, 1].
    pub fn set_stiffness_factors(&mut self, ids: &[u32], factor: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&factor) {
            return Err(Error::Usage(format!("a stiffness factor must be in [0, 1] (got {factor})")));
        }
        let mut raw = self.raw_particles()?;
        for &u in ids {
            let k = self.checked_storage_index(u)?;
            raw[k].stiffness_factor = factor as f32;
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Particles), 0, bytemuck::cast_slice(&raw));
        Ok(())
    }

    /// Takes particles (the caller's indices) out of the simulation: they stop moving and
    /// interacting from the next step on.
    pub fn remove_particles(&mut self, ids: &[u32]) -> Result<()> {
        if ids.is_empty() {
            return Ok(());
        }
        let mut raw = self.raw_particles()?;
        for &u in ids {
            let k = self.checked_storage_index(u)?;
            let p = &mut raw[k];
            p.flags |= FLAG_REMOVED;
            p.vel = [0.0; 3];
            p.spin = [0.0; 3];
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Particles), 0, bytemuck::cast_slice(&raw));
        // their bonds go with them (state BOND_REMOVED, no event)
        if self.n_bonds > 0 {
            let mut bonds = self.raw_bonds()?;
            let zero = [0u8; BOND_OUT_BYTES as usize];
            for (k, b) in bonds.iter_mut().enumerate() {
                let gone = raw[b.a as usize].flags & FLAG_REMOVED != 0 || raw[b.b as usize].flags & FLAG_REMOVED != 0;
                if gone && b.state == BOND_INTACT {
                    b.state = BOND_REMOVED;
                    self.gpu
                        .queue
                        .write_buffer(self.bufs.get(Buf::BondOut), BOND_OUT_BYTES * k as u64, &zero);
                }
            }
            self.gpu
                .queue
                .write_buffer(self.bufs.get(Buf::Bonds), 0, bytemuck::cast_slice(&bonds));
        }
        self.need_rebuild = true;
        Ok(())
    }
}
