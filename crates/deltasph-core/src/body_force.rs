//! Conservative body forces f = ∇φ with their potential φ (docs/physics.md §3, "Body forces").
//! The potential energy is E_p = −Σ m_i φ_i (eq 10).

use crate::math::{Real, Vector};

/// The body force of a run: none, the drop's central force or uniform gravity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BodyForce<const D: usize> {
    /// No body force (f = 0, φ = 0).
    None,
    /// Central force f = −B² r, φ = −B²|r|²/2 (the oscillating drop, Sec. V).
    Central {
        /// B².
        b2: Real,
    },
    /// Uniform gravity f = g, φ = g·r.
    Gravity {
        /// The acceleration of gravity.
        g: Vector<D>,
    },
}

impl<const D: usize> BodyForce<D> {
    /// f(r).
    #[inline(always)]
    pub fn force(&self, r: Vector<D>) -> Vector<D> {
        match *self {
            BodyForce::None => Vector::ZERO,
            BodyForce::Central { b2 } => r * (-b2),
            BodyForce::Gravity { g } => g,
        }
    }

    /// φ(r), with f = ∇φ.
    #[inline(always)]
    pub fn potential(&self, r: Vector<D>) -> Real {
        match *self {
            BodyForce::None => 0.0,
            BodyForce::Central { b2 } => -0.5 * b2 * r.norm2(),
            BodyForce::Gravity { g } => g.dot(r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_gradient_of_potential() {
        let forces = [
            BodyForce::<2>::Central { b2: 1.7 },
            BodyForce::<2>::Gravity {
                g: Vector([0.3, -9.81]),
            },
        ];
        let r = Vector([0.4, -1.2]);
        for f in forces {
            for a in 0..2 {
                let mut p = r;
                let mut m = r;
                p[a] += 1e-6;
                m[a] -= 1e-6;
                let fd = (f.potential(p) - f.potential(m)) / 2e-6;
                assert!((fd - f.force(r)[a]).abs() < 1e-8);
            }
        }
    }
}
