//! A progress line on stderr for runs longer than a second (`swarm sim`,
//! `swarm eval`). Quiet for the first second, then at most five updates a
//! second on a terminal (rewriting one line) or one every two seconds when
//! stderr is a file or a pipe (one line each, so logs stay readable).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// The progress line of one run.
pub struct Progress {
    label: &'static str,
    started: Instant,
    last: Option<Instant>,
    tty: bool,
}

impl Progress {
    /// Starts the clock of a run called `label`.
    pub fn new(label: &'static str) -> Self {
        Self { label, started: Instant::now(), last: None, tty: std::io::stderr().is_terminal() }
    }

    /// Reports `fraction` (0 to 1) of the run done.
    pub fn report(&mut self, fraction: f64) {
        let now = Instant::now();
        if now - self.started < Duration::from_secs(1)
            || self
                .last
                .is_some_and(|l| now - l < Duration::from_millis(if self.tty { 200 } else { 2000 }))
        {
            return;
        }
        self.last = Some(now);
        let line = format!(
            "{}: {:5.1}% ({:.1} s)",
            self.label,
            fraction * 100.0,
            (now - self.started).as_secs_f64()
        );
        if self.tty {
            eprint!("\r{line}");
        } else {
            eprintln!("{line}");
        }
    }

    /// Says what the run does now that is not counted in fractions.
    pub fn note(&mut self, what: &str) {
        if self.started.elapsed() >= Duration::from_secs(1) {
            self.last = Some(Instant::now());
            if self.tty {
                eprint!("\r{}: {what}...          ", self.label);
            } else {
                eprintln!("{}: {what}...", self.label);
            }
        }
    }

    /// Ends the line on a terminal, so what follows starts on its own line.
    pub fn done(&self) {
        if self.tty && self.last.is_some() {
            eprintln!();
        }
    }
}
