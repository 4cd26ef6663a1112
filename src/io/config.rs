//! Reading and checking a case's configuration, for any case: TOML tables and files, `--set
//! key=value` overrides, the numerics keys every case shares ([`NumericsKeys`]), the range checks,
//! [`ConfigError`]. Which cases there are is not known here: each case's configuration struct is
//! in its module under `cases/` (a [`CaseSettings`]), and the registry of the built-in cases
//! (`cases/registry.rs`: `CaseConfig`, `load`) reads them by name through [`from_table`].
//!
//! Raw input becomes a validated configuration once, at the edge: unknown keys, wrong types and
//! out-of-range values are rejected with the source (file or `--set`), the key and what is
//! allowed. [`CaseSettings::validated`] fills every default so `--print-config` shows exactly what
//! runs.

use crate::integrate::IntegratorKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A configuration error. The message names the source (the file, `--set` or the built-in
/// case), the key and what is allowed; [`ConfigError::key`] and [`ConfigError::entry`] say which
/// key it is about (so that the caller names the `--set` it came from or the line of the file
/// without reading the message), [`ConfigError::line`] the line of the file once located.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ConfigError {
    pub message: String,
    /// The top-level key the error is about (`resolution`, `fluid`, …), if one.
    pub key: Option<String>,
    /// For an entry of an array of tables (`[[fluid]]`, `[[wall]]`): its number, from 1.
    pub entry: Option<usize>,
    /// The line of the case file the key is on.
    pub line: Option<usize>,
}

impl ConfigError {
    /// An error about no key in particular.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            key: None,
            entry: None,
            line: None,
        }
    }

    /// An error about `key`.
    pub(crate) fn at(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: Some(key.to_string()),
            ..Self::new(message)
        }
    }

    /// An error about entry `entry` (from 1) of the array of tables `key`.
    fn at_entry(key: &str, entry: usize, message: impl Into<String>) -> Self {
        Self {
            entry: Some(entry),
            ..Self::at(key, message)
        }
    }

    /// The same error with its message rewritten.
    fn map(self, f: impl FnOnce(&str) -> String) -> Self {
        Self {
            message: f(&self.message),
            ..self
        }
    }
}

pub(crate) fn err<T>(msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::new(msg))
}

/// An error about entry `entry` (from 1) of the array of tables `key`.
pub(crate) fn entry_err<T>(
    key: &str,
    entry: usize,
    msg: impl Into<String>,
) -> Result<T, ConfigError> {
    Err(ConfigError::at_entry(key, entry, msg))
}

/// An error about `key`.
pub(crate) fn key_err<T>(key: &str, msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::at(key, msg))
}

impl SchemeKind {
    /// The scheme's name in the paper's terms.
    pub fn label(self) -> &'static str {
        match self {
            SchemeKind::Standard => "standard SPH",
            SchemeKind::Delta => "δ-SPH",
            SchemeKind::Alpha => "α-SPH",
        }
    }
}

/// The integrator's name as a user writes it.
pub fn integrator_label(i: IntegratorKind) -> &'static str {
    match i {
        IntegratorKind::Rk4 => "RK4",
        IntegratorKind::Symplectic => "symplectic",
    }
}

/// How the neighbour list is stored (`neighbour_list`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ListMode {
    /// 2 bytes per pair where the indices allow it (4 beyond): the fastest passes.
    #[default]
    Fast,
    /// The steps between neighbours in nibbles, ~0.7 bytes per pair: about half a 3D run's
    /// memory, passes slower by decoding (docs/performance.md).
    Compact,
}

impl ListMode {
    /// The list format this mode asks for (`None`: the most compact of the fast ones).
    pub fn format(self) -> Option<crate::neighbors::ListFormat> {
        match self {
            ListMode::Fast => None,
            ListMode::Compact => Some(crate::neighbors::ListFormat::Gaps),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SchemeKind {
    /// eq 1 (no diffusion; `mu` may add a physical viscosity).
    Standard,
    /// eq 3–5 with δ (δ = 0: the δ-SPH form without diffusion).
    Delta,
    /// eq 1 with the artificial viscosity μ = αρ0hc0/K.
    Alpha,
}

/// The numerics keys every case shares, with the values they allow.
pub(crate) const NUMERICS_KEYS: &[(&str, &str)] = &[
    (
        "scheme",
        "one of \"standard\", \"delta\", \"alpha\" (standard SPH eq 1, δ-SPH eq 3–5, α-SPH: \
         eq 1 with artificial viscosity; docs/physics.md §3)",
    ),
    (
        "delta",
        "a number >= 0 (the diffusive coefficient δ of δ-SPH)",
    ),
    (
        "alpha",
        "a number >= 0 (α of α-SPH's artificial viscosity, μ = αρ0hc0/K)",
    ),
    ("mu", "a number >= 0 (physical dynamic viscosity)"),
    (
        "viscous_form",
        "one of \"monaghan\", \"morris\" (the viscous term's form, docs/physics.md §15; default: the case's)",
    ),
    (
        "no_slip_images",
        "one of \"odd\", \"second_order\" (the no-slip walls' image rule, docs/physics.md §14; default: the case's)",
    ),
    (
        "integrator",
        "one of \"rk4\", \"symplectic\" (RK4 with frozen diffusion, or the symplectic scheme; \
         docs/physics.md §4)",
    ),
    (
        "cfl",
        "a number in (0, 10] (the CFL number of the acoustic time-step bound, docs/physics.md §4; \
         with the symplectic scheme the default is at most 1.5)",
    ),
    ("dt", "a number > 0 (fixed time step; overrides the bounds)"),
    ("threads", "an integer >= 0 (0 = all cores)"),
    (
        "energy_every",
        "an integer >= 1 (steps between energy.csv rows)",
    ),
    (
        "skin_over_h",
        "a number in [0, 2] (neighbour-list skin / h)",
    ),
    (
        "neighbour_list",
        "one of \"fast\", \"compact\" (compact: ~0.7 bytes per pair, slower passes)",
    ),
    (
        "h_over_dx",
        "a number in [1, 4] (smoothing length h over the particle spacing Δx; the kernel's \
         support is 2h; below 2 costs accuracy: the drop's a(t) error over one period at \
         R/Δx = 20 is 0.0057 R at 2, 0.032 R at 1.5, 0.074 R at 1; a run far from its analytic \
         reference ends suspect)",
    ),
    ("rho0", "a number > 0 (reference density ρ0)"),
    (
        "checkpoint_every",
        "a number > 0 (simulated time between checkpoints)",
    ),
    (
        "snapshot_every",
        "a number > 0 (simulated time between ParaView snapshots)",
    ),
];

/// A case configuration type: its name, its keys, its validation.
pub trait CaseSettings: Sized + Serialize + serde::de::DeserializeOwned {
    const NAME: &'static str;
    /// What the case is, for `deltasph cases` (None: a case described only by a file).
    const DESCRIPTION: Option<&'static str>;
    const KEYS: &'static [(&'static str, &'static str)];
    /// Check every range and fill the defaults that depend on other keys.
    fn validated(self) -> Result<Self, ConfigError>;
    /// Its numerics keys (filled by [`from_table`]).
    fn numerics_mut(&mut self) -> &mut NumericsKeys;
}

pub(crate) fn allowed<T: CaseSettings>(key: &str) -> &'static str {
    T::KEYS
        .iter()
        .chain(NUMERICS_KEYS)
        .find(|(k, _)| *k == key)
        .map(|(_, a)| *a)
        .unwrap_or("")
}

pub(crate) fn known_keys<T: CaseSettings>() -> String {
    T::KEYS
        .iter()
        .chain(NUMERICS_KEYS)
        .map(|(k, _)| *k)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Parse one `--set key=value`: the value is read as a TOML value (number, boolean, string, …),
/// and as a bare string when it is not one (`scheme=delta`).
pub fn parse_override(s: &str) -> Result<(String, toml::Value), ConfigError> {
    let Some((k, v)) = s.split_once('=') else {
        return err(format!("--set {s}: expected key=value"));
    };
    let (k, v) = (k.trim(), v.trim());
    if k.is_empty() {
        return err(format!("--set {s}: empty key"));
    }
    let value = match toml::from_str::<toml::Table>(&format!("v = {v}")) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(v.to_string()),
    };
    Ok((k.to_string(), value))
}

/// `--set KEY=VALUE` arguments (and a thread count) as overrides, in order.
pub fn parse_overrides(
    sets: &[String],
    threads: Option<usize>,
) -> Result<Vec<(String, toml::Value)>, ConfigError> {
    let mut o = sets
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(t) = threads {
        o.push(("threads".into(), toml::Value::Integer(t as i64)));
    }
    Ok(o)
}

/// Where a configuration table came from (for messages).
pub(crate) fn describe_source(file: Option<&Path>) -> String {
    match file {
        Some(p) => format!("{}", p.display()),
        None => "the built-in case".into(),
    }
}

/// Every built-in case's name and keys (the registry's list, given to [`from_table`]).
pub type CaseKeys = [(&'static str, &'static [(&'static str, &'static str)])];

/// " (`key` is a key of CASE, …)" when other built-in cases (of `cases`) have the key this one
/// lacks.
fn key_of_other_cases(key: &str, this: &str, cases: &CaseKeys) -> String {
    let owners: Vec<&str> = cases
        .iter()
        .filter(|(n, keys)| *n != this && keys.iter().any(|(k, _)| *k == key))
        .map(|(n, _)| *n)
        .collect();
    if owners.is_empty() {
        String::new()
    } else {
        format!(" (`{key}` is a key of {})", owners.join(", "))
    }
}

/// Deserialize a case from a table with `overrides` applied; `file` names the source in errors,
/// `cases` (every built-in case's keys) the other cases that have a key this one lacks.
pub fn from_table<T: CaseSettings>(
    mut table: toml::Table,
    overrides: &[(String, toml::Value)],
    file: Option<&Path>,
    cases: &CaseKeys,
) -> Result<T, ConfigError> {
    for (k, v) in overrides {
        if !T::KEYS.iter().chain(NUMERICS_KEYS).any(|(key, _)| key == k) {
            return key_err(
                k,
                format!(
                    "--set {k}: unknown key for case {}{}{} (known keys: {})",
                    T::NAME,
                    key_of_other_cases(k, T::NAME, cases),
                    did_you_mean(k, T::KEYS.iter().chain(NUMERICS_KEYS).map(|(k, _)| *k)),
                    known_keys::<T>()
                ),
            );
        }
        table.insert(k.clone(), v.clone());
    }
    let from_set: Vec<&str> = overrides.iter().map(|(k, _)| k.as_str()).collect();
    // the numerics keys to their own struct (declared once), the others to the case's
    let mut numerics = toml::Table::new();
    for (k, _) in NUMERICS_KEYS {
        if let Some(v) = table.remove(*k) {
            numerics.insert(k.to_string(), v);
        }
    }
    let given: Vec<String> = numerics.keys().cloned().collect();
    let mut cfg: T = deserialize::<T, T>(table, &from_set, file, cases)?;
    *cfg.numerics_mut() = deserialize::<NumericsKeys, T>(numerics, &from_set, file, cases)?;
    unused_scheme_keys(&given, cfg.numerics_mut())?;
    // a range error of a key given with --set says so
    cfg.validated().map_err(|e| match e.key.clone() {
        Some(key) if from_set.contains(&key.as_str()) && !e.message.starts_with("--set") => {
            e.map(|m| format!("--set {key}: {m}"))
        }
        _ => e,
    })
}

/// A scheme's parameter given for a scheme that does not use it (δ but for δ-SPH, α but for
/// α-SPH; docs/physics.md §3) is refused when it differs from its default: it would be ignored
/// without a word. At its default it is accepted (a run's config.toml lists both).
fn unused_scheme_keys(given: &[String], n: &NumericsKeys) -> Result<(), ConfigError> {
    let d = NumericsKeys::default();
    let scheme = match n.scheme {
        SchemeKind::Standard => "standard",
        SchemeKind::Delta => "delta",
        SchemeKind::Alpha => "alpha",
    };
    let unused = [
        (
            "delta",
            n.delta,
            d.delta,
            SchemeKind::Delta,
            "δ-SPH's diffusive term",
        ),
        (
            "alpha",
            n.alpha,
            d.alpha,
            SchemeKind::Alpha,
            "α-SPH's artificial viscosity",
        ),
    ];
    for (key, v, default, uses, what) in unused {
        if n.scheme != uses && v != default && given.iter().any(|g| g == key) {
            return key_err(
                key,
                format!(
                    "`{key}` = {v} has no effect with scheme = \"{scheme}\" (it is the \
                     coefficient of {what}): remove it, or set scheme = \"{key}\""
                ),
            );
        }
    }
    Ok(())
}

/// Deserialize `table` as a `U` (the keys of case `T`, or its numerics), naming the source
/// (`file` or `--set`), the key and what is allowed in the error.
fn deserialize<U: serde::de::DeserializeOwned, T: CaseSettings>(
    table: toml::Table,
    from_set: &[&str],
    file: Option<&Path>,
    cases: &CaseKeys,
) -> Result<U, ConfigError> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let key = e.path().to_string();
        // the top-level key, and the entry of an array of tables (`fluid[1].x`: `fluid` 2)
        use serde_path_to_error::Segment;
        let mut segments = e.path().iter();
        let top = match segments.next() {
            Some(Segment::Map { key }) => Some(key.clone()),
            _ => None,
        };
        let entry = match segments.next() {
            Some(Segment::Seq { index }) => Some(index + 1),
            _ => None,
        };
        let src = if from_set.contains(&key.as_str()) {
            "--set".to_string()
        } else {
            describe_source(file)
        };
        let inner = e.into_inner().to_string();
        let inner = users_terms(inner.lines().next().unwrap_or("").trim());
        let message = if inner.starts_with("unknown field") {
            format!(
                "{src}: unknown key `{key}` for case {}{}{} (known keys: {})",
                T::NAME,
                key_of_other_cases(&key, T::NAME, cases),
                did_you_mean(&key, T::KEYS.iter().chain(NUMERICS_KEYS).map(|(k, _)| *k)),
                known_keys::<T>()
            )
        } else if key == "." || key.is_empty() {
            format!("{src}: {inner} (known keys: {})", known_keys::<T>())
        } else {
            // (an entry's field: what its table allows)
            format!(
                "{src}: key `{key}`: {inner} (allowed: {})",
                allowed::<T>(top.as_deref().unwrap_or(&key))
            )
        };
        ConfigError {
            key: top,
            entry,
            ..ConfigError::new(message)
        }
    })
}

/// A serde message in the user's terms: "expected an integer", not "expected u32".
fn users_terms(msg: &str) -> String {
    let mut m = msg.to_string();
    for (rust, ours) in [
        ("expected u32", "expected an integer >= 0"),
        ("expected u64", "expected an integer >= 0"),
        ("expected usize", "expected an integer >= 0"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, ours);
    }
    m
}

/// ", did you mean `x`?" for the known name closest to `given` (at most 2 edits away).
pub fn did_you_mean<'a>(given: &str, known: impl Iterator<Item = &'a str>) -> String {
    fn distance(a: &str, b: &str) -> usize {
        let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for i in 1..=a.len() {
            let mut cur = vec![i; b.len() + 1];
            for j in 1..=b.len() {
                let sub = prev[j - 1] + usize::from(!a[i - 1].eq_ignore_ascii_case(&b[j - 1]));
                cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
            }
            prev = cur;
        }
        prev[b.len()]
    }
    known
        .map(|k| (distance(given, k), k))
        .filter(|(d, _)| *d <= 2)
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| format!(", did you mean `{k}`?"))
        .unwrap_or_default()
}

/// Name the file and the line of the key an error is about (`file:line:` and "(line N)"); an
/// error about an override (`--set`) names no line of the file.
pub(crate) fn locate(e: ConfigError, path: &Path, text: &str, table: &toml::Table) -> ConfigError {
    let prefix = format!("{}:", path.display());
    if e.message.starts_with("--set") {
        return e;
    }
    let e = if e.message.starts_with(&prefix) {
        e
    } else {
        e.map(|m| format!("{prefix} {m}"))
    };
    // a key inside an entry of an array of tables (`fluid[0].z`, from the reader): the entry
    let (key, entry) = match e.key.as_deref().and_then(|k| {
        let (name, rest) = k.split_once('[')?;
        let index: usize = rest.split(']').next()?.parse().ok()?;
        Some((name.to_string(), index + 1))
    }) {
        Some((name, index)) => (Some(name), Some(index)),
        None => (e.key.clone(), e.entry),
    };
    let Some(key) = key.filter(|k| table.contains_key(k)) else {
        return e;
    };
    let line = match entry {
        // an entry of an array of tables (`[[fluid]]`, `[[wall]]`): its header, a comment after
        // it or not
        Some(k) => {
            let header = format!("[[{key}]]");
            text.lines()
                .enumerate()
                .filter(|(_, l)| l.split('#').next().unwrap_or("").trim() == header)
                .nth(k.saturating_sub(1))
                .map(|(n, _)| n + 1)
        }
        None => text
            .lines()
            .position(|l| {
                l.trim_start()
                    .strip_prefix(key.as_str())
                    .is_some_and(|r| r.trim_start().starts_with('='))
            })
            .map(|n| n + 1),
    };
    match line {
        Some(n) => ConfigError {
            line: Some(n),
            ..e.map(|m| {
                format!(
                    "{} (line {n})",
                    m.replacen(&prefix, &format!("{}:{n}:", path.display()), 1)
                )
            })
        },
        None => e,
    }
}

/// True if the length `v` is a whole number (≥ 1) of particle spacings `dx` (to 1e-6 of a
/// spacing per spacing: the rounding of decimal inputs).
pub(crate) fn is_whole_spacings(v: f64, dx: f64) -> bool {
    let n = v / dx;
    (n - n.round()).abs() <= 1e-6 * n.max(1.0) && n.round() >= 1.0
}

/// `v` (the value of `key`, a length of the fluid) must be a whole number of particle
/// spacings `dx`, at least one: the lattice would otherwise round it silently, and the case's
/// walls or analytic reference would not be those of the particles.
pub(crate) fn whole_spacings<T: CaseSettings>(
    key: &str,
    v: f64,
    dx: f64,
    resolution: u32,
) -> Result<(), ConfigError> {
    if is_whole_spacings(v, dx) {
        return Ok(());
    }
    let n = v / dx;
    // (printed to 10 significant digits: 0.6, not 0.6000000000000001)
    let show = |x: f64| format!("{}", format!("{x:.9e}").parse::<f64>().unwrap_or(x));
    let (lo, hi) = (show(n.floor() * dx), show((n.floor() + 1.0) * dx));
    let eg = if n < 1.0 { hi } else { format!("{lo} or {hi}") };
    key_err(
        key,
        format!(
            "invalid value for `{key}`: {v} is {n:.4} particle spacings at resolution \
             {resolution} (Δx = {dx}) (allowed: {}, a whole number of spacings, at least one: \
             e.g. {eg}, or another resolution)",
            allowed::<T>(key),
        ),
    )
}

/// Range checks shared by the cases.
pub(crate) fn positive<T: CaseSettings>(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        key_err(
            key,
            format!(
                "invalid value for `{key}`: {v} (allowed: {})",
                allowed::<T>(key)
            ),
        )
    }
}

pub(crate) fn nonneg<T: CaseSettings>(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        key_err(
            key,
            format!(
                "invalid value for `{key}`: {v} (allowed: {})",
                allowed::<T>(key)
            ),
        )
    }
}

pub(crate) fn within<T: CaseSettings>(
    key: &str,
    v: f64,
    lo: f64,
    hi: f64,
) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        key_err(
            key,
            format!(
                "invalid value for `{key}`: {v} (allowed: {})",
                allowed::<T>(key)
            ),
        )
    }
}

pub(crate) fn check_case<T: CaseSettings>(case: &str) -> Result<(), ConfigError> {
    if case == T::NAME {
        Ok(())
    } else {
        key_err(
            "case",
            format!(
                "invalid value for `case`: \"{case}\" (allowed: {})",
                allowed::<T>("case")
            ),
        )
    }
}

/// The numerics keys of every case (`NUMERICS_KEYS`), declared once: the scheme and its
/// parameters, the integrator and the time step, the density scale and the smoothing length, the
/// outputs' cadence. A case's configuration holds them in its field `numerics`, in the same TOML
/// table as its own keys (flattened when written; read by [`from_table`], which gives them to
/// this struct and the other keys to the case's, each with strict unknown-key errors). The
/// defaults are those of every case; `cfl`'s is the case's ([`NumericsKeys::resolved`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NumericsKeys {
    pub rho0: f64,
    pub h_over_dx: f64,
    pub scheme: SchemeKind,
    pub delta: f64,
    pub alpha: f64,
    pub mu: f64,
    pub integrator: IntegratorKind,
    /// Default: the case's (RK4: 2 for the drop as in the paper, 0.5 for the impact, …; the
    /// symplectic scheme at most 1.5, stable below ~1.76).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    pub threads: usize,
    pub energy_every: u64,
    pub skin_over_h: f64,
    pub neighbour_list: ListMode,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub snapshot_every: Option<f64>,
    /// Default: the case's (Monaghan's but in the viscous benchmarks).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscous_form: Option<crate::scheme::ViscousForm>,
    /// Default: the case's (odd but in the channels).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_slip_images: Option<crate::boundary::mirror::NoSlipImages>,
}

impl Default for NumericsKeys {
    fn default() -> Self {
        Self {
            rho0: 1.0,
            h_over_dx: 2.0,
            scheme: SchemeKind::Delta,
            delta: 0.1,
            alpha: 0.01,
            mu: 0.0,
            integrator: IntegratorKind::Rk4,
            cfl: None,
            dt: None,
            threads: 0,
            energy_every: 10,
            skin_over_h: 0.3,
            neighbour_list: ListMode::Fast,
            checkpoint_every: None,
            snapshot_every: None,
            viscous_form: None,
            no_slip_images: None,
        }
    }
}

impl NumericsKeys {
    /// The numerics of a run, with `default_cfl` where no `cfl` is set.
    pub fn resolved(&self, default_cfl: f64) -> Numerics {
        Numerics {
            scheme: self.scheme,
            delta: self.delta,
            alpha: self.alpha,
            mu: self.mu,
            integrator: self.integrator,
            cfl: self.cfl.unwrap_or(default_cfl),
            dt: self.dt,
            threads: self.threads,
            energy_every: self.energy_every,
            skin_over_h: self.skin_over_h,
            neighbour_list: self.neighbour_list,
            h_over_dx: self.h_over_dx,
            rho0: self.rho0,
            checkpoint_every: self.checkpoint_every,
            snapshot_every: self.snapshot_every,
            viscous_form: self.viscous_form,
            no_slip_images: self.no_slip_images,
        }
    }

    /// Check the keys, and resolve `cfl` (the case's default per integrator).
    pub(crate) fn validate<T: CaseSettings>(
        &mut self,
        default_cfl_rk4: f64,
    ) -> Result<(), ConfigError> {
        let cfl =
            validate_numerics::<T>(&self.resolved(default_cfl_rk4), self.cfl, default_cfl_rk4)?;
        self.cfl = Some(cfl);
        Ok(())
    }
}

/// The numerics of a run (the keys of `NUMERICS_KEYS`), shared by every case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Numerics {
    pub scheme: SchemeKind,
    pub delta: f64,
    pub alpha: f64,
    pub mu: f64,
    pub integrator: IntegratorKind,
    pub cfl: f64,
    pub dt: Option<f64>,
    pub threads: usize,
    pub energy_every: u64,
    pub skin_over_h: f64,
    pub neighbour_list: ListMode,
    pub h_over_dx: f64,
    pub rho0: f64,
    pub checkpoint_every: Option<f64>,
    pub snapshot_every: Option<f64>,
    /// None: the case's default.
    pub viscous_form: Option<crate::scheme::ViscousForm>,
    /// None: the case's default (the odd rule but in the channels).
    pub no_slip_images: Option<crate::boundary::mirror::NoSlipImages>,
}

/// Check the numerics keys of a case; returns the resolved CFL (default per integrator).
#[allow(clippy::too_many_arguments)]
fn validate_numerics<T: CaseSettings>(
    n: &Numerics,
    cfl: Option<f64>,
    default_cfl_rk4: f64,
) -> Result<f64, ConfigError> {
    positive::<T>("rho0", n.rho0)?;
    within::<T>("h_over_dx", n.h_over_dx, 1.0, 4.0)?;
    nonneg::<T>("delta", n.delta)?;
    nonneg::<T>("alpha", n.alpha)?;
    nonneg::<T>("mu", n.mu)?;
    within::<T>("skin_over_h", n.skin_over_h, 0.0, 2.0)?;
    if n.energy_every < 1 {
        return key_err(
            "energy_every",
            format!(
                "invalid value for `energy_every`: 0 (allowed: {})",
                allowed::<T>("energy_every")
            ),
        );
    }
    if let Some(dt) = n.dt {
        positive::<T>("dt", dt)?;
    }
    if let Some(c) = n.checkpoint_every {
        positive::<T>("checkpoint_every", c)?;
    }
    if let Some(c) = n.snapshot_every {
        positive::<T>("snapshot_every", c)?;
    }
    let cfl = cfl.unwrap_or(match n.integrator {
        IntegratorKind::Rk4 => default_cfl_rk4,
        IntegratorKind::Symplectic => default_cfl_rk4.min(1.5),
    });
    if !(cfl.is_finite() && cfl > 0.0 && cfl <= 10.0) {
        return key_err(
            "cfl",
            format!(
                "invalid value for `cfl`: {cfl} (allowed: {})",
                allowed::<T>("cfl")
            ),
        );
    }
    Ok(cfl)
}

/// Case files larger than this are refused (a case is a few hundred bytes).
pub const MAX_CASE_FILE: u64 = 1 << 20;

/// Read a case file of at most [`MAX_CASE_FILE`] bytes (also from a device or a pipe, which
/// report no length: read at most one byte more than allowed).
/// What is wrong with `path` if it is a symbolic link that leads nowhere: a dangling link (its
/// target, which does not exist) or a loop of links; None otherwise.
pub fn broken_link(path: &Path) -> Option<String> {
    let meta = path.symlink_metadata().ok()?;
    if !meta.file_type().is_symlink() {
        return None;
    }
    match std::fs::metadata(path) {
        Ok(_) => None,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let target = std::fs::read_link(path)
                .map(|t| t.display().to_string())
                .unwrap_or_else(|_| "?".into());
            Some(format!(
                "a symbolic link to {target}, which does not exist (a dangling link): point it \
                 at an existing file or remove it"
            ))
        }
        Err(_) => Some(
            "a loop of symbolic links (the link leads back to itself): point it at an existing \
             file or remove it"
                .into(),
        ),
    }
}

pub(crate) fn read_bounded(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let cannot = |e: std::io::Error| {
        ConfigError::new(format!("cannot read case file {}: {e}", path.display()))
    };
    if let Some(why) = broken_link(path) {
        return err(format!("case file {}: {why}", path.display()));
    }
    // (opening a FIFO would wait for a writer forever; a device never ends)
    let meta = std::fs::metadata(path).map_err(cannot)?;
    if !meta.is_file() {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        let what = if meta.is_dir() {
            "a directory"
        } else if t.is_fifo() {
            "a FIFO (named pipe)"
        } else if t.is_socket() {
            "a socket"
        } else {
            "a device"
        };
        return err(format!(
            "case file {}: {what}, not a regular file: not a case file (write the case to a \
             file and pass its path)",
            path.display()
        ));
    }
    let f = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::new();
    f.take(MAX_CASE_FILE + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_CASE_FILE {
        return err(format!(
            "case file {}: larger than {} bytes: not a case file",
            path.display(),
            MAX_CASE_FILE
        ));
    }
    String::from_utf8(bytes)
        .map_err(|_| ConfigError::new(format!("case file {}: not UTF-8 text", path.display())))
}
