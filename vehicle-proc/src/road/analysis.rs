//! Road-profile tools: generation to CSV, Welch PSD, ISO 8608 classification,
//! coherence between tracks, and an SVG plot of the PSD against the class lines.

use std::f64::consts::PI;
use std::fmt::Write as _;

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;
use serde::Serialize;

use super::params::{iso_class_gd, ISO_CLASSES};
use super::{HarmonicProfile, MeasuredProfile};

/// A one-sided spectral estimate on frequencies `n` (cycle/m).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Spectrum {
    /// Spatial frequencies, cycle/m.
    pub n: Vec<f64>,
    /// Auto-spectral density of track 1, m³ (m²/(cycle/m)).
    pub g11: Vec<f64>,
    /// Auto-spectral density of track 2 (empty for one track), m³.
    pub g22: Vec<f64>,
    /// Real part of the cross-spectral density, m³ (empty for one track).
    pub g12_re: Vec<f64>,
    /// Imaginary part of the cross-spectral density, m³ (empty for one track).
    pub g12_im: Vec<f64>,
}

impl Spectrum {
    /// Amplitude coherence |G₁₂| / √(G₁₁ G₂₂) per bin (empty for one track).
    #[must_use]
    pub fn coherence(&self) -> Vec<f64> {
        (0..self.g12_re.len())
            .map(|k| self.g12_re[k].hypot(self.g12_im[k]) / (self.g11[k] * self.g22[k]).sqrt())
            .collect()
    }
}

/// Welch estimate (Hann window, 50 % overlap, segments of `segment` samples)
/// of the one-sided PSD of uniformly sampled `a` (and `b`, if given) at spacing `dx`.
#[must_use]
pub fn welch(a: &[f64], b: Option<&[f64]>, dx: f64, segment: usize) -> Spectrum {
    let len = a.len();
    let seg = segment.min(len).max(8);
    let step = (seg / 2).max(1);
    let window: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / seg as f64).cos())
        .collect();
    let u: f64 = window.iter().map(|w| w * w).sum::<f64>();
    let mut planner = FftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(seg);
    let bins = seg / 2 + 1;
    let mut s11 = vec![0.0; bins];
    let mut s22 = vec![0.0; bins];
    let mut s12 = vec![Complex::new(0.0, 0.0); bins];
    let mut count = 0usize;
    let mut start = 0;
    let mut buf_a = vec![Complex::new(0.0, 0.0); seg];
    let mut buf_b = vec![Complex::new(0.0, 0.0); seg];
    while start + seg <= len {
        let mean_a = a[start..start + seg].iter().sum::<f64>() / seg as f64;
        for i in 0..seg {
            buf_a[i] = Complex::new((a[start + i] - mean_a) * window[i], 0.0);
        }
        fft.process(&mut buf_a);
        if let Some(b) = b {
            let mean_b = b[start..start + seg].iter().sum::<f64>() / seg as f64;
            for i in 0..seg {
                buf_b[i] = Complex::new((b[start + i] - mean_b) * window[i], 0.0);
            }
            fft.process(&mut buf_b);
        }
        for k in 0..bins {
            s11[k] += buf_a[k].norm_sqr();
            if b.is_some() {
                s22[k] += buf_b[k].norm_sqr();
                s12[k] += buf_a[k].conj() * buf_b[k];
            }
        }
        count += 1;
        start += step;
    }
    // One-sided density: G = 2 |X|² Δx / (Σw²), halved at DC and Nyquist.
    let scale = |k: usize| {
        let edge = k == 0 || (seg % 2 == 0 && k == bins - 1);
        (if edge { 1.0 } else { 2.0 }) * dx / (u * count.max(1) as f64)
    };
    let n: Vec<f64> = (0..bins).map(|k| k as f64 / (seg as f64 * dx)).collect();
    Spectrum {
        g11: (0..bins).map(|k| s11[k] * scale(k)).collect(),
        g22: if b.is_some() {
            (0..bins).map(|k| s22[k] * scale(k)).collect()
        } else {
            Vec::new()
        },
        g12_re: if b.is_some() {
            (0..bins).map(|k| s12[k].re * scale(k)).collect()
        } else {
            Vec::new()
        },
        g12_im: if b.is_some() {
            (0..bins).map(|k| s12[k].im * scale(k)).collect()
        } else {
            Vec::new()
        },
        n,
    }
}

/// Result of `vbi road classify`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Classification {
    /// Estimated Gd(n₀), m³ (fit with the waviness fixed at `waviness`).
    pub gd_n0: f64,
    /// n₀ of the fit, cycle/m.
    pub n0: f64,
    /// Waviness the fit assumed.
    pub waviness: f64,
    /// Free least-squares fit of log Gd over log n: `(Gd(n₀), w)`.
    pub free_fit: (f64, f64),
    /// ISO 8608 class.
    pub class: String,
    /// RMS elevation of the (mean-removed) profile, m.
    pub rms_m: f64,
    /// Band of the fit, cycle/m.
    pub band: [f64; 2],
    /// Frequency bins used.
    pub bins: usize,
}

/// The ISO 8608 class of `gd` (m³ at n₀ = 0.1): the class whose centre value is
/// nearest geometrically (bounds at ×½ and ×2).
#[must_use]
pub fn iso_class_of(gd: f64) -> &'static str {
    let k = ((gd / iso_class_gd(0)).log(4.0)).round().clamp(0.0, 7.0) as usize;
    ISO_CLASSES[k]
}

/// Fits `Gd(n) = Gd(n₀)(n/n₀)^−w` to a PSD on `band`: with `w` fixed, the
/// weighted least-squares solution of the relative residuals
/// `(G(nᵢ) − Gd(n₀)(nᵢ/n₀)^−w) / (Gd(n₀)(nᵢ/n₀)^−w)`, which is the mean of the
/// ratios `G(nᵢ)/(nᵢ/n₀)^−w` (unbiased for a periodogram, unlike a log fit);
/// plus a free log–log fit of both parameters for information.
#[must_use]
pub fn classify(
    spec: &Spectrum,
    profile: &[f64],
    band: [f64; 2],
    n0: f64,
    waviness: f64,
) -> Classification {
    let idx: Vec<usize> = (0..spec.n.len())
        .filter(|&k| spec.n[k] >= band[0] && spec.n[k] <= band[1] && spec.g11[k] > 0.0)
        .collect();
    let gd = idx
        .iter()
        .map(|&k| spec.g11[k] / (spec.n[k] / n0).powf(-waviness))
        .sum::<f64>()
        / idx.len().max(1) as f64;
    // Free fit: log G = log Gd − w log(n/n₀).
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &k in &idx {
        let x = (spec.n[k] / n0).ln();
        let y = spec.g11[k].ln();
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let m = idx.len() as f64;
    let slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    let intercept = (sy - slope * sx) / m;
    // A log-periodogram fit is biased low by e^−γ per Welch-averaged bin; it is
    // reported as is (informational).
    let mean = profile.iter().sum::<f64>() / profile.len().max(1) as f64;
    let rms = (profile.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>()
        / profile.len().max(1) as f64)
        .sqrt();
    let gd_iso = gd * (n0 / 0.1).powf(waviness); // expressed at n₀ = 0.1 for the class
    Classification {
        gd_n0: gd,
        n0,
        waviness,
        free_fit: (intercept.exp(), -slope),
        class: iso_class_of(gd_iso).to_owned(),
        rms_m: rms,
        band,
        bins: idx.len(),
    }
}

/// Resamples a measured profile on a uniform grid (linear interpolation).
#[must_use]
pub fn resample(m: &MeasuredProfile, track: usize, dx: f64) -> Vec<f64> {
    use super::Road;
    let (x0, x1) = (m.x[0], m.x[m.x.len() - 1]);
    let n = ((x1 - x0) / dx).floor() as usize + 1;
    let y = if track == 0 { 1.0 } else { -1.0 };
    (0..n)
        .map(|k| m.elevation_and_slope(x0 + k as f64 * dx, y).0)
        .collect()
}

/// Writes a generated profile as CSV `x_m,left_m[,right_m]`.
#[must_use]
pub fn profile_csv(h: &HarmonicProfile, length: f64, dx: f64, tracks: usize) -> String {
    let n = (length / dx).round() as usize + 1;
    let s = h.sample(0.0, dx, n);
    let mut out = String::with_capacity(n * 48);
    out.push_str(if tracks == 2 {
        "x_m,left_m,right_m\n"
    } else {
        "x_m,left_m\n"
    });
    for k in 0..n {
        let x = k as f64 * dx;
        if tracks == 2 {
            let _ = writeln!(out, "{x},{},{}", s[0].0[k], s[1].0[k]);
        } else {
            let _ = writeln!(out, "{x},{}", s[0].0[k]);
        }
    }
    out
}

/// An SVG log–log plot of the PSD with the ISO 8608 class centre lines.
#[must_use]
pub fn psd_svg(spec: &Spectrum, c: &Classification) -> String {
    let (w, h, ml, mb, mt, mr) = (720.0, 480.0, 70.0, 50.0, 30.0, 20.0);
    let (lx0, lx1) = (c.band[0].log10(), c.band[1].log10());
    let (ly0, ly1) = (-10.0f64, -1.0f64);
    let px = |n: f64| ml + (n.log10() - lx0) / (lx1 - lx0) * (w - ml - mr);
    let py = |g: f64| mt + (ly1 - g.max(1e-30).log10()) / (ly1 - ly0) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - ml - mr,
        h - mt - mb
    );
    for e in (ly0 as i32)..=(ly1 as i32) {
        let y = py(10f64.powi(e));
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" x2="{}" y1="{y}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">1e{e}</text>"##,
            w - mr,
            ml - 5.0,
            y + 4.0
        );
    }
    for k in 0..8 {
        let g0 = iso_class_gd(k);
        let (a, b) = (c.band[0], c.band[1]);
        let ga = g0 * (a / 0.1).powf(-2.0);
        let gb = g0 * (b / 0.1).powf(-2.0);
        let _ = writeln!(
            s,
            r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#888" stroke-dasharray="4 3"/><text x="{}" y="{}" fill="#555">{}</text>"##,
            px(a),
            py(ga),
            px(b),
            py(gb),
            px(b) - 12.0,
            py(gb) - 3.0,
            ISO_CLASSES[k]
        );
    }
    let mut path = String::new();
    for k in 0..spec.n.len() {
        if spec.n[k] >= c.band[0] && spec.n[k] <= c.band[1] && spec.g11[k] > 0.0 {
            let _ = write!(
                path,
                "{}{:.2},{:.2} ",
                if path.is_empty() { "M" } else { "L" },
                px(spec.n[k]),
                py(spec.g11[k])
            );
        }
    }
    let _ = writeln!(
        s,
        r##"<path d="{path}" fill="none" stroke="#1f77b4" stroke-width="1.2"/>"##
    );
    let fa = c.gd_n0 * (c.band[0] / c.n0).powf(-c.waviness);
    let fb = c.gd_n0 * (c.band[1] / c.n0).powf(-c.waviness);
    let _ = writeln!(
        s,
        r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#d62728" stroke-width="2"/>"##,
        px(c.band[0]),
        py(fa),
        px(c.band[1]),
        py(fb)
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">spatial frequency n (cycle/m), log scale</text>"#,
        ml + (w - ml - mr) / 2.0,
        h - 12.0
    );
    let _ = writeln!(
        s,
        r#"<text x="15" y="{}" transform="rotate(-90 15 {})" text-anchor="middle">Gd(n) (m³)</text>"#,
        h / 2.0,
        h / 2.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="20">Welch PSD (blue), fit Gd(n₀) = {:.3e} m³ → class {} (red), ISO 8608 class centres (dashed)</text>"#,
        ml, c.gd_n0, c.class
    );
    s.push_str("</svg>\n");
    s
}

/// A generated random profile, written as CSV.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GeneratedProfile {
    /// CSV `x_m,left_m[,right_m]`.
    #[serde(skip)]
    pub csv: String,
    /// Gd(n₀) of the spectrum, m³.
    pub gd_n0: f64,
    /// Reference spatial frequency n₀, cycle/m.
    pub n0: f64,
    /// RMS of the spectrum over its band, m.
    pub rms_m: f64,
    /// Points written.
    pub points: u64,
}

/// Generates the random profile of a `[road]` table (`profile = "iso8608"`)
/// over `[0, length]` at spacing `dx`, one or two tracks.
pub fn generate_profile(
    table: &serde_json::Value,
    length: f64,
    dx: f64,
    tracks: usize,
) -> Result<GeneratedProfile, super::RoadError> {
    let p: super::RoadParams = interfaces::validation::parse_table("road", Some(table))
        .map_err(|e| super::RoadError::Invalid(e.to_string()))?;
    let errors = p.validate();
    if !errors.is_empty() {
        return Err(super::RoadError::Invalid(
            errors
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; "),
        ));
    }
    let h = HarmonicProfile::new(&p)?;
    let (gd_n0, n0) = p.psd_reference().ok_or_else(|| {
        super::RoadError::Invalid("a random profile needs a class or gd_n0".into())
    })?;
    Ok(GeneratedProfile {
        csv: profile_csv(&h, length, dx, tracks),
        gd_n0,
        n0,
        rms_m: h.variance().sqrt(),
        points: (length / dx).round() as u64 + 1,
    })
}

/// Classifies track `track` (0 left, 1 right) of a measured profile CSV:
/// resampled at its median spacing, Welch PSD with segments of
/// `segment_length` m, fitted on `band`; with the PSD plot if `plot`.
pub fn classify_file(
    path: &std::path::Path,
    track: usize,
    segment_length: f64,
    band: [f64; 2],
    plot: bool,
) -> Result<(Classification, Option<String>), super::RoadError> {
    let m = MeasuredProfile::read(path)?;
    let mut gaps: Vec<f64> = m.x.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let dx = gaps[gaps.len() / 2];
    let y = resample(&m, track, dx);
    let seg = ((segment_length / dx).round() as usize).clamp(16, y.len());
    let spec = welch(&y, None, dx, seg);
    let c = classify(&spec, &y, band, 0.1, 2.0);
    let svg = plot.then(|| psd_svg(&spec, &c));
    Ok((c, svg))
}

/// The PSD plot of the road a vehicle configuration drives on (a random
/// profile sampled over the wheels' path at 5 cm, fitted on its band), or
/// `None` for roads that are not random.
#[must_use]
pub fn road_psd_svg(config: &interfaces::VehicleConfig) -> Option<String> {
    let setup = crate::setup::VehicleSetup::parse(config).ok()?;
    let road = &setup.road;
    if road.profile != super::ProfileKind::Iso8608 {
        return None;
    }
    let h = HarmonicProfile::new(road).ok()?;
    let dx = 0.05;
    let len = ((config.path_m[1] - config.path_m[0]).max(50.0) / dx) as usize;
    let y = h.sample(config.path_m[0], dx, len)[0].0.clone();
    let spec = welch(&y, None, dx, ((50.0 / dx) as usize).min(len));
    let (_, n0) = road.psd_reference()?;
    let c = classify(&spec, &y, road.band, n0, road.waviness);
    Some(psd_svg(&spec, &c))
}
