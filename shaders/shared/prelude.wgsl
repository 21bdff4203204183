// spall shared prelude: structs, bindings and numerical helpers used by every kernel.
// Keep in sync with src/engine/layout.rs (sizes are checked by a test against naga's layout).
//
// Positions are two-float numbers: x = hi + lo with |lo| <= ulp(hi)/2, so that quasi-static
// increments of 1e-10 m are not lost on coordinates of 0.1 m (SPEC §14). Overlaps are computed
// from the two-float difference with error-free transformations (two_sum, bit-mask splitting),
// which stay exact even where a compiler contracts a*b+c into an fma.

const WG: u32 = 64u;            // workgroup size of per-particle kernels (src/engine/layout.rs WG)
const SCAN_WG: u32 = 64u;       // workgroup size of the scan kernels
const SCAN_PER_THREAD: u32 = 16u;
const SCAN_BLOCK: u32 = 1024u;  // SCAN_WG * SCAN_PER_THREAD
const MAX_WALLS: u32 = 8u;
const MAX_GROUPS: u32 = 16u;
const WALL_BIT: u32 = 0x80000000u;   // neighbour entry that refers to a wall, low bits = wall index

// particle flags (bits of Particle.flags)
const FLAG_DRIVEN: u32 = 1u;    // velocity prescribed by its group (fixed = driven at zero)
const FLAG_REMOVED: u32 = 2u;   // not part of the simulation any more
const GROUP_SHIFT: u32 = 8u;

const WALL_PLANE: u32 = 0u;
const WALL_CYLINDER: u32 = 1u;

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
    one: f32,                 // 1.0, opaque to the compiler (see two_sum)
    _pad1: u32,
    _pad2: u32,
    group_velocity: array<vec4<f32>, 16>,   // xyz: prescribed velocity of a driven group
}

struct Particle {
    pos_hi: vec3<f32>,
    radius: f32,
    pos_lo: vec3<f32>,
    mass: f32,
    vel: vec3<f32>,
    inertia: f32,
    spin: vec3<f32>,
    stiffness_factor: f32,
    flags: u32,
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

struct NbrEntry {
    shear: vec3<f32>,   // shear-force history of the contact (force on the higher id / on the wall)
    id: u32,            // neighbour particle index, or WALL_BIT | wall index
}

struct Wall {
    p_hi: vec3<f32>,          // plane: a point on it; cylinder: a point on the axis
    kind: u32,
    p_lo: vec3<f32>,
    normal_stiffness: f32,
    n: vec3<f32>,             // plane: outward unit normal; cylinder: unit axis
    shear_stiffness: f32,
    vel: vec3<f32>,           // translation velocity
    friction: f32,
    radius_hi: f32,           // cylinder radius (two-float)
    radius_lo: f32,
    radial_vel: f32,
    enabled: u32,
    ref_p: vec3<f32>,         // position at the last neighbour build
    ref_radius: f32,
}

struct Ctrl {
    rebuild: atomic<u32>,     // non-zero: rebuild neighbours at the start of the next step
    overflow: atomic<u32>,    // non-zero: entries needed; every kernel is frozen until the host grows
    dt_min_bits: atomic<u32>, // bit pattern of the smallest per-particle critical step this step
    recover: atomic<u32>,     // 1: the next rebuild keeps the saved old lists (after an overflow)
    step: u32,
    rebuilds: u32,
    dt: f32,                  // time step of the last integration
    dt_crit: f32,             // critical time step estimate of the last step (before safety)
    time_hi: f32,
    time_lo: f32,
    nbr_total: u32,
    _c0: u32,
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
@group(0) @binding(10) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(11) var<storage, read_write> nbr_start: array<u32>;
@group(0) @binding(12) var<storage, read_write> nbr: array<NbrEntry>;
@group(0) @binding(13) var<storage, read_write> old_start: array<u32>;
@group(0) @binding(14) var<storage, read_write> old_nbr: array<NbrEntry>;
@group(0) @binding(15) var<storage, read_write> scan_blocks: array<u32>;

// Linear index of a particle in a 2-D dispatch of WG-wide workgroups.
fn particle_index(wid: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * params.dispatch_x + wid.x) * WG + lid;
}

fn frozen() -> bool {
    return atomicLoad(&ctrl.overflow) != 0u;
}

// x * 1.0 where the 1.0 comes from a uniform: the compiler cannot see through it. Shader
// compilers (Mesa's NIR among them, measured) simplify (a + b) - a to b for floats that SPIR-V
// does not mark exact, which would turn every error-free transformation below into zero.
fn opaque(x: f32) -> f32 {
    return x * params.one;
}

// Error-free sum: a + b = s + e exactly (Knuth's TwoSum, no multiplications).
fn two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = opaque(a + b);
    let bb = opaque(s - a);
    let e = (a - (s - bb)) + (b - bb);
    return vec2<f32>(s, e);
}

// Splits a into a 12-bit high part and the (at most 12-bit) rest, by masking: products of
// two halves are exact in f32 whatever the compiler fuses.
fn split(a: f32) -> vec2<f32> {
    let h = bitcast<f32>(bitcast<u32>(a) & 0xFFFFF000u);
    return vec2<f32>(h, a - h);
}

// Compensated accumulator (sum, compensation).
fn acc_add(acc: vec2<f32>, x: f32) -> vec2<f32> {
    let t = two_sum(acc.x, x);
    return vec2<f32>(t.x, acc.y + t.y);
}

// acc + a*b with the product taken exactly (4 partial products of split halves).
fn acc_add_prod(acc: vec2<f32>, a: f32, b: f32) -> vec2<f32> {
    let sa = split(a);
    let sb = split(b);
    var r = acc_add(acc, sa.x * sb.x);
    r = acc_add(r, sa.x * sb.y);
    r = acc_add(r, sa.y * sb.x);
    r = acc_add(r, sa.y * sb.y);
    return r;
}

// Two-float difference (b_hi + b_lo) - (a_hi + a_lo) per component, returned as (s, e) with
// s + e accurate to ~1e-16 relative of the coordinates.
struct DVec3 {
    s: vec3<f32>,
    e: vec3<f32>,
}

fn dd_sub(b_hi: vec3<f32>, b_lo: vec3<f32>, a_hi: vec3<f32>, a_lo: vec3<f32>) -> DVec3 {
    var r: DVec3;
    for (var k = 0u; k < 3u; k++) {
        let t = two_sum(b_hi[k], -a_hi[k]);
        let e = t.y + (b_lo[k] - a_lo[k]);
        let u = two_sum(t.x, e);
        r.s[k] = u.x;
        r.e[k] = u.y;
    }
    return r;
}

// n . (s + e) + c, with every product n_k s_k exact and the sum compensated.
fn dot_dd_plus(n: vec3<f32>, d: DVec3, c: vec2<f32>) -> f32 {
    var acc = vec2<f32>(c.x, c.y);
    for (var k = 0u; k < 3u; k++) {
        acc = acc_add_prod(acc, n[k], d.s[k]);
        acc = acc_add(acc, n[k] * d.e[k]);
    }
    return acc.x + acc.y;
}

// Series stiffness of two springs (3.24).
fn series(a: f32, b: f32) -> f32 {
    return a * b / (a + b);
}

fn group_of(flags: u32) -> u32 {
    return (flags >> GROUP_SHIFT) & 0xFFu;
}

// Time step of this step: fixed, or safety x the smallest critical step found by contact_forces.
fn step_dt() -> f32 {
    if (params.dt_fixed > 0.0) { return params.dt_fixed; }
    let crit = bitcast<f32>(atomicLoad(&ctrl.dt_min_bits));
    return min(params.dt_safety * crit, params.dt_max);
}

