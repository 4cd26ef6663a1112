//! Case configuration: built-in names or TOML files, `--set key=value` overrides, validation.
//!
//! Raw input becomes a validated [`CaseConfig`] once, here, at the edge: unknown keys, wrong types
//! and out-of-range values are rejected with the source (file or `--set`), the key and what is
//! allowed. [`CaseSettings::validated`] fills every default so `--print-config` shows exactly what
//! runs.

use crate::cases::gravity::{GravityCase, GravityGeometry};
use crate::integrate::IntegratorKind;
use crate::walls::Slip;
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
    fn at(key: &str, message: impl Into<String>) -> Self {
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

fn err<T>(msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::new(msg))
}

/// An error about entry `entry` (from 1) of the array of tables `key`.
fn entry_err<T>(key: &str, entry: usize, msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::at_entry(key, entry, msg))
}

/// An error about `key`.
fn key_err<T>(key: &str, msg: impl Into<String>) -> Result<T, ConfigError> {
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

/// The built-in cases: name and one-line description.
pub const BUILTIN_CASES: &[(&str, &str)] = &[
    (
        "oscillating_drop",
        "2D drop under a central force -B²r oscillating as an ellipse (paper Sec. V), analytic a(t)",
    ),
    (
        "patch_impact",
        "2D impact of two fluid patches at ±U (paper Sec. VI), analytic incompressible energy loss",
    ),
    (
        "oscillating_drop_3d",
        "3D drop under a central force -B²r oscillating as an ellipsoid (our extension), analytic semi-axes",
    ),
    (
        "patch_impact_3d",
        "3D impact of two fluid boxes at ±U (our extension), analytic incompressible energy loss",
    ),
    (
        "hydrostatic_tank",
        "2D tank at rest under gravity (walls by mirror images), exact hydrostatic p(y)",
    ),
    (
        "standing_wave",
        "2D standing wave in a tank of length 2H, linear theory ω and Lamb's viscous decay",
    ),
    (
        "dam_break",
        "2D dam break on a dry floor, front position against Martin & Moyce (1952)",
    ),
    (
        "dam_break_wall",
        "2D dam break against a wall (Zhou et al. 1999), the P1 and P2 wall pressures",
    ),
];

/// The numerics keys every case shares, with the values they allow.
const NUMERICS_KEYS: &[(&str, &str)] = &[
    ("scheme", "one of \"standard\", \"delta\", \"alpha\""),
    ("delta", "a number >= 0"),
    ("alpha", "a number >= 0"),
    ("mu", "a number >= 0 (dynamic viscosity)"),
    ("integrator", "one of \"rk4\", \"symplectic\""),
    ("cfl", "a number in (0, 10]"),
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
    ("h_over_dx", "a number in [1, 4]"),
    ("rho0", "a number > 0"),
    (
        "checkpoint_every",
        "a number > 0 (simulated time between checkpoints)",
    ),
    (
        "snapshot_every",
        "a number > 0 (simulated time between ParaView snapshots)",
    ),
];

/// Every key of the drop case with the values it allows (used in all error messages).
const DROP_KEYS: &[(&str, &str)] = &[
    ("case", "\"oscillating_drop\""),
    ("R", "a number > 0 (drop radius)"),
    ("B", "a number > 0 (central force −B²r)"),
    ("A0", "a number > 0 (initial strain rate)"),
    ("c0_factor", "a number > 0 (c0 = c0_factor·A0·R)"),
    ("resolution", "an integer in [2, 4000] (R/Δx)"),
    ("periods", "a number > 0 (not together with t_end)"),
    ("t_end", "a number > 0 (not together with periods)"),
];

/// Every key of the 3D drop: the 2D drop's (A0 along z).
const DROP3D_KEYS: &[(&str, &str)] = &[
    ("case", "\"oscillating_drop_3d\""),
    ("R", "a number > 0 (sphere radius)"),
    ("B", "a number > 0 (central force −B²r)"),
    (
        "A0",
        "a number > 0 (initial strain rate along z; −A0/2 along x and y)",
    ),
    ("c0_factor", "a number > 0 (c0 = c0_factor·A0·R)"),
    ("resolution", "an integer in [2, 400] (R/Δx)"),
    ("periods", "a number > 0 (not together with t_end)"),
    ("t_end", "a number > 0 (not together with periods)"),
];

/// Every key of the 3D impact: the 2D impact's plus the width W.
const IMPACT3D_KEYS: &[(&str, &str)] = &[
    ("case", "\"patch_impact_3d\""),
    ("L", "a number > 0 (box length along the impact)"),
    ("H", "a number > 0 (box height, y)"),
    ("W", "a number > 0 (box width, z)"),
    ("U", "a number > 0 (speed of each box)"),
    ("mach", "a number in (0, 0.3] (U/c0)"),
    ("resolution", "an integer in [2, 400] (L/Δx)"),
    ("t_end", "a number > 0 (physical time; default 3 L/U)"),
    (
        "wall",
        "true or false (true: ONE box against a free-slip wall at x = 0)",
    ),
];

/// The dimension of a paper case: its name, keys and default resolution in 2D and 3D (the
/// drop and the impact have the same keys in both, the 3D impact adds the width W).
pub trait CaseDim:
    Clone + Copy + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static
{
    const D: usize;
    const DROP_NAME: &'static str;
    const DROP_KEYS: &'static [(&'static str, &'static str)];
    const IMPACT_NAME: &'static str;
    const IMPACT_KEYS: &'static [(&'static str, &'static str)];
    /// The default resolution (R/Δx, L/Δx): 50 in 2D (the paper's lowest), 20 in 3D (34k
    /// drop particles, 16k impact particles: minutes on a laptop).
    const RESOLUTION: u32;
    /// The largest resolution accepted.
    const MAX_RESOLUTION: f64;
}

/// The plane (the paper's cases).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Two;

/// Space (our extension of the paper's cases).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Three;

impl CaseDim for Two {
    const D: usize = 2;
    const DROP_NAME: &'static str = "oscillating_drop";
    const DROP_KEYS: &'static [(&'static str, &'static str)] = DROP_KEYS;
    const IMPACT_NAME: &'static str = "patch_impact";
    const IMPACT_KEYS: &'static [(&'static str, &'static str)] = IMPACT_KEYS;
    const RESOLUTION: u32 = 50;
    const MAX_RESOLUTION: f64 = 4000.0;
}

impl CaseDim for Three {
    const D: usize = 3;
    const DROP_NAME: &'static str = "oscillating_drop_3d";
    const DROP_KEYS: &'static [(&'static str, &'static str)] = DROP3D_KEYS;
    const IMPACT_NAME: &'static str = "patch_impact_3d";
    const IMPACT_KEYS: &'static [(&'static str, &'static str)] = IMPACT3D_KEYS;
    const RESOLUTION: u32 = 20;
    const MAX_RESOLUTION: f64 = 400.0;
}

/// The 3D drop's configuration.
pub type Drop3dConfig = DropConfig<Three>;
/// The 3D impact's configuration.
pub type Impact3dConfig = ImpactConfig<Three>;

/// Every key of the impact case with the values it allows.
const IMPACT_KEYS: &[(&str, &str)] = &[
    ("case", "\"patch_impact\""),
    ("L", "a number > 0 (patch length along the impact)"),
    ("H", "a number > 0 (patch height)"),
    ("U", "a number > 0 (speed of each patch)"),
    ("mach", "a number in (0, 0.3] (U/c0)"),
    ("resolution", "an integer in [2, 4000] (L/Δx)"),
    ("t_end", "a number > 0 (physical time; default 3 L/U)"),
    (
        "wall",
        "true or false (true: ONE patch against a free-slip wall at x = 0)",
    ),
];

/// A case configuration type: its name, its keys, its validation.
pub trait CaseSettings: Sized + Serialize + serde::de::DeserializeOwned {
    const NAME: &'static str;
    const KEYS: &'static [(&'static str, &'static str)];
    /// Check every range and fill the defaults that depend on other keys.
    fn validated(self) -> Result<Self, ConfigError>;
    /// Its numerics keys (filled by [`from_table`]).
    fn numerics_mut(&mut self) -> &mut NumericsKeys;
}

fn allowed<T: CaseSettings>(key: &str) -> &'static str {
    T::KEYS
        .iter()
        .chain(NUMERICS_KEYS)
        .find(|(k, _)| *k == key)
        .map(|(_, a)| *a)
        .unwrap_or("")
}

fn known_keys<T: CaseSettings>() -> String {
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
fn describe_source(file: Option<&Path>) -> String {
    match file {
        Some(p) => format!("{}", p.display()),
        None => "the built-in case".into(),
    }
}

/// " (`key` is a key of CASE, …)" when other built-in cases have the key this one lacks.
fn key_of_other_cases(key: &str, this: &str) -> String {
    let owners: Vec<&str> = CASE_KEYS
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

/// Deserialize a case from a table with `overrides` applied; `file` names the source in errors.
pub fn from_table<T: CaseSettings>(
    mut table: toml::Table,
    overrides: &[(String, toml::Value)],
    file: Option<&Path>,
) -> Result<T, ConfigError> {
    for (k, v) in overrides {
        if !T::KEYS.iter().chain(NUMERICS_KEYS).any(|(key, _)| key == k) {
            return key_err(
                k,
                format!(
                    "--set {k}: unknown key for case {}{}{} (known keys: {})",
                    T::NAME,
                    key_of_other_cases(k, T::NAME),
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
    let mut cfg: T = deserialize::<T, T>(table, &from_set, file)?;
    *cfg.numerics_mut() = deserialize::<NumericsKeys, T>(numerics, &from_set, file)?;
    // a range error of a key given with --set says so
    cfg.validated().map_err(|e| match e.key.clone() {
        Some(key) if from_set.contains(&key.as_str()) && !e.message.starts_with("--set") => {
            e.map(|m| format!("--set {key}: {m}"))
        }
        _ => e,
    })
}

/// Deserialize `table` as a `U` (the keys of case `T`, or its numerics), naming the source
/// (`file` or `--set`), the key and what is allowed in the error.
fn deserialize<U: serde::de::DeserializeOwned, T: CaseSettings>(
    table: toml::Table,
    from_set: &[&str],
    file: Option<&Path>,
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
                key_of_other_cases(&key, T::NAME),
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
fn locate(e: ConfigError, path: &Path, text: &str, table: &toml::Table) -> ConfigError {
    let prefix = format!("{}:", path.display());
    if e.message.starts_with("--set") {
        return e;
    }
    let e = if e.message.starts_with(&prefix) {
        e
    } else {
        e.map(|m| format!("{prefix} {m}"))
    };
    let Some(key) = e.key.clone().filter(|k| table.contains_key(k)) else {
        return e;
    };
    let line = match e.entry {
        // an entry of an array of tables (`[[fluid]]`, `[[wall]]`): its header
        Some(k) => {
            let header = format!("[[{key}]]");
            text.lines()
                .enumerate()
                .filter(|(_, l)| l.trim() == header)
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

/// Range checks shared by the cases.
fn positive<T: CaseSettings>(key: &str, v: f64) -> Result<(), ConfigError> {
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

fn nonneg<T: CaseSettings>(key: &str, v: f64) -> Result<(), ConfigError> {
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

fn within<T: CaseSettings>(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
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

fn check_case<T: CaseSettings>(case: &str) -> Result<(), ConfigError> {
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

/// The numerics keys of every case ([`NUMERICS_KEYS`]), declared once: the scheme and its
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub snapshot_every: Option<f64>,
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
            checkpoint_every: None,
            snapshot_every: None,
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
            h_over_dx: self.h_over_dx,
            rho0: self.rho0,
            checkpoint_every: self.checkpoint_every,
            snapshot_every: self.snapshot_every,
        }
    }

    /// Check the keys, and resolve `cfl` (the case's default per integrator).
    fn validate<T: CaseSettings>(&mut self, default_cfl_rk4: f64) -> Result<(), ConfigError> {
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
    pub h_over_dx: f64,
    pub rho0: f64,
    pub checkpoint_every: Option<f64>,
    pub snapshot_every: Option<f64>,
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

/// The oscillating-drop case (docs/physics.md §6) with the numerics of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct DropConfig<K: CaseDim = Two> {
    pub case: String,
    #[serde(rename = "R")]
    pub r: f64,
    #[serde(rename = "B")]
    pub b: f64,
    #[serde(rename = "A0")]
    pub a0: f64,
    pub c0_factor: f64,
    pub resolution: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub periods: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
    #[serde(skip)]
    pub dim: std::marker::PhantomData<K>,
}

impl<K: CaseDim> Default for DropConfig<K> {
    fn default() -> Self {
        Self {
            case: K::DROP_NAME.into(),
            r: 1.0,
            b: 1.0,
            a0: 1.0,
            c0_factor: 15.0,
            resolution: K::RESOLUTION,
            periods: None,
            t_end: None,
            dim: std::marker::PhantomData,
            numerics: NumericsKeys::default(),
        }
    }
}

impl<K: CaseDim> CaseSettings for DropConfig<K> {
    const NAME: &'static str = K::DROP_NAME;
    const KEYS: &'static [(&'static str, &'static str)] = K::DROP_KEYS;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T<K> = DropConfig<K>;
        check_case::<T<K>>(&self.case)?;
        positive::<T<K>>("R", self.r)?;
        positive::<T<K>>("B", self.b)?;
        positive::<T<K>>("A0", self.a0)?;
        positive::<T<K>>("c0_factor", self.c0_factor)?;
        within::<T<K>>("resolution", self.resolution as f64, 2.0, K::MAX_RESOLUTION)?;
        match (self.periods, self.t_end) {
            (Some(_), Some(_)) => {
                return key_err(
                    "periods",
                    "`periods` and `t_end` both given: choose one (allowed: \
                     periods = a number > 0, or t_end = a number > 0)",
                );
            }
            (Some(p), None) => positive::<T<K>>("periods", p)?,
            (None, Some(t)) => positive::<T<K>>("t_end", t)?,
            (None, None) => self.periods = Some(12.0),
        }
        self.numerics.validate::<T<K>>(2.0)?;
        Ok(self)
    }
}

impl<K: CaseDim> DropConfig<K> {
    pub fn c0(&self) -> f64 {
        self.c0_factor * self.a0 * self.r
    }

    pub fn numerics(&self) -> Numerics {
        self.numerics.resolved(2.0)
    }
}

/// The impact of two fluid patches (docs/physics.md §7) with the numerics of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct ImpactConfig<K: CaseDim = Two> {
    pub case: String,
    #[serde(rename = "L")]
    pub l: f64,
    #[serde(rename = "H")]
    pub h: f64,
    /// The boxes' width (3D only; 1 by default there).
    #[serde(rename = "W", skip_serializing_if = "Option::is_none")]
    pub w: Option<f64>,
    #[serde(rename = "U")]
    pub u: f64,
    pub mach: f64,
    /// One patch (x > 0, at −U) against a free-slip wall at x = 0: the mirror image of the
    /// two-patch run.
    pub wall: bool,
    pub resolution: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
    #[serde(skip)]
    pub dim: std::marker::PhantomData<K>,
}

impl<K: CaseDim> Default for ImpactConfig<K> {
    fn default() -> Self {
        Self {
            case: K::IMPACT_NAME.into(),
            l: 1.0,
            h: 1.0,
            w: None,
            u: 1.0,
            mach: 0.01,
            wall: false,
            resolution: K::RESOLUTION,
            t_end: None,
            dim: std::marker::PhantomData,
            numerics: NumericsKeys::default(),
        }
    }
}

impl<K: CaseDim> CaseSettings for ImpactConfig<K> {
    const NAME: &'static str = K::IMPACT_NAME;
    const KEYS: &'static [(&'static str, &'static str)] = K::IMPACT_KEYS;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T<K> = ImpactConfig<K>;
        check_case::<T<K>>(&self.case)?;
        positive::<T<K>>("L", self.l)?;
        positive::<T<K>>("H", self.h)?;
        positive::<T<K>>("U", self.u)?;
        if !(self.mach > 0.0 && self.mach <= 0.3) {
            return key_err(
                "mach",
                format!(
                    "invalid value for `mach`: {} (allowed: {})",
                    self.mach,
                    allowed::<T<K>>("mach")
                ),
            );
        }
        within::<T<K>>("resolution", self.resolution as f64, 2.0, K::MAX_RESOLUTION)?;
        match (K::D, self.w) {
            (2, Some(_)) => {
                return key_err(
                    "W",
                    format!(
                        "unknown key `W` in {}: the width is a key of patch_impact_3d (known keys: {})",
                        K::IMPACT_NAME,
                        known_keys::<T<K>>()
                    ),
                );
            }
            (2, None) => {}
            (_, w) => {
                let w = w.unwrap_or(1.0);
                positive::<T<K>>("W", w)?;
                self.w = Some(w);
            }
        }
        let t_end = self.t_end.unwrap_or(3.0 * self.l / self.u);
        positive::<T<K>>("t_end", t_end)?;
        self.t_end = Some(t_end);
        self.numerics.validate::<T<K>>(0.5)?;
        Ok(self)
    }
}

impl<K: CaseDim> ImpactConfig<K> {
    pub fn c0(&self) -> f64 {
        self.u / self.mach
    }

    pub fn numerics(&self) -> Numerics {
        self.numerics.resolved(0.5)
    }
}

/// One gravity case with walls (docs/physics.md §10): its name, its keys and defaults.
pub trait GravityKind:
    Clone + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static
{
    const NAME: &'static str;
    const KEYS: &'static [(&'static str, &'static str)];
    const CASE: GravityCase;
    /// c0_factor's default (10 for the tank and the wave, 20 for dam breaks).
    const C0_FACTOR: f64;
    /// The default end time in units of the case's time unit.
    const T_END_UNITS: f64;
    /// The default CFL number of RK4 (2, the paper's; 0.5 for the wall impact, where CFL = 2
    /// loses 1.3% of E_tot at H/Δx = 40 and 4% at 80, against 1.5e-5 at 0.5).
    const CFL: f64;
    /// Fill the geometry keys' defaults.
    fn defaults(c: &mut GravityConfig<Self>);
}

macro_rules! gravity_kind {
    ($ty:ident, $name:literal, $case:expr, $c0:expr, $tend:expr, $cfl:expr, [$($k:literal => $a:literal),* $(,)?], |$c:ident| $defaults:block) => {
        #[derive(Clone, Copy, Debug, PartialEq, Default)]
        pub struct $ty;
        impl GravityKind for $ty {
            const NAME: &'static str = $name;
            const KEYS: &'static [(&'static str, &'static str)] = &[
                ("case", concat!("\"", $name, "\"")),
                $(($k, $a),)*
                (
                    "resolution",
                    "an integer in [2, 4000] (the case's reference length over Δx)",
                ),
                ("g", "a number > 0 (gravity, pointing −y)"),
                ("c0_factor", "a number > 0 (c0 = c0_factor·√(g·depth))"),
                ("nu", "a number >= 0 (kinematic viscosity; μ = mu + ρ0ν)"),
                ("slip", "one of \"free\", \"no\" (the walls' condition)"),
                ("t_end", "a number > 0 (physical time)"),
            ];
            const CASE: GravityCase = $case;
            const C0_FACTOR: f64 = $c0;
            const T_END_UNITS: f64 = $tend;
            const CFL: f64 = $cfl;
            fn defaults($c: &mut GravityConfig<Self>) $defaults
        }
    };
}

gravity_kind!(TankKind, "hydrostatic_tank", GravityCase::HydrostaticTank, 10.0, 20.0, 2.0,
["H" => "a number > 0 (depth)", "width" => "a number > 0 (tank width)"],
|c| {
    c.big_h.get_or_insert(1.0);
    c.width.get_or_insert(2.0);
});
gravity_kind!(WaveKind, "standing_wave", GravityCase::StandingWave, 10.0, 3.0, 2.0,
["H" => "a number > 0 (depth; the tank is 2H long)",
 "epsilon" => "a number in (0, 0.5] (2A/H, the wave's steepness)"],
|c| {
    c.big_h.get_or_insert(1.0);
    c.epsilon.get_or_insert(0.1);
});
gravity_kind!(DamKind, "dam_break", GravityCase::DamBreak, 20.0, 3.0, 2.0,
["column_width" => "a number > 0 (a; resolution = a/Δx)",
 "column_height" => "a number > 0 (2 for Martin & Moyce's n² = 2)",
 "tank_length" => "a number > column_width"],
|c| {
    c.column_width.get_or_insert(1.0);
    c.column_height.get_or_insert(2.0);
    c.tank_length.get_or_insert(8.0);
});
gravity_kind!(DamWallKind, "dam_break_wall", GravityCase::DamBreakWall, 20.0, 8.0, 0.5,
["H" => "a number > 0 (column height; the column is 2H wide, the tank 5.366H long)"],
|c| {
    c.big_h.get_or_insert(1.0);
});

/// A gravity case with walls (docs/physics.md §10) and the numerics of the run. The geometry
/// keys a case does not have are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct GravityConfig<K: GravityKind> {
    pub case: String,
    #[serde(rename = "H", skip_serializing_if = "Option::is_none")]
    pub big_h: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub column_width: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub column_height: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tank_length: Option<f64>,
    pub resolution: u32,
    pub g: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c0_factor: Option<f64>,
    pub nu: f64,
    pub slip: Slip,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    #[serde(skip)]
    kind: std::marker::PhantomData<K>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
}

impl<K: GravityKind> Default for GravityConfig<K> {
    fn default() -> Self {
        Self {
            case: K::NAME.into(),
            big_h: None,
            width: None,
            epsilon: None,
            column_width: None,
            column_height: None,
            tank_length: None,
            resolution: 40,
            g: 1.0,
            c0_factor: None,
            nu: 0.0,
            slip: Slip::Free,
            t_end: None,
            kind: std::marker::PhantomData,
            numerics: NumericsKeys::default(),
        }
    }
}

impl<K: GravityKind> CaseSettings for GravityConfig<K> {
    const NAME: &'static str = K::NAME;
    const KEYS: &'static [(&'static str, &'static str)] = K::KEYS;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        check_case::<Self>(&self.case)?;
        // a geometry key of another gravity case is an unknown key here
        for (key, set) in [
            ("H", self.big_h.is_some()),
            ("width", self.width.is_some()),
            ("epsilon", self.epsilon.is_some()),
            ("column_width", self.column_width.is_some()),
            ("column_height", self.column_height.is_some()),
            ("tank_length", self.tank_length.is_some()),
        ] {
            if set && !K::KEYS.iter().any(|(k, _)| *k == key) {
                return key_err(
                    key,
                    format!(
                        "unknown key `{key}` for case {} (known keys: {})",
                        K::NAME,
                        known_keys::<Self>()
                    ),
                );
            }
        }
        K::defaults(&mut self);
        for (key, v) in [
            ("H", self.big_h),
            ("width", self.width),
            ("column_width", self.column_width),
            ("column_height", self.column_height),
            ("tank_length", self.tank_length),
        ] {
            if let Some(v) = v {
                positive::<Self>(key, v)?;
            }
        }
        if let Some(e) = self.epsilon
            && !(e > 0.0 && e <= 0.5)
        {
            return key_err(
                "epsilon",
                format!(
                    "invalid value for `epsilon`: {e} (allowed: {})",
                    allowed::<Self>("epsilon")
                ),
            );
        }
        if let (Some(a), Some(l)) = (self.column_width, self.tank_length)
            && l <= a
        {
            return key_err(
                "tank_length",
                format!(
                    "invalid value for `tank_length`: {l} (allowed: {}; the column is {a} wide)",
                    allowed::<Self>("tank_length")
                ),
            );
        }
        within::<Self>("resolution", self.resolution as f64, 2.0, 4000.0)?;
        positive::<Self>("g", self.g)?;
        let c0f = *self.c0_factor.get_or_insert(K::C0_FACTOR);
        positive::<Self>("c0_factor", c0f)?;
        nonneg::<Self>("nu", self.nu)?;
        let t_end = *self.t_end.get_or_insert(K::T_END_UNITS * self.time_unit());
        positive::<Self>("t_end", t_end)?;
        self.numerics.validate::<Self>(K::CFL)?;
        Ok(self)
    }
}

impl<K: GravityKind> GravityConfig<K> {
    /// The reference length of `resolution` (H, or the column width a of the dam break).
    pub fn length(&self) -> f64 {
        match K::CASE {
            GravityCase::DamBreak => self.column_width.unwrap_or(1.0),
            _ => self.big_h.unwrap_or(1.0),
        }
    }

    /// The still-water depth of c0 = c0_factor·√(g·depth): the column height.
    pub fn depth(&self) -> f64 {
        match K::CASE {
            GravityCase::DamBreak => self.column_height.unwrap_or(2.0),
            _ => self.big_h.unwrap_or(1.0),
        }
    }

    /// The time unit of the figures: √(H/g) (tank, wave, wall impact) or √(a/(2g)) (Martin
    /// & Moyce's T = t√(2g/a)).
    pub fn time_unit(&self) -> f64 {
        match K::CASE {
            GravityCase::DamBreak => (self.length() / (2.0 * self.g)).sqrt(),
            _ => (self.length() / self.g).sqrt(),
        }
    }

    pub fn c0(&self) -> f64 {
        self.c0_factor.unwrap_or(K::C0_FACTOR) * (self.g * self.depth()).sqrt()
    }

    pub fn numerics(&self) -> Numerics {
        let mut n = self.numerics.resolved(K::CFL);
        n.mu = self.numerics.mu + self.numerics.rho0 * self.nu;
        n
    }

    /// Steps of the run, estimated from the CFL bound with the free-fall speed √(2g·depth).
    pub fn estimated_steps(&self) -> f64 {
        let geo = self.geometry();
        let h = self.numerics.h_over_dx * geo.dx;
        let speed = self.c0() + (2.0 * self.g * self.depth()).sqrt();
        self.t_end.unwrap_or(1.0) / (self.numerics.cfl.unwrap_or(2.0) * h / speed)
    }

    pub fn estimated_particles(&self) -> f64 {
        let geo = self.geometry();
        (geo.nx() * geo.ny()) as f64
    }

    /// The geometry of the run.
    pub fn geometry(&self) -> GravityGeometry {
        let dx = self.length() / self.resolution as f64;
        let hh = self.big_h.unwrap_or(1.0);
        let (width, height, tank_length) = match K::CASE {
            GravityCase::HydrostaticTank => {
                (self.width.unwrap_or(2.0), hh, self.width.unwrap_or(2.0))
            }
            GravityCase::StandingWave => (2.0 * hh, hh, 2.0 * hh),
            GravityCase::DamBreak => (self.length(), self.depth(), self.tank_length.unwrap_or(8.0)),
            GravityCase::DamBreakWall => (2.0 * hh, hh, 5.366 * hh),
        };
        GravityGeometry {
            case: K::CASE,
            dx,
            width,
            height,
            tank_length,
            g: self.g,
            rho0: self.numerics.rho0,
            c0: self.c0(),
            slip: self.slip,
            epsilon: self.epsilon.unwrap_or(0.0),
        }
    }
}

/// Every key of the user-defined `tank` case.
const TANK_KEYS: &[(&str, &str)] = &[
    ("case", "\"tank\""),
    ("dx", "a number > 0 (particle spacing)"),
    ("gravity", "a vector [gx, gy] (default [0, -1])"),
    (
        "c0",
        "a number > 0 (sound speed; default 10·√(|g|·depth), depth = the highest surface)",
    ),
    ("nu", "a number >= 0 (kinematic viscosity; μ = mu + ρ0ν)"),
    ("t_end", "a number > 0"),
    (
        "fluid",
        "[[fluid]] blocks: x = [x0, x1], y = [y0, y1], surface (default y1), velocity",
    ),
    (
        "wall",
        "[[wall]] planes: normal = [nx, ny] (± a unit axis, pointing into the wall), at, slip",
    ),
    (
        "probe",
        "[[probe]] pressure points: name, at = [x, y] (a Shepard average over fluid and images)",
    ),
    ("gauge", "[[gauge]] free-surface gauges: name, x"),
];

/// A fluid block of the `tank` case: a box filled on the lattice (i+½)dx from its corner, at
/// rest or moving, with the hydrostatic pressure below `surface`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidBlock {
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// The free-surface height of the hydrostatic pressure (default: the block's top).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<f64>,
    #[serde(default)]
    pub velocity: [f64; 2],
}

/// A wall of the `tank` case: a plane through `at` (its coordinate on the normal's axis) with
/// the unit normal pointing into the wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    pub normal: [f64; 2],
    pub at: f64,
    #[serde(default = "free_slip")]
    pub slip: Slip,
}

fn free_slip() -> Slip {
    Slip::Free
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    pub name: String,
    pub at: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeSpec {
    pub name: String,
    pub x: f64,
}

/// A tank the user describes (docs/physics.md §9–10): fluid blocks, walls, gravity, probes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TankConfig {
    pub case: String,
    pub dx: f64,
    pub gravity: [f64; 2],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c0: Option<f64>,
    pub nu: f64,
    pub t_end: f64,
    pub fluid: Vec<FluidBlock>,
    pub wall: Vec<WallSpec>,
    pub probe: Vec<ProbeSpec>,
    pub gauge: Vec<GaugeSpec>,
    /// The numerics keys (declared once, in [`NumericsKeys`]; the same TOML table).
    #[serde(flatten, skip_deserializing)]
    pub numerics: NumericsKeys,
}

impl Default for TankConfig {
    fn default() -> Self {
        Self {
            case: "tank".into(),
            dx: 0.05,
            gravity: [0.0, -1.0],
            c0: None,
            nu: 0.0,
            t_end: 1.0,
            fluid: Vec::new(),
            wall: Vec::new(),
            probe: Vec::new(),
            gauge: Vec::new(),
            numerics: NumericsKeys::default(),
        }
    }
}

impl CaseSettings for TankConfig {
    const NAME: &'static str = "tank";
    const KEYS: &'static [(&'static str, &'static str)] = TANK_KEYS;

    fn numerics_mut(&mut self) -> &mut NumericsKeys {
        &mut self.numerics
    }

    fn validated(mut self) -> Result<Self, ConfigError> {
        type T = TankConfig;
        check_case::<T>(&self.case)?;
        positive::<T>("dx", self.dx)?;
        positive::<T>("t_end", self.t_end)?;
        nonneg::<T>("nu", self.nu)?;
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return key_err(
                "gravity",
                "invalid value for `gravity`: not finite (allowed: a vector [gx, gy])",
            );
        }
        if self.fluid.is_empty() {
            return err(
                "no [[fluid]] block: a tank needs fluid (allowed: [[fluid]] with x = \
                 [x0, x1], y = [y0, y1])",
            );
        }
        let walls = self.walls()?;
        for (k, b) in self.fluid.iter().enumerate() {
            let n = k + 1;
            let finite = b.x.iter().chain(&b.y).all(|v| v.is_finite());
            if !(b.x[0] < b.x[1] && b.y[0] < b.y[1] && finite) {
                return entry_err(
                    "fluid",
                    n,
                    format!(
                        "invalid value for `fluid` block {n}: x = {:?}, y = {:?} (allowed: x0 < x1, \
                     y0 < y1)",
                        b.x, b.y
                    ),
                );
            }
            if b.x[1] - b.x[0] < self.dx || b.y[1] - b.y[0] < self.dx {
                return entry_err(
                    "fluid",
                    n,
                    format!(
                        "invalid value for `fluid` block {n}: smaller than dx = {} (allowed: at least \
                     one particle spacing per side)",
                        self.dx
                    ),
                );
            }
            for (w, wall) in walls.walls.iter().enumerate() {
                for x in [b.x[0], b.x[1]] {
                    for y in [b.y[0], b.y[1]] {
                        if wall.distance(&[x, y]) < -1e-12 * self.dx {
                            return entry_err(
                                "fluid",
                                n,
                                format!(
                                    "invalid value for `fluid` block {n}: its corner ({x}, {y}) is \
                                 behind `wall` {} (allowed: fluid on the open side of every wall)",
                                    w + 1
                                ),
                            );
                        }
                    }
                }
            }
            for (m, o) in self.fluid.iter().enumerate().skip(k + 1) {
                let overlap =
                    b.x[0] < o.x[1] && o.x[0] < b.x[1] && b.y[0] < o.y[1] && o.y[0] < b.y[1];
                if overlap {
                    return entry_err(
                        "fluid",
                        n,
                        format!(
                            "invalid value for `fluid` blocks {n} and {}: they overlap (allowed: \
                         disjoint blocks)",
                            m + 1
                        ),
                    );
                }
            }
        }
        let c0 = *self.c0.get_or_insert_with(|| {
            let g = (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt();
            let depth = self
                .fluid
                .iter()
                .map(|b| b.surface.unwrap_or(b.y[1]) - b.y[0])
                .fold(0.0, f64::max);
            10.0 * (g * depth).sqrt().max(1e-12)
        });
        positive::<T>("c0", c0)?;
        self.numerics.validate::<T>(2.0)?;
        Ok(self)
    }
}

impl TankConfig {
    /// The depth of c0's default: the deepest block below its surface.
    pub fn depth(&self) -> f64 {
        self.fluid
            .iter()
            .map(|b| b.surface.unwrap_or(b.y[1]) - b.y[0])
            .fold(0.0, f64::max)
    }

    /// |g|.
    pub fn g(&self) -> f64 {
        (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt()
    }

    /// Particles of the blocks (before allocating them).
    pub fn estimated_particles(&self) -> f64 {
        self.fluid
            .iter()
            .map(|b| ((b.x[1] - b.x[0]) / self.dx).round() * ((b.y[1] - b.y[0]) / self.dx).round())
            .sum()
    }

    pub fn numerics(&self) -> Numerics {
        let mut n = self.numerics.resolved(2.0);
        n.mu = self.numerics.mu + self.numerics.rho0 * self.nu;
        n
    }

    /// The walls of the description (an error names a wall whose normal is not ± a unit axis).
    pub fn walls(&self) -> Result<crate::walls::Walls, ConfigError> {
        use crate::walls::Wall;
        let mut v = Vec::new();
        for (k, w) in self.wall.iter().enumerate() {
            let axis = match w.normal {
                [a, 0.0] if a.abs() == 1.0 => 0,
                [0.0, b] if b.abs() == 1.0 => 1,
                n => {
                    return entry_err(
                        "wall",
                        k + 1,
                        format!(
                            "invalid value for `wall` {}: normal = {n:?} (allowed: [1, 0], [-1, 0], \
                         [0, 1] or [0, -1]: a unit axis pointing into the wall; oblique walls \
                         are not supported)",
                            k + 1
                        ),
                    );
                }
            };
            if !w.at.is_finite() {
                return entry_err(
                    "wall",
                    k + 1,
                    format!("invalid value for `wall` {}: at = {}", k + 1, w.at),
                );
            }
            let into_wall = w.normal[axis];
            // the normal points into the wall: fluid on the side of smaller coordinates if +1
            v.push(if into_wall > 0.0 {
                Wall::high(axis, w.at, w.slip)
            } else {
                Wall::low(axis, w.at, w.slip)
            });
        }
        if v.len() > crate::walls::MAX_WALLS {
            return err(format!(
                "too many walls: {} (allowed: at most {})",
                v.len(),
                crate::walls::MAX_WALLS
            ));
        }
        Ok(crate::walls::Walls::new(v))
    }
}

/// The built-in cases, registered once: for each, its variant of [`CaseConfig`] and its
/// configuration type (which implements [`CaseSettings`] here and `cases::Case` in its module).
/// From this list come the enum, reading a configuration by its case name
/// (`CaseConfig::from_named`), every case's keys (`CASE_KEYS`) and `with_case!`, the dispatch
/// over the configurations. (`$d` is the `$` of the generated macro.)
macro_rules! case_registry {
    ($d:tt $($v:ident($ty:ty)),* $(,)?) => {
        /// A validated configuration of any built-in case.
        #[derive(Clone, Debug, PartialEq, Serialize)]
        #[serde(untagged)]
        pub enum CaseConfig {
            $($v($ty),)*
        }

        /// Every case's name and keys.
        const CASE_KEYS: &[(&str, &[(&str, &str)])] =
            &[$((<$ty as CaseSettings>::NAME, <$ty as CaseSettings>::KEYS),)*];

        impl CaseConfig {
            /// The configuration of case `name` from `table` with `overrides` (`file` names
            /// the source in errors).
            fn from_named(
                name: &str,
                table: toml::Table,
                overrides: &[(String, toml::Value)],
                file: Option<&Path>,
            ) -> Result<Self, ConfigError> {
                $(
                    if name == <$ty as CaseSettings>::NAME {
                        return from_table::<$ty>(table, overrides, file).map(CaseConfig::$v);
                    }
                )*
                key_err(
                    "case",
                    format!(
                        "{}: invalid value for `case`: \"{name}\" (allowed: {})",
                        describe_source(file),
                        case_names()
                    ),
                )
            }
        }

        /// Apply `$f` to the configuration of any built-in case (`$c` bound to it).
        macro_rules! with_case {
            ($d cfg:expr, |$d c:ident| $d f:expr) => {
                match $d cfg {
                    $($crate::io::config::CaseConfig::$v($d c) => $d f,)*
                }
            };
        }
        pub(crate) use with_case;
    };
}

case_registry! {$
    Drop(DropConfig),
    Impact(ImpactConfig),
    Drop3d(Drop3dConfig),
    Impact3d(Impact3dConfig),
    Tank(GravityConfig<TankKind>),
    Wave(GravityConfig<WaveKind>),
    DamBreak(GravityConfig<DamKind>),
    DamBreakWall(GravityConfig<DamWallKind>),
    UserTank(TankConfig),
}

/// Apply `$f` to the configuration of any gravity case (`$c` bound to it), or `$other`.
#[macro_export]
macro_rules! with_gravity_case {
    ($cfg:expr, |$c:ident| $f:expr, $other:expr) => {
        match $cfg {
            $crate::io::config::CaseConfig::Tank($c) => $f,
            $crate::io::config::CaseConfig::Wave($c) => $f,
            $crate::io::config::CaseConfig::DamBreak($c) => $f,
            $crate::io::config::CaseConfig::DamBreakWall($c) => $f,
            _ => $other,
        }
    };
}

impl CaseConfig {
    /// The dimension of the case's space (2 or 3).
    pub fn dimension(&self) -> usize {
        match self {
            CaseConfig::Drop3d(_) | CaseConfig::Impact3d(_) => 3,
            _ => 2,
        }
    }

    pub fn name(&self) -> &str {
        /// The name of a case's configuration type.
        fn name_of<T: CaseSettings>(_: &T) -> &'static str {
            T::NAME
        }
        crate::io::config::with_case!(self, |c| name_of(c))
    }

    pub fn numerics(&self) -> Numerics {
        crate::io::config::with_case!(self, |c| c.numerics())
    }

    /// The resolved configuration as TOML (runnable again).
    pub fn to_toml(&self) -> String {
        crate::io::config::with_case!(self, |c| toml::to_string(c))
            .expect("a config always serializes")
    }

    /// Read a TOML case file (its `case` key names the case).
    pub fn from_file(
        path: &Path,
        overrides: &[(String, toml::Value)],
    ) -> Result<Self, ConfigError> {
        let text = read_bounded(path)?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| {
            ConfigError::new(format!("{}: {}", path.display(), e.to_string().trim()))
        })?;
        let name = match table.get("case") {
            Some(toml::Value::String(s)) => s.clone(),
            Some(_) => {
                return Err(locate(
                    ConfigError::at(
                        "case",
                        format!("`case` must be a string (allowed: {})", case_names()),
                    ),
                    path,
                    &text,
                    &table,
                ));
            }
            None => {
                return key_err(
                    "case",
                    format!(
                        "{}: missing key `case` (allowed: {})",
                        path.display(),
                        case_names()
                    ),
                );
            }
        };
        Self::from_named(&name, table.clone(), overrides, Some(path))
            .map_err(|e| locate(e, path, &text, &table))
    }
}

/// Case files larger than this are refused (a case is a few hundred bytes).
pub const MAX_CASE_FILE: u64 = 1 << 20;

/// Read a case file of at most [`MAX_CASE_FILE`] bytes (also from a device or a pipe, which
/// report no length: read at most one byte more than allowed).
fn read_bounded(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let cannot = |e: std::io::Error| {
        ConfigError::new(format!("cannot read case file {}: {e}", path.display()))
    };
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

fn case_names() -> String {
    BUILTIN_CASES
        .iter()
        .map(|(n, _)| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

impl CaseConfig {
    /// Parse a resolved configuration (as stored in a checkpoint).
    pub fn from_toml_str(text: &str, what: &str) -> Result<Self, ConfigError> {
        let table: toml::Table = toml::from_str(text)
            .map_err(|e| ConfigError::new(format!("{what}: {}", e.to_string().trim())))?;
        let name = table
            .get("case")
            .and_then(|v| v.as_str())
            .ok_or_else(|| ConfigError::at("case", format!("{what}: missing key `case`")))?
            .to_string();
        Self::from_named(&name, table, &[], None)
    }

    /// A stored configuration with `overrides` applied: a resume may change only the duration
    /// (`t_end`, `periods`) and the thread count, which do not change the trajectory so far.
    pub fn from_toml_str_with(
        text: &str,
        what: &str,
        overrides: &[(String, toml::Value)],
    ) -> Result<Self, ConfigError> {
        let mut table: toml::Table = toml::from_str(text)
            .map_err(|e| ConfigError::new(format!("{what}: {}", e.to_string().trim())))?;
        for (k, _) in overrides {
            match k.as_str() {
                // the duration is given one way: the new key replaces the other
                "t_end" => {
                    table.remove("periods");
                }
                "periods" => {
                    table.remove("t_end");
                }
                "threads" => {}
                other => {
                    return err(format!(
                        "--set {other}: a resumed run can change only t_end, periods and threads \
                         (the rest would change the run it continues)"
                    ));
                }
            }
        }
        let name = table
            .get("case")
            .and_then(|v| v.as_str())
            .ok_or_else(|| ConfigError::at("case", format!("{what}: missing key `case`")))?
            .to_string();
        Self::from_named(&name, table, overrides, None)
    }
}

/// Every key of a built-in case with its default (from the resolved default configuration;
/// "unset" where it has none) and what it allows: `deltasph cases --keys`.
pub fn describe_keys(case: &str) -> Result<Vec<(String, String, String)>, ConfigError> {
    let Some(&(_, keys)) = CASE_KEYS.iter().find(|(n, _)| *n == case) else {
        return err(format!(
            "unknown case `{case}`{} (allowed: {})",
            did_you_mean(case, BUILTIN_CASES.iter().map(|(n, _)| *n)),
            case_names()
        ));
    };
    let text = if case == TankConfig::NAME {
        // (a tank needs its fluid blocks: show the defaults of the other keys)
        toml::to_string(&TankConfig::default()).expect("a config always serializes")
    } else {
        load(case, &[])?.to_toml()
    };
    let resolved: toml::Table = toml::from_str(&text).expect("own TOML");
    Ok(keys
        .iter()
        .copied()
        .chain(NUMERICS_KEYS.iter().copied())
        .map(|(k, allowed)| {
            let default = resolved
                .get(k)
                .map_or_else(|| "unset".to_string(), |v| v.to_string());
            (k.to_string(), default, allowed.to_string())
        })
        .collect())
}

/// Resolve a case argument: a built-in name or a path to a TOML file.
pub fn load(case: &str, overrides: &[(String, toml::Value)]) -> Result<CaseConfig, ConfigError> {
    if BUILTIN_CASES.iter().any(|(n, _)| *n == case) {
        let mut t = toml::Table::new();
        t.insert("case".into(), toml::Value::String(case.into()));
        return CaseConfig::from_named(case, t, overrides, None);
    }
    let path = Path::new(case);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return CaseConfig::from_file(path, overrides);
    }
    err(format!(
        "unknown case `{case}`{}: not a built-in case ({}) and not a TOML file",
        did_you_mean(case, BUILTIN_CASES.iter().map(|(n, _)| *n)),
        case_names()
    ))
}

/// [`load`] for a drop configuration (an error for any other case).
pub fn load_case(
    case: &str,
    overrides: &[(String, toml::Value)],
) -> Result<DropConfig, ConfigError> {
    match load(case, overrides)? {
        CaseConfig::Drop(c) => Ok(c),
        other => err(format!("case {} is not the oscillating drop", other.name())),
    }
}

/// [`load`] for an impact configuration (an error for any other case).
pub fn load_impact(
    case: &str,
    overrides: &[(String, toml::Value)],
) -> Result<ImpactConfig, ConfigError> {
    match load(case, overrides)? {
        CaseConfig::Impact(c) => Ok(c),
        other => err(format!("case {} is not the patch impact", other.name())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(s: &[&str]) -> Vec<(String, toml::Value)> {
        s.iter().map(|x| parse_override(x).unwrap()).collect()
    }

    #[test]
    fn defaults_and_overrides() {
        let c = load_case("oscillating_drop", &set(&["resolution=40", "scheme=alpha"])).unwrap();
        assert_eq!(c.resolution, 40);
        assert_eq!(c.numerics.scheme, SchemeKind::Alpha);
        assert_eq!(c.periods, Some(12.0));
        assert_eq!(c.numerics.cfl, Some(2.0));
        let again: DropConfig = from_table(
            toml::from_str(&toml::to_string(&c).unwrap()).unwrap(),
            &[],
            None,
        )
        .unwrap();
        assert_eq!(again, c);
        assert_eq!(
            CaseConfig::from_toml_str(&CaseConfig::Drop(c.clone()).to_toml(), "x").unwrap(),
            CaseConfig::Drop(c.clone())
        );
    }

    #[test]
    fn bad_values_name_the_key() {
        // the message names the key and what is allowed; the error carries the key
        let check = |sets: &[&str], key: Option<&str>, parts: &[&str]| {
            let e = load_case("oscillating_drop", &set(sets)).unwrap_err();
            assert_eq!(e.key.as_deref(), key, "{e}");
            for p in parts {
                assert!(e.message.contains(p), "{e} lacks {p}");
            }
        };
        check(&["cfl=-1"], Some("cfl"), &["`cfl`", "(0, 10]", "--set cfl"]);
        check(
            &["resolution=-5"],
            Some("resolution"),
            &["`resolution`", "[2, 4000]"],
        );
        check(&["delta=-0.1"], Some("delta"), &["`delta`", ">= 0"]);
        check(
            &["resolution=abc"],
            Some("resolution"),
            &["`resolution`", "--set"],
        );
        check(&["foo=1"], Some("foo"), &["unknown key", "foo"]);
        check(&["scheme=fast"], Some("scheme"), &["`scheme`", "standard"]);
        check(&["periods=2", "t_end=1"], Some("periods"), &["both"]);
        // a file's error names its line, found from the key (and the entry of [[fluid]])
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.toml");
        std::fs::write(
            &p,
            "case = \"tank\"\ndx = 0.1\nt_end = 1\n\n[[fluid]]\nx = [0, 1]\ny = [0, 1]\n\n\
             [[fluid]]\nx = [2, 1]\ny = [0, 1]\n",
        )
        .unwrap();
        let e = load(p.to_str().unwrap(), &[]).unwrap_err();
        assert_eq!(
            (e.key.as_deref(), e.entry, e.line),
            (Some("fluid"), Some(2), Some(9)),
            "{e}"
        );
        assert!(
            e.message.contains("t.toml:9:") && e.message.ends_with("(line 9)"),
            "{e}"
        );
        std::fs::write(&p, "case = \"oscillating_drop\"\nR = 1\nresolution = 1\n").unwrap();
        let e = load(p.to_str().unwrap(), &[]).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(
            e.message
                .contains("t.toml:3: invalid value for `resolution`"),
            "{e}"
        );
        assert!(parse_override("noequals").is_err());
    }
}
