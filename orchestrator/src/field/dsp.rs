//! Signal processing of measured (and simulated) response histories.
//!
//! Filtering is sci-rs's: Butterworth design (`butter_dyn`, scipy's
//! `butter`) into second-order sections and forward–backward filtering
//! (`sosfiltfilt_dyn`, scipy's `sosfiltfilt`: zero phase, odd extension at the
//! ends). The rest is small and closed-form, with a test each: a
//! least-squares line (scipy's `detrend`), a zero-padded DFT peak with
//! parabolic interpolation, parabolic refinement of sampled extrema, and
//! Welch's averaged periodogram (scipy's `welch` defaults: periodic Hann
//! window, half overlap, each segment's mean removed, one-sided density),
//! over `rustfft`. (The `welch-sde` crate was considered: its frequency axis
//! is `i·fs/2/(n−1)` instead of `i·fs/m`, a 0.2 % error at 512 bins.)

use rustfft::num_complex::Complex;
use sci_rs::signal::filter::design::{
    butter_dyn, DigitalFilter, FilterBandType, FilterOutputType, Sos,
};
use sci_rs::signal::filter::sosfiltfilt_dyn;

/// Why a filter could not be applied.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum DspError {
    /// The cut-off is not inside (0, Nyquist).
    #[error("cut-off {cutoff_hz} Hz is not inside (0, {nyquist_hz}) Hz, the Nyquist band of a {fs_hz} Hz record")]
    Cutoff {
        /// Requested cut-off, Hz.
        cutoff_hz: f64,
        /// Nyquist frequency, Hz.
        nyquist_hz: f64,
        /// Sampling rate, Hz.
        fs_hz: f64,
    },
    /// Too few samples for the forward–backward filter's edge padding.
    #[error("{samples} samples are too few for a zero-phase filter of order {order} (more than {needed} needed)")]
    TooShort {
        /// Samples given.
        samples: usize,
        /// Filter order.
        order: usize,
        /// Samples the padding needs.
        needed: usize,
    },
}

fn sections(order: usize, band: FilterBandType, wn: Vec<f64>, fs: f64) -> Vec<Sos<f64>> {
    match butter_dyn(
        order,
        wn,
        Some(band),
        Some(false),
        Some(FilterOutputType::Sos),
        Some(fs),
    ) {
        DigitalFilter::Sos(s) => s.sos,
        _ => unreachable!("butter_dyn returns the requested SOS form"),
    }
}

fn check(x: &[f64], fs: f64, order: usize, cutoffs: &[f64]) -> Result<(), DspError> {
    let nyquist = fs / 2.0;
    for &c in cutoffs {
        if !(c > 0.0 && c < nyquist) {
            return Err(DspError::Cutoff {
                cutoff_hz: c,
                nyquist_hz: nyquist,
                fs_hz: fs,
            });
        }
    }
    // sosfiltfilt pads 3 (2 n_sections + 1) samples at each end.
    let n_sections = order.div_ceil(2) * if cutoffs.len() == 2 { 2 } else { 1 };
    let needed = 3 * (2 * n_sections + 1);
    if x.len() <= needed {
        return Err(DspError::TooShort {
            samples: x.len(),
            order,
            needed,
        });
    }
    Ok(())
}

/// Zero-phase Butterworth low-pass of `order` (applied forward and backward:
/// the magnitude response is squared, the phase zero) at `cutoff_hz`.
pub fn lowpass(x: &[f64], fs: f64, cutoff_hz: f64, order: usize) -> Result<Vec<f64>, DspError> {
    check(x, fs, order, &[cutoff_hz])?;
    let sos = sections(order, FilterBandType::Lowpass, vec![cutoff_hz], fs);
    Ok(sosfiltfilt_dyn(x.iter(), &sos))
}

/// Zero-phase Butterworth band-pass of `order` between `lo_hz` and `hi_hz`.
pub fn bandpass(
    x: &[f64],
    fs: f64,
    lo_hz: f64,
    hi_hz: f64,
    order: usize,
) -> Result<Vec<f64>, DspError> {
    check(x, fs, order, &[lo_hz, hi_hz])?;
    let sos = sections(order, FilterBandType::Bandpass, vec![lo_hz, hi_hz], fs);
    Ok(sosfiltfilt_dyn(x.iter(), &sos))
}

/// The zero-phase low-pass's response to white noise: its impulse response
/// `h` (at the middle of an `n`-sample record) gives `Σ h²` (variance gain of
/// the filtered noise) and `h₀` (the centre tap), so that the residual
/// `x − LP x` of white noise has variance `σ² (1 − 2 h₀ + Σ h²)`.
pub fn lowpass_noise_gain(
    fs: f64,
    cutoff_hz: f64,
    order: usize,
    n: usize,
) -> Result<(f64, f64), DspError> {
    let n = n.max(64) | 1;
    let mut d = vec![0.0; n];
    d[n / 2] = 1.0;
    let h = lowpass(&d, fs, cutoff_hz, order)?;
    Ok((h.iter().map(|v| v * v).sum(), h[n / 2]))
}

/// Least-squares line `a + b t` through the samples where `use_sample` is
/// true; `None` with fewer than two distinct times.
#[must_use]
pub fn fit_line(t: &[f64], x: &[f64], use_sample: impl Fn(usize) -> bool) -> Option<(f64, f64)> {
    let (mut n, mut st, mut sx) = (0.0, 0.0, 0.0);
    for i in 0..t.len() {
        if use_sample(i) {
            n += 1.0;
            st += t[i];
            sx += x[i];
        }
    }
    if n < 2.0 {
        return None;
    }
    let (mt, mx) = (st / n, sx / n);
    let (mut stt, mut stx) = (0.0, 0.0);
    for i in 0..t.len() {
        if use_sample(i) {
            stt += (t[i] - mt).powi(2);
            stx += (t[i] - mt) * (x[i] - mx);
        }
    }
    if stt <= 0.0 {
        return None;
    }
    let b = stx / stt;
    Some((mx - b * mt, b))
}

/// Ordinary least squares `y = a + b x` with the standard errors of `a` and
/// `b` and the residual standard deviation (n − 2 degrees of freedom).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// Intercept.
    pub a: f64,
    /// Slope.
    pub b: f64,
    /// Standard error of the intercept.
    pub se_a: f64,
    /// Standard error of the slope.
    pub se_b: f64,
    /// Covariance of intercept and slope.
    pub cov_ab: f64,
    /// Residual standard deviation.
    pub s: f64,
    /// Points used.
    pub n: usize,
}

/// [`LineFit`] of `(x, y)` pairs; `None` with fewer than three points.
#[must_use]
pub fn regress(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len().min(y.len());
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = x[..n].iter().sum::<f64>() / nf;
    let my = y[..n].iter().sum::<f64>() / nf;
    let sxx: f64 = x[..n].iter().map(|v| (v - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = (0..n).map(|i| (x[i] - mx) * (y[i] - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let rss: f64 = (0..n).map(|i| (y[i] - a - b * x[i]).powi(2)).sum();
    let s2 = rss / (nf - 2.0);
    Some(LineFit {
        a,
        b,
        se_a: (s2 * (1.0 / nf + mx * mx / sxx)).sqrt(),
        se_b: (s2 / sxx).sqrt(),
        cov_ab: -mx * s2 / sxx,
        s: s2.sqrt(),
        n,
    })
}

/// Weighted least squares `y = a + b x` (weights ∝ 1 / variance), with
/// standard errors from the weighted residual scatter, inflated for
/// serially correlated residuals by `(1 + ρ) / (1 − ρ)` (ρ the lag-1
/// autocorrelation of the standardised residuals, when positive): an
/// effective-sample-size correction, since neighbouring extrema of a
/// filtered record share their noise.
#[must_use]
pub fn regress_weighted(x: &[f64], y: &[f64], w: &[f64]) -> Option<LineFit> {
    let n = x.len().min(y.len()).min(w.len());
    if n < 3 {
        return None;
    }
    let sw: f64 = w[..n].iter().sum();
    let mx = (0..n).map(|i| w[i] * x[i]).sum::<f64>() / sw;
    let my = (0..n).map(|i| w[i] * y[i]).sum::<f64>() / sw;
    let sxx: f64 = (0..n).map(|i| w[i] * (x[i] - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = (0..n).map(|i| w[i] * (x[i] - mx) * (y[i] - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let z: Vec<f64> = (0..n)
        .map(|i| (y[i] - a - b * x[i]) * w[i].sqrt())
        .collect();
    let s2 = z.iter().map(|v| v * v).sum::<f64>() / (n as f64 - 2.0);
    let c0: f64 = z.iter().map(|v| v * v).sum();
    let c1: f64 = z.windows(2).map(|p| p[0] * p[1]).sum();
    let rho = if c0 > 0.0 {
        (c1 / c0).clamp(0.0, 0.9)
    } else {
        0.0
    };
    let inflate = (1.0 + rho) / (1.0 - rho);
    let s2 = s2 * inflate;
    Some(LineFit {
        a,
        b,
        se_a: (s2 * (1.0 / sw + mx * mx / sxx)).sqrt(),
        se_b: (s2 / sxx).sqrt(),
        cov_ab: -mx * s2 / sxx,
        s: s2.sqrt(),
        n,
    })
}

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom:
/// the table for 1–30, the Cornish–Fisher expansion about the normal
/// quantile beyond (within 0.05 % there).
#[must_use]
pub fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if (1..=30).contains(&dof) {
        return TABLE[dof - 1];
    }
    let z: f64 = 1.959_964;
    let v = dof.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * v.powi(3))
}

/// Vertex of the parabola through `(−1, a)`, `(0, b)`, `(1, c)`: (offset in
/// samples, value). Offset 0 when the three are collinear.
#[must_use]
pub fn parabolic_vertex(a: f64, b: f64, c: f64) -> (f64, f64) {
    let den = a - 2.0 * b + c;
    if den == 0.0 {
        return (0.0, b);
    }
    let p = (0.5 * (a - c) / den).clamp(-1.0, 1.0);
    (p, b - 0.25 * (a - c) * p)
}

/// The largest `sign · x` sample (sign = ±1) refined by a parabola through
/// it and its neighbours: (fractional index, value of `x` there). Only
/// samples in `range` are considered.
#[must_use]
pub fn refined_max(x: &[f64], sign: f64, range: std::ops::Range<usize>) -> Option<(f64, f64)> {
    let range = range.start.min(x.len())..range.end.min(x.len());
    let i = range
        .clone()
        .max_by(|&a, &b| (sign * x[a]).total_cmp(&(sign * x[b])))?;
    if i == 0 || i + 1 >= x.len() {
        return Some((i as f64, x[i]));
    }
    let (p, v) = parabolic_vertex(sign * x[i - 1], sign * x[i], sign * x[i + 1]);
    Some((i as f64 + p, sign * v))
}

/// Local extrema of `x` (strict on one side), alternating maxima and
/// minima, each refined by a parabola: (fractional index, value).
#[must_use]
pub fn extrema(x: &[f64]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for i in 1..x.len().saturating_sub(1) {
        let is_max = x[i] > x[i - 1] && x[i] >= x[i + 1];
        let is_min = x[i] < x[i - 1] && x[i] <= x[i + 1];
        if !(is_max || is_min) {
            continue;
        }
        let s = if is_max { 1.0 } else { -1.0 };
        let (p, v) = parabolic_vertex(s * x[i - 1], s * x[i], s * x[i + 1]);
        out.push((i as f64 + p, s * v));
    }
    out
}

/// |DFT|² of `x` zero-padded to at least `pad` × its length (a power of two).
#[must_use]
pub fn padded_power(x: &[f64], pad: usize) -> Vec<f64> {
    let m = (x.len() * pad.max(1)).next_power_of_two();
    let mut buf: Vec<Complex<f64>> = x.iter().map(|&v| Complex::new(v, 0.0)).collect();
    buf.resize(m, Complex::new(0.0, 0.0));
    let mut planner = rustfft::FftPlanner::new();
    planner.plan_fft_forward(m).process(&mut buf);
    buf[..m / 2 + 1].iter().map(|c| c.norm_sqr()).collect()
}

/// The highest peak of the zero-padded spectrum of `x` in `[lo_hz, hi_hz]`,
/// refined by a parabola through the three largest bins: (frequency, Hz;
/// power there), and the bin width of the padded spectrum, Hz.
#[must_use]
pub fn spectral_peak(power: &[f64], df: f64, lo_hz: f64, hi_hz: f64) -> Option<(f64, f64)> {
    let lo = ((lo_hz / df).floor() as usize).max(1);
    let hi = ((hi_hz / df).ceil() as usize).min(power.len().saturating_sub(2));
    if lo >= hi {
        return None;
    }
    let (k, v) = refined_max(power, 1.0, lo..hi + 1)?;
    Some((k * df, v))
}

/// Welch's power spectral density of `x` sampled at `fs`: `nperseg`-sample
/// segments with half overlap, periodic Hann window, each segment's mean
/// removed, one-sided density (unit² / Hz). Returns (frequencies, density,
/// segments averaged).
#[must_use]
pub fn welch(x: &[f64], fs: f64, nperseg: usize) -> (Vec<f64>, Vec<f64>, usize) {
    let n = nperseg.min(x.len()).max(2);
    let step = (n / 2).max(1);
    let w: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let scale = 1.0 / (fs * w.iter().map(|v| v * v).sum::<f64>());
    let mut planner = rustfft::FftPlanner::new();
    let fft = planner.plan_fft_forward(n);
    let bins = n / 2 + 1;
    let mut acc = vec![0.0; bins];
    let mut segments = 0;
    let mut start = 0;
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    while start + n <= x.len() {
        let seg = &x[start..start + n];
        let mean = seg.iter().sum::<f64>() / n as f64;
        for (b, (&v, &wi)) in buf.iter_mut().zip(seg.iter().zip(&w)) {
            *b = Complex::new((v - mean) * wi, 0.0);
        }
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
        segments += 1;
        start += step;
    }
    let segs = segments.max(1) as f64;
    let psd: Vec<f64> = acc
        .iter()
        .enumerate()
        .map(|(k, a)| {
            // One-sided: double every bin but DC and (for even n) Nyquist.
            let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            a * scale * one_sided / segs
        })
        .collect();
    let f = (0..bins).map(|k| k as f64 * fs / n as f64).collect();
    (f, psd, segments)
}

/// Linear interpolation of `(t, y)` (t ascending) at `at`; `None` outside.
#[must_use]
pub fn interpolate(t: &[f64], y: &[f64], at: f64) -> Option<f64> {
    if t.is_empty() || at < t[0] || at > t[t.len() - 1] {
        return None;
    }
    let k = t.partition_point(|&v| v <= at);
    if k == 0 {
        return Some(y[0]);
    }
    if k >= t.len() {
        return Some(y[t.len() - 1]);
    }
    let (t0, t1) = (t[k - 1], t[k]);
    let w = if t1 > t0 { (at - t0) / (t1 - t0) } else { 0.0 };
    Some(y[k - 1] + w * (y[k] - y[k - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// |H|² of a digital (bilinear) Butterworth low-pass of order `n`.
    fn butter_power(f: f64, fc: f64, fs: f64, n: i32) -> f64 {
        let r = (PI * f / fs).tan() / (PI * fc / fs).tan();
        1.0 / (1.0 + r.powi(2 * n))
    }

    #[test]
    fn lowpass_passes_low_and_stops_high_without_phase() {
        // Applied forward and backward, the gain is |H|² and the phase zero.
        let fs = 100.0;
        let n = 4000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let low: Vec<f64> = t.iter().map(|t| (2.0 * PI * 0.5 * t).sin()).collect();
        let high: Vec<f64> = t.iter().map(|t| (2.0 * PI * 10.0 * t).sin()).collect();
        let fc = 5.0;
        let yl = lowpass(&low, fs, fc, 4).unwrap();
        let yh = lowpass(&high, fs, fc, 4).unwrap();
        let mid = n / 4..3 * n / 4;
        let gain_low = butter_power(0.5, fc, fs, 4);
        let gain_high = butter_power(10.0, fc, fs, 4);
        for i in mid.clone() {
            // zero phase: the output is the input scaled, sample by sample
            assert!((yl[i] - gain_low * low[i]).abs() < 1e-9, "{i}");
            assert!((yh[i] - gain_high * high[i]).abs() < 1e-9, "{i}");
        }
    }

    #[test]
    fn noise_gain_is_the_integral_of_the_response() {
        // Σh² = (2/fs)∫₀^{fs/2} |H|⁴ df and h₀ = (2/fs)∫₀^{fs/2} |H|² df for
        // the forward–backward filter (total response |H|²).
        let (fs, fc, order) = (50.0, 5.0, 4);
        let (g, h0) = lowpass_noise_gain(fs, fc, order, 4001).unwrap();
        let m = 200_000;
        let (mut i2, mut i4) = (0.0, 0.0);
        for k in 0..m {
            let f = (k as f64 + 0.5) / m as f64 * fs / 2.0;
            let p = butter_power(f, fc, fs, order as i32);
            i2 += p;
            i4 += p * p;
        }
        let (i2, i4) = (i2 / m as f64, i4 / m as f64);
        assert!((g - i4).abs() < 1e-6, "{g} vs {i4}");
        assert!((h0 - i2).abs() < 1e-6, "{h0} vs {i2}");
    }

    #[test]
    fn line_fit_is_exact_on_a_line() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let x: Vec<f64> = t.iter().map(|t| 2.0 - 0.5 * t).collect();
        let (a, b) = fit_line(&t, &x, |i| i != 4).unwrap();
        assert!((a - 2.0).abs() < 1e-12 && (b + 0.5).abs() < 1e-12);
        let f = regress(&t, &x).unwrap();
        assert!((f.a - 2.0).abs() < 1e-12 && f.se_b < 1e-12);
    }

    #[test]
    fn parabola_vertex_is_exact_on_a_parabola() {
        let y = |x: f64| 3.0 - 2.0 * (x - 0.3).powi(2);
        let (p, v) = parabolic_vertex(y(-1.0), y(0.0), y(1.0));
        assert!((p - 0.3).abs() < 1e-12 && (v - 3.0).abs() < 1e-12);
    }

    #[test]
    fn student_t_quantiles() {
        for (dof, table) in [
            (3, 3.182),
            (10, 2.228),
            (40, 2.021),
            (60, 2.000),
            (120, 1.980),
        ] {
            assert!(
                (t95(dof) - table).abs() / table < 5e-4,
                "{dof}: {}",
                t95(dof)
            );
        }
    }

    #[test]
    fn spectral_peak_of_a_sine_between_bins() {
        let fs = 50.0;
        let f0 = 5.4321;
        let x: Vec<f64> = (0..1000)
            .map(|i| (2.0 * PI * f0 * i as f64 / fs).cos())
            .collect();
        let p = padded_power(&x, 16);
        let df = fs / (2 * (p.len() - 1)) as f64;
        let (f, _) = spectral_peak(&p, df, 1.0, 20.0).unwrap();
        assert!((f - f0).abs() < 1e-4, "{f}");
    }

    #[test]
    fn welch_integrates_to_the_variance_and_finds_a_tone() {
        // Parseval: ∫ PSD df = variance (a sine of amplitude A: A²/2).
        let fs = 64.0;
        let x: Vec<f64> = (0..8192)
            .map(|i| 2.0 * (2.0 * PI * 8.0 * i as f64 / fs).sin())
            .collect();
        let (f, p, segs) = welch(&x, fs, 256);
        assert_eq!(segs, 63);
        let df = f[1] - f[0];
        let total: f64 = p.iter().sum::<f64>() * df;
        assert!((total - 2.0).abs() < 1e-3, "{total}");
        let k = (0..p.len()).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
        assert!((f[k] - 8.0).abs() < 1e-12);
    }

    #[test]
    fn interpolation_inside_and_outside() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 10.0, 30.0];
        assert_eq!(interpolate(&t, &y, 1.5), Some(20.0));
        assert_eq!(interpolate(&t, &y, 2.0), Some(30.0));
        assert_eq!(interpolate(&t, &y, 2.1), None);
    }
}
