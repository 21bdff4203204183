// The linear contact law with slip (SPEC §4; thesis 3.1-3.16, 3.24-3.25, 3.32) as pure functions
// of its parameters and a contact's kinematics. The pair loop that calls it is contact.wgsl; the
// host side (parameters, validation, stiffness) is src/model/contact.rs; the f64 twin is
// src/cpu/laws/linear.rs. A contact law is a file like this one that defines the same functions
// (docs/adding-a-law.md).

// Parameters of the law (LinearContact in src/model/contact.rs).
struct LinearContact {
    modulus: f32,           // E_c [Pa]: a particle's normal stiffness k_n = 4 R E_c (3.32)
    stiffness_ratio: f32,   // k_n / k_s of a particle
    friction: f32,          // μ of ball-ball contacts
}

// What a contact law returns for one contact.
struct LawOut {
    force: vec3<f32>,     // force on the second body (B, or the wall)
    shear: vec3<f32>,     // new shear history
    energy: f32,          // strain energy of the contact
}

// The law's parameters as this run's uniform block holds them.
fn contact_law() -> LinearContact {
    return LinearContact(params.contact_modulus, params.stiffness_ratio, params.friction);
}

// Series stiffness of two springs (3.24); two springs of no stiffness (two grains of a hole
// being drilled by a stiffness ramp) give none, not 0/0.
fn series(a: f32, b: f32) -> f32 {
    return select(0.0, a * b / (a + b), a + b > 0.0);
}

// Normal stiffness of one particle of radius r with stiffness factor f (crushing, SPEC §6).
fn particle_normal_stiffness(law: LinearContact, r: f32, f: f32) -> f32 {
    return 4.0 * law.modulus * r * f;
}

// (k_n, k_s) of a ball-ball contact: the particles' springs in series (3.24).
fn pair_stiffness(law: LinearContact, ra: f32, fa: f32, rb: f32, fb: f32) -> vec2<f32> {
    let kn = series(particle_normal_stiffness(law, ra, fa), particle_normal_stiffness(law, rb, fb));
    return vec2<f32>(kn, kn / law.stiffness_ratio);
}

// (k_n, k_s) of a ball-wall contact: the particle's springs in series with the wall's.
fn wall_stiffness(law: LinearContact, r: f32, f: f32, wall_kn: f32, wall_ks: f32) -> vec2<f32> {
    let kp = particle_normal_stiffness(law, r, f);
    return vec2<f32>(series(kp, wall_kn), series(kp / law.stiffness_ratio, wall_ks));
}

// (translational, rotational) stiffness a particle without contacts counts for its critical
// time step (SPEC §7): one contact with a rigid neighbour.
fn free_stiffness(law: LinearContact, r: f32, f: f32) -> vec2<f32> {
    let kp = particle_normal_stiffness(law, r, f);
    return vec2<f32>(kp * (1.0 + 1.0 / law.stiffness_ratio), kp / law.stiffness_ratio * r * r);
}

// The force of a contact with unit normal n (first body to second), overlap u > 0, relative
// velocity v_rel of the second body to the first at the contact point, mean spin about the
// normal `spin_n` (already projected) and old shear force `shear`, over the interval dt.
fn contact_force(n: vec3<f32>, u: f32, kn: f32, ks: f32, mu: f32, v_rel: vec3<f32>,
                 spin_n: vec3<f32>, shear: vec3<f32>, dt: f32) -> LawOut {
    var out: LawOut;
    let fn_mag = kn * u;
    var fs = rotate_shear(shear, n, spin_n, dt);
    // elastic increment from the shear part of the contact velocity (3.12-3.15)
    let vs = v_rel - dot(v_rel, n) * n;
    fs = fs - ks * vs * dt;
    // slip (3.25)
    let lim = mu * fn_mag;
    let m = length(fs);
    if (m > lim) {
        if (m > 0.0) { fs = fs * (lim / m); } else { fs = vec3<f32>(0.0); }
    }
    out.shear = fs;
    out.force = fn_mag * n + fs;
    var e = 0.5 * fn_mag * u;
    if (ks > 0.0) { e += 0.5 * dot(fs, fs) / ks; }
    out.energy = e;
    return out;
}
