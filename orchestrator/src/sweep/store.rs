//! `results.csv`: one row per finished run (key, cell, sample, seed, axis
//! values, metrics, converged, status), appended as runs finish and read back
//! tolerantly (a line cut short by a kill is ignored).

use std::fmt::Write as _;
use std::path::Path;

use super::{io, SweepError};

/// The result of one run (one row of `results.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct ResultRow {
    /// Job key.
    pub key: String,
    /// Cell.
    pub cell: usize,
    /// Sample.
    pub sample: usize,
    /// Road seed.
    pub seed: u64,
    /// Axis values.
    pub values: Vec<String>,
    /// Numbers, see [`METRICS`].
    pub metrics: Vec<f64>,
    /// Converged flag.
    pub converged: bool,
    /// `ok` or the failure.
    pub status: String,
}

/// Metric columns of `results.csv`.
pub const METRICS: [&str; 10] = [
    "impact_factor",
    "impact_factor_moment",
    "impact_factor_jtg_test",
    "max_dynamic_deflection_m",
    "max_static_deflection_m",
    "max_dynamic_moment_nm",
    "max_static_moment_nm",
    "iterations_mean",
    "iterations_max",
    "wall_time_s",
];

pub(crate) fn header(axes: &[String]) -> String {
    let mut h = String::from("key,cell,sample,seed");
    for a in axes {
        h.push(',');
        h.push_str(a);
    }
    for m in METRICS {
        h.push(',');
        h.push_str(m);
    }
    h.push_str(",converged,status");
    h
}

/// An axis value as shown in results: TOML text without the quotes of a string.
pub(crate) fn display_value(toml_text: &str) -> String {
    toml_text
        .strip_prefix('"')
        .and_then(|v| v.strip_suffix('"'))
        .unwrap_or(toml_text)
        .to_owned()
}

/// RFC 4180 quoting where needed.
pub(crate) fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_owned()
    }
}

pub(crate) fn row_line(r: &ResultRow) -> String {
    let mut l = format!("{},{},{},{}", r.key, r.cell, r.sample, r.seed);
    for v in &r.values {
        l.push(',');
        l.push_str(&csv_field(v));
    }
    for m in &r.metrics {
        let _ = write!(l, ",{m}");
    }
    let _ = write!(l, ",{},{}", r.converged, r.status);
    l
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Reads `results.csv`: its axis names and its complete rows (a partial last
/// line of a killed sweep is dropped).
pub fn read_results(path: &Path) -> Result<(Vec<String>, Vec<ResultRow>), SweepError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let mut lines = text.split_inclusive('\n');
    let head = lines.next().unwrap_or("").trim_end().to_owned();
    let cols = split_csv(&head);
    let bad = |message: String| SweepError::Results {
        path: path.to_owned(),
        message,
    };
    if cols.len() < 4 + METRICS.len() + 2 || cols[..4] != ["key", "cell", "sample", "seed"] {
        return Err(bad("not a vbi sweep results file".into()));
    }
    let n_axes = cols.len() - 4 - METRICS.len() - 2;
    let axes = cols[4..4 + n_axes].to_vec();
    let mut rows = Vec::new();
    for line in lines {
        if !line.ends_with('\n') {
            break; // cut short by a kill
        }
        let f = split_csv(line.trim_end());
        if f.len() != cols.len() {
            continue;
        }
        let parse = || -> Option<ResultRow> {
            Some(ResultRow {
                key: f[0].clone(),
                cell: f[1].parse().ok()?,
                sample: f[2].parse().ok()?,
                seed: f[3].parse().ok()?,
                values: f[4..4 + n_axes].to_vec(),
                metrics: f[4 + n_axes..4 + n_axes + METRICS.len()]
                    .iter()
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect(),
                converged: f[f.len() - 2] == "true",
                status: f[f.len() - 1].clone(),
            })
        };
        if let Some(r) = parse() {
            rows.push(r);
        }
    }
    Ok((axes, rows))
}
