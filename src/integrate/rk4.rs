//! Classic RK4 with frozen diffusion (PHYSICS.md §4):
//! ```text
//! Dⁿ = 𝒟(rⁿ, ρⁿ);  k1 = G(yⁿ; Dⁿ), k2 = G(yⁿ + Δt/2 k1; Dⁿ), k3 = G(yⁿ + Δt/2 k2; Dⁿ),
//! k4 = G(yⁿ + Δt k3; Dⁿ);  yⁿ⁺¹ = yⁿ + Δt/6 (k1 + 2k2 + 2k3 + k4)
//! ```
//! The heats are the extra ODE components dQ_x/dt = −P_x, with the same weights:
//! ΔQ_x = −Δt/6 (P_x¹ + 2P_x² + 2P_x³ + P_x⁴), each P_x from the arrays of its own stage.

use super::{Neighbors, Scratch, StepReport};
use crate::energy::Powers;
use crate::math::Real;
use crate::neighbors::GridError;
use crate::particles::Particles;
use crate::scheme::{Diffusion, Physics, State};
use rayon::prelude::*;

pub(super) fn complete<const D: usize>(
    s: &mut Scratch<D>,
    phys: &Physics<D>,
    nb: &mut Neighbors<'_, D>,
    p: &mut Particles<D>,
    dt: Real,
) -> Result<StepReport, GridError> {
    let mut report = StepReport::default();
    // stage 1 was evaluated by `begin`: freeze 𝒟ⁿ and start the weighted sums with k1
    let first = s.first.summary;
    let mut psum = Powers {
        p_delta: first.p_delta,
        p_nu: first.p_nu,
        ..Default::default()
    };
    {
        let Scratch {
            out,
            frozen,
            vel,
            acc_pos,
            acc_vel,
            acc_rho,
            ..
        } = s;
        frozen
            .par_iter_mut()
            .zip(out.par_iter())
            .for_each(|(d, o)| *d = o.diffusion);
        vel.copy_from_slice(&p.vel); // stage-1 velocity, read as "previous stage" below
        acc_pos.copy_from_slice(&p.vel);
        acc_vel
            .par_iter_mut()
            .zip(acc_rho.par_iter_mut())
            .zip(out.par_iter())
            .for_each(|((a, r), o)| {
                *a = o.acc;
                *r = o.drho;
            });
    }
    for (c, w) in [(0.5, 2.0), (0.5, 2.0), (1.0, 1.0)] {
        let cdt = c * dt;
        {
            // y_stage = yⁿ + c Δt k_prev, with k_prev = (u_prev, a_prev, dρ_prev)
            let Scratch {
                out, pos, vel, rho, ..
            } = s;
            pos.par_iter_mut()
                .zip(vel.par_iter_mut())
                .zip(rho.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((x, v), r))| {
                    *x = p.pos[i] + *v * cdt;
                    *v = p.vel[i] + out[i].acc * cdt;
                    *r = p.rho[i] + out[i].drho * cdt;
                });
        }
        report.list_rebuilds += nb.ensure(phys, &s.pos)?;
        let st = State {
            pos: &s.pos,
            vel: &s.vel,
            rho: &s.rho,
            mass: &p.mass,
        };
        report.pairs += phys.stage_in(
            &mut s.ws,
            nb.list,
            st,
            Diffusion::Frozen(&s.frozen),
            &mut s.out,
        );
        let (p_delta, p_nu) = phys.summarize_powers(st, &s.out);
        psum.p_delta += w * p_delta;
        psum.p_nu += w * p_nu;
        let Scratch {
            out,
            vel,
            acc_pos,
            acc_vel,
            acc_rho,
            ..
        } = s;
        acc_pos
            .par_iter_mut()
            .zip(acc_vel.par_iter_mut())
            .zip(acc_rho.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((x, v), r))| {
                *x += vel[i] * w;
                *v += out[i].acc * w;
                *r += out[i].drho * w;
            });
    }
    let h6 = dt / 6.0;
    p.pos
        .par_iter_mut()
        .zip(p.vel.par_iter_mut())
        .zip(p.rho.par_iter_mut())
        .enumerate()
        .for_each(|(i, ((x, v), r))| {
            *x += s.acc_pos[i] * h6;
            *v += s.acc_vel[i] * h6;
            *r += s.acc_rho[i] * h6;
        });
    report.heat = psum.scaled(-h6);
    Ok(report)
}
