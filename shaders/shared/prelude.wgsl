// spall shared prelude: structs, bindings and numerical helpers used by every kernel.
// Keep the structs in sync with src/engine/layout.rs: a test compares every field's name and
// offset with the Rust mirror.
//
// Positions are 64-bit fixed-point integers (hi: i32, lo: u32) in units of 2^-52 m (range
// +-2048 m, resolution 2.2e-16 m), so that quasi-static increments of 1e-12 m are kept on
// coordinates of 0.1 m (SPEC §14). Overlaps come from exact integer differences and an exact
// integer |d|^2 - (R_A + R_B)^2. Integers, not float error-free transformations: shader
// compilers (Mesa's NIR, measured) reassociate and simplify float sums such as (a + b) - a,
// which silently turns two-float arithmetic back into f32.

// The constants shared with the host (WG, MAX_WALLS, the flag bits, POS_SCALE, ...) are not
// written here: src/engine/layout.rs generates them at the head of every module (SHARED_U32,
// SHARED_F32), so the two sides cannot drift.

const PI: f32 = 3.14159265358979;

struct Params {
    n_particles: u32,
    n_walls: u32,
    n_cells: u32,
    dispatch_x: u32,          // workgroups per row of a 2-D particle dispatch
    grid_origin: vec3<f32>,
    cell_size: f32,
    grid_dims: vec3<u32>,
    nbr_capacity: u32,
    contact_modulus: f32,     // E_c [Pa]; particle kn = 4 R E_c factor
    stiffness_ratio: f32,     // kn/ks
    friction: f32,            // ball-ball μ
    damping: f32,             // local damping coefficient
    gravity: vec3<f32>,
    skin: f32,
    dt_fixed: f32,            // > 0: fixed time step; 0: automatic
    dt_safety: f32,
    dt_max: f32,
    n_blocks_cells: u32,      // scan blocks for the cell array
    n_blocks_nbr: u32,        // scan blocks for the neighbour-count array
    max_radius: f32,          // largest particle radius (neighbour prefilter)
    n_bonds: u32,
    model_flags: u32,         // MODEL_* bits
    crush_radius: f32,        // radius of the local-porosity sphere, in diameters of the particle
    crush_n_min: f32,         // porosity at which a crushed particle's stiffness has recovered fully
    event_capacity: u32,      // entries of the event log (n_bonds + n_particles: it cannot overflow)
    minimise: u32,            // non-zero: FIRE minimisation instead of local damping (fire.wgsl)
    group_velocity: array<vec4<f32>, 16>,   // xyz: prescribed velocity of a driven group
    group_spin: array<vec4<f32>, 16>,       // xyz: prescribed angular velocity of a driven group
}

struct Particle {
    pos_hi: vec3<i32>,        // position = (hi * 2^32 + lo) * 2^-52 m
    radius: f32,
    pos_lo: vec3<u32>,
    mass: f32,
    vel: vec3<f32>,
    inertia: f32,
    spin: vec3<f32>,
    stiffness_factor: f32,
    flags: u32,
    crush_strength: f32,      // σ_crush [Pa] (SPEC §6)
    crush_porosity: f32,      // local porosity n0 when it crushed
    load: f32,                // largest normal contact force of the last step [N]
}

// A parallel bond (SPEC §5), stored once per pair (a < b, storage indices). Force and moments
// are the bond's action on B; A gets the opposite (3.31).
struct Bond {
    a: u32,
    b: u32,
    state: u32,               // BOND_INTACT, BOND_TENSION, BOND_SHEAR
    radius: f32,              // R̄ = α min(R_A, R_B)
    rest_hi: i32,             // centre distance at installation (fixed point)
    rest_lo: u32,
    kn: f32,                  // k̄n [Pa/m]
    ks: f32,                  // k̄s [Pa/m]
    sn: f32,                  // S̄n [Pa]
    ss: f32,                  // S̄s [Pa]
    fnorm: f32,               // normal force, compression positive (thesis F̄n with the opposite sign)
    mtwist: f32,              // twisting moment about n
    fs: vec3<f32>,            // shear force vector
    energy: f32,              // strain energy stored in the bond
    ms: vec3<f32>,            // bending moment vector
    step: u32,                // step at which it broke
}

// One entry of the event log: a bond break or a crushed particle.
struct Event {
    code: u32,                // kind << EVENT_KIND_SHIFT | bond index or particle (storage) index
    step: u32,
    value: f32,               // the stress that did it: σ_max, τ_max or σ_ch [Pa]
    other: f32,               // bond: the other peak stress (τ_max or σ_max); crush: the strength
    pos: vec3<f32>,           // location (bond: contact point; crush: particle centre)
    time: f32,
}

struct NbrEntry {
    shear: vec3<f32>,   // shear-force history of the contact (force on the higher id / on the wall)
    id: u32,            // neighbour particle index, or WALL_BIT | wall index; HIST_BIT if shear != 0
}

// What the contact pass loads of a neighbour (shaders/shared/loads32.wgsl, loads64.wgsl).
struct PosRadius {
    hi: vec3<i32>,
    lo: vec3<u32>,
    radius: f32,
}

struct Motion {
    vel: vec3<f32>,
    spin: vec3<f32>,
    stiffness_factor: f32,
}

struct SortedEntry {
    pos: vec3<f32>,
    id: u32,
}

struct ForceMoment {
    f: vec3<f32>,
    m: vec3<f32>,
}

struct Wall {
    p_hi: vec3<i32>,          // plane: a point on it; cylinder: a point on the axis (fixed point)
    kind: u32,
    p_lo: vec3<u32>,
    normal_stiffness: f32,
    n: vec3<f32>,             // plane: outward unit normal; cylinder: unit axis
    shear_stiffness: f32,
    vel: vec3<f32>,           // translation velocity
    friction: f32,
    radius_hi: i32,           // cylinder radius (fixed point)
    radius_lo: u32,
    radial_vel: f32,
    enabled: u32,
    ref_p: vec3<f32>,         // position at the last neighbour build
    ref_radius: f32,
    axis: u32,                // normal/axis along x, y, z (0-2) with sign bit 4, or 3 if oblique
    _w0: u32,
    _w1: u32,
    _w2: u32,
}

struct Ctrl {
    rebuild: atomic<u32>,     // non-zero: some particle or wall moved more than half the skin
    overflow: atomic<u32>,    // non-zero: entries needed; set when the lists do not fit
    dt_min_bits: atomic<u32>, // bit pattern of the smallest critical step of the last sums step
    n_events: atomic<u32>,    // entries appended to the event log so far
    step: u32,
    rebuilds: u32,
    dt: f32,                  // time step of the next integration
    dt_prev: f32,             // time step of the last integration
    time_hi: i32,             // time = (hi * 2^32 + lo) * 2^-56 s
    time_lo: u32,
    nbr_total: u32,
    halt: u32,                // non-zero: every kernel returns at once until the host acts (HALT_*)
    dt_crit: f32,             // critical time step estimate (before safety) of the last sums step
    fire_alpha: f32,          // FIRE (fire.wgsl): mixing parameter α
    fire_count: u32,          // FIRE: steps downhill in a row; 0: this step went uphill
    fire_mix: f32,            // FIRE: |v| / |F| over the free particles
    fault: atomic<u32>,       // lowest index of a particle gone non-finite or runaway (NO_FAULT: none)
    fault_kind: atomic<u32>,  // FAULT_*: the worst seen in the step
    fault_step: u32,          // the step it happened in
    _c0: u32,
}

// A non-finite f32 (NaN or ±inf), from its bits: a float comparison may be folded by the shader
// compiler under fast-math assumptions, integer bits cannot.
fn non_finite(v: vec3<f32>) -> bool {
    let e = bitcast<vec3<u32>>(v) & vec3<u32>(0x7F800000u);
    return any(e == vec3<u32>(0x7F800000u));
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> particles: array<Particle>;
@group(0) @binding(2) var<storage, read_write> fm: array<vec4<f32>>;        // 2 per particle: force(+strain energy share), moment(+critical step)
@group(0) @binding(3) var<storage, read_write> refpos: array<vec4<f32>>;    // position at the last build
@group(0) @binding(4) var<storage, read_write> ctrl: Ctrl;
@group(0) @binding(5) var<storage, read_write> walls: array<Wall>;
@group(0) @binding(6) var<storage, read_write> wall_sums: array<vec4<f32>>; // [0, MAX_WALLS): totals; then per-workgroup partials
@group(0) @binding(7) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(8) var<storage, read_write> cell_start: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> cell_cursor: array<atomic<u32>>;
@group(0) @binding(10) var<storage, read_write> sorted: array<vec4<f32>>;   // by cell: position (xyz) of the build, bitcast index (w)
@group(0) @binding(11) var<storage, read_write> nbr_start: array<u32>;
@group(0) @binding(12) var<storage, read_write> nbr: array<NbrEntry>;
@group(0) @binding(13) var<storage, read_write> old_start: array<u32>;
@group(0) @binding(14) var<storage, read_write> old_nbr: array<NbrEntry>;
@group(0) @binding(15) var<storage, read_write> scan_blocks: array<u32>;
@group(0) @binding(16) var<storage, read_write> bonds: array<Bond>;
@group(0) @binding(17) var<storage, read_write> bond_out: array<vec4<f32>>;  // 3 per bond: F on B (+kt), M on A (+kr), M on B (+kr)
@group(0) @binding(18) var<storage, read_write> bond_refs: array<u32>;       // [0, n]: CSR start per particle; then bond index | B_END_BIT
@group(0) @binding(19) var<storage, read_write> events: array<Event>;

// Linear index of a particle in a 2-D dispatch of WG-wide workgroups.
fn particle_index(wid: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * params.dispatch_x + wid.x) * WG + lid;
}

fn frozen() -> bool {
    return ctrl.halt != 0u;
}

// ---- 64-bit integers from 32-bit halves --------------------------------------------------
struct I64 {
    hi: i32,
    lo: u32,
}

// TWO32 = 2^32; POS_SCALE = 2^52 units per metre, POS_UNIT = 2^-52 m; TIME_SCALE = 2^56 units
// per second (generated from src/engine/layout.rs)

fn i64_add(a: I64, b: I64) -> I64 {
    let lo = a.lo + b.lo;
    let carry = select(0, 1, lo < a.lo);
    return I64(a.hi + b.hi + carry, lo);
}

fn i64_sub(a: I64, b: I64) -> I64 {
    let lo = a.lo - b.lo;
    let borrow = select(0, 1, a.lo < b.lo);
    return I64(a.hi - b.hi - borrow, lo);
}

fn i64_neg(a: I64) -> I64 {
    return i64_sub(I64(0, 0u), a);
}

fn i64_is_neg(a: I64) -> bool {
    return a.hi < 0;
}

// Nearest integer to x (|x| < 2^62).
fn i64_from_f32(x: f32) -> I64 {
    let m = abs(x);
    let h = floor(m / TWO32);
    let l = m - h * TWO32;              // exact: the low bits of m
    var lo = u32(l + 0.5);
    var r = I64(i32(h), lo);
    if (x < 0.0) { r = i64_neg(r); }
    return r;
}

fn i64_to_f32(a: I64) -> f32 {
    return f32(a.hi) * TWO32 + f32(a.lo);
}

// Arithmetic shift right by s in [0, 31].
fn i64_shr(a: I64, s: u32) -> I64 {
    if (s == 0u) { return a; }
    let lo = (a.lo >> s) | (bitcast<u32>(a.hi) << (32u - s));
    return I64(a.hi >> s, lo);
}

// Non-negative a / 2^s rounded to the nearest integer (fits u32 by the caller's choice of s).
fn shr_round(a: I64, s: u32) -> u32 {
    if (s == 0u) { return a.lo; }
    let r = i64_add(a, I64(0, 1u << (s - 1u)));
    return i64_shr(r, s).lo;
}

// Unsigned 32 x 32 -> 64 product (hi, lo) from 16-bit limbs.
fn mul_wide(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xFFFFu;
    let a1 = a >> 16u;
    let b0 = b & 0xFFFFu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    let mid = (p00 >> 16u) + (p01 & 0xFFFFu) + (p10 & 0xFFFFu);
    let lo = (p00 & 0xFFFFu) | (mid << 16u);
    let hi = p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    return vec2<u32>(hi, lo);
}

fn u64_add(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.y + b.y;
    return vec2<u32>(a.x + b.x + select(0u, 1u, lo < a.y), lo);
}

// (a - b) as f32 for unsigned 64-bit a, b.
fn u64_diff_f32(a: vec2<u32>, b: vec2<u32>) -> f32 {
    var big = a;
    var small = b;
    var sign = 1.0;
    if (a.x < b.x || (a.x == b.x && a.y < b.y)) { big = b; small = a; sign = -1.0; }
    let lo = big.y - small.y;
    let hi = big.x - small.x - select(0u, 1u, big.y < small.y);
    return sign * (f32(hi) * TWO32 + f32(lo));
}

// Position of a particle or wall point in fixed point, per component.
fn fx(hi: vec3<i32>, lo: vec3<u32>, k: u32) -> I64 {
    return I64(hi[k], lo[k]);
}

// f32 approximation of a fixed-point position (binning, skin checks, lever arms).
fn approx_pos(hi: vec3<i32>, lo: vec3<u32>) -> vec3<f32> {
    return vec3<f32>(hi) * (TWO32 * POS_UNIT) + vec3<f32>(lo) * POS_UNIT;
}

// Fixed-point position advanced by the displacement dx [m], per component.
struct FixedPos {
    hi: vec3<i32>,
    lo: vec3<u32>,
}

fn advance(hi: vec3<i32>, lo: vec3<u32>, dx: vec3<f32>) -> FixedPos {
    // written out per axis: dynamic indexing of vectors and arrays costs memory round trips on
    // CPU adapters (measured on lavapipe)
    let d = dx * POS_SCALE;
    let x = i64_add(I64(hi.x, lo.x), i64_from_f32(d.x));
    let y = i64_add(I64(hi.y, lo.y), i64_from_f32(d.y));
    let z = i64_add(I64(hi.z, lo.z), i64_from_f32(d.z));
    return FixedPos(vec3<i32>(x.hi, y.hi, z.hi), vec3<u32>(x.lo, y.lo, z.lo));
}

// Exact difference b - a of two fixed-point positions.
struct FixedDiff {
    x: I64,
    y: I64,
    z: I64,
    approx: vec3<f32>,        // the same difference in metres, f32
}

fn fixed_diff(b_hi: vec3<i32>, b_lo: vec3<u32>, a_hi: vec3<i32>, a_lo: vec3<u32>) -> FixedDiff {
    let x = i64_sub(I64(b_hi.x, b_lo.x), I64(a_hi.x, a_lo.x));
    let y = i64_sub(I64(b_hi.y, b_lo.y), I64(a_hi.y, a_lo.y));
    let z = i64_sub(I64(b_hi.z, b_lo.z), I64(a_hi.z, a_lo.z));
    let approx = vec3<f32>(i64_to_f32(x), i64_to_f32(y), i64_to_f32(z)) * POS_UNIT;
    return FixedDiff(x, y, z, approx);
}

fn i64_abs(a: I64) -> I64 {
    if (i64_is_neg(a)) { return i64_neg(a); }
    return a;
}

// Bits needed for a non-negative a (0 for 0).
fn i64_bits(a: I64) -> u32 {
    if (a.hi != 0) { return 33u + firstLeadingBit(u32(a.hi)); }
    if (a.lo != 0u) { return 1u + firstLeadingBit(a.lo); }
    return 0u;
}

// Radius in fixed-point units (exact for radii above ~1e-9 m: their f32 ulp is coarser).
fn radius_units(r: f32) -> I64 {
    return i64_from_f32(r * POS_SCALE);
}

// |d| - c in metres, where d = (dx, dy, dz) and c are exact fixed-point values:
// (|d|^2 - c^2) / (|d| + c) with the numerator exact in 64-bit integers after a common shift
// that brings every magnitude below 2^31 (relative resolution 5e-10 of |d|); the squares sum
// below 2^64 in unsigned arithmetic. A zero component leaves an axis out (cylinders).
fn gap_exact(dx: I64, dy: I64, dz: I64, c: I64, dist_approx: f32) -> f32 {
    let mx = i64_abs(dx);
    let my = i64_abs(dy);
    let mz = i64_abs(dz);
    let mc = i64_abs(c);
    let top = max(max(i64_bits(mx), i64_bits(my)), max(i64_bits(mz), i64_bits(mc)));
    // shifts above 30 would mean |d| > 2^61 units: far beyond any contact
    let s = min(select(0u, top - 31u, top > 31u), 30u);
    let vx = shr_round(mx, s);
    let vy = shr_round(my, s);
    let vz = shr_round(mz, s);
    let vc = shr_round(mc, s);
    let sum = u64_add(u64_add(mul_wide(vx, vx), mul_wide(vy, vy)), mul_wide(vz, vz));
    let num = u64_diff_f32(sum, mul_wide(vc, vc));   // (|d|^2 - c^2) in (2^s units)^2
    let unit = POS_UNIT * exp2(f32(s));
    let cs = f32(vc) * unit;
    return num * unit * unit / (dist_approx + cs);
}

// A stored shear vector (contact shear force, bond shear force or bending moment) carried onto
// the new contact plane keeping its magnitude (3.7), then rotated about the new normal by the
// mean spin (3.8-3.9).
fn rotate_shear(v: vec3<f32>, n: vec3<f32>, spin_n: vec3<f32>, dt: f32) -> vec3<f32> {
    var fs = v;
    let mag0 = length(fs);
    fs = fs - dot(fs, n) * n;
    let mag1 = length(fs);
    if (mag1 > 0.0) { fs = fs * (mag0 / mag1); }
    return fs + cross(spin_n, fs) * dt;
}

// Appends an event to the log. Its capacity covers every bond breaking and every particle
// crushing once, so it cannot overflow; the order of concurrent appends varies, so the host
// sorts what it drains.
fn log_event(kind: u32, id: u32, value: f32, other: f32, pos: vec3<f32>) {
    let slot = atomicAdd(&ctrl.n_events, 1u);
    if (slot < params.event_capacity) {
        let t = (f32(ctrl.time_hi) * TWO32 + f32(ctrl.time_lo)) / TIME_SCALE;
        events[slot] = Event((kind << EVENT_KIND_SHIFT) | id, ctrl.step, value, other, pos, t);
    }
}

fn group_of(flags: u32) -> u32 {
    return (flags >> GROUP_SHIFT) & 0xFFu;
}

