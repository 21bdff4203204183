//! Snapshots: everything needed to continue a simulation bitwise as if never interrupted (every
//! saved buffer of `BUFFERS`, the uniform block and the host state), and restoring from one. The
//! engine knows nothing of files: `state::State` wraps a snapshot with its header and writes it,
//! and hands it back through `SnapshotSource`.

use super::buffers::{wall_sums_bytes, Buf, Buffers, BUFFERS};
use super::layout::*;
use super::readback::Event;
use super::Simulation;
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::model::SimConfig;
use std::mem::size_of;

/// The host side of a simulation's state, as saved in state files.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct HostState {
    config: SimConfig,
    n: u32,
    n_walls: u32,
    nbr_capacity: u32,
    disp: (u32, u32),
    cell_disp: (u32, u32),
    steps: u64,
    gpu_step: u32,
    need_rebuild: bool,
    recovering: bool,
    last_interval: u64,
    overflows_recovered: u32,
    n_bonds: u32,
    bond_disp: (u32, u32),
    events_drained: u32,
}

fn u32s(bytes: &[u8]) -> Vec<u32> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// A simulation's state: its host side as JSON and named binary sections.
pub struct Snapshot {
    pub host: serde_json::Value,
    pub sections: Vec<(String, Vec<u8>)>,
}

/// Where a snapshot is read back from (a state file in memory, or a `Snapshot`).
pub trait SnapshotSource {
    /// The host side (`Snapshot::host`).
    fn host(&self) -> &serde_json::Value;
    /// A binary section by name.
    fn section(&self, name: &str) -> Result<&[u8]>;
}

impl SnapshotSource for Snapshot {
    fn host(&self) -> &serde_json::Value {
        &self.host
    }
    fn section(&self, name: &str) -> Result<&[u8]> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| d.as_slice())
            .ok_or_else(|| Error::corrupt("state file", format!("no section '{name}'")))
    }
}

impl Simulation {
    /// Everything needed to continue this simulation bitwise as if never interrupted: every
    /// GPU buffer (lists with their shear histories, bonds, logs, control block) and the host
    /// state (storage order, rebuild and submission-size state, drained events). Take it
    /// between `step` calls.
    pub fn snapshot(&self) -> Result<Snapshot> {
        let host = HostState {
            config: self.config.clone(),
            n: self.n,
            n_walls: self.n_walls,
            nbr_capacity: self.nbr_capacity,
            disp: self.disp,
            cell_disp: self.cell_disp,
            steps: self.steps,
            gpu_step: self.gpu_step,
            need_rebuild: self.need_rebuild,
            recovering: self.recovering,
            last_interval: self.last_interval,
            overflows_recovered: self.overflows_recovered,
            n_bonds: self.n_bonds,
            bond_disp: self.bond_disp,
            events_drained: self.events_drained,
        };
        let mut sections = vec![
            ("params".to_string(), bytemuck::bytes_of(&self.params).to_vec()),
            ("order".to_string(), bytemuck::cast_slice(&self.order).to_vec()),
            ("bond_user".to_string(), bytemuck::cast_slice(&self.bond_user).to_vec()),
            (
                "bond_pairs".to_string(),
                bytemuck::cast_slice(&self.bond_pairs.iter().flat_map(|p| [p.0, p.1]).collect::<Vec<u32>>()).to_vec(),
            ),
            (
                "event_log".to_string(),
                serde_json::to_vec(&self.events).map_err(|e| Error::corrupt("event log", e.to_string()))?,
            ),
        ];
        for spec in BUFFERS.iter().filter(|b| b.saved) {
            let buf = self.bufs.get(spec.buf);
            sections.push((spec.name.to_string(), self.gpu.read_bytes(buf, 0, buf.size())?));
        }
        canonical_cell_order(&mut sections);
        Ok(Snapshot {
            host: serde_json::to_value(&host).map_err(|e| Error::corrupt("simulation state", e.to_string()))?,
            sections,
        })
    }

    /// A simulation continued from a state file's contents (see `snapshot`).
    pub fn restore(gpu: Gpu, state: &impl SnapshotSource) -> Result<Simulation> {
        let bad = |m: String| Error::corrupt("state file", m);
        let host: HostState = serde_json::from_value(state.host().clone()).map_err(|e| bad(format!("unreadable simulation state: {e}")))?;
        let pb = state.section("params")?;
        if pb.len() != size_of::<GpuParams>() {
            return Err(bad(format!(
                "params are {} bytes, this build expects {}",
                pb.len(),
                size_of::<GpuParams>()
            )));
        }
        let params: GpuParams = bytemuck::pod_read_unaligned(pb);
        check_consistent(
            &host,
            &params,
            state,
            (
                gpu.limits.max_storage_buffer_binding_size,
                gpu.limits.max_compute_workgroups_per_dimension,
            ),
        )
        .map_err(bad)?;
        let order = u32s(state.section("order")?);
        if order.len() != host.n as usize {
            return Err(bad(format!("{} particles in the order map, {} in the state", order.len(), host.n)));
        }
        let mut user_to_gpu = vec![0u32; order.len()];
        for (k, &u) in order.iter().enumerate() {
            *user_to_gpu
                .get_mut(u as usize)
                .ok_or_else(|| bad(format!("order map entry {u} out of range")))? = k as u32;
        }
        let bond_user = u32s(state.section("bond_user")?);
        let mut seen = vec![false; bond_user.len()];
        for &u in &bond_user {
            match seen.get_mut(u as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(bad(format!("bond order entry {u} out of range or repeated"))),
            }
        }
        let bp = u32s(state.section("bond_pairs")?);
        if let Some(&p) = bp.iter().find(|&&p| p >= host.n) {
            return Err(bad(format!("a bond names particle {p} of {}", host.n)));
        }
        let bond_pairs: Vec<(u32, u32)> = bp.chunks(2).map(|c| (c[0], c[1])).collect();
        let events: Vec<Event> =
            serde_json::from_slice(state.section("event_log")?).map_err(|e| bad(format!("unreadable event log: {e}")))?;
        let cb = state.section("ctrl")?;
        if cb.len() < size_of::<GpuCtrl>() {
            return Err(bad("the control block is truncated".into()));
        }
        let next_dt = bytemuck::pod_read_unaligned::<GpuCtrl>(&cb[..size_of::<GpuCtrl>()]).dt as f64;
        if params.minimise != 0 && (state.section("wall_sums")?.len() as u64) < wall_sums_bytes(host.disp.0 * host.disp.1) {
            return Err(bad("it minimises (FIRE) but its wall-sum block has no room for FIRE's sums".into()));
        }
        let n = host.n as u64;
        let n_blocks = params.n_blocks_cells.max(params.n_blocks_nbr) as u64;
        let mut sizes = Vec::with_capacity(BUFFERS.len());
        for spec in &BUFFERS {
            sizes.push(match spec.buf {
                Buf::Params => 0,
                Buf::ScanBlocks => n_blocks * 4,
                _ => state.section(spec.name)?.len() as u64,
            });
        }
        let bufs = Buffers::new(&gpu, |b| sizes[b as usize])?;
        gpu.queue.write_buffer(bufs.get(Buf::Params), 0, bytemuck::bytes_of(&params));
        for spec in BUFFERS.iter().filter(|b| b.saved) {
            gpu.queue.write_buffer(bufs.get(spec.buf), 0, state.section(spec.name)?);
        }
        if bufs.get(Buf::Particles).size() < n * size_of::<GpuParticle>() as u64 {
            return Err(bad("the particle array is shorter than the particle count".into()));
        }
        let kernels = gpu.kernels()?;
        let groups = kernels.bind_groups(&gpu, &bufs);
        Ok(Simulation {
            gpu,
            kernels,
            bufs,
            groups,
            params,
            config: host.config,
            n: host.n,
            n_walls: host.n_walls,
            nbr_capacity: host.nbr_capacity,
            disp: host.disp,
            cell_disp: host.cell_disp,
            steps: host.steps,
            gpu_step: host.gpu_step,
            order,
            user_to_gpu,
            need_rebuild: host.need_rebuild,
            recovering: host.recovering,
            last_interval: host.last_interval,
            overflows_recovered: host.overflows_recovered,
            n_bonds: host.n_bonds,
            bond_disp: host.bond_disp,
            bond_user,
            bond_pairs,
            events_drained: host.events_drained,
            events,
            next_dt,
            critical_dt: bytemuck::pod_read_unaligned::<GpuCtrl>(&cb[..size_of::<GpuCtrl>()]).dt_crit as f64,
        })
    }
}

/// Every count of a snapshot against the others and every section's length against what the
/// counts need, before anything is allocated or indexed: a state file edited or damaged so that
/// it still parses is refused with what is wrong, never a panic or a device error.
fn check_consistent(
    host: &HostState,
    p: &GpuParams,
    state: &impl SnapshotSource,
    (limit, max_groups): (u64, u32),
) -> std::result::Result<(), String> {
    let n = host.n;
    if n == 0 || n as u64 > crate::engine::MAX_PARTICLES {
        return Err(format!("{n} particles (1 to {} allowed)", crate::engine::MAX_PARTICLES));
    }
    if host.n_walls as usize > MAX_WALLS {
        return Err(format!("{} walls (at most {MAX_WALLS})", host.n_walls));
    }
    let same = [
        ("particles", p.n_particles as u64, n as u64),
        ("walls", p.n_walls as u64, host.n_walls as u64),
        ("bonds", p.n_bonds as u64, host.n_bonds as u64),
        ("neighbour capacity", p.nbr_capacity as u64, host.nbr_capacity as u64),
    ];
    for (what, a, b) in same {
        if a != b {
            return Err(format!("its parameters say {a} {what}, its host state {b}"));
        }
    }
    let n_cells = p
        .grid_dims
        .iter()
        .try_fold(1u32, |a, &d| a.checked_mul(d))
        .filter(|&c| c > 0 && c == p.n_cells);
    let Some(n_cells) = n_cells else {
        return Err(format!("a grid of {:?} cells does not hold {} cells", p.grid_dims, p.n_cells));
    };
    // (without bonds the bond dispatch is never used, whatever it holds)
    let checks = [
        (host.disp, n.div_ceil(WG), "particle dispatch", true),
        (host.cell_disp, (n_cells + 1).div_ceil(WG), "cell dispatch", true),
        (host.bond_disp, host.n_bonds.div_ceil(WG), "bond dispatch", host.n_bonds > 0),
    ];
    for (got, groups, what, used) in checks {
        if used && !super::dispatch_fits(got, groups, max_groups) {
            return Err(format!(
                "{what} {got:?} does not cover {groups} workgroups within this adapter's {max_groups} per dimension"
            ));
        }
    }
    let disp = host.disp;
    if p.dispatch_x != disp.0 || p.n_blocks_cells != n_cells.div_ceil(SCAN_BLOCK) || p.n_blocks_nbr != n.div_ceil(SCAN_BLOCK) {
        return Err("its dispatch and scan sizes do not match its counts".into());
    }
    let (nb, nn, nc) = (host.n_bonds as u64, n as u64, n_cells as u64);
    let need = |name: &str| -> u64 {
        match name {
            "order" => 4 * nn,
            "bond_user" => 4 * nb,
            "bond_pairs" => 8 * nb,
            "particles" => nn * size_of::<GpuParticle>() as u64,
            "fm" => 32 * nn,
            "refpos" | "sorted" => 16 * nn,
            "ctrl" => size_of::<GpuCtrl>() as u64,
            "walls" => (MAX_WALLS * size_of::<GpuWall>()) as u64,
            "wall_sums" => 16 * MAX_WALLS as u64 * (1 + disp.0 as u64 * disp.1 as u64),
            "cell_of" => 4 * nn,
            "cell_start" => 4 * (nc + 1),
            "cell_cursor" => 4 * nc,
            "nbr_start" | "old_start" => 4 * (nn + 1),
            "nbr" | "old_nbr" => host.nbr_capacity as u64 * size_of::<NbrEntry>() as u64,
            "bonds" => nb * size_of::<GpuBond>() as u64,
            "bond_out" => nb * BOND_OUT_BYTES,
            "bond_refs" => 4 * (nn + 1 + 2 * nb),
            "events" => p.event_capacity as u64 * size_of::<GpuEvent>() as u64,
            _ => 0,
        }
    };
    // host arrays: exactly the counts; GPU buffers: at least (they were rounded up to 16 bytes)
    for name in ["order", "bond_user", "bond_pairs"] {
        let len = state.section(name).map_err(|e| e.to_string())?.len() as u64;
        if len != need(name) {
            return Err(format!("section '{name}' is {len} bytes, the counts need {}", need(name)));
        }
    }
    for spec in BUFFERS.iter().filter(|b| b.saved) {
        let len = state.section(spec.name).map_err(|e| e.to_string())?.len() as u64;
        if len < need(spec.name) || !len.is_multiple_of(16) {
            return Err(format!(
                "section '{}' is {len} bytes; a GPU buffer is a multiple of 16 bytes, and the counts need {}",
                spec.name,
                need(spec.name)
            ));
        }
        if len > limit {
            return Err(format!(
                "section '{}' is {len} bytes, over the adapter's {limit} per buffer",
                spec.name
            ));
        }
    }
    if p.event_capacity < host.events_drained {
        return Err(format!("{} events drained of a log of {}", host.events_drained, p.event_capacity));
    }
    Ok(())
}

/// Puts each cell's run of the cell-sorted positions in id order. The scatter places a cell's
/// particles in an order set by atomics; nothing read from the buffer depends on that order
/// (neighbour lists are sorted by id, porosity sums are integers), so the canonical order is as
/// good a state to continue from and makes two bitwise-equal runs write bitwise-equal files.
pub fn canonical_cell_order(sections: &mut [(String, Vec<u8>)]) {
    let find = |sections: &[(String, Vec<u8>)], name: &str| sections.iter().position(|(n, _)| n == name);
    let (Some(cs), Some(so)) = (find(sections, "cell_start"), find(sections, "sorted")) else {
        return;
    };
    let start: Vec<u32> = u32s(&sections[cs].1);
    let sorted = &mut sections[so].1;
    let entries = sorted.len() / 16;
    for w in start.windows(2) {
        let (a, b) = (w[0] as usize, w[1] as usize);
        if a >= b || b > entries {
            continue;
        }
        let mut run: Vec<[u8; 16]> = sorted[16 * a..16 * b].chunks_exact(16).map(|c| c.try_into().unwrap()).collect();
        run.sort_by_key(|e| u32::from_le_bytes([e[12], e[13], e[14], e[15]]));
        for (k, e) in run.iter().enumerate() {
            sorted[16 * (a + k)..16 * (a + k + 1)].copy_from_slice(e);
        }
    }
}
