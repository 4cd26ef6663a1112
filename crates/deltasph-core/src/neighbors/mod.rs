//! Sorted cell-list neighbour search.
//!
//! [`CellGrid`] bins particles into cubic cells of edge ≥ the search radius with a counting sort,
//! so every neighbour of a particle lies in its own or an adjacent cell. The sort order is also used
//! to re-order the particle arrays for memory locality ([`crate::particles::Particles::permute`]).
//!
//! [`NeighborList`] is a compressed (CSR) list of all ordered pairs (i, j ≠ i) closer than
//! `radius = 2h + skin`, built in parallel and in a fixed order, so that every gather loop over it
//! gives the same bits for any thread count. The skin lets one list serve several stages and
//! steps as long as no two particles moved more than `skin` relative to each other since the
//! list was built ([`NeighborList::covers`]).
//!
//! [`brute_force_pairs`] is the O(N²) reference the tests compare against.

use crate::math::{Real, Vector};
use rayon::prelude::*;

mod build;
mod entries;
mod grid;
mod list;

use build::*;
pub use entries::*;
pub use grid::*;
pub use list::*;

/// O(N²) reference: for each i, the sorted indices j ≠ i with |r_i − r_j| < radius.
pub fn brute_force_pairs<const D: usize>(pos: &[Vector<D>], radius: Real) -> Vec<Vec<u32>> {
    let r2 = radius * radius;
    (0..pos.len())
        .map(|i| {
            (0..pos.len())
                .filter(|&j| j != i && (pos[j] - pos[i]).norm2() < r2)
                .map(|j| j as u32)
                .collect()
        })
        .collect()
}
