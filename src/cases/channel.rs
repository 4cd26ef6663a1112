//! The viscous channel flows with exact solutions (docs/physics.md §15): plane Couette and
//! Poiseuille start-up, periodic along x (§13), no-slip plates at y = 0 and y = H (mirror
//! images, §9; the upper Couette plate slides at U, §14).
//!
//! Units: the channel height H (= d) = 1, the velocity scale U (the plate's speed; u_max of
//! the steady Poiseuille profile) = 1, ρ0 = 1; ν = UH/Re; the time unit H²/ν. Couette: the plate
//! at y = H starts at U at t = 0,
//! ```text
//! u(y,t) = Uy/H + Σ_{n≥1} (2U(−1)^n/(nπ)) sin(nπy/H) exp(−n²π²νt/H²)
//! ```
//! with the steady wall power Ẇ_s = μU²L/H. Poiseuille (Morris, Fox & Zhu 1997): the body force
//! F = 8νU/d² along x from t = 0,
//! ```text
//! u(y,t) = (F/2ν)y(d − y) − Σ_{n≥0} 4Fd²/(νπ³(2n+1)³) sin((2n+1)πy/d) exp(−(2n+1)²π²νt/d²)
//! ```
//! The viscous term is Morris's by default (§15: Monaghan's lattice sum is 0.959ν at h/Δx = 2).
//! The probe bins the particles by y in layers of Δx and compares each layer's mean velocity
//! with the series at the layer's mean height.

use super::{AnyPrepared, Case, CaseProbe, Prepared, physics, simulation, strings};
use crate::boundary::periodic::Periodic;
use crate::io::config::{
    CaseSettings, ConfigError, Numerics, NumericsKeys, allowed, check_case, key_err, positive,
    within,
};
use crate::math::{Real, Vector};
use crate::particles::Particles;
use crate::scheme::{BodyForce, Physics, ViscousForm};
use crate::sim::{SimError, Simulation};
use crate::walls::{Motion, NoSlipImages, Slip, Wall, Walls};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which channel flow.
pub trait ChannelKind:
    Clone + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static
{
    const NAME: &'static str;
    const DESCRIPTION: &'static str;
    const KEYS: &'static [(&'static str, &'static str)];
    /// Re's default.
    const RE: f64;
    /// True: Couette (a sliding upper plate); false: Poiseuille (a body force).
    const COUETTE: bool;
}

macro_rules! channel_kind {
    ($ty:ident, $name:literal, $desc:literal, $re:expr, $couette:expr, $re_doc:literal, $res_doc:literal) => {
        #[derive(Clone, Copy, Debug, PartialEq, Default)]
        pub struct $ty;
        impl ChannelKind for $ty {
            const NAME: &'static str = $name;
            const DESCRIPTION: &'static str = $desc;
            const KEYS: &'static [(&'static str, &'static str)] = &[
                ("case", concat!("\"", $name, "\"")),
                ("resolution", $res_doc),
                ("Re", $re_doc),
                (
                    "c0",
                    "a number > 0 (speed of sound over the velocity scale U; default 10)",
                ),
                (
                    "p_b",
                    "a number >= 0 (background pressure over ρ0U², docs/physics.md §13; default 0)",
                ),
                (
                    "length",
                    "a number > 0 (the period along x over H; default 1)",
                ),
                (
                    "t_end",
                    "a number > 0 (physical time, H = U = 1; default H²/ν, the steady state)",
                ),
            ];
            const RE: f64 = $re;
            const COUETTE: bool = $couette;
        }
    };
}

channel_kind!(
    CouetteKind,
    "couette",
    "plane Couette start-up (docs/physics.md §15): periodic in x, the upper plate slides at U from t = 0; against the exact series",
    10.0,
    true,
    "a number in [0.01, 1000] (UH/ν; default 10)",
    "an integer in [4, 400] (H/Δx; default 20)"
);
channel_kind!(
    PoiseuilleKind,
    "poiseuille",
    "plane Poiseuille start-up (docs/physics.md §15; Morris, Fox & Zhu 1997): periodic in x, plates at rest, a body force from t = 0; against the exact series",
    1.0,
    false,
    "a number in [0.01, 1000] (u_max d/ν of the steady profile; default 1)",
    "an integer in [4, 400] (d/Δx; default 20)"
);

/// A channel flow's configuration (H = U = ρ0 = 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct ChannelConfig<K: ChannelKind> {
    pub case: String,
    pub resolution: u32,
    #[serde(rename = "Re")]
    pub re: f64,
    pub c0: f64,
    pub p_b: f64,
    pub length: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
    #[serde(skip)]
    pub kind: std::marker::PhantomData<K>,
}

pub type CouetteConfig = ChannelConfig<CouetteKind>;
pub type PoiseuilleConfig = ChannelConfig<PoiseuilleKind>;

impl<K: ChannelKind> Default for ChannelConfig<K> {
    fn default() -> Self {
        Self {
            case: K::NAME.into(),
            resolution: 20,
            re: K::RE,
            c0: 10.0,
            p_b: 0.0,
            length: 1.0,
            t_end: None,
            numerics: NumericsKeys::default(),
            kind: std::marker::PhantomData,
        }
    }
}

impl<K: ChannelKind> CaseSettings for ChannelConfig<K> {
    const NAME: &'static str = K::NAME;
    const DESCRIPTION: Option<&'static str> = Some(K::DESCRIPTION);
    const KEYS: &'static [(&'static str, &'static str)] = K::KEYS;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T<K> = ChannelConfig<K>;
        check_case::<T<K>>(&self.case)?;
        within::<T<K>>("resolution", self.resolution as f64, 4.0, 400.0)?;
        within::<T<K>>("Re", self.re, 0.01, 1000.0)?;
        positive::<T<K>>("c0", self.c0)?;
        if !(self.p_b >= 0.0 && self.p_b.is_finite()) {
            return key_err(
                "p_b",
                format!(
                    "invalid value for `p_b`: {} (allowed: {})",
                    self.p_b,
                    allowed::<T<K>>("p_b")
                ),
            );
        }
        positive::<T<K>>("length", self.length)?;
        // the period holds whole spacings
        let dx = 1.0 / self.resolution as f64;
        let cells = self.length / dx;
        if (cells - cells.round()).abs() > 1e-9 * cells {
            return key_err(
                "length",
                format!(
                    "invalid value for `length`: {} is not a whole number of spacings Δx = {dx} \
                     (allowed: a multiple of 1/resolution)",
                    self.length
                ),
            );
        }
        if self.numerics.mu != 0.0 {
            return key_err(
                "mu",
                format!(
                    "`mu` is set by `Re` in {} (ν = UH/Re): remove `mu` and set `Re`",
                    K::NAME
                ),
            );
        }
        if self.numerics.scheme == crate::io::config::SchemeKind::Alpha {
            return key_err(
                "scheme",
                format!(
                    "{} runs with its physical viscosity: use scheme \"delta\" or \"standard\"",
                    K::NAME
                ),
            );
        }
        let t_end = self.t_end.unwrap_or(self.re);
        positive::<T<K>>("t_end", t_end)?;
        self.t_end = Some(t_end);
        self.numerics.validate::<T<K>>(0.5)?;
        Ok(self)
    }
}

impl<K: ChannelKind> ChannelConfig<K> {
    pub fn numerics(&self) -> Numerics {
        let mut n = self.numerics.resolved(0.5);
        n.mu = self.nu();
        n.viscous_form = Some(n.viscous_form.unwrap_or(ViscousForm::Morris));
        n.no_slip_images = Some(n.no_slip_images.unwrap_or(NoSlipImages::SecondOrder));
        n
    }

    /// ν = UH/Re (H = U = 1).
    pub fn nu(&self) -> Real {
        1.0 / self.re
    }

    pub fn dx(&self) -> Real {
        1.0 / self.resolution as Real
    }

    /// Poiseuille's body force F = 8νU/d² (0 for Couette).
    pub fn force(&self) -> Real {
        if K::COUETTE { 0.0 } else { 8.0 * self.nu() }
    }

    /// The exact velocity u(y, t) (docs/physics.md §15).
    pub fn exact(&self, y: Real, t: Real) -> Real {
        let nu = self.nu();
        if K::COUETTE {
            let mut u = y;
            for n in 1..400 {
                let nf = n as Real;
                let e = (-(nf * PI).powi(2) * nu * t).exp();
                if e < 1e-18 && n > 4 {
                    break;
                }
                let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
                u += 2.0 * sign / (nf * PI) * (nf * PI * y).sin() * e;
            }
            u
        } else {
            let f = self.force();
            let mut u = f / (2.0 * nu) * y * (1.0 - y);
            for n in 0..400 {
                let k = (2 * n + 1) as Real;
                let e = (-(k * PI).powi(2) * nu * t).exp();
                if e < 1e-18 && n > 4 {
                    break;
                }
                u -= 4.0 * f / (nu * PI.powi(3) * k.powi(3)) * (k * PI * y).sin() * e;
            }
            u
        }
    }

    /// The lattice filling [0, L) × (0, 1) at rest, centres (i + ½)Δx.
    pub fn particles(&self) -> Particles<2> {
        let dx = self.dx();
        let nx = (self.length / dx).round() as usize;
        let ny = self.resolution as usize;
        let rho0 = self.numerics.rho0;
        let mut p = Particles::default();
        for i in 0..nx {
            for j in 0..ny {
                let x = Vector([(i as Real + 0.5) * dx, (j as Real + 0.5) * dx]);
                p.push(x, Vector::ZERO, rho0, rho0 * dx * dx);
            }
        }
        p
    }

    /// The plates (no-slip; Couette's upper one sliding at U) and the periodic x axis.
    pub fn physics(&self) -> Physics<2> {
        let n = self.numerics();
        let body = if K::COUETTE {
            BodyForce::None
        } else {
            BodyForce::Gravity {
                g: Vector([self.force(), 0.0]),
            }
        };
        let mut phys = physics(&n, self.dx(), self.c0, body);
        phys.p_b = self.p_b;
        let walls = vec![Wall::low(1, 0.0, Slip::No), Wall::high(1, 1.0, Slip::No)];
        let lid = if K::COUETTE {
            Motion::Constant {
                velocity: [1.0, 0.0, 0.0],
            }
        } else {
            Motion::Rest
        };
        phys.boundaries.walls = Walls::moving(walls, vec![Motion::Rest, lid]);
        phys.boundaries.periodic = Periodic::new(
            [true, false],
            Vector([0.0, 0.0]),
            Vector([self.length, 1.0]),
        )
        .expect("a validated length");
        phys
    }

    pub fn simulation(&self) -> Result<Simulation<2>, SimError> {
        let phys = self.physics();
        // (positions are wrapped at every list build: a particle stays within the skin of the
        // box along x)
        let bound = (
            Vector([-self.length, -1.0]),
            Vector([2.0 * self.length, 2.0]),
        );
        simulation(phys, self.particles(), &self.numerics(), bound)
    }
}

/// The channel's probe: per row the largest and the RMS difference of the layers' mean
/// velocity from the series (over U), the mean velocity, and (Couette) Ẇ_s over its steady
/// value μU²L/H.
pub struct ChannelProbe<K: ChannelKind> {
    cfg: ChannelConfig<K>,
    last: [f64; 3],
    /// The last row's profile: per layer (y, u, u_exact).
    profile: Vec<(Real, Real, Real)>,
}

impl<K: ChannelKind> ChannelProbe<K> {
    pub fn new(cfg: &ChannelConfig<K>) -> Self {
        ChannelProbe {
            cfg: cfg.clone(),
            last: [f64::NAN; 3],
            profile: Vec::new(),
        }
    }

    /// Per layer of Δx: (mean y, mean u, exact u at the mean y), the layers from the floor.
    pub fn profile(cfg: &ChannelConfig<K>, p: &Particles<2>, t: Real) -> Vec<(Real, Real, Real)> {
        let ny = cfg.resolution as usize;
        let dx = cfg.dx();
        let mut sums = vec![(0.0, 0.0, 0usize); ny];
        for i in 0..p.len() {
            let y = p.pos[i][1];
            let k = ((y / dx).floor().max(0.0) as usize).min(ny - 1);
            sums[k].0 += y;
            sums[k].1 += p.vel[i][0];
            sums[k].2 += 1;
        }
        sums.iter()
            .filter(|s| s.2 > 0)
            .map(|&(y, u, c)| {
                let (y, u) = (y / c as Real, u / c as Real);
                (y, u, cfg.exact(y, t))
            })
            .collect()
    }

    /// (max, RMS) of |u_layer − u_exact| over U.
    pub fn errors(profile: &[(Real, Real, Real)]) -> (Real, Real) {
        let mut max: Real = 0.0;
        let mut s2 = 0.0;
        for &(_, u, e) in profile {
            let d = (u - e).abs();
            max = super::nan_max(max, d);
            s2 += d * d;
        }
        (max, (s2 / profile.len().max(1) as Real).sqrt())
    }
}

impl<K: ChannelKind> CaseProbe<2> for ChannelProbe<K> {
    fn header(&self) -> Vec<String> {
        strings(&["t", "u_err_max", "u_err_rms", "u_mean", "wdot_over_steady"])
    }

    fn row(&mut self, sim: &Simulation<2>, p: &Particles<2>) -> Vec<f64> {
        let prof = Self::profile(&self.cfg, p, sim.t);
        let (max, rms) = Self::errors(&prof);
        let m: Real = p.mass.iter().sum();
        let u_mean = (0..p.len()).map(|i| p.mass[i] * p.vel[i][0]).sum::<Real>() / m;
        // μU²L/H with μ = ρ0ν
        let steady = self.cfg.numerics.rho0 * self.cfg.nu() * self.cfg.length;
        let wdot = if K::COUETTE {
            sim.ledger.powers.wdot_s / steady
        } else {
            f64::NAN
        };
        self.last = [max, rms, wdot];
        self.profile = prof;
        vec![sim.t, max, rms, u_mean, wdot]
    }

    fn energy_scale(&self) -> Option<f64> {
        // ½ρ0U²LH: the fluid at rest (Couette) has E_m0 = 0, and Poiseuille's E_p is a gauge
        Some(0.5 * self.cfg.numerics.rho0 * self.cfg.length)
    }

    fn summarize(&self, s: &mut crate::summary::Summary) {
        s.reference = Some(serde_json::json!({
            "u_err_max_over_u": self.last[0],
            "u_err_rms_over_u": self.last[1],
            "wdot_s_over_steady": if K::COUETTE { Some(self.last[2]) } else { None },
            "t_nu_over_h2": s.t * self.cfg.nu(),
            // the last state's layers: [y, u_SPH, u_exact] (the figure profile.png)
            "profile": self.profile.iter().map(|&(y, u, e)| [y, u, e]).collect::<Vec<_>>(),
        }));
    }
}

impl<K: ChannelKind> Case for ChannelConfig<K> {
    fn prepare(&self) -> Result<AnyPrepared, SimError> {
        let sim = self.simulation()?;
        let t_end = self.t_end();
        Ok(AnyPrepared::Two(Prepared {
            t_end,
            time_unit: 1.0 / self.nu(),
            time_unit_name: "H²/ν",
            probe: Box::new(ChannelProbe::new(self)),
            description: format!(
                "{}, {} particles, H/Δx = {}, Re = {}, c0 = {}U, p_b = {}, L = {}H, {} ({} viscosity), \
                 t_end = {t_end:.4} ({:.3} H²/ν)",
                K::NAME,
                sim.particles.len(),
                self.resolution,
                self.re,
                self.c0,
                self.p_b,
                self.length,
                self.numerics.scheme.label(),
                match self.numerics().viscous_form {
                    Some(ViscousForm::Monaghan) => "Monaghan's",
                    _ => "Morris's",
                },
                t_end * self.nu()
            ),
            sim,
        }))
    }

    fn t_end(&self) -> f64 {
        self.t_end.unwrap_or(self.re)
    }

    fn estimated_steps(&self) -> f64 {
        let h = self.numerics.h_over_dx * self.dx();
        let cfl = self.numerics.cfl.unwrap_or(0.5) * h / (self.c0 + 1.0);
        let visc = 0.125 * h * h / self.nu();
        self.t_end() / cfl.min(visc)
    }

    fn estimated_particles(&self) -> f64 {
        (self.resolution as f64).powi(2) * self.length
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_series_start_at_rest_and_end_at_the_steady_profiles() {
        let c = CouetteConfig::default();
        let p = PoiseuilleConfig::default();
        for y in [0.1, 0.37, 0.5, 0.9] {
            // (at t = 0 the sine series converges as 1/N: 400 terms leave 5e-3 at y = 0.9)
            assert!(c.exact(y, 0.0).abs() < 1e-2, "Couette at t = 0, y = {y}");
            assert!((c.exact(y, 1e3) - y).abs() < 1e-12);
            assert!(p.exact(y, 0.0).abs() < 1e-5, "Poiseuille at t = 0, y = {y}");
            assert!((p.exact(y, 1e3) - 4.0 * y * (1.0 - y)).abs() < 1e-12);
        }
        // u_max = Fd²/(8ν) = 1
        assert!((p.exact(0.5, 1e3) - 1.0).abs() < 1e-12);
        // the plates: u(0) = 0, Couette u(1) = U once started
        assert!(c.exact(0.0, 0.3).abs() < 1e-12 && (c.exact(1.0, 0.3) - 1.0).abs() < 1e-9);
    }
}
