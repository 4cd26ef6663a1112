//! Particle state in structure-of-arrays form.

use crate::math::{Dim, Real, Vector};
use rayon::prelude::*;

/// From this many particles on, [`Particles::permute`] works in place.
pub const PERMUTE_IN_PLACE_FROM: usize = 1 << 18;

/// Fluid particles: the evolved state (position, velocity, density) plus the constant mass and a
/// global id that survives the re-sorting by cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles<const D: usize> {
    /// Positions r_i (m).
    pub pos: Vec<Vector<D>>,
    /// Velocities u_i (m/s).
    pub vel: Vec<Vector<D>>,
    /// Densities ρ_i (kg/m³).
    pub rho: Vec<Real>,
    /// Masses m_i (kg; per unit depth in 2D), constant in time.
    pub mass: Vec<Real>,
    /// The particle's index at creation, kept through re-sorts and migrations (the snapshots and
    /// checkpoints write it).
    pub id: Vec<u32>,
    /// The signed crossing counts n_ia of the periodic seams per particle and axis
    /// (docs/physics.md §13: the unwrapped position is r_i + Σ_a n_ia L_a e_a); empty in a
    /// run without a periodic axis.
    pub wrap: Vec<[i32; D]>,
}

impl<const D: usize> Particles<D> {
    /// The number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True if there is no particle.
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
        if !self.wrap.is_empty() {
            self.wrap.push([0; D]);
        }
    }

    /// Append a copy of particle `i` of `other` (its id kept).
    pub fn push_from(&mut self, other: &Particles<D>, i: usize) {
        self.pos.push(other.pos[i]);
        self.vel.push(other.vel[i]);
        self.rho.push(other.rho[i]);
        self.mass.push(other.mass[i]);
        self.id.push(other.id[i]);
        if !other.wrap.is_empty() {
            self.wrap.resize(self.pos.len() - 1, [0; D]);
            self.wrap.push(other.wrap[i]);
        }
    }

    /// Append a copy of its own particle `i` (its id and crossings kept).
    pub fn push_from_self(&mut self, i: usize) {
        self.pos.push(self.pos[i]);
        self.vel.push(self.vel[i]);
        self.rho.push(self.rho[i]);
        self.mass.push(self.mass[i]);
        self.id.push(self.id[i]);
        if !self.wrap.is_empty() {
            self.wrap.push(self.wrap[i]);
        }
    }

    /// Keep the first `n` particles.
    pub fn truncate(&mut self, n: usize) {
        self.pos.truncate(n);
        self.vel.truncate(n);
        self.rho.truncate(n);
        self.mass.truncate(n);
        self.id.truncate(n);
        self.wrap.truncate(n);
    }

    /// Reorder all arrays so that new index `k` holds old particle `order[k]` (a permutation).
    /// A large cloud is reordered in place (no copy of an array at the peak of a 3D run), a
    /// small one by parallel gathers: the same arrays either way.
    pub fn permute(&mut self, order: &[u32]) {
        self.permute_with(order, self.len() >= PERMUTE_IN_PLACE_FROM);
    }

    /// [`Self::permute`], in place or by gathers as asked.
    pub fn permute_with(&mut self, order: &[u32], in_place: bool) {
        assert_eq!(order.len(), self.len());
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            let new: Vec<T> = order.par_iter().map(|&k| v[k as usize]).collect();
            *v = new;
        }
        if !self.wrap.is_empty() {
            // (small integers: gathered either way)
            apply(&mut self.wrap, order);
        }
        if !in_place {
            apply(&mut self.pos, order);
            apply(&mut self.vel, order);
            apply(&mut self.rho, order);
            apply(&mut self.mass, order);
            apply(&mut self.id, order);
            return;
        }
        // follow each cycle of the permutation once: slot k takes the particle of slot
        // order[k], the cycle's first particle is held aside until the cycle closes
        let n = self.len();
        let mut seen = vec![0u64; n.div_ceil(64)];
        for start in 0..n {
            if seen[start / 64] >> (start % 64) & 1 == 1 {
                continue;
            }
            let held = (
                self.pos[start],
                self.vel[start],
                self.rho[start],
                self.mass[start],
                self.id[start],
            );
            let mut k = start;
            loop {
                seen[k / 64] |= 1 << (k % 64);
                let from = order[k] as usize;
                if from == start {
                    (
                        self.pos[k],
                        self.vel[k],
                        self.rho[k],
                        self.mass[k],
                        self.id[k],
                    ) = held;
                    break;
                }
                self.pos[k] = self.pos[from];
                self.vel[k] = self.vel[from];
                self.rho[k] = self.rho[from];
                self.mass[k] = self.mass[from];
                self.id[k] = self.id[from];
                k = from;
            }
        }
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
            if !Dim::<D>::IS_3D {
                l[2] += m * (r[0] * u[1] - r[1] * u[0]);
            } else {
                l[0] += m * (r[1] * u[2] - r[2] * u[1]);
                l[1] += m * (r[2] * u[0] - r[0] * u[2]);
                l[2] += m * (r[0] * u[1] - r[1] * u[0]);
            }
        }
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_in_place_permutation_is_the_gathered_one() {
        let n = 1000;
        let mut p = Particles::<3>::default();
        for i in 0..n {
            let x = i as Real;
            p.push(
                Vector([x, -x, 0.5 * x]),
                Vector([1.0, x, 2.0]),
                1.0 + x,
                0.1 * x,
            );
        }
        // a shuffle (with fixed points and cycles of every length), the identity, a reversal
        let mut shuffled: Vec<u32> = (0..n as u32).collect();
        let mut s = 12345u64;
        for i in (1..n).rev() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            shuffled.swap(i, (s >> 33) as usize % (i + 1));
        }
        for order in [
            shuffled,
            (0..n as u32).collect(),
            (0..n as u32).rev().collect(),
        ] {
            let (mut a, mut b) = (p.clone(), p.clone());
            a.permute_with(&order, true);
            b.permute_with(&order, false);
            assert_eq!(a, b);
            for (k, &o) in order.iter().enumerate() {
                assert_eq!(a.id[k], o);
            }
        }
    }
}
