//! The throughput benchmark: a dense random packing (radii U(0.4, 1.3) mm, ρ 2650 kg/m³,
//! E_c 7 GPa, μ 0.6) compressed between six walls moving inward at a strain rate of 20/s, with
//! the time step of the LIGGGHTS peer run (1.2326e-7 s), so that the two can be compared on the
//! same packing (`--packing ../shared/peers/pack_L82mm.csv`).
//!
//! Like with like: the peers' packings hold the overlaps of Hertz contacts at E = 7 GPa, which a
//! linear spring at E_c = 7 GPa turns into forces about a hundred times larger (Hertz is soft at
//! small overlaps); the packing then flies apart and spall ends with a quarter of the peer's
//! contacts, timing less work. On a packing, the bench therefore sets E_c so that the linear
//! normal forces on the packing's own overlaps sum to the Hertz forces there (`hertz_matched_modulus`):
//! both codes start from the same forces and keep comparable contacts. The cost of a contact does
//! not depend on E_c. Contacts and list entries per particle are reported beside the throughput.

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
    /// E_c [Pa]; None: 7 GPa on a generated packing, Hertz-matched on a packing file.
    pub contact_modulus: Option<f64>,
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
            contact_modulus: None,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchResult {
    pub adapter: String,
    pub particles: usize,
    pub contacts_start: usize,
    pub contacts_end: usize,
    /// Neighbour-list entries (candidate pairs, each counted by both particles, and walls).
    pub entries_start: u32,
    pub entries_end: u32,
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
    /// E_c of the run [Pa], and how it was chosen.
    pub contact_modulus: f64,
    pub contact_modulus_from: String,
    /// Seconds per dispatch of each stage (with --profile).
    pub stage_seconds: Vec<(String, f64)>,
    /// Bonds installed after the warm-up, and how many broke in the timed steps.
    pub bonds: usize,
    pub bonds_broken: usize,
}

/// LIGGGHTS peer time step (shared/peers/in.bench).
pub const PEER_DT: f64 = 1.232639744911954e-07;
/// The peers' Young's modulus, Poisson's ratio and friction (shared/peers/in.bench).
pub const PEER_E: f64 = 7e9;
pub const PEER_NU: f64 = 0.25;
pub const PEER_FRICTION: f64 = 0.6;

/// Touching pairs of a packing: (R_a R_b / (R_a + R_b), overlap) for each pair that overlaps.
pub fn overlaps(ps: &[ParticleInit]) -> Vec<(f64, f64)> {
    let r_max = ps.iter().map(|p| p.radius).fold(0.0, f64::max);
    if ps.is_empty() || r_max <= 0.0 {
        return Vec::new();
    }
    let cell = 2.0 * r_max;
    let key = |x: DVec3| ((x / cell).floor().as_ivec3()).to_array();
    let mut grid: std::collections::HashMap<[i32; 3], Vec<usize>> = std::collections::HashMap::new();
    for (i, p) in ps.iter().enumerate() {
        grid.entry(key(p.pos)).or_default().push(i);
    }
    let mut out = Vec::new();
    for (i, a) in ps.iter().enumerate() {
        let c = key(a.pos);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &j in list.iter().filter(|&&j| j > i) {
                        let b = &ps[j];
                        let u = a.radius + b.radius - a.pos.distance(b.pos);
                        if u > 0.0 {
                            out.push((a.radius * b.radius / (a.radius + b.radius), u));
                        }
                    }
                }
            }
        }
    }
    out
}

/// The linear contact modulus E_c whose normal forces on these overlaps sum to those of Hertz
/// contacts of Young's modulus `e` and Poisson's ratio `nu` (both bodies alike):
/// Σ 4 E_c R* U = Σ (4/3) E* √R* U^1.5 with E* = E / (2 (1 - ν²)) (Hertz), and k_n = 4 E_c R*
/// for two particle springs 4 E_c R in series (SPEC §4, 3.24 and 3.32). None without overlaps.
pub fn hertz_matched_modulus(pairs: &[(f64, f64)], e: f64, nu: f64) -> Option<f64> {
    let e_star = e / (2.0 * (1.0 - nu * nu));
    let hertz: f64 = pairs.iter().map(|&(r, u)| 4.0 / 3.0 * e_star * r.sqrt() * u.powf(1.5)).sum();
    let per_modulus: f64 = pairs.iter().map(|&(r, u)| 4.0 * r * u).sum();
    (per_modulus > 0.0).then(|| hertz / per_modulus)
}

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
    // the peers' material with linear contacts, with Castlegate's parallel bonds when bonded
    let (modulus, modulus_from) = match (opt.contact_modulus, &opt.packing) {
        (Some(e), _) => (e, "given".to_string()),
        (None, Some(_)) => match hertz_matched_modulus(&overlaps(&ps), PEER_E, PEER_NU) {
            Some(e) => (
                e,
                format!("Hertz-matched to the packing's overlaps (E {PEER_E:.1e} Pa, ν {PEER_NU})"),
            ),
            None => (PEER_E, "the peers' E (the packing has no overlaps)".to_string()),
        },
        (None, None) => (PEER_E, "the peers' E".to_string()),
    };
    let castlegate_bonds = Material::castlegate().bond.expect("Castlegate is bonded");
    let mat = Material {
        bond: Some(castlegate_bonds),
        ..Material::linear(modulus, 1.0, PEER_FRICTION, 2650.0, 0.7)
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
    let entries_start = sim.ctrl()?.nbr_total;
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
    let entries_end = sim.ctrl()?.nbr_total;
    let rebuilds = sim.ctrl()?.rebuilds - rb0;
    let bonds_broken = sim.events().len();
    let stage_seconds = if opt.profile { sim.profile(10)? } else { Vec::new() };
    Ok(BenchResult {
        adapter,
        particles: n,
        contacts_start,
        contacts_end,
        entries_start,
        entries_end,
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
        contact_modulus: modulus,
        contact_modulus_from: modulus_from,
        stage_seconds,
        bonds: sim.n_bonds(),
        bonds_broken,
    })
}

/// A CPU code to compare with, run by its script in the peers' folder (`shared/peers`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum Peer {
    /// LIGGGHTS 3.8 (Hertz with shear history, no bonds) on 1 and 2 MPI ranks.
    Liggghts,
    /// ESyS-Particle 2.3.5 (rotational beam bonds on every touching pair), one worker.
    Esys,
}

impl Peer {
    pub fn script(self) -> &'static str {
        match self {
            Peer::Liggghts => "compare-liggghts.sh",
            Peer::Esys => "compare-esys.sh",
        }
    }
}

/// Runs a peer on the same packing and step count, right after spall (back to back), and returns
/// the JSON objects its script prints, one per run. The packing must be one of the files in the
/// peers' folder: the scripts take it by name.
pub fn run_peer(peer: Peer, peers_dir: &std::path::Path, packing: &std::path::Path, steps: u64) -> Result<Vec<serde_json::Value>> {
    use crate::error::Error;
    let script = peers_dir.join(peer.script());
    if !script.is_file() {
        return Err(Error::Usage(format!(
            "--compare {peer:?}: no peer script at {} (set --peers to the folder that holds {})",
            script.display(),
            peer.script()
        )));
    }
    let name = packing.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    let same = |a: &std::path::Path, b: &std::path::Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if !same(&peers_dir.join(&name), packing) {
        return Err(Error::Usage(format!(
            "--compare needs --packing to be one of the packings in {} (got {})",
            peers_dir.display(),
            packing.display()
        )));
    }
    let out = std::process::Command::new("bash")
        .arg(&script)
        .arg(&name)
        .arg(steps.to_string())
        .output()
        .map_err(|e| Error::Io {
            path: script.clone(),
            source: e,
        })?;
    let text = String::from_utf8_lossy(&out.stdout);
    let runs: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l.trim()).ok())
        .filter(|v| v.get("particle_updates_per_s").and_then(|x| x.as_f64()).is_some())
        .collect();
    if runs.is_empty() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        return Err(Error::Usage(format!(
            "{} printed no result (exit {}): {}",
            script.display(),
            out.status.code().unwrap_or(-1),
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        )));
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_matched_modulus_equals_the_closed_form_for_one_pair_and_weights_several() {
        // one pair: 4 E_c R* U = (4/3) E* √R* U^1.5  =>  E_c = E* √(U/R*) / 3
        let (e, nu) = (7e9, 0.25);
        let e_star = e / (2.0 * (1.0 - nu * nu));
        let (r, u) = (0.4e-3, 1e-6);
        let one = hertz_matched_modulus(&[(r, u)], e, nu).unwrap();
        assert!((one / (e_star * (u / r).sqrt() / 3.0) - 1.0).abs() < 1e-12, "{one}");
        // a pair with twice the overlap carries 2^1.5 the Hertz force on twice the linear one
        let two = hertz_matched_modulus(&[(r, u), (r, 2.0 * u)], e, nu).unwrap();
        let expect = e_star * r.sqrt() * (u.powf(1.5) + (2.0 * u).powf(1.5)) / (3.0 * r * 3.0 * u);
        assert!((two / expect - 1.0).abs() < 1e-12, "{two} vs {expect}");
        assert!(hertz_matched_modulus(&[], e, nu).is_none());
    }

    #[test]
    fn overlaps_finds_exactly_the_touching_pairs() {
        // a row of four spheres: the first two overlap by 2 µm, the next two by 1 µm, the third
        // and the fourth stand 1 µm apart; a fifth sphere sits far away
        let r = 1e-3;
        let xs = [0.0, 2e-3 - 2e-6, 4e-3 - 3e-6, 6e-3 - 2e-6, 0.05];
        let ps: Vec<ParticleInit> = xs.iter().map(|&x| ParticleInit::new(DVec3::new(x, 0.0, 0.0), r)).collect();
        let mut found = overlaps(&ps);
        found.sort_by(|a, b| a.1.total_cmp(&b.1));
        assert_eq!(found.len(), 2, "{found:?}");
        assert!((found[0].1 - 1e-6).abs() < 1e-12 && (found[1].1 - 2e-6).abs() < 1e-12, "{found:?}");
        assert!((found[0].0 - 0.5e-3).abs() < 1e-15, "R* of equal spheres is R/2: {found:?}");
    }
}
