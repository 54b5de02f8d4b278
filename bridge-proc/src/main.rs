//! `bridge-proc` — the bridge partition as a separate process.
//!
//! Started by `vbi run --transport shm`; reads its [`interfaces::BridgeConfig`]
//! as one JSON line on stdin and serves the slave over iceoryx2 shared memory
//! (protocol: [`interfaces::shm`]); with `--describe`, prints the bridge's
//! description instead.

use std::process::ExitCode;

use bridge_proc::Bridge;
use interfaces::BridgeConfig;

// Why not the system allocator: README, Performance ("Allocation").
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    // Log lines `LEVEL target: message` on stderr, which the orchestrator
    // forwards into its own log (interfaces/PROTOCOL.md); the same filter
    // as the orchestrator's (`RUST_LOG`, default `warn`).
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .without_time()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    interfaces::shm::slave_main::<BridgeConfig, _, _, _>(
        "bridge",
        Bridge::new,
        bridge_proc::describe,
    )
}
