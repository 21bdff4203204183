//! Values against their allowed ranges: errors name the file, the field's full path and the
//! range. The material's laws check their own parameters (`model`).

use super::schema::*;
use crate::error::{Error, Result};
use crate::model::Material;
use glam::DVec3;
use serde::Deserialize;
use std::path::Path;

pub(super) struct Ctx<'a> {
    pub file: &'a str,
}

impl Ctx<'_> {
    pub fn err(&self, field: &str, msg: impl Into<String>) -> Error {
        Error::scenario(self.file, field, msg)
    }
    /// The model's checks (`model::Invalid`), named in this file.
    fn named(&self, r: std::result::Result<(), crate::model::Invalid>) -> Result<()> {
        r.map_err(|e| self.err(&e.field, e.message))
    }
    pub fn positive(&self, field: &str, v: f64) -> Result<()> {
        self.named(crate::model::Invalid::positive(field, v))
    }
    pub fn range(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
        self.named(crate::model::Invalid::range(field, v, lo, hi))
    }
    /// Finite, > 0 and within the kernels' range (`model::limits`).
    pub fn bounded(&self, field: &str, v: f64, range: (f64, f64)) -> Result<()> {
        self.named(crate::model::Invalid::bounded(field, v, range))
    }
    /// Three finite numbers within ±`max`.
    pub fn within3(&self, field: &str, v: [f64; 3], max: f64) -> Result<DVec3> {
        self.named(crate::model::Invalid::within(field, v, max))?;
        Ok(DVec3::from_array(v))
    }
    pub fn finite3(&self, field: &str, v: [f64; 3]) -> Result<DVec3> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(DVec3::from_array(v))
        } else {
            Err(self.err(field, format!("must be three finite numbers (got {v:?})")))
        }
    }
    pub fn box3(&self, field: &str, lo: DVec3, hi: DVec3) -> Result<()> {
        if hi.x > lo.x && hi.y > lo.y && hi.z > lo.z {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!(
                    "max must exceed min in x, y and z (min {:?}, max {:?})",
                    lo.to_array(),
                    hi.to_array()
                ),
            ))
        }
    }
    pub fn unit3(&self, field: &str, v: [f64; 3]) -> Result<DVec3> {
        let d = self.finite3(field, v)?;
        // scaled by its largest component first: [1e308, 0, 0] is a direction too, and its
        // length would overflow
        let big = d.abs().max_element();
        if !(big > 0.0) || (d / big).length() * big < 1e-12 {
            return Err(self.err(field, "must be a non-zero direction"));
        }
        Ok((d / big).normalize())
    }
}

/// A material by name: built-in, or a material file (what `spall calibrate` writes) by path
/// (`"path/to/file.json"`, relative to the scenario) or by name (`"castlegate-calibrated"`:
/// `materials/castlegate-calibrated.json` beside the scenario, else in $SPALL_MATERIALS).
fn named_material(cx: &Ctx, field: &str, name: &str) -> Result<Material> {
    if let Some(m) = Material::named(name) {
        return Ok(m);
    }
    let dir = Path::new(cx.file).parent().unwrap_or(Path::new("."));
    let candidates: Vec<std::path::PathBuf> = if name.ends_with(".json") {
        vec![dir.join(name)]
    } else {
        let mut c = vec![dir.join("materials").join(format!("{name}.json"))];
        if let Some(env) = std::env::var_os("SPALL_MATERIALS") {
            c.push(Path::new(&env).join(format!("{name}.json")));
        }
        c
    };
    let Some(path) = candidates.iter().find(|p| p.is_file()) else {
        return Err(cx.err(
            field,
            format!(
                "unknown material '{name}' (built-in: {}; no material file at {})",
                Material::NAMES.join(", "),
                candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" or ")
            ),
        ));
    };
    material_file(path).map_err(|e| cx.err(field, format!("material file {}: {e}", path.display())))
}

/// The material of a material file: `{ "name": .., "material": { fields, optionally "base":
/// a built-in name }, .. }` (the rest, e.g. a calibration's record, is for the reader).
pub fn material_file(path: &Path) -> Result<Material> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text))
        .map_err(|e| Error::scenario(path.display().to_string(), "(syntax)", e.to_string()))?;
    let spec = match v.get("material") {
        Some(serde_json::Value::Object(m)) => {
            if let Some(b) = m.get("base").and_then(|b| b.as_str()) {
                if Material::named(b).is_none() {
                    return Err(Error::scenario(
                        path.display().to_string(),
                        "material.base",
                        format!(
                            "a material file's base must be built-in ({}), not '{b}'",
                            Material::NAMES.join(", ")
                        ),
                    ));
                }
            }
            MaterialSpec::Fields(m.clone())
        }
        _ => {
            return Err(Error::scenario(
                path.display().to_string(),
                "material",
                "a material file holds an object \"material\" of the material's fields",
            ))
        }
    };
    let fname = path.display().to_string();
    resolve_material(&Ctx { file: &fname }, &spec)
}

/// `over` laid onto `base`: objects merge key by key, anything else replaces. An object of one
/// key naming another variant than the base's (`"contact": { "hertz": .. }` on a linear base)
/// replaces it whole.
fn merge_json(base: &mut serde_json::Value, over: serde_json::Value) {
    use serde_json::Value;
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            let other_variant = b.len() == 1 && o.len() == 1 && !o.keys().all(|k| b.contains_key(k));
            if other_variant {
                *b = o;
                return;
            }
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge_json(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

pub(super) fn resolve_material(cx: &Ctx, spec: &MaterialSpec) -> Result<Material> {
    let m = match spec {
        MaterialSpec::Named(name) => named_material(cx, "material", name)?,
        MaterialSpec::Fields(map) => {
            let mut map = map.clone();
            let base = match map.remove("base") {
                None => Material::default(),
                Some(serde_json::Value::String(name)) => named_material(cx, "material.base", &name)?,
                Some(v) => return Err(cx.err("material.base", format!("must be a material name (got {v})"))),
            };
            let mut merged = serde_json::to_value(&base).map_err(|e| cx.err("material", e.to_string()))?;
            merge_json(&mut merged, serde_json::Value::Object(map));
            let mut track = serde_path_to_error::Track::new();
            Material::deserialize(serde_path_to_error::Deserializer::new(&merged, &mut track)).map_err(|e| {
                let path = track.path().to_string();
                let field = if path == "." || path.is_empty() {
                    "material".to_string()
                } else {
                    format!("material.{path}")
                };
                cx.err(&field, e.to_string())
            })?
        }
    };
    m.validate("material").map_err(|e| cx.err(&e.field, e.message))?;
    Ok(m)
}

/// Servo settings in range, the one that is not named (`FIELD.relax`, ...).
fn servo(cx: &Ctx, field: &str, s: &crate::servo::ServoSettings) -> Result<()> {
    match s.out_of_range() {
        Some((name, why)) => Err(cx.err(&format!("{field}.{name}"), why)),
        None => Ok(()),
    }
}

/// The generation settings of a `generate` scenario, validated.
pub(super) fn generate_spec(cx: &Ctx, g: &GenerateScenario) -> Result<crate::generate::GenerateSpec> {
    let material = resolve_material(cx, &g.material)?;
    let sec = &g.generate;
    cx.bounded("generate.isotropic_stress", sec.isotropic_stress, (1e-3, 1e10))?;
    // at least 4 R_max across (the generation's own limit), at most 2 km (the fixed-point range)
    let across = 4.0 * material.radius[1];
    match sec.shape {
        crate::generate::Shape::Box { size } => {
            for (k, v) in size.iter().enumerate() {
                cx.range(&format!("generate.shape.box.size[{k}]"), *v, across, 2e3)?;
            }
        }
        crate::generate::Shape::Cylinder { radius, height } => {
            cx.range("generate.shape.cylinder.radius", radius, 0.5 * across, 1e3)?;
            cx.range("generate.shape.cylinder.height", height, across, 2e3)?;
        }
    }
    let mut spec = crate::generate::GenerateSpec::new(material, sec.shape, sec.isotropic_stress, g.seed);
    if let Some(p) = sec.porosity {
        cx.range("generate.porosity", p, 0.3, 0.8)?;
        spec.porosity = p;
    }
    if let Some(r) = sec.equilibrium_ratio {
        cx.range("generate.equilibrium_ratio", r, 1e-4, 0.5)?;
        spec.equilibrium_ratio = r;
    }
    if let Some(m) = sec.max_steps {
        if m == 0 {
            return Err(cx.err("generate.max_steps", "must be at least 1"));
        }
        spec.max_steps = m;
    }
    if g.checkpoint_every == Some(0) {
        return Err(cx.err("checkpoint_every", "must be at least 1"));
    }
    if let Some(m) = g.checkpoint_minutes {
        cx.range("checkpoint_minutes", m, 0.0, 1e6)?;
    }
    if let Some(sv) = sec.servo {
        servo(cx, "generate.servo", &sv)?;
        spec.servo = sv;
    }
    if let Some(k) = sec.wall_stiffness {
        cx.bounded("generate.wall_stiffness", k, crate::model::limits::WALL_STIFFNESS)?;
        spec.wall_stiffness = Some(k);
    }
    if let Some(b) = sec.friction_after_bonds {
        spec.friction_after_bonds = b;
    }
    if let Some(m) = sec.block_margin {
        match sec.shape {
            crate::generate::Shape::Cylinder { .. } => cx.range("generate.block_margin", m, 0.0, 1e3)?,
            crate::generate::Shape::Box { .. } => {
                return Err(cx.err("generate.block_margin", "only a cylinder is cut from a block (the shape is a box)"))
            }
        }
        if spec.friction_after_bonds {
            return Err(cx.err(
                "generate.block_margin",
                "a cylinder is cut from its block in the default order only: leave out friction_after_bonds",
            ));
        }
        spec.block_margin = Some(m);
    }
    let n = crate::generate::placed_estimate(&spec);
    if n > crate::generate::MAX_PLACED {
        return Err(cx.err(
            "generate.shape",
            format!(
                "the shape with radii {:e}-{:e} m places about {n:.2e} grains (at most {:.0e}): a smaller specimen or larger grains",
                spec.material.radius[0],
                spec.material.radius[1],
                crate::generate::MAX_PLACED
            ),
        ));
    }
    Ok(spec)
}

/// A triaxial programme's settings in range and its specimen a cylinder with two platens.
pub(super) fn triaxial(cx: &Ctx, sc: TriaxialScenario, path: &Path) -> Result<super::TriaxialJob> {
    let t = &sc.triaxial;
    if t.confining.is_empty() {
        return Err(cx.err("triaxial.confining", "give at least one confining stress σ3 [Pa] (0 for a UCS)"));
    }
    for (k, &s3) in t.confining.iter().enumerate() {
        cx.range(&format!("triaxial.confining[{k}]"), s3, 0.0, 1e9)?;
    }
    cx.range("triaxial.strain_rate", t.strain_rate, 1e-6, crate::model::limits::STRAIN_RATE)?;
    cx.range("triaxial.axial_strain_max", t.axial_strain_max, 1e-5, 0.5)?;
    cx.range("triaxial.stop_after_drop", t.stop_after_drop, 0.01, 1.0)?;
    cx.range("triaxial.consolidation_tolerance", t.consolidation_tolerance, 1e-4, 0.5)?;
    cx.range("triaxial.consolidation_steps", t.consolidation_steps as f64, 1.0, 1e9)?;
    cx.range("triaxial.history_every", t.history_every as f64, 1.0, 1e7)?;
    cx.range("triaxial.steps_per_submit", t.steps_per_submit as f64, 1.0, 10_000.0)?;
    servo(cx, "triaxial.servo", &t.servo)?;
    if let Some(m) = &t.material {
        material_edit(cx, "triaxial.material", m)?;
    }
    if let Some(d) = &t.density_scaling {
        cx.range("triaxial.density_scaling.time_step", d.time_step, 1e-12, 1e-2)?;
    }
    let (source, _) = cylinder_source(cx, "triaxial.specimen", &t.specimen, path)?;
    Ok(super::TriaxialJob {
        scenario: sc,
        source,
        file: path.to_path_buf(),
    })
}

/// The range each number of a programme's material edit may take (`bond_radius_max`: the α
/// range's upper end); a calibration's parameter ranges are held to the same.
pub(crate) const EDIT_LIMITS: &[(&str, f64, f64)] = &[
    ("contact_modulus", 1e3, 1e13),
    ("friction", 0.0, 100.0),
    ("contact_stiffness_ratio", 1e-3, 1e3),
    ("bond_stiffness_ratio", 1e-3, 1e3),
    ("bond_modulus", 1e3, 1e13),
    ("bonded_fraction", 1e-3, 1.0),
    ("bond_radius_max", 1e-3, 10.0),
    ("bond_strength_scale", 1e-3, 1e3),
    ("bond_normal_strength", 1.0, 1e30),
    ("bond_shear_strength", 1.0, 1e30),
    ("crushing_strength", 1.0, 1e30),
    ("crushing_porosity_min", 0.0, 0.99),
    ("crushing_porosity_radius", 0.5, 10.0),
];

/// The range of `name` in [`EDIT_LIMITS`].
pub(crate) fn edit_limit(name: &str) -> Option<(f64, f64)> {
    EDIT_LIMITS.iter().find(|l| l.0 == name).map(|l| (l.1, l.2))
}

/// A programme's material edit in range.
fn material_edit(cx: &Ctx, field: &str, m: &MaterialEdit) -> Result<()> {
    for (name, v) in [
        ("contact_modulus", m.contact_modulus),
        ("friction", m.friction),
        ("contact_stiffness_ratio", m.contact_stiffness_ratio),
        ("bond_stiffness_ratio", m.bond_stiffness_ratio),
        ("bond_modulus", m.bond_modulus),
        ("bonded_fraction", m.bonded_fraction),
    ] {
        if let (Some(v), Some((lo, hi))) = (v, edit_limit(name)) {
            cx.range(&format!("{field}.{name}"), v, lo, hi)?;
        }
    }
    if let Some([a0, a1]) = m.bond_radius_multiplier {
        let (lo, hi) = edit_limit("bond_radius_max").unwrap_or((1e-3, 10.0));
        cx.range(&format!("{field}.bond_radius_multiplier[0]"), a0, 0.0, hi)?;
        cx.range(&format!("{field}.bond_radius_multiplier[1]"), a1, a0.max(lo), hi)?;
    }
    for (name, v) in [
        ("bond_strength_scale", m.bond_strength_scale),
        ("bond_normal_strength", m.bond_normal_strength),
        ("bond_shear_strength", m.bond_shear_strength),
        ("crushing_strength", m.crushing_strength),
        ("crushing_porosity_min", m.crushing_porosity_min),
        ("crushing_porosity_radius", m.crushing_porosity_radius),
    ] {
        if let (Some(v), Some((lo, hi))) = (v, edit_limit(name)) {
            cx.range(&format!("{field}.{name}"), v, lo, hi)?;
        }
    }
    if m.bond_normal_strength.is_some() != m.bond_shear_strength.is_some() {
        return Err(cx.err(field, "give bond_normal_strength and bond_shear_strength together"));
    }
    Ok(())
}

/// A programme's cylinder specimen (`field`): the file named, checked to be a cylinder with two
/// platens, or a generate scenario with a cylinder shape; with the specimen's radius.
fn cylinder_source(cx: &Ctx, field: &str, spec: &SpecimenSpec, path: &Path) -> Result<(super::SpecimenSource, f64)> {
    let base = path.parent().unwrap_or(Path::new("."));
    let rel = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { base.join(p) };
    Ok(match spec {
        SpecimenSpec::Generate(g) => {
            let full = rel(&g.generate);
            let gfield = format!("{field}.generate");
            let job = generate_job(cx, &gfield, &full)?;
            let crate::generate::Shape::Cylinder { radius, .. } = job.spec.shape else {
                return Err(cx.err(
                    &gfield,
                    format!("{} is not a generate scenario with a cylinder shape", full.display()),
                ));
            };
            (super::SpecimenSource::Generate(job), radius)
        }
        SpecimenSpec::File(p) => {
            let full = rel(p);
            let st = state_file(cx, field, &full)?;
            let (cylinder, platens) = cylinder_walls(&st).ok_or_else(|| {
                cx.err(
                    field,
                    format!(
                        "{} is not a cylinder specimen: it needs one cylinder wall and two platens across its axis (a generate scenario with a cylinder shape makes one); it has {} walls",
                        full.display(),
                        st.header.walls
                    ),
                )
            })?;
            let walls: Vec<crate::engine::layout::GpuWall> = bytemuck::pod_collect_to_vec(st.section("walls")?);
            let radius = crate::engine::layout::from_fixed(walls[cylinder].radius_hi, walls[cylinder].radius_lo);
            (
                super::SpecimenSource::File {
                    state: Box::new(st),
                    cylinder,
                    platens,
                },
                radius,
            )
        }
    })
}

/// Measurement rings `rings` × `width` wide from the hole's wall reach no further than `reach`
/// (a ring beyond the specimen holds no grain to measure).
fn rings_fit(cx: &Ctx, field: &str, (hole, rings, width): (f64, usize, f64), reach: f64, what: &str) -> Result<()> {
    let end = hole + rings as f64 * width;
    if end > reach {
        return Err(cx.err(
            field,
            format!("{rings} ring(s) of {width} m from the hole's wall ({hole} m) reach {end} m, beyond {what} ({reach} m)"),
        ));
    }
    Ok(())
}

/// A hole along a cylinder's axis: at most 0.4 of its radius.
fn hole_in_cylinder(cx: &Ctx, field: &str, hole: f64, radius: f64) -> Result<()> {
    cx.bounded(field, hole, crate::model::limits::RADIUS)?;
    if hole > radius / 2.5 {
        return Err(cx.err(
            field,
            format!("{hole} m is more than 0.4 of the specimen's radius {radius} m: too thin a wall to measure a profile in or to test"),
        ));
    }
    Ok(())
}

/// Risnes' hollow disk: settings in range, a cylinder specimen whose hole fits.
pub(super) fn hollow_disk(cx: &Ctx, sc: HollowDiskScenario, path: &Path) -> Result<super::HollowDiskJob> {
    let h = &sc.hollow_disk;
    cx.range("hollow_disk.outer_stress", h.outer_stress, 1e3, 1e9)?;
    if let Some(a) = &h.analytic {
        cx.range("hollow_disk.analytic.cohesion", a.cohesion, 0.0, 1e9)?;
        cx.range("hollow_disk.analytic.friction_angle", a.friction_angle, 0.0, 80.0)?;
    }
    if let Some(rw) = h.ring_width {
        cx.bounded("hollow_disk.ring_width", rw, crate::model::limits::RADIUS)?;
    }
    if let Some(n) = h.rings {
        cx.range("hollow_disk.rings", n as f64, 1.0, 200.0)?;
    }
    cx.range("hollow_disk.equilibrium_ratio", h.equilibrium_ratio, 1e-5, 0.5)?;
    if let Some(n) = h.checkpoint_every {
        cx.range("hollow_disk.checkpoint_every", n as f64, 1.0, 1e10)?;
    }
    cx.range("hollow_disk.checkpoint_minutes", h.checkpoint_minutes, 0.0, 1e6)?;
    cx.range("hollow_disk.max_steps", h.max_steps as f64, 1.0, 1e9)?;
    cx.range("hollow_disk.steps_per_submit", h.steps_per_submit as f64, 1.0, 10_000.0)?;
    servo(cx, "hollow_disk.servo", &h.servo)?;
    let (source, radius) = cylinder_source(cx, "hollow_disk.specimen", &h.specimen, path)?;
    hole_in_cylinder(cx, "hollow_disk.hole_radius", h.hole_radius, radius)?;
    if let Some(rw) = h.ring_width {
        rings_fit(
            cx,
            "hollow_disk.ring_width",
            (h.hole_radius, h.rings.unwrap_or(1), rw),
            radius,
            "the disk's radius",
        )?;
    }
    Ok(super::HollowDiskJob {
        scenario: sc,
        source,
        file: path.to_path_buf(),
    })
}

/// The thick-walled cylinder test: settings in range, a cylinder specimen whose hole fits.
pub(super) fn twc(cx: &Ctx, sc: TwcScenario, path: &Path) -> Result<super::TwcJob> {
    let t = &sc.twc;
    cx.range("twc.pressure_step", t.pressure_step, 1e3, 1e9)?;
    cx.range("twc.max_pressure", t.max_pressure, t.pressure_step, 1e9)?;
    cx.range("twc.equilibrium_ratio", t.equilibrium_ratio, 1e-5, 0.5)?;
    if let Some(n) = t.checkpoint_every {
        cx.range("twc.checkpoint_every", n as f64, 1.0, 1e10)?;
    }
    cx.range("twc.checkpoint_minutes", t.checkpoint_minutes, 0.0, 1e6)?;
    cx.range("twc.stage_steps", t.stage_steps as f64, 1.0, 1e9)?;
    cx.range("twc.collapse_strain_jump", t.collapse_strain_jump, 1.5, 1e6)?;
    cx.range("twc.steps_per_submit", t.steps_per_submit as f64, 1.0, 10_000.0)?;
    servo(cx, "twc.servo", &t.servo)?;
    let (source, radius) = cylinder_source(cx, "twc.specimen", &t.specimen, path)?;
    hole_in_cylinder(cx, "twc.hole_radius", t.hole_radius, radius)?;
    Ok(super::TwcJob {
        scenario: sc,
        source,
        file: path.to_path_buf(),
    })
}

/// A specimen's cylinder wall and its two platens (bottom: normal against the axis, top: along).
pub fn cylinder_walls(st: &crate::state::State) -> Option<(usize, [usize; 2])> {
    use crate::engine::layout::{GpuWall, WALL_CYLINDER};
    let walls: Vec<GpuWall> = bytemuck::pod_collect_to_vec(st.section("walls").ok()?);
    let walls = &walls[..st.header.walls.min(walls.len())];
    // the walls in use (a cylinder cut from a block keeps the block's six, disabled, first)
    let live: Vec<usize> = (0..walls.len()).filter(|&k| walls[k].enabled != 0).collect();
    let cylinders: Vec<usize> = live.iter().copied().filter(|&k| walls[k].kind == WALL_CYLINDER).collect();
    let [c] = cylinders[..] else { return None };
    let axis = glam::Vec3::from_array(walls[c].n);
    let along = |k: usize| glam::Vec3::from_array(walls[k].n).dot(axis);
    let bottom = live.iter().copied().find(|&k| k != c && along(k) < -0.999)?;
    let top = live.iter().copied().find(|&k| k != c && along(k) > 0.999)?;
    Some((c, [bottom, top]))
}

/// The slab's six box walls from a specimen's state: (min corner, max corner), `None` unless it
/// has six planes in the order x-, x+, y-, y+, z-, z+.
pub fn box_extent(st: &crate::state::State) -> Option<(DVec3, DVec3)> {
    use crate::engine::layout::{GpuWall, WALL_PLANE};
    let walls: Vec<GpuWall> = bytemuck::pod_collect_to_vec(st.section("walls").ok()?);
    if st.header.walls != 6 || walls.len() < 6 || walls[..6].iter().any(|w| w.kind != WALL_PLANE) {
        return None;
    }
    let p = |k: usize| crate::engine::layout::from_fixed3(walls[k].p_hi, walls[k].p_lo);
    for (k, w) in walls[..6].iter().enumerate() {
        let want = [-1.0f32, 1.0][k % 2];
        if (w.n[k / 2] - want).abs() > 1e-6 {
            return None;
        }
    }
    Some((DVec3::new(p(0).x, p(2).y, p(4).z), DVec3::new(p(1).x, p(3).y, p(5).z)))
}

/// An elastic wellbore's settings in range; its specimen a box whose hole fits.
pub(super) fn wellbore(cx: &Ctx, sc: WellboreScenario, path: &Path) -> Result<super::WellboreJob> {
    let w = &sc.wellbore;
    for (k, name) in ["σH", "σh", "σv"].iter().enumerate() {
        cx.range(&format!("wellbore.stress[{k}]"), w.stress[k], 0.0, 1e9)
            .map_err(|e| match e {
                Error::Scenario { file, field, message } => Error::Scenario {
                    file,
                    field,
                    message: format!("{message} ({name})"),
                },
                e => e,
            })?;
    }
    cx.bounded("wellbore.hole_radius", w.hole_radius, crate::model::limits::RADIUS)?;
    if let Some(rw) = w.ring_width {
        cx.bounded("wellbore.ring_width", rw, crate::model::limits::RADIUS)?;
    }
    cx.range("wellbore.rings", w.rings as f64, 1.0, 50.0)?;
    if let Some(m) = &w.material {
        material_edit(cx, "wellbore.material", m)?;
    }
    cx.range("wellbore.sector_deg", w.sector_deg, 1.0, 45.0)?;
    cx.range("wellbore.poisson", w.poisson, 0.0, 0.5)?;
    cx.range("wellbore.equilibrium_ratio", w.equilibrium_ratio, 1e-5, 0.5)?;
    if let Some(n) = w.checkpoint_every {
        cx.range("wellbore.checkpoint_every", n as f64, 1.0, 1e10)?;
    }
    cx.range("wellbore.checkpoint_minutes", w.checkpoint_minutes, 0.0, 1e6)?;
    cx.range("wellbore.max_steps", w.max_steps as f64, 1.0, 1e9)?;
    cx.range("wellbore.steps_per_submit", w.steps_per_submit as f64, 1.0, 10_000.0)?;
    servo(cx, "wellbore.servo", &w.servo)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let rel = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { base.join(p) };
    // the slab's smaller side across the hole, to check the hole against
    let (specimen, side) = match &w.specimen {
        SpecimenSpec::Generate(g) => {
            let full = rel(&g.generate);
            let job = generate_job(cx, "wellbore.specimen.generate", &full)?;
            match job.spec.shape {
                crate::generate::Shape::Box { size } => (Err(job), size[0].min(size[1])),
                _ => {
                    return Err(cx.err(
                        "wellbore.specimen.generate",
                        format!("{} does not generate a box (slab)", full.display()),
                    ))
                }
            }
        }
        SpecimenSpec::File(p) => {
            let full = rel(p);
            let st = state_file(cx, "wellbore.specimen", &full)?;
            let (lo, hi) = box_extent(&st).ok_or_else(|| {
                cx.err(
                    "wellbore.specimen",
                    format!("{} is not a box specimen (six walls x-, x+, y-, y+, z-, z+)", full.display()),
                )
            })?;
            let side = (hi.x - lo.x).min(hi.y - lo.y);
            (Ok(Box::new(st)), side)
        }
    };
    if w.hole_radius > 0.25 * side {
        return Err(cx.err(
            "wellbore.hole_radius",
            format!(
                "{} m is more than a quarter of the slab's smaller side {side} m: the walls would sit within 2 hole radii of the axis, where Kirsch's field has not decayed",
                w.hole_radius
            ),
        ));
    }
    if let Some(rw) = w.ring_width {
        rings_fit(
            cx,
            "wellbore.ring_width",
            (w.hole_radius, w.rings, rw),
            0.5 * side,
            "half the slab's smaller side",
        )?;
    }
    Ok(super::WellboreJob {
        scenario: sc,
        specimen,
        file: path.to_path_buf(),
    })
}

/// The specimen file a programme names (`field`), a missing one named by its field.
fn state_file(cx: &Ctx, field: &str, full: &Path) -> Result<crate::state::State> {
    crate::state::State::load(full).map_err(|e| match e {
        Error::Io { .. } => cx.err(field, e.to_string()),
        e => e,
    })
}

/// The generate scenario a programme makes its specimen with (`field`).
fn generate_job(cx: &Ctx, field: &str, full: &Path) -> Result<Box<super::GenerateJob>> {
    match super::load_job(full).map_err(|e| match e {
        Error::Io { .. } => cx.err(field, e.to_string()),
        e => e,
    })? {
        super::Job::Generate(job) => Ok(job),
        _ => Err(cx.err(field, format!("{} is not a generate scenario", full.display()))),
    }
}

/// A drilling job's settings in range; its specimen a box whose hole (and flaws) fit.
pub(super) fn drilling(cx: &Ctx, sc: DrillingScenario, path: &Path) -> Result<super::DrillingJob> {
    let d = &sc.drilling;
    for k in 0..3 {
        cx.range(&format!("drilling.stress[{k}]"), d.stress[k], 0.0, 1e9)?;
    }
    cx.bounded("drilling.hole_radius", d.hole_radius, crate::model::limits::RADIUS)?;
    cx.range("drilling.ramp_steps", d.ramp_steps as f64, 0.0, 1e9)?;
    cx.range("drilling.ramp_stages", d.ramp_stages as f64, 1.0, 1000.0)?;
    if d.ramp_steps > 0 && d.ramp_steps < d.ramp_stages as u64 {
        return Err(cx.err(
            "drilling.ramp_steps",
            format!(
                "{} steps cannot hold {} stages: give at least one step a stage (or 0 for no ramp)",
                d.ramp_steps, d.ramp_stages
            ),
        ));
    }
    cx.range("drilling.equilibrium_ratio", d.equilibrium_ratio, 1e-5, 0.5)?;
    cx.range("drilling.max_steps", d.max_steps as f64, 1.0, 1e10)?;
    cx.range("drilling.history_every", d.history_every as f64, 1.0, 1e7)?;
    cx.range("drilling.steps_per_submit", d.steps_per_submit as f64, 1.0, 10_000.0)?;
    servo(cx, "drilling.servo", &d.servo)?;
    if let Some(m) = &d.material {
        material_edit(cx, "drilling.material", m)?;
    }
    for (k, f) in d.flaws.iter().enumerate() {
        cx.range(&format!("drilling.flaws[{k}].theta_deg"), f.theta_deg, -360.0, 360.0)?;
        cx.bounded(&format!("drilling.flaws[{k}].length"), f.length, crate::model::limits::RADIUS)?;
        cx.bounded(&format!("drilling.flaws[{k}].width"), f.width, crate::model::limits::RADIUS)?;
    }
    if let Some(n) = d.vtk_every {
        cx.range("drilling.vtk_every", n as f64, 1.0, 1e9)?;
    }
    if let Some(n) = d.checkpoint_every {
        cx.range("drilling.checkpoint_every", n as f64, 1.0, 1e10)?;
    }
    cx.range("drilling.checkpoint_minutes", d.checkpoint_minutes, 0.0, 1e6)?;
    if let Some(b) = d.analysis.bin {
        cx.bounded("drilling.analysis.bin", b, crate::model::limits::RADIUS)?;
    }
    if let Some(s) = d.analysis.sector_deg {
        cx.range("drilling.analysis.sector_deg", s, 1.0, 90.0)?;
    }
    if let Some(e) = d.analysis.extent {
        cx.bounded("drilling.analysis.extent", e, crate::model::limits::RADIUS)?;
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let rel = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { base.join(p) };
    let (specimen, lo, hi) = match &d.specimen {
        SpecimenSpec::Generate(g) => {
            let full = rel(&g.generate);
            let job = generate_job(cx, "drilling.specimen.generate", &full)?;
            match job.spec.shape {
                crate::generate::Shape::Box { size } => (Err(job), DVec3::ZERO, DVec3::from_array(size)),
                _ => {
                    return Err(cx.err(
                        "drilling.specimen.generate",
                        format!("{} does not generate a box (slab)", full.display()),
                    ))
                }
            }
        }
        SpecimenSpec::File(p) => {
            let full = rel(p);
            let st = state_file(cx, "drilling.specimen", &full)?;
            let (lo, hi) = box_extent(&st).ok_or_else(|| {
                cx.err(
                    "drilling.specimen",
                    format!("{} is not a box specimen (six walls x-, x+, y-, y+, z-, z+)", full.display()),
                )
            })?;
            (Ok(Box::new(st)), lo, hi)
        }
    };
    if let Some(hc) = d.hole_center {
        cx.finite3("drilling.hole_center", [hc[0], hc[1], 0.0])?;
    }
    let c = d.hole_center.map_or(0.5 * (lo + hi).truncate(), glam::DVec2::from_array);
    if d.hole_center.is_some() && !(c.x > lo.x && c.x < hi.x && c.y > lo.y && c.y < hi.y) {
        return Err(cx.err(
            "drilling.hole_center",
            format!(
                "({:e}, {:e}) m is outside the slab, x in [{:e}, {:e}] and y in [{:e}, {:e}] m",
                c.x, c.y, lo.x, hi.x, lo.y, hi.y
            ),
        ));
    }
    // the hole, its flaws included, inside the slab with a hole radius to spare
    // a flaw is a slot `length` out from the wall and `width` across: its far corners lie at
    // √((R + L)² + (w/2)²) from the axis
    let reach = d
        .flaws
        .iter()
        .map(|f| (d.hole_radius + f.length).hypot(0.5 * f.width))
        .fold(d.hole_radius, f64::max);
    let room = (c.x - lo.x).min(hi.x - c.x).min(c.y - lo.y).min(hi.y - c.y);
    if reach + d.hole_radius > room {
        return Err(cx.err(
            "drilling.hole_radius",
            format!(
                "the hole (radius {} m, flaws to {reach} m) at ({}, {}) leaves less than a hole radius to the slab's walls ({room} m from its axis)",
                d.hole_radius, c.x, c.y
            ),
        ));
    }
    Ok(super::DrillingJob {
        scenario: sc,
        specimen,
        file: path.to_path_buf(),
    })
}
