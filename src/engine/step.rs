//! Recording and submitting steps: the rebuild and the step of SPEC §3 as labelled dispatches
//! in the cycle's order, the control-block readback after each submission, the recovery from a
//! list overflow, and a per-stage profile.

use super::buffers::{storage_buffer, Buf};
use super::kernels::{Encoder, Kernel};
use super::layout::*;
use super::Simulation;
use crate::error::{Error, Result};
use crate::gpu_offset;
use std::mem::size_of;

/// Stages of a neighbour rebuild, in order.
pub const REBUILD_STAGES: [&str; 9] = [
    "copy_old",
    "cell_clear",
    "cell_count",
    "scan_cells",
    "cell_scatter",
    "nbr_count",
    "scan_nbr",
    "nbr_fill",
    "finish",
];

impl Simulation {
    /// Records a neighbour rebuild (SPEC §3.1).
    fn encode_rebuild(&self, enc: &mut Encoder, keep_old: bool) {
        self.encode_rebuild_stages(enc, keep_old, usize::MAX);
    }

    /// The rebuild's first `stages` stages (all of them for usize::MAX); see `REBUILD_STAGES`.
    fn encode_rebuild_stages(&self, enc: &mut Encoder, keep_old: bool, stages: usize) {
        let (px, py) = self.disp;
        let (nbc, nbn) = (self.params.n_blocks_cells, self.params.n_blocks_nbr);
        let seq: [(Kernel, u32, u32, usize); 13] = [
            (Kernel::CopyOld, px, py, 0),
            (Kernel::CellClear, self.cell_disp.0, self.cell_disp.1, 1),
            (Kernel::CellCount, px, py, 2),
            (Kernel::ScanCellsBlockSums, nbc, 1, 3),
            (Kernel::ScanCellsBlockOffsets, 1, 1, 3),
            (Kernel::ScanCellsApply, nbc, 1, 3),
            (Kernel::CellScatter, px, py, 4),
            (Kernel::NbrCount, px, py, 5),
            (Kernel::ScanNbrBlockSums, nbn, 1, 6),
            (Kernel::ScanNbrBlockOffsets, 1, 1, 6),
            (Kernel::ScanNbrApply, nbn, 1, 6),
            (Kernel::NbrFill, px, py, 7),
            (Kernel::RebuildFinish, 1, 1, 8),
        ];
        for (kernel, x, y, stage) in seq {
            if stage >= stages || (stage == 0 && keep_old) {
                continue;
            }
            enc.dispatch(kernel, x, y);
        }
    }

    /// Records one step (SPEC §3 items 2-8; the rebuild is recorded apart), in the cycle's order.
    fn encode_step(&self, enc: &mut Encoder, sums: bool) {
        let (px, py) = self.disp;
        if self.n_bonds > 0 {
            enc.dispatch(Kernel::BondForces, self.bond_disp.0, self.bond_disp.1);
        }
        enc.dispatch(if sums { Kernel::ContactSums } else { Kernel::ContactForces }, px, py);
        if self.params.model_flags & MODEL_CRUSHING != 0 {
            enc.dispatch(if sums { Kernel::CrushSums } else { Kernel::CrushUpdate }, px, py);
        }
        if self.params.minimise != 0 {
            enc.dispatch(Kernel::FirePower, px, py);
            enc.dispatch(Kernel::FireCtrl, 1, 1);
        }
        enc.dispatch(Kernel::Integrate, px, py);
        enc.dispatch(Kernel::StepEnd, 1, 1);
    }

    /// A compute pass over this simulation's kernels and bind groups.
    fn encoder<'a, 'p>(&'a self, pass: &'a mut wgpu::ComputePass<'p>) -> Encoder<'a, 'p> {
        Encoder {
            pass,
            kernels: &self.kernels,
            groups: &self.groups,
        }
    }

    /// Advances `steps` steps, up to `steps_per_submit` per GPU submission.
    pub fn step(&mut self, steps: u64) -> Result<()> {
        let mut remaining = steps;
        while remaining > 0 {
            let spb = self.config.steps_per_submit.max(1) as u64;
            // after a rebuild halt, size the submission to the observed rebuild interval
            let k = remaining.min(spb).min(self.last_interval.saturating_add(8).max(8));
            let before = self.gpu_step;
            let mut enc = self
                .gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("steps"),
                    timestamp_writes: None,
                });
                let mut enc = self.encoder(&mut pass);
                if self.need_rebuild {
                    self.encode_rebuild(&mut enc, self.recovering);
                }
                // sums steps (critical Δt, crush recovery, wall sums): every steps_per_submit-th
                // step of the run, and the submission's last step for the wall sums the host
                // reads. A rebuild halt that cuts a submission short skips only its last step:
                // the next submission plans from the step actually reached, so the fixed
                // cadence holds whatever the rebuilds do.
                for s in 0..k {
                    let sums = s + 1 == k || (self.steps + s + 1).is_multiple_of(spb);
                    self.encode_step(&mut enc, sums);
                }
                enc.dispatch(Kernel::WallReduce, 1, 1);
            }
            self.gpu.queue.submit([enc.finish()]);
            let c = self.ctrl()?;
            self.next_dt = c.dt as f64;
            self.critical_dt = c.dt_crit as f64;
            self.drain_events(c.n_events)?;
            let done = c.step.wrapping_sub(before) as u64;
            self.gpu_step = c.step;
            self.steps += done;
            remaining -= done.min(remaining);
            self.need_rebuild = false;
            self.recovering = false;
            match c.halt {
                // a submission that ran through: let the next ones grow back towards steps_per_submit
                0 => self.last_interval = self.last_interval.saturating_mul(2),
                h if h & HALT_FAULT != 0 => return Err(self.fault(&c)?),
                HALT_OVERFLOW => {
                    self.grow_lists(c.overflow)?;
                    self.need_rebuild = true;
                    self.recovering = true;
                    self.clear_halt();
                }
                _ => {
                    self.need_rebuild = true;
                    self.last_interval = done;
                    self.clear_halt();
                }
            }
        }
        Ok(())
    }

    /// The run guard's report of a fault the GPU flagged (`GpuCtrl::fault`).
    fn fault(&self, c: &GpuCtrl) -> Result<Error> {
        let k = c.fault as usize;
        let p = self
            .gpu
            .read_pod::<GpuParticle>(self.bufs.get(Buf::Particles), (k * size_of::<GpuParticle>()) as u64, 1)?[0];
        let what = match c.fault_kind {
            FAULT_NON_FINITE => "has a non-finite velocity or spin".to_string(),
            FAULT_OUT_OF_RANGE => format!("left the ±{FAULT_POSITION} m that positions are held in"),
            _ => format!("moved more than its radius ({:.3e} m) in one step", p.radius),
        };
        Ok(Error::Blowup {
            step: self.steps,
            particle: self.order[k] as usize,
            what,
            position: from_fixed3(p.pos_hi, p.pos_lo).to_array(),
            velocity: p.vel.map(|v| v as f64),
        })
    }

    fn clear_halt(&self) {
        let ctrl = self.bufs.get(Buf::Ctrl);
        self.gpu
            .queue
            .write_buffer(ctrl, gpu_offset!(GpuCtrl, overflow), bytemuck::bytes_of(&0u32));
        self.gpu
            .queue
            .write_buffer(ctrl, gpu_offset!(GpuCtrl, halt), bytemuck::bytes_of(&0u32));
    }

    /// After an overflow: larger neighbour lists, keeping the saved old lists, then the
    /// interrupted rebuild runs again from the same state.
    fn grow_lists(&mut self, needed: u32) -> Result<()> {
        let needed = if needed == u32::MAX {
            self.nbr_capacity as u64 * 2
        } else {
            needed as u64
        };
        let new_cap = (needed + needed / 8 + 1024).min(u32::MAX as u64 / 2) as u32;
        let bytes = new_cap as u64 * size_of::<NbrEntry>() as u64;
        let nbr = storage_buffer(&self.gpu, Buf::Nbr.spec().label, bytes)?;
        let old = storage_buffer(&self.gpu, Buf::OldNbr.spec().label, bytes)?;
        let dev = &self.gpu.device;
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("grow lists") });
        let saved = self.bufs.get(Buf::OldNbr);
        enc.copy_buffer_to_buffer(saved, 0, &old, 0, saved.size());
        self.gpu.queue.submit([enc.finish()]);
        self.bufs.replace(Buf::Nbr, nbr);
        self.bufs.replace(Buf::OldNbr, old);
        self.nbr_capacity = new_cap;
        self.params.nbr_capacity = new_cap;
        self.write_params();
        self.rebind();
        self.overflows_recovered += 1;
        Ok(())
    }

    /// Wall-clock seconds per dispatch of each stage, measured by dispatching it `reps` times in
    /// one submission. The rebuild's stages are timed as differences of growing prefixes.
    /// The state changes: profile at the end of a run, not in the middle of one.
    pub fn profile(&mut self, reps: u32) -> Result<Vec<(String, f64)>> {
        let time = |sim: &Simulation, f: &dyn Fn(&mut Encoder)| -> Result<f64> {
            let mut enc = sim
                .gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("profile"),
                    timestamp_writes: None,
                });
                let mut e = sim.encoder(&mut pass);
                for _ in 0..reps {
                    f(&mut e);
                }
            }
            let t = std::time::Instant::now();
            sim.gpu.queue.submit([enc.finish()]);
            sim.ctrl()?;
            Ok(t.elapsed().as_secs_f64() / reps as f64)
        };
        let mut out = Vec::new();
        let d = self.disp;
        let mut stages = vec![
            ("contact_forces", Kernel::ContactForces, d),
            ("contact_sums", Kernel::ContactSums, d),
            ("integrate", Kernel::Integrate, d),
        ];
        if self.n_bonds > 0 {
            stages.push(("bond_forces", Kernel::BondForces, self.bond_disp));
        }
        if self.params.model_flags & MODEL_CRUSHING != 0 {
            stages.push(("crush_update", Kernel::CrushUpdate, d));
            stages.push(("crush_sums", Kernel::CrushSums, d));
        }
        for (name, kernel, dd) in stages {
            out.push((name.to_string(), time(self, &|e| e.dispatch(kernel, dd.0, dd.1))?));
        }
        let mut prev = 0.0;
        for (k, name) in REBUILD_STAGES.iter().enumerate() {
            let t = time(self, &|e| self.encode_rebuild_stages(e, true, k + 1))?;
            out.push((format!("rebuild:{name}"), t - prev));
            prev = t;
        }
        self.need_rebuild = true;
        Ok(out)
    }

    /// Asks for a neighbour rebuild before the next step.
    pub fn force_rebuild(&mut self) {
        self.need_rebuild = true;
    }
}
