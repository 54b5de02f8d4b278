//! One channel of a crossing: drift, noise, the quasi-static component and
//! the impact factor by two definitions.
//!
//! * **Drift**: a least-squares line through the samples recorded while the
//!   bridge carries no vehicle (before the front axle enters, after the last
//!   axle has left), removed from the whole record.
//! * **Noise**: the standard deviation of the drift-free samples before the
//!   vehicle enters (at least 0.5 s of them), else of the residual above the
//!   noise filter's cut-off scaled by the filter's white-noise response.
//! * **Quasi-static component**: a zero-phase Butterworth low-pass at
//!   `static_cutoff_ratio × f₁` (default 0.5 f₁, order 4, forward and
//!   backward): what remains of the response without the bridge's vibration.
//! * **Dynamic record**: the drift-free record low-passed at
//!   `noise_cutoff_ratio × f₁` (default 3 f₁) against sensor noise (not
//!   filtered when that is at or above 0.8 × Nyquist).
//! * **IM, ratio definition** (vbi's default, the definition of the model's
//!   `impact_factor` with the filtered record in place of the crawl run):
//!   `IM = Y_dyn,max / Y_static,max − 1`, both peaks in the direction of the
//!   static extreme, each refined by a parabola through its three samples.
//! * **IM, trough definition (JTG/T J21-01-2015)**: `1 + μ = Y_max / Y_mean`
//!   with `Y_mean = (Y_max + Y_min) / 2`, i.e. `μ = (Y_max − Y_min) /
//!   (Y_max + Y_min)`: `Y_max` the largest peak of the dynamic record, `Y_min`
//!   the trough that follows it: the record's value where its vibration
//!   (the record less the quasi-static part) has its first local minimum
//!   after the peak, within 1.5 periods `1/f₁` (the preceding one if the
//!   record ends first). On a falling curve the record itself may have no
//!   valley; its vibration always has.
//! * **Uncertainty** of both, from the noise alone: each peak carries the
//!   noise of its filter, `σ √Σh²`, propagated to first order (95 % bound =
//!   2 σ).

use serde::Serialize;

use super::dsp;
use super::record::{Drift, ProcessingSection};

/// The times that bound the loaded part of a record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LoadedSpan {
    /// Record time the front axle enters, s.
    pub entry_s: Option<f64>,
    /// Record time the last axle leaves, s.
    pub exit_s: Option<f64>,
}

/// A processed channel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Processed {
    /// Removed drift `a + b t`: (a, b) in SI and SI/s.
    pub drift: (f64, f64),
    /// How the drift was found.
    pub drift_from: String,
    /// Noise standard deviation, SI.
    pub noise_std: f64,
    /// How the noise was estimated.
    pub noise_from: String,
    /// Quasi-static cut-off, Hz.
    pub static_cutoff_hz: f64,
    /// Noise cut-off, Hz (`None`: not filtered).
    pub noise_cutoff_hz: Option<f64>,
    /// Peaks and impact factors (crossings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peaks: Option<Peaks>,
    /// The drift-free record.
    #[serde(skip)]
    pub corrected: Vec<f64>,
    /// The quasi-static component.
    #[serde(skip)]
    pub quasi_static: Vec<f64>,
    /// The noise-filtered dynamic record.
    #[serde(skip)]
    pub dynamic: Vec<f64>,
}

/// Peaks and impact factors of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Peaks {
    /// Direction of the static extreme (+1 / −1).
    pub sign: f64,
    /// Largest dynamic value (signed, SI).
    pub dynamic_peak: f64,
    /// When, record time, s.
    pub dynamic_peak_time_s: f64,
    /// Largest quasi-static value (signed, SI).
    pub static_peak: f64,
    /// When, s.
    pub static_peak_time_s: f64,
    /// Standard uncertainty of the dynamic peak from the noise (SI).
    pub dynamic_peak_std: f64,
    /// Standard uncertainty of the static peak from the noise (SI).
    pub static_peak_std: f64,
    /// IM by the ratio definition.
    pub im_ratio: f64,
    /// Its standard uncertainty from the noise.
    pub im_ratio_std: f64,
    /// The trough after the peak (signed, SI).
    pub trough: f64,
    /// When, s.
    pub trough_time_s: f64,
    /// IM by the JTG/T J21-01-2015 trough definition.
    pub im_trough: f64,
    /// Its standard uncertainty from the noise.
    pub im_trough_std: f64,
}

/// Processes one channel `x` (times `t`, rate `fs`) of a crossing whose
/// loaded span is `span`, for first frequency `f1_hz`. `known_noise`
/// replaces the estimate (0 for a simulated, noise-free history).
/// `si_unit` tells a response with a static part (deflection, moment,
/// strain, force) from one without (velocity `mps`, acceleration `mps2`):
/// the latter get their dynamic peak only, no quasi-static peak and no IM.
pub fn process(
    t: &[f64],
    x: &[f64],
    fs: f64,
    f1_hz: f64,
    span: LoadedSpan,
    opts: &ProcessingSection,
    known_noise: Option<f64>,
    si_unit: &str,
) -> Result<Processed, dsp::DspError> {
    let has_static = !matches!(si_unit, "mps" | "mps2");
    let margin = 2.0 / fs;
    let quiet = |i: usize| {
        span.entry_s.is_some_and(|e| t[i] < e - margin) || span.exit_s.is_some_and(|e| t[i] > e)
    };
    let pre = |i: usize| span.entry_s.is_some_and(|e| t[i] < e - margin);
    let n_quiet = (0..t.len()).filter(|&i| quiet(i)).count();
    let (drift, drift_from) = match opts.drift {
        Drift::None => ((0.0, 0.0), "none (processing.drift = \"none\")".to_owned()),
        _ if n_quiet < 2 => (
            (0.0, 0.0),
            "none: no unloaded part of the record (before the entry or after the exit)".to_owned(),
        ),
        Drift::Constant => {
            let m = (0..t.len())
                .filter(|&i| quiet(i))
                .map(|i| x[i])
                .sum::<f64>()
                / n_quiet as f64;
            ((m, 0.0), format!("mean of {n_quiet} unloaded samples"))
        }
        Drift::Linear => {
            let only_one_side = span.entry_s.is_none()
                || span.exit_s.is_none()
                || !(0..t.len()).any(pre)
                || !(0..t.len()).any(|i| span.exit_s.is_some_and(|e| t[i] > e));
            if only_one_side {
                let m = (0..t.len())
                    .filter(|&i| quiet(i))
                    .map(|i| x[i])
                    .sum::<f64>()
                    / n_quiet as f64;
                (
                    (m, 0.0),
                    format!(
                        "mean of {n_quiet} unloaded samples (unloaded on one side only: no slope)"
                    ),
                )
            } else {
                let l = dsp::fit_line(t, x, quiet).unwrap_or((0.0, 0.0));
                (l, format!("line through {n_quiet} unloaded samples (before the entry, after the exit)"))
            }
        }
    };
    let corrected: Vec<f64> = x
        .iter()
        .zip(t)
        .map(|(v, t)| v - drift.0 - drift.1 * t)
        .collect();
    let nyq = fs / 2.0;
    let noise_cut =
        (opts.noise_cutoff_ratio * f1_hz < 0.8 * nyq).then_some(opts.noise_cutoff_ratio * f1_hz);
    let static_cut = opts.static_cutoff_ratio * f1_hz;
    let order = opts.filter_order;
    let quasi_static = dsp::lowpass(&corrected, fs, static_cut, order)?;
    let dynamic = match noise_cut {
        Some(c) => dsp::lowpass(&corrected, fs, c, order)?,
        None => corrected.clone(),
    };
    let n_pre = (0..t.len()).filter(|&i| pre(i)).count();
    let (noise_std, noise_from) = if let Some(s) = known_noise {
        (s, "given".to_owned())
    } else if n_pre as f64 >= (0.5 * fs).max(16.0) {
        let pre_v: Vec<f64> = (0..t.len())
            .filter(|&i| pre(i))
            .map(|i| corrected[i])
            .collect();
        let m = pre_v.iter().sum::<f64>() / n_pre as f64;
        let var = pre_v.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n_pre - 1) as f64;
        (
            var.sqrt(),
            format!("spread of {n_pre} samples before the entry"),
        )
    } else if let Some(c) = noise_cut {
        let (g, h0) = dsp::lowpass_noise_gain(fs, c, order, 2001)?;
        let r: Vec<f64> = corrected.iter().zip(&dynamic).map(|(a, b)| a - b).collect();
        let var = r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64;
        (
            (var / (1.0 - 2.0 * h0 + g)).sqrt(),
            format!("residual above {c:.2} Hz (no quiet start of 0.5 s)"),
        )
    } else {
        (0.0, "unknown (no quiet start, no noise filter)".to_owned())
    };
    let peaks = match span.entry_s {
        Some(_) => Some(peaks(
            t,
            &dynamic,
            &quasi_static,
            f1_hz,
            fs,
            noise_std,
            (static_cut, noise_cut, order),
            has_static,
        )?),
        None => None,
    };
    Ok(Processed {
        drift,
        drift_from,
        noise_std,
        noise_from,
        static_cutoff_hz: static_cut,
        noise_cutoff_hz: noise_cut,
        peaks,
        corrected,
        quasi_static,
        dynamic,
    })
}

fn peaks(
    t: &[f64],
    dynamic: &[f64],
    quasi_static: &[f64],
    f1_hz: f64,
    fs: f64,
    noise: f64,
    (static_cut, noise_cut, order): (f64, Option<f64>, usize),
    has_static: bool,
) -> Result<Peaks, dsp::DspError> {
    let n = t.len();
    let at = |i: f64| t[0] + i / fs;
    let ext = if has_static { quasi_static } else { dynamic }
        .iter()
        .copied()
        .max_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    let sign = if ext < 0.0 { -1.0 } else { 1.0 };
    let (is, s) = dsp::refined_max(quasi_static, sign, 0..n).unwrap_or((0.0, 0.0));
    let (id, d) = dsp::refined_max(dynamic, sign, 0..n).unwrap_or((0.0, 0.0));
    // The trough: where the vibration (the record less its quasi-static
    // part) has its first local minimum after the peak, within 1.5 periods
    // (the preceding one if the record ends first; the lowest sample of the
    // period if there is none). Located on the vibration, the trough exists
    // on a falling curve too, where the record itself may have no valley.
    let period = (fs / f1_hz).ceil() as usize;
    let k = id.round() as usize;
    let vib: Vec<f64> = dynamic
        .iter()
        .zip(quasi_static)
        .map(|(a, b)| sign * (a - b))
        .collect();
    let valley = |j: usize| j > 0 && j + 1 < n && vib[j] < vib[j - 1] && vib[j] <= vib[j + 1];
    let reach = period + period / 2;
    let after = ((k + 1)..(k + 1 + reach).min(n)).find(|&j| valley(j));
    let before = (k.saturating_sub(reach)..k).rev().find(|&j| valley(j));
    let refine = |j: usize| {
        let (p, _) = dsp::parabolic_vertex(-vib[j - 1], -vib[j], -vib[j + 1]);
        // the record's value there, interpolated on the same parabola
        let (a, b, c) = (dynamic[j - 1], dynamic[j], dynamic[j + 1]);
        let v = b + 0.5 * p * (c - a) + 0.5 * p * p * (a - 2.0 * b + c);
        (j as f64 + p, v)
    };
    let (it, y_min) = match (after, before) {
        (Some(j), _) => refine(j),
        (None, Some(j)) => refine(j),
        (None, None) => {
            dsp::refined_max(dynamic, -sign, (k + 1)..(k + 1 + period).min(n)).unwrap_or((id, d))
        }
    };
    let gain = |c: Option<f64>| -> Result<f64, dsp::DspError> {
        match c {
            Some(c) => Ok(dsp::lowpass_noise_gain(fs, c, order, 2001)?.0.sqrt()),
            None => Ok(1.0),
        }
    };
    let sd = noise * gain(noise_cut)?;
    let ss = noise * gain(Some(static_cut))?;
    if !has_static {
        let nan = f64::NAN;
        return Ok(Peaks {
            sign,
            dynamic_peak: d,
            dynamic_peak_time_s: at(id),
            static_peak: nan,
            static_peak_time_s: nan,
            dynamic_peak_std: sd,
            static_peak_std: nan,
            im_ratio: nan,
            im_ratio_std: nan,
            trough: nan,
            trough_time_s: nan,
            im_trough: nan,
            im_trough_std: nan,
        });
    }
    let im_ratio = d / s - 1.0;
    let im_ratio_std = (d / s).abs() * ((sd / d).powi(2) + (ss / s).powi(2)).sqrt();
    let (ymax, ymin) = (sign * d, sign * y_min);
    let im_trough = (ymax - ymin) / (ymax + ymin);
    let im_trough_std = 2.0 * sd * (ymax * ymax + ymin * ymin).sqrt() / (ymax + ymin).powi(2);
    Ok(Peaks {
        sign,
        dynamic_peak: d,
        dynamic_peak_time_s: at(id),
        static_peak: s,
        static_peak_time_s: at(is),
        dynamic_peak_std: sd,
        static_peak_std: ss,
        im_ratio,
        im_ratio_std,
        trough: y_min,
        trough_time_s: at(it),
        im_trough,
        im_trough_std,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn impact_factors_of_a_known_signal() {
        // static bump of height 1 plus a small vibration at f1 and a drift:
        // the ratio IM is the vibration's share at the peak, the trough IM is
        // (Ymax − Ymin)/(Ymax + Ymin) of the same curve.
        let fs = 200.0;
        let f1 = 5.0;
        let t: Vec<f64> = (0..2400).map(|i| i as f64 / fs).collect();
        let (t_in, t_out) = (3.0, 9.0);
        let bump = |t: f64| {
            if t > t_in && t < t_out {
                (PI * (t - t_in) / (t_out - t_in)).sin().powi(2)
            } else {
                0.0
            }
        };
        let a = 0.05;
        let x: Vec<f64> = t
            .iter()
            .map(|&t| bump(t) * (1.0 + a * (2.0 * PI * f1 * (t - 6.0)).cos()) + 0.01 + 0.002 * t)
            .collect();
        let span = LoadedSpan {
            entry_s: Some(t_in),
            exit_s: Some(t_out),
        };
        let p = process(
            &t,
            &x,
            fs,
            f1,
            span,
            &ProcessingSection::default(),
            Some(0.0),
            "m",
        )
        .unwrap();
        assert!(
            (p.drift.0 - 0.01).abs() < 1e-9 && (p.drift.1 - 0.002).abs() < 1e-10,
            "{:?}",
            p.drift
        );
        let k = p.peaks.unwrap();
        assert!((k.static_peak - 1.0).abs() < 2e-3, "{k:?}");
        assert!((k.dynamic_peak - (1.0 + a)).abs() < 2e-3, "{k:?}");
        assert!((k.im_ratio - a).abs() < 3e-3, "{k:?}");
        // the trough half a period later: bump(6.1)·(1 − a)
        let ymin = bump(6.1) * (1.0 - a);
        let mu = (1.0 + a - ymin) / (1.0 + a + ymin);
        assert!((k.im_trough - mu).abs() < 3e-3, "{k:?} vs {mu}");
    }
}
