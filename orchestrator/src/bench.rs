//! `vbi bench`: transport latency and shm-vs-inproc wall time, measured in one run.

use std::time::Instant;

use interfaces::{ContactLoads, DeckResponse, Ticks};
use serde::Serialize;

use crate::coupling::Coupler;
use crate::run::{self, RunError, RunPlan};
use crate::scenario::Scenario;
use crate::transport::{self, ShmOptions, TransportKind};

/// Benchmark results.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Round trips timed.
    pub exchanges: usize,
    /// Median round trip of one interface exchange with a slave process, µs.
    pub exchange_median_us: f64,
    /// 99th percentile, µs.
    pub exchange_p99_us: f64,
    /// Same exchange in-process (a direct call), median, µs.
    pub exchange_inproc_median_us: f64,
    /// Simulated time of the crossing, s.
    pub simulated_time_s: f64,
    /// Steps of the crossing.
    pub steps: u64,
    /// Mean coupling iterations per step.
    pub iterations_mean: f64,
    /// Wall time of the coupled time loop over shm (median of repeats), s.
    pub shm_wall_time_s: f64,
    /// Same in-process, s.
    pub inproc_wall_time_s: f64,
    /// shm / inproc.
    pub ratio: f64,
    /// Repeats per transport.
    pub repeats: usize,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// One interface exchange = `set_inputs` + `get_outputs` on the vehicle slave:
/// a deck response goes out, contact loads come back.
fn time_exchanges(
    kind: TransportKind,
    plan: &RunPlan,
    opts: &ShmOptions,
    n: usize,
) -> Result<Vec<f64>, RunError> {
    let mut slaves = transport::connect(kind, &plan.vehicle, &plan.bridge, opts)?;
    let mut coupler = Coupler::new(&Default::default());
    coupler.initialize(slaves.vehicle.as_mut(), slaves.bridge.as_mut(), Ticks::ZERO)?;
    let mut deck: DeckResponse = *coupler.deck();
    let mut loads = ContactLoads::default();
    let mut times = Vec::with_capacity(n);
    for i in 0..n + n / 10 {
        deck.deflection_m[0] = 1e-9 * i as f64;
        let t0 = Instant::now();
        slaves.vehicle.set_inputs(&deck).map_err(RunError::Slave)?;
        slaves
            .vehicle
            .get_outputs(&mut loads)
            .map_err(RunError::Slave)?;
        let dt = t0.elapsed().as_secs_f64() * 1e6;
        if i >= n / 10 {
            times.push(dt); // after a warm-up tenth
        }
    }
    let _ = slaves.vehicle.terminate();
    let _ = slaves.bridge.terminate();
    times.sort_by(f64::total_cmp);
    Ok(times)
}

/// Runs the benchmark on scenario `s` (its `free_vibration` already set for the
/// wanted simulated time).
pub fn bench(
    s: &Scenario,
    opts: &ShmOptions,
    exchanges: usize,
    repeats: usize,
) -> Result<BenchReport, RunError> {
    let plan = RunPlan::new(s);
    let shm_times = time_exchanges(TransportKind::Shm, &plan, opts, exchanges)?;
    let inproc_times = time_exchanges(TransportKind::Inproc, &plan, opts, exchanges)?;
    let mut shm_wall = Vec::new();
    let mut inproc_wall = Vec::new();
    let mut iterations_mean = 0.0;
    let mut steps = 0;
    for _ in 0..repeats.max(1) {
        // Alternate so that machine load affects both alike.
        for (kind, out) in [
            (TransportKind::Shm, &mut shm_wall),
            (TransportKind::Inproc, &mut inproc_wall),
        ] {
            let o = run::run(s, kind, opts)?;
            if let Some(f) = o.failure {
                return Err(f.into());
            }
            iterations_mean = o.coupling.iterations_mean;
            steps = o.history.records.len() as u64 - 1;
            out.push(o.wall_time_s);
        }
    }
    shm_wall.sort_by(f64::total_cmp);
    inproc_wall.sort_by(f64::total_cmp);
    let shm_wall_time_s = percentile(&shm_wall, 0.5);
    let inproc_wall_time_s = percentile(&inproc_wall, 0.5);
    Ok(BenchReport {
        exchanges: shm_times.len(),
        exchange_median_us: percentile(&shm_times, 0.5),
        exchange_p99_us: percentile(&shm_times, 0.99),
        exchange_inproc_median_us: percentile(&inproc_times, 0.5),
        simulated_time_s: s.duration_s(),
        steps,
        iterations_mean,
        shm_wall_time_s,
        inproc_wall_time_s,
        ratio: shm_wall_time_s / inproc_wall_time_s,
        repeats: repeats.max(1),
    })
}
