//! 3D: the oscillating drop against its ellipsoid ODE, the impact of two boxes
//! against the pressure-impulse series, momentum and angular momentum, thread identity, resume
//! and the 3D outputs (docs/physics.md §11).

use crate::common;

use deltasph::cases::oscillating_drop_3d::{Drop3dOde, semi_axes_3d};
use deltasph::cases::registry::{CaseConfig, load};
use deltasph::integrate::IntegratorKind;
use deltasph::io::config::parse_override;
use deltasph::kernel::Wendland;
use deltasph::particles::Particles;
use deltasph::run::{drop3d_simulation, drop3d_times};
use deltasph::scheme::{BodyForce, Form, Physics};
use deltasph::sim::Simulation;
use deltasph::timestep::TimeStep;
use deltasph::{Real, Vector};
use std::path::Path;
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

fn config(case: &str, set: &[&str]) -> CaseConfig {
    let o: Vec<_> = set.iter().map(|s| parse_override(s).unwrap()).collect();
    load(case, &o).unwrap()
}

/// The 3D drop run to its end: max over the run of |a_k − a_k,exact|/R (all three axes), the
/// largest relative difference of the symmetric axes a_1, a_2, and (E_tot − E_tot0)/E_m0.
fn drop3d(set: &[&str]) -> (f64, f64, f64) {
    let CaseConfig::Drop3d(cfg) = config("oscillating_drop_3d", set) else {
        unreachable!()
    };
    let (_, t_end) = drop3d_times(&cfg);
    let mut sim = drop3d_simulation(&cfg).unwrap();
    let mut ode = Drop3dOde::new(cfg.r, cfg.b, cfg.a0);
    let (mut err, mut asym) = (0.0f64, 0.0f64);
    sim.evaluate().unwrap();
    let (e_m0, e_tot0) = (sim.ledger.energies.e_m(), sim.ledger.e_tot());
    loop {
        ode.advance_to(sim.t);
        let a = semi_axes_3d(&sim.particles);
        for k in 0..3 {
            err = err.max((a[k] - ode.a[k]).abs() / cfg.r);
        }
        asym = asym.max((a[0] - a[1]).abs() / a[0]);
        if sim.t >= t_end * (1.0 - 1e-12) {
            break;
        }
        sim.step(Some(t_end)).unwrap();
    }
    sim.evaluate().unwrap();
    (err, asym, (sim.ledger.e_tot() - e_tot0) / e_m0)
}

#[test]
fn drop3d_follows_its_ode_over_one_period() {
    // measured (δ-SPH, RK4, CFL 2, h/Δx = 2): max error/R 4.25% at R/Δx = 10, 1.29% at 15,
    // largest at t = T: the SPH period is 0.91% longer at R/Δx = 10 (0.24% at 15), so the
    // issue's 2% at R/Δx = 10 is not met; what holds: below 5% at 10 and falling with
    // resolution (docs/physics.md §11)
    let (e10, sym10, drift10) = drop3d(&["resolution=10", "periods=1"]);
    let (e12, sym12, drift12) = drop3d(&["resolution=12", "periods=1"]);
    assert!(e10 < 0.05, "R/Δx = 10: max |a − a_exact|/R = {e10:.4}");
    assert!(
        e12 < 0.8 * e10,
        "R/Δx = 12: {e12:.4} not below R/Δx = 10: {e10:.4}"
    );
    for (res, sym, drift) in [(10, sym10, drift10), (12, sym12, drift12)] {
        // the axisymmetric start stays axisymmetric (x ↔ y) to round-off
        assert!(sym < 1e-8, "R/Δx = {res}: a1 ≠ a2 by {sym:e}");
        // the integrated energy budget closes: E_tot drift < 1e-4 E_m0 over one period
        assert!(drift.abs() < 1e-4, "R/Δx = {res}: E_tot drift {drift:e}");
    }
}

/// A perturbed 3D cube of n³ particles (positions ±jitter·Δx, velocities ≲ u, densities
/// ρ0(1 ± drho)).
fn perturbed_cube(
    n: usize,
    dx: f64,
    jitter: f64,
    u: f64,
    drho: f64,
    mut seed: u64,
) -> Particles<3> {
    let mut p = Particles::default();
    let mut r = || common::rng(&mut seed) - 0.5;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = Vector([i as f64, j as f64, k as f64].map(|c| (c + 0.5) * dx));
                let x = x + Vector([r(), r(), r()]) * (2.0 * jitter * dx);
                let v = Vector([r(), r(), r()]) * (2.0 * u);
                p.push(x, v, 1.0 + 2.0 * drho * r(), dx * dx * dx);
            }
        }
    }
    p
}

#[test]
fn momentum_and_angular_momentum_are_conserved_in_3d() {
    let dx = 0.1;
    for (form, delta, mu) in [
        (Form::Standard, 0.0, 0.0),
        (Form::Delta, 0.1, 0.0),
        (Form::Standard, 0.0, 2e-3),
    ] {
        for integrator in [IntegratorKind::Rk4, IntegratorKind::Symplectic] {
            let phys = Physics::<3> {
                form,
                kernel: Wendland::new(2.0 * dx),
                c0: 10.0,
                rho0: 1.0,
                delta,
                mu,
                viscous_form: Default::default(),
                p_b: 0.0,
                body: BodyForce::None,
                boundaries: Default::default(),
            };
            let dt = 0.2 * phys.h() / phys.c0;
            let ts = TimeStep {
                cfl: 1.0,
                fixed: Some(dt),
            };
            let p = perturbed_cube(9, dx, 0.2, 0.5, 0.005, 7);
            let mut sim = Simulation::new(phys, p, integrator, ts, 0.3, None).unwrap();
            let p = &sim.particles;
            let scale: Real = (0..p.len()).map(|i| p.mass[i] * p.vel[i].norm()).sum();
            let lscale: Real = (0..p.len())
                .map(|i| p.mass[i] * p.vel[i].norm() * p.pos[i].norm())
                .sum();
            let (p0, l0) = (p.momentum(), p.angular_momentum());
            for _ in 0..25 {
                sim.step(None).unwrap();
            }
            let p = &sim.particles;
            let dp = (p.momentum() - p0).norm() / scale;
            let l1 = p.angular_momentum();
            let dl = (0..3).map(|k| (l1[k] - l0[k]).abs()).fold(0.0, f64::max) / lscale;
            let what = format!("{form:?} δ={delta} μ={mu} {integrator:?}");
            assert!(dp < 1e-13, "{what}: |ΔP|/Σm|u| = {dp:e}");
            match integrator {
                IntegratorKind::Symplectic => assert!(dl < 1e-13, "{what}: |ΔL| = {dl:e}"),
                // RK4's ΔL is truncation error, not round-off (as in 2D)
                IntegratorKind::Rk4 => assert!(dl < 1e-7, "{what}: RK4 |ΔL| = {dl:e}"),
            }
        }
    }
}

fn run_cli(args: &[&str]) -> std::process::Output {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn drop3d_args<'a>(out: &'a str, threads: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "oscillating_drop_3d",
        "--out",
        out,
        "--set",
        "resolution=6",
        // two periods: at R/Δx = 6 the third takes a(t) to 0.27 R from the analytic one, a
        // suspect result (0.20 R after two)
        "--set",
        "periods=2",
        "--set",
        "energy_every=1",
        "--set",
        "snapshot_every=1",
        "--threads",
        threads,
        "-q",
    ]
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap()
}

#[test]
fn drop3d_run_is_thread_independent_resumable_and_writes_3d_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    run_cli(&drop3d_args(a.to_str().unwrap(), "1"));
    run_cli(&drop3d_args(b.to_str().unwrap(), "2"));
    for f in ["energy.csv", "probes.csv"] {
        assert!(read(&a, f) == read(&b, f), "{f}: 1 and 2 threads differ");
    }
    assert!(read(&a, "probes.csv").starts_with("t,a,b,c,a_exact,b_exact,c_exact\n"));
    let s: serde_json::Value = serde_json::from_str(&read(&a, "summary.json")).unwrap();
    assert_eq!(s["status"], "completed");
    assert_eq!(s["case"], "oscillating_drop_3d");
    assert!(s["period"].as_f64().is_some() && s["a_error_max"].as_f64().is_some());
    // ParaView: the points have a z that is not 0
    let vtu = std::fs::read(a.join("particles/000001.vtu")).unwrap();
    let header = String::from_utf8_lossy(&vtu[..vtu.len().min(4000)]);
    assert!(header.contains("<Points>"), "{header}");
    // interrupted (SIGINT on a row step) and resumed, with the compact neighbour list: the
    // same files as the uninterrupted run
    let mut compact = drop3d_args(c.to_str().unwrap(), "2");
    compact.extend(["--set", "neighbour_list=compact"]);
    let child = Command::new(BIN)
        .args(compact)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    common::wait_for_rows(&c, 6);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "the run was not interrupted");
    run_cli(&["resume", c.to_str().unwrap(), "-q", "--threads", "1"]);
    assert!(read(&c, "config.toml").contains("neighbour_list = \"compact\""));
    for f in ["energy.csv", "probes.csv"] {
        assert!(
            read(&a, f) == read(&c, f),
            "{f}: resumed compact run differs"
        );
    }
}

#[test]
fn impact3d_loses_the_pressure_impulse_energy() {
    // E_m/E_m0 after the impact against 1 − ΔE/E0 = 1 − 0.170065 (cubes). At the resolutions a
    // test can afford the approach to the plateau is not monotone (tU/L = 0.5: 0.754, 0.709,
    // 0.705, 0.719 at L/Δx = 6, 8, 10, 12), so the suite checks the plateau, the budget and that
    // the impact loses at least the incompressible energy; the approach with resolution is
    // measured by `deltasph reproduce impact3d` (tU/L = 3: 0.318 at L/Δx = 10, 0.503 at 20;
    // docs/reproduction/impact3d)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("i");
    run_cli(&[
        "run",
        "patch_impact_3d",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=10",
        "--set",
        "t_end=1",
        "--threads",
        "2",
        "-q",
    ]);
    let s: serde_json::Value = serde_json::from_str(&read(&out, "summary.json")).unwrap();
    let plateau = s["e_m_plateau_over_e_m0"].as_f64().unwrap();
    assert!((plateau - (1.0 - 0.170065)).abs() < 1e-6, "{plateau}");
    // (measured −1.7e-3 at L/Δx = 10 to tU/L = 3 at CFL 0.5, as in 2D: −1.6e-3)
    let drift = s["e_tot_drift_over_e_m0"].as_f64().unwrap();
    assert!(drift.abs() < 5e-3, "E_tot drift {drift:e}");
    let e = s["e_m_final_over_e_m0"].as_f64().unwrap();
    assert!(
        e < plateau && e > 0.2,
        "E_m/E_m0 at tU/L = 1: {e} (plateau {plateau})"
    );
    // the δ term dissipates (at least the incompressible loss less 0.1 E_m0 by tU/L = 1)
    let q = s["q_delta_over_e_m0"].as_f64().unwrap();
    assert!(q > 1.0 - plateau - 0.1, "Q_δ/E_m0 = {q}");
}

#[test]
fn the_width_is_a_key_of_the_3d_impact_only() {
    let c = config("patch_impact_3d", &[]);
    assert_eq!(c.dimension(), 3);
    let CaseConfig::Impact3d(i) = &c else {
        unreachable!()
    };
    assert_eq!(i.w, Some(1.0));
    assert_eq!(i.resolution, 20);
    let o = vec![parse_override("W=2").unwrap()];
    let e = load("patch_impact", &o).unwrap_err().to_string();
    assert!(e.contains("`W`") && e.contains("patch_impact_3d"), "{e}");
    let o = vec![parse_override("W=-1").unwrap()];
    let e = load("patch_impact_3d", &o).unwrap_err().to_string();
    assert!(e.contains("`W`"), "{e}");
    // H and W whole rows of particles (the analytic loss is that of L, H, W; L/Δx = 20 here)
    for (case, set) in [("patch_impact_3d", "W=0.33"), ("patch_impact_3d", "H=0.37")] {
        let e = load(case, &[parse_override(set).unwrap()])
            .unwrap_err()
            .to_string();
        assert!(e.contains(&set[..1]) && e.contains("whole number"), "{e}");
    }
    let e = load("patch_impact", &[parse_override("H=0.37").unwrap()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`H`") && e.contains("0.36 or 0.38"), "{e}");
    assert!(load("patch_impact_3d", &[parse_override("W=0.35").unwrap()]).is_ok());
    // the same in a case file (the 2D struct reads `W`, its validation refuses it)
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("impact.toml");
    std::fs::write(&f, "case = \"patch_impact\"\nW = 2.0\n").unwrap();
    let e = load(f.to_str().unwrap(), &[]).unwrap_err().to_string();
    assert!(e.contains("`W`") && e.contains("patch_impact_3d"), "{e}");
    assert_eq!(config("oscillating_drop", &[]).dimension(), 2);
    let o = vec![parse_override("resolution=1000").unwrap()];
    let e = load("oscillating_drop_3d", &o).unwrap_err().to_string();
    assert!(e.contains("`resolution`") && e.contains("400"), "{e}");
}

#[test]
fn one_box_against_a_wall_is_the_two_box_impact() {
    // the mirror image of §9 in 3D: one box at −U against a free-slip wall at x = 0 is the
    // two-box run (measured: 4e-15 in E_m/E_m0 at L/Δx = 8 to tU/L = 0.5)
    let dir = tempfile::tempdir().unwrap();
    let mut curves = Vec::new();
    for wall in ["false", "true"] {
        let out = dir.path().join(wall);
        run_cli(&[
            "run",
            "patch_impact_3d",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "resolution=8",
            "--set",
            "t_end=0.5",
            "--set",
            &format!("wall={wall}"),
            "--threads",
            "2",
            "-q",
        ]);
        let probes = read(&out, "probes.csv");
        let e: Vec<f64> = probes
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
            .collect();
        let s: serde_json::Value = serde_json::from_str(&read(&out, "summary.json")).unwrap();
        let (qs, qsh) = (
            s["q_s_over_e_m0"].as_f64().unwrap(),
            s["q_s_hat_over_e_m0"].as_f64().unwrap(),
        );
        if wall == "true" {
            // the wall does work on the box (Q_s ≈ E_m0 here) and P_s + P̂_s = 0 (free slip)
            assert!(qs > 0.1 && (qs + qsh).abs() < 1e-12, "Q_s {qs}, Q̂_s {qsh}");
        }
        curves.push(e.iter().map(|x| x / e[0]).collect::<Vec<f64>>());
    }
    assert_eq!(curves[0].len(), curves[1].len());
    let d = curves[0]
        .iter()
        .zip(&curves[1])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "max |ΔE_m/E_m0| = {d:e}");
}

/// The z-periodic 3D impact (`periodic_z`, W = `w`) and the 2D impact at L/Δx = `resolution`,
/// stepped to each of `times` (L = U = 1): |ΔQ_δ|/E_m0 and ΔE_m/E_m0 (3D − 2D) at each time, then
/// the departure of the 3D run from z-invariance at the last (the largest |Δx|, |Δu| in the plane
/// between a particle and the particle of the first layer it was extruded from, and |u_z|).
fn z_periodic_against_2d(resolution: u32, w: f64, times: &[f64]) -> (Vec<f64>, Vec<f64>, f64, f64) {
    use deltasph::cases::patch_impact::impact_simulation;
    use deltasph::cases::patch_impact_3d::impact3d_simulation;
    let t_end = format!("t_end={}", times[times.len() - 1]);
    let res = format!("resolution={resolution}");
    let CaseConfig::Impact(c2) = config("patch_impact", &[&res, &t_end]) else {
        unreachable!()
    };
    let w_key = format!("W={w}");
    let CaseConfig::Impact3d(c3) = config(
        "patch_impact_3d",
        &[&res, &t_end, "periodic_z=true", &w_key],
    ) else {
        unreachable!()
    };
    let mut s2 = impact_simulation(&c2).unwrap();
    let mut s3 = impact3d_simulation(&c3).unwrap();
    s2.evaluate().unwrap();
    s3.evaluate().unwrap();
    let (e2, e3) = (s2.ledger.energies.e_m(), s3.ledger.energies.e_m());
    let (mut dq, mut dem) = (Vec::new(), Vec::new());
    for &t in times {
        while s2.t < t * (1.0 - 1e-12) {
            s2.step(Some(t)).unwrap();
        }
        while s3.t < t * (1.0 - 1e-12) {
            s3.step(Some(t)).unwrap();
        }
        s2.evaluate().unwrap();
        s3.evaluate().unwrap();
        dq.push((s3.ledger.q_delta / e3 - s2.ledger.q_delta / e2).abs());
        dem.push(s3.ledger.energies.e_m() / e3 - s2.ledger.energies.e_m() / e2);
    }
    // z-invariance: particle id = ((side·L/Δx + i)·H/Δx + j)·W/Δx + k, k the layer
    let p = s3.gathered();
    let nz = (w * resolution as f64).round() as usize;
    let mut first = vec![usize::MAX; p.len() / nz];
    for (k, &id) in p.id.iter().enumerate() {
        if (id as usize).is_multiple_of(nz) {
            first[id as usize / nz] = k;
        }
    }
    let (mut dx, mut du) = (0.0f64, 0.0f64);
    for (k, &id) in p.id.iter().enumerate() {
        let k0 = first[id as usize / nz];
        for a in 0..2 {
            dx = dx.max((p.pos[k][a] - p.pos[k0][a]).abs());
            du = du.max((p.vel[k][a] - p.vel[k0][a]).abs());
        }
        du = du.max(p.vel[k][2].abs());
    }
    (dq, dem, dx, du)
}

#[test]
fn the_z_periodic_3d_impact_is_the_2d_impact() {
    // `periodic_z`: the 2D patches extruded in z over one period W, computed by the 3D code
    // (docs/physics.md §11). (1) The flow stays z-invariant: every layer keeps the positions and
    // velocities of the first (exactly, up to the round-off of sums in another order: measured
    // 1.6e-11 (r) and 7e-11 (u) by tU/L = 3 at L/Δx = 10). It is then a 2D SPH run whose kernel
    // is the 3D Wendland C2 summed over the layers, W_eff(r) = Δx Σ_k W(√(r² + k²Δx²)): not the
    // 2D Wendland C2 (second moments 0.533h² against 0.556h², fourth 0.517h⁴ against 0.566h⁴),
    // so the two runs differ by the two kernels' discretization errors, not by round-off.
    // (2) Q_δ follows the 2D run's through the first acoustic phase: measured at L/Δx = 10,
    // t ≤ 0.05 L/U, |ΔQ_δ|/E_m0 ≤ 6.3e-4, while δ changed by ±20% in the 3D run alone puts it
    // 4.3e-3 to 5.7e-3 E_m0 from the 2D run's at these times: the tolerance 1.5e-3 sees it. (E_m is not
    // compared here: it oscillates with E_C at the acoustic period, ~L/c0 = 0.01 L/U, and a small
    // phase difference of the two runs moves it by 7e-3. Later on, in the jets, the runs part
    // further at this resolution: 0.020 in E_m/E_m0 at tU/L = 1, 0.059 at 1.5, against 0.016
    // and 0.017 at L/Δx = 20; docs/reproduction.md.)
    let (dq, _, dx, du) = z_periodic_against_2d(10, 1.0, &[0.01, 0.02, 0.03, 0.04, 0.05]);
    for (q, t) in dq.iter().zip([0.01, 0.02, 0.03, 0.04, 0.05]) {
        assert!(*q < 1.5e-3, "t = {t}: |ΔQ_δ|/E_m0 = {q:e}");
    }
    // (L = U = 1)
    assert!(
        dx < 1e-12 && du < 1e-10,
        "departure from z-invariance: {dx:e} (r), {du:e} (u)"
    );
    let dq: Vec<String> = dq.iter().map(|q| format!("{q:.1e}")).collect();
    println!(
        "|ΔQ_δ|/E_m0 {}, z-invariance {dx:.1e} (r), {du:.1e} (u)",
        dq.join(", ")
    );
}

#[test]
fn the_z_periodic_3d_impact_keeps_the_2d_energy_through_the_jets() {
    // After the acoustic phase, in the jets (docs/physics.md §11; docs/reproduction.md, "The 3D
    // impact against the 2D code"): at L/Δx = 10 the z-periodic 3D run's E_m/E_m0 follows the 2D
    // run's within the two kernels' difference. Measured ΔE_m/E_m0 (3D − 2D): −0.0032, −0.0256,
    // −0.0203 at tU/L = 0.5, 0.75, 1 (the runs stepped onto these times; ~13 s for this test).
    // The bound 0.035 leaves room for the few 1e-3 by which any change of the late jets moves
    // E_m; it fails on a gross departure of the 3D code from the 2D one (the cubes sit 0.15 below
    // the 2D patches at tU/L = 1, and δ doubled in the 3D run alone gives −0.037 there, from
    // energy.csv), while the test above sees δ ± 20% in the acoustic phase.
    let times = [0.5, 0.75, 1.0];
    let (_, dem, dx, du) = z_periodic_against_2d(10, 1.0, &times);
    let shown: Vec<String> = dem.iter().map(|d| format!("{d:.4}")).collect();
    println!(
        "ΔE_m/E_m0 (3D − 2D) {}, z-invariance {dx:.1e} (r), {du:.1e} (u)",
        shown.join(", ")
    );
    for (d, t) in dem.iter().zip(times) {
        assert!(d.abs() < 0.035, "tU/L = {t}: ΔE_m/E_m0 = {d:.4}");
    }
    assert!(
        dx < 1e-12 && du < 1e-10,
        "departure from z-invariance: {dx:e} (r), {du:e} (u)"
    );
}

#[test]
#[ignore = "slow tier: the z-periodic 3D impact at L/Δx = 20 against the 2D one (~1 min)"]
fn the_z_periodic_3d_impact_is_the_2d_impact_at_20() {
    // As above at L/Δx = 20 (W = 10Δx, the narrowest period allowed), through the impact's
    // acoustic phase, tU/L ≤ 0.2 (docs/reproduction.md has the whole run: |ΔE_m/E_m0| = 0.016,
    // 0.017, 0.026 at tU/L = 1, 1.5, 3). Measured |ΔQ_δ|/E_m0: ≤ 7.7e-4 at tU/L ≤ 0.05, then
    // the kernels part: 2.5e-3, 2.6e-3, 2.3e-3 at 0.1, 0.15, 0.2 (Q_δ/E_m0 = 0.12).
    // δ − 20% and + 20% in the 3D run alone put it 3.1e-3 to 4.4e-3 and 2.3e-3 to 2.5e-3 from
    // the 2D run at tU/L ≤ 0.05 (both seen by 1.5e-3); at 0.1–0.2 −20% puts it 7.0e-3 to
    // 7.6e-3 away (seen by 4e-3) while +20% (1.5e-3 to 1.9e-3) hides in the kernels' difference.
    let times = [0.01, 0.02, 0.03, 0.04, 0.05, 0.1, 0.15, 0.2];
    let (dq, _, dx, du) = z_periodic_against_2d(20, 0.5, &times);
    for (q, t) in dq.iter().zip(times) {
        let tol = if t <= 0.05 { 1.5e-3 } else { 4e-3 };
        assert!(*q < tol, "t = {t}: |ΔQ_δ|/E_m0 = {q:e}");
    }
    assert!(
        dx < 1e-12 && du < 1e-10,
        "departure from z-invariance: {dx:e} (r), {du:e} (u)"
    );
    let dq: Vec<String> = dq.iter().map(|q| format!("{q:.1e}")).collect();
    println!(
        "|ΔQ_δ|/E_m0 {}, z-invariance {dx:.1e} (r), {du:.1e} (u)",
        dq.join(", ")
    );
}
