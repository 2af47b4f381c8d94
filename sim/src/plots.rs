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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};
use swarm_runtime::Scenario;

use crate::trace::{EpisodeSpan, TraceRow};

/// File name of the trajectory plot (Fig. 5, 8).
pub const TRAJECTORIES: &str = "trajectories.png";
/// File name of the obstacle-distance plot (Fig. 6, 9).
pub const OBSTACLE_DISTANCES: &str = "obstacle_distances.png";
/// File name of the decision-information plot (Fig. 7, 10).
pub const DECISION_INFO: &str = "decision_info.png";
/// File name of the intervention-indicator plot (Fig. 11).
pub const INTERVENTION: &str = "intervention.png";

/// Font family name under which the embedded DejaVu Sans is registered.
const FONT_FAMILY: &str = "DejaVu Sans";

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 800;

// Layout of every chart, in pixels.
const MARGIN_TOP: u32 = 12;
const MARGIN_BOTTOM: u32 = 10;
const MARGIN_LEFT: u32 = 10;
const MARGIN_RIGHT: u32 = 24;
const X_LABEL_AREA: u32 = 62;
const Y_LABEL_AREA: u32 = 86;

const TITLE_TOP: u32 = 8;
const TITLE_SIZE: f64 = 28.0;
const AXIS_DESC_SIZE: f64 = 21.0;
const TICK_SIZE: f64 = 17.0;
const LEGEND_SIZE: f64 = 17.0;
const NOTE_SIZE: f64 = 16.0;
const LEGEND_LINE: i32 = 27;
const LEGEND_PAD: i32 = 10;
const SWATCH: i32 = 40;

/// Values at or beyond this magnitude are treated as missing.
const ABSURD: f64 = 1e9;

/// Ten colours that stay apart on white (tab10 with grey replaced by navy).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(25, 25, 112),
];
const OBSTACLE_COLOR: RGBColor = RGBColor(70, 70, 70);
const GUIDE_COLOR: RGBColor = RGBColor(120, 120, 120);
const NOTE_COLOR: RGBColor = RGBColor(90, 90, 90);
const BOLD_GRID: RGBColor = RGBColor(215, 215, 215);
const LIGHT_GRID: RGBColor = RGBColor(240, 240, 240);

/// Error writing a plot: which file and why.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Creating the folder or drawing or saving one file failed.
    #[error("cannot write plot {}: {message}", path.display())]
    Write {
        /// The file (or folder) that could not be written.
        path: PathBuf,
        /// What went wrong, as plotters or the file system said it.
        message: String,
    },
}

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
    register_fonts()
        .map_err(|message| PlotError::Write { path: dir.join(TRAJECTORIES), message })?;
    let run = Run::new(scenario, rows, episodes);
    let plots: [(&str, Plotter); 4] = [
        (TRAJECTORIES, draw_trajectories),
        (OBSTACLE_DISTANCES, draw_obstacle_distances),
        (DECISION_INFO, draw_decision_info),
        (INTERVENTION, draw_intervention),
    ];
    let mut written = Vec::with_capacity(plots.len());
    for (name, draw) in plots {
        let path = dir.join(name);
        render(&path, |root| draw(root, &run))
            .map_err(|message| PlotError::Write { path: path.clone(), message })?;
        written.push(path);
    }
    Ok(written)
}

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = Result<(), Box<dyn std::error::Error>>;
/// Draws one plot of a run onto a fresh white canvas.
type Plotter = fn(&Root<'_>, &Run<'_>) -> DrawResult;

/// Registers DejaVu Sans (regular and bold) with plotters, once per process.
fn register_fonts() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let fonts = [
                (FONT_FAMILY, FontStyle::Normal, dejavu::sans::regular()),
                (FONT_FAMILY, FontStyle::Bold, dejavu::sans::bold()),
                // plotters' own defaults name "sans-serif"; never fall back to nothing.
                ("sans-serif", FontStyle::Normal, dejavu::sans::regular()),
            ];
            for (family, style, bytes) in fonts {
                register_font(family, style, bytes).map_err(|_| {
                    format!("the embedded {family} font ({}) is not a valid font", style.as_str())
                })?;
            }
            Ok(())
        })
        .clone()
}

/// Draws one PNG with `draw` and saves it.
fn render(path: &Path, draw: impl FnOnce(&Root<'_>) -> DrawResult) -> Result<(), String> {
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    let result = (|| -> DrawResult {
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    })();
    result.map_err(|e| e.to_string())
}

fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size))
}

fn bold(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size, FontStyle::Bold))
}

fn robot_color(robot: u32) -> RGBColor {
    // Robot 1 gets the first colour; a stray id 0 gets the last.
    PALETTE[(robot as usize + PALETTE.len() - 1) % PALETTE.len()]
}

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() < ABSURD
}

/// A number for people: at most two decimals, no trailing zeros.
fn fmt_num(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// A non-degenerate, finite range covering `lo..hi`.
fn sane_range(lo: f64, hi: f64) -> (f64, f64) {
    if !usable(lo) || !usable(hi) || hi < lo {
        return (0.0, 1.0);
    }
    let min_width = 1e-6 * lo.abs().max(hi.abs()).max(1.0);
    if hi - lo < min_width {
        let c = 0.5 * (lo + hi);
        let half = 0.5f64.max(0.05 * c.abs());
        return (c - half, c + half);
    }
    (lo, hi)
}

/// The rows of one run, grouped and sorted, and what the plots share.
struct Run<'a> {
    scenario: &'a Scenario,
    /// Rows with a usable time, per robot, sorted by time.
    by_robot: BTreeMap<u32, Vec<TraceRow>>,
    /// Robot ids of the scenario and of the rows, ascending.
    robots: Vec<u32>,
    episodes: &'a [EpisodeSpan],
    /// Time axis of the time plots (s).
    t_range: (f64, f64),
}

impl<'a> Run<'a> {
    fn new(scenario: &'a Scenario, rows: &[TraceRow], episodes: &'a [EpisodeSpan]) -> Self {
        let mut by_robot: BTreeMap<u32, Vec<TraceRow>> = BTreeMap::new();
        for row in rows.iter().filter(|r| usable(r.t)) {
            by_robot.entry(row.robot).or_default().push(*row);
        }
        for rows in by_robot.values_mut() {
            rows.sort_by(|a, b| a.t.total_cmp(&b.t));
        }
        let count = u32::try_from(scenario.robots.len()).unwrap_or(u32::MAX);
        let mut robots: Vec<u32> = (1..=count).chain(by_robot.keys().copied()).collect();
        robots.sort_unstable();
        robots.dedup();
        let (lo, hi) = by_robot
            .values()
            .filter_map(|r| Some((r.first()?.t, r.last()?.t)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| (lo.min(a), hi.max(b)));
        let t_range = if lo <= hi { sane_range(lo, hi) } else { sane_range(0.0, scenario.horizon) };
        Run { scenario, by_robot, robots, episodes, t_range }
    }

    fn has_rows(&self) -> bool {
        !self.by_robot.is_empty()
    }

    /// `f` of each row of `robot` as a time series; unusable values become NaN breaks.
    fn series(&self, robot: u32, f: impl Fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
        self.by_robot
            .get(&robot)
            .map(|rows| rows.iter().map(|r| (r.t, f(r))).collect())
            .unwrap_or_default()
    }
}

/// Splits a polyline into the parts with usable points.
fn usable_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut current = Vec::new();
    for &p in points {
        if usable(p.0) && usable(p.1) {
            current.push(p);
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Clips a polyline to `lo <= y <= hi`, cutting segments at the bounds;
/// unusable points break the line.
fn clip_y(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    for run in usable_runs(points) {
        if run.len() == 1 {
            if (lo..=hi).contains(&run[0].1) {
                out.push(run);
            }
            continue;
        }
        let mut current: Vec<(f64, f64)> = Vec::new();
        for pair in run.windows(2) {
            let (p, q) = (pair[0], pair[1]);
            let dy = q.1 - p.1;
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            if dy == 0.0 {
                if p.1 < lo || p.1 > hi {
                    t0 = 1.0;
                    t1 = 0.0;
                }
            } else {
                let (a, b) = ((lo - p.1) / dy, (hi - p.1) / dy);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            if t0 > t1 {
                if current.len() > 1 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
                continue;
            }
            let at = |t: f64| (p.0 + (q.0 - p.0) * t, (p.1 + dy * t).clamp(lo, hi));
            if t0 > 0.0 || current.is_empty() {
                if current.len() > 1 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
                current.push(at(t0));
            }
            current.push(at(t1));
            if t1 < 1.0 {
                out.push(std::mem::take(&mut current));
            }
        }
        if current.len() > 1 {
            out.push(current);
        }
    }
    out
}

/// Drops points that land on the same pixel as the previous kept one.
fn decimate(chart: &Chart<'_, '_>, points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len().min(4096));
    let mut last = None;
    for (i, p) in points.iter().enumerate() {
        let px = chart.backend_coord(p);
        if last != Some(px) || i + 1 == points.len() {
            out.push(*p);
            last = Some(px);
        }
    }
    out
}

/// Draws a polyline (already clipped to the chart), solid or dashed.
fn draw_line(
    chart: &mut Chart<'_, '_>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    dash: Option<(i32, i32)>,
) -> DrawResult {
    if points.len() < 2 {
        return Ok(());
    }
    let points = decimate(chart, points);
    match dash {
        None => chart.draw_series(std::iter::once(PathElement::new(points, style)))?,
        Some((on, off)) => {
            chart.draw_series(std::iter::once(DashedPathElement::new(points, on, off, style)))?
        }
    };
    Ok(())
}

/// What a legend entry shows left of its label.
#[derive(Clone, Copy)]
enum Swatch {
    /// A line, optionally dashed (dash, gap in px).
    Line(RGBAColor, u32, Option<(i32, i32)>),
    /// A wide translucent band with a thin line on it.
    Band(RGBAColor, RGBColor),
    /// A shaded box.
    Shade(RGBAColor),
    /// A vertical dashed marker.
    Vertical(RGBColor),
    /// A hollow circle.
    Ring(RGBColor),
    /// A filled dot.
    Dot(RGBColor),
    /// A cross.
    Cross(RGBColor),
    /// A filled triangle.
    Triangle(RGBColor),
    /// Nothing (for "... more").
    None,
}

struct Entry {
    label: String,
    swatch: Swatch,
}

impl Entry {
    fn new(label: impl Into<String>, swatch: Swatch) -> Self {
        Entry { label: label.into(), swatch }
    }
}

/// Width in px of a legend panel for these labels (0 for none).
fn legend_width(root: &Root<'_>, labels: impl Iterator<Item = String>) -> u32 {
    let style = font(LEGEND_SIZE);
    let widest = labels.map(|l| root.estimate_text_size(&l, &style).map_or(100, |(w, _)| w)).max();
    widest.map_or(0, |w| (w + (SWATCH + 3 * LEGEND_PAD) as u32 + MARGIN_RIGHT).clamp(180, 440))
}

/// How many legend lines fit in a panel of height `h`.
fn legend_capacity(h: u32) -> usize {
    let usable_h = h as i32 - MARGIN_TOP as i32 - 2 * LEGEND_PAD - X_LABEL_AREA as i32;
    (usable_h / LEGEND_LINE).max(1) as usize
}

/// `items` followed by `extras`, with items cut (and a "... more" line) to fit `capacity`.
fn fit_legend(
    mut items: Vec<Entry>,
    extras: Vec<Entry>,
    capacity: usize,
    what: &str,
) -> Vec<Entry> {
    let room = capacity.saturating_sub(extras.len()).max(1);
    if items.len() > room {
        let keep = room.saturating_sub(1);
        let left_out = items.len() - keep;
        items.truncate(keep);
        items.push(Entry::new(format!("... and {left_out} more {what}"), Swatch::None));
    }
    items.extend(extras);
    items.truncate(capacity.max(1));
    items
}

/// Draws a legend panel (an area right of a chart).
fn draw_legend(area: &Root<'_>, entries: &[Entry]) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    let (w, _) = area.dim_in_pixel();
    let right = w as i32 - MARGIN_RIGHT as i32;
    let top = MARGIN_TOP as i32;
    let bottom = top + 2 * LEGEND_PAD + LEGEND_LINE * entries.len() as i32;
    area.draw(&Rectangle::new([(0, top), (right, bottom)], WHITE.filled()))?;
    area.draw(&Rectangle::new([(0, top), (right, bottom)], BOLD_GRID.stroke_width(1)))?;
    let style = font(LEGEND_SIZE).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, entry) in entries.iter().enumerate() {
        let yc = top + LEGEND_PAD + LEGEND_LINE * i as i32 + LEGEND_LINE / 2;
        let x0 = LEGEND_PAD;
        let x1 = x0 + SWATCH;
        let xm = (x0 + x1) / 2;
        match entry.swatch {
            Swatch::Line(c, width, None) => {
                area.draw(&PathElement::new(vec![(x0, yc), (x1, yc)], c.stroke_width(width)))?
            }
            Swatch::Line(c, width, Some((on, off))) => {
                area.draw(&DashedPathElement::new(
                    vec![(x0, yc), (x1, yc)],
                    on,
                    off,
                    c.stroke_width(width),
                ))?;
            }
            Swatch::Band(band, line) => {
                area.draw(&Rectangle::new([(x0, yc - 6), (x1, yc + 6)], band.filled()))?;
                area.draw(&PathElement::new(vec![(x0, yc), (x1, yc)], line.stroke_width(2)))?;
            }
            Swatch::Shade(c) => {
                area.draw(&Rectangle::new([(x0, yc - 9), (x1, yc + 9)], c.filled()))?;
            }
            Swatch::Vertical(c) => {
                area.draw(&DashedPathElement::new(
                    vec![(xm, yc - 11), (xm, yc + 11)],
                    5,
                    3,
                    c.stroke_width(2),
                ))?;
            }
            Swatch::Ring(c) => area.draw(&Circle::new((xm, yc), 7, c.stroke_width(2)))?,
            Swatch::Dot(c) => area.draw(&Circle::new((xm, yc), 7, c.filled()))?,
            Swatch::Cross(c) => area.draw(&Cross::new((xm, yc), 7, c.stroke_width(3)))?,
            Swatch::Triangle(c) => {
                area.draw(&TriangleMarker::new((xm, yc), 11, BLACK.filled()))?;
                area.draw(&TriangleMarker::new((xm, yc), 8, c.filled()))?;
            }
            Swatch::None => {}
        }
        area.draw(&Text::new(entry.label.clone(), (x1 + LEGEND_PAD, yc), style.clone()))?;
    }
    Ok(())
}

/// Title on top, then (chart area, legend area) with a legend `legend_w` px wide.
fn layout<'a>(
    root: &Root<'a>,
    title: &str,
    legend_w: u32,
) -> Result<(Root<'a>, Root<'a>), Box<dyn std::error::Error>> {
    let body = root.margin(TITLE_TOP, 0, 0, 0).titled(title, bold(TITLE_SIZE))?;
    let (w, _) = body.dim_in_pixel();
    Ok(body.split_horizontally(w.saturating_sub(legend_w).max(200)))
}

fn chart_builder<'a, 'b>(
    area: &'a Root<'b>,
    y_label_area: u32,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_top(MARGIN_TOP)
        .margin_bottom(MARGIN_BOTTOM)
        .margin_left(MARGIN_LEFT)
        .margin_right(MARGIN_RIGHT)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(y_label_area);
    builder
}

/// Axes, grid and axis titles of a chart.
fn draw_mesh(chart: &mut Chart<'_, '_>, x_desc: &str, y_desc: &str, y_labels: usize) -> DrawResult {
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(font(AXIS_DESC_SIZE))
        .label_style(font(TICK_SIZE))
        .bold_line_style(BOLD_GRID)
        .light_line_style(LIGHT_GRID)
        .max_light_lines(1)
        .axis_style(BLACK.stroke_width(1))
        .x_labels(12)
        .y_labels(y_labels)
        .x_label_formatter(&|v| fmt_num(*v))
        .y_label_formatter(&|v| fmt_num(*v));
    if y_labels == 0 {
        mesh.disable_y_mesh();
    }
    mesh.draw()?;
    Ok(())
}

/// Draws `text` at a chart coordinate shifted by `offset` px.
fn chart_text(
    root: &Root<'_>,
    chart: &Chart<'_, '_>,
    at: (f64, f64),
    offset: (i32, i32),
    text: &str,
    style: TextStyle<'_>,
) -> DrawResult {
    let (x, y) = chart.backend_coord(&at);
    root.draw(&Text::new(text.to_string(), (x + offset.0, y + offset.1), style))?;
    Ok(())
}

/// "no trace rows" (or another note) in the middle of the plotting area.
fn note_centre(root: &Root<'_>, chart: &Chart<'_, '_>, text: &str) -> DrawResult {
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let centre = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
    let style = font(22.0).color(&NOTE_COLOR).pos(Pos::new(HPos::Center, VPos::Center));
    chart_text(root, chart, centre, (0, 0), text, style)
}

fn circle_points(c: [f64; 2], r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .collect()
}

/// Fig. 5/8: the plane.
fn draw_trajectories(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
    let sc = run.scenario;
    let d = sc.control.safety_distance;
    let robot_entries: Vec<Entry> = run
        .robots
        .iter()
        .map(|&r| Entry::new(format!("robot {r}"), Swatch::Line(robot_color(r).to_rgba(), 3, None)))
        .collect();
    let mut extras = vec![
        Entry::new("start", Swatch::Ring(OBSTACLE_COLOR)),
        Entry::new("goal", Swatch::Cross(OBSTACLE_COLOR)),
        Entry::new(
            "driven under human task",
            Swatch::Band(OBSTACLE_COLOR.mix(0.3), OBSTACLE_COLOR),
        ),
    ];
    if !sc.operator.tasks.is_empty() {
        extras.push(Entry::new("human-task waypoint", Swatch::Triangle(WHITE)));
    }
    if !sc.obstacles.is_empty() {
        extras.push(Entry::new("obstacle (to scale)", Swatch::Dot(OBSTACLE_COLOR)));
        extras.push(Entry::new(
            format!("safety distance D = {} m", fmt_num(d)),
            Swatch::Line(GUIDE_COLOR.to_rgba(), 1, Some((7, 5))),
        ));
    }
    let legend_w = legend_width(root, robot_entries.iter().chain(&extras).map(|e| e.label.clone()));
    let title = format!("Robot trajectories \u{2014} scenario \u{201c}{}\u{201d}", sc.name);
    let (chart_area, legend_area) = layout(root, &title, legend_w)?;

    // Bounds: everything drawn, with a margin, then widened to equal aspect.
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut cover = |x: f64, y: f64, r: f64| {
        if usable(x) && usable(y) {
            x0 = x0.min(x - r);
            x1 = x1.max(x + r);
            y0 = y0.min(y - r);
            y1 = y1.max(y + r);
        }
    };
    for rows in run.by_robot.values() {
        for row in rows {
            cover(row.x, row.y, 0.0);
        }
    }
    for r in &sc.robots {
        cover(r.start[0], r.start[1], 0.0);
        cover(r.goal[0], r.goal[1], 0.0);
    }
    for t in &sc.operator.tasks {
        cover(t.waypoint[0], t.waypoint[1], 0.0);
    }
    for o in &sc.obstacles {
        cover(o.position[0], o.position[1], d.max(o.radius));
    }
    let (x0, x1) = sane_range(x0, x1);
    let (y0, y1) = sane_range(y0, y1);
    let pad = 0.5f64.max(0.04 * (x1 - x0).max(y1 - y0));
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let (cw, ch) = chart_area.dim_in_pixel();
    let pw = f64::from(cw.saturating_sub(MARGIN_LEFT + MARGIN_RIGHT + Y_LABEL_AREA).max(50));
    let ph = f64::from(ch.saturating_sub(MARGIN_TOP + MARGIN_BOTTOM + X_LABEL_AREA).max(50));
    let scale = ((x1 - x0) / pw).max((y1 - y0) / ph); // metres per pixel
    let (xc, yc) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (x0, x1) = (xc - 0.5 * pw * scale, xc + 0.5 * pw * scale);
    let (y0, y1) = (yc - 0.5 * ph * scale, yc + 0.5 * ph * scale);

    let mut chart = chart_builder(&chart_area, Y_LABEL_AREA).build_cartesian_2d(x0..x1, y0..y1)?;
    draw_mesh(&mut chart, "x [m]", "y [m]", 10)?;

    // Safety circles and obstacles.
    for o in &sc.obstacles {
        let ring = circle_points(o.position, d, 120);
        chart.draw_series(std::iter::once(DashedPathElement::new(
            ring,
            7,
            5,
            GUIDE_COLOR.stroke_width(1),
        )))?;
        let r_px = ((o.radius / scale).round() as i32).max(3);
        chart.draw_series(std::iter::once(Circle::new(
            (o.position[0], o.position[1]),
            r_px,
            OBSTACLE_COLOR.filled(),
        )))?;
        let label = format!("({}, {})", fmt_num(o.position[0]), fmt_num(o.position[1]));
        let style = font(NOTE_SIZE).color(&NOTE_COLOR).pos(Pos::new(HPos::Left, VPos::Bottom));
        chart_text(
            root,
            &chart,
            (o.position[0], o.position[1]),
            (r_px + 3, -r_px - 2),
            &label,
            style,
        )?;
    }

    // Human-task parts as wide translucent bands under the paths.
    for (&robot, rows) in &run.by_robot {
        let band = robot_color(robot).mix(0.3).stroke_width(12);
        let mut part: Vec<(f64, f64)> = Vec::new();
        for row in rows.iter().chain(std::iter::once(&TraceRow { human: false, ..rows[0] })) {
            if row.human && usable(row.x) && usable(row.y) {
                part.push((row.x, row.y));
            } else if !part.is_empty() {
                draw_line(&mut chart, &part, band, None)?;
                part.clear();
            }
        }
    }

    // Paths.
    for (&robot, rows) in &run.by_robot {
        let points: Vec<(f64, f64)> = rows.iter().map(|r| (r.x, r.y)).collect();
        for part in usable_runs(&points) {
            draw_line(&mut chart, &part, robot_color(robot).stroke_width(2), None)?;
        }
    }

    // Starts, goals, waypoints.
    for (i, r) in sc.robots.iter().enumerate() {
        let color = robot_color(u32::try_from(i + 1).unwrap_or(u32::MAX));
        chart.draw_series(std::iter::once(Circle::new(
            (r.start[0], r.start[1]),
            7,
            color.stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(Cross::new(
            (r.goal[0], r.goal[1]),
            7,
            color.stroke_width(3),
        )))?;
    }
    for t in &sc.operator.tasks {
        let at = (t.waypoint[0], t.waypoint[1]);
        chart.draw_series(std::iter::once(TriangleMarker::new(at, 11, BLACK.filled())))?;
        chart.draw_series(std::iter::once(TriangleMarker::new(
            at,
            8,
            robot_color(t.robot).filled(),
        )))?;
    }
    if !run.has_rows() {
        note_centre(root, &chart, "no trace rows")?;
    }

    let entries =
        fit_legend(robot_entries, extras, legend_capacity(legend_area.dim_in_pixel().1), "robots");
    draw_legend(&legend_area, &entries)
}

/// Fig. 6/9: distances to the obstacles each robot comes near.
fn draw_obstacle_distances(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
    let sc = run.scenario;
    let d = sc.control.safety_distance;
    let (lo, hi) = (0.0, 3.0 * d);
    // (robot, obstacle index, series) for every pair that comes within 2 D.
    let mut pairs = Vec::new();
    for &robot in run.by_robot.keys() {
        let mut nth = 0;
        for (k, o) in sc.obstacles.iter().enumerate() {
            let series = run.series(robot, |r| (r.x - o.position[0]).hypot(r.y - o.position[1]));
            let near = series.iter().any(|&(_, dist)| usable(dist) && dist < 2.0 * d);
            if near {
                pairs.push((robot, k, nth, series));
                nth += 1;
            }
        }
    }
    const DASHES: [Option<(i32, i32)>; 4] = [None, Some((12, 6)), Some((3, 4)), Some((22, 5))];
    let closest = |series: &[(f64, f64)]| {
        series
            .iter()
            .copied()
            .filter(|p| usable(p.0) && usable(p.1))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let pair_entries: Vec<Entry> = pairs
        .iter()
        .map(|(robot, k, nth, series)| {
            let p = sc.obstacles[*k].position;
            let min = closest(series)
                .map_or(String::new(), |(_, dist)| format!(", min {} m", fmt_num(dist)));
            Entry::new(
                format!(
                    "robot {robot} \u{2013} obstacle ({}, {}){min}",
                    fmt_num(p[0]),
                    fmt_num(p[1])
                ),
                Swatch::Line(robot_color(*robot).to_rgba(), 2, DASHES[nth % DASHES.len()]),
            )
        })
        .collect();
    let d_label = format!("safety distance D = {} m", fmt_num(d));
    let mut extras =
        vec![Entry::new(d_label.clone(), Swatch::Line(BLACK.to_rgba(), 2, Some((10, 6))))];
    let inside = |series: &[(f64, f64)]| closest(series).filter(|p| p.1 < 0.99 * d);
    if pairs.iter().any(|(_, _, _, series)| inside(series).is_some()) {
        extras.push(Entry::new("closest approach inside D", Swatch::Dot(OBSTACLE_COLOR)));
    }
    let legend_w = legend_width(root, pair_entries.iter().chain(&extras).map(|e| e.label.clone()));
    let title =
        format!("Distance to nearby obstacles \u{2014} scenario \u{201c}{}\u{201d}", sc.name);
    let (chart_area, legend_area) = layout(root, &title, legend_w)?;
    let (t0, t1) = run.t_range;
    let mut chart = chart_builder(&chart_area, Y_LABEL_AREA).build_cartesian_2d(t0..t1, lo..hi)?;
    draw_mesh(&mut chart, "time t [s]", "distance to obstacle centre [m]", 10)?;

    draw_line(&mut chart, &[(t0, d), (t1, d)], BLACK.stroke_width(2), Some((10, 6)))?;
    let style = font(NOTE_SIZE).pos(Pos::new(HPos::Right, VPos::Bottom));
    chart_text(root, &chart, (t1, d), (-8, -5), &d_label, style)?;

    for (robot, _, nth, series) in &pairs {
        for part in clip_y(series, lo, hi) {
            draw_line(
                &mut chart,
                &part,
                robot_color(*robot).stroke_width(2),
                DASHES[nth % DASHES.len()],
            )?;
        }
    }
    // Mark the closest approach of each pair that goes clearly inside D.
    for (robot, _, _, series) in &pairs {
        if let Some((t, dist)) = inside(series) {
            chart.draw_series(std::iter::once(Circle::new(
                (t, dist),
                5,
                robot_color(*robot).filled(),
            )))?;
        }
    }
    if !run.has_rows() {
        note_centre(root, &chart, "no trace rows")?;
    } else if pairs.is_empty() {
        note_centre(
            root,
            &chart,
            &format!("no robot came within 2 D = {} m of an obstacle", fmt_num(2.0 * d)),
        )?;
    }
    let entries =
        fit_legend(pair_entries, extras, legend_capacity(legend_area.dim_in_pixel().1), "pairs");
    draw_legend(&legend_area, &entries)
}

/// Fig. 7/10: decision information against the threshold, with the episodes.
fn draw_decision_info(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
    let sc = run.scenario;
    let mut z = (f64::INFINITY, f64::NEG_INFINITY);
    let mut th = (f64::INFINITY, f64::NEG_INFINITY);
    for row in run.by_robot.values().flatten() {
        if usable(row.decision_info) {
            z = (z.0.min(row.decision_info), z.1.max(row.decision_info));
        }
        if usable(row.threshold) {
            th = (th.0.min(row.threshold), th.1.max(row.threshold));
        }
    }
    let has_threshold = th.0 <= th.1;
    let constant_threshold = has_threshold && th.1 - th.0 <= 1e-9 * th.1.abs().max(1.0);
    let mut hi = [z.1, th.1, 0.0].into_iter().filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if has_threshold && th.1 > 0.0 && z.1 > 10.0 * th.1 {
        hi = 10.0 * th.1; // a runaway Z must not flatten the interesting part
    }
    let hi = if hi > 0.0 { hi * 1.08 } else { 1.0 };
    let lo = if z.0 < 0.0 { (z.0 - 0.04 * (hi - z.0)).max(-hi) } else { 0.0 };
    let (lo, hi) = sane_range(lo, hi);

    let robot_entries: Vec<Entry> = run
        .by_robot
        .keys()
        .map(|&r| Entry::new(format!("robot {r}"), Swatch::Line(robot_color(r).to_rgba(), 2, None)))
        .collect();
    let th_label = if constant_threshold {
        format!("threshold \u{03b6} = {} m", fmt_num(th.1))
    } else {
        "threshold \u{03b6} (per robot)".to_string()
    };
    let th_color = if constant_threshold { BLACK } else { GUIDE_COLOR };
    let mut extras = Vec::new();
    if has_threshold {
        extras
            .push(Entry::new(th_label.clone(), Swatch::Line(th_color.to_rgba(), 2, Some((10, 6)))));
    }
    if !run.episodes.is_empty() {
        extras.push(Entry::new("intervention request (on)", Swatch::Vertical(GUIDE_COLOR)));
        extras.push(Entry::new(
            "human task: applied \u{2192} off",
            Swatch::Shade(GUIDE_COLOR.mix(0.2)),
        ));
    }
    let legend_w = legend_width(root, robot_entries.iter().chain(&extras).map(|e| e.label.clone()));
    let title = format!("HDDM decision information \u{2014} scenario \u{201c}{}\u{201d}", sc.name);
    let (chart_area, legend_area) = layout(root, &title, legend_w)?;
    let (t0, t1) = run.t_range;
    let mut chart = chart_builder(&chart_area, Y_LABEL_AREA).build_cartesian_2d(t0..t1, lo..hi)?;
    draw_mesh(&mut chart, "time t [s]", "decision information Z [m]", 10)?;

    // Episodes: shaded task spans, then request markers.
    let clamp_t = |t: f64| t.clamp(t0, t1);
    for ep in run.episodes.iter().filter(|e| usable(e.on)) {
        let start = ep.applied_at.filter(|t| usable(*t)).unwrap_or(ep.on);
        let end = ep.off.filter(|t| usable(*t)).unwrap_or(t1);
        let (a, b) = (clamp_t(start), clamp_t(end));
        if b > a {
            let shade = robot_color(ep.robot).mix(0.14).filled();
            chart.draw_series(std::iter::once(Rectangle::new([(a, lo), (b, hi)], shade)))?;
        }
    }
    let label_episodes = run.episodes.len() <= 12;
    for (i, ep) in
        run.episodes.iter().filter(|e| usable(e.on) && (t0..=t1).contains(&e.on)).enumerate()
    {
        let color = robot_color(ep.robot);
        draw_line(&mut chart, &[(ep.on, lo), (ep.on, hi)], color.stroke_width(2), Some((6, 4)))?;
        if label_episodes {
            let style = font(NOTE_SIZE).color(&color).pos(Pos::new(HPos::Left, VPos::Top));
            let off = ep
                .off
                .filter(|t| usable(*t))
                .map_or(String::new(), |t| format!(", off {} s", fmt_num(t)));
            let text = format!("robot {}: on {} s{off}", ep.robot, fmt_num(ep.on));
            chart_text(root, &chart, (ep.on, hi), (6, 6 + 22 * (i as i32 % 4)), &text, style)?;
        }
    }

    // Threshold.
    if constant_threshold {
        draw_line(&mut chart, &[(t0, th.1), (t1, th.1)], BLACK.stroke_width(2), Some((10, 6)))?;
        let style = font(NOTE_SIZE).pos(Pos::new(HPos::Left, VPos::Bottom));
        chart_text(root, &chart, (t0, th.1), (8, -5), &th_label, style)?;
    } else if has_threshold {
        for &robot in run.by_robot.keys() {
            for part in clip_y(&run.series(robot, |r| r.threshold), lo, hi) {
                draw_line(
                    &mut chart,
                    &part,
                    robot_color(robot).mix(0.8).stroke_width(1),
                    Some((10, 6)),
                )?;
            }
        }
    }

    // Decision information.
    for &robot in run.by_robot.keys() {
        for part in clip_y(&run.series(robot, |r| r.decision_info), lo, hi) {
            draw_line(&mut chart, &part, robot_color(robot).stroke_width(2), None)?;
        }
    }
    if !run.has_rows() {
        note_centre(root, &chart, "no trace rows")?;
    }
    let entries =
        fit_legend(robot_entries, extras, legend_capacity(legend_area.dim_in_pixel().1), "robots");
    draw_legend(&legend_area, &entries)
}

/// Fig. 11: the human-task indicator, one row per robot.
fn draw_intervention(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
    const PITCH: f64 = 1.5; // row spacing in indicator units: 1 high, 0.5 gap
    let sc = run.scenario;
    let n = run.robots.len().max(1);
    let top = (n - 1) as f64 * PITCH;
    let (lo, hi) = (-0.3, top + 1.3);
    let title = format!("Human intervention \u{2014} scenario \u{201c}{}\u{201d}", sc.name);
    let body = root.margin(TITLE_TOP, 0, 0, 0).titled(&title, bold(TITLE_SIZE))?;
    let label_w = {
        let widest = run.robots.last().map_or(1, |r| *r);
        body.estimate_text_size(&format!("robot {widest}"), &font(TICK_SIZE)).map_or(80, |(w, _)| w)
    };
    let y_area = label_w + 62;
    let mut chart =
        chart_builder(&body, y_area).build_cartesian_2d(run.t_range.0..run.t_range.1, lo..hi)?;
    draw_mesh(
        &mut chart,
        "time t [s]",
        "human task active (0 = off, 1 = on), one row per robot",
        0,
    )?;
    let (t0, t1) = run.t_range;

    // Row pixel height decides how many rows get a label, guides and times.
    let row_px = {
        let (_, a) = chart.backend_coord(&(t0, 0.0));
        let (_, b) = chart.backend_coord(&(t0, PITCH));
        (a - b).abs().max(1)
    };
    let label_every = ((TICK_SIZE as i32 + 4) / row_px + 1).max(1) as usize;
    let guides = row_px >= 14;
    let levels = row_px >= 40;
    let name_style = font(TICK_SIZE).pos(Pos::new(HPos::Right, VPos::Center));
    let level_style = font(NOTE_SIZE).color(&NOTE_COLOR).pos(Pos::new(HPos::Right, VPos::Center));
    let width = if n > 16 { 1 } else { 3 };
    for (i, &robot) in run.robots.iter().enumerate() {
        let base = (n - 1 - i) as f64 * PITCH;
        let color = robot_color(robot);
        if guides {
            for level in [0.0, 1.0] {
                draw_line(
                    &mut chart,
                    &[(t0, base + level), (t1, base + level)],
                    BOLD_GRID.stroke_width(1),
                    Some((3, 4)),
                )?;
            }
        }
        if levels {
            chart_text(root, &chart, (t0, base), (-8, 0), "0", level_style.clone())?;
            chart_text(root, &chart, (t0, base + 1.0), (-8, 0), "1", level_style.clone())?;
        }
        if i % label_every == 0 {
            let shift = if levels { -26 } else { -8 };
            chart_text(
                root,
                &chart,
                (t0, base + 0.5),
                (shift, 0),
                &format!("robot {robot}"),
                name_style.clone(),
            )?;
        }
        // Step line with points only where the indicator changes.
        let Some(rows) = run.by_robot.get(&robot) else {
            continue;
        };
        let level = |h: bool| base + if h { 1.0 } else { 0.0 };
        let mut points = Vec::new();
        let mut changes = Vec::new();
        let mut prev: Option<bool> = None;
        for row in rows {
            match prev {
                None => points.push((row.t, level(row.human))),
                Some(p) if p != row.human => {
                    points.push((row.t, level(p)));
                    points.push((row.t, level(row.human)));
                    changes.push((row.t, row.human));
                }
                Some(_) => {}
            }
            prev = Some(row.human);
        }
        if let (Some(last), Some(p)) = (rows.last(), prev) {
            points.push((last.t, level(p)));
        }
        if points.len() == 1 {
            points.push(points[0]);
        }
        draw_line(&mut chart, &points, color.stroke_width(width), None)?;
        // Times of the switches: "on" left of a rising edge, "off" right of a falling one.
        if levels && changes.len() <= 6 {
            for (t, on) in changes {
                let (text, offset, h) = if on {
                    (format!("on {} s", fmt_num(t)), (-6, -4), HPos::Right)
                } else {
                    (format!("off {} s", fmt_num(t)), (6, -4), HPos::Left)
                };
                let style = font(NOTE_SIZE).color(&color).pos(Pos::new(h, VPos::Bottom));
                chart_text(root, &chart, (t, base + 1.0), offset, &text, style)?;
            }
        }
    }
    if !run.has_rows() {
        note_centre(root, &chart, "no trace rows")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's scenario (deploy/scenarios/paper.toml).
    const PAPER: &str = include_str!("../../deploy/scenarios/paper.toml");

    fn paper() -> Scenario {
        Scenario::parse(PAPER, Path::new("test.toml")).expect("test scenario parses")
    }

    /// Velocity toward `goal` (saturated at 1 m/s) with the obstacles within D
    /// as constraints: the approach component to an active obstacle is removed,
    /// a small push restores D, and two blocking obstacles stop the robot
    /// (the paper's local minimum).
    fn avoid(sc: &Scenario, p: [f64; 2], goal: [f64; 2]) -> [f64; 2] {
        let d = sc.control.safety_distance;
        let g = [goal[0] - p[0], goal[1] - p[1]];
        let n = g[0].hypot(g[1]).max(1e-9);
        let mut v = [g[0] / n * n.min(1.0), g[1] / n * n.min(1.0)];
        let active: Vec<[f64; 2]> = sc
            .obstacles
            .iter()
            .filter_map(|o| {
                let r = [p[0] - o.position[0], p[1] - o.position[1]];
                let dist = r[0].hypot(r[1]);
                (dist < d).then(|| [r[0] / dist, r[1] / dist])
            })
            .collect();
        for _ in 0..3 {
            for u in &active {
                let along = v[0] * u[0] + v[1] * u[1];
                if along < 0.0 {
                    v = [v[0] - along * u[0], v[1] - along * u[1]];
                }
            }
        }
        if active.iter().any(|u| v[0] * u[0] + v[1] * u[1] < -1e-6) {
            v = [0.0, 0.0];
        }
        v
    }

    /// A crude but realistic run of `sc`: robot 2 gets stuck between the first
    /// two obstacles, its position error crosses 3 m, the human task sends it
    /// to its waypoint, then it carries on. Rows interleaved as in a live run.
    fn synthetic_run(sc: &Scenario) -> (Vec<TraceRow>, Vec<EpisodeSpan>) {
        let steps = sc.steps() as usize;
        let mut per_robot = Vec::new();
        let mut episodes = Vec::new();
        for (i, robot) in sc.robots.iter().enumerate() {
            let id = i as u32 + 1;
            let task = sc.human_task(id);
            let mut p = robot.start;
            let mut episode: Option<EpisodeSpan> = None;
            let len = swarm_runtime::scenario::distance(robot.start, robot.goal);
            let mut rows = Vec::with_capacity(steps);
            for k in 0..steps {
                let t = k as f64 * sc.dt;
                let s = (t * sc.preset_speed(robot)).min(len) / len;
                let preset = [
                    robot.start[0] + s * (robot.goal[0] - robot.start[0]),
                    robot.start[1] + s * (robot.goal[1] - robot.start[1]),
                ];
                let z = swarm_runtime::scenario::distance(p, preset);
                if task.is_some() && episode.is_none() && z > 3.0 {
                    episode =
                        Some(EpisodeSpan { robot: id, on: t, applied_at: Some(t), off: None });
                }
                let mut human = false;
                if let (Some(task), Some(ep)) = (task, episode.as_mut()) {
                    if ep.off.is_none()
                        && swarm_runtime::scenario::distance(p, task.waypoint) < task.eps
                    {
                        ep.off = Some(t);
                    }
                    human = ep.off.is_none();
                }
                let v = match task {
                    Some(task) if human => [task.waypoint[0] - p[0], task.waypoint[1] - p[1]],
                    _ => avoid(sc, p, robot.goal),
                };
                rows.push(TraceRow {
                    t,
                    robot: id,
                    x: p[0],
                    y: p[1],
                    vx: v[0],
                    vy: v[1],
                    decision_info: z,
                    threshold: 3.0,
                    human,
                });
                p = [p[0] + v[0] * sc.dt, p[1] + v[1] * sc.dt];
            }
            per_robot.push(rows);
            episodes.extend(episode);
        }
        let rows = (0..steps).flat_map(|k| per_robot.iter().map(move |r| r[k])).collect();
        (rows, episodes)
    }

    fn assert_pngs(paths: &[PathBuf], min_bytes: u64) {
        assert_eq!(paths.len(), 4);
        for (path, name) in
            paths.iter().zip([TRAJECTORIES, OBSTACLE_DISTANCES, DECISION_INFO, INTERVENTION])
        {
            assert_eq!(path.file_name().and_then(|n| n.to_str()), Some(name));
            let bytes = std::fs::read(path).expect("plot written");
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
            assert!(
                bytes.len() as u64 > min_bytes,
                "{} is only {} bytes",
                path.display(),
                bytes.len()
            );
        }
    }

    #[test]
    fn writes_four_readable_pngs() {
        let sc = paper();
        let (rows, episodes) = synthetic_run(&sc);
        assert_eq!(episodes.len(), 1, "robot 2 triggers once: {episodes:?}");
        let dir = tempfile::tempdir().unwrap();
        let paths = write_plots(dir.path(), &sc, &rows, &episodes).unwrap();
        assert_pngs(&paths, 20_000);
    }

    #[test]
    fn creates_the_folder() {
        let sc = paper();
        let (rows, episodes) = synthetic_run(&sc);
        let dir = tempfile::tempdir().unwrap();
        let nested = dir.path().join("a/b");
        let paths = write_plots(&nested, &sc, &rows[..300], &episodes).unwrap();
        assert!(paths.iter().all(|p| p.starts_with(&nested) && p.exists()));
    }

    #[test]
    fn empty_rows_still_write_plots() {
        let sc = paper();
        let dir = tempfile::tempdir().unwrap();
        let paths = write_plots(dir.path(), &sc, &[], &[]).unwrap();
        assert_pngs(&paths, 5_000);
    }

    #[test]
    fn nan_and_odd_values_do_not_panic() {
        let sc = paper();
        let (mut rows, mut episodes) = synthetic_run(&sc);
        for (i, row) in rows.iter_mut().enumerate() {
            match i % 7 {
                0 => row.x = f64::NAN,
                1 => row.decision_info = f64::NAN,
                2 => row.threshold = f64::INFINITY,
                3 => row.y = -1e300,
                4 if i % 5 == 0 => row.t = f64::NAN,
                _ => {}
            }
        }
        rows.push(TraceRow {
            t: 1.0,
            robot: 0,
            x: 5.0,
            y: 5.0,
            vx: 0.0,
            vy: 0.0,
            decision_info: 1.0,
            threshold: 3.0,
            human: true,
        });
        rows.push(TraceRow {
            t: 2.0,
            robot: u32::MAX,
            x: f64::NAN,
            y: 1.0,
            vx: 0.0,
            vy: 0.0,
            decision_info: -1e12,
            threshold: f64::NAN,
            human: false,
        });
        episodes.push(EpisodeSpan {
            robot: 7,
            on: f64::NAN,
            applied_at: Some(f64::INFINITY),
            off: None,
        });
        episodes.push(EpisodeSpan { robot: 3, on: 1e6, applied_at: None, off: Some(-5.0) });
        let dir = tempfile::tempdir().unwrap();
        let paths = write_plots(dir.path(), &sc, &rows, &episodes).unwrap();
        assert_pngs(&paths, 5_000);

        // Every value missing, single time stamp.
        let all_nan: Vec<TraceRow> = (1..=3)
            .map(|robot| TraceRow {
                t: 0.0,
                robot,
                x: f64::NAN,
                y: f64::NAN,
                vx: f64::NAN,
                vy: f64::NAN,
                decision_info: f64::NAN,
                threshold: f64::NAN,
                human: false,
            })
            .collect();
        let paths = write_plots(dir.path(), &sc, &all_nan, &[]).unwrap();
        assert_pngs(&paths, 5_000);
    }

    /// The paper's scenario with only its first robot, which gets the human task.
    fn one_robot() -> Scenario {
        let one = PAPER.replace(
            "[[robots]]\nstart = [8.78, 10.24]\ngoal = [24.0, 10.24]\npreset_speed = 1.0\n[[robots]]\nstart = [8.78, 4.0]\ngoal = [24.0, 4.0]\npreset_speed = 1.0\n",
            "",
        );
        let sc = Scenario::parse(&one.replace("robot = 2\n", "robot = 1\n"), Path::new("one.toml"))
            .unwrap();
        assert_eq!(sc.robots.len(), 1);
        sc
    }

    /// The paper's obstacles crossed by 64 robots, 0.29 m apart.
    fn sixty_four_robots() -> Scenario {
        let head = PAPER.split("[[robots]]").next().unwrap();
        let tail = &PAPER[PAPER.find("[hddm]").unwrap()..];
        let mut many = head.to_string();
        for i in 0..64 {
            let y = 0.5 + 0.29 * f64::from(i);
            many.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [29.0, {y}]\n"));
        }
        many.push_str(tail);
        let sc = Scenario::parse(&many, Path::new("many.toml")).unwrap();
        assert_eq!(sc.robots.len(), 64);
        sc
    }

    #[test]
    fn one_robot_and_sixty_four_robots() {
        let dir = tempfile::tempdir().unwrap();
        for sc in [one_robot(), sixty_four_robots()] {
            let (rows, episodes) = synthetic_run(&sc);
            assert_pngs(&write_plots(dir.path(), &sc, &rows, &episodes).unwrap(), 10_000);
        }
    }

    #[test]
    fn unwritable_path_is_an_error_naming_the_file() {
        let sc = paper();
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("file");
        std::fs::write(&blocker, b"not a folder").unwrap();
        let err = write_plots(&blocker, &sc, &[], &[]).unwrap_err();
        let PlotError::Write { path, .. } = &err;
        assert_eq!(path, &blocker);
        assert!(err.to_string().contains("file"), "{err}");
    }

    #[test]
    fn clip_y_cuts_at_the_bounds() {
        let pts = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, f64::NAN), (4.0, 0.5), (5.0, 0.5)];
        let parts = clip_y(&pts, -1.0, 1.0);
        assert_eq!(
            parts,
            vec![
                vec![(0.0, 0.0), (0.5, 1.0)],
                vec![(1.5, 1.0), (2.0, 0.0)],
                vec![(4.0, 0.5), (5.0, 0.5)]
            ]
        );
        assert!(clip_y(&[(0.0, 5.0), (1.0, 6.0)], 0.0, 1.0).is_empty());
        assert_eq!(clip_y(&[(0.0, 0.5), (1.0, 0.5)], 0.0, 1.0), vec![vec![(0.0, 0.5), (1.0, 0.5)]]);
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(fmt_num(13.0), "13");
        assert_eq!(fmt_num(10.5), "10.5");
        assert_eq!(fmt_num(8.784), "8.78");
        assert_eq!(fmt_num(-0.001), "0");
        assert_eq!(sane_range(2.0, 2.0), (1.5, 2.5));
        assert_eq!(sane_range(f64::NAN, 1.0), (0.0, 1.0));
    }

    /// Writes the plots of synthetic runs into `$TMPDIR/swarm-plots-demo/{paper,one,many,empty}`
    /// to look at: `cargo test -p swarm-deploy --lib plots::tests::demo_plots -- --ignored`.
    #[test]
    #[ignore = "writes files outside a temp dir; run by hand to look at the plots"]
    fn demo_plots() {
        let root = std::env::temp_dir().join("swarm-plots-demo");
        for (name, sc) in [("paper", paper()), ("one", one_robot()), ("many", sixty_four_robots())]
        {
            let (rows, episodes) = synthetic_run(&sc);
            let start = std::time::Instant::now();
            write_plots(&root.join(name), &sc, &rows, &episodes).unwrap();
            let elapsed = start.elapsed();
            assert!(elapsed.as_secs_f64() < 5.0, "plotting {name} took {elapsed:?}");
        }
        write_plots(&root.join("empty"), &paper(), &[], &[]).unwrap();
    }
}
