//! Shared helpers of the application's integration tests.
#![allow(dead_code)]

// the lattices, random numbers and schemes' physics are the core tests' helpers (the same
// source file, compiled into this binary too)
#[path = "../../crates/deltasph-core/tests/integration/common.rs"]
mod core_helpers;
pub use core_helpers::*;

use deltasph::cases::oscillating_drop::{DropOde, semi_axes};
use deltasph::cases::registry::{DropConfig, load_case};
use deltasph::io::config::parse_override;
use deltasph::run::{drop_simulation, drop_times};

/// One sample of a drop run.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t: f64,
    pub e_m: f64,
    pub e_c: f64,
    pub e_tot: f64,
    pub q_delta: f64,
    pub q_nu: f64,
    pub p_delta: f64,
    pub p_nu: f64,
    pub a: f64,
    pub a_exact: f64,
}

pub fn drop_config(set: &[&str]) -> DropConfig {
    let o: Vec<_> = set.iter().map(|s| parse_override(s).unwrap()).collect();
    load_case("oscillating_drop", &o).unwrap()
}

/// Run the drop with `--set` overrides for its configured duration, sampling every step
/// (powers at each sampled state, heats and energies).
pub fn run_drop_samples(set: &[&str]) -> (DropConfig, Vec<Sample>) {
    let cfg = drop_config(set);
    let (_, t_end) = drop_times(&cfg);
    let mut sim = drop_simulation(&cfg).unwrap();
    let mut ode = DropOde::new(cfg.r, cfg.b, cfg.a0);
    let mut out = Vec::new();
    loop {
        sim.evaluate().unwrap();
        ode.advance_to(sim.t);
        let l = sim.ledger;
        let (a, _, _, _) = semi_axes(&sim.particles);
        out.push(Sample {
            t: sim.t,
            e_m: l.energies.e_m(),
            e_c: l.energies.e_c,
            e_tot: l.e_tot(),
            q_delta: l.q_delta,
            q_nu: l.q_nu,
            p_delta: l.powers.p_delta,
            p_nu: l.powers.p_nu,
            a,
            a_exact: ode.a,
        });
        if sim.t >= t_end * (1.0 - 1e-12) {
            break;
        }
        sim.step(Some(t_end)).unwrap();
    }
    (cfg, out)
}

/// (E_tot(end) − E_tot(0))/E_m0.
pub fn drift(s: &[Sample]) -> f64 {
    (s.last().unwrap().e_tot - s[0].e_tot) / s[0].e_m
}

/// Wait (at most a minute) until the run writing `dir` has `rows` lines in its energy.csv
/// (header included): the run is stepping.
pub fn wait_for_rows(dir: &std::path::Path, rows: usize) {
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(dir.join("energy.csv")).map_or(0, |s| s.lines().count()) < rows {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// The configuration of case `case` with the `--set` overrides `set`.
pub fn config(case: &str, set: &[&str]) -> deltasph::cases::registry::CaseConfig {
    let o: Vec<_> = set
        .iter()
        .map(|s| deltasph::io::config::parse_override(s).unwrap())
        .collect();
    deltasph::cases::registry::load(case, &o).unwrap()
}

/// Run `case` with `set` quietly into `dir` (with the particle files).
pub fn run(case: &str, set: &[&str], dir: &std::path::Path) -> deltasph::run::Summary {
    let opts = deltasph::run::RunOptions {
        out: dir.to_path_buf(),
        quiet: true,
        particles_csv: true,
        snapshot_times: vec![],
    };
    deltasph::run::run_case(&config(case, set), &opts).unwrap()
}

/// A CSV file as named columns.
pub fn table(path: &std::path::Path) -> std::collections::HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols: std::collections::HashMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), vec![])).collect();
    for l in lines {
        for (h, v) in header.iter().zip(l.split(',')) {
            cols.get_mut(h).unwrap().push(v.parse().unwrap());
        }
    }
    cols
}
