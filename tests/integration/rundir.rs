//! Run directories: a previous run is never mixed with a new one, a
//! directory holding other things is refused, one run at a time, a resume checks that the CSVs
//! are the checkpoint's, and a failed resume leaves the directory as it found it.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use crate::common;

const BIN: &str = env!("CARGO_BIN_EXE_deltasph");

fn deltasph(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn err(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn short_run(dir: &Path, extra: &[&str]) -> Output {
    let d = dir.to_str().unwrap();
    let mut a = vec![
        "run",
        "--out",
        d,
        "--set",
        "resolution=10",
        "--set",
        "t_end=0.5",
        "--set",
        "checkpoint_every=0.2",
        "-q",
    ];
    a.extend_from_slice(extra);
    deltasph(&a)
}

#[test]
fn a_previous_run_is_refused_unless_forced_and_force_clears_it() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    assert!(short_run(&a, &[]).status.success());
    let before = std::fs::read(a.join("energy.csv")).unwrap();
    // a new run into it is refused, and nothing is touched
    let o = short_run(&a, &["--set", "resolution=12"]);
    assert!(!o.status.success());
    let e = err(&o);
    assert!(e.contains("previous run") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(a.join("energy.csv")).unwrap(), before);
    // with --force the old files go, including the checkpoint the old resume would have used
    let o = deltasph(&[
        "run",
        "--out",
        a.to_str().unwrap(),
        "--set",
        "resolution=12",
        "--set",
        "t_end=0.3",
        "-q",
        "--force",
    ]);
    assert!(o.status.success(), "{}", err(&o));
    // the checkpoint there is the new run's (its end at t = 0.3), not the old one (t_end 0.5):
    // a resume can no longer continue the old run onto the new files
    let o = deltasph(&["resume", a.to_str().unwrap(), "-q"]);
    assert!(!o.status.success());
    let e = err(&o);
    assert!(e.contains("is complete (t = 0.3"), "{e}");
}

#[test]
fn a_directory_holding_other_things_is_refused_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("thesis.tex"), "keep me").unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let o = short_run(dir.path(), extra);
        assert!(!o.status.success());
        let e = err(&o);
        assert!(
            e.contains("did not write") && e.contains("thesis.tex"),
            "{e}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(dir.path().join("thesis.tex")).unwrap(),
        "keep me"
    );
    let o = short_run(Path::new("/"), &["--force"]);
    assert!(!o.status.success());
    assert!(err(&o).contains("did not write"));
}

#[test]
fn two_runs_into_one_directory_at_once_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let mut child = Command::new(BIN)
        .args([
            "run",
            "--out",
            a.to_str().unwrap(),
            "--set",
            "resolution=30",
            "--set",
            "t_end=20",
            "-q",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    common::wait_for_rows(&a, 2);
    let o = short_run(&a, &["--force"]);
    let e = err(&o);
    let _ = child.kill();
    let _ = child.wait();
    assert!(!o.status.success());
    assert!(e.contains("another deltasph run"), "{e}");
}

#[test]
fn resume_refuses_csvs_that_are_not_the_checkpoints_and_a_failed_resume_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    assert!(short_run(&a, &[]).status.success());
    let summary = std::fs::read(a.join("summary.json")).unwrap();
    // energy.csv shorter than at the checkpoint
    let energy = std::fs::read(a.join("energy.csv")).unwrap();
    std::fs::write(a.join("energy.csv"), &energy[..energy.len() / 4]).unwrap();
    let probes = std::fs::read(a.join("probes.csv")).unwrap();
    // (an extension: a complete run is not resumed at all)
    let extend = ["resume", a.to_str().unwrap(), "--set", "t_end=0.7", "-q"];
    let o = deltasph(&extend);
    assert!(!o.status.success());
    assert!(err(&o).contains("shorter"), "{}", err(&o));
    assert_eq!(
        std::fs::read(a.join("summary.json")).unwrap(),
        summary,
        "summary changed"
    );
    assert_eq!(
        std::fs::read(a.join("probes.csv")).unwrap(),
        probes,
        "probes.csv was cut"
    );
    assert_eq!(
        std::fs::read(a.join("energy.csv")).unwrap(),
        &energy[..energy.len() / 4]
    );
    // the same length but other contents (another run's file): refused
    let mut other = energy.clone();
    let k = energy.len() / 3;
    other[k] = if other[k] == b'1' { b'2' } else { b'1' };
    std::fs::write(a.join("energy.csv"), &other).unwrap();
    let o = deltasph(&extend);
    assert!(!o.status.success());
    assert!(
        err(&o).contains("not the file this checkpoint"),
        "{}",
        err(&o)
    );
    // the intact files extend: the old rows are kept, new ones follow
    std::fs::write(a.join("energy.csv"), &energy).unwrap();
    let o = deltasph(&extend);
    assert!(o.status.success(), "{}", err(&o));
    let now = std::fs::read(a.join("energy.csv")).unwrap();
    let last_row = energy[..energy.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    assert_eq!(&now[..last_row], &energy[..last_row]);
    assert!(now.len() > energy.len());
}

#[test]
fn force_removes_exactly_what_the_manifest_lists_and_user_files_stay() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let snaps = ["--set", "snapshot_every=0.2"];
    assert!(short_run(&a, &snaps).status.success());
    let manifest = std::fs::read_to_string(a.join(".deltasph-manifest")).unwrap();
    for f in [
        "energy.csv",
        "probes.csv",
        "summary.json",
        "checkpoint.bin",
        "run.log",
        "config.toml",
        "particles.pvd",
        "particles/000000.vtu",
        "figures/energy.png",
    ] {
        assert!(
            manifest.lines().any(|l| l == f),
            "{f} not listed: {manifest}"
        );
    }
    // the user's files inside the run's own directories
    std::fs::write(a.join("figures/mine.png"), "my figure").unwrap();
    std::fs::write(a.join("particles/notes.txt"), "my notes").unwrap();
    // a run without snapshots replaces it: the old snapshots go, the user's files stay
    let o = short_run(&a, &["--force"]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(!a.join("particles/000000.vtu").exists() && !a.join("particles.pvd").exists());
    assert_eq!(
        std::fs::read_to_string(a.join("figures/mine.png")).unwrap(),
        "my figure"
    );
    assert_eq!(
        std::fs::read_to_string(a.join("particles/notes.txt")).unwrap(),
        "my notes"
    );
    let manifest = std::fs::read_to_string(a.join(".deltasph-manifest")).unwrap();
    assert!(!manifest.contains("particles/000000.vtu"), "{manifest}");
    assert!(!manifest.contains("mine.png"), "{manifest}");
    // and again: the user's files never count as a previous run's
    let o = short_run(&a, &["--force"]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(a.join("figures/mine.png").exists() && a.join("particles/notes.txt").exists());
}

#[test]
fn a_directory_of_user_files_without_a_manifest_is_not_a_previous_run() {
    let dir = tempfile::tempdir().unwrap();
    // only a user's figure
    let a = dir.path().join("a");
    std::fs::create_dir_all(a.join("figures")).unwrap();
    std::fs::write(a.join("figures/plot.png"), "mine").unwrap();
    // a user's own energy.csv
    let b = dir.path().join("b");
    std::fs::create_dir_all(&b).unwrap();
    std::fs::write(b.join("energy.csv"), "t,E\n0,1\n").unwrap();
    for (d, file, name) in [
        (&a, "figures/plot.png", "figures"),
        (&b, "energy.csv", "energy.csv"),
    ] {
        let before = std::fs::read(d.join(file)).unwrap();
        for extra in [&[][..], &["--force"][..]] {
            let o = short_run(d, extra);
            assert_eq!(o.status.code(), Some(1));
            let e = err(&o);
            assert!(
                e.contains("did not write")
                    && e.contains(name)
                    && e.contains(".deltasph-manifest")
                    && !e.contains("previous run"),
                "{e}"
            );
            assert_eq!(std::fs::read(d.join(file)).unwrap(), before, "{file}");
        }
        assert!(!d.join("summary.json").exists() && !d.join(".deltasph-manifest").exists());
    }
}
