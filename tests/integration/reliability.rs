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

/// Run a built-in `case` with `set` into `out` (quiet); its output and summary.json.
fn run_case(case: &str, out: &std::path::Path, set: &[&str]) -> (Output, serde_json::Value) {
    let mut a = vec!["run", case, "-q", "--out"];
    let o = out.to_str().unwrap();
    a.push(o);
    for s in set {
        a.extend(["--set", s]);
    }
    let o = Command::new(BIN).args(&a).output().unwrap();
    let s = std::fs::read_to_string(out.join("summary.json")).unwrap_or_default();
    (
        o,
        serde_json::from_str(&s).unwrap_or(serde_json::Value::Null),
    )
}

#[test]
fn a_leaking_wall_makes_the_run_suspect() {
    // a small no-slip 3D dam break: 64 fluid particles, each put back from behind a wall ~7
    // times (448), reported "completed" before
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("leak");
    let (o, s) = run_case(
        "dam_break_3d",
        &out,
        &["resolution=4", "slip=no", "threads=1"],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert_eq!(s["status"], "suspect", "{s}");
    let per = s["wall_reflections"].as_f64().unwrap() / s["particles"].as_f64().unwrap();
    assert!(per > deltasph::run::SUSPECT_PUT_BACK, "{per}");
    assert!(e.contains("warning") && e.contains("put back"), "{e}");
    let log = std::fs::read_to_string(out.join("run.log")).unwrap();
    assert!(log.contains("warning") && log.contains("put back"), "{log}");
    // a dam break whose walls hold stays completed
    let out = dir.path().join("sound");
    let (o, s) = run_case("dam_break", &out, &["resolution=10", "threads=1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(s["status"], "completed");
}

#[test]
fn a_result_far_from_its_analytic_reference_is_suspect() {
    // h/Δx = 1 (allowed) puts the drop's a(t) ~0.3 R off the exact ellipse in 3 periods
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("h1");
    let (o, s) = run_case(
        "oscillating_drop",
        &out,
        &["resolution=20", "periods=3", "h_over_dx=1"],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert_eq!(s["status"], "suspect", "{s}");
    assert!(s["a_error_max"].as_f64().unwrap() > deltasph::run::SUSPECT_A_ERROR);
    assert!(
        e.contains("analytic reference") && e.contains("h_over_dx"),
        "{e}"
    );
    // h/Δx = 2 on the same drop is not
    let out = dir.path().join("h2");
    let (o, s) = run_case("oscillating_drop", &out, &["resolution=20", "periods=3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(s["a_error_max"].as_f64().unwrap() < deltasph::run::SUSPECT_A_ERROR);
    // the allowed range says what it costs
    let o = Command::new(BIN)
        .args(["cases", "--keys", "oscillating_drop"])
        .output()
        .unwrap();
    let keys = String::from_utf8_lossy(&o.stdout);
    let line = keys.lines().find(|l| l.contains("h_over_dx")).unwrap();
    assert!(line.contains("[1, 4]") && line.contains("a(t)"), "{line}");
}

#[test]
fn input_errors_name_the_key_not_a_divergence() {
    // the sound speed too small for the case's pressures: refused before anything is
    // written, naming the key to change (not "run diverged at step 0", not 200 digits)
    let dir = tempfile::tempdir().unwrap();
    // a tank file whose c0 = 20 cannot hold gravity 1e6 (its hydrostatic density overflows)
    let tank = std::fs::read_to_string("cases/tank.toml")
        .unwrap()
        .replace("gravity = [0.0, -1.0]", "gravity = [0.0, -1e6]");
    let tank_file = dir.path().join("tank.toml");
    std::fs::write(&tank_file, tank).unwrap();
    let tank_file = tank_file.to_str().unwrap();
    for (case, set, key) in [
        ("oscillating_drop", "c0_factor=0.5", "`c0_factor`"),
        ("oscillating_drop", "A0=1e-150", "`c0_factor`"),
        (tank_file, "t_end=1", "`gravity`"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let o = Command::new(BIN)
            .args(["run", case, "-q", "--set", set, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{set}: {e}");
        assert!(
            e.contains(key) && e.contains("initial state") && !e.contains("diverged"),
            "{set}: {e}"
        );
        assert!(
            !e.split(|c: char| !c.is_ascii_digit()).any(|d| d.len() > 20),
            "{set}: a number of more than 20 digits: {e}"
        );
        assert!(!out.exists(), "{set}: something was written");
    }
}

#[test]
fn validate_gives_a_verdict_and_fails_on_a_wrong_result() {
    let dir = tempfile::tempdir().unwrap();
    let validate = || {
        Command::new(BIN)
            .args([
                "validate",
                "--quick",
                "--case",
                "hydrostatic_tank",
                "--threads",
                "1",
            ])
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap()
    };
    let o = validate();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    let md = std::fs::read_to_string(dir.path().join("validation_summary.md")).unwrap();
    assert!(
        md.contains("| tolerance | verdict |") && md.contains("| pass |"),
        "{md}"
    );
    assert!(!md.contains("FAIL"), "{md}");
    // the floor probe 10% off the exact hydrostatic pressure (the run is reused: "done
    // already"): its check fails, the command exits with 1 and names it
    let probes = dir.path().join("runs/hydrostatic_tank/probes.csv");
    let text = std::fs::read_to_string(&probes).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let last = lines.pop().unwrap();
    let mut cols: Vec<String> = last.split(',').map(String::from).collect();
    cols[1] = format!("{:e}", 1.1 * cols[1].parse::<f64>().unwrap());
    lines.push(cols.join(","));
    std::fs::write(&probes, lines.join("\n") + "\n").unwrap();
    let o = validate();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("FAIL hydrostatic_tank") && e.contains("floor probe"),
        "{e}"
    );
    let md = std::fs::read_to_string(dir.path().join("validation_summary.md")).unwrap();
    assert!(md.contains("| FAIL |"), "{md}");
}

/// Whether `path` is a whole PNG file: its signature and, last, its IEND chunk.
fn whole_png(path: &std::path::Path) -> bool {
    let b = std::fs::read(path).unwrap_or_default();
    b.starts_with(b"\x89PNG\r\n\x1a\n") && b.ends_with(b"IEND\xae\x42\x60\x82")
}

#[test]
fn a_figure_that_cannot_be_written_is_an_error_never_a_truncated_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (o, _) = run_case("oscillating_drop", &out, &["resolution=10", "periods=0.5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let figs = out.join("figures");
    assert!(whole_png(&figs.join("semi_axis.png")));
    // a full disk for the next figure: writing energy.png, or its temporary file, fails with
    // ENOSPC (/dev/full)
    for name in ["energy.png", "energy.tmp"] {
        let p = figs.join(name);
        let _ = std::fs::remove_file(&p);
        std::os::unix::fs::symlink("/dev/full", &p).unwrap();
    }
    let o = Command::new(BIN)
        .args(["resume", "-q", "--set", "periods=1"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("figures could not be written") && e.contains("energy.png"),
        "{e}"
    );
    // the run itself is whole, and every figure on disk is a whole PNG (or none)
    let s = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(s.contains("\"completed\""), "{s}");
    for f in std::fs::read_dir(&figs).unwrap() {
        let p = f.unwrap().path();
        if p.symlink_metadata().unwrap().file_type().is_file() {
            assert!(whole_png(&p), "{} is not a whole PNG", p.display());
        }
    }
    // `deltasph plot` once the disk has room again redraws them
    for name in ["energy.png", "energy.tmp"] {
        let _ = std::fs::remove_file(figs.join(name));
    }
    let o = Command::new(BIN).arg("plot").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(whole_png(&figs.join("energy.png")));
}

fn o_dir(p: &std::path::Path) -> String {
    p.display().to_string()
}

#[test]
fn a_second_start_into_a_directory_being_written_is_told_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut first = Command::new(BIN)
        .args([
            "run",
            "-q",
            "--set",
            "resolution=20",
            "--set",
            "periods=2",
            "--out",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    crate::common::wait_for_rows(&out, 3);
    for force in [false, true] {
        let mut a = vec!["run", "-q", "--set", "resolution=10", "--out"];
        let o = out.to_str().unwrap();
        a.push(o);
        if force {
            a.push("--force");
        }
        let o = Command::new(BIN).args(&a).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{e}");
        // (the message without the directory's own path, which may hold anything)
        let said = e.replace(o_dir(&out).as_str(), "DIR");
        assert!(
            said.contains("another deltasph run is writing this directory")
                && !said.contains("resume")
                && !said.contains(".tmp"),
            "force {force}: {e}"
        );
    }
    let _ = first.kill();
    let _ = first.wait();
}

#[test]
fn memory_limits_other_than_free_ram_are_respected() {
    // ~3.1e6 particles (~1.9 GB) under `ulimit -v` of 1 GB: refused before allocating, naming
    // the limit (was: the allocator's abort)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1000000 && exec {BIN} run -q --set resolution=1000 --set periods=0.01 \
             --out {}",
            out.display()
        ))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("ulimit -v") && e.contains("lower `resolution`") && !e.contains("allocation"),
        "{e}"
    );
    assert!(!out.exists());
    // a run whose data fits but not the address space its threads map: refused as well (was:
    // an abort in the allocator, measured below ~300 MiB for this run)
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 300000 && exec {BIN} run dam_break -q --threads 2 --set resolution=200 \
             --set t_end=0.002 --out {}",
            out.display()
        ))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("ulimit -v") && !e.contains("allocation"), "{e}");
    assert!(!out.exists());
}

#[test]
fn a_fifo_or_a_broken_link_as_the_case_file_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("case.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let dangling = dir.path().join("gone.toml");
    std::os::unix::fs::symlink(dir.path().join("nowhere.toml"), &dangling).unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::os::unix::fs::symlink(&b, &a).unwrap();
    std::os::unix::fs::symlink(&a, &b).unwrap();
    for (case, needle) in [
        (&fifo, "FIFO"),
        (&dangling, "dangling"),
        (&a, "loop of symbolic links"),
    ] {
        let mut child = Command::new(BIN)
            .arg("run")
            .arg(case)
            .arg("--out")
            .arg(dir.path().join("out"))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if t0.elapsed() > std::time::Duration::from_secs(20) {
                let _ = child.kill();
                panic!("{}: still waiting after 20 s", case.display());
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains(needle) && e.contains(case.to_str().unwrap()),
            "{needle}: {e}"
        );
    }
    // --out a dangling link: said so (was: "File exists")
    let out = dir.path().join("out_link");
    std::os::unix::fs::symlink(dir.path().join("missing_dir"), &out).unwrap();
    let o = Command::new(BIN)
        .args([
            "run",
            "-q",
            "--set",
            "resolution=10",
            "--set",
            "periods=0.1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("dangling") && !e.contains("File exists"), "{e}");
}

#[test]
fn tank_file_errors_keep_their_line_and_the_tank_is_listed() {
    let dir = tempfile::tempdir().unwrap();
    // the examples' `[[fluid]]` headers carry a comment; a side that is not whole spacings and
    // a vector of the wrong length (3D) are reported at the block's line
    let text = std::fs::read_to_string("cases/tank_3d.toml").unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("[[fluid]]"))
        .unwrap()
        + 1;
    for (from, to) in [
        ("x = [0.0, 2.0]", "x = [0.0, 2.01]"),
        ("z = [0.0, 0.5]", "z = [0.0, 0.5, 1.0]"),
    ] {
        let p = dir.path().join("t.toml");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = stderr_of(&["run", p.to_str().unwrap(), "--dry-run"]);
        assert!(
            e.contains(&format!("t.toml:{line}:")) && e.contains("fluid"),
            "{to}: {e}"
        );
    }
    // --print-config does not call a key it sets unset
    let o = Command::new(BIN)
        .args(["run", "cases/tank.toml", "--print-config"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("cfl = 0.5") && !s.contains("# cfl = "), "{s}");
    // `deltasph cases` lists the tank of a case file, `cases --keys tank` describes it
    let o = Command::new(BIN).arg("cases").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.lines().any(|l| l.starts_with("tank ")), "{s}");
    let o = Command::new(BIN)
        .args(["cases", "--keys", "tank"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    let first = s.lines().next().unwrap();
    assert!(first.len() > "tank: ".len() + 10, "{first}");
    let gravity = s
        .lines()
        .find(|l| l.trim_start().starts_with("gravity"))
        .unwrap();
    assert!(
        gravity.contains("[0.0, -1.0]") && !gravity.contains(" [] "),
        "{gravity}"
    );
}

#[test]
fn a_tank_too_large_for_memory_names_dx() {
    use deltasph::io::config::ListMode::Fast;
    // (the library's check for a built-in case still names `resolution`)
    let e = deltasph::run::check_memory("x", (2, Fast), 5e7, 16e9)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`resolution`"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.toml");
    let text = std::fs::read_to_string("cases/tank.toml")
        .unwrap()
        .replace("dx = 0.05", "dx = 0.00005");
    std::fs::write(&p, text).unwrap();
    let e = stderr_of(&["run", p.to_str().unwrap(), "--dry-run"]);
    assert!(
        e.contains("raise `dx`") && !e.contains("`resolution`"),
        "{e}"
    );
}

#[test]
fn listings_stop_quietly_when_their_reader_goes_away_and_bench_needs_steps() {
    // `deltasph reproduce drop --dry-run | head -1`: the reader closes the pipe after one line
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(BIN)
        .args(["reproduce", "drop", "--dry-run", "--out"])
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !e.contains("panicked"), "{e}");
    let e = stderr_of(&["bench", "--steps", "0"]);
    assert!(e.contains("--steps 0") && e.contains("≥ 1"), "{e}");
}

#[test]
fn a_scheme_parameter_the_scheme_ignores_is_refused() {
    refused(
        &["alpha=0.05"],
        "`alpha` = 0.05 has no effect with scheme = \"delta\"",
    );
    refused(
        &["scheme=standard", "delta=0.2"],
        "`delta` = 0.2 has no effect with scheme = \"standard\"",
    );
    refused(&["scheme=alpha", "delta=0.2"], "set scheme = \"delta\"");
    // at their defaults (as a run's config.toml lists them), or used, they are accepted
    let dir = tempfile::tempdir().unwrap();
    for set in [
        &["scheme=standard", "delta=0.1", "alpha=0.01"][..],
        &["scheme=alpha", "alpha=0.05"],
        &["delta=0.2"],
    ] {
        let o = run(&dir.path().join("run"), set, &["--dry-run"]);
        assert!(
            o.status.success(),
            "{set:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // in a case file, the error names the file's line
    let p = dir.path().join("t.toml");
    let text = std::fs::read_to_string("cases/tank.toml").unwrap();
    std::fs::write(&p, text.replacen("cfl = 0.5", "cfl = 0.5\nalpha = 0.1", 1)).unwrap();
    let line = 1
        + text
            .lines()
            .position(|l| l.starts_with("cfl = 0.5"))
            .unwrap()
        + 1;
    let e = stderr_of(&["run", p.to_str().unwrap(), "--dry-run"]);
    assert!(
        e.contains(&format!("t.toml:{line}:")) && e.contains("`alpha` = 0.1 has no effect"),
        "{e}"
    );
}

#[test]
fn directories_named_on_the_command_line_that_are_broken_links_are_said_so() {
    let dir = tempfile::tempdir().unwrap();
    let dangling = dir.path().join("dangling");
    std::os::unix::fs::symlink(dir.path().join("missing_dir"), &dangling).unwrap();
    let looped = dir.path().join("loop");
    std::os::unix::fs::symlink(&looped, &looped).unwrap();
    let file = dir.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let (d, l, f) = (
        dangling.to_str().unwrap(),
        looped.to_str().unwrap(),
        file.to_str().unwrap(),
    );
    for (args, needle) in [
        (vec!["resume", d], "dangling link"),
        (vec!["resume", l], "loop of symbolic links"),
        (vec!["plot", d], "dangling link"),
        (
            vec!["validate", "--quick", "--out", l],
            "loop of symbolic links",
        ),
        (
            vec!["validate", "--quick", "--out", f],
            "exists and is not a directory",
        ),
        (
            vec!["reproduce", "drop", "--quick", "--out", d],
            "dangling link",
        ),
    ] {
        let e = stderr_of(&args);
        assert!(
            e.contains(needle) && !e.contains("os error"),
            "{args:?}: {e}"
        );
    }
}

#[test]
fn an_edited_config_toml_is_not_ignored_by_resume() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&out, &["resolution=10", "periods=0.2"], &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg = out.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let resume = |set: &[&str]| {
        let mut a = vec!["resume", out.to_str().unwrap(), "-q"];
        for s in set {
            a.extend(["--set", s]);
        }
        Command::new(BIN).args(&a).output().unwrap()
    };
    // a key a resume cannot change: refused, naming it, with the way to run the edited file
    std::fs::write(&cfg, text.replace("delta = 0.1", "delta = 0.2")).unwrap();
    let o = resume(&["periods=0.3"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("`delta` = 0.2 there, 0.1 in the checkpoint") && e.contains("deltasph run "),
        "{e}"
    );
    // the duration: refused without --set (which it names), continued with it
    let edited = text.replace("periods = 0.2", "periods = 0.3");
    assert_ne!(edited, text);
    std::fs::write(&cfg, &edited).unwrap();
    let e = String::from_utf8_lossy(&resume(&[]).stderr).into_owned();
    assert!(e.contains("--set periods=0.3"), "{e}");
    let o = resume(&["periods=0.3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // config.toml is again the run's configuration: it ends at 0.4 after this resume
    let o = resume(&["periods=0.4"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let now = std::fs::read_to_string(&cfg).unwrap();
    assert!(
        now.contains("periods = 0.4") && now.contains("delta = 0.1"),
        "{now}"
    );
    // an unreadable one is named
    std::fs::write(&cfg, "periods = [").unwrap();
    let e = String::from_utf8_lossy(&resume(&["periods=0.5"]).stderr).into_owned();
    assert!(
        e.contains("config.toml is not the run's configuration"),
        "{e}"
    );
}
