//! Host measurements against closed forms: porosity of regular packings, partial volumes,
//! overlap subtraction, average stress, strain rate, coordination number.

use glam::{DMat3, DVec3};
use spall::measure::*;
use std::f64::consts::PI;

fn lattice(points: &[DVec3], a: f64, n: i32, r: f64) -> Vec<Grain> {
    let mut out = Vec::new();
    for i in -n..n {
        for j in -n..n {
            for k in -n..n {
                for p in points {
                    let pos = (DVec3::new(i as f64, j as f64, k as f64) + *p) * a;
                    out.push(Grain {
                        pos,
                        radius: r,
                        vel: DVec3::ZERO,
                        removed: false,
                    });
                }
            }
        }
    }
    out
}

#[test]
fn porosity_of_simple_cubic_and_fcc_packings() {
    let r: f64 = 1e-3;
    let sc = lattice(&[DVec3::ZERO], 2.0 * r, 14, r);
    let a = 2.0 * 2f64.sqrt() * r;
    let fcc = lattice(
        &[
            DVec3::ZERO,
            DVec3::new(0.5, 0.5, 0.0),
            DVec3::new(0.5, 0.0, 0.5),
            DVec3::new(0.0, 0.5, 0.5),
        ],
        a,
        9,
        r,
    );
    let off = DVec3::new(0.37e-3, -0.21e-3, 0.13e-3); // regions not aligned with the lattice
    for (name, grains, cell, expect) in [
        ("SC", &sc, 2.0 * r, 1.0 - PI / 6.0),
        ("FCC", &fcc, a, 1.0 - PI / (3.0 * 2f64.sqrt())),
    ] {
        let sphere = Region::Sphere {
            center: off,
            radius: 18e-3,
        };
        // a box of whole cells at any offset holds exactly the lattice's solid fraction
        let cube = Region::Box {
            min: off - DVec3::splat(4.0 * cell),
            max: off + DVec3::splat(4.0 * cell),
        };
        for region in [sphere, cube] {
            let n = porosity(&region, grains, &[]);
            eprintln!("{name} {region:?}: porosity {n:.5} vs {expect:.5}");
            assert!((n - expect).abs() / expect < 0.005, "{name}: {n} vs {expect}");
            if let Region::Box { .. } = region {
                assert!(
                    (n - expect).abs() < 1e-6,
                    "{name}: whole cells give the exact fraction: {n} vs {expect}"
                );
            }
        }
    }
}

#[test]
fn removed_grains_are_not_measured() {
    // a simple cubic lattice with extra grains taken out of the simulation where they lay: the
    // porosity, stress and coordination are the lattice's
    let r: f64 = 1e-3;
    let mut grains = lattice(&[DVec3::ZERO], 2.0 * r, 6, r);
    let n_live = grains.len();
    for k in 0..20 {
        grains.push(Grain {
            pos: DVec3::new(r, r, r) + DVec3::splat(2.0 * r * (k as f64 - 10.0) / 10.0),
            radius: 0.5 * r,
            vel: DVec3::ZERO,
            removed: true,
        });
    }
    let cube = Region::Box {
        min: DVec3::splat(-4.0 * r),
        max: DVec3::splat(4.0 * r),
    };
    // a removed grain overlapping a live one: their lens is not subtracted either
    let origin = grains.iter().position(|g| g.pos.length() < 1e-12).unwrap();
    let over = n_live + 8; // at (0.6, 0.6, 0.6) r: 1.04 r from the origin's grain, radii r and r/2
    assert!((grains[over].pos - grains[origin].pos).length() < 1.5 * r);
    let n = porosity(&cube, &grains, &[(origin, over)]);
    assert!((n - (1.0 - PI / 6.0)).abs() < 1e-9, "porosity {n}");
    // every live grain touches its +x neighbour; a removed one "touching" two live ones
    let mut pairs = Vec::new();
    for i in 0..n_live {
        if let Some(j) = (0..n_live).find(|&j| (grains[j].pos - grains[i].pos - DVec3::X * 2.0 * r).length() < 1e-9) {
            pairs.push((i, j));
        }
    }
    let live = coordination(n_live, &pairs);
    pairs.push((n_live, 0));
    pairs.push((n_live, 1));
    assert_eq!(coordination_of(&grains, &pairs), live);
    // 12³ grains, 11 · 12² pairs along x: 2 · 1584 / 1728 = 11/6 in all; the mechanical one
    // leaves out the 288 grains at the x faces, which have one contact: (3168 − 288) / 1440 = 2
    assert!(
        (live.0 - 11.0 / 6.0).abs() < 1e-12 && (live.1 - 2.0).abs() < 1e-12,
        "coordination {live:?}"
    );
}

#[test]
fn partial_volumes_at_faces_edges_and_corners() {
    let r: f64 = 1e-3;
    let v = 4.0 / 3.0 * PI * r.powi(3);
    let b = Region::Box {
        min: DVec3::ZERO,
        max: DVec3::splat(0.01),
    };
    for (c, frac) in [
        (DVec3::new(0.005, 0.005, 0.0), 0.5),
        (DVec3::new(0.0, 0.005, 0.0), 0.25),
        (DVec3::ZERO, 0.125),
    ] {
        let got = b.sphere_volume_inside(c, r);
        assert!((got - frac * v).abs() < 1e-6 * v, "{c:?}: {got} vs {}", frac * v);
    }
    // a cap: centre 0.4 r outside a face
    let h = 0.6 * r;
    let cap = PI * h * h * (3.0 * r - h) / 3.0;
    let got = b.sphere_volume_inside(DVec3::new(0.005, 0.005, -0.4 * r), r);
    assert!((got - cap).abs() < 1e-6 * cap, "cap {got} vs {cap}");
    // sphere regions: lens volumes
    let s = Region::Sphere {
        center: DVec3::ZERO,
        radius: 2.0 * r,
    };
    assert!((s.sphere_volume_inside(DVec3::new(2.0 * r, 0.0, 0.0), r) - lens_volume(2.0 * r, r, 2.0 * r)).abs() < 1e-20);
}

#[test]
fn overlap_volume_is_subtracted_exactly() {
    let r: f64 = 1e-3;
    let d = 1.9e-3;
    let g = [
        Grain {
            pos: DVec3::new(0.005, 0.005, 0.005),
            radius: r,
            vel: DVec3::ZERO,
            removed: false,
        },
        Grain {
            pos: DVec3::new(0.005 + d, 0.005, 0.005),
            radius: r,
            vel: DVec3::ZERO,
            removed: false,
        },
    ];
    let b = Region::Box {
        min: DVec3::ZERO,
        max: DVec3::splat(0.01),
    };
    let v = 4.0 / 3.0 * PI * r.powi(3);
    let h = r - d / 2.0;
    let lens = 2.0 * PI * h * h * (3.0 * r - h) / 3.0;
    let n = porosity(&b, &g, &[(0, 1)]);
    let expect = 1.0 - (2.0 * v - lens) / 1e-6;
    assert!((n - expect).abs() < 1e-12, "{n} vs {expect}");
    assert!((lens_volume(r, r, d) - lens).abs() < 1e-22);
}

#[test]
fn average_stress_of_a_compressed_cubic_packing() {
    // every contact of a simple cubic packing carries a compressive force F: sigma = F / (2R)^2
    // along each axis, no shear
    let r: f64 = 1e-3;
    let f = 10.0;
    let grains = lattice(&[DVec3::ZERO], 2.0 * r, 6, r);
    let idx = |p: DVec3| grains.iter().position(|g| (g.pos - p).length() < 1e-9);
    let mut contacts = Vec::new();
    for (i, g) in grains.iter().enumerate() {
        for ax in [DVec3::X, DVec3::Y, DVec3::Z] {
            if let Some(j) = idx(g.pos + 2.0 * r * ax) {
                contacts.push(PairContact {
                    i,
                    j,
                    point: g.pos + r * ax,
                    force_on_j: f * ax,
                });
            }
        }
    }
    let region = Region::Sphere {
        center: DVec3::splat(1e-4),
        radius: 7e-3,
    };
    let n = 1.0 - PI / 6.0;
    let s = average_stress(&region, &grains, &contacts, n);
    let expect = f / (2.0 * r).powi(2);
    for k in 0..3 {
        assert!(
            (s.col(k)[k] - expect).abs() < 1e-9 * expect,
            "sigma_{k}{k} {} vs {expect}",
            s.col(k)[k]
        );
        for l in 0..3 {
            if l != k {
                assert!(s.col(k)[l].abs() < 1e-9 * expect);
            }
        }
    }
}

#[test]
fn strain_rate_of_an_affine_field_is_recovered_exactly() {
    let l = DMat3::from_cols(
        DVec3::new(0.3, -0.1, 0.05),
        DVec3::new(0.2, -0.4, 0.0),
        DVec3::new(-0.07, 0.11, 0.9),
    );
    let v0 = DVec3::new(0.01, -0.02, 0.03);
    let mut rng = spall::pack::Pcg32::new(8);
    let grains: Vec<Grain> = (0..500)
        .map(|_| {
            let pos = DVec3::new(rng.range(0.0, 0.02), rng.range(0.0, 0.02), rng.range(0.0, 0.02));
            Grain {
                pos,
                radius: 1e-3,
                vel: v0 + l * pos,
                removed: false,
            }
        })
        .collect();
    let region = Region::Box {
        min: DVec3::splat(0.002),
        max: DVec3::splat(0.018),
    };
    let e = strain_rate(&region, &grains).unwrap();
    let want = (l + l.transpose()) * 0.5;
    for k in 0..3 {
        assert!((e.col(k) - want.col(k)).length() < 1e-12, "{e:?} vs {want:?}");
    }
}

#[test]
fn coordination_numbers_and_unbalanced_ratio() {
    // a chain 0-1-2-3 plus a floater 4: N = 2*3/5, mechanical (2*3 - 2)/(5 - 1 - 2) = 2
    let (all, mech) = coordination(5, &[(0, 1), (1, 2), (2, 3)]);
    assert!((all - 1.2).abs() < 1e-12);
    assert!((mech - 2.0).abs() < 1e-12);
    let r = unbalanced_force_ratio(&[DVec3::new(0.0, 0.0, 0.1), DVec3::ZERO], &[DVec3::X * 10.0]);
    assert!((r - 0.005).abs() < 1e-15);
}

#[test]
fn host_contact_forces_add_up_to_the_gpu_gather() {
    // a packing held in place (one fixed group) with overlaps: forces are constant, so the pair
    // forces recomputed on the host from the read-back state must sum per particle to the
    // GPU's gathered force
    use spall::model::*;
    std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    let (mut ps, side) = spall::pack::dense_cube(1500, 0.4e-3, 1.3e-3, 0.5, 3);
    for p in ps.iter_mut() {
        p.radius *= 1.003;
        p.group = 1;
    }
    let walls = box_walls(DVec3::ZERO, DVec3::splat(side), 1e7);
    let cfg = SimConfig {
        time_step: TimeStep::Fixed(2e-8),
        steps_per_submit: 10,
        groups: vec![GroupMotion::Free, GroupMotion::Driven(DVec3::ZERO)],
        ..Default::default()
    };
    let mut sim = spall::Simulation::new(spall::gpu::Gpu::new(None).unwrap(), &ps, &walls, cfg).unwrap();
    sim.step(20).unwrap();
    let pairs = spall::measure::pair_contacts(&sim).unwrap();
    assert!(pairs.len() > 1000, "{} contacts", pairs.len());
    let gpu = sim.forces().unwrap();
    let mut sum = vec![DVec3::ZERO; ps.len()];
    let mut scale = vec![0.0; ps.len()];
    for c in &pairs {
        sum[c.j] += c.force_on_j;
        sum[c.i] -= c.force_on_j;
        scale[c.i] += c.force_on_j.length();
        scale[c.j] += c.force_on_j.length();
    }
    // particles touching no wall: the pair forces are all there is
    let walls = sim.walls().unwrap();
    let wall_contact: Vec<bool> = {
        let mut v = vec![false; ps.len()];
        for c in sim.contacts().unwrap() {
            if c.j & spall::engine::layout::WALL_BIT != 0 {
                v[c.i as usize] = true;
            }
        }
        v
    };
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for k in 0..ps.len() {
        if !wall_contact[k] && scale[k] > 0.0 {
            worst = worst.max((sum[k] - gpu[k].force).length() / scale[k]);
            checked += 1;
        }
    }
    assert!(checked > 500);
    eprintln!("host pair forces vs GPU gather, worst of {checked}: {worst:e}");
    assert!(worst < 1e-5, "host pair forces vs GPU gather: {worst:e}");
    assert!(walls.iter().all(|w| w.stiffness > 0.0), "every wall is loaded");
    // and the measurements run on them
    let grains = spall::measure::grains(&sim).unwrap();
    let inner = Region::Box {
        min: DVec3::splat(0.25 * side),
        max: DVec3::splat(0.75 * side),
    };
    let ij: Vec<(usize, usize)> = pairs.iter().map(|c| (c.i, c.j)).collect();
    let n = porosity(&inner, &grains, &ij);
    assert!(n > 0.3 && n < 0.6, "porosity {n}");
    let s = average_stress(&inner, &grains, &pairs, n);
    assert!(s.col(0)[0] > 0.0 && s.col(1)[1] > 0.0 && s.col(2)[2] > 0.0, "compressed: {s:?}");
}

#[test]
fn average_stress_in_an_annular_sector_across_the_theta_seam() {
    // the cubic packing loaded unequally along its axes (F 10, 20 and 5 N) and through a shear
    // pair (each x contact also carries 3 N along y, each y contact 3 N along x): σ = F / (2R)²
    // per component, in a sector around the -x axis from θ = 2.5 to 4.0 rad (crossing ±π)
    let r: f64 = 1e-3;
    let grains = lattice(&[DVec3::ZERO], 2.0 * r, 6, r);
    let idx = |p: DVec3| grains.iter().position(|g| (g.pos - p).length() < 1e-9);
    let (fx, fy, fz, t) = (10.0, 20.0, 5.0, 3.0);
    let mut contacts = Vec::new();
    for (i, g) in grains.iter().enumerate() {
        for (ax, f) in [
            (DVec3::X, DVec3::new(fx, t, 0.0)),
            (DVec3::Y, DVec3::new(t, fy, 0.0)),
            (DVec3::Z, DVec3::new(0.0, 0.0, fz)),
        ] {
            if let Some(j) = idx(g.pos + 2.0 * r * ax) {
                contacts.push(PairContact {
                    i,
                    j,
                    point: g.pos + r * ax,
                    force_on_j: f,
                });
            }
        }
    }
    let sector = Region::Annulus {
        center: DVec3::new(1e-4, 1e-4, 0.0),
        r_in: 3e-3,
        r_out: 9e-3,
        theta: [2.5, 4.0],
        z: [-4e-3, 4e-3],
    };
    let inside = grains.iter().filter(|g| sector.contains(g.pos)).count();
    assert!(inside > 30, "{inside} grains in the sector");
    let n = 1.0 - PI / 6.0;
    let s = average_stress(&sector, &grains, &contacts, n);
    let a = (2.0 * r).powi(2);
    // σ_ij = Σ (contact vector)_i f_j / V: x contacts give σ_xx, σ_xy; y contacts σ_yx, σ_yy
    let want = DMat3::from_cols(DVec3::new(fx, t, 0.0), DVec3::new(t, fy, 0.0), DVec3::new(0.0, 0.0, fz)) * (1.0 / a);
    for k in 0..3 {
        for l in 0..3 {
            assert!(
                (s.col(k)[l] - want.col(k)[l]).abs() < 1e-9 * fy / a,
                "σ[{k}][{l}] {} against {}",
                s.col(k)[l],
                want.col(k)[l]
            );
        }
    }
}

#[test]
fn annular_sector_volumes_are_exact() {
    let r: f64 = 1e-3;
    let full = 4.0 / 3.0 * PI * r.powi(3);
    let ring = Region::Annulus {
        center: DVec3::ZERO,
        r_in: 0.01,
        r_out: 0.02,
        theta: [-PI, PI],
        z: [-0.01, 0.01],
    };
    // a sphere wholly inside, one halfway through the inner surface would need numerics: the
    // closed forms are the whole sphere, the half sphere cut by a plane θ = const, and sums
    let c = DVec3::new(0.015, 0.0, 0.0);
    assert!((ring.sphere_volume_inside(c, r) - full).abs() < 1e-9 * full);
    let half = Region::Annulus {
        center: DVec3::ZERO,
        r_in: 0.01,
        r_out: 0.02,
        theta: [0.0, PI],
        z: [-0.01, 0.01],
    };
    let v = half.sphere_volume_inside(c, r);
    assert!((v - 0.5 * full).abs() < 1e-4 * full, "half: {v} vs {}", 0.5 * full);
    // four quadrants add up to the whole ring, for a sphere cut by the inner surface
    let c2 = DVec3::new(0.0101, 0.0003, 0.0);
    let whole = ring.sphere_volume_inside(c2, r);
    let parts: f64 = (0..4)
        .map(|k| {
            let t0 = -PI + k as f64 * PI / 2.0;
            Region::Annulus {
                center: DVec3::ZERO,
                r_in: 0.01,
                r_out: 0.02,
                theta: [t0, t0 + PI / 2.0],
                z: [-0.01, 0.01],
            }
            .sphere_volume_inside(c2, r)
        })
        .sum();
    assert!((whole - parts).abs() < 1e-4 * full, "{whole} vs {parts}");
    assert!(whole > 0.4 * full && whole < 0.6 * full, "about half inside: {}", whole / full);
    // a plane cut at z: the cap formula
    let c3 = DVec3::new(0.015, 0.0, 0.0095);
    let h = 0.0005 + r; // height of the part below z = 0.01
    let cap = PI * h * h * (3.0 * r - h) / 3.0;
    let v3 = ring.sphere_volume_inside(c3, r);
    assert!((v3 - cap).abs() < 1e-4 * full, "cap {v3} vs {cap}");
    // region volume, and membership with θ wrapping
    assert!((half.volume() - 0.5 * PI * (0.02f64.powi(2) - 0.01f64.powi(2)) * 0.02).abs() < 1e-15);
    let wrap = Region::Annulus {
        center: DVec3::ZERO,
        r_in: 0.0,
        r_out: 0.02,
        theta: [3.0, 3.5],
        z: [-1.0, 1.0],
    };
    assert!(wrap.contains(DVec3::new(-0.01, -0.001, 0.0)));
    assert!(!wrap.contains(DVec3::new(0.01, 0.0, 0.0)));
}

#[test]
fn porosity_of_a_lattice_in_an_annular_sector() {
    let r: f64 = 1e-3;
    let mut grains = Vec::new();
    for k in -15..15 {
        for j in -15..15 {
            for i in -15..15 {
                grains.push(Grain {
                    pos: DVec3::new(i as f64, j as f64, k as f64) * 2.0 * r + DVec3::splat(r),
                    radius: r,
                    vel: DVec3::ZERO,
                    removed: false,
                });
            }
        }
    }
    let sector = Region::Annulus {
        center: DVec3::ZERO,
        r_in: 0.008,
        r_out: 0.025,
        theta: [0.3, 1.9],
        z: [-0.01, 0.01],
    };
    let n = porosity(&sector, &grains, &[]);
    let exact = 1.0 - std::f64::consts::PI / 6.0;
    eprintln!("annular sector porosity {n:.5} vs 1 - π/6 = {exact:.5}");
    assert!((n - exact).abs() < 0.005 * exact);
}

#[test]
fn bonded_clusters_count_the_network() {
    // six grains, the last removed: bonds 0-1, 1-2, 3-4 (and 4-5 to the removed one, not
    // counted) make clusters {0, 1, 2}, {3, 4}: two, the largest 3 of 5 grains, 3 bonds per 5
    let mut grains: Vec<Grain> = (0..6)
        .map(|k| Grain {
            pos: DVec3::new(k as f64, 0.0, 0.0),
            radius: 0.5,
            vel: DVec3::ZERO,
            removed: false,
        })
        .collect();
    grains[5].removed = true;
    let c = bonded_clusters(&grains, &[(0, 1), (1, 2), (3, 4), (4, 5)]);
    assert_eq!(c.clusters, 2);
    assert!(
        (c.largest_fraction - 0.6).abs() < 1e-12 && (c.bonds_per_grain - 0.6).abs() < 1e-12,
        "{c:?}"
    );
    // no bonds: every grain its own cluster
    let c = bonded_clusters(&grains, &[]);
    assert_eq!((c.clusters, c.largest_fraction, c.bonds_per_grain), (5, 0.2, 0.0));
}
