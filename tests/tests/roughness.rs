//! Road roughness: generated profiles have the PSD, RMS and class they were
//! asked for; tracks have the target coherence; rougher decks give larger
//! impact factors.

use vbi_tests::{run_inproc, shipped};
use vehicle_proc::road::analysis::{classify, welch};
use vehicle_proc::road::harmonic::TrackSamples;
use vehicle_proc::road::HarmonicProfile;
use vehicle_proc::road::{iso_class_gd, ISO_CLASSES};
use vehicle_proc::road::{ProfileKind, RoadParams, Synthesis, TrackCorrelation};

/// Both tracks of `h` over `LENGTH` m at spacing ≤ `DX`, by `synthesis`:
/// `(dx, [(values, slopes); 2])`.
fn synthesise(h: &HarmonicProfile, synthesis: Synthesis) -> (f64, TrackSamples) {
    match synthesis {
        Synthesis::Harmonic => (DX, h.sample(0.0, DX, (LENGTH / DX) as usize)),
        Synthesis::Fft => {
            let (dx, mut s) = h.sample_fft(0.0, DX, LENGTH);
            let n = (LENGTH / dx) as usize;
            for t in &mut s {
                t.0.truncate(n);
                t.1.truncate(n);
            }
            (dx, s)
        }
    }
}

const SYNTHESES: [Synthesis; 2] = [Synthesis::Harmonic, Synthesis::Fft];

const LENGTH: f64 = 1000.0;
const DX: f64 = 0.1;
/// Defaults of `[road]`: coherence decay p and track distance D (m).
const P_COHERENCE: f64 = 1.0;
const TRACK_DISTANCE: f64 = 1.8;

fn params(class: &str, seed: u64) -> RoadParams {
    RoadParams {
        profile: ProfileKind::Iso8608,
        class: Some(class.into()),
        seed,
        harmonics: 1000,
        ..RoadParams::default()
    }
}

#[test]
fn generated_profiles_have_their_class_psd_and_rms() {
    for synthesis in SYNTHESES {
        profiles_have_their_class_psd_and_rms(synthesis);
    }
}

fn profiles_have_their_class_psd_and_rms(synthesis: Synthesis) {
    let [n1, n2] = RoadParams::default().band;
    for (k, class) in ISO_CLASSES.iter().enumerate() {
        let target = iso_class_gd(k);
        let target_rms = (target * 0.1f64.powi(2) * (1.0 / n1 - 1.0 / n2)).sqrt();
        let (mut gd_sum, mut rms_sum) = (0.0, 0.0);
        for seed in 0..20 {
            let h = HarmonicProfile::new(&params(class, seed)).unwrap();
            let (dx, s) = synthesise(&h, synthesis);
            let y = s[0].0.clone();
            let spec = welch(&y, None, dx, (100.0 / dx) as usize);
            let c = classify(&spec, &y, [n1, n2], 0.1, 2.0);
            assert_eq!(
                c.class, *class,
                "seed {seed}: Gd {:e} classified {} instead of {class}",
                c.gd_n0, c.class
            );
            gd_sum += c.gd_n0;
            rms_sum += c.rms_m;
        }
        let (gd, rms) = (gd_sum / 20.0, rms_sum / 20.0);
        let (eg, er) = (gd / target - 1.0, rms / target_rms - 1.0);
        println!("{synthesis:?} class {class}: mean Gd(n0) {gd:.4e} (target {target:.4e}, {:+.1} %), mean RMS {:.3} mm (target {:.3}, {:+.1} %)", eg * 100.0, rms * 1e3, target_rms * 1e3, er * 100.0);
        assert!(
            eg.abs() <= 0.10,
            "class {class}: Gd(n0) off by {:.1} %",
            eg * 100.0
        );
        assert!(
            er.abs() <= 0.10,
            "class {class}: RMS off by {:.1} %",
            er * 100.0
        );
    }
}

#[test]
fn track_coherence_follows_the_exponential_target() {
    for synthesis in SYNTHESES {
        coherence_follows_the_exponential_target(synthesis);
    }
}

fn coherence_follows_the_exponential_target(synthesis: Synthesis) {
    // γ(n) = exp(−p n D), p = 1, D = 1.8 m; estimated over 20 profiles of 1 km
    // in octave bands; tolerance 0.05 absolute on the amplitude coherence.
    let mut dx = DX;
    // Spectra (complex cross spectrum included) are averaged over the profiles
    // before the coherence is formed, as in any Welch coherence estimate.
    let mut sums: Vec<(f64, f64, f64, f64)> = Vec::new();
    for seed in 0..20 {
        let mut p = params("C", seed);
        p.tracks = TrackCorrelation::Coherent;
        let h = HarmonicProfile::new(&p).unwrap();
        let (d, s) = synthesise(&h, synthesis);
        dx = d;
        let spec = welch(&s[0].0, Some(&s[1].0), dx, (50.0 / dx) as usize);
        if sums.is_empty() {
            sums = vec![(0.0, 0.0, 0.0, 0.0); spec.n.len()];
        }
        for k in 0..spec.n.len() {
            sums[k].0 += spec.g11[k];
            sums[k].1 += spec.g22[k];
            sums[k].2 += spec.g12_re[k];
            sums[k].3 += spec.g12_im[k];
        }
    }
    let seg = (50.0 / dx) as usize;
    let nfreq: Vec<f64> = (0..sums.len())
        .map(|k| k as f64 / (seg as f64 * dx))
        .collect();
    let mut worst: f64 = 0.0;
    let mut band = 0.04;
    while band * 2.0 <= 2.83 {
        let idx: Vec<usize> = (0..nfreq.len())
            .filter(|&k| nfreq[k] >= band && nfreq[k] < 2.0 * band)
            .collect();
        let est = idx
            .iter()
            .map(|&k| sums[k].2.hypot(sums[k].3) / (sums[k].0 * sums[k].1).sqrt())
            .sum::<f64>()
            / idx.len() as f64;
        let target = idx
            .iter()
            .map(|&k| (-P_COHERENCE * nfreq[k] * TRACK_DISTANCE).exp())
            .sum::<f64>()
            / idx.len() as f64;
        println!(
            "{synthesis:?} coherence {band:.3}–{:.3} cycle/m: estimated {est:.3}, target {target:.3}",
            2.0 * band
        );
        worst = worst.max((est - target).abs());
        band *= 2.0;
    }
    assert!(
        worst <= 0.05,
        "{synthesis:?}: coherence deviates by {worst:.3}"
    );
}

#[test]
fn identical_and_independent_tracks() {
    let n = 2000;
    let mut p = params("B", 11);
    let s = HarmonicProfile::new(&p).unwrap().sample(0.0, DX, n);
    assert_eq!(s[0].0, s[1].0, "identical tracks must be equal");
    p.tracks = TrackCorrelation::Independent;
    let s = HarmonicProfile::new(&p).unwrap().sample(0.0, DX, n);
    let corr: f64 = s[0].0.iter().zip(&s[1].0).map(|(a, b)| a * b).sum::<f64>()
        / (s[0].0.iter().map(|a| a * a).sum::<f64>() * s[1].0.iter().map(|b| b * b).sum::<f64>())
            .sqrt();
    assert!(corr.abs() < 0.5, "independent tracks correlate by {corr}");
}

#[test]
fn impact_factor_grows_with_roughness_class() {
    let mut means = Vec::new();
    for class in ["A", "B", "C", "D"] {
        let mut sum = 0.0;
        for seed in 0..10 {
            let seed_set = format!("road.seed={seed}");
            let class_set = format!("road.class=\"{class}\"");
            let s = shipped(
                "quickstart.toml",
                &[
                    "road.profile=\"iso8608\"",
                    &class_set,
                    &seed_set,
                    "road.harmonics=500",
                    "run.approach_length=50",
                    "run.free_vibration=0",
                ],
            );
            let out = run_inproc(&s);
            let plan = orchestrator::run::RunPlan::new(&s);
            let stat =
                orchestrator::run::static_reference(&plan, &out.vehicle, &out.history.records)
                    .unwrap();
            sum += orchestrator::run::ImpactFactor::compute(&out.history.records, &stat, &plan)
                .impact_factor;
        }
        means.push(sum / 10.0);
        println!("class {class}: mean IM over 10 seeds = {:.4}", sum / 10.0);
    }
    for w in means.windows(2) {
        assert!(
            w[1] > w[0],
            "IM must increase with roughness class: {means:?}"
        );
    }
}
