//! Bad input: every kind of malformed or out-of-range scenario is refused with its own error
//! naming the file, the field and the allowed range (no GPU needed).

use spall::scenario::parse;
use std::path::Path;

fn err(json: &str) -> String {
    match parse(json, Path::new("scenarios/test.json")) {
        Ok(_) => panic!("accepted: {json}"),
        Err(e) => e.to_string(),
    }
}

const BASE_PARTICLES: &str = r#""particles": { "list": [ { "pos": [0, 0, 0], "radius": 0.001 } ] }"#;

fn with(extra: &str) -> String {
    format!("{{ {BASE_PARTICLES}, \"steps\": 10{extra} }}")
}

#[test]
fn valid_base_scenario_parses() {
    let r = parse(&with(""), Path::new("x.json")).unwrap();
    assert_eq!(r.particles.len(), 1);
}

#[test]
fn syntax_error_names_file_and_position() {
    let e = err("{ \"steps\": 10, ");
    assert!(e.starts_with("scenarios/test.json: (syntax)"), "{e}");
    assert!(e.contains("line 1"), "{e}");
}

#[test]
fn unknown_field_is_refused() {
    let e = err(&with(", \"stpes\": 3"));
    assert!(e.contains("scenarios/test.json: stpes: unknown field `stpes`"), "{e}");
}

#[test]
fn errors_deep_in_the_file_name_the_full_path_once() {
    // a wrong type: its path, not "(schema)"
    let e = err(&with(r#", "output": { "track": [0, "a"] }"#));
    assert!(
        e.contains("scenarios/test.json: output.track[1]: invalid type: string \"a\""),
        "{e}"
    );
    // inside a wall's geometry (a flattened object, where serde knows only the wall's path)
    let e = err(&with(r#", "walls": [ { "box": { "min": [0, 0, "a"], "max": [1, 1, 1] } } ]"#));
    assert!(
        e.contains("scenarios/test.json: walls[0].box.min[2]: invalid type: string \"a\""),
        "{e}"
    );
    let e = err(&with(r#", "walls": [ { "box_fit": { } } ]"#));
    assert!(e.contains("walls[0].box_fit.margin: missing field `margin`"), "{e}");
    let e = err(&with(r#", "servo": { "box": { "stress": [1, 2] } }"#));
    assert!(e.contains("servo.box.stress: invalid length 2"), "{e}");
    // an object written as an array (serde would read its fields in order)
    let e = err(&with(r#", "output": []"#));
    assert!(e.contains("output: expected an object { .. }, found an array"), "{e}");
    // a one-of-two type says what it takes
    let e = err(&with(r#", "walls": [ { "box_fit": { "margin": 0 }, "strain_rate": [1, 2] } ]"#));
    assert!(
        e.contains("walls[0].strain_rate: expected a strain rate [1/s]: one number, or one per axis [x, y, z]; found [1,2]"),
        "{e}"
    );
    let e = err(&with(
        r#", "output": { "regions": [ { "name": "r", "sphere": { "centre": [0, 0, 0], "radius": 1 } } ] }"#,
    ));
    assert!(e.contains("output.regions[0]"), "{e}");
    let e = err("{ \"steps\": 10, ");
    assert_eq!(e.matches("line 1").count(), 1, "{e}");
    // a byte-order mark is not an error
    let text = format!("\u{feff}{}", with(""));
    assert!(spall::scenario::parse(&text, Path::new("bom.json")).is_ok());
}

#[test]
fn missing_required_field() {
    let e = err(&format!("{{ {BASE_PARTICLES} }}"));
    assert!(e.contains("missing field `steps`"), "{e}");
}

#[test]
fn zero_steps() {
    let e = err(&format!("{{ {BASE_PARTICLES}, \"steps\": 0 }}"));
    assert!(e.contains(": steps: must be at least 1"), "{e}");
}

#[test]
fn negative_radius() {
    let e = err(r#"{ "particles": { "list": [ { "pos": [0, 0, 0], "radius": -1 } ] }, "steps": 10 }"#);
    assert!(e.contains("particles.list[0].radius: must be a finite number > 0 (got -1)"), "{e}");
}

#[test]
fn friction_out_of_range() {
    let e = err(&with(r#", "material": { "contact": { "linear": { "friction": -0.5 } } }"#));
    assert!(
        e.contains("material.contact.linear.friction: must be in [0, 100] (got -0.5)"),
        "{e}"
    );
}

#[test]
fn damping_out_of_range() {
    let e = err(&with(r#", "material": { "damping": 1.5 }"#));
    assert!(e.contains("material.damping: must be in [0, 1] (got 1.5)"), "{e}");
}

#[test]
fn time_step_safety_out_of_range() {
    let e = err(&with(r#", "time_step": { "auto": { "safety": 2.0, "max": 1e-6 } }"#));
    assert!(e.contains("time_step.auto.safety: must be in [0.001, 1] (got 2)"), "{e}");
}

#[test]
fn zero_wall_normal() {
    let e = err(&with(r#", "walls": [ { "plane": { "point": [0, 0, 0], "normal": [0, 0, 0] } } ]"#));
    assert!(e.contains("walls[0].plane.normal: must be a non-zero direction"), "{e}");
}

#[test]
fn inverted_box() {
    let e = err(&with(r#", "walls": [ { "box": { "min": [1, 0, 0], "max": [0, 1, 1] } } ]"#));
    assert!(e.contains("walls[0].box: max must exceed min"), "{e}");
}

#[test]
fn too_many_walls() {
    let e = err(&with(
        r#", "walls": [ { "box": { "min": [0, 0, 0], "max": [1, 1, 1] } }, { "box": { "min": [0, 0, 0], "max": [1, 1, 1] } } ]"#,
    ));
    assert!(e.contains("walls: at most 8 walls (a box counts 6; got 12)"), "{e}");
}

#[test]
fn undefined_group() {
    let e = err(r#"{ "particles": { "list": [ { "pos": [0, 0, 0], "radius": 0.001, "group": "top" } ] }, "steps": 10 }"#);
    assert!(e.contains("particles.list[0].group: group 'top' is not defined"), "{e}");
}

#[test]
fn fixed_and_driven_group() {
    let e = err(&with(r#", "groups": { "top": { "fixed": true, "velocity": [0, 0, 1] } }"#));
    assert!(e.contains("groups.top: give either"), "{e}");
}

#[test]
fn tracked_particle_out_of_range() {
    let e = err(&with(r#", "output": { "track": [5] }"#));
    assert!(e.contains("output.track[0]: particle 5 does not exist (0..1)"), "{e}");
}

#[test]
fn missing_csv_names_the_path() {
    let e = err(r#"{ "particles": { "csv": "no/such/pack.csv" }, "steps": 10 }"#);
    assert!(e.contains("scenarios/no/such/pack.csv"), "{e}");
    assert!(e.contains("No such file"), "{e}");
}

#[test]
fn malformed_csv_names_line_and_column() {
    let scratch = crate::common::temp_dir("csv");
    let dir = scratch.path();
    std::fs::write(dir.join("bad.csv"), "x,y,z,radius\n0,0,0,0.001\n0,abc,0,0.001\n").unwrap();
    let scen = dir.join("s.json");
    let e = match parse(r#"{ "particles": { "csv": "bad.csv" }, "steps": 10 }"#, &scen) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("bad.csv:3: column 'y' is not a finite number: 'abc'"), "{e}");
    std::fs::write(dir.join("bad.csv"), "x,y,radius\n0,0,0.001\n").unwrap();
    let e = parse(r#"{ "particles": { "csv": "bad.csv" }, "steps": 10 }"#, &scen)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("bad.csv:1: header must name the columns x, y, z and radius"), "{e}");
}

#[test]
fn dense_box_solid_fraction_out_of_range() {
    let e = err(r#"{ "particles": { "dense_box": { "count": 10, "radius": [0.001, 0.002], "solid_fraction": 0.9 } }, "steps": 10 }"#);
    assert!(
        e.contains("particles.dense_box.solid_fraction: must be in [0.01, 0.6] (got 0.9)"),
        "{e}"
    );
}

#[test]
fn bad_region() {
    let e = err(&with(
        r#", "output": { "regions": [ { "name": "core", "sphere": { "center": [0, 0, 0], "radius": 0 } } ] }"#,
    ));
    assert!(
        e.contains("output.regions[0].sphere.radius: must be a finite number > 0 (got 0)"),
        "{e}"
    );
    let e = err(&with(
        r#", "output": { "regions": [ { "name": "a b", "box": { "min": [0, 0, 0], "max": [1, 1, 1] } } ] }"#,
    ));
    assert!(e.contains("output.regions[0].name"), "{e}");
}

#[test]
fn named_material_and_overrides_resolve() {
    let r = parse(&with(r#", "material": "castlegate""#), Path::new("x.json")).unwrap();
    assert_eq!(r.config.material, spall::Material::castlegate());
    let r = parse(
        &with(r#", "material": { "base": "sws", "contact": { "linear": { "friction": 0.8 } } }"#),
        Path::new("x.json"),
    )
    .unwrap();
    assert_eq!(r.config.material.friction(), 0.8);
    assert_eq!(r.config.material.bond.unwrap().normal_strength, 60e6);
    // the base's other contact parameters stay; null takes a law out
    assert_eq!(r.config.material.contact, {
        let mut c = spall::Material::sws().contact;
        c.set_friction(0.8);
        c
    });
    let r = parse(
        &with(r#", "material": { "base": "castlegate", "crushing": null }"#),
        Path::new("x.json"),
    )
    .unwrap();
    assert_eq!(r.config.material.crushing, None);
    assert_eq!(r.config.material.bond, spall::Material::castlegate().bond);
}

#[test]
fn unknown_material_name_lists_the_built_in_ones() {
    let e = err(&with(r#", "material": "granite""#));
    assert!(
        e.contains("material: unknown material 'granite' (built-in: castlegate, sws;") && e.contains("no material file at"),
        "{e}"
    );
    let e = err(&with(r#", "material": { "base": "basalt" }"#));
    assert!(e.contains("material.base: unknown material 'basalt'"), "{e}");
}

#[test]
fn misspelt_material_field_is_refused() {
    let e = err(&with(r#", "material": { "base": "castlegate", "bond": { "modulsu": 1e9 } }"#));
    assert!(e.contains("material.bond.modulsu: unknown field `modulsu`"), "{e}");
    let e = err(&with(r#", "material": { "base": "castlegate", "bond_modulus": 1e9 }"#));
    assert!(e.contains("material.bond_modulus: unknown field `bond_modulus`"), "{e}");
    let e = err(&with(r#", "material": { "contact": { "hertz": { "modulus": 1e9 } } }"#));
    assert!(e.contains("material.contact: unknown variant `hertz`, expected `linear`"), "{e}");
}

#[test]
fn bonded_material_needs_bond_properties() {
    let e = err(&with(r#", "material": { "bond": { "bonded_fraction": 0.3 } }"#));
    assert!(e.contains("material.bond.modulus: must be a finite number > 0 (got 0)"), "{e}");
    let e = err(&with(
        r#", "material": { "base": "castlegate", "bond": { "bonded_fraction": 1.5 } }"#,
    ));
    assert!(e.contains("material.bond.bonded_fraction: must be in [0, 1] (got 1.5)"), "{e}");
    let e = err(&with(
        r#", "material": { "base": "castlegate", "bond": { "radius_multiplier": [0.8, 0.5] } }"#,
    ));
    assert!(e.contains("material.bond.radius_multiplier[1]: must be in [0.8, 10]"), "{e}");
    let e = err(&with(
        r#", "material": { "base": "castlegate", "crushing": { "weibull_modulus": -2 } }"#,
    ));
    assert!(e.contains("material.crushing.weibull_modulus: must be in [0.1, 1000]"), "{e}");
}

#[test]
fn bad_box_faces_are_refused() {
    let e = err(&with(r#", "walls": [ { "box_fit": { "margin": 0 }, "faces": "zw" } ]"#));
    assert!(e.contains("walls[0].faces: must list axes from \"xyz\" (got \"zw\")"), "{e}");
}

#[test]
fn bad_checkpoint_intervals_are_refused() {
    let e = err(&with(r#", "checkpoint_minutes": -1"#));
    assert!(e.contains(": checkpoint_minutes: must be in [0, 1000000] (got -1)"), "{e}");
    // a generation's too, through the reader of either kind
    let dir = std::env::temp_dir().join(format!("spall-ckerr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("gen.json");
    for (extra, want) in [
        (r#""checkpoint_every": 0"#, "gen.json: checkpoint_every: must be at least 1"),
        (
            r#""checkpoint_minutes": -5"#,
            "gen.json: checkpoint_minutes: must be in [0, 1000000] (got -5)",
        ),
    ] {
        std::fs::write(
            &f,
            format!(r#"{{ "material": "castlegate", "generate": {{ "shape": {{ "box": {{ "size": [0.02, 0.02, 0.02] }} }}, "isotropic_stress": 2e5 }}, {extra} }}"#),
        )
        .unwrap();
        let e = spall::scenario::load_job(&f).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains(want), "{extra}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// What `check` accepted and `run` then refused (the issue's list): each is now refused by
/// the validation both share, naming the field.
#[test]
fn servo_and_generation_inputs_that_the_run_would_refuse_are_refused_by_the_check() {
    let walls = r#", "walls": [ { "box_fit": { "margin": 0 } } ]"#;
    let servo = |s: &str| with(&format!("{walls}, \"servo\": {s}"));
    let e = err(&servo(
        r#"{ "box": { "first_wall": 18446744073709551615, "stress": [1e5, 1e5, 1e5] } }"#,
    ));
    assert!(
        e.contains("servo.box.first_wall: needs six walls from 18446744073709551615 on (6 walls: at most 0)"),
        "{e}"
    );
    let e = err(&servo(r#"{ "box": { "frist_wall": 6, "stress": [1e5, 1e5, 1e5] } }"#));
    assert!(e.contains("unknown field `frist_wall`"), "{e}");
    // each servo setting out of range is named on its own
    let e = err(&servo(r#"{ "box": { "stress": [1e5, 1e5, 1e5] }, "settings": { "relax": 2 } }"#));
    assert!(e.contains("servo.settings.relax: 2 must be in (0, 1]"), "{e}");
    let e = err(&servo(
        r#"{ "box": { "stress": [1e5, 1e5, 1e5] }, "settings": { "max_speed": 1e300 } }"#,
    ));
    assert!(e.contains("servo.settings.max_speed: 1e300 m/s must be in (0, 100]"), "{e}");
    let e = err(&servo(
        r#"{ "box": { "stress": [1e5, 1e5, 1e5] }, "settings": { "interval": 4000000000 } }"#,
    ));
    assert!(
        e.contains("servo.settings.interval: 4000000000 steps must be in [1, 1000000]"),
        "{e}"
    );
    let cyl = r#", "walls": [ { "cylinder": { "point": [0, 0, 0], "axis": [0, 0, 1], "radius": 0.01 } }, { "box_fit": { "margin": 0 }, "faces": "z" } ]"#;
    let cservo = |s: &str| with(&format!("{cyl}, \"servo\": {s}"));
    let e = err(&cservo(
        r#"{ "cylinder": { "wall": 0, "platens": [1, 2], "pressure": 1e5, "axial": { "stress": -1 } } }"#,
    ));
    assert!(
        e.contains("servo.cylinder.axial.stress: must be in [0, 10000000000] (got -1)"),
        "{e}"
    );
    let e = err(&cservo(
        r#"{ "cylinder": { "wall": 0, "platens": [1, 1], "pressure": 1e5, "axial": { "stress": 1e5 } } }"#,
    ));
    assert!(e.contains("servo.cylinder.platens: must be two walls other than each other"), "{e}");
    let e = err(&cservo(
        r#"{ "cylinder": { "wall": 0, "platens": [1, 7], "pressure": 1e5, "axial": { "stress": 1e5 } } }"#,
    ));
    assert!(e.contains("servo.cylinder.platens[1]: wall 7 does not exist (3 walls)"), "{e}");
    let gen = |shape: &str| {
        spall::scenario::parse_job(
            &format!(r#"{{ "material": "castlegate", "generate": {{ "shape": {shape}, "isotropic_stress": 2e5 }} }}"#),
            Path::new("gen.json"),
        )
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default()
    };
    let e = gen(r#"{ "box": { "size": [0.004, 0.02, 0.02] } }"#);
    assert!(
        e.contains("generate.shape.box.size[0]: must be in [0.0052, 2000] (got 0.004)"),
        "{e}"
    );
    // a specimen of more grains than any GPU holds is refused before its placement is drawn
    // (it asked the host for 9.9 TB): a 2 m cube of 0.1 mm grains at porosity 0.35, 1.24e12
    let big = spall::scenario::parse_job(
        r#"{ "material": { "base": "sws", "radius": [1e-4, 1e-4] }, "generate": { "shape": { "box": { "size": [2, 2, 2] } }, "isotropic_stress": 2e4 } }"#,
        Path::new("gen.json"),
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(
        big.contains("generate.shape: the shape with radii 1e-4-1e-4 m places about 1.24e12 grains (at most 5e7)"),
        "{big}"
    );
    let e = gen(r#"{ "box": { "size": [0.02, 0.02, 0.02], "sise": 1 } }"#);
    assert!(e.contains("unknown field `sise`"), "{e}");
    let e = gen(r#"{ "cylinder": { "radius": 0.002, "height": 0.02 } }"#);
    assert!(
        e.contains("generate.shape.cylinder.radius: must be in [0.0026, 1000] (got 0.002)"),
        "{e}"
    );
    // a cylinder cut from a block: a margin >= 0, for a cylinder, in the default order
    let e = gen(r#"{ "cylinder": { "radius": 0.007, "height": 0.018 } }, "block_margin": -0.001"#);
    assert!(e.contains("generate.block_margin: must be in [0, 1000] (got -0.001)"), "{e}");
    let e = gen(r#"{ "box": { "size": [0.02, 0.02, 0.02] } }, "block_margin": 0.005"#);
    assert!(
        e.contains("generate.block_margin: only a cylinder is cut from a block (the shape is a box)"),
        "{e}"
    );
    let e = gen(r#"{ "cylinder": { "radius": 0.007, "height": 0.018 } }, "block_margin": 0.005, "friction_after_bonds": true"#);
    assert!(
        e.contains("generate.block_margin: a cylinder is cut from its block in the default order only"),
        "{e}"
    );
    let e = gen(r#"{ "cylinder": { "radius": 0.007, "height": 0.018 } }, "friction_after_bonds": 1"#);
    assert!(
        e.contains("generate.friction_after_bonds: invalid type: integer `1`, expected a boolean"),
        "{e}"
    );
    let ok = |shape: &str| {
        let job = spall::scenario::parse_job(
            &format!(r#"{{ "material": "castlegate", "generate": {{ "shape": {shape}, "isotropic_stress": 2e5 }} }}"#),
            Path::new("gen.json"),
        );
        match job {
            Ok(spall::scenario::Job::Generate(g)) => g.spec,
            _ => panic!("refused or not a generation: {shape}"),
        }
    };
    let s = ok(r#"{ "cylinder": { "radius": 0.007, "height": 0.018 } }, "block_margin": 0.0052"#);
    assert_eq!((s.block_margin, s.friction_after_bonds), (Some(0.0052), false));
    let s = ok(r#"{ "box": { "size": [0.02, 0.02, 0.02] } }, "friction_after_bonds": true"#);
    assert_eq!((s.block_margin, s.friction_after_bonds), (None, true));
}

/// Numbers the kernels cannot hold (f32, positions in fixed point within ±2048 m) are refused
/// by name before a run: each of these passed validation in f64 and wrote NaN, clamped a
/// position or panicked (the issue's cases).
#[test]
fn values_beyond_what_the_kernels_hold_are_refused_by_name() {
    for (extra, want) in [
        (
            r#", "material": { "contact": { "linear": { "modulus": 1e308 } } }"#,
            "material.contact.linear.modulus: must be in [1000, 1e14] (got 1e308)",
        ),
        (
            r#", "material": { "density": 1e308 }"#,
            "material.density: must be in [1, 1e5] (got 1e308)",
        ),
        (r#", "gravity": [0, 0, 1e308]"#, "gravity: must be three finite numbers within ±1e4"),
        (
            r#", "time_step": { "fixed": 1e308 }"#,
            "time_step.fixed: must be in [1e-15, 1] (got 1e308)",
        ),
        (
            r#", "walls": [ { "box_fit": { "margin": 0 }, "stiffness": 1e308 } ]"#,
            "walls[0].stiffness: must be in [0.001, 1e15] (got 1e308)",
        ),
        (
            r#", "walls": [ { "box_fit": { "margin": 0 }, "strain_rate": 1e308 } ]"#,
            "walls[0].strain_rate: must be finite and within ±1e4 1/s",
        ),
    ] {
        let e = err(&with(extra));
        assert!(e.contains(want), "{extra}: {e}");
    }
    let e = err(r#"{ "particles": { "list": [ { "pos": [1e6, 0, 0], "radius": 0.001 } ] }, "steps": 10 }"#);
    assert!(
        e.contains("particles.list[0].pos: must be three finite numbers within ±1000 (got [1000000.0, 0.0, 0.0])"),
        "{e}"
    );
    let e = err(r#"{ "particles": { "list": [ { "pos": [0, 0, 0], "radius": 0.001, "vel": [1e308, 0, 0] } ] }, "steps": 10 }"#);
    assert!(e.contains("particles.list[0].vel: must be three finite numbers within ±1e4"), "{e}");
    let e = err(r#"{ "particles": { "dense_box": { "count": 100, "radius": [4e-4, 1e308] } }, "steps": 10 }"#);
    assert!(
        e.contains("particles.dense_box.radius[1]: must be in [1e-6, 10] (got 1e308)"),
        "{e}"
    );
    let scratch = crate::common::temp_dir("csv-range");
    let dir = scratch.path();
    std::fs::write(dir.join("far.csv"), "x,y,z,radius\n3000,0,0,0.001\n").unwrap();
    let e = parse(r#"{ "particles": { "csv": "far.csv" }, "steps": 10 }"#, &dir.join("s.json"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("far.csv:2: position [3000.0, 0.0, 0.0] is beyond ±1000 m"), "{e}");
    std::fs::write(dir.join("big.csv"), "x,y,z,radius\n0,0,0,1e308\n").unwrap();
    let e = parse(r#"{ "particles": { "csv": "big.csv" }, "steps": 10 }"#, &dir.join("s.json"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("big.csv:2: radius must be in [1e-6, 10] m (got 1e308)"), "{e}");
}
