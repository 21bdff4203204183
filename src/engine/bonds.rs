//! Parallel bonds (SPEC §5) installed between particles: their stiffnesses and strengths from
//! the material's bond model, their storage order, and the per-particle references that the
//! contact kernel gathers their action by.

use super::buffers::{storage_buffer, Buf};
use super::layout::*;
use super::{dispatch_2d, Simulation};
use crate::error::{Error, Result};
use crate::model::BondInit;
use std::mem::size_of;

impl Simulation {
    /// Installs parallel bonds (SPEC §5) between pairs of particles (the caller's indices) at
    /// their current positions, with the material's stiffnesses and strengths. The bond's rest
    /// length is the current centre distance, so it starts free of force. Bonds are installed
    /// once per simulation; afterwards they only break.
    pub fn install_bonds(&mut self, bonds: &[BondInit]) -> Result<()> {
        if self.n_bonds > 0 {
            return Err(Error::Usage("bonds are already installed in this simulation".into()));
        }
        if bonds.is_empty() {
            return Ok(());
        }
        let model = self.config.material.bond.unwrap_or_default();
        if !(model.modulus > 0.0) || !(model.normal_strength > 0.0) || !(model.shear_strength > 0.0) || !(model.stiffness_ratio > 0.0) {
            return Err(Error::Usage(
                "bonds need material.bond with modulus, stiffness_ratio, normal_strength and shear_strength > 0".into(),
            ));
        }
        let raw = self.raw_particles()?;
        let mut list: Vec<(u32, u32, usize, GpuBond)> = Vec::with_capacity(bonds.len());
        for (k, b) in bonds.iter().enumerate() {
            if b.i as usize >= self.n as usize || b.j as usize >= self.n as usize || b.i == b.j {
                return Err(Error::Usage(format!(
                    "bond {k}: particles ({}, {}) must be two different indices below {}",
                    b.i, b.j, self.n
                )));
            }
            if !(b.alpha > 0.0) || !b.alpha.is_finite() {
                return Err(Error::Usage(format!("bond {k}: radius multiplier must be > 0 (got {})", b.alpha)));
            }
            let (mut a, mut c) = (self.user_to_gpu[b.i as usize], self.user_to_gpu[b.j as usize]);
            if a > c {
                std::mem::swap(&mut a, &mut c);
            }
            let (pa, pb) = (&raw[a as usize], &raw[c as usize]);
            let d = (from_fixed3(pb.pos_hi, pb.pos_lo) - from_fixed3(pa.pos_hi, pa.pos_lo)).length();
            let (rest_hi, rest_lo) = to_fixed(d);
            let (ra, rb) = (pa.radius as f64, pb.radius as f64);
            let kn = model.normal_stiffness(ra, rb);
            list.push((
                a,
                c,
                k,
                GpuBond {
                    a,
                    b: c,
                    radius: (b.alpha * ra.min(rb)) as f32,
                    rest_hi,
                    rest_lo,
                    kn: kn as f32,
                    ks: model.shear_stiffness(kn) as f32,
                    sn: model.normal_strength as f32,
                    ss: model.shear_strength as f32,
                    ..Default::default()
                },
            ));
        }
        // storage order of the bonds follows their first particle: neighbouring bonds read
        // neighbouring particles
        list.sort_by_key(|e| (e.0, e.1, e.2));
        for w in list.windows(2) {
            if (w[0].0, w[0].1) == (w[1].0, w[1].1) {
                return Err(Error::Usage(format!(
                    "particles {} and {} are bonded twice",
                    self.order[w[0].0 as usize], self.order[w[0].1 as usize]
                )));
            }
        }
        let nb = list.len();
        let n = self.n as usize;
        let mut count = vec![0u32; n + 1];
        for e in &list {
            count[e.0 as usize] += 1;
            count[e.1 as usize] += 1;
        }
        let mut refs = vec![0u32; n + 1 + 2 * nb];
        let mut acc = 0;
        for i in 0..n {
            refs[i] = acc;
            acc += count[i];
        }
        refs[n] = acc;
        let mut fill: Vec<u32> = refs[..n].to_vec();
        for (k, e) in list.iter().enumerate() {
            refs[n + 1 + fill[e.0 as usize] as usize] = k as u32;
            fill[e.0 as usize] += 1;
            refs[n + 1 + fill[e.1 as usize] as usize] = k as u32 | B_END_BIT;
            fill[e.1 as usize] += 1;
        }
        let gb: Vec<GpuBond> = list.iter().map(|e| e.3).collect();
        let capacity = self.params.event_capacity + nb as u32;
        let bonds = storage_buffer(&self.gpu, "bonds", (nb * size_of::<GpuBond>()) as u64)?;
        let bond_out = storage_buffer(&self.gpu, "bond forces", nb as u64 * BOND_OUT_BYTES)?;
        let bond_refs = storage_buffer(&self.gpu, "bond references", (refs.len() * 4) as u64)?;
        let events = storage_buffer(&self.gpu, "event log", capacity as u64 * size_of::<GpuEvent>() as u64)?;
        let q = &self.gpu.queue;
        q.write_buffer(&bonds, 0, bytemuck::cast_slice(&gb));
        q.write_buffer(&bond_refs, 0, bytemuck::cast_slice(&refs));
        let mut enc = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("bonds") });
        enc.copy_buffer_to_buffer(self.bufs.get(Buf::Events), 0, &events, 0, self.bufs.get(Buf::Events).size());
        q.submit([enc.finish()]);
        self.bufs.replace(Buf::Bonds, bonds);
        self.bufs.replace(Buf::BondOut, bond_out);
        self.bufs.replace(Buf::BondRefs, bond_refs);
        self.bufs.replace(Buf::Events, events);
        self.n_bonds = nb as u32;
        self.bond_disp = dispatch_2d((nb as u32).div_ceil(WG), self.gpu.limits.max_compute_workgroups_per_dimension);
        self.bond_user = list.iter().map(|e| e.2 as u32).collect();
        self.bond_pairs = list.iter().map(|e| (self.order[e.0 as usize], self.order[e.1 as usize])).collect();
        self.params.n_bonds = nb as u32;
        self.params.event_capacity = capacity;
        self.write_params();
        self.rebind();
        Ok(())
    }

    /// Scales the stiffness k̄n, k̄s of the bonds that hold any of `particles` (the caller's
    /// indices) to `factor` times their value in `base` (a `raw_bonds()` read before the first
    /// scaling): a drilling ramp's bonds, taken down with their grains.
    pub fn scale_bond_stiffness(&mut self, particles: &[u32], base: &[GpuBond], factor: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&factor) {
            return Err(Error::Usage(format!("a bond stiffness factor must be in [0, 1] (got {factor})")));
        }
        if self.n_bonds == 0 {
            return Ok(());
        }
        let mut mark = vec![false; self.n as usize];
        for &u in particles {
            let k = self.checked_storage_index(u)?;
            mark[k] = true;
        }
        let mut raw = self.raw_bonds()?;
        if base.len() != raw.len() {
            return Err(Error::Usage(format!("{} base bonds for {} bonds", base.len(), raw.len())));
        }
        for (b, b0) in raw.iter_mut().zip(base) {
            if mark[b.a as usize] || mark[b.b as usize] {
                b.kn = (b0.kn as f64 * factor) as f32;
                b.ks = (b0.ks as f64 * factor) as f32;
            }
        }
        self.gpu
            .queue
            .write_buffer(self.bufs.get(Buf::Bonds), 0, bytemuck::cast_slice(&raw));
        Ok(())
    }

    /// Sets the strengths S̄n, S̄s [Pa] of every bond (calibration, tests). Takes effect from the
    /// next step; broken bonds stay broken.
    pub fn set_bond_strengths(&mut self, normal: f64, shear: f64) -> Result<()> {
        if let Some(b) = self.config.material.bond.as_mut() {
            b.normal_strength = normal;
            b.shear_strength = shear;
        }
        let mut raw = self.raw_bonds()?;
        for b in raw.iter_mut() {
            b.sn = normal as f32;
            b.ss = shear as f32;
        }
        if !raw.is_empty() {
            self.gpu
                .queue
                .write_buffer(self.bufs.get(Buf::Bonds), 0, bytemuck::cast_slice(&raw));
        }
        Ok(())
    }

    /// Sets the bonds' modulus Ē_pb [Pa] and k̄n/k̄s (either or both) on every bond from the next
    /// step on: k̄n scales with the modulus (k̄n = Ē/(R_A + R_B)), k̄s = k̄n over the ratio.
    /// Forces already carried stay; they change with the next displacement increment.
    pub fn set_bond_stiffness(&mut self, modulus: Option<f64>, ratio: Option<f64>) -> Result<()> {
        let mut model = self
            .config
            .material
            .bond
            .ok_or_else(|| Error::Usage("the material has no parallel bonds to change the stiffness of".into()))?;
        let e = modulus.unwrap_or(model.modulus);
        let r = ratio.unwrap_or(model.stiffness_ratio);
        if !(e > 0.0 && e <= 1e13) || !(r > 0.0 && r <= 1e6) {
            return Err(Error::Usage(format!(
                "a bond modulus must be in (0, 1e13] Pa and a bond stiffness ratio in (0, 1e6] (got {e}, {r})"
            )));
        }
        let scale = e / model.modulus;
        let mut raw = self.raw_bonds()?;
        for b in raw.iter_mut() {
            let kn = b.kn as f64 * scale;
            b.kn = kn as f32;
            b.ks = (kn / r) as f32;
        }
        if !raw.is_empty() {
            self.gpu
                .queue
                .write_buffer(self.bufs.get(Buf::Bonds), 0, bytemuck::cast_slice(&raw));
        }
        model.modulus = e;
        model.stiffness_ratio = r;
        self.config.material.bond = Some(model);
        Ok(())
    }

    /// Takes every bond out, intact or broken, and installs `bonds` in their place with the
    /// material's bond model, `fraction` and `alpha` recorded as its λ and α range (a
    /// calibration's new bond network on the same packing). The new bonds start free of force.
    pub fn replace_bonds(&mut self, bonds: &[BondInit], fraction: f64, alpha: [f64; 2]) -> Result<()> {
        let mut model = self
            .config
            .material
            .bond
            .ok_or_else(|| Error::Usage("the material has no parallel bonds to reinstall".into()))?;
        model.bonded_fraction = fraction;
        model.radius_multiplier = alpha;
        self.config.material.bond = Some(model);
        self.n_bonds = 0;
        self.params.n_bonds = 0;
        if bonds.is_empty() {
            return Err(Error::Usage(format!(
                "a bonded fraction of {fraction} leaves no bond to install (the kernels keep the old network's references)"
            )));
        }
        self.install_bonds(bonds)
    }

    /// Number of installed bonds (intact or broken).
    pub fn n_bonds(&self) -> usize {
        self.n_bonds as usize
    }
}
