//! An agent's checkpoint, kept where a SIGKILL cannot lose it: the run it
//! belongs to (its start instant), how many states it published and the
//! last one's time, position and goal time, 48 bytes at the start of a file
//! beside its statistics,
//! rewritten in place after every publish (one `pwrite`, no allocation).
//!
//! Whatever kills the agent, the launcher reads how many states it sent,
//! so `sent` is never inferred from what arrived, and a restarted agent
//! (`swarm agent --resume`) goes on from where its predecessor was, with
//! the sequence number after its last one: no teleport, and no sequence
//! number used twice.
//!
//! A checkpoint of another run (another start instant) is never resumed
//! from, so a process manager may pass `--resume` on every start.
//!
//! Guarantees: one write of 48 bytes inside the file's first page, which a
//! signal cannot tear; the checkpoint is at most one publish behind.

use std::fs::File;
use std::io;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// What an agent had published when it wrote its checkpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoint {
    /// The run's start instant (ns since the epoch, its `--start-at`).
    pub start_ns: u64,
    /// States published (the next state's sequence number).
    pub sent: u64,
    /// The last state's sim time (s); NaN before the first.
    pub t: f64,
    /// The last state's position (m).
    pub position: [f64; 2],
    /// When the goal was reached (sim s); NaN if not yet.
    pub goal_reached_at: f64,
}

const LEN: usize = 48;

impl Checkpoint {
    fn to_bytes(self) -> [u8; LEN] {
        let mut b = [0u8; LEN];
        b[0..8].copy_from_slice(&self.sent.to_le_bytes());
        let floats = [self.t, self.position[0], self.position[1], self.goal_reached_at];
        for (i, x) in floats.iter().enumerate() {
            b[8 + 8 * i..16 + 8 * i].copy_from_slice(&x.to_le_bytes());
        }
        b[40..48].copy_from_slice(&self.start_ns.to_le_bytes());
        b
    }

    fn from_bytes(b: &[u8]) -> Option<Self> {
        let word = |i: usize| -> Option<[u8; 8]> { b.get(8 * i..8 * i + 8)?.try_into().ok() };
        let float = |i: usize| word(i).map(f64::from_le_bytes);
        Some(Self {
            start_ns: u64::from_le_bytes(word(5)?),
            sent: u64::from_le_bytes(word(0)?),
            t: float(1)?,
            position: [float(2)?, float(3)?],
            goal_reached_at: float(4)?,
        })
    }
}

/// The checkpoint file beside an agent's statistics file `stats`.
pub fn path_beside(stats: &Path) -> PathBuf {
    stats.with_extension("checkpoint")
}

/// The writer of one agent's checkpoint.
#[derive(Debug)]
pub struct CheckpointFile {
    file: File,
}

impl CheckpointFile {
    /// Opens the checkpoint at `path` and writes `start` there.
    pub fn create(path: &Path, start: Checkpoint) -> io::Result<Self> {
        let file =
            std::fs::OpenOptions::new().write(true).create(true).truncate(false).open(path)?;
        let f = Self { file };
        f.write(start)?;
        Ok(f)
    }

    /// Records `checkpoint`.
    pub fn write(&self, checkpoint: Checkpoint) -> io::Result<()> {
        self.file.write_all_at(&checkpoint.to_bytes(), 0)
    }

    /// The checkpoint at `path`; `None` if there is no whole one there.
    pub fn read(path: &Path) -> Option<Checkpoint> {
        Checkpoint::from_bytes(&std::fs::read(path).ok()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checkpoint_survives_the_writer() {
        let tmp = tempfile::tempdir().unwrap();
        let path = path_beside(&tmp.path().join("agent-2.json"));
        let start = Checkpoint {
            start_ns: 7,
            sent: 0,
            t: f64::NAN,
            position: [1.0, 2.0],
            goal_reached_at: f64::NAN,
        };
        let c = CheckpointFile::create(&path, start).unwrap();
        for n in 1..=1000 {
            let at = Checkpoint {
                sent: n,
                t: n as f64 * 0.01,
                position: [1.5, -2.0],
                goal_reached_at: 9.5,
                ..start
            };
            c.write(at).unwrap();
        }
        // Dropped without any goodbye, as a killed process would be.
        std::mem::forget(c);
        let back = CheckpointFile::read(&path).unwrap();
        assert_eq!(
            (back.sent, back.t, back.position, back.goal_reached_at),
            (1000, 10.0, [1.5, -2.0], 9.5)
        );
        assert_eq!(back.start_ns, 7, "the run it belongs to");
        assert_eq!(CheckpointFile::read(&tmp.path().join("none.checkpoint")), None);
    }
}
