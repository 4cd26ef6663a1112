//! The straightforward scalar form of the two passes, one neighbour at a time: the reference the
//! vectorized passes of `scheme::passes` are tested against (crates/deltasph-core/tests/integration/scheme.rs), and the readable
//! statement of every term. Not used by the solver's passes; [`Physics::wall_forces`] (the force
//! on each wall, at output rows only) is built on its image terms.

use super::terms;
use super::{
    DIFF_COMPUTE, DIFF_FROZEN, DIFF_OFF, Diffusion, Form, Physics, RENORMALIZATION_GUARD, StageOut,
    State, ViscousForm, viscous_k,
};
use crate::math::{Matrix, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

impl<const D: usize> Physics<D> {
    /// Reference for [`Physics::renormalized_gradient`]. Pass A of δ-SPH (eq 5): the renormalized density gradient
    /// ⟨∇ρ⟩^L_i = L_i Σ_j (ρ_j − ρ_i) ∇_iW_ij V_j,  L_i = [Σ_j r_ji ⊗ ∇_iW_ij V_j]⁻¹,
    /// with L_i = I where L_i⁻¹ is degenerate ([`RENORMALIZATION_GUARD`]).
    /// Returns the number of pairs inside the support.
    pub fn reference_renormalized_gradient(
        &self,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        out: &mut [Vector<D>],
    ) -> u64 {
        let s2 = self.kernel.support().powi(2);
        let pairs: u64 = out
            .par_iter_mut()
            .enumerate()
            .map(|(i, g)| {
                let (ri, rhoi) = (st.pos[i], st.rho[i]);
                let mut linv = Matrix::<D>::ZERO;
                let mut raw = Vector::<D>::ZERO;
                let mut n = 0u64;
                for j in nb.of(i) {
                    let j = j as usize;
                    let rji = st.pos[j] - ri;
                    let r2 = rji.norm2();
                    if r2 >= s2 {
                        continue;
                    }
                    n += 1;
                    let fv = self.kernel.f(r2.sqrt()) * st.mass[j] / st.rho[j];
                    linv.add_scaled(&rji.outer(rji), fv);
                    raw += rji * ((st.rho[j] - rhoi) * fv);
                }
                // the wall images join L_i and the gradient like any neighbour
                self.reference_images(i, nb, st, &[], 0.0, |im| {
                    let rki = im.x - ri;
                    let r2 = rki.norm2();
                    if r2 >= s2 {
                        return;
                    }
                    n += 1;
                    let fv = self.kernel.f(r2.sqrt()) * im.vol;
                    linv.add_scaled(&rki.outer(rki), fv);
                    raw += rki * ((im.rho - rhoi) * fv);
                });
                *g = if linv.min_eigenvalue_sym() < RENORMALIZATION_GUARD {
                    raw
                } else {
                    match linv.inverse() {
                        Some(l) => l.mul_vec(raw),
                        None => raw,
                    }
                };
                n
            })
            .sum();
        pairs
    }

    /// Reference for [`Physics::stage`]. Pass B: the rates of one stage and the per-particle powers.
    pub fn reference_stage(
        &self,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        diffusion: Diffusion<'_, D>,
        out: &mut [StageOut<D>],
    ) -> u64 {
        let visc = self.mu > 0.0;
        let diffusion = if self.has_diffusion() {
            diffusion
        } else {
            Diffusion::Off
        };
        macro_rules! go {
            ($form:expr, $diff:expr, $visc:expr, $g:expr, $d:expr) => {
                out.par_iter_mut()
                    .enumerate()
                    .map(|(i, o)| {
                        let (v, n) = self.reference_particle::<{ $form }, { $diff }, { $visc }>(
                            i, nb, st, $g, $d,
                        );
                        *o = v;
                        n as u64
                    })
                    .sum()
            };
        }
        let empty_g: &[Vector<D>] = &[];
        let empty_d: &[Real] = &[];
        let delta_form = self.form == Form::Delta;
        match (delta_form, diffusion, visc) {
            (false, _, false) => go!(false, DIFF_OFF, false, empty_g, empty_d),
            (false, _, true) => go!(false, DIFF_OFF, true, empty_g, empty_d),
            (true, Diffusion::Off, false) => go!(true, DIFF_OFF, false, empty_g, empty_d),
            (true, Diffusion::Off, true) => go!(true, DIFF_OFF, true, empty_g, empty_d),
            (true, Diffusion::Compute(g), false) => go!(true, DIFF_COMPUTE, false, g, empty_d),
            (true, Diffusion::Compute(g), true) => go!(true, DIFF_COMPUTE, true, g, empty_d),
            (true, Diffusion::Frozen(d), false) => go!(true, DIFF_FROZEN, false, empty_g, d),
            (true, Diffusion::Frozen(d), true) => go!(true, DIFF_FROZEN, true, empty_g, d),
        }
    }

    /// One particle of the stage pass. Every term cites docs/physics.md §3 / the paper's equations.
    #[inline(always)]
    fn reference_particle<const DELTA_FORM: bool, const DIFF: u8, const VISC: bool>(
        &self,
        i: usize,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        grad: &[Vector<D>],
        frozen: &[Real],
    ) -> (StageOut<D>, u32) {
        let s2 = self.kernel.support().powi(2);
        let k_visc = viscous_k(D);
        let eta2 = 0.01 * self.kernel.h() * self.kernel.h();
        let (ri, ui, rhoi) = (st.pos[i], st.vel[i], st.rho[i]);
        let pi = self.pressure(rhoi);
        let pi_rho2 = pi / (rhoi * rhoi);
        let gi = if DIFF == DIFF_COMPUTE {
            grad[i]
        } else {
            Vector::ZERO
        };
        let mut div = 0.0; // δ form: Σ u_ji·∇W V_j; standard: Σ m_j u_ji·∇W
        let mut ap = Vector::<D>::ZERO; // pressure sum
        let mut av = Vector::<D>::ZERO; // Σ π_ij ∇_iW_ij V_j
        let mut dsum = 0.0; // Σ ψ_ji F_ij V_j
        let mut max_pi: Real = 0.0;
        let mut pairs = 0u32;
        for j in nb.of(i) {
            let j = j as usize;
            let rji = st.pos[j] - ri;
            let r2 = rji.norm2();
            if r2 >= s2 {
                continue;
            }
            pairs += 1;
            let f = self.kernel.f(r2.sqrt());
            let gw = rji * f; // ∇_iW_ij = F_ij r_ji (§1)
            let uji = st.vel[j] - ui;
            let (rhoj, mj) = (st.rho[j], st.mass[j]);
            let vj = mj / rhoj;
            let pj = self.pressure(rhoj);
            let ugw = uji.dot(gw);
            if DELTA_FORM {
                div += terms::continuity_delta(ugw, vj);
                ap += terms::momentum_delta(gw, pj, pi, vj);
            } else {
                div += terms::continuity_standard(mj, ugw);
                ap += terms::momentum_standard(gw, mj, pj, rhoj, pi_rho2);
            }
            if VISC {
                let ur = uji.dot(rji);
                av += self.viscous_sum(gw, f, uji, ur, r2, vj);
                max_pi = max_pi.max(terms::viscous_bound(k_visc, ur, r2, eta2));
            }
            if DIFF == DIFF_COMPUTE {
                let psi = terms::psi(rhoj, rhoi, gi, grad[j], rji);
                dsum += terms::diffusion(psi, f, vj);
            }
        }
        // the wall images (docs/physics.md §9), their share of the rates kept apart
        let mut div_w = 0.0;
        let mut ap_w = Vector::<D>::ZERO;
        let mut av_w = Vector::<D>::ZERO;
        // (moving walls, at t = 0: Σ_k a_ik·ū_k, docs/physics.md §14)
        let moving = self.boundaries.walls.any_moving();
        let walls0 = moving.then(|| self.boundaries.walls.at(0.0));
        let mut wall_work = 0.0;
        self.reference_images(i, nb, st, grad, 0.0, |im| {
            let Some(t) = self.image_terms::<DELTA_FORM, VISC>(ri, ui, rhoi, pi, &im) else {
                return;
            };
            if let Some(w) = &walls0 {
                let a_p = if DELTA_FORM {
                    t.ap * (-1.0 / rhoi)
                } else {
                    -t.ap
                };
                let a = if VISC {
                    a_p + t.av * self.viscous_scale(rhoi)
                } else {
                    a_p
                };
                wall_work += a.dot(w.set_velocity::<D>(im.set));
            }
            pairs += 1;
            div_w += t.div;
            ap_w += t.ap;
            if VISC {
                av_w += t.av;
                max_pi = max_pi.max(t.max_pi);
            }
            if DIFF == DIFF_COMPUTE {
                let psi = terms::psi(im.rho, rhoi, gi, im.grad, t.r);
                dsum += terms::diffusion(psi, t.f, im.vol);
            }
        });
        let (drho_wall, acc_pw) = if DELTA_FORM {
            (-rhoi * div_w, ap_w * (-1.0 / rhoi))
        } else {
            (-div_w, -ap_w)
        };
        let acc_wall = if VISC {
            acc_pw + av_w * self.viscous_scale(rhoi)
        } else {
            acc_pw
        };
        // 𝒟_i = 2 Σ_j ψ_ji F_ij V_j (eq 4, Σ over j)
        let d_i = match DIFF {
            DIFF_COMPUTE => 2.0 * dsum,
            DIFF_FROZEN => frozen[i],
            _ => 0.0,
        };
        let dhc = self.delta * self.kernel.h() * self.c0;
        let acc_visc = if VISC {
            av * self.viscous_scale(rhoi) // (μ/ρ_i) Σ π_ij ∇_iW_ij V_j (eq 1 and 3), or ν Σ (Morris)
        } else {
            Vector::ZERO
        };
        let (drho, acc_p) = if DELTA_FORM {
            (-rhoi * div + dhc * d_i, ap * (-1.0 / rhoi))
        } else {
            (-div, -ap)
        };
        let acc = acc_p + acc_visc + acc_wall + self.body.force(ri);
        (
            StageOut {
                drho: drho + drho_wall,
                acc,
                acc_visc,
                diffusion: d_i,
                max_pi,
                drho_wall,
                acc_wall,
                wall_work,
            },
            pairs,
        )
    }

    /// One image k's terms in the sums of particle i (position, velocity, density, pressure),
    /// or None outside the support: continuity, pressure and viscous sums (eq 1 / eq 3 with
    /// the image's volume, π_ik with its viscous velocity: −u_j for a no-slip wall), the
    /// time-step π, and F_ik and r_ki for the diffusive term.
    #[inline(always)]
    fn image_terms<const DELTA_FORM: bool, const VISC: bool>(
        &self,
        ri: Vector<D>,
        ui: Vector<D>,
        rhoi: Real,
        pi: Real,
        im: &RefImage<D>,
    ) -> Option<ImageTerms<D>> {
        let rki = im.x - ri;
        let r2 = rki.norm2();
        if r2 >= self.kernel.support().powi(2) {
            return None;
        }
        let f = self.kernel.f(r2.sqrt());
        let gw = rki * f;
        let uki = im.u - ui;
        let (rhok, mk, vk) = (im.rho, im.rho * im.vol, im.vol);
        let pk = self.pressure(rhok);
        let ugw = uki.dot(gw);
        let (div, ap) = if DELTA_FORM {
            (
                terms::continuity_delta(ugw, vk),
                terms::momentum_delta(gw, pk, pi, vk),
            )
        } else {
            (
                terms::continuity_standard(mk, ugw),
                terms::momentum_standard(gw, mk, pk, rhok, pi / (rhoi * rhoi)),
            )
        };
        let (av, max_pi) = if VISC {
            let eta2 = 0.01 * self.kernel.h() * self.kernel.h();
            let ur = (im.u_visc - ui).dot(rki);
            (
                self.viscous_sum(gw, f, im.u_visc - ui, ur, r2, vk),
                terms::viscous_bound(viscous_k(D), ur, r2, eta2),
            )
        } else {
            (Vector::ZERO, 0.0)
        };
        Some(ImageTerms {
            div,
            ap,
            av,
            max_pi,
            f,
            r: rki,
        })
    }

    /// The force of the fluid on each wall (docs/physics.md §9: the reaction to the images'
    /// force on the fluid, whose work is the paper's P_s, eq 9), F_W = −Σ_i m_i a_i^W(W),
    /// summed over the owned particles (the first `owned` of `st`; exact sums, combined over
    /// the ranks of `comm`):
    /// the image terms of the stage pass (pressure and viscosity; the reference formulas, one
    /// image at a time), each image's share given to the walls of its set — a component along
    /// the normal axis of a wall of the set to that wall, a component no wall of the set is
    /// normal to (tangential: viscous, or the pressure of a neighbour's image along an edge)
    /// in equal parts to the walls of the set. The walls' forces add up to −Σ_i m_i a_i^W, the
    /// total wall force of the stage summary. `nb` must cover `st`; `grad` holds ⟨∇ρ⟩^L of
    /// `st` where the run computes it (the second-order no-slip images read it; empty: zero).
    /// Only for output rows: a scalar pass over the particles near a wall.
    pub fn wall_forces(
        &self,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        grad: &[Vector<D>],
        scope: crate::comm::Scope<'_>,
        t: Real,
    ) -> Vec<Vector<D>> {
        use crate::exact::ExactSum;
        let nw = self.boundaries.walls.walls.len();
        if nw == 0 {
            return Vec::new();
        }
        let support = self.kernel.support();
        let walls = self.walls_at(t);
        let owned = scope.owned.min(st.pos.len());
        let delta_form = self.form == Form::Delta;
        let visc = self.mu > 0.0;
        // the walls normal to each axis (bit masks, as the image sets)
        let mut on_axis = [0u32; 3];
        for (k, w) in self.boundaries.walls.walls.iter().enumerate() {
            on_axis[w.axis] |= 1 << k;
        }
        let parts: Vec<Vec<ExactSum>> = (0..owned)
            .into_par_iter()
            .chunks(4096)
            .map(|idx| {
                let mut sums = vec![ExactSum::new(); nw * D];
                for i in idx {
                    if walls.near(&st.pos[i].0, support) == 0 {
                        continue; // no image within reach
                    }
                    let (ri, ui, rhoi) = (st.pos[i], st.vel[i], st.rho[i]);
                    let pi = self.pressure(rhoi);
                    let mi = st.mass[i];
                    self.reference_images(i, nb, st, grad, t, |im| {
                        let t = match (delta_form, visc) {
                            (true, false) => self.image_terms::<true, false>(ri, ui, rhoi, pi, &im),
                            (true, true) => self.image_terms::<true, true>(ri, ui, rhoi, pi, &im),
                            (false, false) => {
                                self.image_terms::<false, false>(ri, ui, rhoi, pi, &im)
                            }
                            (false, true) => self.image_terms::<false, true>(ri, ui, rhoi, pi, &im),
                        };
                        let Some(t) = t else { return };
                        let acc_p = if delta_form {
                            t.ap * (-1.0 / rhoi)
                        } else {
                            -t.ap
                        };
                        let acc = acc_p + t.av * self.viscous_scale(rhoi);
                        // the force on the walls: minus the force on the fluid
                        let force = acc * (-mi);
                        for c in 0..D {
                            // the set's wall normal to axis c, else all walls of the set
                            let normal = im.set & on_axis[c];
                            let mut takers = if normal != 0 { normal } else { im.set };
                            let share = force[c] / takers.count_ones() as Real;
                            while takers != 0 {
                                let k = takers.trailing_zeros() as usize;
                                takers &= takers - 1;
                                sums[k * D + c].add(share);
                            }
                        }
                    });
                }
                sums
            })
            .collect();
        let mut total = vec![ExactSum::new(); nw * D];
        for p in &parts {
            for (t, s) in total.iter_mut().zip(p) {
                t.merge(s);
            }
        }
        scope.comm.sum_exact(&mut total);
        (0..nw)
            .map(|k| Vector(std::array::from_fn(|c| total[k * D + c].value())))
            .collect()
    }

    /// One pair's share of the viscous sum of the form in use: Monaghan's π_ij (eq 2; `ur` =
    /// u_ji·r_ji) or Morris's F_ij u_ji V_j (docs/physics.md §15), scaled by
    /// [`Self::viscous_scale`].
    #[inline(always)]
    fn viscous_sum(
        &self,
        gw: Vector<D>,
        f: Real,
        uji: Vector<D>,
        ur: Real,
        r2: Real,
        vj: Real,
    ) -> Vector<D> {
        match self.viscous_form {
            ViscousForm::Monaghan => terms::viscous(gw, viscous_k(D), ur, r2, vj),
            ViscousForm::Morris => terms::viscous_morris(f, uji, vj),
        }
    }

    /// The factor of the viscous sum in du_i/dt: μ/ρ_i (Monaghan, eq 1 and 3) or μ/ρ0 = ν
    /// (Morris).
    #[inline(always)]
    pub(crate) fn viscous_scale(&self, rhoi: Real) -> Real {
        match self.viscous_form {
            ViscousForm::Monaghan => self.mu / rhoi,
            ViscousForm::Morris => self.mu / self.rho0,
        }
    }

    /// The walls where they are at time t (borrowed if none moves).
    fn walls_at(&self, t: Real) -> std::borrow::Cow<'_, crate::boundary::mirror::Walls> {
        let w = &self.boundaries.walls;
        if w.any_moving() {
            std::borrow::Cow::Owned(w.at(t))
        } else {
            std::borrow::Cow::Borrowed(w)
        }
    }

    /// Every wall image that particle i may see, one at a time: the images of i itself and of
    /// its fluid neighbours (`grad`: the parents' ⟨∇ρ⟩^L, or empty for a zero gradient).
    fn reference_images(
        &self,
        i: usize,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        grad: &[Vector<D>],
        t: Real,
        mut f: impl FnMut(RefImage<D>),
    ) {
        if self.boundaries.walls.is_empty() {
            return;
        }
        let prm = self.image_params(t);
        let walls = self.walls_at(t);
        let mut visit = |j: usize| {
            let near = walls.near(&st.pos[j].0, prm.support);
            walls.for_each_set(near, |set| {
                let gj = grad.get(j).copied().unwrap_or(Vector::ZERO);
                let im = walls.image(set, st.pos[j], st.vel[j], gj, &prm);
                f(RefImage {
                    set,
                    x: im.x,
                    u: im.u,
                    u_visc: im.u_visc,
                    rho: st.rho[j] + im.drho,
                    vol: st.mass[j] / st.rho[j],
                    grad: im.grad,
                });
            });
        };
        visit(i);
        for j in nb.of(i) {
            visit(j as usize);
        }
    }
}

/// One wall image as the reference passes see it.
struct RefImage<const D: usize> {
    /// The walls it mirrors through (bit mask).
    set: u32,
    x: Vector<D>,
    u: Vector<D>,
    u_visc: Vector<D>,
    rho: Real,
    vol: Real,
    grad: Vector<D>,
}

/// One image's terms in a particle's sums ([`Physics::image_terms`]).
struct ImageTerms<const D: usize> {
    div: Real,
    ap: Vector<D>,
    av: Vector<D>,
    max_pi: Real,
    f: Real,
    r: Vector<D>,
}
