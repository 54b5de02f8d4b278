//! The orchestrator's one door to the built-in partition crates.
//!
//! The orchestrator knows a model only through the description its slave
//! returns ([`VehicleDescription`], [`BridgeDescription`]) — as an FMI master
//! knows an FMU through its model description — and hands each partition its
//! raw scenario tables. This module is where the built-in partitions'
//! libraries are called in-process: instantiating slaves (the `inproc`
//! transport, the static reference), describing them before a run, and the
//! partition-specific tools behind `vbi modes`, `vbi road` and `vbi fmu`.
//! Nothing here matches on a model kind; every function forwards to the
//! partition that owns the model. A slave process swapped in with
//! `--vehicle-proc` / `--bridge-proc` is described by the process itself
//! (`--describe`, see [`interfaces::shm`]).

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use interfaces::{
    BridgeConfig, BridgeDescription, BridgeSlave, BuildFailure, VehicleConfig, VehicleDescription,
    VehicleSlave,
};

pub use vehicle_proc::fmu::package::ExportSummary as FmuExport;
pub use vehicle_proc::fmu::standalone::FmuSummary;
pub use vehicle_proc::params::InputTiming;
pub use vehicle_proc::road::analysis::{Classification, GeneratedProfile};

/// Who describes a partition's model before a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Describer {
    /// The built-in partition library, in this process.
    #[default]
    Builtin,
    /// A slave process (`<binary> --describe`), e.g. a third-party vehicle.
    Process(PathBuf),
}

/// The built-in vehicle slave of `config`, in this process.
pub fn vehicle_slave(config: &VehicleConfig) -> Result<Box<dyn VehicleSlave>, BuildFailure> {
    Ok(Box::new(vehicle_proc::Vehicle::new(config)?))
}

/// The built-in bridge slave of `config`, in this process.
pub fn bridge_slave(config: &BridgeConfig) -> Result<Box<dyn BridgeSlave>, BuildFailure> {
    Ok(Box::new(bridge_proc::Bridge::new(config)?))
}

fn describe_by_process<C: serde::Serialize, D: serde::de::DeserializeOwned>(
    binary: &Path,
    config: &C,
) -> Result<D, BuildFailure> {
    let fail = |message: String| BuildFailure {
        message: format!("{}: {message}", binary.display()),
        errors: Vec::new(),
    };
    let mut child = Command::new(binary)
        .arg("--describe")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| fail(format!("cannot start: {e}")))?;
    let mut stdin = child.stdin.take().expect("piped stdin");
    let line = serde_json::to_string(config).expect("config serialises");
    writeln!(stdin, "{line}").map_err(|e| fail(format!("sending configuration: {e}")))?;
    drop(stdin);
    let mut first = String::new();
    let _ = BufReader::new(child.stdout.take().expect("piped stdout")).read_line(&mut first);
    let _ = child.wait();
    let first = first.trim_end();
    if let Some(json) = first.strip_prefix("DESCRIPTION ") {
        serde_json::from_str(json).map_err(|e| fail(format!("unreadable description: {e}")))
    } else if let Some(json) = first.strip_prefix("FAILED ") {
        Err(serde_json::from_str(json).unwrap_or_else(|_| fail(json.to_owned())))
    } else {
        Err(fail(format!(
            "does not answer --describe (printed `{first}`)"
        )))
    }
}

/// The vehicle's description before a run.
pub fn describe_vehicle(
    config: &VehicleConfig,
    by: &Describer,
) -> Result<VehicleDescription, BuildFailure> {
    match by {
        Describer::Builtin => Ok(vehicle_proc::describe(config)?),
        Describer::Process(p) => describe_by_process(p, config),
    }
}

/// The bridge's description before a run.
pub fn describe_bridge(
    config: &BridgeConfig,
    by: &Describer,
) -> Result<BridgeDescription, BuildFailure> {
    match by {
        Describer::Builtin => Ok(bridge_proc::describe(config)?),
        Describer::Process(p) => describe_by_process(p, config),
    }
}

/// Mode shapes for plots: the vertical component of each mode along each
/// longitudinal deck line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModeShapes {
    /// Stations along the reference line, m.
    pub stations_m: Vec<f64>,
    /// Lateral offsets of the lines, m.
    pub line_offsets_m: Vec<f64>,
    /// Frequencies, Hz.
    pub frequencies_hz: Vec<f64>,
    /// Per mode, per line, the vertical component at each station (up positive).
    pub shapes: Vec<Vec<Vec<f64>>>,
}

/// A bridge's modal model (frequencies, damping, mass-normalised shapes on
/// the deck grid), as `vbi modes` exports it.
#[derive(Debug)]
pub struct ModalModel(bridge_proc::imported::ModalDeck);

impl ModalModel {
    /// Writes it in the layout `model = "imported-modes"` reads (`.json` or `.csv`).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        self.0.write(path)
    }

    /// The shapes along every deck line, for plots.
    #[must_use]
    pub fn shapes(&self) -> ModeShapes {
        let d = &self.0;
        let g = &d.grid;
        let ns = g.stations_m.len();
        ModeShapes {
            stations_m: g.stations_m.clone(),
            line_offsets_m: g.offsets_m.clone(),
            frequencies_hz: d.frequencies_hz.clone(),
            shapes: d
                .shapes
                .iter()
                .map(|s| {
                    (0..g.offsets_m.len())
                        .map(|line| (0..ns).map(|k| s[3 * (line * ns + k)]).collect())
                        .collect()
                })
                .collect(),
        }
    }
}

/// The instantiated bridge's description and, if it is integrated modally,
/// its modal model (`vbi modes`).
pub fn bridge_modes(
    config: &BridgeConfig,
) -> Result<(BridgeDescription, Option<ModalModel>), BuildFailure> {
    let b = bridge_proc::Bridge::new(config)?;
    let info = interfaces::CoSimSlave::info(&b).clone();
    Ok((info, b.modal_deck().map(ModalModel)))
}

/// Generates a random road profile from a `[road]` table (`vbi road generate`).
pub fn road_generate(
    table: &serde_json::Value,
    length: f64,
    dx: f64,
    tracks: usize,
) -> Result<GeneratedProfile, String> {
    vehicle_proc::road::analysis::generate_profile(table, length, dx, tracks)
        .map_err(|e| e.to_string())
}

/// Classifies a measured profile CSV (`vbi road classify`); the PSD plot if `plot`.
pub fn road_classify(
    file: &Path,
    track: usize,
    segment_length: f64,
    band: [f64; 2],
    plot: bool,
) -> Result<(Classification, Option<String>), String> {
    vehicle_proc::road::analysis::classify_file(file, track, segment_length, band, plot)
        .map_err(|e| e.to_string())
}

/// The PSD plot of the random road a vehicle configuration drives on.
#[must_use]
pub fn road_psd_svg(config: &VehicleConfig) -> Option<String> {
    vehicle_proc::road::analysis::road_psd_svg(config)
}

/// Exports the configured vehicle as an FMI 3.0 Co-Simulation FMU.
pub fn fmu_export(
    config: &VehicleConfig,
    library: &Path,
    out: &Path,
    can_get_and_set_state: bool,
) -> Result<FmuExport, String> {
    vehicle_proc::fmu::package::export_config(config, library, out, can_get_and_set_state)
        .map_err(|e| e.to_string())
}

/// What any FMI 3.0 FMU offers and how vbi would map it (`vbi fmu info`),
/// with the mapping of a scenario's raw `[vehicle]` table if given.
pub fn fmu_info(path: &Path, vehicle: Option<&serde_json::Value>) -> Result<FmuSummary, String> {
    vehicle_proc::fmu::standalone::summary(path, vehicle).map_err(|e| e.to_string())
}

/// The contact-force outputs of an FMU's mapping (default outputs of `vbi fmu simulate`).
pub fn fmu_forces(path: &Path, vehicle: Option<&serde_json::Value>) -> Result<Vec<String>, String> {
    vehicle_proc::fmu::standalone::mapped_forces(path, vehicle).map_err(|e| e.to_string())
}

/// Runs an FMU standalone on a table of inputs (`vbi fmu simulate`).
pub fn fmu_simulate(
    path: &Path,
    vehicle: Option<&serde_json::Value>,
    parameters: &std::collections::BTreeMap<String, f64>,
    inputs: &[String],
    outputs: &[String],
    table: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, String> {
    vehicle_proc::fmu::standalone::simulate_standalone(
        path, vehicle, parameters, inputs, outputs, table,
    )
    .map_err(|e| e.to_string())
}
