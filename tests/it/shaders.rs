//! Every WGSL module parses and validates with naga (no device needed), and the Rust mirrors of
//! the WGSL structs have the sizes naga computes.

use spall::engine::layout::*;

#[test]
fn all_shaders_validate() {
    for s in spall::shaders::all() {
        if let Err(e) = spall::shaders::validate(&s) {
            panic!("{e}");
        }
    }
}

#[test]
fn layout_matches_wgsl() {
    let src = &spall::shaders::all()[0];
    let module = spall::shaders::validate(src).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let mut seen = 0;
    for (handle, ty) in module.types.iter() {
        let want = match ty.name.as_deref() {
            Some("Params") => std::mem::size_of::<GpuParams>(),
            Some("Particle") => std::mem::size_of::<GpuParticle>(),
            Some("NbrEntry") => std::mem::size_of::<NbrEntry>(),
            Some("Wall") => std::mem::size_of::<GpuWall>(),
            Some("Ctrl") => std::mem::size_of::<GpuCtrl>(),
            Some("Bond") => std::mem::size_of::<GpuBond>(),
            Some("Event") => std::mem::size_of::<GpuEvent>(),
            _ => continue,
        };
        seen += 1;
        assert_eq!(layouter[handle].size as usize, want, "size of {:?}", ty.name);
    }
    assert_eq!(seen, 7, "all mirrored structs found");
}
