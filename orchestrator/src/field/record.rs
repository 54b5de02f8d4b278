//! Measured response histories: the CSV file, its TOML sidecar, the checks.
//!
//! The CSV has a header line, then one row per sample: time first, one
//! column per sensor. Lines starting with `#` are comments. A header cell may
//! carry its unit in brackets, `G1 [mm]`; the sidecar (`FILE.toml` beside
//! `FILE.csv`, or `--sidecar`) maps each column to a sensor (quantity,
//! station, offset, unit, sign) and describes the crossing (speed, entry
//! time or axle passages) and the processing. Every value is converted to SI
//! on import and to the model's sign convention (deflection downward
//! positive). A file is refused — with the file, the line, the column and
//! what is wrong, every problem at once — for a malformed row, a value that
//! is not a finite number, time that does not increase, a gap or uneven
//! sampling; sampling below 2.56 f₁ is warned about.

use std::path::{Path, PathBuf};

use interfaces::validation::{parse_table, Checker};
use interfaces::ParamError;
use serde::{Deserialize, Serialize};

use super::FieldError;

/// What the record is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecordKind {
    /// A vehicle crossing (approach, crossing, free vibration after it).
    #[default]
    Crossing,
    /// A free-vibration (decay) record, e.g. after a drop or a release.
    FreeVibration,
    /// Ambient vibration (traffic, wind): identified by the random decrement.
    Ambient,
}

/// How record time is tied to the vehicle position.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignmentMethod {
    /// `crossing.entry_time_s` and the speed as given.
    Given,
    /// The first rise of the response above the noise, extrapolated back to
    /// its start (the front axle entering the bridge).
    Rise,
    /// Axle passages (`crossing.axle_times_s`, or the steps of
    /// `crossing.axle_sensor`) fitted with the axle spacings.
    Axles,
    /// `vbi compare`: the lag that best correlates the record with the
    /// simulated history (started from the given or rise estimate).
    Model,
}

/// Drift removal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Drift {
    /// A least-squares line through the quiet parts (before the vehicle
    /// enters, after it has left), removed from the whole record.
    #[default]
    Linear,
    /// Their mean only.
    Constant,
    /// Nothing removed.
    None,
}

/// `[record]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSection {
    /// What the record is.
    #[serde(default)]
    pub kind: RecordKind,
    /// Nominal sampling rate, Hz (checked against the time column, ±1 %).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling_rate_hz: Option<f64>,
    /// Allowed deviation of one time step from the median step (fraction):
    /// a longer step is a gap, a shorter one uneven sampling.
    #[serde(default = "default_step_tolerance")]
    pub step_tolerance: f64,
    /// Expected first natural frequency, Hz, for the 2.56 f₁ sampling check
    /// (`vbi compare` takes the model's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_frequency_hz: Option<f64>,
    /// The logger's anti-aliasing low-pass, Hz: `vbi compare` passes the
    /// simulated history through the same band before comparing (default
    /// 0.4 × the sampling rate, i.e. 0.8 × Nyquist, a usual logger design).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anti_alias_hz: Option<f64>,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

fn default_step_tolerance() -> f64 {
    0.5
}

impl Default for RecordSection {
    fn default() -> Self {
        Self {
            kind: RecordKind::default(),
            sampling_rate_hz: None,
            step_tolerance: default_step_tolerance(),
            first_frequency_hz: None,
            anti_alias_hz: None,
            description: None,
        }
    }
}

/// `[crossing]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossingSection {
    /// Vehicle speed, km/h (or `speed_mps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_kmh: Option<f64>,
    /// Vehicle speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// Record time at which the front axle reaches the bridge's left end
    /// (x = 0), s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entry_time_s: Option<f64>,
    /// Its uncertainty (one standard deviation), s (default: one sample).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entry_time_uncertainty_s: Option<f64>,
    /// How record time is tied to the vehicle position (default: `given`
    /// with `entry_time_s`, `axles` with axle passages, else `rise`; `vbi
    /// compare` refines any of them by `model` unless `given`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<AlignmentMethod>,
    /// Sensor used for `rise` and `model` alignment (default: the one with
    /// the largest peak-to-noise ratio).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment_sensor: Option<String>,
    /// Axle passage times at `axle_station_m`, s, front axle first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axle_times_s: Vec<f64>,
    /// Station of the axle detector (tape switch, or the support whose
    /// reaction shows the axles), m from the left end.
    #[serde(default)]
    pub axle_station_m: f64,
    /// Distances of each axle behind the front axle, m (`vbi compare`
    /// takes the vehicle's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axle_offsets_m: Vec<f64>,
    /// A sensor whose record steps at each axle passage over
    /// `axle_station_m` (a support reaction, a shear gauge at the support).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_sensor: Option<String>,
    /// Lane centreline offset, m (+ left), passed to the model as
    /// `run.lane_offset_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_offset_m: Option<f64>,
    /// Length of the vehicle's path on the bridge, m (import only; `vbi
    /// compare` takes the model's): with the vehicle length, when it has left.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge_length_m: Option<f64>,
    /// Front-to-rear axle distance, m (import only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle_length_m: Option<f64>,
}

impl CrossingSection {
    /// The speed, m/s, if given.
    #[must_use]
    pub fn speed(&self) -> Option<f64> {
        self.speed_mps.or(self.speed_kmh.map(|v| v / 3.6))
    }
}

/// `[processing]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessingSection {
    /// Cut-off of the quasi-static component, as a fraction of f₁.
    #[serde(default = "default_static_cutoff")]
    pub static_cutoff_ratio: f64,
    /// Cut-off of the noise filter of the dynamic record, as a multiple of
    /// f₁ (not applied when at or above 0.8 of the Nyquist frequency).
    #[serde(default = "default_noise_cutoff")]
    pub noise_cutoff_ratio: f64,
    /// Butterworth order of both filters (each applied forward and backward).
    #[serde(default = "default_order")]
    pub filter_order: usize,
    /// Drift removal.
    #[serde(default)]
    pub drift: Drift,
    /// `rise` alignment: the response has risen when it exceeds this many
    /// noise standard deviations.
    #[serde(default = "default_rise_sigma")]
    pub rise_threshold_sigma: f64,
}

fn default_static_cutoff() -> f64 {
    0.5
}
fn default_noise_cutoff() -> f64 {
    3.0
}
fn default_order() -> usize {
    4
}
fn default_rise_sigma() -> f64 {
    5.0
}

impl Default for ProcessingSection {
    fn default() -> Self {
        Self {
            static_cutoff_ratio: default_static_cutoff(),
            noise_cutoff_ratio: default_noise_cutoff(),
            filter_order: default_order(),
            drift: Drift::default(),
            rise_threshold_sigma: default_rise_sigma(),
        }
    }
}

/// `[[sensors]]`: one column of the CSV.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// The CSV column (header name without the unit).
    pub column: String,
    /// Sensor name in reports (default: the column).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The response it measures, as the model's named output points call it
    /// (`deflection`, `velocity`, `acceleration`, `moment`, …); default from
    /// the unit (length → deflection, m/s² → acceleration, N·m → moment,
    /// N → reaction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Unit of the column (if not in the header): m, mm, um, m/s, mm/s,
    /// m/s2, mm/s2, g, N*m, kN*m, N, kN, strain, ue.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Station along the bridge, m from the left end (needed by `vbi compare`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station_m: Option<f64>,
    /// Lateral offset, m (+ left): on a grillage, the girder line.
    #[serde(default)]
    pub offset_m: f64,
    /// Surface of a plate or shell model (`top`, `bottom`, `mid`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    /// The record is positive in the opposite sense to the model (e.g. a
    /// displacement sensor reading upward positive): multiplied by −1.
    #[serde(default)]
    pub invert: bool,
    /// Calibration factor applied after the unit conversion.
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

/// `[update]`: model updating by `vbi compare`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdateSection {
    /// Scenario keys whose values are scaled to fit the measured f₁ and
    /// static peaks (e.g. `bridge.flexural_rigidity`; `[*]` scales every
    /// element of an array, `[i]` one).
    #[serde(default)]
    pub fit: Vec<String>,
}

/// `[compare]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareSection {
    /// Scenario overrides for the matching crossing (`KEY=VALUE`, as `--set`).
    #[serde(default)]
    pub set: Vec<String>,
}

/// The sidecar file.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Sidecar {
    /// `[record]`.
    pub record: RecordSection,
    /// `[crossing]`.
    pub crossing: CrossingSection,
    /// `[processing]`.
    pub processing: ProcessingSection,
    /// `[[sensors]]`.
    pub sensors: Vec<SensorSpec>,
    /// `[update]`.
    pub update: UpdateSection,
    /// `[compare]`.
    pub compare: CompareSection,
}

const SECTIONS: [&str; 6] = [
    "record",
    "crossing",
    "processing",
    "sensors",
    "update",
    "compare",
];

impl Sidecar {
    /// Reads and validates a sidecar file.
    pub fn load(path: &Path) -> Result<Self, FieldError> {
        let text = std::fs::read_to_string(path).map_err(|source| FieldError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses sidecar text (`path` for messages).
    pub fn parse(text: &str, path: &Path) -> Result<Self, FieldError> {
        let bad = |errors: Vec<ParamError>| FieldError::Sidecar {
            path: path.to_owned(),
            errors,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            bad(vec![ParamError {
                key: String::new(),
                value: String::new(),
                allowed: e.to_string().trim().to_owned(),
            }])
        })?;
        let json = serde_json::to_value(&table).expect("TOML is JSON");
        let mut errors = Vec::new();
        for k in table.keys() {
            if !SECTIONS.contains(&k.as_str()) {
                errors.push(ParamError {
                    key: k.clone(),
                    value: String::new(),
                    allowed: format!(
                        "unknown section; expected one of {}",
                        SECTIONS.map(|s| format!("`{s}`")).join(", ")
                    ),
                });
            }
        }
        fn take<T: serde::de::DeserializeOwned + Default>(
            json: &serde_json::Value,
            name: &str,
            errors: &mut Vec<ParamError>,
        ) -> T {
            parse_table::<T>(name, json.get(name))
                .map_err(|e| errors.push(e))
                .unwrap_or_default()
        }
        let record: RecordSection = take(&json, "record", &mut errors);
        let crossing: CrossingSection = take(&json, "crossing", &mut errors);
        let processing: ProcessingSection = take(&json, "processing", &mut errors);
        let update: UpdateSection = take(&json, "update", &mut errors);
        let compare: CompareSection = take(&json, "compare", &mut errors);
        let sensors: Vec<SensorSpec> = match json.get("sensors") {
            None => Vec::new(),
            Some(v) => parse_table::<Vec<SensorSpec>>("sensors", Some(v))
                .map_err(|e| errors.push(e))
                .unwrap_or_default(),
        };
        let s = Sidecar {
            record,
            crossing,
            processing,
            sensors,
            update,
            compare,
        };
        if errors.is_empty() {
            errors.extend(s.validate());
        }
        if errors.is_empty() {
            Ok(s)
        } else {
            Err(bad(errors))
        }
    }

    fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("");
        let r = &self.record;
        if let Some(f) = r.sampling_rate_hz {
            c.range("record.sampling_rate_hz", f, 0.1, 1e6, false, "Hz");
        }
        c.range(
            "record.step_tolerance",
            r.step_tolerance,
            0.01,
            0.99,
            false,
            "fraction of the median step",
        );
        if let Some(f) = r.first_frequency_hz {
            c.range("record.first_frequency_hz", f, 0.01, 1000.0, false, "Hz");
        }
        if let Some(f) = r.anti_alias_hz {
            c.range("record.anti_alias_hz", f, 0.01, 1e6, false, "Hz");
        }
        let x = &self.crossing;
        match (x.speed_kmh, x.speed_mps) {
            (Some(_), Some(_)) => c.fail(
                "crossing.speed_kmh",
                "both `speed_kmh` and `speed_mps`".into(),
                "give one of them".into(),
            ),
            (Some(v), None) => c.range("crossing.speed_kmh", v, 0.036, 540.0, false, "km/h"),
            (None, Some(v)) => c.range("crossing.speed_mps", v, 0.01, 150.0, false, "m/s"),
            (None, None) => {}
        }
        if let Some(u) = x.entry_time_uncertainty_s {
            c.range(
                "crossing.entry_time_uncertainty_s",
                u,
                0.0,
                60.0,
                false,
                "s",
            );
        }
        if x.alignment == Some(AlignmentMethod::Given) && x.entry_time_s.is_none() {
            c.fail(
                "crossing.alignment",
                "\"given\"".into(),
                "needs crossing.entry_time_s (s, record time of the front axle at x = 0)".into(),
            );
        }
        if x.alignment == Some(AlignmentMethod::Axles)
            && x.axle_times_s.is_empty()
            && x.axle_sensor.is_none()
        {
            c.fail(
                "crossing.alignment",
                "\"axles\"".into(),
                "needs crossing.axle_times_s or crossing.axle_sensor".into(),
            );
        }
        if x.axle_times_s.windows(2).any(|w| w[1] <= w[0]) {
            c.fail(
                "crossing.axle_times_s",
                format!("{:?}", x.axle_times_s),
                "increasing times, s, front axle first".into(),
            );
        }
        if x.axle_offsets_m
            .iter()
            .any(|&d| !(d > 0.0 && d.is_finite()))
            || x.axle_offsets_m.windows(2).any(|w| w[1] <= w[0])
        {
            c.fail(
                "crossing.axle_offsets_m",
                format!("{:?}", x.axle_offsets_m),
                "increasing distances > 0 m of each axle behind the front axle".into(),
            );
        }
        if let Some(l) = x.bridge_length_m {
            c.range("crossing.bridge_length_m", l, 0.1, 1e5, false, "m");
        }
        if let Some(l) = x.vehicle_length_m {
            c.range("crossing.vehicle_length_m", l, 0.0, 1000.0, false, "m");
        }
        if let Some(o) = x.lane_offset_m {
            c.range("crossing.lane_offset_m", o, -50.0, 50.0, false, "m");
        }
        let p = &self.processing;
        c.range(
            "processing.static_cutoff_ratio",
            p.static_cutoff_ratio,
            0.01,
            0.95,
            false,
            "× f1",
        );
        c.range(
            "processing.noise_cutoff_ratio",
            p.noise_cutoff_ratio,
            1.2,
            100.0,
            false,
            "× f1",
        );
        c.count("processing.filter_order", p.filter_order, 1, 10);
        c.range(
            "processing.rise_threshold_sigma",
            p.rise_threshold_sigma,
            2.0,
            100.0,
            false,
            "noise standard deviations",
        );
        for (i, s) in self.sensors.iter().enumerate() {
            let key = |k: &str| format!("sensors[{i}].{k}");
            if let Some(u) = &s.unit {
                if unit(u).is_none() {
                    c.fail(&key("unit"), format!("{u:?}"), UNITS_ALLOWED.into());
                }
            }
            if let Some(st) = s.station_m {
                c.range(
                    &key("station_m"),
                    st,
                    0.0,
                    1e5,
                    false,
                    "m from the left end",
                );
            }
            c.range(&key("offset_m"), s.offset_m, -100.0, 100.0, false, "m");
            if !(s.scale.is_finite() && s.scale != 0.0) {
                c.fail(
                    &key("scale"),
                    format!("{}", s.scale),
                    "a finite non-zero factor".into(),
                );
            }
            if self.sensors[..i].iter().any(|o| o.column == s.column) {
                c.fail(
                    &key("column"),
                    format!("{:?}", s.column),
                    "each column once".into(),
                );
            }
        }
        for (i, k) in self.update.fit.iter().enumerate() {
            if k.trim().is_empty() || !k.contains('.') {
                c.fail(
                    &format!("update.fit[{i}]"),
                    format!("{k:?}"),
                    "a dotted scenario key such as \"bridge.flexural_rigidity\"".into(),
                );
            }
        }
        c.finish()
    }
}

/// A unit: (SI unit name as the model's point descriptions write it, factor
/// to SI).
#[must_use]
pub fn unit(u: &str) -> Option<(&'static str, f64)> {
    let u = u.trim();
    Some(match u {
        "m" => ("m", 1.0),
        "cm" => ("m", 1e-2),
        "mm" => ("m", 1e-3),
        "um" | "µm" | "μm" => ("m", 1e-6),
        "m/s" | "mps" => ("mps", 1.0),
        "mm/s" => ("mps", 1e-3),
        "m/s2" | "m/s^2" | "m/s²" | "mps2" => ("mps2", 1.0),
        "mm/s2" | "mm/s^2" | "mm/s²" => ("mps2", 1e-3),
        "g" => ("mps2", 9.806_65),
        "N*m" | "N·m" | "Nm" => ("Nm", 1.0),
        "kN*m" | "kN·m" | "kNm" => ("Nm", 1e3),
        "MN*m" | "MN·m" | "MNm" => ("Nm", 1e6),
        "N" => ("N", 1.0),
        "kN" => ("N", 1e3),
        "strain" | "1" => ("", 1.0),
        "ue" | "µε" | "με" | "microstrain" => ("", 1e-6),
        _ => return None,
    })
}

const UNITS_ALLOWED: &str = "one of m, cm, mm, um (deflection); m/s, mm/s; m/s2, mm/s2, g; N*m, kN*m, MN*m; N, kN; strain, ue";

/// The quantity a unit implies when the sidecar does not name one.
fn default_quantity(si: &str) -> &'static str {
    match si {
        "m" => "deflection",
        "mps" => "velocity",
        "mps2" => "acceleration",
        "Nm" => "moment",
        "N" => "reaction",
        _ => "strain",
    }
}

/// One measured channel, in SI and the model's sign convention.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sensor {
    /// Name.
    pub name: String,
    /// The CSV column.
    pub column: String,
    /// Quantity.
    pub quantity: String,
    /// SI unit (`m`, `mps`, `mps2`, `Nm`, `N`; empty for strain).
    pub si_unit: String,
    /// Unit as written.
    pub unit: String,
    /// Station, m.
    pub station_m: Option<f64>,
    /// Lateral offset, m.
    pub offset_m: f64,
    /// Surface.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    /// The samples, SI.
    #[serde(skip)]
    pub values: Vec<f64>,
}

/// An imported record.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeasuredRecord {
    /// The CSV file.
    pub path: PathBuf,
    /// The sidecar, if any.
    pub sidecar_path: Option<PathBuf>,
    /// The sidecar's contents (defaults if none).
    pub sidecar: Sidecar,
    /// Sample times, s.
    #[serde(skip)]
    pub time_s: Vec<f64>,
    /// Sensors, in column order.
    pub sensors: Vec<Sensor>,
    /// Sampling rate from the median step, Hz.
    pub sample_rate_hz: f64,
    /// Samples per sensor.
    pub samples: usize,
    /// Warnings found on import.
    pub warnings: Vec<String>,
}

/// Split a header cell `name [unit]` (or `name (unit)`).
fn header_cell(cell: &str) -> (String, Option<String>) {
    let c = cell.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let (Some(a), true) = (c.rfind(open), c.ends_with(close)) {
            let name = c[..a].trim().to_owned();
            let unit = c[a + 1..c.len() - 1].trim().to_owned();
            return (name, Some(unit));
        }
    }
    (c.to_owned(), None)
}

/// Problems reported at most (the count of the rest is given).
const MAX_PROBLEMS: usize = 20;

impl MeasuredRecord {
    /// Reads `csv` with its sidecar (`sidecar`, or `FILE.toml` beside it if
    /// present) and checks it.
    pub fn load(csv: &Path, sidecar: Option<&Path>) -> Result<Self, FieldError> {
        let side_path = match sidecar {
            Some(p) => Some(p.to_owned()),
            None => {
                let p = csv.with_extension("toml");
                p.exists().then_some(p)
            }
        };
        let side = match &side_path {
            Some(p) => Sidecar::load(p)?,
            None => Sidecar::default(),
        };
        let text = std::fs::read_to_string(csv).map_err(|source| FieldError::Read {
            path: csv.to_owned(),
            source,
        })?;
        Self::parse(&text, csv, side_path, side)
    }

    /// Parses CSV text with a parsed sidecar.
    pub fn parse(
        text: &str,
        path: &Path,
        sidecar_path: Option<PathBuf>,
        sidecar: Sidecar,
    ) -> Result<Self, FieldError> {
        let mut problems: Vec<String> = Vec::new();
        let mut more = 0usize;
        let mut problem = |problems: &mut Vec<String>, p: String| {
            if problems.len() < MAX_PROBLEMS {
                problems.push(p);
            } else {
                more += 1;
            }
        };
        let refuse = |mut problems: Vec<String>, more: usize| {
            if more > 0 {
                problems.push(format!("… and {more} more problems"));
            }
            FieldError::Record {
                path: path.to_owned(),
                problems,
            }
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((header_line, header)) = lines.next() else {
            return Err(refuse(vec!["no header line (and no data)".into()], 0));
        };
        let cells: Vec<(String, Option<String>)> = header.split(',').map(header_cell).collect();
        let (tname, tunit) = &cells[0];
        let time_factor = match (tname.as_str(), tunit.as_deref()) {
            ("time" | "t" | "time_s", None | Some("s")) => 1.0,
            ("time" | "t", Some("ms")) | ("time_ms", None) => 1e-3,
            _ => {
                return Err(refuse(
                    vec![format!(
                        "line {header_line}, column 1: `{}` — the first column must be the time: `time [s]`, `time_s`, `t` or `time [ms]`",
                        header.split(',').next().unwrap_or("").trim()
                    )],
                    0,
                ))
            }
        };
        if cells.len() < 2 {
            return Err(refuse(
                vec![format!(
                    "line {header_line}: no sensor column after the time"
                )],
                0,
            ));
        }
        // Columns → sensors.
        let mut sensors = Vec::new();
        for (j, (name, hunit)) in cells.iter().enumerate().skip(1) {
            let col = j + 1;
            if name.is_empty() {
                problem(
                    &mut problems,
                    format!("line {header_line}, column {col}: empty column name"),
                );
                continue;
            }
            if cells[1..j].iter().any(|(n, _)| n == name) {
                problem(
                    &mut problems,
                    format!("line {header_line}, column {col} `{name}`: the name is used twice"),
                );
                continue;
            }
            let spec = sidecar.sensors.iter().find(|s| &s.column == name);
            let unit_text = match (hunit, spec.and_then(|s| s.unit.as_ref())) {
                (Some(h), Some(s)) if unit(h) != unit(s) => {
                    problem(&mut problems, format!(
                        "line {header_line}, column {col} `{name}`: the header says [{h}], the sidecar's sensors[].unit {s:?}"
                    ));
                    continue;
                }
                (Some(h), _) => h.clone(),
                (None, Some(s)) => s.clone(),
                (None, None) => {
                    problem(&mut problems, format!(
                        "line {header_line}, column {col} `{name}`: no unit (write the header as `{name} [mm]`, or give sensors[].unit in the sidecar)"
                    ));
                    continue;
                }
            };
            let Some((si, factor)) = unit(&unit_text) else {
                problem(&mut problems, format!(
                    "line {header_line}, column {col} `{name}`: unit `{unit_text}` is not {UNITS_ALLOWED}"
                ));
                continue;
            };
            let sign = if spec.is_some_and(|s| s.invert) {
                -1.0
            } else {
                1.0
            };
            let scale = spec.map_or(1.0, |s| s.scale);
            sensors.push((
                j,
                factor * sign * scale,
                Sensor {
                    name: spec
                        .and_then(|s| s.name.clone())
                        .unwrap_or_else(|| name.clone()),
                    column: name.clone(),
                    quantity: spec
                        .and_then(|s| s.quantity.clone())
                        .unwrap_or_else(|| default_quantity(si).to_owned()),
                    si_unit: si.to_owned(),
                    unit: unit_text,
                    station_m: spec.and_then(|s| s.station_m),
                    offset_m: spec.map_or(0.0, |s| s.offset_m),
                    surface: spec.and_then(|s| s.surface.clone()),
                    values: Vec::new(),
                },
            ));
        }
        for (i, s) in sidecar.sensors.iter().enumerate() {
            if !cells[1..].iter().any(|(n, _)| n == &s.column) {
                problem(
                    &mut problems,
                    format!(
                    "sidecar sensors[{i}].column {:?} is not a column of the file (columns: {})",
                    s.column,
                    cells[1..].iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(", ")
                ),
                );
            }
        }
        let names: Vec<String> = cells.iter().map(|c| c.0.clone()).collect();
        let mut time = Vec::new();
        let mut lines_of = Vec::new();
        for (line, l) in lines {
            let fields: Vec<&str> = l.split(',').collect();
            if fields.len() != cells.len() {
                problem(
                    &mut problems,
                    format!(
                        "line {line}: {} values, the header has {}",
                        fields.len(),
                        cells.len()
                    ),
                );
                continue;
            }
            let mut row = Vec::with_capacity(fields.len());
            let mut ok = true;
            for (j, f) in fields.iter().enumerate() {
                let f = f.trim();
                match f.parse::<f64>() {
                    Ok(v) if v.is_finite() => row.push(v),
                    Ok(_) => {
                        problem(
                            &mut problems,
                            format!(
                                "line {line}, column {} `{}`: `{f}` is not a finite number",
                                j + 1,
                                names[j]
                            ),
                        );
                        ok = false;
                    }
                    Err(_) => {
                        problem(
                            &mut problems,
                            format!(
                                "line {line}, column {} `{}`: {} is not a number",
                                j + 1,
                                names[j],
                                if f.is_empty() {
                                    "an empty value".to_owned()
                                } else {
                                    format!("`{f}`")
                                }
                            ),
                        );
                        ok = false;
                    }
                }
            }
            if !ok {
                continue;
            }
            time.push(row[0] * time_factor);
            lines_of.push(line);
            for (j, factor, s) in &mut sensors {
                s.values.push(row[*j] * *factor);
            }
        }
        if problems.is_empty() && time.len() < 16 {
            problem(
                &mut problems,
                format!("{} data rows: at least 16 needed", time.len()),
            );
        }
        if !problems.is_empty() {
            return Err(refuse(problems, more));
        }
        // Time: increasing, evenly sampled.
        for k in 1..time.len() {
            if time[k] <= time[k - 1] {
                problem(&mut problems, format!(
                    "line {}, column 1 `{}`: time {} s is not after {} s on line {} (time must increase)",
                    lines_of[k], names[0], time[k], time[k - 1], lines_of[k - 1]
                ));
            }
        }
        if !problems.is_empty() {
            return Err(refuse(problems, more));
        }
        let mut steps: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let median = steps[steps.len() / 2];
        let tol = sidecar.record.step_tolerance;
        for k in 1..time.len() {
            let dt = time[k] - time[k - 1];
            if dt > (1.0 + tol) * median {
                problem(&mut problems, format!(
                    "line {}: a gap of {:.6} s after line {} (t = {} s), {:.2} × the median step {} s (record.step_tolerance = {tol})",
                    lines_of[k], dt, lines_of[k - 1], time[k - 1], dt / median, median
                ));
            } else if dt < (1.0 - tol) * median {
                problem(&mut problems, format!(
                    "line {}: a step of {:.6} s after line {} (t = {} s), {:.2} × the median step {} s: uneven sampling (record.step_tolerance = {tol})",
                    lines_of[k], dt, lines_of[k - 1], time[k - 1], dt / median, median
                ));
            }
        }
        if !problems.is_empty() {
            return Err(refuse(problems, more));
        }
        let fs = (time.len() - 1) as f64 / (time[time.len() - 1] - time[0]);
        if let Some(nominal) = sidecar.record.sampling_rate_hz {
            if (fs - nominal).abs() > 0.01 * nominal {
                return Err(FieldError::Sidecar {
                    path: sidecar_path.clone().unwrap_or_else(|| path.to_owned()),
                    errors: vec![ParamError {
                        key: "record.sampling_rate_hz".into(),
                        value: format!("{nominal}"),
                        allowed: format!(
                            "the time column of {} is sampled at {fs:.4} Hz (within 1 % of the nominal rate expected)",
                            path.display()
                        ),
                    }],
                });
            }
        }
        if let Some(aa) = sidecar.record.anti_alias_hz {
            if aa >= 0.5 * fs {
                return Err(FieldError::Sidecar {
                    path: sidecar_path.clone().unwrap_or_else(|| path.to_owned()),
                    errors: vec![ParamError {
                        key: "record.anti_alias_hz".into(),
                        value: format!("{aa}"),
                        allowed: format!(
                            "below the Nyquist frequency {:.4} Hz of {} (sampled at {fs:.4} Hz)",
                            0.5 * fs,
                            path.display()
                        ),
                    }],
                });
            }
        }
        let mut rec = MeasuredRecord {
            path: path.to_owned(),
            sidecar_path,
            sidecar,
            samples: time.len(),
            time_s: time,
            sensors: sensors.into_iter().map(|(_, _, s)| s).collect(),
            sample_rate_hz: fs,
            warnings: Vec::new(),
        };
        if let Some(f1) = rec.sidecar.record.first_frequency_hz {
            rec.check_sampling(f1, "record.first_frequency_hz");
        }
        Ok(rec)
    }

    /// Warns (once per source) when the record is sampled below 2.56 × f₁.
    pub fn check_sampling(&mut self, f1_hz: f64, source: &str) {
        if let Some(w) = sampling_warning(&self.path, self.sample_rate_hz, f1_hz, source) {
            if !self.warnings.contains(&w) {
                self.warnings.push(w);
            }
        }
    }

    /// The sensor called `name`.
    #[must_use]
    pub fn sensor(&self, name: &str) -> Option<usize> {
        self.sensors
            .iter()
            .position(|s| s.name == name || s.column == name)
    }
}

/// The 2.56 f₁ sampling rule: a record must be sampled at ≥ 2.56 f₁ (the
/// usual anti-aliasing margin over Nyquist's 2 f₁) to resolve the first
/// mode.
#[must_use]
pub fn sampling_warning(path: &Path, fs: f64, f1_hz: f64, source: &str) -> Option<String> {
    let need = 2.56 * f1_hz;
    (fs < need).then(|| {
        format!(
            "{}: sampled at {fs:.4} Hz, below 2.56 × f1 = 2.56 × {f1_hz:.4} Hz = {need:.4} Hz (f1 from {source}): the first mode is not resolved — its frequency aliases and its peaks are underestimated; sample at ≥ {need:.1} Hz",
            path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(csv: &str, side: &str) -> Result<MeasuredRecord, FieldError> {
        let s = Sidecar::parse(side, Path::new("r.toml"))?;
        MeasuredRecord::parse(csv, Path::new("r.csv"), Some("r.toml".into()), s)
    }

    fn rows(n: usize, dt: f64) -> String {
        let mut s = String::from("time [s],G1 [mm]\n");
        for i in 0..n {
            s.push_str(&format!("{},{}\n", i as f64 * dt, i as f64 * 0.1));
        }
        s
    }

    #[test]
    fn units_and_signs_convert_to_si() {
        let side = "[[sensors]]\ncolumn = \"G1\"\ninvert = true\nstation_m = 12.5\n";
        let r = parse(&rows(20, 0.02), side).unwrap();
        assert_eq!(r.sensors[0].quantity, "deflection");
        assert!((r.sensors[0].values[10] + 1e-3).abs() < 1e-15);
        assert!((r.sample_rate_hz - 50.0).abs() < 1e-9);
    }

    #[test]
    fn bad_rows_name_line_and_column() {
        let mut csv = rows(20, 0.02);
        csv = csv.replace("\n0.1,", "\n0.1,abc\n0.1,"); // line 7: `0.1,abc`
        let e = parse(&csv, "").unwrap_err().to_string();
        assert!(
            e.contains("r.csv")
                && e.contains("line 7")
                && e.contains("`G1`")
                && e.contains("`abc`"),
            "{e}"
        );
    }

    #[test]
    fn sidecar_keys_are_named() {
        let e = Sidecar::parse("[crossing]\nspeed_kmh = -3\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("crossing.speed_kmh") && e.contains("km/h"),
            "{e}"
        );
        let e = Sidecar::parse("[crossing]\nsped = 3\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("crossing") && e.contains("sped"), "{e}");
    }
}
