//! Shared helpers of the core's integration tests: random numbers, lattices and the schemes'
//! physics (the application's tests use them too, through their own `common` module).
#![allow(dead_code)]

use deltasph_core::Vector;
use deltasph_core::kernel::Wendland;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{BodyForce, Form, Physics, viscous_k};

/// Deterministic pseudo-random numbers in [0, 1) (splitmix64).
pub fn rng(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E3779B97F4A7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// A disc of radius `r` on a lattice of spacing `dx`, centres at (i+½)dx, ρ = ρ0, m = ρ0dx².
pub fn disc(r: f64, dx: f64, rho0: f64) -> Particles<2> {
    let n = (r / dx).ceil() as i64 + 1;
    let mut p = Particles::default();
    for i in -n..n {
        for j in -n..n {
            let (x, y) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
            if x * x + y * y < r * r {
                p.push(Vector([x, y]), Vector::ZERO, rho0, rho0 * dx * dx);
            }
        }
    }
    p
}

/// A square patch with positions perturbed by ±`jitter`·dx, random velocities of magnitude
/// ≲ `u`, densities ρ0(1 ± `drho`).
pub fn perturbed_patch(
    n: usize,
    dx: f64,
    jitter: f64,
    u: f64,
    drho: f64,
    seed: u64,
) -> Particles<2> {
    let mut s = seed;
    let mut p = Particles::default();
    for i in 0..n {
        for j in 0..n {
            let x = i as f64 * dx + jitter * dx * (2.0 * rng(&mut s) - 1.0);
            let y = j as f64 * dx + jitter * dx * (2.0 * rng(&mut s) - 1.0);
            let vel = Vector([u * (2.0 * rng(&mut s) - 1.0), u * (2.0 * rng(&mut s) - 1.0)]);
            let rho = 1.0 + drho * (2.0 * rng(&mut s) - 1.0);
            p.push(
                Vector([x, y]),
                vel,
                rho,
                dx * dx * (1.0 + 0.05 * rng(&mut s)),
            );
        }
    }
    p
}

/// The three schemes of docs/physics.md §3 at h = 2dx, c0 = 15, ρ0 = 1.
pub fn physics(scheme: &str, dx: f64, body: BodyForce<2>) -> Physics<2> {
    let h = 2.0 * dx;
    let c0 = 15.0;
    let (form, delta, mu) = match scheme {
        "standard" => (Form::Standard, 0.0, 0.0),
        "delta" => (Form::Delta, 0.1, 0.0),
        "delta_viscous" => (Form::Delta, 0.1, 0.01),
        "alpha" => (Form::Standard, 0.0, 0.01 * h * c0 / viscous_k(2)),
        other => panic!("unknown scheme {other}"),
    };
    Physics {
        form,
        kernel: Wendland::new(h),
        c0,
        rho0: 1.0,
        delta,
        mu,
        viscous_form: Default::default(),
        p_b: 0.0,
        body,
        boundaries: Default::default(),
    }
}

pub const SCHEMES: [&str; 4] = ["standard", "delta", "delta_viscous", "alpha"];
