//! `vbi measured import`: a record on its own — checks, alignment,
//! processing and modal identification without a model.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::align::Alignment;
use super::compare::first_alignment;
use super::modal::{self, ModalEstimate};
use super::process::{self, LoadedSpan, Processed};
use super::record::{AlignmentMethod, MeasuredRecord, RecordKind, Sensor};
use super::FieldError;

/// What `vbi measured import` reports.
#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    /// The record (file, sidecar, sensors, rate, warnings).
    pub record: MeasuredRecord,
    /// Record length, s.
    pub duration_s: f64,
    /// Where the vehicle was when (crossings with a speed or an entry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alignment: Option<Alignment>,
    /// The first mode, if identified.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modal: Option<ModalEstimate>,
    /// f₁ used for the filters, Hz, and its source.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f1_used_hz: Option<(f64, String)>,
    /// Per sensor: its processing.
    pub processed: Vec<(String, Processed)>,
    /// What could not be done and why.
    pub notes: Vec<String>,
}

/// Analyses an imported record.
pub fn analyse(mut rec: MeasuredRecord) -> Result<ImportReport, FieldError> {
    let fs = rec.sample_rate_hz;
    let mut notes = Vec::new();
    let cx = rec.sidecar.crossing.clone();
    let kind = rec.sidecar.record.kind;
    let best = (0..rec.sensors.len())
        .max_by(|&a, &b| snr(&rec.sensors[a], fs).total_cmp(&snr(&rec.sensors[b], fs)))
        .expect("a record has a sensor");
    let align_sensor = cx
        .alignment_sensor
        .as_ref()
        .and_then(|n| rec.sensor(n))
        .unwrap_or(best);
    let axle_sensor = cx.axle_sensor.as_ref().and_then(|n| rec.sensor(n));
    let mut alignment = None;
    let mut span = LoadedSpan::default();
    if kind == RecordKind::Crossing {
        let method = match cx.alignment {
            Some(AlignmentMethod::Model) | None => {
                if cx.entry_time_s.is_some() {
                    AlignmentMethod::Given
                } else if !cx.axle_times_s.is_empty() || axle_sensor.is_some() {
                    AlignmentMethod::Axles
                } else {
                    AlignmentMethod::Rise
                }
            }
            Some(m) => m,
        };
        let distances: Vec<f64> = Vec::new();
        match first_alignment(&rec, method, &distances, axle_sensor, align_sensor) {
            Ok(a) => {
                span.entry_s = Some(a.entry_time_s);
                match (cx.bridge_length_m, cx.vehicle_length_m) {
                    (Some(l), Some(w)) if a.speed_mps.is_finite() => span.exit_s = Some(a.entry_time_s + (l + w) / a.speed_mps),
                    _ => notes.push(
                        "no speed, crossing.bridge_length_m or crossing.vehicle_length_m: the exit time is unknown (drift from the quiet start only, no free vibration identified)".into(),
                    ),
                }
                alignment = Some(a);
            }
            Err(e) => notes.push(format!("not aligned: {e}")),
        }
    }
    let main = &rec.sensors[align_sensor];
    let (_, _, noise) = super::align::quiet_start(&main.values, fs);
    let guess = rec.sidecar.record.first_frequency_hz;
    let modal = match kind {
        RecordKind::Ambient => {
            modal::ambient(&main.values, fs, rec.time_s[0], guess).map(|mut m| {
                m.sensor = Some(main.name.clone());
                m
            })
        }
        RecordKind::FreeVibration => {
            // from the largest excursion on
            let k = (0..main.values.len())
                .max_by(|&a, &b| main.values[a].abs().total_cmp(&main.values[b].abs()))
                .unwrap_or(0);
            modal::free_decay(&main.values[k..], fs, rec.time_s[k], noise, guess).map(|mut m| {
                m.sensor = Some(main.name.clone());
                m
            })
        }
        RecordKind::Crossing => match span.exit_s {
            Some(e) => {
                let k = rec.time_s.partition_point(|&t| t < e).min(rec.samples - 1);
                let all: Vec<usize> = (0..rec.sensors.len()).collect();
                super::compare::identify_best(&rec, &all, k, guess)
            }
            None => Err(modal::ModalError("the exit time is unknown".into())),
        },
    };
    let modal = match modal {
        Ok(m) => Some(m),
        Err(e) => {
            notes.push(e.to_string());
            None
        }
    };
    let f1 = match (&modal, guess) {
        (Some(m), _) => Some((m.frequency_hz, format!("identified ({})", m.method))),
        (None, Some(g)) => Some((g, "record.first_frequency_hz".into())),
        _ => None,
    };
    if let Some(m) = &modal {
        rec.check_sampling(m.frequency_hz, "the identified first mode");
    }
    let mut processed = Vec::new();
    match &f1 {
        Some((f, _)) => {
            for s in &rec.sensors {
                match process::process(&rec.time_s, &s.values, fs, *f, span, &rec.sidecar.processing, None, &s.si_unit) {
                    Ok(p) => processed.push((s.name.clone(), p)),
                    Err(e) => notes.push(format!("sensor `{}`: {e}", s.name)),
                }
            }
        }
        None => notes.push(
            "f1 unknown (not identified, no record.first_frequency_hz): no filtering, no impact factors".into(),
        ),
    }
    Ok(ImportReport {
        duration_s: rec.time_s[rec.samples - 1] - rec.time_s[0],
        record: rec,
        alignment,
        modal,
        f1_used_hz: f1,
        processed,
        notes,
    })
}

fn snr(s: &Sensor, fs: f64) -> f64 {
    let (_, m, sd) = super::align::quiet_start(&s.values, fs);
    s.values.iter().map(|x| (x - m).abs()).fold(0.0, f64::max) / sd.max(1e-300)
}

/// `processed.csv`: time, front-axle position (if aligned), and per sensor
/// the drift-free record, its quasi-static component and the dynamic
/// (noise-filtered) record, SI.
pub fn write_processed(path: &Path, r: &ImportReport) -> std::io::Result<()> {
    let mut s = String::from("time_s");
    if r.alignment.is_some() {
        s.push_str(",front_axle_x_m");
    }
    for (name, _) in &r.processed {
        let u = r
            .record
            .sensors
            .iter()
            .find(|x| &x.name == name)
            .map_or(String::new(), |x| {
                if x.si_unit.is_empty() {
                    String::new()
                } else {
                    format!("_{}", x.si_unit)
                }
            });
        let _ = write!(s, ",{name}{u},{name}_quasi_static{u},{name}_dynamic{u}");
    }
    s.push('\n');
    for (k, t) in r.record.time_s.iter().enumerate() {
        let _ = write!(s, "{t}");
        if let Some(a) = &r.alignment {
            let _ = write!(s, ",{}", a.front_axle_x(*t));
        }
        for (_, p) in &r.processed {
            let _ = write!(
                s,
                ",{},{},{}",
                p.corrected[k], p.quasi_static[k], p.dynamic[k]
            );
        }
        s.push('\n');
    }
    std::fs::write(path, s)
}
