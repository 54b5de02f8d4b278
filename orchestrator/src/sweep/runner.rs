//! Running a sweep: jobs in parallel (`--jobs`), every finished row appended
//! at once, resumption of what is already in `results.csv`, shards and their
//! merge; then statistics and the report.

use std::collections::{hash_map, BTreeMap, HashMap, HashSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use super::spec::{job_scenario, jobs, Job, SweepFile};
use super::store::{
    display_value, header, point_line, points_header, read_points, read_results, row_line,
    PointRow, ResultRow, METRICS,
};
use super::{io, report, SweepError};
use crate::codes::jtg_test_impact;
use crate::run;
use crate::transport::{ShmOptions, TransportKind};

/// What one job gives: its `results.csv` row and, for a successful run, one
/// `points.csv` row per named output point.
#[derive(Clone, Debug, PartialEq)]
pub struct JobOutput {
    /// The run's row.
    pub row: ResultRow,
    /// Its named output points (empty for a failed run).
    pub points: Vec<PointRow>,
}

/// Runs one job; failures become a row with their status. Over `shm` the
/// slave binaries are `slaves`' (default: next to the executable) and the
/// calling thread's pooled slave processes are reused (see
/// [`ShmOptions::reuse_processes`]); call [`crate::transport::shm::drain_pool`]
/// when the thread is done.
#[must_use]
pub fn run_job(
    s: &SweepFile,
    base: &Path,
    job: &Job,
    transport: TransportKind,
    slaves: &SlaveBinaries,
) -> JobOutput {
    let started = Instant::now();
    let ran = (|| {
        let sc = job_scenario(s, base, job).map_err(|e| e.to_string())?;
        let opts = job_shm_options(slaves);
        let plan = sweep_plan(&sc);
        let outcome = run::run_planned(&sc, &plan, transport, &opts).map_err(|e| e.to_string())?;
        Ok((sc, outcome))
    })();
    job_output(job, started, ran)
}

/// A sweep run's plan: its results row reads no per-tyre log.
fn sweep_plan(sc: &crate::scenario::Scenario) -> run::RunPlan {
    run::RunPlan {
        tyre_logs: false,
        ..run::RunPlan::new(sc)
    }
}

/// The shm options of a sweep's runs: pooled processes, `slaves`' binaries.
fn job_shm_options(slaves: &SlaveBinaries) -> ShmOptions {
    ShmOptions {
        reuse_processes: true,
        vehicle_proc: slaves.vehicle_proc.clone(),
        bridge_proc: slaves.bridge_proc.clone(),
        ..ShmOptions::default()
    }
}

/// A run's row and points from its scenario and outcome (or its failure).
/// `wall_time_s` is the time since `started`.
fn job_output(
    job: &Job,
    started: Instant,
    ran: Result<(crate::scenario::Scenario, run::RunOutcome), String>,
) -> JobOutput {
    let mut points = Vec::new();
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
        let (sc, outcome) = ran?;
        if let Some(f) = &outcome.failure {
            // A failed run gets no static reference (it would cost a whole
            // quasi-static crossing for a row that only records the failure).
            return Err(f.to_string());
        }
        let c = run::postprocess(&sc, outcome).map_err(|e| e.to_string())?;
        let values: Vec<String> = job.values.iter().map(|v| display_value(v)).collect();
        points = crate::output::point_results(
            &c.outcome.history.records,
            &c.stat,
            c.steady.as_deref().map(Vec::as_slice),
            &c.outcome.bridge.points,
        )
        .into_iter()
        .map(|p| PointRow {
            key: job.key.clone(),
            cell: job.cell,
            sample: job.sample,
            seed: job.seed,
            values: values.clone(),
            point: p.name,
            quantity: p.quantity,
            unit: p.unit,
            max_dynamic: p.max_dynamic,
            max_static: p.max_static,
            impact_factor: p.impact_factor,
            max_steady_turn: p.max_steady_turn.unwrap_or(f64::NAN),
            impact_factor_steady_turn: p.impact_factor_steady_turn.unwrap_or(f64::NAN),
        })
        .collect();
        let dt = c.plan.step.as_seconds();
        let (out, im) = (c.outcome, c.impact);
        let t: Vec<f64> = out.history.records.iter().map(|r| r.t).collect();
        let w: Vec<f64> = out.history.records.iter().map(|r| r.deflection_m).collect();
        let f1 = out
            .bridge
            .frequencies_hz
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        let comfort =
            crate::output::ride_comfort(&out.history.records, &out.vehicle.motion_monitors, dt);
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
            comfort.as_ref().map_or(f64::NAN, |c| c.vector_sum_mps2),
            comfort.as_ref().map_or(f64::NAN, |c| c.vdv_total_mps175),
            f1,
            match out.bridge.supports_m.as_slice() {
                [a, b, ..] => b - a,
                _ => out.bridge.length_m,
            },
            out.vehicle.static_axle_loads_n.len() as f64,
            0.0,
        ];
        out.history.recycle();
        row.converged = out.failure.is_none();
        if let Some(f) = out.failure {
            return Err(f.to_string());
        }
        Ok(())
    })();
    row.status = match result {
        Ok(()) => "ok".into(),
        Err(e) => {
            points.clear();
            e.replace([',', '\n', '"'], ";")
        }
    };
    row.metrics[METRICS.len() - 1] = started.elapsed().as_secs_f64();
    JobOutput { row, points }
}

/// Runs `jobs` (at most [`interfaces::shm::MAX_BATCH`]) over shm as one
/// batch: one process pair of this thread serves a model per run and the
/// runs' time loops take turns on this thread ([`crate::transport::batch`]),
/// so each hand-off to a process carries every run's request. Each finished
/// run goes to `emit` at once. A run whose models the batch could not build
/// (an FMU that allows one instance per process, say), and every failed run
/// of a batch whose processes did not end well (a crash takes the batch's
/// runs with it), is run again on a pair of its own: only a run that fails
/// by itself is recorded failed, and the others' results are the bits they
/// give alone. Returns how many runs were run again alone.
pub fn run_batch(
    s: &SweepFile,
    base: &Path,
    jobs: &[Job],
    slaves: &SlaveBinaries,
    emit: &mut dyn FnMut(JobOutput),
) -> usize {
    let started = Instant::now();
    let alone = |job: &Job| run_job(s, base, job, TransportKind::Shm, slaves);
    let mut prepared = Vec::new();
    for job in jobs {
        match job_scenario(s, base, job) {
            Ok(sc) => {
                let plan = sweep_plan(&sc);
                prepared.push((job.clone(), sc, plan));
            }
            Err(e) => emit(job_output(job, started, Err(e.to_string()))),
        }
    }
    if prepared.is_empty() {
        return 0;
    }
    let opts = job_shm_options(slaves);
    let configs: Vec<_> = prepared
        .iter()
        .map(|(_, _, plan)| (&plan.vehicle, &plan.bridge))
        .collect();
    let (pair, connected) = match crate::transport::connect_batch(&configs, &opts) {
        Ok(c) => c,
        Err(e) => {
            tracing::warn!(
                "a batch of {} runs could not start ({e}); running them one by one",
                prepared.len()
            );
            for (job, _, _) in &prepared {
                emit(alone(job));
            }
            return prepared.len();
        }
    };
    let (tx, rx) = mpsc::channel::<JobOutput>();
    let mut again = Vec::new();
    let mut tasks: Vec<Box<dyn FnOnce() -> Option<JobOutput>>> = Vec::new();
    for ((job, sc, plan), slaves) in prepared.into_iter().zip(connected) {
        let Ok(mut slaves) = slaves else {
            again.push(job);
            continue;
        };
        let tx = tx.clone();
        tasks.push(Box::new(move || {
            let outcome = run::simulate(&sc, &plan, &mut slaves, &mut []);
            drop(slaves);
            let out = job_output(&job, started, Ok((sc, outcome)));
            // A success is final; a failure waits for the pair's verdict.
            if out.row.status == "ok" {
                let _ = tx.send(out);
                None
            } else {
                Some(out)
            }
        }));
    }
    drop(tx);
    let flush = || {
        pair.flush();
        // Rows of the runs finished in this round, at once.
        for out in rx.try_iter() {
            emit(out);
        }
    };
    let failed = crate::transport::batch::run(tasks, flush);
    for out in rx.try_iter() {
        emit(out);
    }
    let healthy = pair.finish(true);
    for out in failed.into_iter().flatten() {
        if healthy {
            emit(out);
        } else {
            match jobs.iter().find(|j| j.key == out.row.key) {
                Some(job) => again.push(job.clone()),
                None => emit(out),
            }
        }
    }
    if !again.is_empty() {
        tracing::warn!(
            "{} run(s) of a batch of {} ({}) are run again, each on a process pair of its own{}",
            again.len(),
            jobs.len(),
            again
                .iter()
                .map(|j| j.key.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            if healthy {
                " (models the batch could not build)"
            } else {
                ": the batch's processes failed"
            }
        );
    }
    for job in &again {
        emit(alone(job));
    }
    again.len()
}

/// How a sweep is run.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Parallel workers.
    pub jobs: usize,
    /// `(i, n)`: run only jobs with `index % n == i − 1`.
    pub shard: Option<(usize, usize)>,
    /// Stop after this many new runs (testing an interrupted sweep).
    pub limit: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
    /// Transport for every run (default: the sweep file's `transport`).
    pub transport: Option<TransportKind>,
    /// The slave processes of the `shm` runs.
    pub slaves: SlaveBinaries,
    /// Runs per batch over `shm` (1 ..= [`interfaces::shm::MAX_BATCH`];
    /// 1: each run alone on its worker's process pair). See [`run_batch`];
    /// the results do not depend on it.
    pub batch: usize,
    /// Memory the workers' batches may fill with step records together,
    /// bytes (`None`: half of what this process may still take; see
    /// [`super::memory`]). Lowers `batch` where needed.
    pub batch_memory: Option<u64>,
    /// Set (by another thread) to stop the sweep: its workers take no new
    /// run or batch; the runs in flight finish and are recorded, so the
    /// same sweep resumes where it stopped. The Python package sets it on
    /// KeyboardInterrupt; the CLI ends on a signal instead
    /// ([`crate::termination`]).
    pub stop: Option<Arc<AtomicBool>>,
}

/// Runs per batch over shm unless told otherwise (`vbi sweep --batch`).
pub const DEFAULT_BATCH: usize = 64;

/// The most runs a batch may hold (the protocol's [`interfaces::shm::MAX_BATCH`]).
pub const MAX_BATCH: usize = interfaces::shm::MAX_BATCH;

/// Where the `shm` runs of a sweep find their slave processes: `None` is
/// the default of [`ShmOptions`] (next to the running executable, or
/// `$VBI_VEHICLE_PROC` / `$VBI_BRIDGE_PROC`) — a host that is not `vbi`
/// (the Python package) passes its own.
#[derive(Clone, Debug, Default)]
pub struct SlaveBinaries {
    /// The vehicle process.
    pub vehicle_proc: Option<PathBuf>,
    /// The bridge process.
    pub bridge_proc: Option<PathBuf>,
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
    /// Transport of the runs.
    pub transport: TransportKind,
    /// Slave processes started by this sweep (over `shm`: one pair per
    /// worker, plus one per crashed pair replaced).
    pub processes_started: u64,
    /// Runs served by re-instantiated (reused) process pairs (over shm in
    /// batches: models instantiated by a batch line sent to a reused process).
    pub reinstantiations: u64,
    /// Runs of batches run again each on a pair of its own (their batch's
    /// processes failed, or could not build their models; see [`run_batch`]).
    pub rerun_alone: usize,
    /// Runs per batch (1: one run at a time per worker, as in-process): the
    /// requested batch, no more than a worker's share of the runs and than
    /// half the memory holds ([`super::memory`]).
    pub batch: usize,
    /// Stopped early through [`SweepOptions::stop`] (runs are left).
    pub stopped: bool,
}

/// Orders `todo` by `steps` (a run's time steps), most first, in index order
/// among equals. A batch's rounds go on until its longest run ends, so
/// batches of runs of one length waste fewer (the 2 800-crossing study's
/// cells, consecutive, mix 24–56 m spans: an estimated 14 % fewer rounds
/// with batches of 32, 24 % with 64), and the longest batches start first, so the workers
/// end together. The results do not depend on the order (each run computes
/// what it computes alone); results.csv lists the runs as they finish.
fn longest_first(todo: &mut [Job], steps: impl Fn(&Job) -> u64) {
    todo.sort_by_key(|j| (std::cmp::Reverse(steps(j)), j.index));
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
    // (Each cell's steps, for the order of the batches below.)
    let mut cell_steps = HashMap::new();
    for j in &all {
        if let hash_map::Entry::Vacant(e) = cell_steps.entry(j.cell) {
            e.insert(run::RunPlan::new(&job_scenario(&s, &base, j)?).steps);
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
    let points_path = out.join("points.csv");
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
        // Point rows of runs without a results row (killed between the two
        // writes) would be written again: drop them.
        let kept: Vec<PointRow> = read_points(&points_path)?
            .into_iter()
            .filter(|p| done.contains(&p.key))
            .collect();
        write_points(&points_path, &axes, &kept)?;
    } else {
        std::fs::write(&results, header(&axes) + "\n").map_err(io(&results))?;
        std::fs::write(&points_path, points_header(&axes) + "\n").map_err(io(&points_path))?;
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
    let mut points_file = std::fs::OpenOptions::new()
        .append(true)
        .open(&points_path)
        .map_err(io(&points_path))?;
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
    let transport = opts.transport.unwrap_or(s.transport);
    // Batches only over shm, and no larger than a worker's share.
    let workers = opts.jobs.max(1).min(todo.len().max(1));
    let batch = match transport {
        TransportKind::Shm => opts
            .batch
            .clamp(1, interfaces::shm::MAX_BATCH)
            .min(todo.len().div_ceil(workers).max(1)),
        TransportKind::Inproc => 1,
    };
    // A batch keeps its runs' records until they end: no more runs than
    // half the memory left holds (see the memory module).
    let longest = todo.iter().map(|j| cell_steps[&j.cell]).max().unwrap_or(0);
    let run_bytes = (longest + 1) * std::mem::size_of::<crate::observer::StepRecord>() as u64;
    let batch = if batch > 1 {
        let budget = opts.batch_memory.or_else(super::memory::default_budget);
        let fits = super::memory::batch_within(batch, run_bytes, budget, workers);
        if fits < batch {
            tracing::warn!(
                "runs per batch lowered from {batch} to {fits}: a run's step records take \
                 {:.1} MB ({longest} steps) and {workers} worker(s) have {:.0} MB for them \
                 ({})",
                run_bytes as f64 / 1e6,
                budget.unwrap_or(0) as f64 / 1e6,
                if opts.batch_memory.is_some() {
                    "--batch-memory-mb"
                } else {
                    "half the memory this process may still take, from the available memory \
                     and its memory cgroup; --batch-memory-mb sets it"
                }
            );
        }
        fits
    } else {
        batch
    };
    if batch > 1 {
        longest_first(&mut todo, |j| cell_steps[&j.cell]);
    }
    // The runs of one speed share their static reference (the road does not
    // enter it): solved once, not once per profile.
    crate::run::keep_quasi_static_passes();
    let counted = crate::transport::shm::counters();
    let next = AtomicUsize::new(0);
    let rerun = AtomicUsize::new(0);
    let stopped = || {
        opts.stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    };
    let (tx, rx) = mpsc::channel::<JobOutput>();
    let mut failed = 0;
    let mut ran = 0;
    std::thread::scope(|scope| -> Result<(), SweepError> {
        for _ in 0..workers {
            let tx = tx.clone();
            let (todo, next, s, base, slaves, rerun, stopped) =
                (&todo, &next, &s, &base, &opts.slaves, &rerun, &stopped);
            scope.spawn(move || {
                if batch > 1 {
                    loop {
                        if stopped() {
                            break;
                        }
                        let i = next.fetch_add(batch, Ordering::Relaxed);
                        let Some(chunk) = todo.get(i..todo.len().min(i + batch)) else {
                            break;
                        };
                        if chunk.is_empty() {
                            break;
                        }
                        let mut gone = false;
                        let n = run_batch(s, base, chunk, slaves, &mut |out| {
                            gone |= tx.send(out).is_err();
                        });
                        rerun.fetch_add(n, Ordering::Relaxed);
                        if gone {
                            break;
                        }
                    }
                }
                loop {
                    if stopped() {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = todo.get(i) else { break };
                    if tx.send(run_job(s, base, job, transport, slaves)).is_err() {
                        break;
                    }
                }
                // This worker's process pair ends with it.
                crate::transport::shm::drain_pool();
            });
        }
        drop(tx);
        for JobOutput { row, points } in rx {
            // One complete line per finished run, flushed at once: nothing
            // finished is lost if the sweep is killed. Its points go first,
            // so that a run in results.csv has them.
            let mut lines = String::new();
            for p in &points {
                lines.push_str(&point_line(p));
                lines.push('\n');
            }
            points_file
                .write_all(lines.as_bytes())
                .and_then(|()| points_file.flush())
                .map_err(io(&points_path))?;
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
    report::analyse_and_report(out, Some(&s), &base)?;
    let now = crate::transport::shm::counters();
    Ok(SweepSummary {
        jobs: total,
        skipped,
        ran,
        failed,
        wall_time_s: started.elapsed().as_secs_f64(),
        transport,
        processes_started: now.processes_started - counted.processes_started,
        reinstantiations: now.reinstantiations - counted.reinstantiations,
        rerun_alone: rerun.into_inner(),
        batch,
        stopped: ran < todo.len(),
    })
}

/// Writes `points.csv` whole (through a temporary file).
fn write_points(path: &Path, axes: &[String], rows: &[PointRow]) -> Result<(), SweepError> {
    let mut text = points_header(axes) + "\n";
    for r in rows {
        text.push_str(&point_line(r));
        text.push('\n');
    }
    let tmp = path.with_extension("csv.tmp");
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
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
    // Each run's points from the shard its row came from.
    let mut points: Vec<PointRow> = Vec::new();
    let mut taken: HashSet<String> = HashSet::new();
    for d in dirs {
        let mine: Vec<PointRow> = read_points(&d.join("points.csv"))?
            .into_iter()
            .filter(|p| rows.contains_key(&p.key) && !taken.contains(&p.key))
            .collect();
        taken.extend(mine.iter().map(|p| p.key.clone()));
        points.extend(mine);
    }
    points.sort_by_key(|p| (p.cell, p.sample));
    write_points(&out.join("points.csv"), &axes, &points)?;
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
    report::analyse_and_report(out, s.as_ref(), &base)?;
    Ok(rows.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(index: usize, cell: usize) -> Job {
        Job {
            index,
            key: format!("c{cell}s{index}"),
            cell,
            sample: index,
            seed: 0,
            values: Vec::new(),
        }
    }

    /// Batches are filled longest run first, in index order among runs of
    /// one length (so the order is deterministic whatever the cells).
    #[test]
    fn batches_take_the_longest_runs_first_in_index_order_among_equals() {
        let steps = [600_u64, 2_400, 1_200, 2_400];
        let mut todo: Vec<Job> = (0..8).map(|i| job(i, i % 4)).collect();
        todo.reverse();
        longest_first(&mut todo, |j| steps[j.cell]);
        let order: Vec<usize> = todo.iter().map(|j| j.index).collect();
        assert_eq!(order, vec![1, 3, 5, 7, 2, 6, 0, 4]);
    }
}
