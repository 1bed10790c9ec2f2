//! How a stage tells the person waiting what it is doing: counts of a long step, and status
//! lines. Stages never print; they report to a [`Progress`], which the command line draws
//! as bars ([`Terminal`]) and a program may ignore ([`Silent`]).

use std::io::IsTerminal as _;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

/// Where a stage reports.
pub trait Progress: Sync {
    /// `done` of `total` units of the step `what` ("samples", "episodes", …); a new `what`
    /// ends the previous step.
    fn update(&self, what: &str, done: u64, total: u64);
    /// A line of status ("training on 90,000 rows …").
    fn note(&self, line: &str);
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn update(&self, _: &str, _: u64, _: u64) {}
    fn note(&self, _: &str) {}
}

/// On standard error: a bar with rate and ETA on a terminal, a plain line every 10%
/// otherwise (a log file stays readable).
#[derive(Debug, Default)]
pub struct Terminal {
    current: Mutex<Option<Step>>,
}

#[derive(Debug)]
struct Step {
    what: String,
    bar: Option<ProgressBar>,
    printed: u64,
    t0: Instant,
}

impl Terminal {
    /// Ends the current step's bar.
    pub fn finish(&self) {
        if let Ok(mut g) = self.current.lock() {
            if let Some(Step { bar: Some(b), .. }) = g.take() {
                b.finish_and_clear();
            }
        }
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        self.finish();
    }
}

fn bar(what: &str) -> Option<ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(0);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} {msg} ({rate}, ETA {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.0}/s", s.per_sec());
            }),
        );
        b.set_message(what.to_string());
        b
    })
}

impl Progress for Terminal {
    fn update(&self, what: &str, done: u64, total: u64) {
        let Ok(mut g) = self.current.lock() else {
            return;
        };
        if g.as_ref().is_none_or(|s| s.what != what) {
            if let Some(Step { bar: Some(b), .. }) = g.take() {
                b.finish_and_clear();
            }
            *g = Some(Step {
                what: what.to_string(),
                bar: bar(what),
                printed: 0,
                t0: Instant::now(),
            });
        }
        let Some(step) = g.as_mut() else { return };
        match &step.bar {
            Some(b) => {
                b.set_length(total);
                b.set_position(done);
            }
            None => {
                let every = (total / 10).max(1);
                if done >= step.printed + every || done == total && step.printed != total {
                    let secs = step.t0.elapsed().as_secs_f64().max(1e-9);
                    eprintln!("{done}/{total} {what} ({:.0}/s)", done as f64 / secs);
                    step.printed = done;
                }
            }
        }
    }

    fn note(&self, line: &str) {
        match self.current.lock().ok().as_ref().and_then(|g| g.as_ref()) {
            Some(Step { bar: Some(b), .. }) => b.println(line),
            _ => eprintln!("{line}"),
        }
    }
}

/// The `done / total` callback of a step, for the libraries that take one.
pub fn counter<'p>(p: &'p dyn Progress, what: &'p str) -> impl Fn(u64, u64) + Sync + 'p {
    move |done, total| p.update(what, done, total)
}
