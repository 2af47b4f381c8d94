//! One deployment per domain: a lock file in the temporary folder refuses a
//! second `swarm up` on a domain in use, instead of letting it corrupt the
//! first one's services. A lock left by a dead process is taken over.

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::error::UpError;

/// An exclusive claim on a domain for this process's lifetime.
pub struct DomainLock {
    path: PathBuf,
}

impl DomainLock {
    /// Takes the lock of `domain`, or says who holds it. A lock left by a dead
    /// process is taken over.
    pub fn acquire(domain: &str) -> Result<Self, UpError> {
        let dir = std::env::temp_dir().join("swarm-hddm");
        fs::create_dir_all(&dir)?;
        let path = dir.join(format!("{domain}.lock"));
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(pid) = live_holder(&path) {
                        return Err(UpError::DomainInUse {
                            domain: domain.to_string(),
                            pid,
                            lock: path.display().to_string(),
                        });
                    }
                    tracing::warn!(lock = %path.display(), "taking over a stale domain lock");
                    fs::remove_file(&path)?;
                }
                Err(e) => return Err(e.into()),
            }
        }
        Err(UpError::Io(std::io::Error::other(format!("cannot take {}", path.display()))))
    }
}

/// What a domain's lock says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockState {
    /// No lock file.
    Free,
    /// Held by this live process.
    Held(u32),
    /// Left by a dead process (its pid, if the file gave one); removed.
    RemovedStale(Option<u32>),
}

/// Removes `domain`'s lock if the process that took it is gone (what
/// `swarm clean` does); a live holder's lock is left alone.
pub fn remove_stale_lock(domain: &str) -> std::io::Result<LockState> {
    let path = std::env::temp_dir().join("swarm-hddm").join(format!("{domain}.lock"));
    if !path.exists() {
        return Ok(LockState::Free);
    }
    if let Some(pid) = live_holder(&path) {
        return Ok(LockState::Held(pid));
    }
    let pid = fs::read_to_string(&path).ok().and_then(|s| s.trim().parse().ok());
    match fs::remove_file(&path) {
        Ok(()) => Ok(LockState::RemovedStale(pid)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(LockState::Free),
        Err(e) => Err(e),
    }
}

/// The pid in the lock file at `path`, if that process is alive.
fn live_holder(path: &Path) -> Option<u32> {
    let pid: u32 = fs::read_to_string(path).ok()?.trim().parse().ok()?;
    Path::new(&format!("/proc/{pid}")).exists().then_some(pid)
}

impl Drop for DomainLock {
    fn drop(&mut self) {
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
        match DomainLock::acquire(&d) {
            Err(UpError::DomainInUse { pid, .. }) => assert_eq!(pid, std::process::id()),
            other => panic!("expected DomainInUse, got {:?}", other.err()),
        }
        let path = lock.path.clone();
        drop(lock);
        assert!(!path.exists());
        drop(DomainLock::acquire(&d).unwrap());
    }

    #[test]
    fn a_stale_lock_is_taken_over() {
        let d = domain("stale");
        let dir = std::env::temp_dir().join("swarm-hddm");
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{d}.lock"));
        // No process has this pid (above the kernel's maximum).
        fs::write(&path, "4194305\n").unwrap();
        let lock = DomainLock::acquire(&d).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap().trim(), std::process::id().to_string());
        assert_eq!(remove_stale_lock(&d).unwrap(), LockState::Held(std::process::id()));
        assert!(path.exists(), "a live holder's lock stays");
        drop(lock);
        fs::write(&path, "4194305\n").unwrap();
        assert_eq!(remove_stale_lock(&d).unwrap(), LockState::RemovedStale(Some(4194305)));
        assert!(!path.exists());
        assert_eq!(remove_stale_lock(&d).unwrap(), LockState::Free);
    }
}
