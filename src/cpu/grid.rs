//! Twin of grid.wgsl and nbr.wgsl: binning and neighbour lists, with the GPU's f32 decisions.

use super::{CpuParticle, CpuWall, Lists};
use crate::engine::layout::*;

/// f32 position the GPU bins with (approx_pos of the fixed-point position).
pub fn hi(p: &CpuParticle) -> [f32; 3] {
    let (h, l) = to_fixed3(p.pos);
    approx_pos(h, l)
}

/// Cell coordinates of a position (cell_index_of).
pub fn cell_coords(p: [f32; 3], params: &GpuParams) -> [u32; 3] {
    let mut c = [0u32; 3];
    for k in 0..3 {
        let dims = params.grid_dims[k] as f32;
        let v = ((p[k] - params.grid_origin[k]) / params.cell_size).floor();
        c[k] = v.clamp(0.0, dims - 1.0) as u32;
    }
    c
}

pub fn cell_index(p: [f32; 3], params: &GpuParams) -> u32 {
    let c = cell_coords(p, params);
    (c[2] * params.grid_dims[1] + c[1]) * params.grid_dims[0] + c[0]
}

/// Counting sort of particles by cell; within a cell by index (the GPU's order there is free).
pub fn bin(ps: &[CpuParticle], params: &GpuParams) -> (Vec<u32>, Vec<u32>) {
    let nc = params.n_cells as usize;
    let mut start = vec![0u32; nc + 1];
    let cells: Vec<u32> = ps
        .iter()
        .map(|p| {
            if p.flags & FLAG_REMOVED != 0 {
                u32::MAX
            } else {
                cell_index(hi(p), params)
            }
        })
        .collect();
    for &c in &cells {
        if c != u32::MAX {
            start[c as usize] += 1;
        }
    }
    let mut run = 0;
    for s in start.iter_mut() {
        let v = *s;
        *s = run;
        run += v;
    }
    let mut cursor = vec![0u32; nc];
    let mut sorted = vec![0u32; run as usize];
    for (i, &c) in cells.iter().enumerate() {
        if c != u32::MAX {
            sorted[(start[c as usize] + cursor[c as usize]) as usize] = i as u32;
            cursor[c as usize] += 1;
        }
    }
    (start, sorted)
}

fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// wall_gap_approx in f32.
fn wall_gap_approx(w: &CpuWall, x: [f32; 3], r: f32) -> f32 {
    let (h, l) = to_fixed3(w.point);
    let p = approx_pos(h, l);
    let n = [w.n.x as f32, w.n.y as f32, w.n.z as f32];
    if w.kind == WALL_PLANE {
        return dot3([p[0] - x[0], p[1] - x[1], p[2] - x[2]], n) - r;
    }
    let q = [x[0] - p[0], x[1] - p[1], x[2] - p[2]];
    let qn = dot3(q, n);
    let radial = [q[0] - qn * n[0], q[1] - qn * n[1], q[2] - qn * n[2]];
    w.radius as f32 - dot3(radial, radial).sqrt() - r
}

/// Candidates of particle i, sorted by id, walls last (enumerate + insertion sort).
pub fn candidates(i: usize, ps: &[CpuParticle], ws: &[CpuWall], params: &GpuParams, start: &[u32], sorted: &[u32]) -> Vec<u32> {
    let p = &ps[i];
    let ph = hi(p);
    let c = cell_coords(ph, params);
    let dims = params.grid_dims;
    let mut out = Vec::new();
    for z in c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1) {
        for y in c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1) {
            for x in c[0].saturating_sub(1)..=(c[0] + 1).min(dims[0] - 1) {
                let cell = ((z * dims[1] + y) * dims[0] + x) as usize;
                for &j in &sorted[start[cell] as usize..start[cell + 1] as usize] {
                    if j as usize == i {
                        continue;
                    }
                    let q = &ps[j as usize];
                    let qh = hi(q);
                    let d = [qh[0] - ph[0], qh[1] - ph[1], qh[2] - ph[2]];
                    let cut = p.radius as f32 + q.radius as f32 + params.skin;
                    if dot3(d, d) < cut * cut {
                        out.push(j);
                    }
                }
            }
        }
    }
    out.sort_unstable();
    for (w, wall) in ws.iter().enumerate() {
        if wall_gap_approx(wall, ph, p.radius as f32) < params.skin {
            out.push(WALL_BIT | w as u32);
        }
    }
    out
}

/// New lists with history carried over from `old` by pair key (nbr_fill).
pub fn build_lists(ps: &[CpuParticle], ws: &[CpuWall], params: &GpuParams, old: &Lists) -> Lists {
    let (start, sorted) = bin(ps, params);
    let mut lists = Lists {
        start: Vec::with_capacity(ps.len() + 1),
        ..Default::default()
    };
    for i in 0..ps.len() {
        lists.start.push(lists.id.len() as u32);
        if ps[i].flags & FLAG_REMOVED != 0 {
            continue;
        }
        let cand = candidates(i, ps, ws, params, &start, &sorted);
        let (os, oe) = if old.start.len() > i + 1 {
            (old.start[i] as usize, old.start[i + 1] as usize)
        } else {
            (0, 0)
        };
        let mut o = os;
        for id in cand {
            while o < oe && old.id[o] < id {
                o += 1;
            }
            let h = if o < oe && old.id[o] == id {
                old.shear[o]
            } else {
                glam::DVec3::ZERO
            };
            lists.id.push(id);
            lists.shear.push(h);
        }
    }
    lists.start.push(lists.id.len() as u32);
    lists
}
