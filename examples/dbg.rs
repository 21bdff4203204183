use glam::DVec3;
use spall::model::*;
use spall::Simulation;
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(2);
    let steps: u64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(5000);
    let t = std::time::Instant::now();
    let (ps, side) = spall::pack::dense_cube(n, 0.4e-3, 1.3e-3, 0.5, 1);
    eprintln!("packing {:.2} s", t.elapsed().as_secs_f64());
    let walls = box_walls(DVec3::ZERO, DVec3::splat(side), 1e7);
    let cfg = SimConfig {
        time_step: TimeStep::Fixed(1e-8),
        steps_per_submit: 200,
        ..Default::default()
    };
    let mut sim = Simulation::new(spall::gpu::Gpu::new(None).unwrap(), &ps, &walls, cfg).unwrap();
    sim.step(10).unwrap();
    let t = std::time::Instant::now();
    sim.step(steps).unwrap();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "n {n} steps {steps}: {:.3} ms/step, {:.3e} particle-updates/s, rebuilds {} entries {}",
        dt / steps as f64 * 1e3,
        n as f64 * steps as f64 / dt,
        sim.ctrl().unwrap().rebuilds,
        sim.ctrl().unwrap().nbr_total
    );
}
