//! ParaView output: the particles as a VTK unstructured grid of vertices (.vtu: radius, velocity,
//! crushed, stiffness factor), the broken bonds as polylines (.vtp: tension or shear, the step
//! they broke), and a .pvd collection that ParaView opens as a time series. Written in VTK's XML
//! ASCII format (VTK file format 1.0), which needs no library and any ParaView reads.

use crate::engine::{Event, EventKind, ParticleState};
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

fn write(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, text.as_bytes())
}

fn fmt_err(_: std::fmt::Error) -> Error {
    Error::corrupt("a VTK file", "cannot be formatted")
}

/// Each particle's average stress (SPEC §10 for one grain: σ = −(1/V) Σ_c (x_c − x_p) ⊗ F_c over
/// its ball-ball contacts and bonds, compression positive), by the caller's index.
pub fn particle_stresses(ps: &[ParticleState], contacts: &[crate::measure::PairContact]) -> Vec<glam::DMat3> {
    let mut s = vec![glam::DMat3::ZERO; ps.len()];
    for c in contacts {
        // F is the force on j; i feels -F
        for (k, f) in [(c.i, -c.force_on_j), (c.j, c.force_on_j)] {
            if let Some(p) = ps.get(k) {
                let d = c.point - p.pos;
                s[k] += glam::DMat3::from_cols(d * f.x, d * f.y, d * f.z);
            }
        }
    }
    for (k, p) in ps.iter().enumerate() {
        let v = 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        s[k] *= -1.0 / v;
    }
    s
}

/// The live particles as vertices with their point data (`stress`: each one's average stress,
/// from `particle_stresses`, or none).
pub fn particles_vtu(ps: &[ParticleState], stress: Option<&[glam::DMat3]>) -> Result<String> {
    let live: Vec<(usize, &ParticleState)> = ps.iter().enumerate().filter(|(_, p)| !p.removed).collect();
    let n = live.len();
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "<?xml version=\"1.0\"?>").map_err(fmt_err)?;
    writeln!(w, "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">").map_err(fmt_err)?;
    writeln!(w, "<UnstructuredGrid><Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">").map_err(fmt_err)?;
    writeln!(w, "<PointData Scalars=\"radius\" Vectors=\"velocity\">").map_err(fmt_err)?;
    let array = |w: &mut String, name: &str, ty: &str, comps: usize, vals: &mut dyn Iterator<Item = String>| -> Result<()> {
        writeln!(
            w,
            "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
        )
        .map_err(fmt_err)?;
        for v in vals {
            writeln!(w, "{v}").map_err(fmt_err)?;
        }
        writeln!(w, "</DataArray>").map_err(fmt_err)
    };
    array(w, "id", "Int32", 1, &mut live.iter().map(|(i, _)| i.to_string()))?;
    array(
        w,
        "radius",
        "Float64",
        1,
        &mut live.iter().map(|(_, p)| format!("{:.9e}", p.radius)),
    )?;
    array(
        w,
        "velocity",
        "Float64",
        3,
        &mut live.iter().map(|(_, p)| format!("{:.6e} {:.6e} {:.6e}", p.vel.x, p.vel.y, p.vel.z)),
    )?;
    array(
        w,
        "crushed",
        "Int32",
        1,
        &mut live.iter().map(|(_, p)| (p.crushed as i32).to_string()),
    )?;
    array(
        w,
        "stiffness_factor",
        "Float64",
        1,
        &mut live.iter().map(|(_, p)| format!("{:.6}", p.stiffness_factor)),
    )?;
    if let Some(st) = stress {
        let m = |i: usize| st.get(i).copied().unwrap_or(glam::DMat3::ZERO);
        array(
            w,
            "mean_stress",
            "Float64",
            1,
            &mut live.iter().map(|(i, _)| {
                let s = m(*i);
                format!("{:.6e}", (s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0)
            }),
        )?;
        array(
            w,
            "stress",
            "Float64",
            9,
            &mut live.iter().map(|(i, _)| {
                let a = m(*i).to_cols_array();
                a.iter().map(|v| format!("{v:.6e}")).collect::<Vec<_>>().join(" ")
            }),
        )?;
    }
    writeln!(w, "</PointData>\n<Points>").map_err(fmt_err)?;
    array(
        w,
        "position",
        "Float64",
        3,
        &mut live
            .iter()
            .map(|(_, p)| format!("{:.12e} {:.12e} {:.12e}", p.pos.x, p.pos.y, p.pos.z)),
    )?;
    writeln!(w, "</Points>\n<Cells>").map_err(fmt_err)?;
    array(w, "connectivity", "Int32", 1, &mut (0..n).map(|k| k.to_string()))?;
    array(w, "offsets", "Int32", 1, &mut (1..=n).map(|k| k.to_string()))?;
    // VTK_VERTEX = 1
    array(w, "types", "UInt8", 1, &mut (0..n).map(|_| "1".to_string()))?;
    writeln!(w, "</Cells>\n</Piece></UnstructuredGrid>\n</VTKFile>").map_err(fmt_err)?;
    Ok(s)
}

/// The broken bonds as two-point lines between their grains (where they are now), with their
/// mode (1 tension, 2 shear) and the step they broke at.
pub fn broken_bonds_vtp(ps: &[ParticleState], events: &[Event]) -> Result<String> {
    let bonds: Vec<&Event> = events.iter().filter(|e| e.kind != EventKind::Crush).collect();
    let ends = |e: &Event| {
        let p = |k: u32| ps.get(k as usize).map_or(e.pos, |p| p.pos);
        (p(e.particles.0), p(e.particles.1))
    };
    let n = bonds.len();
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "<?xml version=\"1.0\"?>").map_err(fmt_err)?;
    writeln!(w, "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">").map_err(fmt_err)?;
    writeln!(w, "<PolyData><Piece NumberOfPoints=\"{}\" NumberOfLines=\"{n}\">", 2 * n).map_err(fmt_err)?;
    writeln!(w, "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">").map_err(fmt_err)?;
    for e in &bonds {
        let (a, b) = ends(e);
        writeln!(w, "{:.12e} {:.12e} {:.12e} {:.12e} {:.12e} {:.12e}", a.x, a.y, a.z, b.x, b.y, b.z).map_err(fmt_err)?;
    }
    writeln!(w, "</DataArray></Points>\n<Lines>").map_err(fmt_err)?;
    writeln!(w, "<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">").map_err(fmt_err)?;
    for k in 0..n {
        writeln!(w, "{} {}", 2 * k, 2 * k + 1).map_err(fmt_err)?;
    }
    writeln!(w, "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">").map_err(fmt_err)?;
    for k in 1..=n {
        writeln!(w, "{}", 2 * k).map_err(fmt_err)?;
    }
    writeln!(w, "</DataArray>\n</Lines>\n<CellData Scalars=\"mode\">").map_err(fmt_err)?;
    writeln!(w, "<DataArray type=\"Int32\" Name=\"mode\" format=\"ascii\">").map_err(fmt_err)?;
    for e in &bonds {
        writeln!(w, "{}", if e.kind == EventKind::Tension { 1 } else { 2 }).map_err(fmt_err)?;
    }
    writeln!(w, "</DataArray>\n<DataArray type=\"Int32\" Name=\"step\" format=\"ascii\">").map_err(fmt_err)?;
    for e in &bonds {
        writeln!(w, "{}", e.step).map_err(fmt_err)?;
    }
    writeln!(w, "</DataArray>\n</CellData>\n</Piece></PolyData>\n</VTKFile>").map_err(fmt_err)?;
    Ok(s)
}

/// A time series of snapshots in a folder: each `write` adds particles_NNNNNN.vtu and
/// bonds_NNNNNN.vtp and rewrites series.pvd.
pub struct Series {
    dir: std::path::PathBuf,
    entries: Vec<(f64, String, String)>,
}

impl Series {
    pub fn new(dir: &Path) -> Result<Series> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(Series {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
        })
    }

    /// The series a resumed run continues: the entries of the folder's series.pvd up to `step`.
    pub fn resume(dir: &Path, step: u64) -> Result<Series> {
        let mut s = Series::new(dir)?;
        if let Ok(text) = std::fs::read_to_string(dir.join("series.pvd")) {
            let attr = |line: &str, name: &str| -> Option<String> {
                let k = line.find(&format!("{name}=\""))? + name.len() + 2;
                Some(line[k..].split('"').next()?.to_string())
            };
            let mut pending: Option<(f64, String)> = None;
            for line in text.lines().filter(|l| l.contains("<DataSet")) {
                let (Some(t), Some(f)) = (attr(line, "timestep").and_then(|t| t.parse().ok()), attr(line, "file")) else {
                    continue;
                };
                let at: u64 = f
                    .trim_end_matches(".vtu")
                    .trim_end_matches(".vtp")
                    .rsplit('_')
                    .next()
                    .and_then(|n| n.parse().ok())
                    .unwrap_or(u64::MAX);
                if at > step {
                    continue;
                }
                match pending.take() {
                    None => pending = Some((t, f)),
                    Some((t0, p)) => s.entries.push((t0, p, f)),
                }
            }
        }
        Ok(s)
    }

    pub fn write(&mut self, step: u64, time: f64, ps: &[ParticleState], stress: Option<&[glam::DMat3]>, events: &[Event]) -> Result<()> {
        let (p, b) = (format!("particles_{step:09}.vtu"), format!("bonds_{step:09}.vtp"));
        write(&self.dir.join(&p), &particles_vtu(ps, stress)?)?;
        write(&self.dir.join(&b), &broken_bonds_vtp(ps, events)?)?;
        self.entries.push((time, p, b));
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n");
        for (t, p, b) in &self.entries {
            let _ = writeln!(s, "<DataSet timestep=\"{t:.9e}\" part=\"0\" file=\"{p}\"/>");
            let _ = writeln!(s, "<DataSet timestep=\"{t:.9e}\" part=\"1\" file=\"{b}\"/>");
        }
        s.push_str("</Collection>\n</VTKFile>\n");
        write(&self.dir.join("series.pvd"), &s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn particle(x: f64, removed: bool) -> ParticleState {
        ParticleState {
            pos: DVec3::new(x, 0.0, 0.0),
            radius: 1e-3,
            vel: DVec3::ZERO,
            spin: DVec3::ZERO,
            mass: 1.0,
            inertia: 1.0,
            group: 0,
            crushed: x > 0.0,
            stiffness_factor: 1.0,
            removed,
        }
    }

    #[test]
    fn the_files_count_what_they_hold() {
        let ps = vec![particle(0.0, false), particle(1e-3, false), particle(2e-3, true)];
        let v = particles_vtu(&ps, None).unwrap();
        assert!(v.contains("NumberOfPoints=\"2\" NumberOfCells=\"2\""));
        assert!(v.contains("Name=\"crushed\""));
        let ev = vec![Event {
            step: 7,
            time: 0.0,
            kind: EventKind::Shear,
            id: 0,
            particles: (0, 1),
            pos: DVec3::ZERO,
            stress: 1.0,
            other: 0.0,
        }];
        let b = broken_bonds_vtp(&ps, &ev).unwrap();
        assert!(b.contains("NumberOfPoints=\"2\" NumberOfLines=\"1\""));
        assert!(b.contains("<DataArray type=\"Int32\" Name=\"mode\" format=\"ascii\">\n2\n"));
        let dir = tempfile::tempdir().unwrap();
        let mut s = Series::new(dir.path()).unwrap();
        s.write(10, 1e-6, &ps, None, &ev).unwrap();
        s.write(20, 2e-6, &ps, None, &ev).unwrap();
        // a pair pressed together by 1 N along x: both grains in compression
        let c = crate::measure::PairContact {
            i: 0,
            j: 1,
            point: DVec3::new(0.5e-3, 0.0, 0.0),
            force_on_j: DVec3::new(1.0, 0.0, 0.0),
        };
        let st = particle_stresses(&ps, &[c]);
        let v = 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
        assert!((st[0].x_axis.x - 0.5e-3 / v).abs() < 1e-6 * st[0].x_axis.x.abs());
        assert!((st[1].x_axis.x - 0.5e-3 / v).abs() < 1e-6 * st[1].x_axis.x.abs());
        assert!(particles_vtu(&ps, Some(&st))
            .unwrap()
            .contains("Name=\"stress\" NumberOfComponents=\"9\""));
        let pvd = std::fs::read_to_string(dir.path().join("series.pvd")).unwrap();
        assert_eq!(pvd.matches("<DataSet").count(), 4);
        assert!(dir.path().join("particles_000000020.vtu").exists());
    }
}
