//! `vbi` — command-line entry point; all logic lives in the library.

use std::process::ExitCode;

use clap::Parser;

// Why not the system allocator: README, Performance ("Allocation").
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    if let Err(e) = orchestrator::termination::end_cleanly_on_signals() {
        tracing::warn!("no clean end on SIGINT / SIGTERM: {e}");
    }
    let cli = orchestrator::cli::Cli::parse();
    match orchestrator::cli::execute(cli).map_err(anyhow::Error::from) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
