//! The energy budget of docs/physics.md §5 closed to time-integration accuracy.

use crate::common::{drift, run_drop_samples};

#[test]
fn rk4_closes_e_tot_over_one_period_at_cfl_2() {
    let (_, s) = run_drop_samples(&["resolution=20", "periods=1"]);
    let d = drift(&s);
    assert!(d.abs() < 1e-4, "E_tot drift {d:e} E_m0");
    // δ-SPH dissipates: Q_δ > 0 after the first steps and never decreases (P_δ ≤ 0)
    let e_m0 = s[0].e_m;
    for w in s.windows(2).skip(2) {
        assert!(
            w[1].q_delta >= w[0].q_delta - 1e-15 * e_m0,
            "Q_δ decreased at t = {}",
            w[1].t
        );
    }
    assert!(s[3].q_delta > 0.0);
    let q = s.last().unwrap().q_delta / e_m0;
    assert!(q > 1e-3 && q < 0.05, "Q_δ/E_m0 = {q}");
}

#[test]
fn rk4_drift_is_fourth_order_in_dt() {
    // at dt = 0.012 (CFL ≈ 1.9) the error is not yet asymptotic (0.012 → 0.006 gives ~6×);
    // from 0.006 on it is (measured 26×)
    let (_, a) = run_drop_samples(&["resolution=20", "periods=1", "dt=0.006"]);
    let (_, b) = run_drop_samples(&["resolution=20", "periods=1", "dt=0.003"]);
    let (da, db) = (drift(&a).abs(), drift(&b).abs());
    assert!(da > 1e-7, "drift {da:e} too small to measure an order");
    assert!(
        da / db >= 10.0,
        "halving Δt shrank the drift only {:.2}× ({da:e} → {db:e})",
        da / db
    );
}

#[test]
fn symplectic_drift_is_second_order_in_dt() {
    let (_, a) = run_drop_samples(&[
        "resolution=20",
        "periods=1",
        "integrator=symplectic",
        "dt=0.004",
    ]);
    let (_, b) = run_drop_samples(&[
        "resolution=20",
        "periods=1",
        "integrator=symplectic",
        "dt=0.002",
    ]);
    let (da, db) = (drift(&a).abs(), drift(&b).abs());
    let ratio = da / db;
    // second order: 4×; measured 3.8×
    assert!(
        ratio > 3.0 && ratio < 6.0,
        "symplectic drift ratio {ratio:.2} ({da:e} → {db:e})"
    );
}

#[test]
fn standard_sph_has_no_dissipative_powers_and_conserves_e_rev() {
    // E_tot = E_k + E_p + E_C here; its drift is time-integration error only
    let (_, a) = run_drop_samples(&["resolution=20", "periods=1", "scheme=standard", "dt=0.003"]);
    let (_, b) = run_drop_samples(&["resolution=20", "periods=1", "scheme=standard", "dt=0.0015"]);
    for s in a.iter().chain(b.iter()) {
        assert_eq!(s.p_delta, 0.0);
        assert_eq!(s.p_nu, 0.0);
        assert_eq!(s.q_delta + s.q_nu, 0.0);
    }
    let (da, db) = (drift(&a).abs(), drift(&b).abs());
    assert!(db < 1e-5, "standard SPH E_rev drift {db:e}");
    assert!(da / db >= 10.0, "drift ratio {:.2}", da / db);
}

#[test]
fn alpha_sph_viscous_power_is_dissipative() {
    let (_, s) = run_drop_samples(&["resolution=16", "t_end=1.5", "scheme=alpha", "alpha=0.05"]);
    for w in s.windows(2) {
        assert!(
            w[0].p_nu <= 0.0,
            "P_ν = {} > 0 at t = {}",
            w[0].p_nu,
            w[0].t
        );
        assert!(w[1].q_nu >= w[0].q_nu, "Q_ν decreased at t = {}", w[1].t);
    }
    let last = s.last().unwrap();
    assert!(last.q_nu > 0.0);
    assert!(drift(&s).abs() < 1e-3, "α-SPH E_tot drift {:e}", drift(&s));
}
