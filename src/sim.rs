//! The time loop of one run: neighbour list, integrator, time step, energy ledger and the
//! divergence checks. Output is the caller's business (see [`crate::io`]).

use crate::energy::{self, EnergyLedger};
use crate::integrate::{Evaluation, Integrator, IntegratorKind, Neighbors};
use crate::math::{Real, Vector};
use crate::neighbors::{CellGrid, GridError, NeighborList};
use crate::particles::Particles;
use crate::scheme::{Physics, StageOut};
use crate::timestep::TimeStep;
use rayon::prelude::*;

/// Steps between re-sorts of the particles by cell (and fresh neighbour lists).
pub const RESORT_EVERY: u64 = 16;

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// The state became unphysical: NaN/Inf, a density ratio outside (0.5, 2) or a particle
    /// outside the domain bound.
    Diverged {
        step: u64,
        t: Real,
        index: usize,
        id: u32,
        reason: String,
    },
    /// The time step became zero, negative or non-finite.
    BadTimeStep { step: u64, t: Real, dt: Real },
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Diverged {
                step,
                t,
                index,
                id,
                reason,
            } => write!(
                f,
                "run diverged at step {step}, t = {t:.6e}: particle id {id} (index {index}) {reason}"
            ),
            SimError::BadTimeStep { step, t, dt } => write!(
                f,
                "run diverged at step {step}, t = {t:.6e}: the time step collapsed to {dt:e} \
                 (non-positive, non-finite, or below 1e-6 of the first step)"
            ),
        }
    }
}

impl std::error::Error for SimError {}

/// Running counters for the performance figures.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunStats {
    pub steps: u64,
    pub particle_steps: u64,
    pub pair_interactions: u64,
    pub list_builds: u64,
    pub mid_step_rebuilds: u64,
    /// Fluid particles found behind a wall after a step and reflected back (docs/physics.md
    /// §9: the safety net; 0 in the tank and the standing wave, not in the dam breaks).
    pub wall_reflections: u64,
}

pub struct Simulation<const D: usize> {
    pub phys: Physics<D>,
    pub particles: Particles<D>,
    pub ledger: EnergyLedger,
    pub t: Real,
    pub step: u64,
    /// Δt of the last completed step (0 before the first).
    pub last_dt: Real,
    /// Δt of the first step (the reference for the collapse check).
    first_dt: Option<Real>,
    pub stats: RunStats,
    timestep: TimeStep,
    skin: Real,
    domain: Option<(Vector<D>, Vector<D>)>,
    list: NeighborList<D>,
    integrator: Integrator<D>,
    /// The evaluation at the current state, if already done.
    pending: Option<Evaluation>,
    /// Re-sort and rebuild the neighbour list at the next evaluation even if it still covers.
    force_rebuild: bool,
}

impl<const D: usize> Simulation<D> {
    pub fn new(
        phys: Physics<D>,
        particles: Particles<D>,
        integrator: IntegratorKind,
        timestep: TimeStep,
        skin_over_h: Real,
        domain: Option<(Vector<D>, Vector<D>)>,
    ) -> Result<Self, SimError> {
        let skin = skin_over_h * phys.h();
        let mut sim = Self {
            ledger: EnergyLedger::default(),
            t: 0.0,
            step: 0,
            last_dt: 0.0,
            first_dt: None,
            stats: RunStats::default(),
            timestep,
            skin,
            domain,
            list: NeighborList::default(),
            integrator: Integrator::new(integrator),
            pending: None,
            force_rebuild: true,
            phys,
            particles,
        };
        sim.check_state()?;
        sim.ledger.energies = energy::measure(&sim.phys, &sim.particles);
        Ok(sim)
    }

    fn grid_error(&self, e: GridError) -> SimError {
        let index = match e {
            GridError::NonFinite { index } => index,
            GridError::TooManyCells { .. } => 0,
        };
        SimError::Diverged {
            step: self.step,
            t: self.t,
            index,
            id: self.particles.id.get(index).copied().unwrap_or(0),
            reason: e.to_string(),
        }
    }

    /// Evaluate the rates at the current state (sorting the particles by cell and rebuilding
    /// the neighbour list first). Idempotent until the next step.
    pub fn evaluate(&mut self) -> Result<Evaluation, SimError> {
        if let Some(ev) = self.pending {
            return Ok(ev);
        }
        // the list of an earlier step serves while no two particles have moved more than the skin
        // relative to each other since it was built (a stage that exceeds it rebuilds the list
        // inside the step, without re-sorting); every RESORT_EVERY steps the particles are
        // re-sorted by cell for locality
        if self.force_rebuild
            || self.step.is_multiple_of(RESORT_EVERY)
            || !self.list.covers(&self.particles.pos)
        {
            let support = self.phys.kernel.support();
            {
                // (dropped before the list is built: its memory is not held at the peak)
                let grid = CellGrid::new(&self.particles.pos, support + self.skin)
                    .map_err(|e| self.grid_error(e))?;
                self.particles.permute(grid.order());
            }
            self.list
                .rebuild(&self.particles.pos, support, self.skin)
                .map_err(|e| self.grid_error(e))?;
            self.stats.list_builds += 1;
            self.force_rebuild = false;
        }
        let ev = self
            .integrator
            .begin(&self.phys, &self.list, &self.particles);
        self.stats.pair_interactions += ev.pairs;
        self.ledger.powers = ev.powers();
        self.pending = Some(ev);
        Ok(ev)
    }

    /// Per-particle outputs of the evaluation at the current state (call [`Self::evaluate`]
    /// first).
    pub fn stage_outputs(&self) -> &[StageOut<D>] {
        self.integrator.stage_outputs()
    }

    /// Δt the next step would take (from the evaluation at the current state).
    pub fn next_dt(&mut self) -> Result<Real, SimError> {
        let ev = self.evaluate()?;
        Ok(self.timestep.next(&self.phys, &ev.summary))
    }

    /// One time step, never past `t_end` (the last step is shortened to land on it).
    pub fn step(&mut self, t_end: Option<Real>) -> Result<Real, SimError> {
        let mut dt = self.next_dt()?;
        if let Some(te) = t_end {
            let rest = te - self.t;
            if dt >= rest * (1.0 - 1e-9) {
                dt = rest;
            }
        }
        // a time step that collapsed by 6 orders of magnitude is a stalled run, not a slow one
        let first = *self.first_dt.get_or_insert(dt);
        let landing = t_end.is_some_and(|te| dt == te - self.t);
        if !(dt.is_finite() && dt > 0.0) || (!landing && dt < 1e-6 * first) {
            return Err(SimError::BadTimeStep {
                step: self.step,
                t: self.t,
                dt,
            });
        }
        let mut nb = Neighbors {
            list: &mut self.list,
            skin: self.skin,
        };
        let report = self
            .integrator
            .complete(&self.phys, &mut nb, &mut self.particles, dt)
            .map_err(|e| SimError::Diverged {
                step: self.step,
                t: self.t,
                index: 0,
                id: 0,
                reason: e.to_string(),
            })?;
        self.pending = None;
        self.ledger.advance(report.heat);
        self.t += dt;
        self.step += 1;
        self.last_dt = dt;
        self.stats.steps += 1;
        self.stats.particle_steps += self.particles.len() as u64;
        self.stats.pair_interactions += report.pairs;
        self.stats.mid_step_rebuilds += report.list_rebuilds as u64;
        self.stats.wall_reflections += self.phys.walls.reflect_behind(&mut self.particles);
        self.check_state()?;
        self.ledger.energies = energy::measure(&self.phys, &self.particles);
        Ok(dt)
    }

    /// Run until `t_end` (or a divergence).
    pub fn run_to(&mut self, t_end: Real) -> Result<(), SimError> {
        while self.t < t_end {
            self.step(Some(t_end))?;
        }
        Ok(())
    }

    /// The first particle (by index) in an unphysical state, if any.
    pub fn check_state(&self) -> Result<(), SimError> {
        let p = &self.particles;
        let rho0 = self.phys.rho0;
        let domain = self.domain;
        let bad = (0..p.len()).into_par_iter().find_map_first(|i| {
            if !p.pos[i].is_finite() || !p.vel[i].is_finite() || !p.rho[i].is_finite() {
                return Some((
                    i,
                    format!(
                        "has a non-finite state (position {:?}, velocity {:?}, density {})",
                        p.pos[i].0, p.vel[i].0, p.rho[i]
                    ),
                ));
            }
            let ratio = p.rho[i] / rho0;
            if !(ratio > 0.5 && ratio < 2.0) {
                return Some((
                    i,
                    format!("has density ratio ρ/ρ0 = {ratio:.4} outside (0.5, 2)"),
                ));
            }
            if let Some((lo, hi)) = domain {
                for k in 0..D {
                    if p.pos[i][k] < lo[k] || p.pos[i][k] > hi[k] {
                        return Some((
                            i,
                            format!(
                                "left the domain bound [{:?}, {:?}] at position {:?}",
                                lo.0, hi.0, p.pos[i].0
                            ),
                        ));
                    }
                }
            }
            None
        });
        match bad {
            None => Ok(()),
            Some((index, reason)) => Err(SimError::Diverged {
                step: self.step,
                t: self.t,
                index,
                id: p.id[index],
                reason,
            }),
        }
    }

    /// The positions the current neighbour list was built from (particle order; empty before
    /// the first evaluation), for a checkpoint.
    pub fn list_positions(&self) -> Vec<Vector<D>> {
        self.list.build_positions()
    }

    /// Replace the state by a saved one (a checkpoint): particles, time, step, heats, counters,
    /// and, if given, the positions the run's neighbour list was built from (the same list is
    /// then rebuilt from them, so the run continues bit for bit from any state).
    #[allow(clippy::too_many_arguments)]
    pub fn restore(
        &mut self,
        particles: Particles<D>,
        t: Real,
        step: u64,
        last_dt: Real,
        heats: [Real; 4],
        stats: RunStats,
        list_positions: Option<&[Vector<D>]>,
    ) -> Result<(), SimError> {
        self.particles = particles;
        self.t = t;
        self.step = step;
        self.last_dt = last_dt;
        self.stats = stats;
        self.ledger.q_delta = heats[0];
        self.ledger.q_nu = heats[1];
        self.ledger.q_s = heats[2];
        self.ledger.q_s_hat = heats[3];
        self.pending = None;
        self.force_rebuild = true;
        if let Some(x) = list_positions.filter(|x| x.len() == self.particles.len()) {
            let support = self.phys.kernel.support();
            self.list
                .rebuild(x, support, self.skin)
                .map_err(|e| self.grid_error(e))?;
            self.force_rebuild = false;
        }
        self.check_state()?;
        self.ledger.energies = energy::measure(&self.phys, &self.particles);
        Ok(())
    }

    /// Heap bytes held by the solver state (particles, neighbour list, integrator scratch).
    pub fn heap_bytes(&self) -> usize {
        let p = &self.particles;
        let v = std::mem::size_of::<Vector<D>>();
        (p.pos.capacity() + p.vel.capacity()) * v
            + (p.rho.capacity() + p.mass.capacity()) * 8
            + p.id.capacity() * 4
            + self.list.heap_bytes()
            + self.integrator.heap_bytes()
    }

    /// The number of stored neighbour pairs of the current list.
    pub fn list_pairs(&self) -> usize {
        self.list.pairs()
    }
}
