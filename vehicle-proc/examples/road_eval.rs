//! Benchmark: evaluating a random road profile at contact points — direct
//! harmonic summation vs the precomputed cubic-Hermite grid used in runs.
//! `cargo run --release -p vehicle-proc --example road_eval`

use std::time::Instant;

use vehicle_proc::road::{GriddedProfile, HarmonicProfile, Road};
use vehicle_proc::road::{ProfileKind, RoadParams};

fn main() {
    let p = RoadParams {
        profile: ProfileKind::Iso8608,
        class: Some("C".into()),
        seed: 1,
        ..RoadParams::default()
    };
    let h = HarmonicProfile::new(&p).expect("valid");
    let t0 = Instant::now();
    let g = GriddedProfile::new(h.clone(), -100.0, 300.0, p.grid_spacing);
    let build = t0.elapsed();
    let xs: Vec<f64> = (0..20_000).map(|i| -99.0 + i as f64 * 0.019_731).collect();
    let t0 = Instant::now();
    let mut acc = 0.0;
    for &x in &xs {
        acc += h.evaluate(x, 0).0;
    }
    let direct = t0.elapsed();
    let t0 = Instant::now();
    let mut acc2 = 0.0;
    for _ in 0..100 {
        for &x in &xs {
            acc2 += g.elevation_and_slope(x, 1.0).0;
        }
    }
    let grid = t0.elapsed() / 100;
    let rms = h.variance().sqrt();
    let max_err = xs
        .iter()
        .map(|&x| (h.evaluate(x, 0).0 - g.elevation_and_slope(x, 1.0).0).abs())
        .fold(0.0, f64::max);
    println!(
        "{} harmonics, grid {} m over 400 m (built in {:.1} ms)",
        h.n.len(),
        p.grid_spacing,
        build.as_secs_f64() * 1e3
    );
    println!(
        "direct summation: {:.3} µs per evaluation",
        direct.as_secs_f64() * 1e6 / xs.len() as f64
    );
    println!(
        "cubic-Hermite grid: {:.4} µs per evaluation",
        grid.as_secs_f64() * 1e6 / xs.len() as f64
    );
    println!(
        "speed-up {:.0}×, max |error| {:.2e} m = {:.2e} of the RMS ({:.2} mm)",
        direct.as_secs_f64() / grid.as_secs_f64(),
        max_err,
        max_err / rms,
        rms * 1e3
    );
    println!("(checksums {acc:.3e} {acc2:.3e})");
}
