//! Result files: `summary.json` and `history.csv`.

use std::io::Write;
use std::path::Path;

use interfaces::{BridgeDescription, VehicleDescription};
use serde::Serialize;

use crate::observer::{MonitorSample, StepRecord};
use crate::run::{CouplingStats, Crossing, ImpactFactor};
use crate::scenario::Scenario;

/// The bridge's description as summary.json reports it (a bridge engineer's
/// names: the deck lines of a 3-D model are its girders).
#[derive(Clone, Debug, Serialize)]
pub struct BridgeSummary {
    /// Model name.
    pub model: String,
    /// Deck length, m.
    pub length_m: f64,
    /// Support positions, m.
    pub supports_m: Vec<f64>,
    /// Free DOFs.
    pub dofs: usize,
    /// Natural frequencies, Hz.
    pub frequencies_hz: Vec<f64>,
    /// Monitor stations, m.
    pub monitors_m: Vec<f64>,
    /// Girder of each monitor.
    pub monitor_girders: Vec<usize>,
    /// Girder offsets, m, right to left.
    pub girder_offsets_m: Vec<f64>,
    /// Mode types.
    pub mode_types: Vec<String>,
    /// Horizontal radius, m.
    pub radius_m: Option<f64>,
    /// Deck width, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deck_width_m: Option<f64>,
    /// Length of the vehicle's path on the deck, m.
    pub path_length_m: f64,
    /// The model's mesh and solver in one line.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
}

impl From<&BridgeDescription> for BridgeSummary {
    fn from(b: &BridgeDescription) -> Self {
        Self {
            model: b.model.clone(),
            length_m: b.length_m,
            supports_m: b.supports_m.clone(),
            dofs: b.dofs,
            frequencies_hz: b.frequencies_hz.clone(),
            monitors_m: b.monitors_m.clone(),
            monitor_girders: b.monitor_lines.clone(),
            girder_offsets_m: b.line_offsets_m.clone(),
            mode_types: b.mode_types.clone(),
            radius_m: b.radius_m,
            deck_width_m: b.deck_width_m,
            path_length_m: b.path_length_m,
            mesh: b.mesh.clone(),
        }
    }
}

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
    /// 3-D bridges: the headline girder (index right to left).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output_girder: Option<usize>,
    /// 3-D bridges: impact factors and peaks of every girder at the response point.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub girders: Vec<GirderResult>,
    /// Peak upward reaction of each support line: (dynamic, static), N.
    pub max_reactions_n: Vec<(f64, f64)>,
    /// Named output points: extremes and impact factors.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointResult>,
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
    /// Ride comfort at the driver's seat per ISO 2631-1 (vehicles with a
    /// body: the seat accelerations they report, over the whole run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ride_comfort: Option<crate::comfort::RideComfort>,
    /// Bridge description (frequencies, Hz).
    pub bridge: BridgeSummary,
    /// Vehicle description.
    pub vehicle: VehicleDescription,
    /// The scenario as run (overrides applied, defaults filled in).
    pub scenario: serde_json::Value,
}

impl Summary {
    /// The summary of a crossing of `s` read from `scenario_file` over `transport`.
    #[must_use]
    pub fn of(s: &Scenario, c: &Crossing, scenario_file: &str, transport: &str) -> Self {
        let records = &c.outcome.history.records;
        let offsets = c.outcome.bridge.line_offsets_m.clone();
        let mut vehicle = c.outcome.vehicle.clone();
        // The partition's tables are in `scenario`.
        vehicle.tables.clear();
        Summary {
            vbi_version: env!("CARGO_PKG_VERSION"),
            scenario_file: scenario_file.to_owned(),
            status: c
                .outcome
                .failure
                .as_ref()
                .map_or_else(|| "ok".into(), ToString::to_string),
            transport: transport.to_owned(),
            impact: c.impact,
            output_point_m: s.output_point_m(),
            output_girder: (!offsets.is_empty()).then_some(c.headline),
            girders: girder_results(records, &c.stat, &offsets),
            max_reactions_n: max_reactions(records, &c.stat),
            points: point_results(
                records,
                &c.stat,
                c.steady.as_deref().map(Vec::as_slice),
                &c.outcome.bridge.points,
            ),
            steps: records.len().saturating_sub(1) as u64,
            time_step_s: c.plan.step.as_seconds(),
            simulated_time_s: records.last().map_or(0.0, |r| r.t),
            wall_time_s: c.outcome.wall_time_s,
            coupling: c.outcome.coupling.clone(),
            airborne_fraction: c.outcome.airborne_fraction(),
            min_contact_force_n: c.outcome.min_contact_force_n,
            ride_comfort: ride_comfort(records, &vehicle.motion_monitors, c.plan.step.as_seconds()),
            bridge: BridgeSummary::from(&c.outcome.bridge),
            vehicle,
            scenario: s.record(),
        }
    }
}

/// ISO 2631-1 ride comfort of the seat accelerations in `records` (the axes
/// among `seat_acceleration_{x,y,z}` the vehicle reports), sampled every
/// `dt` s; `None` if it reports none.
#[must_use]
pub fn ride_comfort(
    records: &[StepRecord],
    motion_monitors: &[String],
    dt: f64,
) -> Option<crate::comfort::RideComfort> {
    let axes: Vec<(&str, Vec<f64>)> = ["x", "y", "z"]
        .into_iter()
        .enumerate()
        .filter(|(_, a)| {
            motion_monitors
                .iter()
                .any(|m| *m == format!("seat_acceleration_{a}"))
        })
        .map(|(k, a)| {
            (
                a,
                records
                    .iter()
                    .map(|r| r.seat_acceleration_mps2[k])
                    .collect(),
            )
        })
        .collect();
    if axes.is_empty() {
        return None;
    }
    crate::comfort::ride_comfort(&axes, dt)
}

/// Writes `history.csv`, `summary.json` and, with `diagnostics`,
/// `iterations.csv` and `convergence.csv` of a crossing into `out`.
pub fn write_run(
    out: &Path,
    c: &Crossing,
    summary: &Summary,
    diagnostics: bool,
) -> Result<(), (std::path::PathBuf, std::io::Error)> {
    std::fs::create_dir_all(out).map_err(|e| (out.to_owned(), e))?;
    let hp = out.join("history.csv");
    write_history(
        &hp,
        &c.outcome.history.records,
        &c.stat,
        c.headline,
        c.outcome.bridge.line_offsets_m.len(),
        &c.outcome.tyre_forces,
        &c.outcome.tyre_horizontal,
        &[
            c.outcome.vehicle.monitors.as_slice(),
            c.outcome.vehicle.motion_monitors.as_slice(),
        ]
        .concat(),
        &c.outcome.bridge.points,
        c.steady.as_deref().map(Vec::as_slice),
    )
    .map_err(|e| (hp.clone(), e))?;
    if diagnostics {
        let ip = out.join("iterations.csv");
        write_diagnostics(&ip, &out.join("convergence.csv"), &c.outcome)
            .map_err(|e| (ip.clone(), e))?;
    }
    let sp = out.join("summary.json");
    write_summary(&sp, summary).map_err(|e| (sp.clone(), e))?;
    Ok(())
}

/// One named output point's result.
#[derive(Clone, Debug, Serialize)]
pub struct PointResult {
    /// Point name.
    pub name: String,
    /// Quantity.
    pub quantity: String,
    /// Unit (history.csv suffix; empty for a strain).
    pub unit: String,
    /// Sign convention.
    pub sign: String,
    /// The dynamic extreme in the direction of the static one (signed).
    pub max_dynamic: f64,
    /// The static extreme (signed; the largest |value| of the static reference).
    pub max_static: f64,
    /// `max_dynamic / max_static − 1` (NaN → null where the static response is 0,
    /// e.g. accelerations).
    pub impact_factor: f64,
    /// The largest |dynamic value|.
    pub max_abs_dynamic: f64,
    /// The fraction of the point's static response the kept modes carry.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub static_fraction_of_kept_modes: Option<f64>,
    /// The steady-turn extreme (signed; a steering vehicle on a curved
    /// path): the quasi-static response to the steady turn at the run
    /// speed, its centripetal load and load transfer included.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_steady_turn: Option<f64>,
    /// The dynamic extreme in the direction of the steady-turn one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_dynamic_vs_steady_turn: Option<f64>,
    /// `max_dynamic_vs_steady_turn / max_steady_turn − 1`: the IM that
    /// counts the steady centrifugal effects as static (NaN → null where
    /// the steady response is 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub impact_factor_steady_turn: Option<f64>,
}

/// The reference extreme of point `k` (the largest |value|, signed) and the
/// dynamic extreme in its direction.
fn extremes(records: &[StepRecord], reference: &[MonitorSample], k: usize) -> (f64, f64) {
    let st = reference
        .iter()
        .map(|s| s.point_value[k])
        .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
    let sign = if st < 0.0 { -1.0 } else { 1.0 };
    let dyn_ext = records
        .iter()
        .map(|r| sign * r.monitors.point_value[k])
        .fold(f64::NEG_INFINITY, f64::max)
        * sign;
    (st, dyn_ext)
}

fn ratio_im(dynamic: f64, reference: f64) -> f64 {
    if reference != 0.0 {
        dynamic / reference - 1.0
    } else {
        f64::NAN
    }
}

/// Per named point: dynamic and static extremes and the impact factor. The
/// extremes are taken in the direction of the static response's extreme, so
/// that a hogging or compressive response gets its IM like a sagging one;
/// with a `steady` (steady-turn) reference, the same against it.
#[must_use]
pub fn point_results(
    records: &[StepRecord],
    stat: &[MonitorSample],
    steady: Option<&[MonitorSample]>,
    points: &[interfaces::PointDescription],
) -> Vec<PointResult> {
    points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (st, dyn_ext) = extremes(records, stat, k);
            let steady = steady.map(|s| extremes(records, s, k));
            PointResult {
                name: p.name.clone(),
                quantity: p.quantity.clone(),
                unit: p.unit.clone(),
                sign: p.sign.clone(),
                max_dynamic: dyn_ext,
                max_static: st,
                impact_factor: ratio_im(dyn_ext, st),
                max_abs_dynamic: records
                    .iter()
                    .fold(0.0f64, |a, r| a.max(r.monitors.point_value[k].abs())),
                static_fraction_of_kept_modes: p.static_fraction_of_kept_modes,
                max_steady_turn: steady.map(|s| s.0),
                max_dynamic_vs_steady_turn: steady.map(|s| s.1),
                impact_factor_steady_turn: steady.map(|(st, d)| ratio_im(d, st)),
            }
        })
        .collect()
}

/// The history.csv column of a point: `<name>_<reference><quantity>[_<unit>]`
/// with `reference` empty for the dynamic run, `static_` for the static
/// reference and `steady_turn_` for the steady-turn one.
#[must_use]
pub fn point_column(p: &interfaces::PointDescription, reference: &str) -> String {
    let unit = if p.unit.is_empty() {
        String::new()
    } else {
        format!("_{}", p.unit)
    };
    format!("{}_{}{}{unit}", p.name, reference, p.quantity)
}

/// One girder's result (3-D bridges).
#[derive(Clone, Debug, Serialize)]
pub struct GirderResult {
    /// Girder index, right to left.
    pub girder: usize,
    /// Lateral offset, m.
    pub offset_m: f64,
    /// IM and peaks by deflection and moment.
    #[serde(flatten)]
    pub impact: ImpactFactor,
    /// Peak |torque| of the coupled run and of the static reference, N·m.
    pub max_dynamic_torque_nm: f64,
    /// Peak |torque| of the static reference, N·m.
    pub max_static_torque_nm: f64,
}

/// Per-girder results from the monitors (girder `g` = monitor `g`).
#[must_use]
pub fn girder_results(
    records: &[StepRecord],
    stat: &[MonitorSample],
    offsets: &[f64],
) -> Vec<GirderResult> {
    let peak = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0f64, |a, b| a.max(b.abs()));
    offsets
        .iter()
        .enumerate()
        .map(|(g, &offset_m)| GirderResult {
            girder: g,
            offset_m,
            impact: ImpactFactor::at_monitor(records, stat, g),
            max_dynamic_torque_nm: peak(&mut records.iter().map(|r| r.monitors.torque_nm[g])),
            max_static_torque_nm: peak(&mut stat.iter().map(|s| s.torque_nm[g])),
        })
        .collect()
}

/// Peak upward reaction per support line: (dynamic, static), N.
#[must_use]
pub fn max_reactions(records: &[StepRecord], stat: &[MonitorSample]) -> Vec<(f64, f64)> {
    let n = records.first().map_or(0, |r| r.monitors.reactions);
    (0..n)
        .map(|j| {
            let d = records
                .iter()
                .map(|r| r.monitors.reaction_n[j])
                .fold(f64::NEG_INFINITY, f64::max);
            let s = stat
                .iter()
                .map(|s| s.reaction_n[j])
                .fold(f64::NEG_INFINITY, f64::max);
            (d, s)
        })
        .collect()
}

/// One body monitor: (description name, history column, its value in a record).
type BodyColumn = (&'static str, &'static str, fn(&StepRecord) -> f64);

/// The body monitors a vehicle may report.
const BODY_COLUMNS: [BodyColumn; 8] = [
    ("body_acceleration", "body_acceleration_mps2", |r| {
        r.body_acceleration_mps2
    }),
    ("body_displacement", "body_displacement_m", |r| {
        r.body_displacement_m
    }),
    ("body_pitch", "body_pitch_rad", |r| r.body_pitch_rad),
    ("body_roll", "body_roll_rad", |r| r.body_roll_rad),
    (
        "body_lateral_acceleration",
        "body_lateral_acceleration_mps2",
        |r| r.body_lateral_acceleration_mps2,
    ),
    ("body_yaw_rate", "body_yaw_rate_radps", |r| {
        r.body_yaw_rate_radps
    }),
    ("lateral_offset", "lateral_offset_m", |r| r.lateral_offset_m),
    ("steer_angle", "steer_angle_rad", |r| r.steer_angle_rad),
];

/// Writes `history.csv`: one row per accepted step (headline response first),
/// the body monitors the vehicle reports (`vehicle_monitors`, names as in
/// [`interfaces::VehicleDescription::monitors`]; absent ones are not
/// written), one contact-force column per tyre (`tyre<k>_force_N`, sum over
/// its patch points; a steering vehicle also `tyre<k>_lateral_force_N` and
/// `tyre<k>_longitudinal_force_N`, the forces on the deck, + left / + forward,
/// and `tyre<k>_slip_angle_rad`), and for 3-D bridges the deflection, moment and torque
/// of every girder (`g<k>_…`, dynamic and static), then the support
/// reactions. Every row has as many fields as the header; a value that is
/// not known for a row (the static reference of a record it did not reach)
/// is empty.
pub fn write_history(
    path: &Path,
    records: &[StepRecord],
    stat: &[MonitorSample],
    output: usize,
    girders: usize,
    tyres: &[Vec<f64>],
    tyres_horizontal: &[crate::run::TyreHorizontal],
    vehicle_monitors: &[String],
    points: &[interfaces::PointDescription],
    steady: Option<&[MonitorSample]>,
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(create_fresh(path)?);
    let body: Vec<_> = BODY_COLUMNS
        .iter()
        .filter(|(name, _, _)| vehicle_monitors.iter().any(|m| m == name))
        .collect();
    let n_tyres = tyres.iter().map(Vec::len).max().unwrap_or(0);
    let n_react = records.first().map_or(0, |r| r.monitors.reactions);
    let mut header: Vec<String> = [
        "t",
        "vehicle_x",
        "deflection_m",
        "moment_Nm",
        "contact_force_N",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect();
    header.extend(body.iter().map(|(_, col, _)| (*col).to_owned()));
    header.extend(
        [
            "static_deflection_m",
            "static_moment_Nm",
            "iterations",
            "residual",
        ]
        .iter()
        .map(|s| (*s).to_owned()),
    );
    header.extend((0..n_tyres).map(|k| format!("tyre{}_force_N", k + 1)));
    let n_lateral = tyres_horizontal
        .iter()
        .map(|t| t.lateral_n.len())
        .max()
        .unwrap_or(0);
    for (what, unit) in [
        ("lateral_force", "N"),
        ("longitudinal_force", "N"),
        ("slip_angle", "rad"),
    ] {
        header.extend((0..n_lateral).map(|k| format!("tyre{}_{what}_{unit}", k + 1)));
    }
    for g in 0..girders {
        for q in [
            "deflection_m",
            "moment_Nm",
            "torque_Nm",
            "static_deflection_m",
            "static_moment_Nm",
        ] {
            header.push(format!("g{g}_{q}"));
        }
    }
    header.extend((0..n_react).map(|j| format!("reaction{j}_N")));
    for p in points {
        header.push(point_column(p, ""));
        header.push(point_column(p, "static_"));
        if steady.is_some() {
            header.push(point_column(p, "steady_turn_"));
        }
    }
    writeln!(w, "{}", header.join(","))?;
    let mut row = Row::default();
    for (i, r) in records.iter().enumerate() {
        row.clear();
        let st = stat.get(i);
        let m = &r.monitors;
        for v in [
            r.t,
            r.vehicle_x,
            m.deflection_m[output],
            m.moment_nm[output],
            r.contact_force_n,
        ] {
            row.num(v);
        }
        for (_, _, f) in &body {
            row.num(f(r));
        }
        row.opt(st.map(|s| s.deflection_m[output]));
        row.opt(st.map(|s| s.moment_nm[output]));
        row.int(r.iterations);
        row.num(r.residual);
        let t = tyres.get(i);
        for k in 0..n_tyres {
            row.opt(t.and_then(|t| t.get(k).copied()));
        }
        let t = tyres_horizontal.get(i);
        if let Some(t) = t {
            for part in [&t.lateral_n, &t.longitudinal_n, &t.slip_angle_rad] {
                for k in 0..n_lateral {
                    row.opt(part.get(k).copied());
                }
            }
        } else {
            for _ in 0..3 * n_lateral {
                row.opt(None);
            }
        }
        for g in 0..girders {
            row.num(m.deflection_m[g]);
            row.num(m.moment_nm[g]);
            row.num(m.torque_nm[g]);
            row.opt(st.map(|s| s.deflection_m[g]));
            row.opt(st.map(|s| s.moment_nm[g]));
        }
        for j in 0..n_react {
            row.num(m.reaction_n[j]);
        }
        let sty = steady.and_then(|s| s.get(i));
        for k in 0..points.len() {
            row.num(m.point_value[k]);
            row.opt(st.map(|s| s.point_value[k]));
            if steady.is_some() {
                row.opt(sty.map(|s| s.point_value[k]));
            }
        }
        debug_assert_eq!(row.cells, header.len(), "history.csv row {i} is ragged");
        row.line.push('\n');
        w.write_all(row.line.as_bytes())?;
    }
    w.flush()
}

/// One CSV row being written: cells formatted straight into one line (no
/// text per cell).
#[derive(Default)]
struct Row {
    line: String,
    cells: usize,
    digits: zmij::Buffer,
}

impl Row {
    fn clear(&mut self) {
        self.line.clear();
        self.cells = 0;
    }

    fn next(&mut self) {
        if self.cells > 0 {
            self.line.push(',');
        }
        self.cells += 1;
    }

    /// The shortest text that reads back to the same bits (zmij, as
    /// serde_json writes summary.json: exponent form below 1e-5 and from
    /// 1e16 on, `1e-6`, `1e+16`; `NaN`, `inf`, `-inf`).
    fn num(&mut self, v: f64) {
        self.next();
        self.line.push_str(self.digits.format(v));
    }

    /// An integer cell.
    fn int(&mut self, v: usize) {
        use std::fmt::Write as _;
        self.next();
        write!(self.line, "{v}").expect("formatting into a String");
    }

    /// An empty cell for `None`.
    fn opt(&mut self, v: Option<f64>) {
        match v {
            Some(v) => self.num(v),
            None => self.next(),
        }
    }
}

/// Writes `summary.json` (pretty-printed).
pub fn write_summary(path: &Path, summary: &Summary) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    create_fresh(path)?.write_all((text + "\n").as_bytes())
}

/// Creates `path` as a new, empty file: a regular file already there (a
/// previous run's output) is unlinked first rather than truncated. On ext4
/// (`auto_da_alloc`) truncating a file whose data has not reached the disk
/// yet starts its write-back in the truncating call — ≈ 1.2 ms of a 15 ms
/// `vbi run` (case B) for its history.csv and summary.json, against ≈ 0.35
/// ms to unlink and create them; and a reader that has the old file open
/// keeps reading it whole. A symlink is written through, as `File::create`
/// does.
pub fn create_fresh(path: &Path) -> std::io::Result<std::fs::File> {
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_file()) {
        match std::fs::remove_file(path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    std::fs::File::create(path)
}

/// Writes `iterations.csv` (per step: iterations and final measure values) and
/// `convergence.csv` (per iteration: measure values).
pub fn write_diagnostics(
    iterations: &Path,
    convergence: &Path,
    o: &crate::run::RunOutcome,
) -> std::io::Result<()> {
    let names = o.measure_names.join(",");
    let mut w = std::io::BufWriter::new(create_fresh(iterations)?);
    writeln!(w, "step,t,iterations,{names}")?;
    for (step, t, it, vals) in &o.iteration_log {
        let v: Vec<String> = vals.iter().map(|x| format!("{x:e}")).collect();
        writeln!(w, "{step},{t},{it},{}", v.join(","))?;
    }
    w.flush()?;
    let mut w = std::io::BufWriter::new(create_fresh(convergence)?);
    writeln!(w, "step,iteration,{names}")?;
    for (step, k, vals) in &o.convergence_log {
        let v: Vec<String> = vals.iter().map(|x| format!("{x:e}")).collect();
        writeln!(w, "{step},{k},{}", v.join(","))?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read as _;

    /// A re-run's output replaces the old file (a reader holding the old one
    /// keeps it whole) and is written through a symlink, not over it.
    #[test]
    fn a_fresh_file_replaces_the_old_and_follows_a_symlink() {
        let dir = std::env::temp_dir().join(format!("vbi-create-fresh-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("history.csv");
        std::fs::write(&path, "old run\n").unwrap();
        let mut reader = std::fs::File::open(&path).unwrap();
        create_fresh(&path).unwrap().write_all(b"new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        let mut old = String::new();
        reader.read_to_string(&mut old).unwrap();
        assert_eq!(old, "old run\n");

        let target = dir.join("kept.csv");
        std::fs::write(&target, "old run\n").unwrap();
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        create_fresh(&link).unwrap().write_all(b"new\n").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
