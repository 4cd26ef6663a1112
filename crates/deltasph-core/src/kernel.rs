//! Wendland C2 kernel with support radius 2h (docs/physics.md §2).
//!
//! ```text
//! 2D: W = 7/(4πh²) (1 − q/2)^4 (1 + 2q),   F = −W'/r = 35/(4πh⁴) (1 − q/2)^3
//! 3D: W = 21/(16πh³)(1 − q/2)^4 (1 + 2q),  F = −W'/r = 105/(16πh⁵)(1 − q/2)^3
//! ```
//! with q = r/h ∈ [0, 2]. The gradient is ∇_i W_ij = F_ij r_ji (r_ji = r_j − r_i, §1).

use crate::math::{Dim, Real, Vector};
use std::f64::consts::PI;

/// The Wendland C2 kernel of smoothing length h, support 2h, in D dimensions (docs/physics.md
/// §2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wendland<const D: usize> {
    h: Real,
    inv_h: Real,
    /// Normalisation of W (7/(4πh²) in 2D).
    alpha_w: Real,
    /// Normalisation of F = 5 alpha_w / h².
    alpha_f: Real,
}

impl<const D: usize> Wendland<D> {
    /// A kernel of smoothing length `h` (support radius `2h`). Panics for D ∉ {2, 3}: the
    /// dimension is a compile-time choice of the solver, not user input.
    pub fn new(h: Real) -> Self {
        assert!(
            h > 0.0 && h.is_finite(),
            "smoothing length must be positive"
        );
        let alpha_w = if Dim::<D>::IS_3D {
            21.0 / (16.0 * PI * h * h * h)
        } else {
            7.0 / (4.0 * PI * h * h)
        };
        Self {
            h,
            inv_h: 1.0 / h,
            alpha_w,
            alpha_f: 5.0 * alpha_w / (h * h),
        }
    }

    /// The smoothing length h (m); the support radius is 2h (docs/physics.md §2).
    pub fn h(&self) -> Real {
        self.h
    }

    /// Support radius 2h.
    pub fn support(&self) -> Real {
        2.0 * self.h
    }

    /// W(r).
    #[inline(always)]
    pub fn w(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        self.alpha_w * t2 * t2 * (1.0 + 2.0 * q)
    }

    /// dW/dr (≤ 0).
    #[inline(always)]
    pub fn dw_dr(&self, r: Real) -> Real {
        -self.f(r) * r
    }

    /// F(r) = −W'(r)/r ≥ 0; finite at r = 0.
    #[inline(always)]
    pub fn f(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        self.alpha_f * t * t * t
    }

    /// F(r) for r < 2h without the support test (the vectorized passes mask it themselves).
    #[inline(always)]
    pub fn f_inside(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        let t = 1.0 - 0.5 * q;
        self.alpha_f * t * t * t
    }

    /// ∇_i W_ij = F(r_ij) r_ji, with `r_ji = r_j − r_i`.
    #[inline(always)]
    pub fn grad_i(&self, r_ji: Vector<D>) -> Vector<D> {
        r_ji * self.f(r_ji.norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ W dV by the midpoint rule in polar/spherical shells: W is radial.
    fn radial_integral<const D: usize>(k: &Wendland<D>, n: usize) -> f64 {
        let rmax = k.support();
        let dr = rmax / n as f64;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                let shell = if D == 2 {
                    2.0 * PI * r
                } else {
                    4.0 * PI * r * r
                };
                k.w(r) * shell * dr
            })
            .sum()
    }

    #[test]
    fn integrates_to_one() {
        for h in [0.01, 0.37, 2.5] {
            assert!((radial_integral(&Wendland::<2>::new(h), 20000) - 1.0).abs() < 1e-8);
            assert!((radial_integral(&Wendland::<3>::new(h), 20000) - 1.0).abs() < 1e-8);
        }
    }

    #[test]
    fn lattice_sum_close_to_one() {
        // Σ_j W_ij Δx² on a square lattice at h/Δx = 2 (docs/physics.md §2: ≈ 1.0012)
        let dx = 0.1;
        let k = Wendland::<2>::new(2.0 * dx);
        let mut s = 0.0;
        for i in -10i32..=10 {
            for j in -10i32..=10 {
                let r = ((i * i + j * j) as f64).sqrt() * dx;
                s += k.w(r) * dx * dx;
            }
        }
        assert!((s - 1.0012).abs() < 2e-4, "lattice sum {s}");
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let k = Wendland::<2>::new(0.3);
        let k3 = Wendland::<3>::new(0.3);
        for i in 1..120 {
            let r = i as f64 * 0.005;
            let eps = 1e-6;
            let fd = (k.w(r + eps) - k.w(r - eps)) / (2.0 * eps);
            assert!((fd - k.dw_dr(r)).abs() < 1e-6 * (1.0 + fd.abs()), "r={r}");
            let fd3 = (k3.w(r + eps) - k3.w(r - eps)) / (2.0 * eps);
            assert!(
                (fd3 - k3.dw_dr(r)).abs() < 1e-6 * (1.0 + fd3.abs()),
                "r={r}"
            );
        }
        // the gradient vector against a finite difference of W(|r_i - r_j|) in r_i
        let ri = Vector([0.11, -0.05]);
        let rj = Vector([0.02, 0.13]);
        let g = k.grad_i(rj - ri);
        for a in 0..2 {
            let mut p = ri;
            let mut m = ri;
            p[a] += 1e-7;
            m[a] -= 1e-7;
            let fd = (k.w((p - rj).norm()) - k.w((m - rj).norm())) / 2e-7;
            assert!((fd - g[a]).abs() < 1e-5 * (1.0 + fd.abs()));
        }
    }

    #[test]
    fn f_nonnegative_and_compact() {
        let k = Wendland::<2>::new(0.5);
        for i in 0..=300 {
            let r = i as f64 * 0.005;
            assert!(k.f(r) >= 0.0);
            assert!(k.w(r) >= 0.0);
            if r >= 1.0 {
                assert_eq!(k.w(r), 0.0);
                assert_eq!(k.f(r), 0.0);
            } else {
                assert!(k.w(r) > 0.0);
            }
        }
    }
}
