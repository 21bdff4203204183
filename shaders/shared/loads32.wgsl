// Loads of the hot paths, one 32-bit word per component (every adapter). loads64.wgsl has the
// same functions over 64-bit views of the same buffers; both return the same bits, and the
// kernels' float code around them is the same text, so runs agree bitwise across the widths
// (tests/it/state.rs). Keep float arithmetic out of these functions. The two widths are two
// compiled programs, so Mesa could in principle evaluate the same float code differently in
// them: one build during development gave different candidate lists on the peers' packing (not
// reproduced since); the indices travel as integers (SortedEntry), never inside a vec4<f32>.

// Every field of particle i but crush_porosity and load (zero here).
fn load_particle(i: u32) -> Particle {
    var p: Particle;
    p.pos_hi = particles[i].pos_hi;
    p.radius = particles[i].radius;
    p.pos_lo = particles[i].pos_lo;
    p.mass = particles[i].mass;
    p.vel = particles[i].vel;
    p.inertia = particles[i].inertia;
    p.spin = particles[i].spin;
    p.stiffness_factor = particles[i].stiffness_factor;
    p.flags = particles[i].flags;
    p.crush_strength = particles[i].crush_strength;
    return p;
}

// A neighbour's position and radius: what the contact test needs.
fn load_pos(j: u32) -> PosRadius {
    return PosRadius(particles[j].pos_hi, particles[j].pos_lo, particles[j].radius);
}

// A neighbour's velocity, spin and stiffness factor: what a contact force needs.
fn load_motion(j: u32) -> Motion {
    return Motion(particles[j].vel, particles[j].spin, particles[j].stiffness_factor);
}

// Neighbour entry k: its id word (x) and, as bits, the z of its shear history (y).
fn entry_id_z(k: u32) -> vec2<u32> {
    return vec2<u32>(nbr[k].id, 0u);
}

// The shear history of entry k, given what entry_id_z returned for it.
fn entry_shear(k: u32, id_z: vec2<u32>) -> vec3<f32> {
    return nbr[k].shear;
}

// The force (xyz of fm[2i]) and moment (xyz of fm[2i+1]) on particle i.
fn load_force_moment(i: u32) -> ForceMoment {
    return ForceMoment(fm[2u * i].xyz, fm[2u * i + 1u].xyz);
}

// Position of particle i at the last build.
fn load_refpos_xyz(i: u32) -> vec3<f32> {
    return refpos[i].xyz;
}

// Entry k of the cell-sorted positions: the position at the build and the particle's index
// (stored as the bits of w).
fn load_sorted(k: u32) -> SortedEntry {
    let q = sorted[k];
    return SortedEntry(q.xyz, bitcast<u32>(q.w));
}
