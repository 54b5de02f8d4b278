//! Parameter sweeps and Monte Carlo studies (`vbi sweep`).
//!
//! A sweep file names a base scenario, axes (any scenario key, plus
//! `vehicle.mass_scale`) and a number of random road samples per cell. Every
//! (cell, sample) is one coupled run; runs go in parallel (`--jobs`), each
//! result is appended to `results.csv` as soon as it is finished (a killed
//! sweep restarted with the same command skips what is there), `--shard i/N`
//! runs a deterministic share, and `vbi sweep merge` joins shards. Statistics,
//! code comparisons, regression and plots are derived from `results.csv` alone.

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::codes::Provisions;
use crate::run::{self, ImpactFactor, RunPlan};
use crate::scenario::{Scenario, ScenarioError};
use crate::transport::{ShmOptions, TransportKind};

/// Sweep failure (a failed *run* is a row with its status, not an error).
#[derive(thiserror::Error, Debug)]
pub enum SweepError {
    /// The sweep file could not be read or parsed.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The base scenario (with the axis values) is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An existing results file does not belong to this sweep.
    #[error("{path}: {message}")]
    Results {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_owned(),
        source,
    }
}

/// One axis of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Scenario key (dotted), e.g. `run.speed_kmh`, `road.class`, `vehicle.mass_scale`.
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
    /// `inproc` (default for sweeps) or `shm` (one process pair per run).
    #[serde(default = "inproc")]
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
fn inproc() -> TransportKind {
    TransportKind::Inproc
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

/// Multiplies every mass-like vehicle parameter (and axle loads) by `k`.
fn scale_vehicle_mass(s: &mut Scenario, k: f64) {
    use interfaces::VehicleModel as V;
    match &mut s.vehicle {
        V::MovingForce(p) => p.axle_loads.iter_mut().for_each(|l| *l *= k),
        V::SprungMass(p) => p.mass *= k,
        V::QuarterCar(p) => {
            p.sprung_mass *= k;
            p.unsprung_mass *= k;
        }
        V::PlanarTruck(p) => {
            p.body_mass *= k;
            p.pitch_inertia *= k;
            p.unsprung_masses.iter_mut().for_each(|m| *m *= k);
        }
        V::HalfCar(p) => {
            p.body_mass *= k;
            p.pitch_inertia *= k;
            p.unsprung_masses.iter_mut().for_each(|m| *m *= k);
        }
        V::Truck3d(_) | V::Hs2044(_) | V::ThreeAxle34t(_) | V::TwoAxle20t(_) => {
            let mut t = s.vehicle.truck_3d().expect("3-D model");
            for b in &mut t.bodies {
                b.mass *= k;
                b.pitch_inertia *= k;
                b.roll_inertia *= k;
            }
            t.axles.iter_mut().for_each(|a| a.unsprung_mass *= k);
            s.vehicle = V::Truck3d(t);
        }
        // An FMU's masses are its own parameters: sweep them by name
        // (`vehicle.parameters."vehicle.sprung_mass"`) instead.
        V::Fmu(_) => {}
    }
}

/// Builds the scenario of one job.
pub fn job_scenario(s: &SweepFile, base: &Path, job: &Job) -> Result<Scenario, SweepError> {
    let mut overrides = s.set.clone();
    let mut mass_scale = None;
    for (a, v) in s.axes.iter().zip(&job.values) {
        if a.key == "vehicle.mass_scale" {
            mass_scale = v.parse::<f64>().ok();
        } else {
            overrides.push(format!("{}={v}", a.key));
        }
    }
    let mut sc = Scenario::load(base, &overrides)?;
    if sc.road.profile == interfaces::ProfileKind::Iso8608 {
        sc.road.seed = job.seed;
    }
    if let Some(k) = mass_scale {
        scale_vehicle_mass(&mut sc, k);
        let errors = sc.validate();
        if !errors.is_empty() {
            return Err(ScenarioError::Invalid {
                path: base.to_owned(),
                errors,
            }
            .into());
        }
    }
    Ok(sc)
}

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

/// JTG/T J21-01-2015 test definition from the dynamic deflection signal:
/// `1 + μ = f_d,max / f_j,max`, `f_j,max = (f_d,max + f_d,min)/2`, with
/// `f_d,min` the trough of the same vibration cycle — taken as the minimum
/// of the signal within one bridge period `T₁` after the peak. Returns μ.
#[must_use]
pub fn jtg_test_impact(t: &[f64], w: &[f64], f1_hz: f64) -> f64 {
    let Some((imax, &wmax)) = w.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return f64::NAN;
    };
    let t_end = t[imax] + 1.0 / f1_hz;
    let wmin = w[imax..]
        .iter()
        .zip(&t[imax..])
        .take_while(|(_, &ti)| ti <= t_end)
        .map(|(x, _)| *x)
        .fold(f64::INFINITY, f64::min);
    let fj = 0.5 * (wmax + wmin);
    if fj > 0.0 {
        wmax / fj - 1.0
    } else {
        f64::NAN
    }
}

/// Runs one job; failures become a row with their status.
#[must_use]
pub fn run_job(s: &SweepFile, base: &Path, job: &Job) -> ResultRow {
    let started = Instant::now();
    let mut row = ResultRow {
        key: job.key.clone(),
        cell: job.cell,
        sample: job.sample,
        seed: job.seed,
        values: job.values.iter().map(|v| display_value(v)).collect(),
        metrics: vec![f64::NAN; METRICS.len()],
        converged: false,
        status: String::new(),
    };
    let result = (|| -> Result<(), String> {
        let sc = job_scenario(s, base, job).map_err(|e| e.to_string())?;
        let out = run::run(&sc, s.transport, &ShmOptions::default()).map_err(|e| e.to_string())?;
        let plan = RunPlan::new(&sc);
        let stat = run::static_reference(&plan, &out.vehicle, &out.history.records)
            .map_err(|e| e.to_string())?;
        let im = ImpactFactor::compute(&out.history.records, &stat, &plan);
        let t: Vec<f64> = out.history.records.iter().map(|r| r.t).collect();
        let w: Vec<f64> = out.history.records.iter().map(|r| r.deflection_m).collect();
        let f1 = out
            .bridge
            .frequencies_hz
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        row.metrics = vec![
            im.impact_factor,
            im.impact_factor_moment,
            jtg_test_impact(&t, &w, f1),
            im.max_dynamic_deflection_m,
            im.max_static_deflection_m,
            im.max_dynamic_moment_nm,
            im.max_static_moment_nm,
            out.coupling.iterations_mean,
            out.coupling.iterations_max as f64,
            0.0,
        ];
        row.converged = out.failure.is_none();
        if let Some(f) = out.failure {
            return Err(f.to_string());
        }
        Ok(())
    })();
    row.status = match result {
        Ok(()) => "ok".into(),
        Err(e) => e.replace([',', '\n', '"'], ";"),
    };
    row.metrics[METRICS.len() - 1] = started.elapsed().as_secs_f64();
    row
}

fn header(axes: &[String]) -> String {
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
fn display_value(toml_text: &str) -> String {
    toml_text
        .strip_prefix('"')
        .and_then(|v| v.strip_suffix('"'))
        .unwrap_or(toml_text)
        .to_owned()
}

/// RFC 4180 quoting where needed.
fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_owned()
    }
}

fn row_line(r: &ResultRow) -> String {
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

/// How a sweep is run.
#[derive(Clone, Copy, Debug)]
pub struct SweepOptions {
    /// Parallel workers.
    pub jobs: usize,
    /// `(i, n)`: run only jobs with `index % n == i − 1`.
    pub shard: Option<(usize, usize)>,
    /// Stop after this many new runs (testing an interrupted sweep).
    pub limit: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
}

/// What a sweep did.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSummary {
    /// Jobs of this shard.
    pub jobs: usize,
    /// Already in results.csv before.
    pub skipped: usize,
    /// Run now.
    pub ran: usize,
    /// Of those, failed.
    pub failed: usize,
    /// Wall time, s.
    pub wall_time_s: f64,
}

/// Runs (or resumes) a sweep into `out`, then writes statistics and the report.
pub fn run_sweep(
    sweep_path: &Path,
    out: &Path,
    opts: SweepOptions,
) -> Result<SweepSummary, SweepError> {
    let started = Instant::now();
    let s = SweepFile::load(sweep_path)?;
    let base = sweep_path.parent().unwrap_or(Path::new(".")).join(&s.base);
    // Validate every cell up front: a bad axis value fails before any run.
    let all = jobs(&s);
    let mut seen_cells = HashSet::new();
    for j in &all {
        if seen_cells.insert(j.cell) {
            job_scenario(&s, &base, j)?;
        }
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    // A copy with the base scenario as an absolute path, so that `merge` can
    // find the bridge and vehicle for the code comparison.
    let mut copy = s.clone();
    copy.base = std::fs::canonicalize(&base)
        .unwrap_or_else(|_| base.clone())
        .to_string_lossy()
        .into_owned();
    let copy_path = out.join("sweep.toml");
    std::fs::write(
        &copy_path,
        toml::to_string(&copy).expect("sweep serialises"),
    )
    .map_err(io(&copy_path))?;
    let axes: Vec<String> = s.axes.iter().map(|a| a.key.clone()).collect();
    let results = out.join("results.csv");
    let mut done: HashSet<String> = HashSet::new();
    if results.exists() {
        let (have_axes, rows) = read_results(&results)?;
        if have_axes != axes {
            return Err(SweepError::Results {
                path: results.clone(),
                message: format!("written by a sweep with axes {have_axes:?}, this sweep has {axes:?}; use another --out"),
            });
        }
        // Rewrite without a partial last line before appending.
        let mut text = header(&axes) + "\n";
        for r in &rows {
            text.push_str(&row_line(r));
            text.push('\n');
            done.insert(r.key.clone());
        }
        let tmp = out.join("results.csv.tmp");
        std::fs::write(&tmp, text).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &results).map_err(io(&results))?;
    } else {
        std::fs::write(&results, header(&axes) + "\n").map_err(io(&results))?;
    }
    let mine: Vec<Job> = all
        .into_iter()
        .filter(|j| opts.shard.is_none_or(|(i, n)| j.index % n == i - 1))
        .collect();
    let total = mine.len();
    let mut todo: Vec<Job> = mine
        .into_iter()
        .filter(|j| !done.contains(&j.key))
        .collect();
    let skipped = total - todo.len();
    if let Some(l) = opts.limit {
        todo.truncate(l);
    }
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&results)
        .map_err(io(&results))?;
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs  {elapsed_precise} elapsed, ETA {eta_precise}  {msg}",
            )
            .expect("valid template"),
        );
        Some(b)
    } else {
        None
    };
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<ResultRow>();
    let mut failed = 0;
    let mut ran = 0;
    std::thread::scope(|scope| -> Result<(), SweepError> {
        for _ in 0..opts.jobs.max(1).min(todo.len().max(1)) {
            let tx = tx.clone();
            let (todo, next, s, base) = (&todo, &next, &s, &base);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = todo.get(i) else { break };
                if tx.send(run_job(s, base, job)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for row in rx {
            // One complete line per finished run, flushed at once: nothing
            // finished is lost if the sweep is killed.
            writeln!(file, "{}", row_line(&row))
                .and_then(|()| file.flush())
                .map_err(io(&results))?;
            ran += 1;
            if row.status != "ok" {
                failed += 1;
                tracing::warn!("run {} failed: {}", row.key, row.status);
            }
            if let Some(b) = &bar {
                b.set_message(format!("{failed} failed"));
                b.inc(1);
            }
        }
        Ok(())
    })?;
    if let Some(b) = bar {
        b.finish();
    }
    analyse(out, Some(&s), &base)?;
    Ok(SweepSummary {
        jobs: total,
        skipped,
        ran,
        failed,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Merges the results of several sweep directories (shards) into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<usize, SweepError> {
    let mut axes: Option<Vec<String>> = None;
    let mut rows: BTreeMap<String, ResultRow> = BTreeMap::new();
    for d in dirs {
        let p = d.join("results.csv");
        let (a, r) = read_results(&p)?;
        if let Some(prev) = &axes {
            if *prev != a {
                return Err(SweepError::Results {
                    path: p,
                    message: format!("axes {a:?} differ from {prev:?}"),
                });
            }
        }
        axes = Some(a);
        for row in r {
            rows.entry(row.key.clone()).or_insert(row);
        }
    }
    let axes = axes.unwrap_or_default();
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut text = header(&axes) + "\n";
    for r in rows.values() {
        text.push_str(&row_line(r));
        text.push('\n');
    }
    let p = out.join("results.csv");
    std::fs::write(&p, text).map_err(io(&p))?;
    let sweep = dirs
        .first()
        .map(|d| d.join("sweep.toml"))
        .filter(|p| p.exists());
    let s = match &sweep {
        Some(p) => {
            std::fs::copy(p, out.join("sweep.toml")).map_err(io(p))?;
            Some(SweepFile::load(p)?)
        }
        None => None,
    };
    let base = match (&sweep, &s) {
        (Some(p), Some(s)) => p.parent().unwrap_or(Path::new(".")).join(&s.base),
        _ => PathBuf::new(),
    };
    analyse(out, s.as_ref(), &base)?;
    Ok(rows.len())
}

/// Descriptive statistics of a sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Count.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Coefficient of variation std/mean.
    pub cov: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Of finite values.
    #[must_use]
    pub fn of(v: &[f64]) -> Self {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                n,
                mean: f64::NAN,
                std: f64::NAN,
                cov: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Self {
            n,
            mean,
            std: var.sqrt(),
            cov: var.sqrt() / mean,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Pearson correlation.
#[must_use]
pub fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// A fitted response surface.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Regression {
    /// Terms as given.
    pub terms: Vec<String>,
    /// Coefficients, one per term.
    pub coefficients: Vec<f64>,
    /// Sum of squared errors.
    pub sse: f64,
    /// Coefficient of determination.
    pub r2: f64,
    /// Data points.
    pub n: usize,
}

/// Parses `r^2*v` into `[(r, 2), (v, 1)]`; `1` is the empty product.
fn parse_term(t: &str) -> Result<Vec<(String, i32)>, String> {
    if t.trim() == "1" {
        return Ok(Vec::new());
    }
    t.split('*')
        .map(|f| {
            let f = f.trim();
            match f.split_once('^') {
                Some((v, e)) => e
                    .trim()
                    .parse::<i32>()
                    .map(|e| (v.trim().to_owned(), e))
                    .map_err(|_| format!("bad exponent in `{t}`")),
                None => Ok((f.to_owned(), 1)),
            }
        })
        .collect()
}

/// Least-squares fit of `y ≈ Σ cₖ termₖ(vars)` (SVD, so rank-deficient designs are handled).
pub fn fit(
    terms: &[String],
    vars: &[BTreeMap<String, f64>],
    y: &[f64],
) -> Result<Regression, String> {
    let parsed: Vec<Vec<(String, i32)>> = terms
        .iter()
        .map(|t| parse_term(t))
        .collect::<Result<_, _>>()?;
    let n = y.len();
    let m = terms.len();
    let mut a = nalgebra::DMatrix::zeros(n, m);
    for (i, v) in vars.iter().enumerate() {
        for (k, t) in parsed.iter().enumerate() {
            let mut p = 1.0;
            for (name, e) in t {
                let x = v
                    .get(name)
                    .ok_or_else(|| format!("term `{}` uses unknown variable `{name}`", terms[k]))?;
                p *= x.powi(*e);
            }
            a[(i, k)] = p;
        }
    }
    let b = nalgebra::DVector::from_column_slice(y);
    let svd = a.clone().svd(true, true);
    let c = svd.solve(&b, 1e-12).map_err(|e| e.to_string())?;
    let r = &a * &c - &b;
    let sse = r.norm_squared();
    let mean = y.iter().sum::<f64>() / n as f64;
    let sst: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    Ok(Regression {
        terms: terms.to_vec(),
        coefficients: c.iter().copied().collect(),
        sse,
        r2: 1.0 - sse / sst,
        n,
    })
}

/// Everything derived from `results.csv`.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    /// Axis keys.
    pub axes: Vec<String>,
    /// Runs used (status ok).
    pub runs: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Per cell: axis values and IM statistics (deflection, moment, JTG test definition).
    pub cells: Vec<CellStats>,
    /// Per axis and value: IM (deflection) statistics.
    pub marginals: BTreeMap<String, Vec<(String, Stats)>>,
    /// Pearson correlation of IM with each numeric axis.
    pub correlations: BTreeMap<String, f64>,
    /// Code provisions for the base bridge and vehicle, if known.
    pub codes: Option<Provisions>,
    /// Response surface, if requested.
    pub regression: Option<Regression>,
}

/// Statistics of one cell.
#[derive(Clone, Debug, Serialize)]
pub struct CellStats {
    /// Cell index.
    pub cell: usize,
    /// Axis values.
    pub values: Vec<String>,
    /// IM by deflection.
    pub im: Stats,
    /// IM by moment.
    pub im_moment: Stats,
    /// IM by the JTG/T J21-01 test definition.
    pub im_jtg_test: Stats,
    /// Codes whose value the mean deflection IM exceeds.
    pub exceeds: Vec<String>,
}

fn numeric(v: &str) -> Option<f64> {
    v.trim_matches('"').parse::<f64>().ok()
}

/// Computes statistics, regression, plots and the report from `out/results.csv`.
pub fn analyse(out: &Path, sweep: Option<&SweepFile>, base: &Path) -> Result<Analysis, SweepError> {
    let (axes, rows) = read_results(&out.join("results.csv"))?;
    // Sorted by (cell, sample): statistics must not depend on the order runs finished in.
    let mut ok: Vec<&ResultRow> = rows.iter().filter(|r| r.status == "ok").collect();
    ok.sort_by_key(|r| (r.cell, r.sample));
    let codes = Scenario::load(base, &sweep.map(|s| s.set.clone()).unwrap_or_default())
        .ok()
        .and_then(|sc| {
            let plan = RunPlan::new(&sc);
            let b = bridge_proc::Bridge::new(&plan.bridge).ok()?;
            let v = vehicle_proc::Vehicle::new(&plan.vehicle).ok()?;
            use interfaces::CoSimSlave;
            Some(Provisions::new(
                b.info().frequencies_hz[0],
                sc.bridge.spans[0],
                v.info().static_axle_loads_n.len(),
            ))
        });
    let mut by_cell: BTreeMap<usize, Vec<&ResultRow>> = BTreeMap::new();
    for r in &ok {
        by_cell.entry(r.cell).or_default().push(r);
    }
    let metric =
        |rs: &[&ResultRow], k: usize| -> Vec<f64> { rs.iter().map(|r| r.metrics[k]).collect() };
    let cells: Vec<CellStats> = by_cell
        .iter()
        .map(|(c, rs)| {
            let im = Stats::of(&metric(rs, 0));
            let exceeds = codes
                .as_ref()
                .map(|p| {
                    p.design_values()
                        .into_iter()
                        .filter(|(_, v)| im.mean > *v)
                        .map(|(n, v)| format!("{n} ({v:.3})"))
                        .collect()
                })
                .unwrap_or_default();
            CellStats {
                cell: *c,
                values: rs[0].values.clone(),
                im,
                im_moment: Stats::of(&metric(rs, 1)),
                im_jtg_test: Stats::of(&metric(rs, 2)),
                exceeds,
            }
        })
        .collect();
    let mut marginals = BTreeMap::new();
    let mut correlations = BTreeMap::new();
    for (ai, a) in axes.iter().enumerate() {
        let mut groups: Vec<(String, Vec<f64>)> = Vec::new();
        for r in &ok {
            match groups.iter_mut().find(|(v, _)| *v == r.values[ai]) {
                Some(g) => g.1.push(r.metrics[0]),
                None => groups.push((r.values[ai].clone(), vec![r.metrics[0]])),
            }
        }
        marginals.insert(
            a.clone(),
            groups
                .iter()
                .map(|(v, xs)| (v.clone(), Stats::of(xs)))
                .collect(),
        );
        let xs: Option<Vec<f64>> = ok.iter().map(|r| numeric(&r.values[ai])).collect();
        if let Some(xs) = xs {
            let ys: Vec<f64> = ok.iter().map(|r| r.metrics[0]).collect();
            if xs.len() > 2 {
                correlations.insert(a.clone(), correlation(&xs, &ys));
            }
        }
    }
    let regression = match sweep.and_then(|s| s.regression.as_ref()) {
        Some(spec) => {
            let mut vars = Vec::new();
            let mut y = Vec::new();
            for r in &ok {
                let mut m = BTreeMap::new();
                for (name, key) in &spec.variables {
                    let ai =
                        axes.iter()
                            .position(|a| a == key)
                            .ok_or_else(|| SweepError::File {
                                path: out.join("sweep.toml"),
                                message: format!(
                                    "regression variable `{name}` = `{key}` is not an axis"
                                ),
                            })?;
                    let x = numeric(&r.values[ai]).ok_or_else(|| SweepError::File {
                        path: out.join("sweep.toml"),
                        message: format!("regression variable `{name}` (axis `{key}`) has a non-numeric value {}", r.values[ai]),
                    })?;
                    m.insert(name.clone(), x);
                }
                vars.push(m);
                y.push(r.metrics[0]);
            }
            Some(
                fit(&spec.terms, &vars, &y).map_err(|message| SweepError::File {
                    path: out.join("sweep.toml"),
                    message,
                })?,
            )
        }
        None => None,
    };
    let analysis = Analysis {
        axes: axes.clone(),
        runs: ok.len(),
        failed: rows.len() - ok.len(),
        cells,
        marginals,
        correlations,
        codes,
        regression,
    };
    let example = sweep.and_then(|s| example_plots(s, base));
    write_outputs(out, &analysis, &ok, example)?;
    Ok(analysis)
}

/// The first run of the sweep, again: its static vs dynamic deflection history
/// and the PSD of its road profile (SVG), for the report.
fn example_plots(sweep: &SweepFile, base: &Path) -> Option<(String, Option<String>)> {
    let job = jobs(sweep).into_iter().next()?;
    let sc = job_scenario(sweep, base, &job).ok()?;
    let out = run::run(&sc, TransportKind::Inproc, &ShmOptions::default()).ok()?;
    let plan = RunPlan::new(&sc);
    let stat = run::static_reference(&plan, &out.vehicle, &out.history.records).ok()?;
    let x: Vec<f64> = out.history.records.iter().map(|r| r.vehicle_x).collect();
    let head = run::headline_monitor(&plan, &stat);
    let w: Vec<f64> = out
        .history
        .records
        .iter()
        .map(|r| r.monitors.deflection_m[head])
        .collect();
    let ws: Vec<f64> = stat.iter().map(|s| s.deflection_m[head]).collect();
    let hist = crate::plot::deflection_history(&x, &w, &ws);
    let psd = if sc.road.profile == interfaces::ProfileKind::Iso8608 {
        (|| {
            let h = vehicle_proc::road::HarmonicProfile::new(&sc.resolved_road()).ok()?;
            let dx = 0.05;
            let len = ((plan.vehicle.path_m[1] - plan.vehicle.path_m[0]).max(50.0) / dx) as usize;
            let y = h.sample(plan.vehicle.path_m[0], dx, len)[0].0.clone();
            let spec = crate::road::welch(&y, None, dx, ((50.0 / dx) as usize).min(len));
            let (_, n0) = sc.road.psd_reference()?;
            let c = crate::road::classify(&spec, &y, sc.road.band, n0, sc.road.waviness);
            Some(crate::road::psd_svg(&spec, &c))
        })()
    } else {
        None
    };
    Some((hist, psd))
}

fn write_outputs(
    out: &Path,
    a: &Analysis,
    ok: &[&ResultRow],
    example_run: Option<(String, Option<String>)>,
) -> Result<(), SweepError> {
    let p = out.join("stats.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(a).expect("serialises") + "\n",
    )
    .map_err(io(&p))?;
    let mut csv = String::from("cell");
    for ax in &a.axes {
        let _ = write!(csv, ",{ax}");
    }
    csv.push_str(",n,im_mean,im_std,im_cov,im_min,im_max,im_moment_mean,im_moment_std,im_jtg_test_mean,im_jtg_test_std\n");
    for c in &a.cells {
        let _ = write!(csv, "{}", c.cell);
        for v in &c.values {
            let _ = write!(csv, ",{}", csv_field(v));
        }
        let _ = writeln!(
            csv,
            ",{},{},{},{},{},{},{},{},{},{}",
            c.im.n,
            c.im.mean,
            c.im.std,
            c.im.cov,
            c.im.min,
            c.im.max,
            c.im_moment.mean,
            c.im_moment.std,
            c.im_jtg_test.mean,
            c.im_jtg_test.std
        );
    }
    let p = out.join("stats.csv");
    std::fs::write(&p, csv).map_err(io(&p))?;
    // Plots.
    let mut figures: Vec<String> = Vec::new();
    if let Some(svg) = crate::plot::im_vs_axis(a) {
        let p = out.join("im_vs_axis.svg");
        std::fs::write(&p, svg).map_err(io(&p))?;
        figures.push("im_vs_axis.svg".into());
    }
    for (axis, groups) in &a.marginals {
        let name = format!("im_by_{}.svg", axis.replace(['.', '/'], "_"));
        let p = out.join(&name);
        std::fs::write(&p, crate::plot::im_by_value(axis, groups)).map_err(io(&p))?;
        figures.push(name);
    }
    if let Some((hist, psd)) = example_run {
        let p = out.join("example_history.svg");
        std::fs::write(&p, hist).map_err(io(&p))?;
        figures.push("example_history.svg".into());
        if let Some(psd) = psd {
            let p = out.join("example_road_psd.svg");
            std::fs::write(&p, psd).map_err(io(&p))?;
            figures.push("example_road_psd.svg".into());
        }
    }
    let ims: Vec<f64> = ok
        .iter()
        .map(|r| r.metrics[0])
        .filter(|v| v.is_finite())
        .collect();
    if !ims.is_empty() {
        let p = out.join("im_histogram.svg");
        std::fs::write(
            &p,
            crate::plot::histogram(&ims, "impact factor IM (deflection)"),
        )
        .map_err(io(&p))?;
        figures.push("im_histogram.svg".into());
    }
    // Report.
    let mut md = String::from("# vbi sweep report\n\n");
    let _ = writeln!(
        md,
        "{} runs ({} failed), axes: {}.\n",
        a.runs,
        a.failed,
        a.axes.join(", ")
    );
    if let Some(c) = &a.codes {
        let _ = writeln!(
            md,
            "Code provisions for the base bridge (f₁ = {:.3} Hz, span {} m, {} axles): JTG D60-2015 {:.3}, AASHTO LRFD {:.2}, AASHTO Standard {:.3}, CSA S6 {:.2}.\n",
            c.frequency_hz, c.span_m, c.axles, c.jtg_d60_2015, c.aashto_lrfd, c.aashto_standard, c.csa_s6
        );
    }
    md.push('|');
    for ax in &a.axes {
        let _ = write!(md, " {ax} |");
    }
    md.push_str(" n | mean IM | std | COV | max | IM (JTG test) | mean exceeds |\n|");
    for _ in 0..a.axes.len() + 7 {
        md.push_str("---|");
    }
    md.push('\n');
    for c in &a.cells {
        md.push('|');
        for v in &c.values {
            let _ = write!(md, " {} |", v.trim_matches('"'));
        }
        let _ = writeln!(
            md,
            " {} | {:.4} | {:.4} | {:.3} | {:.4} | {:.4} | {} |",
            c.im.n,
            c.im.mean,
            c.im.std,
            c.im.cov,
            c.im.max,
            c.im_jtg_test.mean,
            if c.exceeds.is_empty() {
                "—".to_owned()
            } else {
                c.exceeds.join(", ")
            }
        );
    }
    if !a.correlations.is_empty() {
        md.push_str("\nCorrelation of IM with numeric axes: ");
        md.push_str(
            &a.correlations
                .iter()
                .map(|(k, v)| format!("{k} {v:.3}"))
                .collect::<Vec<_>>()
                .join(", "),
        );
        md.push_str(".\n");
    }
    if let Some(r) = &a.regression {
        let _ = writeln!(
            md,
            "\nResponse surface (least squares, n = {}, R² = {:.4}, SSE = {:.4e}):\n",
            r.n, r.r2, r.sse
        );
        for (t, c) in r.terms.iter().zip(&r.coefficients) {
            let _ = writeln!(md, "- `{t}`: {c:.6e}");
        }
    }
    for f in figures {
        let _ = writeln!(md, "\n![{f}]({f})");
    }
    let p = out.join("report.md");
    std::fs::write(&p, md).map_err(io(&p))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jtg_test_definition_on_a_known_signal() {
        // w = 1 + 0.2 sin(2π f t) peaks at 1.2 and troughs at 0.8 half a period
        // later: f_j = 1.0, so μ = 1.2/1.0 − 1 = 0.2.
        let f = 2.0;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        let w: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 + 0.2 * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        assert!((jtg_test_impact(&t, &w, f) - 0.2).abs() < 1e-4);
    }

    #[test]
    fn regression_recovers_an_exact_polynomial() {
        let terms: Vec<String> = ["1", "r", "v", "r^2", "r*v", "v^2", "r^2*v", "r*v^2", "v^3"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let c = [0.1, 2.0, -0.003, 5.0, 0.01, 1e-5, -0.2, 1e-4, -1e-7];
        let mut vars = Vec::new();
        let mut y = Vec::new();
        for r in [0.5, 1.0, 2.0, 4.0] {
            for v in [30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0] {
                let f = c[0]
                    + c[1] * r
                    + c[2] * v
                    + c[3] * r * r
                    + c[4] * r * v
                    + c[5] * v * v
                    + c[6] * r * r * v
                    + c[7] * r * v * v
                    + c[8] * v * v * v;
                vars.push(BTreeMap::from([("r".to_string(), r), ("v".to_string(), v)]));
                y.push(f);
            }
        }
        let fit = fit(&terms, &vars, &y).unwrap();
        for (a, b) in fit.coefficients.iter().zip(c) {
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-3), "{a} vs {b}");
        }
        assert!(fit.r2 > 1.0 - 1e-12);
        assert!(parse_term("r^x").is_err());
    }

    #[test]
    fn statistics_and_correlation() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.n, s.mean, s.min, s.max), (4, 2.5, 1.0, 4.0));
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    }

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
