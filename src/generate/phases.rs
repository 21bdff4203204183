//! The phases of a generation (the driver is `super::generate_from`): each runs from its resume
//! point to the next phase's. What was measured on the way to each is in docs/generation.md.

use super::*;

/// Floaters out, round after round, each after the packing has come to rest, from `round`
/// (with the servo's `offset`, both 0 but on resume, and the `fewest` an earlier round
/// removed); `removed` counts those out so far. The rounds stop when none is left, after
/// `ROUNDS`, or on the round that shows a cascade (`CASCADE`): the floaters left are then
/// counted with the bonds on, as late floaters. Returns the total removed.
pub(super) fn remove_floaters(
    sim: &mut Simulation,
    (ctl, rule): (&WallServo, Rule),
    run: &mut Run,
    scale: f64,
    mut removed: usize,
    (round, mut offset, mut fewest): (u32, [f64; 3], Option<usize>),
) -> Result<usize> {
    // each round comes to rest before the count: removing from a packing in motion cascades
    for round in round..ROUNDS {
        let at = |offset: [f64; 3]| At::Floaters {
            scale,
            removed,
            round,
            offset,
            fewest,
        };
        settle(sim, ctl, run, "floaters", run.spec.isotropic_stress, (0.02, 0.05), offset, &at)?;
        offset = [0.0; 3];
        let f = floaters_by(sim, rule)?;
        if debug() {
            eprintln!(
                "floaters: {} of {} live",
                f.len(),
                sim.particles()?.iter().filter(|p| !p.removed).count()
            );
        }
        if f.is_empty() {
            break;
        }
        removed += f.len();
        sim.remove_particles(&f)?;
        let (cascade, next) = floater_round(f.len(), fewest);
        if cascade {
            if debug() {
                eprintln!(
                    "floaters: cascading ({} after {:?} at the fewest): on to the bonds",
                    f.len(),
                    fewest
                );
            }
            break;
        }
        fewest = next;
    }
    Ok(removed)
}

/// A floater round that found `n`, after rounds that found `fewest` at the fewest: whether it
/// shows a cascade (see `CASCADE`), and the new fewest.
pub(super) fn floater_round(n: usize, fewest: Option<usize>) -> (bool, Option<usize>) {
    let cascade = fewest.is_some_and(|m| n > CASCADE * m && n > CASCADE_MIN);
    (cascade, Some(fewest.map_or(n, |m| m.min(n))))
}

/// A late-floater round that found `n` after rounds that found `fewest` at the fewest, with
/// `stalled` rounds in a row since that found no fewer: the new fewest and stall count (a count
/// of `CASCADE_MIN` or fewer never stalls).
pub(super) fn late_count(n: usize, fewest: Option<usize>, stalled: u32) -> (Option<usize>, u32) {
    match fewest {
        Some(m) if n >= m && n > CASCADE_MIN => (Some(m), stalled + 1),
        Some(m) if n >= m => (Some(m), 0),
        _ => (Some(n), 0),
    }
}

/// Cycles under servo until the ratio and the stresses are reached (checked every 10 intervals;
/// `limits` = (ratio, band of σ0)). The servo's targets carry an integral term, `INTEGRAL` × the
/// error per check, at most half of σ0, starting from `offset`: a packing this close to jamming
/// creeps, and the proportional servo alone holds it short of σ0 (docs/generation.md). Each
/// check is a resume point, described by `at(offset)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn settle(
    sim: &mut Simulation,
    ctl: &WallServo,
    run: &mut Run,
    phase: &str,
    target: f64,
    (ratio, band): (f64, f64),
    mut offset: [f64; 3],
    at: &dyn Fn([f64; 3]) -> At,
) -> Result<([f64; 3], f64)> {
    let chunk = 10 * run.spec.servo.interval as u64;
    loop {
        run.checkpoint(sim, at(offset))?;
        let s = ctl.with_targets([0, 1, 2].map(|a| target + offset[a]))?.run(sim, chunk)?;
        let r = unbalanced_ratio(sim)?;
        if let Err(e) = run.spend(phase, chunk) {
            return Err(unsettled(e, sim, phase, (s, r), (target, ratio, band)));
        }
        if debug() {
            eprintln!("{phase} {}: stress {s:?} ratio {r:.4} offset {offset:?}", run.steps);
        }
        if r <= ratio && s.iter().all(|v| (v - target).abs() <= band * target) {
            return Ok((s, r));
        }
        for a in 0..3 {
            offset[a] = (offset[a] + INTEGRAL * (target - s[a])).clamp(-0.5 * target, 0.5 * target);
        }
    }
}

/// A generation out of steps while settling, with where it stood: the unbalanced ratio and the
/// walls' stresses against what was asked, and the grains left (a small specimen that keeps
/// losing late floaters can circle without rest: a 10 × 12 mm cylinder of seed 4 went from 141
/// grains to about 80 in 7 rounds and never came to rest).
fn unsettled(e: Error, sim: &Simulation, phase: &str, (s, r): ([f64; 3], f64), (target, ratio, band): (f64, f64, f64)) -> Error {
    let Error::NotConverged { stage, message } = e else {
        return e;
    };
    let live = sim.particles().map_or(0, |ps| ps.iter().filter(|p| !p.removed).count());
    let mpa = |v: f64| format!("{:.4}", v / 1e6);
    let mut message = format!(
        "{message}: at the end the unbalanced ratio was {r:.4} (at most {ratio}) and the walls' stresses [{}] MPa (within {}% of {} MPa asked), {live} grains left",
        s.map(mpa).join(", "),
        100.0 * band,
        mpa(target)
    );
    if phase == "equilibrium" {
        message +=
            "; a specimen of few grains whose late floaters go round after round may never rest: try another seed or a larger specimen";
    }
    Error::NotConverged { stage, message }
}

/// A packing relaxed at its present size: the walls' stresses, the unbalanced-force ratio, the
/// chunks it took, and whether the mean stress had stopped drifting.
struct Relaxed {
    sig: [f64; 3],
    ratio: f64,
    k: u32,
    steady: bool,
}

/// Cycles in chunks until the packing is at rest with its mean stress steady (a packing below
/// jamming relaxes with a small unbalanced force while its stress decays steadily), goes loose
/// (under `LOOSE` σ0: no ratio read), or `REST_CHUNKS` are spent.
fn relax_at_size(sim: &mut Simulation, run: &mut Run, ctl: &WallServo, chunk: u64) -> Result<Relaxed> {
    let sigma0 = run.spec.isotropic_stress;
    let (mut ratio, mut k, mut steady) = (f64::INFINITY, 0, false);
    let mut p_last = f64::NAN;
    loop {
        sim.step(chunk)?;
        run.spend("growth", chunk)?;
        k += 1;
        let sig = ctl.read(&sim.walls()?)?;
        let p = (sig[0] + sig[1] + sig[2]) / 3.0;
        if p < LOOSE * sigma0 {
            return Ok(Relaxed { sig, ratio, k, steady });
        }
        ratio = unbalanced_ratio(sim)?;
        steady = (p - p_last).abs() <= STEADY * p_last;
        p_last = p;
        if (ratio <= REST && steady) || k >= REST_CHUNKS {
            return Ok(Relaxed { sig, ratio, k, steady });
        }
    }
}

/// The packing's affine bulk stiffness dp/d(ln s) from its particle contacts at `radii`: the
/// pairs' affine stiffness summed over 3 × the specimen's volume `vol`.
fn affine_modulus(sim: &Simulation, law: &crate::model::ContactLaw, radii: &[f64], vol: f64) -> Result<f64> {
    let mut m = 0.0;
    for c in sim.contacts()? {
        if c.j & crate::engine::layout::WALL_BIT == 0 {
            let (ra, rb) = (radii[c.i as usize], radii[c.j as usize]);
            m += law.pair_affine_stiffness(ra, rb);
        }
    }
    Ok(m / (3.0 * vol))
}

/// The radius growth of phase 2: the radii grow together, frictionless, inside the fixed walls,
/// with the packing relaxed to its energy minimum by FIRE at every size (the radius expansion of
/// Potyondy & Cundall 2004, as a compress-and-minimise jamming protocol). The radii first grow
/// past jamming, until the relaxed walls carry at least `COMPRESS` × σ0, then shrink until the
/// packing rests with its walls in the `HANDOVER` band of σ0 (the servo takes over). Growing
/// straight to σ0 does not work (docs/generation.md, "Grow"); a packing decompressed from well
/// above jamming keeps its contact network, and its stress is close to linear in the radius
/// scale s, p ≈ M ln(s / s_J), down to a few σ0.
///
/// Each change of s stops every particle; the packing then cycles until it carries no load or
/// comes to rest (unbalanced ratio ≤ `REST` with a steady stress, or `REST_CHUNKS` chunks)
/// before the stress is read. The change is a Newton step towards the stage's target (20 σ0,
/// then σ0), Δln s = (target − p) / M (a half step while compressing), M the secant stiffness of
/// the last two loaded readings kept within [M_a/50, M_a] of the affine stiffness
/// M_a = Σ_c k_n l_c² / (3V) of the live ball-ball contacts, at most `GROWTH_MAX`; while
/// decompressing, also inside the bracket of the largest s read below σ0 and the smallest read
/// above. While compressing, a packing above the target that is still relaxing relaxes on at
/// the same size.
/// A decompression read in the band `RESTLESS` times in a row without rest is handed over
/// restless (see `handover`).
/// The head of each pass of its loop is a resume point: `from` is where it starts (stage 0 at
/// s = 0.5 but on resume).
/// Returns s and how it was handed over.
pub(super) fn grow(sim: &mut Simulation, run: &mut Run, vol: f64, ctl: &WallServo, from: GrowState) -> Result<(f64, Handover)> {
    let spec = run.spec;
    let sigma0 = spec.isotropic_stress;
    let law = spec.material.contact;
    let chunk = 10 * spec.servo.interval as u64;
    let debug = debug();
    let full = run.full.clone();
    let mut g = from;
    for (stage, target) in [COMPRESS * sigma0, sigma0].into_iter().enumerate().skip(from.stage) {
        if stage != from.stage {
            g = GrowState::stage(stage, g.s);
        }
        let decompress = stage == 1;
        loop {
            run.checkpoint(sim, At::Growth(g))?;
            let GrowState {
                s,
                mut lo,
                mut hi,
                mut last,
                applied,
                restless,
                ..
            } = g;
            let radii: Vec<f64> = full.iter().map(|r| r * s).collect();
            if applied != Some(s) {
                sim.set_radii(&radii, true)?;
            }
            g.applied = Some(s);
            let Relaxed { sig, ratio, k, steady } = relax_at_size(sim, run, ctl, chunk)?;
            let p = (sig[0] + sig[1] + sig[2]) / 3.0;
            if debug {
                eprintln!(
                    "growth {}: s {s:.6} sig {:.4e} {:.4e} {:.4e} ratio {ratio:.3} ({k} chunks) [{lo:.6}, {}]",
                    run.steps,
                    sig[0],
                    sig[1],
                    sig[2],
                    if hi < f64::MAX { format!("{hi:.6}") } else { "-".into() }
                );
            }
            let mut restless_now = 0;
            if decompress {
                // at rest in the `HANDOVER` band of σ0, or restless in it: the rest is the
                // servo's, with friction (docs/generation.md, "Grow")
                let (h, n) = handover(p, sigma0, ratio <= REST && steady, restless);
                if let Some(h) = h {
                    if debug {
                        eprintln!("growth {}: handed over {h:?} ({n} restless readings in the band)", run.steps);
                    }
                    return Ok((s, h));
                }
                restless_now = n;
            }
            if !decompress {
                if steady && ratio <= REST && p >= target {
                    // jammed well above σ0: now down to it
                    profile(sim, &spec.shape, ctl, "jammed")?;
                    break;
                }
                if p >= target {
                    // above the target but still relaxing: relax on at this size
                    continue;
                }
            }
            if p < target {
                lo = lo.max(s);
            } else {
                hi = hi.min(s);
            }
            let loaded = p >= LOOSE * sigma0;
            // the affine stiffness, when the contacts carry load (no readback while loose)
            let m = if loaded { affine_modulus(sim, &law, &radii, vol)? } else { 0.0 };
            let m_est = match last {
                Some((s1, p1)) if loaded && s != s1 => ((p - p1) / (s / s1).ln()).clamp(0.02 * m, m),
                _ => m,
            };
            last = if loaded { Some((s, p)) } else { None };
            // loose: the contacts are passing collisions, their stiffness says nothing
            let dl = if !loaded || m == 0.0 {
                GROWTH_MAX
            } else {
                let gain = if decompress { 1.0 } else { 0.5 };
                (gain * (target - p) / m_est).clamp(-GROWTH_MAX, GROWTH_MAX)
            };
            let mut next = (s * dl.exp()).min(SCALE_MAX);
            if decompress && (next >= hi || next <= lo) && lo > 0.0 && hi < f64::MAX {
                next = (lo * hi).sqrt();
            }
            if s >= SCALE_MAX && next >= s {
                let stage = if decompress {
                    "σ0"
                } else {
                    "the compression past jamming (20 σ0)"
                };
                return Err(Error::NotConverged {
                    stage: "generation".into(),
                    message: format!(
                        "the radii grew to {SCALE_MAX} × the drawn ones and the walls carry {p:.4e} Pa, under the {target:.4e} Pa of {stage}; lower the porosity (more particles)"
                    ),
                });
            }
            if hi / lo - 1.0 < 1e-7 {
                // the packing rearranged under the bracket: start it again from here
                (lo, hi) = (0.0, f64::MAX);
            }
            g = GrowState {
                stage,
                s: next,
                lo,
                hi,
                last,
                applied: Some(s),
                restless: restless_now,
            };
        }
    }
    unreachable!("the decompression stage returns")
}

/// Phase 1, place: N particles for the target porosity at random at half their drawn size
/// (the packer only separates the few overlaps); a cylinder keeps those inside it and grows in
/// its own walls. The simulation is frictionless and minimises with FIRE; growth starts.
pub(super) fn place(set: &Setup, run: &mut Run) -> Result<(Simulation, At)> {
    let spec = run.spec;
    let mat = &spec.material;
    let [r0, r1] = mat.radius;
    // N for the target porosity: E[r^3] of the uniform radius distribution
    let n = ((1.0 - spec.porosity) * set.prism / (4.0 / 3.0 * std::f64::consts::PI * super::mean_cube(r0, r1))).round() as usize;
    let half = crate::pack::dense_box(n, 0.5 * r0, 0.5 * r1, set.ext, spec.seed ^ 0x6E0E_5A7E);
    let half: Vec<ParticleInit> = half
        .into_iter()
        .map(|p| ParticleInit::new(p.pos + set.lo, p.radius))
        .filter(|p| match set.shape {
            Shape::Box { .. } => true,
            Shape::Cylinder { radius, .. } => p.pos.truncate().length() + p.radius <= radius,
        })
        .collect();
    run.full = half.iter().map(|p| 2.0 * p.radius).collect();
    // created at the largest size the growth may reach, so that the grid fits it
    let particles: Vec<ParticleInit> = half.iter().map(|p| ParticleInit::new(p.pos, p.radius * 2.0 * SCALE_MAX)).collect();
    let walls = set.walls(set.lo, set.hi, set.radius);
    // frictionless until σ0 is reached and the rattlers are out
    let mut frictionless = Material {
        bond: None,
        crushing: None,
        ..mat.clone()
    };
    frictionless.contact.set_friction(0.0);
    let cfg = SimConfig {
        material: frictionless,
        time_step: TimeStep::Auto { safety: 0.8, max: 1e-3 },
        steps_per_submit: spec.servo.interval,
        seed: spec.seed,
        ..Default::default()
    };
    let mut sim = set.simulation(&particles, &walls, cfg)?;
    sim.set_minimiser(true)?;
    Ok((sim, At::Growth(GrowState::stage(0, 0.5))))
}

/// Phase 2, grow: the radii grow in the fixed walls past jamming (`COMPRESS` σ0) and back to
/// rest in the `HANDOVER` band of σ0 (docs/generation.md says why not to σ0 itself). Then the
/// rattlers of the frictionless packing at rest go, the minimiser stops and the friction goes on;
/// in the thesis' order (`friction_after_bonds`) every floater is peeled off instead and the
/// packing goes on to its bonds frictionless, past the floater rounds.
pub(super) fn grow_phase(set: &Setup, sim: &mut Simulation, run: &mut Run, g: GrowState) -> Result<At> {
    let (scale, handed) = grow(sim, run, set.vol, &set.servo, g)?;
    profile(sim, &set.shape, &set.slow, "handover")?;
    if run.spec.friction_after_bonds {
        // the thesis' order: every floater of the packing at rest peeled off at once, and on
        // to the bonds (the floater rounds are skipped) while it is still frictionless
        let floaters = peel_floaters(sim)?;
        sim.remove_particles(&floaters)?;
        sim.set_minimiser(false)?;
        if debug() {
            eprintln!("floaters peeled off the frictionless packing: {}", floaters.len());
        }
        return Ok(At::Floaters {
            scale,
            removed: floaters.len(),
            round: ROUNDS,
            offset: [0.0; 3],
            fewest: None,
        });
    }
    // a restless packing's contacts come and go: its floaters are counted once it rests
    let rattlers = match handed {
        Handover::AtRest => floaters_by(sim, set.rule)?,
        Handover::Restless => Vec::new(),
    };
    sim.remove_particles(&rattlers)?;
    sim.set_minimiser(false)?;
    sim.set_friction(run.spec.material.friction())?;
    Ok(At::Floaters {
        scale,
        removed: rattlers.len(),
        round: 0,
        offset: [0.0; 3],
        fewest: None,
    })
}

/// Phase 3, floaters: rounds of rest under the slow servo, each removing the particles with
/// fewer than 3 contacts; then a compact simulation of the kept particles, with the full
/// material, at their positions and with the walls where they stand.
pub(super) fn floaters_phase(
    set: &Setup,
    sim: &mut Simulation,
    run: &mut Run,
    scale: f64,
    removed: usize,
    from: (u32, [f64; 3], Option<usize>),
) -> Result<(At, Simulation)> {
    let spec = run.spec;
    let removed = remove_floaters(sim, (&set.slow, set.rule), run, scale, removed, from)?;
    profile(sim, &set.shape, &set.slow, "floaters out")?;
    let ws = sim.walls()?;
    let kept: Vec<ParticleInit> = sim
        .particles()?
        .iter()
        .filter(|p| !p.removed)
        .map(|p| ParticleInit::new(p.pos, p.radius))
        .collect();
    let (lo, hi, radius) = extent(&set.shape, &set.own(&ws));
    let walls = set.walls(lo, hi, radius);
    let final_cfg = SimConfig {
        material: spec.material.clone(),
        ..sim.config().clone()
    };
    let compact = set.simulation(&kept, &walls, final_cfg)?;
    Ok((At::Bond { scale, removed }, compact))
}

/// Phase 4, bond: parallel bonds on λ of the contacts (within the bond gap), drawn from the
/// seed's bond stream.
pub(super) fn bond_phase(sim: &mut Simulation, run: &Run, scale: f64, removed: usize) -> Result<At> {
    let spec = run.spec;
    let mat = &spec.material;
    let pairs: Vec<(u32, u32)> = {
        let ps = sim.particles()?;
        let pos: Vec<DVec3> = ps.iter().map(|p| p.pos).collect();
        let rad: Vec<f64> = ps.iter().map(|p| p.radius).collect();
        crate::rock::contact_pairs(&pos, &rad, mat.bond.map_or(0.0, |b| b.gap))
    };
    let bonds = match mat.bond.filter(|b| b.bonded_fraction > 0.0) {
        Some(b) => {
            let mut brng = crate::rock::stream(spec.seed, crate::rock::STREAM_BONDS);
            crate::rock::choose_bonds(&pairs, b.bonded_fraction, b.radius_multiplier, &mut brng)
        }
        None => Vec::new(),
    };
    sim.install_bonds(&bonds)?;
    Ok(At::Equilibrium {
        scale,
        removed,
        pairs: pairs.len(),
        late: 0,
        offset: [0.0; 3],
        fewest: None,
        stalled: 0,
    })
}

/// Phase 5b, for a cylinder cut from a block: in the bonded block at rest at σ0 (the
/// simulation itself, so that every contact keeps its shear history and every bond its forces),
/// the grains not wholly inside the cylinder go (SPEC §9 step 6), and with them the grains the
/// cut leaves with fewer than 3 contacts and no bond, peeled at once; the block's side walls go
/// out of every contact, its z walls become the platens and the cylinder wall (`set`) comes in,
/// all three touching the outermost grains kept.
/// Returns the contacts its bonds count as drawn from (so that the report's bonded fraction is
/// the cut's intact bonds over its contacts) and the floaters peeled.
pub(super) fn cut_cylinder(set: &Setup, sim: &mut Simulation, spec: &GenerateSpec) -> Result<(usize, usize)> {
    let Shape::Cylinder { radius, height } = spec.shape else {
        return Err(Error::Usage("only a cylinder is cut from a block".into()));
    };
    let ps = sim.particles()?;
    // the grains outside, and then the cut's floaters: those left with fewer than 3 contacts
    // among the grains inside and no bond to one (cemented surface grains stay), peeled off at
    // once (the new walls touch no more than the outermost grain yet, and are not counted)
    let outside: Vec<bool> = ps
        .iter()
        .map(|p| p.removed || p.pos.truncate().length() + p.radius > radius || p.pos.z < p.radius || p.pos.z + p.radius > height)
        .collect();
    let mut g = contact_graph(sim)?;
    g.walls = vec![0; ps.len()];
    let out = peel(&g, true, outside.clone());
    let floaters = (0..ps.len()).filter(|&i| out[i] && !outside[i]).count();
    let kept: Vec<usize> = (0..ps.len()).filter(|&i| !out[i]).collect();
    if kept.is_empty() {
        return Err(Error::input(
            "generate.shape.cylinder",
            "no grain of the block lies wholly inside the cylinder",
        ));
    }
    // λ of the cut: its intact bonds over its contacts (within the bond gap), as bonding counts
    let bonds = sim.bonds()?;
    let kept_bonds = bonds
        .iter()
        .filter(|b| b.state == crate::engine::layout::BOND_INTACT && !out[b.i as usize] && !out[b.j as usize])
        .count();
    let kept_pairs = {
        let pos: Vec<DVec3> = kept.iter().map(|&i| ps[i].pos).collect();
        let rad: Vec<f64> = kept.iter().map(|&i| ps[i].radius).collect();
        crate::rock::contact_pairs(&pos, &rad, spec.material.bond.map_or(0.0, |b| b.gap)).len()
    };
    let gone: Vec<u32> = (0..ps.len()).filter(|&i| out[i] && !ps[i].removed).map(|i| i as u32).collect();
    sim.remove_particles(&gone)?;
    // the walls at the kept grains' extent, touching the outermost: the servo closes the rest
    let reach = kept
        .iter()
        .map(|&i| ps[i].pos.truncate().length() + ps[i].radius)
        .fold(0.0, f64::max);
    let bottom = kept.iter().map(|&i| ps[i].pos.z - ps[i].radius).fold(f64::MAX, f64::min);
    let top = kept.iter().map(|&i| ps[i].pos.z + ps[i].radius).fold(f64::MIN, f64::max);
    // the block's walls go, but for its z walls, which become the platens
    for k in 0..6 {
        if !set.index.contains(&k) {
            sim.set_wall_enabled(k, false)?;
        }
    }
    let walls = walls_for(&spec.shape, DVec3::new(0.0, 0.0, bottom), DVec3::new(0.0, 0.0, top), reach, set.kw);
    for (&k, w) in set.index.iter().zip(&walls) {
        sim.replace_wall(k, w, true)?;
    }
    // the report's bonded fraction is every bond installed (those removed since too) over the
    // contacts counted: the cut's contacts, scaled so that the fraction is the cut's λ
    let pairs = if kept_bonds == 0 {
        kept_pairs
    } else {
        (sim.n_bonds() as f64 * kept_pairs as f64 / kept_bonds as f64).round() as usize
    };
    Ok((pairs, floaters))
}

/// Phase 5, equilibrium: cycles at σ0 under the slow servo to the equilibrium ratio with the
/// walls within 1%; stiffening and friction rearrange a few grains, and any new floater goes
/// too, round after round (at most `ROUNDS`). A cylinder cut from its block keeps its grains,
/// as the thesis' cut does: the cut unloads the packing and the walls load it again, which
/// leaves an eighth of its grains below 3 contacts, through and through; removing them took
/// its interior porosity from the block's 0.39 to 0.46 (docs/generation.md).
pub(super) fn equilibrium_phase(
    set: &Setup,
    sim: &mut Simulation,
    run: &mut Run,
    (scale, mut removed, pairs): (f64, usize, usize),
    (mut late, mut offset, (mut fewest, mut stalled)): (u32, [f64; 3], (Option<usize>, u32)),
) -> Result<Settled> {
    let spec = run.spec;
    loop {
        let at = |offset: [f64; 3]| At::Equilibrium {
            scale,
            removed,
            pairs,
            late,
            offset,
            fewest,
            stalled,
        };
        let (stress, ratio) = settle(
            sim,
            &set.slow,
            run,
            "equilibrium",
            spec.isotropic_stress,
            (spec.equilibrium_ratio, 0.01),
            offset,
            &at,
        )?;
        offset = [0.0; 3];
        let f = floaters_by(sim, set.rule)?;
        if !f.is_empty() {
            if debug() {
                eprintln!("late floaters (round {late}): {}", f.len());
            }
            (fewest, stalled) = late_count(f.len(), fewest, stalled);
            if stalled >= STALL {
                // the count no longer falls: the packing creeps and each removal feeds it; the
                // floaters stay, loose, in a specimen at equilibrium
                eprintln!(
                    "generation: {} late floaters kept as loose grains: {STALL} rounds in a row found no fewer than {}",
                    f.len(),
                    fewest.unwrap_or(0)
                );
            }
        }
        if f.is_empty() || stalled >= STALL {
            return Ok(Settled {
                stress,
                ratio,
                scale,
                removed,
                pairs,
            });
        }
        if late + 1 == ROUNDS {
            return Err(Error::NotConverged {
                stage: "generation".into(),
                message: format!("{} floaters are left after {ROUNDS} rounds of removal at equilibrium", f.len()),
            });
        }
        removed += f.len();
        sim.remove_particles(&f)?;
        late += 1;
    }
}

/// Phase 6, report: porosity and coordination of the specimen, the stress in its interior
/// sphere against the walls', the bonded fraction, steps and time per phase.
pub(super) fn report(sim: &Simulation, set: &Setup, run: &Run, settled: Settled) -> Result<GenerateReport> {
    let spec = run.spec;
    let Settled {
        stress,
        ratio,
        scale,
        removed,
        pairs,
    } = settled;
    let (a, b, rc) = extent(&spec.shape, &set.own(&sim.walls()?));
    let (region, dimensions) = match spec.shape {
        Shape::Box { .. } => (measure::Region::Box { min: a, max: b }, (b - a).to_array()),
        Shape::Cylinder { .. } => (measure::Region::cylinder(a, rc, b.z - a.z), [rc, b.z - a.z, 0.0]),
    };
    let grains = crate::measure::grains(sim)?;
    let states: Vec<u32> = sim.bonds()?.iter().map(|b| b.state).collect();
    let count = |s: u32| states.iter().filter(|&&x| x == s).count();
    let bonds_removed = count(crate::engine::layout::BOND_REMOVED);
    let bonds_intact = count(crate::engine::layout::BOND_INTACT);
    let contacts = crate::measure::pair_contacts(sim)?;
    let cp: Vec<(usize, usize)> = contacts.iter().map(|c| (c.i, c.j)).collect();
    let porosity = measure::porosity(&region, &grains, &cp);
    let (coordination, mech) = measure::coordination_of(&grains, &cp);
    let m = spec.material.radius;
    let interior = match interior_sphere(&spec.shape, (a, b, rc), (m[0] + m[1]) * scale) {
        Some((center, radius)) => {
            let res: Vec<DVec3> = sim.forces()?.iter().map(|f| f.force).collect();
            let sphere = measure::Region::Sphere { center, radius };
            let mm = measure::measure_region(&sphere, &grains, &contacts, &res);
            Some(Interior {
                center: center.to_array(),
                radius,
                particles: mm.particles,
                porosity: mm.porosity,
                stress: [0, 1, 2].map(|k| mm.stress.col(k)[k]),
                walls: match spec.shape {
                    Shape::Box { .. } => stress,
                    Shape::Cylinder { .. } => [stress[0], stress[0], stress[1]],
                },
            })
        }
        None => None,
    };
    Ok(GenerateReport {
        particles_placed: run.full.len(),
        particles: grains.iter().filter(|g| !g.removed).count(),
        floaters_removed: removed,
        cut_away: run.full.len() - removed - grains.iter().filter(|g| !g.removed).count(),
        loose: cut_floaters(sim)?.len(),
        contacts: cp.len(),
        bonds: bonds_intact,
        bonds_removed,
        bonds_broken: sim.n_bonds() - bonds_removed - bonds_intact,
        bonded_fraction: if pairs == 0 { 0.0 } else { sim.n_bonds() as f64 / pairs as f64 },
        porosity,
        coordination,
        mechanical_coordination: mech,
        bonded_clusters: {
            let bonds: Vec<(usize, usize)> = sim
                .bonds()?
                .iter()
                .filter(|b| b.state == crate::engine::layout::BOND_INTACT)
                .map(|b| (b.i as usize, b.j as usize))
                .collect();
            measure::bonded_clusters(&grains, &bonds)
        },
        stress,
        unbalanced_ratio: ratio,
        steps: run.steps,
        seconds: run.seconds(),
        phases: run.phases.clone(),
        dimensions,
        radius_scale: scale,
        interior,
    })
}
