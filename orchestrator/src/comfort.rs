//! Ride comfort per ISO 2631-1:1997 (whole-body vibration, seated person):
//! the frequency weightings of its Annex A as filters, the weighted r.m.s.
//! acceleration, the running r.m.s. (MTVV), the fourth-power vibration dose
//! value (VDV), the crest factor, the vector sum with the standard's k
//! factors, and the comfort band of Annex C.
//!
//! **Weightings (Annex A).** Each is the product of a band limitation — a
//! second-order Butterworth high-pass at `f₁` and low-pass at `f₂`
//! (`Q = 1/√2`) — an acceleration–velocity transition
//! `H_t(s) = (1 + s/ω₃) / (1 + s/(Q₄ω₄) + s²/ω₄²)` and, for `W_k`, an upward
//! step `H_s(s) = (1 + s/(Q₅ω₅) + s²/ω₅²) / (1 + s/(Q₆ω₆) + s²/ω₆²) · (ω₅/ω₆)²`
//! (`ω = 2πf`). Parameters (Table A.2): `W_k` (vertical, seat surface) `f₁`
//! 0.4, `f₂` 100, `f₃ = f₄` 12.5 Hz, `Q₄` 0.63, `f₅` 2.37 Hz, `Q₅` 0.91, `f₆`
//! 3.35 Hz, `Q₆` 0.91; `W_d` (horizontal) `f₃ = f₄` 2.0 Hz, `Q₄` 0.63, no
//! step; `W_e` (rotational) `f₃ = f₄` 1.0 Hz, `Q₄` 0.63.
//!
//! **Digital filters.** Every section is mapped to a biquad by the bilinear
//! transform, pre-warped at its own characteristic frequency (so each
//! section's corner is exact); the signal is filtered from the state of its
//! initial value held forever (the weightings have zero gain at 0 Hz, so
//! that is filtering `a − a(0)` from rest), which keeps a steady cornering
//! acceleration from ringing as a start-up step. A low-pass at or above 45 %
//! of the sample rate cannot be represented and is left out (said in the
//! result's notes).
//!
//! **Measures (clause 6).** `a_w = [(1/T) ∫ a_w² dt]^½`, `MTVV = max` of the
//! running r.m.s. over τ = 1 s, `VDV = [∫ a_w⁴ dt]^¼`, crest factor `max|a_w| /
//! a_w` (the basic method holds for ≤ 9). Vector sum (clause 8.2,
//! comfort, seat surface) `a_v = (k_x² a_wx² + k_y² a_wy² + k_z² a_wz²)^½` with
//! `k = 1, 1, 1`; the health weighting of clause 7.2 uses `1.4, 1.4, 1`.
//! Annex C's comfort reactions: < 0.315 m/s² not uncomfortable; 0.315–0.63
//! a little uncomfortable; 0.5–1 fairly uncomfortable; 0.8–1.6 uncomfortable;
//! 1.25–2.5 very uncomfortable; > 2 extremely uncomfortable (overlapping
//! bands: both are named).

use nalgebra::Complex;
use serde::Serialize;

/// A frequency weighting of ISO 2631-1 Annex A (frequencies in Hz).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weighting {
    /// Name (`W_k`, `W_d`, `W_e`).
    pub name: &'static str,
    /// High-pass corner, Hz.
    pub f1: f64,
    /// Low-pass corner, Hz.
    pub f2: f64,
    /// a–v transition numerator corner, Hz.
    pub f3: f64,
    /// a–v transition denominator corner, Hz.
    pub f4: f64,
    /// Its quality factor.
    pub q4: f64,
    /// Upward step `(f₅, Q₅, f₆, Q₆)`, if any.
    pub step: Option<(f64, f64, f64, f64)>,
}

/// `W_k`: vertical (z) vibration, seat surface.
pub const W_K: Weighting = Weighting {
    name: "W_k",
    f1: 0.4,
    f2: 100.0,
    f3: 12.5,
    f4: 12.5,
    q4: 0.63,
    step: Some((2.37, 0.91, 3.35, 0.91)),
};

/// `W_d`: horizontal (x, y) vibration, seat surface.
pub const W_D: Weighting = Weighting {
    name: "W_d",
    f1: 0.4,
    f2: 100.0,
    f3: 2.0,
    f4: 2.0,
    q4: 0.63,
    step: None,
};

/// `W_e`: rotational vibration (roll, pitch, yaw), seat.
pub const W_E: Weighting = Weighting {
    name: "W_e",
    f1: 0.4,
    f2: 100.0,
    f3: 1.0,
    f4: 1.0,
    q4: 0.63,
    step: None,
};

/// A second-order section in `s`: `(b₀ + b₁ s + b₂ s²) / (a₀ + a₁ s + a₂ s²)`,
/// with the frequency (rad/s) its bilinear map is pre-warped at.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Section {
    b: [f64; 3],
    a: [f64; 3],
    warp: f64,
}

impl Section {
    fn response(&self, s: Complex<f64>) -> Complex<f64> {
        let p = |c: &[f64; 3]| Complex::new(c[0], 0.0) + s * c[1] + s * s * c[2];
        p(&self.b) / p(&self.a)
    }
}

/// A digital biquad (direct form II transposed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Steady output for a constant input `x` (the DC gain times `x`) and the
    /// internal state that holds it.
    fn steady(&self, x: f64) -> (f64, [f64; 2]) {
        let gain = (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
        let y = gain * x;
        // DF-II transposed: y = b0 x + s1; s1 = b1 x − a1 y + s2; s2 = b2 x − a2 y.
        let s2 = self.b[2] * x - self.a[1] * y;
        let s1 = self.b[1] * x - self.a[0] * y + s2;
        (y, [s1, s2])
    }
}

impl Weighting {
    fn sections(&self) -> Vec<Section> {
        let w = |f: f64| 2.0 * std::f64::consts::PI * f;
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let (w1, w2, w3, w4) = (w(self.f1), w(self.f2), w(self.f3), w(self.f4));
        let mut v = vec![
            // High-pass: s² / (ω₁² + ω₁ s/Q + s²).
            Section {
                b: [0.0, 0.0, 1.0],
                a: [w1 * w1, w1 / q, 1.0],
                warp: w1,
            },
            // Low-pass: ω₂² / (ω₂² + ω₂ s/Q + s²).
            Section {
                b: [w2 * w2, 0.0, 0.0],
                a: [w2 * w2, w2 / q, 1.0],
                warp: w2,
            },
            // a–v transition.
            Section {
                b: [1.0, 1.0 / w3, 0.0],
                a: [1.0, 1.0 / (self.q4 * w4), 1.0 / (w4 * w4)],
                warp: w4,
            },
        ];
        if let Some((f5, q5, f6, q6)) = self.step {
            let (w5, w6) = (w(f5), w(f6));
            let k = (w5 / w6) * (w5 / w6);
            v.push(Section {
                b: [k, k / (q5 * w5), k / (w5 * w5)],
                a: [1.0, 1.0 / (q6 * w6), 1.0 / (w6 * w6)],
                warp: (w5 * w6).sqrt(),
            });
        }
        v
    }

    /// The weighting's modulus at `f` Hz (the standard's definition).
    #[must_use]
    pub fn magnitude(&self, f: f64) -> f64 {
        let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
        self.sections()
            .iter()
            .map(|x| x.response(s))
            .fold(Complex::new(1.0, 0.0), |a, b| a * b)
            .norm()
    }

    /// The digital filter at sample rate `fs` Hz, and whether the low-pass
    /// band limit had to be left out (at or above 45 % of `fs`).
    #[must_use]
    pub fn digital(&self, fs: f64) -> (Vec<Biquad>, bool) {
        let dt = 1.0 / fs;
        let mut out = Vec::new();
        let mut dropped = false;
        for (k, sec) in self.sections().into_iter().enumerate() {
            if k == 1 && self.f2 >= 0.45 * fs {
                dropped = true;
                continue;
            }
            let kk = sec.warp / (sec.warp * dt / 2.0).tan();
            let map = |c: &[f64; 3]| {
                [
                    c[0] + c[1] * kk + c[2] * kk * kk,
                    2.0 * c[0] - 2.0 * c[2] * kk * kk,
                    c[0] - c[1] * kk + c[2] * kk * kk,
                ]
            };
            let (b, a) = (map(&sec.b), map(&sec.a));
            out.push(Biquad {
                b: [b[0] / a[0], b[1] / a[0], b[2] / a[0]],
                a: [a[1] / a[0], a[2] / a[0]],
            });
        }
        (out, dropped)
    }

    /// The modulus of the digital filter at `f` Hz and sample rate `fs`.
    #[must_use]
    pub fn digital_magnitude(&self, f: f64, fs: f64) -> f64 {
        let (bq, _) = self.digital(fs);
        let z = Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * f / fs);
        bq.iter()
            .map(|q| {
                (Complex::new(q.b[0], 0.0) + z * q.b[1] + z * z * q.b[2])
                    / (Complex::new(1.0, 0.0) + z * q.a[0] + z * z * q.a[1])
            })
            .fold(Complex::new(1.0, 0.0), |a, b| a * b)
            .norm()
    }

    /// The weighted signal of `x` sampled at `fs` Hz, filtered from the
    /// steady state of its initial value.
    #[must_use]
    pub fn filter(&self, x: &[f64], fs: f64) -> Vec<f64> {
        let (bq, _) = self.digital(fs);
        let mut y = x.to_vec();
        for q in &bq {
            let Some(&x0) = y.first() else { break };
            let (_, mut st) = q.steady(x0);
            for v in &mut y {
                let u = *v;
                let out = q.b[0] * u + st[0];
                st[0] = q.b[1] * u - q.a[0] * out + st[1];
                st[1] = q.b[2] * u - q.a[1] * out;
                *v = out;
            }
        }
        y
    }
}

/// `[(1/T) ∫ x² dt]^½` of samples `x` (trapezoidal-free: the mean of the squares).
#[must_use]
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// `VDV = [∫ x⁴ dt]^¼` of samples `x` at interval `dt`, m/s^1.75.
#[must_use]
pub fn vdv(x: &[f64], dt: f64) -> f64 {
    (x.iter().map(|v| v.powi(4)).sum::<f64>() * dt).powf(0.25)
}

/// The maximum transient vibration value: the largest running r.m.s. over
/// windows of `tau` s (linear integration), or the r.m.s. of a shorter record.
#[must_use]
pub fn mtvv(x: &[f64], dt: f64, tau: f64) -> f64 {
    let w = ((tau / dt).round() as usize).max(1);
    if x.len() <= w {
        return rms(x);
    }
    let mut sum: f64 = x[..w].iter().map(|v| v * v).sum();
    let mut best = sum;
    for i in w..x.len() {
        sum += x[i] * x[i] - x[i - w] * x[i - w];
        best = best.max(sum);
    }
    (best.max(0.0) / w as f64).sqrt()
}

/// The comfort bands of ISO 2631-1 Annex C a weighted acceleration falls in
/// (two where they overlap).
#[must_use]
pub fn comfort_bands(a: f64) -> Vec<&'static str> {
    const BANDS: [(f64, f64, &str); 6] = [
        (0.0, 0.315, "not uncomfortable"),
        (0.315, 0.63, "a little uncomfortable"),
        (0.5, 1.0, "fairly uncomfortable"),
        (0.8, 1.6, "uncomfortable"),
        (1.25, 2.5, "very uncomfortable"),
        (2.0, f64::INFINITY, "extremely uncomfortable"),
    ];
    BANDS
        .iter()
        .filter(|(lo, hi, _)| a >= *lo && a < *hi)
        .map(|b| b.2)
        .collect()
}

/// One axis of the seat's vibration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AxisComfort {
    /// `x` (forward), `y` (left) or `z` (up).
    pub axis: String,
    /// The weighting applied.
    pub weighting: String,
    /// Frequency-weighted r.m.s. acceleration `a_w`, m/s².
    pub rms_mps2: f64,
    /// Maximum transient vibration value (τ = 1 s), m/s².
    pub mtvv_mps2: f64,
    /// Vibration dose value, m/s^1.75.
    pub vdv_mps175: f64,
    /// Peak |a_w| / a_w.
    pub crest_factor: f64,
    /// Unweighted r.m.s. of the signal about its mean, m/s².
    pub unweighted_rms_mps2: f64,
}

/// Ride comfort at the driver's seat (summary.json `ride_comfort`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RideComfort {
    /// The standard followed.
    pub standard: &'static str,
    /// Where: the vehicle's driver-seat point.
    pub point: &'static str,
    /// Sample rate of the record, Hz.
    pub sample_rate_hz: f64,
    /// Duration of the record, s (the whole run).
    pub duration_s: f64,
    /// The axes the vehicle reports.
    pub axes: Vec<AxisComfort>,
    /// Comfort vector sum `a_v` (k = 1 on x, y, z; clause 8.2), m/s².
    pub vector_sum_mps2: f64,
    /// The comfort band(s) of `a_v` (Annex C).
    pub comfort: String,
    /// Vector sum with the health k factors (1.4, 1.4, 1; clause 7.2), m/s².
    pub health_vector_sum_mps2: f64,
    /// Total VDV `(Σ VDV_i⁴)^¼` (k = 1), m/s^1.75.
    pub vdv_total_mps175: f64,
    /// Caveats (crest factor above 9, band limits not represented).
    pub notes: Vec<String>,
}

/// ISO 2631-1 ride comfort of seat accelerations `axes` = `(axis, samples)`
/// at interval `dt` (x, y with `W_d`, z with `W_k`); `None` without samples.
#[must_use]
pub fn ride_comfort(axes: &[(&str, Vec<f64>)], dt: f64) -> Option<RideComfort> {
    let n = axes.first().map_or(0, |a| a.1.len());
    if n < 2 || dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let fs = 1.0 / dt;
    let mut notes = Vec::new();
    let mut out = Vec::new();
    let (mut sum1, mut sum_h, mut vdv4) = (0.0, 0.0, 0.0);
    for (axis, x) in axes {
        let w = if *axis == "z" { W_K } else { W_D };
        let (_, dropped) = w.digital(fs);
        if dropped && notes.is_empty() {
            notes.push(format!(
                "sample rate {fs:.0} Hz: the {} Hz band limit is not represented (run.time_step ≤ {:.4} s keeps it)",
                w.f2,
                1.0 / (w.f2 / 0.45)
            ));
        }
        let y = w.filter(x, fs);
        let a = rms(&y);
        let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let crest = if a > 0.0 { peak / a } else { 0.0 };
        if crest > 9.0 {
            notes.push(format!(
                "{axis}: crest factor {crest:.1} > 9: the r.m.s. method may underestimate (see VDV, MTVV)"
            ));
        }
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
        let v = vdv(&y, dt);
        let kh = if *axis == "z" { 1.0 } else { 1.4 };
        sum1 += a * a;
        sum_h += kh * kh * a * a;
        vdv4 += v.powi(4);
        out.push(AxisComfort {
            axis: (*axis).to_owned(),
            weighting: w.name.to_owned(),
            rms_mps2: a,
            mtvv_mps2: mtvv(&y, dt, 1.0),
            vdv_mps175: v,
            crest_factor: crest,
            unweighted_rms_mps2: rms(&d),
        });
    }
    let av = sum1.sqrt();
    Some(RideComfort {
        standard: "ISO 2631-1:1997",
        point: "driver's seat",
        sample_rate_hz: fs,
        duration_s: dt * (n - 1) as f64,
        axes: out,
        vector_sum_mps2: av,
        comfort: comfort_bands(av).join(" / "),
        health_vector_sum_mps2: sum_h.sqrt(),
        vdv_total_mps175: vdv4.powf(0.25),
        notes,
    })
}
