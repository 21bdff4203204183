//! WGSL sources. A module is the constants generated from the Rust side
//! (`engine::layout::wgsl_constants`), the shared prelude (structs, bindings, fixed-point
//! helpers), the laws it evaluates (`shaders/laws/`), then the kernel file itself. Variants of a
//! module (with or without the sums of a submission's last step, the two scans) are pipeline
//! override constants, not text templates. `validate` runs naga on a module without a device;
//! `bindings_used` tells which bindings each entry point touches, which is what its bind-group
//! layout holds (`engine::kernels`).
//!
//! The hot loads (particles, neighbour entries, forces, build positions) go through the
//! functions of `shaders/shared/loads32.wgsl` or, on adapters with 64-bit integers,
//! `loads64.wgsl`: the same values, bit for bit, from half as many loaded components
//! (`LoadWidth`).

use crate::error::{Error, Result};
use std::collections::BTreeSet;

pub const PRELUDE: &str = include_str!("../shaders/shared/prelude.wgsl");
const LOADS32: &str = include_str!("../shaders/shared/loads32.wgsl");
const LOADS64: &str = include_str!("../shaders/shared/loads64.wgsl");

/// How the kernels load the state of the hot paths: one 32-bit word per loaded component
/// (every adapter), or two words per component through 64-bit views of the same buffers
/// (adapters with `SHADER_INT64`). Both give the same bits; on CPU adapters, where each loaded
/// component of each lane costs the same whatever its width, the wide loads are faster.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LoadWidth {
    W32,
    W64,
}

impl LoadWidth {
    pub fn bits(self) -> u32 {
        match self {
            LoadWidth::W32 => 32,
            LoadWidth::W64 => 64,
        }
    }
}
/// The contact law (SPEC §4): linear springs with slip.
pub const LAW_LINEAR: &str = include_str!("../shaders/laws/linear.wgsl");
/// The bond law (SPEC §5): parallel bonds that break in tension or shear.
pub const LAW_PARALLEL_BOND: &str = include_str!("../shaders/laws/parallel_bond.wgsl");
/// The crushing law (SPEC §6).
pub const LAW_CRUSHING: &str = include_str!("../shaders/laws/crushing.wgsl");
const GRID: &str = include_str!("../shaders/grid.wgsl");
const NBR: &str = include_str!("../shaders/nbr.wgsl");
const CONTACT: &str = include_str!("../shaders/contact.wgsl");
const INTEGRATE: &str = include_str!("../shaders/integrate.wgsl");
const STEP: &str = include_str!("../shaders/step.wgsl");
const BOND: &str = include_str!("../shaders/bond.wgsl");
const CRUSH: &str = include_str!("../shaders/crush.wgsl");
const FIRE: &str = include_str!("../shaders/fire.wgsl");
const SCAN: &str = include_str!("../shaders/scan.wgsl");

/// A module: its name and full WGSL text.
pub struct ShaderSource {
    pub name: &'static str,
    pub code: String,
}

fn module(name: &'static str, laws: &[&str], body: &str, width: LoadWidth) -> ShaderSource {
    let mut code = crate::engine::layout::wgsl_constants();
    code.push('\n');
    code.push_str(PRELUDE);
    code.push('\n');
    code.push_str(match width {
        LoadWidth::W32 => LOADS32,
        LoadWidth::W64 => LOADS64,
    });
    for law in laws {
        code.push('\n');
        code.push_str(law);
    }
    code.push('\n');
    code.push_str(body);
    ShaderSource { name, code }
}

/// The head every module starts with: the generated constants and the prelude (for probes and
/// tests that add a kernel of their own).
pub fn prelude() -> String {
    module("prelude", &[], "", LoadWidth::W32).code
}

/// Every module the engine uses, with the 32-bit loads (what every adapter runs).
pub fn all() -> Vec<ShaderSource> {
    all_with(LoadWidth::W32)
}

/// Every module the engine uses, with loads of `width`.
pub fn all_with(width: LoadWidth) -> Vec<ShaderSource> {
    let m = |name, laws: &[&str], body| module(name, laws, body, width);
    vec![
        m("grid", &[], GRID),
        m("nbr", &[], NBR),
        m("contact", &[LAW_LINEAR], CONTACT),
        m("bond", &[LAW_PARALLEL_BOND], BOND),
        m("crush", &[LAW_CRUSHING], CRUSH),
        m("integrate", &[], INTEGRATE),
        m("step", &[], STEP),
        m("fire", &[], FIRE),
        m("scan", &[], SCAN),
    ]
}

/// The module of this name (32-bit loads).
pub fn named(name: &str) -> Option<ShaderSource> {
    all().into_iter().find(|s| s.name == name)
}

/// A parsed and validated module with naga's analysis of it.
pub struct Checked {
    pub module: naga::Module,
    pub info: naga::valid::ModuleInfo,
}

/// Parses and validates a module with naga.
pub fn validate(src: &ShaderSource) -> Result<Checked> {
    let module = naga::front::wgsl::parse_str(&src.code).map_err(|e| Error::Shader {
        name: src.name.to_string(),
        message: e.emit_to_string(&src.code),
    })?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::SHADER_INT64)
        .validate(&module)
        .map_err(|e| Error::Shader {
            name: src.name.to_string(),
            message: e.emit_to_string(&src.code),
        })?;
    Ok(Checked { module, info })
}

/// Validates every module, with both load widths.
pub fn validate_all() -> Result<()> {
    for w in [LoadWidth::W32, LoadWidth::W64] {
        for s in all_with(w) {
            validate(&s)?;
        }
    }
    Ok(())
}

/// The group-0 bindings the entry point `entry` of a checked module reads or writes, with the
/// name of the variable bound there.
pub fn bindings_used(checked: &Checked, entry: &str) -> Option<BTreeSet<(u32, String)>> {
    let (index, _) = checked.module.entry_points.iter().enumerate().find(|(_, e)| e.name == entry)?;
    let uses = checked.info.get_entry_point(index);
    let mut out = BTreeSet::new();
    for (handle, var) in checked.module.global_variables.iter() {
        if let Some(b) = &var.binding {
            if !uses[handle].is_empty() {
                out.insert((b.binding, var.name.clone().unwrap_or_default()));
            }
        }
    }
    Some(out)
}

/// Every group-0 binding the prelude declares, with the variable's name.
pub fn bindings_declared(width: LoadWidth) -> Result<Vec<(u32, String)>> {
    let checked = validate(&module("prelude", &[], "", width))?;
    let mut out: Vec<(u32, String)> = checked
        .module
        .global_variables
        .iter()
        .filter_map(|(_, v)| v.binding.as_ref().map(|b| (b.binding, v.name.clone().unwrap_or_default())))
        .collect();
    out.sort();
    Ok(out)
}
