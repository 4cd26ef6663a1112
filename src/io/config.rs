//! Case configuration: built-in names or TOML files, `--set key=value` overrides, validation.
//!
//! Raw input becomes a validated [`DropConfig`] once, here, at the edge: unknown keys, wrong types
//! and out-of-range values are rejected with the source (file or `--set`), the key and what is
//! allowed. [`DropConfig::validated`] fills every default so `--print-config` shows exactly what
//! runs.

use crate::integrate::IntegratorKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A configuration error: always names the key (or file) and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(pub String);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConfigError {}

fn err<T>(msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError(msg.into()))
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
pub const BUILTIN_CASES: &[(&str, &str)] = &[(
    "oscillating_drop",
    "2D drop under a central force -B²r oscillating as an ellipse (paper Sec. V), analytic a(t)",
)];

/// Every key of the drop case with the values it allows (used in all error messages).
const DROP_KEYS: &[(&str, &str)] = &[
    ("case", "\"oscillating_drop\""),
    ("R", "a number > 0 (drop radius)"),
    ("B", "a number > 0 (central force −B²r)"),
    ("A0", "a number > 0 (initial strain rate)"),
    ("rho0", "a number > 0"),
    ("c0_factor", "a number > 0 (c0 = c0_factor·A0·R)"),
    ("resolution", "an integer in [2, 4000] (R/Δx)"),
    ("h_over_dx", "a number in [1, 4]"),
    ("periods", "a number > 0 (not together with t_end)"),
    ("t_end", "a number > 0 (not together with periods)"),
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
];

/// The oscillating-drop case (PHYSICS.md §6) with the numerics of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DropConfig {
    pub case: String,
    #[serde(rename = "R")]
    pub r: f64,
    #[serde(rename = "B")]
    pub b: f64,
    #[serde(rename = "A0")]
    pub a0: f64,
    pub rho0: f64,
    pub c0_factor: f64,
    pub resolution: u32,
    pub h_over_dx: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub periods: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    pub scheme: SchemeKind,
    pub delta: f64,
    pub alpha: f64,
    pub mu: f64,
    pub integrator: IntegratorKind,
    /// Default: 2 for RK4 (the paper), 1.5 for the symplectic scheme (stable below ~1.76).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    pub threads: usize,
    pub energy_every: u64,
    pub skin_over_h: f64,
}

impl Default for DropConfig {
    fn default() -> Self {
        Self {
            case: "oscillating_drop".into(),
            r: 1.0,
            b: 1.0,
            a0: 1.0,
            rho0: 1.0,
            c0_factor: 15.0,
            resolution: 50,
            h_over_dx: 2.0,
            periods: None,
            t_end: None,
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
        }
    }
}

fn allowed(key: &str) -> &'static str {
    DROP_KEYS
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, a)| *a)
        .unwrap_or("")
}

fn known_keys() -> String {
    DROP_KEYS
        .iter()
        .map(|(k, _)| *k)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Parse one `--set key=value`: the value is read as a TOML value (number, boolean, string, …),
/// and as a bare string when it is not one (`scheme=delta`).
pub fn parse_override(s: &str) -> Result<(String, toml::Value), ConfigError> {
    let Some((k, v)) = s.split_once('=') else {
        return err(format!(
            "--set {s}: expected key=value (known keys: {})",
            known_keys()
        ));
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

/// Where a configuration table came from (for messages).
fn describe_source(file: Option<&Path>) -> String {
    match file {
        Some(p) => format!("{}", p.display()),
        None => "the built-in case".into(),
    }
}

impl DropConfig {
    /// Deserialize from a table with `overrides` applied; `file` names the source in errors.
    pub fn from_table(
        mut table: toml::Table,
        overrides: &[(String, toml::Value)],
        file: Option<&Path>,
    ) -> Result<Self, ConfigError> {
        for (k, v) in overrides {
            if !DROP_KEYS.iter().any(|(key, _)| key == k) {
                return err(format!(
                    "--set {k}: unknown key for case oscillating_drop (known keys: {})",
                    known_keys()
                ));
            }
            table.insert(k.clone(), v.clone());
        }
        let from_set: Vec<&str> = overrides.iter().map(|(k, _)| k.as_str()).collect();
        let de = toml::Value::Table(table);
        let cfg: DropConfig = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let src = if from_set.contains(&key.as_str()) {
                "--set".to_string()
            } else {
                describe_source(file)
            };
            let inner = e.into_inner().to_string();
            let inner = inner.lines().next().unwrap_or("").trim();
            if inner.starts_with("unknown field") {
                ConfigError(format!(
                    "{src}: unknown key `{key}` for case oscillating_drop (known keys: {})",
                    known_keys()
                ))
            } else if key == "." || key.is_empty() {
                ConfigError(format!("{src}: {inner} (known keys: {})", known_keys()))
            } else {
                ConfigError(format!(
                    "{src}: key `{key}`: {inner} (allowed: {})",
                    allowed(&key)
                ))
            }
        })?;
        cfg.validated()
    }

    /// Read a TOML case file.
    pub fn from_file(
        path: &Path,
        overrides: &[(String, toml::Value)],
    ) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("cannot read case file {}: {e}", path.display())))?;
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| ConfigError(format!("{}: {}", path.display(), e.to_string().trim())))?;
        // name the line of an unknown key or a bad value
        let prefix = format!("{}:", path.display());
        match Self::from_table(table.clone(), overrides, Some(path)) {
            Ok(c) => Ok(c),
            Err(e) => {
                let e = if e.0.starts_with(&prefix) || e.0.starts_with("--set") {
                    e
                } else {
                    ConfigError(format!("{prefix} {}", e.0))
                };
                // the first `key` the message names, and the line that sets it
                let key = e.0.split('`').nth(1).unwrap_or("").to_string();
                let line = text
                    .lines()
                    .position(|l| {
                        l.trim_start()
                            .strip_prefix(key.as_str())
                            .is_some_and(|r| r.trim_start().starts_with('='))
                    })
                    .map(|n| n + 1)
                    .filter(|_| !key.is_empty() && table.contains_key(&key));
                match line {
                    Some(n) => Err(ConfigError(format!(
                        "{} (line {n})",
                        e.0.replacen(
                            &format!("{}:", path.display()),
                            &format!("{}:{n}:", path.display()),
                            1
                        )
                    ))),
                    None => Err(e),
                }
            }
        }
    }

    /// Check every range and fill the defaults that depend on other keys.
    pub fn validated(mut self) -> Result<Self, ConfigError> {
        fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                err(format!(
                    "invalid value for `{key}`: {v} (allowed: {})",
                    allowed(key)
                ))
            }
        }
        fn nonneg(key: &str, v: f64) -> Result<(), ConfigError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                err(format!(
                    "invalid value for `{key}`: {v} (allowed: {})",
                    allowed(key)
                ))
            }
        }
        fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                err(format!(
                    "invalid value for `{key}`: {v} (allowed: {})",
                    allowed(key)
                ))
            }
        }
        if self.case != "oscillating_drop" {
            return err(format!(
                "invalid value for `case`: \"{}\" (allowed: {})",
                self.case,
                allowed("case")
            ));
        }
        positive("R", self.r)?;
        positive("B", self.b)?;
        positive("A0", self.a0)?;
        positive("rho0", self.rho0)?;
        positive("c0_factor", self.c0_factor)?;
        within("resolution", self.resolution as f64, 2.0, 4000.0)?;
        within("h_over_dx", self.h_over_dx, 1.0, 4.0)?;
        nonneg("delta", self.delta)?;
        nonneg("alpha", self.alpha)?;
        nonneg("mu", self.mu)?;
        within("skin_over_h", self.skin_over_h, 0.0, 2.0)?;
        if self.energy_every < 1 {
            return err(format!(
                "invalid value for `energy_every`: 0 (allowed: {})",
                allowed("energy_every")
            ));
        }
        match (self.periods, self.t_end) {
            (Some(_), Some(_)) => {
                return err("`periods` and `t_end` both given: choose one (allowed: \
                     periods = a number > 0, or t_end = a number > 0)");
            }
            (Some(p), None) => positive("periods", p)?,
            (None, Some(t)) => positive("t_end", t)?,
            (None, None) => self.periods = Some(12.0),
        }
        if let Some(dt) = self.dt {
            positive("dt", dt)?;
        }
        let cfl = self.cfl.unwrap_or(match self.integrator {
            IntegratorKind::Rk4 => 2.0,
            IntegratorKind::Symplectic => 1.5,
        });
        if !(cfl.is_finite() && cfl > 0.0 && cfl <= 10.0) {
            return err(format!(
                "invalid value for `cfl`: {cfl} (allowed: {})",
                allowed("cfl")
            ));
        }
        self.cfl = Some(cfl);
        Ok(self)
    }

    /// The resolved configuration as TOML (runnable again).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serializes")
    }

    pub fn c0(&self) -> f64 {
        self.c0_factor * self.a0 * self.r
    }
}

/// Resolve a case argument: a built-in name or a path to a TOML file.
pub fn load_case(
    case: &str,
    overrides: &[(String, toml::Value)],
) -> Result<DropConfig, ConfigError> {
    if BUILTIN_CASES.iter().any(|(n, _)| *n == case) {
        let mut t = toml::Table::new();
        t.insert("case".into(), toml::Value::String(case.into()));
        return DropConfig::from_table(t, overrides, None);
    }
    let path = Path::new(case);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return DropConfig::from_file(path, overrides);
    }
    let names: Vec<&str> = BUILTIN_CASES.iter().map(|(n, _)| *n).collect();
    err(format!(
        "unknown case `{case}`: not a built-in case ({}) and not a TOML file",
        names.join(", ")
    ))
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
        assert_eq!(c.scheme, SchemeKind::Alpha);
        assert_eq!(c.periods, Some(12.0));
        assert_eq!(c.cfl, Some(2.0));
        let again =
            DropConfig::from_table(toml::from_str(&c.to_toml()).unwrap(), &[], None).unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = load_case("oscillating_drop", &set(&["cfl=-1"]))
            .unwrap_err()
            .0;
        assert!(e.contains("`cfl`") && e.contains("(0, 10]"), "{e}");
        let e = load_case("oscillating_drop", &set(&["resolution=-5"]))
            .unwrap_err()
            .0;
        assert!(e.contains("`resolution`") && e.contains("[2, 4000]"), "{e}");
        let e = load_case("oscillating_drop", &set(&["delta=-0.1"]))
            .unwrap_err()
            .0;
        assert!(e.contains("`delta`") && e.contains(">= 0"), "{e}");
        let e = load_case("oscillating_drop", &set(&["resolution=abc"]))
            .unwrap_err()
            .0;
        assert!(e.contains("`resolution`") && e.contains("--set"), "{e}");
        let e = load_case("oscillating_drop", &set(&["foo=1"]))
            .unwrap_err()
            .0;
        assert!(e.contains("unknown key") && e.contains("foo"), "{e}");
        let e = load_case("oscillating_drop", &set(&["scheme=fast"]))
            .unwrap_err()
            .0;
        assert!(e.contains("`scheme`") && e.contains("standard"), "{e}");
        let e = load_case("oscillating_drop", &set(&["periods=2", "t_end=1"]))
            .unwrap_err()
            .0;
        assert!(e.contains("both"), "{e}");
        assert!(parse_override("noequals").is_err());
    }
}
