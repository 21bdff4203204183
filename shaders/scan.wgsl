// Exclusive prefix sum of `scan_len()` u32 counts in place, total written at index scan_len().
// One module, two pipelines (src/engine/kernels.rs): the override SCAN_CELLS picks the array,
// the cell counts (cell_start) or the neighbour counts (nbr_start).

override SCAN_CELLS: bool = false;

var<workgroup> scan_sh: array<u32, SCAN_WG>;

fn scan_len() -> u32 {
    if (SCAN_CELLS) { return params.n_cells; }
    return params.n_particles;
}

fn scan_load(i: u32) -> u32 {
    if (SCAN_CELLS) { return atomicLoad(&cell_start[i]); }
    return nbr_start[i];
}

fn scan_store(i: u32, v: u32) {
    if (SCAN_CELLS) { atomicStore(&cell_start[i], v); } else { nbr_start[i] = v; }
}

// Inclusive Hillis-Steele scan of scan_sh over the workgroup; returns this thread's inclusive sum.
fn wg_scan(t: u32, v: u32) -> u32 {
    scan_sh[t] = v;
    workgroupBarrier();
    for (var off = 1u; off < SCAN_WG; off = off * 2u) {
        var add = 0u;
        if (t >= off) { add = scan_sh[t - off]; }
        workgroupBarrier();
        scan_sh[t] = scan_sh[t] + add;
        workgroupBarrier();
    }
    return scan_sh[t];
}

@compute @workgroup_size(SCAN_WG)
fn scan_block_sums(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let len = scan_len();
    let base = wid.x * SCAN_BLOCK + t * SCAN_PER_THREAD;
    var s = 0u;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        if (i < len) { s += scan_load(i); }
    }
    let inc = wg_scan(t, s);
    if (t == SCAN_WG - 1u) { scan_blocks[wid.x] = inc; }
}

@compute @workgroup_size(SCAN_WG)
fn scan_block_offsets(@builtin(local_invocation_index) t: u32) {
    let len = scan_len();
    let nb = (len + SCAN_BLOCK - 1u) / SCAN_BLOCK;
    let per = (nb + SCAN_WG - 1u) / SCAN_WG;
    var s = 0u;
    for (var k = 0u; k < per; k++) {
        let b = t * per + k;
        if (b < nb) { s += scan_blocks[b]; }
    }
    let inc = wg_scan(t, s);
    var run = inc - s;
    for (var k = 0u; k < per; k++) {
        let b = t * per + k;
        if (b < nb) {
            let v = scan_blocks[b];
            scan_blocks[b] = run;
            run += v;
        }
    }
    if (t == SCAN_WG - 1u) { scan_store(len, inc); }
}

@compute @workgroup_size(SCAN_WG)
fn scan_apply(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let len = scan_len();
    let base = wid.x * SCAN_BLOCK + t * SCAN_PER_THREAD;
    var vals: array<u32, SCAN_PER_THREAD>;
    var s = 0u;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        var v = 0u;
        if (i < len) { v = scan_load(i); }
        vals[k] = v;
        s += v;
    }
    let inc = wg_scan(t, s);
    var run = scan_blocks[wid.x] + inc - s;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        if (i < len) { scan_store(i, run); }
        run += vals[k];
    }
}
