//! ISO 2631-1 ride comfort: the frequency weightings against the standard's
//! tabulated weights, and the r.m.s., VDV, MTVV, vector sum and comfort band
//! on signals whose values are known in closed form.

use orchestrator::comfort::{comfort_bands, mtvv, ride_comfort, rms, vdv, W_D, W_K};

/// ISO 2631-1:1997 Table 3: one-third-octave band centres (Hz) and the
/// weights (× 1000) of `W_k` and `W_d`, 0.5–80 Hz.
const TABLE_3: [(f64, f64, f64); 23] = [
    (0.5, 418.0, 853.0),
    (0.63, 459.0, 944.0),
    (0.8, 477.0, 992.0),
    (1.0, 482.0, 1011.0),
    (1.25, 484.0, 1008.0),
    (1.6, 494.0, 968.0),
    (2.0, 531.0, 890.0),
    (2.5, 631.0, 776.0),
    (3.15, 804.0, 642.0),
    (4.0, 967.0, 512.0),
    (5.0, 1039.0, 409.0),
    (6.3, 1054.0, 323.0),
    (8.0, 1036.0, 253.0),
    (10.0, 988.0, 202.0),
    (12.5, 902.0, 161.0),
    (16.0, 768.0, 125.0),
    (20.0, 636.0, 100.0),
    (25.0, 513.0, 80.0),
    (31.5, 405.0, 63.2),
    (40.0, 314.0, 49.4),
    (50.0, 246.0, 38.8),
    (63.0, 186.0, 29.5),
    (80.0, 132.0, 21.1),
];

/// The exact band-centre frequency of a nominal one (`10^(n/10)`), as the
/// standard computes its table.
fn exact(nominal: f64) -> f64 {
    10f64.powf((10.0 * nominal.log10()).round() / 10.0)
}

fn db(x: f64) -> f64 {
    20.0 * x.log10()
}

/// The largest |dB| deviation of `magnitude` from column `col` of Table 3
/// (0: `W_k`, 1: `W_d`) over the bands below `f_max` Hz: `(band, dB)`.
fn worst_db(col: usize, f_max: f64, magnitude: impl Fn(f64) -> f64) -> (f64, f64) {
    TABLE_3
        .iter()
        .filter(|row| row.0 < f_max)
        .map(|row| {
            let table = if col == 0 { row.1 } else { row.2 } / 1000.0;
            (row.0, (db(magnitude(exact(row.0))) - db(table)).abs())
        })
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

#[test]
fn weightings_match_iso_2631_1_table_3_within_half_a_db() {
    for (w, col) in [(W_K, 0), (W_D, 1)] {
        let (f, d) = worst_db(col, 81.0, |f| w.magnitude(f));
        eprintln!("{} analog: worst {d:.3} dB at {f} Hz", w.name);
        assert!(d <= 0.5, "{} analog: {d:.3} dB at {f} Hz", w.name);
        // The digital filter at 1 kHz (time step 1 ms) over the whole range.
        let (f, d) = worst_db(col, 81.0, |f| w.digital_magnitude(f, 1000.0));
        eprintln!("{} digital, 1 kHz: worst {d:.3} dB at {f} Hz", w.name);
        assert!(d <= 0.5, "{} digital at 1 kHz: {d:.3} dB at {f} Hz", w.name);
    }
}

fn sine(amplitude: f64, f: f64, fs: f64, seconds: f64) -> Vec<f64> {
    let n = (seconds * fs).round() as usize;
    (0..n)
        .map(|i| amplitude * (2.0 * std::f64::consts::PI * f * i as f64 / fs).sin())
        .collect()
}

#[test]
fn rms_vdv_and_mtvv_of_a_sine_are_the_closed_forms() {
    let (a, f, fs, t) = (0.7, 5.0, 1000.0, 20.0);
    let x = sine(a, f, fs, t);
    // Whole periods: r.m.s. A/√2, VDV (∫ A⁴ sin⁴)^¼ = A (3T/8)^¼, and every
    // 1 s window holds whole periods, so MTVV = r.m.s.
    assert!((rms(&x) / (a / 2f64.sqrt()) - 1.0).abs() < 1e-12);
    assert!((vdv(&x, 1.0 / fs) / (a * (3.0 * t / 8.0).powf(0.25)) - 1.0).abs() < 1e-12);
    assert!((mtvv(&x, 1.0 / fs, 1.0) / rms(&x) - 1.0).abs() < 1e-9);
    // Weighted: the sine scaled by |W(f)| once the filter's start-up has
    // decayed (its slowest pole, the 0.4 Hz high-pass, by e^-2.5/s).
    for (w, f) in [(W_K, 5.0), (W_K, 1.0), (W_D, 1.0), (W_D, 8.0)] {
        let x = sine(a, f, fs, 60.0);
        let y = w.filter(&x, fs);
        let tail = &y[(20.0 * fs) as usize..];
        let expected = a / 2f64.sqrt() * w.digital_magnitude(f, fs);
        let got = rms(tail);
        assert!(
            (got / expected - 1.0).abs() < 2e-3,
            "{} at {f} Hz: {got} vs {expected}",
            w.name
        );
        // And the digital filter is the standard's weighting at that frequency.
        assert!((w.digital_magnitude(f, fs) / w.magnitude(f) - 1.0).abs() < 5e-3);
    }
}

#[test]
fn vector_sum_vdv_total_and_comfort_band_follow_the_standard() {
    let fs = 1000.0;
    let ax = [
        ("x", sine(0.3, 1.0, fs, 60.0)),
        ("y", sine(0.4, 1.25, fs, 60.0)),
        ("z", sine(0.5, 5.0, fs, 60.0)),
    ];
    let c = ride_comfort(&ax, 1.0 / fs).expect("samples");
    let aw: Vec<f64> = c.axes.iter().map(|a| a.rms_mps2).collect();
    let expected = (aw.iter().map(|v| v * v).sum::<f64>()).sqrt();
    assert!((c.vector_sum_mps2 / expected - 1.0).abs() < 1e-12);
    let health = (1.4f64.powi(2) * (aw[0] * aw[0] + aw[1] * aw[1]) + aw[2] * aw[2]).sqrt();
    assert!((c.health_vector_sum_mps2 / health - 1.0).abs() < 1e-12);
    let v4: f64 = c.axes.iter().map(|a| a.vdv_mps175.powi(4)).sum();
    assert!((c.vdv_total_mps175 / v4.powf(0.25) - 1.0).abs() < 1e-12);
    assert_eq!(c.axes[2].weighting, "W_k");
    assert_eq!(c.axes[0].weighting, "W_d");
    // Each axis' weighted r.m.s. is its sine's, within the start-up transient.
    for (a, (amp, f, w)) in c
        .axes
        .iter()
        .zip([(0.3, 1.0, W_D), (0.4, 1.25, W_D), (0.5, 5.0, W_K)])
    {
        let e = amp / 2f64.sqrt() * w.magnitude(f);
        assert!(
            (a.rms_mps2 / e - 1.0).abs() < 0.02,
            "{}: {} vs {e}",
            a.axis,
            a.rms_mps2
        );
    }
    assert_eq!(c.comfort, comfort_bands(c.vector_sum_mps2).join(" / "));
    // Annex C bands, with their overlaps.
    assert_eq!(comfort_bands(0.2), ["not uncomfortable"]);
    assert_eq!(
        comfort_bands(0.55),
        ["a little uncomfortable", "fairly uncomfortable"]
    );
    assert_eq!(
        comfort_bands(0.9),
        ["fairly uncomfortable", "uncomfortable"]
    );
    assert_eq!(comfort_bands(3.0), ["extremely uncomfortable"]);
    // A constant acceleration (a steady turn) is not vibration: W(0) = 0.
    let steady = [("y", vec![1.5; 5000])];
    let c = ride_comfort(&steady, 1.0 / fs).expect("samples");
    assert!(c.axes[0].rms_mps2 < 1e-9, "{}", c.axes[0].rms_mps2);
}
