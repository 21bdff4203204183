//! Breakout analysis (SPEC §12; thesis 5.4, Figs. 5.4–5.5): what formed around a drilled hole.
//! From the damage (crushed grains and broken bonds, with their positions) and the porosity
//! around the hole now and before drilling, along each springline (the σh azimuth and the σH
//! one, both sides): the length L of the damaged zone that touches the wall and L/r, its width,
//! its porosity against the initial, the broken-bond density along it; the angular distribution
//! of damage; and the type (uniform, V-shaped, fracture-like) with the metrics behind it.
//!
//! The analysis is pure: the caller gives the damage and a porosity function of a region, now
//! and initially; `analyze_run` does that for a run folder or checkpoint.

use glam::{DVec2, DVec3};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DamageKind {
    Tension,
    Shear,
    Crush,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damage {
    pub pos: DVec3,
    pub kind: DamageKind,
}

/// The hole and how to look at it.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    /// The hole's axis (x, y); the hole runs along z.
    pub center: DVec2,
    pub radius: f64,
    /// The azimuth of σh from the x axis [radians] (π/2 when σH lies along x): the springline
    /// along which the thesis' breakouts grow.
    pub sigma_h_azimuth: f64,
    /// The slab's thickness along the hole.
    pub z: [f64; 2],
    /// Radial bin width [m] (a grain diameter is the natural one).
    pub bin: f64,
    /// Half-width of the sector around each springline [degrees].
    pub sector_deg: f64,
    /// How far out the analysis looks [m from the axis].
    pub extent: f64,
    /// Half the side of the pictures' square window about the axis [m], inside the slab.
    #[serde(default)]
    pub window: f64,
}

/// Along one springline direction.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Direction {
    /// "sigma_h" or "sigma_H", and the azimuth [degrees].
    pub springline: String,
    pub theta_deg: f64,
    /// From the hole's axis to the far end of the damaged zone that touches the wall [m]; the
    /// hole's radius when nothing touches it.
    pub length: f64,
    pub length_over_radius: f64,
    /// Mean transverse extent of the zone's damage over its radial bins [m].
    pub width: f64,
    /// Porosity of the zone's sector (r from the wall to L, at least one bin), now and before
    /// drilling.
    pub porosity: f64,
    pub initial_porosity: f64,
    pub crushed: usize,
    pub broken_tension: usize,
    pub broken_shear: usize,
    /// Broken bonds per metre of radius in each bin of the sector: (bin's mid radius, density).
    pub broken_bond_density: Vec<(f64, f64)>,
}

/// What decides the type.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct TypeMetrics {
    /// The least over the most damaged of the 8 octants near the wall (within 3 bins): 1 is
    /// damage all around.
    pub angular_uniformity: f64,
    /// Zone porosity minus initial, mean over the two σh directions: > 0 dilatant.
    pub dilatancy: f64,
    /// Crushed grains per broken bond in the σh zones.
    pub crushed_per_broken_bond: f64,
    /// (L - r) over the width, mean over the two σh directions.
    pub aspect: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Breakout {
    pub geometry: Geometry,
    /// σh both sides (θh, θh + 180°), then σH both sides.
    pub directions: Vec<Direction>,
    /// Mean over the two σh directions.
    pub length_sigma_h: f64,
    pub length_over_radius_sigma_h: f64,
    pub width_sigma_h: f64,
    /// Damage counts against θ from x, in 10° bins from 0° (within `extent`).
    pub rose: Vec<(f64, usize)>,
    pub crushed: usize,
    pub broken_tension: usize,
    pub broken_shear: usize,
    /// "none", "uniform", "V-shaped" or "fracture-like".
    pub kind: String,
    pub metrics: TypeMetrics,
}

/// The type's thresholds (SPEC §12): uniform when the least damaged octant near the wall has at
/// least this share of the most damaged one's...
pub const UNIFORM_OCTANT_SHARE: f64 = 0.3;
/// ...fracture-like when compactive, with at least this many crushed grains per broken bond and
/// a zone this many times longer than wide; V-shaped otherwise.
pub const FRACTURE_CRUSH_PER_BOND: f64 = 1.0;
pub const FRACTURE_ASPECT: f64 = 2.0;

/// The angle of a point about the axis, in [0, 2π).
fn azimuth(g: &Geometry, p: DVec3) -> f64 {
    let d = DVec2::new(p.x, p.y) - g.center;
    d.y.atan2(d.x).rem_euclid(2.0 * PI)
}

fn radius_of(g: &Geometry, p: DVec3) -> f64 {
    (DVec2::new(p.x, p.y) - g.center).length()
}

/// The signed angle from `a` to `b`, in (-π, π].
fn angle_between(a: f64, b: f64) -> f64 {
    let d = (b - a).rem_euclid(2.0 * PI);
    if d > PI {
        d - 2.0 * PI
    } else {
        d
    }
}

/// The annular sector of the slab, r1..r2 about the axis, θ ± half.
pub fn sector(g: &Geometry, r1: f64, r2: f64, theta: f64, half: f64) -> crate::measure::Region {
    crate::measure::Region::Annulus {
        center: DVec3::new(g.center.x, g.center.y, 0.0),
        r_in: r1,
        r_out: r2,
        theta: [theta - half, theta + half],
        z: g.z,
    }
}

fn direction(
    g: &Geometry,
    damage: &[Damage],
    theta: f64,
    label: &str,
    porosity_now: &dyn Fn(&crate::measure::Region) -> f64,
    porosity_initial: &dyn Fn(&crate::measure::Region) -> f64,
) -> Direction {
    let half = g.sector_deg.to_radians();
    let n_bins = (((g.extent - g.radius) / g.bin).ceil().max(1.0)) as usize;
    let inside: Vec<(&Damage, f64, f64)> = damage
        .iter()
        .filter_map(|d| {
            let r = radius_of(g, d.pos);
            let a = angle_between(theta, azimuth(g, d.pos));
            (a.abs() <= half && r >= g.radius - g.bin && r < g.extent).then_some((d, r, a))
        })
        .collect();
    let bin_of = |r: f64| (((r - g.radius) / g.bin).floor().max(0.0)) as usize;
    let mut counts = vec![0usize; n_bins];
    for (_, r, _) in &inside {
        let k = bin_of(*r).min(n_bins - 1);
        counts[k] += 1;
    }
    // the zone touching the wall: from the first bin outward, across at most one empty bin
    let mut last = None;
    let mut gap = 0;
    for (k, &c) in counts.iter().enumerate() {
        if c > 0 {
            last = Some(k);
            gap = 0;
        } else {
            gap += 1;
            if last.is_none() || gap > 1 {
                break;
            }
        }
    }
    let zone: Vec<&(&Damage, f64, f64)> = match last {
        Some(k) => inside.iter().filter(|(_, r, _)| bin_of(*r) <= k).collect(),
        None => Vec::new(),
    };
    let length = zone.iter().map(|(_, r, _)| *r).fold(g.radius, f64::max);
    // width: each bin's transverse extent (r sin of the angle off the springline)
    let mut widths = Vec::new();
    if let Some(k) = last {
        for b in 0..=k {
            let t: Vec<f64> = zone
                .iter()
                .filter(|(_, r, _)| bin_of(*r) == b)
                .map(|(_, r, a)| r * a.sin())
                .collect();
            if t.len() >= 2 {
                let (lo, hi) = t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
                widths.push(hi - lo);
            }
        }
    }
    let width = if widths.is_empty() {
        0.0
    } else {
        widths.iter().sum::<f64>() / widths.len() as f64
    };
    let region = sector(g, g.radius, length.max(g.radius + g.bin), theta, half);
    let count = |k: DamageKind| zone.iter().filter(|(d, _, _)| d.kind == k).count();
    let broken_bond_density = (0..n_bins)
        .map(|b| {
            let n = inside
                .iter()
                .filter(|(d, r, _)| d.kind != DamageKind::Crush && bin_of(*r).min(n_bins - 1) == b)
                .count();
            (g.radius + (b as f64 + 0.5) * g.bin, n as f64 / g.bin)
        })
        .collect();
    Direction {
        springline: label.to_string(),
        theta_deg: theta.to_degrees().rem_euclid(360.0),
        length,
        length_over_radius: length / g.radius,
        width,
        porosity: porosity_now(&region),
        initial_porosity: porosity_initial(&region),
        crushed: count(DamageKind::Crush),
        broken_tension: count(DamageKind::Tension),
        broken_shear: count(DamageKind::Shear),
        broken_bond_density,
    }
}

/// The analysis of `damage` around the hole of `g`.
pub fn analyze(
    g: &Geometry,
    damage: &[Damage],
    porosity_now: &dyn Fn(&crate::measure::Region) -> f64,
    porosity_initial: &dyn Fn(&crate::measure::Region) -> f64,
) -> Breakout {
    let th = g.sigma_h_azimuth;
    let directions: Vec<Direction> = [
        (th, "sigma_h"),
        (th + PI, "sigma_h"),
        (th + 0.5 * PI, "sigma_H"),
        (th + 1.5 * PI, "sigma_H"),
    ]
    .iter()
    .map(|&(t, l)| direction(g, damage, t, l, porosity_now, porosity_initial))
    .collect();
    let near: Vec<&Damage> = damage.iter().filter(|d| radius_of(g, d.pos) < g.extent).collect();
    let mut rose: Vec<(f64, usize)> = (0..36).map(|k| (10.0 * k as f64, 0)).collect();
    for d in &near {
        let k = ((azimuth(g, d.pos).to_degrees() / 10.0).floor() as usize).min(35);
        rose[k].1 += 1;
    }
    // octants near the wall, centred on the springlines
    let mut oct = [0usize; 8];
    for d in &near {
        if radius_of(g, d.pos) <= g.radius + 3.0 * g.bin {
            let a = angle_between(th - PI / 8.0, azimuth(g, d.pos)).rem_euclid(2.0 * PI);
            oct[((a / (PI / 4.0)).floor() as usize).min(7)] += 1;
        }
    }
    let (omin, omax) = (*oct.iter().min().unwrap(), *oct.iter().max().unwrap());
    let uniformity = if omax > 0 { omin as f64 / omax as f64 } else { 0.0 };
    let h = &directions[..2];
    let mean = |f: &dyn Fn(&Direction) -> f64| h.iter().map(f).sum::<f64>() / 2.0;
    let dilatancy = mean(&|d| d.porosity - d.initial_porosity);
    let crushed_h: usize = h.iter().map(|d| d.crushed).sum();
    let broken_h: usize = h.iter().map(|d| d.broken_tension + d.broken_shear).sum();
    let crushed_per_broken_bond = if broken_h > 0 {
        crushed_h as f64 / broken_h as f64
    } else if crushed_h > 0 {
        f64::INFINITY
    } else {
        0.0
    };
    let aspect = mean(&|d| if d.width > 0.0 { (d.length - g.radius) / d.width } else { 0.0 });
    let metrics = TypeMetrics {
        angular_uniformity: uniformity,
        dilatancy,
        crushed_per_broken_bond,
        aspect,
    };
    let kind = if near.is_empty() {
        "none"
    } else if uniformity >= UNIFORM_OCTANT_SHARE {
        "uniform"
    } else if dilatancy < 0.0 && crushed_per_broken_bond >= FRACTURE_CRUSH_PER_BOND && aspect >= FRACTURE_ASPECT {
        "fracture-like"
    } else {
        "V-shaped"
    };
    let count = |k: DamageKind| near.iter().filter(|d| d.kind == k).count();
    Breakout {
        geometry: *g,
        length_sigma_h: mean(&|d| d.length),
        length_over_radius_sigma_h: mean(&|d| d.length_over_radius),
        width_sigma_h: mean(&|d| d.width),
        directions,
        rose,
        crushed: count(DamageKind::Crush),
        broken_tension: count(DamageKind::Tension),
        broken_shear: count(DamageKind::Shear),
        kind: kind.to_string(),
        metrics,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> Geometry {
        Geometry {
            center: DVec2::new(0.09, 0.09),
            radius: 0.0125,
            sigma_h_azimuth: 0.5 * PI,
            z: [0.0, 0.02],
            bin: 0.002,
            sector_deg: 20.0,
            extent: 0.06,
            window: 0.075,
        }
    }

    fn at(g: &Geometry, r: f64, theta_deg: f64, kind: DamageKind) -> Damage {
        let t = theta_deg.to_radians();
        Damage {
            pos: DVec3::new(g.center.x + r * t.cos(), g.center.y + r * t.sin(), 0.01),
            kind,
        }
    }

    /// A porosity that reads `inside` for sectors whose middle lies within 10° of the σh
    /// springline, `outside` elsewhere.
    fn porosity_by_sector(inside: f64, outside: f64) -> impl Fn(&crate::measure::Region) -> f64 {
        move |r: &crate::measure::Region| match r {
            crate::measure::Region::Annulus { theta, .. } => {
                let mid = 0.5 * (theta[0] + theta[1]);
                let off = angle_between(0.5 * PI, mid).abs().min(angle_between(1.5 * PI, mid).abs());
                if off < 10f64.to_radians() {
                    inside
                } else {
                    outside
                }
            }
            _ => outside,
        }
    }

    #[test]
    fn a_narrow_compactive_band_is_fracture_like_with_its_length() {
        // a band along σh (±y) from the wall to 43 mm from the axis, 3 mm wide, crushed grains
        // with a few broken bonds, its porosity 0.325 against 0.34 (the thesis' base case)
        let g = geometry();
        let mut d = Vec::new();
        for side in [90.0, 270.0] {
            let mut r = g.radius + 0.0005;
            let mut k = 0;
            while r <= 0.043 {
                for dt in [-1.5e-3, 0.0, 1.5e-3] {
                    let theta = side + (dt / r).to_degrees();
                    d.push(at(&g, r, theta, DamageKind::Crush));
                }
                if k % 3 == 0 {
                    d.push(at(&g, r, side, DamageKind::Tension));
                }
                k += 1;
                r += 0.001;
            }
        }
        let now = porosity_by_sector(0.325, 0.34);
        let initial = |_: &crate::measure::Region| 0.34;
        let b = analyze(&g, &d, &now, &initial);
        assert_eq!(b.kind, "fracture-like", "{:?}", b.metrics);
        for dir in &b.directions[..2] {
            assert!((dir.length - 0.043).abs() <= 0.001, "L {}", dir.length);
            assert!((dir.width - 0.003).abs() <= 0.0005, "width {}", dir.width);
            assert!((dir.porosity - 0.325).abs() < 1e-12 && (dir.initial_porosity - 0.34).abs() < 1e-12);
        }
        assert!((b.length_over_radius_sigma_h - 0.043 / 0.0125).abs() < 0.1);
        // nothing along σH
        for dir in &b.directions[2..] {
            assert_eq!(dir.length, g.radius);
            assert_eq!(dir.crushed + dir.broken_tension + dir.broken_shear, 0);
        }
        assert!(b.metrics.dilatancy < 0.0 && b.metrics.aspect > 5.0);
        // the rose holds all of it at 90° and 270°
        let total: usize = b.rose.iter().map(|r| r.1).sum();
        assert_eq!(total, d.len());
        assert!(b
            .rose
            .iter()
            .filter(|r| r.1 > 0)
            .all(|r| (80.0..100.0).contains(&r.0) || (260.0..280.0).contains(&r.0)));
    }

    #[test]
    fn a_dilated_wedge_is_v_shaped() {
        // a wedge of broken bonds along σh, 40° wide at the wall narrowing to a tip at 2 radii,
        // its porosity up from 0.34 to 0.43 (the thesis' Fig. 6.2a)
        let g = geometry();
        let mut d = Vec::new();
        for side in [90.0, 270.0] {
            let mut r = g.radius + 0.0005;
            while r <= 2.0 * g.radius {
                let half = 20.0 * (2.0 * g.radius - r) / g.radius;
                let mut t = -half;
                while t <= half {
                    d.push(at(
                        &g,
                        r,
                        side + t,
                        if (t as i64) % 2 == 0 {
                            DamageKind::Tension
                        } else {
                            DamageKind::Shear
                        },
                    ));
                    t += 4.0;
                }
                r += 0.001;
            }
        }
        let now = porosity_by_sector(0.43, 0.34);
        let initial = |_: &crate::measure::Region| 0.34;
        let b = analyze(&g, &d, &now, &initial);
        assert_eq!(b.kind, "V-shaped", "{:?}", b.metrics);
        assert!((b.length_sigma_h - 2.0 * g.radius).abs() <= 0.001, "L {}", b.length_sigma_h);
        assert!(b.metrics.dilatancy > 0.08);
    }

    #[test]
    fn damage_all_round_is_uniform_and_none_is_none() {
        let g = geometry();
        let mut d = Vec::new();
        for k in 0..72 {
            d.push(at(&g, g.radius + 0.001, 5.0 * k as f64, DamageKind::Tension));
        }
        let flat = |_: &crate::measure::Region| 0.4;
        let b = analyze(&g, &d, &flat, &flat);
        assert_eq!(b.kind, "uniform");
        assert!(b.metrics.angular_uniformity > 0.9);
        assert_eq!(b.broken_tension, 72);
        let b = analyze(&g, &[], &flat, &flat);
        assert_eq!(b.kind, "none");
        assert_eq!(b.length_over_radius_sigma_h, 1.0);
    }

    #[test]
    fn damage_off_the_wall_is_not_a_breakout() {
        // a cluster 5 bins from the wall along σh does not touch it: L is the hole's radius
        let g = geometry();
        let d: Vec<Damage> = (0..10)
            .map(|k| at(&g, g.radius + 0.011 + 1e-4 * k as f64, 90.0, DamageKind::Crush))
            .collect();
        let flat = |_: &crate::measure::Region| 0.34;
        let b = analyze(&g, &d, &flat, &flat);
        assert_eq!(b.directions[0].length, g.radius);
        assert_eq!(b.directions[0].crushed, 0);
    }
}
