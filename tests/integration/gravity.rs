//! The gravity cases with walls against their references (docs/physics.md §10), at
//! small resolutions: the hydrostatic tank, the standing wave (frequency, Lamb's viscous decay,
//! the ledger, RK4's order with walls), the dam break against Martin & Moyce, and one impact
//! patch against a wall reproducing the two-patch run.

use deltasph::cases::gravity::{
    MARTIN_MOYCE, hydrostatic_pressure, hydrostatic_side_force, interpolate, martin_moyce_offset,
    martin_moyce_speed_ratio, standing_wave_omega,
};
use deltasph::cases::registry::load;
use deltasph::io::config::parse_override;

use crate::common::{run, table};

#[test]
fn hydrostatic_tank_stays_at_rest_with_the_exact_pressure() {
    let dir = tempfile::tempdir().unwrap();
    // H/Δx = 20, t√(g/H) = 20 (the default end), c0 = 10√(gH)
    let s = run("hydrostatic_tank", &["resolution=20"], dir.path());
    assert_eq!(s.status, "completed");
    assert_eq!(s.wall_reflections, 0, "a particle went behind a wall");
    let fin = table(&dir.path().join("particles_final.csv"));
    let (y, p) = (&fin["y"], &fin["p"]);
    // p(y) against the exact profile of the linear EOS, averaged over rows of height Δx,
    // below H − 2h (measured: ≤ 3.2e-3 ρ0gH, 2e-4 in the lower half)
    let (dx, h, c0) = (0.05, 0.1, 10.0);
    let mut worst: f64 = 0.0;
    for row in 0..16 {
        let (lo, hi) = (row as f64 * dx, (row + 1) as f64 * dx);
        if hi > 1.0 - 2.0 * h {
            break;
        }
        let idx: Vec<usize> = (0..y.len()).filter(|&i| y[i] >= lo && y[i] < hi).collect();
        assert!(!idx.is_empty());
        let pm: f64 = idx.iter().map(|&i| p[i]).sum::<f64>() / idx.len() as f64;
        let ym: f64 = idx.iter().map(|&i| y[i]).sum::<f64>() / idx.len() as f64;
        let exact = hydrostatic_pressure(ym, 1.0, 1.0, 1.0, c0);
        // against the hydrostatic scale ρ0gH (= 1): near the surface p → 0 and a relative
        // error would measure the surface's settling (−0.0015H here), not the profile
        worst = worst.max((pm - exact).abs());
    }
    assert!(
        worst < 0.01,
        "p(y) off the exact profile by {worst:.4} ρ0gH"
    );
    let pr = table(&dir.path().join("probes.csv"));
    let umax = pr["max_speed"].iter().cloned().fold(0.0, f64::max);
    assert!(umax < 1e-2, "max |u|/√(gH) = {umax:e}");
    // the floor probe (Shepard over fluid and images) within 1% of p(0)
    let p0 = hydrostatic_pressure(0.0, 1.0, 1.0, 1.0, c0);
    let pf = *pr["p_floor"].last().unwrap();
    assert!((pf / p0 - 1.0).abs() < 0.01, "p_floor {pf} vs {p0}");
    let surf = *pr["surface_y"].last().unwrap();
    assert!((surf - 1.0).abs() < 0.5 * dx, "surface at {surf}");
    // E_tot flat; Q_s + Q̂_s ≪ Q_δ (walls at rest: only the hydrostatic shift does work)
    assert!(
        s.e_tot_drift_over_e_m0.abs() < 1e-6,
        "{}",
        s.e_tot_drift_over_e_m0
    );
    let qs = s.heat_over_e_m0("Q_s") + s.heat_over_e_m0("Q_s_hat");
    assert!(qs.abs() < 0.2 * s.heat_over_e_m0("Q_delta").abs(), "{qs:e}");
    // the wall forces at rest: the floor carries the weight Σ m g, each side wall the
    // integral of the exact p(y) (per unit depth)
    let wf = table(&dir.path().join("wall_forces.csv"));
    assert_eq!(
        wf["t"].len(),
        table(&dir.path().join("energy.csv"))["t"].len()
    );
    let weight: f64 = fin["m"].iter().sum();
    let floor = *wf["y0_Fy"].last().unwrap();
    assert!(
        (floor / weight + 1.0).abs() < 1e-3,
        "floor {floor} vs weight {weight}"
    );
    let side = hydrostatic_side_force(1.0, 1.0, 1.0, c0);
    assert!((side - 0.501671).abs() < 1e-6, "∫p dy = {side}");
    let (left, right) = (*wf["x0_Fx"].last().unwrap(), *wf["x1_Fx"].last().unwrap());
    assert!(
        (left / side + 1.0).abs() < 0.01,
        "left wall {left} vs −{side}"
    );
    assert!(
        (right / side - 1.0).abs() < 0.01,
        "right wall {right} vs {side}"
    );
}

/// Period of eta_left from its first and last zero crossings.
fn period(t: &[f64], eta: &[f64]) -> f64 {
    let mut z = vec![];
    for k in 1..t.len() {
        if (eta[k - 1] < 0.0) != (eta[k] < 0.0) && k > 3 {
            z.push(t[k - 1] + (t[k] - t[k - 1]) * (-eta[k - 1]) / (eta[k] - eta[k - 1]));
        }
    }
    // the first crossing (t = 0⁺ start) is not detected; the others are half periods apart
    assert!(z.len() >= 3, "{z:?}");
    2.0 * (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64
}

#[test]
fn standing_wave_frequency_and_inviscid_ledger() {
    let dir = tempfile::tempdir().unwrap();
    let t_end = 3.0 * 3.551534;
    let s = run(
        "standing_wave",
        &["resolution=40", &format!("t_end={t_end}"), "energy_every=1"],
        dir.path(),
    );
    assert_eq!(s.wall_reflections, 0);
    let pr = table(&dir.path().join("probes.csv"));
    let tp = period(&pr["t"], &pr["eta_left"]);
    let exact = 2.0 * std::f64::consts::PI / standing_wave_omega(1.0, 1.0);
    assert!(
        (tp / exact - 1.0).abs() < 0.01,
        "period {tp} vs linear {exact}"
    );
    // inviscid: the mechanical energy lost is the diffusive heat plus the compressible energy
    // gained (the walls do no net work, Q_s + Q̂_s ≈ 0)
    let e = table(&dir.path().join("energy.csv"));
    let n = e["t"].len() - 1;
    let e0 = 0.1f64.powi(2) * 2.0 / 16.0;
    let loss = e["E_m"][0] - e["E_m"][n];
    let heat = e["Q_delta"][n] + e["Q_s"][n] + e["Q_s_hat"][n] + (e["E_c"][n] - e["E_c"][0]);
    assert!(
        (loss - heat).abs() < 1e-3 * e0,
        "E_m loss {loss:e} vs Q_δ + Q_s + Q̂_s + ΔE_C {heat:e}"
    );
    let qs = e["Q_s"][n] + e["Q_s_hat"][n];
    assert!(qs.abs() < 0.05 * e0, "Q_s + Q̂_s = {qs:e}");
}

#[test]
fn standing_wave_viscous_decay_follows_lamb() {
    // Q_ν within 10% of E0(1 − e^(−4νk²t)) (free slip: the bulk dissipation of a potential
    // wave) over one period at Re = H√(gH)/ν = 1000, H/Δx = 40. Measured Q_ν/Lamb: 0.874
    // (Re 100, H/Δx 30), 0.895 (Re 100, 60), 0.907 (Re 500, 40), 0.918 (Re 500, 60), 0.920
    // (Re 1000, 40): the deficit shrinks with h and with ν (Lamb's rate is the ν → 0 limit;
    // at Re = 100 the surface vorticity layer √(2ν/ω) is 0.1H), docs/validation.md. The
    // images' share of the viscous dissipation is in Q_s (eq 9), ~1.5% more.
    let dir = tempfile::tempdir().unwrap();
    let t_end = 3.551534;
    let nu = 0.001;
    run(
        "standing_wave",
        &[
            "resolution=40",
            &format!("t_end={t_end}"),
            &format!("nu={nu}"),
        ],
        dir.path(),
    );
    let e = table(&dir.path().join("energy.csv"));
    let n = e["t"].len() - 1;
    let k = std::f64::consts::PI;
    let e0 = 0.1f64.powi(2) * 2.0 / 16.0;
    let lamb = e0 * (1.0 - (-4.0 * nu * k * k * e["t"][n]).exp());
    let q_nu = e["Q_nu"][n];
    assert!(
        (q_nu / lamb - 1.0).abs() < 0.1,
        "Q_ν = {q_nu:e}, Lamb {lamb:e} (ratio {:.3})",
        q_nu / lamb
    );
}

#[test]
fn rk4_with_walls_is_fourth_order_on_the_standing_wave() {
    let drift = |dt: f64| {
        let dir = tempfile::tempdir().unwrap();
        let s = run(
            "standing_wave",
            &["resolution=20", "t_end=1", &format!("dt={dt}")],
            dir.path(),
        );
        s.e_tot_drift_over_e_m0.abs()
    };
    // CFL 0.5 and 0.25 (at CFL 2, 0.02 → 0.01, the error is not yet asymptotic: 4.7×)
    let (a, b) = (drift(0.005), drift(0.0025));
    assert!(a > 1e-12, "drift {a:e} too small to measure an order");
    assert!(
        a / b >= 12.0,
        "halving Δt shrank the E_tot error {:.1}× ({a:e} → {b:e})",
        a / b
    );
}

#[test]
fn dam_break_front_against_martin_and_moyce() {
    let dir = tempfile::tempdir().unwrap();
    let s = run("dam_break", &["resolution=20"], dir.path());
    assert_eq!(s.status, "completed");
    let pr = table(&dir.path().join("probes.csv"));
    let tt: Vec<f64> = pr["t"].iter().map(|t| t * 2f64.sqrt()).collect();
    let z = &pr["front_x"];
    for &(t_mm, z_mm) in MARTIN_MOYCE.iter().filter(|(t, _)| *t >= 0.8 && *t <= 3.0) {
        let zi = interpolate(&tt, z, t_mm).unwrap();
        // the inviscid free-slip front runs ahead of the experiment (12-19% at a/Δx = 20, 40
        // and 80, not closing with resolution: docs/validation.md) and behind Ritter's
        // shallow-water bound dZ/dT = 2
        let rel = zi / z_mm - 1.0;
        assert!(
            rel > 0.0 && rel < 0.25,
            "T = {t_mm}: Z = {zi:.3}, M&M {z_mm}"
        );
        assert!(
            zi < 1.0 + 2.0 * t_mm,
            "T = {t_mm}: Z = {zi:.3} beyond Ritter"
        );
    }
    // the lead is a start delay of the experiment, not a faster front: the mean speed from
    // Z = 1.67 to 3.44 is the experiment's to ~2% (a front 10% faster fails this), and with one
    // delay ΔT fitted the front follows every point to ~2% (a/Δx = 20, 40, 80: ΔT = 0.254,
    // 0.285, 0.289; docs/validation.md)
    let speed = martin_moyce_speed_ratio(&tt, z);
    assert!(
        (speed - 1.0).abs() < 0.05,
        "front speed / Martin & Moyce's: {speed}"
    );
    let (delay, err) = martin_moyce_offset(&tt, z);
    assert!(delay > 0.15 && delay < 0.4, "ΔT = {delay}");
    assert!(err < 0.04, "with ΔT = {delay}: {err}");
    // the ledger closes on every row: E_tot flat to time-integration level
    let e = table(&dir.path().join("energy.csv"));
    let e_m0 = e["E_m"][0];
    for (k, et) in e["E_tot"].iter().enumerate() {
        assert!(
            (et - e["E_tot"][0]).abs() < 5e-4 * e_m0,
            "row {k}: E_tot moved {:e} E_m0",
            (et - e["E_tot"][0]) / e_m0
        );
    }
    // the safety net caught some floor crossings in the thin layer behind the front (the
    // Wendland kernel gives no repulsion at r → 0): reported, and rare
    assert!(
        s.wall_reflections < s.particles as u64,
        "{}",
        s.wall_reflections
    );
}

#[test]
fn one_patch_against_a_wall_reproduces_the_two_patch_impact() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let set = ["resolution=20", "t_end=1", "energy_every=1"];
    run("patch_impact", &set, a.path());
    let mut set1 = set.to_vec();
    set1.push("wall=true");
    run("patch_impact", &set1, b.path());
    let (two, one) = (
        table(&a.path().join("energy.csv")),
        table(&b.path().join("energy.csv")),
    );
    assert_eq!(two["t"].len(), one["t"].len());
    let (m2, m1) = (two["E_m"][0], one["E_m"][0]);
    assert!((m2 - 2.0 * m1).abs() < 1e-12 * m2);
    for k in 0..two["t"].len() {
        // (Δt from a max over particles whose mirror twins sum in another order: the times
        // may differ in the last bit)
        assert!(
            (two["t"][k] - one["t"][k]).abs() <= 1e-13 * two["t"][k],
            "row {k}"
        );
        let de = (two["E_m"][k] / m2 - one["E_m"][k] / m1).abs();
        let dq = (two["Q_delta"][k] / m2 - one["Q_delta"][k] / m1).abs();
        // the issue allows 2e-3 (the growth of the two-patch run's own round-off asymmetry);
        // measured ≤ 4e-14 on every row up to tU/L = 1 at L/Δx = 20, so round-off is asserted
        assert!(
            de < 1e-11 && dq < 1e-11,
            "row {k}: ΔE_m {de:e}, ΔQ_δ {dq:e}"
        );
        let qs = (one["Q_s"][k] + one["Q_s_hat"][k]) / m1;
        assert!(qs.abs() < 1e-12, "row {k}: Q_s + Q̂_s = {qs:e}");
    }
    // the wall did work at all (the test can fail)
    assert!(one["Q_s"].last().unwrap().abs() > 1e-3 * m1);
}

#[test]
fn bad_gravity_case_input_names_the_key() {
    let o = |s: &[&str]| -> Vec<_> { s.iter().map(|x| parse_override(x).unwrap()).collect() };
    let e = load("hydrostatic_tank", &o(&["epsilon=0.1"]))
        .unwrap_err()
        .message;
    assert!(e.contains("unknown key") && e.contains("epsilon"), "{e}");
    let e = load("dam_break", &o(&["slip=sticky"])).unwrap_err().message;
    assert!(e.contains("`slip`") && e.contains("free"), "{e}");
    let e = load("dam_break", &o(&["tank_length=0.5"]))
        .unwrap_err()
        .message;
    assert!(e.contains("`tank_length`"), "{e}");
    let e = load("standing_wave", &o(&["epsilon=2"]))
        .unwrap_err()
        .message;
    assert!(e.contains("`epsilon`") && e.contains("(0, 0.5]"), "{e}");
    // an extent that is not a whole number of particle spacings is refused, not rounded
    // (Δx = 1/40 here: a 0.01 wide tank held one particle column outside its walls)
    for (case, set, key) in [
        ("hydrostatic_tank", "width=0.01", "`width`"),
        ("hydrostatic_tank", "width=1.37", "`width`"),
        ("dam_break", "column_height=1.37", "`column_height`"),
    ] {
        let e = load(case, &o(&[set, "resolution=40"])).unwrap_err().message;
        assert!(e.contains(key) && e.contains("whole number"), "{e}");
    }
    assert!(load("hydrostatic_tank", &o(&["width=1.375", "resolution=40"])).is_ok());
    assert!(load("dam_break", &o(&["column_height=1.5", "resolution=40"])).is_ok());
    // in a case file the line is named
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("tank.toml");
    std::fs::write(&f, "case = \"hydrostatic_tank\"\nH = 1\nwidth = -2\n").unwrap();
    let e = load(f.to_str().unwrap(), &[]).unwrap_err().message;
    assert!(e.contains("tank.toml:3") && e.contains("`width`"), "{e}");
}

#[test]
fn a_tank_described_by_the_user_reproduces_the_built_in_wall_impact() {
    // cases/tank.toml is dam_break_wall at H/Δx = 20 written by hand
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/tank.toml");
    run(file, &["t_end=1.5"], a.path());
    run("dam_break_wall", &["resolution=20", "t_end=1.5"], b.path());
    let (x, y) = (
        std::fs::read(a.path().join("energy.csv")).unwrap(),
        std::fs::read(b.path().join("energy.csv")).unwrap(),
    );
    assert!(x == y, "the described tank differs from the built-in case");
    let pr = table(&a.path().join("probes.csv"));
    assert!(pr.contains_key("p_P1") && pr.contains_key("eta_x3"));
}

#[test]
fn bad_tank_descriptions_name_the_file_the_line_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = "case = \"tank\"\ndx = 0.1\n";
    let floor = "[[wall]]\nnormal = [0.0, -1.0]\nat = 0.0\n";
    for (body, needle, line) in [
        // a block below the floor
        (
            format!(
                "{head}{floor}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n[[fluid]]\nx = [2.0, 3.0]\ny = [-0.5, 1.0]\n"
            ),
            "behind `wall` 1",
            9,
        ),
        // a zero normal
        (
            format!(
                "{head}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n[[wall]]\nnormal = [0.0, 0.0]\nat = 0.0\n"
            ),
            "normal = [0.0, 0.0]",
            6,
        ),
        // overlapping blocks
        (
            format!(
                "{head}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n[[fluid]]\nx = [0.5, 1.5]\ny = [0.5, 1.5]\n"
            ),
            "overlap",
            3,
        ),
        // a side that is not a whole number of particle spacings (rounded silently before)
        (
            format!("{head}[[fluid]]\nx = [0.0, 1.05]\ny = [0.0, 1.0]\n"),
            "its x side [0.0, 1.05] is 10.5000 particle spacings",
            3,
        ),
    ] {
        let f = dir.path().join("t.toml");
        std::fs::write(&f, &body).unwrap();
        let e = load(f.to_str().unwrap(), &[]).unwrap_err().message;
        assert!(e.contains(needle), "{e}");
        assert!(e.contains(&format!("t.toml:{line}:")), "{e}\n{body}");
    }
}
