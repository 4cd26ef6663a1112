//! No wrong result called success, no absurd request run: `resume` exits as `run` does for a
//! suspect result, a resumed run cannot end before its checkpoint, every command checks its
//! thread count the same way, and a truncated table is an error naming the file and line.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

fn deltasph(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn summary(a: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn resume_exits_3_for_a_suspect_result_as_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let d = a.to_str().unwrap();
    // (cfl = 10: the budget does not close, reliability.rs)
    let base = ["--set", "resolution=10", "--set", "cfl=10", "-q"];
    let mut args = vec!["run", "--out", d, "--set", "periods=1"];
    args.extend(base);
    let o = deltasph(&args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let o = deltasph(&["resume", d, "--set", "periods=1.5", "-q"]);
    let e = stderr(&o);
    assert_eq!(summary(&a)["status"], "suspect", "{e}");
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(e.contains("suspect"), "{e}");
    // a suspect run is a finished one: not recomputed without a longer duration
    let o = deltasph(&["resume", d, "-q"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("is complete"), "{e}");
}

#[test]
fn resume_refuses_a_t_end_before_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let d = a.to_str().unwrap();
    let o = deltasph(&[
        "run",
        "--out",
        d,
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.6",
        "--set",
        "checkpoint_every=0.2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // an interrupted run (its checkpoint at t = 0.6 relabelled as interrupted, as a signal
    // leaves it): a t_end before 0.6 cannot be reached
    let mut s = summary(&a);
    s["status"] = "interrupted".into();
    std::fs::write(a.join("summary.json"), s.to_string()).unwrap();
    let before = std::fs::read(a.join("energy.csv")).unwrap();
    for set in ["t_end=0.3", "periods=0.01"] {
        let o = deltasph(&["resume", d, "--set", set, "-q"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{set}: {e}");
        assert!(
            e.contains(&format!("--set {set}")) && e.contains("cannot go back"),
            "{set}: {e}"
        );
    }
    assert_eq!(std::fs::read(a.join("energy.csv")).unwrap(), before);
    assert_eq!(summary(&a)["status"], "interrupted");
    // up to the checkpoint's time or beyond is fine
    let o = deltasph(&["resume", d, "--set", "t_end=0.7", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&a)["status"], "completed");
}

#[test]
fn every_command_checks_its_thread_count_the_same_way() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let d = a.to_str().unwrap();
    let o = deltasph(&[
        "run",
        "--out",
        d,
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.1",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let message = format!("more than 4× this machine's {cores} cores");
    let too_many = (4 * cores + 1).to_string();
    let v = dir.path().join("v");
    let r = dir.path().join("r");
    let commands: Vec<Vec<&str>> = vec![
        vec!["run", "--out", d, "--force", "--threads", "100000"],
        vec!["run", "--out", d, "--force", "--threads", &too_many],
        vec!["bench", "--threads", "100000", "--steps", "1"],
        vec!["validate", "--quick", "--threads", "100000"],
        vec!["validate", "--quick", "--threads", &too_many],
        vec![
            "reproduce",
            "drop",
            "--quick",
            "--dry-run",
            "--threads",
            "100000",
        ],
        vec!["resume", d, "--threads", "100000"],
        vec!["resume", d, "--threads", &too_many],
        vec!["resume", d, "--set", "threads=100000", "--set", "t_end=0.2"],
    ];
    for mut c in commands {
        let out_dir = if c[0] == "validate" { &v } else { &r };
        if c[0] == "validate" || c[0] == "reproduce" {
            c.extend(["--out", out_dir.to_str().unwrap()]);
        }
        let o = deltasph(&c);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{c:?}: {e}");
        assert!(
            e.contains(&message) && e.contains(&format!("1 to {}", 4 * cores)),
            "{c:?}: {e}"
        );
    }
    assert!(!v.exists() && !r.exists(), "a refused command wrote");
    // the run directory is as the run left it
    assert_eq!(summary(&a)["status"], "completed");
}

#[test]
fn a_truncated_energy_table_is_an_error_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let d = a.to_str().unwrap();
    let o = deltasph(&[
        "run",
        "--out",
        d,
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.3",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let energy = std::fs::read_to_string(a.join("energy.csv")).unwrap();
    // cut in the middle of the third line, after a whole number (the row reads as fewer
    // values) and inside a number
    let third = energy.match_indices('\n').nth(1).unwrap().0 + 1;
    let comma = third + energy[third..].match_indices(',').nth(4).unwrap().0;
    for cut in [comma, comma + 4] {
        std::fs::write(a.join("energy.csv"), &energy[..cut]).unwrap();
        let o = deltasph(&["plot", d]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains("energy.csv") && e.contains("line 3") && e.contains("truncated"),
            "{e}"
        );
        let o = deltasph(&["resume", d, "--set", "t_end=0.5", "-q"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("energy.csv"), "{e}");
    }
}
