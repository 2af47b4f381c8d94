//! Taking a kernel lock (`flock`) on a lock file that holders remove.
//!
//! Both run folders (`.DIR.lock`) and domains (`DOMAIN.lock`) remove their
//! lock file while still holding it, so the next taker never finds a locked
//! file nobody can see. That removal races with a taker that opened the
//! file just before it: [`try_lock`] guarantees that the lock it returns is
//! on the file `path` names *now*, by retrying on a fresh open when the
//! locked file is no longer the one at `path`.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("lock-file-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("x.lock");
//! let first = swarm_runtime::lock_file::try_lock(&path).unwrap().expect("free");
//! assert!(swarm_runtime::lock_file::try_lock(&path).unwrap().is_err(), "held");
//! drop(first);
//! assert!(swarm_runtime::lock_file::try_lock(&path).unwrap().is_ok(), "free again");
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::fs::{self, File, OpenOptions, TryLockError};
use std::io;
use std::os::unix::fs::MetadataExt;
use std::path::Path;

/// Opens (creating if needed) `path` and takes its exclusive lock:
/// `Ok(Ok(file))` holding the lock, `Ok(Err(file))` with the file open (to
/// read who holds it) when someone else does. The lock is released when
/// the file is closed, including by the process's death.
pub fn try_lock(path: &Path) -> io::Result<Result<File, File>> {
    loop {
        let file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Ok(Err(file)),
            Err(TryLockError::Error(e)) => return Err(e),
        }
        // The holder before us may have removed the file between our open
        // and our lock: then we locked a file nobody else sees.
        let (ours, named) = (file.metadata()?, fs::metadata(path));
        if named.is_ok_and(|n| n.ino() == ours.ino() && n.dev() == ours.dev()) {
            return Ok(Ok(file));
        }
    }
}
