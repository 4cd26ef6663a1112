//! The [`Workspace`] of the passes: the packed records of the particles ([`Rec`], one cache
//! line per particle in 2D; the RK4 integrator writes its stage states into them directly) and
//! the tails (the neighbours that are not integrated), kept from pass to pass.

use super::State;
use super::passes::{Consts, standard_pi_rho2};
use crate::boundary::Tail;
use crate::math::{Real, Vector};
pub use crate::record::Rec;
use crate::simd::Level;
use rayon::prelude::*;

/// Records per task of the packing loops.
const PACK_CHUNK: usize = 1024;

/// Scratch memory of the passes (the packed records), reused from call to call.
#[derive(Clone, Debug)]
pub struct Workspace<const D: usize> {
    pack: Vec<Rec<D>>,
    level: Level,
    /// The tails of the packed state, one per boundary of the run (at least one, empty
    /// without boundaries).
    pub(crate) tails: Vec<Tail<D>>,
    /// True while `tails` were built from the current records (positions, velocities,
    /// densities; the gradients are rewritten separately).
    pub(crate) tail_fresh: bool,
    /// The time of the state the next passes evaluate (where moving walls are; docs/physics.md
    /// §14): set by the integrators before each pass.
    pub time: Real,
}

impl<const D: usize> Default for Workspace<D> {
    fn default() -> Self {
        Self::with_level(Level::detect())
    }
}

impl<const D: usize> Workspace<D> {
    /// A workspace whose passes run at `level` (the baseline if this CPU lacks it).
    pub fn with_level(level: Level) -> Self {
        let level = if Level::available().contains(&level) {
            level
        } else {
            Level::Baseline
        };
        Self {
            pack: Vec::new(),
            level,
            tails: vec![Tail::default()],
            tail_fresh: false,
            time: 0.0,
        }
    }

    /// The SIMD level its passes run at.
    pub fn level(&self) -> Level {
        self.level
    }

    /// The heap memory held by its packed records and tails, in bytes (capacities).
    pub fn heap_bytes(&self) -> usize {
        self.pack.capacity() * std::mem::size_of::<Rec<D>>()
            + self.tails.iter().map(Tail::heap_bytes).sum::<usize>()
    }

    /// The records and the tails, borrowed apart.
    pub(crate) fn parts(&mut self) -> WorkspaceParts<'_, D> {
        WorkspaceParts {
            pack: &self.pack,
            tails: &mut self.tails,
        }
    }

    /// The tail of the first boundary (the walls' images) of the last pass.
    pub fn tail(&self) -> &Tail<D> {
        &self.tails[0]
    }

    /// The tails of the last pass, one per boundary (see [`super::Physics::boundaries`]).
    pub fn tails(&self) -> &[Tail<D>] {
        &self.tails
    }

    /// Pack `st` into the records (⟨∇ρ⟩^L zeroed).
    pub(super) fn pack(&mut self, st: &State<'_, D>, rho0: Real) {
        let n = st.pos.len();
        self.tail_fresh = false;
        self.pack.resize(n, Rec::default());
        self.pack
            .par_chunks_mut(PACK_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (m, r) in chunk.iter_mut().enumerate() {
                    let i = c * PACK_CHUNK + m;
                    r.set(st.pos[i], st.vel[i], st.rho[i], st.mass[i], rho0);
                    r.gh = [0.0; D];
                }
            });
    }

    /// Write ½⟨∇ρ⟩^L into the packed records (exact: a power-of-two scaling).
    pub(super) fn set_gradient(&mut self, grad: &[Vector<D>]) {
        assert_eq!(grad.len(), self.pack.len(), "gradient array length");
        self.pack
            .par_chunks_mut(PACK_CHUNK)
            .zip(grad.par_chunks(PACK_CHUNK))
            .for_each(|(recs, g)| {
                for (r, g) in recs.iter_mut().zip(g) {
                    r.gh = (*g * 0.5).0;
                }
            });
    }

    /// Write what the standard form's stage pass reads of each neighbour into the records'
    /// gradient slots ([`write_standard_terms`]).
    pub(super) fn set_standard_terms(&mut self, mass: &[Real], c: &Consts) {
        write_standard_terms(&mut self.pack, mass, c);
    }

    /// The packed records, resized to `n`: an integrator writes its stage state here directly
    /// ([`Rec::set`]) and then runs [`crate::scheme::Physics::stage_packed`] on them.
    pub(crate) fn records_mut(&mut self, n: usize) -> &mut [Rec<D>] {
        self.tail_fresh = false;
        self.pack.resize(n, Rec::default());
        &mut self.pack
    }

    /// The packed records.
    pub(crate) fn records(&self) -> &[Rec<D>] {
        &self.pack
    }
}

/// [`Workspace::parts`].
pub(crate) struct WorkspaceParts<'a, const D: usize> {
    pub pack: &'a [Rec<D>],
    pub tails: &'a mut Vec<Tail<D>>,
}

/// Write what the standard form's stage pass reads of each neighbour into the records' gradient
/// slots (unused by that form): `gh[0]` = m_j and `gh[1]` = c0² (ρ_j − ρ0)/ρ_j² (eq 1), once
/// per particle rather than once per pair.
pub(crate) fn write_standard_terms<const D: usize>(recs: &mut [Rec<D>], mass: &[Real], c: &Consts) {
    assert_eq!(mass.len(), recs.len(), "mass array length");
    assert!(D >= 2, "the standard terms take two gradient slots");
    recs.par_chunks_mut(PACK_CHUNK)
        .zip(mass.par_chunks(PACK_CHUNK))
        .for_each(|(recs, m)| {
            for (r, &m) in recs.iter_mut().zip(m) {
                r.gh = [0.0; D];
                r.gh[0] = m;
                r.gh[1] = standard_pi_rho2(c, r.dr);
            }
        });
}
