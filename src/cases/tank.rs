//! A tank the user describes in a case file (`case = "tank"`): fluid blocks on the lattice with
//! the hydrostatic pressure below each block's surface, planar walls, gravity, pressure probes
//! and surface gauges (the keys: `io/config.rs`, `TANK_KEYS`).

use super::gravity as grav;
use super::{AnyPrepared, Case, CaseProbe, Prepared, physics};
use crate::io::config::TankConfig;
use crate::math::Vector;
use crate::particles::Particles;
use crate::scheme::BodyForce;
use crate::sim::{SimError, Simulation};
use crate::timestep::TimeStep;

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
