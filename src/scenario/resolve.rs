//! A validated scenario resolved into engine inputs: particles (from a specimen, a CSV, a list
//! or a generated dense box), walls, groups, the time step, regions, the servo's walls.

use super::schema::*;
use super::validate::{resolve_material, Ctx};
use crate::error::{Error, Result};
use crate::model::limits;
use crate::model::*;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// A scenario resolved into engine inputs.
pub struct Resolved {
    pub scenario: Scenario,
    pub file: PathBuf,
    pub particles: Vec<ParticleInit>,
    pub walls: Vec<WallInit>,
    pub config: SimConfig,
    /// Group names by index (index 0 = the default, unnamed group).
    pub group_names: Vec<String>,
    /// Measurement regions of the history, by name.
    pub regions: Vec<(String, crate::measure::Region)>,
    /// The specimen the particles come from (its state is restored instead of a new start).
    pub specimen: Option<crate::state::State>,
}

/// Particles of a state file in the caller's order (positions, radii, velocities, groups).
pub fn state_particles(state: &crate::state::State) -> Result<Vec<ParticleInit>> {
    use crate::engine::layout::*;
    let raw: Vec<GpuParticle> = bytemuck::pod_collect_to_vec(state.section("particles")?);
    let order: Vec<u32> = bytemuck::pod_collect_to_vec(state.section("order")?);
    let n = state.header.particles;
    if order.len() != n || raw.len() < n {
        return Err(Error::corrupt("state file", "particle arrays do not match the header's count"));
    }
    let mut out = vec![ParticleInit::new(DVec3::ZERO, 1.0); n];
    for (k, &u) in order.iter().enumerate() {
        let p = &raw[k];
        let mut pi = ParticleInit::new(from_fixed3(p.pos_hi, p.pos_lo), p.radius as f64);
        pi.vel = DVec3::from_array(p.vel.map(|v| v as f64));
        pi.spin = DVec3::from_array(p.spin.map(|v| v as f64));
        pi.group = (p.flags >> GROUP_SHIFT) & 0xFF;
        *out.get_mut(u as usize)
            .ok_or_else(|| Error::corrupt("state file", "bad order map"))? = pi;
    }
    Ok(out)
}

pub(super) fn resolve(sc: Scenario, path: &Path) -> Result<Resolved> {
    let file = path.display().to_string();
    let cx = Ctx { file: &file };
    let material = resolve_material(&cx, &sc.material)?;
    if sc.steps == 0 {
        return Err(cx.err("steps", "must be at least 1"));
    }
    if sc.steps_per_submit == 0 || sc.steps_per_submit > 100_000 {
        return Err(cx.err("steps_per_submit", format!("must be in [1, 100000] (got {})", sc.steps_per_submit)));
    }
    if sc.output.history_every == 0 {
        return Err(cx.err("output.history_every", "must be at least 1"));
    }
    let (group_names, groups) = resolve_groups(&cx, &sc)?;
    let (particles, specimen) = resolve_particles(&cx, &sc, path, &group_names)?;
    let walls = resolve_walls(&cx, &sc, &particles, &material)?;
    let time_step = resolve_time_step(&cx, &sc)?;
    let regions = resolve_output(&cx, &sc, &particles, &group_names)?;
    let gravity = cx.within3("gravity", sc.gravity, limits::GRAVITY)?;
    let config = SimConfig {
        material,
        gravity,
        time_step,
        skin: sc.skin,
        steps_per_submit: sc.steps_per_submit,
        initial_entries_per_particle: 2.0,
        groups,
        seed: sc.seed,
    };
    let n_walls = specimen.as_ref().map_or(walls.len(), |s| s.header.walls);
    if let Some(sv) = &sc.servo {
        if let Some((name, why)) = sv.settings.out_of_range() {
            return Err(cx.err(&format!("servo.settings.{name}"), why));
        }
        match &sv.kind {
            ServoKind::Box { first_wall, stress } => {
                if first_wall.checked_add(6).is_none_or(|end| end > n_walls) {
                    return Err(cx.err(
                        "servo.box.first_wall",
                        format!(
                            "needs six walls from {first_wall} on ({n_walls} walls: at most {})",
                            n_walls.saturating_sub(6)
                        ),
                    ));
                }
                for (k, v) in stress.iter().enumerate() {
                    cx.range(&format!("servo.box.stress[{k}]"), *v, 0.0, 1e10)?;
                }
            }
            ServoKind::Cylinder {
                wall,
                platens,
                pressure,
                axial,
            } => {
                for (field, w) in [("wall", *wall), ("platens[0]", platens[0]), ("platens[1]", platens[1])] {
                    if w >= n_walls {
                        return Err(cx.err(
                            &format!("servo.cylinder.{field}"),
                            format!("wall {w} does not exist ({n_walls} walls)"),
                        ));
                    }
                }
                if platens[0] == platens[1] || platens.contains(wall) {
                    return Err(cx.err(
                        "servo.cylinder.platens",
                        format!("must be two walls other than each other and the cylinder wall {wall} (got {platens:?})"),
                    ));
                }
                cx.range("servo.cylinder.pressure", *pressure, 0.0, 1e10)?;
                match axial {
                    crate::servo::AxialControl::Stress(s) => cx.range("servo.cylinder.axial.stress", *s, 0.0, 1e10)?,
                    crate::servo::AxialControl::StrainRate(r) => cx.range("servo.cylinder.axial.strain_rate", *r, -1e3, 1e3)?,
                }
            }
        }
    }
    if let Some(c) = sc.checkpoint_every {
        if c == 0 || c % sc.output.history_every != 0 {
            return Err(cx.err(
                "checkpoint_every",
                format!(
                    "must be a positive multiple of output.history_every = {} (got {c})",
                    sc.output.history_every
                ),
            ));
        }
    }
    if let Some(m) = sc.checkpoint_minutes {
        cx.range("checkpoint_minutes", m, 0.0, 1e6)?;
    }
    Ok(Resolved {
        scenario: sc,
        file: path.to_path_buf(),
        particles,
        walls,
        config,
        group_names,
        regions,
        specimen,
    })
}

/// The groups: index 0 is the default, unnamed group; their names and motions by index.
fn resolve_groups(cx: &Ctx, sc: &Scenario) -> Result<(Vec<String>, Vec<GroupMotion>)> {
    // groups: index 0 is the default group
    let mut group_names = vec![String::new()];
    let mut groups = vec![GroupMotion::Free];
    for (name, g) in &sc.groups {
        if name.is_empty() {
            return Err(cx.err("groups", "a group name must not be empty"));
        }
        let field = format!("groups.{name}");
        let motion = match (g.fixed, g.velocity) {
            (true, Some(_)) => return Err(cx.err(&field, "give either \"fixed\": true or a \"velocity\", not both")),
            (true, None) => GroupMotion::Driven(DVec3::ZERO),
            (false, Some(v)) => GroupMotion::Driven(cx.within3(&format!("{field}.velocity"), v, limits::SPEED)?),
            (false, None) => GroupMotion::Free,
        };
        group_names.push(name.clone());
        groups.push(motion);
    }
    if groups.len() > crate::engine::layout::MAX_GROUPS {
        return Err(cx.err(
            "groups",
            format!(
                "at most {} groups (got {})",
                crate::engine::layout::MAX_GROUPS - 1,
                groups.len() - 1
            ),
        ));
    }
    Ok((group_names, groups))
}

/// The particles, from a specimen (whose state is returned too), a CSV, a list or a dense box.
fn resolve_particles(
    cx: &Ctx,
    sc: &Scenario,
    path: &Path,
    group_names: &[String],
) -> Result<(Vec<ParticleInit>, Option<crate::state::State>)> {
    let group_index = |name: &Option<String>, field: &str| -> Result<u32> {
        match name {
            None => Ok(0),
            Some(n) => group_names
                .iter()
                .position(|g| g == n)
                .map(|i| i as u32)
                .ok_or_else(|| cx.err(field, format!("group '{n}' is not defined under \"groups\""))),
        }
    }; // particles
    let base = path.parent().unwrap_or(Path::new("."));
    let mut specimen = None;
    let particles: Vec<ParticleInit> = match &sc.particles {
        ParticleSource::Specimen(p) => {
            let full = if p.is_absolute() { p.clone() } else { base.join(p) };
            let st = crate::state::State::load(&full).map_err(|e| match e {
                Error::Io { .. } => cx.err("particles.specimen", e.to_string()),
                e => e,
            })?;
            if !sc.walls.is_empty() {
                return Err(cx.err("walls", "a specimen brings its own walls: leave \"walls\" out"));
            }
            if !matches!(&sc.material, MaterialSpec::Fields(m) if m.is_empty()) {
                return Err(cx.err("material", "a specimen brings its own material: leave \"material\" out"));
            }
            if !sc.groups.is_empty() {
                return Err(cx.err("groups", "a specimen brings its own groups: leave \"groups\" out"));
            }
            let ps = state_particles(&st)?;
            specimen = Some(st);
            ps
        }
        ParticleSource::Csv(p) => {
            let full = if p.is_absolute() { p.clone() } else { base.join(p) };
            let rows = read_particle_csv(&full).map_err(|e| match e {
                Error::Io { .. } => cx.err("particles.csv", e.to_string()),
                e => e,
            })?;
            let mut out = Vec::with_capacity(rows.len());
            for (mut pi, group) in rows {
                if let Some((g, line)) = group {
                    pi.group = group_names.iter().position(|n| *n == g).ok_or_else(|| Error::Csv {
                        path: full.clone(),
                        line,
                        message: format!(
                            "group '{g}' is not defined under \"groups\" in {} (defined: {})",
                            cx.file,
                            if group_names.len() > 1 {
                                group_names[1..].join(", ")
                            } else {
                                "none".into()
                            }
                        ),
                    })? as u32;
                }
                out.push(pi);
            }
            out
        }
        ParticleSource::List(list) => {
            let mut out = Vec::with_capacity(list.len());
            for (k, p) in list.iter().enumerate() {
                let f = format!("particles.list[{k}]");
                cx.bounded(&format!("{f}.radius"), p.radius, limits::RADIUS)?;
                let mut pi = ParticleInit::new(cx.within3(&format!("{f}.pos"), p.pos, limits::POSITION)?, p.radius);
                pi.vel = cx.within3(&format!("{f}.vel"), p.vel, limits::SPEED)?;
                pi.spin = cx.within3(&format!("{f}.spin"), p.spin, limits::SPIN)?;
                pi.group = group_index(&p.group, &format!("{f}.group"))?;
                out.push(pi);
            }
            out
        }
        ParticleSource::DenseBox(d) => {
            if d.count == 0 || d.count > 50_000_000 {
                return Err(cx.err("particles.dense_box.count", format!("must be in [1, 50000000] (got {})", d.count)));
            }
            cx.bounded("particles.dense_box.radius[0]", d.radius[0], limits::RADIUS)?;
            cx.bounded("particles.dense_box.radius[1]", d.radius[1], limits::RADIUS)?;
            if !(d.radius[1] >= d.radius[0]) {
                return Err(cx.err(
                    "particles.dense_box.radius",
                    format!("must be [min, max] with max >= min (got {:?})", d.radius),
                ));
            }
            cx.range("particles.dense_box.solid_fraction", d.solid_fraction, 0.01, 0.6)?;
            let o = cx.within3("particles.dense_box.origin", d.origin, limits::POSITION)?;
            let (mut ps, _) = crate::pack::dense_cube(d.count, d.radius[0], d.radius[1], d.solid_fraction, sc.seed);
            for p in ps.iter_mut() {
                p.pos += o;
            }
            ps
        }
    };
    if particles.is_empty() {
        return Err(cx.err("particles", "no particles given"));
    }
    Ok((particles, specimen))
}

/// The walls; a box makes six planes (or the pairs `faces` names). Their stiffness defaults to
/// the stiffest particle's normal stiffness under the material's contact law.
fn resolve_walls(cx: &Ctx, sc: &Scenario, particles: &[ParticleInit], material: &Material) -> Result<Vec<WallInit>> {
    let kp_max = particles
        .iter()
        .map(|p| material.contact.particle_normal_stiffness(p.radius))
        .fold(0.0, f64::max); // walls
    let mut walls = Vec::new();
    for (k, w) in sc.walls.iter().enumerate() {
        let f = format!("walls[{k}]");
        let kn = w.stiffness.unwrap_or(kp_max);
        cx.bounded(&format!("{f}.stiffness"), kn, limits::WALL_STIFFNESS)?;
        let ks = w.shear_stiffness.unwrap_or(kn);
        cx.bounded(&format!("{f}.shear_stiffness"), ks, limits::WALL_STIFFNESS)?;
        cx.range(&format!("{f}.friction"), w.friction, 0.0, 100.0)?;
        let vel = cx.within3(&format!("{f}.velocity"), w.velocity, limits::SPEED)?;
        let mut add = |shape: WallShape, velocity: DVec3, radial: f64| {
            walls.push(WallInit {
                shape,
                velocity,
                radial_velocity: radial,
                normal_stiffness: kn,
                shear_stiffness: ks,
                friction: w.friction,
            });
        };
        match &w.geometry {
            WallGeometry::Plane { point, normal } => {
                let p = cx.within3(&format!("{f}.plane.point"), *point, limits::POSITION)?;
                let n = cx.unit3(&format!("{f}.plane.normal"), *normal)?;
                add(WallShape::Plane { point: p, normal: n }, vel, 0.0);
            }
            WallGeometry::Cylinder { point, axis, radius } => {
                let p = cx.within3(&format!("{f}.cylinder.point"), *point, limits::POSITION)?;
                let a = cx.unit3(&format!("{f}.cylinder.axis"), *axis)?;
                cx.bounded(&format!("{f}.cylinder.radius"), *radius, (limits::RADIUS.0, limits::POSITION))?;
                cx.range(&format!("{f}.radial_velocity"), w.radial_velocity, -limits::SPEED, limits::SPEED)?;
                add(
                    WallShape::Cylinder {
                        point: p,
                        axis: a,
                        radius: *radius,
                    },
                    vel,
                    w.radial_velocity,
                );
            }
            WallGeometry::Box { .. } | WallGeometry::BoxFit { .. } => {
                let (lo, hi) = match &w.geometry {
                    WallGeometry::Box { min, max } => (
                        cx.within3(&format!("{f}.box.min"), *min, limits::POSITION)?,
                        cx.within3(&format!("{f}.box.max"), *max, limits::POSITION)?,
                    ),
                    WallGeometry::BoxFit { margin } => {
                        cx.range(&format!("{f}.box_fit.margin"), *margin, 0.0, 1e3)?;
                        let mut lo = DVec3::splat(f64::MAX);
                        let mut hi = DVec3::splat(f64::MIN);
                        for p in particles {
                            lo = lo.min(p.pos - DVec3::splat(p.radius));
                            hi = hi.max(p.pos + DVec3::splat(p.radius));
                        }
                        (lo - DVec3::splat(*margin), hi + DVec3::splat(*margin))
                    }
                    _ => unreachable!(),
                };
                cx.box3(&format!("{f}.box"), lo, hi)?;
                let rate = match w.strain_rate {
                    StrainRate::Same(r) => DVec3::splat(r),
                    StrainRate::PerAxis(r) => DVec3::from_array(r),
                };
                if !rate.is_finite() || rate.abs().max_element() > limits::STRAIN_RATE {
                    return Err(cx.err(
                        &format!("{f}.strain_rate"),
                        format!(
                            "must be finite and within ±{:e} 1/s (got {:?})",
                            limits::STRAIN_RATE,
                            rate.to_array()
                        ),
                    ));
                }
                let faces = w.faces.clone().unwrap_or_else(|| "xyz".into());
                if faces.is_empty() || faces.chars().any(|c| !"xyz".contains(c)) {
                    return Err(cx.err(&format!("{f}.faces"), format!("must list axes from \"xyz\" (got \"{faces}\")")));
                }
                let half = (hi - lo) * 0.5;
                for (j, mut b) in box_walls(lo, hi, kn).into_iter().enumerate() {
                    let axis = j / 2;
                    if !faces.contains(["x", "y", "z"][axis]) {
                        continue;
                    }
                    let inward = if j % 2 == 0 { 1.0 } else { -1.0 };
                    let mut v = DVec3::ZERO;
                    v[axis] = inward * rate[axis] * half[axis];
                    b.velocity = v + vel;
                    b.shear_stiffness = ks;
                    b.friction = w.friction;
                    walls.push(b);
                }
            }
        }
    }
    if walls.len() > crate::engine::layout::MAX_WALLS {
        return Err(cx.err(
            "walls",
            format!(
                "at most {} walls (a box counts 6; got {})",
                crate::engine::layout::MAX_WALLS,
                walls.len()
            ),
        ));
    }
    Ok(walls)
}

/// The time step: automatic (a safety factor on the critical step, SPEC §7) or fixed.
fn resolve_time_step(cx: &Ctx, sc: &Scenario) -> Result<TimeStep> {
    let time_step = match &sc.time_step {
        None => TimeStep::Auto { safety: 0.8, max: 1e-3 },
        Some(TimeStepSpec::Fixed(dt)) => {
            cx.bounded("time_step.fixed", *dt, limits::TIME_STEP)?;
            TimeStep::Fixed(*dt)
        }
        Some(TimeStepSpec::Auto { safety, max }) => {
            cx.range("time_step.auto.safety", *safety, 1e-3, 1.0)?;
            cx.bounded("time_step.auto.max", *max, limits::TIME_STEP)?;
            TimeStep::Auto {
                safety: *safety,
                max: *max,
            }
        }
    };
    Ok(time_step)
}

/// The history's outputs: the skin, tracked particles, group forces, and the measurement
/// regions by name.
fn resolve_output(
    cx: &Ctx,
    sc: &Scenario,
    particles: &[ParticleInit],
    group_names: &[String],
) -> Result<Vec<(String, crate::measure::Region)>> {
    if let Some(s) = sc.skin {
        cx.bounded("skin", s, (1e-12, 1.0))?;
    }
    for (k, &t) in sc.output.track.iter().enumerate() {
        if t >= particles.len() {
            return Err(cx.err(
                &format!("output.track[{k}]"),
                format!("particle {t} does not exist (0..{})", particles.len()),
            ));
        }
    }
    for (k, g) in sc.output.group_forces.iter().enumerate() {
        if !group_names.iter().skip(1).any(|n| n == g) {
            return Err(cx.err(
                &format!("output.group_forces[{k}]"),
                format!("group '{g}' is not defined under \"groups\""),
            ));
        }
    }
    let mut regions = Vec::new();
    for (k, r) in sc.output.regions.iter().enumerate() {
        let f = format!("output.regions[{k}]");
        if r.name.is_empty() || !r.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(cx.err(
                &format!("{f}.name"),
                format!("must be a non-empty name of letters, digits, '_' or '-' (got '{}')", r.name),
            ));
        }
        if regions.iter().any(|(n, _)| n == &r.name) {
            return Err(cx.err(&format!("{f}.name"), format!("region '{}' is defined twice", r.name)));
        }
        let region = match &r.shape {
            RegionShape::Sphere { center, radius } => {
                cx.positive(&format!("{f}.sphere.radius"), *radius)?;
                crate::measure::Region::Sphere {
                    center: cx.finite3(&format!("{f}.sphere.center"), *center)?,
                    radius: *radius,
                }
            }
            RegionShape::Box { min, max } => {
                let lo = cx.finite3(&format!("{f}.box.min"), *min)?;
                let hi = cx.finite3(&format!("{f}.box.max"), *max)?;
                cx.box3(&format!("{f}.box"), lo, hi)?;
                crate::measure::Region::Box { min: lo, max: hi }
            }
        };
        regions.push((r.name.clone(), region));
    }
    Ok(regions)
}

/// A particle read from a CSV file, with its group's name and the line that named it, if any.
pub type CsvParticle = (ParticleInit, Option<(String, usize)>);

/// Reads `x,y,z,radius[,vx,vy,vz][,group]` rows (header required, SI units; the `csv` crate
/// reads them, so quoted fields are fine). Errors name the file and the line.
pub fn read_particle_csv(path: &Path) -> Result<Vec<CsvParticle>> {
    let csv_err = |line: u64, message: String| Error::Csv {
        path: path.to_path_buf(),
        line: line as usize,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| match e.into_kind() {
            csv::ErrorKind::Io(io) => Error::io(path, io),
            other => csv_err(1, format!("{other:?}")),
        })?;
    let mut records = reader.records().filter(|r| !matches!(r, Ok(rec) if rec.iter().all(str::is_empty)));
    let line_of = |e: &csv::Error| e.position().map_or(0, |p| p.line());
    let header = match records.next() {
        None => return Err(csv_err(1, "empty file: expected a header x,y,z,radius".into())),
        Some(r) => r.map_err(|e| csv_err(line_of(&e), e.to_string()))?,
    };
    let cols: Vec<String> = header.iter().map(|c| c.to_lowercase()).collect();
    let header_line = header.position().map_or(1, |p| p.line());
    let find = |name: &str| cols.iter().position(|c| c == name);
    let (ix, iy, iz, ir) = match (find("x"), find("y"), find("z"), find("radius")) {
        (Some(a), Some(b), Some(c), Some(d)) => (a, b, c, d),
        _ => {
            return Err(csv_err(
                header_line,
                format!("header must name the columns x, y, z and radius (got '{}')", cols.join(",")),
            ))
        }
    };
    let vel = match (find("vx"), find("vy"), find("vz")) {
        (Some(a), Some(b), Some(c)) => Some((a, b, c)),
        _ => None,
    };
    let ig = find("group");
    let mut out = Vec::new();
    for rec in records {
        let rec = rec.map_err(|e| csv_err(line_of(&e), e.to_string()))?;
        let n = rec.position().map_or(0, |p| p.line());
        if rec.len() < cols.len() {
            return Err(csv_err(n, format!("expected {} columns, found {}", cols.len(), rec.len())));
        }
        let num = |k: usize| -> Result<f64> {
            rec[k]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| csv_err(n, format!("column '{}' is not a finite number: '{}'", cols[k], &rec[k])))
        };
        let r = num(ir)?;
        if !(r >= limits::RADIUS.0 && r <= limits::RADIUS.1) {
            return Err(csv_err(
                n,
                format!("radius must be in [{:e}, {}] m (got {r:e})", limits::RADIUS.0, limits::RADIUS.1),
            ));
        }
        let pos = DVec3::new(num(ix)?, num(iy)?, num(iz)?);
        if pos.abs().max_element() > limits::POSITION {
            return Err(csv_err(
                n,
                format!("position {:?} is beyond ±{} m", pos.to_array(), limits::POSITION),
            ));
        }
        let mut p = ParticleInit::new(pos, r);
        if let Some((a, b, c)) = vel {
            p.vel = DVec3::new(num(a)?, num(b)?, num(c)?);
            if p.vel.abs().max_element() > limits::SPEED {
                return Err(csv_err(
                    n,
                    format!("velocity {:?} is beyond ±{:e} m/s", p.vel.to_array(), limits::SPEED),
                ));
            }
        }
        let g = ig.map(|k| rec[k].to_string()).filter(|s| !s.is_empty());
        out.push((p, g.map(|g| (g, n as usize))));
    }
    if out.is_empty() {
        return Err(csv_err(header_line + 1, "no particle rows".into()));
    }
    Ok(out)
}
