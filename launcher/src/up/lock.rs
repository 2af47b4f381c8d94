//! One deployment per domain: a lock file in the temporary folder refuses a
//! second `swarm up` on a domain in use, instead of letting it corrupt the
//! first one's services.
//!
//! The lock is the kernel's (`flock`) on `<tmp>/swarm-hddm/<domain>.lock`,
//! and every child inherits it: the domain stays locked while the launcher
//! *or any process it started* lives, so a killed launcher whose children
//! somehow survived cannot be run beside. The file names the launcher's pid
//! and, line by line, each child's role and pid. A new `swarm up` that
//! finds the lock held although the launcher is gone stops the recorded
//! children still alive (SIGKILL, by pid, only processes of this binary
//! that hold the lock file open)
//! and takes the lock, or refuses, naming the pids that hold it. A lock
//! nobody holds (its deployment ended, however) is simply taken over.

use std::fs::{self, File};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::error::UpError;
use swarm_runtime::records::lock_path;
pub use swarm_runtime::records::recorded_processes;

/// How long a new launcher waits for a dead deployment's children to die
/// once it has killed them.
const ORPHANS_GRACE: Duration = Duration::from_secs(2);

/// An exclusive claim on a domain for this process's (and its children's)
/// lifetime.
#[derive(Debug)]
pub struct DomainLock {
    path: PathBuf,
    file: File,
}

/// What a lock file says: the launcher's pid, then each child's.
#[derive(Debug, Default, PartialEq, Eq)]
struct Holders {
    launcher: Option<u32>,
    children: Vec<u32>,
}

impl Holders {
    fn read(file: &mut File) -> Self {
        let mut text = String::new();
        let _ = file.seek(SeekFrom::Start(0)).and_then(|_| file.read_to_string(&mut text));
        let mut lines = text.lines();
        let pid = |l: &str| l.split_whitespace().last().and_then(|p| p.parse::<u32>().ok());
        let launcher = lines.next().and_then(pid);
        Self { launcher, children: lines.filter_map(pid).collect() }
    }

    /// The recorded processes still alive, running this binary's name and
    /// holding the lock file at `path` open (so a pid the kernel has since
    /// given to another process is never taken for a holder).
    fn alive(&self, path: &Path) -> Vec<u32> {
        let all = self.launcher.iter().chain(&self.children);
        all.copied().filter(|&pid| is_swarm_process(pid) && holds_open(pid, path)).collect()
    }
}

/// Whether process `pid` has the file at `path` open.
fn holds_open(pid: u32, path: &Path) -> bool {
    let Ok(fds) = fs::read_dir(format!("/proc/{pid}/fd")) else { return false };
    // /proc names the file by its resolved path.
    let path = fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    fds.flatten().any(|fd| fs::read_link(fd.path()).is_ok_and(|target| target == path))
}

/// Whether `pid` is alive (not a zombie) and runs a program named like this one.
fn is_swarm_process(pid: u32) -> bool {
    let Ok(stat) = fs::read_to_string(format!("/proc/{pid}/stat")) else { return false };
    let zombie = stat.rsplit_once(") ").is_some_and(|(_, rest)| rest.starts_with('Z'));
    let exe = std::env::current_exe().ok();
    let name = exe.as_deref().and_then(Path::file_name).map(|n| n.to_string_lossy().into_owned());
    let cmdline = fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let argv0 = cmdline.split(|&b| b == 0).next().unwrap_or_default();
    let runs_us = name.is_some_and(|n| String::from_utf8_lossy(argv0).ends_with(n.as_str()));
    !zombie && runs_us
}

impl DomainLock {
    /// Takes the lock of `domain`, or says who holds it. A lock nobody
    /// holds is taken over; one held only by a dead launcher's children is
    /// taken once they are stopped.
    pub fn acquire(domain: &str) -> Result<Self, UpError> {
        let path = lock_path(domain);
        fs::create_dir_all(path.parent().expect("a folder"))?;
        let deadline = Instant::now() + ORPHANS_GRACE;
        let mut killed = Vec::new();
        let file = loop {
            let mut held = match swarm_runtime::lock_file::try_lock(&path)? {
                Ok(file) => break file,
                Err(held) => held,
            };
            let holders = Holders::read(&mut held);
            if let Some(pid) = holders.launcher.filter(|&p| is_swarm_process(p)) {
                return Err(UpError::DomainInUse {
                    domain: domain.to_string(),
                    pid,
                    lock: path.display().to_string(),
                });
            }
            let alive = holders.alive(&path);
            if killed.is_empty() && !alive.is_empty() {
                eprintln!(
                    "swarm up: the last deployment of domain `{domain}` lost its launcher; \
                     stopping its processes still alive: pids {alive:?}"
                );
                for &pid in &alive {
                    let _ = nix::sys::signal::kill(
                        nix::unistd::Pid::from_raw(pid as i32),
                        nix::sys::signal::Signal::SIGKILL,
                    );
                }
                killed = alive;
            } else if Instant::now() > deadline || (alive.is_empty() && killed.is_empty()) {
                return Err(UpError::DomainHeld {
                    domain: domain.to_string(),
                    pids: alive,
                    lock: path.display().to_string(),
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut lock = Self { path, file };
        lock.file.set_len(0)?;
        writeln!(lock.file, "launcher {}", std::process::id())?;
        // Children inherit the descriptor, and with it the lock.
        let fd = lock.file.as_fd();
        nix::fcntl::fcntl(
            std::os::fd::AsRawFd::as_raw_fd(&fd),
            nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::empty()),
        )
        .map_err(std::io::Error::from)?;
        Ok(lock)
    }

    /// Records a child the launcher started (it holds the lock too).
    pub fn record_child(&self, role: &str, pid: u32) {
        let mut file = &self.file;
        let line = format!("{role} {pid}\n");
        if let Err(e) = file.seek(SeekFrom::End(0)).and_then(|_| file.write_all(line.as_bytes())) {
            tracing::warn!(lock = %self.path.display(), "cannot record child {pid}: {e}");
        }
    }
}

/// What a domain's lock says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LockState {
    /// No lock file.
    Free,
    /// Held by these live processes (the launcher first, when alive).
    Held(Vec<u32>),
    /// Held by nobody (its launcher's pid, if the file gave one); removed.
    RemovedStale(Option<u32>),
}

/// Removes `domain`'s lock if nobody holds it any more (what `swarm
/// clean` does); a held lock is left alone.
pub fn remove_stale_lock(domain: &str) -> std::io::Result<LockState> {
    let path = lock_path(domain);
    if !path.exists() {
        return Ok(LockState::Free);
    }
    match swarm_runtime::lock_file::try_lock(&path)? {
        Err(mut held) => Ok(LockState::Held(Holders::read(&mut held).alive(&path))),
        Ok(mut file) => {
            let launcher = Holders::read(&mut file).launcher;
            fs::remove_file(&path)?;
            Ok(LockState::RemovedStale(launcher))
        }
    }
}

impl Drop for DomainLock {
    fn drop(&mut self) {
        // Removed while still locked, so no one else can hold this file.
        let _ = fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn domain(tag: &str) -> String {
        format!("lock-test-{}-{tag}", std::process::id())
    }

    #[test]
    fn a_held_domain_is_refused_and_freed_on_drop() {
        let d = domain("held");
        let lock = DomainLock::acquire(&d).unwrap();
        assert!(matches!(remove_stale_lock(&d).unwrap(), LockState::Held(_)));
        let path = lock.path.clone();
        drop(lock);
        assert!(!path.exists());
        drop(DomainLock::acquire(&d).unwrap());
    }

    #[test]
    fn a_lock_nobody_holds_is_taken_over_and_cleaned() {
        let d = domain("stale");
        let path = lock_path(&d);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        // The old format, a bare pid no process has (above the kernel's maximum).
        fs::write(&path, "4194305\n").unwrap();
        let lock = DomainLock::acquire(&d).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert_eq!(text.trim(), format!("launcher {}", std::process::id()));
        lock.record_child("agent:2", 7);
        let me = ("launcher".to_owned(), std::process::id());
        assert_eq!(recorded_processes(&d), [me, ("agent:2".to_owned(), 7)]);
        drop(lock);
        fs::write(&path, "launcher 4194305\nagent 4194306\n").unwrap();
        assert_eq!(remove_stale_lock(&d).unwrap(), LockState::RemovedStale(Some(4194305)));
        assert!(!path.exists());
        assert_eq!(remove_stale_lock(&d).unwrap(), LockState::Free);
    }

    /// Started by the test below as a child of its own: a process of this
    /// binary that holds an inherited lock, as a surviving child would.
    #[test]
    #[ignore = "a helper process of the test below"]
    fn sleeper_holding_an_inherited_lock() {
        std::thread::sleep(Duration::from_secs(30));
    }

    #[test]
    fn the_children_of_a_dead_launcher_are_stopped_and_the_lock_taken() {
        let d = domain("orphans");
        let path = lock_path(&d);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        let file = File::create(&path).unwrap();
        file.lock().unwrap();
        let fd = std::os::fd::AsRawFd::as_raw_fd(&file);
        let no_cloexec = nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::empty());
        nix::fcntl::fcntl(fd, no_cloexec).unwrap();
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "up::lock::tests::sleeper_holding_an_inherited_lock"])
            .args(["--ignored", "--quiet"])
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        drop(file);
        fs::write(&path, format!("launcher 4194305\nagent {}\n", child.id())).unwrap();
        assert!(matches!(remove_stale_lock(&d).unwrap(), LockState::Held(p) if p == [child.id()]));
        let lock = DomainLock::acquire(&d).unwrap();
        let status = child.wait().unwrap();
        assert_eq!(std::os::unix::process::ExitStatusExt::signal(&status), Some(9));
        drop(lock);
    }
}
