//! The 3D dam break of Lobovsky et al. (2014, J. Fluids Struct. 48, 407–434) in a box tank with
//! mirror-image walls (docs/physics.md §10, "3D dam break").
//!
//! The experiment: a tank 1610 mm long and 150 mm wide, a water column 600 mm long and
//! H = 300 mm high against the back wall, released at t = 0; pressure sensors on the downstream
//! wall, on its centre line, 3, 15, 30 and 80 mm above the floor. In units of H: the column
//! 2H × H × W with W = 0.5H, the tank 5.3667H long (walls at x = 0 and x = 5.3667H, z = 0 and
//! z = W, the floor y = 0, no ceiling), gravity (0, −g, 0), the sensors S1–S4 at y = 0.01H,
//! 0.05H, 0.1H, 0.2667H (S4 is at the height of the 2D `dam_break_wall`'s P1). Each sensor is a
//! point probe: the Shepard average of p over the fluid and its images within the kernel's
//! support (the experiment's sensor is ~5 mm across; the probe sees ~4Δx). The reference of
//! `deltasph validate`: the mean pressure at S1 over t√(g/H) ∈ [3.5, 5.5], ≈ 0.59ρ0gH in the
//! experiment.

use super::gravity::{HydrostaticBlock, front, pressure_probe};
use super::{AnyPrepared, Case, CaseProbe, Prepared, physics, simulation, strings};
use crate::io::config::{
    CaseSettings, ConfigError, Numerics, NumericsKeys, check_case, is_whole_spacings, key_err,
    nonneg, positive, within,
};
use crate::math::{Real, Vector};
use crate::particles::Particles;
use crate::scheme::{BodyForce, Physics};
use crate::sim::{SimError, Simulation};
use crate::walls::{Slip, Wall, Walls};
use serde::{Deserialize, Serialize};

/// The tank's length over H (1610 mm / 300 mm).
pub const TANK_LENGTH: Real = 1610.0 / 300.0;
/// The column's length over H (600 mm / 300 mm).
pub const COLUMN_LENGTH: Real = 2.0;
/// The tank's (and the column's) width over H (150 mm / 300 mm).
pub const WIDTH: Real = 0.5;
/// The sensors' heights over H (3, 15, 30, 80 mm of the 300 mm column).
pub const SENSORS: [Real; 4] = [3.0 / 300.0, 15.0 / 300.0, 30.0 / 300.0, 80.0 / 300.0];
/// The experiment's mean pressure at S1 over t√(g/H) ∈ [3.5, 5.5], over ρ0gH (the reference
/// number this case is validated against).
pub const S1_PLATEAU: Real = 0.59;

/// The probes.csv header.
pub const PROBE_HEADER: &[&str] = &["t", "p_S1", "p_S2", "p_S3", "p_S4", "front_x"];

/// The geometry of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DamBreak3dGeometry {
    /// The column height H.
    pub h: Real,
    /// H/Δx.
    pub resolution: u32,
    pub g: Real,
    pub rho0: Real,
    pub c0: Real,
    pub slip: Slip,
}

impl DamBreak3dGeometry {
    pub fn dx(&self) -> Real {
        self.h / self.resolution as Real
    }

    pub fn tank_length(&self) -> Real {
        TANK_LENGTH * self.h
    }

    pub fn width(&self) -> Real {
        WIDTH * self.h
    }

    /// Particle layers along x, y, z (the column's length, height and width over Δx).
    pub fn cells(&self) -> [usize; 3] {
        let n = |l: Real| ((l * self.resolution as Real).round() as usize).max(1);
        [n(COLUMN_LENGTH), self.resolution.max(1) as usize, n(WIDTH)]
    }

    /// Floor, back and downstream walls, the two side walls.
    pub fn walls(&self) -> Walls {
        Walls::new(vec![
            Wall::low(1, 0.0, self.slip),
            Wall::low(0, 0.0, self.slip),
            Wall::high(0, self.tank_length(), self.slip),
            Wall::low(2, 0.0, self.slip),
            Wall::high(2, self.width(), self.slip),
        ])
    }

    /// The column at rest on the lattice (i + ½)Δx from the walls, the hydrostatic density of
    /// the linear EOS under its top y = H, m = ρΔx³.
    pub fn particles(&self) -> Particles<3> {
        let mut p = Particles::default();
        let block = HydrostaticBlock {
            origin: [0.0; 3],
            cells: self.cells(),
            dx: self.dx(),
            surface: self.h,
            g: self.g,
            rho0: self.rho0,
            c0: self.c0,
        };
        block.fill(&mut p, |_| Vector::ZERO);
        p
    }

    /// The box the fluid must stay in: the tank, up to 4× its length high.
    pub fn domain_bound(&self) -> (Vector<3>, Vector<3>) {
        let top = 4.0 * self.tank_length();
        (
            Vector([0.0, 0.0, 0.0]),
            Vector([self.tank_length(), top, self.width()]),
        )
    }

    /// The sensor points S1–S4 on the downstream wall's centre line.
    pub fn sensors(&self) -> [Vector<3>; 4] {
        SENSORS.map(|y| Vector([self.tank_length(), y * self.h, 0.5 * self.width()]))
    }
}

/// The probe: the four wall pressures and the front.
pub(crate) struct DamBreak3dProbe {
    geo: DamBreak3dGeometry,
}

impl CaseProbe<3> for DamBreak3dProbe {
    fn header(&self) -> Vec<String> {
        strings(PROBE_HEADER)
    }

    fn row(&mut self, sim: &Simulation<3>, p: &Particles<3>) -> Vec<f64> {
        let mut row = vec![sim.t];
        for x in self.geo.sensors() {
            row.push(pressure_probe(&sim.phys, p, x));
        }
        row.push(front(p, self.geo.dx()));
        row
    }

    fn summarize(&self, s: &mut crate::summary::Summary) {
        s.reference = Some(serde_json::json!({
            "sensor_heights_over_H": SENSORS.to_vec(),
            "rho0_g_H": self.geo.rho0 * self.geo.g * self.geo.h,
            "lobovsky_S1_mean_3.5_5.5_over_rho0_g_H": S1_PLATEAU,
        }));
    }
}

/// The keys of `dam_break_3d` and what they allow.
const KEYS: &[(&str, &str)] = &[
    ("case", "\"dam_break_3d\""),
    (
        "H",
        "a number > 0 (column height; the column is 2H × H × 0.5H, the tank 5.3667H × 0.5H)",
    ),
    ("resolution", "an integer in [2, 1000] (H/Δx)"),
    ("g", "a number > 0 (gravity, pointing −y)"),
    ("c0_factor", "a number > 0 (c0 = c0_factor·√(gH))"),
    ("nu", "a number >= 0 (kinematic viscosity; μ = mu + ρ0ν)"),
    ("slip", "one of \"free\", \"no\" (the walls' condition)"),
    ("t_end", "a number > 0 (physical time)"),
];

/// The default CFL number (RK4): 0.5, as for the 2D wall impact, whose E_tot error at CFL 2 is
/// percents at the impact.
const CFL: f64 = 0.5;

/// The 3D dam break's configuration and numerics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DamBreak3dConfig {
    pub case: String,
    #[serde(rename = "H")]
    pub big_h: f64,
    pub resolution: u32,
    pub g: f64,
    pub c0_factor: f64,
    pub nu: f64,
    pub slip: Slip,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
}

impl Default for DamBreak3dConfig {
    fn default() -> Self {
        Self {
            case: "dam_break_3d".into(),
            big_h: 1.0,
            resolution: 20,
            g: 1.0,
            c0_factor: 20.0,
            nu: 0.0,
            slip: Slip::Free,
            t_end: None,
            numerics: NumericsKeys::default(),
        }
    }
}

impl CaseSettings for DamBreak3dConfig {
    const NAME: &'static str = "dam_break_3d";
    const KEYS: &'static [(&'static str, &'static str)] = KEYS;
    const DESCRIPTION: Option<&'static str> = Some(
        "3D dam break in a box tank (Lobovsky et al. 2014), wall pressures at the sensors S1–S4",
    );

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        check_case::<Self>(&self.case)?;
        positive::<Self>("H", self.big_h)?;
        within::<Self>("resolution", self.resolution as f64, 2.0, 1000.0)?;
        // the tank is 0.5H wide and the fluid fills it: whole layers (an even resolution); an
        // odd one put the last layer on the side wall
        if !is_whole_spacings(WIDTH * self.big_h, self.big_h / self.resolution as f64) {
            return key_err(
                "resolution",
                format!(
                    "invalid value for `resolution`: {} (allowed: an even integer in [2, 1000]: \
                     the tank is 0.5H wide and the fluid fills it with whole particle layers)",
                    self.resolution
                ),
            );
        }
        positive::<Self>("g", self.g)?;
        positive::<Self>("c0_factor", self.c0_factor)?;
        nonneg::<Self>("nu", self.nu)?;
        let t_end = *self.t_end.get_or_insert(7.0 * self.time_unit());
        positive::<Self>("t_end", t_end)?;
        self.numerics.validate::<Self>(CFL)?;
        Ok(self)
    }
}

impl DamBreak3dConfig {
    /// √(H/g), the unit of the figures' time.
    pub fn time_unit(&self) -> f64 {
        (self.big_h / self.g).sqrt()
    }

    pub fn c0(&self) -> f64 {
        self.c0_factor * (self.g * self.big_h).sqrt()
    }

    pub fn numerics(&self) -> Numerics {
        let mut n = self.numerics.resolved(CFL);
        n.mu = self.numerics.mu + self.numerics.rho0 * self.nu;
        n
    }

    pub fn geometry(&self) -> DamBreak3dGeometry {
        DamBreak3dGeometry {
            h: self.big_h,
            resolution: self.resolution,
            g: self.g,
            rho0: self.numerics.rho0,
            c0: self.c0(),
            slip: self.slip,
        }
    }

    /// Gravity (0, −g, 0) and the five walls.
    pub fn physics(&self) -> Physics<3> {
        let geo = self.geometry();
        let mut phys = physics(
            &self.numerics(),
            geo.dx(),
            self.c0(),
            BodyForce::Gravity {
                g: Vector([0.0, -self.g, 0.0]),
            },
        );
        phys.boundaries.walls = geo.walls();
        phys
    }

    pub fn simulation(&self) -> Result<Simulation<3>, SimError> {
        let geo = self.geometry();
        simulation(
            self.physics(),
            geo.particles(),
            &self.numerics(),
            geo.domain_bound(),
        )
    }
}

impl Case for DamBreak3dConfig {
    fn prepare(&self) -> Result<AnyPrepared, SimError> {
        let sim = self.simulation()?;
        let geo = self.geometry();
        let t_end = Case::t_end(self);
        let unit = self.time_unit();
        Ok(AnyPrepared::Three(Prepared {
            t_end,
            time_unit: unit,
            time_unit_name: "√(H/g)",
            description: format!(
                "dam_break_3d, {} particles, H/Δx = {}, c0 = {:.4}, {} walls ({:?} slip), {}, \
                 {}, t_end = {t_end:.4} ({:.2} √(H/g))",
                sim.particles.len(),
                self.resolution,
                self.c0(),
                sim.phys.boundaries.walls.walls.len(),
                self.slip,
                self.numerics.scheme.label(),
                crate::io::config::integrator_label(self.numerics.integrator),
                t_end / unit
            ),
            probe: Box::new(DamBreak3dProbe { geo }),
            sim,
        }))
    }

    fn t_end(&self) -> f64 {
        self.t_end.unwrap_or(7.0 * self.time_unit())
    }

    /// From the CFL bound with the free-fall speed √(2gH).
    fn estimated_steps(&self) -> f64 {
        let h = self.numerics.h_over_dx * self.big_h / self.resolution as f64;
        let speed = self.c0() + (2.0 * self.g * self.big_h).sqrt();
        Case::t_end(self) / (self.numerics.cfl.unwrap_or(CFL) * h / speed)
    }

    fn estimated_particles(&self) -> f64 {
        let [nx, ny, nz] = self.geometry().cells();
        (nx * ny * nz) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_column_fills_its_box_at_hydrostatic_density() {
        let cfg = DamBreak3dConfig {
            resolution: 10,
            ..Default::default()
        }
        .validated()
        .unwrap();
        let geo = cfg.geometry();
        assert_eq!(geo.cells(), [20, 10, 5]);
        let p = geo.particles();
        assert_eq!(p.len(), 1000);
        // the mass is the column's volume 2H × H × 0.5H at ρ0 (+ the hydrostatic compression)
        let m: f64 = p.mass.iter().sum();
        assert!(m > 1.0 && m < 1.0 + 2e-3, "{m}");
        // every particle inside the tank, half a Δx from the walls at least
        let walls = geo.walls();
        for x in &p.pos {
            assert!(walls.min_distance(&x.0) >= 0.5 * geo.dx() - 1e-12);
        }
        let s = geo.sensors();
        assert!((s[3][1] - 0.8 / 3.0).abs() < 1e-12 && (s[0][2] - 0.25).abs() < 1e-12);
    }
}
