//! Result files: `summary.json` and `history.csv`.

use std::io::Write;
use std::path::Path;

use interfaces::{BridgeInfo, VehicleInfo};
use serde::Serialize;

use crate::observer::StepRecord;
use crate::run::{CouplingStats, ImpactFactor};
use crate::scenario::Scenario;

/// Contents of `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// vbi version.
    pub vbi_version: &'static str,
    /// Scenario file.
    pub scenario_file: String,
    /// `ok` or the failure message.
    pub status: String,
    /// Transport used.
    pub transport: String,
    /// Peak responses and impact factors.
    #[serde(flatten)]
    pub impact: ImpactFactor,
    /// Response point, m.
    pub output_point_m: f64,
    /// Accepted steps.
    pub steps: u64,
    /// Time step, s.
    pub time_step_s: f64,
    /// Simulated time, s.
    pub simulated_time_s: f64,
    /// Wall time of the coupled time loop, s.
    pub wall_time_s: f64,
    /// Coupling statistics.
    pub coupling: CouplingStats,
    /// Fraction of the run each tyre was off the deck (tyre separation).
    pub airborne_fraction: Vec<f64>,
    /// Smallest contact force of any point, N (≥ 0 with separation).
    pub min_contact_force_n: f64,
    /// Bridge description (frequencies, Hz).
    pub bridge: BridgeInfo,
    /// Vehicle description.
    pub vehicle: VehicleInfo,
    /// The scenario as run (overrides applied, defaults filled in).
    pub scenario: Scenario,
}

/// Writes `history.csv`: one row per accepted step, with one contact-force
/// column per tyre (`tyre<k>_force_N`, sum over its patch points) if given.
pub fn write_history(
    path: &Path,
    records: &[StepRecord],
    stat: &[(f64, f64)],
    tyres: &[Vec<f64>],
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(
        w,
        "t,vehicle_x,deflection_m,moment_Nm,contact_force_N,body_acceleration_mps2,body_displacement_m,body_pitch_rad,static_deflection_m,static_moment_Nm,iterations,residual"
    )?;
    let n_tyres = tyres.first().map_or(0, Vec::len);
    for k in 0..n_tyres {
        write!(w, ",tyre{}_force_N", k + 1)?;
    }
    writeln!(w)?;
    for (i, r) in records.iter().enumerate() {
        let (sd, sm) = stat.get(i).copied().unwrap_or((f64::NAN, f64::NAN));
        // `{}` on f64 prints the shortest text that reads back to the same bits.
        write!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.t,
            r.vehicle_x,
            r.deflection_m,
            r.moment_nm,
            r.contact_force_n,
            r.body_acceleration_mps2,
            r.body_displacement_m,
            r.body_pitch_rad,
            sd,
            sm,
            r.iterations,
            r.residual
        )?;
        if let Some(t) = tyres.get(i) {
            for f in t {
                write!(w, ",{f}")?;
            }
        }
        writeln!(w)?;
    }
    w.flush()
}

/// Writes `summary.json` (pretty-printed).
pub fn write_summary(path: &Path, summary: &Summary) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    std::fs::write(path, text + "\n")
}

/// Writes `iterations.csv` (per step: iterations and final measure values) and
/// `convergence.csv` (per iteration: measure values).
pub fn write_diagnostics(
    iterations: &Path,
    convergence: &Path,
    o: &crate::run::RunOutcome,
) -> std::io::Result<()> {
    let names = o.measure_names.join(",");
    let mut w = std::io::BufWriter::new(std::fs::File::create(iterations)?);
    writeln!(w, "step,t,iterations,{names}")?;
    for (step, t, it, vals) in &o.iteration_log {
        let v: Vec<String> = vals.iter().map(|x| format!("{x:e}")).collect();
        writeln!(w, "{step},{t},{it},{}", v.join(","))?;
    }
    w.flush()?;
    let mut w = std::io::BufWriter::new(std::fs::File::create(convergence)?);
    writeln!(w, "step,iteration,{names}")?;
    for (step, k, vals) in &o.convergence_log {
        let v: Vec<String> = vals.iter().map(|x| format!("{x:e}")).collect();
        writeln!(w, "{step},{k},{}", v.join(","))?;
    }
    w.flush()
}
