//! Transports: how the orchestrator reaches its slaves.
//!
//! The coupling code sees only `dyn VehicleSlave` / `dyn BridgeSlave`; a
//! transport decides what stands behind them. `inproc` calls the partition
//! libraries directly in this process (through [`crate::partitions`]); `shm` starts `vehicle-proc` and
//! `bridge-proc` as child processes and talks to them through iceoryx2 shared
//! memory ([`shm`]). Both run the same slave code, so results are bit-identical.

pub mod batch;
pub mod shm;

pub use self::shm::{RelayArm, ShmOptions};

use interfaces::{BridgeConfig, BridgeSlave, VehicleConfig, VehicleSlave};
use serde::{Deserialize, Serialize};

/// Which transport connects the orchestrator to its slaves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TransportKind {
    /// Both partitions in this process, called directly through the contract.
    Inproc,
    /// Each partition in its own process, over iceoryx2 zero-copy shared memory.
    #[default]
    Shm,
}

impl TransportKind {
    /// Name for reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::Inproc => "inproc",
            TransportKind::Shm => "shm",
        }
    }
}

/// Failure to create or reach a slave.
#[derive(thiserror::Error, Debug)]
pub enum TransportError {
    /// A slave could not be instantiated (its partition's message and keyed
    /// parameter errors).
    #[error("{role}: {failure}")]
    Build {
        /// `vehicle` or `bridge`.
        role: &'static str,
        /// What the partition said.
        failure: interfaces::BuildFailure,
    },
    /// A slave process could not be started or reached.
    #[error(transparent)]
    Spawn(#[from] shm::SpawnError),
}

/// A connected pair of slaves.
pub struct Slaves {
    /// The vehicle.
    pub vehicle: Box<dyn VehicleSlave>,
    /// The bridge.
    pub bridge: Box<dyn BridgeSlave>,
    /// The shm run id (`None` in-process).
    pub run_id: Option<String>,
    /// The vehicle process may hand its loads straight to the bridge
    /// process (shm, see [`ShmOptions::relay`]); `None` in-process.
    pub relay: Option<RelayArm>,
}

impl std::fmt::Debug for Slaves {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Slaves")
            .field("vehicle", &self.vehicle.info().model)
            .field("bridge", &self.bridge.info().model)
            .finish()
    }
}

/// Instantiates both slaves over `kind`.
pub fn connect(
    kind: TransportKind,
    vehicle: &VehicleConfig,
    bridge: &BridgeConfig,
    opts: &ShmOptions,
) -> Result<Slaves, TransportError> {
    match kind {
        TransportKind::Inproc => Ok(Slaves {
            vehicle: crate::partitions::vehicle_slave(vehicle).map_err(|failure| {
                TransportError::Build {
                    role: "vehicle",
                    failure,
                }
            })?,
            bridge: crate::partitions::bridge_slave(bridge).map_err(|failure| {
                TransportError::Build {
                    role: "bridge",
                    failure,
                }
            })?,
            run_id: None,
            relay: None,
        }),
        TransportKind::Shm => {
            let (v, b, run_id, relay) = shm::connect(vehicle, bridge, opts)?;
            Ok(Slaves {
                vehicle: Box::new(v),
                bridge: Box::new(b),
                run_id: Some(run_id),
                relay,
            })
        }
    }
}

/// Instantiates the slaves of several runs as one batch over shm: one
/// vehicle and one bridge process serve a model per run, and the runs'
/// time loops go through [`batch::run`] (see [`batch`]). Outer error: the
/// processes could not be started; inner: that run's models.
#[allow(clippy::type_complexity)]
pub fn connect_batch(
    runs: &[(&VehicleConfig, &BridgeConfig)],
    opts: &ShmOptions,
) -> Result<(shm::BatchPair, Vec<Result<Slaves, TransportError>>), TransportError> {
    let (pair, connected) = shm::connect_batch(runs, opts)?;
    let slaves = connected
        .into_iter()
        .map(|r| {
            r.map(|(v, b, relay)| Slaves {
                vehicle: Box::new(v),
                bridge: Box::new(b),
                run_id: Some(pair.run_id()),
                relay,
            })
            .map_err(TransportError::Spawn)
        })
        .collect();
    Ok((pair, slaves))
}
