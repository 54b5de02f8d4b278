//! Synthetic field records with known truth: a simulated history sampled
//! the way a field instrument records it — at its own rate, with its own
//! clock (a time offset), with sensor noise and a drift. The tests of the
//! field pipeline and the shipped example records are made with it.
//!
//! Record time `t_rec = t_model + time_offset_s`; before the simulation
//! starts the bridge is at rest and unloaded (the vehicle is still on the
//! approach), so the record there is zero plus noise and drift. Samples
//! between simulated steps are linearly interpolated (the simulated step is
//! far finer than the record's). Noise is Gaussian (Box–Muller over ChaCha8:
//! the same seed gives the same bits everywhere).

use std::fmt::Write as _;
use std::path::Path;

use rand_chacha::rand_core::{RngCore, SeedableRng};

use super::dsp;

/// How the instrument records.
#[derive(Clone, Debug, PartialEq)]
pub struct Instrument {
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// Record time of model time 0, s.
    pub time_offset_s: f64,
    /// Record time of the first sample, s.
    pub first_sample_s: f64,
    /// Record length, s (cut at the end of the simulation).
    pub duration_s: f64,
    /// Noise standard deviation, in the channel's SI unit.
    pub noise_std: f64,
    /// Drift: offset (SI) and rate (SI/s) of a line in record time.
    pub drift: (f64, f64),
    /// Seed of the noise.
    pub seed: u64,
    /// The instrument's anti-aliasing filter, Hz: applied (zero-phase) to
    /// the simulated history before sampling (`None`: sampled as it is).
    pub anti_alias_hz: Option<f64>,
}

/// Gaussian samples, mean 0, standard deviation 1.
#[derive(Debug)]
pub struct Gaussian(rand_chacha::ChaCha8Rng);

impl Gaussian {
    /// A stream from `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }

    fn uniform(&mut self) -> f64 {
        // (0, 1]: 53 random bits.
        ((self.0.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// The next sample.
    pub fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Record times of the instrument, cut at model time `model_end_s`.
#[must_use]
pub fn record_times(ins: &Instrument, model_end_s: f64) -> Vec<f64> {
    let end = (ins.first_sample_s + ins.duration_s).min(model_end_s + ins.time_offset_s);
    let n = ((end - ins.first_sample_s) * ins.sample_rate_hz).floor() as usize + 1;
    (0..n)
        .map(|k| ins.first_sample_s + k as f64 / ins.sample_rate_hz)
        .collect()
}

/// One channel recorded by the instrument from the simulated history
/// `(tm, y)`; `channel` varies the noise stream.
#[must_use]
pub fn record(ins: &Instrument, tm: &[f64], y: &[f64], channel: u64) -> (Vec<f64>, Vec<f64>) {
    let t = record_times(ins, tm.last().copied().unwrap_or(0.0));
    let filtered;
    let y = match ins.anti_alias_hz {
        Some(fc) if tm.len() > 64 => {
            let fs = (tm.len() - 1) as f64 / (tm[tm.len() - 1] - tm[0]);
            filtered =
                dsp::lowpass(y, fs, fc, 4).expect("anti-alias cut-off below the simulated Nyquist");
            &filtered[..]
        }
        _ => y,
    };
    let mut g = Gaussian::new(
        ins.seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(channel),
    );
    let v = t
        .iter()
        .map(|&tr| {
            let tau = tr - ins.time_offset_s;
            let clean = if tau < tm[0] {
                0.0
            } else {
                dsp::interpolate(tm, y, tau).unwrap_or(0.0)
            };
            clean + ins.noise_std * g.sample() + ins.drift.0 + ins.drift.1 * tr
        })
        .collect();
    (t, v)
}

/// Writes a record CSV: `time [s]`, then each channel `(name, unit,
/// factor from SI to the unit, values in SI)` with `decimals` decimals.
pub fn write_csv(
    path: &Path,
    t: &[f64],
    channels: &[(&str, &str, f64, &[f64])],
    decimals: usize,
    comment: &str,
) -> std::io::Result<()> {
    let mut s = String::new();
    for l in comment.lines() {
        let _ = writeln!(s, "# {l}");
    }
    s.push_str("time [s]");
    for (name, unit, _, _) in channels {
        let _ = write!(s, ",{name} [{unit}]");
    }
    s.push('\n');
    for (k, tk) in t.iter().enumerate() {
        let _ = write!(s, "{tk:.4}");
        for (_, _, f, v) in channels {
            let _ = write!(s, ",{:.*}", decimals, v[k] * f);
        }
        s.push('\n');
    }
    std::fs::write(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance_and_repeats() {
        let mut g = Gaussian::new(7);
        let v: Vec<f64> = (0..20000).map(|_| g.sample()).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        assert!(m.abs() < 0.03 && (s - 1.0).abs() < 0.02, "{m} {s}");
        assert_eq!(Gaussian::new(7).sample().to_bits(), v[0].to_bits());
    }
}
