//! The sweep file (`SWEEP.toml`), its jobs (cells × samples, with derived
//! seeds) and the scenario of each job.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::SweepError;
use crate::scenario::Scenario;
use crate::transport::TransportKind;

/// One axis of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Scenario key (dotted), e.g. `run.speed_kmh`, `road.class`,
    /// `vehicle.mass_scale`; or `base`: the values are scenario files
    /// (relative to the directory of the sweep's `base`) that replace the
    /// base scenario, e.g. one bridge per file — `set` and the other axes
    /// apply to each of them.
    pub key: String,
    /// Values (TOML values: numbers, strings, arrays).
    pub values: Vec<toml::Value>,
}

/// Polynomial response surface of IM over axis variables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressionSpec {
    /// Variable name → axis key, e.g. `{ v = "run.speed_kmh", r = "road.gd_n0" }`.
    pub variables: BTreeMap<String, String>,
    /// Monomials, e.g. `["1", "r", "v", "r^2", "r*v", "v^2", "r^2*v", "r*v^2", "v^3"]`.
    pub terms: Vec<String>,
}

/// A sweep file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Base scenario, relative to the sweep file.
    pub base: String,
    /// Random road profiles per cell (seeds derived from `seed`, the cell and the sample).
    #[serde(default = "one")]
    pub samples: usize,
    /// Master seed.
    #[serde(default)]
    pub seed: u64,
    /// The scenario key each sample sets to its derived seed (default
    /// `road.seed`: samples are road realisations). Axes and `set` override it.
    #[serde(default = "road_seed")]
    pub sample_key: String,
    /// `shm` (default: each worker keeps one vehicle-proc / bridge-proc pair
    /// alive and re-instantiates it for every run; a crashed pair is
    /// replaced and its run recorded as failed) or `inproc` (both slaves in
    /// the orchestrator's process). Results are bit-identical.
    #[serde(default = "shm")]
    pub transport: TransportKind,
    /// Overrides applied to every run (`key=value`).
    #[serde(default)]
    pub set: Vec<String>,
    /// The axes; cells are their Cartesian product, first axis outermost.
    #[serde(rename = "axis", default)]
    pub axes: Vec<Axis>,
    /// Optional response surface.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regression: Option<RegressionSpec>,
}

fn one() -> usize {
    1
}
fn road_seed() -> String {
    "road.seed".into()
}
fn shm() -> TransportKind {
    TransportKind::Shm
}

impl SweepFile {
    /// Reads and checks a sweep file.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let err = |message: String| SweepError::File {
            path: path.to_owned(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let s: SweepFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        if s.samples == 0 || s.samples > 100_000 {
            return Err(err(format!(
                "key `samples` = {}: must be an integer in [1, 100000]",
                s.samples
            )));
        }
        for (i, a) in s.axes.iter().enumerate() {
            if a.key == BASE_AXIS && !a.values.iter().all(toml::Value::is_str) {
                return Err(err(format!(
                    "key `axis[{i}].values` (base): scenario files as strings, e.g. [\"a.toml\", \"b.toml\"]"
                )));
            }
            if a.values.is_empty() {
                return Err(err(format!(
                    "key `axis[{i}].values` ({}) is empty: give at least one value",
                    a.key
                )));
            }
        }
        Ok(s)
    }
}

/// One run of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Global index (defines shards).
    pub index: usize,
    /// Stable key: `c<cell>s<sample>`.
    pub key: String,
    /// Cell index.
    pub cell: usize,
    /// Sample index.
    pub sample: usize,
    /// Road seed of this run.
    pub seed: u64,
    /// Axis values as written (TOML).
    pub values: Vec<String>,
}

/// FNV-1a 64 (portable, for derived seeds).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn toml_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

/// Every job of a sweep, in a deterministic order.
#[must_use]
pub fn jobs(s: &SweepFile) -> Vec<Job> {
    let mut cells: Vec<Vec<String>> = vec![Vec::new()];
    for a in &s.axes {
        let mut next = Vec::with_capacity(cells.len() * a.values.len());
        for c in &cells {
            for v in &a.values {
                let mut c2 = c.clone();
                c2.push(toml_text(v));
                next.push(c2);
            }
        }
        cells = next;
    }
    let mut out = Vec::new();
    for (ci, values) in cells.iter().enumerate() {
        for sample in 0..s.samples {
            let desc = format!("{}|{}|{sample}", s.seed, values.join("|"));
            out.push(Job {
                index: out.len(),
                key: format!("c{ci}s{sample}"),
                cell: ci,
                sample,
                seed: fnv1a(desc.as_bytes()),
                values: values.clone(),
            });
        }
    }
    out
}

/// The overrides of one job, in the order they apply: the sample seed, the
/// sweep's `set`, then the axis values.
#[must_use]
pub fn job_overrides(s: &SweepFile, job: &Job) -> Vec<String> {
    let mut overrides = vec![format!("{}={}", s.sample_key, job.seed)];
    overrides.extend(s.set.iter().cloned());
    for (a, v) in s.axes.iter().zip(&job.values) {
        if a.key != BASE_AXIS {
            overrides.push(format!("{}={v}", a.key));
        }
    }
    overrides
}

/// The axis key whose values are scenario files.
pub const BASE_AXIS: &str = "base";

/// The base scenario of one job: the `base` axis's file (relative to the
/// directory of the sweep's `base`), or `base`.
#[must_use]
pub fn job_base(s: &SweepFile, base: &Path, job: &Job) -> std::path::PathBuf {
    s.axes
        .iter()
        .zip(&job.values)
        .find(|(a, _)| a.key == BASE_AXIS)
        .map_or_else(
            || base.to_owned(),
            |(_, v)| {
                base.parent()
                    .unwrap_or(Path::new("."))
                    .join(v.trim_matches('"'))
            },
        )
}

/// Builds the scenario of one job.
pub fn job_scenario(s: &SweepFile, base: &Path, job: &Job) -> Result<Scenario, SweepError> {
    Ok(Scenario::load(
        &job_base(s, base, job),
        &job_overrides(s, job),
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn jobs_and_seeds_are_deterministic_and_distinct() {
        let s: SweepFile = toml::from_str(
            "base = \"x.toml\"\nsamples = 3\nseed = 5\n[[axis]]\nkey = \"run.speed\"\nvalues = [10, 20]\n[[axis]]\nkey = \"road.class\"\nvalues = [\"A\", \"B\"]\n",
        )
        .unwrap();
        let a = jobs(&s);
        assert_eq!(a.len(), 12);
        assert_eq!(a, jobs(&s));
        let seeds: HashSet<u64> = a.iter().map(|j| j.seed).collect();
        assert_eq!(seeds.len(), 12);
        assert_eq!(a[0].values, vec!["10".to_string(), "\"A\"".to_string()]);
    }
}
