//! Record time → vehicle position: the front axle is at `x = v (t − t₀)`,
//! `t₀` the record time at which it reaches the bridge's left end.
//!
//! * **given** — `t₀` and `v` from the sidecar;
//! * **rise** — the first rise of a response above its noise: a hinge
//!   `y = c` before `t₀`, `y = c + b (t − t₀)` after (a load entering a span
//!   raises every response there linearly), fitted by least squares to the
//!   samples around the first threshold crossing; the uncertainty is the
//!   profile-likelihood interval of `t₀` (where the residual sum of squares
//!   rises by one noise variance);
//! * **axles** — axle passage times at a station (given, or the steps a
//!   support reaction makes as each axle enters), fitted to `tᵢ = tₐ + dᵢ/v`
//!   with the axle distances `dᵢ` (speed and time from two or more axles);
//! * **model** (`vbi compare`) — the lag maximising the correlation of the
//!   record with the simulated history; the uncertainty is the Cramér–Rao
//!   bound of a time delay in white noise, `σ / √Σ (a ṡ)²`.

use serde::Serialize;

use super::dsp;
use super::record::AlignmentMethod;

/// Where the vehicle was when.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Alignment {
    /// How it was found.
    pub method: AlignmentMethod,
    /// Record time of the front axle at the bridge's left end, s.
    pub entry_time_s: f64,
    /// Its standard uncertainty, s.
    pub entry_time_std_s: f64,
    /// Vehicle speed, m/s.
    pub speed_mps: f64,
    /// Its standard uncertainty, m/s (0 when given).
    pub speed_std_mps: f64,
    /// The sensor it was found from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
    /// Details (detected axle times and steps, correlation).
    pub note: String,
}

impl Alignment {
    /// Front-axle position at record time `t`, m.
    #[must_use]
    pub fn front_axle_x(&self, t: f64) -> f64 {
        self.speed_mps * (t - self.entry_time_s)
    }
}

/// The quiet start of a record: (samples, baseline mean, noise std). The
/// first max(16, 0.5 s) samples, or fewer if the response rises earlier.
#[must_use]
pub fn quiet_start(x: &[f64], fs: f64) -> (usize, f64, f64) {
    let n = ((0.5 * fs).ceil() as usize).max(16).min(x.len() / 4).max(2);
    let mean = x[..n].iter().sum::<f64>() / n as f64;
    let var = x[..n].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (n, mean, var.sqrt())
}

/// Result of the rise detection on one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rise {
    /// Onset time, s.
    pub t0: f64,
    /// Its standard uncertainty, s.
    pub std: f64,
    /// Slope of the ramp, unit/s (in the direction of the peak).
    pub slope: f64,
}

/// Detects the first rise of `x` (times `t`, rate `fs`) above
/// `threshold_sigma` noise standard deviations, in the direction of its
/// largest excursion, and fits a hinge to its foot (see the module doc).
/// `None` if it never rises or there is no quiet start.
#[must_use]
pub fn detect_rise(t: &[f64], x: &[f64], fs: f64, threshold_sigma: f64) -> Option<Rise> {
    let (nq, base, sigma) = quiet_start(x, fs);
    if sigma.is_nan() || sigma <= 0.0 {
        return None;
    }
    let peak = x
        .iter()
        .map(|v| v - base)
        .max_by(|a, b| a.abs().total_cmp(&b.abs()))?;
    let sign = peak.signum();
    let y: Vec<f64> = x.iter().map(|v| sign * (v - base)).collect();
    let thr = threshold_sigma * sigma;
    let kc = (nq..y.len().saturating_sub(3)).find(|&k| y[k..k + 3].iter().all(|&v| v > thr))?;
    // The ramp: until the response reaches 8 % of its peak (well before a
    // second axle changes the slope, and where the influence line of a load
    // near the support is still straight), at least 4 samples past the
    // threshold crossing.
    let top = (0.08 * peak.abs()).max(2.0 * thr);
    let ke = (kc..y.len())
        .find(|&k| y[k] > top)
        .unwrap_or(y.len() - 1)
        .max(kc + 4)
        .min(y.len() - 1);
    let ramp = ke - kc;
    let ks = kc
        .saturating_sub((3 * ramp).max((0.5 * fs) as usize))
        .max(nq / 2);
    let rss = |t0: f64| -> (f64, f64) {
        // y ≈ c + b · max(0, t − t0): c and b by least squares (c absorbs
        // what is left of the baseline), then the RSS.
        let (mut n, mut sg, mut sgg, mut sy, mut sgy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in ks..=ke {
            let g = (t[k] - t0).max(0.0);
            n += 1.0;
            sg += g;
            sgg += g * g;
            sy += y[k];
            sgy += g * y[k];
        }
        let det = n * sgg - sg * sg;
        let (c, b) = if det > 0.0 {
            ((sgg * sy - sg * sgy) / det, (n * sgy - sg * sy) / det)
        } else {
            (sy / n.max(1.0), 0.0)
        };
        let r: f64 = (ks..=ke)
            .map(|k| (y[k] - c - b * (t[k] - t0).max(0.0)).powi(2))
            .sum();
        (r, b)
    };
    let dt = 1.0 / fs;
    let grid = 0.02 * dt;
    let (lo, hi) = (t[ks], t[kc]);
    let steps = ((hi - lo) / grid).ceil() as usize;
    let mut best = (f64::INFINITY, lo, 0.0);
    let mut curve = Vec::with_capacity(steps + 1);
    for i in 0..=steps {
        let t0 = lo + i as f64 * grid;
        let (r, b) = rss(t0);
        curve.push((t0, r));
        if r < best.0 {
            best = (r, t0, b);
        }
    }
    let (rmin, t0, b) = best;
    // Profile-likelihood 68 % interval: RSS ≤ RSS_min + σ².
    let limit = rmin + sigma * sigma;
    let inside: Vec<f64> = curve
        .iter()
        .filter(|(_, r)| *r <= limit)
        .map(|(t, _)| *t)
        .collect();
    let (a, z) = (
        inside.first().copied().unwrap_or(t0),
        inside.last().copied().unwrap_or(t0),
    );
    Some(Rise {
        t0,
        std: ((z - a) / 2.0).max(grid),
        slope: b,
    })
}

/// Steps of `x` (each axle entering over a support shows as a jump of its
/// reaction): the samples where the first difference exceeds 8 robust
/// standard deviations of the differences and is a local maximum, in the
/// direction of the largest step. Returns (time of the jump = midpoint of
/// the two samples, size of the step).
#[must_use]
pub fn detect_steps(t: &[f64], x: &[f64]) -> Vec<(f64, f64)> {
    let d: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    if d.len() < 8 {
        return Vec::new();
    }
    let mut sorted: Vec<f64> = d.clone();
    sorted.sort_by(f64::total_cmp);
    let med = sorted[sorted.len() / 2];
    let mut dev: Vec<f64> = d.iter().map(|v| (v - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let robust = 1.4826 * dev[dev.len() / 2];
    let big = d
        .iter()
        .copied()
        .max_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    let sign = big.signum();
    let thr = 8.0 * robust.max(1e-300);
    (0..d.len())
        .filter(|&k| {
            let v = sign * d[k];
            v > thr && (k == 0 || v >= sign * d[k - 1]) && (k + 1 >= d.len() || v > sign * d[k + 1])
        })
        .map(|k| (0.5 * (t[k] + t[k + 1]), d[k]))
        .collect()
}

/// Fits `tᵢ = tₐ + dᵢ / v` (axle `i` a distance `dᵢ` behind the front one,
/// `d₀ = 0`) to passage times with standard uncertainty `sigma_t` each, the
/// speed free (two or more axles) or given. Returns (tₐ, σ(tₐ), v, σ(v)).
#[must_use]
pub fn fit_axles(
    times: &[f64],
    distances: &[f64],
    sigma_t: f64,
    speed: Option<f64>,
) -> Option<(f64, f64, f64, f64)> {
    let n = times.len().min(distances.len());
    if n == 0 {
        return None;
    }
    if let Some(v) = speed {
        let ta = (0..n).map(|i| times[i] - distances[i] / v).sum::<f64>() / n as f64;
        return Some((ta, sigma_t / (n as f64).sqrt(), v, 0.0));
    }
    if n < 2 {
        return None;
    }
    // t = ta + d · u, u = 1/v: least squares with known σ.
    let nf = n as f64;
    let md = distances[..n].iter().sum::<f64>() / nf;
    let mt = times[..n].iter().sum::<f64>() / nf;
    let sdd: f64 = distances[..n].iter().map(|d| (d - md).powi(2)).sum();
    if sdd <= 0.0 {
        return None;
    }
    let sdt: f64 = (0..n).map(|i| (distances[i] - md) * (times[i] - mt)).sum();
    let u = sdt / sdd;
    let ta = mt - u * md;
    let var_u = sigma_t * sigma_t / sdd;
    let var_ta = sigma_t * sigma_t * (1.0 / nf + md * md / sdd);
    let v = 1.0 / u;
    Some((ta, var_ta.sqrt(), v, var_u.sqrt() * v * v))
}

/// Model alignment: the entry time `t₀` (searched within `±search_s` of
/// `start`) at which the record `(t, y)` best correlates with the simulated
/// history `(tm, s)` whose entry is at model time `tm_entry`, over the model
/// window `[w0, w1]`. Returns (t₀, σ(t₀), correlation).
#[must_use]
pub fn correlate(
    t: &[f64],
    y: &[f64],
    tm: &[f64],
    s: &[f64],
    tm_entry: f64,
    window: (f64, f64),
    start: f64,
    search_s: f64,
    noise_std: f64,
) -> Option<(f64, f64, f64)> {
    let step = (tm.get(1).copied().unwrap_or(1.0) - tm[0]).max(1e-6);
    let corr = |t0: f64| -> Option<f64> {
        let (mut n, mut sy, mut ss, mut syy, mut sss, mut sys) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, &tk) in t.iter().enumerate() {
            let tau = tk - t0 + tm_entry;
            if tau < window.0 || tau > window.1 {
                continue;
            }
            let Some(m) = dsp::interpolate(tm, s, tau) else {
                continue;
            };
            n += 1.0;
            sy += y[k];
            ss += m;
            syy += y[k] * y[k];
            sss += m * m;
            sys += y[k] * m;
        }
        if n < 8.0 {
            return None;
        }
        let cov = sys - sy * ss / n;
        let vy = syy - sy * sy / n;
        let vs = sss - ss * ss / n;
        (vy > 0.0 && vs > 0.0).then(|| cov / (vy * vs).sqrt())
    };
    let n = (search_s / step).ceil() as i64;
    let mut best: Option<(i64, f64)> = None;
    let mut values = std::collections::HashMap::new();
    for i in -n..=n {
        let t0 = start + i as f64 * step;
        if let Some(r) = corr(t0) {
            values.insert(i, r);
            if best.is_none_or(|(_, b)| r > b) {
                best = Some((i, r));
            }
        }
    }
    let (i, r) = best?;
    let (p, rmax) = match (values.get(&(i - 1)), values.get(&(i + 1))) {
        (Some(&a), Some(&c)) => dsp::parabolic_vertex(a, r, c),
        _ => (0.0, r),
    };
    let t0 = start + (i as f64 + p) * step;
    // Cramér–Rao bound of the delay: σ / √Σ (a ṡ)², a the amplitude ratio.
    let (mut num, mut den, mut sd2) = (0.0, 0.0, 0.0);
    let h = step;
    for (k, &tk) in t.iter().enumerate() {
        let tau = tk - t0 + tm_entry;
        if tau < window.0 || tau > window.1 {
            continue;
        }
        if let (Some(m), Some(a), Some(b)) = (
            dsp::interpolate(tm, s, tau),
            dsp::interpolate(tm, s, tau - h),
            dsp::interpolate(tm, s, tau + h),
        ) {
            num += y[k] * m;
            den += m * m;
            sd2 += ((b - a) / (2.0 * h)).powi(2);
        }
    }
    let a = if den > 0.0 { num / den } else { 1.0 };
    let std = noise_std / (a * a * sd2).sqrt().max(1e-300);
    Some((t0, std, rmax))
}

/// Axle distances behind the front axle, m, from the axle offsets of a
/// vehicle's contacts (`offset_x_m` ≤ 0, per axle index).
#[must_use]
pub fn axle_distances(contacts: &[interfaces::ContactLayout]) -> Vec<f64> {
    let axles = contacts
        .iter()
        .map(|c| c.axle as usize + 1)
        .max()
        .unwrap_or(0);
    (0..axles)
        .filter_map(|a| {
            let xs: Vec<f64> = contacts
                .iter()
                .filter(|c| c.axle as usize == a)
                .map(|c| c.offset_x_m)
                .collect();
            (!xs.is_empty()).then(|| -xs.iter().sum::<f64>() / xs.len() as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axle_fit_recovers_speed_and_time() {
        let d = [0.0, 4.125, 5.475];
        let (ta, v) = (3.0, 8.0);
        let t: Vec<f64> = d.iter().map(|d| ta + d / v).collect();
        let (a, _, s, _) = fit_axles(&t, &d, 0.005, None).unwrap();
        assert!((a - ta).abs() < 1e-12 && (s - v).abs() < 1e-9);
    }

    #[test]
    fn steps_are_found_where_they_are() {
        let fs = 50.0;
        let t: Vec<f64> = (0..200).map(|i| i as f64 / fs).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|&t| {
                let mut r = 0.0;
                for (tj, p) in [(1.011, 90.0), (1.533, 120.0), (1.707, 118.0)] {
                    if t > tj {
                        r += p * (1.0 - (t - tj) * 0.3);
                    }
                }
                r
            })
            .collect();
        let s = detect_steps(&t, &x);
        assert_eq!(s.len(), 3, "{s:?}");
        for ((ts, _), tj) in s.iter().zip([1.011, 1.533, 1.707]) {
            assert!((ts - tj).abs() <= 0.5 / fs, "{ts} vs {tj}");
        }
    }

    #[test]
    fn hinge_finds_the_onset_of_a_clean_ramp() {
        let fs = 50.0;
        let t: Vec<f64> = (0..300).map(|i| i as f64 / fs).collect();
        let t0 = 2.0137;
        // tiny deterministic "noise" so the quiet start has a spread
        let x: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, &t)| 1e-3 * (i as f64 * 1.7).sin() + 0.5 * (t - t0).max(0.0))
            .collect();
        let r = detect_rise(&t, &x, fs, 5.0).unwrap();
        assert!((r.t0 - t0).abs() < 0.2 / fs, "{r:?}");
    }
}
