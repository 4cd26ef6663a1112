//! Run directories: what deltasph writes there, refusing a directory that holds anything else,
//! clearing a previous run's files only when asked (`--force`), and one run at a time (an
//! advisory lock).

use anyhow::{Context, bail};
use std::collections::HashSet;
use std::fs::File;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// The lock file of a run directory.
pub const LOCK: &str = ".deltasph.lock";

/// The manifest of a run directory: every file (and, with a trailing `/`, every directory)
/// deltasph wrote there, one relative path a line, recorded before it is written. `run --force`
/// removes exactly what it lists; a directory without one is not a run directory.
pub const MANIFEST: &str = ".deltasph-manifest";

/// The first line of a manifest.
const MANIFEST_HEAD: &str =
    "# deltasph: what deltasph wrote in this run directory (`run --force` removes exactly this)\n";

/// The entries recorded by this process, per manifest (a run records each file once, also
/// when it rewrites it).
static RECORDED: std::sync::Mutex<Option<(PathBuf, HashSet<String>)>> = std::sync::Mutex::new(None);

/// Record `entries` (paths relative to the run directory `dir`; a directory with a trailing
/// `/`) in its manifest, before they are written. A directory without a manifest (not prepared
/// by `deltasph run`: a study's run, a library call, a run of an older deltasph) records
/// nothing: nothing there is ever removed.
pub fn record(dir: &Path, entries: &[&str]) -> std::io::Result<()> {
    let path = dir.join(MANIFEST);
    let mut cache = RECORDED.lock().unwrap_or_else(|e| e.into_inner());
    if cache.as_ref().is_none_or(|(p, _)| *p != path) {
        let listed = match std::fs::read_to_string(&path) {
            Ok(text) => text.lines().map(String::from).collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                *cache = None;
                return Ok(());
            }
            Err(e) => return Err(e),
        };
        *cache = Some((path.clone(), listed));
    }
    let Some((_, listed)) = cache.as_mut() else {
        return Ok(());
    };
    let mut new = String::new();
    for e in entries {
        if listed.insert(e.to_string()) {
            new.push_str(e);
            new.push('\n');
        }
    }
    if new.is_empty() {
        return Ok(());
    }
    let mut f = std::fs::OpenOptions::new().append(true).open(&path)?;
    f.write_all(new.as_bytes())
}

/// [`record`] the file `entry` of the run directory `dir` before deltasph writes it, refusing a
/// file already there that the manifest does not list: it is the user's (a picture saved under
/// one of our figures' names), and deltasph never overwrites a user's file. A directory without
/// a manifest records nothing and refuses nothing.
pub fn claim(dir: &Path, entry: &str) -> anyhow::Result<()> {
    let manifest = dir.join(MANIFEST);
    let path = dir.join(entry);
    if manifest.exists() && path.symlink_metadata().is_ok() {
        let text = std::fs::read_to_string(&manifest)
            .with_context(|| format!("cannot read {}", manifest.display()))?;
        if !text.lines().any(|l| l == entry) {
            bail!(
                "{} is not a file deltasph wrote (the run's manifest {MANIFEST} does not list \
                 it), so it is not overwritten: move it away, then draw the figures again with \
                 deltasph plot {}",
                path.display(),
                dir.display()
            );
        }
    }
    record(dir, &[entry]).with_context(|| format!("cannot record {entry} in {}", dir.display()))
}

/// Start the manifest of a new run in `dir`: nothing written yet but the directories `dirs`
/// (deltasph's, kept for the user's files in them).
fn start_manifest(dir: &Path, dirs: &[&String]) -> anyhow::Result<()> {
    let path = dir.join(MANIFEST);
    let mut text = MANIFEST_HEAD.to_string();
    for d in dirs {
        text.push_str(d);
        text.push('\n');
    }
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    let mut cache = RECORDED.lock().unwrap_or_else(|e| e.into_inner());
    *cache = None;
    Ok(())
}

/// The entries of `dir`'s manifest (None: it has none), each checked to be a path inside
/// `dir`.
fn read_manifest(dir: &Path) -> anyhow::Result<Option<Vec<String>>> {
    let path = dir.join(MANIFEST);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let mut entries = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.is_empty() {
            continue;
        }
        let inside = Path::new(line.trim_end_matches('/'))
            .components()
            .all(|c| matches!(c, Component::Normal(_)));
        if !inside {
            bail!(
                "{}: line {}: `{line}` is not a path inside the run directory (an edited \
                 manifest): nothing was removed",
                path.display(),
                n + 1
            );
        }
        if !entries.iter().any(|e| e == line) {
            entries.push(line.to_string());
        }
    }
    Ok(Some(entries))
}

/// Whether `name` (an entry of a run directory) is a leftover temporary file of the listed file
/// `file` (`summary.tmp` of `summary.json`, `.particles.pvd.PID.K.tmp` of `particles.pvd`: an
/// atomic write that a killed process did not finish).
fn is_temporary_of(name: &str, file: &str) -> bool {
    let Some(base) = file.rsplit('/').next() else {
        return false;
    };
    Path::new(base).with_extension("tmp").to_str() == Some(name)
        || (name.starts_with(&format!(".{base}.")) && name.ends_with(".tmp"))
}

/// A directory named on the command line (`what`: the flag or the command) that is a dangling
/// link, a loop of links or not a directory is refused, saying which (a directory that does not
/// exist is the command's to judge).
pub fn check_dir_arg(what: &str, dir: &Path) -> anyhow::Result<()> {
    if let Some(why) = crate::io::config::broken_link(dir) {
        bail!(
            "{what} {}: {}",
            dir.display(),
            why.replace("an existing file", "an existing directory")
        );
    }
    if dir.exists() && !dir.is_dir() {
        bail!("{what} {}: exists and is not a directory", dir.display());
    }
    Ok(())
}

/// Make `dir` ready for a new run: create it, or accept it empty; a previous run's directory is
/// refused unless `force`, which removes exactly what its manifest lists ([`MANIFEST`]); a
/// directory that holds anything else at its top level (a home directory, `/`, a source tree,
/// a user's `energy.csv`), or anything at all but no manifest, is always refused. Files of
/// the user inside the run's `figures/` or `particles/` are not deltasph's: they stay.
pub fn prepare_new(dir: &Path, force: bool) -> anyhow::Result<()> {
    check_dir_arg("--out", dir)?;
    if !dir.exists() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create output directory {}", dir.display()))?;
        return start_manifest(dir, &[]);
    }
    // a directory deltasph has locked before: examined under its lock, so that a run writing
    // it now is reported as such (never as its temporary files or as a previous run to resume)
    let held = lock_existing(dir)?;
    let listed = read_manifest(dir)?;
    let files: Vec<&str> = listed
        .iter()
        .flatten()
        .filter(|e| !e.ends_with('/'))
        .map(|e| e.as_str())
        .collect();
    // a top-level entry is deltasph's when the manifest lists it or something inside it, or
    // it is a leftover temporary of a listed file
    let is_listed = |name: &str| {
        listed
            .iter()
            .flatten()
            .any(|e| e.split('/').next() == Some(name))
    };
    let mut foreign = Vec::new();
    let mut temporaries = Vec::new();
    let mut subdirs = vec![String::new()];
    subdirs.extend(
        listed
            .iter()
            .flatten()
            .filter(|e| e.ends_with('/'))
            .cloned(),
    );
    for sub in &subdirs {
        let read = match std::fs::read_dir(dir.join(sub)) {
            Ok(r) => r,
            Err(e) if sub.is_empty() => {
                return Err(e).with_context(|| format!("cannot read {}", dir.display()));
            }
            // (a listed directory that is gone, or is not one)
            Err(_) => continue,
        };
        for e in read {
            let e = e.with_context(|| format!("cannot read {}", dir.join(sub).display()))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = format!("{sub}{name}");
            let temporary = !files.contains(&rel.as_str())
                && files.iter().any(|f| {
                    f.rsplit_once('/').map_or("", |(d, _)| d) == sub.trim_end_matches('/')
                        && is_temporary_of(&name, f)
                });
            if temporary {
                temporaries.push(e.path());
            } else if sub.is_empty() && name != LOCK && name != MANIFEST && !is_listed(&name) {
                // (inside the run's own directories, the user's files stay and do not count)
                foreign.push(name);
            }
        }
    }
    if !foreign.is_empty() {
        foreign.sort();
        let shown: Vec<&str> = foreign.iter().take(3).map(|s| s.as_str()).collect();
        let shown = format!(
            "{}{}",
            shown.join(", "),
            if foreign.len() > 3 { ", …" } else { "" }
        );
        if listed.is_none() {
            bail!(
                "--out {}: the directory holds files deltasph did not write ({shown}) and no \
                 {MANIFEST} (the list of what a run wrote there), so it is not a run directory \
                 (a run of a deltasph before 0.1.0's manifest has none: remove its files \
                 yourself): choose a new or empty directory (nothing there is removed, not even \
                 with --force)",
                dir.display()
            );
        }
        bail!(
            "--out {}: the directory holds files deltasph did not write ({shown}): choose a new \
             or empty directory (it is never cleared, not even with --force)",
            dir.display()
        );
    }
    let present: Vec<PathBuf> = files
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.symlink_metadata().is_ok())
        .collect();
    if !present.is_empty() && !force {
        bail!(
            "--out {}: holds a previous run (continue it with `deltasph resume {}`, or pass \
             --force to replace it)",
            dir.display(),
            dir.display()
        );
    }
    // (the lock is taken before anything is removed: a running run is never cleared)
    let _lock = match held {
        Some(f) => f,
        None => lock(dir)?,
    };
    for p in present.iter().chain(&temporaries) {
        if p.symlink_metadata().is_ok_and(|m| m.is_dir()) {
            bail!(
                "{}: a directory where deltasph wrote a file: not removed (nor anything after \
                 it); remove it yourself",
                p.display()
            );
        }
        std::fs::remove_file(p).with_context(|| format!("cannot remove {}", p.display()))?;
    }
    // the directories deltasph made, deepest first, when nothing but its files were in them
    let mut dirs: Vec<&String> = listed
        .iter()
        .flatten()
        .filter(|e| e.ends_with('/'))
        .collect();
    dirs.sort_by_key(|d| std::cmp::Reverse(d.len()));
    for d in &dirs {
        let _ = std::fs::remove_dir(dir.join(d));
    }
    dirs.retain(|d| dir.join(d).is_dir());
    start_manifest(dir, &dirs)
}

/// The run directory's advisory lock if its lock file exists (a directory deltasph ran in):
/// taken, or the refusal of [`lock`] when another run holds it; None where there is no lock file
/// (nothing is created in a directory that may not be deltasph's).
fn lock_existing(dir: &Path) -> anyhow::Result<Option<File>> {
    let path = dir.join(LOCK);
    match std::fs::OpenOptions::new().write(true).open(&path) {
        Ok(f) => try_lock(dir, &path, f).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot open {}", path.display())),
    }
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
    try_lock(dir, &path, f)
}

/// Lock `f` (the lock file `path` of `dir`), or refuse naming the run that holds it.
fn try_lock(dir: &Path, path: &Path, f: File) -> anyhow::Result<File> {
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
    fn a_users_file_under_a_figures_name_is_not_overwritten() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        prepare_new(&run, false).unwrap();
        std::fs::create_dir(run.join("figures")).unwrap();
        // deltasph's own figure: claimed, written, claimed again to be drawn anew
        claim(&run, "figures/energy.png").unwrap();
        std::fs::write(run.join("figures/energy.png"), "ours").unwrap();
        claim(&run, "figures/energy.png").unwrap();
        // a picture the user saved under the name of a figure not drawn yet is refused
        std::fs::write(run.join("figures/probes.png"), "theirs").unwrap();
        let e = claim(&run, "figures/probes.png").unwrap_err().to_string();
        assert!(
            e.contains("is not a file deltasph wrote") && e.contains("deltasph plot"),
            "{e}"
        );
        let manifest = std::fs::read_to_string(run.join(MANIFEST)).unwrap();
        assert!(manifest.contains("figures/energy.png\n") && !manifest.contains("probes"));
        // outside a run directory (no manifest) nothing is refused
        let bare = d.path().join("bare");
        std::fs::create_dir(&bare).unwrap();
        std::fs::write(bare.join("x.png"), "x").unwrap();
        claim(&bare, "x.png").unwrap();
    }

    #[test]
    fn a_directory_being_written_is_refused_as_such() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        prepare_new(&run, false).unwrap();
        // another run holds the lock and is writing: its files, listed or not yet, and its
        // temporary files are not a previous run to resume, nor someone else's files
        let _held = lock(&run).unwrap();
        record(&run, &["energy.csv", "summary.json"]).unwrap();
        std::fs::write(run.join("energy.csv"), "t\n").unwrap();
        for force in [false, true] {
            let e = prepare_new(&run, force).unwrap_err().to_string();
            assert!(
                e.contains("another deltasph run is writing this directory"),
                "{e}"
            );
        }
        std::fs::write(run.join("config.tmp"), "x").unwrap();
        std::fs::write(run.join("summary.tmp"), "x").unwrap();
        let e = prepare_new(&run, false).unwrap_err().to_string();
        assert!(
            e.contains("another deltasph run is writing this directory"),
            "{e}"
        );
        assert!(run.join("energy.csv").exists() && run.join("summary.tmp").exists());
    }

    #[test]
    fn refuses_foreign_and_previous_runs() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        prepare_new(&run, false).unwrap();
        record(&run, &["energy.csv", "particles/", "particles/000000.vtu"]).unwrap();
        std::fs::write(run.join("energy.csv"), "t\n").unwrap();
        std::fs::create_dir(run.join("particles")).unwrap();
        std::fs::write(run.join("particles/000000.vtu"), "x").unwrap();
        // a killed atomic write's leftovers
        std::fs::write(run.join("particles/.000000.vtu.12.0.tmp"), "x").unwrap();
        std::fs::write(run.join("energy.tmp"), "x").unwrap();
        let e = prepare_new(&run, false).unwrap_err().to_string();
        assert!(e.contains("previous run") && e.contains("--force"), "{e}");
        prepare_new(&run, true).unwrap();
        assert!(!run.join("energy.csv").exists() && !run.join("particles").exists());
        assert!(!run.join("energy.tmp").exists());
        // the new run's manifest lists nothing yet: the directory is not a previous run
        prepare_new(&run, false).unwrap();
        // a user's file inside the run's own directory stays (and the directory with it)
        record(&run, &["particles/", "particles/000000.vtu"]).unwrap();
        std::fs::create_dir(run.join("particles")).unwrap();
        std::fs::write(run.join("particles/000000.vtu"), "x").unwrap();
        std::fs::write(run.join("particles/mine.txt"), "mine").unwrap();
        prepare_new(&run, true).unwrap();
        assert!(!run.join("particles/000000.vtu").exists());
        assert!(run.join("particles/mine.txt").exists());
        std::fs::remove_dir_all(run.join("particles")).unwrap();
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
    fn a_directory_without_a_manifest_is_not_a_run_and_a_bad_manifest_removes_nothing() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("energy.csv"), "mine").unwrap();
        for force in [false, true] {
            let e = prepare_new(d.path(), force).unwrap_err().to_string();
            assert!(e.contains("energy.csv") && e.contains(MANIFEST), "{e}");
        }
        assert!(d.path().join("energy.csv").exists());
        // nothing outside the directory, whatever the manifest says
        std::fs::write(
            d.path().join(MANIFEST),
            format!("{MANIFEST_HEAD}energy.csv\n../outside\n"),
        )
        .unwrap();
        let e = prepare_new(d.path(), true).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("../outside"), "{e}");
        assert!(d.path().join("energy.csv").exists());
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
