//! The arithmetic of a block of [`LANES`] neighbours, behind one trait ([`Lanes`]) so that every
//! pair term of the passes is written once (`passes.rs`) and instantiated for each instruction
//! set: [`Portable`] (plain Rust over `[f64; LANES]`, any CPU) and, on x86-64, [`Avx2`]
//! (`__m256d` intrinsics). The style of pulp/faer: one generic body, the instruction set chosen
//! once per task ([`crate::simd::Level`]).
//!
//! Both implementations perform the same IEEE operations in the same order (Rust never fuses
//! a·b + c into an FMA on its own and the intrinsics used here are plain adds and multiplies),
//! so a pass gives the same bits at every level (pinned by
//! crates/deltasph-core/tests/integration/simd.rs).
//!
//! A block is loaded from the packed records ([`Rec`]) relative to the target particle i:
//! r_ji = x_j − x_i, u_ji = u_j − u_i, ρ_j − ρ0, V_j and ½⟨∇ρ⟩^L_j (or, in the standard form,
//! m_j and p_j/ρ_j² in the gradient slots). Lanes `n..` of a short block are padding: a record
//! moved to r_ji = (far, 0, …), outside the support.

use crate::math::Real;
use crate::record::Rec;
use std::ops::{Add, Div, Mul, Sub};

/// Neighbours processed together (4 f64 = one AVX2 register).
pub const LANES: usize = 4;

/// One value per lane, as plain numbers.
pub(crate) type Lane = [Real; LANES];

/// The operations the pair terms use, lane by lane.
///
/// # Safety (for implementors)
/// An implementation may use instructions the CPU must support; such a type is instantiated
/// only inside code that runs at its [`crate::simd::Level`] (`passes::run_pass` checks the
/// level, and a [`super::Workspace`] holds a level only if the CPU has it).
pub(crate) trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// A per-lane predicate.
    type Mask: Copy;

    fn splat(x: Real) -> Self;
    fn from_array(a: Lane) -> Self;
    fn to_array(self) -> Lane;
    fn sqrt(self) -> Self;
    /// |x| (the sign bit cleared).
    fn abs(self) -> Self;
    /// `if self > o { self } else { o }` per lane.
    fn max(self, o: Self) -> Self;
    /// self < o per lane (false for NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// True if no lane of `m` is set.
    fn none(m: Self::Mask) -> bool;
    /// self where `m`, +0 elsewhere.
    fn masked(self, m: Self::Mask) -> Self;

    /// The records `idx` of `pack` relative to `me`; lanes `n..` are padding at
    /// r_ji = (`far`, 0, …).
    fn load<const D: usize>(
        me: &Me<Self, D>,
        pack: &[Rec<D>],
        idx: &[u32; LANES],
        n: usize,
        far: Self,
    ) -> Nbrs<Self, D>;

    /// Per-lane vectors `v[idx[l]]` (the no-slip images' viscous velocities).
    #[inline(always)]
    fn gather_vec<const D: usize>(v: &[[Real; D]], idx: &[u32; LANES]) -> [Self; D] {
        std::array::from_fn(|k| Self::from_array(std::array::from_fn(|l| v[idx[l] as usize][k])))
    }
}

/// The target particle i, broadcast to every lane.
#[derive(Clone, Copy)]
pub(crate) struct Me<L, const D: usize> {
    pub x: [L; D],
    pub u: [L; D],
    /// ρ_i − ρ0.
    pub dr: L,
    /// ½⟨∇ρ⟩^L_i.
    pub gh: [L; D],
}

impl<L: Lanes, const D: usize> Me<L, D> {
    #[inline(always)]
    pub fn of(rec: &Rec<D>) -> Self {
        Me {
            x: rec.x.map(L::splat),
            u: rec.u.map(L::splat),
            dr: L::splat(rec.dr),
            gh: rec.gh.map(L::splat),
        }
    }
}

/// A block of neighbours j of particle i.
#[derive(Clone, Copy)]
pub(crate) struct Nbrs<L, const D: usize> {
    /// r_ji = x_j − x_i.
    pub r: [L; D],
    /// u_ji = u_j − u_i.
    pub u: [L; D],
    /// ρ_j − ρ0.
    pub dr: L,
    /// V_j = m_j/ρ_j.
    pub v: L,
    /// The records' gradient slots: ½⟨∇ρ⟩^L_j (δ form), m_j and p_j/ρ_j² (standard form).
    pub gh: [L; D],
}

/// a·b summed over the components in order: (a0 b0 + a1 b1) + a2 b2.
#[inline(always)]
pub(crate) fn dot<L: Lanes, const D: usize>(a: &[L; D], b: &[L; D]) -> L {
    let mut s = a[0] * b[0];
    for k in 1..D {
        s = s + a[k] * b[k];
    }
    s
}

/// Sum of the lanes in a fixed order: (a0 + a2) + (a1 + a3).
#[inline(always)]
pub(crate) fn hsum(a: Lane) -> Real {
    (a[0] + a[2]) + (a[1] + a[3])
}

/// The largest lane (and 0 if none is larger).
#[inline(always)]
pub(crate) fn hmax(a: Lane) -> Real {
    let mut m: Real = 0.0;
    for x in a {
        m = if x > m { x } else { m };
    }
    m
}

/// Plain Rust lanes (auto-vectorized for the target's baseline).
#[derive(Clone, Copy)]
pub(crate) struct Portable(Lane);

macro_rules! portable_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Portable {
            type Output = Portable;
            #[inline(always)]
            fn $f(self, o: Portable) -> Portable {
                Portable(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);
portable_op!(Div, div, /);

impl Lanes for Portable {
    type Mask = [bool; LANES];

    #[inline(always)]
    fn splat(x: Real) -> Self {
        Portable([x; LANES])
    }
    #[inline(always)]
    fn from_array(a: Lane) -> Self {
        Portable(a)
    }
    #[inline(always)]
    fn to_array(self) -> Lane {
        self.0
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Portable(self.0.map(Real::sqrt))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Portable(self.0.map(Real::abs))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Portable(std::array::from_fn(|l| {
            if self.0[l] > o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            }
        }))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        std::array::from_fn(|l| self.0[l] < o.0[l])
    }
    #[inline(always)]
    fn none(m: Self::Mask) -> bool {
        !m.iter().any(|&b| b)
    }
    #[inline(always)]
    fn masked(self, m: Self::Mask) -> Self {
        Portable(std::array::from_fn(|l| if m[l] { self.0[l] } else { 0.0 }))
    }

    #[inline(always)]
    fn load<const D: usize>(
        me: &Me<Self, D>,
        pack: &[Rec<D>],
        idx: &[u32; LANES],
        n: usize,
        far: Self,
    ) -> Nbrs<Self, D> {
        let z = Portable([0.0; LANES]);
        let mut b = Nbrs {
            r: [z; D],
            u: [z; D],
            dr: z,
            v: z,
            gh: [z; D],
        };
        for l in 0..LANES {
            let rec = &pack[idx[l] as usize];
            for k in 0..D {
                b.r[k].0[l] = rec.x[k] - me.x[k].0[l];
                b.u[k].0[l] = rec.u[k] - me.u[k].0[l];
                b.gh[k].0[l] = rec.gh[k];
            }
            b.dr.0[l] = rec.dr;
            b.v.0[l] = rec.v;
        }
        for l in n..LANES {
            b.r[0].0[l] = far.0[l];
            for k in 1..D {
                b.r[k].0[l] = 0.0;
            }
        }
        b
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;

/// x86-64 AVX2 lanes: one `__m256d`.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{LANES, Lane, Lanes, Me, Nbrs, Rec};
    use crate::math::Real;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    /// Four f64 in an AVX2 register. A value of this type exists only in code that runs at
    /// [`crate::simd::Level::Avx2`], on a CPU that has AVX2 (see [`Lanes`]): that is what makes
    /// the intrinsics below sound.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2(__m256d);

    macro_rules! avx2_op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx2 {
                type Output = Avx2;
                #[inline(always)]
                fn $f(self, o: Avx2) -> Avx2 {
                    // SAFETY: the CPU has AVX2 (see the type's doc)
                    Avx2(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    avx2_op!(Add, add, _mm256_add_pd);
    avx2_op!(Sub, sub, _mm256_sub_pd);
    avx2_op!(Mul, mul, _mm256_mul_pd);
    avx2_op!(Div, div, _mm256_div_pd);

    // SAFETY of every `unsafe` block below: the CPU has AVX2 (see the type's doc); the loads
    // are in bounds as stated where they are made.
    impl Lanes for Avx2 {
        type Mask = __m256d;

        #[inline(always)]
        fn splat(x: Real) -> Self {
            Avx2(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn from_array(a: Lane) -> Self {
            Avx2(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> Lane {
            let mut a = [0.0; LANES];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx2(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx2(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // maxpd(a, b) = a > b ? a : b
            Avx2(unsafe { _mm256_max_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn none(m: __m256d) -> bool {
            unsafe { _mm256_movemask_pd(m) == 0 }
        }
        #[inline(always)]
        fn masked(self, m: __m256d) -> Self {
            Avx2(unsafe { _mm256_and_pd(self.0, m) })
        }

        /// The record fields w, w + 1 of four records are two 128-bit loads of (record l,
        /// record l + 2) and an in-lane unpack: a transpose without lane-crossing shuffles
        /// (those would all queue on one port). Every slot read is a field of [`Rec`] (the last
        /// pair of an odd field count is read from one slot earlier), none is padding.
        #[inline(always)]
        fn load<const D: usize>(
            me: &Me<Self, D>,
            pack: &[Rec<D>],
            idx: &[u32; LANES],
            n: usize,
            far: Self,
        ) -> Nbrs<Self, D> {
            // the fields of `Rec<D>` in order: x (D), u (D), ρ − ρ0, V, ½g (D)
            let fields = 3 * D + 2;
            let slots = std::mem::size_of::<Rec<D>>() / 8;
            let p = pack.as_ptr() as *const f64;
            let [ja, jb, jc, jd] = idx.map(|j| j as usize);
            // every index of a neighbour list (and the padding index) is < pack.len()
            debug_assert!(ja.max(jb).max(jc).max(jd) < pack.len());
            let mut f = [unsafe { _mm256_setzero_pd() }; 12];
            let mut w = 0;
            while w < fields {
                let w0 = w.min(fields - 2);
                // SAFETY: the indices are < pack.len() (see above), w0 + 1 < fields ≤ slots
                let (ac, bd) = unsafe {
                    (
                        _mm256_loadu2_m128d(p.add(slots * jc + w0), p.add(slots * ja + w0)),
                        _mm256_loadu2_m128d(p.add(slots * jd + w0), p.add(slots * jb + w0)),
                    )
                };
                f[w0] = unsafe { _mm256_unpacklo_pd(ac, bd) };
                f[w0 + 1] = unsafe { _mm256_unpackhi_pd(ac, bd) };
                w += 2;
            }
            let mut r: [Avx2; D] = std::array::from_fn(|k| Avx2(f[k]) - me.x[k]);
            let u: [Avx2; D] = std::array::from_fn(|k| Avx2(f[D + k]) - me.u[k]);
            if n < LANES {
                // lanes n.. → r = (far, 0, …)
                unsafe {
                    let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
                    let pad = _mm256_cmp_pd::<_CMP_GE_OQ>(lane, _mm256_set1_pd(n as f64));
                    r[0] = Avx2(_mm256_blendv_pd(r[0].0, far.0, pad));
                    for rk in r.iter_mut().skip(1) {
                        *rk = Avx2(_mm256_blendv_pd(rk.0, _mm256_setzero_pd(), pad));
                    }
                }
            }
            Nbrs {
                r,
                u,
                dr: Avx2(f[2 * D]),
                v: Avx2(f[2 * D + 1]),
                gh: std::array::from_fn(|k| Avx2(f[2 * D + 2 + k])),
            }
        }
    }
}
