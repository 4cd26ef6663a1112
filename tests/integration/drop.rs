//! The oscillating drop against its analytic solution (docs/physics.md §6) at small resolutions.

use crate::common::{Sample, drift, run_drop_samples};

/// max |a − a_exact|/a_exact for t ≤ t_max.
fn a_error(s: &[Sample], t_max: f64) -> f64 {
    s.iter()
        .filter(|x| x.t <= t_max)
        .map(|x| ((x.a - x.a_exact) / x.a_exact).abs())
        .fold(0.0, f64::max)
}

/// The sample closest to time t.
fn at(s: &[Sample], t: f64) -> Sample {
    *s.iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
        .unwrap()
}

fn period(a0: f64) -> f64 {
    deltasph::cases::oscillating_drop::DropOde::period(1.0, 1.0, a0)
}

#[test]
fn semi_axis_follows_the_ode_at_r20_and_r40() {
    for (res, a0) in [(20, "1"), (20, "0.7"), (40, "0.7")] {
        let (_, s) = run_drop_samples(&[
            &format!("resolution={res}"),
            &format!("A0={a0}"),
            "periods=1",
        ]);
        let e = a_error(&s, f64::INFINITY);
        // a reference implementation of this spec gives 0.6–0.7% at both resolutions
        assert!(
            e < 0.01,
            "R/Δx = {res}, A0/B = {a0}: max |a − a_exact|/a = {e:.4}"
        );
    }
}

#[test]
fn r40_two_periods_energy_and_shape() {
    let (_, s20) = run_drop_samples(&["resolution=20", "periods=1"]);
    let (_, s40) = run_drop_samples(&["resolution=40", "periods=2"]);
    let t1 = period(1.0);
    let e = a_error(&s40, t1 * 1.0001);
    assert!(
        e < 0.01,
        "R/Δx = 40: max |a − a_exact|/a over one period = {e:.4}"
    );
    // convergence of the dissipation: Q_δ(T) smaller at R/Δx = 40 than at 20
    let q20 = s20.last().unwrap().q_delta / s20[0].e_m;
    let q40 = at(&s40, t1).q_delta / s40[0].e_m;
    assert!(
        q40 < q20,
        "Q_δ/E_m0 at T: R/Δx=20 {q20:.3e}, R/Δx=40 {q40:.3e}"
    );
    // (E_C − E_C0)/E_m0 stays within [−0.003, 0.001] over two periods
    let (e_c0, e_m0) = (s40[0].e_c, s40[0].e_m);
    for x in &s40 {
        let d = (x.e_c - e_c0) / e_m0;
        assert!(
            (-0.003..=0.001).contains(&d),
            "(E_C − E_C0)/E_m0 = {d:.3e} at t = {}",
            x.t
        );
    }
    assert!(drift(&s40).abs() < 1e-4);
}

#[test]
fn dissipation_grows_with_elongation() {
    let (_, s1) = run_drop_samples(&["resolution=20", "periods=1", "A0=1"]);
    let (_, s15) = run_drop_samples(&["resolution=20", "periods=1", "A0=1.5"]);
    let q1 = s1.last().unwrap().q_delta / s1[0].e_m;
    let q15 = s15.last().unwrap().q_delta / s15[0].e_m;
    assert!(q15 > q1, "Q_δ/E_m0: A0/B=1 {q1:.3e}, A0/B=1.5 {q15:.3e}");
}

#[test]
fn standard_sph_at_cfl_01_conserves_e_tot_while_e_c_grows() {
    let (_, st) = run_drop_samples(&["resolution=20", "periods=1", "scheme=standard", "cfl=0.1"]);
    let d = drift(&st);
    assert!(
        d.abs() < 1e-5,
        "standard SPH CFL 0.1: E_tot drift {d:e} E_m0"
    );
    let (_, de) = run_drop_samples(&["resolution=20", "periods=1"]);
    let grow_st = (st.last().unwrap().e_c - st[0].e_c) / st[0].e_m;
    let grow_de = (de.last().unwrap().e_c - de[0].e_c) / de[0].e_m;
    // the paper's finding: E_m flows into E_C without diffusion
    assert!(
        grow_st > 1e-3,
        "standard SPH (E_C − E_C0)/E_m0 = {grow_st:.3e}"
    );
    assert!(
        grow_st > 10.0 * grow_de.abs(),
        "δ-SPH {grow_de:.3e}, standard {grow_st:.3e}"
    );
}
