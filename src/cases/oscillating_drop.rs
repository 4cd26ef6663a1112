//! Oscillating drop under the central force −B²r (paper Sec. V; docs/physics.md §6).
//!
//! Analytic incompressible solution (Monaghan & Rafiee 2013): u = A x, v = −A y on an ellipse of
//! semi-axes a (x) and b (y) with
//! ```text
//! a' = A a,  b' = −A b,  ab = R²,  A' = (A² + B²)(b² − a²)/(a² + b²)
//! p = ρ P(t)(1 − x²/a² − y²/b²),  P = (A² + B²) R⁴/(a² + b²)
//! ```
//! Initial condition: a Cartesian lattice (centres at (i+½)Δx) inside |r| < R, u = A0 x,
//! v = −A0 y, the analytic pressure p = ρ0 P0 (1 − r²/R²) with P0 = (A0² + B²)R²/2,
//! ρ = ρ0 + p/c0², m = ρΔx².

use super::{
    AnyPrepared, Case, CaseDim, CaseProbe, Prepared, Two, nan_max, physics, simulation, strings,
};
use crate::comm::Comm;
use crate::io::config::{
    CaseSettings, ConfigError, Numerics, NumericsKeys, check_case, key_err, positive, within,
};
use crate::math::{Real, Vector};
use crate::particles::Particles;
use crate::scheme::{BodyForce, Physics};
use crate::sim::{SimError, Simulation};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::Arc;

/// Geometry and flow parameters of the drop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DropGeometry {
    pub r: Real,
    pub b: Real,
    pub a0: Real,
    pub rho0: Real,
    pub c0: Real,
    /// R/Δx.
    pub resolution: u32,
}

impl DropGeometry {
    pub fn dx(&self) -> Real {
        self.r / self.resolution as Real
    }

    /// P0 = (A0² + B²)R²/2.
    pub fn p0(&self) -> Real {
        0.5 * (self.a0 * self.a0 + self.b * self.b) * self.r * self.r
    }

    /// The initial particles (docs/physics.md §6).
    pub fn particles(&self) -> Particles<2> {
        let dx = self.dx();
        let n = self.resolution as i64 + 1;
        let mut p = Particles::default();
        let r2max = self.r * self.r;
        for i in -n..n {
            for j in -n..n {
                let x = (i as Real + 0.5) * dx;
                let y = (j as Real + 0.5) * dx;
                let r2 = x * x + y * y;
                if r2 >= r2max {
                    continue;
                }
                let pr = self.rho0 * self.p0() * (1.0 - r2 / r2max);
                let rho = self.rho0 + pr / (self.c0 * self.c0);
                p.push(
                    Vector([x, y]),
                    Vector([self.a0 * x, -self.a0 * y]),
                    rho,
                    rho * dx * dx,
                );
            }
        }
        p
    }

    /// Analytic mechanical energy E_m = πρR⁴(A0² + B²)/4 (constant).
    pub fn mechanical_energy(&self) -> Real {
        PI * self.rho0 * self.r.powi(4) * (self.a0 * self.a0 + self.b * self.b) / 4.0
    }

    /// a_max of the analytic ellipse: B²(a² + R⁴/a²) = 2R²(A0² + B²) at A = 0.
    pub fn a_max(&self) -> Real {
        let k = (self.a0 / self.b).powi(2);
        let s = (1.0 + k) + ((1.0 + k).powi(2) - 1.0).sqrt();
        self.r * s.sqrt()
    }

    /// A box the fluid must stay in: particles beyond it mean the run has diverged.
    pub fn domain_bound(&self, h: Real) -> (Vector<2>, Vector<2>) {
        let w = 2.0 * self.a_max() + 10.0 * h;
        (Vector([-w, -w]), Vector([w, w]))
    }
}

/// Second-moment semi-axes a = 2√(Σm x²/Σm), b = 2√(Σm y²/Σm) (exact for a uniform ellipse)
/// and the extents max|x|, max|y|.
pub fn semi_axes(p: &Particles<2>) -> (Real, Real, Real, Real) {
    let (mut m, mut mx2, mut my2, mut ex, mut ey) = (0.0, 0.0, 0.0, 0.0f64, 0.0f64);
    for i in 0..p.len() {
        let (x, y) = (p.pos[i][0], p.pos[i][1]);
        m += p.mass[i];
        mx2 += p.mass[i] * x * x;
        my2 += p.mass[i] * y * y;
        ex = ex.max(x.abs());
        ey = ey.max(y.abs());
    }
    (2.0 * (mx2 / m).sqrt(), 2.0 * (my2 / m).sqrt(), ex, ey)
}

/// The analytic ODE for (A, a), advanced with classic RK4 substeps small enough for ~1e-10
/// accuracy over many periods.
#[derive(Clone, Copy, Debug)]
pub struct DropOde {
    r: Real,
    b2: Real,
    pub t: Real,
    /// A(t).
    pub big_a: Real,
    /// a(t).
    pub a: Real,
    h_max: Real,
}

impl DropOde {
    pub fn new(r: Real, b: Real, a0: Real) -> Self {
        let scale = b.abs().max(a0.abs()).max(1e-300);
        Self {
            r,
            b2: b * b,
            t: 0.0,
            big_a: a0,
            a: r,
            h_max: 2e-4 / scale,
        }
    }

    #[inline]
    fn rhs(&self, big_a: Real, a: Real) -> (Real, Real) {
        let b = self.r * self.r / a;
        let (a2, b2) = (a * a, b * b);
        ((big_a * big_a + self.b2) * (b2 - a2) / (a2 + b2), big_a * a)
    }

    fn rk4(&self, big_a: Real, a: Real, h: Real) -> (Real, Real) {
        let (k1a, k1x) = self.rhs(big_a, a);
        let (k2a, k2x) = self.rhs(big_a + 0.5 * h * k1a, a + 0.5 * h * k1x);
        let (k3a, k3x) = self.rhs(big_a + 0.5 * h * k2a, a + 0.5 * h * k2x);
        let (k4a, k4x) = self.rhs(big_a + h * k3a, a + h * k3x);
        (
            big_a + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
            a + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
        )
    }

    /// Advance to time `t` (≥ the current time).
    pub fn advance_to(&mut self, t: Real) {
        while self.t < t {
            let h = (t - self.t).min(self.h_max);
            let (na, nx) = self.rk4(self.big_a, self.a, h);
            self.big_a = na;
            self.a = nx;
            self.t = if h == self.h_max { self.t + h } else { t };
        }
    }

    /// b = R²/a.
    pub fn b(&self) -> Real {
        self.r * self.r / self.a
    }

    /// The period: the first return of a(t) to R from below (a starts at R growing), found by
    /// bisection on the last substep.
    pub fn period(r: Real, b: Real, a0: Real) -> Real {
        let mut ode = Self::new(r, b, a0);
        let mut prev = ode;
        let mut below = false;
        for _ in 0..100_000_000u64 {
            prev = ode;
            ode.advance_to(ode.t + ode.h_max);
            if ode.a < r {
                below = true;
            }
            if below && ode.a >= r {
                break;
            }
        }
        // bisection on the step length from `prev`
        let (mut lo, mut hi) = (0.0, ode.t - prev.t);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let (_, x) = prev.rk4(prev.big_a, prev.a, mid);
            if x >= r {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        prev.t + 0.5 * (lo + hi)
    }
}

// ---- the case as a run: its physics, its simulation, its probe

/// The header of the drop's `probes.csv`.
pub const DROP_PROBE_HEADER: &[&str] =
    &["t", "a", "b", "a_exact", "b_exact", "a_extent", "b_extent"];

/// The physics of a drop configuration.
pub fn drop_physics(cfg: &DropConfig) -> Physics<2> {
    physics(
        &cfg.numerics(),
        cfg.r / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::Central { b2: cfg.b * cfg.b },
    )
}

pub fn drop_geometry(cfg: &DropConfig) -> DropGeometry {
    DropGeometry {
        r: cfg.r,
        b: cfg.b,
        a0: cfg.a0,
        rho0: cfg.numerics.rho0,
        c0: cfg.c0(),
        resolution: cfg.resolution,
    }
}

/// The drop's period T (from the analytic ODE) and the run's end time.
pub fn drop_times(cfg: &DropConfig) -> (f64, f64) {
    period_and_end(cfg, DropOde::period(cfg.r, cfg.b, cfg.a0))
}

/// The period and the end time of a drop (`t_end`, or `periods` periods, 12 by default).
pub(crate) fn period_and_end<K: CaseDim>(cfg: &DropConfig<K>, period: f64) -> (f64, f64) {
    let t_end = match (cfg.t_end, cfg.periods) {
        (Some(t), _) => t,
        (None, Some(p)) => p * period,
        (None, None) => 12.0 * period,
    };
    (period, t_end)
}

/// A ready-to-run drop simulation.
pub fn drop_simulation(cfg: &DropConfig) -> Result<Simulation<2>, SimError> {
    let phys = drop_physics(cfg);
    let geo = drop_geometry(cfg);
    let domain = geo.domain_bound(phys.h());
    simulation(phys, geo.particles(), &cfg.numerics(), domain)
}

/// One rank of a distributed drop run (collective; see [`Simulation::into_rank`]).
pub fn drop_simulation_distributed(
    cfg: &DropConfig,
    comm: Arc<dyn Comm>,
    partition: crate::dist::Partition,
) -> Result<Simulation<2>, SimError> {
    drop_simulation(cfg)?.into_rank(comm, partition)
}

/// The drop's probe: the second-moment semi-axes and the ODE's.
pub(crate) struct DropProbe {
    ode: DropOde,
    r: f64,
    a_err_max: f64,
}

impl CaseProbe<2> for DropProbe {
    fn header(&self) -> Vec<String> {
        strings(DROP_PROBE_HEADER)
    }

    fn state(&self) -> Vec<f64> {
        let o = &self.ode;
        vec![o.t, o.big_a, o.a, self.a_err_max]
    }

    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        let [t, big_a, a, err] = v else {
            anyhow::bail!("the checkpoint's probe state does not match the case");
        };
        self.ode.t = *t;
        self.ode.big_a = *big_a;
        self.ode.a = *a;
        self.a_err_max = *err;
        Ok(())
    }

    fn row(&mut self, sim: &Simulation<2>, p: &Particles<2>) -> Vec<f64> {
        self.ode.advance_to(sim.t);
        let (a, b, ea, eb) = semi_axes(p);
        self.a_err_max = nan_max(self.a_err_max, (a - self.ode.a).abs() / self.r);
        vec![sim.t, a, b, self.ode.a, self.ode.b(), ea, eb]
    }

    fn summarize(&self, s: &mut crate::summary::Summary) {
        s.period = Some(s.time_unit);
        s.a_error_max = Some(self.a_err_max);
    }
}

impl Case for DropConfig {
    fn prepare(&self) -> Result<AnyPrepared, SimError> {
        let c = self;
        let (period, t_end) = drop_times(c);
        let sim = drop_simulation(c)?;
        Ok(AnyPrepared::Two(Prepared {
            t_end,
            time_unit: period,
            time_unit_name: "T",
            probe: Box::new(DropProbe {
                ode: DropOde::new(c.r, c.b, c.a0),
                r: c.r,
                a_err_max: 0.0,
            }),
            description: format!(
                "oscillating_drop, {} particles, R/Δx = {}, {}, {}, t_end = {t_end:.4} \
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
        drop_times(c).1
    }

    fn estimated_steps(&self) -> f64 {
        let c = self;
        let phys = drop_physics(c);
        let (_, t_end) = drop_times(c);
        t_end / (c.numerics.cfl.unwrap_or(2.0) * phys.h() / (phys.c0 + 1.5 * c.a0 * c.r))
    }

    fn estimated_particles(&self) -> f64 {
        let c = self;
        std::f64::consts::PI * (c.resolution as f64).powi(2)
    }
}

// ---- the configuration: the keys of the drop (2D and 3D)

/// Every key of the drop case with the values it allows (used in all error messages).
pub(crate) const DROP_KEYS: &[(&str, &str)] = &[
    ("case", "\"oscillating_drop\""),
    ("R", "a number > 0 (drop radius)"),
    ("B", "a number > 0 (central force −B²r)"),
    ("A0", "a number > 0 (initial strain rate)"),
    ("c0_factor", "a number > 0 (c0 = c0_factor·A0·R)"),
    ("resolution", "an integer in [2, 4000] (R/Δx)"),
    ("periods", "a number > 0 (not together with t_end)"),
    ("t_end", "a number > 0 (not together with periods)"),
];

/// Every key of the 3D drop: the 2D drop's (A0 along z).
pub(crate) const DROP3D_KEYS: &[(&str, &str)] = &[
    ("case", "\"oscillating_drop_3d\""),
    ("R", "a number > 0 (sphere radius)"),
    ("B", "a number > 0 (central force −B²r)"),
    (
        "A0",
        "a number > 0 (initial strain rate along z; −A0/2 along x and y)",
    ),
    ("c0_factor", "a number > 0 (c0 = c0_factor·A0·R)"),
    ("resolution", "an integer in [2, 400] (R/Δx)"),
    ("periods", "a number > 0 (not together with t_end)"),
    ("t_end", "a number > 0 (not together with periods)"),
];

/// The oscillating-drop case (docs/physics.md §6) with the numerics of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct DropConfig<K: CaseDim = Two> {
    pub case: String,
    #[serde(rename = "R")]
    pub r: f64,
    #[serde(rename = "B")]
    pub b: f64,
    #[serde(rename = "A0")]
    pub a0: f64,
    pub c0_factor: f64,
    pub resolution: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub periods: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
    #[serde(skip)]
    pub dim: std::marker::PhantomData<K>,
}

impl<K: CaseDim> Default for DropConfig<K> {
    fn default() -> Self {
        Self {
            case: K::DROP_NAME.into(),
            r: 1.0,
            b: 1.0,
            a0: 1.0,
            c0_factor: 15.0,
            resolution: K::RESOLUTION,
            periods: None,
            t_end: None,
            dim: std::marker::PhantomData,
            numerics: NumericsKeys::default(),
        }
    }
}

impl<K: CaseDim> CaseSettings for DropConfig<K> {
    const NAME: &'static str = K::DROP_NAME;
    const KEYS: &'static [(&'static str, &'static str)] = K::DROP_KEYS;
    const DESCRIPTION: Option<&'static str> = Some(K::DROP_DESCRIPTION);

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T<K> = DropConfig<K>;
        check_case::<T<K>>(&self.case)?;
        positive::<T<K>>("R", self.r)?;
        positive::<T<K>>("B", self.b)?;
        positive::<T<K>>("A0", self.a0)?;
        positive::<T<K>>("c0_factor", self.c0_factor)?;
        within::<T<K>>("resolution", self.resolution as f64, 2.0, K::MAX_RESOLUTION)?;
        match (self.periods, self.t_end) {
            (Some(_), Some(_)) => {
                return key_err(
                    "periods",
                    "`periods` and `t_end` both given: choose one (allowed: \
                     periods = a number > 0, or t_end = a number > 0)",
                );
            }
            (Some(p), None) => positive::<T<K>>("periods", p)?,
            (None, Some(t)) => positive::<T<K>>("t_end", t)?,
            (None, None) => self.periods = Some(12.0),
        }
        self.numerics.validate::<T<K>>(2.0)?;
        Ok(self)
    }
}

impl<K: CaseDim> DropConfig<K> {
    pub fn c0(&self) -> f64 {
        self.c0_factor * self.a0 * self.r
    }

    pub fn numerics(&self) -> Numerics {
        self.numerics.resolved(2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_and_extremes_match_the_table() {
        // docs/physics.md §6 table: A0/B, T·B, a_max/R
        let table = [
            (0.5, 4.567374, std::f64::consts::SQRT_2),
            (1.0, 4.827343, 1.931852),
            (1.5, 5.079918, 2.518398),
            (2.0, 5.281274, 3.146264),
        ];
        for (ratio, tb, amax) in table {
            let t = DropOde::period(1.0, 1.0, ratio);
            assert!((t - tb).abs() < 2e-6, "A0/B={ratio}: T={t}");
            let g = DropGeometry {
                r: 1.0,
                b: 1.0,
                a0: ratio,
                rho0: 1.0,
                c0: 15.0,
                resolution: 10,
            };
            assert!((g.a_max() - amax).abs() < 2e-6);
            // the ODE reaches a_max at the quarter-ish point where A = 0
            let mut ode = DropOde::new(1.0, 1.0, ratio);
            let mut seen: f64 = 0.0;
            while ode.t < t {
                ode.advance_to(ode.t + 1e-3);
                seen = seen.max(ode.a);
            }
            assert!((seen - amax).abs() < 1e-5, "max a {seen}");
        }
        // scaling: T·B depends only on A0/B
        let t2 = DropOde::period(1.0, 2.0, 2.0);
        assert!((t2 * 2.0 - 4.827343).abs() < 2e-6);
    }

    #[test]
    fn ode_conserves_the_invariant() {
        // (A² + B²)(a² + b²) = 2R²(A0² + B²)
        let mut ode = DropOde::new(1.3, 0.8, 1.1);
        let inv0 = 2.0 * 1.3f64.powi(2) * (1.1f64.powi(2) + 0.64);
        for k in 1..50 {
            ode.advance_to(k as f64 * 0.3);
            let inv = (ode.big_a.powi(2) + 0.64) * (ode.a.powi(2) + ode.b().powi(2));
            assert!((inv - inv0).abs() < 1e-10 * inv0);
        }
    }

    #[test]
    fn initial_lattice() {
        let g = DropGeometry {
            r: 1.0,
            b: 1.0,
            a0: 1.0,
            rho0: 1.0,
            c0: 15.0,
            resolution: 20,
        };
        let p = g.particles();
        let n = p.len() as f64;
        assert!((n / (PI * 400.0) - 1.0).abs() < 0.02, "N = {n}");
        let (a, b, _, _) = semi_axes(&p);
        assert!((a - 1.0).abs() < 0.01 && (b - 1.0).abs() < 0.01);
    }
}
