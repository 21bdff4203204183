//! Host servo control of walls (SPEC §8, thesis 3.50-3.52): every `interval` steps the host reads
//! the wall sums and sets each wall's speed along its outward normal to
//! u = G (σ_w - σ_target), G = relax · A / (K_wall · Δt · interval), clamped to ±max_speed.
//! Stresses are compression positive.

use crate::engine::WallState;
use crate::error::{Error, Result};
use crate::Simulation;
use glam::DVec3;

/// Servo settings common to all walls.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSettings {
    /// Relaxation factor of the gain (0.5 in the thesis).
    pub relax: f64,
    /// Largest wall speed [m/s].
    pub max_speed: f64,
    /// Steps between servo updates (one readback each).
    pub interval: u32,
}

impl ServoSettings {
    /// The first setting out of its range, with why; None when every one is in range.
    pub fn out_of_range(&self) -> Option<(&'static str, String)> {
        if !(self.relax > 0.0 && self.relax <= 1.0) {
            return Some(("relax", format!("{} must be in (0, 1]", self.relax)));
        }
        // the generation and the programmes run their walls at 0.05–1 m/s; 100 m/s is no
        // servo of a quasi-static test, and a speed near f64's limit overflows the walls' motion
        if !(self.max_speed > 0.0 && self.max_speed <= 100.0) {
            return Some(("max_speed", format!("{:e} m/s must be in (0, 100]", self.max_speed)));
        }
        if !(1..=1_000_000).contains(&self.interval) {
            return Some(("interval", format!("{} steps must be in [1, 1000000]", self.interval)));
        }
        None
    }

    pub fn validate(&self) -> Result<()> {
        match self.out_of_range() {
            Some((field, why)) => Err(Error::Usage(format!("servo settings: {field}: {why}"))),
            None => Ok(()),
        }
    }
}

impl Default for ServoSettings {
    fn default() -> Self {
        ServoSettings {
            relax: 0.5,
            max_speed: 0.5,
            interval: 50,
        }
    }
}

/// Runs `steps` steps with `update` called from the walls' last sums every `interval` steps
/// (one readback each); returns the walls after the last step.
fn run_updates(
    sim: &mut Simulation,
    steps: u64,
    interval: u32,
    update: impl Fn(&mut Simulation, &[WallState]) -> Result<()>,
) -> Result<Vec<WallState>> {
    let mut done = 0;
    let mut walls = sim.walls()?;
    while done < steps {
        update(sim, &walls)?;
        let k = (steps - done).min(interval as u64);
        sim.step(k)?;
        done += k;
        walls = sim.walls()?;
    }
    Ok(walls)
}

/// Six plane walls of a box, in the order of `model::box_walls` (x-, x+, y-, y+, z-, z+), each
/// opposite pair held at its own stress: σx, σy, σz can all differ.
#[derive(Clone, Debug)]
pub struct BoxServo {
    /// Index of the first of the six box walls in the simulation.
    pub first_wall: usize,
    /// Target stresses [Pa] along x, y, z.
    pub targets: [f64; 3],
    pub settings: ServoSettings,
}

/// The state of a box under servo control after an update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxReading {
    /// Stress on each of the six walls [Pa], compression positive.
    pub wall_stress: [f64; 6],
    /// Mean of each opposite pair [Pa].
    pub stress: [f64; 3],
    /// Box size along x, y, z [m].
    pub size: DVec3,
}

const NORMALS: [DVec3; 6] = [DVec3::NEG_X, DVec3::X, DVec3::NEG_Y, DVec3::Y, DVec3::NEG_Z, DVec3::Z];

impl BoxServo {
    pub fn new(first_wall: usize, targets: [f64; 3], settings: ServoSettings) -> Result<BoxServo> {
        settings.validate()?;
        if targets.iter().any(|t| !t.is_finite() || *t < 0.0) {
            return Err(Error::Usage(format!(
                "servo target stresses must be finite and >= 0 (got {targets:?})"
            )));
        }
        Ok(BoxServo {
            first_wall,
            targets,
            settings,
        })
    }

    /// Stresses and size from the walls' last sums.
    pub fn read(&self, walls: &[WallState]) -> Result<BoxReading> {
        let w = walls
            .get(self.first_wall..self.first_wall + 6)
            .ok_or_else(|| Error::Usage(format!("the box servo needs walls {}..{}", self.first_wall, self.first_wall + 6)))?;
        let size = DVec3::new(
            w[1].point.x - w[0].point.x,
            w[3].point.y - w[2].point.y,
            w[5].point.z - w[4].point.z,
        );
        let area = [size.y * size.z, size.x * size.z, size.x * size.y];
        let mut wall_stress = [0.0; 6];
        for k in 0..6 {
            // the particles push the wall outward: compression is the force along the outward normal
            wall_stress[k] = w[k].force.dot(NORMALS[k]) / area[k / 2];
        }
        let stress = [0, 1, 2].map(|a| 0.5 * (wall_stress[2 * a] + wall_stress[2 * a + 1]));
        Ok(BoxReading { wall_stress, stress, size })
    }

    /// Runs `steps` steps, updating the wall speeds every `interval` steps; returns the last reading.
    pub fn run(&self, sim: &mut Simulation, steps: u64) -> Result<BoxReading> {
        let walls = run_updates(sim, steps, self.settings.interval, |sim, w| self.update(sim, w))?;
        self.read(&walls)
    }

    /// One servo update from the walls' last sums (`sim.walls()`, read once by the caller).
    pub fn update(&self, sim: &mut Simulation, walls: &[WallState]) -> Result<()> {
        let r = self.read(walls)?;
        let dt = sim.next_dt();
        let area = [r.size.y * r.size.z, r.size.x * r.size.z, r.size.x * r.size.y];
        let s = &self.settings;
        for k in 0..6 {
            let w = &walls[self.first_wall + k];
            let err = r.wall_stress[k] - self.targets[k / 2];
            let speed = if w.stiffness > 0.0 {
                let gain = s.relax * area[k / 2] / (w.stiffness * dt * s.interval as f64);
                (gain * err).clamp(-s.max_speed, s.max_speed)
            } else {
                // no contact yet: approach at full speed
                -s.max_speed
            };
            sim.set_wall_velocity(self.first_wall + k, NORMALS[k] * speed)?;
        }
        Ok(())
    }
}

/// How the platens of a cylinder are driven.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxialControl {
    /// Servoed to this axial stress [Pa] (compression positive).
    Stress(f64),
    /// Approaching each other at this axial strain rate [1/s] (each at rate × height / 2).
    StrainRate(f64),
}

/// A cylinder wall held at a confining pressure and its two platens, driven at a strain rate or
/// servoed to their own stress (a triaxial cell).
#[derive(Clone, Debug)]
pub struct CylinderServo {
    pub cylinder: usize,
    /// The two plane walls capping the cylinder.
    pub platens: [usize; 2],
    /// Confining pressure [Pa].
    pub pressure: f64,
    pub axial: AxialControl,
    pub settings: ServoSettings,
}

/// A cylinder cell's state from the walls' last sums.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderReading {
    /// Radial stress on the cylinder wall [Pa], compression positive.
    pub radial_stress: f64,
    /// Stress on each platen and their mean [Pa].
    pub platen_stress: [f64; 2],
    pub axial_stress: f64,
    pub radius: f64,
    /// Distance between the platens [m].
    pub height: f64,
}

impl CylinderServo {
    pub fn new(cylinder: usize, platens: [usize; 2], pressure: f64, axial: AxialControl, settings: ServoSettings) -> Result<CylinderServo> {
        settings.validate()?;
        if !pressure.is_finite() || pressure < 0.0 {
            return Err(Error::Usage(format!("confining pressure must be finite and >= 0 (got {pressure})")));
        }
        if let AxialControl::Stress(s) = axial {
            if !s.is_finite() || s < 0.0 {
                return Err(Error::Usage(format!("axial target stress must be finite and >= 0 (got {s})")));
            }
        }
        Ok(CylinderServo {
            cylinder,
            platens,
            pressure,
            axial,
            settings,
        })
    }

    pub fn read(&self, walls: &[WallState]) -> Result<CylinderReading> {
        let get = |k: usize| {
            walls
                .get(k)
                .ok_or_else(|| Error::Usage(format!("the cylinder servo needs wall {k} ({} walls)", walls.len())))
        };
        let c = get(self.cylinder)?;
        let (a, b) = (get(self.platens[0])?, get(self.platens[1])?);
        if !c.is_cylinder || a.is_cylinder || b.is_cylinder {
            return Err(Error::Usage(format!(
                "the cylinder servo needs a cylinder (wall {}) and two planes (walls {:?})",
                self.cylinder, self.platens
            )));
        }
        let height = (b.point - a.point).dot(b.normal).abs();
        let radius = c.radius;
        let radial_stress = c.normal_force / (2.0 * std::f64::consts::PI * radius * height);
        let cap = std::f64::consts::PI * radius * radius;
        let platen_stress = [a.normal_force / cap, b.normal_force / cap];
        Ok(CylinderReading {
            radial_stress,
            platen_stress,
            axial_stress: 0.5 * (platen_stress[0] + platen_stress[1]),
            radius,
            height,
        })
    }

    /// One servo update from the walls' last sums.
    pub fn update(&self, sim: &mut Simulation, walls: &[WallState]) -> Result<()> {
        let r = self.read(walls)?;
        let dt = sim.next_dt();
        let s = &self.settings;
        let speed = |stiffness: f64, area: f64, err: f64| {
            if stiffness > 0.0 {
                (s.relax * area / (stiffness * dt * s.interval as f64) * err).clamp(-s.max_speed, s.max_speed)
            } else {
                -s.max_speed
            }
        };
        let c = &walls[self.cylinder];
        let side = 2.0 * std::f64::consts::PI * r.radius * r.height;
        sim.set_wall_radial_velocity(self.cylinder, speed(c.stiffness, side, r.radial_stress - self.pressure))?;
        let cap = std::f64::consts::PI * r.radius * r.radius;
        for (k, &w) in self.platens.iter().enumerate() {
            let n = walls[w].normal;
            let v = match self.axial {
                AxialControl::Stress(target) => speed(walls[w].stiffness, cap, r.platen_stress[k] - target),
                AxialControl::StrainRate(rate) => -rate * 0.5 * r.height,
            };
            sim.set_wall_velocity(w, n * v)?;
        }
        Ok(())
    }

    /// Runs `steps` steps, updating every `interval` steps; returns the last reading.
    pub fn run(&self, sim: &mut Simulation, steps: u64) -> Result<CylinderReading> {
        let walls = run_updates(sim, steps, self.settings.interval, |sim, w| self.update(sim, w))?;
        self.read(&walls)
    }
}

/// Either servo: what scenarios and specimen generation drive the walls with.
pub enum WallServo {
    Box(BoxServo),
    Cylinder(CylinderServo),
}

impl WallServo {
    /// The controlled stresses from the walls' last sums, in the order `run` returns them.
    pub fn read(&self, walls: &[WallState]) -> Result<[f64; 3]> {
        Ok(match self {
            WallServo::Box(s) => s.read(walls)?.stress,
            WallServo::Cylinder(s) => {
                let r = s.read(walls)?;
                [r.radial_stress, r.platen_stress[0], r.platen_stress[1]]
            }
        })
    }

    /// The same servo with other targets, in the order `run` returns the stresses: a box's σx,
    /// σy, σz; a cylinder's pressure and its platens' stress (their mean; a strain-rate drive
    /// stays as it is).
    pub fn with_targets(&self, t: [f64; 3]) -> Result<WallServo> {
        Ok(match self {
            WallServo::Box(s) => WallServo::Box(BoxServo::new(s.first_wall, t, s.settings)?),
            WallServo::Cylinder(s) => {
                let axial = match s.axial {
                    AxialControl::Stress(_) => AxialControl::Stress(0.5 * (t[1] + t[2])),
                    a => a,
                };
                WallServo::Cylinder(CylinderServo::new(s.cylinder, s.platens, t[0], axial, s.settings)?)
            }
        })
    }

    /// Runs `steps` steps under servo; returns the controlled stresses [Pa]: a box's σx, σy, σz,
    /// or a cylinder's radial stress and the stress on each platen.
    pub fn run(&self, sim: &mut Simulation, steps: u64) -> Result<[f64; 3]> {
        let walls = match self {
            WallServo::Box(s) => run_updates(sim, steps, s.settings.interval, |sim, w| s.update(sim, w))?,
            WallServo::Cylinder(s) => run_updates(sim, steps, s.settings.interval, |sim, w| s.update(sim, w))?,
        };
        self.read(&walls)
    }
}
