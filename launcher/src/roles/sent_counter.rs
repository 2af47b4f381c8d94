//! An agent's count of the states it published, kept where a SIGKILL cannot
//! lose it: eight bytes of a file beside its statistics, rewritten in place
//! after every publish (one `pwrite`, no allocation). Whatever kills the
//! agent, the launcher reads how many states it sent, so `sent` is never
//! inferred from what arrived.
//!
//! Guarantees: the file always holds a whole count (an aligned 8-byte
//! write to a regular file is never torn by a signal), at most one publish
//! behind the truth.

use std::fs::File;
use std::io;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// The counter of one agent.
#[derive(Debug)]
pub struct SentCounter {
    file: File,
}

/// The counter file beside an agent's statistics file `stats`.
pub fn path_beside(stats: &Path) -> PathBuf {
    stats.with_extension("sent")
}

impl SentCounter {
    /// Creates (or empties) the counter at `path`, at 0.
    pub fn create(path: &Path) -> io::Result<Self> {
        let counter = Self { file: File::create(path)? };
        counter.set(0)?;
        Ok(counter)
    }

    /// Records `sent` states.
    pub fn set(&self, sent: u64) -> io::Result<()> {
        self.file.write_all_at(&sent.to_le_bytes(), 0)
    }

    /// The count at `path`; `None` if there is no whole count there.
    pub fn read(path: &Path) -> Option<u64> {
        let bytes = std::fs::read(path).ok()?;
        Some(u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_count_survives_the_writer() {
        let tmp = tempfile::tempdir().unwrap();
        let path = path_beside(&tmp.path().join("agent-2.json"));
        let c = SentCounter::create(&path).unwrap();
        for n in 1..=1000 {
            c.set(n).unwrap();
        }
        // Dropped without any goodbye, as a killed process would be.
        std::mem::forget(c);
        assert_eq!(SentCounter::read(&path), Some(1000));
        assert_eq!(SentCounter::read(&tmp.path().join("none.sent")), None);
    }
}
