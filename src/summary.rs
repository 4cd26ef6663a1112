//! The record of a finished run (`summary.json`): written by the run driver (`run/`), filled in
//! by the observers and each case's probe (`cases/`), read by the studies (`reproduce/`,
//! `validate.rs`). A leaf module: it names no other module of the application
//! (docs/architecture.md, "Modules").

use crate::energy::LEDGER;
use serde::Serialize;

/// The numbers of a run, as `summary.json` holds them.
#[derive(Serialize, Debug, Clone)]
pub struct Summary {
    pub case: String,
    pub parameters: serde_json::Value,
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    pub particles: usize,
    pub steps: u64,
    pub t: f64,
    pub t_end: f64,
    /// The drop's period T (only for the drop).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// The time unit of the figures: T (drop) or L/U (impact).
    pub time_unit: f64,
    pub time_unit_name: String,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub pair_interactions_per_s: f64,
    pub pair_interactions: u64,
    /// Neighbour lists built at step starts, and rebuilt inside steps (skin exceeded).
    pub list_builds: u64,
    pub mid_step_rebuilds: u64,
    /// Particles found behind a wall and reflected back (the safety net; 0 in a sound run).
    pub wall_reflections: u64,
    pub threads: usize,
    /// Ranks of a distributed run (1: one process).
    pub ranks: usize,
    /// How a distributed run shares its cells, as asked and as cut at the last re-sort
    /// (`auto → slabs`; absent in one process).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decomposition: Option<String>,
    pub version: String,
    pub e_m0: f64,
    pub e_tot_drift_over_e_m0: f64,
    /// The largest change of E_tot between two consecutive rows of energy.csv, over E_m0, and
    /// the time of the later row: where the budget moved most (usually the acoustic start of
    /// the weakly compressible run; a local time-integration event later in a run, such as a
    /// step at the edge of stability somewhere, shows as a later time).
    pub e_tot_max_row_change_over_e_m0: f64,
    pub e_tot_max_row_change_t: f64,
    /// Each heat of the ledger over E_m0 (`q_delta_over_e_m0`, `q_nu_over_e_m0`,
    /// `q_s_over_e_m0`, `q_s_hat_over_e_m0`: [`deltasph_core::energy::LedgerEntry::summary_key`]).
    #[serde(flatten)]
    pub heats_over_e_m0: std::collections::BTreeMap<String, f64>,
    pub e_c_change_over_e_m0: f64,
    /// Drop: max |a − a_exact|/R over the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_error_max: Option<f64>,
    /// Impact: final E_m/E_m0 and the analytic plateau 1 − ΔE/E0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_m_final_over_e_m0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_m_plateau_over_e_m0: Option<f64>,
    pub heap_bytes_per_particle: f64,
    /// The gravity cases' reference numbers (exact floor pressure, linear ω, Martin & Moyce).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<serde_json::Value>,
}

impl Summary {
    /// The heat of the ledger's column `heat` (`Q_delta`, …) over E_m0 (NaN if there is none).
    pub fn heat_over_e_m0(&self, heat: &str) -> f64 {
        let key = LEDGER
            .iter()
            .find(|e| e.heat == heat)
            .map(|e| e.summary_key());
        key.and_then(|k| self.heats_over_e_m0.get(&k).copied())
            .unwrap_or(f64::NAN)
    }
}
