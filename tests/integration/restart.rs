//! Checkpoint and resume: a killed (SIGKILL) and resumed run equals an uninterrupted one, bit
//! for bit; a corrupt checkpoint is refused; ParaView snapshots are written with the run.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common;

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

fn args(out: &Path) -> Vec<String> {
    [
        "run",
        "oscillating_drop",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "resolution=30",
        "--set",
        "t_end=4",
        "--set",
        "checkpoint_every=0.5",
        "--set",
        "snapshot_every=2",
        "--threads",
        "2",
        "-q",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn killed_and_resumed_run_equals_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let st = Command::new(BIN).args(args(&a)).status().unwrap();
    assert!(st.success());

    let mut child = Command::new(BIN)
        .args(args(&b))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !b.join("checkpoint.bin").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix: no clean exit
    child.wait().unwrap();
    assert!(
        !b.join("summary.json").exists(),
        "the run finished before it could be killed: make it longer"
    );
    let out = Command::new(BIN)
        .args(["resume", b.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    for f in [
        "energy.csv",
        "probes.csv",
        "particles/000002.vtu",
        "particles.pvd",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between the uninterrupted and the resumed run"
        );
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    let s_a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["steps"], s_a["steps"]);
    assert_eq!(s["e_tot_drift_over_e_m0"], s_a["e_tot_drift_over_e_m0"]);
    // the largest row-to-row change counts the rows before the checkpoint too
    for k in ["e_tot_max_row_change_over_e_m0", "e_tot_max_row_change_t"] {
        assert!(s_a[k].as_f64().unwrap() > 0.0, "{k}: {}", s_a[k]);
        assert_eq!(s[k], s_a[k], "{k}");
    }
}

#[test]
fn corrupt_or_truncated_checkpoint_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let st = Command::new(BIN)
        .args([
            "run",
            "--out",
            a.to_str().unwrap(),
            "--set",
            "resolution=10",
            "--set",
            "t_end=0.5",
            "--set",
            "checkpoint_every=0.2",
            "-q",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let ck = a.join("checkpoint.bin");
    let bytes = std::fs::read(&ck).unwrap();
    for (what, data) in [
        ("truncated", bytes[..bytes.len() / 2].to_vec()),
        ("corrupt", {
            let mut b = bytes.clone();
            let k = b.len() / 3;
            b[k] ^= 1;
            b
        }),
    ] {
        std::fs::write(&ck, &data).unwrap();
        let out = Command::new(BIN)
            .args(["resume", a.to_str().unwrap(), "-q"])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{what} checkpoint was loaded");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains("refusing checkpoint") && !e.contains("panicked"),
            "{what}: {e}"
        );
    }
}

/// Run `--set resolution=30 --set t_end=6` into `a`, send `signal` once a few energy rows are
/// written, and return the exit code.
fn run_and_signal(a: &std::path::Path, signal: &str) -> i32 {
    let child = Command::new(BIN)
        .args([
            "run",
            "--out",
            a.to_str().unwrap(),
            "--set",
            "resolution=30",
            "--set",
            "t_end=6",
            // a row every step: the interrupt lands on a step with rows (the case that
            // once wrote a row twice)
            "--set",
            "energy_every=1",
            "-q",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // wait until the run is stepping (energy rows appear), then send the signal
    common::wait_for_rows(a, 3);
    let st = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!e.contains("panicked"), "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "interrupted", "{signal}: {e}");
    assert!(s["message"].as_str().unwrap().contains("deltasph resume"));
    assert!(a.join("checkpoint.bin").exists());
    out.status.code().expect("exited, not killed")
}

#[test]
fn ctrl_c_checkpoints_and_the_resumed_run_equals_the_uninterrupted_one() {
    // the interrupt may land on any step (not one where the list was
    // fresh); the resumed run rebuilds the same neighbour list and continues bit for bit
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let st = Command::new(BIN)
        .args([
            "run",
            "--out",
            b.to_str().unwrap(),
            "--set",
            "resolution=30",
            "--set",
            "t_end=6",
            // a row every step: the interrupt lands on a step with rows (the case that
            // once wrote a row twice)
            "--set",
            "energy_every=1",
            "-q",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(run_and_signal(&a, "INT"), 130, "SIGINT exits 130");
    let out = Command::new(BIN)
        .args(["resume", a.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    assert!((s["t"].as_f64().unwrap() - 6.0).abs() < 1e-12);
    for f in ["energy.csv", "probes.csv"] {
        let (x, y) = (
            std::fs::read_to_string(a.join(f)).unwrap(),
            std::fs::read_to_string(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f}: the interrupted and resumed run differs from the uninterrupted one"
        );
    }
}

#[test]
fn sigterm_and_sighup_are_handled_like_ctrl_c() {
    // what batch schedulers send: checkpoint, "interrupted", exit 128 + signal
    let dir = tempfile::tempdir().unwrap();
    for (sig, code) in [("TERM", 143), ("HUP", 129)] {
        let a = dir.path().join(sig);
        assert_eq!(run_and_signal(&a, sig), code, "SIG{sig}");
        let out = Command::new(BIN)
            .args(["resume", a.to_str().unwrap(), "-q"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_finished_run_is_extended_by_resume_and_not_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let d = a.to_str().unwrap();
    let st = Command::new(BIN)
        .args([
            "run",
            "--out",
            d,
            "--set",
            "resolution=10",
            "--set",
            "periods=1",
            "-q",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let o = Command::new(BIN)
        .args(["resume", d, "-q"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("is complete") && e.contains("--set t_end"),
        "{e}"
    );
    let o = Command::new(BIN)
        .args(["resume", d, "--set", "resolution=20", "-q"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("only t_end, periods and threads"));
    let o = Command::new(BIN)
        .args(["resume", d, "--set", "periods=2", "--threads", "1", "-q"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    let period = s["period"].as_f64().unwrap();
    assert!((s["t"].as_f64().unwrap() - 2.0 * period).abs() < 1e-9);
    // one energy row per state: times strictly increase across the old end
    let text = std::fs::read_to_string(a.join("energy.csv")).unwrap();
    let t: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    assert!(t.iter().any(|&x| x > 1.5 * period));
}
