//! The throughput benchmark: a dense random packing (radii U(0.4, 1.3) mm, ρ 2650 kg/m³,
//! E_c 7 GPa, μ 0.5) compressed between six walls moving inward at a strain rate of 20/s, with
//! the time step of the LIGGGHTS peer run (1.2326e-7 s), so that the two can be compared on the
//! same packing (`--packing ../shared/peers/pack_L82mm.csv`).

use crate::engine::layout::WALL_BIT;
use crate::error::Result;
use crate::gpu::Gpu;
use crate::model::*;
use crate::Simulation;
use glam::DVec3;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct BenchOptions {
    pub particles: usize,
    pub steps: u64,
    pub packing: Option<PathBuf>,
    pub adapter: Option<String>,
    pub seed: u64,
    pub steps_per_submit: u32,
    /// Also time each kernel stage alone.
    pub profile: bool,
    /// Fraction of the contacts after the warm-up that get Castlegate parallel bonds.
    pub bonded_fraction: f64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            particles: 20_000,
            steps: 500,
            packing: None,
            adapter: None,
            seed: 1,
            steps_per_submit: 200,
            profile: false,
            bonded_fraction: 0.0,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchResult {
    pub adapter: String,
    pub particles: usize,
    pub contacts_start: usize,
    pub contacts_end: usize,
    pub steps: u64,
    pub seconds: f64,
    pub particle_updates_per_s: f64,
    pub steps_per_s: f64,
    pub time_step_s: f64,
    pub neighbour_rebuilds: u32,
    pub gpu_bytes: u64,
    pub gpu_bytes_per_particle: f64,
    pub packing: String,
    pub packing_seconds: f64,
    /// Seconds per dispatch of each stage (with --profile).
    pub stage_seconds: Vec<(String, f64)>,
    /// Bonds installed after the warm-up, and how many broke in the timed steps.
    pub bonds: usize,
    pub bonds_broken: usize,
}

/// LIGGGHTS peer time step (shared/peers/in.bench).
pub const PEER_DT: f64 = 1.232639744911954e-07;

fn ball_contacts(sim: &Simulation) -> Result<usize> {
    Ok(sim.contacts()?.iter().filter(|c| c.j & WALL_BIT == 0).count())
}

pub fn run(opt: &BenchOptions) -> Result<BenchResult> {
    let t0 = Instant::now();
    let (mut ps, label) = match &opt.packing {
        Some(p) => {
            let rows = crate::scenario::read_particle_csv(p)?;
            (rows.into_iter().map(|(p, _)| p).collect::<Vec<_>>(), p.display().to_string())
        }
        None => {
            // above 125,000 particles: copies of a 125,000-particle tile (generation is O(N) but slow)
            let (ps, _) = crate::pack::tiled_cube(opt.particles, 0.4e-3, 1.3e-3, 0.5, opt.seed, 125_000);
            let label = if opt.particles <= 125_000 {
                format!("dense random packing (n={}, phi=0.5, seed={})", opt.particles, opt.seed)
            } else {
                format!("dense random packing tiled to n={} (phi=0.5, seed={})", ps.len(), opt.seed)
            };
            (ps, label)
        }
    };
    let packing_seconds = t0.elapsed().as_secs_f64();
    // walls at the packing's bounding box, as the peer case does
    let mut lo = DVec3::splat(f64::MAX);
    let mut hi = DVec3::splat(f64::MIN);
    for p in &ps {
        lo = lo.min(p.pos - DVec3::splat(p.radius));
        hi = hi.max(p.pos + DVec3::splat(p.radius));
    }
    for p in ps.iter_mut() {
        p.pos -= lo;
    }
    let ext = hi - lo;
    let l = ext.max_element();
    let rate = 20.0;
    // the peers' linear contacts, with Castlegate's parallel bonds when bonded
    let castlegate_bonds = Material::castlegate().bond.expect("Castlegate is bonded");
    let mat = Material {
        bond: Some(castlegate_bonds),
        ..Material::linear(7e9, 1.0, 0.5, 2650.0, 0.7)
    };
    let bonded = opt.bonded_fraction > 0.0;
    let kw = mat.contact.particle_normal_stiffness(1.3e-3);
    let mut walls = box_walls(DVec3::ZERO, ext, kw);
    for (k, w) in walls.iter_mut().enumerate() {
        let axis = [DVec3::X, DVec3::Y, DVec3::Z][k / 2];
        w.velocity = axis * if k % 2 == 0 { rate * l / 2.0 } else { -rate * l / 2.0 };
    }
    let cfg = SimConfig {
        material: mat,
        // bonds are stiffer than the peer's contacts: the critical step decides then
        time_step: if bonded {
            TimeStep::Auto { safety: 0.8, max: PEER_DT }
        } else {
            TimeStep::Fixed(PEER_DT)
        },
        steps_per_submit: opt.steps_per_submit,
        ..Default::default()
    };
    let gpu = Gpu::new(opt.adapter.as_deref())?;
    let adapter = gpu.describe();
    let mut sim = Simulation::new(gpu, &ps, &walls, cfg)?;
    // warm-up (not timed): first neighbour build, pipeline caches
    sim.step(20)?;
    let contacts_start = ball_contacts(&sim)?;
    if bonded {
        let pairs: Vec<(u32, u32)> = sim
            .contacts()?
            .iter()
            .filter(|c| c.j & WALL_BIT == 0)
            .map(|c| (c.i.min(c.j), c.i.max(c.j)))
            .collect();
        let mut rng = crate::rock::stream(opt.seed, crate::rock::STREAM_BONDS);
        let bonds = crate::rock::choose_bonds(&pairs, opt.bonded_fraction, castlegate_bonds.radius_multiplier, &mut rng);
        sim.install_bonds(&bonds)?;
        sim.step(20)?;
    }
    let rb0 = sim.ctrl()?.rebuilds;
    let t = Instant::now();
    sim.step(opt.steps)?;
    let seconds = t.elapsed().as_secs_f64();
    let n = sim.n_particles();
    let contacts_end = ball_contacts(&sim)?;
    let rebuilds = sim.ctrl()?.rebuilds - rb0;
    let bonds_broken = sim.events().len();
    let stage_seconds = if opt.profile { sim.profile(10)? } else { Vec::new() };
    Ok(BenchResult {
        adapter,
        particles: n,
        contacts_start,
        contacts_end,
        steps: opt.steps,
        seconds,
        particle_updates_per_s: n as f64 * opt.steps as f64 / seconds,
        steps_per_s: opt.steps as f64 / seconds,
        time_step_s: sim.ctrl()?.dt_prev as f64,
        neighbour_rebuilds: rebuilds,
        gpu_bytes: sim.gpu_bytes(),
        gpu_bytes_per_particle: sim.gpu_bytes() as f64 / n as f64,
        packing: label,
        packing_seconds,
        stage_seconds,
        bonds: sim.n_bonds(),
        bonds_broken,
    })
}
