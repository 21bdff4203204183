//! The GPU contract, checked without a device: every WGSL module parses and validates with
//! naga; every mirrored struct has, field by field, the names and offsets naga computes for its
//! WGSL twin, and the same size; the buffer table binds what the prelude declares; the generated
//! constants are the Rust values; each kernel's layout holds exactly the bindings it uses.

use spall::engine::buffers::{buffer_at, BUFFERS, VIEWS64};
use spall::engine::kernels::{bindings_per_kernel, storage_buffers_needed, KERNELS};
use spall::engine::layout::*;
use spall::shaders::LoadWidth;
use std::mem::{offset_of, size_of};

#[test]
fn all_shaders_validate() {
    for w in [LoadWidth::W32, LoadWidth::W64] {
        for s in spall::shaders::all_with(w) {
            if let Err(e) = spall::shaders::validate(&s) {
                panic!("{w:?}: {e}");
            }
        }
    }
}

/// Every kernel, with both load widths and its pipeline constants, translates with naga to MSL
/// (Metal 2.4, which has 64-bit integers) and HLSL (shader model 6.0): what wgpu's Metal and
/// DX12 backends do before their own compilers, which are not on this machine.
#[test]
fn every_kernel_translates_for_metal_and_dx12() {
    use naga::back::{hlsl, msl};
    for w in [LoadWidth::W32, LoadWidth::W64] {
        let modules = spall::shaders::all_with(w);
        for k in KERNELS.iter() {
            let src = modules.iter().find(|m| m.name == k.module).unwrap();
            let c = spall::shaders::validate(src).unwrap();
            let mut constants = naga::back::PipelineConstants::default();
            for (name, v) in k.constants {
                constants.insert(name.to_string(), *v);
            }
            let ep = (naga::ShaderStage::Compute, k.entry);
            let (module, info) = naga::back::pipeline_constants::process_overrides(&c.module, &c.info, Some(ep), &constants)
                .unwrap_or_else(|e| panic!("{w:?} {}: overrides: {e}", k.entry));
            let mo = msl::Options {
                lang_version: (2, 4),
                ..Default::default()
            };
            let mp = msl::PipelineOptions {
                entry_point: Some((ep.0, k.entry.to_string())),
                ..Default::default()
            };
            let (text, _) = msl::write_string(&module, &info, &mo, &mp).unwrap_or_else(|e| panic!("{w:?} {}: MSL: {e}", k.entry));
            // the kernels that load through the views reach Metal with 64-bit integers; the 32-bit
            // modules have none
            let wide = ["contact_forces", "integrate", "nbr_count", "nbr_fill"].contains(&k.entry);
            if w == LoadWidth::W32 || wide {
                assert_eq!(text.contains("ulong"), w == LoadWidth::W64, "{w:?} {}", k.entry);
            }
            let ho = hlsl::Options {
                shader_model: hlsl::ShaderModel::V6_0,
                ..Default::default()
            };
            let hp = hlsl::PipelineOptions {
                entry_point: Some((ep.0, k.entry.to_string())),
            };
            let mut out = String::new();
            hlsl::Writer::new(&mut out, &ho, &hp)
                .write(&module, &info, None)
                .unwrap_or_else(|e| panic!("{w:?} {}: HLSL: {e}", k.entry));
            assert!(out.contains(k.entry), "{w:?}: the HLSL has {}", k.entry);
        }
    }
}

/// (name, offset) of every field of a Rust mirror, in declaration order.
macro_rules! fields {
    ($ty:ty; $($f:ident),* $(,)?) => {
        (size_of::<$ty>(), vec![$((stringify!($f), offset_of!($ty, $f))),*])
    };
}

#[test]
fn struct_layouts_match_wgsl() {
    let checked = spall::shaders::validate(&spall::shaders::named("contact").unwrap()).unwrap();
    let module = &checked.module;
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let mirrors = [
        (
            "Params",
            fields!(GpuParams; n_particles, n_walls, n_cells, dispatch_x, grid_origin, cell_size, grid_dims,
                nbr_capacity, contact_modulus, stiffness_ratio, friction, damping, gravity, skin, dt_fixed,
                dt_safety, dt_max, n_blocks_cells, n_blocks_nbr, max_radius, n_bonds, model_flags, crush_radius,
                crush_n_min, event_capacity, minimise, group_velocity, group_spin),
        ),
        (
            "Particle",
            fields!(GpuParticle; pos_hi, radius, pos_lo, mass, vel, inertia, spin, stiffness_factor, flags,
                crush_strength, crush_porosity, load),
        ),
        (
            "Bond",
            fields!(GpuBond; a, b, state, radius, rest_hi, rest_lo, kn, ks, sn, ss, fnorm, mtwist, fs, energy, ms, step),
        ),
        ("Event", fields!(GpuEvent; code, step, value, other, pos, time)),
        ("NbrEntry", fields!(NbrEntry; shear, id)),
        (
            "Wall",
            fields!(GpuWall; p_hi, kind, p_lo, normal_stiffness, n, shear_stiffness, vel, friction, radius_hi,
                radius_lo, radial_vel, enabled, ref_p, ref_radius, axis, _w0, _w1, _w2),
        ),
        (
            "Ctrl",
            fields!(GpuCtrl; rebuild, overflow, dt_min_bits, n_events, step, rebuilds, dt, dt_prev, time_hi, time_lo,
                nbr_total, halt, dt_crit, fire_alpha, fire_count, fire_mix, fault, fault_kind, fault_step, _c0),
        ),
    ];
    let mut seen = 0;
    for (handle, ty) in module.types.iter() {
        let Some(name) = ty.name.as_deref() else { continue };
        let Some((_, (size, rust))) = mirrors.iter().find(|(n, _)| *n == name) else {
            continue;
        };
        seen += 1;
        assert_eq!(layouter[handle].size as usize, *size, "size of {name}");
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        let wgsl: Vec<(String, usize)> = members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
            .collect();
        let rust: Vec<(String, usize)> = rust.iter().map(|(n, o)| (n.to_string(), *o)).collect();
        assert_eq!(wgsl, rust, "fields of {name} (WGSL left, Rust right)");
    }
    assert_eq!(seen, mirrors.len(), "every mirrored struct found in the prelude");
}

#[test]
fn buffer_table_binds_what_the_prelude_declares() {
    let declared = spall::shaders::bindings_declared(LoadWidth::W32).unwrap();
    let table: Vec<(u32, String)> = BUFFERS.iter().map(|b| (b.buf as u32, b.name.to_string())).collect();
    assert_eq!(declared, table);
    // the 64-bit loads add their views, each over the buffer it is named for
    let declared = spall::shaders::bindings_declared(LoadWidth::W64).unwrap();
    let mut with_views = table.clone();
    with_views.extend(VIEWS64.iter().map(|(b, _, name)| (*b, name.to_string())));
    assert_eq!(declared, with_views);
    for (b, buf, name) in VIEWS64 {
        assert_eq!(buffer_at(b), buf);
        assert_eq!(format!("{}64", buf.spec().name), name, "view {b} is named for its buffer");
    }
}

#[test]
fn generated_constants_are_the_rust_values() {
    let text = wgsl_constants();
    assert!(text.contains("const WG: u32 = 64u;"), "{text}");
    assert!(text.contains(&format!("const WALL_BIT: u32 = {}u;", 0x8000_0000u32)));
    assert!(text.contains(&format!("const SCAN_BLOCK: u32 = {}u;", SCAN_WG * SCAN_PER_THREAD)));
    assert!(text.contains("const POS_SCALE: f32 = 4503599627370496.0;"), "{text}");
    assert!(text.contains("const POS_UNIT: f32 = 2.220446049250313e-16;"), "{text}");
    // every float reads back to the same f32 (naga's constant evaluator parses the text)
    let src = spall::shaders::ShaderSource {
        name: "constants",
        code: format!("{text}\n@compute @workgroup_size(1) fn main() {{}}"),
    };
    let checked = spall::shaders::validate(&src).unwrap();
    for (name, want) in SHARED_F32 {
        let (_, c) = checked
            .module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not declared"));
        let got = match checked.module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::F32(v)) => v,
            ref e => panic!("{name}: {e:?}"),
        };
        assert_eq!(got.to_bits(), want.to_bits(), "{name}");
    }
}

#[test]
fn each_kernel_binds_only_what_it_uses() {
    let per = bindings_per_kernel(LoadWidth::W32).unwrap();
    assert_eq!(per.len(), KERNELS.len());
    let name = |b: u32| BUFFERS[b as usize].name;
    let uses = |k: &str| -> Vec<&str> {
        let i = KERNELS.iter().position(|s| format!("{:?}", s.kernel) == k).unwrap();
        per[i].iter().map(|&b| name(b)).collect()
    };
    // the contact kernel reads the lists, walls and bond outputs, never the grid
    let contact = uses("ContactForces");
    for want in ["particles", "fm", "ctrl", "walls", "nbr_start", "nbr", "bond_out", "bond_refs"] {
        assert!(contact.contains(&want), "contact_forces uses {want}: {contact:?}");
    }
    for not in ["cell_start", "sorted", "old_nbr", "scan_blocks", "bonds"] {
        assert!(!contact.contains(&not), "contact_forces does not use {not}: {contact:?}");
    }
    assert_eq!(uses("StepEnd"), ["params", "ctrl", "walls"]);
    // the busiest kernel sets what an adapter must allow per stage (Metal and DX12 allow 31,
    // WebGPU's default is 8): 9 today, the contact kernel's (the README says so)
    let most = storage_buffers_needed(LoadWidth::W32).unwrap();
    assert_eq!(most, 9, "a kernel binds {most} storage buffers: update the README's figure");
    assert!(most >= contact.len() as u32 - 1);
    // the 64-bit loads: the contact kernel loads through the views and stores through the
    // table's bindings, so it binds both (adapters that allow fewer run the 32-bit loads)
    let wide = bindings_per_kernel(LoadWidth::W64).unwrap();
    let i = KERNELS.iter().position(|s| format!("{:?}", s.kernel) == "ContactForces").unwrap();
    let names: Vec<String> = wide[i]
        .iter()
        .map(|&b| {
            BUFFERS
                .get(b as usize)
                .map_or_else(|| VIEWS64.iter().find(|v| v.0 == b).unwrap().2.to_string(), |s| s.name.to_string())
        })
        .collect();
    for want in ["particles64", "nbr64", "particles", "nbr", "fm"] {
        assert!(names.iter().any(|n| n == want), "64-bit contact_forces binds {want}: {names:?}");
    }
    assert_eq!(storage_buffers_needed(LoadWidth::W64).unwrap(), 11, "the README's figure");
}
