//! The oscillating drop in 3D (our extension of the paper's Sec. V; docs/physics.md §11).
//!
//! A fluid sphere of radius R under the central force −B²r with the linear velocity field
//! u_k = A_k x_k, ΣA_k = 0, stays an ellipsoid of semi-axes a_k (the incompressible solution):
//! ```text
//! ȧ_k = A_k a_k,   Ȧ_k = −A_k² − B² + 2P/a_k²,   P = (Σ A_k² + 3B²)/(2 Σ a_k⁻²)
//! p = ρ0 P (1 − Σ x_k²/a_k²)
//! ```
//! (P follows from ΣȦ_k = 0, which keeps the volume.) The start is axisymmetric about z:
//! A = (−A0/2, −A0/2, A0), a_k = R, with the analytic pressure P0 = (A0²/4 + B²/2)R²,
//! ρ = ρ0 + p/c0², m = ρΔx³ on a Cartesian lattice (centres at (i+½)Δx) inside |r| < R.

use super::Three;
use super::oscillating_drop::{DropConfig, period_and_end};
use super::{AnyPrepared, Case, CaseProbe, Prepared, nan_max, physics, simulation, strings};
use crate::math::{Real, Vector};
use crate::particles::Particles;
use crate::scheme::{BodyForce, Physics};
use crate::sim::{SimError, Simulation};
use std::f64::consts::PI;

/// The 3D drop's configuration.
pub type Drop3dConfig = DropConfig<Three>;

/// Geometry and flow parameters of the 3D drop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drop3dGeometry {
    pub r: Real,
    pub b: Real,
    pub a0: Real,
    pub rho0: Real,
    pub c0: Real,
    /// R/Δx.
    pub resolution: u32,
}

/// The initial strain rates (A1, A2, A3) = (−A0/2, −A0/2, A0).
pub fn initial_rates(a0: Real) -> [Real; 3] {
    [-0.5 * a0, -0.5 * a0, a0]
}

/// P of the ellipsoid with semi-axes `a` and strain rates `rates` under −B²r.
pub fn pressure_scale(a: [Real; 3], rates: [Real; 3], b2: Real) -> Real {
    let sa2: Real = rates.iter().map(|x| x * x).sum();
    let inv: Real = a.iter().map(|x| 1.0 / (x * x)).sum();
    (sa2 + 3.0 * b2) / (2.0 * inv)
}

impl Drop3dGeometry {
    pub fn dx(&self) -> Real {
        self.r / self.resolution as Real
    }

    /// P0 = (A0²/4 + B²/2)R².
    pub fn p0(&self) -> Real {
        pressure_scale([self.r; 3], initial_rates(self.a0), self.b * self.b)
    }

    /// The initial particles.
    pub fn particles(&self) -> Particles<3> {
        let dx = self.dx();
        let n = self.resolution as i64 + 1;
        let rates = initial_rates(self.a0);
        let r2max = self.r * self.r;
        let p0 = self.p0();
        let mut p = Particles::default();
        for i in -n..n {
            for j in -n..n {
                for k in -n..n {
                    let x = [
                        (i as Real + 0.5) * dx,
                        (j as Real + 0.5) * dx,
                        (k as Real + 0.5) * dx,
                    ];
                    let r2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
                    if r2 >= r2max {
                        continue;
                    }
                    let pr = self.rho0 * p0 * (1.0 - r2 / r2max);
                    let rho = self.rho0 + pr / (self.c0 * self.c0);
                    p.push(
                        Vector(x),
                        Vector([rates[0] * x[0], rates[1] * x[1], rates[2] * x[2]]),
                        rho,
                        rho * dx * dx * dx,
                    );
                }
            }
        }
        p
    }

    /// The analytic mechanical energy of the start, E_m = (4π/15)ρR⁵(ΣA_k²/2 + 3B²/2)
    /// (constant in the incompressible solution).
    pub fn mechanical_energy(&self) -> Real {
        let sa2: Real = initial_rates(self.a0).iter().map(|x| x * x).sum();
        4.0 * PI / 15.0 * self.rho0 * self.r.powi(5) * 0.5 * (sa2 + 3.0 * self.b * self.b)
    }

    /// The largest semi-axis over one period of the analytic solution.
    pub fn a_max(&self) -> Real {
        let mut ode = Drop3dOde::new(self.r, self.b, self.a0);
        let period = Drop3dOde::period(self.r, self.b, self.a0);
        let mut m: Real = self.r;
        let steps = 400;
        for s in 1..=steps {
            ode.advance_to(period * s as Real / steps as Real);
            m = ode.a.iter().fold(m, |m, &x| m.max(x));
        }
        m
    }

    /// A box the fluid must stay in: particles beyond it mean the run has diverged.
    pub fn domain_bound(&self, h: Real) -> (Vector<3>, Vector<3>) {
        let w = 2.0 * self.a_max() + 10.0 * h;
        (Vector([-w; 3]), Vector([w; 3]))
    }
}

/// Second-moment semi-axes a_k = √(5 Σm x_k²/Σm) (exact for a uniform ellipsoid).
pub fn semi_axes_3d(p: &Particles<3>) -> [Real; 3] {
    let mut m = 0.0;
    let mut s = [0.0; 3];
    for i in 0..p.len() {
        m += p.mass[i];
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += p.mass[i] * p.pos[i][k] * p.pos[i][k];
        }
    }
    s.map(|x| (5.0 * x / m).sqrt())
}

/// The analytic ODE for (a_k, A_k), advanced with classic RK4 substeps small enough for
/// ~1e-10 accuracy over many periods.
#[derive(Clone, Copy, Debug)]
pub struct Drop3dOde {
    b2: Real,
    pub t: Real,
    /// The semi-axes a_k(t).
    pub a: [Real; 3],
    /// The strain rates A_k(t).
    pub rates: [Real; 3],
    h_max: Real,
}

type OdeState = ([Real; 3], [Real; 3]);

impl Drop3dOde {
    pub fn new(r: Real, b: Real, a0: Real) -> Self {
        let scale = b.abs().max(a0.abs()).max(1e-300);
        Self {
            b2: b * b,
            t: 0.0,
            a: [r; 3],
            rates: initial_rates(a0),
            h_max: 2e-4 / scale,
        }
    }

    fn rhs(&self, (a, rates): OdeState) -> OdeState {
        let p = pressure_scale(a, rates, self.b2);
        let mut da = [0.0; 3];
        let mut drates = [0.0; 3];
        for k in 0..3 {
            da[k] = rates[k] * a[k];
            drates[k] = -rates[k] * rates[k] - self.b2 + 2.0 * p / (a[k] * a[k]);
        }
        (da, drates)
    }

    fn rk4(&self, y: OdeState, h: Real) -> OdeState {
        let add = |y: OdeState, k: OdeState, f: Real| -> OdeState {
            let mut out = y;
            for i in 0..3 {
                out.0[i] += f * k.0[i];
                out.1[i] += f * k.1[i];
            }
            out
        };
        let k1 = self.rhs(y);
        let k2 = self.rhs(add(y, k1, 0.5 * h));
        let k3 = self.rhs(add(y, k2, 0.5 * h));
        let k4 = self.rhs(add(y, k3, h));
        let mut out = y;
        for i in 0..3 {
            out.0[i] += h / 6.0 * (k1.0[i] + 2.0 * k2.0[i] + 2.0 * k3.0[i] + k4.0[i]);
            out.1[i] += h / 6.0 * (k1.1[i] + 2.0 * k2.1[i] + 2.0 * k3.1[i] + k4.1[i]);
        }
        out
    }

    /// Advance to time `t` (≥ the current time).
    pub fn advance_to(&mut self, t: Real) {
        while self.t < t {
            let h = (t - self.t).min(self.h_max);
            (self.a, self.rates) = self.rk4((self.a, self.rates), h);
            self.t = if h == self.h_max { self.t + h } else { t };
        }
    }

    /// The period: the first return of the stretched axis a_3 to R from below (it starts at R
    /// growing), found by bisection on the last substep.
    pub fn period(r: Real, b: Real, a0: Real) -> Real {
        let mut ode = Self::new(r, b, a0);
        let mut prev = ode;
        let mut below = false;
        for _ in 0..100_000_000u64 {
            prev = ode;
            ode.advance_to(ode.t + ode.h_max);
            if ode.a[2] < r {
                below = true;
            }
            if below && ode.a[2] >= r {
                break;
            }
        }
        let (mut lo, mut hi) = (0.0, ode.t - prev.t);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let (a, _) = prev.rk4((prev.a, prev.rates), mid);
            if a[2] >= r {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        prev.t + 0.5 * (lo + hi)
    }
}

// ---- the case as a run: its physics, its simulation, its probe

/// The header of the 3D drop's `probes.csv`.
pub const DROP3D_PROBE_HEADER: &[&str] = &["t", "a", "b", "c", "a_exact", "b_exact", "c_exact"];

/// The 3D drop's physics: the central force, its numerics (K = 10 in α-SPH's μ).
pub fn drop3d_physics(cfg: &Drop3dConfig) -> Physics<3> {
    physics(
        &cfg.numerics(),
        cfg.r / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::Central { b2: cfg.b * cfg.b },
    )
}

pub fn drop3d_geometry(cfg: &Drop3dConfig) -> Drop3dGeometry {
    Drop3dGeometry {
        r: cfg.r,
        b: cfg.b,
        a0: cfg.a0,
        rho0: cfg.numerics.rho0,
        c0: cfg.c0(),
        resolution: cfg.resolution,
    }
}

/// The 3D drop's period T (from its ODE) and the run's end time.
pub fn drop3d_times(cfg: &Drop3dConfig) -> (f64, f64) {
    period_and_end(cfg, Drop3dOde::period(cfg.r, cfg.b, cfg.a0))
}

/// A ready-to-run 3D drop.
pub fn drop3d_simulation(cfg: &Drop3dConfig) -> Result<Simulation<3>, SimError> {
    let phys = drop3d_physics(cfg);
    let geo = drop3d_geometry(cfg);
    let domain = geo.domain_bound(phys.h());
    let n = cfg.numerics();
    simulation(phys, geo.particles(), &n, domain)
}

/// The 3D drop's probe: the second-moment semi-axes and the ODE's.
pub(crate) struct Drop3dProbe {
    ode: Drop3dOde,
    r: f64,
    a_err_max: f64,
}

impl CaseProbe<3> for Drop3dProbe {
    fn header(&self) -> Vec<String> {
        strings(DROP3D_PROBE_HEADER)
    }

    fn state(&self) -> Vec<f64> {
        let o = &self.ode;
        let mut v = vec![o.t];
        v.extend(o.a);
        v.extend(o.rates);
        v.push(self.a_err_max);
        v
    }

    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        let [t, a0, a1, a2, r0, r1, r2, err] = v else {
            anyhow::bail!("the checkpoint's probe state does not match the case");
        };
        self.ode.t = *t;
        self.ode.a = [*a0, *a1, *a2];
        self.ode.rates = [*r0, *r1, *r2];
        self.a_err_max = *err;
        Ok(())
    }

    fn row(&mut self, sim: &Simulation<3>, p: &Particles<3>) -> Vec<f64> {
        self.ode.advance_to(sim.t);
        let a = semi_axes_3d(p);
        // the largest error of the three axes
        for k in 0..3 {
            self.a_err_max = nan_max(self.a_err_max, (a[k] - self.ode.a[k]).abs() / self.r);
        }
        let mut row = vec![sim.t];
        row.extend(a);
        row.extend(self.ode.a);
        row
    }

    fn summarize(&self, s: &mut crate::summary::Summary) {
        s.period = Some(s.time_unit);
        s.a_error_max = Some(self.a_err_max);
    }
}

impl Case for Drop3dConfig {
    fn prepare(&self) -> Result<AnyPrepared, SimError> {
        let c = self;
        let (period, t_end) = drop3d_times(c);
        let sim = drop3d_simulation(c)?;
        Ok(AnyPrepared::Three(Prepared {
            t_end,
            time_unit: period,
            time_unit_name: "T",
            probe: Box::new(Drop3dProbe {
                ode: Drop3dOde::new(c.r, c.b, c.a0),
                r: c.r,
                a_err_max: 0.0,
            }),
            description: format!(
                "oscillating_drop_3d, {} particles, R/Δx = {}, {}, {}, t_end = {t_end:.4} \
                 ({:.2} periods)",
                sim.particles.len(),
                c.resolution,
                c.numerics.scheme.label(),
                crate::io::config::integrator_label(c.numerics.integrator),
                t_end / period
            ),
            sim,
        }))
    }

    fn t_end(&self) -> f64 {
        let c = self;
        drop3d_times(c).1
    }

    fn estimated_steps(&self) -> f64 {
        let c = self;
        let phys = drop3d_physics(c);
        let (_, t_end) = drop3d_times(c);
        t_end / (c.numerics.cfl.unwrap_or(2.0) * phys.h() / (phys.c0 + 1.5 * c.a0 * c.r))
    }

    fn estimated_particles(&self) -> f64 {
        let c = self;
        4.0 / 3.0 * std::f64::consts::PI * (c.resolution as f64).powi(3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ode_gives_the_issues_numbers() {
        // (A0 = B = R = 1): T = 4.649886; the stretched axis' max 1.848850 at
        // t = 1.2199 and min 0.467090 at t = 3.5448; the other two axes' max 1.463186
        let t = Drop3dOde::period(1.0, 1.0, 1.0);
        assert!((t - 4.649886).abs() < 2e-6, "T = {t}");
        let mut ode = Drop3dOde::new(1.0, 1.0, 1.0);
        let (mut max3, mut tmax, mut min3, mut tmin, mut max1) = (0.0f64, 0.0, 9.0f64, 0.0, 0.0f64);
        let n = 200_000;
        for s in 1..=n {
            let ts = t * s as f64 / n as f64;
            ode.advance_to(ts);
            if ode.a[2] > max3 {
                (max3, tmax) = (ode.a[2], ts);
            }
            if ode.a[2] < min3 {
                (min3, tmin) = (ode.a[2], ts);
            }
            max1 = max1.max(ode.a[0]);
            // the volume a1 a2 a3 = R³ and the axisymmetry a1 = a2 are kept
            assert!((ode.a[0] * ode.a[1] * ode.a[2] - 1.0).abs() < 1e-9);
            assert_eq!(ode.a[0], ode.a[1]);
        }
        assert!((max3 - 1.848850).abs() < 2e-6, "max {max3}");
        assert!((tmax - 1.2199).abs() < 1e-4, "at {tmax}");
        assert!((min3 - 0.467090).abs() < 2e-6, "min {min3}");
        assert!((tmin - 3.5448).abs() < 1e-4, "at {tmin}");
        assert!((max1 - 1.463186).abs() < 2e-6, "max a1 {max1}");
    }

    #[test]
    fn the_start_is_the_analytic_state() {
        let g = Drop3dGeometry {
            r: 1.0,
            b: 1.0,
            a0: 1.0,
            rho0: 1.0,
            c0: 15.0,
            resolution: 12,
        };
        // P0 = (A0²/4 + B²/2)R²
        assert!((g.p0() - 0.75).abs() < 1e-15);
        let p = g.particles();
        // the lattice volume approaches 4π/3
        let v = p.len() as f64 * g.dx().powi(3);
        assert!((v / (4.0 * PI / 3.0) - 1.0).abs() < 0.02, "{v}");
        // the velocity field is divergence-free and axisymmetric
        let m = p.momentum();
        assert!(m.norm() < 1e-12, "{m:?}");
        let ax = semi_axes_3d(&p);
        assert!((ax[0] - ax[1]).abs() < 1e-12 && (ax[0] - ax[2]).abs() < 1e-12);
        // E_C0/E_m0 = 1/1575 at c0 = 15 A0R (leading order), from the analytic integrals:
        // E_C0 = ρ0 P0² (32π/105) R⁷/(2c0²) and E_m0 = 0.6π
        let ec0 = 1.0 * 0.75f64.powi(2) * 32.0 * PI / 105.0 / (2.0 * 225.0);
        assert!((ec0 / g.mechanical_energy() - 1.0 / 1575.0).abs() < 1e-15);
        assert!((g.mechanical_energy() - 0.6 * PI).abs() < 1e-14);
    }
}
