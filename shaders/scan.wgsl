// Exclusive prefix sum of LEN u32 counts in place, total written at index LEN.
// Instantiated twice by the host (src/shaders.rs): for the cell counts (cell_start) and for the
// neighbour counts (nbr_start). {{NAME}}, {{LOAD}}, {{STORE}}, {{LEN}} are substituted.

var<workgroup> scan_sh: array<u32, 64>;

fn {{NAME}}_load(i: u32) -> u32 { return {{LOAD}}; }
fn {{NAME}}_store(i: u32, v: u32) { {{STORE}}; }

// Inclusive Hillis-Steele scan of scan_sh over the workgroup; returns this thread's inclusive sum.
fn {{NAME}}_wg_scan(t: u32, v: u32) -> u32 {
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

@compute @workgroup_size(64)
fn {{NAME}}_block_sums(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let len = {{LEN}};
    let base = wid.x * SCAN_BLOCK + t * SCAN_PER_THREAD;
    var s = 0u;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        if (i < len) { s += {{NAME}}_load(i); }
    }
    let inc = {{NAME}}_wg_scan(t, s);
    if (t == SCAN_WG - 1u) { scan_blocks[wid.x] = inc; }
}

@compute @workgroup_size(64)
fn {{NAME}}_block_offsets(@builtin(local_invocation_index) t: u32) {
    let len = {{LEN}};
    let nb = (len + SCAN_BLOCK - 1u) / SCAN_BLOCK;
    let per = (nb + SCAN_WG - 1u) / SCAN_WG;
    var s = 0u;
    for (var k = 0u; k < per; k++) {
        let b = t * per + k;
        if (b < nb) { s += scan_blocks[b]; }
    }
    let inc = {{NAME}}_wg_scan(t, s);
    var run = inc - s;
    for (var k = 0u; k < per; k++) {
        let b = t * per + k;
        if (b < nb) {
            let v = scan_blocks[b];
            scan_blocks[b] = run;
            run += v;
        }
    }
    if (t == SCAN_WG - 1u) { {{NAME}}_store(len, inc); }
}

@compute @workgroup_size(64)
fn {{NAME}}_apply(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let len = {{LEN}};
    let base = wid.x * SCAN_BLOCK + t * SCAN_PER_THREAD;
    var vals: array<u32, 16>;
    var s = 0u;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        var v = 0u;
        if (i < len) { v = {{NAME}}_load(i); }
        vals[k] = v;
        s += v;
    }
    let inc = {{NAME}}_wg_scan(t, s);
    var run = scan_blocks[wid.x] + inc - s;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let i = base + k;
        if (i < len) { {{NAME}}_store(i, run); }
        run += vals[k];
    }
}
