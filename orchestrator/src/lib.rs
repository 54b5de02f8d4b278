//! # orchestrator — the master of a vbi co-simulation
//!
//! Reads a scenario, connects the vehicle and bridge slaves through a
//! transport, runs the time loop with the chosen coupling scheme (enforcing
//! convergence of every implicit step), computes the quasi-static reference and
//! the impact factor, and writes the results. The `vbi` binary is a thin shell
//! over [`cli::execute`].
//!
//! * [`scenario`] — TOML scenario → validated [`scenario::Scenario`];
//! * [`coupling`] — convergence measures, acceleration, explicit / serial-implicit schemes;
//! * [`transport`] — how slaves are reached (`inproc`);
//! * [`road`] — profile generation, Welch PSD, ISO 8608 classification, plots;
//! * [`run`] — the time loop, the static reference and the impact factor;
//! * [`monolithic`] — the coupled system solved directly (the reference);
//! * [`observer`], [`output`] — step records, `history.csv`, `summary.json`;
//! * [`bench`] — transport latency and shm-vs-inproc wall time;
//! * [`codes`] — design-code impact factors (JTG D60, AASHTO, CSA S6);
//! * [`sweep`] — parameter sweeps and Monte Carlo studies, statistics, regression, reports;
//! * [`cli`] — the command line.

pub mod bench;
pub mod cli;
pub mod codes;
pub mod coupling;
pub mod monolithic;
pub mod observer;
pub mod output;
pub mod plot;
pub mod road;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod transport;
