//! An agent's checkpoint, kept where a SIGKILL cannot lose it: the run it
//! belongs to (its start instant), how many states it published and the
//! last one's time, position and goal time, in a small file beside its
//! statistics that the agent maps into its memory and rewrites after every
//! publish: plain stores into the file's page, no system call, no
//! allocation (a `pwrite` per publish was the one system call supervision
//! added to the agent's tick).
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
//! Guarantees: the page is the kernel's, so a killed agent's last stores
//! are in the file; a store sequence a signal cuts short cannot be read as
//! a checkpoint, because the file holds two slots written in turn, each
//! with a checksum of its bytes, and a reader takes the newest whole one:
//! the checkpoint is at most one publish behind. It is not made durable
//! against a crash of the machine (nothing of the run is).

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

use memmap2::MmapMut;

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

/// The checkpoint's bytes.
const LEN: usize = 48;
/// One slot: the checkpoint and the checksum of its bytes.
const SLOT: usize = LEN + 8;
/// The file: two slots.
const FILE_LEN: usize = 2 * SLOT;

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

    /// The checkpoint in `slot` if its checksum holds.
    fn from_slot(slot: &[u8]) -> Option<Self> {
        let (bytes, sum) = slot.split_at_checked(LEN)?;
        let sum: [u8; 8] = sum.get(..8)?.try_into().ok()?;
        (u64::from_le_bytes(sum) == checksum(bytes)).then(|| Self::from_bytes(bytes)).flatten()
    }
}

/// FNV-1a over `bytes`: any torn slot (old and new bytes mixed) fails it.
fn checksum(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// The checkpoint file beside an agent's statistics file `stats`.
pub fn path_beside(stats: &Path) -> PathBuf {
    stats.with_extension("checkpoint")
}

/// The writer of one agent's checkpoint.
#[derive(Debug)]
pub struct CheckpointFile {
    map: MmapMut,
    /// The slot the next write goes to (the other holds the last one).
    next: usize,
}

impl CheckpointFile {
    /// Opens the checkpoint at `path` and writes `start` there.
    pub fn create(path: &Path, start: Checkpoint) -> io::Result<Self> {
        let file: File = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)?;
        file.set_len(FILE_LEN as u64)?;
        // SAFETY: the mapping is of a file this agent has just created and
        // truncated for itself; only this writer changes it (a reader only
        // reads it whole and checks each slot's checksum), and it is not
        // truncated while mapped.
        #[allow(unsafe_code)]
        let map = unsafe { MmapMut::map_mut(&file)? };
        let mut f = Self { map, next: 0 };
        f.write(start);
        f.write(start);
        Ok(f)
    }

    /// Records `checkpoint`, over the older of the two slots.
    pub fn write(&mut self, checkpoint: Checkpoint) {
        let bytes = checkpoint.to_bytes();
        let slot = &mut self.map[self.next * SLOT..(self.next + 1) * SLOT];
        slot[..LEN].copy_from_slice(&bytes);
        slot[LEN..].copy_from_slice(&checksum(&bytes).to_le_bytes());
        self.next = 1 - self.next;
    }

    /// The checkpoint at `path`; `None` if there is no whole one there.
    pub fn read(path: &Path) -> Option<Checkpoint> {
        let bytes = std::fs::read(path).ok()?;
        bytes.chunks_exact(SLOT).filter_map(Checkpoint::from_slot).max_by_key(|c| c.sent)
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
        let mut c = CheckpointFile::create(&path, start).unwrap();
        for n in 1..=1000 {
            let at = Checkpoint {
                sent: n,
                t: n as f64 * 0.01,
                position: [1.5, -2.0],
                goal_reached_at: 9.5,
                ..start
            };
            c.write(at);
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

    #[test]
    fn a_torn_slot_is_never_read_and_the_other_one_is() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("agent-1.checkpoint");
        let at = |sent| Checkpoint {
            start_ns: 3,
            sent,
            t: sent as f64 * 0.01,
            position: [sent as f64, 0.0],
            goal_reached_at: 9.0,
        };
        let mut c = CheckpointFile::create(&path, at(0)).unwrap();
        c.write(at(41));
        c.write(at(42));
        std::mem::forget(c);
        assert_eq!(CheckpointFile::read(&path).map(|c| c.sent), Some(42));
        // A kill in the middle of the next write (to the slot of 41) leaves
        // that slot half new: any cut of it reads as the whole 42.
        let whole = std::fs::read(&path).unwrap();
        let next = at(43).to_bytes();
        for cut in 1..SLOT {
            let mut torn = whole.clone();
            let new_slot: Vec<u8> =
                next.iter().copied().chain(checksum(&next).to_le_bytes()).collect();
            torn[..cut].copy_from_slice(&new_slot[..cut]);
            std::fs::write(&path, &torn).unwrap();
            assert_eq!(CheckpointFile::read(&path), Some(at(42)), "cut after {cut} bytes");
        }
        // Both slots damaged: no checkpoint, not a wrong one.
        std::fs::write(&path, vec![0xAB; FILE_LEN]).unwrap();
        assert_eq!(CheckpointFile::read(&path), None);
    }
}
