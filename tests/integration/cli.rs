//! The command line end to end: outputs, bad input, divergence.

use std::path::Path;
use std::process::{Command, Output};

fn deltasph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_deltasph"))
        .args(args)
        .output()
        .expect("run deltasph")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn no_panic(o: &Output) {
    let e = stderr(o);
    assert!(
        !e.contains("panicked") && !e.contains("RUST_BACKTRACE"),
        "{e}"
    );
}

#[test]
fn run_writes_energy_probes_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = deltasph(&[
        "run",
        "oscillating_drop",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.3",
        "--threads",
        "2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    assert_eq!(
        energy.lines().next().unwrap(),
        "t,step,dt,E_k,E_p,E_c,E_m,Q_delta,Q_nu,Q_s,Q_s_hat,E_tot,P_delta,P_nu,P_s,P_s_hat"
    );
    let (_, rows) = deltasph::io::read_csv(&out.join("energy.csv")).unwrap();
    assert!(rows.len() >= 3);
    assert_eq!(rows[0][0], 0.0);
    assert!(
        (rows.last().unwrap()[0] - 0.3).abs() < 1e-12,
        "last row at the end time"
    );
    let probes = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    assert!(probes.starts_with("t,a,b,a_exact,b_exact"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "case",
        "parameters",
        "particles",
        "steps",
        "t_end",
        "wall_s",
        "particle_steps_per_s",
        "pair_interactions_per_s",
        "threads",
        "status",
        "version",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["status"], "completed");
    assert_eq!(s["threads"], 2);
    assert_eq!(s["parameters"]["resolution"], 10);
    assert!(s["particles"].as_u64().unwrap() > 250);
    assert!(!out.join("summary.tmp").exists());
    // the figures of the run (PNG signature, non-trivial size)
    for f in ["energy.png", "energy_total.png", "semi_axis.png"] {
        let png = std::fs::read(out.join("figures").join(f)).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
            "{f}"
        );
    }
    // `deltasph plot` redraws them from the CSVs alone
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    let o = deltasph(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("figures/energy.png").exists());
}

#[test]
fn version_names_the_commit() {
    let o = deltasph(&["--version"]);
    assert!(o.status.success());
    let v = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        v.starts_with("deltasph 0.1.0 (") && v.trim_end().ends_with(')'),
        "{v}"
    );
}

#[test]
fn impact_case_runs_and_writes_its_probe() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("imp");
    let o = deltasph(&[
        "run",
        "patch_impact",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=8",
        "--set",
        "t_end=0.05",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let probes = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    assert!(probes.starts_with("t,E_m,E_m_exact\n"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["case"], "patch_impact");
    assert!((s["e_m_plateau_over_e_m0"].as_f64().unwrap() - (1.0 - 0.270415)).abs() < 1e-6);
}

fn assert_rejected(args: &[&str], needles: &[&str], out: &Path) {
    let o = deltasph(args);
    assert!(!o.status.success(), "{args:?} was accepted");
    no_panic(&o);
    let e = stderr(&o);
    for n in needles {
        assert!(e.contains(n), "{args:?}: message lacks {n:?}: {e}");
    }
    assert!(
        !out.join("summary.json").exists(),
        "bad input left a summary"
    );
    assert!(!out.exists(), "bad input created the output directory");
}

#[test]
fn bad_input_is_a_clear_error_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad");
    let o = out.to_str().unwrap();
    assert_rejected(
        &["run", "--out", o, "--set", "resolution=-4"],
        &["`resolution`", "[2, 4000]"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "cfl=0"],
        &["`cfl`", "(0, 10]"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "delta=-1"],
        &["`delta`", ">= 0"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "speed=3"],
        &["unknown key", "speed"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "resolution=fine"],
        &["`resolution`", "integer"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "scheme=magic"],
        &["`scheme`", "delta"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "integrator=euler"],
        &["`integrator`", "rk4"],
        &out,
    );
    assert_rejected(
        &["run", "no_such_case", "--out", o],
        &["unknown case", "oscillating_drop"],
        &out,
    );
    assert_rejected(
        &["run", "--out", o, "--set", "resolution"],
        &["key=value"],
        &out,
    );
}

#[test]
fn a_diverging_run_stops_with_step_time_and_particle() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("div");
    // a fixed Δt far beyond every stability bound
    let o = deltasph(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=10",
        "--set",
        "dt=0.5",
        "--set",
        "periods=1",
        "-q",
    ]);
    assert!(!o.status.success());
    no_panic(&o);
    let e = stderr(&o);
    assert!(
        e.contains("diverged at step") && e.contains("t = ") && e.contains("particle id"),
        "{e}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "diverged");
    assert!(s["message"].as_str().unwrap().contains("particle id"));
    assert!(s["steps"].as_u64().unwrap() < 10);
    // the bad state is kept for ParaView, and run.log says what happened
    let vtu = std::fs::read(out.join("particles_diverged.vtu")).unwrap();
    let head = String::from_utf8_lossy(&vtu[..600.min(vtu.len())]);
    assert!(
        head.contains("<VTKFile") && head.contains("NumberOfPoints=\"316\""),
        "{head}"
    );
    let log = std::fs::read_to_string(out.join("run.log")).unwrap();
    assert!(
        log.contains("diverged at step") && log.contains("deltasph"),
        "{log}"
    );
}

#[test]
fn run_dir_holds_the_resolved_config_the_log_and_the_end_state() {
    // config.toml (runnable again), run.log also under -q and without
    // a terminal, and the state at t_end in the ParaView series
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let o = deltasph(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.35",
        "--set",
        "snapshot_every=0.2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = out.join("config.toml");
    let again = deltasph(&["run", cfg.to_str().unwrap(), "--print-config"]);
    let orig = deltasph(&[
        "run",
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.35",
        "--set",
        "snapshot_every=0.2",
        "--print-config",
    ]);
    assert_eq!(again.stdout, orig.stdout);
    let log = std::fs::read_to_string(out.join("run.log")).unwrap();
    assert!(
        log.contains("running oscillating_drop") && log.contains("completed:"),
        "{log}"
    );
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    // snapshots at 0, 0.2 and the end state at 0.35
    assert_eq!(pvd.matches("<DataSet").count(), 3, "{pvd}");
    assert!(pvd.contains("timestep=\"3.5e-1\""), "{pvd}");
}

#[test]
fn print_config_is_runnable_toml() {
    let o = deltasph(&["run", "--set", "resolution=33", "--print-config"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let t: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(t["resolution"].as_integer(), Some(33));
    assert_eq!(t["periods"].as_float(), Some(12.0));
    assert_eq!(t["cfl"].as_float(), Some(2.0));
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("case.toml");
    std::fs::write(&f, &text).unwrap();
    let again = deltasph(&["run", f.to_str().unwrap(), "--print-config"]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);
    // an unknown key in a file names the file and the line
    std::fs::write(
        &f,
        "case = \"oscillating_drop\"\nresolution = 20\nspeed = 3\n",
    )
    .unwrap();
    let bad = deltasph(&["run", f.to_str().unwrap(), "--print-config"]);
    assert!(!bad.status.success());
    let e = stderr(&bad);
    assert!(
        e.contains("case.toml") && e.contains("speed") && e.contains("line 3"),
        "{e}"
    );
}

#[test]
fn cases_lists_the_drop() {
    let o = deltasph(&["cases"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("oscillating_drop"));
}
