//! Converts mass-normalised modes printed by an FE program as a global nodal
//! table into vbi's modal-deck layout (`model = "imported-modes"`).
//!
//! ```text
//! cargo run -p bridge-proc --example modal_from_global -- NODES.csv OUT.json [RADIUS_M]
//! ```
//!
//! NODES.csv: `mode,frequency_hz,damping_ratio,x_m,y_m,uz[,rx,ry]` — one row per
//! mode and deck node (z up; the deck's reference line starts at the origin
//! heading +X, curving left with radius RADIUS_M if given) — optionally with
//! modal surface-strain columns in deck directions (`strain_longitudinal_top`,
//! …, passed through; docs/shell-decks.md tells how to print them). See
//! `bridge_proc::imported::from_global_table`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: modal_from_global NODES.csv OUT.json|OUT.csv [RADIUS_M]");
        return ExitCode::from(2);
    }
    let radius = match args.get(2).map(|r| r.parse::<f64>()) {
        None => None,
        Some(Ok(r)) => Some(r),
        Some(Err(e)) => {
            eprintln!("RADIUS_M = {:?}: {e}", args[2]);
            return ExitCode::from(2);
        }
    };
    let text = match std::fs::read_to_string(&args[0]) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{}: {e}", args[0]);
            return ExitCode::FAILURE;
        }
    };
    match bridge_proc::imported::from_global_table(&text, radius) {
        Ok(deck) => {
            if let Err(e) = deck.write(std::path::Path::new(&args[1])) {
                eprintln!("{}: {e}", args[1]);
                return ExitCode::FAILURE;
            }
            println!(
                "{}: {} modes on {} lines × {} stations",
                args[1],
                deck.shapes.len(),
                deck.grid.offsets_m.len(),
                deck.grid.stations_m.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{}: {e}", args[0]);
            ExitCode::FAILURE
        }
    }
}
