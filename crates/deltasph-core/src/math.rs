//! Small fixed-size vectors and symmetric matrices, generic over the dimension `D` (2 or 3).
//!
//! Only the handful of operations the SPH loops need. Everything is `Copy` and inlines to scalar
//! code; no heap, no dependencies.

use std::ops::{Add, AddAssign, Index, IndexMut, Mul, Neg, Sub, SubAssign};

/// The floating-point type of the whole solver.
pub type Real = f64;

/// A `D`-dimensional vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vector<const D: usize>(pub [Real; D]);

/// The dimension D of a generic item, checked where the item is instantiated: naming
/// [`Dim::IS_3D`] (or [`Dim::CHECKED`]) makes it fail to compile for any D other than 2 and 3,
/// the dimensions the solver supports, so code that differs between them chooses with an `if`
/// and has no run-time failure arm.
pub struct Dim<const D: usize>;

impl<const D: usize> Dim<D> {
    /// A compile-time error for D ∉ {2, 3}.
    pub const CHECKED: () = assert!(D == 2 || D == 3, "deltasph supports D = 2 and D = 3");
    /// True in 3D, false in 2D.
    pub const IS_3D: bool = {
        let () = Self::CHECKED;
        D == 3
    };
}

impl<const D: usize> Default for Vector<D> {
    fn default() -> Self {
        Self([0.0; D])
    }
}

impl<const D: usize> Vector<D> {
    /// The zero vector.
    pub const ZERO: Self = Self([0.0; D]);

    /// The scalar product Σ_k a_k b_k, summed in axis order.
    #[inline(always)]
    pub fn dot(self, o: Self) -> Real {
        let mut s = 0.0;
        for k in 0..D {
            s += self.0[k] * o.0[k];
        }
        s
    }

    /// The squared length |a|².
    #[inline(always)]
    pub fn norm2(self) -> Real {
        self.dot(self)
    }

    /// The length |a|.
    #[inline(always)]
    pub fn norm(self) -> Real {
        self.norm2().sqrt()
    }

    /// Outer product `self ⊗ o`.
    #[inline(always)]
    pub fn outer(self, o: Self) -> Matrix<D> {
        let mut m = Matrix::<D>::ZERO;
        for a in 0..D {
            for b in 0..D {
                m.0[a][b] = self.0[a] * o.0[b];
            }
        }
        m
    }

    /// True if every component is finite (neither NaN nor ±∞).
    pub fn is_finite(self) -> bool {
        self.0.iter().all(|x| x.is_finite())
    }
}

impl<const D: usize> Index<usize> for Vector<D> {
    type Output = Real;
    #[inline(always)]
    fn index(&self, k: usize) -> &Real {
        &self.0[k]
    }
}

impl<const D: usize> IndexMut<usize> for Vector<D> {
    #[inline(always)]
    fn index_mut(&mut self, k: usize) -> &mut Real {
        &mut self.0[k]
    }
}

impl<const D: usize> Add for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        for k in 0..D {
            self.0[k] += o.0[k];
        }
        self
    }
}

impl<const D: usize> AddAssign for Vector<D> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        for k in 0..D {
            self.0[k] += o.0[k];
        }
    }
}

impl<const D: usize> Sub for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        for k in 0..D {
            self.0[k] -= o.0[k];
        }
        self
    }
}

impl<const D: usize> SubAssign for Vector<D> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        for k in 0..D {
            self.0[k] -= o.0[k];
        }
    }
}

impl<const D: usize> Mul<Real> for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn mul(mut self, s: Real) -> Self {
        for k in 0..D {
            self.0[k] *= s;
        }
        self
    }
}

impl<const D: usize> Neg for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self * -1.0
    }
}

/// A `D × D` matrix (row-major). Used for the renormalization matrix of δ-SPH.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Matrix<const D: usize>(pub [[Real; D]; D]);

impl<const D: usize> Default for Matrix<D> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<const D: usize> Matrix<D> {
    /// The zero matrix.
    pub const ZERO: Self = Self([[0.0; D]; D]);

    /// The identity matrix I.
    pub fn identity() -> Self {
        let mut m = Self::ZERO;
        for a in 0..D {
            m.0[a][a] = 1.0;
        }
        m
    }

    /// The product M v.
    #[inline(always)]
    pub fn mul_vec(&self, v: Vector<D>) -> Vector<D> {
        let mut r = Vector::<D>::ZERO;
        for a in 0..D {
            for b in 0..D {
                r.0[a] += self.0[a][b] * v.0[b];
            }
        }
        r
    }

    /// self += s·o, entry by entry.
    #[inline(always)]
    pub fn add_scaled(&mut self, o: &Self, s: Real) {
        for a in 0..D {
            for b in 0..D {
                self.0[a][b] += o.0[a][b] * s;
            }
        }
    }

    /// The determinant (the rule of Sarrus in 3D).
    pub fn determinant(&self) -> Real {
        let m = &self.0;
        if Dim::<D>::IS_3D {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        } else {
            m[0][0] * m[1][1] - m[0][1] * m[1][0]
        }
    }

    /// Inverse by the adjugate. Returns `None` when the determinant is zero or not finite.
    pub fn inverse(&self) -> Option<Self> {
        let det = self.determinant();
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let m = &self.0;
        let mut r = Self::ZERO;
        if Dim::<D>::IS_3D {
            for a in 0..3 {
                for b in 0..3 {
                    // cofactor of (b, a) gives the adjugate entry (a, b)
                    let (r0, r1) = ((b + 1) % 3, (b + 2) % 3);
                    let (c0, c1) = ((a + 1) % 3, (a + 2) % 3);
                    r.0[a][b] = (m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]) / det;
                }
            }
        } else {
            r.0[0][0] = m[1][1] / det;
            r.0[0][1] = -m[0][1] / det;
            r.0[1][0] = -m[1][0] / det;
            r.0[1][1] = m[0][0] / det;
        }
        Some(r)
    }

    /// Smallest eigenvalue of a symmetric matrix (analytic for D = 2 and the trigonometric
    /// solution of the characteristic cubic for D = 3).
    pub fn min_eigenvalue_sym(&self) -> Real {
        let m = &self.0;
        if !Dim::<D>::IS_3D {
            let tr = 0.5 * (m[0][0] + m[1][1]);
            let d = 0.5 * (m[0][0] - m[1][1]);
            return tr - (d * d + m[0][1] * m[0][1]).sqrt();
        }
        let p1 = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
        if p1 == 0.0 {
            return m[0][0].min(m[1][1]).min(m[2][2]);
        }
        let p2 = (m[0][0] - q).powi(2) + (m[1][1] - q).powi(2) + (m[2][2] - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let mut b = *self;
        for a in 0..3 {
            b.0[a][a] -= q;
        }
        let r = (Matrix::<D>(b.0).determinant() / (2.0 * p * p * p)).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        // eigenvalues q + 2p cos(phi + 2πk/3); the smallest is k = 1
        q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_2d_and_3d() {
        let m2 = Matrix::<2>([[2.0, 0.5], [0.5, 1.0]]);
        let i2 = m2.inverse().unwrap();
        let v = Vector([0.3, -1.7]);
        let back = m2.mul_vec(i2.mul_vec(v));
        assert!((back - v).norm() < 1e-14);

        let m3 = Matrix::<3>([[2.0, 0.5, 0.1], [0.5, 1.0, -0.2], [0.1, -0.2, 3.0]]);
        let i3 = m3.inverse().unwrap();
        let v = Vector([0.3, -1.7, 0.9]);
        let back = m3.mul_vec(i3.mul_vec(v));
        assert!((back - v).norm() < 1e-14);
        assert!(Matrix::<2>::ZERO.inverse().is_none());
    }

    #[test]
    fn min_eigenvalue() {
        let m2 = Matrix::<2>([[2.0, 1.0], [1.0, 2.0]]);
        assert!((m2.min_eigenvalue_sym() - 1.0).abs() < 1e-14);
        // diag(1,2,3) rotated has the same eigenvalues: check with a symmetric matrix whose
        // eigenvalues are known: [[2,1,0],[1,2,0],[0,0,5]] -> {1, 3, 5}
        let m3 = Matrix::<3>([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        assert!((m3.min_eigenvalue_sym() - 1.0).abs() < 1e-12);
        let d3 = Matrix::<3>([[4.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 2.0]]);
        assert!((d3.min_eigenvalue_sym() - 0.5).abs() < 1e-14);
    }
}
