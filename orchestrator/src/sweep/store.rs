//! `results.csv`: one row per finished run (key, cell, sample, seed, axis
//! values, metrics, converged, status), appended as runs finish and read back
//! tolerantly (a line cut short by a kill is ignored); `points.csv`: one row
//! per finished run and named output point (`[[output.points]]`), written
//! before the run's `results.csv` row, so that a run in `results.csv` has its
//! points (a resumed sweep drops the point rows of runs it does not have).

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

/// One named output point of one run (one row of `points.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct PointRow {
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
    /// Point name (`output.points[i].name`).
    pub point: String,
    /// Quantity, e.g. `strain_transverse`.
    pub quantity: String,
    /// Unit (empty for a strain).
    pub unit: String,
    /// Dynamic extreme in the direction of the static one (signed).
    pub max_dynamic: f64,
    /// Static extreme (signed).
    pub max_static: f64,
    /// `max_dynamic / max_static − 1`.
    pub impact_factor: f64,
    /// Steady-turn extreme (signed; NaN where the run has no steady-turn
    /// reference: a straight path).
    pub max_steady_turn: f64,
    /// The IM against the steady-turn reference.
    pub impact_factor_steady_turn: f64,
}

/// The point columns of `points.csv` after the axes.
pub const POINT_COLUMNS: [&str; 8] = [
    "point",
    "quantity",
    "unit",
    "max_dynamic",
    "max_static",
    "impact_factor",
    "max_steady_turn",
    "impact_factor_steady_turn",
];

pub(crate) fn points_header(axes: &[String]) -> String {
    let mut h = String::from("key,cell,sample,seed");
    for a in axes.iter().map(String::as_str).chain(POINT_COLUMNS) {
        h.push(',');
        h.push_str(a);
    }
    h
}

pub(crate) fn point_line(r: &PointRow) -> String {
    let mut l = format!("{},{},{},{}", r.key, r.cell, r.sample, r.seed);
    for v in r.values.iter().chain([&r.point, &r.quantity, &r.unit]) {
        l.push(',');
        l.push_str(&csv_field(v));
    }
    let _ = write!(
        l,
        ",{},{},{},{},{}",
        r.max_dynamic,
        r.max_static,
        r.impact_factor,
        r.max_steady_turn,
        r.impact_factor_steady_turn
    );
    l
}

/// Reads `points.csv` (absent: no rows): its complete rows (a partial last
/// line of a killed sweep is dropped).
pub fn read_points(path: &Path) -> Result<Vec<PointRow>, SweepError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let mut lines = text.split_inclusive('\n');
    let cols = split_csv(lines.next().unwrap_or("").trim_end());
    if cols.len() < 4 + POINT_COLUMNS.len()
        || cols[..4] != ["key", "cell", "sample", "seed"]
        || cols[cols.len() - POINT_COLUMNS.len()..] != POINT_COLUMNS
    {
        return Err(SweepError::Results {
            path: path.to_owned(),
            message: format!(
                "not a points file of this vbi version (it ends with the columns {})",
                POINT_COLUMNS.join(",")
            ),
        });
    }
    let n_axes = cols.len() - 4 - POINT_COLUMNS.len();
    let mut rows = Vec::new();
    for f in records(lines, cols.len()) {
        let num = |s: &str| s.parse().unwrap_or(f64::NAN);
        let a = 4 + n_axes;
        let parse = || -> Option<PointRow> {
            Some(PointRow {
                key: f[0].clone(),
                cell: f[1].parse().ok()?,
                sample: f[2].parse().ok()?,
                seed: f[3].parse().ok()?,
                values: f[4..a].to_vec(),
                point: f[a].clone(),
                quantity: f[a + 1].clone(),
                unit: f[a + 2].clone(),
                max_dynamic: num(&f[a + 3]),
                max_static: num(&f[a + 4]),
                impact_factor: num(&f[a + 5]),
                max_steady_turn: num(&f[a + 6]),
                impact_factor_steady_turn: num(&f[a + 7]),
            })
        };
        if let Some(r) = parse() {
            rows.push(r);
        }
    }
    Ok(rows)
}

/// Metric columns of `results.csv` (the ride-comfort ones are empty where
/// the vehicle reports no driver-seat point; the bridge's f₁, first span and
/// the vehicle's axles let each cell be held against its own code values;
/// the wall time stays last).
pub const METRICS: [&str; 15] = [
    "impact_factor",
    "impact_factor_moment",
    "impact_factor_jtg_test",
    "max_dynamic_deflection_m",
    "max_static_deflection_m",
    "max_dynamic_moment_nm",
    "max_static_moment_nm",
    "iterations_mean",
    "iterations_max",
    "comfort_vector_sum_mps2",
    "comfort_vdv_total_mps175",
    "bridge_f1_hz",
    "span_m",
    "axles",
    "wall_time_s",
];

/// Index of the bridge's first frequency in [`METRICS`] (then the first
/// span and the vehicle's axles: what the code provisions of the run's
/// bridge need).
pub const BRIDGE_METRIC: usize = 11;

/// Index of the ISO 2631-1 comfort vector sum `a_v` in [`METRICS`].
pub const COMFORT_METRIC: usize = 9;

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
        // NaN (a metric the run has not) is an empty field.
        if m.is_nan() {
            l.push(',');
        } else {
            let _ = write!(l, ",{m}");
        }
    }
    let _ = write!(l, ",{},{}", r.converged, r.status);
    l
}

/// The complete records after the header: a line cut short by a kill ends
/// the file, a record of another width is skipped.
fn records<'a>(
    lines: impl Iterator<Item = &'a str> + 'a,
    width: usize,
) -> impl Iterator<Item = Vec<String>> + 'a {
    lines
        .take_while(|l| l.ends_with('\n'))
        .map(|l| split_csv(l.trim_end()))
        .filter(move |f| f.len() == width)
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
    // Columns by name: the axes lie between `seed` and the first metric, and
    // a file written before a metric existed reads it as NaN.
    let first = cols.iter().position(|c| c == METRICS[0]);
    let tail_ok = cols.len() >= 2 && cols[cols.len() - 2..] == ["converged", "status"];
    let Some(first) =
        first.filter(|&f| f >= 4 && tail_ok && cols[..4] == ["key", "cell", "sample", "seed"])
    else {
        return Err(bad("not a vbi sweep results file".into()));
    };
    let n_axes = first - 4;
    let axes = cols[4..first].to_vec();
    let metric_at: Vec<Option<usize>> = METRICS
        .iter()
        .map(|m| cols[first..].iter().position(|c| c == m).map(|i| first + i))
        .collect();
    let mut rows = Vec::new();
    for f in records(lines, cols.len()) {
        let parse = || -> Option<ResultRow> {
            Some(ResultRow {
                key: f[0].clone(),
                cell: f[1].parse().ok()?,
                sample: f[2].parse().ok()?,
                seed: f[3].parse().ok()?,
                values: f[4..4 + n_axes].to_vec(),
                metrics: metric_at
                    .iter()
                    .map(|i| i.map_or(f64::NAN, |i| f[i].parse().unwrap_or(f64::NAN)))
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
