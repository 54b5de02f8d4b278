//! # vbi_bridge._native — the Rust side of the `vbi-bridge` Python package
//!
//! A thin layer over the orchestrator library: each function does what the
//! matching `vbi` command does (same library calls, same JSON), with the GIL
//! released while it computes. Results cross as JSON text and raw `f64`
//! bytes; the Python package (`pysrc/vbi_bridge`) turns them into dicts,
//! NumPy arrays and DataFrames. Errors become the package's exception
//! classes (`vbi_bridge.errors`) with the file, key and allowed range.

use std::path::{Path, PathBuf};

use orchestrator::output::{self, Summary};
use orchestrator::run::{self as vbi_run, RunPlan};
use orchestrator::scenario::{Describers, Scenario, ScenarioError};
use orchestrator::sweep::{self, SweepError};
use orchestrator::transport::{ShmOptions, TransportKind};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

/// Raises `vbi_bridge.errors.<class>(message, **attrs)`.
fn raise(py: Python<'_>, class: &str, message: String, attrs: Vec<(&str, Py<PyAny>)>) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let cls = py.import("vbi_bridge.errors")?.getattr(class)?;
        let kw = PyDict::new(py);
        for (k, v) in attrs {
            kw.set_item(k, v)?;
        }
        let e = cls.call((message.clone(),), Some(&kw))?;
        Ok(PyErr::from_value(e))
    })();
    made.unwrap_or_else(|e| e)
}

fn opt_str(py: Python<'_>, s: Option<String>) -> Py<PyAny> {
    s.into_pyobject(py)
        .map(|b| b.into_any().unbind())
        .unwrap_or_else(|_| py.None())
}

fn scenario_error(py: Python<'_>, e: &ScenarioError) -> PyErr {
    let message = e.to_string();
    let (file, errors): (Option<String>, Vec<(String, String, String)>) = match e {
        ScenarioError::Read { path, .. } | ScenarioError::Parse { path, .. } => {
            (Some(path.display().to_string()), Vec::new())
        }
        ScenarioError::Invalid { path, errors } => (
            Some(path.display().to_string()),
            errors
                .iter()
                .map(|p| (p.key.clone(), p.value.clone(), p.allowed.clone()))
                .collect(),
        ),
        ScenarioError::Partition { path, .. } => (Some(path.display().to_string()), Vec::new()),
        ScenarioError::BadOverride(_) => (None, Vec::new()),
    };
    let first = errors.first().cloned();
    let list = PyList::empty(py);
    for (k, v, a) in &errors {
        let d = PyDict::new(py);
        let _ = d.set_item("key", k);
        let _ = d.set_item("value", v);
        let _ = d.set_item("allowed", a);
        let _ = list.append(d);
    }
    raise(
        py,
        "ScenarioError",
        message,
        vec![
            ("file", opt_str(py, file)),
            ("key", opt_str(py, first.as_ref().map(|f| f.0.clone()))),
            ("value", opt_str(py, first.as_ref().map(|f| f.1.clone()))),
            ("allowed", opt_str(py, first.map(|f| f.2))),
            ("errors", list.into_any().unbind()),
        ],
    )
}

fn sweep_error(py: Python<'_>, e: &SweepError) -> PyErr {
    match e {
        SweepError::Scenario(s) => scenario_error(py, s),
        SweepError::File { path, .. }
        | SweepError::Results { path, .. }
        | SweepError::Io { path, .. } => raise(
            py,
            "SweepError",
            e.to_string(),
            vec![("file", opt_str(py, Some(path.display().to_string())))],
        ),
    }
}

fn vbi_error(py: Python<'_>, message: String) -> PyErr {
    raise(py, "VbiError", message, vec![])
}

fn load(py: Python<'_>, scenario: &str, overrides: &[String]) -> PyResult<Scenario> {
    Scenario::load(Path::new(scenario), overrides).map_err(|e| scenario_error(py, &e))
}

/// A run's results: summary JSON (as `vbi run --json` prints it), the
/// history.csv header and its columns as little-endian f64 bytes, the output
/// directory, and the failure (if the run stopped early).
type RunResult = (
    String,
    Vec<String>,
    Vec<Py<PyBytes>>,
    String,
    Option<String>,
);

/// One coupled crossing, as `vbi run SCENARIO --out OUT --json`.
#[pyfunction]
#[pyo3(signature = (scenario, overrides, transport, out, vehicle_proc=None, bridge_proc=None, monolithic=false, diagnostics=false, reply_timeout=1.0))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scenario: String,
    overrides: Vec<String>,
    transport: String,
    out: String,
    vehicle_proc: Option<String>,
    bridge_proc: Option<String>,
    monolithic: bool,
    diagnostics: bool,
    reply_timeout: f64,
) -> PyResult<RunResult> {
    let kind = match transport.as_str() {
        "shm" => TransportKind::Shm,
        "inproc" => TransportKind::Inproc,
        other => {
            return Err(raise(
                py,
                "VbiError",
                format!("transport `{other}`: expected \"shm\" or \"inproc\""),
                vec![],
            ))
        }
    };
    let opts = ShmOptions {
        vehicle_proc: vehicle_proc.map(PathBuf::from),
        bridge_proc: bridge_proc.map(PathBuf::from),
        reply_timeout: std::time::Duration::from_secs_f64(reply_timeout.clamp(0.001, 3600.0)),
        ..ShmOptions::default()
    };
    let out = PathBuf::from(out);
    enum Failure {
        Scenario(ScenarioError),
        Other(String),
    }
    let result = py.detach(|| -> Result<(String, Option<String>), Failure> {
        let s = Scenario::load_with(Path::new(&scenario), &overrides, &Describers::default())
            .map_err(Failure::Scenario)?;
        let outcome = if monolithic {
            orchestrator::monolithic::run_monolithic(&s)
                .map_err(|e| Failure::Other(e.to_string()))?
        } else {
            vbi_run::run(&s, kind, &opts).map_err(|e| Failure::Other(e.to_string()))?
        };
        std::fs::create_dir_all(&out)
            .map_err(|e| Failure::Other(format!("{}: {e}", out.display())))?;
        let c = vbi_run::postprocess(&s, outcome).map_err(|e| Failure::Other(e.to_string()))?;
        let transport = if monolithic {
            "monolithic"
        } else {
            kind.name()
        };
        let summary = Summary::of(&s, &c, &scenario, transport);
        output::write_run(&out, &c, &summary, diagnostics)
            .map_err(|(p, e)| Failure::Other(format!("writing {}: {e}", p.display())))?;
        let json = serde_json::to_string(&summary).expect("summary serialises");
        Ok((json, c.outcome.failure.map(|f| f.to_string())))
    });
    let (summary, failure) = match result {
        Ok(r) => r,
        Err(Failure::Scenario(e)) => return Err(scenario_error(py, &e)),
        Err(Failure::Other(m)) => return Err(raise(py, "RunError", m, vec![])),
    };
    let (header, columns) =
        read_columns(&out.join("history.csv")).map_err(|m| raise(py, "RunError", m, vec![]))?;
    let bytes = columns
        .iter()
        .map(|c| {
            let raw: Vec<u8> = c.iter().flat_map(|v| v.to_le_bytes()).collect();
            PyBytes::new(py, &raw).unbind()
        })
        .collect();
    Ok((summary, header, bytes, out.display().to_string(), failure))
}

/// history.csv by column: the numbers exactly as written (the shortest text
/// that reads back to the same bits), an empty field as NaN.
fn read_columns(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: empty", path.display()))?
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for (k, l) in lines.enumerate() {
        let fields: Vec<&str> = l.split(',').collect();
        if fields.len() != header.len() {
            return Err(format!("{}: row {} is ragged", path.display(), k + 1));
        }
        for (c, f) in cols.iter_mut().zip(fields) {
            c.push(if f.is_empty() {
                f64::NAN
            } else {
                f.parse()
                    .map_err(|e| format!("{}: row {}: `{f}`: {e}", path.display(), k + 1))?
            });
        }
    }
    Ok((header, cols))
}

/// The bridge's frequencies and mode types, as `vbi modes SCENARIO --json`;
/// optionally the modal model (`export`) and the mode-shape plot (`plot`,
/// SVG with its PNG).
#[pyfunction]
#[pyo3(signature = (scenario, overrides, export=None, plot=None, count=6))]
fn modes(
    py: Python<'_>,
    scenario: String,
    overrides: Vec<String>,
    export: Option<String>,
    plot: Option<String>,
    count: usize,
) -> PyResult<String> {
    let s = load(py, &scenario, &overrides)?;
    let r = py.detach(|| -> Result<String, String> {
        let plan = RunPlan::new(&s);
        let (info, modal) = orchestrator::partitions::bridge_modes(&plan.bridge)
            .map_err(|f| format!("bridge: {f}"))?;
        let need = |what: &str| {
            modal
                .as_ref()
                .ok_or_else(|| format!("{what} needs the modal solver (bridge.solver = \"modal\")"))
        };
        if let Some(p) = &export {
            need("export")?
                .write(Path::new(p))
                .map_err(|e| format!("{p}: {e}"))?;
        }
        if let Some(p) = &plot {
            let svg =
                orchestrator::plot::mode_shapes(&need("plot")?.shapes(), &info.mode_types, count);
            orchestrator::plot::write_figure(Path::new(p), &svg)
                .map_err(|e| format!("{p}: {e}"))?;
        }
        Ok(serde_json::json!({
            "model": info.model,
            "frequencies_hz": info.frequencies_hz,
            "mode_types": info.mode_types,
            "bridge_length_m": info.length_m,
            "supports_m": info.supports_m,
            "girder_offsets_m": info.line_offsets_m,
            "radius_m": info.radius_m,
            "dofs": info.dofs,
        })
        .to_string())
    });
    r.map_err(|m| vbi_error(py, m))
}

/// The vehicle's DOFs, mass, static axle loads and modes, as
/// `vbi vehicle info SCENARIO --json`.
#[pyfunction]
fn vehicle_info(py: Python<'_>, scenario: String, overrides: Vec<String>) -> PyResult<String> {
    let s = load(py, &scenario, &overrides)?;
    let r = py.detach(|| vbi_run::describe_instantiated(&s).map_err(|e| e.to_string()));
    let (info, _) = r.map_err(|m| vbi_error(py, m))?;
    Ok(serde_json::json!({
        "model": info.model,
        "dof_names": info.dof_names,
        "total_mass_kg": info.total_mass_kg,
        "static_axle_loads_n": info.static_axle_loads_n,
        "frequencies_hz": info.modes.iter().map(|m| m.frequency_hz).collect::<Vec<_>>(),
        "modes": info.modes.iter().map(|m| m.description.clone()).collect::<Vec<_>>(),
        "contact_points": info.contacts.len(),
        "wheelbase_m": info.wheelbase_m,
    })
    .to_string())
}

/// Runs in the share `shard` = (i, n) of a sweep (all when `None`).
#[pyfunction]
#[pyo3(signature = (study, shard=None))]
fn sweep_size(py: Python<'_>, study: String, shard: Option<(usize, usize)>) -> PyResult<usize> {
    let s = sweep::SweepFile::load(Path::new(&study)).map_err(|e| sweep_error(py, &e))?;
    Ok(sweep::jobs(&s)
        .iter()
        .filter(|j| shard.is_none_or(|(i, n)| j.index % n == i - 1))
        .count())
}

/// A handle that stops a running [`sweep_run`] from another thread: its
/// workers take no new run; the runs in flight finish and are recorded.
#[pyclass(frozen)]
struct SweepStop(std::sync::Arc<std::sync::atomic::AtomicBool>);

#[pymethods]
impl SweepStop {
    #[new]
    fn new() -> Self {
        Self(std::sync::Arc::default())
    }

    /// Asks the sweep to stop.
    fn stop(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// Runs (or resumes) a sweep, as `vbi sweep STUDY --out OUT`; the summary JSON.
#[pyfunction]
#[pyo3(signature = (study, out, jobs, shard=None, limit=None, vehicle_proc=None, bridge_proc=None,
                    batch=None, batch_memory_mb=None, stop=None))]
#[allow(clippy::too_many_arguments)]
fn sweep_run(
    py: Python<'_>,
    study: String,
    out: String,
    jobs: usize,
    shard: Option<(usize, usize)>,
    limit: Option<usize>,
    vehicle_proc: Option<String>,
    bridge_proc: Option<String>,
    batch: Option<usize>,
    batch_memory_mb: Option<u64>,
    stop: Option<PyRef<'_, SweepStop>>,
) -> PyResult<String> {
    let stop = stop.map(|s| s.0.clone());
    let max = sweep::MAX_BATCH;
    if batch.is_some_and(|b| !(1..=max).contains(&b)) {
        return Err(vbi_error(
            py,
            format!("batch = {}: expected 1 to {max} runs", batch.unwrap_or(0)),
        ));
    }
    if batch_memory_mb == Some(0) {
        return Err(vbi_error(
            py,
            "batch_memory_mb = 0: expected at least 1 MB".into(),
        ));
    }
    if let Some((i, n)) = shard {
        if !(n >= 1 && (1..=n).contains(&i)) {
            return Err(vbi_error(
                py,
                format!("shard ({i}, {n}): expected (I, N) with 1 ≤ I ≤ N"),
            ));
        }
    }
    let r = py.detach(|| {
        sweep::run_sweep(
            Path::new(&study),
            Path::new(&out),
            sweep::SweepOptions {
                jobs: jobs.max(1),
                shard,
                limit,
                progress: false,
                transport: None,
                slaves: sweep::SlaveBinaries {
                    vehicle_proc: vehicle_proc.map(PathBuf::from),
                    bridge_proc: bridge_proc.map(PathBuf::from),
                },
                batch: batch.unwrap_or(sweep::DEFAULT_BATCH),
                batch_memory: batch_memory_mb.map(|mb| mb.saturating_mul(1_000_000)),
                stop,
            },
        )
    });
    let r = r.map_err(|e| sweep_error(py, &e))?;
    Ok(serde_json::to_string(&r).expect("serialises"))
}

/// Merges shard directories into `out` (`vbi sweep merge`); the run count.
#[pyfunction]
fn sweep_merge(py: Python<'_>, dirs: Vec<String>, out: String) -> PyResult<usize> {
    let dirs: Vec<PathBuf> = dirs.into_iter().map(PathBuf::from).collect();
    let r = py.detach(|| sweep::merge(&dirs, Path::new(&out)));
    r.map_err(|e| sweep_error(py, &e))
}

/// A random ISO 8608 profile from a `[road]` table (JSON): the CSV text and
/// the spectrum's Gd(n₀), n₀ and RMS.
#[pyfunction]
fn road_generate(
    py: Python<'_>,
    table: String,
    length: f64,
    dx: f64,
    tracks: usize,
) -> PyResult<(String, f64, f64, f64)> {
    let t: serde_json::Value =
        serde_json::from_str(&table).map_err(|e| vbi_error(py, e.to_string()))?;
    let g = orchestrator::partitions::road_generate(&t, length, dx, tracks)
        .map_err(|m| raise(py, "RoadError", m, vec![]))?;
    Ok((g.csv, g.gd_n0, g.n0, g.rms_m))
}

/// Classifies a profile CSV (`vbi road classify --json`); the PSD plot to `plot`.
#[pyfunction]
#[pyo3(signature = (file, track, segment_length, band, plot=None))]
fn road_classify(
    py: Python<'_>,
    file: String,
    track: usize,
    segment_length: f64,
    band: (f64, f64),
    plot: Option<String>,
) -> PyResult<String> {
    let (c, svg) = orchestrator::partitions::road_classify(
        Path::new(&file),
        track,
        segment_length,
        [band.0, band.1],
        plot.is_some(),
    )
    .map_err(|m| raise(py, "RoadError", m, vec![]))?;
    if let (Some(p), Some(svg)) = (&plot, svg) {
        orchestrator::plot::write_figure(Path::new(p), &svg)
            .map_err(|e| vbi_error(py, format!("{p}: {e}")))?;
    }
    Ok(serde_json::to_string(&c).expect("serialises"))
}

/// `vbi report DIR [--out FILE]`: the report's path.
#[pyfunction]
#[pyo3(signature = (dir, out=None))]
fn report(py: Python<'_>, dir: String, out: Option<String>) -> PyResult<String> {
    let r = py.detach(|| {
        orchestrator::report::write_report(Path::new(&dir), out.as_deref().map(Path::new))
    });
    r.map(|w| w.path.display().to_string())
        .map_err(|e| vbi_error(py, e.to_string()))
}

/// Design-code impact factors, as `vbi code --json`.
#[pyfunction]
#[pyo3(signature = (frequency_hz, span_m, axles=3))]
fn code(frequency_hz: f64, span_m: f64, axles: usize) -> String {
    serde_json::to_string(&orchestrator::codes::Provisions::new(
        frequency_hz,
        span_m,
        axles,
    ))
    .expect("serialises")
}

/// The vbi version these bindings were built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle_info, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_size, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_run, m)?)?;
    m.add_class::<SweepStop>()?;
    m.add_function(wrap_pyfunction!(sweep_merge, m)?)?;
    m.add_function(wrap_pyfunction!(road_generate, m)?)?;
    m.add_function(wrap_pyfunction!(road_classify, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(code, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
