#![allow(dead_code)]
use spall::gpu::Gpu;

/// Opens the default adapter (lavapipe on CI).
pub fn gpu() -> Gpu {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("spall-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    Gpu::new(None).expect("a GPU adapter (install mesa-vulkan-drivers for lavapipe)")
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}
