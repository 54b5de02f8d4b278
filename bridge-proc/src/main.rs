//! `bridge-proc` — the bridge partition as a separate process.
//!
//! Started by `vbi run --transport shm`; reads its [`interfaces::BridgeConfig`]
//! as one JSON line on stdin and serves the slave over iceoryx2 shared memory
//! (protocol: [`interfaces::shm`]); with `--describe`, prints the bridge's
//! description instead.

use std::process::ExitCode;

use bridge_proc::Bridge;
use interfaces::BridgeConfig;

fn main() -> ExitCode {
    interfaces::shm::slave_main::<BridgeConfig, _, _, _>(
        "bridge",
        Bridge::new,
        bridge_proc::describe,
    )
}
