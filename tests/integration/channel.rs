//! The viscous channel flows against their exact series (docs/physics.md §15): Couette start-up
//! under a sliding plate (a moving wall's work W_s, §14) and Poiseuille start-up under a body
//! force along the periodic axis (§13), at the stated resolution H/Δx = 20.

use crate::common::{run, table};
use std::collections::HashMap;

/// The probe row nearest to time `t` (the rows are every 10 steps; the error is compared with
/// the series at the row's own time).
fn at(pr: &HashMap<String, Vec<f64>>, col: &str, t: f64) -> (f64, f64) {
    let ts = &pr["t"];
    let k = (0..ts.len())
        .min_by(|&a, &b| (ts[a] - t).abs().total_cmp(&(ts[b] - t).abs()))
        .unwrap();
    (ts[k], pr[col][k])
}

#[test]
fn couette_start_up_follows_the_series_and_the_plate_does_the_dissipated_work() {
    let dir = tempfile::tempdir().unwrap();
    // H/Δx = 20, Re = 10 (ν = 0.1): tν/H² = 0.05, 0.2 and 1 (steady) at t = 0.5, 2, 10
    let s = run("couette", &[], dir.path());
    assert_eq!(s.status, "completed");
    assert_eq!(s.wall_reflections, 0);
    let pr = table(&dir.path().join("probes.csv"));
    // measured: 4.6e-3, 1.4e-3, 2.3e-5 (the issue asks 0.01, 0.01, 0.005)
    for (t, tol) in [(0.5, 0.01), (2.0, 0.01), (10.0, 0.005)] {
        let (tr, e) = at(&pr, "u_err_max", t);
        assert!(e < tol, "t = {tr}: max |u − u_exact| = {e:e} U");
    }
    // the steady plate power μU²L/H (measured 0.99936 of it)
    let (_, w) = at(&pr, "wdot_over_steady", 10.0);
    assert!((w - 1.0).abs() < 0.03, "Ẇ_s = {w} μU²L/H");
    // the ledger with the plate's work: |ΔE_tot| ≤ 1e-3 W_s (measured 7.5e-8 W_s)
    let e = table(&dir.path().join("energy.csv"));
    let (e_tot, w_s) = (&e["E_tot"], &e["W_s"]);
    let (ws, drift) = (*w_s.last().unwrap(), e_tot.last().unwrap() - e_tot[0]);
    assert!(ws > 1.0, "W_s = {ws}");
    assert!(
        drift.abs() <= 1e-3 * ws,
        "E_tot drift {drift:e} against W_s = {ws}"
    );
    // the walls at rest have no column of their own in a run without moving walls: here both
    assert!(e.contains_key("Wdot_s"));
}

#[test]
fn poiseuille_start_up_follows_the_series_with_second_order_images() {
    let dir = tempfile::tempdir().unwrap();
    // d/Δx = 20, Re = 1 (ν = 1, F = 8): tν/d² = 0.02, 0.1, 1 at t = 0.02, 0.1, 1 (the issue:
    // 0.01, 0.01, 0.005 u_max); the plates' images continue the profile with the wall
    // curvature νκ = −F (docs/physics.md §14), the case's default
    let s = run("poiseuille", &["t_end=1"], dir.path());
    assert_eq!(s.status, "completed");
    let pr = table(&dir.path().join("probes.csv"));
    // measured 1.3e-3, 2.4e-3, 7.4e-4 (the steady one is Morris's lattice sum, 0.9992ν in
    // the bulk: 7.1e-4 at d/Δx = 40 too)
    for (t, tol) in [(0.02, 0.01), (0.1, 0.01), (1.0, 0.005)] {
        let (tr, e) = at(&pr, "u_err_max", t);
        assert!(e < tol, "t = {tr}: max |u − u_exact| = {e:e} u_max");
    }
    let (_, m20) = at(&pr, "u_mean", 1.0);
    assert!((m20 - 2.0 / 3.0).abs() < 2e-3, "mean {m20}");
}

#[test]
fn poiseuille_with_odd_images_is_faster_by_a_second_order_wall_error() {
    // the odd rule −u_j continues the parabola with the opposite curvature, so within 2h of a
    // plate the images see a profile too slow: the SPH profile runs faster than the series
    // by an error of second order (measured 3.16e-2, 7.9e-3 at d/Δx = 10, 20; 2.3e-3 at 40)
    let steady = |res: &str| {
        let dir = tempfile::tempdir().unwrap();
        let args = ["t_end=1", res, "no_slip_images=odd"];
        run("poiseuille", &args, dir.path());
        let pr = table(&dir.path().join("probes.csv"));
        (at(&pr, "u_err_max", 1.0).1, at(&pr, "u_mean", 1.0).1)
    };
    let ((e10, _), (e20, m20)) = (steady("resolution=10"), steady("resolution=20"));
    let order = (e10 / e20).log2();
    assert!(
        (1.7..2.3).contains(&order),
        "steady error {e10:e} → {e20:e}: order {order}"
    );
    assert!(m20 > 2.0 / 3.0 && e20 > 0.005, "mean {m20}, error {e20:e}");
}

#[test]
#[ignore = "slow tier: Poiseuille at d/Δx = 40 to the steady state (~15 s)"]
fn poiseuille_at_forty_spacings_meets_the_steady_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let s = run("poiseuille", &["t_end=1", "resolution=40"], dir.path());
    assert_eq!(s.status, "completed");
    let pr = table(&dir.path().join("probes.csv"));
    // measured 3.2e-4, 4.8e-4, 7.1e-4
    for (t, tol) in [(0.02, 0.01), (0.1, 0.01), (1.0, 0.005)] {
        let (tr, e) = at(&pr, "u_err_max", t);
        assert!(e < tol, "t = {tr}: max |u − u_exact| = {e:e} u_max");
    }
}

#[test]
fn a_tank_file_with_a_periodic_axis_a_sliding_lid_and_p_b_is_the_builtin_couette() {
    // cases/channel_lid.toml describes couette (H/Δx = 20, Re = 10) with p_b = 1 as a tank
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let s = run("cases/channel_lid.toml", &["t_end=0.5"], a.path());
    run("couette", &["t_end=0.5", "p_b=1"], b.path());
    assert_eq!(s.status, "completed");
    let (ea, eb) = (
        table(&a.path().join("energy.csv")),
        table(&b.path().join("energy.csv")),
    );
    for col in ["E_k", "E_c", "Q_nu", "Q_s", "W_s", "E_tot"] {
        let (x, y) = (*ea[col].last().unwrap(), *eb[col].last().unwrap());
        assert!(
            (x - y).abs() <= 1e-9 * y.abs().max(1e-3),
            "{col}: {x} vs {y}"
        );
    }
    // each wall's power in wall_forces.csv: the lid's is Ẇ_s (the floor is at rest)
    let wf = table(&a.path().join("wall_forces.csv"));
    let (lid, floor) = (&wf["y1_power"], &wf["y0_power"]);
    let wdot = &ea["Wdot_s"];
    assert!(floor.iter().all(|&p| p == 0.0));
    let k = lid.len() - 1;
    assert!(
        (lid[k] - wdot[k]).abs() < 1e-9 * wdot[k].abs(),
        "{} vs {}",
        lid[k],
        wdot[k]
    );
}

#[test]
fn tank_files_with_bad_periodic_axes_motions_or_p_b_are_refused_with_the_key() {
    use deltasph::cases::registry::CaseConfig;
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string("cases/channel_lid.toml").unwrap();
    for (edit, want) in [
        // p_b with a free surface: the fluid does not fill the box
        (
            ("y = [0.0, 1.0]\n", "y = [0.0, 0.5]\n"),
            "needs a confined flow",
        ),
        // no domain
        (
            ("domain = [[0.0, 1.0], [0.0, 1.0]]", ""),
            "`periodic` needs `domain`",
        ),
        // two kinds of motion
        (
            (
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { velocity = [1.0, 0.0], omega = 2.0 }",
            ),
            "more than one kind of motion",
        ),
        // a table whose times do not increase
        (
            (
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { direction = [1.0, 0.0], points = [[0.0, 0.0], [0.0, 1.0]] }",
            ),
            "t strictly increasing",
        ),
        // a wall across the periodic axis
        (
            (
                "normal = [0.0, -1.0]      # the floor, at rest\nat = 0.0",
                "normal = [-1.0, 0.0]\nat = 0.0",
            ),
            "across the periodic axis x",
        ),
    ] {
        assert!(base.contains(edit.0), "{}", edit.0);
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, base.replace(edit.0, edit.1)).unwrap();
        let e = CaseConfig::from_file(&path, &[])
            .expect_err("refused")
            .to_string();
        assert!(e.contains(want), "{want}: {e}");
    }
}

#[test]
fn second_order_images_are_refused_without_diffusion_viscosity_or_a_no_slip_wall() {
    // the rule reads ⟨∇ρ⟩^L and divides by ν (docs/physics.md §14); on free-slip walls it would
    // be ignored
    let dir = tempfile::tempdir().unwrap();
    let tank = dir.path().join("inviscid.toml");
    let base = std::fs::read_to_string("cases/channel_lid.toml").unwrap();
    assert!(base.contains("nu = 0.1 "));
    std::fs::write(&tank, base.replace("nu = 0.1 ", "nu = 0.0 ")).unwrap();
    let tank = tank.to_str().unwrap().to_string();
    for (case, set, want) in [
        (
            "poiseuille",
            "scheme=standard",
            "needs scheme = \"delta\" with delta > 0",
        ),
        (
            "poiseuille",
            "delta=0",
            "needs scheme = \"delta\" with delta > 0",
        ),
        (tank.as_str(), "t_end=0.1", "needs a viscosity (mu > 0)"),
        (
            "dam_break",
            "no_slip_images=second_order",
            "has no no-slip wall",
        ),
    ] {
        let opts = deltasph::run::RunOptions {
            out: dir.path().join(format!("run_{}", set.replace('=', "_"))),
            quiet: true,
            particles_csv: false,
            snapshot_times: vec![],
        };
        let e = deltasph::run::run_case(&crate::common::config(case, &[set]), &opts)
            .expect_err("refused")
            .to_string();
        assert!(e.contains(want), "{case} {set}: {e}");
    }
}

/// The piston wavemaker (docs/physics.md §15): the wave height at x = 3h against Biesel's
/// transfer function and the piston's mean power against the linear energy flux.
fn wavemaker_checks(set: &[&str], dir: &std::path::Path) -> (f64, f64) {
    let s = run("wavemaker", set, dir);
    assert_eq!(s.status, "completed");
    let r = s.reference.expect("the wavemaker's reference numbers");
    let (h, p) = (
        r["height_ratio"].as_f64().unwrap(),
        r["power_ratio"].as_f64().unwrap(),
    );
    assert!((h - 1.0).abs() < 0.08, "H(3h)/H_Biesel = {h}");
    assert!((p - 1.0).abs() < 0.15, "mean piston power / flux = {p}");
    // the ledger closes with the piston's work
    let e = table(&dir.join("energy.csv"));
    let (w, e_tot) = (&e["W_s"], &e["E_tot"]);
    let drift = (e_tot.last().unwrap() - e_tot[0]).abs();
    assert!(drift < 1e-2 * w.last().unwrap(), "E_tot drift {drift:e}");
    (h, p)
}

#[test]
fn a_short_coarse_wavemaker_meets_the_height_and_power_tolerances() {
    // h/Δx = 10 in a 12h flume to t = 31 (one steady period before the reflection returns):
    // measured H 0.949 Biesel's, power 1.020 the flux (5.9 s)
    let dir = tempfile::tempdir().unwrap();
    wavemaker_checks(&["resolution=10", "length=12", "t_end=31"], dir.path());
}

#[test]
#[ignore = "slow tier: the wavemaker at h/Δx = 20 in the 16h flume (~90 s)"]
fn the_wavemaker_at_twenty_spacings_meets_the_height_and_power_tolerances() {
    // measured H 1.0024 Biesel's, power 1.0059 the flux (at the default h/Δx = 40, a
    // 15-minute run, 0.9965 and 1.0034: docs/physics.md §15)
    let dir = tempfile::tempdir().unwrap();
    wavemaker_checks(&["resolution=20"], dir.path());
}

#[test]
fn a_wall_given_twice_and_bad_probe_names_or_points_are_refused() {
    use deltasph::cases::registry::CaseConfig;
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string("cases/tank.toml").unwrap();
    let path = dir.path().join("bad.toml");
    let refused = |text: String, want: &str| {
        std::fs::write(&path, text).unwrap();
        let e = CaseConfig::from_file(&path, &[])
            .expect_err("refused")
            .to_string();
        assert!(e.contains(want), "{want}: {e}");
    };
    // the floor twice: its images would count double
    refused(
        format!("{base}\n[[wall]]\nnormal = [0.0, -1.0]\nat = 0.0\n"),
        "the same plane as `wall` 1",
    );
    for (probe, want) in [
        (
            "name = \"a,b\"\nat = [1.0, 0.5]",
            "invalid name for `probe` 2",
        ),
        ("name = \"t\"\nat = [1.0, 0.5]", "other than `t`"),
        (
            "name = \"p_P1\"\nat = [1.0, 0.5]",
            "not already given to `probe` 1",
        ),
        ("name = \"q\"\nat = [nan, 0.5]", "finite coordinates"),
    ] {
        refused(format!("{base}\n[[probe]]\n{probe}\n"), want);
    }
    // and the file as it is still runs
    std::fs::write(&path, &base).unwrap();
    assert!(CaseConfig::from_file(&path, &[]).is_ok());
}
