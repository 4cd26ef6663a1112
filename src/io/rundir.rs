//! Run directories: what deltasph writes there, refusing a directory that holds anything else,
//! clearing a previous run's files only when asked (`--force`), and one run at a time (an
//! advisory lock).

use anyhow::{Context, bail};
use std::fs::File;
use std::path::Path;

/// The lock file of a run directory.
pub const LOCK: &str = ".deltasph.lock";

/// Is `name` (an entry of a run directory) something deltasph writes?
pub fn is_ours(name: &str) -> bool {
    const FILES: &[&str] = &[
        "energy.csv",
        "probes.csv",
        "summary.json",
        "summary.tmp",
        "checkpoint.bin",
        "checkpoint.tmp",
        "particles.pvd",
        "particles.tmp",
        "particles_initial.csv",
        "particles_final.csv",
        "particles_diverged.vtu",
        "snapshots.csv",
        "run.log",
        "config.toml",
        LOCK,
    ];
    const DIRS: &[&str] = &["particles", "figures"];
    FILES.contains(&name)
        || DIRS.contains(&name)
        || (name.starts_with("particles_snap") && name.ends_with(".csv"))
}

/// Make `dir` ready for a new run: create it, or accept it empty; a previous run's directory is
/// refused unless `force`, which removes what deltasph wrote there; a directory that holds
/// anything else (a home directory, `/`, a source tree) is always refused.
pub fn prepare_new(dir: &Path, force: bool) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out {}: exists and is not a directory", dir.display());
    }
    if !dir.exists() {
        return std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create output directory {}", dir.display()));
    }
    let mut ours = Vec::new();
    let mut foreign = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let e = e.with_context(|| format!("cannot read {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if is_ours(&name) {
            ours.push(e.path());
        } else {
            foreign.push(name);
        }
    }
    if !foreign.is_empty() {
        foreign.sort();
        let shown: Vec<&str> = foreign.iter().take(3).map(|s| s.as_str()).collect();
        bail!(
            "--out {}: the directory holds files deltasph did not write ({}{}): choose a new or \
             empty directory (it is never cleared, not even with --force)",
            dir.display(),
            shown.join(", "),
            if foreign.len() > 3 { ", …" } else { "" }
        );
    }
    let has_run = ours
        .iter()
        .any(|p| p.file_name().is_some_and(|n| n != LOCK));
    if has_run && !force {
        bail!(
            "--out {}: holds a previous run (continue it with `deltasph resume {}`, or pass \
             --force to replace it)",
            dir.display(),
            dir.display()
        );
    }
    // (the lock is taken before anything is removed: a running run is never cleared)
    let _lock = lock(dir)?;
    for p in ours {
        if p.file_name().is_some_and(|n| n == LOCK) {
            continue;
        }
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.with_context(|| format!("cannot remove {}", p.display()))?;
    }
    Ok(())
}

/// Take the run directory's advisory lock (released when the file is dropped); refuse if
/// another deltasph process holds it.
pub fn lock(dir: &Path) -> anyhow::Result<File> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let path = dir.join(LOCK);
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => bail!(
            "{}: another deltasph run is writing this directory (its lock {} is held)",
            dir.display(),
            path.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", path.display()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_foreign_and_previous_runs() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        prepare_new(&run, false).unwrap();
        std::fs::write(run.join("energy.csv"), "t\n").unwrap();
        std::fs::create_dir(run.join("particles")).unwrap();
        let e = prepare_new(&run, false).unwrap_err().to_string();
        assert!(e.contains("previous run") && e.contains("--force"), "{e}");
        prepare_new(&run, true).unwrap();
        assert!(!run.join("energy.csv").exists() && !run.join("particles").exists());
        std::fs::write(run.join("notes.txt"), "mine").unwrap();
        let e = prepare_new(&run, true).unwrap_err().to_string();
        assert!(
            e.contains("notes.txt") && e.contains("did not write"),
            "{e}"
        );
        assert!(run.join("notes.txt").exists());
        let e = prepare_new(Path::new("/"), true).unwrap_err().to_string();
        assert!(e.contains("did not write"), "{e}");
    }

    #[test]
    fn one_run_at_a_time() {
        let d = tempfile::tempdir().unwrap();
        let held = lock(d.path()).unwrap();
        let e = lock(d.path()).unwrap_err().to_string();
        assert!(e.contains("another deltasph run"), "{e}");
        drop(held);
        lock(d.path()).unwrap();
    }
}
