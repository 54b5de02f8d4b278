//! `vehicle-proc` — the vehicle partition as a separate process.
//!
//! Started by `vbi run --transport shm`; reads its [`interfaces::VehicleConfig`]
//! as one JSON line on stdin and serves the slave over iceoryx2 shared memory
//! (protocol: [`interfaces::shm`]); with `--describe`, prints the vehicle's
//! description instead.

use std::process::ExitCode;

use interfaces::VehicleConfig;
use vehicle_proc::Vehicle;

fn main() -> ExitCode {
    interfaces::shm::slave_main::<VehicleConfig, _, _, _>(
        "vehicle",
        Vehicle::new,
        vehicle_proc::describe,
    )
}
