//! The plots of a study, drawn with `plotters` and the embedded DejaVu Sans
//! (registered by `swarm_sim::plots::kit`; no system font library is needed):
//!
//! - `delay_histograms.png`: one panel per trigger, the signed delays of the
//!   first alarms on the trap trials against the capture (negative = before
//!   it), with the onset, the p50 and the p90 marked;
//! - `tradeoff.png`: the speed-accuracy trade-off as the HDDM threshold
//!   (0.5-2 times the designed zeta) or the baseline's dwell time is swept:
//!   false-alarm rate (left) and miss rate (right) against the median signed
//!   delay,
//!   each curve's scenario setting (the study table's row) ringed;
//! - `rules.png`: the offline rule grid on the report trials, per family its
//!   front in each plane: detection rate (left) and median signed delay
//!   (right) against the false-alarm rate (the grid points no other point
//!   beats in both), each family's 5 % operating point (chosen
//!   on the design trials) ringed, with whiskers of its 95 % bootstrap
//!   intervals over the report trials in both coordinates (only there: on
//!   every front point the eight families' whiskers would hide the fronts);
//! - `forecast_reliability.png`: the intervention forecast's reliability
//!   diagram, one panel per lead H: per condition of the forecast's
//!   calibration, the share of forecasts whose passage came within H against
//!   their mean P(within H), binned in tenths; on the diagonal is calibrated.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use swarm_sim::plots::kit::{DrawResult, PALETTE, Root, font, render};

use crate::rules::{FamilyReport, RuleReport};
use crate::runner::Study;
use crate::study::{DWELLS, EvalError, EventRates, SweepCurve, TRIGGERS};

/// File name of the delay histograms.
pub const DELAY_HISTOGRAMS: &str = "delay_histograms.png";
/// File name of the trade-off plot.
pub const TRADEOFF: &str = "tradeoff.png";
/// File name of the rule grid's fronts.
pub const RULE_FRONTS: &str = "rules.png";
/// File name of the forecast's reliability diagram.
pub const FORECAST_RELIABILITY: &str = "forecast_reliability.png";
/// Bins with fewer forecasts than this are left off the reliability
/// diagram: their share is noise.
const RELIABILITY_MIN_JUDGED: u64 = 20;

/// One colour per trigger of [`TRIGGERS`], from the run plots' palette.
const COLORS: [RGBColor; 5] = [PALETTE[0], PALETTE[1], PALETTE[2], PALETTE[4], PALETTE[3]];

/// Draws one plot of `size` px into `path`.
fn plot(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Root<'_>) -> DrawResult,
) -> Result<(), EvalError> {
    render(path, size, draw)
        .map_err(|message| EvalError::Plot { path: path.to_path_buf(), message })
}

/// Draws `text` as the title above the rest of `root`, which it returns.
fn titled<'a>(
    root: &Root<'a>,
    text: String,
    size: f64,
) -> Result<Root<'a>, Box<dyn std::error::Error>> {
    let (title, body) = root.split_vertically(56);
    title.draw(&Text::new(text, (20, 14), font(size)))?;
    Ok(body)
}

/// Writes the plots into `dir`.
pub fn write_plots(dir: &Path, study: &Study, rules: &RuleReport) -> Result<(), EvalError> {
    plot(&dir.join(DELAY_HISTOGRAMS), (1400, 1000), |root| draw_histograms(root, study))?;
    plot(&dir.join(TRADEOFF), (1600, 800), |root| draw_tradeoff(root, study))?;
    plot(&dir.join(RULE_FRONTS), (1600, 800), |root| draw_rule_fronts(root, study, rules))?;
    plot(&dir.join(FORECAST_RELIABILITY), (1600, 800), |root| draw_reliability(root, study))
}

#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
fn draw_histograms(root: &Root<'_>, study: &Study) -> DrawResult {
    let r = &study.report;
    let title = format!(
        "First alarm against the trap's capture ({} traps of {} trials, family {}, seed {})",
        r.stuck_trials, r.trials, r.family, r.seed
    );
    let body = titled(root, title, 28.0)?;
    let delays: Vec<Vec<f64>> = (0..TRIGGERS.len())
        .map(|i| study.trials.iter().filter_map(|t| t.triggers[i].verdict.delay).collect())
        .collect();
    // A shared axis from 1.8 times the lowest p10 to 1.8 times the largest
    // p90: a few extreme alarms would squash every histogram; a note counts
    // them instead.
    let rows = &study.report.triggers;
    let x_max = rows.iter().filter_map(|t| t.trap.delay_p90).fold(0.0_f64, f64::max).max(0.6) * 1.8;
    let x_min = rows.iter().filter_map(|t| t.trap.delay_p10).fold(0.0_f64, f64::min) * 1.8;
    let bins = 46usize;
    let width = (x_max - x_min) / bins as f64;
    let inside = |x: f64| (x_min..x_max).contains(&x);
    let counts: Vec<Vec<u32>> = delays
        .iter()
        .map(|d| {
            let mut c = vec![0u32; bins];
            for &x in d.iter().filter(|&&x| inside(x)) {
                c[(((x - x_min) / width) as usize).min(bins - 1)] += 1;
            }
            c
        })
        .collect();
    for (i, area) in body.split_evenly((2, 2)).iter().enumerate() {
        let row = &study.report.triggers[i];
        let y_max = counts[i].iter().copied().max().unwrap_or(0).max(1) as f64 * 1.25;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{}: {} detections ({}), false alarms {}",
                    row.trigger,
                    delays[i].len(),
                    row.trap
                        .detection_rate
                        .map_or("-".into(), |r| format!("{:.1}% of traps", 100.0 * r)),
                    row.trap.false_alarm_rate.map_or("-".into(), |r| format!("{:.1}%", 100.0 * r)),
                ),
                font(22.0),
            )
            .margin(14)
            .x_label_area_size(52)
            .y_label_area_size(70)
            .build_cartesian_2d(x_min..x_max, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("first alarm minus capture time (s)")
            .y_desc("trap trials per bin")
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let color = COLORS[i];
        chart.draw_series(counts[i].iter().enumerate().filter(|&(_, &c)| c > 0).map(
            |(b, &c)| {
                let x0 = x_min + b as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], color.mix(0.75).filled())
            },
        ))?;
        chart.draw_series(LineSeries::new([(0.0, 0.0), (0.0, y_max)], RGBColor(150, 150, 150)))?;
        for (q, label, dash, h) in
            [(row.trap.delay_p50, "p50", false, 0.95), (row.trap.delay_p90, "p90", true, 0.86)]
        {
            let Some(q) = q else { continue };
            let style = BLACK.stroke_width(2);
            if dash {
                chart.draw_series(DashedLineSeries::new(
                    [(q, 0.0), (q, y_max * h)],
                    8,
                    6,
                    style,
                ))?;
            } else {
                chart.draw_series(LineSeries::new([(q, 0.0), (q, y_max * h)], style))?;
            }
            chart.draw_series([Text::new(
                format!(" {label} {q:.2} s"),
                (q, y_max * h),
                font(16.0).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center)),
            )])?;
        }
        let beyond = delays[i].iter().filter(|&&x| !inside(x)).count();
        if beyond > 0 {
            let fold = |f: fn(f64, f64) -> f64| delays[i].iter().copied().reduce(f).unwrap_or(0.0);
            chart.draw_series([Text::new(
                format!(
                    "{beyond} outside {x_min:.1} to {x_max:.1} s (range {:.1} to {:.1} s)",
                    fold(f64::min),
                    fold(f64::max)
                ),
                (x_max * 0.98, y_max * 0.5),
                font(16.0).color(&BLACK).pos(Pos::new(HPos::Right, VPos::Center)),
            )])?;
        }
        if delays[i].is_empty() {
            chart.draw_series([Text::new(
                "no detections",
                (x_min + (x_max - x_min) * 0.4, y_max * 0.5),
                font(20.0),
            )])?;
        }
    }
    Ok(())
}

fn curve_color(curve: &SweepCurve) -> RGBColor {
    let i = TRIGGERS.iter().position(|t| t.name == curve.trigger).unwrap_or(0);
    COLORS[i % COLORS.len()]
}

fn param_label(curve: &SweepCurve, p: f64) -> String {
    if curve.parameter == "dwell_s" { format!("{p} s") } else { format!("x{p}") }
}

#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
fn draw_tradeoff(root: &Root<'_>, study: &Study) -> DrawResult {
    let title = format!(
        "Speed-accuracy trade-off: HDDM threshold x0.5-x2 of the designed zeta, baseline dwell {}-{} s ({} trials, seed {})",
        DWELLS[0],
        DWELLS[DWELLS.len() - 1],
        study.report.trials,
        study.report.seed
    );
    let body = titled(root, title, 24.0)?;
    let panels = body.split_evenly((1, 2));
    let points = |c: &SweepCurve, miss: bool| -> Vec<(f64, f64, f64)> {
        c.points
            .iter()
            .filter_map(|p| {
                let r = &p.rates;
                let y = if miss { 1.0 - r.detection_rate? } else { r.false_alarm_rate? };
                Some((r.delay_p50?, 100.0 * y, p.parameter))
            })
            .collect()
    };
    let medians = || {
        study
            .sweeps
            .iter()
            .flat_map(|c| c.points.iter().filter_map(|p| p.rates.delay_p50))
            .chain(study.report.triggers.iter().filter_map(|t| t.trap.delay_p50))
    };
    let x_max = medians().fold(0.0_f64, f64::max).max(0.5) * 1.12;
    let x_min = medians().fold(0.0_f64, f64::min) * 1.12;
    for (panel, miss) in panels.iter().zip([false, true]) {
        let y_max = study
            .sweeps
            .iter()
            .flat_map(|c| points(c, miss))
            .map(|p| p.1)
            .chain(study.report.triggers.iter().map(|t| {
                let r = &t.trap;
                100.0
                    * if miss {
                        1.0 - r.detection_rate.unwrap_or(0.0)
                    } else {
                        r.false_alarm_rate.unwrap_or(0.0)
                    }
            }))
            .fold(0.0_f64, f64::max)
            .max(5.0)
            * 1.12;
        let mut chart = ChartBuilder::on(panel)
            .caption(
                if miss { "Missed traps against delay" } else { "False alarms against delay" },
                font(24.0),
            )
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(76)
            .build_cartesian_2d(x_min..x_max, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("median first alarm minus capture time (s)")
            .y_desc(if miss {
                "miss rate (% of trap trials)"
            } else {
                "false-alarm rate (% of trials without a trap)"
            })
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for curve in &study.sweeps {
            let color = curve_color(curve);
            let pts = points(curve, miss);
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(3),
                ))?
                .label(format!(
                    "{} ({})",
                    curve.trigger,
                    if curve.parameter == "dwell_s" { "dwell swept" } else { "threshold swept" }
                ))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 30, y)], color.stroke_width(3))
                });
            chart.draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 5, color.filled())))?;
            // Ring the scenario's own setting and label the ends and it.
            for (k, p) in pts.iter().enumerate() {
                let design = (p.2 - curve.design).abs() < 1e-12;
                if design {
                    chart.draw_series([Circle::new((p.0, p.1), 10, color.stroke_width(2))])?;
                }
                if design || k == 0 || k + 1 == pts.len() {
                    chart.draw_series([Text::new(
                        param_label(curve, p.2),
                        (p.0, p.1),
                        font(16.0).color(&color).pos(Pos::new(HPos::Left, VPos::Bottom)),
                    )])?;
                }
            }
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("ringed: the scenario's own setting (the table's row)")
            .legend(|(x, y)| Circle::new((x + 15, y), 8, BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(if miss {
                SeriesLabelPosition::MiddleRight
            } else {
                SeriesLabelPosition::UpperRight
            })
            .label_font(font(16.0))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// False-alarm rates (%) beyond this are left off the fronts: no one runs a
/// trigger there, and the region people compare rules in stays readable.
const FRONT_FA_LIMIT: f64 = 25.0;

/// A family's front in one panel's plane on the report trials, as
/// `(false-alarm %, y)` in false-alarm order up to [`FRONT_FA_LIMIT`]: the
/// grid points no other point beats in both the false-alarm rate and `y`
/// (detection, higher is better; or median delay, lower is better).
fn front(family: &FamilyReport, delay: bool) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = family
        .points
        .iter()
        .filter_map(|p| point_of(&p.report))
        .filter(|p| p.0 <= FRONT_FA_LIMIT)
        .map(|p| (p.0, if delay { -p.2 } else { p.1 }))
        .collect();
    let beaten =
        |p: &(f64, f64)| pts.iter().any(|q| q.0 <= p.0 && q.1 >= p.1 && (q.0 < p.0 || q.1 > p.1));
    let mut front: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| !beaten(p))
        .map(|&(fa, y)| (fa, if delay { -y } else { y }))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    front.dedup();
    front
}
/// `(false-alarm %, detection %, delay p50)` of `r`, if it has all three.
fn point_of(r: &EventRates) -> Option<(f64, f64, f64)> {
    Some((100.0 * r.false_alarm_rate?, 100.0 * r.detection_rate?, r.delay_p50?))
}

#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
fn draw_rule_fronts(root: &Root<'_>, study: &Study, rules: &RuleReport) -> DrawResult {
    let title = format!(
        "Rule grid on the no-intervention runs: fronts up to {FRONT_FA_LIMIT} % false alarms on {} report trials, 5 % points chosen on {} design trials (seed {})",
        rules.report_trials, rules.design_trials, study.report.seed
    );
    let body = titled(root, title, 22.0)?;
    let panels = body.split_evenly((1, 2));
    let fronts = |delay: bool| -> Vec<Vec<(f64, f64)>> {
        rules.families.iter().map(|f| front(f, delay)).collect()
    };
    let (detections, delays) = (fronts(false), fronts(true));
    let d_max = delays.iter().flatten().map(|p| p.1).fold(0.5_f64, f64::max) * 1.1;
    let d_min = delays.iter().flatten().map(|p| p.1).fold(0.0_f64, f64::min) * 1.1;
    let fa_max =
        detections.iter().chain(&delays).flatten().map(|p| p.0).fold(10.0_f64, f64::max) * 1.05;
    let det_min = detections.iter().flatten().map(|p| p.1).fold(100.0_f64, f64::min);
    let det_floor = ((det_min - 5.0) / 10.0).floor().max(0.0) * 10.0;
    for (panel, delay) in panels.iter().zip([false, true]) {
        let y = if delay { d_min..d_max } else { det_floor..101.0 };
        let mut chart = ChartBuilder::on(panel)
            .caption(
                if delay {
                    "Median delay against false alarms"
                } else {
                    "Detection against false alarms"
                },
                font(24.0),
            )
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..fa_max, y)?;
        chart
            .configure_mesh()
            .x_desc("false-alarm rate (% of report trials without a trap)")
            .y_desc(if delay {
                "median first alarm minus capture time (s)"
            } else {
                "detection rate (% of report trap trials)"
            })
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let panel_fronts = if delay { &delays } else { &detections };
        for (k, (family, pts)) in rules.families.iter().zip(panel_fronts).enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let xy = |p: &(f64, f64, f64)| (p.0, if delay { p.2 } else { p.1 });
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(3)))?
                .label(family.family)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 30, y)], color.stroke_width(3))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
            let at_5 = family.operating.get(1);
            let ringed = at_5.and_then(|o| o.report).as_ref().and_then(point_of);
            if let Some(p) = ringed {
                let (x, y) = xy(&p);
                chart.draw_series([Circle::new((x, y), 10, color.stroke_width(2))])?;
                let ci = at_5.and_then(|o| o.report_ci95);
                let y_ci = ci.and_then(|c| {
                    if delay {
                        c.delay_p50_ci95
                    } else {
                        c.detection_rate_ci95.map(|r| r.map(|v| 100.0 * v))
                    }
                });
                let x_ci = ci.and_then(|c| c.false_alarm_rate_ci95).map(|r| r.map(|v| 100.0 * v));
                let style = color.mix(0.8).stroke_width(2);
                let whiskers = x_ci
                    .map(|[lo, hi]| ([(lo, y), (hi, y)], [(0, -6), (0, 6)]))
                    .into_iter()
                    .chain(y_ci.map(|[lo, hi]| ([(x, lo), (x, hi)], [(-6, 0), (6, 0)])));
                for (ends, cap) in whiskers {
                    chart.draw_series([PathElement::new(ends, style)])?;
                    // Caps in pixels at both ends, so a whisker does not read as a front.
                    chart.draw_series(
                        ends.map(|at| EmptyElement::at(at) + PathElement::new(cap, style)),
                    )?;
                }
            }
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("ringed: the 5 % operating point (design trials), whiskers its 95 % intervals")
            .legend(|(x, y)| Circle::new((x + 15, y), 8, BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(if delay {
                SeriesLabelPosition::UpperRight
            } else {
                SeriesLabelPosition::LowerRight
            })
            .label_font(font(16.0))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

fn draw_reliability(root: &Root<'_>, study: &Study) -> DrawResult {
    let r = &study.report;
    let title = format!(
        "Intervention forecast along the no-intervention runs: reliability of P(within H) ({} trials, seed {}; bins of at least {RELIABILITY_MIN_JUDGED} forecasts)",
        r.trials, r.seed
    );
    let body = titled(root, title, 22.0)?;
    let leads = r.forecast.first().map_or(0, |c| c.reliability.len());
    for (k, panel) in body.split_evenly((1, leads.max(1))).iter().enumerate().take(leads) {
        let lead = r.forecast[0].reliability[k].lead_s;
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("P(threshold crossed within {lead} s)"), font(24.0))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("mean forecast probability in the bin")
            .y_desc("observed share crossed within H")
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.5).stroke_width(1)))?
            .label("calibrated")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 30, y)], BLACK.mix(0.5)));
        for (i, c) in r.forecast.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = c.reliability[k]
                .bins
                .iter()
                .filter(|b| b.judged >= RELIABILITY_MIN_JUDGED)
                .filter_map(|b| Some((b.mean_forecast?, b.observed?)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(3)))?
                .label(c.condition.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 30, y)], color.stroke_width(3))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(font(16.0))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}
