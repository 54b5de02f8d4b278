//! # Field tests beside the model
//!
//! A bridge load test measures response histories (deflections by radar or
//! LVDT, strains, accelerations) while a test truck crosses, and a modal test
//! gives the first frequency and damping. This module brings such records
//! beside the simulation:
//!
//! * [`record`] — the measured CSV and its TOML sidecar (sensor → station,
//!   offset, quantity, unit; speed, entry time, axle passages), checked
//!   (file, line, column) and converted to SI and the model's signs;
//! * [`align`] — record time → vehicle position (given, first rise, axle
//!   passages, correlation with the model), with its uncertainty;
//! * [`dsp`] — zero-phase Butterworth filtering (sci-rs), detrending, Welch
//!   spectra, peak interpolation;
//! * [`process`] — drift, noise, quasi-static component, IM by the ratio and
//!   the JTG/T J21-01-2015 trough definitions with their noise bounds;
//! * [`modal`] — f₁ and damping from free vibration or ambient records
//!   (spectral peak, logarithmic decrement, half-power bandwidth, random
//!   decrement), with confidence bounds;
//! * [`compare`] — `vbi compare`: the matching crossing simulated with a
//!   named output point at every sensor, and per sensor the peaks,
//!   calibration coefficients, RMS difference and correlation, f₁ and IM;
//! * [`update`] — scale factors of named scenario keys fitted to the
//!   measured f₁ and static peaks by least squares;
//! * [`report`] — report.md, overlay plots (SVG), JSON;
//! * [`synth`] — synthetic field records with known truth (tests, examples);
//! * [`import`] — `vbi measured import`: a record analysed on its own;
//! * [`cli`] — `vbi measured import` and `vbi compare`.
//!
//! The model is reached only through the scenario (overrides, named output
//! points) and the descriptions the partitions return: nothing here knows a
//! bridge or vehicle model.

pub mod align;
pub mod cli;
pub mod compare;
pub mod dsp;
pub mod import;
pub mod modal;
pub mod process;
pub mod record;
pub mod report;
pub mod synth;
pub mod update;

use std::path::PathBuf;

use interfaces::ParamError;

/// A failed field-test command.
#[derive(thiserror::Error, Debug)]
pub enum FieldError {
    /// A file could not be read.
    #[error("cannot read `{}`: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The measured file is malformed: every problem, with line and column.
    #[error("{}: refused:\n  {}", path.display(), problems.join("\n  "))]
    Record {
        /// The CSV file.
        path: PathBuf,
        /// What is wrong where.
        problems: Vec<String>,
    },
    /// The sidecar has bad keys or values.
    #[error("{}: {}", path.display(), errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// Every error, with its dotted key.
        errors: Vec<ParamError>,
    },
    /// The scenario could not be loaded (with the overrides field tests add).
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The simulation failed.
    #[error(transparent)]
    Run(#[from] crate::run::RunError),
    /// What the record lacks for the requested analysis.
    #[error("{0}")]
    Unusable(String),
    /// Writing results failed.
    #[error("writing `{}`: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}
