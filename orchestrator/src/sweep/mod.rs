//! Parameter sweeps and Monte Carlo studies (`vbi sweep`).
//!
//! A sweep file names a base scenario, axes (any scenario key, e.g.
//! `run.speed_kmh`, `road.class`, `vehicle.mass_scale`) and a number of random
//! samples per cell. Every (cell, sample) is one coupled run; runs go in
//! parallel (`--jobs`), each result is appended to `results.csv` as soon as it
//! is finished (a killed sweep restarted with the same command skips what is
//! there), `--shard i/N` runs a deterministic share, and `vbi sweep merge`
//! joins shards. Statistics, code comparisons, regression and plots are
//! derived from `results.csv` alone.
//!
//! The studies code reaches the models only through the run API
//! ([`crate::run`]) and the partitions' descriptions: it names no partition
//! crate and no model kind.
//!
//! * [`spec`] — the sweep file, its jobs and their scenarios;
//! * [`runner`] — running (and resuming, sharding, merging) a sweep;
//! * [`memory`] — how many runs a worker's batch may hold at once;
//! * [`store`] — `results.csv` and `points.csv`;
//! * [`stats`] — statistics per cell and per axis value (of the headline IM
//!   and of every named output point's), correlation, regression;
//! * [`report`] — stats.json, stats.csv, plots and report.md;
//! * [`slurm`] — sbatch job-array and merge scripts (`--slurm`, `--submit`).

pub mod memory;
pub mod report;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod stats;
pub mod store;

use std::path::{Path, PathBuf};

pub use runner::{
    merge, run_batch, run_job, run_sweep, JobOutput, SlaveBinaries, SweepOptions, SweepSummary,
    DEFAULT_BATCH, MAX_BATCH,
};
pub use spec::{job_scenario, jobs, Axis, Job, RegressionSpec, SweepFile};
pub use stats::{analyse, correlation, fit, Analysis, CellStats, PointStats, Regression, Stats};
pub use store::{read_points, read_results, PointRow, ResultRow, METRICS};

use crate::scenario::ScenarioError;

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
