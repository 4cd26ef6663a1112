"""Oscillating drop under a central force (Antuono et al.; Monaghan & Rafiee 2013) in PySPH 1.0b2.

Peer benchmark for deltasph: the same drop, run with PySPH's WCSPH scheme in its delta-SPH form.

    .venv/bin/python drop.py --resolution 25 --tf 4.827343 -q -d /tmp/drop25

Set-up (identical to deltasph's `oscillating_drop` case):
  * 2D drop of radius R = 1, particles on the lattice ((i+1/2)dx, (j+1/2)dx) with |r| < R,
    dx = R/resolution, h = 2 dx, Wendland C2 kernel of support 2h (PySPH's `WendlandQuintic`).
  * central body force f = -B^2 r (B = 1), initial velocity u = A0 x, v = -A0 y (A0 = 1).
  * rho0 = 1, linear EOS p = c0^2 (rho - rho0), c0 = 15 A0 R  (PySPH's TaitEOS with gamma = 1 is
    exactly this: p = rho0 c0^2/gamma ((rho/rho0)^gamma - 1)).
  * initial p = rho0 P0 (1 - r^2/R^2), P0 = (A0^2 + B^2) R^2 / 2, rho = rho0 + p/c0^2, m = rho dx^2.
  * inviscid, delta-SPH density diffusion delta = 0.1 (Marrone et al. 2011, with PySPH's
    renormalised density gradient).

Equations: `WCSPHScheme(delta_sph=True, gamma=1, alpha=0)`.get_equations(), changed in three places,
each because the scheme cannot express the case otherwise:
  1. the central force -B^2 r is added by a small `CentralForce` equation (the scheme only has a
     constant gx, gy, gz);
  2. the scheme's `XSPHCorrection` (eps = 0.5, fixed in the scheme) is replaced by dr/dt = u
     (`PositionRate`), as in deltasph; `--xsph-eps E` keeps XSPH with that eps instead;
  3. `MomentumEquationDeltaSPH` is dropped when alpha = 0: in the scheme it carries only the
     artificial viscosity alpha h c0 rho0 pi_ij (the pressure term is in `MomentumEquation`), so with
     alpha = 0 it adds exactly zero but would cost a full neighbour loop.
Everything else (continuity, delta term, gradient correction, momentum, EOS) is PySPH's own code.

Time integration (`--integrator`, default rk4):
  * rk4: classical 4-stage Runge-Kutta written here on PySPH's Integrator/IntegratorStep API
    (PySPH 1.0b2 has no RK4); 4 RHS evaluations per step; dt as deltasph's RK4:
    dt = min(CFL h/(c0 + max|u|), 0.25 sqrt(h/max|a|), 0.44 h/(delta c0)) with CFL = 2.
    Unlike deltasph's RK4 the delta term is re-evaluated at every stage (deltasph freezes it).
  * tvdrk3 / epec / pec: PySPH's own TVDRK3Integrator (3 RHS/step), EPECIntegrator (2) and
    PECIntegrator (1; the scheme's default), with the same dt rule and CFL = 0.5 by default
    (PySPH's WCSPHScheme.get_timestep default) unless --dt-cfl is given.

At the end one JSON line is printed (last line of stdout).
"""
import copy
import json
import math
import os
import sys
import time

import numpy as np

from pysph.base.kernels import WendlandQuintic
from pysph.base.utils import get_particle_array_wcsph
from pysph.solver.application import Application
from pysph.sph.basic_equations import XSPHCorrection
from pysph.sph.equation import Equation, Group, MultiStageEquations
from pysph.sph.integrator import (EPECIntegrator, Integrator, PECIntegrator,
                                  TVDRK3Integrator)
from pysph.sph.integrator_step import IntegratorStep
from pysph.sph.scheme import WCSPHScheme
from pysph.sph.wc.basic import ContinuityEquationDeltaSPH, MomentumEquationDeltaSPH

PERIOD = 4.827343008404139  # A0 = B = 1 (docs/physics.md table; deltasph's summary.json "period")

RHS_PER_STEP = {'rk4': 4, 'tvdrk3': 3, 'epec': 2, 'pec': 1}


# --------------------------------------------------------------------------------------------
# Equations
# --------------------------------------------------------------------------------------------
class CentralForce(Equation):
    """Body force f = -B^2 r added to the acceleration (after the momentum equation)."""

    def __init__(self, dest, sources, B2):
        self.B2 = B2
        super(CentralForce, self).__init__(dest, sources)

    def loop(self, d_idx, d_x, d_y, d_z, d_au, d_av, d_aw):
        d_au[d_idx] -= self.B2 * d_x[d_idx]
        d_av[d_idx] -= self.B2 * d_y[d_idx]
        d_aw[d_idx] -= self.B2 * d_z[d_idx]


class PositionRate(Equation):
    """dr/dt = u (XSPH with eps = 0, without its neighbour loop)."""

    def loop(self, d_idx, d_u, d_v, d_w, d_ax, d_ay, d_az):
        d_ax[d_idx] = d_u[d_idx]
        d_ay[d_idx] = d_v[d_idx]
        d_az[d_idx] = d_w[d_idx]


class FrozenDeltaTerm(ContinuityEquationDeltaSPH):
    """PySPH's delta term (same loop), kept in d_arho_d so that later RK4 stages can reuse it."""

    def initialize(self, d_idx, d_arho_d):
        d_arho_d[d_idx] = 0.0

    def loop(self, d_idx, d_arho_d, s_idx, s_m, d_rho, s_rho, DWIJ, XIJ, R2IJ,
             HIJ, EPS, d_gradrho, s_gradrho):
        rhoi = d_rho[d_idx]
        rhoj = s_rho[s_idx]
        Vj = s_m[s_idx]/rhoj
        fac = -2.0 * (rhoj - rhoi)/(R2IJ + EPS)
        psix = fac*XIJ[0] - d_gradrho[d_idx*3 + 0] - s_gradrho[s_idx*3 + 0]
        psiy = fac*XIJ[1] - d_gradrho[d_idx*3 + 1] - s_gradrho[s_idx*3 + 1]
        psiz = fac*XIJ[2] - d_gradrho[d_idx*3 + 2] - s_gradrho[s_idx*3 + 2]
        psidotdwij = psix*DWIJ[0] + psiy*DWIJ[1] + psiz*DWIJ[2]
        d_arho_d[d_idx] += self.delta * HIJ * self.c0 * psidotdwij * Vj


class AddFrozenDelta(Equation):
    """arho += the delta term stored by FrozenDeltaTerm at the start of the step."""

    def loop(self, d_idx, d_arho, d_arho_d):
        d_arho[d_idx] += d_arho_d[d_idx]


# --------------------------------------------------------------------------------------------
# Classical RK4 on PySPH's integrator API
# --------------------------------------------------------------------------------------------
class RK4Integrator(Integrator):
    """y_{n+1} = y_n + dt/6 (k1 + 2 k2 + 2 k3 + k4); 4 RHS evaluations per step."""

    def one_timestep(self, t, dt):
        self.initialize()

        self.compute_accelerations()        # k1 at y_n
        self.stage1()                       # y = y_n + dt/2 k1
        self.update_domain()
        self.do_post_stage(0.5*dt, 1)

        self.compute_accelerations()        # k2
        self.stage2()                       # y = y_n + dt/2 k2
        self.update_domain()
        self.do_post_stage(0.5*dt, 2)

        self.compute_accelerations()        # k3
        self.stage3()                       # y = y_n + dt k3
        self.update_domain()
        self.do_post_stage(dt, 3)

        self.compute_accelerations()        # k4
        self.stage4()                       # y_{n+1}
        self.update_domain()
        self.do_post_stage(dt, 4)

    def initial_acceleration(self, t, dt):
        # RK4 evaluates k1 itself; the solver's extra start-up evaluation is not needed.
        pass


class FrozenRK4Integrator(RK4Integrator):
    """RK4 with the delta term frozen over the step, as deltasph's RK4 (--frozen-delta):
    equation set 0 (full, stores the delta term) for k1, set 1 (reuses it) for k2..k4."""

    def one_timestep(self, t, dt):
        self.initialize()

        self.compute_accelerations()        # k1 at y_n
        self.stage1()                       # y = y_n + dt/2 k1
        self.update_domain()
        self.do_post_stage(0.5*dt, 1)

        self.compute_accelerations(1)       # k2
        self.stage2()                       # y = y_n + dt/2 k2
        self.update_domain()
        self.do_post_stage(0.5*dt, 2)

        self.compute_accelerations(1)       # k3
        self.stage3()                       # y = y_n + dt k3
        self.update_domain()
        self.do_post_stage(dt, 3)

        self.compute_accelerations(1)       # k4
        self.stage4()                       # y_{n+1}
        self.update_domain()
        self.do_post_stage(dt, 4)

    def initial_acceleration(self, t, dt):
        # RK4 evaluates k1 itself; the solver's extra start-up evaluation is not needed.
        pass


class WCSPHRK4Step(IntegratorStep):
    """RK4 stepper for (x, y, u, v, rho); the *s arrays accumulate k1 + 2 k2 + 2 k3."""

    def initialize(self, d_idx, d_x0, d_y0, d_x, d_y, d_u0, d_v0, d_u, d_v,
                   d_rho0, d_rho):
        d_x0[d_idx] = d_x[d_idx]
        d_y0[d_idx] = d_y[d_idx]
        d_u0[d_idx] = d_u[d_idx]
        d_v0[d_idx] = d_v[d_idx]
        d_rho0[d_idx] = d_rho[d_idx]

    def stage1(self, d_idx, d_x0, d_y0, d_x, d_y, d_u0, d_v0, d_u, d_v,
               d_rho0, d_rho, d_ax, d_ay, d_au, d_av, d_arho,
               d_xs, d_ys, d_us, d_vs, d_rhos, dt):
        d_xs[d_idx] = d_ax[d_idx]
        d_ys[d_idx] = d_ay[d_idx]
        d_us[d_idx] = d_au[d_idx]
        d_vs[d_idx] = d_av[d_idx]
        d_rhos[d_idx] = d_arho[d_idx]
        dtb2 = 0.5*dt
        d_x[d_idx] = d_x0[d_idx] + dtb2*d_ax[d_idx]
        d_y[d_idx] = d_y0[d_idx] + dtb2*d_ay[d_idx]
        d_u[d_idx] = d_u0[d_idx] + dtb2*d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dtb2*d_av[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dtb2*d_arho[d_idx]

    def stage2(self, d_idx, d_x0, d_y0, d_x, d_y, d_u0, d_v0, d_u, d_v,
               d_rho0, d_rho, d_ax, d_ay, d_au, d_av, d_arho,
               d_xs, d_ys, d_us, d_vs, d_rhos, dt):
        d_xs[d_idx] += 2.0*d_ax[d_idx]
        d_ys[d_idx] += 2.0*d_ay[d_idx]
        d_us[d_idx] += 2.0*d_au[d_idx]
        d_vs[d_idx] += 2.0*d_av[d_idx]
        d_rhos[d_idx] += 2.0*d_arho[d_idx]
        dtb2 = 0.5*dt
        d_x[d_idx] = d_x0[d_idx] + dtb2*d_ax[d_idx]
        d_y[d_idx] = d_y0[d_idx] + dtb2*d_ay[d_idx]
        d_u[d_idx] = d_u0[d_idx] + dtb2*d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dtb2*d_av[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dtb2*d_arho[d_idx]

    def stage3(self, d_idx, d_x0, d_y0, d_x, d_y, d_u0, d_v0, d_u, d_v,
               d_rho0, d_rho, d_ax, d_ay, d_au, d_av, d_arho,
               d_xs, d_ys, d_us, d_vs, d_rhos, dt):
        d_xs[d_idx] += 2.0*d_ax[d_idx]
        d_ys[d_idx] += 2.0*d_ay[d_idx]
        d_us[d_idx] += 2.0*d_au[d_idx]
        d_vs[d_idx] += 2.0*d_av[d_idx]
        d_rhos[d_idx] += 2.0*d_arho[d_idx]
        d_x[d_idx] = d_x0[d_idx] + dt*d_ax[d_idx]
        d_y[d_idx] = d_y0[d_idx] + dt*d_ay[d_idx]
        d_u[d_idx] = d_u0[d_idx] + dt*d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dt*d_av[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dt*d_arho[d_idx]

    def stage4(self, d_idx, d_x0, d_y0, d_x, d_y, d_u0, d_v0, d_u, d_v,
               d_rho0, d_rho, d_ax, d_ay, d_au, d_av, d_arho,
               d_xs, d_ys, d_us, d_vs, d_rhos, dt):
        dtb6 = dt/6.0
        d_x[d_idx] = d_x0[d_idx] + dtb6*(d_xs[d_idx] + d_ax[d_idx])
        d_y[d_idx] = d_y0[d_idx] + dtb6*(d_ys[d_idx] + d_ay[d_idx])
        d_u[d_idx] = d_u0[d_idx] + dtb6*(d_us[d_idx] + d_au[d_idx])
        d_v[d_idx] = d_v0[d_idx] + dtb6*(d_vs[d_idx] + d_av[d_idx])
        d_rho[d_idx] = d_rho0[d_idx] + dtb6*(d_rhos[d_idx] + d_arho[d_idx])


# --------------------------------------------------------------------------------------------
# Analytic semi-axis: a' = A a, A' = (A^2 + B^2)(b^2 - a^2)/(a^2 + b^2), b = R^2/a
# --------------------------------------------------------------------------------------------
class ExactSemiAxis:
    """Hand RK4 with a fixed small step dt_ode, tabulated up to t_end before the run starts;
    a(t) between two nodes is one RK4 step from the node below."""

    def __init__(self, R, A0, B, t_end, dt_ode=1e-4):
        self.R, self.B2, self.h = R, B*B, dt_ode
        n = int(math.ceil(t_end/dt_ode)) + 2
        self.ys = np.empty((n, 2))
        self.ys[0] = (R, A0)
        for k in range(1, n):
            self.ys[k] = self._rk4(self.ys[k - 1], dt_ode)

    def _f(self, y):
        a, A = y
        b = self.R*self.R/a
        return np.array([A*a, (A*A + self.B2)*(b*b - a*a)/(a*a + b*b)])

    def _rk4(self, y, h):
        k1 = self._f(y)
        k2 = self._f(y + 0.5*h*k1)
        k3 = self._f(y + 0.5*h*k2)
        k4 = self._f(y + h*k3)
        return y + h/6.0*(k1 + 2*k2 + 2*k3 + k4)

    def a(self, t):
        k = min(int(t/self.h), len(self.ys) - 1)
        rest = t - k*self.h
        return self._rk4(self.ys[k], rest)[0] if rest > 0.0 else self.ys[k][0]


# --------------------------------------------------------------------------------------------
# The application
# --------------------------------------------------------------------------------------------
class Diverged(RuntimeError):
    pass


class OscillatingDrop(Application):
    R, B, A0, rho0, c0_factor, hdx, delta = 1.0, 1.0, 1.0, 1.0, 15.0, 2.0, 0.1

    def initialize(self):
        self.c0 = self.c0_factor*self.A0*self.R
        # Neighbour caching on by default: 1.6x faster single-core at R/dx = 25 (the fastest
        # PySPH set-up tried here); --no-cache-nnps turns it off.
        self.cache_nnps = True

    def add_user_options(self, group):
        group.add_argument('--resolution', type=int, default=50,
                           help='R/dx (N ~ pi resolution^2); default 50')
        group.add_argument('--integrator', choices=sorted(RHS_PER_STEP), default='rk4',
                           help='rk4 (default, written here), tvdrk3, epec, pec (PySPH\'s)')
        group.add_argument('--dt-cfl', type=float, default=None, dest='dt_cfl',
                           help='CFL of dt = CFL h/(c0 + max|u|); default 2 for rk4, '
                                '0.5 otherwise')
        group.add_argument('--frozen-delta', action='store_true', default=False,
                           dest='frozen_delta',
                           help='rk4 only: freeze the delta term over each step (evaluate it '
                                'once per step, at k1), as deltasph\'s RK4 does')
        group.add_argument('--no-cache-nnps', action='store_false', dest='cache_nnps',
                           help='do not cache neighbour lists (PySPH\'s default)')
        group.add_argument('--xsph-eps', type=float, default=0.0, dest='xsph_eps',
                           help='XSPH eps (default 0: dr/dt = u, as deltasph)')

    def consume_user_options(self):
        o = self.options
        # Single-threaded unless --openmp (compyle's own option, which sets
        # compyle.config.get_config().use_openmp; threads from OMP_NUM_THREADS).
        self.resolution = o.resolution
        self.dx = self.R/self.resolution
        self.h = self.hdx*self.dx
        self.integ = o.integrator
        self.frozen = bool(o.frozen_delta)
        if self.frozen and self.integ != 'rk4':
            raise SystemExit('--frozen-delta needs --integrator rk4')
        self.cfl = o.dt_cfl if o.dt_cfl is not None else (2.0 if self.integ == 'rk4' else 0.5)

    def create_scheme(self):
        # Placeholder values, set for real in configure_scheme.
        return WCSPHScheme(['fluid'], [], dim=2, rho0=self.rho0, c0=15.0, h0=1.0, hdx=self.hdx,
                           gamma=1.0, alpha=0.0, beta=0.0, delta=self.delta, nu=0.0,
                           delta_sph=True)

    def configure_scheme(self):
        s = self.scheme
        # --no-delta-sph (the scheme's own flag) gives plain WCSPH (eq 1), only to measure what
        # the delta-SPH passes cost; the benchmark is delta-SPH.
        dsph = self.options.delta_sph if self.options.delta_sph is not None else True
        if self.frozen and not dsph:
            raise SystemExit('--frozen-delta needs delta-SPH')
        s.configure(c0=self.c0, h0=self.h, hdx=self.hdx, gamma=1.0, alpha=0.0, beta=0.0,
                    delta=self.delta, delta_sph=dsph, summation_density=False,
                    tensile_correction=False, hg_correction=False, update_h=False)
        if self.integ == 'rk4':
            kw = dict(integrator_cls=FrozenRK4Integrator if self.frozen else RK4Integrator,
                      extra_steppers={'fluid': WCSPHRK4Step()})
        else:
            kw = dict(integrator_cls={'tvdrk3': TVDRK3Integrator, 'epec': EPECIntegrator,
                                      'pec': PECIntegrator}[self.integ])
        # dt is reset before every step by pre_step (deltasph's rule); this is the first guess.
        s.configure_solver(kernel=WendlandQuintic(dim=2), dt=self.cfl*self.h/self.c0,
                           tf=PERIOD, pfreq=1 << 30, adaptive_timestep=False, **kw)

    def create_equations(self):
        eqs = self.scheme.get_equations()
        for g in eqs:
            kept = []
            for e in g.equations:
                if isinstance(e, MomentumEquationDeltaSPH) and self.scheme.alpha == 0.0:
                    continue
                if isinstance(e, XSPHCorrection):
                    if self.options.xsph_eps == 0.0:
                        continue
                    e = XSPHCorrection(dest=e.dest, sources=e.sources,
                                       eps=self.options.xsph_eps)
                if isinstance(e, ContinuityEquationDeltaSPH) and self.frozen:
                    e = FrozenDeltaTerm(dest=e.dest, sources=e.sources, c0=e.c0, delta=e.delta)
                kept.append(e)
            g.equations = kept

        def last_group():
            last = [CentralForce(dest='fluid', sources=None, B2=self.B*self.B)]
            if self.options.xsph_eps == 0.0:
                last.insert(0, PositionRate(dest='fluid', sources=None))
            if self.frozen:
                last.append(AddFrozenDelta(dest='fluid', sources=None))
            return Group(equations=last, real=False)

        if not self.frozen:
            return eqs + [last_group()]
        # Stage set 1 (k2..k4): EOS and the main group without the delta term and without the
        # two gradient-correction groups; the delta term stored at k1 is added back.
        eos, main = eqs[0], eqs[-1]
        main1 = Group(equations=[copy.deepcopy(e) for e in main.equations
                                 if not isinstance(e, FrozenDeltaTerm)], real=main.real)
        set1 = [copy.deepcopy(eos), main1, last_group()]
        return MultiStageEquations([eqs + [last_group()], set1])

    def create_particles(self):
        R, dx, c0, rho0 = self.R, self.dx, self.c0, self.rho0
        n = int(math.ceil(R/dx)) + 1
        c = (np.arange(-n, n) + 0.5)*dx
        x, y = np.meshgrid(c, c, indexing='ij')
        x, y = x.ravel(), y.ravel()
        r2 = x*x + y*y
        keep = r2 < R*R
        x, y, r2 = x[keep], y[keep], r2[keep]
        P0 = (self.A0**2 + self.B**2)*R*R/2.0
        p = rho0*P0*(1.0 - r2/(R*R))
        rho = rho0 + p/(c0*c0)
        m = rho*dx*dx
        pa = get_particle_array_wcsph(name='fluid', x=x, y=y, u=self.A0*x, v=-self.A0*y,
                                      rho=rho, m=m, h=np.full_like(x, self.h), p=p,
                                      cs=np.full_like(x, c0))
        self.scheme.setup_properties([pa])
        if self.integ == 'rk4':
            for prop in ('xs', 'ys', 'us', 'vs', 'rhos', 'arho_d'):
                pa.add_property(prop)
        self.m_total = float(np.sum(m))
        return [pa]

    # ---- per-step hooks: deltasph's time step, a(t) against the ODE, timing ----------------
    def _semi_axis(self):
        pa = self.particles[0]
        x = pa.x[:pa.get_number_of_particles()]
        m = pa.m[:pa.get_number_of_particles()]
        return 2.0*math.sqrt(float(np.dot(m, x*x))/float(np.sum(m)))

    def _dt(self, solver):
        pa = self.particles[0]
        umax = float(np.sqrt(np.max(pa.u*pa.u + pa.v*pa.v)))
        amax = float(np.sqrt(np.max(pa.au*pa.au + pa.av*pa.av)))
        dt = self.cfl*self.h/(self.c0 + umax)
        if amax > 0.0:
            dt = min(dt, 0.25*math.sqrt(self.h/amax))
        dt = min(dt, 0.44*self.h/(self.delta*self.c0))
        return min(dt, solver.tf - solver.t)

    def pre_step(self, solver):
        if self.wall0 is None:
            self.exact = ExactSemiAxis(self.R, self.A0, self.B, solver.tf)
            self.a_final, self.t_final = self._semi_axis(), solver.t
            self.err_max = abs(self.a_final - self.R)/self.R
            self.wall0 = time.perf_counter()
        solver.dt = self._dt(solver)
        if solver.dt < 1e-2*self.cfl*self.h/self.c0 and solver.tf - solver.t > solver.dt:
            raise Diverged('time step collapsed to %.3g at t = %.4g, step %d'
                           % (solver.dt, solver.t, solver.count))

    def post_step(self, solver):
        t = solver.t + solver.dt     # the solver advances t after the post-step callbacks
        a = self._semi_axis()
        err = abs(a - self.exact.a(t))/self.R if math.isfinite(a) else math.inf
        self.err_max = max(self.err_max, err)
        self.a_final, self.t_final = a, t
        if err > 0.5:
            raise Diverged('|a - a_exact|/R = %.3g at t = %.4g, step %d' % (err, t, solver.count))


def main():
    # Default output directory next to this file (git-ignored); -d DIR overrides it.
    here = os.path.dirname(os.path.abspath(__file__))
    app = OscillatingDrop(fname='drop', output_dir=os.path.join(here, 'drop_output'))
    app.wall0 = None
    app.setup()                              # parses options, generates + compiles the kernels
    status, message = 'completed', ''
    try:
        app.solve()
    except Diverged as e:
        status, message = 'diverged', str(e)
    wall = time.perf_counter() - app.wall0   # from the first step to the end of the last
    solver = app.solver
    n = app.particles[0].get_number_of_particles()
    rhs = RHS_PER_STEP[app.integ]
    import pysph
    from compyle.config import get_config
    openmp = bool(get_config().use_openmp)
    out = dict(
        code='pysph', status=status, message=message, pysph_version=pysph.__version__,
        resolution=app.resolution, particles=n, steps=solver.count, t_end=solver.t,
        integrator=app.integ, rhs_per_step=rhs, cfl=app.cfl,
        mean_dt=solver.t/max(solver.count, 1),
        delta_sph=bool(app.scheme.delta_sph), frozen_delta=app.frozen, openmp=openmp,
        cache_nnps=bool(app.options.cache_nnps), reorder_freq=app.options.reorder_freq,
        threads=int(os.environ.get('OMP_NUM_THREADS', os.cpu_count())) if openmp else 1,
        wall_s=wall,
        particle_steps_per_s=n*solver.count/wall,
        rhs_evaluations_per_s=n*solver.count*rhs/wall,
        a_error_max=app.err_max, a_final=app.a_final,
        a_exact_final=app.exact.a(app.t_final),
    )
    sys.stdout.flush()
    print(json.dumps(out))


if __name__ == '__main__':
    main()
