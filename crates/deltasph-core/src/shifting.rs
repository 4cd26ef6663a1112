//! Particle shifting: the δ⁺-SPH shift of Sun, Colagrossi, Marrone & Zhang (2017, CMAME 315,
//! 25–49) as a [`Correction`] after every step (docs/physics.md §16):
//! ```text
//! δr_i = −β Σ_j [1 + R (W_ij/W(Δx))^n] ∇_iW_ij V_j,   R = 0.2, n = 4,
//! β = CFL·Ma·(2h)² = (c0Δt/h)(U_max/c0)(2h)² = 4 h U_max Δt
//! ```
//! with Δt the step's actual time step and U_max the largest particle speed after it. The sum
//! runs over the fluid neighbours (periodic copies included, docs/physics.md §13) and the mirror
//! images of the walls (§9, §14: where they are at the step's end), so a wall's images push its
//! particles off it as a full kernel would.
//!
//! **Free surface** (Marrone et al. 2010, J. Comput. Phys. 229, 3652–3663): λ_i, the smallest
//! eigenvalue of L_i⁻¹ = Σ_j r_ji ⊗ ∇_iW_ij V_j (≈ 1 in the bulk, ≈ ½ on a flat surface at
//! h/Δx = 2), sorts the particles: λ_i < [`LAMBDA_SURFACE`]: on the surface, no shift;
//! λ_i < [`LAMBDA_BULK`]: near it, only the tangential part (I − n_i⊗n_i)δr_i, with n_i the unit
//! vector of −L_i Σ_j ∇_iW_ij V_j (the renormalized gradient of the kernel sum, pointing out of
//! the fluid); otherwise the whole shift.
//!
//! **Walls**: a shift never takes a particle behind a wall: along each wall's normal, a shift
//! towards the wall is cut to half the particle's distance from it (at the step's end).
//!
//! **Energy.** Velocity and density are not re-interpolated, so the shift changes E_p only:
//! ΔE_p = −Σ_i m_i (φ(r_i + δr_i) − φ(r_i)), booked as Q_shift += −ΔE_p, so E_tot is unchanged
//! by the shift (zero without a body force).
//!
//! Each particle's shift is a sum over its neighbours in the list's order, independent of the
//! others, and ΔE_p an exact sum: the same bits for any thread count.

use crate::correction::{Context, Correction};
use crate::energy::Heat;
use crate::exact::ExactSum;
use crate::math::{Matrix, Real, Vector};
use crate::walls::Walls;
use rayon::prelude::*;

/// R of the anti-clumping term.
pub const R: Real = 0.2;
/// Its exponent n.
pub const N: i32 = 4;
/// β = COEFFICIENT · h U_max Δt: the paper's CFL·Ma·(2h)² with CFL = c0Δt/h, Ma = U_max/c0.
pub const COEFFICIENT: Real = 4.0;
/// λ below which a particle is on the free surface (no shift).
pub const LAMBDA_SURFACE: Real = 0.55;
/// λ below which a particle is near the free surface (the tangential part only).
pub const LAMBDA_BULK: Real = 0.9;

/// The shifting scheme of a run (the cases' key `shifting`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shifting {
    /// No shifting (the paper's scheme).
    #[default]
    Off,
    /// The δ⁺-SPH shift (Sun et al. 2017).
    DeltaPlus,
    /// The δ⁺ shift with the first-order Taylor correction of ρ and u to the shifted position
    /// (ρ_i += ∇ρ_i·δr_i, u_i += (∇u_i)δr_i): the change of E_k and E_C it makes is booked in
    /// Q_shift too.
    DeltaPlusTaylor,
}

impl Shifting {
    /// Its correction for the lattice spacing `dx` and β/(h U_max Δt) = `coefficient` (None: off).
    pub fn correction<const D: usize>(
        self,
        dx: Real,
        coefficient: Real,
    ) -> Option<Box<dyn Correction<D>>> {
        match self {
            Shifting::Off => None,
            Shifting::DeltaPlus => Some(Box::new(DeltaPlus {
                dx,
                coefficient,
                taylor: false,
            })),
            Shifting::DeltaPlusTaylor => Some(Box::new(DeltaPlus {
                dx,
                coefficient,
                taylor: true,
            })),
        }
    }
}

/// The δ⁺ shift for the lattice spacing Δx (W(Δx) of the anti-clumping term).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaPlus {
    /// The lattice spacing Δx (m) of the anti-clumping term's W(Δx) (docs/physics.md §16).
    pub dx: Real,
    /// β over h U_max Δt (default [`COEFFICIENT`]).
    pub coefficient: Real,
    /// The first-order Taylor correction of ρ and u to the shifted position.
    pub taylor: bool,
}

impl DeltaPlus {
    /// The δ⁺ shift for the lattice spacing `dx` (m) with the default coefficient
    /// [`COEFFICIENT`] and no Taylor correction.
    pub fn new(dx: Real) -> Self {
        DeltaPlus {
            dx,
            coefficient: COEFFICIENT,
            taylor: false,
        }
    }
}

/// What one particle's neighbour sums give: the shift's sum Σ [1 + R(W/W(Δx))^n] ∇W V, the
/// kernel-sum gradient Σ ∇W V and L⁻¹.
struct Sums<const D: usize> {
    shift: Vector<D>,
    grad: Vector<D>,
    linv: Matrix<D>,
    /// The Taylor correction's sums over the fluid neighbours only (no images): L⁻¹,
    /// Σ (ρ_j − ρ_i)∇W V and per velocity component Σ (u_j − u_i)_k ∇W V.
    fluid_linv: Matrix<D>,
    d_rho: Vector<D>,
    d_u: [Vector<D>; D],
}

impl DeltaPlus {
    /// The shift of a particle at `xi` (before β and the surface rule) from its fluid
    /// neighbours `nb` (positions `pos`, volumes `vol`) and their images through `walls`.
    #[allow(clippy::too_many_arguments)]
    fn sums<const D: usize>(
        &self,
        kernel: &crate::kernel::Wendland<D>,
        walls: &Walls,
        prm: &crate::boundary::ImageParams<D>,
        i: usize,
        nb: impl Iterator<Item = u32>,
        pos: &[Vector<D>],
        vol: &[Real],
        field: Option<(&[Vector<D>], &[Real])>,
    ) -> Sums<D> {
        let (support, w_dx) = (kernel.support(), kernel.w(self.dx));
        let xi = pos[i];
        let mut s = Sums {
            shift: Vector::ZERO,
            grad: Vector::ZERO,
            linv: Matrix::ZERO,
            fluid_linv: Matrix::ZERO,
            d_rho: Vector::ZERO,
            d_u: [Vector::ZERO; D],
        };
        let mut add = |xj: Vector<D>, vj: Real, j: Option<usize>| {
            let r_ji = xj - xi;
            let r = r_ji.norm();
            if r >= support || r == 0.0 {
                return;
            }
            let g = r_ji * kernel.f(r); // ∇_iW_ij
            let q = kernel.w(r) / w_dx;
            s.shift += g * ((1.0 + R * q.powi(N)) * vj);
            s.grad += g * vj;
            s.linv.add_scaled(&r_ji.outer(g), vj);
            if let (Some(j), Some((vel, rho))) = (j, field) {
                s.fluid_linv.add_scaled(&r_ji.outer(g), vj);
                s.d_rho += g * ((rho[j] - rho[i]) * vj);
                for k in 0..D {
                    s.d_u[k] += g * ((vel[j][k] - vel[i][k]) * vj);
                }
            }
        };
        let image = |add: &mut dyn FnMut(Vector<D>, Real, Option<usize>), j: usize| {
            let near = walls.near(&pos[j].0, support);
            walls.for_each_set(near, |set| {
                let im = walls.image(set, pos[j], Vector::ZERO, Vector::ZERO, prm);
                add(im.x, vol[j], None);
            });
        };
        for j in nb {
            let j = j as usize;
            if j == i {
                continue;
            }
            add(pos[j], vol[j], Some(j));
            if !walls.is_empty() {
                image(&mut add, j);
            }
        }
        if !walls.is_empty() {
            image(&mut add, i);
        }
        s
    }
}

impl<const D: usize> Correction<D> for DeltaPlus {
    fn name(&self) -> &str {
        if self.taylor {
            "delta_plus_taylor shifting"
        } else {
            "delta_plus shifting"
        }
    }

    fn books(&self) -> &'static [&'static str] {
        &["Q_shift"]
    }

    fn apply(&self, cx: &mut Context<'_, '_, D>) -> Result<Heat, String> {
        let phys = cx.phys;
        if !phys.boundaries.ghosts.solids.is_empty() {
            // the shift's sums see the wall images, not the ghosts (docs/physics.md §16)
            return Err("particle shifting beside solids of ghost particles is not supported:                         use planar walls, or shifting = \"off\""
                .to_string());
        }
        let owned = cx.owned;
        let p = &mut *cx.particles;
        // the neighbours' positions now (periodic copies shifted; a distributed run's halo)
        cx.scope
            .sync_state((&mut p.pos[..], &mut p.vel[..], &mut p.rho[..]));
        cx.nb
            .ensure(phys, &p.pos, cx.scope)
            .map_err(|e| format!("the neighbour list: {e}"))?;
        let mut u_max = [(0..owned).map(|i| p.vel[i].norm()).fold(0.0, Real::max)];
        cx.scope.comm.max(&mut u_max);
        let h = phys.kernel.h();
        let beta = self.coefficient * h * u_max[0] * cx.dt;
        if !beta.is_finite() {
            return Err(format!("β = {beta} (U_max = {}, Δt = {})", u_max[0], cx.dt));
        }
        let vol: Vec<Real> = (0..p.len()).map(|i| p.mass[i] / p.rho[i]).collect();
        let walls = phys.boundaries.walls.at(cx.t);
        let prm = crate::boundary::ImageParams {
            g: Vector::ZERO,
            rho0: phys.rho0,
            c0: phys.c0,
            support: phys.kernel.support(),
            kernel: phys.kernel,
            t: cx.t,
            nu: phys.nu(),
        };
        let list = &*cx.nb.list;
        let (pos, field) = (&p.pos, self.taylor.then_some((&p.vel[..], &p.rho[..])));
        // per particle its shift and (Taylor) the changes of u and ρ
        let shifts: Vec<(Vector<D>, Vector<D>, Real)> = (0..owned)
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                let s = self.sums(
                    &phys.kernel,
                    &walls,
                    &prm,
                    i,
                    list.of(i).into_iter(),
                    pos,
                    &vol,
                    field,
                );
                let none = (Vector::ZERO, Vector::ZERO, 0.0);
                let mut dr = s.shift * (-beta);
                let lambda = s.linv.min_eigenvalue_sym();
                if lambda < LAMBDA_SURFACE {
                    return none;
                }
                if lambda < LAMBDA_BULK {
                    let n = match s.linv.inverse() {
                        Some(l) => l.mul_vec(s.grad) * -1.0,
                        None => return none,
                    };
                    let nn = n.norm();
                    if nn > 0.0 {
                        let n = n * (1.0 / nn);
                        dr -= n * dr.dot(n);
                    }
                }
                // never behind a wall: towards a wall at most half the distance to it
                for w in &walls.walls {
                    let d = w.distance(&pos[i].0);
                    let toward = dr[w.axis] * w.normal_sign();
                    if d > 0.0 && toward > 0.5 * d {
                        dr[w.axis] = 0.5 * d * w.normal_sign();
                    } else if d <= 0.0 && toward > 0.0 {
                        dr[w.axis] = 0.0;
                    }
                }
                // the renormalized gradients ∇f = L Σ (f_j − f_i)∇W V (first order wherever L
                // is regular, near walls and the surface too)
                let (mut du, mut drho) = (Vector::ZERO, 0.0);
                if self.taylor
                    && let Some(l) = s.fluid_linv.inverse()
                {
                    drho = l.mul_vec(s.d_rho).dot(dr);
                    for k in 0..D {
                        du[k] = l.mul_vec(s.d_u[k]).dot(dr);
                    }
                }
                (dr, du, drho)
            })
            .collect();
        // ΔE_p, and with the Taylor correction ΔE_k and ΔE_C
        let mut de: [ExactSum; 3] = Default::default();
        let e_c = |rho: Real| {
            let mut e = crate::energy::compressible_energy_density(phys.c0, phys.rho0, rho);
            if phys.p_b != 0.0 {
                e += phys.p_b * (1.0 / phys.rho0 - 1.0 / rho);
            }
            e
        };
        for (i, (dr, du, drho)) in shifts.iter().enumerate() {
            let x = p.pos[i];
            let y = x + *dr;
            let m = p.mass[i];
            if !matches!(phys.body, crate::body_force::BodyForce::None) {
                // ΔE_p = −m(φ(y) − φ(x)) (a difference: the periodic unwrapping cancels)
                de[0].add(-m * (phys.body.potential(y) - phys.body.potential(x)));
            }
            p.pos[i] = y;
            if self.taylor {
                let (u, rho) = (p.vel[i], p.rho[i]);
                p.vel[i] = u + *du;
                p.rho[i] = rho + drho;
                de[1].add(0.5 * m * (p.vel[i].norm2() - u.norm2()));
                de[2].add(m * (e_c(p.rho[i]) - e_c(rho)));
            }
        }
        cx.scope.comm.sum_exact(&mut de);
        Ok(Heat {
            p_shift: -(de[0].value() + de[1].value() + de[2].value()),
            ..Default::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::Boundaries;
    use crate::comm::Scope;
    use crate::integrate::Neighbors;
    use crate::kernel::Wendland;
    use crate::neighbors::NeighborList;
    use crate::particles::Particles;
    use crate::scheme::{BodyForce, Form, Physics};
    use crate::walls::{Slip, Wall};

    #[test]
    fn the_coefficient_is_the_papers_cfl_ma_2h_squared() {
        // CFL·Ma·(2h)² with CFL = c0Δt/h, Ma = U/c0, for any c0
        let (h, u, dt, c0) = (0.04, 1.3, 1e-3, 17.0);
        let paper = (c0 * dt / h) * (u / c0) * (2.0 * h) * (2.0 * h);
        assert!((COEFFICIENT * h * u * dt - paper).abs() < 1e-15 * paper);
    }

    const DX: Real = 0.1;

    fn phys(body: BodyForce<2>, walls: Vec<Wall>) -> Physics<2> {
        Physics {
            form: Form::Delta,
            kernel: Wendland::new(2.0 * DX),
            c0: 10.0,
            rho0: 1.0,
            delta: 0.1,
            mu: 0.0,
            viscous_form: Default::default(),
            p_b: 0.0,
            body,
            boundaries: Boundaries::with_walls(crate::walls::Walls::new(walls)),
        }
    }

    /// An n × n block of the lattice on [0, nΔx)², every particle moving at (1, 0) (U_max = 1),
    /// positions displaced by `amp`Δx times a deterministic pseudo-random number in [−1, 1].
    fn block(n: usize, amp: Real) -> Particles<2> {
        let mut p = Particles::default();
        let mut seed: u64 = 0x9e3779b97f4a7c15;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as Real / (1u64 << 53) as Real * 2.0 - 1.0
        };
        for i in 0..n {
            for j in 0..n {
                let x = Vector([
                    (i as Real + 0.5 + amp * rnd()) * DX,
                    (j as Real + 0.5 + amp * rnd()) * DX,
                ]);
                p.push(x, Vector([1.0, 0.0]), 1.0, DX * DX);
            }
        }
        p
    }

    /// One application of the plain δ⁺ shift to `p` with Δt = `dt`; returns the heat.
    fn shift(p: &mut Particles<2>, ph: &Physics<2>, dt: Real, threads: usize) -> Heat {
        shift_with(&DeltaPlus::new(DX), p, ph, dt, threads)
    }

    /// One application of the correction `c` to `p` with Δt = `dt`; returns the heat.
    fn shift_with(
        c: &DeltaPlus,
        p: &mut Particles<2>,
        ph: &Physics<2>,
        dt: Real,
        threads: usize,
    ) -> Heat {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut list = NeighborList::build(&p.pos, ph.kernel.support(), 0.3 * ph.h()).unwrap();
            let mut nb = Neighbors {
                list: &mut list,
                skin: 0.3 * ph.h(),
                keys: None,
            };
            let owned = p.len();
            let mut cx = Context {
                phys: ph,
                particles: p,
                owned,
                scope: Scope::alone(owned),
                nb: &mut nb,
                t: 0.0,
                dt,
            };
            c.apply(&mut cx).unwrap()
        })
    }

    /// RMS over the particles at least 3h from the block's edges of h²|Σ_j ∇_iW_ij V_j|: zero
    /// on the regular lattice, the disorder the shift removes.
    fn disorder(p: &Particles<2>, ph: &Physics<2>, n: usize) -> Real {
        let (lo, hi) = (6.0 * DX, (n as Real - 6.0) * DX);
        let (mut s, mut c) = (0.0, 0);
        for i in 0..p.len() {
            let x = p.pos[i];
            if x[0] < lo || x[0] > hi || x[1] < lo || x[1] > hi {
                continue;
            }
            let mut g = Vector::<2>::ZERO;
            for j in 0..p.len() {
                if j != i {
                    g += ph.kernel.grad_i(p.pos[j] - x) * (p.mass[j] / p.rho[j]);
                }
            }
            s += (g * (ph.h() * ph.h())).norm2();
            c += 1;
        }
        (s / c as Real).sqrt()
    }

    #[test]
    fn a_perturbed_lattice_relaxes_and_the_surface_stays_put() {
        let n = 24;
        let ph = phys(BodyForce::None, vec![]);
        let mut p = block(n, 0.2);
        let d0 = disorder(&p, &ph, n);
        // Δt = 0.5 h/(c0 + U) (the viscous benchmarks' CFL): β = 4hUΔt = 0.036 h²; a displaced
        // particle's restoring sum is 0.52 ε/h² on the lattice, so each shift removes ~2% of
        // a lone displacement: 200 shifts, ~4 e-folds of it
        let dt = 0.5 * ph.h() / 11.0;
        // on the regular lattice, the outer row (λ ≈ ½ < 0.55) and the row below it (λ < 0.9,
        // whose shift is normal to the surface there, so its tangential part is 0) stay where
        // the kernel sees one edge only (at least 4Δx = 2h from the others; near a corner the
        // second row's shift is not normal to n); the rows below them are pushed out towards
        // the surface
        let mut reg = block(n, 0.0);
        let lattice = reg.clone();
        shift(&mut reg, &ph, dt, 2);
        let (mut still, mut moved) = (0, 0);
        for i in 0..reg.len() {
            let x = lattice.pos[i];
            let edge = |k: usize| x[k].min(n as Real * DX - x[k]);
            let (near, far) = (edge(0).min(edge(1)), edge(0).max(edge(1)));
            let d = (reg.pos[i] - x).norm();
            if near < 2.0 * DX && far > 4.0 * DX {
                assert!(d < 1e-12 * DX, "edge particle {i} at {x:?} moved by {d:e}");
                still += 1;
            } else if near > 2.0 * DX && near < 3.0 * DX && d > 1e-6 * DX {
                moved += 1;
            }
        }
        assert_eq!(still, 8 * n - 64);
        assert!(moved > 0);
        for _ in 0..50 {
            shift(&mut p, &ph, dt, 2);
        }
        let d50 = disorder(&p, &ph, n);
        // measured 1.24e-2 → 2.66e-4 (the higher modes relax faster than a lone displacement);
        // it then stays at that level (the block's edges)
        assert!(d50 < 0.05 * d0, "disorder {d0:e} → {d50:e}");
        for _ in 0..50 {
            shift(&mut p, &ph, dt, 2);
        }
        let d100 = disorder(&p, &ph, n);
        assert!(d100 < 1.2 * d50, "disorder {d50:e} → {d100:e}");
    }

    /// The shift of every particle by the formula of the module doc, summed over all pairs
    /// and all mirror images (through the floor y = 0, the wall x = 0 and both) without the
    /// neighbour list: the reference the correction is checked against.
    fn brute_force(p: &Particles<2>, ph: &Physics<2>, dt: Real) -> Vec<Vector<2>> {
        let k = &ph.kernel;
        let h = k.h();
        let u_max = p.vel.iter().map(|v| v.norm()).fold(0.0, Real::max);
        let beta = 4.0 * h * u_max * dt;
        let w_dx = k.w(DX);
        let images = |x: Vector<2>| {
            [
                x,
                Vector([x[0], -x[1]]),
                Vector([-x[0], x[1]]),
                Vector([-x[0], -x[1]]),
            ]
        };
        (0..p.len())
            .map(|i| {
                let xi = p.pos[i];
                let (mut s, mut g, mut b) = (Vector::<2>::ZERO, Vector::<2>::ZERO, [[0.0; 2]; 2]);
                for j in 0..p.len() {
                    let vj = p.mass[j] / p.rho[j];
                    for (m, xj) in images(p.pos[j]).into_iter().enumerate() {
                        if m == 0 && j == i {
                            continue;
                        }
                        let r_ji = xj - xi;
                        let r = r_ji.norm();
                        if r >= k.support() {
                            continue;
                        }
                        let f = -k.dw_dr(r) / r;
                        let q = k.w(r) / w_dx;
                        s += r_ji * (f * (1.0 + 0.2 * q.powi(4)) * vj);
                        g += r_ji * (f * vj);
                        for a in 0..2 {
                            for c in 0..2 {
                                b[a][c] += r_ji[a] * r_ji[c] * f * vj;
                            }
                        }
                    }
                }
                let mut dr = s * (-beta);
                let tr = 0.5 * (b[0][0] + b[1][1]);
                let d = 0.5 * (b[0][0] - b[1][1]);
                let lambda = tr - (d * d + b[0][1] * b[0][1]).sqrt();
                if lambda < 0.55 {
                    return Vector::ZERO;
                }
                if lambda < 0.9 {
                    let det = b[0][0] * b[1][1] - b[0][1] * b[1][0];
                    let n = Vector([
                        -(b[1][1] * g[0] - b[0][1] * g[1]) / det,
                        -(-b[1][0] * g[0] + b[0][0] * g[1]) / det,
                    ]);
                    let n = n * (1.0 / n.norm());
                    dr -= n * dr.dot(n);
                }
                for a in 0..2 {
                    // the walls x = 0 and y = 0: towards one at most half the distance to it
                    if -dr[a] > 0.5 * xi[a] {
                        dr[a] = -0.5 * xi[a];
                    }
                }
                dr
            })
            .collect()
    }

    #[test]
    fn the_shift_is_the_brute_force_sum_over_pairs_and_images() {
        let ph = phys(
            BodyForce::None,
            vec![Wall::low(1, 0.0, Slip::No), Wall::low(0, 0.0, Slip::No)],
        );
        let mut p = block(16, 0.25);
        // a particle pressed onto the floor (its shift towards it is cut)
        p.pos[3] = Vector([3.5 * DX, 0.05 * DX]);
        let before = p.clone();
        let dt = 0.2;
        let want = brute_force(&before, &ph, dt);
        shift(&mut p, &ph, dt, 2);
        let (mut bulk, mut cut, mut big) = (0, 0, 0.0);
        for i in 0..p.len() {
            let got = p.pos[i] - before.pos[i];
            let e = (got - want[i]).norm();
            assert!(e < 1e-12 * DX, "particle {i}: {got:?} vs {:?}", want[i]);
            big = want[i].norm().max(big);
            let x = before.pos[i];
            if x[0] > 4.0 * DX && x[0] < 12.0 * DX && x[1] < 12.0 * DX && got.norm() > 0.0 {
                bulk += 1;
            }
            if (got[0] + 0.5 * x[0]).abs() < 1e-15 || (got[1] + 0.5 * x[1]).abs() < 1e-15 {
                cut += 1;
            }
        }
        // the test sees shifts of every kind: whole ones near the walls and cut ones
        assert!(
            bulk > 50 && cut > 0 && big > 0.01 * DX,
            "{bulk} {cut} {big:e}"
        );
    }

    #[test]
    fn the_same_bits_for_any_thread_count() {
        let ph = phys(BodyForce::None, vec![]);
        let (mut a, mut b) = (block(20, 0.2), block(20, 0.2));
        for _ in 0..5 {
            shift(&mut a, &ph, 0.01, 1);
            shift(&mut b, &ph, 0.01, 2);
        }
        assert!(
            a.pos
                .iter()
                .zip(&b.pos)
                .all(|(x, y)| x.0.map(f64::to_bits) == y.0.map(f64::to_bits))
        );
        assert_ne!(a.pos, block(20, 0.2).pos);
    }

    #[test]
    fn near_the_surface_only_the_tangential_part_and_never_behind_a_wall() {
        // a floor at y = 0 and a free surface at the top of the block: the particles 1–3
        // rows below the surface shift only along it; nobody crosses the floor
        let n = 20;
        let ph = phys(
            BodyForce::None,
            vec![Wall::low(1, 0.0, Slip::No), Wall::low(0, 0.0, Slip::No)],
        );
        let mut p = block(n, 0.2);
        // one particle pressed onto the floor by a neighbour just above it
        p.pos[5] = Vector([5.5 * DX, 0.02 * DX]);
        p.pos[6] = Vector([5.5 * DX, 0.3 * DX]);
        let before = p.clone();
        for _ in 0..50 {
            shift(&mut p, &ph, 0.05, 2);
            assert!(
                p.pos.iter().all(|x| x[0] > 0.0 && x[1] > 0.0),
                "a particle behind a wall"
            );
        }
        let ph1 = phys(
            BodyForce::None,
            vec![Wall::low(1, 0.0, Slip::No), Wall::low(0, 0.0, Slip::No)],
        );
        let mut q = before.clone();
        shift(&mut q, &ph1, 0.05, 1);
        // the row below the top one (λ between 0.55 and 0.9) moves along the surface: its normal part, which would push it out through the surface,
        // is removed (measured Σ|Δy| = 0.09 Σ|Δx| over that row; the normal n_i is the
        // renormalized kernel-sum gradient's, tilted by the perturbation, so Δy is not 0)
        let (mut tangential, mut sx, mut sy) = (0, 0.0, 0.0);
        for i in 0..q.len() {
            let (x, y) = (before.pos[i][0], before.pos[i][1]);
            let (dx, dy) = (q.pos[i][0] - x, q.pos[i][1] - y);
            if y > (n as Real - 2.0) * DX && y < (n as Real - 1.0) * DX && x > 3.0 * DX {
                sx += dx.abs();
                sy += dy.abs();
                tangential += 1;
            }
        }
        assert!(sy < 0.25 * sx, "Σ|Δy| = {sy:e}, Σ|Δx| = {sx:e}");
        assert!(tangential > 0, "no tangential shift near the surface");
    }

    #[test]
    fn the_taylor_correction_carries_a_linear_field_and_books_its_energy() {
        // u = (0.3 + 2y, −x), ρ = 1 + 0.01x: after the shift, each particle's corrected u and
        // ρ are the field's at its new position (first-order consistent gradients), and
        // Q_shift = −(ΔE_k + ΔE_C) (no body force)
        let ph = phys(BodyForce::None, vec![]);
        let mut p = block(16, 0.2);
        let u = |x: Vector<2>| Vector([0.3 + 2.0 * x[1], -x[0]]);
        let rho = |x: Vector<2>| 1.0 + 0.01 * x[0];
        for i in 0..p.len() {
            p.vel[i] = u(p.pos[i]);
            p.rho[i] = rho(p.pos[i]);
        }
        let energy = |p: &Particles<2>| -> Real {
            (0..p.len())
                .map(|i| {
                    let e_c = crate::energy::compressible_energy_density(10.0, 1.0, p.rho[i]);
                    p.mass[i] * (0.5 * p.vel[i].norm2() + e_c)
                })
                .sum()
        };
        let before = p.clone();
        let (e0, c) = (
            energy(&p),
            DeltaPlus {
                taylor: true,
                ..DeltaPlus::new(DX)
            },
        );
        let heat = shift_with(&c, &mut p, &ph, 0.2, 2);
        let mut moved = 0;
        for i in 0..p.len() {
            let d = (p.pos[i] - before.pos[i]).norm();
            if d == 0.0 {
                continue;
            }
            moved += 1;
            let e_u = (p.vel[i] - u(p.pos[i])).norm();
            let e_r = (p.rho[i] - rho(p.pos[i])).abs();
            assert!(
                e_u < 1e-12 && e_r < 1e-14,
                "particle {i}: |Δu| {e_u:e}, |Δρ| {e_r:e}"
            );
        }
        assert!(moved > 100, "{moved}");
        let de = energy(&p) - e0;
        assert!(de != 0.0);
        assert!(
            (heat.p_shift + de).abs() < 1e-12 * e0,
            "{} vs {de}",
            heat.p_shift
        );
    }

    #[test]
    fn q_shift_is_minus_the_change_of_e_p() {
        let g = Vector([0.0, -1.0]);
        let ph = phys(
            BodyForce::Gravity { g },
            vec![Wall::low(1, 0.0, Slip::Free)],
        );
        let mut p = block(16, 0.2);
        let e_p =
            |p: &Particles<2>| -> Real { (0..p.len()).map(|i| -p.mass[i] * g.dot(p.pos[i])).sum() };
        let e0 = e_p(&p);
        let heat = shift(&mut p, &ph, 0.05, 2);
        let de = e_p(&p) - e0;
        assert!(de != 0.0);
        assert!(
            (heat.p_shift + de).abs() < 1e-12 * e0.abs(),
            "{} vs {de}",
            heat.p_shift
        );
    }
}
