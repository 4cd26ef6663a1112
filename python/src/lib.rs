//! The extension module `deltasph._deltasph`: the application library (`deltasph`, src/lib.rs)
//! seen from Python. The pure-Python package around it (python/deltasph/) reads the run
//! directories, shows the progress and holds the documentation (docs/python.md).
//!
//! A run from Python is the command line's run: [`deltasph::cli::run_configured`] with the
//! configuration [`load`] reads from the keys, so it writes the same files with the same bits
//! (docs/user-guide.md, "Outputs (contract)"). Python keeps its own SIGINT handler: while a run
//! goes on in a thread of its own, the calling thread checks Python's signals every 0.1 s, and a
//! KeyboardInterrupt stops the run as the command's first SIGINT does (the step finishes, a
//! checkpoint and an "interrupted" summary are written: docs/user-guide.md, "Signals,
//! checkpoints and restart") before it is raised. No panic reaches Python: a panic becomes a
//! `deltasph.RunError`.

use deltasph::cases::AnyPrepared;
use deltasph::cases::registry::{CaseConfig, builtin_cases, describe_keys, load};
use deltasph::io::config::ConfigError;
use deltasph::sim::Simulation as CoreSim;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// The exception class `name` of deltasph._errors, made with `args`.
fn py_exception<'py, A>(py: Python<'py>, name: &str, args: A) -> PyErr
where
    A: pyo3::call::PyCallArgs<'py>,
{
    match py
        .import("deltasph._errors")
        .and_then(|m| m.getattr(name))
        .and_then(|c| c.call1(args))
    {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// The text inside the parentheses that open at `open` in `s` (nested ones kept).
fn parenthesized(s: &str, open: usize) -> Option<&str> {
    let mut depth = 0usize;
    for (i, c) in s[open..].char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return Some(&s[open + 1..open + i]);
                }
            }
            _ => {}
        }
    }
    None
}

/// What `key` of `case` allows: the registry's text (`deltasph cases --keys`), or else what the
/// message says is allowed (or the known keys, for an unknown key).
fn allowed_of(case: &str, key: Option<&str>, message: &str) -> Option<String> {
    if let Some(k) = key
        && let Ok(keys) = describe_keys(case)
        && let Some((_, _, allowed)) = keys.iter().find(|(name, _, _)| name == k)
    {
        return Some(allowed.clone());
    }
    allowed_in(message)
}

/// What a message says is allowed: its "(allowed: …)", or its "(known keys: …)".
fn allowed_in(message: &str) -> Option<String> {
    ["(allowed: ", "(known keys: "].iter().find_map(|prefix| {
        let i = message.find(prefix)?;
        parenthesized(message, i).map(|inner| inner[prefix.len() - 1..].to_string())
    })
}

/// A configuration error as `deltasph.ConfigError`: the message of the command line, the key,
/// what it allows, the line of the case file and the entry of an array of tables.
fn config_error(py: Python<'_>, case: &str, e: &ConfigError) -> PyErr {
    let (key, allowed) = match (&e.key, e.message.starts_with("unknown case")) {
        (None, true) => (
            Some("case".to_string()),
            Some(deltasph::cases::registry::case_names()),
        ),
        (key, _) => (key.clone(), allowed_of(case, key.as_deref(), &e.message)),
    };
    py_exception(
        py,
        "ConfigError",
        (e.message.clone(), key, allowed, e.line, e.entry),
    )
}

/// An error of the checks before a run (threads, the pre-flight's sizes and intervals) as
/// `deltasph.ConfigError`, its key the first key of `cfg`'s case the message names.
fn check_error(py: Python<'_>, cfg: &CaseConfig, e: &anyhow::Error) -> PyErr {
    if let Some(c) = e.downcast_ref::<ConfigError>() {
        return config_error(py, cfg.name(), c);
    }
    let message = format!("{e:#}");
    let keys: Vec<String> = describe_keys(cfg.name())
        .map(|k| k.into_iter().map(|(k, _, _)| k).collect())
        .unwrap_or_default();
    let named = |s: &str| -> Option<String> {
        let k = s.split(['`', ' ', '=', ':']).next()?;
        keys.iter().any(|x| x == k).then(|| k.to_string())
    };
    let key = if message.starts_with("threads = ") {
        Some("threads".to_string())
    } else {
        message.split('`').skip(1).step_by(2).find_map(named)
    };
    // (the check's own words first: what the key allows here, beyond its range)
    let allowed = allowed_in(&message).or_else(|| allowed_of(cfg.name(), key.as_deref(), &message));
    py_exception(
        py,
        "ConfigError",
        (message, key, allowed, None::<usize>, None::<usize>),
    )
}

/// A Python value of a key as the TOML value `--set key=value` would give.
fn toml_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    let py = v.py();
    let refuse = |what: String| {
        py_exception(
            py,
            "ConfigError",
            (
                format!("{key}: {what}"),
                Some(key.to_string()),
                None::<String>,
                None::<usize>,
                None::<usize>,
            ),
        )
    };
    if v.is_none() {
        return Err(refuse(
            "None is not a value (leave the key out for its default)".into(),
        ));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() || v.hasattr("__index__")? && !v.is_instance_of::<PyFloat>() {
        let i: i64 = v
            .call_method0("__index__")?
            .extract()
            .map_err(|_| refuse(format!("the integer {v} does not fit in 64 bits")))?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| refuse(format!("a table's keys must be strings, not {k}")))?;
            let x = toml_of(&format!("{key}.{k}"), &x)?;
            t.insert(k, x);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() || v.hasattr("tolist")? {
        let items = if v.hasattr("tolist")? {
            v.call_method0("tolist")?
        } else {
            v.clone()
        };
        if !(items.is_instance_of::<PyList>() || items.is_instance_of::<PyTuple>()) {
            return toml_of(key, &items);
        }
        let mut a = Vec::new();
        for (k, x) in items.try_iter()?.enumerate() {
            a.push(toml_of(&format!("{key}[{k}]"), &x?)?);
        }
        return Ok(toml::Value::Array(a));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(refuse(format!(
        "a value of type {} is not a number, string, boolean, list or dict",
        v.get_type().name()?
    )))
}

/// The keyword arguments as the overrides of `--set`, in their order.
fn overrides_of(keys: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, toml::Value)>> {
    let mut o = Vec::new();
    if let Some(d) = keys {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let value = toml_of(&k, &v)?;
            o.push((k, value));
        }
    }
    Ok(o)
}

/// A TOML value as Python's: tables as dicts, arrays as lists, datetimes as their text.
fn py_of<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| py_of(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => py_table(py, t)?.into_any(),
    })
}

fn py_table<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, py_of(py, v)?)?;
    }
    Ok(d)
}

/// Parse TOML text (a run's config.toml) into a dict; `what` names it in the error.
#[pyfunction]
#[pyo3(signature = (text, what = "TOML text"))]
fn parse_toml<'py>(py: Python<'py>, text: &str, what: &str) -> PyResult<Bound<'py, PyDict>> {
    let t: toml::Table = toml::from_str(text).map_err(|e| {
        py_exception(
            py,
            "OutputError",
            (
                format!("{what}: {}", e.to_string().trim()),
                what.to_string(),
                None::<usize>,
            ),
        )
    })?;
    py_table(py, &t)
}

/// The built-in cases and what each is, in the order of `deltasph cases`.
#[pyfunction]
fn cases() -> Vec<(&'static str, &'static str)> {
    builtin_cases()
}

/// Every key of `case` with its default (its TOML text, "unset" where it has none) and what it
/// allows: `deltasph cases --keys CASE`.
#[pyfunction]
fn keys(py: Python<'_>, case: &str) -> PyResult<Vec<(String, String, String)>> {
    describe_keys(case).map_err(|e| config_error(py, case, &e))
}

/// The resolved configuration of `case` with `keys`, as TOML (`deltasph run --print-config`,
/// without the unset keys' comments).
#[pyfunction]
#[pyo3(signature = (case, **keys))]
fn resolve(py: Python<'_>, case: &str, keys: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
    Ok(load_config(py, case, keys)?.to_toml())
}

/// The case and dimension of a resolved configuration (a run's config.toml).
#[pyfunction]
fn describe_config(py: Python<'_>, text: &str) -> PyResult<(String, usize)> {
    let cfg = CaseConfig::from_toml_str(text, "config.toml").map_err(|e| {
        py_exception(
            py,
            "OutputError",
            (e.message.clone(), "config.toml".to_string(), e.line),
        )
    })?;
    Ok((cfg.name().to_string(), cfg.dimension()))
}

fn load_config(
    py: Python<'_>,
    case: &str,
    keys: Option<&Bound<'_, PyDict>>,
) -> PyResult<CaseConfig> {
    let overrides = overrides_of(keys)?;
    load(case, &overrides).map_err(|e| config_error(py, case, &e))
}

/// One run at a time in this process: the stop flag and the published progress are the
/// process's ([`deltasph::run::INTERRUPTED`], [`deltasph::run::LIVE`]).
static RUN_LOCK: Mutex<()> = Mutex::new(());

/// The message of a panic's payload.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// Run `work` (a run or a resume of the application) in a thread of its own while this thread
/// checks Python's signals and calls `progress(t, t_end, step)` every 0.1 s. A KeyboardInterrupt
/// (or any exception of a signal handler or of `progress`) sets the stop flag: the run finishes
/// its step, writes its checkpoint and summary, and the exception is returned once it has
/// stopped (later ones while it stops are dropped: one stop is often delivered twice). Returns
/// the run's own result otherwise.
fn drive(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce() -> anyhow::Result<()> + Send + 'static,
) -> PyResult<anyhow::Result<()>> {
    let _one = RUN_LOCK.try_lock().map_err(|_| {
        py_exception(
            py,
            "RunError",
            (
                "another deltasph run is in progress in this process (one at a time: start \
                 another process for another)"
                    .to_string(),
                None::<String>,
            ),
        )
    })?;
    deltasph::run::INTERRUPTED.store(false, Ordering::SeqCst);
    deltasph::run::LIVE.clear();
    let (tx, rx) = std::sync::mpsc::channel();
    let worker = std::thread::Builder::new()
        .name("deltasph-run".into())
        .spawn(move || {
            let r = std::panic::catch_unwind(AssertUnwindSafe(work)).unwrap_or_else(|p| {
                Err(anyhow::anyhow!(
                    "internal error (please report it): {}",
                    panic_message(p.as_ref())
                ))
            });
            let _ = tx.send(r);
        })
        .map_err(|e| {
            py_exception(
                py,
                "RunError",
                (
                    format!("cannot start the run's thread: {e}"),
                    None::<String>,
                ),
            )
        })?;
    let mut stop: Option<PyErr> = None;
    let mut rx = rx;
    let result = loop {
        // (the receiver goes into the detached closure and back: it is Send, not Sync)
        let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(100)), rx));
        rx = back;
        match got {
            Ok(r) => break r,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                break Err(anyhow::anyhow!(
                    "internal error: the run's thread ended without a result"
                ));
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
        }
        let mut asked = py.check_signals().err();
        if asked.is_none()
            && stop.is_none()
            && let Some(p) = progress
        {
            let (t, t_end, step) = deltasph::run::LIVE.get();
            asked = p.call1((t, t_end, step)).err();
        }
        if let Some(e) = asked
            && stop.is_none()
        {
            deltasph::run::INTERRUPTED.store(true, Ordering::SeqCst);
            stop = Some(e);
        }
    };
    let _ = worker.join();
    deltasph::run::INTERRUPTED.store(false, Ordering::SeqCst);
    if let Some(p) = progress {
        let (t, t_end, step) = deltasph::run::LIVE.get();
        let _ = p.call1((t, t_end, step));
    }
    match stop {
        Some(e) => Err(e),
        None => Ok(result),
    }
}

/// A run's error as a Python exception: `deltasph.SuspectRunError` for a suspect result,
/// `deltasph.RunError` otherwise (`out`: the run directory; Python makes the error of a
/// diverged run a `deltasph.DivergedError` from its summary).
fn run_error(py: Python<'_>, e: anyhow::Error, out: &Path) -> PyErr {
    let out = Some(out.display().to_string());
    if e.downcast_ref::<deltasph::run::SuspectRun>().is_some() {
        return py_exception(py, "SuspectRunError", (format!("{e:#}"), out));
    }
    if let Some(c) = e.downcast_ref::<ConfigError>() {
        return py_exception(
            py,
            "ConfigError",
            (
                c.message.clone(),
                c.key.clone(),
                None::<String>,
                c.line,
                c.entry,
            ),
        );
    }
    py_exception(py, "RunError", (format!("{e:#}"), out))
}

/// `deltasph run CASE --out OUT --set KEY=VALUE… [--force]`: the command's checks, run and
/// figures (quiet: `progress(t, t_end, step)` is called instead). Returns the run directory.
#[pyfunction]
#[pyo3(signature = (case, out = None, force = false, progress = None, **keys))]
fn run(
    py: Python<'_>,
    case: &str,
    out: Option<PathBuf>,
    force: bool,
    progress: Option<&Bound<'_, PyAny>>,
    keys: Option<&Bound<'_, PyDict>>,
) -> PyResult<PathBuf> {
    let cfg = load_config(py, case, keys)?;
    // the checks of the command before it writes anything, raised as configuration errors
    // (run_configured makes them again: the command's path, whole)
    let checked = deltasph::run::check_threads(cfg.numerics().threads)
        .and_then(|_| py.detach(|| deltasph::run::preflight(&cfg)));
    if let Err(e) = checked {
        return Err(check_error(py, &cfg, &e));
    }
    let out = out.unwrap_or_else(|| deltasph::cli::default_out(&cfg));
    let dir = out.clone();
    let result = drive(py, progress, move || {
        deltasph::cli::run_configured(&cfg, &dir, true, force)
    })?;
    result.map_err(|e| run_error(py, e, &out))?;
    Ok(out)
}

/// `deltasph resume DIR --set t_end=…|periods=…|threads=…`: continue the run in `dir` from its
/// checkpoint.
#[pyfunction]
#[pyo3(signature = (dir, progress = None, **keys))]
fn resume(
    py: Python<'_>,
    dir: PathBuf,
    progress: Option<&Bound<'_, PyAny>>,
    keys: Option<&Bound<'_, PyDict>>,
) -> PyResult<PathBuf> {
    let overrides = overrides_of(keys)?;
    let d = dir.clone();
    let result = drive(py, progress, move || {
        deltasph::cli::resume_configured(&d, true, &overrides)
    })?;
    result.map_err(|e| run_error(py, e, &dir))?;
    Ok(dir)
}

/// A simulation of either dimension.
enum AnySim {
    Two(CoreSim<2>),
    Three(CoreSim<3>),
}

macro_rules! with_sim {
    ($s:expr, |$v:ident| $e:expr) => {
        match $s {
            AnySim::Two($v) => $e,
            AnySim::Three($v) => $e,
        }
    };
}

/// The output times a run lands on (the periodic checkpoints and snapshots): its states are
/// the run's only if the steps land on the same times (docs/user-guide.md: "Snapshots and
/// checkpoints land on their times exactly"). The same arithmetic as the run's observers
/// (src/run/observers.rs: `Checkpointer::due`, `Snapshots::next`).
struct Landings {
    checkpoint_every: Option<f64>,
    next_checkpoint: f64,
    snapshot_every: Option<f64>,
    snapshots: usize,
}

impl Landings {
    fn new(checkpoint_every: Option<f64>, snapshot_every: Option<f64>) -> Self {
        Self {
            checkpoint_every,
            next_checkpoint: checkpoint_every.unwrap_or(f64::INFINITY),
            snapshot_every,
            snapshots: 0,
        }
    }

    fn next_snapshot(&self) -> f64 {
        self.snapshot_every
            .map_or(f64::INFINITY, |e| self.snapshots as f64 * e)
    }

    /// The state at `t` is seen (as the run's time loop sees it before a step): the outputs
    /// due are counted; returns the time the next step must not pass.
    fn target(&mut self, t: f64, t_end: f64) -> f64 {
        if t >= self.next_checkpoint * (1.0 - 1e-12) {
            while self.next_checkpoint <= t * (1.0 + 1e-12) {
                self.next_checkpoint += self.checkpoint_every.unwrap_or(f64::INFINITY);
            }
        }
        if t >= self.next_snapshot() * (1.0 - 1e-12) {
            self.snapshots += 1;
        }
        t_end.min(self.next_checkpoint).min(self.next_snapshot())
    }
}

/// A case's simulation, advanced step by step from Python (`deltasph.Simulation`).
///
/// Its steps are those of `deltasph.run` with the same case and keys (the same prepared state,
/// the same landings on `t_end`, `snapshot_every` and `checkpoint_every` times), so its energy
/// at a step equals the row of the run's energy.csv at that step, bit for bit. It writes no
/// files. The particle arrays are copies of the owned particles' state at the current step,
/// returned read-only (the solver reorders and reallocates its arrays during a step, so a view
/// into them could not outlive it).
#[pyclass(module = "deltasph._deltasph")]
struct Simulation {
    sim: AnySim,
    cfg: CaseConfig,
    t_end: f64,
    pool: rayon::ThreadPool,
    landings: Landings,
    shown: [bool; deltasph::energy::ENTRIES],
}

fn sim_error(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    py_exception(py, "DivergedError", (e.to_string(), None::<String>))
}

/// A read-only NumPy array of `n` rows of `d` values (1: a flat array).
fn readonly<'py>(py: Python<'py>, v: Vec<f64>, d: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = v.len() / d.max(1);
    let a = PyArray1::from_vec(py, v);
    let a = if d > 1 {
        a.reshape([n, d])?.into_any()
    } else {
        a.into_any()
    };
    a.getattr("flags")?.setattr("writeable", false)?;
    Ok(a)
}

#[pymethods]
impl Simulation {
    /// The simulation of `case` (a built-in name or a TOML case file) with `keys` (those of
    /// `deltasph.keys(case)`), checked as `deltasph.run` checks it; at t = 0.
    #[staticmethod]
    #[pyo3(signature = (case, **keys))]
    fn from_case(py: Python<'_>, case: &str, keys: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = load_config(py, case, keys)?;
        let n = cfg.numerics();
        let checked = deltasph::run::check_threads(n.threads)
            .and_then(|_| py.detach(|| deltasph::run::preflight(&cfg)));
        if let Err(e) = checked {
            return Err(check_error(py, &cfg, &e));
        }
        let threads = match n.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| sim_error(py, format!("cannot start the thread pool: {e}")))?;
        // (prepared on the run's threads, as a run prepares it; the probe is the run's only)
        let (sim, t_end) = pool
            .install(|| {
                deltasph::run::prepare(&cfg).map(|p| match p {
                    AnyPrepared::Two(p) => (AnySim::Two(p.sim), p.t_end),
                    AnyPrepared::Three(p) => (AnySim::Three(p.sim), p.t_end),
                })
            })
            .map_err(|e| sim_error(py, e))?;
        let shown = with_sim!(&sim, |s| deltasph::run::shown_entries(s));
        Ok(Self {
            sim,
            t_end,
            pool,
            landings: Landings::new(n.checkpoint_every, n.snapshot_every),
            shown,
            cfg,
        })
    }

    /// Advance `n` steps (fewer if t_end is reached first); returns the steps taken. Ctrl-C
    /// stops it after the step under way (KeyboardInterrupt; the state is that after the last
    /// whole step).
    #[pyo3(signature = (n = 1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<u64> {
        let mut taken = 0;
        while taken < n {
            let t = with_sim!(&self.sim, |s| s.t);
            if t >= self.t_end * (1.0 - 1e-12) {
                break;
            }
            let target = self.landings.target(t, self.t_end);
            let (pool, sim) = (&self.pool, &mut self.sim);
            let r = py.detach(|| {
                std::panic::catch_unwind(AssertUnwindSafe(|| {
                    pool.install(|| {
                        with_sim!(sim, |s| s
                            .step(Some(target))
                            .map(|_| ())
                            .map_err(|e| e.to_string()))
                    })
                }))
            });
            match r {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(sim_error(py, e)),
                Err(p) => {
                    return Err(py_exception(
                        py,
                        "RunError",
                        (
                            format!(
                                "internal error (please report it): {}",
                                panic_message(p.as_ref())
                            ),
                            None::<String>,
                        ),
                    ));
                }
            }
            taken += 1;
            py.check_signals()?;
        }
        Ok(taken)
    }

    /// The energy budget now: the row energy.csv would have at this state, by column name
    /// (`t`, `step`, `dt`, `E_k`, …, `E_tot`, the powers).
    fn energy<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let shown = self.shown;
        let (pool, sim) = (&self.pool, &mut self.sim);
        let row = pool
            .install(|| with_sim!(sim, |s| deltasph::run::energy_row(s, &shown)))
            .map_err(|e| sim_error(py, e))?;
        let d = PyDict::new(py);
        for (name, v) in deltasph::run::energy_header(&shown).iter().zip(row) {
            if *name == "step" {
                d.set_item(*name, v as u64)?;
            } else {
                d.set_item(*name, v)?;
            }
        }
        Ok(d)
    }

    /// The simulated time.
    #[getter]
    fn t(&self) -> f64 {
        with_sim!(&self.sim, |s| s.t)
    }

    /// The steps taken.
    #[getter]
    fn step_count(&self) -> u64 {
        with_sim!(&self.sim, |s| s.step)
    }

    /// The last step's Δt (0 before the first step).
    #[getter]
    fn dt(&self) -> f64 {
        with_sim!(&self.sim, |s| s.last_dt)
    }

    /// The time the case's run ends at.
    #[getter]
    fn t_end(&self) -> f64 {
        self.t_end
    }

    /// Whether t_end is reached.
    #[getter]
    fn done(&self) -> bool {
        self.t() >= self.t_end * (1.0 - 1e-12)
    }

    /// 2 or 3.
    #[getter]
    fn dimension(&self) -> usize {
        match self.sim {
            AnySim::Two(_) => 2,
            AnySim::Three(_) => 3,
        }
    }

    /// The case's name.
    #[getter]
    fn case(&self) -> String {
        self.cfg.name().to_string()
    }

    /// The resolved configuration as TOML (what a run writes as config.toml).
    #[getter]
    fn config_toml(&self) -> String {
        self.cfg.to_toml()
    }

    /// The number of particles (owned: without periodic copies).
    #[getter]
    fn n_particles(&self) -> usize {
        with_sim!(&self.sim, |s| s.owned())
    }

    /// Positions, shape (N, dimension); a read-only copy.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (v, d) = with_sim!(&self.sim, |s| flat(&s.particles.pos[..s.owned()]));
        readonly(py, v, d)
    }

    /// Velocities, shape (N, dimension); a read-only copy.
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (v, d) = with_sim!(&self.sim, |s| flat(&s.particles.vel[..s.owned()]));
        readonly(py, v, d)
    }

    /// Densities ρ, shape (N,); a read-only copy.
    #[getter]
    fn density<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = with_sim!(&self.sim, |s| s.particles.rho[..s.owned()].to_vec());
        readonly(py, v, 1)
    }

    /// Pressures p(ρ) of the equation of state, shape (N,); a read-only copy.
    #[getter]
    fn pressure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = with_sim!(&self.sim, |s| s.particles.rho[..s.owned()]
            .iter()
            .map(|&r| s.phys.pressure(r))
            .collect::<Vec<f64>>());
        readonly(py, v, 1)
    }

    /// Masses, shape (N,); a read-only copy.
    #[getter]
    fn mass<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = with_sim!(&self.sim, |s| s.particles.mass[..s.owned()].to_vec());
        readonly(py, v, 1)
    }

    /// Particle ids (their index at creation; the solver reorders the particles), shape (N,);
    /// a read-only copy.
    #[getter]
    fn id<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<i64> = with_sim!(&self.sim, |s| s.particles.id[..s.owned()]
            .iter()
            .map(|&i| i as i64)
            .collect());
        let a = PyArray1::from_vec(py, v).into_any();
        a.getattr("flags")?.setattr("writeable", false)?;
        Ok(a)
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(case={:?}, t={}, step={}, particles={})",
            self.cfg.name(),
            self.t(),
            self.step_count(),
            self.n_particles()
        )
    }
}

/// Vectors as one flat array with their dimension (the rows of an (N, D) array).
fn flat<const D: usize>(v: &[deltasph::Vector<D>]) -> (Vec<f64>, usize) {
    (v.iter().flat_map(|p| p.0).collect(), D)
}

/// deltasph's extension module (the package `deltasph` wraps it: docs/python.md).
#[pymodule]
fn _deltasph(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", deltasph::run::VERSION)?;
    m.add_function(wrap_pyfunction!(cases, m)?)?;
    m.add_function(wrap_pyfunction!(keys, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(describe_config, m)?)?;
    m.add_function(wrap_pyfunction!(parse_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_class::<Simulation>()?;
    Ok(())
}
