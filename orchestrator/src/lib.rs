//! # orchestrator — the master of a vbi co-simulation
//!
//! Reads a scenario, connects the vehicle and bridge slaves through a
//! transport, runs the time loop with the chosen coupling scheme (enforcing
//! convergence of every implicit step), computes the quasi-static reference and
//! the impact factor, and writes the results. The `vbi` binary is a thin shell
//! over [`cli::execute`].
//!
//! * [`scenario`] — TOML scenario → validated [`scenario::Scenario`] (the
//!   orchestrator's own tables typed, the partitions' tables raw, and the
//!   partitions' descriptions of their models);
//! * [`partitions`] — the one door to the built-in partition libraries;
//! * [`coupling`] — convergence measures, acceleration, explicit / serial-implicit schemes;
//! * [`transport`] — how slaves are reached (`inproc`, `shm`, batches);
//! * [`run`] — the time loop ([`run::simulate`]), the static reference and
//!   the impact factor ([`run::cross`]);
//! * [`monolithic`] — the coupled system solved directly (the reference);
//! * [`observer`], [`output`] — step records, `history.csv`, `summary.json`;
//! * [`bench`] — transport latency and shm-vs-inproc wall time;
//! * [`codes`] — design-code impact factors (JTG D60, AASHTO, CSA S6);
//! * [`comfort`] — ride comfort at the driver's seat per ISO 2631-1;
//! * [`field`] — measured records beside the model: import and checks,
//!   alignment, processing, modal identification, comparison, updating;
//! * [`sweep`] — parameter sweeps and Monte Carlo studies, statistics, regression, reports,
//!   Slurm job arrays;
//! * [`report`] — `vbi report`: self-contained HTML reports of runs and sweeps;
//! * [`plot`] — SVG figures and their PNGs;
//! * [`progress`] — the progress bar of long crossings;
//! * [`cli`] — the command line;
//! * [`termination`] — ending `vbi` on SIGINT / SIGTERM / SIGHUP without
//!   leaving shared memory behind.

pub mod bench;
pub mod cli;
pub mod codes;
pub mod comfort;
pub mod coupling;
pub mod field;
pub mod monolithic;
pub mod observer;
pub mod output;
pub mod partitions;
pub mod plot;
pub mod progress;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod termination;
pub mod transport;
