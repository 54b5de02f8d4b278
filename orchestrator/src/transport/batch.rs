//! Batches: one worker drives several runs through one process pair.
//!
//! Over shm, each coupling iteration hands the core from the orchestrator to
//! a slave process and back; on a machine with fewer cores than processes
//! every hand-off is a context switch, and a sweep of short crossings spends
//! most of its time in them. A batch puts the models of `K` runs into the
//! same two slave processes (one instance per run, [`interfaces::shm`]
//! protocol v11) and runs each run's unchanged time loop as a stackful
//! coroutine on the worker's thread: a run that waits for a reply suspends
//! instead ([`suspend`]), so every run of the batch sends its request first,
//! and the processes are woken once for all of them (and wake the
//! orchestrator once, after the last reply). The hand-offs per coupling
//! iteration are divided by the runs in step; every run computes exactly
//! what it computes alone (its own models, its own coupler), so results are
//! bit-identical whatever the batch size.

use std::cell::Cell;

use corosensei::stack::DefaultStack;
use corosensei::{Coroutine, CoroutineResult, Yielder};

/// The stack of one run's coroutine: as large as a sweep worker thread's
/// (Rust's default for spawned threads is 2 MiB); mapped lazily.
const STACK_BYTES: usize = 4 << 20;

thread_local! {
    /// The yielder of the coroutine running on this thread (null outside one).
    static CURRENT: Cell<*const Yielder<(), ()>> = const { Cell::new(std::ptr::null()) };
    /// Stacks of this thread's finished runs, for its next batch: a new
    /// stack is a new mapping, and every page a run touches on it (its time
    /// loop's frames hold interface buffers of tens of kB) is faulted in and
    /// zeroed again — once per run of every batch of a sweep's worker.
    static SPARE_STACKS: std::cell::RefCell<Vec<DefaultStack>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// A stack for a run's coroutine: a spare one of this thread if there is one.
fn take_stack() -> DefaultStack {
    SPARE_STACKS
        .with(|s| s.borrow_mut().pop())
        .unwrap_or_else(|| DefaultStack::new(STACK_BYTES).expect("a coroutine stack"))
}

/// Keeps a finished run's stack for the next batch (as many as a batch has runs).
fn give_back(stack: DefaultStack) {
    SPARE_STACKS.with(|s| {
        let mut s = s.borrow_mut();
        if s.len() < interfaces::shm::MAX_BATCH {
            s.push(stack);
        }
    });
}

/// Suspends the calling run until the batch has given every other run its
/// turn (it returns at once outside a batch).
pub fn suspend() {
    let y = CURRENT.with(Cell::get);
    if y.is_null() {
        return;
    }
    // SAFETY: `y` was set by the coroutine running now (see `run`) from the
    // yielder its body received, which lives as long as that body; only the
    // running coroutine reads it, and it resets it after each resume.
    unsafe { (*y).suspend(()) };
    CURRENT.with(|c| c.set(y));
}

/// Runs `tasks` as coroutines on this thread, round by round: each resumes
/// in order until it suspends or returns, then `between_rounds` runs (the
/// batch wakes its processes there). Returns the results in task order.
/// A panic in a task propagates (the other tasks' stacks are unwound).
pub fn run<T: 'static>(
    tasks: Vec<Box<dyn FnOnce() -> T>>,
    mut between_rounds: impl FnMut(),
) -> Vec<T> {
    let n = tasks.len();
    let mut live: Vec<(usize, Coroutine<(), (), T, DefaultStack>)> = tasks
        .into_iter()
        .enumerate()
        .map(|(i, task)| {
            let co = Coroutine::with_stack(take_stack(), move |y: &Yielder<(), ()>, ()| {
                CURRENT.with(|c| c.set(std::ptr::from_ref(y)));
                task()
            });
            (i, co)
        })
        .collect();
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    let mut next = Vec::with_capacity(n);
    while !live.is_empty() {
        for (i, mut co) in live.drain(..) {
            let r = co.resume(());
            CURRENT.with(|c| c.set(std::ptr::null()));
            match r {
                CoroutineResult::Yield(()) => next.push((i, co)),
                CoroutineResult::Return(t) => {
                    out[i] = Some(t);
                    give_back(co.into_stack());
                }
            }
        }
        std::mem::swap(&mut live, &mut next);
        if !live.is_empty() {
            between_rounds();
        }
    }
    out.into_iter()
        .map(|t| t.expect("every task returned"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::rc::Rc;

    #[test]
    fn runs_interleave_round_by_round_and_return_in_order() {
        let log = Rc::new(std::cell::RefCell::new(Vec::new()));
        let rounds = Rc::new(Cell::new(0));
        let tasks: Vec<Box<dyn FnOnce() -> usize>> = (0..3usize)
            .map(|i| {
                let log = log.clone();
                Box::new(move || {
                    for step in 0..=i {
                        log.borrow_mut().push((i, step));
                        suspend();
                    }
                    10 * i
                }) as Box<dyn FnOnce() -> usize>
            })
            .collect();
        let r2 = rounds.clone();
        let out = run(tasks, move || r2.set(r2.get() + 1));
        assert_eq!(out, vec![0, 10, 20]);
        // Round by round: every live task's next step, in task order.
        assert_eq!(
            *log.borrow(),
            vec![(0, 0), (1, 0), (2, 0), (1, 1), (2, 1), (2, 2)]
        );
        assert_eq!(rounds.get(), 3);
        // Outside a batch, suspending returns at once.
        suspend();
    }

    /// The next batch on this thread runs on the stacks the last one's runs
    /// left (what a run wrote there is not what the next one reads).
    #[test]
    fn a_batch_reuses_the_stacks_of_the_one_before() {
        let deep = |seed: u64| {
            Box::new(move || {
                // A frame of 64 kB, written, suspended across, then read.
                let mut a = [0u64; 8192];
                for (k, x) in a.iter_mut().enumerate() {
                    *x = seed.wrapping_mul(k as u64 + 1);
                }
                suspend();
                std::hint::black_box(&mut a);
                a.iter().fold(0u64, |s, &x| s.wrapping_add(x))
            }) as Box<dyn FnOnce() -> u64>
        };
        let expect = |seed: u64| (1..=8192u64).fold(0u64, |s, k| s.wrapping_add(seed * k));
        let first = run((1..=4).map(deep).collect(), || {});
        assert_eq!(first, (1..=4).map(expect).collect::<Vec<_>>());
        let spare = SPARE_STACKS.with(|s| s.borrow().len());
        assert!(spare >= 4, "{spare} stacks kept");
        let second = run((5..=8).map(deep).collect(), || {});
        assert_eq!(second, (5..=8).map(expect).collect::<Vec<_>>());
        assert_eq!(SPARE_STACKS.with(|s| s.borrow().len()), spare);
    }
}
