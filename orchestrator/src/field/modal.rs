//! Modal identification of the first mode from a free-vibration or an
//! ambient record.
//!
//! * **Frequency**: the peak of the zero-padded (×16) spectrum of the
//!   detrended decay, refined by a parabola through the three largest bins;
//!   converted to the undamped natural frequency `f = f_d / √(1 − ζ²)`.
//!   Confidence bound: the 95 % interval of the period fitted by least
//!   squares to the times of the successive extrema of the band-passed decay
//!   (an independent estimate of the same frequency; its scatter is the
//!   noise's effect), combined in quadrature with the difference of the two
//!   estimates.
//! * **Damping by logarithmic decrement**: the extrema of the decay,
//!   band-passed around the peak (zero-phase Butterworth, ±35 %), while they
//!   stand above 5 noise standard deviations: `ln |Aₖ| = c − k δ/2` fitted
//!   over the half-cycles `k` by least squares weighted with `Aₖ²` (the
//!   noise of `ln |Aₖ|` is `σ/|Aₖ|`), `ζ = δ / √(4π² + δ²)`, with the 95 %
//!   interval of the slope (residual scatter, inflated for the correlation
//!   of neighbouring extrema).
//! * **Damping by half-power bandwidth**: the frequencies where the
//!   spectrum of the whole decay falls to half its peak, `ζ = (f₂ − f₁) /
//!   2 f_d` (exact for an exponential decay recorded to its end; the peak
//!   frequency itself is taken over the part of the decay above the noise,
//!   where it is sharper); bound: half the difference of the two one-sided
//!   estimates plus the bin width.
//! * **Ambient records**: the random decrement signature (the mean of the
//!   band-passed record after each up-crossing of 1.5 σ: a free decay from
//!   that level, Cole 1973) is identified as above; the bounds are batch
//!   means (the spread of the estimates of 8 consecutive blocks over √8);
//!   the Welch spectrum's peak is reported beside it.

use serde::Serialize;

use super::dsp;

/// Identified first mode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModalEstimate {
    /// `free-vibration` (the decay after the vehicle left, or a decay record)
    /// or `random-decrement` (an ambient record).
    pub method: String,
    /// Undamped natural frequency, Hz.
    pub frequency_hz: f64,
    /// 95 % bound (±), Hz.
    pub frequency_bound_hz: f64,
    /// Damping ratio by logarithmic decrement.
    pub damping_log_decrement: f64,
    /// Its 95 % bound (±).
    pub damping_log_decrement_bound: f64,
    /// Damping ratio by half-power bandwidth.
    pub damping_half_power: f64,
    /// Its bound (±).
    pub damping_half_power_bound: f64,
    /// Half-cycles used by the logarithmic decrement.
    pub half_cycles: usize,
    /// Start of the analysed segment, record time, s.
    pub segment_start_s: f64,
    /// Its length, s.
    pub segment_length_s: f64,
    /// The sensor it was identified from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
    /// Welch spectrum peak of an ambient record, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub welch_peak_hz: Option<f64>,
}

/// Why a record could not be identified.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
#[error("modal identification: {0}")]
pub struct ModalError(pub String);

fn err(s: impl Into<String>) -> ModalError {
    ModalError(s.into())
}

/// Identifies the first mode of the free decay `x` (sampled at `fs`, first
/// sample at record time `t_start`), with noise standard deviation
/// `noise_std` (0 if unknown) and, if known, a guess of the frequency (the
/// peak is then searched within ±30 % of it).
pub fn free_decay(
    x: &[f64],
    fs: f64,
    t_start: f64,
    noise_std: f64,
    guess_hz: Option<f64>,
) -> Result<ModalEstimate, ModalError> {
    if x.len() < 32 {
        return Err(err(format!(
            "{} samples of free vibration: at least 32 needed",
            x.len()
        )));
    }
    let t: Vec<f64> = (0..x.len()).map(|i| i as f64 / fs).collect();
    let (a, b) = dsp::fit_line(&t, x, |_| true).expect("two or more samples");
    let y: Vec<f64> = x.iter().zip(&t).map(|(v, t)| v - a - b * t).collect();
    let nyq = fs / 2.0;
    let (lo, hi) = match guess_hz {
        Some(g) => (0.7 * g, (1.3 * g).min(0.95 * nyq)),
        None => ((4.0 * fs / x.len() as f64).max(0.2), 0.9 * nyq),
    };
    let (fp, _, _) = spectrum(&y, fs, lo, hi)?;
    // Band-pass around the peak for the extrema.
    let bp = dsp::bandpass(&y, fs, 0.65 * fp, (1.35 * fp).min(0.95 * nyq), 2)
        .map_err(|e| err(e.to_string()))?;
    let noise_bp = if noise_std > 0.0 {
        // white noise through the band: σ² · (band / Nyquist), roughly
        noise_std * ((1.35f64.min(0.95 * nyq / fp) - 0.65) * fp / nyq).sqrt()
    } else {
        0.0
    };
    let ext = dsp::extrema(&bp);
    // Skip the filter's edge transient (two periods) and keep the extrema
    // that stand above the noise.
    let edge = 2.0 * fs / fp;
    let first = ext
        .iter()
        .position(|(i, _)| *i >= edge)
        .ok_or_else(|| err("no extrema after the filter transient"))?;
    let mut used: Vec<(f64, f64)> = Vec::new();
    for &(i, v) in &ext[first..] {
        if v.abs() < 5.0 * noise_bp || (x.len() as f64 - i) < edge {
            break;
        }
        if let Some(&(_, pv)) = used.last() {
            if pv.signum() == v.signum() {
                break; // not alternating: noise has taken over
            }
        }
        used.push((i, v));
        if used.len() >= 60 {
            break;
        }
    }
    if used.len() < 4 {
        return Err(err(format!(
            "only {} half-cycles of the decay stand above 5 × the noise: record a longer or stronger free vibration",
            used.len()
        )));
    }
    // The spectrum again over the decay that stands above the noise (the
    // noise-only tail would only blur the peak).
    let end = ((used[used.len() - 1].0 + 2.0 * fs / fp).ceil() as usize).min(y.len());
    let (fp, _, _) = spectrum(&y[..end], fs, lo, hi)?;
    // The half-power band from the whole decay: a truncated decay's
    // spectrum is broadened by the truncation, the noise tail only adds a
    // floor.
    let (fq, (f_lo, f_hi), df) = spectrum(&y, fs, lo, hi)?;
    let zeta_hp = (f_hi - f_lo) / (2.0 * fq);
    let zeta_hp_bound = ((fq - f_lo) - (f_hi - fq)).abs() / (2.0 * fq) + df / fq;
    let k: Vec<f64> = (0..used.len()).map(|k| k as f64).collect();
    let ln: Vec<f64> = used.iter().map(|(_, v)| v.abs().ln()).collect();
    let times: Vec<f64> = used.iter().map(|(i, _)| i / fs).collect();
    // Noise of an extremum's log is σ/|A|, of its time σ/(ω|A|): weights A².
    let w: Vec<f64> = used.iter().map(|(_, v)| v * v).collect();
    let fit = dsp::regress_weighted(&k, &ln, &w).expect("≥ 4 points");
    let tq = dsp::t95(fit.n - 2);
    let delta = -2.0 * fit.b;
    let delta_bound = 2.0 * tq * fit.se_b;
    let to_zeta = |d: f64| d / (4.0 * std::f64::consts::PI.powi(2) + d * d).sqrt();
    let zeta = to_zeta(delta);
    let zeta_bound = (to_zeta(delta + delta_bound) - to_zeta(delta - delta_bound)).abs() / 2.0;
    let per = dsp::regress_weighted(&k, &times, &w).expect("≥ 4 points");
    let fd_period = 1.0 / (2.0 * per.b);
    let f_bound = tq * per.se_b * 2.0 * fd_period * fd_period;
    let undamped = 1.0 / (1.0 - zeta.clamp(0.0, 0.5).powi(2)).sqrt();
    Ok(ModalEstimate {
        method: "free-vibration".into(),
        frequency_hz: fp * undamped,
        frequency_bound_hz: f_bound.hypot(fp - fd_period) * undamped,
        damping_log_decrement: zeta,
        damping_log_decrement_bound: zeta_bound,
        damping_half_power: zeta_hp,
        damping_half_power_bound: zeta_hp_bound,
        half_cycles: used.len(),
        segment_start_s: t_start,
        segment_length_s: x.len() as f64 / fs,
        sensor: None,
        welch_peak_hz: None,
    })
}

/// The interpolated peak of the zero-padded spectrum of `y` in `[lo, hi]`
/// and its half-power frequencies: (peak, (f₁, f₂), bin width), Hz.
fn spectrum(y: &[f64], fs: f64, lo: f64, hi: f64) -> Result<(f64, (f64, f64), f64), ModalError> {
    let power = dsp::padded_power(y, 16);
    let m = 2 * (power.len() - 1);
    let df = fs / m as f64;
    let (fp, pmax) = dsp::spectral_peak(&power, df, lo, hi)
        .ok_or_else(|| err(format!("no spectral peak between {lo:.3} and {hi:.3} Hz")))?;
    // Half-power points by linear interpolation of the padded spectrum.
    let kp = (fp / df).round() as usize;
    let half = pmax / 2.0;
    let mut kl = kp;
    while kl > 0 && power[kl] > half {
        kl -= 1;
    }
    let mut kr = kp;
    while kr + 1 < power.len() && power[kr] > half {
        kr += 1;
    }
    let cross = |k0: usize, k1: usize| -> f64 {
        let (p0, p1) = (power[k0], power[k1]);
        let w = if p1 != p0 {
            (half - p0) / (p1 - p0)
        } else {
            0.5
        };
        (k0 as f64 + w * (k1 as f64 - k0 as f64)) * df
    };
    let f_lo = cross(kl, kl + 1);
    let f_hi = cross(kr, kr - 1);
    Ok((fp, (f_lo, f_hi), df))
}

/// Identifies the first mode of an ambient record by the random decrement
/// technique (see the module doc); `guess_hz` narrows the search.
pub fn ambient(
    x: &[f64],
    fs: f64,
    t_start: f64,
    guess_hz: Option<f64>,
) -> Result<ModalEstimate, ModalError> {
    let n = x.len();
    if n < 256 {
        return Err(err(format!(
            "{n} samples of ambient record: at least 256 needed"
        )));
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let y: Vec<f64> = x.iter().map(|v| v - mean).collect();
    // Welch: segments of about n/8 samples (a power of two).
    let nper = (n / 8).next_power_of_two().max(64).min(n);
    let (f, p, _) = dsp::welch(&y, fs, nper);
    let df = f[1] - f[0];
    let nyq = fs / 2.0;
    let (lo, hi) = match guess_hz {
        Some(g) => (0.7 * g, (1.3 * g).min(0.95 * nyq)),
        None => (2.0 * df, 0.9 * nyq),
    };
    let (fw, _) = dsp::spectral_peak(&p, df, lo, hi)
        .ok_or_else(|| err(format!("no Welch peak between {lo:.3} and {hi:.3} Hz")))?;
    let bp = dsp::bandpass(&y, fs, 0.65 * fw, (1.35 * fw).min(0.95 * nyq), 2)
        .map_err(|e| err(e.to_string()))?;
    let sd = (bp.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let level = 1.5 * sd;
    // Random decrement: 20 periods after each up-crossing of the level.
    let len = ((20.0 * fs / fw).ceil() as usize).min(n / 16);
    let signature = |x: &[f64]| -> (Vec<f64>, usize) {
        let mut sig = vec![0.0; len];
        let mut count = 0usize;
        for k in 1..x.len().saturating_sub(len) {
            if x[k - 1] < level && x[k] >= level {
                for (s, v) in sig.iter_mut().zip(&x[k..k + len]) {
                    *s += v;
                }
                count += 1;
            }
        }
        for s in &mut sig {
            *s /= count.max(1) as f64;
        }
        (sig, count)
    };
    let (sig, count) = signature(&bp);
    if count < 20 {
        return Err(err(format!(
            "{count} triggers of the random decrement: a longer ambient record is needed"
        )));
    }
    // The signature's noise: the averaging divides the band's spread by √count.
    let mut e = free_decay(&sig, fs, t_start, sd / (count as f64).sqrt(), Some(fw))?;
    // Bounds by batch means: the same estimate on 8 consecutive blocks; the
    // spread of the block estimates (each from an eighth of the record) over
    // √8 is the uncertainty of the whole record's (the signature's own
    // scatter would understate it: its averages overlap).
    let blocks = 8;
    let bl = n / blocks;
    let mut est: Vec<ModalEstimate> = Vec::new();
    for b in 0..blocks {
        let (sb, cb) = signature(&bp[b * bl..(b + 1) * bl]);
        if cb >= 10 {
            if let Ok(m) = free_decay(&sb, fs, t_start, sd / (cb as f64).sqrt(), Some(fw)) {
                est.push(m);
            }
        }
    }
    if est.len() < 4 {
        return Err(err(format!(
            "the random decrement of only {} of {blocks} blocks could be identified: a longer ambient record is needed",
            est.len()
        )));
    }
    let bound = |f: &dyn Fn(&ModalEstimate) -> f64| {
        let v: Vec<f64> = est.iter().map(f).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sdv = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        dsp::t95(v.len() - 1) * sdv / (v.len() as f64).sqrt()
    };
    e.frequency_bound_hz = bound(&|m| m.frequency_hz);
    e.damping_log_decrement_bound = bound(&|m| m.damping_log_decrement);
    e.damping_half_power_bound = bound(&|m| m.damping_half_power);
    e.method = format!(
        "random-decrement ({count} triggers; bounds from {} blocks)",
        est.len()
    );
    e.welch_peak_hz = Some(fw);
    e.segment_length_s = n as f64 / fs;
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn decay(f: f64, zeta: f64, fs: f64, secs: f64) -> Vec<f64> {
        let w = 2.0 * PI * f;
        let wd = w * (1.0 - zeta * zeta).sqrt();
        (0..(secs * fs) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                (-zeta * w * t).exp() * (wd * t + 0.3).cos()
            })
            .collect()
    }

    #[test]
    fn clean_decay_gives_frequency_and_damping() {
        let (f, z, fs) = (5.42, 0.02, 50.0);
        let e = free_decay(&decay(f, z, fs, 12.0), fs, 0.0, 1e-4, None).unwrap();
        assert!((e.frequency_hz - f).abs() / f < 1e-3, "{e:?}");
        assert!((e.damping_log_decrement - z).abs() / z < 0.02, "{e:?}");
        assert!((e.damping_half_power - z).abs() / z < 0.05, "{e:?}");
    }
}
