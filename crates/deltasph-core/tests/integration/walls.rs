//! Solid walls by mirror images (docs/physics.md §9): the image tail against brute
//! force, the passes with images against the scalar reference, the wall powers P_s and P̂_s
//! closing the energy identity, and hydrostatic consistency at the floor and in the corners.

use crate::common::rng;
use deltasph_core::Vector;
use deltasph_core::kernel::Wendland;
use deltasph_core::neighbors::NeighborList;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{
    BodyForce, Diffusion, Form, Level, Physics, StageOut, State, ViscousForm, Workspace,
};
use deltasph_core::walls::{Motion, NoSlipImages, Slip, Wall, Walls};

const DX: f64 = 0.05;

fn state(p: &Particles<2>) -> State<'_, 2> {
    State {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        mass: &p.mass,
    }
}

/// A tank [0, w] × [0, ∞) with a floor and two side walls.
fn tank_walls(w: f64, slip: Slip) -> Walls {
    Walls::new(vec![
        Wall::low(1, 0.0, slip),
        Wall::low(0, 0.0, slip),
        Wall::high(0, w, slip),
    ])
}

/// A block nx × ny on the lattice (i+½)dx from the floor and the left wall, positions jittered
/// by ±`jitter`·dx, velocities ≲ `u`, density `rho(y)` plus noise ±`drho`.
fn block(
    nx: usize,
    ny: usize,
    jitter: f64,
    u: f64,
    drho: f64,
    rho: impl Fn(f64) -> f64,
    seed: u64,
) -> Particles<2> {
    let mut s = seed;
    let mut p = Particles::default();
    for i in 0..nx {
        for j in 0..ny {
            let x = (i as f64 + 0.5) * DX + jitter * DX * (2.0 * rng(&mut s) - 1.0);
            let y = (j as f64 + 0.5) * DX + jitter * DX * (2.0 * rng(&mut s) - 1.0);
            let vel = Vector([u * (2.0 * rng(&mut s) - 1.0), u * (2.0 * rng(&mut s) - 1.0)]);
            let r = rho(y) * (1.0 + drho * (2.0 * rng(&mut s) - 1.0));
            p.push(Vector([x, y]), vel, r, DX * DX * (1.0 + 0.05 * rng(&mut s)));
        }
    }
    p
}

fn physics(form: Form, delta: f64, mu: f64, g: f64, walls: Walls) -> Physics<2> {
    Physics {
        form,
        kernel: Wendland::new(2.0 * DX),
        c0: 10.0,
        rho0: 1.0,
        delta,
        mu,
        viscous_form: Default::default(),
        p_b: 0.0,
        body: if g == 0.0 {
            BodyForce::None
        } else {
            BodyForce::Gravity {
                g: Vector([0.0, -g]),
            }
        },
        boundaries: deltasph_core::boundary::Boundaries::with_walls(walls),
    }
}

/// The gradient and stage passes (δ computed) with the lanes at `level`, or the reference.
fn passes(
    phys: &Physics<2>,
    p: &Particles<2>,
    level: Option<Level>,
) -> (Vec<Vector<2>>, Vec<StageOut<2>>) {
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.1 * DX).unwrap();
    let mut g = vec![Vector::ZERO; p.len()];
    let mut out = vec![StageOut::default(); p.len()];
    fn diff<'a>(phys: &Physics<2>, g: &'a [Vector<2>]) -> Diffusion<'a, 2> {
        if phys.form == Form::Delta {
            Diffusion::Compute(g)
        } else {
            Diffusion::Off
        }
    }
    match level {
        Some(level) => {
            let mut ws = Workspace::with_level(level);
            if phys.form == Form::Delta {
                phys.renormalized_gradient_in(&mut ws, &nl, state(p), &mut g);
            }
            phys.stage_in(&mut ws, &nl, state(p), diff(phys, &g), &mut out);
        }
        None => {
            if phys.form == Form::Delta {
                phys.reference_renormalized_gradient(&nl, state(p), &mut g);
            }
            phys.reference_stage(&nl, state(p), diff(phys, &g), &mut out);
        }
    }
    (g, out)
}

fn cases() -> Vec<(&'static str, Physics<2>)> {
    let w = 12.0 * DX;
    vec![
        (
            "delta, free slip, gravity",
            physics(Form::Delta, 0.1, 0.0, 1.0, tank_walls(w, Slip::Free)),
        ),
        (
            "delta, no slip, viscous, gravity",
            physics(Form::Delta, 0.1, 0.02, 1.0, tank_walls(w, Slip::No)),
        ),
        (
            "delta, free slip, viscous",
            physics(Form::Delta, 0.1, 0.02, 0.0, tank_walls(w, Slip::Free)),
        ),
        (
            "standard, no slip, viscous, gravity",
            physics(Form::Standard, 0.0, 0.02, 1.0, tank_walls(w, Slip::No)),
        ),
        ("delta, no slip, Morris, gravity, p_b", {
            let mut p = physics(Form::Delta, 0.1, 0.02, 1.0, tank_walls(w, Slip::No));
            p.viscous_form = ViscousForm::Morris;
            p.p_b = 2.0;
            p
        }),
        ("standard, no slip, Morris, p_b", {
            let mut p = physics(Form::Standard, 0.0, 0.02, 0.0, tank_walls(w, Slip::No));
            p.viscous_form = ViscousForm::Morris;
            p.p_b = 2.0;
            p
        }),
        (
            "delta, moving walls (a sliding floor, an accelerating piston), Morris, gravity",
            {
                let walls = tank_walls(w, Slip::No).walls;
                let motions = vec![
                    Motion::Constant {
                        velocity: [0.3, 0.0, 0.0],
                    },
                    Motion::Sine {
                        amplitude: [0.02, 0.0, 0.0],
                        omega: 3.0,
                        phase: 1.2,
                        ramp: 0.0,
                    },
                    Motion::Rest,
                ];
                let mut p = physics(Form::Delta, 0.1, 0.02, 1.0, Walls::moving(walls, motions));
                p.viscous_form = ViscousForm::Morris;
                p
            },
        ),
        (
            "delta, no slip with second-order images (a sliding floor), Morris, gravity",
            {
                let walls = tank_walls(w, Slip::No).walls;
                let motions = vec![
                    Motion::Sine {
                        amplitude: [0.02, 0.0, 0.0],
                        omega: 3.0,
                        phase: 0.4,
                        ramp: 0.0,
                    },
                    Motion::Rest,
                    Motion::Rest,
                ];
                let walls =
                    Walls::moving(walls, motions).with_no_slip_images(NoSlipImages::SecondOrder);
                let mut p = physics(Form::Delta, 0.1, 0.02, 1.0, walls);
                p.viscous_form = ViscousForm::Morris;
                p
            },
        ),
    ]
}

fn random_tank() -> Particles<2> {
    block(12, 10, 0.15, 0.3, 0.01, |_| 1.0, 7)
}

#[test]
fn image_tail_matches_brute_force() {
    let p = random_tank();
    let phys = &cases()[1].1;
    let s = phys.kernel.support();
    let nl = NeighborList::build(&p.pos, s, 0.1 * DX).unwrap();
    let mut ws = Workspace::default();
    let mut g = vec![Vector::ZERO; p.len()];
    phys.renormalized_gradient_in(&mut ws, &nl, state(&p), &mut g);
    let tail = ws.tail();
    // every image: the reflection of its parent through its walls, all closer than 2h
    let pos = tail.positions();
    let mut n_corner = 0;
    for (k, (parent, set)) in tail.images().enumerate() {
        let x = p.pos[parent as usize];
        let mut expect = x;
        for (w, wall) in phys.boundaries.walls.walls.iter().enumerate() {
            if set & (1 << w) != 0 {
                assert!(wall.distance(&x.0) < s);
                expect[wall.axis] = 2.0 * wall.position - x[wall.axis];
            }
        }
        n_corner += (set.count_ones() == 2) as usize;
        assert_eq!(pos[k].0, expect.0);
    }
    assert!(n_corner > 0, "the test state has corner images");
    // the tail list of each target = brute force over all images
    for i in 0..p.len() {
        let mut got: Vec<u32> = tail.of(i).to_vec();
        got.sort();
        let want: Vec<u32> = (0..pos.len() as u32)
            .filter(|&k| (pos[k as usize] - p.pos[i]).norm2() < s * s)
            .collect();
        assert_eq!(got, want, "target {i}");
    }
}

#[test]
fn passes_with_walls_match_the_reference_and_levels_agree_bit_for_bit() {
    let p = random_tank();
    for (name, phys) in cases() {
        let (gr, or) = passes(&phys, &p, None);
        let mut first: Option<Vec<u64>> = None;
        for level in Level::available() {
            let (gl, ol) = passes(&phys, &p, Some(level));
            let scale_a = or.iter().map(|o| o.acc.norm()).fold(0.0, f64::max);
            let scale_r = or.iter().map(|o| o.drho.abs()).fold(0.0, f64::max);
            for i in 0..p.len() {
                assert!((gl[i] - gr[i]).norm() < 1e-10, "{name}: gradient {i}");
                let (a, b) = (&ol[i], &or[i]);
                assert!((a.acc - b.acc).norm() < 1e-11 * scale_a, "{name}: acc {i}");
                assert!(
                    (a.acc_wall - b.acc_wall).norm() < 1e-11 * scale_a,
                    "{name}: acc_wall {i}"
                );
                assert!(
                    (a.drho - b.drho).abs() < 1e-11 * scale_r,
                    "{name}: drho {i}"
                );
                assert!(
                    (a.drho_wall - b.drho_wall).abs() < 1e-11 * scale_r,
                    "{name}: drho_wall {i}"
                );
                assert!(
                    (a.wall_work - b.wall_work).abs() < 1e-11 * scale_a,
                    "{name}: wall_work {i}: {} vs {}",
                    a.wall_work,
                    b.wall_work
                );
                assert!(
                    (a.diffusion - b.diffusion).abs() < 1e-9,
                    "{name}: 𝒟 {i}: {} vs {}",
                    a.diffusion,
                    b.diffusion
                );
                assert!(
                    (a.max_pi - b.max_pi).abs() <= 1e-11 * b.max_pi.max(1.0),
                    "{name}: max_pi {i}"
                );
            }
            let bits: Vec<u64> = ol
                .iter()
                .flat_map(|o| {
                    [
                        o.drho,
                        o.acc[0],
                        o.acc[1],
                        o.drho_wall,
                        o.acc_wall[0],
                        o.diffusion,
                    ]
                })
                .map(f64::to_bits)
                .collect();
            match &first {
                None => first = Some(bits),
                Some(f) => assert_eq!(f, &bits, "{name}: {level:?} differs from baseline"),
            }
        }
        // the walls act: a non-zero wall part somewhere
        assert!(or.iter().any(|o| o.acc_wall.norm() > 0.0), "{name}");
    }
}

/// d(E_k + E_p + E_C)/dt from the rates, and the four powers, at one state.
fn budget(phys: &Physics<2>, p: &Particles<2>, out: &[StageOut<2>]) -> (f64, [f64; 4], f64) {
    let st = state(p);
    let s = phys.summarize(st, out);
    let mut rate = 0.0;
    let mut scale = 0.0;
    for i in 0..p.len() {
        let m = p.mass[i];
        let rho = p.rho[i];
        let ek = m * p.vel[i].dot(out[i].acc);
        let ep = -m * p.vel[i].dot(phys.body.force(p.pos[i]));
        let ec = m * phys.pressure(rho) / (rho * rho) * out[i].drho;
        rate += ek + ep + ec;
        scale += ek.abs() + ep.abs() + ec.abs();
    }
    (
        rate,
        [
            s.powers.p_delta,
            s.powers.p_nu,
            s.powers.p_s,
            s.powers.p_s_hat,
        ],
        scale,
    )
}

#[test]
fn energy_identity_with_walls_corners_gravity_and_viscosity() {
    let p = random_tank();
    for (name, phys) in cases() {
        for level in [None, Some(Level::detect())] {
            let (_, out) = passes(&phys, &p, level);
            let (rate, pw, scale) = budget(&phys, &p, &out);
            let sum: f64 = pw.iter().sum();
            assert!(
                (rate - sum).abs() < 1e-12 * scale,
                "{name} ({level:?}): dE/dt = {rate:e}, P_δ + P_ν + P_s + P̂_s = {sum:e}"
            );
            assert!(pw[2] != 0.0 && pw[3] != 0.0, "{name}: wall powers {pw:?}");
        }
    }
    // the test can fail: without the wall powers the identity is off by far more
    let (_, phys) = &cases()[0];
    let (_, out) = passes(phys, &p, None);
    let (rate, pw, scale) = budget(phys, &p, &out);
    assert!((rate - pw[0] - pw[1]).abs() > 1e-6 * scale);
}

#[test]
fn free_slip_walls_at_rest_without_gravity_do_no_work() {
    // P_s (pressure part, μ = 0) + P̂_s = 0 pair by pair, corners included
    let p = random_tank();
    let w = 12.0 * DX;
    for form in [Form::Delta, Form::Standard] {
        let phys = physics(form, 0.1, 0.0, 0.0, tank_walls(w, Slip::Free));
        let (_, out) = passes(&phys, &p, Some(Level::detect()));
        let s = phys.summarize(state(&p), &out);
        let scale = s.powers.p_s.abs().max(s.powers.p_s_hat.abs());
        assert!(scale > 0.0);
        assert!(
            (s.powers.p_s + s.powers.p_s_hat).abs() < 1e-12 * scale,
            "{form:?}: P_s = {:e}, P̂_s = {:e}",
            s.powers.p_s,
            s.powers.p_s_hat
        );
        // with gravity the hydrostatic shift does work on a moving state
        let phys = physics(form, 0.1, 0.0, 1.0, tank_walls(w, Slip::Free));
        let (_, out) = passes(&phys, &p, Some(Level::detect()));
        let s = phys.summarize(state(&p), &out);
        assert!((s.powers.p_s + s.powers.p_s_hat).abs() > 1e-8 * scale);
    }
}

#[test]
fn hydrostatic_consistency_at_the_floor_and_in_the_corners() {
    // ρ linear in the depth (the linearized hydrostatic state): ⟨∇ρ⟩^L exact and 𝒟_i = 0 to
    // round-off everywhere, floor and corners included (docs/physics.md §9)
    let (g, c0, depth) = (1.0, 10.0, 0.5);
    let rho = move |y: f64| 1.0 + g * (depth - y) / (c0 * c0);
    let p = block(16, 10, 0.1, 0.0, 0.0, rho, 3);
    let w = 16.0 * DX;
    let phys = physics(Form::Delta, 0.1, 0.0, g, tank_walls(w, Slip::Free));
    let exact = Vector([0.0, -g / (c0 * c0)]);
    let scale = g / (c0 * c0 * phys.h()); // ρ0 g/(c0² h)
    for level in [None, Some(Level::detect())] {
        let (grad, out) = passes(&phys, &p, level);
        let h = phys.h();
        let mut worst_wall: f64 = 0.0;
        for i in 0..p.len() {
            let near_wall = phys.boundaries.walls.min_distance(&p.pos[i].0) < 2.0 * h;
            let surface = p.pos[i][1] > 10.0 * DX - 2.0 * h;
            if surface {
                continue; // the free surface has no images: 𝒟 ≠ 0 there is physics (§3)
            }
            assert!(
                (grad[i] - exact).norm() < 1e-12 * exact.norm() * 100.0,
                "⟨∇ρ⟩ at {:?}: {:?}",
                p.pos[i].0,
                grad[i].0
            );
            let d = out[i].diffusion.abs() / scale;
            assert!(d < 1e-9, "𝒟 at {:?} = {d:e} of ρ0g/(c0²h)", p.pos[i].0);
            if near_wall {
                worst_wall = worst_wall.max(d);
            }
        }
        assert!(worst_wall < 1e-9);
    }
    // without the gradient correction of the images the floor term is O(1) of the scale:
    // the check above can fail
    let bad = p;
    let phys0 = physics(Form::Delta, 0.1, 0.0, 0.0, tank_walls(w, Slip::Free));
    let (_, out) = passes(&phys0, &bad, None);
    let floor_max = (0..bad.len())
        .filter(|&i| {
            bad.pos[i][1] < 2.0 * DX && bad.pos[i][0] > 4.0 * DX && bad.pos[i][0] < 12.0 * DX
        })
        .map(|i| out[i].diffusion.abs() / scale)
        .fold(0.0, f64::max);
    assert!(
        floor_max > 0.1,
        "floor 𝒟 without the hydrostatic images: {floor_max:e}"
    );
}

#[test]
fn the_wall_forces_add_up_to_the_force_of_the_images_on_the_fluid() {
    // F_W = −Σ_i m_i a_i^W(W) per wall (docs/physics.md §9): their sum is minus the images'
    // force on the fluid that the fast passes accumulate (Σ m a^W), corners included
    use deltasph_core::comm::Scope;
    let p = random_tank();
    for (name, phys) in cases() {
        let (grad, out) = passes(&phys, &p, Some(Level::detect()));
        let s = phys.summarize(state(&p), &out);
        let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.1 * DX).unwrap();
        let f = phys.wall_forces(&nl, state(&p), &grad, Scope::alone(p.len()), 0.0);
        assert_eq!(f.len(), 3);
        let scale: f64 = (0..p.len())
            .map(|i| p.mass[i] * out[i].acc_wall.norm())
            .sum();
        for c in 0..2 {
            let total: f64 = f.iter().map(|w| w[c]).sum();
            assert!(
                (total + s.wall_force[c]).abs() < 1e-12 * scale,
                "{name}: Σ_W F_W[{c}] = {total:e}, −Σ m a^W = {:e}",
                -s.wall_force[c]
            );
        }
        // the moving walls' power Ẇ_s = Σ_W F_W·u_W (F_W the images' force on the fluid,
        // minus the wall forces) is the ledger's, share by share (docs/physics.md §14)
        let walls = phys.boundaries.walls.at(0.0);
        let wdot: f64 = f
            .iter()
            .zip(&walls.walls)
            .map(|(fw, w)| -(fw[0] * w.u[0] + fw[1] * w.u[1]))
            .sum();
        assert!(
            (wdot - s.powers.wdot_s).abs() < 1e-12 * scale,
            "{name}: Σ F_W·u_W = {wdot:e}, Ẇ_s = {:e}",
            s.powers.wdot_s
        );
        assert_eq!(walls.any_moving(), wdot != 0.0, "{name}");
    }
    // free slip, no viscosity, no gravity (images of equal pressure): the tangential pressure
    // forces of the pairs (i, image of j) and (j, image of i) cancel, so a wall takes only its
    // normal component; gravity's hydrostatic shift breaks that symmetry (measured 5e-3 of the
    // floor's normal force here)
    let w = 12.0 * DX;
    for form in [Form::Delta, Form::Standard] {
        let phys = physics(form, 0.1, 0.0, 0.0, tank_walls(w, Slip::Free));
        let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.1 * DX).unwrap();
        let f = phys.wall_forces(&nl, state(&p), &[], Scope::alone(p.len()), 0.0);
        for (k, wall) in phys.boundaries.walls.walls.iter().enumerate() {
            let t = 1 - wall.axis;
            assert!(
                f[k][t].abs() < 1e-12 * f[k][wall.axis].abs(),
                "{form:?}, wall {k}: tangential {:e} against normal {:e}",
                f[k][t],
                f[k][wall.axis]
            );
        }
    }
    let (_, phys) = &cases()[0];
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.1 * DX).unwrap();
    let f = phys.wall_forces(&nl, state(&p), &[], Scope::alone(p.len()), 0.0);
    assert!(
        f[0][0].abs() > 1e-3 * f[0][1].abs(),
        "the test can fail: {f:?}"
    );
    assert_eq!(phys.boundaries.walls.names(), ["y0", "x0", "x1"]);
}
