//! Pictures of a drilled slab (SPEC §11–§12; thesis Fig. 5.4): the cross-section at mid-depth
//! (intact grains yellow, crushed black, bonds broken in tension red and in shear blue, the hole
//! outline, σH / σh arrows, a scale bar), the rose of damage against θ, and the porosity change
//! around the hole. Drawn with plotters in pixels, encoded by `plot::encode_png`.

use crate::breakout::{Breakout, Geometry};
use crate::engine::EventKind;
use crate::error::Result;
use crate::measure::Region;
use crate::output::OutDir;
use crate::plot::{draw_err, encode_png, ensure_font, FAMILY};
use crate::runner::Field;
use crate::Simulation;
use glam::{DVec2, DVec3};
use plotters::prelude::*;
use std::f64::consts::PI;

pub const SIZE: u32 = 900;

const YELLOW: RGBColor = RGBColor(236, 200, 50);
const RED: RGBColor = RGBColor(214, 39, 40);
const BLUE: RGBColor = RGBColor(31, 90, 200);

/// World (x, y) to pixels for a square window of half-side `half` about `c`, with a margin.
struct View {
    c: DVec2,
    half: f64,
    margin: f64,
}

impl View {
    fn scale(&self) -> f64 {
        (SIZE as f64 - 2.0 * self.margin) / (2.0 * self.half)
    }
    fn px(&self, p: DVec2) -> (i32, i32) {
        let s = self.scale();
        let x = self.margin + (p.x - self.c.x + self.half) * s;
        let y = self.margin + (self.c.y + self.half - p.y) * s;
        (x.round() as i32, y.round() as i32)
    }
    fn len(&self, l: f64) -> f64 {
        l * self.scale()
    }
}

/// The window around the hole (the geometry's, or the analysis' extent and a quarter more).
fn view_of(g: &Geometry) -> View {
    View {
        c: g.center,
        half: if g.window > 0.0 { g.window } else { 1.25 * g.extent },
        margin: 70.0,
    }
}

fn arrow(root: &Area, from: (i32, i32), to: (i32, i32), label: &str) -> Result<()> {
    let st = BLACK.stroke_width(3);
    root.draw(&PathElement::new(vec![from, to], st)).map_err(draw_err)?;
    let (dx, dy) = ((to.0 - from.0) as f64, (to.1 - from.1) as f64);
    let l = (dx * dx + dy * dy).sqrt().max(1.0);
    let (ux, uy) = (dx / l, dy / l);
    let head = |s: f64| {
        (
            (to.0 as f64 - 14.0 * ux + s * 7.0 * uy).round() as i32,
            (to.1 as f64 - 14.0 * uy - s * 7.0 * ux).round() as i32,
        )
    };
    root.draw(&Polygon::new(vec![to, head(1.0), head(-1.0)], BLACK.filled()))
        .map_err(draw_err)?;
    root.draw(&Text::new(
        label.to_string(),
        (from.0 + 4, from.1 - 22),
        (FAMILY, 18).into_font().color(&BLACK),
    ))
    .map_err(draw_err)?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// The hole's outline at its drilled radius.
fn hole_outline(root: &Area, v: &View, g: &Geometry) -> Result<()> {
    let hole: Vec<(i32, i32)> = (0..=180)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / 180.0;
            v.px(g.center + g.radius * DVec2::new(t.cos(), t.sin()))
        })
        .collect();
    root.draw(&PathElement::new(hole, BLACK.stroke_width(2))).map_err(draw_err)
}

/// A 10 mm scale bar, bottom left.
fn scale_bar(root: &Area, v: &View) -> Result<()> {
    let m = v.margin as i32;
    let y0 = SIZE as i32 - m / 2;
    let l = v.len(0.01).round() as i32;
    root.draw(&Rectangle::new([(m, y0 - 4), (m + l, y0 + 4)], BLACK.filled()))
        .map_err(draw_err)?;
    root.draw(&Text::new("10 mm", (m + l + 8, y0 - 9), (FAMILY, 18).into_font().color(&BLACK)))
        .map_err(draw_err)?;
    Ok(())
}

fn save(out: &OutDir, name: &str, buf: &[u8]) -> Result<()> {
    out.write(name, &encode_png(buf, SIZE, SIZE)?)
}

/// Fig. 5.4's cross-section: the grains the mid-depth plane cuts (at their cut radius), intact
/// yellow and crushed black (crushed at any time, loading included); every broken bond of the slab's thickness projected onto the plane,
/// red for tension and blue for shear, as a line between its grains; crushed grains of the whole
/// thickness in black; the hole's outline; σH along x and σh along y; a 10 mm scale bar.
pub fn cross_section(out: &OutDir, name: &str, sim: &Simulation, g: &Geometry, stress: [f64; 3]) -> Result<()> {
    ensure_font();
    let v = view_of(g);
    let zm = 0.5 * (g.z[0] + g.z[1]);
    let ps = sim.particles()?;
    let mut buf = vec![255u8; (SIZE * SIZE * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (SIZE, SIZE)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let inside = |p: DVec2| (p - v.c).abs().max_element() <= v.half;
        for p in ps.iter().filter(|p| !p.removed) {
            let dz = p.pos.z - zm;
            if dz.abs() >= p.radius || !inside(p.pos.truncate()) {
                continue;
            }
            let rc = (p.radius * p.radius - dz * dz).sqrt();
            let r_px = v.len(rc).max(1.0).round() as u32;
            let fill = if p.crushed { BLACK } else { YELLOW };
            root.draw(&Circle::new(v.px(p.pos.truncate()), r_px, fill.filled()))
                .map_err(draw_err)?;
            root.draw(&Circle::new(v.px(p.pos.truncate()), r_px, RGBColor(120, 100, 30).stroke_width(1)))
                .map_err(draw_err)?;
        }
        // the damage of the whole thickness, projected
        for p in ps.iter().filter(|p| !p.removed && p.crushed && inside(p.pos.truncate())) {
            let r_px = v.len(0.6 * p.radius).max(1.0).round() as u32;
            root.draw(&Circle::new(v.px(p.pos.truncate()), r_px, BLACK.filled()))
                .map_err(draw_err)?;
        }
        for e in sim.events().iter().filter(|e| e.kind != EventKind::Crush) {
            let col = if e.kind == EventKind::Tension { RED } else { BLUE };
            let (a, b) = (ps.get(e.particles.0 as usize), ps.get(e.particles.1 as usize));
            let seg = match (a, b) {
                (Some(a), Some(b)) if (a.pos - b.pos).length() < 4.0 * (a.radius + b.radius) => {
                    vec![v.px(a.pos.truncate()), v.px(b.pos.truncate())]
                }
                _ => {
                    let c = v.px(e.pos.truncate());
                    vec![(c.0 - 2, c.1), (c.0 + 2, c.1)]
                }
            };
            if inside(e.pos.truncate()) {
                root.draw(&PathElement::new(seg, col.stroke_width(2))).map_err(draw_err)?;
            }
        }
        hole_outline(&root, &v, g)?;
        // the far-field stresses: σH along x (left and right), σh along y (top and bottom)
        let m = v.margin as i32;
        let mid = (SIZE / 2) as i32;
        let s = SIZE as i32;
        let lab_h = format!("σH {:.0} MPa", stress[0] / 1e6);
        let lab_hmin = format!("σh {:.0} MPa", stress[1] / 1e6);
        arrow(&root, (4, mid), (m - 8, mid), &lab_h)?;
        arrow(&root, (s - 4, mid), (s - m + 8, mid), "")?;
        arrow(&root, (mid, 4), (mid, m - 8), "")?;
        root.draw(&Text::new(lab_hmin, (mid + 10, 10), (FAMILY, 18).into_font().color(&BLACK)))
            .map_err(draw_err)?;
        arrow(&root, (mid, s - 4), (mid, s - m + 8), "")?;
        scale_bar(&root, &v)?;
        // the key, bottom right
        let kx = s - m - 260;
        root.draw(&Rectangle::new(
            [(kx - 14, s - m - 36), (kx + 210, s - m + 40)],
            WHITE.mix(0.9).filled(),
        ))
        .map_err(draw_err)?;
        root.draw(&Rectangle::new(
            [(kx - 14, s - m - 36), (kx + 210, s - m + 40)],
            BLACK.stroke_width(1),
        ))
        .map_err(draw_err)?;
        let items: [(&str, RGBColor, bool); 4] = [
            ("intact grain", YELLOW, true),
            ("crushed grain", BLACK, true),
            ("bond broken in tension", RED, false),
            ("bond broken in shear", BLUE, false),
        ];
        for (k, (label, col, dot)) in items.iter().enumerate() {
            let y = s - m + 6 + 16 * k as i32 - 30;
            if *dot {
                root.draw(&Circle::new((kx, y), 5, col.filled())).map_err(draw_err)?;
            } else {
                root.draw(&PathElement::new(vec![(kx - 8, y), (kx + 8, y)], col.stroke_width(3)))
                    .map_err(draw_err)?;
            }
            root.draw(&Text::new(
                label.to_string(),
                (kx + 14, y - 8),
                (FAMILY, 14).into_font().color(&BLACK),
            ))
            .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    save(out, name, &buf)
}

/// The rose: damage counts (crushed grains and broken bonds) in 10° bins against θ from x (σH's
/// direction), with rings at quarters of the largest bin.
pub fn rose(out: &OutDir, name: &str, b: &Breakout) -> Result<()> {
    ensure_font();
    let mut buf = vec![255u8; (SIZE * SIZE * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (SIZE, SIZE)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let c = (SIZE as f64 / 2.0, SIZE as f64 / 2.0 + 10.0);
        let r_max = 0.38 * SIZE as f64;
        let top = b.rose.iter().map(|r| r.1).max().unwrap_or(0).max(1) as f64;
        let pt = |r: f64, t: f64| ((c.0 + r * t.cos()).round() as i32, (c.1 - r * t.sin()).round() as i32);
        for q in 1..=4 {
            let rr = r_max * q as f64 / 4.0;
            let ring: Vec<(i32, i32)> = (0..=120).map(|k| pt(rr, 2.0 * PI * k as f64 / 120.0)).collect();
            root.draw(&PathElement::new(ring, RGBColor(200, 200, 200).stroke_width(1)))
                .map_err(draw_err)?;
            root.draw(&Text::new(
                format!("{:.0}", top * q as f64 / 4.0),
                pt(rr, 0.12),
                (FAMILY, 14).into_font().color(&BLACK),
            ))
            .map_err(draw_err)?;
        }
        for (k, &(deg, n)) in b.rose.iter().enumerate() {
            if n == 0 {
                continue;
            }
            let (t0, t1) = (deg.to_radians(), (deg + 10.0).to_radians());
            let rr = r_max * n as f64 / top;
            let mut poly = vec![pt(0.0, 0.0)];
            poly.extend((0..=8).map(|j| pt(rr, t0 + (t1 - t0) * j as f64 / 8.0)));
            let shade = if k % 2 == 0 { RGBColor(214, 39, 40) } else { RGBColor(230, 90, 80) };
            root.draw(&Polygon::new(poly, shade.filled())).map_err(draw_err)?;
        }
        for (deg, label) in [(0.0, "0° (σH)"), (90.0, "90° (σh)"), (180.0, "180°"), (270.0, "270°")] {
            let p = pt(r_max + 30.0, f64::to_radians(deg));
            root.draw(&Text::new(
                label.to_string(),
                (p.0 - 30, p.1 - 8),
                (FAMILY, 16).into_font().color(&BLACK),
            ))
            .map_err(draw_err)?;
        }
        let title = format!(
            "damage against θ within {:.0} mm of the axis: {} crushed, {} tension, {} shear; type {}",
            b.geometry.extent * 1e3,
            b.crushed,
            b.broken_tension,
            b.broken_shear,
            b.kind
        );
        root.draw(&Text::new(title, (20, 14), (FAMILY, 16).into_font().color(&BLACK)))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    save(out, name, &buf)
}

/// The porosity change around the hole: cells a bin wide through the slab's thickness,
/// coloured by porosity now minus before drilling (blue compacted, red dilated, ±0.1 full).
pub fn porosity_map(out: &OutDir, name: &str, now: &Field, before: &Field, g: &Geometry) -> Result<()> {
    ensure_font();
    let v = view_of(g);
    let n = ((2.0 * v.half / g.bin).floor() as usize).clamp(1, 200);
    let cell = 2.0 * v.half / n as f64;
    let mut buf = vec![255u8; (SIZE * SIZE * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (SIZE, SIZE)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        for i in 0..n {
            for j in 0..n {
                let lo = v.c - DVec2::splat(v.half) + DVec2::new(i as f64, j as f64) * cell;
                let hi = lo + DVec2::splat(cell);
                if ((lo + hi) * 0.5 - g.center).length() < g.radius {
                    continue;
                }
                let region = Region::Box {
                    min: DVec3::new(lo.x, lo.y, g.z[0]),
                    max: DVec3::new(hi.x, hi.y, g.z[1]),
                };
                let d = (now.porosity(&region) - before.porosity(&region)).clamp(-0.1, 0.1) / 0.1;
                let col = if d >= 0.0 {
                    RGBColor(255, (255.0 * (1.0 - d)) as u8, (255.0 * (1.0 - d)) as u8)
                } else {
                    RGBColor((255.0 * (1.0 + d)) as u8, (255.0 * (1.0 + d)) as u8, 255)
                };
                let (a, b) = (v.px(DVec2::new(lo.x, hi.y)), v.px(DVec2::new(hi.x, lo.y)));
                root.draw(&Rectangle::new([a, b], col.filled())).map_err(draw_err)?;
            }
        }
        hole_outline(&root, &v, g)?;
        root.draw(&Text::new(
            format!(
                "porosity change since drilling, cells {:.1} mm: blue -0.1 (compacted), white 0, red +0.1 (dilated)",
                cell * 1e3
            ),
            (20, 14),
            (FAMILY, 16).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
        scale_bar(&root, &v)?;
        root.present().map_err(draw_err)?;
    }
    save(out, name, &buf)
}
