//! Time integrators (docs/physics.md §4): RK4 with frozen diffusion (default) and the symplectic
//! scheme of Monaghan (2005) with the density in the drift group.
//!
//! A step is split in two so the driver can use the evaluation at yⁿ (which every integrator
//! starts with) for the time step and for the powers reported at yⁿ:
//! - [`Integrator::begin`] evaluates the rates at yⁿ (and freezes 𝒟 for RK4);
//! - [`Integrator::complete`] finishes the step with the chosen Δt and returns the heat
//!   increments of the step, integrated with the integrator's own quadrature.

mod rk4;
mod symplectic;

use crate::comm::Scope;
use crate::energy::{Heat, Powers};
use crate::math::{Real, Vector};
use crate::neighbors::{GridError, NeighborList};
use crate::particles::Particles;
use crate::scheme::{Physics, Rec, StageOut, StageSummary, Workspace};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
/// The time integrator of a run (docs/physics.md §4).
pub enum IntegratorKind {
    /// Classical RK4 with the diffusive term frozen over the step (the paper's).
    Rk4,
    /// The symplectic scheme of Monaghan (2005), drift–kick–drift with the density in the drift.
    Symplectic,
}

/// The result of the evaluation at the start of a step.
#[derive(Clone, Copy, Debug, Default)]
pub struct Evaluation {
    /// The reductions of the evaluation's stage pass at yⁿ.
    pub summary: StageSummary,
    /// Pairs evaluated (all passes of the evaluation).
    pub pairs: u64,
}

impl Evaluation {
    /// The ledger's powers at yⁿ.
    pub fn powers(&self) -> Powers {
        self.summary.powers
    }
}

/// What a completed step reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    /// The heat increments of the step, by the integrator's quadrature (Q_x += −∫P_x dt,
    /// docs/physics.md §5).
    pub heat: Heat,
    /// Pairs evaluated in the passes of `complete`.
    pub pairs: u64,
    /// Neighbour lists rebuilt inside the step because the skin was exceeded.
    pub list_rebuilds: u32,
}

/// Neighbour-list context shared by the integrators.
pub struct Neighbors<'a, const D: usize> {
    /// The neighbour list the passes use (fluid particles only).
    pub list: &'a mut NeighborList<D>,
    /// The skin (m) added to the support 2h when the list is built: it is reused while the motion
    /// since its build stays within what the skin covers (docs/physics.md §4).
    pub skin: Real,
    /// The global sort keys of the local particles (a distributed run: the order of the
    /// candidates within a cell; None: the index order).
    pub keys: Option<&'a [u64]>,
}

impl<const D: usize> Neighbors<'_, D> {
    /// Make sure the list covers `pos` (rebuild it there if it does not: [`NeighborList::covers`]).
    /// In a distributed run the decision is global (every rank rebuilds if one must) and the
    /// list is built in the global cell frame of the owned positions.
    pub fn ensure(
        &mut self,
        phys: &Physics<D>,
        pos: &[Vector<D>],
        scope: Scope<'_>,
    ) -> Result<u32, GridError> {
        if self.list.covers_in(pos, scope) {
            return Ok(0);
        }
        // (one process: the frame of all positions, the cells in index order)
        let support = phys.kernel.support();
        let frame = crate::neighbors::Frame::global(pos, scope, support + self.skin)?;
        let level = crate::simd::Level::detect();
        self.list
            .rebuild_in(level, pos, support, self.skin, &frame, self.keys)?;
        Ok(1)
    }
}

/// The outputs of a pass with `later` passes after it in the step ([`Scope::targets`]): the
/// first ones of `v`; the others (halo particles whose rates no owned particle will need) are
/// set to `zero`, so that they coast through the step.
fn targets<'v, T: Copy>(v: &'v mut [T], scope: Scope<'_>, later: usize, zero: T) -> &'v mut [T] {
    let m = scope.targets(later, v.len());
    v[m..].fill(zero);
    &mut v[..m]
}

/// With a shallow halo ([`Scope::sync_each`]), give the halo entries of `v` their owners' values.
fn sync_vectors<const D: usize>(scope: Scope<'_>, v: &mut [Vector<D>]) {
    scope.sync_each(
        v,
        |x, w| (0..D).for_each(|k| w.f64(x[k])),
        |x, r| (0..D).for_each(|k| x[k] = r.f64()),
    );
}

/// [`sync_vectors`] for the state in packed records (position, velocity, ρ − ρ0, V; the
/// records' ½⟨∇ρ⟩^L is the one of the step's start, written from the synced gradient).
fn sync_records<const D: usize>(scope: Scope<'_>, recs: &mut [Rec<D>]) {
    scope.sync_each(
        recs,
        |m, w| {
            (0..D).for_each(|k| w.f64(m.x[k]));
            (0..D).for_each(|k| w.f64(m.u[k]));
            w.f64(m.dr);
            w.f64(m.v);
        },
        |h, r| {
            (0..D).for_each(|k| h.x[k] = r.f64());
            (0..D).for_each(|k| h.u[k] = r.f64());
            h.dr = r.f64();
            h.v = r.f64();
        },
    );
    scope.shift_copies(recs, |m, by| (0..D).for_each(|k| m.x[k] += by[k]));
}

/// Scratch arrays shared by both integrators (allocated once, reused every step).
#[derive(Clone, Debug, Default)]
struct Scratch<const D: usize> {
    ws: Workspace<D>,
    out: Vec<StageOut<D>>,
    grad: Vec<Vector<D>>,
    frozen: Vec<Real>,
    pos: Vec<Vector<D>>,
    vel: Vec<Vector<D>>,
    rho: Vec<Real>,
    acc_pos: Vec<Vector<D>>,
    acc_vel: Vec<Vector<D>>,
    acc_rho: Vec<Real>,
    first: Evaluation,
}

impl<const D: usize> Scratch<D> {
    /// Size the arrays `kind` uses for `n` particles (RK4 keeps its stage velocity and density
    /// only in the packed records, the symplectic scheme needs no weighted sums but `acc_vel`).
    fn resize(&mut self, n: usize, kind: IntegratorKind) {
        let rk4 = kind == IntegratorKind::Rk4;
        let size = |used: bool| if used { n } else { 0 };
        self.out.resize(n, StageOut::default());
        self.grad.resize(n, Vector::ZERO);
        self.frozen.resize(size(rk4), 0.0);
        self.pos.resize(n, Vector::ZERO);
        self.vel.resize(size(!rk4), Vector::ZERO);
        self.rho.resize(size(!rk4), 0.0);
        self.acc_pos.resize(size(rk4), Vector::ZERO);
        self.acc_vel.resize(n, Vector::ZERO);
        self.acc_rho.resize(size(rk4), 0.0);
    }
}

/// A time integrator with its scratch memory.
#[derive(Clone, Debug)]
pub struct Integrator<const D: usize> {
    kind: IntegratorKind,
    s: Scratch<D>,
}

impl<const D: usize> Integrator<D> {
    /// An integrator of kind `kind` with empty scratch memory (sized to the particles by each
    /// step).
    pub fn new(kind: IntegratorKind) -> Self {
        Self {
            kind,
            s: Scratch::default(),
        }
    }

    /// Its kind.
    pub fn kind(&self) -> IntegratorKind {
        self.kind
    }

    /// Evaluate the rates at yⁿ, the state at time `t` (the list must cover `p.pos`). For RK4
    /// this also freezes 𝒟ⁿ.
    pub fn begin(
        &mut self,
        phys: &Physics<D>,
        list: &NeighborList<D>,
        p: &Particles<D>,
        scope: Scope<'_>,
        t: Real,
    ) -> Evaluation {
        self.s.resize(p.len(), self.kind);
        self.s.ws.time = t;
        let st = p.state();
        let mut pairs = 0;
        let s = &mut self.s;
        if phys.has_diffusion() {
            // the gradient pass packs yⁿ; the stage pass adds ⟨∇ρ⟩^L to the same records
            // (δ-SPH: at most 4 passes follow the gradient pass in a step, 3 the first stage)
            let grad = targets(&mut s.grad, scope, 4, Vector::ZERO);
            pairs += phys.renormalized_gradient_in(&mut s.ws, list, st, grad);
            sync_vectors(scope, &mut s.grad);
            let diffusion = crate::scheme::Diffusion::Compute(&s.grad);
            let out = targets(&mut s.out, scope, 3, StageOut::default());
            pairs += phys.stage_packed(&mut s.ws, list, st.mass, diffusion, out);
        } else {
            let diffusion = crate::scheme::Diffusion::Off;
            let out = targets(&mut s.out, scope, 3, StageOut::default());
            pairs += phys.stage_in(&mut s.ws, list, st, diffusion, out);
        }
        let summary = phys.summarize_in(st, &self.s.out, scope);
        let ev = Evaluation { summary, pairs };
        self.s.first = ev;
        ev
    }

    /// ⟨∇ρ⟩^L of the last evaluation at yⁿ ([`Integrator::begin`], synced to the halo and the
    /// periodic copies; stale without the diffusive term).
    pub fn gradients(&self) -> &[Vector<D>] {
        &self.s.grad
    }

    /// Per-particle outputs of the last evaluation at yⁿ ([`Integrator::begin`]).
    pub fn stage_outputs(&self) -> &[StageOut<D>] {
        &self.s.out
    }

    /// Advance `p`, the state at time `t`, by `dt` after [`Integrator::begin`] was called on
    /// the same state (the passes evaluate moving walls at their stages' times).
    pub fn complete(
        &mut self,
        phys: &Physics<D>,
        nb: &mut Neighbors<'_, D>,
        p: &mut Particles<D>,
        (t, dt): (Real, Real),
        scope: Scope<'_>,
    ) -> Result<StepReport, GridError> {
        match self.kind {
            IntegratorKind::Rk4 => rk4::complete(&mut self.s, phys, nb, p, (t, dt), scope),
            IntegratorKind::Symplectic => {
                symplectic::complete(&mut self.s, phys, nb, p, (t, dt), scope)
            }
        }
    }

    /// Heap bytes of the scratch arrays.
    pub fn heap_bytes(&self) -> usize {
        let s = &self.s;
        let v = std::mem::size_of::<Vector<D>>();
        s.out.capacity() * std::mem::size_of::<StageOut<D>>()
            + (s.grad.capacity() + s.pos.capacity() + s.vel.capacity()) * v
            + (s.acc_pos.capacity() + s.acc_vel.capacity()) * v
            + (s.frozen.capacity() + s.rho.capacity() + s.acc_rho.capacity()) * 8
            + s.ws.heap_bytes()
    }
}
