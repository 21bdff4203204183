use glam::DVec3;
use spall::model::*;
use spall::Simulation;
fn main() {
    let r = 1e-3;
    let mut a = ParticleInit::new(DVec3::new(0.1 - 1.05e-3, 0.02, -0.03), r);
    a.vel = DVec3::new(0.05, 0.0, 0.0);
    let mut b = ParticleInit::new(DVec3::new(0.1 + 1.05e-3, 0.02, -0.03), r);
    b.vel = DVec3::new(-0.05, 0.0, 0.0);
    let cfg = SimConfig { material: Material { damping: 0.0, ..Default::default() }, time_step: TimeStep::Fixed(2e-9), steps_per_submit: 1, ..Default::default() };
    let mut sim = Simulation::new(spall::gpu::Gpu::new(None).unwrap(), &[a, b], &[], cfg).unwrap();
    for s in 0..5 {
        sim.step(1).unwrap();
        println!("{s} {:?}", sim.raw_particles().unwrap()[0]);
    }
}
