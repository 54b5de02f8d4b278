//! A progress bar for long crossings: an [`Observer`] that advances an
//! `indicatif` bar on every accepted step. Shown only when stderr is a
//! terminal (silent in pipes, logs, CI and batch jobs) and the crossing is
//! long enough for a bar to help.

use crate::observer::{Observer, StepRecord};

/// Crossings with fewer steps finish before a bar would be read.
pub const MIN_STEPS: u64 = 20_000;

/// Advances a bar per accepted step (`None`: does nothing).
#[derive(Debug)]
pub struct RunProgress {
    bar: Option<indicatif::ProgressBar>,
}

impl RunProgress {
    /// A bar over `steps` steps if stderr is a terminal, `enabled` and the
    /// crossing has at least [`MIN_STEPS`] steps; otherwise silent.
    #[must_use]
    pub fn new(steps: u64, enabled: bool) -> Self {
        let show =
            enabled && steps >= MIN_STEPS && std::io::IsTerminal::is_terminal(&std::io::stderr());
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new(steps);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps  t = {msg} s  {elapsed_precise} elapsed, ETA {eta_precise}",
                )
                .expect("valid template"),
            );
            b
        });
        Self { bar }
    }

    /// Whether a bar is drawn.
    #[must_use]
    pub fn is_visible(&self) -> bool {
        self.bar.is_some()
    }
}

impl Observer for RunProgress {
    fn observe(&mut self, record: &StepRecord) {
        if let Some(b) = &self.bar {
            // The initial state is observed too: it is not a step.
            if record.t > 0.0 {
                b.inc(1);
                if b.position() % 256 == 0 {
                    b.set_message(format!("{:.3}", record.t));
                }
            }
        }
    }
}

impl Drop for RunProgress {
    fn drop(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// A spinner for a phase whose length is not known in advance (the bridge's
/// eigen-solve and factorisation while the slaves are set up, the quasi-static
/// reference): drawn only on a terminal and only once the phase has lasted
/// [`Spinner::DELAY`], so short phases print nothing; cleared when dropped.
#[derive(Debug)]
pub struct Spinner {
    bar: Option<indicatif::ProgressBar>,
}

impl Spinner {
    /// Phases shorter than this show nothing.
    pub const DELAY: std::time::Duration = std::time::Duration::from_millis(800);

    /// Starts `what` (e.g. "setting up the bridge: eigen-solve") if stderr is
    /// a terminal and `enabled`.
    #[must_use]
    pub fn start(what: &str, enabled: bool) -> Self {
        let show = enabled && std::io::IsTerminal::is_terminal(&std::io::stderr());
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::hidden();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                    .expect("valid template"),
            );
            b.set_message(what.to_owned());
            b
        });
        if let Some(b) = &bar {
            // Drawn by indicatif's ticker thread, which only starts drawing
            // once the target is set: set it after the delay, from a thread.
            let b = b.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Self::DELAY);
                if !b.is_finished() {
                    b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                    b.enable_steady_tick(std::time::Duration::from_millis(120));
                }
            });
        }
        Self { bar }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
