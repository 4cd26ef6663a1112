//! A broken result must not look like a success: parameters that
//! overflow, near-endless runs, output intervals shorter than Δt, absurd thread counts,
//! oversized case files and runs that do not fit in memory are refused before anything is
//! written; a run whose energy budget does not close completes as `suspect` (exit 3).

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

fn run(out: &std::path::Path, set: &[&str], extra: &[&str]) -> Output {
    let mut a = vec![
        "run".to_string(),
        "--out".into(),
        out.display().to_string(),
        "-q".into(),
    ];
    for s in set {
        a.push("--set".into());
        a.push(s.to_string());
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    Command::new(BIN).args(&a).output().unwrap()
}

fn refused(set: &[&str], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&out, set, &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{set:?} was not refused: {e}");
    assert!(
        e.contains(needle) && !e.contains("panicked"),
        "{set:?}: {e}"
    );
    assert!(!out.exists(), "{set:?}: something was written");
}

#[test]
fn overflowing_parameters_are_refused_before_anything_is_written() {
    refused(&["R=1e200"], "overflow");
    refused(&["rho0=1e200"], "particle mass");
    refused(&["c0_factor=1e-200"], "non-finite");
}

#[test]
fn near_endless_runs_are_refused() {
    refused(&["dt=1e-300"], "would not end");
    refused(&["periods=1e12"], "would not end");
    refused(&["scheme=alpha", "alpha=1e6"], "would not end");
}

#[test]
fn output_intervals_shorter_than_the_time_step_are_refused() {
    refused(&["snapshot_every=1e-6"], "`snapshot_every`");
    refused(&["checkpoint_every=1e-9"], "`checkpoint_every`");
}

#[test]
fn absurd_thread_counts_and_oversized_case_files_are_refused() {
    refused(&["threads=100000"], "cores");
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args(["run", "/dev/zero", "--out"])
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("not a case file"), "{e}");
    use deltasph::io::config::ListMode::{Compact, Fast};
    use deltasph::run::check_memory;
    assert!(check_memory("x", (2, Fast), 5e7, 16e9).is_err());
    assert!(check_memory("x", (2, Fast), 1e5, 16e9).is_ok());
    // 3D needs ~3× the bytes per particle (its neighbour list): 1e7 particles fit 16 GB in 2D,
    // not in 3D, where the compact list fits them and the message says so
    assert!(check_memory("x", (2, Fast), 1e7, 16e9).is_ok());
    let e = check_memory("x", (3, Fast), 1e7, 16e9)
        .unwrap_err()
        .to_string();
    assert!(e.contains("neighbour_list = \"compact\""), "{e}");
    assert!(check_memory("x", (3, Compact), 1e7, 16e9).is_ok());
}

#[test]
fn dry_run_reports_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&out, &["resolution=20"], &["--dry-run"]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("particles 1264") && s.contains("wall time"),
        "{s}"
    );
    assert!(!out.exists());
}

#[test]
fn a_run_whose_budget_does_not_close_is_suspect() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&out, &["resolution=10", "periods=1", "cfl=10"], &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(e.contains("warning") && e.contains("does not close"), "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "suspect");
    assert!(s["e_tot_drift_over_e_m0"].as_f64().unwrap().abs() > 1e-2);
    // a sound run is not
    let out2 = dir.path().join("ok");
    let o = run(&out2, &["resolution=10", "periods=1"], &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn stderr_of(args: &[&str]) -> String {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(!o.status.success());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn messages_speak_the_users_language() {
    let e = stderr_of(&["run", "--set", "resolution=1.5"]);
    assert!(
        e.contains("expected an integer") && !e.contains("u32"),
        "{e}"
    );
    let e = stderr_of(&["run", "--set", "cfl=-1"]);
    assert!(e.contains("--set cfl"), "{e}");
    let e = stderr_of(&["run", "--set", "resolutoin=10"]);
    assert!(e.contains("did you mean `resolution`"), "{e}");
    let e = stderr_of(&["run", "oscilating_drop"]);
    assert!(e.contains("did you mean `oscillating_drop`"), "{e}");
    let o = Command::new(BIN)
        .args([
            "run",
            "--set",
            "resolution=10",
            "--set",
            "periods=0.1",
            "--threads",
            "1",
        ])
        .arg("--out")
        .arg(tempfile::tempdir().unwrap().path().join("r"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("δ-SPH, RK4") && e.contains("1 thread") && !e.contains("Rk4"),
        "{e}"
    );
}

#[test]
fn every_key_is_listed_with_its_default() {
    let o = Command::new(BIN)
        .args(["cases", "--keys"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for key in [
        "resolution",
        "c0_factor",
        "skin_over_h",
        "checkpoint_every",
        "slip",
        "epsilon",
    ] {
        assert!(s.contains(key), "{key} missing");
    }
    assert!(s.contains("dt                 unset"), "{s}");
    let o = Command::new(BIN)
        .args(["run", "--print-config"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("# dt = ") && s.contains("# snapshot_every = "),
        "{s}"
    );
}
