//! The impact of two fluid patches against the incompressible energy loss (docs/physics.md §7).

use deltasph::cases::patch_impact::energy_loss_ratio;
use deltasph::cases::registry::load_impact;
use deltasph::io::config::parse_override;
use deltasph::run::impact_simulation;

struct Outcome {
    e_m_final: f64,
    e_c_change: f64,
    e_tot_drift_max: f64,
}

/// Run the impact with `--set` overrides to its t_end; energies relative to E_m0.
fn run(set: &[&str]) -> Outcome {
    let o: Vec<_> = set.iter().map(|s| parse_override(s).unwrap()).collect();
    let cfg = load_impact("patch_impact", &o).unwrap();
    let t_end = cfg.t_end.unwrap();
    let mut sim = impact_simulation(&cfg).unwrap();
    let e_m0 = sim.ledger.energies.e_m();
    let e_c0 = sim.ledger.energies.e_c;
    let e_tot0 = sim.ledger.e_tot();
    let mut drift: f64 = 0.0;
    while sim.t < t_end {
        sim.step(Some(t_end)).unwrap();
        drift = drift.max((sim.ledger.e_tot() - e_tot0).abs() / e_m0);
    }
    Outcome {
        e_m_final: sim.ledger.energies.e_m() / e_m0,
        e_c_change: (sim.ledger.energies.e_c - e_c0) / e_m0,
        e_tot_drift_max: drift,
    }
}

#[test]
fn delta_sph_approaches_the_incompressible_plateau_with_resolution() {
    let plateau = 1.0 - energy_loss_ratio(1.0);
    let r20 = run(&["resolution=20", "t_end=1.5"]);
    let r40 = run(&["resolution=40", "t_end=1.5"]);
    let (g20, g40) = (
        (r20.e_m_final - plateau).abs(),
        (r40.e_m_final - plateau).abs(),
    );
    // coarse resolutions over-dissipate (docs/physics.md §7): 0.06 below at L/Δx = 20
    assert!(
        g40 < 0.06,
        "L/Δx = 40: E_m/E_m0 = {:.4}, plateau {plateau:.4}",
        r40.e_m_final
    );
    assert!(
        g40 < g20,
        "gap to the plateau: L/Δx=20 {g20:.4}, L/Δx=40 {g40:.4}"
    );
    // the energy budget closes through the impact
    assert!(
        r20.e_tot_drift_max < 1e-3,
        "E_tot drift {:.2e}",
        r20.e_tot_drift_max
    );
    assert!(
        r40.e_tot_drift_max < 1e-3,
        "E_tot drift {:.2e}",
        r40.e_tot_drift_max
    );
}

#[test]
fn standard_sph_accumulates_compressible_energy() {
    let delta = run(&["resolution=20", "t_end=1.5"]);
    let standard = run(&["resolution=20", "t_end=1.5", "scheme=standard"]);
    assert!(
        standard.e_c_change > delta.e_c_change + 0.01,
        "E_C − E_C0: standard {:.4}, δ-SPH {:.4}",
        standard.e_c_change,
        delta.e_c_change
    );
}
