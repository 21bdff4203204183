//! history.csv: each column group declares its names and how its values are read in one place
//! (`History::column`), so the header and the rows cannot disagree.

use crate::engine::{ParticleForce, ParticleState};
use crate::error::{Error, Result};
use crate::measure::{Grain, PairContact};
use crate::Simulation;
use std::cell::OnceCell;

/// What a row's values are read from: the simulation after `step` steps, its particles and
/// forces read back once per row, the servo's reading, and the host's contact forces when some
/// column needs them.
pub struct Row<'s> {
    pub sim: &'s Simulation,
    pub step: u64,
    pub particles: Vec<ParticleState>,
    pub forces: Vec<ParticleForce>,
    pub servo: Option<[f64; 3]>,
    contacts: OnceCell<(Vec<Grain>, Vec<PairContact>)>,
}

impl<'s> Row<'s> {
    pub fn read(sim: &'s Simulation, step: u64, servo: Option<[f64; 3]>) -> Result<Row<'s>> {
        Ok(Row {
            sim,
            step,
            particles: sim.particles()?,
            forces: sim.forces()?,
            servo,
            contacts: OnceCell::new(),
        })
    }

    /// The grains and the host's ball-ball contact forces (read back on first use).
    pub fn contacts(&self) -> Result<&(Vec<Grain>, Vec<PairContact>)> {
        if let Some(c) = self.contacts.get() {
            return Ok(c);
        }
        let c = (crate::measure::grains(self.sim)?, crate::measure::pair_contacts(self.sim)?);
        Ok(self.contacts.get_or_init(|| c))
    }
}

type Values<'a> = Box<dyn Fn(&Row) -> Result<Vec<String>> + 'a>;

/// The columns of a history, in order.
#[derive(Default)]
pub struct History<'a> {
    groups: Vec<(Vec<String>, Values<'a>)>,
}

impl<'a> History<'a> {
    /// Adds columns `names`, whose values `values` gives for a row, one per name.
    pub fn column<S: Into<String>>(&mut self, names: impl IntoIterator<Item = S>, values: impl Fn(&Row) -> Result<Vec<String>> + 'a) {
        self.groups.push((names.into_iter().map(Into::into).collect(), Box::new(values)));
    }

    /// Adds columns `prefix_<suffix>` for each suffix.
    pub fn prefixed(&mut self, prefix: &str, suffixes: &[&str], values: impl Fn(&Row) -> Result<Vec<String>> + 'a) {
        self.column(suffixes.iter().map(|s| format!("{prefix}_{s}")), values);
    }

    /// The header line.
    pub fn header(&self) -> String {
        self.groups
            .iter()
            .flat_map(|(n, _)| n.iter().cloned())
            .collect::<Vec<_>>()
            .join(",")
    }

    /// One row.
    pub fn row(&self, r: &Row) -> Result<String> {
        let mut out = Vec::new();
        for (names, values) in &self.groups {
            let v = values(r)?;
            if v.len() != names.len() {
                return Err(Error::Usage(format!(
                    "history columns {names:?} got {} values, not {}",
                    v.len(),
                    names.len()
                )));
            }
            out.extend(v);
        }
        Ok(out.join(","))
    }
}
