//! Design-code impact factors (dynamic load allowances), as fractions.

use serde::Serialize;

/// JTG D60-2015 (China): μ = 0.05 for f < 1.5 Hz, 0.1767 ln f − 0.0157 for
/// 1.5 ≤ f ≤ 14 Hz, 0.45 above (f = first bending frequency, Hz).
#[must_use]
pub fn jtg_d60_2015(f_hz: f64) -> f64 {
    if f_hz < 1.5 {
        0.05
    } else if f_hz > 14.0 {
        0.45
    } else {
        0.1767 * f_hz.ln() - 0.0157
    }
}

/// AASHTO LRFD dynamic load allowance: 0.33 (all other limit states),
/// 0.15 (fatigue and fracture), 0.75 (deck joints).
pub const AASHTO_LRFD: f64 = 0.33;
/// AASHTO LRFD, fatigue and fracture limit state.
pub const AASHTO_LRFD_FATIGUE: f64 = 0.15;
/// AASHTO LRFD, deck joints.
pub const AASHTO_LRFD_DECK_JOINTS: f64 = 0.75;

/// AASHTO Standard Specifications: I = 50/(L + 125) with L in ft, ≤ 0.30;
/// in SI, 15.24/(L + 38.1) with L the loaded length in m.
#[must_use]
pub fn aashto_standard(loaded_length_m: f64) -> f64 {
    (15.24 / (loaded_length_m + 38.1)).min(0.30)
}

/// CSA S6 (Canada) dynamic load allowance: 0.40 for one axle, 0.30 for two,
/// 0.25 for three or more.
#[must_use]
pub fn csa_s6(axles: usize) -> f64 {
    match axles {
        0 | 1 => 0.40,
        2 => 0.30,
        _ => 0.25,
    }
}

/// All provisions for one bridge and vehicle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Provisions {
    /// First bending frequency used, Hz.
    pub frequency_hz: f64,
    /// Span / loaded length used, m.
    pub span_m: f64,
    /// Axles used for CSA S6.
    pub axles: usize,
    /// JTG D60-2015.
    pub jtg_d60_2015: f64,
    /// AASHTO LRFD (0.33).
    pub aashto_lrfd: f64,
    /// AASHTO LRFD fatigue (0.15).
    pub aashto_lrfd_fatigue: f64,
    /// AASHTO LRFD deck joints (0.75).
    pub aashto_lrfd_deck_joints: f64,
    /// AASHTO Standard Specifications.
    pub aashto_standard: f64,
    /// CSA S6.
    pub csa_s6: f64,
}

impl Provisions {
    /// Evaluates every provision.
    #[must_use]
    pub fn new(frequency_hz: f64, span_m: f64, axles: usize) -> Self {
        Self {
            frequency_hz,
            span_m,
            axles,
            jtg_d60_2015: jtg_d60_2015(frequency_hz),
            aashto_lrfd: AASHTO_LRFD,
            aashto_lrfd_fatigue: AASHTO_LRFD_FATIGUE,
            aashto_lrfd_deck_joints: AASHTO_LRFD_DECK_JOINTS,
            aashto_standard: aashto_standard(span_m),
            csa_s6: csa_s6(axles),
        }
    }

    /// `(name, value)` of the strength-design provisions compared in reports.
    #[must_use]
    pub fn design_values(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("JTG D60-2015", self.jtg_d60_2015),
            ("AASHTO LRFD", self.aashto_lrfd),
            ("AASHTO Standard", self.aashto_standard),
            ("CSA S6", self.csa_s6),
        ]
    }
}

/// JTG/T J21-01-2015 test definition from the dynamic deflection signal:
/// `1 + μ = f_d,max / f_j,max`, `f_j,max = (f_d,max + f_d,min)/2`, with
/// `f_d,min` the trough of the same vibration cycle — taken as the minimum
/// of the signal within one bridge period `T₁` after the peak. Returns μ.
#[must_use]
pub fn jtg_test_impact(t: &[f64], w: &[f64], f1_hz: f64) -> f64 {
    let Some((imax, &wmax)) = w.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return f64::NAN;
    };
    let t_end = t[imax] + 1.0 / f1_hz;
    let wmin = w[imax..]
        .iter()
        .zip(&t[imax..])
        .take_while(|(_, &ti)| ti <= t_end)
        .map(|(x, _)| *x)
        .fold(f64::INFINITY, f64::min);
    let fj = 0.5 * (wmax + wmin);
    if fj > 0.0 {
        wmax / fj - 1.0
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_values() {
        // 0.1767 ln 5.42 − 0.0157 = 0.28293…, 0.1767 ln 2.24 − 0.0157 = 0.12681…
        assert!((jtg_d60_2015(5.42) - 0.2829).abs() < 5e-4);
        assert!((jtg_d60_2015(2.24) - 0.1268).abs() < 5e-4);
        assert_eq!(jtg_d60_2015(1.0), 0.05);
        assert_eq!(jtg_d60_2015(20.0), 0.45);
        // 15.24 / (30 + 38.1) = 0.22379…; short spans are capped at 0.30.
        assert!((aashto_standard(30.0) - 0.2238).abs() < 1e-4);
        assert_eq!(aashto_standard(5.0), 0.30);
        assert_eq!(
            (csa_s6(1), csa_s6(2), csa_s6(3), csa_s6(5)),
            (0.40, 0.30, 0.25, 0.25)
        );
    }

    #[test]
    fn jtg_test_definition_on_a_known_signal() {
        // w = 1 + 0.2 sin(2π f t) peaks at 1.2 and troughs at 0.8 half a period
        // later: f_j = 1.0, so μ = 1.2/1.0 − 1 = 0.2.
        let f = 2.0;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        let w: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 + 0.2 * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        assert!((jtg_test_impact(&t, &w, f) - 0.2).abs() < 1e-4);
    }
}
