//! The folder a run leaves behind, the same for `swarm sim` and `swarm up`:
//! `trajectory.csv`, `events.csv`, the plots, `summary.json` and `logs/`.
//!
//! A run streams into `DIR.partial/`: `trajectory.csv` and `events.csv` are
//! written in whole rows (a crash never leaves a torn row) at least once a
//! second, so a crash loses at most the last second, and no row is kept in
//! memory (the plots read the trajectory back at the end).
//! [`RunFolder::write_outputs`] writes the plots and `summary.json` last, and
//! only then does [`Claim::commit`] rename `DIR.partial` to `DIR`: a `DIR` always holds a complete run, and a
//! failed run leaves `DIR.partial/` and no `DIR`. An existing `DIR` (or a
//! leftover `DIR.partial`) is never touched unless the caller asked to
//! replace it, and an old `DIR` (a folder or a file) is replaced only once
//! the new run is complete.
//!
//! One run per folder: a [`Claim`] holds a lock (`.DIR.lock` beside it,
//! with the holder's pid) from the first step to the commit, so a second
//! run on the same `--out` is refused, `--force` or not, naming the pid of
//! the first. The lock is the kernel's (`flock`), so a crashed holder never
//! leaves a stale one. `--out` may end in `/`; a path with no folder name of
//! its own (`.`, `..`, `/`) is refused.

use std::fs::{self, File};
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use swarm_runtime::Scenario;
use swarm_runtime::json::write_json;

use crate::plots::{self, PlotError};
use crate::record::{EpisodeSpan, EventRow, Recorder, TraceRow};

/// Header of `trajectory.csv`.
pub const TRAJECTORY_HEADER: &str = "t,robot,x,y,vx,vy,decision_info,threshold,human";
/// Header of `events.csv`.
pub const EVENTS_HEADER: &str = "t,robot,kind,detail";

const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// Why a run folder could not be created or finished.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    /// The output folder exists.
    #[error("{0} already exists: choose another --out or pass --force to replace it")]
    Exists(PathBuf),
    /// Another run holds the folder.
    #[error(
        "{dir} is being written by another run (pid {pid}): wait for it or choose another --out"
    )]
    InUse {
        /// The folder.
        dir: PathBuf,
        /// The holder's pid, as its lock file says.
        pid: String,
    },
    /// The path names no folder of its own.
    #[error("--out {0}: name a folder to create (`.`, `..` and `/` cannot become a run)")]
    NoFolderName(PathBuf),
    /// A leftover partial folder exists.
    #[error("{0} exists (a run in progress or a failed run): remove it or pass --force")]
    PartialExists(PathBuf),
    /// Filesystem error.
    #[error("{path}: {source}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// `summary.json` could not be written (the error names the file).
    #[error(transparent)]
    Summary(io::Error),
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> RunFolderError + '_ {
    move |source| RunFolderError::Io { path: path.to_path_buf(), source }
}

/// The claim on an output folder: `DIR.partial/` exists and is ours, and
/// so is the folder's lock, until [`Claim::commit`] renames it to `DIR` (or
/// the claim is dropped).
#[derive(Debug)]
pub struct Claim {
    dir: PathBuf,
    partial: PathBuf,
    force: bool,
    lock: FolderLock,
}

/// The partial folder of `dir`: `DIR.partial`.
pub fn partial_path(dir: &Path) -> PathBuf {
    sibling(dir, "", ".partial")
}

/// `dir`'s sibling named `PREFIX` + its name + `SUFFIX`.
fn sibling(dir: &Path, prefix: &str, suffix: &str) -> PathBuf {
    let mut name = std::ffi::OsString::from(prefix);
    name.push(dir.file_name().unwrap_or_default());
    name.push(suffix);
    dir.with_file_name(name)
}

impl Claim {
    /// Takes `dir`'s lock and creates `DIR.partial/` (and its `logs/`) for
    /// the run that will become `dir`.
    pub fn new(dir: &Path, force: bool) -> Result<Self, RunFolderError> {
        // `runs/x/` and `runs/x` are the same folder; `.` and `..` are none.
        let dir: PathBuf = dir.components().collect();
        if !matches!(dir.components().next_back(), Some(std::path::Component::Normal(_))) {
            return Err(RunFolderError::NoFolderName(dir));
        }
        let lock = FolderLock::take(&dir)?;
        let partial = partial_path(&dir);
        if dir.exists() && !force {
            return Err(RunFolderError::Exists(dir));
        }
        if partial.exists() {
            if !force {
                return Err(RunFolderError::PartialExists(partial));
            }
            fs::remove_dir_all(&partial).map_err(io_err(&partial))?;
        }
        let logs = partial.join("logs");
        fs::create_dir_all(&logs).map_err(io_err(&logs))?;
        Ok(Self { dir, partial, force, lock })
    }

    /// Where the run is being written.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Renames the complete run to its final name (replacing an old `DIR`,
    /// folder or file, only if forced) and returns that name.
    pub fn commit(self) -> Result<PathBuf, RunFolderError> {
        if !self.partial.join("summary.json").exists() {
            return Err(RunFolderError::Io {
                path: self.partial.join("summary.json"),
                source: io::Error::new(io::ErrorKind::NotFound, "the run wrote no summary"),
            });
        }
        // symlink_metadata: a dangling link in the way is replaced too.
        if self.force && fs::symlink_metadata(&self.dir).is_ok() {
            let old = sibling(&self.dir, "", ".replaced");
            remove_any(&old).map_err(io_err(&old))?;
            fs::rename(&self.dir, &old).map_err(io_err(&self.dir))?;
            fs::rename(&self.partial, &self.dir).map_err(io_err(&self.dir))?;
            remove_any(&old).map_err(io_err(&old))?;
        } else {
            fs::rename(&self.partial, &self.dir).map_err(io_err(&self.dir))?;
        }
        drop(self.lock);
        Ok(self.dir)
    }
}

/// Removes `path` whatever it is (folder, file, link); nothing there is fine.
fn remove_any(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// The lock of one run folder: `.DIR.lock` beside it, locked with `flock`
/// and holding the holder's pid; removed when dropped.
#[derive(Debug)]
struct FolderLock {
    path: PathBuf,
    file: File,
}

impl FolderLock {
    fn take(dir: &Path) -> Result<Self, RunFolderError> {
        let path = sibling(dir, ".", ".lock");
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        match swarm_runtime::lock_file::try_lock(&path).map_err(io_err(&path))? {
            Ok(mut file) => {
                file.set_len(0).map_err(io_err(&path))?;
                writeln!(file, "{}", std::process::id()).map_err(io_err(&path))?;
                Ok(Self { path, file })
            }
            Err(mut held) => {
                let mut pid = String::new();
                let _ = held.read_to_string(&mut pid);
                Err(RunFolderError::InUse { dir: dir.to_path_buf(), pid: pid.trim().to_owned() })
            }
        }
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked, so no one else can hold this file.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// The streaming writers of a run inside a claimed `DIR.partial/`.
pub struct RunFolder {
    partial: PathBuf,
    trajectory: RowFile,
    events: RowFile,
    last_flush: Instant,
}

/// A CSV file written in whole rows: rows gather in a buffer that goes to
/// the file in one write, so the file only ever ends at a row's end.
struct RowFile {
    path: PathBuf,
    file: File,
    pending: Vec<u8>,
}

/// Bytes a [`RowFile`] gathers before it writes them, whatever the time.
const PENDING_LIMIT: usize = 1 << 20;

impl RowFile {
    fn create(path: PathBuf, header: &str) -> Result<Self, RunFolderError> {
        let file = File::create(&path).map_err(io_err(&path))?;
        let mut f = Self { path, file, pending: Vec::with_capacity(64 * 1024) };
        writeln!(f.pending, "{header}").map_err(io_err(&f.path))?;
        f.flush().map_err(io_err(&f.path))?;
        Ok(f)
    }

    /// Writes the gathered rows out in one piece.
    fn flush(&mut self) -> io::Result<()> {
        self.file.write_all(&self.pending)?;
        self.pending.clear();
        Ok(())
    }
}

impl RunFolder {
    /// Opens `trajectory.csv` and `events.csv` in the claimed folder `partial`.
    pub fn open(partial: &Path) -> Result<Self, RunFolderError> {
        Ok(Self {
            trajectory: RowFile::create(partial.join("trajectory.csv"), TRAJECTORY_HEADER)?,
            events: RowFile::create(partial.join("events.csv"), EVENTS_HEADER)?,
            partial: partial.to_path_buf(),
            last_flush: Instant::now(),
        })
    }

    /// Where the run is being written.
    pub fn partial_dir(&self) -> &Path {
        &self.partial
    }

    /// Flushes the CSVs and writes the plots (from the trajectory read
    /// back) and, last, `summary.json`.
    pub fn write_outputs(
        mut self,
        scenario: &Scenario,
        summary: &impl serde::Serialize,
        episodes: &[EpisodeSpan],
        with_plots: bool,
    ) -> Result<(), RunFolderError> {
        self.flush().map_err(io_err(&self.partial))?;
        if with_plots {
            let path = &self.trajectory.path;
            let rows = read_trajectory(path).map_err(io_err(path))?;
            plots::write_plots(&self.partial, scenario, &rows, episodes)?;
        }
        write_json(&self.partial.join("summary.json"), summary).map_err(RunFolderError::Summary)
    }

    /// Writes buffered rows out now.
    pub fn flush(&mut self) -> io::Result<()> {
        self.trajectory.flush()?;
        self.events.flush()?;
        self.last_flush = Instant::now();
        Ok(())
    }
}

/// The rows of a `trajectory.csv` this module wrote.
fn read_trajectory(path: &Path) -> io::Result<Vec<TraceRow>> {
    let bad = |line: usize| {
        io::Error::new(io::ErrorKind::InvalidData, format!("line {line} is not a trajectory row"))
    };
    let mut rows = Vec::new();
    for (i, line) in BufReader::new(File::open(path)?).lines().enumerate().skip(1) {
        let line = line?;
        let f: Vec<&str> = line.split(',').collect();
        let [t, robot, x, y, vx, vy, z, threshold, human] = f[..] else { return Err(bad(i + 1)) };
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad(i + 1));
        rows.push(TraceRow {
            t: num(t)?,
            robot: robot.parse().map_err(|_| bad(i + 1))?,
            x: num(x)?,
            y: num(y)?,
            vx: num(vx)?,
            vy: num(vy)?,
            decision_info: num(z)?,
            threshold: num(threshold)?,
            human: human == "1",
        });
    }
    Ok(rows)
}

impl Recorder for RunFolder {
    fn tick(&mut self, rows: &[TraceRow], events: &[EventRow]) -> io::Result<()> {
        for r in rows {
            writeln!(
                self.trajectory.pending,
                "{},{},{},{},{},{},{},{},{}",
                r.t,
                r.robot,
                r.x,
                r.y,
                r.vx,
                r.vy,
                r.decision_info,
                r.threshold,
                u8::from(r.human)
            )?;
        }
        for e in events {
            writeln!(
                self.events.pending,
                "{},{},{},{}",
                e.t,
                e.robot,
                e.kind.as_str(),
                csv_field(&e.detail)
            )?;
        }
        let full = self.trajectory.pending.len().max(self.events.pending.len()) >= PENDING_LIMIT;
        if full || self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }
}

/// Quotes a CSV field when it needs it (RFC 4180).
fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }

    #[test]
    fn existing_output_is_refused_without_force() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        fs::create_dir(&dir).unwrap();
        assert!(matches!(Claim::new(&dir, false), Err(RunFolderError::Exists(_))));
        fs::create_dir(partial_path(&dir)).unwrap();
        fs::remove_dir(&dir).unwrap();
        assert!(matches!(Claim::new(&dir, false), Err(RunFolderError::PartialExists(_))));
        let claim = Claim::new(&dir, true).unwrap();
        assert!(claim.partial().join("logs").is_dir());
        assert!(claim.commit().is_err(), "no summary, no commit");
        assert!(!dir.exists());
    }

    fn complete(claim: &Claim) {
        fs::write(claim.partial().join("summary.json"), "{}").unwrap();
    }

    #[test]
    fn a_second_run_on_a_held_folder_is_refused_with_force_too() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let first = Claim::new(&dir, false).unwrap();
        for force in [false, true] {
            match Claim::new(&dir, force) {
                Err(RunFolderError::InUse { pid, .. }) => {
                    assert_eq!(pid, std::process::id().to_string())
                }
                other => panic!("force {force}: {other:?}"),
            }
        }
        assert!(first.partial().is_dir(), "the held run is untouched");
        complete(&first);
        assert_eq!(first.commit().unwrap(), dir);
        assert!(!tmp.path().join(".run.lock").exists(), "the lock goes with the commit");
        let again = Claim::new(&dir, true).unwrap();
        drop(again);
        assert!(!tmp.path().join(".run.lock").exists(), "and with a dropped claim");
    }

    #[test]
    fn trailing_slash_existing_file_and_no_name() {
        let tmp = tempfile::tempdir().unwrap();
        let slash = PathBuf::from(format!("{}/run/", tmp.path().display()));
        let claim = Claim::new(&slash, false).unwrap();
        assert_eq!(claim.partial(), tmp.path().join("run.partial"));
        complete(&claim);
        assert_eq!(claim.commit().unwrap(), tmp.path().join("run"));
        let file = tmp.path().join("file");
        fs::write(&file, "an earlier result").unwrap();
        assert!(matches!(Claim::new(&file, false), Err(RunFolderError::Exists(_))));
        let claim = Claim::new(&file, true).unwrap();
        complete(&claim);
        claim.commit().unwrap();
        assert!(file.join("summary.json").exists() && !tmp.path().join("file.replaced").exists());
        for none in [".", "..", "/", "runs/.."] {
            let e = Claim::new(Path::new(none), true).unwrap_err();
            assert!(matches!(e, RunFolderError::NoFolderName(_)), "{none}: {e}");
        }
    }

    #[test]
    fn the_files_always_end_at_a_row_and_the_plots_read_them_back() {
        let tmp = tempfile::tempdir().unwrap();
        let mut folder = RunFolder::open(tmp.path()).unwrap();
        let row = |i: u32| TraceRow {
            t: f64::from(i) * 0.01,
            robot: 1 + i % 3,
            x: 1.0 / 3.0,
            y: -2.5e-7,
            vx: 0.1,
            vy: 0.2,
            decision_info: 3.0,
            threshold: 2.999,
            human: i.is_multiple_of(2),
        };
        let path = tmp.path().join("trajectory.csv");
        let mut wrote_midway = false;
        for i in 0..20_000 {
            folder.tick(&[row(i)], &[]).unwrap();
            let text = fs::read(&path).unwrap();
            assert_eq!(text.last(), Some(&b'\n'), "after row {i} the file ends mid-row");
            wrote_midway |= text.len() > TRAJECTORY_HEADER.len() + 1;
        }
        assert!(wrote_midway, "rows reached the file before the end");
        folder.flush().unwrap();
        let back = read_trajectory(&path).unwrap();
        assert_eq!(back, (0..20_000).map(row).collect::<Vec<_>>());
    }

    #[test]
    fn partial_path_appends_suffix() {
        assert_eq!(partial_path(Path::new("runs/paper")), PathBuf::from("runs/paper.partial"));
    }
}
