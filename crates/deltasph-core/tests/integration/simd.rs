//! The vectorized passes (scheme/passes.rs over scheme/lane.rs) against the one-neighbour-at-a-time reference
//! (scheme/reference.rs), and the SIMD levels against each other bit for bit, for every
//! combination of form, diffusion and viscosity, in 2D and 3D, on random states whose neighbour
//! lists have every length modulo the lane count (so the padding of the last block is covered).

use crate::common;

use crate::common::rng;
use deltasph_core::kernel::Wendland;
use deltasph_core::math::Vector;
use deltasph_core::neighbors::{ListFormat, NeighborList};
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{
    BodyForce, Diffusion, Form, LANES, Level, Physics, StageOut, State, ViscousForm, Workspace,
};

/// A jittered lattice patch with a free surface, random velocities and densities, a few
/// isolated particles far away (empty neighbour lists) and a tight cluster (short distances).
fn random_state<const D: usize>(n: usize, dx: f64, seed: u64) -> Particles<D> {
    let mut s = seed;
    let mut p = Particles::default();
    let total = n.pow(D as u32);
    for c in 0..total {
        let mut x = [0.0; D];
        let mut u = [0.0; D];
        let mut rest = c;
        for k in 0..D {
            x[k] = (rest % n) as f64 * dx + 0.3 * dx * (2.0 * rng(&mut s) - 1.0);
            rest /= n;
            u[k] = 2.0 * rng(&mut s) - 1.0;
        }
        let rho = 1.0 + 0.01 * (2.0 * rng(&mut s) - 1.0);
        p.push(
            Vector(x),
            Vector(u),
            rho,
            dx.powi(D as i32) * (1.0 + 0.05 * rng(&mut s)),
        );
    }
    for m in 0..3 {
        let mut x = [0.0; D];
        x[0] = -(10.0 + 5.0 * m as f64) * dx;
        p.push(Vector(x), Vector::ZERO, 1.0, dx.powi(D as i32));
    }
    p
}

fn physics<const D: usize>(form: Form, delta: f64, mu: f64, dx: f64) -> Physics<D> {
    Physics {
        form,
        kernel: Wendland::new(2.0 * dx),
        c0: 15.0,
        rho0: 1.0,
        delta,
        mu,
        viscous_form: Default::default(),
        p_b: 0.0,
        body: BodyForce::None,
        boundaries: Default::default(),
    }
}

fn state<const D: usize>(p: &Particles<D>) -> State<'_, D> {
    State {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        mass: &p.mass,
    }
}

/// Every component of `a` equals `b` to `tol` relative to the largest magnitude of that
/// component over all particles.
fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale.max(1e-300),
            "{what}[{i}]: {x:e} vs reference {y:e} (scale {scale:e})"
        );
    }
}

fn fields<const D: usize>(out: &[StageOut<D>]) -> Vec<(&'static str, Vec<f64>)> {
    let mut v = vec![
        ("drho", out.iter().map(|o| o.drho).collect()),
        ("diffusion", out.iter().map(|o| o.diffusion).collect()),
        ("max_pi", out.iter().map(|o| o.max_pi).collect()),
    ];
    for k in 0..D {
        v.push(("acc", out.iter().map(|o| o.acc[k]).collect()));
        v.push(("acc_visc", out.iter().map(|o| o.acc_visc[k]).collect()));
    }
    v
}

fn bits<const D: usize>(out: &[StageOut<D>]) -> Vec<u64> {
    fields(out)
        .into_iter()
        .flat_map(|(_, v)| v.into_iter().map(f64::to_bits))
        .collect()
}

/// All eight stage variants and the gradient pass of one state: lanes vs reference, and every
/// available level against the baseline, bit for bit.
fn check_all<const D: usize>(p: &Particles<D>, dx: f64) {
    let support = 2.0 * (2.0 * dx);
    let nl = NeighborList::build(&p.pos, support, 0.3 * 2.0 * dx).unwrap();
    // the test must exercise every tail length of the last block
    let mut tails = [false; LANES];
    for i in 0..p.len() {
        tails[nl.of(i).len() % LANES] = true;
    }
    assert!(tails.iter().all(|&t| t), "tail lengths covered: {tails:?}");
    let st = state(p);
    let n = p.len();
    let levels = Level::available();
    let frozen: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    // (the last three: Morris's viscous form and a background pressure, docs/physics.md §15, §13)
    for (form, delta, mu, morris, p_b) in [
        (Form::Standard, 0.0, 0.0, false, 0.0),
        (Form::Standard, 0.0, 0.01, false, 0.0),
        (Form::Delta, 0.0, 0.0, false, 0.0),
        (Form::Delta, 0.0, 0.01, false, 0.0),
        (Form::Delta, 0.1, 0.0, false, 0.0),
        (Form::Delta, 0.1, 0.01, false, 0.0),
        (Form::Delta, 0.1, 0.01, true, 0.0),
        (Form::Standard, 0.0, 0.01, true, 3.0),
        (Form::Delta, 0.1, 0.01, true, 3.0),
    ] {
        let mut phys = physics::<D>(form, delta, mu, dx);
        if morris {
            phys.viscous_form = ViscousForm::Morris;
        }
        phys.p_b = p_b;
        // gradient pass
        let mut g_ref = vec![Vector::ZERO; n];
        let pairs_ref = phys.reference_renormalized_gradient(&nl, st, &mut g_ref);
        let mut g_base = vec![Vector::ZERO; n];
        let mut ws = Workspace::with_level(Level::Baseline);
        let pairs = phys.renormalized_gradient_in(&mut ws, &nl, st, &mut g_base);
        assert_eq!(pairs, pairs_ref);
        for k in 0..D {
            let a: Vec<f64> = g_base.iter().map(|g| g[k]).collect();
            let b: Vec<f64> = g_ref.iter().map(|g| g[k]).collect();
            close(&a, &b, 1e-12, "gradient");
        }
        for &level in &levels {
            let mut g = vec![Vector::ZERO; n];
            phys.renormalized_gradient_in(&mut Workspace::with_level(level), &nl, st, &mut g);
            assert!(
                g.iter()
                    .zip(&g_base)
                    .all(|(a, b)| (0..D).all(|k| a[k].to_bits() == b[k].to_bits())),
                "gradient at {level:?} differs from the baseline"
            );
        }
        let diffusions: Vec<Diffusion<'_, D>> = if delta > 0.0 {
            vec![
                Diffusion::Off,
                Diffusion::Compute(&g_ref),
                Diffusion::Frozen(&frozen),
            ]
        } else {
            vec![Diffusion::Off]
        };
        for diff in diffusions {
            let label = format!("{form:?} δ={delta} μ={mu} morris={morris} p_b={p_b} {}D", D);
            let mut out_ref = vec![StageOut::default(); n];
            let pairs_ref = phys.reference_stage(&nl, st, diff, &mut out_ref);
            let mut out_base = vec![StageOut::default(); n];
            let mut ws = Workspace::with_level(Level::Baseline);
            let pairs = phys.stage_in(&mut ws, &nl, st, diff, &mut out_base);
            for ((name, a), (_, b)) in fields(&out_base).into_iter().zip(fields(&out_ref)) {
                close(&a, &b, 1e-11, &format!("{label} {name}"));
            }
            assert_eq!(pairs, pairs_ref, "{label}: pairs");
            for &level in &levels {
                let mut out = vec![StageOut::default(); n];
                let p = phys.stage_in(&mut Workspace::with_level(level), &nl, st, diff, &mut out);
                assert_eq!(p, pairs, "{label}: pairs at {level:?}");
                assert_eq!(
                    bits(&out),
                    bits(&out_base),
                    "{label}: stage at {level:?} differs from the baseline"
                );
            }
        }
    }
}

#[test]
fn lanes_match_the_reference_and_levels_agree_bit_for_bit_2d() {
    println!("SIMD levels on this CPU: {:?}", Level::available());
    for seed in [1, 2] {
        let p = random_state::<2>(20, 0.05, seed);
        check_all(&p, 0.05);
    }
}

#[test]
fn lanes_match_the_reference_and_levels_agree_bit_for_bit_3d() {
    let p = random_state::<3>(9, 0.05, 7);
    check_all(&p, 0.05);
}

/// A tampered lane result must be caught: the comparison is not vacuous.
#[test]
fn the_comparison_detects_a_wrong_term() {
    let dx = 0.05;
    let p = random_state::<2>(12, dx, 3);
    let nl = NeighborList::build(&p.pos, 4.0 * dx, 0.6 * dx).unwrap();
    let phys = physics::<2>(Form::Delta, 0.1, 0.0, dx);
    let mut wrong = phys.clone();
    wrong.c0 *= 1.0 + 1e-9;
    let (mut a, mut b) = (
        vec![StageOut::default(); p.len()],
        vec![StageOut::default(); p.len()],
    );
    phys.reference_stage(&nl, state(&p), Diffusion::Off, &mut a);
    wrong.stage(&nl, state(&p), Diffusion::Off, &mut b);
    let fa: Vec<f64> = a.iter().map(|o| o.acc[0]).collect();
    let fb: Vec<f64> = b.iter().map(|o| o.acc[0]).collect();
    let caught = std::panic::catch_unwind(|| close(&fb, &fa, 1e-11, "acc")).is_err();
    assert!(caught, "a 1e-9 change of c0 went unnoticed");
}

/// The passes over a list stored with absolute (u32) indices — a cloud with shuffled indices —
/// agree with the reference and across levels, as over the usual 16-bit list.
#[test]
fn passes_over_a_wide_list() {
    let dx = 0.05;
    let mut p = random_state::<2>(260, dx, 9);
    let mut s = 4u64;
    let n = p.len();
    let mut perm: Vec<u32> = (0..n as u32).collect();
    for k in (1..n).rev() {
        let j = ((common::rng(&mut s) * (k + 1) as f64) as usize).min(k);
        perm.swap(k, j);
    }
    p.permute(&perm);
    let nl = NeighborList::build(&p.pos, 4.0 * dx, 0.6 * dx).unwrap();
    assert!(!nl.is_narrow());
    let phys = physics::<2>(Form::Delta, 0.1, 0.01, dx);
    let st = state(&p);
    let mut g = vec![Vector::ZERO; n];
    phys.reference_renormalized_gradient(&nl, st, &mut g);
    let mut a = vec![StageOut::default(); n];
    let mut b = vec![StageOut::default(); n];
    phys.reference_stage(&nl, st, Diffusion::Compute(&g), &mut a);
    phys.stage_in(
        &mut Workspace::with_level(Level::Baseline),
        &nl,
        st,
        Diffusion::Compute(&g),
        &mut b,
    );
    for ((name, x), (_, y)) in fields(&b).into_iter().zip(fields(&a)) {
        close(&x, &y, 1e-11, name);
    }
    for level in Level::available() {
        let mut c = vec![StageOut::default(); n];
        phys.stage_in(
            &mut Workspace::with_level(level),
            &nl,
            st,
            Diffusion::Compute(&g),
            &mut c,
        );
        assert_eq!(bits(&c), bits(&b), "{level:?}");
    }
}

/// The four list formats (one base per particle, row bases, absolute indices, coded steps) hold the same
/// neighbours in the same order: every pass gives the same bits over each, at every level.
#[test]
fn every_list_format_gives_the_same_bits() {
    fn check<const D: usize>(p: &Particles<D>, dx: f64) {
        let (support, skin) = (4.0 * dx, 0.6 * dx);
        let phys = physics::<D>(Form::Delta, 0.1, 0.01, dx);
        let st = state(p);
        let n = p.len();
        let mut reference: Option<(Vec<Vec<u32>>, Vec<u64>)> = None;
        for format in [
            ListFormat::Narrow,
            ListFormat::Rows,
            ListFormat::Wide,
            ListFormat::Gaps,
        ] {
            let mut nl = NeighborList::default();
            nl.force_format(Some(format));
            nl.rebuild(&p.pos, support, skin).unwrap();
            assert_eq!(
                nl.format(),
                format,
                "{D}D: {format:?} should fit this cloud"
            );
            let lists: Vec<Vec<u32>> = (0..n).map(|i| nl.of(i).to_vec()).collect();
            for level in Level::available() {
                let mut ws = Workspace::with_level(level);
                let mut g = vec![Vector::ZERO; n];
                phys.renormalized_gradient_in(&mut ws, &nl, st, &mut g);
                let mut out = vec![StageOut::default(); n];
                phys.stage_in(&mut ws, &nl, st, Diffusion::Compute(&g), &mut out);
                let mut b = bits(&out);
                b.extend(g.iter().flat_map(|v| (0..D).map(|k| v[k].to_bits())));
                match &reference {
                    None => reference = Some((lists.clone(), b)),
                    Some((l0, b0)) => {
                        assert!(&lists == l0, "{D}D {format:?}: another list");
                        assert!(&b == b0, "{D}D {format:?} at {level:?}: other bits");
                    }
                }
            }
        }
    }
    check(&random_state::<2>(20, 0.05, 3), 0.05);
    check(&random_state::<3>(9, 0.05, 5), 0.05);
}
