//! WGSL sources: each kernel file of `shaders/` is prefixed with the shared prelude; the scan
//! template is instantiated once per array it sums. `validate_all` runs naga on every module
//! without a device.

use crate::error::{Error, Result};

pub const PRELUDE: &str = include_str!("../shaders/shared/prelude.wgsl");
const GRID: &str = include_str!("../shaders/grid.wgsl");
const NBR: &str = include_str!("../shaders/nbr.wgsl");
const CONTACT: &str = include_str!("../shaders/contact.wgsl");
const INTEGRATE: &str = include_str!("../shaders/integrate.wgsl");
const STEP: &str = include_str!("../shaders/step.wgsl");
const BOND: &str = include_str!("../shaders/bond.wgsl");
const CRUSH: &str = include_str!("../shaders/crush.wgsl");
const FIRE: &str = include_str!("../shaders/fire.wgsl");
const SCAN: &str = include_str!("../shaders/scan.wgsl");

/// A compiled-to-be module: its name and full WGSL text.
pub struct ShaderSource {
    pub name: &'static str,
    pub code: String,
}

fn with_prelude(name: &'static str, body: &str) -> ShaderSource {
    ShaderSource {
        name,
        code: format!("{PRELUDE}\n{body}"),
    }
}

fn scan_instance(name: &'static str, load: &str, store: &str, len: &str) -> ShaderSource {
    let body = SCAN
        .replace("{{NAME}}", name)
        .replace("{{LOAD}}", load)
        .replace("{{STORE}}", store)
        .replace("{{LEN}}", len);
    with_prelude(name, &body)
}

/// Every module the engine uses.
pub fn all() -> Vec<ShaderSource> {
    vec![
        with_prelude("grid", GRID),
        with_prelude("nbr", NBR),
        with_prelude("contact", &CONTACT.replace("{{WITH_SUMS}}", "false")),
        with_prelude("contact_sums", &CONTACT.replace("{{WITH_SUMS}}", "true")),
        with_prelude("bond", BOND),
        with_prelude("crush", &CRUSH.replace("{{WITH_SUMS}}", "false")),
        with_prelude("crush_sums", &CRUSH.replace("{{WITH_SUMS}}", "true")),
        with_prelude("integrate", INTEGRATE),
        with_prelude("step", STEP),
        with_prelude("fire", FIRE),
        scan_instance(
            "scan_cells",
            "atomicLoad(&cell_start[i])",
            "atomicStore(&cell_start[i], v)",
            "params.n_cells",
        ),
        scan_instance("scan_nbr", "nbr_start[i]", "nbr_start[i] = v", "params.n_particles"),
    ]
}

/// Parses and validates a module with naga; returns the module for layout checks.
pub fn validate(src: &ShaderSource) -> Result<naga::Module> {
    let module = naga::front::wgsl::parse_str(&src.code).map_err(|e| Error::Shader {
        name: src.name.to_string(),
        message: e.emit_to_string(&src.code),
    })?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .map_err(|e| Error::Shader {
            name: src.name.to_string(),
            message: e.emit_to_string(&src.code),
        })?;
    Ok(module)
}

/// Validates every module.
pub fn validate_all() -> Result<()> {
    for s in all() {
        validate(&s)?;
    }
    Ok(())
}
