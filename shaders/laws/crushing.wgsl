// The grain-crushing law (SPEC §6; thesis 5.1) as pure functions. The per-particle loop that
// calls it is crush.wgsl; the host side (strengths, validation) is src/model/crushing.rs; the f64
// twin src/cpu/laws/crushing.rs.
//
// A particle crushes, once, when σ_ch = F_n,max / D² (its largest normal contact force over its
// diameter squared) reaches its crushing strength: its stiffness factor halves. Afterwards the
// factor recovers linearly as the local porosity n falls from its value n0 at the crush towards
// n_min: factor = 0.5 + 0.5 clamp((n0 - n) / (n0 - n_min), 0, 1). This recovery law is the
// project's reading; the thesis leaves it open.

// Stiffness factor of a particle just crushed.
const CRUSHED_FACTOR: f32 = 0.5;

// σ_ch of a particle of radius r whose largest normal contact force is `load`.
fn crush_stress(load: f32, r: f32) -> f32 {
    return load / (4.0 * r * r);
}

// The stiffness factor of a crushed particle at local porosity n (n0 at the crush). A grain that
// crushed at n0 <= n_min has no porosity left to recover over: it stays at the crushed factor (a
// crush is never undone, SPEC §6).
fn crush_recovery(n0: f32, n: f32, n_min: f32) -> f32 {
    let span = n0 - n_min;
    var gain = 0.0;
    if (span > 0.0) { gain = clamp((n0 - n) / span, 0.0, 1.0); }
    return CRUSHED_FACTOR + 0.5 * gain;
}
