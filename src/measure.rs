//! Averaged measurements on the host from readbacks (SPEC §10, thesis 3.33-3.49): coordination
//! number, porosity with overlap and partial volumes, average stress, strain rate by least
//! squares, unbalanced-force ratio, over sphere and box regions.

use glam::{DMat3, DVec3};
use std::f64::consts::PI;

/// A measurement region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    Sphere {
        center: DVec3,
        radius: f64,
    },
    Box {
        min: DVec3,
        max: DVec3,
    },
    /// Annular sector around an axis along z through `center` (its z is ignored):
    /// r_in <= r <= r_out, theta[0] <= θ <= theta[1] (radians from +x, the σH azimuth),
    /// z[0] <= z <= z[1]. A full cylinder is r_in = 0 and a θ range of 2π.
    Annulus {
        center: DVec3,
        r_in: f64,
        r_out: f64,
        theta: [f64; 2],
        z: [f64; 2],
    },
}

/// Length of the overlap of the angular intervals [a0, a1] and [b0, b1] (radians, each at most
/// 2π long), on the circle.
fn arc_overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    let tau = 2.0 * PI;
    if a1 - a0 >= tau - 1e-15 {
        return (b1 - b0).min(tau);
    }
    if b1 - b0 >= tau - 1e-15 {
        return a1 - a0;
    }
    let mut total = 0.0;
    for k in -1..=1 {
        let s = b0 + k as f64 * tau;
        let e = b1 + k as f64 * tau;
        total += (a1.min(e) - a0.max(s)).max(0.0);
    }
    total.min(a1 - a0)
}

/// Volume of the lens shared by spheres of radii `a`, `b` with centres `d` apart (0 if apart).
pub fn lens_volume(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        let r = a.min(b);
        return 4.0 / 3.0 * PI * r.powi(3);
    }
    PI * (a + b - d).powi(2) * (d * d + 2.0 * d * (a + b) - 3.0 * (a - b).powi(2)) / (12.0 * d)
}

/// Gauss-Legendre nodes and weights on [-1, 1] (n points, Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// Area of the disc of radius rho at the origin inside [x0, x1] x [y0, y1], in closed form:
/// the chord in y is integrated piecewise over x, with G(x) = ∫ sqrt(rho² - x²) dx.
fn disc_rect_area(rho: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let a = x0.max(-rho);
    let b = x1.min(rho);
    if b <= a || y1 <= y0 {
        return 0.0;
    }
    let g = |x: f64| {
        let x = x.clamp(-rho, rho);
        0.5 * (x * (rho * rho - x * x).max(0.0).sqrt() + rho * rho * (x / rho).asin())
    };
    // break points where the half-chord sqrt(rho² - x²) equals |y0| or |y1|
    let mut pts = vec![a, b];
    for y in [y0, y1] {
        if y.abs() < rho {
            let x = (rho * rho - y * y).sqrt();
            pts.extend([-x, x].into_iter().filter(|&t| t > a && t < b));
        }
    }
    pts.sort_by(|p, q| p.partial_cmp(q).unwrap_or(std::cmp::Ordering::Equal));
    let mut area = 0.0;
    for w in pts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        let xm = 0.5 * (lo + hi);
        let h = (rho * rho - xm * xm).max(0.0).sqrt();
        let len = hi - lo;
        let upper_is_arc = h < y1;
        let lower_is_arc = -h > y0;
        let upper = if upper_is_arc { h } else { y1 };
        let lower = if lower_is_arc { -h } else { y0 };
        if upper <= lower {
            continue;
        }
        let gi = g(hi) - g(lo);
        let up = if upper_is_arc { gi } else { y1 * len };
        let down = if lower_is_arc { -gi } else { y0 * len };
        area += up - down;
    }
    area
}

impl Region {
    /// A full cylinder along z: base centre, radius, height.
    pub fn cylinder(base: DVec3, radius: f64, height: f64) -> Region {
        Region::Annulus {
            center: base,
            r_in: 0.0,
            r_out: radius,
            theta: [-PI, PI],
            z: [base.z, base.z + height],
        }
    }

    pub fn volume(&self) -> f64 {
        match *self {
            Region::Annulus { r_in, r_out, theta, z, .. } => {
                0.5 * (theta[1] - theta[0]).min(2.0 * PI) * (r_out * r_out - r_in * r_in) * (z[1] - z[0])
            }
            Region::Sphere { radius, .. } => 4.0 / 3.0 * PI * radius.powi(3),
            Region::Box { min, max } => {
                let e = max - min;
                e.x * e.y * e.z
            }
        }
    }

    pub fn contains(&self, p: DVec3) -> bool {
        match *self {
            Region::Sphere { center, radius } => (p - center).length_squared() <= radius * radius,
            Region::Box { min, max } => p.cmpge(min).all() && p.cmple(max).all(),
            Region::Annulus {
                center,
                r_in,
                r_out,
                theta,
                z,
            } => {
                let q = p - center;
                let r = (q.x * q.x + q.y * q.y).sqrt();
                let t = q.y.atan2(q.x);
                r >= r_in && r <= r_out && p.z >= z[0] && p.z <= z[1] && {
                    // θ inside the range, modulo 2π
                    let tau = 2.0 * PI;
                    theta[1] - theta[0] >= tau
                        || (-1..=1).any(|k| {
                            let tt = t + k as f64 * tau;
                            tt >= theta[0] && tt <= theta[1]
                        })
                }
            }
        }
    }

    /// Area of the disc (centre `c` in the plane, radius rho) inside the annular sector: the
    /// integral over the radius s about the axis of s × the disc's arc within the θ range
    /// (Gauss-Legendre, split where the circle of radius s starts or stops cutting the disc).
    fn disc_annulus_area(c: glam::DVec2, rho: f64, r_in: f64, r_out: f64, theta: [f64; 2]) -> f64 {
        let d = c.length();
        let tc = c.y.atan2(c.x);
        let lo = r_in.max(d - rho).max(0.0);
        let hi = r_out.min(d + rho);
        if hi <= lo {
            return 0.0;
        }
        let arc = |s: f64| -> f64 {
            if s <= 0.0 {
                return 0.0;
            }
            if s + d <= rho {
                // the whole circle of radius s is inside the disc
                return s * arc_overlap(-PI, PI, theta[0], theta[1]);
            }
            let cosphi = ((s * s + d * d - rho * rho) / (2.0 * s * d)).clamp(-1.0, 1.0);
            let phi = cosphi.acos();
            s * arc_overlap(tc - phi, tc + phi, theta[0], theta[1])
        };
        let mut pts = vec![lo, hi];
        for x in [(rho - d).abs(), d + rho, d - rho] {
            if x > lo && x < hi {
                pts.push(x);
            }
        }
        pts.sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
        let gl = gauss_legendre(32);
        let mut area = 0.0;
        for w in pts.windows(2) {
            let h = 0.5 * (w[1] - w[0]);
            for &(x, wt) in &gl {
                area += wt * h * arc(w[0] + h * (x + 1.0));
            }
        }
        area
    }

    /// Volume of the sphere (c, r) inside the region: exact for sphere regions (a lens); for
    /// boxes a Gauss-Legendre quadrature over the chords, split where the integrand has kinks
    /// (relative error below 1e-6 for a sphere cut by faces, edges or corners).
    pub fn sphere_volume_inside(&self, c: DVec3, r: f64) -> f64 {
        match *self {
            Region::Annulus {
                center,
                r_in,
                r_out,
                theta,
                z,
            } => {
                let z0 = (c.z - r).max(z[0]);
                let z1 = (c.z + r).min(z[1]);
                if z1 <= z0 {
                    return 0.0;
                }
                let q = (c - center).truncate();
                let gl = gauss_legendre(24);
                let h = 0.5 * (z1 - z0);
                let mut v = 0.0;
                for &(x, wt) in &gl {
                    let zz = z0 + h * (x + 1.0);
                    let rho2 = r * r - (zz - c.z).powi(2);
                    if rho2 > 0.0 {
                        v += wt * h * Self::disc_annulus_area(q, rho2.sqrt(), r_in, r_out, theta);
                    }
                }
                v.min(4.0 / 3.0 * PI * r.powi(3))
            }
            Region::Sphere { center, radius } => lens_volume(radius, r, (c - center).length()),
            Region::Box { min, max } => {
                let full = 4.0 / 3.0 * PI * r.powi(3);
                if (c - DVec3::splat(r)).cmpge(min).all() && (c + DVec3::splat(r)).cmple(max).all() {
                    return full;
                }
                if (c + DVec3::splat(r)).cmple(min).any() || (c - DVec3::splat(r)).cmpge(max).any() {
                    return 0.0;
                }
                // volume = ∫ area(disc(z) ∩ rectangle) dz; the area is closed-form and smooth
                // between the heights where the disc starts to cross a face, where the
                // Gauss-Legendre quadrature is split
                let gl = gauss_legendre(24);
                let z0 = (c.z - r).max(min.z);
                let z1 = (c.z + r).min(max.z);
                let slice = |z: f64| -> f64 {
                    let rho2 = r * r - (z - c.z).powi(2);
                    if rho2 <= 0.0 {
                        return 0.0;
                    }
                    disc_rect_area(rho2.sqrt(), min.x - c.x, max.x - c.x, min.y - c.y, max.y - c.y)
                };
                let mut pts = vec![z0, z1];
                for (f, cc) in [(min.x, c.x), (max.x, c.x), (min.y, c.y), (max.y, c.y)] {
                    let d = f - cc;
                    if d * d < r * r {
                        let dz = (r * r - d * d).sqrt();
                        pts.extend([c.z - dz, c.z + dz].into_iter().filter(|&t| t > z0 && t < z1));
                    }
                }
                pts.sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
                let mut v = 0.0;
                for w in pts.windows(2) {
                    let h = 0.5 * (w[1] - w[0]);
                    for &(x, wt) in &gl {
                        v += wt * h * slice(w[0] + h * (x + 1.0));
                    }
                }
                v.min(full)
            }
        }
    }
}

/// A particle for measurements (read back from the engine).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grain {
    pub pos: DVec3,
    pub radius: f64,
    pub vel: DVec3,
    /// Taken out of the simulation (a floater, or drilled out): no region holds it.
    pub removed: bool,
}

impl Grain {
    fn in_region(&self, region: &Region) -> bool {
        !self.removed && region.contains(self.pos)
    }
}

/// A ball-ball contact: the particles, and the force on `j` (the force on `i` is its negative).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairContact {
    pub i: usize,
    pub j: usize,
    pub point: DVec3,
    pub force_on_j: DVec3,
}

/// Coordination numbers: (2 N_c / N_p, and the mechanical one without floaters (Thornton):
/// (2 N_c - N_1) / (N_p - N_0 - N_1), N_0 and N_1 the particles with 0 and 1 contacts).
pub fn coordination(n_particles: usize, contacts: &[(usize, usize)]) -> (f64, f64) {
    let mut count = vec![0usize; n_particles];
    for &(i, j) in contacts {
        count[i] += 1;
        count[j] += 1;
    }
    let n0 = count.iter().filter(|&&c| c == 0).count();
    let n1 = count.iter().filter(|&&c| c == 1).count();
    let nc = contacts.len() as f64;
    let all = 2.0 * nc / n_particles.max(1) as f64;
    let denom = (n_particles - n0 - n1) as f64;
    let mech = if denom > 0.0 { (2.0 * nc - n1 as f64) / denom } else { 0.0 };
    (all, mech)
}

/// The bonded network's connectivity: how many clusters the bonds (`pairs`, intact ones) join
/// the live grains into (a grain without a bond is a cluster of its own), the share of the live
/// grains in the largest, and the bonds per grain. A bonded rock whose largest cluster does not
/// span it is a granular pile held by patches of cement.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BondedClusters {
    pub clusters: usize,
    pub largest_fraction: f64,
    pub bonds_per_grain: f64,
}

pub fn bonded_clusters(grains: &[Grain], pairs: &[(usize, usize)]) -> BondedClusters {
    let mut parent: Vec<usize> = (0..grains.len()).collect();
    fn root(p: &mut [usize], mut k: usize) -> usize {
        while p[k] != k {
            p[k] = p[p[k]];
            k = p[k];
        }
        k
    }
    let mut bonds = 0;
    for &(i, j) in pairs.iter().filter(|(i, j)| !grains[*i].removed && !grains[*j].removed) {
        bonds += 1;
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut size = vec![0usize; grains.len()];
    let live: Vec<usize> = (0..grains.len()).filter(|&k| !grains[k].removed).collect();
    for &k in &live {
        let r = root(&mut parent, k);
        size[r] += 1;
    }
    let n = live.len().max(1) as f64;
    BondedClusters {
        clusters: size.iter().filter(|&&s| s > 0).count(),
        largest_fraction: *size.iter().max().unwrap_or(&0) as f64 / n,
        bonds_per_grain: bonds as f64 / n,
    }
}

/// `coordination` over the live grains (removed ones are not particles of the specimen).
pub fn coordination_of(grains: &[Grain], contacts: &[(usize, usize)]) -> (f64, f64) {
    let live: Vec<usize> = (0..grains.len()).filter(|&k| !grains[k].removed).collect();
    let mut index = vec![usize::MAX; grains.len()];
    for (n, &k) in live.iter().enumerate() {
        index[k] = n;
    }
    let pairs: Vec<(usize, usize)> = contacts
        .iter()
        .filter(|(i, j)| index[*i] != usize::MAX && index[*j] != usize::MAX)
        .map(|&(i, j)| (index[i], index[j]))
        .collect();
    coordination(live.len(), &pairs)
}

/// Porosity n = 1 - V_mat / V_region (3.34-3.36): particle volume inside the region minus the
/// overlap lenses of contacting pairs (counted by the midpoint of their centres).
pub fn porosity(region: &Region, grains: &[Grain], pairs: &[(usize, usize)]) -> f64 {
    let mut solid: f64 = grains
        .iter()
        .filter(|g| !g.removed)
        .map(|g| region.sphere_volume_inside(g.pos, g.radius))
        .sum();
    for &(i, j) in pairs {
        let (a, b) = (&grains[i], &grains[j]);
        if !a.removed && !b.removed && region.contains(0.5 * (a.pos + b.pos)) {
            solid -= lens_volume(a.radius, b.radius, (a.pos - b.pos).length());
        }
    }
    1.0 - solid / region.volume()
}

/// Average stress in a region (3.48), compression positive:
/// σ_ij = -((1 - n) / Σ V_p) Σ_p Σ_c (x_c - x_p)_i F_j, over the particles whose centres lie in
/// the region and the forces acting on them.
pub fn average_stress(region: &Region, grains: &[Grain], contacts: &[PairContact], porosity: f64) -> DMat3 {
    let mut sum = DMat3::ZERO;
    let mut vol = 0.0;
    let inside: Vec<bool> = grains.iter().map(|g| g.in_region(region)).collect();
    for (g, _) in grains.iter().zip(&inside).filter(|(_, &k)| k) {
        vol += 4.0 / 3.0 * PI * g.radius.powi(3);
    }
    for c in contacts {
        for (p, f) in [(c.i, -c.force_on_j), (c.j, c.force_on_j)] {
            if inside[p] {
                let r = c.point - grains[p].pos;
                sum += DMat3::from_cols(r * f.x, r * f.y, r * f.z);
            }
        }
    }
    if vol == 0.0 {
        return DMat3::ZERO;
    }
    sum * (-(1.0 - porosity) / vol)
}

/// Strain-rate tensor by least squares over the particles in a region (3.49): the velocity
/// gradient L minimising Σ |v_p - v̄ - L (x_p - x̄)|², symmetrised. None if the particles do
/// not span three dimensions.
pub fn strain_rate(region: &Region, grains: &[Grain]) -> Option<DMat3> {
    let sel: Vec<&Grain> = grains.iter().filter(|g| g.in_region(region)).collect();
    if sel.len() < 4 {
        return None;
    }
    let n = sel.len() as f64;
    let xm: DVec3 = sel.iter().map(|g| g.pos).sum::<DVec3>() / n;
    let vm: DVec3 = sel.iter().map(|g| g.vel).sum::<DVec3>() / n;
    let mut xx = DMat3::ZERO;
    let mut vx = DMat3::ZERO;
    for g in &sel {
        let dx = g.pos - xm;
        let dv = g.vel - vm;
        xx += DMat3::from_cols(dx * dx.x, dx * dx.y, dx * dx.z);
        vx += DMat3::from_cols(dv * dx.x, dv * dx.y, dv * dx.z);
    }
    if xx.determinant().abs() < 1e-300 {
        return None;
    }
    let l = vx * xx.inverse();
    Some((l + l.transpose()) * 0.5)
}

/// Unbalanced-force ratio: mean |resultant force| over mean |contact force|; equilibrium is
/// ratio <= 0.01 (the thesis' criterion).
pub fn unbalanced_force_ratio(resultants: &[DVec3], contact_forces: &[DVec3]) -> f64 {
    if resultants.is_empty() || contact_forces.is_empty() {
        return 0.0;
    }
    let mr = resultants.iter().map(|f| f.length()).sum::<f64>() / resultants.len() as f64;
    let mc = contact_forces.iter().map(|f| f.length()).sum::<f64>() / contact_forces.len() as f64;
    if mc == 0.0 {
        0.0
    } else {
        mr / mc
    }
}

/// Everything measured in one region at once (the history columns of a scenario region).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionMeasure {
    pub particles: usize,
    pub porosity: f64,
    /// Contacts per particle whose centre lies in the region (all, and without floaters).
    pub coordination: f64,
    pub mechanical_coordination: f64,
    /// Average stress (3.48), compression positive.
    pub stress: DMat3,
    pub unbalanced_ratio: f64,
}

/// Porosity, coordination, average stress and unbalanced-force ratio over a region, from the
/// grains, their ball-ball contacts and the resultant force on each grain.
pub fn measure_region(region: &Region, grains: &[Grain], contacts: &[PairContact], resultants: &[DVec3]) -> RegionMeasure {
    let inside: Vec<bool> = grains.iter().map(|g| g.in_region(region)).collect();
    let pairs: Vec<(usize, usize)> = contacts.iter().map(|c| (c.i, c.j)).collect();
    let n = porosity(region, grains, &pairs);
    let mut count = vec![0usize; grains.len()];
    let mut forces = Vec::new();
    for c in contacts.iter().filter(|c| !grains[c.i].removed && !grains[c.j].removed) {
        count[c.i] += 1;
        count[c.j] += 1;
        if inside[c.i] || inside[c.j] {
            forces.push(c.force_on_j);
        }
    }
    let sel: Vec<usize> = (0..grains.len()).filter(|&k| inside[k]).collect();
    let np = sel.len();
    let total: usize = sel.iter().map(|&k| count[k]).sum();
    let n0 = sel.iter().filter(|&&k| count[k] == 0).count();
    let n1 = sel.iter().filter(|&&k| count[k] == 1).count();
    let coordination = if np > 0 { total as f64 / np as f64 } else { 0.0 };
    let mech = if np > n0 + n1 {
        (total - n1) as f64 / (np - n0 - n1) as f64
    } else {
        0.0
    };
    let res: Vec<DVec3> = sel.iter().map(|&k| resultants[k]).collect();
    RegionMeasure {
        particles: np,
        porosity: n,
        coordination,
        mechanical_coordination: mech,
        stress: average_stress(region, grains, contacts, n),
        unbalanced_ratio: unbalanced_force_ratio(&res, &forces),
    }
}

// ---- measurements of a running simulation (read back, then computed on the host in f64) ----

use crate::engine::layout::{from_fixed3, BOND_INTACT, WALL_BIT};
use crate::engine::Simulation;
use crate::error::Result;

/// Particles as measurement grains (caller's order).
pub fn grains(sim: &Simulation) -> Result<Vec<Grain>> {
    Ok(sim
        .particles()?
        .iter()
        .map(|p| Grain {
            pos: p.pos,
            radius: p.radius,
            vel: p.vel,
            removed: p.removed,
        })
        .collect())
}

/// Ball-ball contact forces of the current state, recomputed on the host in f64 from the
/// read-back geometry and shear histories (caller's indices): for averaged stresses and the
/// unbalanced-force ratio. An intact bond adds its force to its pair's contact, or counts as
/// a contact of its own where the surfaces do not touch. Ball-wall contacts are in `walls()`.
pub fn pair_contacts(sim: &Simulation) -> Result<Vec<PairContact>> {
    let (start, entries) = sim.neighbor_lists()?;
    let raw = sim.raw_particles()?;
    // intact bonds by storage pair: (contact point, force on the second particle)
    let mut bonded = std::collections::BTreeMap::new();
    for b in sim.raw_bonds()? {
        if b.state != BOND_INTACT {
            continue;
        }
        let (pa, pb) = (&raw[b.a as usize], &raw[b.b as usize]);
        let (xa, xb) = (from_fixed3(pa.pos_hi, pa.pos_lo), from_fixed3(pb.pos_hi, pb.pos_lo));
        let d = xb - xa;
        let dist = d.length().max(1e-300);
        let n = d / dist;
        let gap = dist - pa.radius as f64 - pb.radius as f64;
        let point = xa + (pa.radius as f64 + 0.5 * gap) * n;
        let force = b.fnorm as f64 * n + DVec3::from_array(b.fs.map(|v| v as f64));
        bonded.insert((b.a as usize, b.b as usize), (point, force));
    }
    let law = sim.config().material.contact.as_run();
    let mut out = Vec::new();
    let order = sim.storage_order();
    for i in 0..sim.n_particles() {
        for e in &entries[start[i] as usize..start[i + 1] as usize] {
            if e.id & WALL_BIT != 0 || (e.id as usize) < i {
                continue;
            }
            let j = e.id as usize;
            let (a, b) = (&raw[i], &raw[j]);
            let (xa, xb) = (from_fixed3(a.pos_hi, a.pos_lo), from_fixed3(b.pos_hi, b.pos_lo));
            let (ra, rb) = (a.radius as f64, b.radius as f64);
            let d = xb - xa;
            let dist = d.length();
            let u = ra + rb - dist;
            if u <= 0.0 || dist == 0.0 {
                continue;
            }
            let n = d / dist;
            let normal = law.pair_normal_force(u, ra, a.stiffness_factor as f64, rb, b.stiffness_factor as f64);
            let shear = DVec3::from_array(e.shear.map(|v| v as f64));
            let bond = bonded.remove(&(i, j)).map_or(DVec3::ZERO, |b| b.1);
            out.push(PairContact {
                i: order[i] as usize,
                j: order[j] as usize,
                point: xa + (ra - 0.5 * u) * n,
                force_on_j: normal * n + shear + bond,
            });
        }
    }
    for ((a, b), (point, force)) in bonded {
        out.push(PairContact {
            i: order[a] as usize,
            j: order[b] as usize,
            point,
            force_on_j: force,
        });
    }
    Ok(out)
}
