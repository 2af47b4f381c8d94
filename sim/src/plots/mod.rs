//! PNG plots of one run: the paper's figures, drawn with `plotters`.
//!
//! [`write_plots`] writes four 1200 x 800 px PNG files into a run folder:
//!
//! | file | paper | content |
//! | --- | --- | --- |
//! | `trajectories.png` | Fig. 5, 8 | paths in the plane, obstacles, safety circles, starts, goals, human-task parts and waypoints |
//! | `obstacle_distances.png` | Fig. 6, 9 | distance of each robot to each obstacle it comes within 2 D of, against time, and the line at D |
//! | `decision_info.png` | Fig. 7, 10 | HDDM decision information Z per robot against the threshold, with the intervention episodes |
//! | `intervention.png` | Fig. 11 | the human-task indicator (0/1) of each robot, one row per robot |
//!
//! What it guarantees:
//!
//! - Text is drawn with DejaVu Sans embedded from the `dejavu` crate (registered
//!   once with plotters' `ab_glyph` feature), so no system font library or
//!   font file is needed.
//! - Odd data never panics: rows may come in any order; rows or values that
//!   are NaN, infinite or absurdly large (|v| >= 1e9) are skipped (a path is
//!   broken where a value is missing); robot ids need not match the scenario;
//!   any number of robots is drawn (colours cycle through ten, the legend
//!   lists as many as fit and says how many it left out).
//! - Empty `rows` is not an error: all four files are still written, the
//!   trajectory plot shows the scenario layout and the time plots show empty
//!   axes over the scenario horizon with the note "no trace rows".
//! - The only errors are failing to create the folder or to write a file
//!   (and, in theory, the embedded font failing to load); each names the
//!   file or folder.
//!
//! The demo test `plots::tests::demo_plots` (ignored by default) writes the
//! plots of synthetic runs (the paper's scenario, one robot, 64 robots, no
//! rows) into `$TMPDIR/swarm-plots-demo/` for looking at them.

pub mod kit;

mod decision_info;
mod intervention;
mod obstacle_distances;
mod run;
#[cfg(test)]
mod tests;
mod trajectories;

use std::path::{Path, PathBuf};

use swarm_runtime::Scenario;

pub use crate::plots::kit::PlotError;
use crate::plots::kit::{DrawResult, Root, render};
use crate::plots::run::Run;
use crate::record::{EpisodeSpan, TraceRow};

/// File name of the trajectory plot (Fig. 5, 8).
pub const TRAJECTORIES: &str = "trajectories.png";
/// File name of the obstacle-distance plot (Fig. 6, 9).
pub const OBSTACLE_DISTANCES: &str = "obstacle_distances.png";
/// File name of the decision-information plot (Fig. 7, 10).
pub const DECISION_INFO: &str = "decision_info.png";
/// File name of the intervention-indicator plot (Fig. 11).
pub const INTERVENTION: &str = "intervention.png";

/// Size of every run figure (px).
const WIDTH: u32 = 1200;
const HEIGHT: u32 = 800;

/// Draws one plot of a run onto a fresh white canvas.
type Plotter = fn(&Root<'_>, &Run<'_>) -> DrawResult;

/// Writes every plot of a run into `dir` and returns the paths written.
///
/// `dir` is created if missing. The files are [`TRAJECTORIES`],
/// [`OBSTACLE_DISTANCES`], [`DECISION_INFO`] and [`INTERVENTION`], in that
/// order. `rows` may be in any order and may be empty (see the module docs);
/// `episodes` are drawn on the decision-information plot.
pub fn write_plots(
    dir: &Path,
    scenario: &Scenario,
    rows: &[TraceRow],
    episodes: &[EpisodeSpan],
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Write {
        path: dir.to_path_buf(),
        message: format!("cannot create the folder: {e}"),
    })?;
    let run = Run::new(scenario, rows, episodes);
    let plots: [(&str, Plotter); 4] = [
        (TRAJECTORIES, trajectories::draw_trajectories),
        (OBSTACLE_DISTANCES, obstacle_distances::draw_obstacle_distances),
        (DECISION_INFO, decision_info::draw_decision_info),
        (INTERVENTION, intervention::draw_intervention),
    ];
    let mut written = Vec::with_capacity(plots.len());
    for (name, draw) in plots {
        let path = dir.join(name);
        render(&path, (WIDTH, HEIGHT), |root| draw(root, &run))
            .map_err(|message| PlotError::Write { path: path.clone(), message })?;
        written.push(path);
    }
    Ok(written)
}
