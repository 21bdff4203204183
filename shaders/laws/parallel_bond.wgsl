// The parallel-bond law (SPEC §5; thesis 3.26-3.31) as pure functions of a bond's parameters
// (stored per bond in `Bond`: R̄, k̄n, k̄s, S̄n, S̄s) and its kinematics. The per-bond loop that
// calls it is bond.wgsl; the host side is src/model/bond.rs; the f64 twin src/cpu/laws/parallel_bond.rs.
//
// Normal force from the stretch since installation (exact integers in the caller): the increment
// form -k̄n A ΔU_n integrated without drift. Shear force and bending moment incremental, rotated
// with the contact plane like the contact shear force; twisting moment an incremental scalar
// about the normal. Sign convention: fnorm > 0 is compression (F̄n < 0 in the thesis), so
// σ_max = -fnorm/A + |M_s| R̄/I.

// Cross-section of a bond of radius R̄: area A, moment of inertia I, polar moment J (3.27).
struct BondSection {
    radius: f32,
    area: f32,
    inertia: f32,
    polar: f32,
}

fn bond_section(r: f32) -> BondSection {
    let inertia = 0.25 * PI * r * r * r * r;
    return BondSection(r, PI * r * r, inertia, 2.0 * inertia);
}

// A bond's force and moments (its action on B).
struct BondLoad {
    fnorm: f32,           // normal force, compression positive
    fs: vec3<f32>,        // shear force
    mtwist: f32,          // twisting moment about n
    ms: vec3<f32>,        // bending moment
}

// The new load of bond b after one interval dt: `stretch` = |x_B - x_A| - d0, unit normal n,
// relative velocity v_rel of B's contact point to A's, mean spin about the normal spin_n,
// relative rotation dth = (ω_B - ω_A) dt (3.28-3.29).
fn bond_update(b: Bond, s: BondSection, stretch: f32, n: vec3<f32>, v_rel: vec3<f32>,
               spin_n: vec3<f32>, dth: vec3<f32>, dt: f32) -> BondLoad {
    let kna = b.kn * s.area;
    let ksa = b.ks * s.area;
    let fnorm = -kna * stretch;
    let vs = v_rel - dot(v_rel, n) * n;
    let fs = rotate_shear(b.fs, n, spin_n, dt) - ksa * vs * dt;
    let tw = dot(dth, n);
    let mtwist = b.mtwist - b.ks * s.polar * tw;
    let ms = rotate_shear(b.ms, n, spin_n, dt) - b.kn * s.inertia * (dth - tw * n);
    return BondLoad(fnorm, fs, mtwist, ms);
}

// Peak tensile and shear stresses on the bond's periphery (3.30): (σ_max, τ_max).
fn bond_peak_stresses(s: BondSection, l: BondLoad) -> vec2<f32> {
    let sigma = -l.fnorm / s.area + length(l.ms) * s.radius / s.inertia;
    let tau = length(l.fs) / s.area + abs(l.mtwist) * s.radius / s.polar;
    return vec2<f32>(sigma, tau);
}

// Strain energy stored in the bond.
fn bond_energy(b: Bond, s: BondSection, l: BondLoad) -> f32 {
    let kna = b.kn * s.area;
    let ksa = b.ks * s.area;
    return 0.5 * (l.fnorm * l.fnorm / kna + dot(l.fs, l.fs) / ksa
                  + l.mtwist * l.mtwist / (b.ks * s.polar) + dot(l.ms, l.ms) / (b.kn * s.inertia));
}

// Stiffnesses for the critical time step (SPEC §7): translation k̄ A; rotation k̄ J, k̄ I plus
// the shear spring's lever, for the lever arms ra (A) and rb (B): (k_t, k_r,A, k_r,B).
fn bond_stiffness(b: Bond, s: BondSection, ra: vec3<f32>, rb: vec3<f32>) -> vec3<f32> {
    let kna = b.kn * s.area;
    let ksa = b.ks * s.area;
    let kr_a = b.ks * s.polar + b.kn * s.inertia + ksa * dot(ra, ra);
    let kr_b = b.ks * s.polar + b.kn * s.inertia + ksa * dot(rb, rb);
    return vec3<f32>(kna + ksa, kr_a, kr_b);
}
