//! Classic RK4 with frozen diffusion (docs/physics.md §4):
//! ```text
//! Dⁿ = 𝒟(rⁿ, ρⁿ);  k1 = G(yⁿ; Dⁿ), k2 = G(yⁿ + Δt/2 k1; Dⁿ), k3 = G(yⁿ + Δt/2 k2; Dⁿ),
//! k4 = G(yⁿ + Δt k3; Dⁿ);  yⁿ⁺¹ = yⁿ + Δt/6 (k1 + 2k2 + 2k3 + k4)
//! ```
//! The heats are the extra ODE components dQ_x/dt = −P_x, with the same weights:
//! ΔQ_x = −Δt/6 (P_x¹ + 2P_x² + 2P_x³ + P_x⁴), each P_x from the arrays of its own stage.

use super::{Neighbors, Scratch, StepReport};
use crate::comm::Scope;
use crate::energy::PowerSums;
use crate::math::Real;
use crate::neighbors::GridError;
use crate::particles::Particles;
use crate::scheme::{Diffusion, Physics, Rec, SUM_BLOCK, StageOut};
use rayon::prelude::*;

/// Complete the step begun by [`super::Integrator::begin`], which left the rates k1 in `s.out`
/// and yⁿ packed in the records of `s.ws`.
///
/// The stage state lives only in the packed records (and its positions in `s.pos`, for the
/// neighbour list): one sweep per stage reads the stage just evaluated (its velocity and density
/// in the records, its rates in `s.out`), sums its powers, adds its k to the weighted sums and
/// writes the next stage state over it.
pub(super) fn complete<const D: usize>(
    s: &mut Scratch<D>,
    phys: &Physics<D>,
    nb: &mut Neighbors<'_, D>,
    p: &mut Particles<D>,
    (t, dt): (Real, Real),
    scope: Scope<'_>,
) -> Result<StepReport, GridError> {
    let n = p.len();
    let owned = scope.owned.min(n);
    assert!(
        s.ws.records().len() == n && s.out.len() == n && s.acc_pos.len() == n,
        "RK4 step completed without `begin` on this state"
    );
    let mut report = StepReport::default();
    // stage 1 was evaluated by `begin`: its powers are in `first`; the first sweep freezes 𝒟ⁿ
    let first = s.first.summary;
    let mut psum = first.powers;
    // (c of the stage to write, weight of the k just evaluated (None: k1 starts the sums),
    // passes after the stage's own in the step: its targets, `Scope::targets`)
    for (c, w, later) in [(0.5, None, 2), (0.5, Some(2.0), 1), (1.0, Some(2.0), 0)] {
        let cdt = c * dt;
        let Scratch {
            ws,
            out,
            frozen,
            pos,
            acc_pos,
            acc_vel,
            acc_rho,
            ..
        } = &mut *s;
        let out = &out[..];
        let parts: Vec<PowerSums> = ws
            .records_mut(n)
            .par_chunks_mut(SUM_BLOCK)
            .zip(pos.par_chunks_mut(SUM_BLOCK))
            .zip(acc_pos.par_chunks_mut(SUM_BLOCK))
            .zip(acc_vel.par_chunks_mut(SUM_BLOCK))
            .zip(acc_rho.par_chunks_mut(SUM_BLOCK))
            .zip(frozen.par_chunks_mut(SUM_BLOCK))
            .enumerate()
            .map(|(b, (((((recs, xs), ap), av), ar), fr))| {
                let i0 = b * SUM_BLOCK;
                let pw = w.map_or(PowerSums::default(), |_| {
                    block_powers(phys, recs, out, &p.mass, i0, owned)
                });
                for k in 0..recs.len() {
                    let i = i0 + k;
                    let (r, o) = (&mut recs[k], &out[i]);
                    // k_prev = (u_prev, a_prev, dρ_prev)
                    let u_prev = r.velocity();
                    match w {
                        None => {
                            fr[k] = o.diffusion; // 𝒟ⁿ, frozen for stages 2–4
                            ap[k] = u_prev;
                            av[k] = o.acc;
                            ar[k] = o.drho;
                        }
                        Some(w) => {
                            ap[k] += u_prev * w;
                            av[k] += o.acc * w;
                            ar[k] += o.drho * w;
                        }
                    }
                    // y_stage = yⁿ + c Δt k_prev
                    xs[k] = p.pos[i] + u_prev * cdt;
                    let u = p.vel[i] + o.acc * cdt;
                    r.set(xs[k], u, p.rho[i] + o.drho * cdt, p.mass[i], phys.rho0);
                }
                pw
            })
            .collect();
        // (a shallow halo: the stage state of the halo from its owners)
        super::sync_records(scope, ws.records_mut(n));
        if let Some(w) = w {
            psum = psum.plus(PowerSums::merged(&parts).powers(scope).scaled(w));
        }
        report.list_rebuilds += nb.ensure(phys, &s.pos, scope)?;
        // (the stage's time, where moving walls are)
        s.ws.time = t + cdt;
        report.pairs += phys.stage_packed(
            &mut s.ws,
            nb.list,
            &p.mass,
            Diffusion::Frozen(&s.frozen),
            super::targets(&mut s.out, scope, later, StageOut::default()),
        );
    }
    // k4 (weight 1), then yⁿ⁺¹ = yⁿ + Δt/6 (k1 + 2k2 + 2k3 + k4)
    let h6 = dt / 6.0;
    let Scratch {
        ws,
        out,
        acc_pos,
        acc_vel,
        acc_rho,
        ..
    } = &*s;
    let Particles {
        pos,
        vel,
        rho,
        mass,
        ..
    } = p;
    let (recs, out, mass) = (ws.records(), &out[..], &mass[..]);
    let parts: Vec<PowerSums> = pos
        .par_chunks_mut(SUM_BLOCK)
        .zip(vel.par_chunks_mut(SUM_BLOCK))
        .zip(rho.par_chunks_mut(SUM_BLOCK))
        .enumerate()
        .map(|(b, ((xs, us), rs))| {
            let i0 = b * SUM_BLOCK;
            let pw = block_powers(phys, &recs[i0..i0 + xs.len()], out, mass, i0, owned);
            for k in 0..xs.len() {
                let i = i0 + k;
                let o = &out[i];
                xs[k] += (acc_pos[i] + recs[i].velocity() * 1.0) * h6;
                us[k] += (acc_vel[i] + o.acc * 1.0) * h6;
                rs[k] += (acc_rho[i] + o.drho * 1.0) * h6;
            }
            pw
        })
        .collect();
    psum = psum.plus(PowerSums::merged(&parts).powers(scope));
    report.heat = psum.scaled(-h6);
    Ok(report)
}

/// P_δ, P_ν, P_s, P̂_s of the stage whose state is in `recs` (the block of particles from
/// `i0`) and whose rates are in `out`: the terms of [`Physics::summarize_powers`] (the owned
/// particles, those below `owned`, only).
fn block_powers<const D: usize>(
    phys: &Physics<D>,
    recs: &[Rec<D>],
    out: &[StageOut<D>],
    mass: &[Real],
    i0: usize,
    owned: usize,
) -> PowerSums {
    let mut p = PowerSums::default();
    let m = recs.len().min(owned.saturating_sub(i0));
    for (k, r) in recs[..m].iter().enumerate() {
        let (i, o) = (i0 + k, &out[i0 + k]);
        phys.add_powers(&mut p, mass[i], r.rho(phys.rho0), r.velocity(), o);
    }
    p
}
