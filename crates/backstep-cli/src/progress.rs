//! Progress bars for the long commands: drawn on stderr only when it is a terminal, and only
//! once the work has run for a moment, so quick runs and pipes stay quiet.

use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Seconds of work before a bar appears.
const SHOW_AFTER: Duration = Duration::from_secs(1);

/// A bar of `len` steps with an indicatif `template`, hidden until [`Bar::tick`] has been
/// called for [`SHOW_AFTER`].
pub struct Bar {
    pb: ProgressBar,
    start: Instant,
}

impl Bar {
    /// A hidden bar; it draws on stderr once shown.
    pub fn new(len: u64, template: &str) -> Self {
        let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template(template) {
            pb.set_style(style);
        }
        Self {
            pb,
            start: Instant::now(),
        }
    }

    /// A bar shown from the start (for work that is long by design: datasets, training).
    pub fn shown(len: u64, template: &str) -> Self {
        let bar = Self::new(len, template);
        bar.pb.set_draw_target(ProgressDrawTarget::stderr());
        bar
    }

    /// The indicatif bar, e.g. for library calls that take one.
    pub fn inner(&self) -> &ProgressBar {
        self.show_if_slow();
        &self.pb
    }

    /// Set the position (and the message), showing the bar if the work has become slow.
    pub fn tick(&self, pos: u64, msg: impl FnOnce() -> String) {
        self.show_if_slow();
        self.pb.set_position(pos);
        if !self.pb.is_hidden() {
            self.pb.set_message(msg());
        }
    }

    /// Advance by one.
    pub fn inc(&self, msg: impl FnOnce() -> String) {
        self.tick(self.pb.position() + 1, msg);
    }

    fn show_if_slow(&self) {
        if self.pb.is_hidden() && self.start.elapsed() >= SHOW_AFTER {
            self.pb.set_draw_target(ProgressDrawTarget::stderr());
        }
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.pb.finish_and_clear();
    }
}

/// A spinner with the elapsed time for one long call that reports no progress of its own
/// (a kernel solve at large N), on stderr when it is a terminal; cleared when dropped.
pub struct Working(ProgressBar);

impl Working {
    /// Spin with `msg` while the value lives, if `long` (else stay silent).
    pub fn new(long: bool, msg: String) -> Self {
        let target = if long {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let pb = ProgressBar::with_draw_target(None, target);
        if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} [{elapsed}]") {
            pb.set_style(style);
        }
        pb.set_message(msg);
        if long {
            pb.enable_steady_tick(Duration::from_millis(200));
        }
        Self(pb)
    }
}

impl Drop for Working {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
