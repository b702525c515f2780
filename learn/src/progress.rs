//! A one-line progress bar on stderr (iteration, loss, elapsed, ETA) and the Ctrl-C flag that
//! stops training after the current step.

use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use diffeo_ds::Progress;

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler (once): the first Ctrl-C sets the flag that
/// [`interrupted`] reads, so training stops after its current step and saves the best model.
pub fn install_ctrlc() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A second handler cannot be installed; failing to install one only loses Ctrl-C
        // handling (the default action, terminate, still applies).
        let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
    });
}

/// True once Ctrl-C was pressed.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// A `\r`-redrawn bar, drawn only when stderr is a terminal.
pub struct Bar {
    label: String,
    enabled: bool,
    last_draw: Option<Instant>,
}

impl Bar {
    /// A bar labelled `label`; silent when stderr is not a terminal.
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            enabled: std::io::stderr().is_terminal(),
            last_draw: None,
        }
    }

    /// The observer for `diffeo_ds::train`: redraws at most 10 times a second and breaks on
    /// Ctrl-C.
    pub fn observe(&mut self, p: &Progress) -> ControlFlow<()> {
        self.draw(None, p)
    }

    /// The observer for `pipeline::train_ds`: as [`Bar::observe`], the bar showing which of
    /// `attempts` attempts (`attempt` 0 = the first) the step is from when there are several.
    pub fn observe_attempt(
        &mut self,
        attempt: usize,
        attempts: usize,
        p: &Progress,
    ) -> ControlFlow<()> {
        self.draw((attempts > 1).then_some((attempt, attempts)), p)
    }

    fn draw(&mut self, attempt: Option<(usize, usize)>, p: &Progress) -> ControlFlow<()> {
        let due = self
            .last_draw
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(100));
        if self.enabled && (due || p.iteration == p.iterations) {
            self.last_draw = Some(Instant::now());
            let frac = p.iteration as f64 / p.iterations.max(1) as f64;
            let width = 24;
            let filled = (frac * width as f64).round() as usize;
            let elapsed = p.elapsed.as_secs_f64();
            let eta = if p.iteration > 0 {
                elapsed / p.iteration as f64 * (p.iterations - p.iteration) as f64
            } else {
                0.0
            };
            let mut err = std::io::stderr().lock();
            let _ = write!(
                err,
                "\r{}{} [{}{}] {}/{} loss {:.3e} best {:.3e} {} ETA {}   ",
                self.label,
                attempt.map_or(String::new(), |(a, n)| format!(" attempt {}/{n}", a + 1)),
                "#".repeat(filled.min(width)),
                "-".repeat(width - filled.min(width)),
                p.iteration,
                p.iterations,
                p.loss,
                p.best_loss,
                clock(elapsed),
                clock(eta)
            );
            let _ = err.flush();
        }
        if interrupted() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }

    /// Ends the line.
    pub fn finish(&self) {
        if self.enabled && self.last_draw.is_some() {
            eprintln!();
        }
    }
}

/// Seconds as `m:ss`.
pub fn clock(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    format!("{}:{:02}", s / 60, s % 60)
}
