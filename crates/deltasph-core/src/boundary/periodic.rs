//! Periodic axes (docs/physics.md §13): an axis a is periodic over [lo_a, hi_a), period
//! L_a = hi_a − lo_a, in 2D and 3D, any subset of the axes.
//!
//! Periodic copies are fluid particles for every sum (L_i, ⟨∇ρ⟩^L, 𝒟_i and every pair term),
//! so they do not live in a tail of their own: at every build of the neighbour list the
//! simulation wraps the owned positions into the box (counting each particle's crossings),
//! and appends to the particle arrays one copy, shifted by ±L_a, of every particle within the
//! band 2h + skin of a seam (corner copies for two or three axes) — the halo of the one
//! process, as a distributed run's halo holds its neighbours' particles. The passes compute
//! the owned particles only ([`crate::comm::Scope::targets`]); before every pass the copies
//! take their originals' state ([`Copies::sync`], the position shifted), so a pair across a
//! seam sees exactly the pair it would see inside the box. The mirror walls parallel to a
//! periodic axis (a channel) then make images of the copies like of any fluid particle.
//!
//! While a list is in use, every particle stays within half the skin of its build position
//! ([`crate::neighbors::NeighborList::set_strict`]): a particle without a copy was farther
//! than 2h + skin from the seams at the build, so it cannot come within 2h of a particle
//! across a seam before the next build.
//!
//! E_p under a body force along a periodic axis uses the unwrapped position
//! r_i + Σ_a n_ia L_a e_a ([`Periodic::unwrapped`], `Particles::wrap` holds n_ia), so it stays
//! continuous and the ledger closed.

use crate::math::{Real, Vector};
use crate::particles::Particles;
use rayon::prelude::*;

/// The periodic axes of a run (none by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic<const D: usize> {
    /// One flag per axis.
    pub axes: [bool; D],
    /// The box [lo, hi) (used along the periodic axes only).
    pub lo: Vector<D>,
    /// The box's upper corner (m); the period of axis a is hi_a − lo_a.
    pub hi: Vector<D>,
}

impl<const D: usize> Default for Periodic<D> {
    fn default() -> Self {
        Periodic {
            axes: [false; D],
            lo: Vector::ZERO,
            hi: Vector::ZERO,
        }
    }
}

/// The periodic copies of one list build: copy k is particle `owned + k` of the arrays, the
/// copy of particle `src[k]` shifted by `shift[k]` (padded to 3 components).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Copies {
    /// The number of owned particles: copy k is particle `owned + k`.
    pub owned: usize,
    /// The original of each copy (an owned index).
    pub src: Vec<u32>,
    /// The shift of each copy from its original (m), ±L_a along each wrapped axis.
    pub shift: Vec<[Real; 3]>,
}

impl<const D: usize> Periodic<D> {
    /// Periodic along the axes flagged in `axes`, over [lo_a, hi_a): an error unless every
    /// periodic axis has a finite, positive period.
    pub fn new(axes: [bool; D], lo: Vector<D>, hi: Vector<D>) -> Result<Self, String> {
        for k in 0..D {
            if axes[k] && !(lo[k].is_finite() && hi[k].is_finite() && hi[k] > lo[k]) {
                return Err(format!(
                    "periodic axis {}: the box [{}, {}] needs a finite upper bound above the lower",
                    ["x", "y", "z"][k],
                    lo[k],
                    hi[k]
                ));
            }
        }
        Ok(Periodic { axes, lo, hi })
    }

    /// True without a periodic axis.
    pub fn is_empty(&self) -> bool {
        !self.axes.iter().any(|&a| a)
    }

    /// The period along axis k (0 if the axis is not periodic).
    pub fn period(&self, k: usize) -> Real {
        if self.axes[k] {
            self.hi[k] - self.lo[k]
        } else {
            0.0
        }
    }

    /// An error unless every period is at least twice `band` (the kernel support plus the
    /// list's skin): a particle is then near one seam of an axis at most, and no pair needs
    /// two copies of the same particle.
    pub fn check_band(&self, band: Real) -> Result<(), String> {
        for k in 0..D {
            if self.axes[k] && self.period(k) < 2.0 * band {
                return Err(format!(
                    "the period along {} ({}) is shorter than twice the kernel support plus the \
                     neighbour list's skin ({}): make the box longer or the resolution finer",
                    ["x", "y", "z"][k],
                    self.period(k),
                    2.0 * band
                ));
            }
        }
        Ok(())
    }

    /// The unwrapped position r + Σ_a n_a L_a e_a of a particle at `x` with crossings `n`.
    #[inline]
    pub fn unwrapped(&self, x: Vector<D>, n: &[i32; D]) -> Vector<D> {
        let mut u = x;
        for k in 0..D {
            if self.axes[k] && n[k] != 0 {
                u[k] += n[k] as Real * self.period(k);
            }
        }
        u
    }

    /// Wrap the positions of all particles of `p` into [lo, hi) along the periodic axes,
    /// adding each wrap to the particle's crossing count (`p.wrap`, created here if empty).
    pub fn wrap(&self, p: &mut Particles<D>) {
        if self.is_empty() {
            return;
        }
        if p.wrap.len() != p.len() {
            p.wrap.resize(p.len(), [0; D]);
        }
        p.pos
            .par_iter_mut()
            .zip(p.wrap.par_iter_mut())
            .for_each(|(x, n)| {
                for k in 0..D {
                    if !self.axes[k] || (x[k] >= self.lo[k] && x[k] < self.hi[k]) {
                        continue;
                    }
                    let l = self.period(k);
                    let m = ((x[k] - self.lo[k]) / l).floor();
                    let mut y = x[k] - m * l;
                    let mut m = m as i32;
                    // (rounding can land on hi, or just below lo)
                    if y >= self.hi[k] {
                        y -= l;
                        m += 1;
                    }
                    if y < self.lo[k] {
                        y += l;
                        m -= 1;
                    }
                    x[k] = y;
                    n[k] += m;
                }
            });
    }

    /// The copies of the particles at `pos` (inside the box, [`Self::wrap`]) within `band` of a
    /// seam: for a particle near the low seam of axis a a copy shifted by +L_a, near the high
    /// seam by −L_a, and one copy for every non-empty set of such axes (corners). In particle
    /// order, then the sets in increasing bit order: the same for any thread count.
    pub fn copies(&self, pos: &[Vector<D>], band: Real) -> Copies {
        const CHUNK: usize = 1024;
        let parts: Vec<(Vec<u32>, Vec<[Real; 3]>)> = pos
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, xs)| {
                let (mut src, mut shift) = (Vec::new(), Vec::new());
                for (m, x) in xs.iter().enumerate() {
                    // the shift of each axis whose seam is near (0: none)
                    let mut s = [0.0; 3];
                    let mut near = 0u32;
                    for k in 0..D {
                        if !self.axes[k] {
                            continue;
                        }
                        if x[k] - self.lo[k] < band {
                            s[k] = self.period(k);
                            near |= 1 << k;
                        } else if self.hi[k] - x[k] <= band {
                            s[k] = -self.period(k);
                            near |= 1 << k;
                        }
                    }
                    for set in 1..8u32 {
                        if set & !near != 0 {
                            continue;
                        }
                        let mut v = [0.0; 3];
                        for k in 0..D {
                            if set >> k & 1 == 1 {
                                v[k] = s[k];
                            }
                        }
                        src.push((c * CHUNK + m) as u32);
                        shift.push(v);
                    }
                }
                (src, shift)
            })
            .collect();
        let mut out = Copies {
            owned: pos.len(),
            ..Default::default()
        };
        for (s, v) in parts {
            out.src.extend(s);
            out.shift.extend(v);
        }
        out
    }
}

impl Copies {
    /// The number of copies.
    pub fn len(&self) -> usize {
        self.src.len()
    }

    /// True if there is no copy.
    pub fn is_empty(&self) -> bool {
        self.src.is_empty()
    }

    /// Give the copies (the entries of `v` from `owned` on) their originals' values, then
    /// `shift(copy, by)` for the shift of each (positions; a no-op for the other fields).
    pub fn sync<T: Copy + Send + Sync>(
        &self,
        v: &mut [T],
        shift: impl Fn(&mut T, &[Real; 3]) + Sync,
    ) {
        let n = self.owned + self.src.len();
        if v.len() < n {
            return;
        }
        let (mine, theirs) = v.split_at_mut(self.owned);
        theirs[..self.src.len()]
            .par_iter_mut()
            .zip(self.src.par_iter().zip(self.shift.par_iter()))
            .for_each(|(c, (&s, by))| {
                *c = mine[s as usize];
                shift(c, by);
            });
    }

    /// Append the copies of the first `owned` particles of `p` to it (dropping any particle
    /// after those first): their state with the positions shifted, their ids and crossings.
    pub fn append<const D: usize>(&self, p: &mut Particles<D>) {
        p.truncate(self.owned);
        for (&s, by) in self.src.iter().zip(&self.shift) {
            let s = s as usize;
            p.push_from_self(s);
            let c = p.len() - 1;
            for k in 0..D {
                p.pos[c][k] += by[k];
            }
        }
    }

    /// Refresh the copies' state from their originals (positions shifted, velocities,
    /// densities; masses and ids do not change while the copies last).
    pub fn refresh<const D: usize>(&self, p: &mut Particles<D>) {
        self.sync(&mut p.pos, |x, by| {
            for k in 0..D {
                x[k] += by[k];
            }
        });
        self.sync(&mut p.vel, |_, _| {});
        self.sync(&mut p.rho, |_, _| {});
    }
}
