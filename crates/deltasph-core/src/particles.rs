//! Particle state in structure-of-arrays form.

use crate::math::{Real, Vector};
use rayon::prelude::*;

/// Fluid particles: the evolved state (position, velocity, density) plus the constant mass and a
/// global id that survives the re-sorting by cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles<const D: usize> {
    pub pos: Vec<Vector<D>>,
    pub vel: Vec<Vector<D>>,
    pub rho: Vec<Real>,
    pub mass: Vec<Real>,
    pub id: Vec<u32>,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Append one particle; its id is its index at creation.
    pub fn push(&mut self, pos: Vector<D>, vel: Vector<D>, rho: Real, mass: Real) {
        self.id.push(self.pos.len() as u32);
        self.pos.push(pos);
        self.vel.push(vel);
        self.rho.push(rho);
        self.mass.push(mass);
    }

    /// Append a copy of particle `i` of `other` (its id kept).
    pub fn push_from(&mut self, other: &Particles<D>, i: usize) {
        self.pos.push(other.pos[i]);
        self.vel.push(other.vel[i]);
        self.rho.push(other.rho[i]);
        self.mass.push(other.mass[i]);
        self.id.push(other.id[i]);
    }

    /// Keep the first `n` particles.
    pub fn truncate(&mut self, n: usize) {
        self.pos.truncate(n);
        self.vel.truncate(n);
        self.rho.truncate(n);
        self.mass.truncate(n);
        self.id.truncate(n);
    }

    /// Reorder all arrays so that new index `k` holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        assert_eq!(order.len(), self.len());
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            let new: Vec<T> = order.par_iter().map(|&k| v[k as usize]).collect();
            *v = new;
        }
        apply(&mut self.pos, order);
        apply(&mut self.vel, order);
        apply(&mut self.rho, order);
        apply(&mut self.mass, order);
        apply(&mut self.id, order);
    }

    /// Total linear momentum Σ m u.
    pub fn momentum(&self) -> Vector<D> {
        let mut p = Vector::ZERO;
        for i in 0..self.len() {
            p += self.vel[i] * self.mass[i];
        }
        p
    }

    /// Total angular momentum about the origin (2D: the z component; 3D: the vector, padded).
    pub fn angular_momentum(&self) -> [Real; 3] {
        let mut l = [0.0; 3];
        for i in 0..self.len() {
            let (r, u, m) = (self.pos[i], self.vel[i], self.mass[i]);
            if D == 2 {
                l[2] += m * (r[0] * u[1] - r[1] * u[0]);
            } else if D == 3 {
                l[0] += m * (r[1] * u[2] - r[2] * u[1]);
                l[1] += m * (r[2] * u[0] - r[0] * u[2]);
                l[2] += m * (r[0] * u[1] - r[1] * u[0]);
            }
        }
        l
    }
}
