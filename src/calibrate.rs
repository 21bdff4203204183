//! Calibration: the micro-parameters that give a specimen the macro-properties of a rock.
//!
//! The thesis calibrates by hand, one triaxial at a time (its section 4.7): E_c until E
//! matches, k_n/k_s until ν matches, the bond strengths until the peak matches, μ until φ
//! matches. `spall calibrate` does that in the same order, then refines every parameter jointly:
//!
//! 1. **One to one.** Each target is paired with the parameter that governs it (E ↔ E_c,
//!    ν ↔ k_n/k_s, UCS or a peak or c ↔ the bond strengths, φ ↔ μ, residual ↔ σ_crush, ...;
//!    `PAIRS`). In that order, each pair takes a Newton step in the logarithm of its parameter
//!    on a prior sensitivity, then (where that is not enough, `STAGE_RUNS`) a secant step
//!    through the two runs; a step that makes its target worse is not kept. Each of these runs
//!    moves one parameter alone, so it also measures that parameter's column of the Jacobian of
//!    every target. A target whose parameter sits at an end of its range with the target still
//!    beyond it is not reachable within the ranges; the report says so with the closest value.
//!    So is a target that does not respond to its parameter: doubled or halved (or more), the
//!    parameter moved it by less than a quarter of its tolerance (the quick Castlegate
//!    cylinder's UCS against the bond strengths, its bonds too few to carry the failure). The
//!    joint stage leaves such a target out rather than chase it. A file may give its own pairs
//!    instead (`"pairs"`: the order to take them, with priors), or have them measured
//!    (`"pairing": "measured"`): a first round moves each parameter alone by ×2 and pairs
//!    each target with the parameter that moved it most (`measured_pairs`), its runs giving the
//!    joint stage its Jacobian.
//! 2. **Round again.** The one-to-one steps once more, in the same order, from the best run and
//!    on the slopes the runs measured, as the thesis goes round its order by hand; each step
//!    starts from the run before it (at most `REFINE_SWEEPS` sweeps, ending at one that takes
//!    no step).
//! 3. **Jointly.** While a reachable target is off, a Levenberg–Marquardt iteration on every
//!    parameter at once: the Jacobian from the first stage's runs (columns it did not give by
//!    forward differences, one round run in parallel), updated by Broyden's rule after each
//!    step, the damping raised on a step that does not lower the cost and lowered on one that
//!    does (a step changes no parameter by more than `MAX_FACTOR`; cutting that further after a
//!    failed step, a per-parameter trust region, turned the direction of the next step and
//!    failed the synthetic truth: the damping alone shortens it). The couplings the first
//!    stage ignores (k_n/k_s changes E as much as ν on the quick Castlegate cylinder, E_c
//!    changes ν) are what this stage is for. It stops when every
//!    reachable target is within tolerance, after `JOINT_FAILS` steps in a row that do not
//!    help (the closest the ranges and the response's noise allow), or when the budget is spent.
//!
//! A strength measured on a test that stopped at its axial-strain cap with the stress still
//! rising is the last stress, not a failure peak: the report marks such a UCS or peak as a lower
//! bound, and φ and c fitted through such stresses as not from failure peaks (`capped_tests`).
//!
//! Residuals are scaled by their tolerance, r = (measured − target) / (tolerance · |target|)
//! for moduli and strengths, and (measured − target) / tolerance for ν and φ (absolute
//! tolerances); a target is within tolerance at |r| ≤ 1.
//!
//! Each run is an ordinary triaxial programme (`spall run`) on the same specimen with the
//! parameters as a material edit (`triaxial.material`), in OUT/runs/run-NNN, run through the
//! sweep's executor (`--jobs`; `--emit-slurm` writes a round for a cluster, whose last step
//! resumes the calibration). Everything the calibration decides is a function of the runs'
//! results, so the same inputs on the same adapter give the same parameters bitwise, whatever
//! `--jobs`, and a resumed calibration reuses the runs it finds done.
//!
//! On one packing the calibration is exact for that specimen, not for the material: at 2,400
//! grains one packing's E and φ differ from the next one's by more than a lab's tolerances
//! (docs/validation.md). `"seeds": [1, 2, 3]` makes the base's generated specimen once per
//! seed (OUT/specimen-seed-S) and measures every run on each (OUT/runs/run-NNN-seed-S): the
//! targets are judged on the means over the specimens, φ and c on one Mohr–Coulomb fit through
//! every specimen's peaks, as a lab fits its envelope through every sample's; the spread (the
//! specimens' sample standard deviation) is logged beside each.
//!
//! The result, OUT/material.json, is a material file: the specimen's material with the
//! calibrated parameters, the specimen and the properties measured on it recorded beside it.
//! Scenarios use it by path or by name (`"material": "castlegate-calibrated"` finds
//! `materials/castlegate-calibrated.json` beside the scenario).

use crate::error::{Error, Result};
use crate::model::Material;
use crate::scenario::MaterialEdit;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs at most per one-to-one pair.
pub const STAGE_RUNS: usize = 2;
/// The largest change of a parameter in one step: a factor of this.
pub const MAX_FACTOR: f64 = 4.0;
/// The forward difference of the joint stage's Jacobian, in ln(parameter).
pub const JACOBIAN_STEP: f64 = 0.15;
/// Joint steps in a row that do not lower the cost before the calibration stops.
pub const JOINT_FAILS: usize = 3;
/// Sweeps of the one-to-one steps between the stages, at most (`refine`).
pub const REFINE_SWEEPS: usize = 3;

/// A calibration file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    #[serde(default)]
    pub name: String,
    /// A triaxial scenario: the specimen, the confinements, the loading.
    pub base: PathBuf,
    pub targets: Vec<TargetSpec>,
    /// The micro-parameters the calibration may change, by name (`PARAMETERS`).
    pub parameters: serde_json::Map<String, Value>,
    #[serde(default)]
    pub budget: BudgetSpec,
    /// The name of the material file written (default: the calibration file's stem).
    #[serde(default)]
    pub material_name: Option<String>,
    /// Calibrate on the mean of several packings: the base's generated specimen made once per
    /// seed, every run measured on each, the targets judged on the means (φ and c from one fit
    /// through every specimen's peaks). Default: the base's one specimen.
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// The one-to-one stage's pairs, in the order they are taken, in place of the thesis'
    /// (`PAIRS`): for a specimen on which another parameter governs a target (the bonded
    /// fraction the UCS, say). Targets left out join in the joint stage only.
    #[serde(default)]
    pub pairs: Option<Vec<PairSpec>>,
    /// "measured": before the one-to-one stage a round moves each parameter alone by a factor
    /// of two from the start, and each target is paired with the parameter that moved it most
    /// (in tolerances), one parameter per target, taken in the thesis' order of the targets;
    /// that round's runs also give the joint stage its Jacobian. "thesis" (the default): the
    /// thesis' order, `PAIRS`.
    #[serde(default)]
    pub pairing: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// A target's property.
    pub property: String,
    /// σ3 [Pa] of the target, where the property has targets at several (default: the lowest
    /// not already paired).
    #[serde(default)]
    pub confinement: Option<f64>,
    /// One of the calibration's parameters; each serves one target.
    pub parameter: String,
    /// The prior sensitivity of the target to ln(parameter): d ln(value) / d ln(p) for a
    /// relative target, d value / d ln(p) for ν and φ [degrees]; its sign is the direction.
    /// Default: the thesis order's prior where it lists the pair.
    #[serde(default)]
    pub sensitivity: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// One of `PROPERTIES`.
    pub property: String,
    /// σ3 [Pa] of the test it is measured on (one of the base's confinements): for young,
    /// poisson, peak, residual and post_peak_modulus; ucs is at 0, φ and c over every test.
    #[serde(default)]
    pub confinement: Option<f64>,
    /// The value: Pa for moduli and strengths, degrees for φ, none for ν.
    pub value: f64,
    /// Relative (0.05: 5%) for moduli and strengths, absolute for ν and φ [degrees].
    pub tolerance: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// [lo, hi], 0 < lo < hi.
    pub range: [f64; 2],
    /// Where to start (default: the specimen's value, within the range).
    #[serde(default)]
    pub start: Option<f64>,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BudgetSpec {
    /// Runs at most: parameter sets tried, each a triaxial programme on every specimen.
    #[serde(default = "default_runs")]
    pub runs: usize,
    /// No new round starts after this many seconds.
    #[serde(default)]
    pub wall_clock_s: Option<f64>,
}

fn default_runs() -> usize {
    40
}

impl Default for BudgetSpec {
    fn default() -> Self {
        BudgetSpec {
            runs: default_runs(),
            wall_clock_s: None,
        }
    }
}

/// The macro-properties a target may name.
pub const PROPERTIES: [&str; 8] = [
    "young",
    "poisson",
    "ucs",
    "peak",
    "cohesion",
    "friction_angle",
    "residual",
    "post_peak_modulus",
];

/// The micro-parameters a calibration may change (the fields of `triaxial.material`, with
/// α_max for the α range).
pub const PARAMETERS: [&str; 11] = [
    "contact_modulus",
    "contact_stiffness_ratio",
    "bond_modulus",
    "bond_stiffness_ratio",
    "bond_strength_scale",
    "bond_normal_strength",
    "bond_shear_strength",
    "bonded_fraction",
    "bond_radius_max",
    "friction",
    "crushing_strength",
];

/// Per property, in the thesis' order: the parameters that govern it, first choice first,
/// with the prior sensitivity of the property to ln(parameter) (d ln(value) / d ln(p) for a
/// relative target, d value / d ln(p) for ν and φ), measured on the quick Castlegate cylinder.
const PAIRS: &[(&str, &[(&str, f64)])] = &[
    ("young", &[("contact_modulus", 0.5), ("bond_modulus", 0.3)]),
    ("poisson", &[("contact_stiffness_ratio", 0.05), ("bond_stiffness_ratio", 0.03)]),
    (
        "ucs",
        &[
            ("bond_strength_scale", 0.5),
            ("bond_normal_strength", 0.3),
            ("bond_shear_strength", 0.3),
            ("bonded_fraction", 0.5),
            ("bond_radius_max", 0.5),
        ],
    ),
    (
        "peak",
        &[
            ("bond_strength_scale", 0.3),
            ("bond_normal_strength", 0.2),
            ("bond_shear_strength", 0.2),
            ("bonded_fraction", 0.3),
            ("friction", 0.2),
        ],
    ),
    (
        "cohesion",
        &[
            ("bond_strength_scale", 0.5),
            ("bond_normal_strength", 0.3),
            ("bond_shear_strength", 0.3),
            ("bonded_fraction", 0.5),
        ],
    ),
    ("friction_angle", &[("friction", 5.0)]),
    ("residual", &[("crushing_strength", 0.3), ("friction", 0.3)]),
    ("post_peak_modulus", &[("bond_modulus", 0.3), ("bond_stiffness_ratio", -0.2)]),
];

fn relative(property: &str) -> bool {
    !matches!(property, "poisson" | "friction_angle")
}

/// A checked target.
#[derive(Clone, Debug, Serialize)]
pub struct Target {
    pub property: String,
    pub confinement: Option<f64>,
    pub value: f64,
    pub tolerance: f64,
}

impl Target {
    pub fn label(&self) -> String {
        match self.confinement {
            Some(c) => format!("{} at σ3 = {} MPa", self.property, c / 1e6),
            None => self.property.clone(),
        }
    }
    fn residual(&self, m: f64) -> f64 {
        if relative(&self.property) {
            (m - self.value) / (self.tolerance * self.value.abs())
        } else {
            (m - self.value) / self.tolerance
        }
    }
    /// The quantity the one-to-one stage solves in: ln for a relative target.
    fn g(&self, m: f64) -> f64 {
        if relative(&self.property) {
            m.max(1e-300).ln()
        } else {
            m
        }
    }
    fn units(&self, m: f64) -> String {
        match self.property.as_str() {
            "poisson" => format!("{m:.3}"),
            "friction_angle" => format!("{m:.2}°"),
            "young" | "post_peak_modulus" => format!("{:.3} GPa", m / 1e9),
            _ => format!("{:.3} MPa", m / 1e6),
        }
    }
}

/// A checked parameter.
#[derive(Clone, Debug, Serialize)]
pub struct Param {
    pub name: String,
    pub range: [f64; 2],
    pub start: f64,
}

/// A calibration made concrete: the file checked, the base loaded, the specimen's material.
pub struct Calibration {
    pub file: PathBuf,
    pub name: String,
    pub material_name: String,
    base: Value,
    pub confining: Vec<f64>,
    pub targets: Vec<Target>,
    pub params: Vec<Param>,
    pub budget: BudgetSpec,
    /// The specimen file, or the generate scenario that makes it into OUT/specimen.
    specimen: std::result::Result<PathBuf, PathBuf>,
    /// The seeds the generated specimen is made with, one specimen each (OUT/specimen-seed-S);
    /// empty: the base's one specimen.
    pub seeds: Vec<u64>,
    /// The specimen's own material, before the base's edit (none when it is generated: read
    /// once it exists). A run's edit, the base's with the parameters set, applies to it.
    material: Option<Material>,
    base_edit: MaterialEdit,
    /// Where the one-to-one pairs come from.
    pairing: Pairing,
}

/// Where a calibration's one-to-one pairs come from.
#[derive(Clone, Debug)]
enum Pairing {
    /// The thesis' order (`PAIRS`).
    Thesis,
    /// The file's own list (`"pairs"`).
    File(Vec<Pair>),
    /// A measuring round (`"pairing": "measured"`).
    Measured,
}

impl Calibration {
    /// The one-to-one pairs (target index, parameter index, prior sensitivity), in order: the
    /// file's own, or the thesis' (`pairing`); none yet where the measuring round finds them.
    pub fn pairing(&self) -> Vec<Pair> {
        match &self.pairing {
            Pairing::Thesis => pairing(&self.targets, &self.params),
            Pairing::File(ps) => ps.clone(),
            Pairing::Measured => Vec::new(),
        }
    }
    /// The pairs in words: "ucs ← bonded_fraction, …", and whose order they are.
    pub fn pairing_text(&self) -> String {
        if matches!(self.pairing, Pairing::Measured) {
            return format!(
                "measured: a first round of {} runs, each parameter alone ×2, pairs each target with the parameter that moves it most",
                self.params.len()
            );
        }
        self.pairs_text(&self.pairing())
    }
    /// `ps` in words.
    fn pairs_text(&self, ps: &[Pair]) -> String {
        let list: Vec<String> = ps
            .iter()
            .map(|&(t, p, _)| format!("{} ← {}", self.targets[t].label(), self.params[p].name))
            .collect();
        let whose = match self.pairing {
            Pairing::Measured => "measured",
            Pairing::File(_) => "the file's",
            Pairing::Thesis => "the thesis'",
        };
        if list.is_empty() {
            match self.pairing {
                Pairing::Measured => "none (the measuring round paired no target, or did not finish)".into(),
                _ => format!("none ({whose} order pairs no target with these parameters)"),
            }
        } else {
            format!("{} ({whose} order)", list.join(", "))
        }
    }
}

/// Whether `path` holds a calibration file (an object with `base` and `targets`).
pub fn is_calibration_file(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(t.strip_prefix('\u{feff}').unwrap_or(&t)).ok())
        .is_some_and(|v| v.get("base").is_some() && v.get("targets").is_some())
}

/// Reads and checks a calibration file: every error names the field, the value and what is
/// allowed.
pub fn load(file: &Path) -> Result<Calibration> {
    let fname = file.display().to_string();
    let err = |field: &str, m: String| Error::scenario(&fname, field, m);
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    let mut track = serde_path_to_error::Track::new();
    let v: Value = serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text)).map_err(|e| err("(syntax)", e.to_string()))?;
    let cf = CalibrationFile::deserialize(serde_path_to_error::Deserializer::new(&v, &mut track)).map_err(|e| {
        let p = track.path().to_string();
        err(if p.is_empty() || p == "." { "(calibration)" } else { &p }, e.to_string())
    })?;
    let base = crate::sweep::load_base(file, &cf.base)?;
    let job = {
        // the base as the runs will read it, checked
        let tmp = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir(), e))?;
        let p = tmp.path().join("base.json");
        std::fs::write(&p, base.to_string()).map_err(|e| Error::io(&p, e))?;
        match crate::scenario::load_job(&p) {
            Ok(crate::scenario::Job::Triaxial(t)) => t,
            Ok(_) => return Err(err("base", format!("{} is not a triaxial scenario", cf.base.display()))),
            Err(e) => return Err(err("base", format!("{}: {e}", cf.base.display()))),
        }
    };
    let t = &job.scenario.triaxial;
    let confining = t.confining.clone();
    let base_edit = t.material.unwrap_or_default();
    // the specimen's material: read from its file, or (for the parameters' starts only) the one
    // its generation will give it; a generated specimen's own is read once it is made
    let (specimen, material, own) = match (&job.source, base["triaxial"]["specimen"].clone()) {
        (crate::scenario::SpecimenSource::File { state, .. }, Value::String(p)) => (
            Ok(PathBuf::from(p)),
            Some(state.header.material.clone()),
            material_with(&state.header.material, &base_edit),
        ),
        (crate::scenario::SpecimenSource::Generate(g), spec) => {
            let p = spec["generate"].as_str().map(PathBuf::from).unwrap_or_else(|| g.file.clone());
            (Err(p), None, material_with(&g.spec.material, &base_edit))
        }
        _ => return Err(err("base", "triaxial.specimen: a specimen file or {\"generate\": file}".into())),
    };
    let targets = check_targets(&cf.targets, &confining, &err)?;
    let params = check_parameters(&cf.parameters, Some(&own), &base_edit, &err)?;
    let pairing = match (cf.pairing.as_deref(), &cf.pairs) {
        (None | Some("thesis"), None) => Pairing::Thesis,
        (None | Some("thesis"), Some(ps)) => Pairing::File(check_pairs(ps, &targets, &params, &err)?),
        (Some("measured"), Some(_)) => return Err(err("pairing", "\"measured\" with a \"pairs\" list: give one or the other".into())),
        (Some("measured"), None) => Pairing::Measured,
        (Some(o), _) => return Err(err("pairing", format!("'{o}': \"thesis\" (the default) or \"measured\""))),
    };
    if cf.budget.runs == 0 {
        return Err(err("budget.runs", "0: give at least one run".into()));
    }
    if let Some(w) = cf.budget.wall_clock_s {
        if !(w > 0.0) {
            return Err(err("budget.wall_clock_s", format!("{w} must be > 0")));
        }
    }
    let seeds = match &cf.seeds {
        None => Vec::new(),
        Some(s) => check_seeds(s, &specimen, &err)?,
    };
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "calibrated".into());
    Ok(Calibration {
        file: file.to_path_buf(),
        name: cf.name,
        material_name: cf.material_name.unwrap_or(stem),
        base,
        confining,
        targets,
        params,
        budget: cf.budget,
        specimen,
        seeds,
        material,
        base_edit,
        pairing,
    })
}

/// A file's own pairs: each names a target of the file and one of its parameters, each target
/// and each parameter once, with a prior sensitivity that is finite and not zero.
fn check_pairs(specs: &[PairSpec], targets: &[Target], params: &[Param], err: &dyn Fn(&str, String) -> Error) -> Result<Vec<Pair>> {
    if specs.is_empty() {
        return Err(err(
            "pairs",
            "an empty list: give at least one pair, or leave the field out for the thesis' order".into(),
        ));
    }
    let mut out: Vec<Pair> = Vec::new();
    for (k, ps) in specs.iter().enumerate() {
        let f = |name: &str| format!("pairs[{k}].{name}");
        let mut ts: Vec<usize> = (0..targets.len())
            .filter(|&j| targets[j].property == ps.property)
            .filter(|&j| match (ps.confinement, targets[j].confinement) {
                (Some(c), Some(tc)) => same_confinement(c, tc),
                (Some(_), None) => false,
                (None, _) => true,
            })
            .filter(|&j| !out.iter().any(|o| o.0 == j))
            .collect();
        lowest_confinement_first(targets, &mut ts);
        let Some(&t) = ts.first() else {
            let at = ps.confinement.map(|c| format!(" at σ3 = {} MPa", c / 1e6)).unwrap_or_default();
            let props: Vec<String> = targets.iter().map(|t| t.label()).collect();
            return Err(err(
                &f("property"),
                format!(
                    "'{}'{at} is not a target of this file, or is paired already (targets: {})",
                    ps.property,
                    props.join(", ")
                ),
            ));
        };
        let Some(p) = params.iter().position(|q| q.name == ps.parameter) else {
            let names: Vec<&str> = params.iter().map(|q| q.name.as_str()).collect();
            return Err(err(
                &f("parameter"),
                format!("'{}' is not one of this file's parameters ({})", ps.parameter, names.join(", ")),
            ));
        };
        if let Some(o) = out.iter().find(|o| o.1 == p) {
            return Err(err(
                &f("parameter"),
                format!(
                    "'{}' serves {} already: a parameter serves one target",
                    ps.parameter,
                    targets[o.0].label()
                ),
            ));
        }
        let prior = ps.sensitivity.or_else(|| {
            PAIRS
                .iter()
                .find(|(prop, _)| *prop == ps.property)
                .and_then(|(_, prefs)| prefs.iter().find(|(n, _)| *n == ps.parameter))
                .map(|(_, s)| *s)
        });
        let Some(prior) = prior else {
            return Err(err(
                &f("sensitivity"),
                format!(
                    "missing: the thesis' order does not pair {} with {}, so give its prior sensitivity (d ln value / d ln parameter; its sign the direction)",
                    ps.property, ps.parameter
                ),
            ));
        };
        if !prior.is_finite() || prior == 0.0 {
            return Err(err(&f("sensitivity"), format!("{prior}: give a finite value, not 0")));
        }
        out.push((t, p, prior));
    }
    Ok(out)
}

/// The seeds of a calibration on several packings: at least one, each once, for a base that
/// generates its specimen.
fn check_seeds(seeds: &[u64], specimen: &std::result::Result<PathBuf, PathBuf>, err: &dyn Fn(&str, String) -> Error) -> Result<Vec<u64>> {
    if let Ok(p) = specimen {
        return Err(err(
            "seeds",
            format!(
                "{seeds:?}: the base's specimen is a file ({}); seeds need a base that generates its specimen (\"specimen\": {{\"generate\": file}})",
                p.display()
            ),
        ));
    }
    if seeds.is_empty() {
        return Err(err(
            "seeds",
            "[]: give at least one seed, or leave seeds out for the base's own".into(),
        ));
    }
    for (k, s) in seeds.iter().enumerate() {
        if seeds[..k].contains(s) {
            return Err(err(&format!("seeds[{k}]"), format!("{s} appears twice: each seed is one packing")));
        }
    }
    Ok(seeds.to_vec())
}

/// The targets of a calibration file, checked against the base's confinements.
fn check_targets(specs: &[TargetSpec], confining: &[f64], err: &dyn Fn(&str, String) -> Error) -> Result<Vec<Target>> {
    if specs.is_empty() {
        return Err(err("targets", "give at least one target".into()));
    }
    let has = |c: f64| confining.iter().any(|&s| (s - c).abs() <= 1e-9 * s.abs().max(1.0));
    let mut targets = Vec::new();
    for (k, ts) in specs.iter().enumerate() {
        let f = |name: &str| format!("targets[{k}].{name}");
        if !PROPERTIES.contains(&ts.property.as_str()) {
            return Err(err(
                &f("property"),
                format!("unknown property '{}' (known: {})", ts.property, PROPERTIES.join(", ")),
            ));
        }
        if !ts.value.is_finite() || (relative(&ts.property) && !(ts.value > 0.0)) {
            return Err(err(
                &f("value"),
                format!("{} is not a value of {} (> 0 and finite)", ts.value, ts.property),
            ));
        }
        // ν of an isotropic solid lies in (−1, 0.5), φ in (0°, 90°)
        let open_range = match ts.property.as_str() {
            "poisson" => Some((-1.0, 0.5)),
            "friction_angle" => Some((0.0, 90.0)),
            _ => None,
        };
        if let Some((a, b)) = open_range.filter(|&(a, b)| !(ts.value > a && ts.value < b)) {
            return Err(err(
                &f("value"),
                format!("{} is not a value of {} (between {a} and {b})", ts.value, ts.property),
            ));
        }
        // a tolerance as wide as the quantity's own range is no target
        let max_tol = match ts.property.as_str() {
            "poisson" => 0.5,
            "friction_angle" => 45.0,
            _ => 1.0,
        };
        if !(ts.tolerance > 0.0 && ts.tolerance <= max_tol) {
            return Err(err(
                &f("tolerance"),
                format!(
                    "{} must be in (0, {max_tol}] (relative for moduli and strengths, absolute for ν and φ in degrees)",
                    ts.tolerance
                ),
            ));
        }
        let confinement = match ts.property.as_str() {
            "ucs" => {
                if ts.confinement.is_some_and(|c| c != 0.0) {
                    return Err(err(
                        &f("confinement"),
                        "ucs is the peak at σ3 = 0; use \"peak\" with a confinement".into(),
                    ));
                }
                if !has(0.0) {
                    return Err(err(
                        &f("property"),
                        format!("ucs needs a test at σ3 = 0 in the base's confining {confining:?}"),
                    ));
                }
                Some(0.0)
            }
            "friction_angle" | "cohesion" => {
                if confining.len() < 2 {
                    return Err(err(
                        &f("property"),
                        format!("{} needs two or more confinements in the base (it has {confining:?})", ts.property),
                    ));
                }
                None
            }
            _ => {
                let c = match ts.confinement {
                    Some(c) => c,
                    None if confining.len() == 1 => confining[0],
                    None => {
                        return Err(err(
                            &f("confinement"),
                            format!("say which test: one of the base's confining {confining:?}"),
                        ))
                    }
                };
                if !has(c) {
                    return Err(err(
                        &f("confinement"),
                        format!("{c} Pa is not one of the base's confining {confining:?}"),
                    ));
                }
                Some(c)
            }
        };
        let t = Target {
            property: ts.property.clone(),
            confinement,
            value: ts.value,
            tolerance: ts.tolerance,
        };
        if targets.iter().any(|o: &Target| o.label() == t.label()) {
            return Err(err(&f("property"), format!("{} is a target twice", t.label())));
        }
        targets.push(t);
    }
    Ok(targets)
}

/// The parameters of a calibration file, checked, each starting from its `start`, else from
/// the base's value (the specimen's material `own` with the base's edit; within the range), else
/// from the range's geometric middle.
fn check_parameters(
    specs: &serde_json::Map<String, Value>,
    own: Option<&Material>,
    base_edit: &crate::scenario::MaterialEdit,
    err: &dyn Fn(&str, String) -> Error,
) -> Result<Vec<Param>> {
    if specs.is_empty() {
        return Err(err(
            "parameters",
            format!("give at least one parameter to change ({})", PARAMETERS.join(", ")),
        ));
    }
    let mut params = Vec::new();
    for name in PARAMETERS {
        let Some(spec) = specs.get(name) else { continue };
        let field = format!("parameters.{name}");
        let ps: ParamSpec = serde_json::from_value(spec.clone()).map_err(|e| err(&field, e.to_string()))?;
        let [lo, hi] = ps.range;
        if !(lo > 0.0 && lo.is_finite() && hi.is_finite()) {
            return Err(err(
                &format!("{field}.range"),
                format!("[{lo}, {hi}]: the ends must be finite and > 0 (the search is in ln)"),
            ));
        }
        if !(hi > lo) {
            return Err(err(&format!("{field}.range"), format!("[{lo}, {hi}] is empty: give lo < hi")));
        }
        if let Some((a, b)) = crate::scenario::edit_limit(name) {
            if lo < a || hi > b {
                return Err(err(
                    &format!("{field}.range"),
                    format!("[{lo}, {hi}] goes outside what {name} may be, [{a:e}, {b:e}]"),
                ));
            }
        }
        if let Some(s) = ps.start {
            if !(lo..=hi).contains(&s) {
                return Err(err(&format!("{field}.start"), format!("{s} is outside the range [{lo}, {hi}]")));
            }
        }
        // the base's own value: its material edit's scale of the strengths, where it sets one
        // (`own` holds the strengths already scaled, and a run's scale replaces the base's)
        let own = own.and_then(|m| current(name, m)).map(|v| match name {
            "bond_strength_scale" => base_edit.bond_strength_scale.unwrap_or(v),
            _ => v,
        });
        let start = ps.start.or(own).map(|s| s.clamp(lo, hi)).unwrap_or((lo * hi).sqrt());
        params.push(Param {
            name: name.to_string(),
            range: [lo, hi],
            start,
        });
    }
    if let Some(k) = specs.keys().find(|k| !PARAMETERS.contains(&k.as_str())) {
        return Err(err(
            &format!("parameters.{k}"),
            format!("unknown parameter (known: {})", PARAMETERS.join(", ")),
        ));
    }
    if let Some(p) = params
        .iter()
        .find(|p| base_edit.bond_strength_scale.is_some() && (p.name == "bond_normal_strength" || p.name == "bond_shear_strength"))
    {
        return Err(err(
            &format!("parameters.{}", p.name),
            "the base's triaxial.material scales the strengths (bond_strength_scale), which would scale this one too: calibrate bond_strength_scale instead, or take the scale out of the base".into(),
        ));
    }
    if params.iter().any(|p| p.name == "bond_strength_scale")
        && params
            .iter()
            .any(|p| p.name == "bond_normal_strength" || p.name == "bond_shear_strength")
    {
        return Err(err(
            "parameters.bond_strength_scale",
            "scales both strengths: give it or bond_normal_strength / bond_shear_strength, not both".into(),
        ));
    }
    if params.iter().any(|p| p.name == "bond_radius_max") && base_edit.bond_radius_multiplier.is_some() {
        return Err(err(
            "parameters.bond_radius_max",
            "the base's triaxial.material sets the α range already".into(),
        ));
    }
    Ok(params)
}

/// A parameter's value in a material (bond_strength_scale: 1, the material's own strengths).
fn current(name: &str, m: &Material) -> Option<f64> {
    let crate::model::ContactLaw::Linear(c) = &m.contact;
    let b = m.bond.as_ref();
    Some(match name {
        "contact_modulus" => c.modulus,
        "contact_stiffness_ratio" => c.stiffness_ratio,
        "friction" => c.friction,
        "bond_modulus" => b?.modulus,
        "bond_stiffness_ratio" => b?.stiffness_ratio,
        "bond_strength_scale" => {
            b?;
            1.0
        }
        "bond_normal_strength" => b?.normal_strength,
        "bond_shear_strength" => b?.shear_strength,
        "bonded_fraction" => b?.bonded_fraction,
        "bond_radius_max" => b?.radius_multiplier[1],
        "crushing_strength" => m.crushing.as_ref()?.strength,
        _ => return None,
    })
}

/// The edit of a run: the base's own edit with the parameters set.
fn edit_of(base: &MaterialEdit, params: &[Param], x: &[f64], mat: Option<&Material>) -> MaterialEdit {
    let mut e = *base;
    for (p, &v) in params.iter().zip(x) {
        match p.name.as_str() {
            "contact_modulus" => e.contact_modulus = Some(v),
            "contact_stiffness_ratio" => e.contact_stiffness_ratio = Some(v),
            "friction" => e.friction = Some(v),
            "bond_modulus" => e.bond_modulus = Some(v),
            "bond_stiffness_ratio" => e.bond_stiffness_ratio = Some(v),
            "bond_strength_scale" => e.bond_strength_scale = Some(v),
            "bond_normal_strength" | "bond_shear_strength" => {
                let own = mat
                    .and_then(|m| m.bond)
                    .map(|b| (b.normal_strength, b.shear_strength))
                    .unwrap_or((v, v));
                let (n, s) = (e.bond_normal_strength.unwrap_or(own.0), e.bond_shear_strength.unwrap_or(own.1));
                if p.name == "bond_normal_strength" {
                    (e.bond_normal_strength, e.bond_shear_strength) = (Some(v), Some(s));
                } else {
                    (e.bond_normal_strength, e.bond_shear_strength) = (Some(n), Some(v));
                }
            }
            "bonded_fraction" => e.bonded_fraction = Some(v),
            "bond_radius_max" => {
                let lo = mat.and_then(|m| m.bond).map_or(0.0, |b| b.radius_multiplier[0]).min(v);
                e.bond_radius_multiplier = Some([lo, v]);
            }
            "crushing_strength" => e.crushing_strength = Some(v),
            _ => {}
        }
    }
    e
}

/// `m` with a programme's material edit applied, as `triaxial::apply_material` applies it to a
/// simulation.
pub fn material_with(m: &Material, e: &MaterialEdit) -> Material {
    let mut m = m.clone();
    if let Some(v) = e.contact_modulus {
        m.contact.set_modulus(v);
    }
    if let Some(v) = e.contact_stiffness_ratio {
        m.contact.set_stiffness_ratio(v);
    }
    if let Some(v) = e.friction {
        m.contact.set_friction(v);
    }
    if let Some(b) = m.bond.as_mut() {
        if let Some(v) = e.bonded_fraction {
            b.bonded_fraction = v;
        }
        if let Some(v) = e.bond_radius_multiplier {
            b.radius_multiplier = v;
        }
        if let Some(v) = e.bond_modulus {
            b.modulus = v;
        }
        if let Some(v) = e.bond_stiffness_ratio {
            b.stiffness_ratio = v;
        }
        if let (Some(n), Some(s)) = (e.bond_normal_strength, e.bond_shear_strength) {
            (b.normal_strength, b.shear_strength) = (n, s);
        }
        if let Some(f) = e.bond_strength_scale {
            b.normal_strength *= f;
            b.shear_strength *= f;
        }
    }
    if let Some(c) = m.crushing.as_mut() {
        if let Some(v) = e.crushing_strength {
            c.strength = v;
        }
        if let Some(v) = e.crushing_porosity_min {
            c.porosity_min = v;
        }
        if let Some(v) = e.crushing_porosity_radius {
            c.porosity_radius = v;
        }
    }
    m
}

/// One run: where it was, what it measured.
#[derive(Clone, Debug, Serialize)]
pub struct Eval {
    pub run: usize,
    pub stage: String,
    pub x: Vec<f64>,
    /// Per target; `None` where the run failed or its curve had no peak.
    pub measured: Vec<Option<f64>>,
    /// Per target, scaled by the tolerance; NaN where not measured.
    pub residual: Vec<f64>,
    /// Per target, over several specimens: the sample standard deviation of the specimens'
    /// own values (φ and c from each one's fit); `None` for one specimen or where one failed.
    pub spread: Vec<Option<f64>>,
    /// The runs' wall-clock, summed over the specimens.
    pub wall_clock_s: f64,
    /// Per target: for a strength (UCS, a peak, φ, c), the confinements [Pa] of the tests it
    /// rests on whose stress was still rising when the test stopped at its axial-strain cap.
    /// There the "peak" is the last stress, a lower bound of the strength (`capped_tests`).
    pub capped: Vec<Vec<f64>>,
}

impl Eval {
    fn within(&self, k: usize) -> bool {
        self.residual[k].abs() <= 1.0
    }
    /// Σ r² over the targets `on`; infinite where one is not measured.
    fn cost(&self, on: &[bool]) -> f64 {
        let mut c = 0.0;
        for (r, &o) in self.residual.iter().zip(on) {
            if o {
                if !r.is_finite() {
                    return f64::INFINITY;
                }
                c += r * r;
            }
        }
        c
    }
}

/// How a target ended.
#[derive(Clone, Debug, Serialize)]
pub struct TargetResult {
    pub target: String,
    pub value: f64,
    pub achieved: Option<f64>,
    /// achieved / value.
    pub ratio: Option<f64>,
    /// Over several specimens: the sample standard deviation of their own values.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spread: Option<f64>,
    pub tolerance: f64,
    /// "within", "missed" (the budget ended first, or no step helped) or "not reachable".
    pub status: String,
    pub note: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct CalibrationSummary {
    pub calibration: String,
    pub name: String,
    pub adapter: String,
    /// "converged" (every target within tolerance) or "missed".
    pub status: String,
    /// Why it stopped.
    pub stopped: String,
    pub runs: usize,
    /// The specimens each run was made on (one per seed).
    pub specimens: usize,
    /// The run whose parameters are the result.
    pub best_run: usize,
    /// The one-to-one stage's pairs in the order taken, and whose order it is.
    pub one_to_one: String,
    pub parameters: Vec<(String, f64)>,
    pub targets: Vec<TargetResult>,
    pub material_file: String,
    pub wall_clock_s: f64,
}

/// Options of `spall calibrate`.
pub struct CalibrateOptions<'a> {
    pub out: &'a Path,
    pub jobs: usize,
    pub force: bool,
    /// Reuse the runs found done under OUT/runs.
    pub resume: bool,
    pub adapter: Option<&'a str>,
    /// Write the next round's runs and Slurm scripts here instead of running them.
    pub emit_slurm: Option<&'a Path>,
    pub quiet: bool,
}

/// What the calibration needs from a round of runs: the sweep executor (or Slurm).
enum Halt {
    /// The next round was written for Slurm.
    Emitted(usize),
    Budget(String),
}

struct Runner<'a> {
    cal: &'a Calibration,
    opt: &'a CalibrateOptions<'a>,
    exe: PathBuf,
    /// One per seed (or the base's one).
    specimens: Vec<PathBuf>,
    material: Material,
    evals: Vec<Eval>,
    start: Instant,
    log: Vec<String>,
    /// Per target, the parameter and range end ("upper", "lower") or "flat" that make it
    /// unreachable, as the search finds them (a budget that runs out later still reports them).
    reach: Reach,
    /// The one-to-one pairs (target, parameter, prior) in order: the file's, the thesis', or
    /// those the measuring round found.
    pairs: Vec<Pair>,
}

impl Runner<'_> {
    /// The folder of run `run` on specimen `s`, under OUT/runs.
    fn run_name(&self, run: usize, s: usize) -> String {
        match self.cal.seeds.get(s) {
            Some(seed) => format!("run-{run:03}-seed-{seed}"),
            _ => format!("run-{run:03}"),
        }
    }

    fn say(&mut self, s: String) {
        if !self.opt.quiet {
            eprintln!("{s}");
        }
        self.log.push(s);
    }

    /// Runs a round of points (parameters, stage): each as OUT/runs/run-NNN, the numbers
    /// following on; points already done (resuming) are read, not run.
    fn round(&mut self, points: Vec<(Vec<f64>, String)>) -> std::result::Result<Vec<Eval>, HaltOr> {
        let cal = self.cal;
        if self.evals.len() + points.len() > cal.budget.runs {
            return Err(HaltOr::Halt(Halt::Budget(format!(
                "the budget of {} runs is spent ({} done, the next round needs {})",
                cal.budget.runs,
                self.evals.len(),
                points.len()
            ))));
        }
        if let Some(w) = cal.budget.wall_clock_s {
            let t = self.start.elapsed().as_secs_f64();
            if t > w {
                return Err(HaltOr::Halt(Halt::Budget(format!(
                    "the wall-clock budget of {w} s is spent ({t:.0} s)"
                ))));
            }
        }
        let runs = self.opt.out.join("runs");
        let fname = cal.file.display().to_string();
        let mut plan = crate::sweep::Plan {
            out: runs.clone(),
            points: Vec::new(),
            fields: vec!["triaxial.material".into()],
        };
        let first = self.evals.len();
        for (k, (x, _)) in points.iter().enumerate() {
            let edit = edit_of(&cal.base_edit, &cal.params, x, Some(&self.material));
            let edit = serde_json::to_value(edit).map_err(|e| HaltOr::Err(Error::corrupt("material edit", e.to_string())))?;
            for (s, specimen) in self.specimens.iter().enumerate() {
                let values = vec![
                    ("triaxial.specimen".to_string(), Value::String(specimen.display().to_string())),
                    ("triaxial.material".to_string(), edit.clone()),
                ];
                let name = self.run_name(first + k, s);
                plan.points
                    .push(crate::sweep::write_point(&cal.base, values, &runs, &name, &fname, Path::new("."))?);
            }
        }
        let todo: Vec<crate::sweep::Point> = plan
            .points
            .iter()
            .filter(|p| !(self.opt.resume && p.scenario.with_file_name("summary.json").exists()))
            .cloned()
            .collect();
        if !todo.is_empty() {
            let sub = crate::sweep::Plan {
                out: runs.clone(),
                points: todo,
                fields: plan.fields.clone(),
            };
            if let Some(dir) = self.opt.emit_slurm {
                let then = format!(
                    "\"$SPALL\" calibrate {} --out {} --resume --emit-slurm {}",
                    crate::sweep::quote(&std::fs::canonicalize(&cal.file).map_err(|e| Error::io(&cal.file, e))?),
                    crate::sweep::quote(&std::fs::canonicalize(self.opt.out).map_err(|e| Error::io(self.opt.out, e))?),
                    crate::sweep::quote(&std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf()))
                );
                crate::sweep::emit_slurm_then(&sub, &self.exe, dir, "the calibration's next round", &then)?;
                return Err(HaltOr::Halt(Halt::Emitted(sub.points.len())));
            }
            let mut extra = Vec::new();
            if let Some(a) = self.opt.adapter {
                extra.extend(["--adapter".to_string(), a.to_string()]);
            }
            let say = if self.opt.quiet {
                crate::sweep::Say::Failures
            } else {
                crate::sweep::Say::Tests
            };
            crate::sweep::run_with(&sub, &self.exe, self.opt.jobs, &extra, say, self.opt.resume)?;
        }
        let mut out = Vec::new();
        for (k, (x, stage)) in points.into_iter().enumerate() {
            let e = self.read(first + k, x, stage)?;
            let line = format!(
                "run {:>3} ({}): {} -> {}",
                e.run,
                e.stage,
                cal.params
                    .iter()
                    .zip(&e.x)
                    .map(|(p, v)| format!("{} {v:.4e}", p.name))
                    .collect::<Vec<_>>()
                    .join(", "),
                cal.targets
                    .iter()
                    .zip(e.measured.iter().zip(&e.spread))
                    .map(|(t, (m, sd))| {
                        let sd = sd.map_or(String::new(), |sd| format!(" (sd {})", t.units(sd)));
                        format!("{} {}{sd}", t.property, m.map_or("failed".into(), |m| t.units(m)))
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            self.say(line);
            self.evals.push(e.clone());
            out.push(e);
        }
        self.write_iterations()?;
        Ok(out)
    }

    /// A run's measurements from its summary.json on each specimen (none where a run failed):
    /// per target the mean over the specimens, φ and c from one Mohr–Coulomb fit through every
    /// specimen's peaks (a lab fits its envelope through every sample's), and the spread.
    fn read(&self, run: usize, x: Vec<f64>, stage: String) -> Result<Eval> {
        let summaries: Vec<Option<Value>> = (0..self.specimens.len())
            .map(|s| {
                let dir = self.opt.out.join("runs").join(self.run_name(run, s));
                std::fs::read_to_string(dir.join("summary.json"))
                    .ok()
                    .and_then(|t| serde_json::from_str(&t).ok())
            })
            .collect();
        let results: Vec<Option<&Value>> = summaries
            .iter()
            .map(|s| s.as_ref().filter(|s| s["status"] == "completed").map(|s| &s["results"]))
            .collect();
        let (mut measured, mut spread) = (Vec::new(), Vec::new());
        for t in &self.cal.targets {
            // each specimen's own value
            let own: Vec<Option<f64>> = results.iter().map(|r| specimen_value(*r, t)).collect();
            let all: Option<Vec<f64>> = own.iter().copied().collect();
            let m = match t.property.as_str() {
                // one specimen: its programme's own fit, as it wrote it
                _ if results.len() == 1 => own[0],
                // every specimen gives a peak at every confinement, or the fit is not theirs
                "friction_angle" | "cohesion"
                    if results
                        .iter()
                        .all(|r| r.is_some_and(|r| test_peaks(r).len() == self.cal.confining.len())) =>
                {
                    let peaks: Vec<(f64, f64)> = results.iter().flatten().flat_map(|r| test_peaks(r)).collect();
                    crate::macroprops::mohr_coulomb(&peaks).map(|mc| if t.property == "cohesion" { mc.cohesion } else { mc.friction_angle })
                }
                "friction_angle" | "cohesion" => None,
                _ => all.as_ref().map(|v| v.iter().sum::<f64>() / v.len() as f64),
            };
            measured.push(m);
            spread.push(all.filter(|v| v.len() > 1).map(|v| {
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                (v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            }));
        }
        let residual = self
            .cal
            .targets
            .iter()
            .zip(&measured)
            .map(|(t, m)| m.map_or(f64::NAN, |m| t.residual(m)))
            .collect();
        let wall_clock_s = results.iter().flatten().filter_map(|r| r["wall_clock_s"].as_f64()).sum();
        let at_cap: Vec<f64> = {
            let mut v: Vec<f64> = results.iter().flatten().flat_map(|r| capped_tests(r)).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let capped = self
            .cal
            .targets
            .iter()
            .map(|t| match t.property.as_str() {
                "ucs" | "peak" => {
                    let c = t.confinement.unwrap_or(0.0);
                    at_cap.iter().copied().filter(|&s| same_confinement(s, c)).collect()
                }
                "friction_angle" | "cohesion" => at_cap.clone(),
                _ => Vec::new(),
            })
            .collect();
        Ok(Eval {
            run,
            stage,
            x,
            measured,
            residual,
            spread,
            wall_clock_s,
            capped,
        })
    }

    fn write_iterations(&self) -> Result<()> {
        let cal = self.cal;
        let mut s = String::from("run,stage");
        for p in &cal.params {
            s += &format!(",{}", p.name);
        }
        for t in &cal.targets {
            let l = t.label().replace(' ', "_").replace("σ3_=_", "s3_").replace(',', "");
            s += &format!(",{l},{l}_residual");
            if self.specimens.len() > 1 {
                s += &format!(",{l}_sd");
            }
        }
        s += ",max_abs_residual\n";
        for e in &self.evals {
            s += &format!("{},{}", e.run, e.stage);
            for v in &e.x {
                s += &format!(",{v:e}");
            }
            for ((m, r), sd) in e.measured.iter().zip(&e.residual).zip(&e.spread) {
                match m {
                    Some(m) => s += &format!(",{m:e},{r:.4}"),
                    None => s += ",,",
                }
                if self.specimens.len() > 1 {
                    s += &sd.map_or(",".into(), |v| format!(",{v:e}"));
                }
            }
            let worst = e
                .residual
                .iter()
                .fold(0.0f64, |a, r| if r.is_finite() { a.max(r.abs()) } else { f64::INFINITY });
            s += &format!(",{worst:.4}\n");
        }
        crate::output::write_atomic(&self.opt.out.join("iterations.csv"), s.as_bytes())
    }
}

/// Whether two confinements [Pa] are the same test's (as written to and read back from JSON).
fn same_confinement(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// A target's value in one specimen's triaxial summary (`results`): its test's property, or
/// the programme's Mohr–Coulomb φ or c.
fn specimen_value(res: Option<&Value>, t: &Target) -> Option<f64> {
    let res = res?;
    let c = t.confinement.unwrap_or(0.0);
    let test = res["tests"]
        .as_array()?
        .iter()
        .find(|t| t["confinement"].as_f64().is_some_and(|s| same_confinement(s, c)));
    let prop = |name: &str| test?["properties"][name].as_f64();
    match t.property.as_str() {
        "ucs" => prop("peak"),
        "friction_angle" => res["mohr_coulomb"]["friction_angle"].as_f64(),
        "cohesion" => res["mohr_coulomb"]["cohesion"].as_f64(),
        p => prop(p),
    }
}

/// The confinements of the tests of a triaxial summary's `results` whose stress was still rising
/// when they stopped at their axial-strain cap: the largest stress sits at the last strain (within
/// 2% of it), so what the programme reports as the peak is a lower bound of the strength.
pub fn capped_tests(res: &Value) -> Vec<f64> {
    res["tests"].as_array().map_or(Vec::new(), |ts| {
        ts.iter()
            .filter(|t| t["stopped_at"] == "axial strain")
            .filter_map(|t| {
                let end = t["axial_strain_final"].as_f64()?;
                let at = t["properties"]["peak_strain"].as_f64()?;
                (at >= 0.98 * end).then_some(t["confinement"].as_f64()?)
            })
            .collect()
    })
}

/// What the report adds to a target resting on the tests at confinements `capped` [Pa], which
/// stopped at their strain cap still rising (`capped_tests`); `None` when there are none.
fn capped_note(property: &str, capped: &[f64]) -> Option<String> {
    if capped.is_empty() {
        return None;
    }
    let s3: Vec<String> = capped.iter().map(|c| format!("{}", c / 1e6)).collect();
    let tests = format!(
        "the stress was still rising when the test{} at σ3 = {} MPa stopped at the axial-strain cap (raise axial_strain_max in the base)",
        if s3.len() > 1 { "s" } else { "" },
        s3.join(", ")
    );
    Some(if matches!(property, "ucs" | "peak") {
        format!("a lower bound: {tests}")
    } else {
        format!("not from failure peaks: {tests}")
    })
}

/// The (σ3, peak σ1) of every test of a triaxial summary's `results` that has a peak, in order.
fn test_peaks(res: &Value) -> Vec<(f64, f64)> {
    res["tests"].as_array().map_or(Vec::new(), |ts| {
        ts.iter()
            .filter_map(|t| Some((t["confinement"].as_f64()?, t["properties"]["peak"].as_f64()?)))
            .collect()
    })
}

enum HaltOr {
    Halt(Halt),
    Err(Error),
}

impl From<Error> for HaltOr {
    fn from(e: Error) -> Self {
        HaltOr::Err(e)
    }
}

/// A one-to-one pair: (target index, parameter index, prior sensitivity).
pub type Pair = (usize, usize, f64);

/// Sorts target indices by their test's confinement, the lowest first (stable).
fn lowest_confinement_first(targets: &[Target], ts: &mut [usize]) {
    ts.sort_by(|&a, &b| {
        targets[a]
            .confinement
            .unwrap_or(0.0)
            .total_cmp(&targets[b].confinement.unwrap_or(0.0))
    });
}

/// The one-to-one pairs: (target index, parameter index, prior sensitivity), in the order of
/// `PAIRS`; a parameter serves one target.
pub fn pairing(targets: &[Target], params: &[Param]) -> Vec<Pair> {
    let mut out: Vec<Pair> = Vec::new();
    for (prop, prefs) in PAIRS {
        let mut ts: Vec<usize> = (0..targets.len()).filter(|&k| targets[k].property == *prop).collect();
        lowest_confinement_first(targets, &mut ts);
        for t in ts {
            if let Some((p, s)) = prefs.iter().find_map(|(name, s)| {
                let p = params.iter().position(|q| q.name == *name)?;
                (!out.iter().any(|o| o.1 == p)).then_some((p, *s))
            }) {
                out.push((t, p, s));
            }
        }
    }
    out
}

/// Runs a calibration; writes OUT/summary.json, OUT/iterations.csv, OUT/convergence.png,
/// OUT/material.json. Returns `None` when the next round was written for Slurm instead.
pub fn run(cal: &Calibration, opt: &CalibrateOptions) -> Result<Option<CalibrationSummary>> {
    let out = crate::output::OutDir::open(opt.out, opt.force || opt.resume)?;
    if !opt.resume {
        let runs = opt.out.join("runs");
        if runs.exists() {
            std::fs::remove_dir_all(&runs).map_err(|e| Error::io(&runs, e))?;
        }
    }
    let exe = std::env::current_exe().map_err(|e| Error::io("spall", e))?;
    let specimens = prepare_specimens(cal, opt, &exe)?;
    let material = match &cal.material {
        Some(m) => m.clone(),
        None => crate::state::State::load(&specimens[0])?.header.material,
    };
    let adapter = crate::gpu::Gpu::new(opt.adapter).map(|g| g.describe()).unwrap_or_default();
    let mut r = Runner {
        cal,
        opt,
        exe,
        specimens,
        material,
        evals: Vec::new(),
        start: Instant::now(),
        log: Vec::new(),
        reach: vec![None; cal.targets.len()],
        pairs: cal.pairing(),
    };
    let stopped = match search(&mut r) {
        Ok(why) => why,
        Err(HaltOr::Halt(Halt::Emitted(n))) => {
            out.close()?;
            eprintln!("{n} runs written for Slurm; the array's last step resumes the calibration");
            return Ok(None);
        }
        Err(HaltOr::Halt(Halt::Budget(why))) => why,
        Err(HaltOr::Err(e)) => {
            let _ = out.close();
            return Err(e);
        }
    };
    let all_on = vec![true; cal.targets.len()];
    let best = best_eval(&r.evals, &all_on, &r.reach)
        .ok_or_else(|| Error::input("calibration", "no run was made (the budget allows none)"))?
        .clone();
    let targets = target_results(cal, &best, &r.evals, &r.reach);
    let converged = targets.iter().all(|t| t.status == "within");
    let summary = CalibrationSummary {
        calibration: cal.file.display().to_string(),
        name: cal.name.clone(),
        adapter,
        status: if converged { "converged" } else { "missed" }.into(),
        stopped,
        runs: r.evals.len(),
        specimens: r.specimens.len(),
        best_run: best.run,
        one_to_one: cal.pairs_text(&r.pairs),
        parameters: cal.params.iter().zip(&best.x).map(|(p, v)| (p.name.clone(), *v)).collect(),
        targets,
        material_file: opt.out.join("material.json").display().to_string(),
        wall_clock_s: r.start.elapsed().as_secs_f64(),
    };
    write_result(&out, &r, &best, &summary)?;
    out.close()?;
    Ok(Some(summary))
}

/// The specimens every run is made on: the base's file; or its generation, made once into
/// OUT/specimen (or, one per seed, OUT/specimen-seed-S) and kept there for every run.
fn prepare_specimens(cal: &Calibration, opt: &CalibrateOptions, exe: &Path) -> Result<Vec<PathBuf>> {
    let g = match &cal.specimen {
        Ok(p) => return Ok(vec![p.clone()]),
        Err(g) => g,
    };
    let seeds: Vec<Option<u64>> = if cal.seeds.is_empty() {
        vec![None]
    } else {
        cal.seeds.iter().map(|&s| Some(s)).collect()
    };
    let mut files = Vec::new();
    for seed in seeds {
        // absolute: each run's scenario sits in its own folder, OUT/runs/run-NNN
        let name = seed.map_or("specimen".into(), |s| format!("specimen-seed-{s}"));
        let dir = std::path::absolute(opt.out.join(name)).map_err(|e| Error::io(opt.out, e))?;
        let file = dir.join("specimen.spall");
        if !(opt.resume && file.exists()) {
            if opt.emit_slurm.is_some() {
                return Err(Error::input(
                    "--emit-slurm",
                    format!(
                        "the base generates its specimen: make it first (spall run {} --out {}{}; one for each seed not made yet), then run this calibration with --resume --emit-slurm",
                        g.display(),
                        dir.display(),
                        seed.map_or(String::new(), |s| format!(" --seed {s}"))
                    ),
                ));
            }
            if !opt.quiet {
                eprintln!(
                    "making the specimen{} into {}",
                    seed.map_or(String::new(), |s| format!(" with seed {s}")),
                    dir.display()
                );
            }
            let mut c = std::process::Command::new(exe);
            c.arg("run").arg(g).arg("--out").arg(&dir).args(["--force", "--quiet"]);
            if let Some(s) = seed {
                c.args(["--seed", &s.to_string()]);
            }
            if let Some(a) = opt.adapter {
                c.args(["--adapter", a]);
            }
            let st = c.status().map_err(|e| Error::io(exe, e))?;
            if !st.success() {
                return Err(Error::input(
                    "base",
                    format!(
                        "the specimen's generation ({}{}) failed; its folder: {}",
                        g.display(),
                        seed.map_or(String::new(), |s| format!(" with seed {s}")),
                        dir.display()
                    ),
                ));
            }
        }
        files.push(file);
    }
    Ok(files)
}

/// How each target ended at the best run: within, missed (by how much), or not reachable (a
/// range end, or a flat response), with the closest value any run reached.
fn target_results(cal: &Calibration, best: &Eval, evals: &[Eval], reach: &Reach) -> Vec<TargetResult> {
    let mut targets = Vec::new();
    for (k, t) in cal.targets.iter().enumerate() {
        let m = best.measured[k];
        let closest = || {
            let v = evals
                .iter()
                .filter_map(|e| e.measured[k])
                .min_by(|a, b| t.residual(*a).abs().total_cmp(&t.residual(*b).abs()))
                .map_or("none".into(), |v| t.units(v));
            format!("the closest value reached is {v} against {} (±{})", t.units(t.value), tol_text(t))
        };
        let (status, note) = if best.within(k) {
            ("within".to_string(), String::new())
        } else if let Some((p, _)) = reach[k].as_ref().filter(|(_, end)| end == "flat") {
            (
                "not reachable".to_string(),
                format!(
                    "it does not respond to {p} (doubled or halved, it moved by under a quarter of its tolerance): {}",
                    closest()
                ),
            )
        } else if let Some((p, end)) = &reach[k] {
            (
                "not reachable".to_string(),
                format!("within the ranges: {}, with {p} at the {end} end of its range", closest()),
            )
        } else {
            (
                "missed".to_string(),
                match m {
                    Some(m) => format!(
                        "missed by {} ({:.1} tolerances)",
                        t.units((m - t.value).abs()),
                        best.residual[k].abs()
                    ),
                    None => "not measured in the best run".into(),
                },
            )
        };
        let note = match (capped_note(&t.property, &best.capped[k]), note.is_empty()) {
            (None, _) => note,
            (Some(c), true) => c,
            (Some(c), false) => format!("{note}; {c}"),
        };
        targets.push(TargetResult {
            target: t.label(),
            value: t.value,
            achieved: m,
            ratio: m.map(|m| m / t.value),
            spread: best.spread[k],
            tolerance: t.tolerance,
            status,
            note,
        });
    }
    targets
}

/// The material a run at `x` tests: the specimen's own `material` with the run's edit (the base's
/// edit with the parameters set), applied as the run applies it. Applied to the base-edited
/// material instead, a base's strength scale would count twice.
fn calibrated_material(material: &Material, base_edit: &MaterialEdit, params: &[Param], x: &[f64]) -> Material {
    material_with(material, &edit_of(base_edit, params, x, Some(material)))
}

/// OUT/material.json (the specimen's material with the best run's parameters, and the
/// calibration recorded beside it), the convergence plot, summary.json and the log.
fn write_result(out: &crate::output::OutDir, r: &Runner, best: &Eval, summary: &CalibrationSummary) -> Result<()> {
    let cal = r.cal;
    let mat = calibrated_material(&r.material, &cal.base_edit, &cal.params, &best.x);
    let mut record = serde_json::json!({
        "file": cal.file.display().to_string(),
        "base": cal.base,
        "status": summary.status,
        "run": best.run,
        "runs": summary.runs,
        "adapter": summary.adapter,
        "parameters": summary.parameters.iter().map(|(n, v)| (n.clone(), Value::from(*v))).collect::<serde_json::Map<_, _>>(),
        "measured": summary.targets,
    });
    let files: Vec<String> = r.specimens.iter().map(|p| p.display().to_string()).collect();
    if let [one] = files.as_slice() {
        record["specimen"] = Value::from(one.clone());
    } else {
        record["specimens"] = Value::from(files);
    }
    if !cal.seeds.is_empty() {
        record["seeds"] = Value::from(cal.seeds.clone());
    }
    let record = serde_json::json!({ "name": cal.material_name, "material": mat, "calibration": record });
    out.write("material.json", crate::runner::summary_text(&record)?.as_bytes())?;
    plot_convergence(out, cal, &r.evals)?;
    crate::runner::write_programme_summary(
        out,
        if summary.status == "converged" { "completed" } else { "missed" },
        &serde_json::json!({ "calibration": cal.file.display().to_string(), "targets": cal.targets, "parameters": cal.params, "budget": cal.budget, "seeds": cal.seeds }),
        summary,
    )?;
    out.write("log.txt", (r.log.join("\n") + "\n").as_bytes())
}

fn tol_text(t: &Target) -> String {
    if relative(&t.property) {
        format!("{}%", 100.0 * t.tolerance)
    } else {
        t.units(t.tolerance)
    }
}

/// The best run: the most targets within tolerance, then the lowest cost over the reachable
/// ones, then over all (the closest to an unreachable one), then the earliest.
fn best_eval<'e>(evals: &'e [Eval], on: &[bool], reach: &[Option<(String, String)>]) -> Option<&'e Eval> {
    let reachable: Vec<bool> = on.iter().zip(reach).map(|(o, r)| *o && r.is_none()).collect();
    evals.iter().min_by(|a, b| {
        let na = (0..on.len()).filter(|&k| !a.within(k)).count();
        let nb = (0..on.len()).filter(|&k| !b.within(k)).count();
        na.cmp(&nb)
            .then(a.cost(&reachable).total_cmp(&b.cost(&reachable)))
            .then(a.cost(on).total_cmp(&b.cost(on)))
            .then(a.run.cmp(&b.run))
    })
}

type Reach = Vec<Option<(String, String)>>;

/// The search: the one-to-one stage, then the joint one. Returns why it stopped; each target
/// found unreachable is in `r.reach`, with its parameter and why (a range end, or flat).
fn search(r: &mut Runner) -> std::result::Result<String, HaltOr> {
    let cal = r.cal;
    let bounds: Vec<(f64, f64)> = cal.params.iter().map(|p| (p.range[0].ln(), p.range[1].ln())).collect();
    let x0: Vec<f64> = cal.params.iter().map(|p| p.start).collect();
    let cur = r.round(vec![(x0, "start".into())])?.remove(0);
    if (0..cal.targets.len()).all(|k| cur.within(k)) {
        return Ok("every target within tolerance".into());
    }
    // the Jacobian of the scaled residuals in ln(parameter), column by column as the runs give
    // them; `None` until a run has moved that parameter alone
    let mut jac: Vec<Option<Vec<f64>>> = vec![None; cal.params.len()];
    if matches!(cal.pairing, Pairing::Measured) {
        let runs = measuring_round(r, &bounds, &cur)?;
        let (pairs, cols) = measured_pairs(cal, &cur, &runs);
        jac = cols;
        let text = cal.pairs_text(&pairs);
        r.say(format!("measured pairs: {text}"));
        write_sensitivity(r, &cur, &runs)?;
        r.pairs = pairs;
        if let Some(done) = runs.iter().find(|e| (0..cal.targets.len()).all(|k| e.within(k))) {
            return Ok(format!("every target within tolerance in the measuring round (run {})", done.run));
        }
    }
    if let Some(done) = one_to_one(r, &bounds, cur, &mut jac)? {
        return Ok(done);
    }
    if let Some(done) = refine(r, &bounds)? {
        return Ok(done);
    }
    joint(r, &bounds, jac)
}

/// The measuring round: from the start run `cur`, one run per parameter with that parameter
/// alone moved by a factor of two, up where its range allows (else down; by less where the
/// range is narrower).
fn measuring_round(r: &mut Runner, bounds: &[(f64, f64)], cur: &Eval) -> std::result::Result<Vec<Eval>, HaltOr> {
    let cal = r.cal;
    let points = (0..cal.params.len())
        .map(|j| {
            let lp = cur.x[j].ln();
            let (up, down) = (bounds[j].1 - lp, lp - bounds[j].0);
            let l2 = 2f64.ln();
            let dl = if up >= l2 || up >= down { up.min(l2) } else { -down.min(l2) };
            (
                with_param(cal, bounds, &cur.x, j, lp + dl),
                format!("measure {}", cal.params[j].name),
            )
        })
        .collect();
    r.round(points)
}

/// What the measuring round found: per target (rows) and parameter (columns), the change of
/// the target per unit ln(parameter), in its solving quantity `g` (ln for a relative target)
/// and in tolerances; `None` where a run failed.
pub fn sensitivities(cal: &Calibration, cur: &Eval, runs: &[Eval]) -> Vec<Vec<Option<(f64, f64)>>> {
    (0..cal.targets.len())
        .map(|t| {
            let target = &cal.targets[t];
            runs.iter()
                .enumerate()
                .map(|(j, e)| {
                    let dl = e.x[j].ln() - cur.x[j].ln();
                    let (m0, m1) = (cur.measured[t]?, e.measured[t]?);
                    (dl.abs() > 1e-12).then(|| {
                        let dg = (target.g(m1) - target.g(m0)) / dl;
                        (dg, dg.abs() / target.tolerance)
                    })
                })
                .collect()
        })
        .collect()
}

/// The pairs the measuring round gives, and the Jacobian columns its runs measured. Greedy: the
/// largest effect (tolerances per unit ln p) of any unpaired target and unused parameter is
/// paired first, until no effect reaches a quarter of a tolerance per doubling (the "flat"
/// threshold); the pairs are then taken in the thesis' order of their targets' properties
/// (`PAIRS`), the lowest confinement first. A target left unpaired joins the joint stage only.
pub fn measured_pairs(cal: &Calibration, cur: &Eval, runs: &[Eval]) -> (Vec<Pair>, Vec<Option<Vec<f64>>>) {
    let nt = cal.targets.len();
    let sens = sensitivities(cal, cur, runs);
    let mut pairs: Vec<Pair> = Vec::new();
    loop {
        let mut best: Option<(usize, usize, f64, f64)> = None;
        for (t, row) in sens.iter().enumerate() {
            if pairs.iter().any(|p| p.0 == t) {
                continue;
            }
            for (j, v) in row.iter().enumerate() {
                let Some((dg, effect)) = *v else { continue };
                if pairs.iter().any(|p| p.1 == j) || effect * 2f64.ln() < 0.25 {
                    continue;
                }
                // ties go to the lower index, so the choice is a function of the runs alone
                if best.is_none_or(|b| effect > b.3) {
                    best = Some((t, j, dg, effect));
                }
            }
        }
        let Some((t, j, dg, _)) = best else { break };
        pairs.push((t, j, dg));
    }
    let rank = |t: usize| {
        let prop = &cal.targets[t].property;
        (
            PAIRS.iter().position(|(p, _)| p == prop).unwrap_or(PAIRS.len()),
            cal.targets[t].confinement.unwrap_or(0.0),
        )
    };
    pairs.sort_by(|a, b| {
        let (ra, rb) = (rank(a.0), rank(b.0));
        ra.0.cmp(&rb.0).then(ra.1.total_cmp(&rb.1)).then(a.0.cmp(&b.0))
    });
    let cols = runs
        .iter()
        .enumerate()
        .map(|(j, e)| {
            let dl = e.x[j].ln() - cur.x[j].ln();
            (dl.abs() > 1e-12 && e.residual.iter().chain(&cur.residual).all(|v| v.is_finite()))
                .then(|| (0..nt).map(|k| (e.residual[k] - cur.residual[k]) / dl).collect())
        })
        .collect();
    (pairs, cols)
}

/// OUT/sensitivity.csv: the measuring round's table, one row per target, per parameter the
/// change per unit ln(parameter) (ln of the value for a relative target) and in tolerances.
fn write_sensitivity(r: &Runner, cur: &Eval, runs: &[Eval]) -> Result<()> {
    let cal = r.cal;
    let mut s = String::from("target");
    for p in &cal.params {
        s += &format!(",{0}_per_ln,{0}_tolerances_per_ln", p.name);
    }
    s += "\n";
    for (t, row) in sensitivities(cal, cur, runs).iter().enumerate() {
        s += &cal.targets[t].label().replace(',', "");
        for v in row {
            s += &v.map_or(",,".into(), |(dg, e)| format!(",{dg:.4e},{e:.4}"));
        }
        s += "\n";
    }
    crate::output::write_atomic(&r.opt.out.join("sensitivity.csv"), s.as_bytes())
}

/// A measured secant worth stepping on: the prior's sign, and not lost in the noise (at least a
/// tenth of the prior).
fn agrees(sec: f64, prior: f64) -> bool {
    sec * prior > 0.0 && sec.abs() >= 0.1 * prior.abs()
}

/// The measured d g / d ln(p) of target `t`: the secant through the latest two runs that differ
/// in parameter `p` alone, where it agrees with the prior's sign and is not lost in the noise
/// (a tenth of the prior); else the prior.
fn measured_slope(evals: &[Eval], target: &Target, t: usize, p: usize, prior: f64) -> f64 {
    let alone = |a: &Eval, b: &Eval| (0..a.x.len()).all(|j| (j == p) != (a.x[j] == b.x[j]));
    for (i, b) in evals.iter().enumerate().rev() {
        for a in evals[..i].iter().rev() {
            if let (true, Some(ma), Some(mb)) = (alone(a, b), a.measured[t], b.measured[t]) {
                let sec = (target.g(mb) - target.g(ma)) / (b.x[p].ln() - a.x[p].ln());
                return if agrees(sec, prior) { sec } else { prior };
            }
        }
    }
    prior
}

/// Between the stages, the one-to-one steps again from the best run, in the same order, on the
/// slopes the runs measured: the thesis' hand calibration goes round its order until every
/// property matches. Each step starts from the run before it, as by hand: on the SWS cylinder
/// of 2,457 grains (docs/validation.md) doubling μ brought φ within and E 1.5× high, which only
/// the next sweep's E_c step mends, so a cost test on each step would refuse the first and
/// stop. The joint stage's first step there moved every parameter at once on columns measured
/// at other points and lost φ. At most `REFINE_SWEEPS` sweeps, ending early at one that takes
/// no step; the joint stage then starts from the best run of all. Returns why the search ends
/// here, if it does.
fn refine(r: &mut Runner, bounds: &[(f64, f64)]) -> std::result::Result<Option<String>, HaltOr> {
    let cal = r.cal;
    let reach = r.reach.clone();
    let on: Vec<bool> = reach.iter().map(|x| x.is_none()).collect();
    let Some(mut cur) = best_eval(&r.evals, &on, &reach).cloned() else {
        return Ok(None);
    };
    let act: Vec<usize> = (0..cal.targets.len()).filter(|&k| on[k]).collect();
    if act.is_empty() || !cur.cost(&on).is_finite() {
        return Ok(None);
    }
    for _ in 0..REFINE_SWEEPS {
        let mut stepped = false;
        for (t, p, prior) in r.pairs.clone() {
            let Some(m) = cur.measured[t].filter(|_| on[t] && !cur.within(t)) else {
                continue;
            };
            let target = &cal.targets[t];
            let slope = measured_slope(&r.evals, target, t, p, prior);
            let lp = cur.x[p].ln();
            let f = target.g(m) - target.g(target.value);
            let next = (lp - (f / slope).clamp(-MAX_FACTOR.ln(), MAX_FACTOR.ln())).clamp(bounds[p].0, bounds[p].1);
            if (next - lp).abs() < 1e-9 {
                continue;
            }
            let x = with_param(cal, bounds, &cur.x, p, next);
            let e = r
                .round(vec![(x, format!("refine {} -> {}", cal.params[p].name, target.property))])?
                .remove(0);
            stepped = true;
            if !e.cost(&on).is_finite() {
                return Ok(None); // a failed run: the joint stage starts from the best one
            }
            cur = e;
            if act.iter().all(|&k| cur.within(k)) {
                return Ok(Some("every reachable target within tolerance after the refinement".into()));
            }
        }
        if !stepped {
            break;
        }
    }
    Ok(None)
}

/// `x` with parameter `j` set to e^`lnv`, within its range (`bounds`: the ranges' logarithms).
fn with_param(cal: &Calibration, bounds: &[(f64, f64)], x: &[f64], j: usize, lnv: f64) -> Vec<f64> {
    let mut x = x.to_vec();
    x[j] = lnv
        .clamp(bounds[j].0, bounds[j].1)
        .exp()
        .clamp(cal.params[j].range[0], cal.params[j].range[1]);
    x
}

/// The first stage, one to one in the thesis' order, from the run `cur`: a Newton step of each
/// target's own parameter on its prior sensitivity, then a secant step where one is not enough;
/// each run moves one parameter, so it also gives that parameter's column of `jac`. Targets found
/// unreachable go to `r.reach`. Returns why the search ends here, if it does.
fn one_to_one(
    r: &mut Runner,
    bounds: &[(f64, f64)],
    mut cur: Eval,
    jac: &mut [Option<Vec<f64>>],
) -> std::result::Result<Option<String>, HaltOr> {
    let cal = r.cal;
    let nt = cal.targets.len();
    let set = |x: &[f64], j: usize, lnv: f64| with_param(cal, bounds, x, j, lnv);
    let all_within = |e: &Eval| (0..nt).all(|k| e.within(k));
    for (t, p, prior) in r.pairs.clone() {
        let target = &cal.targets[t];
        let gv = target.g(target.value);
        let mut slope = prior;
        for _ in 0..STAGE_RUNS {
            if cur.within(t) {
                break;
            }
            let Some(m) = cur.measured[t] else { break };
            let (lp, f) = (cur.x[p].ln(), target.g(m) - gv);
            let next = (lp - (f / slope).clamp(-MAX_FACTOR.ln(), MAX_FACTOR.ln())).clamp(bounds[p].0, bounds[p].1);
            if (next - lp).abs() < 1e-9 {
                break; // at the end of the range, the target beyond it: judged below
            }
            let e = r
                .round(vec![(
                    set(&cur.x, p, next),
                    format!("one-to-one {} -> {}", cal.params[p].name, target.property),
                )])?
                .remove(0);
            let dl = e.x[p].ln() - lp;
            if e.residual.iter().chain(&cur.residual).all(|v| v.is_finite()) {
                jac[p] = Some((0..nt).map(|k| (e.residual[k] - cur.residual[k]) / dl).collect());
            }
            let Some(m2) = e.measured[t] else {
                break; // a failed run: the joint stage starts from the best one
            };
            let sec = (target.g(m2) - target.g(m)) / dl;
            // a parameter doubled or halved (or more) that moves its target by less than a
            // quarter of the tolerance, with the target further off than that: a flat response
            // (g is ln m for a relative target, so its tolerance is the relative one either way)
            if dl.abs() >= 2f64.ln() && (target.g(m2) - target.g(m)).abs() < 0.25 * target.tolerance && !e.within(t) {
                r.reach[t] = Some((cal.params[p].name.clone(), "flat".into()));
                if e.residual[t].abs() <= cur.residual[t].abs() {
                    cur = e;
                }
                break;
            }
            // the secant, where it agrees with the prior's sign and is not lost in the noise
            if agrees(sec, prior) {
                slope = sec;
            }
            // keep the move unless it made this target worse
            if e.residual[t].abs() <= cur.residual[t].abs() {
                cur = e;
            } else {
                break;
            }
        }
        // at an end of its range with the target still beyond it: not reachable
        if let (false, None, Some(m)) = (cur.within(t), &r.reach[t], cur.measured[t]) {
            let up = -(target.g(m) - gv) / slope > 0.0;
            let at = cur.x[p].ln();
            if (up && (at - bounds[p].1).abs() < 1e-9) || (!up && (at - bounds[p].0).abs() < 1e-9) {
                r.reach[t] = Some((cal.params[p].name.clone(), if up { "upper" } else { "lower" }.into()));
            }
        }
        if all_within(&cur) {
            return Ok(Some("every target within tolerance after the one-to-one stage".into()));
        }
    }
    Ok(None)
}

/// The second stage, joint, on the reachable targets and the parameters not pinned by an
/// unreachable one: Levenberg–Marquardt steps from the best run so far on `jac` (completed by
/// forward differences), updated by Broyden's rule. Returns why it stopped.
fn joint(r: &mut Runner, bounds: &[(f64, f64)], mut jac: Vec<Option<Vec<f64>>>) -> std::result::Result<String, HaltOr> {
    let cal = r.cal;
    let (nt, np) = (cal.targets.len(), cal.params.len());
    let set = |x: &[f64], j: usize, lnv: f64| with_param(cal, bounds, x, j, lnv);
    let reach = r.reach.clone();
    let on: Vec<bool> = reach.iter().map(|r| r.is_none()).collect();
    let pinned: Vec<bool> = cal
        .params
        .iter()
        .map(|p| reach.iter().flatten().any(|(name, _)| *name == p.name))
        .collect();
    let free: Vec<usize> = (0..np).filter(|&j| !pinned[j]).collect();
    let act: Vec<usize> = (0..nt).filter(|&k| on[k]).collect();
    let mut best = best_eval(&r.evals, &on, &reach).cloned().expect("a run was made");
    let reachable_within = |e: &Eval| act.iter().all(|&k| e.within(k));
    if act.is_empty() {
        return Ok("no target is left that the parameters can reach".into());
    }
    if reachable_within(&best) {
        return Ok("every reachable target within tolerance".into());
    }
    if free.is_empty() || act.is_empty() {
        return Ok("no free parameter is left for the targets still off".into());
    }
    if !best.cost(&on).is_finite() {
        return Ok("the best run so far did not measure every target".into());
    }
    fill_jacobian(r, bounds, &free, &on, &mut jac, &mut best)?;
    let (m, n) = (act.len(), free.len());
    let mut jm: Vec<Vec<f64>> = (0..m)
        .map(|i| (0..n).map(|c| jac[free[c]].as_ref().map_or(0.0, |col| col[act[i]])).collect())
        .collect();
    let rvec = |e: &Eval| -> Vec<f64> { act.iter().map(|&k| e.residual[k]).collect() };
    let mut mu = 1e-3;
    let mut fails = 0;
    loop {
        if reachable_within(&best) {
            return Ok("every reachable target within tolerance after the joint stage".into());
        }
        let rb = rvec(&best);
        let delta = lm_step(&jm, &rb, mu);
        let mut x = best.x.clone();
        let mut moved = 0.0f64;
        for (c, &j) in free.iter().enumerate() {
            let l = best.x[j].ln();
            let v = (l + delta[c].clamp(-MAX_FACTOR.ln(), MAX_FACTOR.ln())).clamp(bounds[j].0, bounds[j].1);
            moved = moved.max((v - l).abs());
            x = set(&x, j, v);
        }
        if moved < 1e-4 {
            return Ok(
                "no step changes the parameters any more (the ranges' ends, or a flat response): the closest the ranges allow".into(),
            );
        }
        let e = r.round(vec![(x, "joint".into())])?.remove(0);
        let re = rvec(&e);
        // Broyden's update on the step actually taken
        let dx: Vec<f64> = free.iter().map(|&j| e.x[j].ln() - best.x[j].ln()).collect();
        let dd: f64 = dx.iter().map(|v| v * v).sum();
        if dd > 0.0 && re.iter().all(|v| v.is_finite()) {
            for i in 0..m {
                let pred: f64 = (0..n).map(|c| jm[i][c] * dx[c]).sum();
                let corr = (re[i] - rb[i] - pred) / dd;
                for c in 0..n {
                    jm[i][c] += corr * dx[c];
                }
            }
        }
        if e.cost(&on) < best.cost(&on) {
            best = e;
            mu = (mu / 3.0).max(1e-6);
            fails = 0;
        } else {
            mu *= 4.0;
            fails += 1;
            if fails >= JOINT_FAILS {
                return Ok(format!(
                    "{JOINT_FAILS} joint steps in a row did not lower the residuals: the closest the ranges and the response's noise allow"
                ));
            }
        }
    }
}

/// The columns of `jac` for the `free` parameters that the one-to-one stage did not give, by
/// forward differences from `best` (one round); `best` is then the best run again.
fn fill_jacobian(
    r: &mut Runner,
    bounds: &[(f64, f64)],
    free: &[usize],
    on: &[bool],
    jac: &mut [Option<Vec<f64>>],
    best: &mut Eval,
) -> std::result::Result<(), HaltOr> {
    let cal = r.cal;
    let nt = cal.targets.len();
    let set = |x: &[f64], j: usize, lnv: f64| with_param(cal, bounds, x, j, lnv);
    let reach = r.reach.clone();
    let missing: Vec<usize> = free.iter().copied().filter(|&j| jac[j].is_none()).collect();
    if !missing.is_empty() {
        let pts = missing
            .iter()
            .map(|&j| {
                let l = best.x[j].ln();
                let h = if l + JACOBIAN_STEP <= bounds[j].1 {
                    JACOBIAN_STEP
                } else {
                    -JACOBIAN_STEP
                };
                (set(&best.x, j, l + h), format!("jacobian {}", cal.params[j].name))
            })
            .collect();
        let fd = r.round(pts)?;
        for (&j, e) in missing.iter().zip(&fd) {
            let dl = e.x[j].ln() - best.x[j].ln();
            jac[j] = Some(
                (0..nt)
                    .map(|k| {
                        if e.residual[k].is_finite() {
                            (e.residual[k] - best.residual[k]) / dl
                        } else {
                            0.0
                        }
                    })
                    .collect(),
            );
        }
        if let Some(b) = best_eval(&r.evals, on, &reach) {
            *best = b.clone();
        }
    }
    Ok(())
}

/// The Levenberg–Marquardt step: (JᵀJ + μ diag(JᵀJ)) δ = −Jᵀ r, by Gaussian elimination with
/// partial pivoting (a few unknowns).
fn lm_step(jac: &[Vec<f64>], r: &[f64], mu: f64) -> Vec<f64> {
    let n = jac.first().map_or(0, |row| row.len());
    let mut a = vec![vec![0.0; n + 1]; n];
    for i in 0..n {
        for j in 0..n {
            a[i][j] = jac.iter().map(|row| row[i] * row[j]).sum();
        }
        a[i][n] = -jac.iter().zip(r).map(|(row, ri)| row[i] * ri).sum::<f64>();
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += mu * row[i].max(1e-12) + 1e-12;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs())).unwrap_or(c);
        a.swap(c, p);
        let d = a[c][c];
        if d.abs() < 1e-300 {
            continue;
        }
        let pivot = a[c].clone();
        for (i, row) in a.iter_mut().enumerate() {
            if i != c {
                let f = row[c] / d;
                for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                    *x -= f * p;
                }
            }
        }
    }
    (0..n)
        .map(|i| if a[i][i].abs() < 1e-300 { 0.0 } else { a[i][n] / a[i][i] })
        .collect()
}

/// OUT/convergence.png: each target's measured over target value, run by run, with its band.
fn plot_convergence(out: &crate::output::OutDir, cal: &Calibration, evals: &[Eval]) -> Result<()> {
    use crate::plot::{Chart, Corner, Mark, Series};
    let mut c = Chart::new(
        format!("calibration: {}", if cal.name.is_empty() { &cal.material_name } else { &cal.name }),
        "run",
        "measured / target",
    )
    .legend(Corner::UpperRight);
    for (k, t) in cal.targets.iter().enumerate() {
        let pts: Vec<(f64, f64)> = evals
            .iter()
            .filter_map(|e| e.measured[k].map(|m| (e.run as f64, m / t.value)))
            .collect();
        c = c.with(Series::new(t.label(), pts, Mark::Line, k));
    }
    let n = evals.len().max(1) as f64;
    c = c.with(Series::new(
        "target",
        vec![(0.0, 1.0), (n - 1.0, 1.0)],
        Mark::Dashed,
        cal.targets.len(),
    ));
    crate::plot::write(out, "convergence.png", &c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_calibrated_material_is_the_one_the_best_run_tested() {
        let own = crate::model::Material::castlegate();
        let b0 = own.bond.unwrap();
        let base = MaterialEdit {
            bond_strength_scale: Some(1.6),
            friction: Some(0.46),
            ..Default::default()
        };
        let params = vec![Param {
            name: "bond_strength_scale".into(),
            range: [0.2, 20.0],
            start: 1.6,
        }];
        // the run's scale (2) replaces the base's (1.6): strengths x 2 of the specimen's own, and
        // the base's friction kept
        let m = calibrated_material(&own, &base, &params, &[2.0]);
        let b = m.bond.unwrap();
        assert_eq!(b.normal_strength, 2.0 * b0.normal_strength);
        assert_eq!(b.shear_strength, 2.0 * b0.shear_strength);
        let crate::model::ContactLaw::Linear(c) = &m.contact;
        assert_eq!(c.friction, 0.46);
        // a parameter the base does not scale, with the base's scale left as it is
        let params = vec![Param {
            name: "friction".into(),
            range: [0.2, 5.0],
            start: 0.46,
        }];
        let m = calibrated_material(&own, &base, &params, &[0.9]);
        assert_eq!(m.bond.unwrap().normal_strength, 1.6 * b0.normal_strength);
    }

    #[test]
    fn a_parameter_starts_from_the_bases_edit() {
        let err = |f: &str, m: String| Error::input(f, m);
        let specs: serde_json::Map<String, Value> = serde_json::from_str(
            r#"{ "bond_strength_scale": { "range": [0.2, 20] }, "friction": { "range": [0.2, 5] },
                 "contact_modulus": { "range": [1e9, 1e11], "start": 2e10 } }"#,
        )
        .unwrap();
        let base = MaterialEdit {
            bond_strength_scale: Some(1.6),
            friction: Some(0.46),
            ..Default::default()
        };
        let own = material_with(&crate::model::Material::castlegate(), &base);
        let p = check_parameters(&specs, Some(&own), &base, &err).unwrap();
        let start = |n: &str| p.iter().find(|q| q.name == n).unwrap().start;
        // the base scales the strengths by 1.6: a run's scale replaces that one, so it starts there
        assert_eq!(start("bond_strength_scale"), 1.6);
        assert_eq!(start("friction"), 0.46);
        assert_eq!(start("contact_modulus"), 2e10);
        // without an edit the scale starts at the specimen's own strengths
        let none = MaterialEdit::default();
        let own = material_with(&crate::model::Material::castlegate(), &none);
        let p = check_parameters(&specs, Some(&own), &none, &err).unwrap();
        assert_eq!(p.iter().find(|q| q.name == "bond_strength_scale").unwrap().start, 1.0);
        // a strength of its own under the base's scale would be scaled too: refused by name
        let specs: serde_json::Map<String, Value> = serde_json::from_str(r#"{ "bond_normal_strength": { "range": [1e7, 1e9] } }"#).unwrap();
        let own = material_with(&crate::model::Material::castlegate(), &base);
        let e = check_parameters(&specs, Some(&own), &base, &err).unwrap_err().to_string();
        assert!(
            e.contains("parameters.bond_normal_strength") && e.contains("scales the strengths"),
            "{e}"
        );
    }

    #[test]
    fn the_refinement_steps_on_the_secant_of_two_runs_that_moved_its_parameter_alone() {
        let young = Target {
            property: "young".into(),
            confinement: Some(1e6),
            value: 2e9,
            tolerance: 0.1,
        };
        let ev = |x: Vec<f64>, e: Option<f64>| Eval {
            run: 0,
            stage: String::new(),
            x,
            measured: vec![e],
            residual: vec![f64::NAN],
            spread: vec![None],
            wall_clock_s: 0.0,
            capped: vec![Vec::new()],
        };
        // E_c doubled alone: E 1 -> 1.5 GPa, d ln E / d ln E_c = ln 1.5 / ln 2 = 0.585
        let a = ev(vec![4e9, 0.5], Some(1e9));
        let b = ev(vec![8e9, 0.5], Some(1.5e9));
        // a later run that moved both parameters: not a secant of E_c alone
        let c = ev(vec![2e9, 1.0], Some(3e9));
        let want = 1.5f64.ln() / 2f64.ln();
        let got = measured_slope(&[a.clone(), b.clone(), c.clone()], &young, 0, 0, 0.5);
        assert!((got - want).abs() < 1e-12, "{got} against {want}");
        // no pair moved parameter 1 alone: the prior
        assert_eq!(measured_slope(&[a.clone(), b.clone(), c.clone()], &young, 0, 1, 0.2), 0.2);
        // a secant against the prior's sign, or under a tenth of it, is noise: the prior
        let flat = ev(vec![8e9, 0.5], Some(1.01e9));
        assert_eq!(measured_slope(&[a.clone(), flat], &young, 0, 0, 0.5), 0.5);
        let down = ev(vec![8e9, 0.5], Some(0.8e9));
        assert_eq!(measured_slope(&[a, down], &young, 0, 0, 0.5), 0.5);
    }

    #[test]
    fn the_lm_step_solves_a_linear_system_when_undamped() {
        // r = J x + r0 with J = [[2, 0], [1, 3]], r0 = [-4, -7]: the root is x = (2, 5/3)
        let jac = vec![vec![2.0, 0.0], vec![1.0, 3.0]];
        let d = lm_step(&jac, &[-4.0, -7.0], 0.0);
        assert!((d[0] - 2.0).abs() < 1e-9 && (d[1] - 5.0 / 3.0).abs() < 1e-9, "{d:?}");
        // damping shortens it along the same direction's quadrant
        let d2 = lm_step(&jac, &[-4.0, -7.0], 10.0);
        assert!(d2[0] > 0.0 && d2[0] < 2.0 && d2[1] > 0.0 && d2[1] < 5.0 / 3.0, "{d2:?}");
    }

    #[test]
    fn a_peak_at_the_strain_cap_is_a_lower_bound() {
        // four tests as a triaxial summary writes them: still rising at its cap (the UCS of the
        // Castlegate calibration's run 11 on the small cylinder), past its peak at its cap,
        // stopped at the residual with the peak at its last strain, and one without a peak
        let res = serde_json::json!({ "tests": [
            { "confinement": 0.0, "stopped_at": "axial strain", "axial_strain_final": 0.010002517787156466,
              "properties": { "peak": 18.4e6, "peak_strain": 0.0099 } },
            { "confinement": 2.41e6, "stopped_at": "axial strain", "axial_strain_final": 0.0100025,
              "properties": { "peak": 37.7e6, "peak_strain": 0.0095 } },
            { "confinement": 5.17e6, "stopped_at": "residual", "axial_strain_final": 0.011,
              "properties": { "peak": 55.9e6, "peak_strain": 0.0109 } },
            { "confinement": 7.58e6, "stopped_at": "axial strain", "axial_strain_final": 0.01,
              "properties": { "peak": null, "peak_strain": null } }
        ]});
        assert_eq!(capped_tests(&res), vec![0.0]);
        assert!(capped_tests(&serde_json::json!({})).is_empty());
        // what the report says of them: a strength is a lower bound, a fit is not through peaks
        assert_eq!(capped_note("young", &[]), None);
        let ucs = capped_note("ucs", &[0.0]).unwrap();
        assert!(
            ucs.starts_with("a lower bound: ") && ucs.contains("the test at σ3 = 0 MPa stopped"),
            "{ucs}"
        );
        let c = capped_note("cohesion", &[0.0, 2.41e6]).unwrap();
        assert!(
            c.starts_with("not from failure peaks: ") && c.contains("the tests at σ3 = 0, 2.41 MPa"),
            "{c}"
        );
    }

    #[test]
    fn targets_pair_with_their_parameters_in_the_thesis_order() {
        let t = |p: &str, c: Option<f64>| Target {
            property: p.into(),
            confinement: c,
            value: 1.0,
            tolerance: 0.1,
        };
        let p = |n: &str| Param {
            name: n.into(),
            range: [1.0, 2.0],
            start: 1.5,
        };
        let targets = [
            t("ucs", Some(0.0)),
            t("poisson", Some(1e6)),
            t("young", Some(1e6)),
            t("friction_angle", None),
        ];
        let params = [
            p("friction"),
            p("bond_strength_scale"),
            p("contact_modulus"),
            p("contact_stiffness_ratio"),
        ];
        let pairs: Vec<(usize, usize)> = pairing(&targets, &params).iter().map(|x| (x.0, x.1)).collect();
        // E -> E_c, ν -> k_n/k_s, UCS -> strengths, φ -> μ
        assert_eq!(pairs, vec![(2, 2), (1, 3), (0, 1), (3, 0)]);
    }

    /// A calibration of `targets` and `params` for the pairing functions alone.
    fn bare(targets: Vec<Target>, params: Vec<Param>) -> Calibration {
        Calibration {
            file: PathBuf::from("cal.json"),
            name: String::new(),
            material_name: "m".into(),
            base: Value::Null,
            confining: vec![0.0, 2.41e6],
            targets,
            params,
            budget: BudgetSpec::default(),
            specimen: Ok(PathBuf::from("s.spall")),
            seeds: Vec::new(),
            material: None,
            base_edit: MaterialEdit::default(),
            pairing: Pairing::Measured,
        }
    }

    #[test]
    fn measured_pairs_go_to_the_largest_effect_first_and_in_the_thesis_order() {
        let t = |p: &str, c: Option<f64>, v: f64, tol: f64| Target {
            property: p.into(),
            confinement: c,
            value: v,
            tolerance: tol,
        };
        let targets = vec![
            t("friction_angle", None, 46.5, 2.0),
            t("ucs", Some(0.0), 21.5e6, 0.1),
            t("young", Some(2.41e6), 5.1e9, 0.1),
            t("residual", Some(2.41e6), 9e6, 0.1),
        ];
        let p = |n: &str, x: f64| Param {
            name: n.into(),
            range: [x / 10.0, x * 10.0],
            start: x,
        };
        let params = vec![p("contact_modulus", 7e9), p("bonded_fraction", 0.3), p("friction", 0.5)];
        let cal = bare(targets, params);
        let ev = |run: usize, x: Vec<f64>, m: [f64; 4]| {
            let residual = (0..4).map(|k| cal.targets[k].residual(m[k])).collect();
            Eval {
                run,
                stage: String::new(),
                x,
                measured: m.iter().map(|&v| Some(v)).collect(),
                residual,
                spread: vec![None; 4],
                wall_clock_s: 0.0,
                capped: vec![Vec::new(); 4],
            }
        };
        let cur = ev(0, vec![7e9, 0.3, 0.5], [40.0, 10e6, 2e9, 5e6]);
        // each parameter doubled alone: E_c moves E most (and the UCS a little), λ the UCS far
        // more than E_c moves E, μ moves φ; nothing moves the residual by a quarter tolerance
        let runs = vec![
            ev(1, vec![14e9, 0.3, 0.5], [40.2, 10.5e6, 3e9, 5.01e6]),
            ev(2, vec![7e9, 0.6, 0.5], [41.0, 30e6, 2.6e9, 5.02e6]),
            ev(3, vec![7e9, 0.3, 1.0], [46.0, 11e6, 2.05e9, 5.0e6]),
        ];
        let (pairs, cols) = measured_pairs(&cal, &cur, &runs);
        let which: Vec<(usize, usize)> = pairs.iter().map(|x| (x.0, x.1)).collect();
        // UCS ← λ (15.8 tolerances per ln) first, then E ← E_c (5.8), then φ ← μ (4.3); taken
        // in the thesis' order: E, UCS, φ; the residual unpaired
        assert_eq!(which, vec![(2, 0), (1, 1), (0, 2)]);
        let l2 = 2f64.ln();
        assert!((pairs[0].2 - (3e9f64 / 2e9).ln() / l2).abs() < 1e-12, "{pairs:?}");
        assert!((pairs[1].2 - 3f64.ln() / l2).abs() < 1e-12, "{pairs:?}");
        assert!((pairs[2].2 - 6.0 / l2).abs() < 1e-12, "{pairs:?}");
        // the Jacobian's columns: residual changes per unit ln p
        let c0 = cols[0].as_ref().unwrap();
        assert!((c0[2] - (cal.targets[2].residual(3e9) - cal.targets[2].residual(2e9)) / l2).abs() < 1e-9);
        // where λ moves E more than E_c does, E takes λ and the UCS is left its next best
        let runs2 = vec![
            ev(1, vec![14e9, 0.3, 0.5], [40.2, 12e6, 2.2e9, 5.0e6]),
            ev(2, vec![7e9, 0.6, 0.5], [41.0, 11e6, 8e9, 5.0e6]),
            ev(3, vec![7e9, 0.3, 1.0], [46.0, 10.1e6, 2.05e9, 5.0e6]),
        ];
        let (pairs2, _) = measured_pairs(&cal, &cur, &runs2);
        let which2: Vec<(usize, usize)> = pairs2.iter().map(|x| (x.0, x.1)).collect();
        assert_eq!(which2, vec![(2, 1), (1, 0), (0, 2)]);
        // a failed run (no measurement) pairs nothing through its parameter
        let mut runs3 = runs.clone();
        runs3[1].measured = vec![None; 4];
        runs3[1].residual = vec![f64::NAN; 4];
        let (pairs3, cols3) = measured_pairs(&cal, &cur, &runs3);
        assert!(pairs3.iter().all(|x| x.1 != 1), "{pairs3:?}");
        assert!(cols3[1].is_none());
        // a parameter left over whose effect falls short of a quarter tolerance per doubling
        // (μ on E: ln 1.025 / ln 2 / 0.1 · ln 2 = 0.247) pairs nothing: E is left to the joint
        // stage
        let runs4 = vec![
            ev(1, vec![14e9, 0.3, 0.5], [40.0, 20e6, 2e9, 5.0e6]),
            ev(2, vec![7e9, 0.6, 0.5], [46.0, 10e6, 2e9, 5.0e6]),
            ev(3, vec![7e9, 0.3, 1.0], [40.0, 10e6, 2.05e9, 5.0e6]),
        ];
        let (pairs4, _) = measured_pairs(&cal, &cur, &runs4);
        let which4: Vec<(usize, usize)> = pairs4.iter().map(|x| (x.0, x.1)).collect();
        assert_eq!(which4, vec![(1, 0), (0, 1)]);
        assert_eq!(
            cal.pairs_text(&pairs),
            "young at σ3 = 2.41 MPa ← contact_modulus, ucs at σ3 = 0 MPa ← bonded_fraction, friction_angle ← friction (measured order)"
        );
    }
}
