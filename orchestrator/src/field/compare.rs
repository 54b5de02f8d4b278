//! `vbi compare`: a measured crossing beside the matching simulated one.
//!
//! The scenario is run at the record's speed and lane with a named output
//! point (`[[output.points]]`) at every sensor that has a station, and with
//! enough free vibration to cover the record. The record is aligned to the
//! simulation (given, rise, axles, refined by correlation with the simulated
//! history), both are processed the same way ([`super::process`]) and per
//! sensor the peaks, the calibration coefficients, the RMS difference and
//! the correlation of the aligned histories are reported, with f₁ and IM of
//! both. With `fit` keys the model is updated ([`super::update`]) to the
//! measured f₁ and static peaks and run again.
//!
//! Calibration coefficient (JTG/T J21-01-2015): `η = S_measured /
//! S_simulated`, of the dynamic peaks and of the static peaks (the filtered
//! record against the model's crawl-speed reference). Its inverse,
//! simulated / measured, is reported beside it (the ratio some field
//! studies call the calibration coefficient: "> 0.90 means the model is
//! right").

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::align::{self, Alignment};
use super::modal::{self, ModalEstimate};
use super::process::{self, LoadedSpan, Processed};
use super::record::{AlignmentMethod, MeasuredRecord, RecordKind};
use super::update::{self, UpdateResult};
use super::FieldError;
use crate::observer::StepRecord;
use crate::run::{self, Crossing};
use crate::scenario::Scenario;
use crate::transport::{ShmOptions, TransportKind};

/// What to compare.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// The user's `--set` overrides.
    pub overrides: Vec<String>,
    /// Keys to fit (besides the sidecar's `[update] fit`).
    pub fit: Vec<String>,
    /// Transport of the simulation.
    pub transport: TransportKind,
    /// Its options.
    pub shm: ShmOptions,
}

/// The model side of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct ModelSide {
    /// First vertical bending frequency of the bridge's description, Hz.
    pub f1_hz: f64,
    /// Its mode type.
    pub f1_mode: String,
    /// f₁ and damping identified from the simulated free vibration by the
    /// same method as the record's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identified: Option<ModalEstimate>,
    /// Length of the vehicle's path on the bridge, m.
    pub path_length_m: f64,
    /// Front-to-rear axle distance, m.
    pub vehicle_length_m: f64,
    /// Model time of the front axle's entry, s.
    pub entry_time_s: f64,
    /// The overrides the crossing was run with (besides the user's).
    pub overrides: Vec<String>,
}

/// One sensor, measured and simulated.
#[derive(Clone, Debug, Serialize)]
pub struct SensorComparison {
    /// Sensor name.
    pub name: String,
    /// Quantity.
    pub quantity: String,
    /// SI unit.
    pub unit: String,
    /// Station, m.
    pub station_m: f64,
    /// Offset, m.
    pub offset_m: f64,
    /// The simulated column in `simulated/history.csv`.
    pub history_column: String,
    /// Measured processing.
    pub measured: Processed,
    /// Simulated processing (the same filters on the simulated history at
    /// the model's rate, with the model's f₁).
    pub simulated: Processed,
    /// The simulated history as recorded (band-limited by the logger's
    /// anti-aliasing filter, sampled at the record's times) processed
    /// exactly as the record: the dynamic calibration coefficient, the RMS
    /// difference and the correlation compare the record with it.
    pub simulated_as_recorded: Processed,
    /// Simulated dynamic peak at the model's rate, unfiltered (SI, signed).
    pub simulated_dynamic_peak_model: f64,
    /// Simulated static peak of the crawl-speed reference (SI, signed).
    pub simulated_static_peak_crawl: f64,
    /// The model's IM at this point (dynamic peak / crawl static peak − 1).
    pub simulated_im_crawl: f64,
    /// η of the dynamic peaks, measured / simulated as recorded.
    pub calibration_coefficient_dynamic: f64,
    /// η of the static peaks, measured filtered / simulated crawl.
    pub calibration_coefficient_static: f64,
    /// Simulated / measured dynamic peak.
    pub simulated_to_measured_dynamic: f64,
    /// Simulated / measured static peak.
    pub simulated_to_measured_static: f64,
    /// RMS of measured (drift removed) − simulated as recorded over the
    /// aligned overlap (SI).
    pub rms_difference: f64,
    /// The RMS difference relative to the measured dynamic peak.
    pub rms_difference_relative: f64,
    /// Pearson correlation of the aligned histories.
    pub correlation: f64,
    /// Samples compared.
    pub samples_compared: usize,
    /// The anti-aliasing band the simulated history was passed through, Hz,
    /// and where it came from.
    pub anti_alias_hz: (f64, String),
    /// The overlay plot (file name in the output directory).
    pub plot: String,
}

/// The updated model, run again.
#[derive(Clone, Debug, Serialize)]
pub struct Updated {
    /// The fit.
    pub fit: UpdateResult,
    /// f₁ of the updated model, Hz.
    pub f1_hz: f64,
    /// Per sensor: (name, η dynamic, η static) of the updated model.
    pub calibration: Vec<(String, f64, f64)>,
}

/// Everything `vbi compare` reports.
#[derive(Clone, Debug, Serialize)]
pub struct CompareReport {
    /// vbi version.
    pub vbi_version: &'static str,
    /// Scenario file.
    pub scenario_file: String,
    /// Measured file.
    pub measured_file: String,
    /// Its sidecar.
    pub sidecar_file: Option<String>,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Record sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// The alignment used.
    pub alignment: Alignment,
    /// The first estimate it was refined from (model alignment).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alignment_start: Option<Alignment>,
    /// The model side.
    pub model: ModelSide,
    /// f₁ and damping identified from the record's free vibration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measured_modal: Option<ModalEstimate>,
    /// f₁ used for the record's filters, Hz, and where it came from.
    pub measured_f1_used_hz: (f64, String),
    /// Per sensor.
    pub sensors: Vec<SensorComparison>,
    /// Model updating, if asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub updated: Option<Updated>,
    /// Definitions of what is reported.
    pub definitions: Vec<String>,
    /// Warnings.
    pub warnings: Vec<String>,
}

/// The definitions stated in every report.
#[must_use]
pub fn definitions(static_ratio: f64, noise_ratio: f64, order: usize) -> Vec<String> {
    vec![
        format!("quasi-static component: zero-phase Butterworth low-pass, order {order} applied forward and backward, at {static_ratio} × f1"),
        format!("dynamic record: the drift-free record low-passed at {noise_ratio} × f1 against noise (not filtered at or above 0.8 × Nyquist)"),
        "IM (ratio, vbi's definition): max dynamic / max quasi-static − 1, at the sensor; the model's own IM uses its crawl-speed static reference".into(),
        "IM (trough, JTG/T J21-01-2015): μ = (Y_max − Y_min) / (Y_max + Y_min), Y_max the largest dynamic peak, Y_min the record's value at the first trough of its vibration (record − quasi-static) after the peak, within 1.5/f1".into(),
        "calibration coefficient (JTG/T J21-01-2015): η = measured / simulated, of the dynamic and of the static peaks; simulated / measured is its inverse".into(),
        "f1: undamped natural frequency from the interpolated spectral peak of the free vibration; bounds are 95 %".into(),
    ]
}

fn first_bending(b: &interfaces::BridgeDescription) -> (f64, String) {
    let i = b
        .mode_types
        .iter()
        .position(|m| m == "vertical bending")
        .unwrap_or(0);
    (
        b.frequencies_hz.get(i).copied().unwrap_or(f64::NAN),
        b.mode_types
            .get(i)
            .cloned()
            .unwrap_or_else(|| "mode 1".into()),
    )
}

/// A sensor's point name (a history.csv column prefix).
fn point_name(sensor: &str) -> String {
    sensor
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Loads the scenario with the user's and the sidecar's overrides and
/// `extra`, mapping point errors back to the sensors.
fn load(
    opts: &CompareOptions,
    sidecar_set: &[String],
    extra: &[String],
    points_of: &[(usize, String)],
) -> Result<Scenario, FieldError> {
    let mut o = opts.overrides.clone();
    o.extend(sidecar_set.iter().cloned());
    o.extend(extra.iter().cloned());
    Scenario::load(&opts.scenario, &o).map_err(|e| {
        let msg = e.to_string();
        if msg.contains("output.points[") && !points_of.is_empty() {
            let map: Vec<String> = points_of
                .iter()
                .map(|(i, s)| format!("output.points[{i}] is sensor `{s}`"))
                .collect();
            FieldError::Unusable(format!("{msg}\n  ({})", map.join(", ")))
        } else {
            FieldError::Scenario(e)
        }
    })
}

/// The scenario's raw tree with the user's overrides (for scaling keys).
fn raw_tree(path: &Path) -> Result<serde_json::Value, FieldError> {
    let text = std::fs::read_to_string(path).map_err(|source| FieldError::Read {
        path: path.to_owned(),
        source,
    })?;
    let t: toml::Table = toml::from_str(&text).map_err(|e| {
        FieldError::Scenario(crate::scenario::ScenarioError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })
    })?;
    Ok(serde_json::to_value(t).expect("TOML is JSON"))
}

/// Static peaks of the named points under the crawling vehicle of `s`
/// (signed extremes), and the bridge's f₁: one model evaluation of the
/// update.
fn static_model(
    s: &Scenario,
    positions: &[StepRecord],
    points: &[usize],
    signs: &[f64],
) -> Result<(f64, Vec<f64>), FieldError> {
    let (vehicle, bridge) = run::describe_instantiated(s)?;
    let plan = run::RunPlan::new(s);
    let stat = run::static_reference(&plan, &vehicle, positions)?;
    let peaks = points
        .iter()
        .zip(signs)
        .map(|(&k, &sg)| {
            sg * stat
                .iter()
                .map(|m| sg * m.point_value[k])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    Ok((first_bending(&bridge).0, peaks))
}

/// The simulated history as the record's instrument sees it: band-limited
/// by the logger's anti-aliasing low-pass (`anti_alias_hz`, zero-phase,
/// order 4; none if it is above 0.8 × the model's Nyquist frequency) and
/// sampled at the record's times `t_rec` (model time = record time +
/// `shift`; before the model starts the bridge is at rest, unloaded). The
/// samples cover the record's prefix the model reaches.
fn as_recorded(
    tm: &[f64],
    ys: &[f64],
    fs_model: f64,
    anti_alias_hz: f64,
    t_rec: &[f64],
    shift: f64,
) -> Result<Vec<f64>, super::dsp::DspError> {
    let band = if anti_alias_hz < 0.4 * fs_model {
        super::dsp::lowpass(ys, fs_model, anti_alias_hz, 4)?
    } else {
        ys.to_vec()
    };
    Ok(t_rec
        .iter()
        .map(|&t| t + shift)
        .take_while(|&t| t <= tm[tm.len() - 1])
        .map(|t| {
            if t < tm[0] {
                0.0
            } else {
                super::dsp::interpolate(tm, &band, t).expect("inside the model's time span")
            }
        })
        .collect())
}

/// The aligned overlap of two histories on the record's time base: RMS of
/// the difference, correlation, samples.
fn agreement(meas: &[f64], sim: &[f64]) -> (f64, f64, usize) {
    let pairs: Vec<(f64, f64)> = meas.iter().copied().zip(sim.iter().copied()).collect();
    let n = pairs.len();
    if n < 3 {
        return (f64::NAN, f64::NAN, n);
    }
    let nf = n as f64;
    let rms = (pairs.iter().map(|(a, b)| (a - b).powi(2)).sum::<f64>() / nf).sqrt();
    let ma = pairs.iter().map(|p| p.0).sum::<f64>() / nf;
    let mb = pairs.iter().map(|p| p.1).sum::<f64>() / nf;
    let cov: f64 = pairs.iter().map(|(a, b)| (a - ma) * (b - mb)).sum();
    let va: f64 = pairs.iter().map(|(a, _)| (a - ma).powi(2)).sum();
    let vb: f64 = pairs.iter().map(|(_, b)| (b - mb).powi(2)).sum();
    (rms, cov / (va * vb).sqrt(), n)
}

/// Runs the comparison; writes the simulated run, plots, report.md and
/// compare.json into `out`.
pub fn compare(
    opts: &CompareOptions,
    rec: &mut MeasuredRecord,
    out: &Path,
) -> Result<CompareReport, FieldError> {
    if rec.sidecar.record.kind != RecordKind::Crossing {
        return Err(FieldError::Unusable(format!(
            "{}: record.kind is {:?}; vbi compare needs a crossing",
            rec.path.display(),
            rec.sidecar.record.kind
        )));
    }
    let side = rec.sidecar.clone();
    let cx = &side.crossing;
    let base = load(opts, &side.compare.set, &[], &[])?;
    let distances = align::axle_distances(&base.vehicle.contacts);
    let fs = rec.sample_rate_hz;
    let mut warnings = Vec::new();

    // --- first alignment (speed and entry time) ---
    let chosen = match &cx.alignment_sensor {
        Some(n) => Some(rec.sensor(n).ok_or_else(|| {
            FieldError::Unusable(format!(
                "crossing.alignment_sensor = {n:?} is not a sensor of {}",
                rec.path.display()
            ))
        })?),
        None => None,
    };
    let axle_sensor = match &cx.axle_sensor {
        Some(n) => Some(rec.sensor(n).ok_or_else(|| {
            FieldError::Unusable(format!(
                "crossing.axle_sensor = {n:?} is not a sensor of {}",
                rec.path.display()
            ))
        })?),
        None => None,
    };
    let method = cx.alignment.unwrap_or(if cx.entry_time_s.is_some() {
        AlignmentMethod::Given
    } else if !cx.axle_times_s.is_empty() || axle_sensor.is_some() {
        AlignmentMethod::Axles
    } else {
        AlignmentMethod::Rise
    });
    let refine = cx.alignment != Some(AlignmentMethod::Given);
    let simulated: Vec<usize> = (0..rec.sensors.len())
        .filter(|&i| rec.sensors[i].station_m.is_some() && Some(i) != axle_sensor)
        .collect();
    for (i, s) in rec.sensors.iter().enumerate() {
        if s.station_m.is_none() && Some(i) != axle_sensor {
            warnings.push(format!(
                "sensor `{}` has no station_m in the sidecar: not compared",
                s.name
            ));
        }
    }
    if simulated.is_empty() {
        return Err(FieldError::Unusable(format!(
            "{}: no sensor with a station (sidecar [[sensors]] station_m): nothing to compare",
            rec.path.display()
        )));
    }
    // The alignment sensor: given, else the largest peak over its quiet-start noise.
    let snr = |i: usize| {
        let v = &rec.sensors[i].values;
        let (_, m, s) = align::quiet_start(v, fs);
        v.iter().map(|x| (x - m).abs()).fold(0.0, f64::max) / s.max(1e-300)
    };
    let align_sensor = chosen.unwrap_or_else(|| {
        *simulated
            .iter()
            .max_by(|&&a, &&b| snr(a).total_cmp(&snr(b)))
            .expect("one sensor or more")
    });
    let first = first_alignment(rec, method, &distances, axle_sensor, align_sensor)?;
    if !first.speed_mps.is_finite() {
        return Err(FieldError::Unusable(format!(
            "{}: the vehicle speed is needed (sidecar crossing.speed_kmh or crossing.speed_mps, or axle passages with their distances)",
            rec.sidecar_path.as_ref().unwrap_or(&rec.path).display()
        )));
    }

    // --- the matching crossing ---
    let raw = raw_tree(&opts.scenario)?;
    let speed_key = if raw.get("run").and_then(|r| r.get("speed")).is_some() {
        format!("run.speed={}", first.speed_mps)
    } else {
        format!("run.speed_kmh={}", first.speed_mps * 3.6)
    };
    let mut extra = vec![speed_key];
    if let Some(o) = cx.lane_offset_m {
        extra.push(format!("run.lane_offset_m={o}"));
    }
    let entry_model = base.run.approach_length / first.speed_mps;
    let t_end_model = rec.time_s[rec.samples - 1] - first.entry_time_s + entry_model + 0.5;
    let crossing_end =
        (base.run.approach_length + base.bridge.path_length_m + base.vehicle_length_m())
            / first.speed_mps;
    let free = (t_end_model - crossing_end)
        .max(base.run.free_vibration)
        .min(600.0);
    extra.push(format!("run.free_vibration={free}"));
    let existing: Vec<serde_json::Value> = raw
        .get("output")
        .and_then(|o| o.get("points"))
        .and_then(|p| p.as_array())
        .cloned()
        .unwrap_or_default();
    let mut points = existing.clone();
    let mut points_of = Vec::new();
    // The scenario's own points keep their names; a sensor's point takes
    // the sensor's name, made unique against them.
    let taken = |n: &str, points: &[serde_json::Value]| {
        points
            .iter()
            .any(|p| p.get("name").and_then(|v| v.as_str()) == Some(n))
    };
    for &i in &simulated {
        let s = &rec.sensors[i];
        let mut name = point_name(&s.name);
        while taken(&name, &points) {
            name.push_str("_sensor");
        }
        let mut p = serde_json::json!({
            "name": name,
            "station_m": s.station_m.expect("simulated sensors have a station"),
            "offset_m": s.offset_m,
            "quantity": s.quantity,
        });
        if let Some(sf) = &s.surface {
            p["surface"] = sf.clone().into();
        }
        points_of.push((points.len(), s.name.clone()));
        points.push(p);
    }
    extra.push(format!(
        "output.points={}",
        update::toml_inline(&serde_json::Value::Array(points))
    ));
    let s = load(opts, &side.compare.set, &extra, &points_of)?;
    let c = run::cross(&s, opts.transport, &opts.shm)?;
    if let Some(f) = &c.outcome.failure {
        return Err(FieldError::Unusable(format!(
            "the simulated crossing failed: {f}"
        )));
    }
    let sim_dir = out.join("simulated");
    let summary = crate::output::Summary::of(
        &s,
        &c,
        &opts.scenario.display().to_string(),
        opts.transport.name(),
    );
    crate::output::write_run(&sim_dir, &c, &summary, false)
        .map_err(|(path, source)| FieldError::Write { path, source })?;
    let (f1_model, f1_mode) = first_bending(&c.outcome.bridge);
    rec.check_sampling(f1_model, "the model's first vertical bending mode");
    let records = &c.outcome.history.records;
    let tm: Vec<f64> = records.iter().map(|r| r.t).collect();
    let fs_model = 1.0 / c.plan.step.as_seconds();
    let path_length = c.outcome.bridge.path_length_m;
    let vehicle_length = c.outcome.vehicle.wheelbase_m;
    let exit_model = entry_model + (path_length + vehicle_length) / first.speed_mps;
    let point_index = |i: usize| existing.len() + simulated.iter().position(|&j| j == i).unwrap();
    let sim_series = |i: usize| -> Vec<f64> {
        let k = point_index(i);
        records.iter().map(|r| r.monitors.point_value[k]).collect()
    };

    // --- model alignment ---
    let (alignment, alignment_start) = if refine {
        // The drift (a line through the unloaded samples of the first
        // estimate) would tilt the correlation: removed first.
        let raw_v = &rec.sensors[align_sensor].values;
        let (e0, e1) = (
            first.entry_time_s - 3.0 * first.entry_time_std_s - 2.0 / fs,
            first.entry_time_s
                + (base.bridge.path_length_m + base.vehicle_length_m()) / first.speed_mps
                + 0.5,
        );
        let (a, b) = super::dsp::fit_line(&rec.time_s, raw_v, |i| {
            rec.time_s[i] < e0 || rec.time_s[i] > e1
        })
        .unwrap_or((0.0, 0.0));
        let v: Vec<f64> = raw_v
            .iter()
            .zip(&rec.time_s)
            .map(|(x, t)| x - a - b * t)
            .collect();
        let (_, _, noise) = align::quiet_start(&v, fs);
        let search = (10.0 * first.entry_time_std_s).max(0.5);
        let (t0, std, r) = align::correlate(
            &rec.time_s,
            &v,
            &tm,
            &sim_series(align_sensor),
            entry_model,
            (entry_model - 1.0, exit_model + 1.0),
            first.entry_time_s,
            search,
            noise,
        )
        .ok_or_else(|| {
            FieldError::Unusable(
                "the record does not overlap the simulated crossing: check crossing.entry_time_s and the speed".into(),
            )
        })?;
        (
            Alignment {
                method: AlignmentMethod::Model,
                entry_time_s: t0,
                entry_time_std_s: std,
                speed_mps: first.speed_mps,
                speed_std_mps: first.speed_std_mps,
                sensor: Some(rec.sensors[align_sensor].name.clone()),
                note: format!(
                    "correlation {r:.5} with the simulated `{}`; started from {:?} at {:.4} s",
                    rec.sensors[align_sensor].name, first.method, first.entry_time_s
                ),
            },
            Some(first.clone()),
        )
    } else {
        (first.clone(), None)
    };
    let t0 = alignment.entry_time_s;
    let shift = entry_model - t0; // model time = record time + shift
    let span = LoadedSpan {
        entry_s: Some(t0),
        exit_s: Some(t0 + (path_length + vehicle_length) / alignment.speed_mps),
    };
    let span_model = LoadedSpan {
        entry_s: Some(entry_model),
        exit_s: Some(exit_model),
    };

    // --- modal identification: the free vibration after the exit ---
    let exit_rec = span.exit_s.expect("set");
    let k_exit = rec.time_s.partition_point(|&t| t < exit_rec);
    let measured_modal = if rec.samples - k_exit >= 32 {
        match identify_best(rec, &simulated, k_exit, Some(f1_model)) {
            Ok(m) => Some(m),
            Err(e) => {
                warnings.push(format!(
                    "record: {e}; the model's f1 is used for the filters"
                ));
                None
            }
        }
    } else {
        warnings.push(format!(
            "the record ends {:.2} s after the vehicle left: no free vibration to identify f1 from; the model's f1 is used for the filters",
            rec.time_s[rec.samples - 1] - exit_rec
        ));
        None
    };
    let k_exit_m = tm.partition_point(|&t| t < exit_model);
    let sensor_of_modal = measured_modal
        .as_ref()
        .and_then(|m| m.sensor.as_ref())
        .and_then(|n| rec.sensor(n))
        .unwrap_or(align_sensor);
    let model_modal = modal::free_decay(
        &sim_series(sensor_of_modal)[k_exit_m..],
        fs_model,
        exit_model,
        0.0,
        Some(f1_model),
    )
    .ok()
    .map(|mut m| {
        m.sensor = Some(rec.sensors[sensor_of_modal].name.clone());
        m
    });
    let (f1_meas, f1_source) = match &measured_modal {
        Some(m) => (
            m.frequency_hz,
            "identified from the record's free vibration".to_owned(),
        ),
        None => (
            f1_model,
            "the model (no usable free vibration in the record)".to_owned(),
        ),
    };

    // --- per sensor ---
    let proc_opts = &side.processing;
    let map_dsp = |e: super::dsp::DspError| FieldError::Unusable(e.to_string());
    let (anti_alias, anti_alias_from) = match side.record.anti_alias_hz {
        Some(f) => (f, "record.anti_alias_hz".to_owned()),
        None => (
            0.4 * fs,
            "default 0.4 × the sampling rate (no record.anti_alias_hz)".to_owned(),
        ),
    };
    // The simulated history as recorded, processed as the record is.
    let through_record = |ys: &[f64], unit: &str| -> Result<(Vec<f64>, Processed), FieldError> {
        let y = as_recorded(&tm, ys, fs_model, anti_alias, &rec.time_s, shift).map_err(map_dsp)?;
        let p = process::process(
            &rec.time_s[..y.len()],
            &y,
            fs,
            f1_meas,
            span,
            proc_opts,
            Some(0.0),
            unit,
        )
        .map_err(map_dsp)?;
        Ok((y, p))
    };
    let mut sensors = Vec::new();
    let mut signs = Vec::new();
    for &i in &simulated {
        let sn = &rec.sensors[i];
        let measured = process::process(
            &rec.time_s,
            &sn.values,
            fs,
            f1_meas,
            span,
            proc_opts,
            None,
            &sn.si_unit,
        )
        .map_err(map_dsp)?;
        let ys = sim_series(i);
        let simulated_p = process::process(
            &tm,
            &ys,
            fs_model,
            f1_model,
            span_model,
            proc_opts,
            Some(0.0),
            &sn.si_unit,
        )
        .map_err(map_dsp)?;
        let k = point_index(i);
        let mp = measured.peaks.expect("crossing");
        let sp = simulated_p.peaks.expect("crossing");
        let sign = sp.sign;
        signs.push(sign);
        let crawl = sign
            * c.stat
                .iter()
                .map(|m| sign * m.point_value[k])
                .fold(f64::NEG_INFINITY, f64::max);
        let sim_dyn_peak = sign
            * ys.iter()
                .map(|v| sign * v)
                .fold(f64::NEG_INFINITY, f64::max);
        let (ys_rec, sim_rec) = through_record(&ys, &sn.si_unit)?;
        let sim_rec_peak = sim_rec.peaks.expect("crossing").dynamic_peak;
        let (rms, corr, n) = agreement(&measured.corrected[..ys_rec.len()], &ys_rec);
        let pd = &c.outcome.bridge.points[k];
        let column = crate::output::point_column(pd, "");
        let plot = format!("{}.svg", point_name(&sn.name));
        let series_m: Vec<(f64, f64)> = rec
            .time_s
            .iter()
            .zip(&measured.corrected)
            .map(|(&t, &v)| (t + shift, v))
            .collect();
        let series_s: Vec<(f64, f64)> = rec
            .time_s
            .iter()
            .zip(&ys_rec)
            .map(|(&t, &v)| (t + shift, v))
            .collect();
        let series_q: Vec<(f64, f64)> = rec
            .time_s
            .iter()
            .zip(&measured.quasi_static)
            .map(|(&t, &v)| (t + shift, v))
            .collect();
        let series_c: Vec<(f64, f64)> = tm
            .iter()
            .copied()
            .zip(c.stat.iter().map(|m| m.point_value[k]))
            .collect();
        let t_lo = (entry_model - 1.0).max(tm[0]);
        let t_hi = tm[tm.len() - 1];
        let svg = super::report::overlay_svg(
            &format!(
                "{} — {} ({}), station {} m, offset {} m",
                sn.name,
                sn.quantity,
                pd.sign,
                sn.station_m.unwrap_or(0.0),
                sn.offset_m
            ),
            "model time (s)",
            &format!(
                "{} ({})",
                sn.quantity,
                if sn.si_unit.is_empty() {
                    "strain"
                } else {
                    &sn.si_unit
                }
            ),
            &[
                ("measured (drift removed)", &series_m),
                ("simulated (as recorded)", &series_s),
                ("measured quasi-static", &series_q),
                ("simulated crawl", &series_c),
            ],
            (t_lo, t_hi),
        );
        let plot_path = out.join(&plot);
        std::fs::write(&plot_path, svg).map_err(|source| FieldError::Write {
            path: plot_path.clone(),
            source,
        })?;
        sensors.push(SensorComparison {
            name: sn.name.clone(),
            quantity: sn.quantity.clone(),
            unit: sn.si_unit.clone(),
            station_m: sn.station_m.unwrap_or(0.0),
            offset_m: sn.offset_m,
            history_column: column,
            simulated_static_peak_crawl: crawl,
            simulated_im_crawl: if crawl != 0.0 && mp.static_peak.is_finite() {
                sim_dyn_peak / crawl - 1.0
            } else {
                f64::NAN
            },
            calibration_coefficient_dynamic: mp.dynamic_peak / sim_rec_peak,
            calibration_coefficient_static: if crawl != 0.0 {
                mp.static_peak / crawl
            } else {
                f64::NAN
            },
            simulated_to_measured_dynamic: sim_rec_peak / mp.dynamic_peak,
            simulated_to_measured_static: if crawl != 0.0 {
                crawl / mp.static_peak
            } else {
                f64::NAN
            },
            rms_difference: rms,
            rms_difference_relative: rms / mp.dynamic_peak.abs(),
            correlation: corr,
            samples_compared: n,
            anti_alias_hz: (anti_alias, anti_alias_from.clone()),
            plot,
            measured,
            simulated: simulated_p,
            simulated_as_recorded: sim_rec,
            simulated_dynamic_peak_model: sim_dyn_peak,
        });
    }

    // --- model updating ---
    let mut keys = side.update.fit.clone();
    keys.extend(opts.fit.iter().cloned());
    let updated = if keys.is_empty() {
        None
    } else {
        let mut targets = Vec::new();
        if let Some(m) = &measured_modal {
            targets.push((
                "f1 (Hz)".to_owned(),
                m.frequency_hz,
                m.frequency_bound_hz / 1.96,
            ));
        }
        // the static peaks (not of velocities and accelerations)
        let mut point_ks = Vec::new();
        let mut target_signs = Vec::new();
        for (sc, (&i, &sg)) in sensors.iter().zip(simulated.iter().zip(&signs)) {
            let p = sc.measured.peaks.expect("crossing");
            if p.static_peak.is_finite() && sc.simulated_static_peak_crawl != 0.0 {
                targets.push((
                    format!("{} static peak ({})", sc.name, sc.unit),
                    p.static_peak,
                    p.static_peak_std.max(1e-300),
                ));
                point_ks.push(point_index(i));
                target_signs.push(sg);
            }
        }
        let understood = s.record();
        let mut raw_set = raw.clone();
        // the user's and the sidecar's overrides are part of the base tree
        let user: Vec<String> = opts
            .overrides
            .iter()
            .chain(&side.compare.set)
            .cloned()
            .collect();
        for o in &user {
            apply_override_json(&mut raw_set, o);
        }
        let with_f1 = measured_modal.is_some();
        let mut fit = update::fit(&keys, &targets, |factors| {
            let mut o = extra.clone();
            o.extend(update::overrides(&raw_set, &understood, &keys, factors)?);
            let su = load(opts, &side.compare.set, &o, &points_of)?;
            let (f1, peaks) = static_model(&su, records, &point_ks, &target_signs)?;
            let mut v = Vec::new();
            if with_f1 {
                v.push(f1);
            }
            v.extend(peaks);
            Ok(v)
        })?;
        fit.overrides = update::overrides(&raw_set, &understood, &keys, &fit.factors)?;
        let mut o = extra.clone();
        o.extend(fit.overrides.iter().cloned());
        let su = load(opts, &side.compare.set, &o, &points_of)?;
        let cu: Crossing = run::cross(&su, opts.transport, &opts.shm)?;
        let calibration = simulated
            .iter()
            .zip(&sensors)
            .map(|(&i, sc)| {
                let k = point_index(i);
                let sg = sc.simulated.peaks.map_or(1.0, |p| p.sign);
                let yu: Vec<f64> = cu
                    .outcome
                    .history
                    .records
                    .iter()
                    .map(|r| r.monitors.point_value[k])
                    .collect();
                let dynp = through_record(&yu, &sc.unit)?
                    .1
                    .peaks
                    .expect("crossing")
                    .dynamic_peak;
                let stp = sg
                    * cu.stat
                        .iter()
                        .map(|m| sg * m.point_value[k])
                        .fold(f64::NEG_INFINITY, f64::max);
                let mp = sc.measured.peaks.expect("crossing");
                Ok((
                    sc.name.clone(),
                    mp.dynamic_peak / dynp,
                    mp.static_peak / stp,
                ))
            })
            .collect::<Result<_, FieldError>>()?;
        Some(Updated {
            f1_hz: first_bending(&cu.outcome.bridge).0,
            fit,
            calibration,
        })
    };

    warnings.extend(rec.warnings.iter().cloned());
    let p = &side.processing;
    Ok(CompareReport {
        vbi_version: env!("CARGO_PKG_VERSION"),
        scenario_file: opts.scenario.display().to_string(),
        measured_file: rec.path.display().to_string(),
        sidecar_file: rec.sidecar_path.as_ref().map(|p| p.display().to_string()),
        speed_kmh: alignment.speed_mps * 3.6,
        sample_rate_hz: fs,
        alignment,
        alignment_start,
        model: ModelSide {
            f1_hz: f1_model,
            f1_mode,
            identified: model_modal,
            path_length_m: path_length,
            vehicle_length_m: vehicle_length,
            entry_time_s: entry_model,
            overrides: extra,
        },
        measured_modal,
        measured_f1_used_hz: (f1_meas, f1_source),
        sensors,
        updated,
        definitions: definitions(p.static_cutoff_ratio, p.noise_cutoff_ratio, p.filter_order),
        warnings,
    })
}

/// `KEY=VALUE` applied to a JSON tree (as the scenario loader does, for the
/// base values of fitted keys).
fn apply_override_json(tree: &mut serde_json::Value, spec: &str) {
    let Some((key, raw)) = spec.split_once('=') else {
        return;
    };
    let value = toml::from_str::<toml::Table>(&format!("v = {}", raw.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .map(|v| serde_json::to_value(v).expect("TOML is JSON"));
    let Some(value) = value else {
        return;
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    let mut node = tree;
    for p in &parts[..parts.len() - 1] {
        let Some(o) = node.as_object_mut() else {
            return;
        };
        node = o
            .entry((*p).to_owned())
            .or_insert_with(|| serde_json::Value::Object(serde_json::Map::new()));
    }
    if let Some(o) = node.as_object_mut() {
        o.insert(parts[parts.len() - 1].to_owned(), value);
    }
}

/// The first mode from the free vibration after sample `from` of every
/// candidate sensor: the estimate with the smallest relative frequency bound.
pub fn identify_best(
    rec: &MeasuredRecord,
    candidates: &[usize],
    from: usize,
    guess_hz: Option<f64>,
) -> Result<ModalEstimate, modal::ModalError> {
    let fs = rec.sample_rate_hz;
    let mut best: Option<ModalEstimate> = None;
    let mut last_err = modal::ModalError("no sensor".into());
    for &i in candidates {
        let v = &rec.sensors[i].values;
        let (_, _, noise) = align::quiet_start(v, fs);
        match modal::free_decay(&v[from..], fs, rec.time_s[from], noise, guess_hz) {
            Ok(mut m) => {
                m.sensor = Some(rec.sensors[i].name.clone());
                let q = |m: &ModalEstimate| m.frequency_bound_hz / m.frequency_hz;
                if best.as_ref().is_none_or(|b| q(&m) < q(b)) {
                    best = Some(m);
                }
            }
            Err(e) => {
                last_err = modal::ModalError(format!("sensor `{}`: {}", rec.sensors[i].name, e.0))
            }
        }
    }
    best.ok_or(last_err)
}

/// The alignment before any model is run: given, axles or rise.
pub fn first_alignment(
    rec: &MeasuredRecord,
    method: AlignmentMethod,
    distances: &[f64],
    axle_sensor: Option<usize>,
    align_sensor: usize,
) -> Result<Alignment, FieldError> {
    let cx = &rec.sidecar.crossing;
    let fs = rec.sample_rate_hz;
    let dt = 1.0 / fs;
    Ok(match method {
        AlignmentMethod::Given => Alignment {
            method,
            entry_time_s: cx.entry_time_s.ok_or_else(|| {
                FieldError::Unusable(
                    "crossing.entry_time_s is needed for alignment = \"given\"".into(),
                )
            })?,
            entry_time_std_s: cx.entry_time_uncertainty_s.unwrap_or(dt),
            speed_mps: cx.speed().unwrap_or(f64::NAN),
            speed_std_mps: 0.0,
            sensor: None,
            note: "entry time and speed as given in the sidecar".into(),
        },
        AlignmentMethod::Axles => {
            let dists: Vec<f64> = if cx.axle_offsets_m.is_empty() {
                distances.to_vec()
            } else {
                std::iter::once(0.0)
                    .chain(cx.axle_offsets_m.iter().copied())
                    .collect()
            };
            let (times, sigma, note) = if !cx.axle_times_s.is_empty() {
                (
                    cx.axle_times_s.clone(),
                    cx.entry_time_uncertainty_s.unwrap_or(dt / 12f64.sqrt()),
                    format!("axle passages as given at {} m", cx.axle_station_m),
                )
            } else {
                let k = axle_sensor.ok_or_else(|| {
                    FieldError::Unusable(
                        "alignment = \"axles\" needs crossing.axle_times_s or crossing.axle_sensor"
                            .into(),
                    )
                })?;
                let steps = align::detect_steps(&rec.time_s, &rec.sensors[k].values);
                if steps.len() < dists.len().clamp(1, 2) {
                    return Err(FieldError::Unusable(format!(
                        "axle sensor `{}`: {} steps found, {} axles expected",
                        rec.sensors[k].name,
                        steps.len(),
                        dists.len()
                    )));
                }
                let take = if dists.is_empty() {
                    steps.len()
                } else {
                    dists.len().min(steps.len())
                };
                let note = format!(
                    "{} steps of `{}` at {} m: {}",
                    take,
                    rec.sensors[k].name,
                    cx.axle_station_m,
                    steps[..take]
                        .iter()
                        .map(|(t, d)| format!("{t:.3} s ({d:.4e} {})", rec.sensors[k].si_unit))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                (
                    steps[..take].iter().map(|s| s.0).collect(),
                    dt / 12f64.sqrt(),
                    note,
                )
            };
            let (ta, sa, v, sv) = align::fit_axles(&times, &dists, sigma, cx.speed())
                .ok_or_else(|| {
                    FieldError::Unusable(
                        "axle passages: give the speed, or two or more axles with their distances (crossing.axle_offsets_m)".into(),
                    )
                })?;
            let x = cx.axle_station_m;
            Alignment {
                method,
                entry_time_s: ta - x / v,
                entry_time_std_s: (sa * sa + (x * sv / (v * v)).powi(2)).sqrt(),
                speed_mps: v,
                speed_std_mps: sv,
                sensor: axle_sensor.map(|k| rec.sensors[k].name.clone()),
                note,
            }
        }
        AlignmentMethod::Rise | AlignmentMethod::Model => {
            let s = &rec.sensors[align_sensor];
            let r = align::detect_rise(
                &rec.time_s,
                &s.values,
                fs,
                rec.sidecar.processing.rise_threshold_sigma,
            )
            .ok_or_else(|| {
                FieldError::Unusable(format!(
                    "sensor `{}`: no rise above {} × the noise of its first 0.5 s (the record must start before the vehicle enters)",
                    s.name, rec.sidecar.processing.rise_threshold_sigma
                ))
            })?;
            Alignment {
                method: AlignmentMethod::Rise,
                entry_time_s: r.t0,
                entry_time_std_s: r.std,
                speed_mps: cx.speed().unwrap_or(f64::NAN),
                speed_std_mps: 0.0,
                sensor: Some(s.name.clone()),
                note: format!(
                    "onset of `{}` rising at {:.4e} {}/s",
                    s.name, r.slope, s.si_unit
                ),
            }
        }
    })
}
