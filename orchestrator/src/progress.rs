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
        let show = enabled
            && steps >= MIN_STEPS
            && std::io::IsTerminal::is_terminal(&std::io::stderr());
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
