//! Solid walls in 3D (docs/physics.md §9 and §11): a box tank (floor and four
//! side walls) whose corners give up to 7 images per particle: the image tail against brute
//! force, the passes with images against the scalar reference and across SIMD levels bit for
//! bit, the energy identity with the wall powers, and 𝒟 = 0 for the hydrostatic state in the
//! corners.

use crate::common::rng;
use deltasph_core::Vector;
use deltasph_core::kernel::Wendland;
use deltasph_core::neighbors::NeighborList;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{
    BodyForce, Diffusion, Form, Level, Physics, StageOut, State, Workspace,
};
use deltasph_core::walls::{Slip, Wall, Walls};

const DX: f64 = 0.1;

fn state(p: &Particles<3>) -> State<'_, 3> {
    State {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        mass: &p.mass,
    }
}

/// A box tank [0, w] × [0, ∞) × [0, w]: the floor y = 0 and four side walls.
fn box_walls(w: f64, slip: Slip) -> Walls {
    Walls::new(vec![
        Wall::low(1, 0.0, slip),
        Wall::low(0, 0.0, slip),
        Wall::high(0, w, slip),
        Wall::low(2, 0.0, slip),
        Wall::high(2, w, slip),
    ])
}

/// n × ny × n particles on the lattice (i+½)Δx, jittered by ±`jitter`·Δx, velocities ≲ `u`,
/// density `rho(y)` with noise ±`drho`.
fn block(
    n: usize,
    ny: usize,
    jitter: f64,
    u: f64,
    drho: f64,
    rho: impl Fn(f64) -> f64,
    seed: u64,
) -> Particles<3> {
    let mut s = seed;
    let mut p = Particles::default();
    let mut r = move || 2.0 * rng(&mut s) - 1.0;
    for i in 0..n {
        for j in 0..ny {
            for k in 0..n {
                let x = Vector([i, j, k].map(|c| (c as f64 + 0.5) * DX));
                let x = x + Vector([r(), r(), r()]) * (jitter * DX);
                let v = Vector([r(), r(), r()]) * u;
                let d = rho(x[1]) * (1.0 + drho * r());
                p.push(x, v, d, DX * DX * DX * (1.0 + 0.02 * r()));
            }
        }
    }
    p
}

fn physics(form: Form, delta: f64, mu: f64, g: f64, walls: Walls) -> Physics<3> {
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
                g: Vector([0.0, -g, 0.0]),
            }
        },
        boundaries: deltasph_core::boundary::Boundaries::with_walls(walls),
    }
}

fn passes(
    phys: &Physics<3>,
    p: &Particles<3>,
    level: Option<Level>,
) -> (Vec<Vector<3>>, Vec<StageOut<3>>) {
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.1 * DX).unwrap();
    let mut g = vec![Vector::ZERO; p.len()];
    let mut out = vec![StageOut::default(); p.len()];
    let delta = phys.form == Form::Delta;
    match level {
        Some(level) => {
            let mut ws = Workspace::with_level(level);
            if delta {
                phys.renormalized_gradient_in(&mut ws, &nl, state(p), &mut g);
            }
            let d = if delta {
                Diffusion::Compute(&g)
            } else {
                Diffusion::Off
            };
            phys.stage_in(&mut ws, &nl, state(p), d, &mut out);
        }
        None => {
            if delta {
                phys.reference_renormalized_gradient(&nl, state(p), &mut g);
            }
            let d = if delta {
                Diffusion::Compute(&g)
            } else {
                Diffusion::Off
            };
            phys.reference_stage(&nl, state(p), d, &mut out);
        }
    }
    (g, out)
}

const N: usize = 8;

fn cases() -> Vec<(&'static str, Physics<3>)> {
    let w = N as f64 * DX;
    vec![
        (
            "delta, free slip, gravity",
            physics(Form::Delta, 0.1, 0.0, 1.0, box_walls(w, Slip::Free)),
        ),
        (
            "delta, no slip, viscous, gravity",
            physics(Form::Delta, 0.1, 0.02, 1.0, box_walls(w, Slip::No)),
        ),
        (
            "standard, no slip, viscous",
            physics(Form::Standard, 0.0, 0.02, 0.0, box_walls(w, Slip::No)),
        ),
    ]
}

fn random_tank() -> Particles<3> {
    block(N, 6, 0.15, 0.3, 0.01, |_| 1.0, 5)
}

#[test]
fn image_tail_matches_brute_force_with_triple_corners() {
    let p = random_tank();
    let phys = &cases()[1].1;
    let s = phys.kernel.support();
    let nl = NeighborList::build(&p.pos, s, 0.1 * DX).unwrap();
    let mut ws = Workspace::default();
    let mut g = vec![Vector::ZERO; p.len()];
    phys.renormalized_gradient_in(&mut ws, &nl, state(&p), &mut g);
    let tail = ws.tail();
    let pos = tail.positions();
    let mut per_parent = vec![0usize; p.len()];
    let mut triple = 0;
    for (k, (parent, set)) in tail.images().enumerate() {
        let x = p.pos[parent as usize];
        let mut expect = x;
        for (w, wall) in phys.boundaries.walls.walls.iter().enumerate() {
            if set & (1 << w) != 0 {
                assert!(wall.distance(&x.0) < s);
                expect[wall.axis] = 2.0 * wall.position - x[wall.axis];
            }
        }
        triple += (set.count_ones() == 3) as usize;
        per_parent[parent as usize] += 1;
        assert_eq!(pos[k].0, expect.0);
    }
    assert!(triple > 0, "the test state has triple-corner images");
    assert_eq!(*per_parent.iter().max().unwrap(), 7, "7 images in a corner");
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
        let scale_a = or.iter().map(|o| o.acc.norm()).fold(0.0, f64::max);
        let scale_r = or.iter().map(|o| o.drho.abs()).fold(0.0, f64::max);
        let mut first: Option<Vec<u64>> = None;
        for level in Level::available() {
            let (gl, ol) = passes(&phys, &p, Some(level));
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
                assert!((a.diffusion - b.diffusion).abs() < 1e-9, "{name}: 𝒟 {i}");
            }
            let bits: Vec<u64> = ol
                .iter()
                .flat_map(|o| {
                    [
                        o.drho,
                        o.acc[0],
                        o.acc[1],
                        o.acc[2],
                        o.drho_wall,
                        o.acc_wall[2],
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
        assert!(or.iter().any(|o| o.acc_wall.norm() > 0.0), "{name}");
    }
}

#[test]
fn energy_identity_with_walls_in_3d() {
    let p = random_tank();
    for (name, phys) in cases() {
        for level in [None, Some(Level::detect())] {
            let (_, out) = passes(&phys, &p, level);
            let s = phys.summarize(state(&p), &out);
            let (mut rate, mut scale) = (0.0, 0.0);
            for i in 0..p.len() {
                let (m, rho) = (p.mass[i], p.rho[i]);
                let ek = m * p.vel[i].dot(out[i].acc);
                let ep = -m * p.vel[i].dot(phys.body.force(p.pos[i]));
                let ec = m * phys.pressure(rho) / (rho * rho) * out[i].drho;
                rate += ek + ep + ec;
                scale += ek.abs() + ep.abs() + ec.abs();
            }
            let sum = s.powers.p_delta + s.powers.p_nu + s.powers.p_s + s.powers.p_s_hat;
            assert!(
                (rate - sum).abs() < 1e-12 * scale,
                "{name} ({level:?}): dE/dt = {rate:e}, powers = {sum:e}"
            );
            assert!(s.powers.p_s != 0.0 && s.powers.p_s_hat != 0.0, "{name}");
            // the check can fail: without the wall powers it is off by far more
            assert!(
                (rate - s.powers.p_delta - s.powers.p_nu).abs() > 1e-6 * scale,
                "{name}"
            );
        }
    }
}

#[test]
fn hydrostatic_consistency_in_the_3d_corners() {
    // ρ linear in the depth: ⟨∇ρ⟩^L exact and 𝒟 = 0 to round-off below the free-surface layer,
    // along the floor, the side walls and in the triple corners
    let (g, c0, ny) = (1.0, 10.0, 10);
    let depth = ny as f64 * DX;
    let rho = move |y: f64| 1.0 + g * (depth - y) / (c0 * c0);
    let p = block(N, ny, 0.1, 0.0, 0.0, rho, 3);
    let w = N as f64 * DX;
    let phys = physics(Form::Delta, 0.1, 0.0, g, box_walls(w, Slip::Free));
    let exact = Vector([0.0, -g / (c0 * c0), 0.0]);
    let scale = g / (c0 * c0 * phys.h());
    let h = phys.h();
    for level in [None, Some(Level::detect())] {
        let (grad, out) = passes(&phys, &p, level);
        let mut corners = 0;
        for i in 0..p.len() {
            if p.pos[i][1] > depth - 2.0 * h {
                continue; // the free surface has no images
            }
            assert!(
                (grad[i] - exact).norm() < 1e-10 * exact.norm(),
                "⟨∇ρ⟩ at {:?}: {:?}",
                p.pos[i].0,
                grad[i].0
            );
            let d = out[i].diffusion.abs() / scale;
            assert!(d < 1e-9, "𝒟 at {:?} = {d:e} of ρ0g/(c0²h)", p.pos[i].0);
            let x = p.pos[i].0;
            let near = |c: f64| c < 2.0 * h || c > w - 2.0 * h;
            corners += (near(x[0]) && near(x[2]) && x[1] < 2.0 * h) as usize;
        }
        assert!(corners > 0, "triple corners checked");
    }
    // without the hydrostatic images (g = 0 in the image rule) the floor's 𝒟 is O(1)
    let phys0 = physics(Form::Delta, 0.1, 0.0, 0.0, box_walls(w, Slip::Free));
    let (_, out) = passes(&phys0, &p, None);
    let floor_max = (0..p.len())
        .filter(|&i| p.pos[i][1] < 2.0 * DX)
        .map(|i| out[i].diffusion.abs() / scale)
        .fold(0.0, f64::max);
    assert!(
        floor_max > 0.1,
        "floor 𝒟 without the hydrostatic images: {floor_max:e}"
    );
}
