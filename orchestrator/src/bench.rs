//! `vbi bench`: what the process split costs, measured in one run.
//!
//! * the raw iceoryx2 round trip between two processes (a `u64` ping-pong with
//!   the same wait policy as the transport) — the floor of any exchange — and
//!   round a ring of the run's three processes (orchestrator → vehicle-proc →
//!   bridge-proc → orchestrator: a relayed iteration's path), and from it the
//!   shm / in-process ratio iceoryx2 itself allows ([`BenchReport::ratio_floor`]);
//! * one interface exchange with a slave process (deck response out, contact
//!   loads back) and the same call in-process;
//! * hand-offs between processes per coupling iteration, with and without the
//!   vehicle → bridge relay (see [`crate::transport::ShmOptions::relay`]);
//! * the per-step cost split: vehicle and bridge compute (timed around the
//!   in-process slave calls), coupling (the rest of the in-process step) and
//!   transport (shm minus in-process);
//! * shm (relay on and off) / in-process wall time of the coupled crossing, on
//!   the idle machine and with one CPU-bound neighbour (a busy thread of this
//!   process) per core;
//! * a batch of `K` copies of the crossing through one process pair, as
//!   `vbi sweep` runs them over shm ([`crate::transport::batch`]), against
//!   the same `K` crossings in-process one after another: wall time per
//!   crossing, messages per coupling iteration, and whether every crossing
//!   of the batch gave the in-process history.

use std::cell::Cell;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use interfaces::{
    BridgeDescription, CoSimSlave, ContactLoads, DeckResponse, SlaveError, SlaveState, StepOutcome,
    Ticks, VehicleDescription,
};
use serde::Serialize;

use crate::coupling::Coupler;
use crate::run::{self, RunError, RunPlan};
use crate::scenario::Scenario;
use crate::transport::{self, ShmOptions, Slaves, TransportKind};

/// Wall times of one load condition.
#[derive(Clone, Debug, Serialize)]
pub struct WallTimes {
    /// CPU-bound neighbours running (busy threads), one per core or none.
    pub neighbours: usize,
    /// Wall time of the coupled time loop over shm (median of repeats), s.
    pub shm_wall_time_s: f64,
    /// Same over shm without the vehicle → bridge relay (every iteration
    /// through the orchestrator: four hand-offs instead of three), s.
    pub shm_no_relay_wall_time_s: f64,
    /// Same in-process, s.
    pub inproc_wall_time_s: f64,
    /// shm / inproc.
    pub ratio: f64,
    /// shm without relay / inproc.
    pub ratio_no_relay: f64,
    /// Replies the orchestrator found while spinning / after blocking, and
    /// spins it ended because another program held the core (both shm runs,
    /// relay on and off, summed).
    pub replies_spun: u64,
    /// See `replies_spun`.
    pub replies_blocked: u64,
}

/// A batch of crossings through one process pair against the same
/// crossings in-process (idle machine).
#[derive(Clone, Debug, Serialize)]
pub struct BatchTimes {
    /// Crossings in the batch (copies of the scenario).
    pub runs: usize,
    /// Wall time of the batch over shm — processes started, models built,
    /// every crossing run — per crossing (median of repeats), s.
    pub shm_wall_time_per_run_s: f64,
    /// The same crossings in-process one after another (models built, run),
    /// per crossing (median of repeats), s.
    pub inproc_wall_time_per_run_s: f64,
    /// shm / inproc.
    pub ratio: f64,
    /// The batch over shm without the vehicle → bridge relay, per crossing
    /// (median of repeats), s.
    pub shm_no_relay_wall_time_per_run_s: f64,
    /// shm without relay / inproc.
    pub ratio_no_relay: f64,
    /// Batch messages on the path of a round (see
    /// [`crate::transport::shm::TransportCounters::batch_messages`]) per
    /// coupling iteration of one crossing: 3 / `runs` when every round
    /// carries all runs' iterations and relays (orchestrator → vehicle →
    /// bridge → orchestrator).
    pub messages_per_iteration: f64,
    /// Same without the relay: 4 / `runs` (the vehicle's and the bridge's
    /// round trips).
    pub messages_per_iteration_no_relay: f64,
    /// Every crossing of the batch, relay on and off, recorded the
    /// in-process history.
    pub same_history: bool,
}

/// Per-step cost split, µs per step (means over the crossing).
#[derive(Clone, Debug, Serialize)]
pub struct StepSplit {
    /// Vehicle slave calls (in-process).
    pub vehicle_us: f64,
    /// Bridge slave calls (in-process).
    pub bridge_us: f64,
    /// The rest of an in-process step: coupling (convergence, acceleration),
    /// recording.
    pub coupling_us: f64,
    /// What shm adds: (shm − in-process) wall time per step, idle.
    pub transport_us: f64,
}

/// Benchmark results.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Round trips timed.
    pub exchanges: usize,
    /// Raw iceoryx2 round trip between two processes (`u64` ping-pong), median, µs.
    pub iceoryx_round_trip_median_us: f64,
    /// Its 99th percentile, µs.
    pub iceoryx_round_trip_p99_us: f64,
    /// Raw iceoryx2 round trip of a ring of the run's three processes (a
    /// `u64` passed orchestrator → vehicle-proc → bridge-proc → orchestrator:
    /// a relayed coupling iteration's path, nothing computed), median, µs:
    /// the least of `repeats` rings, each of fresh processes.
    pub iceoryx_ring_median_us: f64,
    /// The 99th percentile of that ring, µs.
    pub iceoryx_ring_p99_us: f64,
    /// Median round trip of one interface exchange with a slave process, µs.
    pub exchange_median_us: f64,
    /// 99th percentile, µs.
    pub exchange_p99_us: f64,
    /// Same exchange in-process (a direct call), median, µs.
    pub exchange_inproc_median_us: f64,
    /// exchange median / iceoryx2 round-trip median.
    pub exchange_over_iceoryx: f64,
    /// Simulated time of the crossing, s.
    pub simulated_time_s: f64,
    /// Steps of the crossing.
    pub steps: u64,
    /// Mean coupling iterations per step.
    pub iterations_mean: f64,
    /// Hand-offs between processes on the path of a coupling iteration
    /// (shm, relay on): requests sent, relayed and replies waited for.
    pub handoffs_per_iteration: f64,
    /// Same without the relay.
    pub handoffs_per_iteration_no_relay: f64,
    /// Replies read off the path per iteration (the vehicle's reply to a
    /// relayed step: the orchestrator observes the loads).
    pub observed_replies_per_iteration: f64,
    /// Hand-offs between processes on the path of one idle shm crossing
    /// (relay on; initialization and the end included).
    pub handoffs: u64,
    /// The idle shm / in-process ratio that iceoryx2 itself allows on this
    /// machine: (in-process wall time + `handoffs` × a third of the ring's
    /// median) / in-process wall time. Each hand-off of the run is one
    /// message from one of its three processes to the next, which the ring
    /// times with nothing computed, so a transport adding nothing to
    /// iceoryx2 reaches this ratio; `idle.ratio` above it is what vbi adds,
    /// the floor above 1 what the machine costs.
    pub ratio_floor: f64,
    /// Per-step cost split.
    pub split: StepSplit,
    /// Idle machine.
    pub idle: WallTimes,
    /// One CPU-bound neighbour per core (absent with `--no-loaded`).
    pub loaded: Option<WallTimes>,
    /// A batch of crossings over one process pair (absent with `--batch 0`).
    pub batch: Option<BatchTimes>,
    /// Repeats per transport and condition.
    pub repeats: usize,
    /// Cores of this machine.
    pub cores: usize,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// The shm / in-process ratio a transport adding nothing to iceoryx2 would
/// reach ([`BenchReport::ratio_floor`]): `handoffs` messages of `handoff_us`
/// each added to the in-process wall time.
fn ratio_floor(inproc_wall_time_s: f64, handoffs: u64, handoff_us: f64) -> f64 {
    (inproc_wall_time_s + handoffs as f64 * handoff_us * 1e-6) / inproc_wall_time_s
}

/// The median of unsorted samples.
fn median(mut w: Vec<f64>) -> f64 {
    w.sort_by(f64::total_cmp);
    percentile(&w, 0.5)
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

/// A slave whose calls are timed (in-process split).
struct Timed<S: ?Sized> {
    inner: Box<S>,
    spent: Rc<Cell<Duration>>,
}

impl<S: ?Sized> Timed<S> {
    fn time<T>(&mut self, f: impl FnOnce(&mut S) -> T) -> T {
        let t = Instant::now();
        let r = f(&mut self.inner);
        self.spent.set(self.spent.get() + t.elapsed());
        r
    }
}

macro_rules! timed_slave {
    ($role:path, $input:ty, $output:ty, $info:ty) => {
        impl CoSimSlave for Timed<dyn $role> {
            type Input = $input;
            type Output = $output;
            type Info = $info;
            fn info(&self) -> &$info {
                self.inner.info()
            }
            fn state(&self) -> SlaveState {
                self.inner.state()
            }
            fn enter_initialization_mode(
                &mut self,
                start: Ticks,
            ) -> Result<StepOutcome, SlaveError> {
                self.time(|s| s.enter_initialization_mode(start))
            }
            fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
                self.time(|s| s.exit_initialization_mode())
            }
            fn set_inputs(&mut self, input: &$input) -> Result<(), SlaveError> {
                self.time(|s| s.set_inputs(input))
            }
            fn get_outputs(&mut self, output: &mut $output) -> Result<(), SlaveError> {
                self.time(|s| s.get_outputs(output))
            }
            fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
                self.time(|s| s.do_step(current, step))
            }
            fn save_state(&mut self) -> Result<(), SlaveError> {
                self.time(|s| s.save_state())
            }
            fn restore_state(&mut self) -> Result<(), SlaveError> {
                self.time(|s| s.restore_state())
            }
            fn terminate(&mut self) -> Result<(), SlaveError> {
                self.time(|s| s.terminate())
            }
        }
    };
}
timed_slave!(
    interfaces::VehicleSlave,
    DeckResponse,
    ContactLoads,
    VehicleDescription
);
timed_slave!(
    interfaces::BridgeSlave,
    ContactLoads,
    DeckResponse,
    BridgeDescription
);

/// An in-process crossing with timed slave calls: (wall, vehicle, bridge) s.
fn timed_inproc(s: &Scenario, plan: &RunPlan) -> Result<(f64, f64, f64), RunError> {
    let inner = transport::connect(
        TransportKind::Inproc,
        &plan.vehicle,
        &plan.bridge,
        &ShmOptions::default(),
    )?;
    let v_spent = Rc::new(Cell::new(Duration::ZERO));
    let b_spent = Rc::new(Cell::new(Duration::ZERO));
    let mut slaves = Slaves {
        vehicle: Box::new(Timed {
            inner: inner.vehicle,
            spent: v_spent.clone(),
        }),
        bridge: Box::new(Timed {
            inner: inner.bridge,
            spent: b_spent.clone(),
        }),
        run_id: None,
        relay: None,
    };
    let o = run::simulate(s, plan, &mut slaves, &mut []);
    if let Some(f) = o.failure {
        return Err(f.into());
    }
    Ok((
        o.wall_time_s,
        v_spent.get().as_secs_f64(),
        b_spent.get().as_secs_f64(),
    ))
}

/// CPU-bound neighbours: `n` busy threads until dropped.
struct Neighbours {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Neighbours {
    fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..1000 {
                            x = std::hint::black_box(x.wrapping_mul(6364136223846793005) + 1);
                        }
                    }
                })
            })
            .collect();
        // Let them get going.
        std::thread::sleep(Duration::from_millis(50));
        Self { stop, threads }
    }
}

impl Drop for Neighbours {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Messages of one shm crossing: hand-offs on the path, replies observed
/// off it, and the crossing's coupling iterations.
#[derive(Clone, Copy, Debug, Default)]
struct Messages {
    handoffs: u64,
    handoffs_no_relay: u64,
    observed: u64,
    iterations: f64,
}

fn wall_times(
    s: &Scenario,
    opts: &ShmOptions,
    repeats: usize,
    neighbours: usize,
) -> Result<(WallTimes, Messages), RunError> {
    let _load = (neighbours > 0).then(|| Neighbours::start(neighbours));
    let no_relay = ShmOptions {
        relay: false,
        ..opts.clone()
    };
    let mut walls: [Vec<f64>; 3] = Default::default();
    let mut m = Messages::default();
    let before = transport::shm::counters();
    for _ in 0..repeats.max(1) {
        // Alternate so that machine load affects all alike.
        for (i, (kind, o)) in [
            (TransportKind::Shm, opts),
            (TransportKind::Shm, &no_relay),
            (TransportKind::Inproc, opts),
        ]
        .into_iter()
        .enumerate()
        {
            let c0 = transport::shm::counters();
            let out = run::run(s, kind, o)?;
            if let Some(f) = out.failure {
                return Err(f.into());
            }
            let c1 = transport::shm::counters();
            match i {
                0 => {
                    m.handoffs = c1.handoffs - c0.handoffs;
                    m.observed = c1.observed_replies - c0.observed_replies;
                    m.iterations = out.coupling.iterations_total as f64;
                }
                1 => m.handoffs_no_relay = c1.handoffs - c0.handoffs,
                _ => {}
            }
            walls[i].push(out.wall_time_s);
        }
    }
    let after = transport::shm::counters();
    let [shm, shm_no_relay, inproc] = walls.map(median);
    Ok((
        WallTimes {
            neighbours,
            shm_wall_time_s: shm,
            shm_no_relay_wall_time_s: shm_no_relay,
            inproc_wall_time_s: inproc,
            ratio: shm / inproc,
            ratio_no_relay: shm_no_relay / inproc,
            replies_spun: after.replies_spun - before.replies_spun,
            replies_blocked: after.replies_blocked - before.replies_blocked,
        },
        m,
    ))
}

/// `runs` copies of the crossing as one batch over shm, and in-process one
/// after another, `repeats` times alternating.
fn batch_times(
    s: &Scenario,
    opts: &ShmOptions,
    runs: usize,
    repeats: usize,
) -> Result<BatchTimes, RunError> {
    let runs = runs.clamp(1, interfaces::shm::MAX_BATCH);
    let no_relay = ShmOptions {
        relay: false,
        ..opts.clone()
    };
    let mut shm_walls = [Vec::new(), Vec::new()];
    let mut inproc_walls = Vec::new();
    let mut messages = [0, 0];
    let mut iterations = [0, 0];
    let mut same_history = true;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let reference = {
            let mut last = None;
            for _ in 0..runs {
                let out = run::run(s, TransportKind::Inproc, opts)?;
                if let Some(f) = out.failure {
                    return Err(f.into());
                }
                last = Some(out.history.records);
            }
            last.unwrap_or_default()
        };
        inproc_walls.push(t0.elapsed().as_secs_f64() / runs as f64);

        for (k, opts) in [opts, &no_relay].into_iter().enumerate() {
            let c0 = transport::shm::counters();
            let t0 = Instant::now();
            // Each run plans itself, as each in-process run above and each run
            // of a sweep's batch does.
            let plans: Vec<RunPlan> = (0..runs).map(|_| RunPlan::new(s)).collect();
            let configs: Vec<_> = plans.iter().map(|p| (&p.vehicle, &p.bridge)).collect();
            let (pair, connected) = transport::connect_batch(&configs, opts)?;
            let mut tasks: Vec<Box<dyn FnOnce() -> run::RunOutcome>> = Vec::new();
            for (slaves, plan) in connected.into_iter().zip(&plans) {
                let mut slaves = slaves?;
                let (sc, plan) = (s.clone(), plan.clone());
                tasks.push(Box::new(move || {
                    run::simulate(&sc, &plan, &mut slaves, &mut [])
                }));
            }
            let outcomes = transport::batch::run(tasks, || pair.flush());
            pair.finish(false);
            shm_walls[k].push(t0.elapsed().as_secs_f64() / runs as f64);
            messages[k] += transport::shm::counters().batch_messages - c0.batch_messages;
            for out in outcomes {
                if let Some(f) = out.failure {
                    return Err(f.into());
                }
                iterations[k] += out.coupling.iterations_total;
                same_history &= out.history.records == reference;
            }
        }
    }
    let [shm, shm_no_relay] = shm_walls.map(median);
    let inproc = median(inproc_walls);
    let per_iteration = |k: usize| messages[k] as f64 / iterations[k].max(1) as f64;
    Ok(BatchTimes {
        runs,
        shm_wall_time_per_run_s: shm,
        inproc_wall_time_per_run_s: inproc,
        ratio: shm / inproc,
        shm_no_relay_wall_time_per_run_s: shm_no_relay,
        ratio_no_relay: shm_no_relay / inproc,
        messages_per_iteration: per_iteration(0),
        messages_per_iteration_no_relay: per_iteration(1),
        same_history,
    })
}

/// Runs the benchmark on scenario `s` (its `free_vibration` already set for the
/// wanted simulated time). `loaded`: also with one CPU-bound neighbour per core;
/// `batch` > 0: also a batch of that many crossings over one process pair.
pub fn bench(
    s: &Scenario,
    opts: &ShmOptions,
    exchanges: usize,
    repeats: usize,
    loaded: bool,
    batch: usize,
) -> Result<BenchReport, RunError> {
    let plan = RunPlan::new(s);
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let iox = crate::transport::shm::iceoryx_round_trips(exchanges, opts)
        .map_err(|e| RunError::Transport(e.into()))?;
    // The ring's floor: its best of `repeats` (fresh processes each time; on
    // a virtual machine the median moves 2–3× with where they land).
    let mut ring: Vec<f64> = Vec::new();
    for _ in 0..repeats.max(1) {
        let r = crate::transport::shm::iceoryx_ring_round_trips(exchanges, opts)
            .map_err(|e| RunError::Transport(e.into()))?;
        if ring.is_empty() || percentile(&r, 0.5) < percentile(&ring, 0.5) {
            ring = r;
        }
    }
    let shm_times = time_exchanges(TransportKind::Shm, &plan, opts, exchanges)?;
    let inproc_times = time_exchanges(TransportKind::Inproc, &plan, opts, exchanges)?;
    let (idle, m) = wall_times(s, opts, repeats, 0)?;
    let iterations = m.iterations;
    let loaded = if loaded {
        Some(wall_times(s, opts, repeats, cores)?.0)
    } else {
        None
    };
    // The split, from the fastest of `repeats` timed in-process crossings.
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for _ in 0..repeats.max(1) {
        let t = timed_inproc(s, &plan)?;
        if t.0 < best.0 {
            best = t;
        }
    }
    let steps = plan.steps;
    let per_step = |t: f64| t / steps.max(1) as f64 * 1e6;
    let exchange_median_us = percentile(&shm_times, 0.5);
    let iceoryx_round_trip_median_us = percentile(&iox, 0.5);
    let ring_median_us = percentile(&ring, 0.5);
    Ok(BenchReport {
        exchanges: shm_times.len(),
        iceoryx_round_trip_median_us,
        iceoryx_round_trip_p99_us: percentile(&iox, 0.99),
        iceoryx_ring_median_us: ring_median_us,
        iceoryx_ring_p99_us: percentile(&ring, 0.99),
        exchange_median_us,
        exchange_p99_us: percentile(&shm_times, 0.99),
        exchange_inproc_median_us: percentile(&inproc_times, 0.5),
        exchange_over_iceoryx: exchange_median_us / iceoryx_round_trip_median_us,
        simulated_time_s: s.duration_s(),
        steps,
        iterations_mean: iterations / steps.max(1) as f64,
        handoffs_per_iteration: m.handoffs as f64 / iterations.max(1.0),
        handoffs_per_iteration_no_relay: m.handoffs_no_relay as f64 / iterations.max(1.0),
        observed_replies_per_iteration: m.observed as f64 / iterations.max(1.0),
        handoffs: m.handoffs,
        ratio_floor: ratio_floor(idle.inproc_wall_time_s, m.handoffs, ring_median_us / 3.0),
        split: StepSplit {
            vehicle_us: per_step(best.1),
            bridge_us: per_step(best.2),
            coupling_us: per_step(best.0 - best.1 - best.2),
            transport_us: per_step(idle.shm_wall_time_s - idle.inproc_wall_time_s),
        },
        idle,
        loaded,
        batch: match batch {
            0 => None,
            k => Some(batch_times(s, opts, k, repeats)?),
        },
        repeats: repeats.max(1),
        cores,
    })
}
