//! The folder a run leaves behind, the same for `swarm sim` and `swarm up`:
//! `trajectory.csv`, `events.csv`, the plots, `summary.json` and `logs/`.
//!
//! A run streams into `DIR.partial/`: `trajectory.csv` and `events.csv` are
//! flushed at least once a second, so a crash loses at most the last second.
//! [`RunFolder::write_outputs`] writes the plots and `summary.json` last, and
//! only then does [`Claim::commit`] rename `DIR.partial` to `DIR`: a `DIR` always holds a complete run, and a
//! failed run leaves `DIR.partial/` and no `DIR`. An existing `DIR` (or a
//! leftover `DIR.partial`) is never touched unless the caller asked to
//! replace it, and an old `DIR` is replaced only once the new run is complete.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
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

/// The claim on an output folder: `DIR.partial/` exists and is ours until
/// [`Claim::commit`] renames it to `DIR`.
#[derive(Debug)]
pub struct Claim {
    dir: PathBuf,
    partial: PathBuf,
    force: bool,
}

/// The partial folder of `dir`: `DIR.partial`.
pub fn partial_path(dir: &Path) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    dir.with_file_name(name)
}

impl Claim {
    /// Creates `DIR.partial/` (and its `logs/`) for the run that will become `dir`.
    pub fn new(dir: &Path, force: bool) -> Result<Self, RunFolderError> {
        let partial = partial_path(dir);
        if dir.exists() && !force {
            return Err(RunFolderError::Exists(dir.to_path_buf()));
        }
        if partial.exists() {
            if !force {
                return Err(RunFolderError::PartialExists(partial));
            }
            fs::remove_dir_all(&partial).map_err(io_err(&partial))?;
        }
        let logs = partial.join("logs");
        fs::create_dir_all(&logs).map_err(io_err(&logs))?;
        Ok(Self { dir: dir.to_path_buf(), partial, force })
    }

    /// Where the run is being written.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Renames the complete run to its final name (replacing an old `DIR`
    /// only if forced) and returns that name.
    pub fn commit(self) -> Result<PathBuf, RunFolderError> {
        if !self.partial.join("summary.json").exists() {
            return Err(RunFolderError::Io {
                path: self.partial.join("summary.json"),
                source: io::Error::new(io::ErrorKind::NotFound, "the run wrote no summary"),
            });
        }
        if self.dir.exists() && self.force {
            let mut old = self.dir.clone().into_os_string();
            old.push(".replaced");
            let old = PathBuf::from(old);
            let _ = fs::remove_dir_all(&old);
            fs::rename(&self.dir, &old).map_err(io_err(&self.dir))?;
            fs::rename(&self.partial, &self.dir).map_err(io_err(&self.dir))?;
            fs::remove_dir_all(&old).map_err(io_err(&old))?;
        } else {
            fs::rename(&self.partial, &self.dir).map_err(io_err(&self.dir))?;
        }
        Ok(self.dir)
    }
}

/// The streaming writers of a run inside a claimed `DIR.partial/`.
pub struct RunFolder {
    partial: PathBuf,
    trajectory: BufWriter<File>,
    events: BufWriter<File>,
    last_flush: Instant,
    rows: Vec<TraceRow>,
}

impl RunFolder {
    /// Opens `trajectory.csv` and `events.csv` in the claimed folder `partial`.
    pub fn open(partial: &Path) -> Result<Self, RunFolderError> {
        let open = |name: &str, header: &str| -> Result<BufWriter<File>, RunFolderError> {
            let path = partial.join(name);
            let mut w = BufWriter::new(File::create(&path).map_err(io_err(&path))?);
            writeln!(w, "{header}").map_err(io_err(&path))?;
            Ok(w)
        };
        Ok(Self {
            trajectory: open("trajectory.csv", TRAJECTORY_HEADER)?,
            events: open("events.csv", EVENTS_HEADER)?,
            partial: partial.to_path_buf(),
            last_flush: Instant::now(),
            rows: Vec::new(),
        })
    }

    /// Where the run is being written.
    pub fn partial_dir(&self) -> &Path {
        &self.partial
    }

    /// Flushes the CSVs and writes the plots and, last, `summary.json`.
    pub fn write_outputs(
        mut self,
        scenario: &Scenario,
        summary: &impl serde::Serialize,
        episodes: &[EpisodeSpan],
        with_plots: bool,
    ) -> Result<(), RunFolderError> {
        self.flush().map_err(io_err(&self.partial))?;
        if with_plots {
            plots::write_plots(&self.partial, scenario, &self.rows, episodes)?;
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

impl Recorder for RunFolder {
    fn tick(&mut self, rows: &[TraceRow], events: &[EventRow]) -> io::Result<()> {
        for r in rows {
            writeln!(
                self.trajectory,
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
                self.events,
                "{},{},{},{}",
                e.t,
                e.robot,
                e.kind.as_str(),
                csv_field(&e.detail)
            )?;
        }
        self.rows.extend_from_slice(rows);
        if self.last_flush.elapsed() >= FLUSH_EVERY {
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

    #[test]
    fn partial_path_appends_suffix() {
        assert_eq!(partial_path(Path::new("runs/paper")), PathBuf::from("runs/paper.partial"));
    }
}
