//! Validation helpers every partition uses for its own parameters: a
//! [`ParamError`] names the dotted key, the value as written and the allowed
//! range (with units); a [`Checker`] collects them; [`parse_table`] turns a
//! raw scenario table into a partition's parameter type, naming the key of
//! any unknown field or wrong type.

use serde::{Deserialize, Serialize};

/// A parameter outside its allowed range (or otherwise unusable).
#[derive(thiserror::Error, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[error("key `{key}`{}: {allowed}", if value.is_empty() { String::new() } else { format!(" = {value}") })]
pub struct ParamError {
    /// Dotted key path, e.g. `vehicle.axles[0].mass`.
    pub key: String,
    /// The offending value as written (empty when the key itself is wrong).
    pub value: String,
    /// The allowed range, with units, or what is wrong.
    pub allowed: String,
}

/// A number as a reader wants to see it in a message: the shortest text that
/// reads back to the same value, in scientific notation when it is very small
/// or very large (`1e-9`, not `0.000000001`).
#[must_use]
pub fn number(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Collects range errors with their key paths.
#[derive(Debug)]
pub struct Checker {
    prefix: String,
    errors: Vec<ParamError>,
}

impl Checker {
    /// A checker whose keys start with `prefix` (e.g. `"vehicle"`).
    #[must_use]
    pub fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_owned(),
            errors: Vec::new(),
        }
    }

    fn push(&mut self, key: &str, value: String, allowed: String) {
        let key = if self.prefix.is_empty() {
            key.to_owned()
        } else {
            format!("{}.{}", self.prefix, key)
        };
        self.errors.push(ParamError {
            key,
            value,
            allowed,
        });
    }

    /// `value` must be finite and `> 0`.
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.push(
                key,
                number(value),
                format!("must be a finite number > 0 ({unit})"),
            );
        }
    }

    /// `value` must be finite and `≥ 0`.
    pub fn non_negative(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value >= 0.0) {
            self.push(
                key,
                number(value),
                format!("must be a finite number ≥ 0 ({unit})"),
            );
        }
    }

    /// `value` must be finite and within `[lo, hi]` (or `[lo, hi)` if `open_hi`).
    pub fn range(&mut self, key: &str, value: f64, lo: f64, hi: f64, open_hi: bool, unit: &str) {
        let ok = value.is_finite() && value >= lo && if open_hi { value < hi } else { value <= hi };
        if !ok {
            let close = if open_hi { ")" } else { "]" };
            self.push(
                key,
                number(value),
                format!("must be in [{}, {}{close} ({unit})", number(lo), number(hi)),
            );
        }
    }

    /// Integer `value` within `[lo, hi]`.
    pub fn count(&mut self, key: &str, value: usize, lo: usize, hi: usize) {
        if value < lo || value > hi {
            self.push(
                key,
                format!("{value}"),
                format!("must be an integer in [{lo}, {hi}]"),
            );
        }
    }

    /// A list whose length must be `expected`.
    pub fn length(&mut self, key: &str, len: usize, expected: usize, why: &str) {
        if len != expected {
            self.push(
                key,
                format!("a list of {len}"),
                format!("must have {expected} entries ({why})"),
            );
        }
    }

    /// Every entry positive.
    pub fn all_positive(&mut self, key: &str, values: &[f64], unit: &str) {
        for (i, &v) in values.iter().enumerate() {
            self.positive(&format!("{key}[{i}]"), v, unit);
        }
    }

    /// Every entry non-negative.
    pub fn all_non_negative(&mut self, key: &str, values: &[f64], unit: &str) {
        for (i, &v) in values.iter().enumerate() {
            self.non_negative(&format!("{key}[{i}]"), v, unit);
        }
    }

    /// Records a free-form error.
    pub fn fail(&mut self, key: &str, value: String, allowed: String) {
        self.push(key, value, allowed);
    }

    /// Adds errors found elsewhere.
    pub fn extend(&mut self, errors: Vec<ParamError>) {
        self.errors.extend(errors);
    }

    /// The collected errors.
    #[must_use]
    pub fn finish(self) -> Vec<ParamError> {
        self.errors
    }
}

/// Deserialises the raw scenario table `name` (absent = empty) into `T`.
/// An unknown key, a missing key or a wrong type is reported with its dotted
/// key path under `name` (e.g. `vehicle.axles[1].tyre_stifness`).
pub fn parse_table<T: serde::de::DeserializeOwned>(
    name: &str,
    table: Option<&serde_json::Value>,
) -> Result<T, ParamError> {
    let empty = serde_json::Value::Object(serde_json::Map::new());
    let value = table.unwrap_or(&empty);
    serde_path_to_error::deserialize::<_, T>(value).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        let key = if path.is_empty() || path == "." {
            name.to_owned()
        } else {
            format!("{name}.{path}")
        };
        ParamError {
            key,
            value: String::new(),
            allowed: inner,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        stiffness: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        axles: Vec<Inner>,
    }

    #[test]
    fn parse_errors_name_the_dotted_key() {
        let v: serde_json::Value =
            serde_json::from_str(r#"{"axles":[{"stiffness":1.0},{"stifness":2.0}]}"#).unwrap();
        let e = parse_table::<Outer>("vehicle", Some(&v)).unwrap_err();
        assert!(e.key.starts_with("vehicle.axles[1]"), "{e}");
        assert!(e.to_string().contains("stifness"), "{e}");
        let v: serde_json::Value =
            serde_json::from_str(r#"{"axles":[{"stiffness":"x"}]}"#).unwrap();
        let e = parse_table::<Outer>("vehicle", Some(&v)).unwrap_err();
        assert_eq!(e.key, "vehicle.axles[0].stiffness", "{e}");
    }

    #[test]
    fn numbers_read_as_written() {
        assert_eq!(number(1e-9), "1e-9");
        assert_eq!(number(0.001), "0.001");
        assert_eq!(number(2.5e10), "2.5e10");
        assert_eq!(number(-3.0), "-3");
        let mut c = Checker::new("run");
        c.range("time_step", 1e-9, 1e-6, 0.1, false, "s");
        let e = c.finish();
        assert_eq!(
            e[0].to_string(),
            "key `run.time_step` = 1e-9: must be in [1e-6, 0.1] (s)"
        );
    }
}
