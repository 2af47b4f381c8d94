//! The drawing kit every figure of the project shares (the run plots and
//! the study plots): the embedded DejaVu Sans, the white canvas and its
//! PNG file, colours, chart layout with a title, axes and a legend panel,
//! and polylines that skip missing values.
//!
//! Fonts come from the `dejavu` crate, registered once per process, so no
//! system font library or font file is needed. Nothing here panics on odd
//! data: unusable values (NaN, infinite, |v| >= 1e9) break lines instead.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

/// Font family name under which the embedded DejaVu Sans is registered.
const FONT_FAMILY: &str = "DejaVu Sans";

/// Chart margin above the plotting area (px).
pub const MARGIN_TOP: u32 = 12;
/// Chart margin below the x labels (px).
pub const MARGIN_BOTTOM: u32 = 10;
/// Chart margin left of the y labels (px).
pub const MARGIN_LEFT: u32 = 10;
/// Chart margin right of the plotting area (px).
pub const MARGIN_RIGHT: u32 = 24;
/// Height of the x tick labels and axis title (px).
pub const X_LABEL_AREA: u32 = 62;
/// Width of the y tick labels and axis title (px).
pub const Y_LABEL_AREA: u32 = 86;

/// Space above a figure's title (px).
pub const TITLE_TOP: u32 = 8;
/// Font size of a figure's title (px).
pub const TITLE_SIZE: f64 = 28.0;
const AXIS_DESC_SIZE: f64 = 21.0;
/// Font size of tick labels (px).
pub const TICK_SIZE: f64 = 17.0;
const LEGEND_SIZE: f64 = 17.0;
/// Font size of notes on a chart (px).
pub const NOTE_SIZE: f64 = 16.0;
const LEGEND_LINE: i32 = 27;
const LEGEND_PAD: i32 = 10;
const SWATCH: i32 = 40;

/// Values at or beyond this magnitude are treated as missing.
const ABSURD: f64 = 1e9;

/// Ten colours that stay apart on white (tab10 with grey replaced by navy).
pub const PALETTE: [RGBColor; 10] = [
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
/// Obstacles and the neutral legend swatches.
pub const OBSTACLE_COLOR: RGBColor = RGBColor(70, 70, 70);
/// Guide lines (safety circles, request markers).
pub const GUIDE_COLOR: RGBColor = RGBColor(120, 120, 120);
/// Notes on a chart.
pub const NOTE_COLOR: RGBColor = RGBColor(90, 90, 90);
/// The major grid lines.
pub const BOLD_GRID: RGBColor = RGBColor(215, 215, 215);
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

/// A whole canvas or a part of it.
pub type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// What drawing returns: plotters' errors are boxed, their text is kept.
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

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

/// Draws one PNG of `size` px with `draw` on a white canvas and saves it at
/// `path`; registers the fonts first.
pub fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Root<'_>) -> DrawResult,
) -> Result<(), String> {
    register_fonts()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let result = (|| -> DrawResult {
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    })();
    result.map_err(|e| e.to_string())
}

/// DejaVu Sans at `size` px.
pub fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size))
}

/// DejaVu Sans Bold at `size` px.
pub fn bold(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size, FontStyle::Bold))
}

/// The colour of robot `robot` (ids cycle through [`PALETTE`]).
pub fn robot_color(robot: u32) -> RGBColor {
    // Robot 1 gets the first colour; a stray id 0 gets the last.
    PALETTE[(robot as usize + PALETTE.len() - 1) % PALETTE.len()]
}

/// Whether `v` can be drawn: finite and not absurdly large.
pub fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() < ABSURD
}

/// A number for people: at most two decimals, no trailing zeros.
pub fn fmt_num(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// A non-degenerate, finite range covering `lo..hi`.
pub fn sane_range(lo: f64, hi: f64) -> (f64, f64) {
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

/// Splits a polyline into the parts with usable points.
pub fn usable_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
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
pub fn clip_y(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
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
pub fn draw_line(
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
pub enum Swatch {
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

/// One line of a legend.
pub struct Entry {
    /// The text.
    pub label: String,
    /// What is drawn left of it.
    pub swatch: Swatch,
}

impl Entry {
    /// The entry `label` with `swatch`.
    pub fn new(label: impl Into<String>, swatch: Swatch) -> Self {
        Entry { label: label.into(), swatch }
    }
}

/// Width in px of a legend panel for these labels (0 for none).
pub fn legend_width(root: &Root<'_>, labels: impl Iterator<Item = String>) -> u32 {
    let style = font(LEGEND_SIZE);
    let widest = labels.map(|l| root.estimate_text_size(&l, &style).map_or(100, |(w, _)| w)).max();
    widest.map_or(0, |w| (w + (SWATCH + 3 * LEGEND_PAD) as u32 + MARGIN_RIGHT).clamp(180, 440))
}

/// How many legend lines fit in a panel of height `h`.
pub fn legend_capacity(h: u32) -> usize {
    let usable_h = h as i32 - MARGIN_TOP as i32 - 2 * LEGEND_PAD - X_LABEL_AREA as i32;
    (usable_h / LEGEND_LINE).max(1) as usize
}

/// `items` followed by `extras`, with items cut (and a "... more" line) to fit `capacity`.
pub fn fit_legend(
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
pub fn draw_legend(area: &Root<'_>, entries: &[Entry]) -> DrawResult {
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
pub fn layout<'a>(
    root: &Root<'a>,
    title: &str,
    legend_w: u32,
) -> Result<(Root<'a>, Root<'a>), Box<dyn std::error::Error>> {
    let body = root.margin(TITLE_TOP, 0, 0, 0).titled(title, bold(TITLE_SIZE))?;
    let (w, _) = body.dim_in_pixel();
    Ok(body.split_horizontally(w.saturating_sub(legend_w).max(200)))
}

/// A chart builder on `area` with the shared margins and a y label area
/// `y_label_area` px wide.
pub fn chart_builder<'a, 'b>(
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
pub fn draw_mesh(
    chart: &mut Chart<'_, '_>,
    x_desc: &str,
    y_desc: &str,
    y_labels: usize,
) -> DrawResult {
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
pub fn chart_text(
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
pub fn note_centre(root: &Root<'_>, chart: &Chart<'_, '_>, text: &str) -> DrawResult {
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let centre = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
    let style = font(22.0).color(&NOTE_COLOR).pos(Pos::new(HPos::Center, VPos::Center));
    chart_text(root, chart, centre, (0, 0), text, style)
}

/// `n + 1` points round the circle of radius `r` about `c`, closed.
pub fn circle_points(c: [f64; 2], r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
