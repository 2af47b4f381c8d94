//! The one child-process supervisor: `swarm up`, the benchmarks and the
//! process tests start every child through it.
//!
//! A [`Supervised`] child guarantees, whatever happens to its owner:
//! - it is reaped exactly once: its exit status is cached, so asking again
//!   never waits on a reused pid, and no zombie is left behind;
//! - dropping it while the child still runs kills it (SIGKILL) and reaps it;
//! - stopping asks first (SIGINT unless the caller chose another signal, so
//!   the child can remove its shared-memory resources) and kills after a
//!   grace period;
//! - every wait is bounded by a caller-given timeout;
//! - a piped stdout or stderr is drained by a reader thread from the start,
//!   so a chatty child never blocks on a full pipe, and its lines can be
//!   awaited with a deadline (readiness by a printed line);
//! - the child can die with its supervisor: the supervisor puts its pid in
//!   [`PARENT_PID_ENV`], and a child that calls [`die_with_parent`] at
//!   start-up gets SIGKILL when the supervisor dies (`PR_SET_PDEATHSIG`),
//!   or exits at once if it already did.
//!
//! `PR_SET_PDEATHSIG` fires when the *thread* that spawned the child ends:
//! spawn long-lived children from a thread that outlives them.

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::ExitStatusExt;
use std::process::{ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The environment variable through which a child learns its supervisor's
/// pid (set on every child by [`Supervised::spawn`]).
pub const PARENT_PID_ENV: &str = "SWARM_SUPERVISOR_PID";

/// How often waits look at the child again.
const POLL: Duration = Duration::from_millis(5);

/// Why supervising a child failed. Each variant names the child by its label.
#[derive(Debug, thiserror::Error)]
pub enum SuperviseError {
    /// The child could not be started.
    #[error("cannot start {label}: {source}")]
    Spawn {
        /// The child's label.
        label: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The child did not get ready, or did not end, in time.
    #[error("{label} did not {what} within {timeout:?} ({state})")]
    Timeout {
        /// The child's label.
        label: String,
        /// What it was waited for, e.g. `get ready`.
        what: String,
        /// How long it was given.
        timeout: Duration,
        /// Whether it still runs or how it ended, e.g. `pid 42 still running`.
        state: String,
    },
    /// The child ended before it got ready.
    #[error("{label} ended ({status}) before it did {what}")]
    Exited {
        /// The child's label.
        label: String,
        /// What it was waited for.
        what: String,
        /// How it ended, e.g. `exit 1`.
        status: String,
    },
    /// The child ended unsuccessfully.
    #[error("{label} failed ({status})")]
    Failed {
        /// The child's label.
        label: String,
        /// How it ended, e.g. `exit 1` or `signal 9`.
        status: String,
    },
    /// Waiting on or signalling the child failed.
    #[error("{label}: {source}")]
    Io {
        /// The child's label.
        label: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

/// One of a child's output streams (only a piped one has lines to read).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Its standard output.
    Stdout,
    /// Its standard error.
    Stderr,
}

/// What waiting for the next line of a piped stream gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NextLine {
    /// A line, without its line ending.
    Line(String),
    /// The stream ended (the child and everything holding it closed it), or
    /// it was not piped.
    Closed,
    /// No line within the timeout.
    TimedOut,
}

/// A running (or ended, not yet dropped) child process.
#[derive(Debug)]
pub struct Supervised {
    label: String,
    child: std::process::Child,
    status: Option<ExitStatus>,
    stop_signal: Signal,
    stdout: Option<Receiver<String>>,
    stderr: Option<Receiver<String>>,
}

impl Supervised {
    /// Starts `command` as the child called `label` (the name its errors and
    /// warnings use). Stdin, stdout and stderr are what the caller set on
    /// `command` (a log file, inherited, null or piped); a piped stdout or
    /// stderr is read line by line from now on (see [`Self::next_line`]), a
    /// piped stdin is the caller's through [`Self::take_stdin`]. The child
    /// gets [`PARENT_PID_ENV`] set to this process's pid.
    pub fn spawn(label: impl Into<String>, mut command: Command) -> Result<Self, SuperviseError> {
        let label = label.into();
        command.env(PARENT_PID_ENV, std::process::id().to_string());
        let mut child = match command.spawn() {
            Ok(child) => child,
            Err(source) => return Err(SuperviseError::Spawn { label, source }),
        };
        let stdout = child.stdout.take().map(read_lines);
        let stderr = child.stderr.take().map(read_lines);
        Ok(Self { label, child, status: None, stop_signal: Signal::SIGINT, stdout, stderr })
    }

    /// Asks the child to stop with `signal` instead of SIGINT.
    #[must_use]
    pub fn with_stop_signal(mut self, signal: Signal) -> Self {
        self.stop_signal = signal;
        self
    }

    /// The label given at spawn.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The child's OS process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The child's stdin, if the command piped it (once).
    pub fn take_stdin(&mut self) -> Option<ChildStdin> {
        self.child.stdin.take()
    }

    /// How the child ended, if it has (without waiting); reaps it then.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>, SuperviseError> {
        if self.status.is_none() {
            self.status = self.child.try_wait().map_err(|e| self.io(e))?;
        }
        Ok(self.status)
    }

    /// How the child ended, as last seen (no system call).
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Waits up to `timeout` for the child to end; `None` if it still runs.
    pub fn wait_timeout(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<ExitStatus>, SuperviseError> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(status) = self.try_wait()? {
                return Ok(Some(status));
            }
            if Instant::now() >= until {
                return Ok(None);
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits up to `timeout` for the child to end by itself; it must succeed.
    pub fn finish(&mut self, timeout: Duration) -> Result<ExitStatus, SuperviseError> {
        match self.wait_timeout(timeout)? {
            Some(status) if status.success() => Ok(status),
            Some(status) => {
                Err(SuperviseError::Failed { label: self.label.clone(), status: describe(status) })
            }
            None => Err(self.timeout("finish", timeout)),
        }
    }

    /// Polls `ready` until it says yes, bounded by `timeout`; `what` names
    /// the condition in errors (e.g. `write its port file`). Fails early if
    /// the child ends first (a last look at `ready` still counts).
    pub fn wait_ready(
        &mut self,
        what: &str,
        timeout: Duration,
        mut ready: impl FnMut() -> bool,
    ) -> Result<(), SuperviseError> {
        let until = Instant::now() + timeout;
        loop {
            let ended = self.try_wait()?;
            if ready() {
                return Ok(());
            }
            if let Some(status) = ended {
                return Err(self.exited(what, status));
            }
            if Instant::now() >= until {
                return Err(self.timeout(what, timeout));
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits, bounded by `timeout`, for a line of `stream` that `wanted`
    /// accepts and returns it; earlier lines are skipped. Readiness by a
    /// printed line, e.g. `wait_for_line(Stream::Stdout, timeout, |l| l == "ready")`.
    pub fn wait_for_line(
        &mut self,
        stream: Stream,
        timeout: Duration,
        wanted: impl Fn(&str) -> bool,
    ) -> Result<String, SuperviseError> {
        let until = Instant::now() + timeout;
        let what = format!("print the awaited line on {stream:?}");
        loop {
            match self.next_line(stream, until.saturating_duration_since(Instant::now())) {
                NextLine::Line(line) if wanted(&line) => return Ok(line),
                NextLine::Line(_) => {}
                NextLine::TimedOut => return Err(self.timeout(&what, timeout)),
                NextLine::Closed => {
                    return match self.wait_timeout(Duration::from_millis(200))? {
                        Some(status) => Err(self.exited(&what, status)),
                        None => Err(self.timeout(&what, timeout)),
                    };
                }
            }
        }
    }

    /// The next line of a piped `stream`, waiting up to `timeout`.
    pub fn next_line(&mut self, stream: Stream, timeout: Duration) -> NextLine {
        let lines = match stream {
            Stream::Stdout => &self.stdout,
            Stream::Stderr => &self.stderr,
        };
        let Some(lines) = lines else { return NextLine::Closed };
        match lines.recv_timeout(timeout) {
            Ok(line) => NextLine::Line(line),
            Err(RecvTimeoutError::Timeout) => NextLine::TimedOut,
            Err(RecvTimeoutError::Disconnected) => NextLine::Closed,
        }
    }

    /// Sends `signal` to the child, unless it was already reaped (its pid
    /// may belong to another process by then).
    pub fn signal(&mut self, signal: Signal) -> Result<(), SuperviseError> {
        if self.try_wait()?.is_some() {
            return Ok(());
        }
        kill(self.nix_pid(), signal).map_err(|e| self.io(e.into()))
    }

    /// Asks the child to stop (its stop signal, SIGINT unless chosen
    /// otherwise) without waiting.
    pub fn interrupt(&mut self) -> Result<(), SuperviseError> {
        self.signal(self.stop_signal)
    }

    /// Stops the child: its stop signal, up to `grace` to end, then SIGKILL;
    /// reaps it and returns how it ended.
    pub fn stop(&mut self, grace: Duration) -> Result<ExitStatus, SuperviseError> {
        self.interrupt()?;
        match self.wait_timeout(grace)? {
            Some(status) => Ok(status),
            None => self.kill_stubborn(),
        }
    }

    /// SIGKILL, then reaps; returns how it ended (it may have ended by
    /// itself just before).
    pub fn kill(&mut self) -> Result<ExitStatus, SuperviseError> {
        if let Some(status) = self.try_wait()? {
            return Ok(status);
        }
        // `Child::kill` signals by the pid this `Child` has not reaped yet.
        self.child.kill().map_err(|e| self.io(e))?;
        let status = self.child.wait().map_err(|e| self.io(e))?;
        self.status = Some(status);
        Ok(status)
    }

    /// [`Self::kill`] after the stop signal's grace period, said in the log.
    fn kill_stubborn(&mut self) -> Result<ExitStatus, SuperviseError> {
        if self.try_wait()?.is_none() {
            tracing::warn!(
                "{} (pid {}) did not stop on {}: killing it",
                self.label,
                self.pid(),
                self.stop_signal
            );
        }
        self.kill()
    }

    fn nix_pid(&self) -> Pid {
        Pid::from_raw(i32::try_from(self.pid()).expect("pids fit in i32"))
    }

    fn io(&self, source: std::io::Error) -> SuperviseError {
        SuperviseError::Io { label: self.label.clone(), source }
    }

    fn timeout(&self, what: &str, timeout: Duration) -> SuperviseError {
        let state = match self.status {
            Some(status) => format!("it ended with {}", describe(status)),
            None => format!("pid {} still running", self.pid()),
        };
        SuperviseError::Timeout { label: self.label.clone(), what: what.into(), timeout, state }
    }

    fn exited(&self, what: &str, status: ExitStatus) -> SuperviseError {
        SuperviseError::Exited {
            label: self.label.clone(),
            what: what.into(),
            status: describe(status),
        }
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if self.status.is_none() && matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// Waits up to `grace` for all `children` to end by themselves; whether
/// they all did.
pub fn wait_all<'a>(
    children: impl IntoIterator<Item = &'a mut Supervised>,
    grace: Duration,
) -> bool {
    let mut running: Vec<&mut Supervised> = children.into_iter().collect();
    let until = Instant::now() + grace;
    loop {
        running.retain_mut(|c| !matches!(c.try_wait(), Ok(Some(_))));
        if running.is_empty() {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        std::thread::sleep(POLL);
    }
}

/// Stops all `children` together: each gets its stop signal at once, then
/// they share `grace` to end, then SIGKILL for the rest; all are reaped.
/// Errors of single children are logged: every other child is still
/// stopped.
pub fn stop_all<'a>(children: impl IntoIterator<Item = &'a mut Supervised>, grace: Duration) {
    let mut all: Vec<&mut Supervised> = children.into_iter().collect();
    for c in &mut all {
        if let Err(e) = c.interrupt() {
            tracing::warn!("{e}");
        }
    }
    wait_all(all.iter_mut().map(|c| &mut **c), grace);
    for c in &mut all {
        if let Err(e) = c.kill_stubborn() {
            tracing::warn!("{e}");
        }
    }
}

/// How a child ended, as the run records write it: `exit 0`, `signal 9`.
pub fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => status.to_string(),
    }
}

/// For a child to call first thing: die (SIGKILL) when the supervisor that
/// started it dies. Does nothing in a process not started by a
/// [`Supervised`] ([`PARENT_PID_ENV`] unset, e.g. started by hand or by
/// systemd). If the supervisor died before this call (the parent-death
/// signal was not armed yet), returns an error: the caller should exit.
pub fn die_with_parent() -> std::io::Result<()> {
    let Some(expected) = std::env::var(PARENT_PID_ENV).ok() else { return Ok(()) };
    let expected: i32 = expected.trim().parse().map_err(|_| {
        std::io::Error::other(format!("{PARENT_PID_ENV}={expected} is not a process id"))
    })?;
    nix::sys::prctl::set_pdeathsig(Signal::SIGKILL)?;
    // Armed now; a supervisor that died in between has left us to another
    // parent, so compare after arming.
    let parent = nix::unistd::getppid().as_raw();
    if parent == expected {
        Ok(())
    } else {
        Err(std::io::Error::other(format!(
            "the supervisor (pid {expected}) is gone (parent now pid {parent})"
        )))
    }
}

/// Drains `stream` line by line into a channel on a thread of its own,
/// which ends at the stream's end.
fn read_lines(stream: impl Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// A command with stdin closed and stdout, stderr piped (what the tests
/// and readiness by a printed line use).
pub fn piped(mut command: Command) -> Command {
    command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    command
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUICK: Duration = Duration::from_secs(5);

    fn sh(script: &str) -> Command {
        let mut c = Command::new("sh");
        c.args(["-c", script]).stdin(Stdio::null());
        c
    }

    fn alive(pid: u32) -> bool {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| !s.contains(") Z "))
            .unwrap_or(false)
    }

    fn gone(pid: u32) -> bool {
        // Reaped: no /proc entry at all (a zombie still has one).
        !std::path::Path::new(&format!("/proc/{pid}")).exists()
    }

    #[test]
    fn stop_interrupts_a_child_that_listens() {
        let mut c = Supervised::spawn("sleeper", sh("exec sleep 30")).unwrap();
        let started = Instant::now();
        let status = c.stop(QUICK).unwrap();
        assert_eq!(describe(status), format!("signal {}", Signal::SIGINT as i32));
        assert!(started.elapsed() < QUICK);
        assert!(gone(c.pid()));
    }

    #[test]
    fn stop_escalates_to_sigkill_when_sigint_is_ignored() {
        let mut c =
            Supervised::spawn("stubborn", piped(sh("trap '' INT; echo armed; exec sleep 30")))
                .unwrap();
        c.wait_for_line(Stream::Stdout, QUICK, |l| l == "armed").unwrap();
        let started = Instant::now();
        let status = c.stop(Duration::from_millis(300)).unwrap();
        assert_eq!(describe(status), "signal 9");
        assert!(started.elapsed() >= Duration::from_millis(300));
        assert!(started.elapsed() < QUICK);
        assert!(gone(c.pid()));
    }

    #[test]
    fn drop_kills_and_reaps() {
        let c = Supervised::spawn("dropped", sh("trap '' INT; exec sleep 30")).unwrap();
        let pid = c.pid();
        assert!(alive(pid));
        drop(c);
        assert!(gone(pid));
    }

    #[test]
    fn drop_after_exit_reaps_without_signalling() {
        let mut c = Supervised::spawn("quick", sh("exit 3")).unwrap();
        let status = c.wait_timeout(QUICK).unwrap().expect("ended");
        assert_eq!(describe(status), "exit 3");
        let pid = c.pid();
        drop(c);
        assert!(gone(pid));
    }

    #[test]
    fn finish_requires_success_in_time() {
        let mut ok = Supervised::spawn("ok", sh("exit 0")).unwrap();
        assert!(ok.finish(QUICK).unwrap().success());
        let mut bad = Supervised::spawn("bad", sh("exit 2")).unwrap();
        let e = bad.finish(QUICK).unwrap_err();
        assert!(matches!(&e, SuperviseError::Failed { status, .. } if status == "exit 2"), "{e}");
        let mut slow = Supervised::spawn("slow", sh("exec sleep 30")).unwrap();
        let e = slow.finish(Duration::from_millis(100)).unwrap_err();
        assert!(e.to_string().contains("still running"), "{e}");
    }

    #[test]
    fn a_printed_line_makes_it_ready() {
        let mut c =
            Supervised::spawn("talker", piped(sh("echo one; echo ready; exec sleep 30"))).unwrap();
        let line = c.wait_for_line(Stream::Stdout, QUICK, |l| l == "ready").unwrap();
        assert_eq!(line, "ready");
        assert!(c.status().is_none());
    }

    #[test]
    fn readiness_fails_early_when_the_child_ends() {
        let mut c = Supervised::spawn("quitter", piped(sh("echo nope; exit 4"))).unwrap();
        let started = Instant::now();
        let e = c.wait_for_line(Stream::Stdout, QUICK, |l| l == "ready").unwrap_err();
        assert!(matches!(&e, SuperviseError::Exited { status, .. } if status == "exit 4"), "{e}");
        assert!(started.elapsed() < QUICK);
    }

    #[test]
    fn readiness_times_out() {
        let mut c = Supervised::spawn("silent", piped(sh("exec sleep 30"))).unwrap();
        let e = c.wait_for_line(Stream::Stdout, Duration::from_millis(200), |_| true).unwrap_err();
        assert!(matches!(e, SuperviseError::Timeout { .. }), "{e}");
    }

    #[test]
    fn a_file_appearing_makes_it_ready() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("port");
        let mut c = Supervised::spawn(
            "writer",
            sh(&format!("sleep 0.1; echo 7447 > {}; exec sleep 30", file.display())),
        )
        .unwrap();
        c.wait_ready("write its port file", QUICK, || file.exists()).unwrap();
        let e = Supervised::spawn("never", sh("exit 0"))
            .unwrap()
            .wait_ready("write a file", QUICK, || false)
            .unwrap_err();
        assert!(matches!(e, SuperviseError::Exited { .. }), "{e}");
    }

    #[test]
    fn stderr_lines_are_read_and_stdin_is_the_callers() {
        use std::io::Write;
        let mut cmd = sh("read x; echo \"got $x\" >&2");
        cmd.stdin(Stdio::piped()).stderr(Stdio::piped());
        let mut c = Supervised::spawn("echo", cmd).unwrap();
        writeln!(c.take_stdin().unwrap(), "hello").unwrap();
        assert_eq!(c.next_line(Stream::Stderr, QUICK), NextLine::Line("got hello".into()));
        assert!(c.finish(QUICK).unwrap().success());
        assert_eq!(c.next_line(Stream::Stderr, QUICK), NextLine::Closed);
        assert_eq!(c.next_line(Stream::Stdout, QUICK), NextLine::Closed);
    }

    #[test]
    fn stop_all_stops_the_willing_and_kills_the_stubborn() {
        let mut kids = vec![
            Supervised::spawn("a", sh("exec sleep 30")).unwrap(),
            Supervised::spawn("b", piped(sh("trap '' INT; echo armed; exec sleep 30"))).unwrap(),
            Supervised::spawn("c", sh("exit 0")).unwrap(),
        ];
        kids[1].wait_for_line(Stream::Stdout, QUICK, |l| l == "armed").unwrap();
        // An ended child is reaped, not signalled.
        kids[2].wait_timeout(QUICK).unwrap().expect("ended");
        let started = Instant::now();
        stop_all(&mut kids, Duration::from_millis(300));
        assert!(started.elapsed() < QUICK);
        let ends: Vec<String> = kids.iter().map(|k| describe(k.status().unwrap())).collect();
        assert_eq!(ends, ["signal 2", "signal 9", "exit 0"]);
        assert!(kids.iter().all(|k| gone(k.pid())));
    }

    #[test]
    fn the_child_learns_its_supervisors_pid() {
        let mut c =
            Supervised::spawn("env", piped(sh(&format!("echo ${PARENT_PID_ENV}")))).unwrap();
        let line = c.wait_for_line(Stream::Stdout, QUICK, |_| true).unwrap();
        assert_eq!(line, std::process::id().to_string());
        c.finish(QUICK).unwrap();
    }

    #[test]
    fn a_custom_stop_signal_is_used() {
        let mut c = Supervised::spawn("term", sh("exec sleep 30"))
            .unwrap()
            .with_stop_signal(Signal::SIGTERM);
        let status = c.stop(QUICK).unwrap();
        assert_eq!(describe(status), format!("signal {}", Signal::SIGTERM as i32));
    }

    /// Set for a re-run of this test binary as a child that calls
    /// [`die_with_parent`] (see [`child_mode`]).
    const CHILD_MODE: &str = "SWARM_SUPERVISOR_TEST_CHILD";

    /// Does nothing in a normal test run; as a child: arms the parent-death
    /// signal, says `armed` and waits to be killed (at most 10 s), or says
    /// `gone` and exits 3 if its supervisor is already gone.
    #[test]
    fn child_mode() {
        if std::env::var_os(CHILD_MODE).is_none() {
            return;
        }
        #[allow(clippy::print_stdout, reason = "the parent test reads it")]
        match die_with_parent() {
            Ok(()) => {
                println!("armed");
                std::thread::sleep(Duration::from_secs(10));
            }
            Err(e) => {
                println!("gone: {e}");
                std::process::exit(3);
            }
        }
    }

    fn child_mode_command() -> Command {
        let mut c = Command::new(std::env::current_exe().unwrap());
        c.args(["--exact", "supervisor::tests::child_mode", "--nocapture", "--test-threads=1"])
            .env(CHILD_MODE, "1")
            .stdin(Stdio::null());
        c
    }

    #[test]
    fn a_child_dies_with_its_supervisor() {
        // `sh` stands for the supervisor: it names itself the child's parent
        // and prints the child's pid; then it is killed.
        let exe = std::env::current_exe().unwrap();
        let script = format!(
            "{PARENT_PID_ENV}=$$ {CHILD_MODE}=1 '{}' --exact supervisor::tests::child_mode \
             --nocapture --test-threads=1 & echo \"pid $!\"; wait",
            exe.display()
        );
        let mut parent = Supervised::spawn("parent", piped(sh(&script))).unwrap();
        // The pid and the child's `armed` may come in either order.
        let (mut child, mut armed) = (None, false);
        while child.is_none() || !armed {
            match parent.next_line(Stream::Stdout, QUICK) {
                NextLine::Line(l) if l.starts_with("pid ") => child = l[4..].parse().ok(),
                NextLine::Line(l) => armed |= l.ends_with("armed"),
                other => panic!("the child did not arm: {other:?}"),
            }
        }
        let child: u32 = child.unwrap();
        assert!(alive(child));
        parent.kill().unwrap();
        let until = Instant::now() + QUICK;
        while alive(child) && Instant::now() < until {
            std::thread::sleep(POLL);
        }
        assert!(!alive(child), "the child outlived its supervisor");
    }

    #[test]
    fn a_child_whose_supervisor_is_already_gone_exits() {
        // The named supervisor is not the child's parent: it died before the
        // child armed the signal, and the child was re-parented.
        // Spawned directly (`Supervised::spawn` would name this process);
        // bounded: a wrongly armed child exits after 10 s.
        let mut cmd = piped(child_mode_command());
        cmd.env(PARENT_PID_ENV, std::os::unix::process::parent_id().to_string());
        let out = cmd.spawn().unwrap().wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(3), "{stdout}");
        assert!(stdout.contains("gone: the supervisor"), "{stdout}");
    }

    #[test]
    fn die_with_parent_does_nothing_without_a_supervisor() {
        // The test harness is not started by a supervisor.
        if std::env::var_os(PARENT_PID_ENV).is_none() {
            die_with_parent().unwrap();
        }
    }
}
