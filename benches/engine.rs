//! `cargo bench`: the engine's throughput benchmark (the same workload as `spall bench`) at the
//! particle counts in SPALL_BENCH_N (comma-separated, default 20000), SPALL_BENCH_STEPS steps.

fn main() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("spall-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    let ns = std::env::var("SPALL_BENCH_N").unwrap_or_else(|_| "20000".into());
    let steps: u64 = std::env::var("SPALL_BENCH_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(300);
    for n in ns.split(',').filter_map(|s| s.trim().parse::<usize>().ok()) {
        let opt = spall::bench::BenchOptions {
            particles: n,
            steps,
            ..Default::default()
        };
        match spall::bench::run(&opt) {
            Ok(r) => println!(
                "bench N={:>8} steps={} contacts={} {:.3e} particle-updates/s ({:.0} B/particle) on {}",
                r.particles, r.steps, r.contacts_end, r.particle_updates_per_s, r.gpu_bytes_per_particle, r.adapter
            ),
            Err(e) => {
                eprintln!("bench N={n}: {e}");
                std::process::exit(1);
            }
        }
    }
}
