//! The command line of field tests: `vbi measured import` and `vbi compare`.

use std::io::Write as _;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::compare::{self, CompareOptions, CompareReport};
use super::import::{self, ImportReport};
use super::record::MeasuredRecord;
use super::report::{self, num};
use super::FieldError;
use crate::transport::{ShmOptions, TransportKind};

/// Prints a line to stdout, ending quietly when the reader has gone.
fn say(text: &str) {
    if let Err(e) = writeln!(std::io::stdout(), "{text}") {
        crate::cli::stdout_failed(&e);
    }
}

/// `vbi measured …`.
#[derive(Debug, Subcommand)]
pub enum MeasuredCommand {
    /// Import and check a measured record (CSV + TOML sidecar): sampling,
    /// alignment, drift, noise, quasi-static component, impact factors, f1
    /// and damping.
    Import(ImportArgs),
}

/// `vbi measured import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The measured CSV (time, then one column per sensor).
    pub file: PathBuf,
    /// The sidecar (default: FILE.toml beside the CSV, if present).
    #[arg(long, value_name = "FILE.toml")]
    pub sidecar: Option<PathBuf>,
    /// Expected first natural frequency, Hz (the 2.56 f1 sampling check;
    /// overrides the sidecar's record.first_frequency_hz).
    #[arg(long, value_name = "HZ")]
    pub first_frequency: Option<f64>,
    /// Write import.json and processed.csv (SI) into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Scenario of the bridge and the test vehicle.
    pub scenario: PathBuf,
    /// The measured crossing (CSV; its sidecar gives speed, lane, sensors).
    pub measured: PathBuf,
    /// The sidecar (default: MEASURED.toml beside the CSV).
    #[arg(long, value_name = "FILE.toml")]
    pub sidecar: Option<PathBuf>,
    /// Override a scenario key (repeatable), as in `vbi run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Fit a scale factor of this scenario key to the measured f1 and static
    /// peaks (repeatable), e.g. `--fit bridge.flexural_rigidity --fit
    /// bridge.mass_per_length`.
    #[arg(long = "fit", value_name = "KEY")]
    pub fit: Vec<String>,
    /// Output directory (report.md, compare.json, one SVG per sensor,
    /// simulated/; default out/compare-<measured file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How the simulation reaches its slaves.
    #[arg(long, value_enum, default_value_t = TransportKind::Inproc)]
    pub transport: TransportKind,
    /// Print one JSON object (compare.json) on stdout.
    #[arg(long)]
    pub json: bool,
}

fn write(path: PathBuf, text: &str) -> Result<(), FieldError> {
    std::fs::write(&path, text).map_err(|source| FieldError::Write { path, source })
}

fn mkdir(path: &PathBuf) -> Result<(), FieldError> {
    std::fs::create_dir_all(path).map_err(|source| FieldError::Write {
        path: path.clone(),
        source,
    })
}

/// `vbi measured import`.
pub fn execute_import(a: &ImportArgs) -> Result<ImportReport, FieldError> {
    let mut rec = MeasuredRecord::load(&a.file, a.sidecar.as_deref())?;
    if let Some(f) = a.first_frequency {
        if !(f > 0.0 && f.is_finite()) {
            return Err(FieldError::Unusable(format!(
                "--first-frequency {f}: a frequency > 0 Hz"
            )));
        }
        rec.sidecar.record.first_frequency_hz = Some(f);
        rec.check_sampling(f, "--first-frequency");
    }
    let r = import::analyse(rec)?;
    for w in &r.record.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(out) = &a.out {
        mkdir(out)?;
        write(
            out.join("import.json"),
            &(serde_json::to_string_pretty(&r).expect("serialises") + "\n"),
        )?;
        let p = out.join("processed.csv");
        import::write_processed(&p, &r).map_err(|source| FieldError::Write { path: p, source })?;
    }
    if a.json {
        say(&serde_json::to_string(&r).expect("serialises"));
        return Ok(r);
    }
    let rec = &r.record;
    say(&format!(
        "{}: {} samples at {:.4} Hz ({:.3} s), {} sensors{}",
        rec.path.display(),
        rec.samples,
        rec.sample_rate_hz,
        r.duration_s,
        rec.sensors.len(),
        rec.sidecar_path
            .as_ref()
            .map(|p| format!(", sidecar {}", p.display()))
            .unwrap_or_default()
    ));
    for s in &rec.sensors {
        say(&format!(
            "  {:<12} {} [{}] at {} m, offset {} m",
            s.name,
            s.quantity,
            s.unit,
            s.station_m.map_or("—".into(), |v| v.to_string()),
            s.offset_m
        ));
    }
    if let Some(al) = &r.alignment {
        say(&format!(
            "  alignment ({:?}): front axle at x = 0 at {:.4} s ± {:.4} s, speed {:.3} km/h; {}",
            al.method,
            al.entry_time_s,
            al.entry_time_std_s,
            al.speed_mps * 3.6,
            al.note
        ));
    }
    if let Some(m) = &r.modal {
        say(&format!(
            "  first mode ({}): f1 = {:.4} ± {:.4} Hz, ζ = {:.4} ± {:.4} (log. decrement, {} half-cycles), {:.4} ± {:.4} (half-power)",
            m.method,
            m.frequency_hz,
            m.frequency_bound_hz,
            m.damping_log_decrement,
            m.damping_log_decrement_bound,
            m.half_cycles,
            m.damping_half_power,
            m.damping_half_power_bound
        ));
    }
    for (name, p) in &r.processed {
        let unit = rec
            .sensors
            .iter()
            .find(|s| &s.name == name)
            .map_or("", |s| s.si_unit.as_str());
        let mut line = format!(
            "  {name:<12} noise {:.4} {} ({}); drift {}",
            report::readable(p.noise_std, unit).0,
            report::readable(p.noise_std, unit).1,
            p.noise_from,
            p.drift_from
        );
        if let Some(k) = p.peaks.as_ref().filter(|k| !k.static_peak.is_finite()) {
            let (d, u) = report::readable(k.dynamic_peak, unit);
            line.push_str(&format!(
                "\n  {:<12} peak {d:.4} {u} (no static part: no impact factor)",
                ""
            ));
        } else if let Some(k) = &p.peaks {
            let (d, u) = report::readable(k.dynamic_peak, unit);
            let (st, _) = report::readable(k.static_peak, unit);
            line.push_str(&format!(
                "\n  {:<12} peak {d:.4} {u}, quasi-static {st:.4} {u}: IM ratio {:.4} ± {:.4}, IM trough (JTG/T J21-01-2015) {:.4} ± {:.4} (2σ)",
                "",
                k.im_ratio,
                2.0 * k.im_ratio_std,
                k.im_trough,
                2.0 * k.im_trough_std
            ));
        }
        say(&line);
    }
    for n in &r.notes {
        say(&format!("  note: {n}"));
    }
    Ok(r)
}

/// `vbi compare`.
pub fn execute_compare(a: &CompareArgs) -> Result<CompareReport, FieldError> {
    let mut rec = MeasuredRecord::load(&a.measured, a.sidecar.as_deref())?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("out").join(format!(
            "compare-{}",
            a.measured
                .file_stem()
                .map_or_else(|| "record".into(), |s| s.to_string_lossy().into_owned())
        ))
    });
    mkdir(&out)?;
    let opts = CompareOptions {
        scenario: a.scenario.clone(),
        overrides: a.overrides.clone(),
        fit: a.fit.clone(),
        transport: a.transport,
        shm: ShmOptions::default(),
    };
    let r = compare::compare(&opts, &mut rec, &out)?;
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    let json = serde_json::to_string_pretty(&r).expect("serialises");
    write(out.join("compare.json"), &(json + "\n"))?;
    write(out.join("report.md"), &report::compare_markdown(&r))?;
    if a.json {
        say(&serde_json::to_string(&r).expect("serialises"));
        return Ok(r);
    }
    say(&format!(
        "vbi compare — {} beside {} ({:.2} km/h; aligned by {:?}, entry at {:.4} ± {:.4} s)",
        r.scenario_file,
        r.measured_file,
        r.speed_kmh,
        r.alignment.method,
        r.alignment.entry_time_s,
        r.alignment.entry_time_std_s
    ));
    say(&format!(
        "  f1: model {:.4} Hz, measured {}",
        r.model.f1_hz,
        r.measured_modal
            .as_ref()
            .map_or("not identified".into(), |m| format!(
                "{:.4} ± {:.4} Hz (ζ {:.4} ± {:.4})",
                m.frequency_hz,
                m.frequency_bound_hz,
                m.damping_log_decrement,
                m.damping_log_decrement_bound
            ))
    ));
    for c in &r.sensors {
        let m = c.measured.peaks.expect("crossing");
        say(&format!(
            "  {:<10} η dynamic {}, η static {} (simulated/measured {}, {}); RMS diff {:.1} % of the peak, correlation {:.4}; IM measured {} ± {} (ratio), {} (trough); simulated {} (crawl)",
            c.name,
            num(c.calibration_coefficient_dynamic, 3),
            num(c.calibration_coefficient_static, 3),
            num(c.simulated_to_measured_dynamic, 3),
            num(c.simulated_to_measured_static, 3),
            100.0 * c.rms_difference_relative,
            c.correlation,
            num(m.im_ratio, 4),
            num(2.0 * m.im_ratio_std, 4),
            num(m.im_trough, 4),
            num(c.simulated_im_crawl, 4)
        ));
    }
    if let Some(u) = &r.updated {
        say(&format!(
            "  updated: {} (f1 {:.4} Hz; RMS residual {:.3} % → {:.3} %)",
            u.fit
                .keys
                .iter()
                .zip(&u.fit.factors)
                .zip(&u.fit.factor_bounds)
                .map(|((k, f), b)| format!("{k} × {f:.4} ± {b:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            u.f1_hz,
            100.0 * u.fit.rms_residual_initial,
            100.0 * u.fit.rms_residual_fitted
        ));
    }
    say(&format!("  report: {}", out.join("report.md").display()));
    Ok(r)
}
