//! A tank the user describes in a case file (`case = "tank"`): fluid blocks on the lattice with
//! the hydrostatic pressure below each block's surface, planar walls, gravity, pressure probes
//! and surface gauges (the keys: `io/config.rs`, `TANK_KEYS`).

use super::gravity as grav;
use super::{AnyPrepared, Case, CaseProbe, Prepared, physics};
use crate::io::config::{
    CaseSettings, ConfigError, Numerics, NumericsKeys, check_case, entry_err, err, key_err, nonneg,
    positive,
};
use crate::math::Vector;
use crate::particles::Particles;
use crate::scheme::BodyForce;
use crate::sim::{SimError, Simulation};
use crate::timestep::TimeStep;
use crate::walls::Slip;
use serde::{Deserialize, Serialize};

/// A tank the user described: its blocks on the lattice with the hydrostatic pressure of the
/// vertical gravity below each block's surface, its walls, its probes.
fn prepare_user_tank(c: &TankConfig) -> Result<Prepared<2>, SimError> {
    let n = c.numerics();
    let c0 = c.c0.expect("validated");
    let g = Vector(c.gravity);
    let mut phys = physics(&n, c.dx, c0, BodyForce::Gravity { g });
    phys.walls = c.walls().expect("validated");
    let mut p = crate::particles::Particles::default();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for b in &c.fluid {
        let cells = |a: [f64; 2]| ((a[1] - a[0]) / c.dx).round().max(1.0) as usize;
        let block = grav::HydrostaticBlock {
            origin: [b.x[0], b.y[0]],
            cells: [cells(b.x), cells(b.y)],
            dx: c.dx,
            surface: b.surface.unwrap_or(b.y[1]),
            // the hydrostatic pressure of the vertical gravity (none if it points up)
            g: (-c.gravity[1]).max(0.0),
            rho0: c.numerics.rho0,
            c0,
        };
        block.fill(&mut p, |_, _| Vector(b.velocity));
        lo = [lo[0].min(b.x[0]), lo[1].min(b.y[0])];
        hi = [hi[0].max(b.x[1]), hi[1].max(b.y[1])];
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let domain = (
        Vector([lo[0] - 10.0 * span, lo[1] - 10.0 * span]),
        Vector([hi[0] + 10.0 * span, hi[1] + 10.0 * span]),
    );
    let ts = TimeStep {
        cfl: n.cfl,
        fixed: n.dt,
    };
    let sim = Simulation::new(phys, p, n.integrator, ts, n.skin_over_h, Some(domain))?;
    let depth = c.depth().max(c.dx);
    let unit = (depth / c.g().max(1e-300)).sqrt();
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain(c.probe.iter().map(|p| p.name.clone()))
        .chain(c.gauge.iter().map(|g| g.name.clone()))
        .collect();
    Ok(Prepared {
        t_end: c.t_end,
        time_unit: unit,
        time_unit_name: "√(d/g)",
        description: format!(
            "tank, {} particles in {} blocks, dx = {}, c0 = {c0:.4}, {} walls, {}, {}, t_end = {}",
            sim.particles.len(),
            c.fluid.len(),
            c.dx,
            c.wall.len(),
            c.numerics.scheme.label(),
            crate::io::config::integrator_label(c.numerics.integrator),
            c.t_end
        ),
        probe: Box::new(TankProbe {
            header,
            points: c.probe.iter().map(|p| Vector(p.at)).collect(),
            gauges: c.gauge.iter().map(|g| g.x).collect(),
            dx: c.dx,
        }),
        sim,
    })
}

/// A user-described tank's probe: pressure probes (Shepard over fluid and images) and surface
/// gauges (the highest particle within Δx/2 of x, plus Δx/2).
pub(crate) struct TankProbe {
    header: Vec<String>,
    points: Vec<Vector<2>>,
    gauges: Vec<f64>,
    dx: f64,
}

impl CaseProbe<2> for TankProbe {
    fn header(&self) -> Vec<String> {
        self.header.clone()
    }

    fn row(&mut self, sim: &Simulation<2>, p: &Particles<2>) -> Vec<f64> {
        let mut row = vec![sim.t];
        for &x in self.points.iter() {
            row.push(grav::pressure_probe(&sim.phys, p, x));
        }
        for &x in self.gauges.iter() {
            // NaN where the column is dry
            let top = grav::column_top(p, self.dx, x - 0.5 * self.dx);
            row.push(if top.is_finite() { top } else { f64::NAN });
        }
        row
    }
}

impl Case for TankConfig {
    fn prepare(&self) -> Result<AnyPrepared, SimError> {
        prepare_user_tank(self).map(AnyPrepared::Two)
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn estimated_steps(&self) -> f64 {
        let c = self;
        let h = c.numerics.h_over_dx * c.dx;
        let speed = c.c0.unwrap_or(1.0) + (2.0 * c.g() * c.depth()).sqrt();
        c.t_end / (c.numerics.cfl.unwrap_or(2.0) * h / speed)
    }

    fn estimated_particles(&self) -> f64 {
        let c = self;
        c.estimated_particles()
    }
}

// ---- the configuration: the keys of a tank described in a file

/// Every key of the user-defined `tank` case.
pub(crate) const TANK_KEYS: &[(&str, &str)] = &[
    ("case", "\"tank\""),
    ("dx", "a number > 0 (particle spacing)"),
    ("gravity", "a vector [gx, gy] (default [0, -1])"),
    (
        "c0",
        "a number > 0 (sound speed; default 10·√(|g|·depth), depth = the highest surface)",
    ),
    ("nu", "a number >= 0 (kinematic viscosity; μ = mu + ρ0ν)"),
    ("t_end", "a number > 0"),
    (
        "fluid",
        "[[fluid]] blocks: x = [x0, x1], y = [y0, y1], surface (default y1), velocity",
    ),
    (
        "wall",
        "[[wall]] planes: normal = [nx, ny] (± a unit axis, pointing into the wall), at, slip",
    ),
    (
        "probe",
        "[[probe]] pressure points: name, at = [x, y] (a Shepard average over fluid and images)",
    ),
    ("gauge", "[[gauge]] free-surface gauges: name, x"),
];

/// A fluid block of the `tank` case: a box filled on the lattice (i+½)dx from its corner, at
/// rest or moving, with the hydrostatic pressure below `surface`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidBlock {
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// The free-surface height of the hydrostatic pressure (default: the block's top).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<f64>,
    #[serde(default)]
    pub velocity: [f64; 2],
}

/// A wall of the `tank` case: a plane through `at` (its coordinate on the normal's axis) with
/// the unit normal pointing into the wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    pub normal: [f64; 2],
    pub at: f64,
    #[serde(default = "free_slip")]
    pub slip: Slip,
}

fn free_slip() -> Slip {
    Slip::Free
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    pub name: String,
    pub at: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeSpec {
    pub name: String,
    pub x: f64,
}

/// A tank the user describes (docs/physics.md §9–10): fluid blocks, walls, gravity, probes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TankConfig {
    pub case: String,
    pub dx: f64,
    pub gravity: [f64; 2],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c0: Option<f64>,
    pub nu: f64,
    pub t_end: f64,
    pub fluid: Vec<FluidBlock>,
    pub wall: Vec<WallSpec>,
    pub probe: Vec<ProbeSpec>,
    pub gauge: Vec<GaugeSpec>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
}

impl Default for TankConfig {
    fn default() -> Self {
        Self {
            case: "tank".into(),
            dx: 0.05,
            gravity: [0.0, -1.0],
            c0: None,
            nu: 0.0,
            t_end: 1.0,
            fluid: Vec::new(),
            wall: Vec::new(),
            probe: Vec::new(),
            gauge: Vec::new(),
            numerics: NumericsKeys::default(),
        }
    }
}

impl CaseSettings for TankConfig {
    const NAME: &'static str = "tank";
    const KEYS: &'static [(&'static str, &'static str)] = TANK_KEYS;
    // (described only by files: `deltasph run my_tank.toml`)
    const DESCRIPTION: Option<&'static str> = None;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T = TankConfig;
        check_case::<T>(&self.case)?;
        positive::<T>("dx", self.dx)?;
        positive::<T>("t_end", self.t_end)?;
        nonneg::<T>("nu", self.nu)?;
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return key_err(
                "gravity",
                "invalid value for `gravity`: not finite (allowed: a vector [gx, gy])",
            );
        }
        if self.fluid.is_empty() {
            return err(
                "no [[fluid]] block: a tank needs fluid (allowed: [[fluid]] with x = \
                 [x0, x1], y = [y0, y1])",
            );
        }
        let walls = self.walls()?;
        for (k, b) in self.fluid.iter().enumerate() {
            let n = k + 1;
            let finite = b.x.iter().chain(&b.y).all(|v| v.is_finite());
            if !(b.x[0] < b.x[1] && b.y[0] < b.y[1] && finite) {
                return entry_err(
                    "fluid",
                    n,
                    format!(
                        "invalid value for `fluid` block {n}: x = {:?}, y = {:?} (allowed: x0 < x1, \
                     y0 < y1)",
                        b.x, b.y
                    ),
                );
            }
            if b.x[1] - b.x[0] < self.dx || b.y[1] - b.y[0] < self.dx {
                return entry_err(
                    "fluid",
                    n,
                    format!(
                        "invalid value for `fluid` block {n}: smaller than dx = {} (allowed: at least \
                     one particle spacing per side)",
                        self.dx
                    ),
                );
            }
            for (w, wall) in walls.walls.iter().enumerate() {
                for x in [b.x[0], b.x[1]] {
                    for y in [b.y[0], b.y[1]] {
                        if wall.distance(&[x, y]) < -1e-12 * self.dx {
                            return entry_err(
                                "fluid",
                                n,
                                format!(
                                    "invalid value for `fluid` block {n}: its corner ({x}, {y}) is \
                                 behind `wall` {} (allowed: fluid on the open side of every wall)",
                                    w + 1
                                ),
                            );
                        }
                    }
                }
            }
            for (m, o) in self.fluid.iter().enumerate().skip(k + 1) {
                let overlap =
                    b.x[0] < o.x[1] && o.x[0] < b.x[1] && b.y[0] < o.y[1] && o.y[0] < b.y[1];
                if overlap {
                    return entry_err(
                        "fluid",
                        n,
                        format!(
                            "invalid value for `fluid` blocks {n} and {}: they overlap (allowed: \
                         disjoint blocks)",
                            m + 1
                        ),
                    );
                }
            }
        }
        let c0 = *self.c0.get_or_insert_with(|| {
            let g = (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt();
            let depth = self
                .fluid
                .iter()
                .map(|b| b.surface.unwrap_or(b.y[1]) - b.y[0])
                .fold(0.0, f64::max);
            10.0 * (g * depth).sqrt().max(1e-12)
        });
        positive::<T>("c0", c0)?;
        self.numerics.validate::<T>(2.0)?;
        Ok(self)
    }
}

impl TankConfig {
    /// The depth of c0's default: the deepest block below its surface.
    pub fn depth(&self) -> f64 {
        self.fluid
            .iter()
            .map(|b| b.surface.unwrap_or(b.y[1]) - b.y[0])
            .fold(0.0, f64::max)
    }

    /// |g|.
    pub fn g(&self) -> f64 {
        (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt()
    }

    /// Particles of the blocks (before allocating them).
    pub fn estimated_particles(&self) -> f64 {
        self.fluid
            .iter()
            .map(|b| ((b.x[1] - b.x[0]) / self.dx).round() * ((b.y[1] - b.y[0]) / self.dx).round())
            .sum()
    }

    pub fn numerics(&self) -> Numerics {
        let mut n = self.numerics.resolved(2.0);
        n.mu = self.numerics.mu + self.numerics.rho0 * self.nu;
        n
    }

    /// The walls of the description (an error names a wall whose normal is not ± a unit axis).
    pub fn walls(&self) -> Result<crate::walls::Walls, ConfigError> {
        use crate::walls::Wall;
        let mut v = Vec::new();
        for (k, w) in self.wall.iter().enumerate() {
            let axis = match w.normal {
                [a, 0.0] if a.abs() == 1.0 => 0,
                [0.0, b] if b.abs() == 1.0 => 1,
                n => {
                    return entry_err(
                        "wall",
                        k + 1,
                        format!(
                            "invalid value for `wall` {}: normal = {n:?} (allowed: [1, 0], [-1, 0], \
                         [0, 1] or [0, -1]: a unit axis pointing into the wall; oblique walls \
                         are not supported)",
                            k + 1
                        ),
                    );
                }
            };
            if !w.at.is_finite() {
                return entry_err(
                    "wall",
                    k + 1,
                    format!("invalid value for `wall` {}: at = {}", k + 1, w.at),
                );
            }
            let into_wall = w.normal[axis];
            // the normal points into the wall: fluid on the side of smaller coordinates if +1
            v.push(if into_wall > 0.0 {
                Wall::high(axis, w.at, w.slip)
            } else {
                Wall::low(axis, w.at, w.slip)
            });
        }
        if v.len() > crate::walls::MAX_WALLS {
            return err(format!(
                "too many walls: {} (allowed: at most {})",
                v.len(),
                crate::walls::MAX_WALLS
            ));
        }
        Ok(crate::walls::Walls::new(v))
    }
}
