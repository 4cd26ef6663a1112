//! Operators of the schemes (docs/physics.md §3) against analytic references.

use crate::common::{SCHEMES, disc, perturbed_patch, physics};
use deltasph_core::Vector;
use deltasph_core::energy::compressible_energy_density;
use deltasph_core::neighbors::NeighborList;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{BodyForce, Diffusion, Physics, StageOut, State};

fn state(p: &Particles<2>) -> State<'_, 2> {
    State {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        mass: &p.mass,
    }
}

fn gradient_and_diffusion(
    phys: &Physics<2>,
    p: &Particles<2>,
) -> (Vec<Vector<2>>, Vec<StageOut<2>>) {
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.0).unwrap();
    let mut g = vec![Vector::ZERO; p.len()];
    phys.renormalized_gradient(&nl, state(p), &mut g);
    let mut out = vec![StageOut::default(); p.len()];
    phys.stage(&nl, state(p), Diffusion::Compute(&g), &mut out);
    (g, out)
}

#[test]
fn renormalized_gradient_is_exact_for_linear_density_free_surface_included() {
    let dx = 0.05;
    let mut p = disc(1.0, dx, 1.0);
    let grad = Vector([0.013, -0.021]);
    for i in 0..p.len() {
        p.rho[i] = 1.0 + 0.002 + grad.dot(p.pos[i]);
    }
    let phys = physics("delta", dx, BodyForce::None);
    let (g, out) = gradient_and_diffusion(&phys, &p);
    let mut surface = 0;
    for i in 0..p.len() {
        let err = (g[i] - grad).norm() / grad.norm();
        assert!(
            err < 1e-10,
            "particle {i} at {:?}: relative error {err:e}",
            p.pos[i].0
        );
        if p.pos[i].norm() > 1.0 - 2.0 * dx {
            surface += 1;
        }
    }
    assert!(surface > 50);
    // hydrostatic consistency: 𝒟_i = 0 for a linear ρ, everywhere (scale: |∇ρ|/h)
    let scale = grad.norm() / phys.h();
    for (i, o) in out.iter().enumerate() {
        assert!(
            o.diffusion.abs() < 1e-9 * scale,
            "𝒟_{i} = {:e}",
            o.diffusion
        );
    }
    // ... while the plain Molteni term 2Σ(ρ_j−ρ_i)F_ijV_j is not zero at the surface
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.0).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        let mut s = 0.0;
        for j in nl.of(i) {
            let j = j as usize;
            let r = (p.pos[j] - p.pos[i]).norm();
            s += 2.0 * (p.rho[j] - p.rho[i]) * phys.kernel.f(r) * p.mass[j] / p.rho[j];
        }
        worst = worst.max(s.abs());
    }
    assert!(worst > 1e-3 * scale, "plain term {worst:e}");
}

#[test]
fn renormalization_matrix_is_identity_in_the_bulk() {
    // (L⁻¹)_xx ≈ 0.9992 at h/Δx = 2 (docs/physics.md §2)
    let dx = 0.05;
    let p = disc(1.0, dx, 1.0);
    let phys = physics("delta", dx, BodyForce::None);
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.0).unwrap();
    let i = (0..p.len())
        .min_by(|&a, &b| p.pos[a].norm().total_cmp(&p.pos[b].norm()))
        .unwrap();
    let mut linv = [[0.0; 2]; 2];
    for j in nl.of(i) {
        let j = j as usize;
        let rji = p.pos[j] - p.pos[i];
        let fv = phys.kernel.f(rji.norm()) * p.mass[j] / p.rho[j];
        for a in 0..2 {
            for b in 0..2 {
                linv[a][b] += fv * rji[a] * rji[b];
            }
        }
    }
    assert!((linv[0][0] - 0.9992).abs() < 3e-4, "{linv:?}");
    assert!((linv[1][1] - 0.9992).abs() < 3e-4);
    assert!(linv[0][1].abs() < 1e-12);
}

#[test]
fn quadratic_density_diffusion_vanishes_in_the_bulk() {
    // ρ = ρ0 + ε|r|²: the plain term → ε∇²|r|² = 4ε, the renormalized 𝒟_i ≈ 0 (docs/physics.md §3)
    let dx = 0.02;
    let eps = 1e-3;
    let mut p = disc(0.5, dx, 1.0);
    for i in 0..p.len() {
        p.rho[i] = 1.0 + eps * p.pos[i].norm2();
    }
    let phys = physics("delta", dx, BodyForce::None);
    let (_, out) = gradient_and_diffusion(&phys, &p);
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.0).unwrap();
    let mut checked = 0;
    for i in 0..p.len() {
        if p.pos[i].norm() > 0.2 {
            continue;
        }
        checked += 1;
        let mut plain = 0.0;
        for j in nl.of(i) {
            let j = j as usize;
            let r = (p.pos[j] - p.pos[i]).norm();
            plain += 2.0 * (p.rho[j] - p.rho[i]) * phys.kernel.f(r) * p.mass[j] / p.rho[j];
        }
        assert!((plain / (4.0 * eps) - 1.0).abs() < 0.01, "plain {plain}");
        assert!(
            out[i].diffusion.abs() < 0.01 * 4.0 * eps,
            "𝒟 = {}",
            out[i].diffusion
        );
    }
    assert!(checked > 100);
}

#[test]
fn isolated_particle_gets_no_gradient() {
    let dx = 0.05;
    let mut p = disc(0.3, dx, 1.0);
    p.push(Vector([5.0, 5.0]), Vector::ZERO, 1.01, dx * dx);
    let phys = physics("delta", dx, BodyForce::None);
    let (g, out) = gradient_and_diffusion(&phys, &p);
    let last = p.len() - 1;
    assert_eq!(g[last], Vector::ZERO);
    assert_eq!(out[last].diffusion, 0.0);
    assert!(out.iter().all(|o| o.drho.is_finite() && o.acc.is_finite()));
}

/// The energy identity of eq 15 on one state: Σ m u·du/dt + Σ m (p/ρ²) dρ/dt − Σ m u·f
/// = P_δ + P_ν, term by term from the rates the stage pass returns.
#[test]
fn discrete_energy_identity_on_random_states() {
    let dx = 0.05;
    for scheme in SCHEMES {
        for seed in [1, 2, 3] {
            let p = perturbed_patch(24, dx, 0.3, 1.0, 0.01, seed);
            let phys = physics(scheme, dx, BodyForce::Central { b2: 1.3 });
            let (_, out) = gradient_and_diffusion(&phys, &p);
            let sum = phys.summarize(state(&p), &out);
            let (mut dek, mut dec, mut dep, mut scale) = (0.0, 0.0, 0.0, 0.0);
            for i in 0..p.len() {
                let m = p.mass[i];
                let f = phys.body.force(p.pos[i]);
                dek += m * p.vel[i].dot(out[i].acc);
                let pr = phys.pressure(p.rho[i]);
                dec += m * pr / (p.rho[i] * p.rho[i]) * out[i].drho;
                dep -= m * p.vel[i].dot(f);
                scale += (m * p.vel[i].dot(out[i].acc - f)).abs();
            }
            let lhs = dek + dec + dep;
            let rhs = sum.powers.p_delta + sum.powers.p_nu;
            assert!(
                (lhs - rhs).abs() < 1e-12 * scale,
                "{scheme} seed {seed}: dE/dt = {lhs:e}, P_δ + P_ν = {rhs:e} (scale {scale:e})"
            );
            match scheme {
                "standard" => assert!(sum.powers.p_delta == 0.0 && sum.powers.p_nu == 0.0),
                "delta" => assert!(sum.powers.p_delta != 0.0 && sum.powers.p_nu == 0.0),
                "alpha" => assert!(sum.powers.p_delta == 0.0 && sum.powers.p_nu < 0.0),
                _ => assert!(sum.powers.p_nu < 0.0),
            }
        }
    }
}

#[test]
fn compressible_energy_is_positive_away_from_rho0() {
    for rho in [0.9, 0.999, 1.001, 1.1] {
        assert!(compressible_energy_density(15.0, 1.0, rho) > 0.0);
    }
}

/// Two nearly coincident particles must not collapse the viscous CFL bound (π_ij regularized
/// by 0.01h² in the bound), while the viscous force stays finite.
#[test]
fn coincident_pair_does_not_collapse_the_time_step() {
    let dx = 0.05;
    let mut p = disc(0.3, dx, 1.0);
    let k = p.len() / 2;
    let (r, u) = (p.pos[k], Vector([0.5, 0.0]));
    p.push(r + Vector([1e-13, 0.0]), u, 1.0, dx * dx);
    let phys = physics("alpha", dx, BodyForce::None);
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.0).unwrap();
    let mut out = vec![StageOut::default(); p.len()];
    phys.stage(&nl, state(&p), Diffusion::Off, &mut out);
    let s = phys.summarize(state(&p), &out);
    let h = phys.h();
    // K|u|·r/(r² + 0.01h²) ≤ K|u|/(0.2h): h·max π ≤ 5K|u| = 20 for |u| = 0.5
    assert!(
        s.cfl_time > h / (phys.c0 + 1.0 + 25.0),
        "cfl time {:e}",
        s.cfl_time
    );
    assert!(
        out.iter()
            .all(|o| o.acc.is_finite() && o.acc_visc.norm() < 1e6)
    );
}

/// With a background pressure (docs/physics.md §13), dE_C/dρ = m p/ρ² for p = c0²(ρ − ρ0) + p_b
/// and E_C(ρ0) = 0: the identities of eq 15 hold unchanged.
#[test]
fn compressible_energy_with_a_background_pressure_has_the_eos_as_its_derivative() {
    use deltasph_core::particles::Particles;
    let mut phys = physics("delta", 0.05, BodyForce::None);
    phys.p_b = 7.0;
    let e_of = |rho: f64| {
        let mut p = Particles::<2>::default();
        p.push(Vector([0.0, 0.0]), Vector::ZERO, rho, 0.3);
        phys.energies(&p).e_c
    };
    assert_eq!(e_of(phys.rho0), 0.0);
    for rho in [0.97, 1.0, 1.02] {
        let h = 1e-6;
        let de = (e_of(rho + h) - e_of(rho - h)) / (2.0 * h);
        let want = 0.3 * phys.pressure(rho) / (rho * rho);
        assert!(
            (de - want).abs() < 1e-6 * want.abs().max(1.0),
            "ρ = {rho}: {de} vs {want}"
        );
    }
    assert_eq!(phys.pressure(phys.rho0), 7.0);
}
