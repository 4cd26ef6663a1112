//! A run survives how runs are stopped and how terminals go away: a signal delivered twice
//! (GNU `timeout` signals the child and then its group; Ctrl-C pressed twice) still writes the
//! checkpoint and the summary; a dead terminal (SIGHUP and a closed pipe, a full disk behind
//! stderr) does not crash the run; a closed stdout (`| head`) ends a listing quietly.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};

use crate::common;

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

/// A long drop run into `a` (a row every step), in a process group of its own (as a job of a
/// shell or a batch script is), with stderr as `stderr`.
fn long_run(a: &Path, quiet: bool, stderr: Stdio) -> Child {
    let mut args = vec![
        "run",
        "--out",
        a.to_str().unwrap(),
        "--set",
        "resolution=30",
        "--set",
        "t_end=200",
        "--set",
        "energy_every=1",
    ];
    if quiet {
        args.push("-q");
    }
    Command::new(BIN)
        .args(&args)
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

fn kill(args: &[&str]) {
    let st = Command::new("kill").args(args).status().unwrap();
    assert!(st.success(), "kill {args:?}");
}

fn summary(a: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(a.join("summary.json"))
        .unwrap_or_else(|e| panic!("no summary.json in {}: {e}", a.display()));
    serde_json::from_str(&text).unwrap()
}

/// `resume` of `a` to t_end = `t_end` completes.
fn resume_completes(a: &Path, t_end: f64) {
    let o = Command::new(BIN)
        .args(["resume", a.to_str().unwrap(), "-q", "--set"])
        .arg(format!("t_end={t_end}"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(a)["status"], "completed");
}

#[test]
fn a_signal_delivered_twice_still_writes_the_checkpoint_and_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    // `timeout`'s way (the child, then its group), and the same signal twice
    for (k, second) in [["-TERM", "--"], ["-TERM", ""]].iter().enumerate() {
        let a = dir.path().join(format!("a{k}"));
        let child = long_run(&a, true, Stdio::piped());
        common::wait_for_rows(&a, 3);
        let pid = child.id().to_string();
        kill(&["-TERM", &pid]);
        if second[1] == "--" {
            kill(&[second[0], "--", &format!("-{pid}")]);
        } else {
            kill(&[second[0], &pid]);
        }
        let out = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(143), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        assert!(a.join("checkpoint.bin").exists(), "no checkpoint: {e}");
        let s = summary(&a);
        assert_eq!(s["status"], "interrupted", "{e}");
        let t = s["t"].as_f64().unwrap();
        resume_completes(&a, t + 0.05);
    }
}

#[test]
fn a_third_signal_exits_at_once_with_the_first_signals_code() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let child = long_run(&a, true, Stdio::piped());
    common::wait_for_rows(&a, 3);
    let pid = child.id().to_string();
    // three different signals (the same one twice may arrive as one)
    kill(&["-TERM", &pid]);
    kill(&["-INT", &pid]);
    kill(&["-HUP", &pid]);
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    // (signals that arrive together are taken in the order of their numbers: the first one
    // taken sets the code)
    let code = out.status.code();
    assert!(matches!(code, Some(129 | 130 | 143)), "{code:?}: {e}");
    assert!(!e.contains("panicked"), "{e}");
    // whatever checkpoint is there is whole: it resumes
    if a.join("checkpoint.bin").exists() {
        let o = Command::new(BIN)
            .args(["resume", a.to_str().unwrap(), "-q", "--set", "t_end=0.5"])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success() || e.contains("cannot go back"), "{e}");
    }
}

#[test]
fn sighup_with_a_dead_terminal_checkpoints_and_logs() {
    // `deltasph run … 2>&1 | tee log` and the SSH session drops: the pipe is gone (its reader
    // closed) and SIGHUP arrives; the run's lines go to run.log
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let mut child = long_run(&a, false, Stdio::piped());
    drop(child.stderr.take());
    common::wait_for_rows(&a, 3);
    kill(&["-HUP", &child.id().to_string()]);
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(129));
    assert_eq!(summary(&a)["status"], "interrupted");
    assert!(a.join("checkpoint.bin").exists());
    let log = std::fs::read_to_string(a.join("run.log")).unwrap();
    assert!(
        log.contains("SIGHUP: step finished") && log.contains("interrupted:"),
        "{log}"
    );
    let t = summary(&a)["t"].as_f64().unwrap();
    resume_completes(&a, t + 0.05);
}

#[test]
fn a_full_disk_behind_stderr_does_not_stop_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let st = Command::new(BIN)
        .args([
            "run",
            "--out",
            a.to_str().unwrap(),
            "--set",
            "resolution=10",
            "--set",
            "t_end=0.3",
        ])
        .stdout(Stdio::null())
        .stderr(full)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    assert_eq!(summary(&a)["status"], "completed");
    let log = std::fs::read_to_string(a.join("run.log")).unwrap();
    assert!(
        log.contains("running oscillating_drop") && log.contains("completed:"),
        "{log}"
    );
    // an error message that cannot be shown does not panic either: the exit code says it
    let o = Command::new(BIN)
        .args(["run", "--set", "resolution=-1"])
        .stderr(
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        )
        .status()
        .unwrap();
    assert_eq!(o.code(), Some(1));
}

#[test]
fn a_closed_stdout_ends_a_listing_quietly() {
    for args in [
        &["cases", "--keys"][..],
        &["cases"],
        &["run", "--print-config"],
        &["run", "--dry-run", "--set", "resolution=10"],
    ] {
        let mut child = Command::new(BIN)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // the reader goes away before the first line (`| head -0`; `| head -1` once it has
        // its line)
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {e}");
        assert!(e.is_empty(), "{args:?}: {e}");
    }
    // a full disk is an error that says so (not a panic)
    let o = Command::new(BIN)
        .args(["cases"])
        .stdout(
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        )
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("cannot write to standard output"), "{e}");
}
