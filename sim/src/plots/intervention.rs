//! The intervention figure (the paper's Fig. 11): the human-task indicator
//! (0/1) of each robot against time, one row per robot.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plots::kit::{
    BOLD_GRID, DrawResult, NOTE_COLOR, NOTE_SIZE, Root, TICK_SIZE, TITLE_SIZE, TITLE_TOP, bold,
    chart_builder, chart_text, draw_line, draw_mesh, fmt_num, font, note_centre, robot_color,
};
use crate::plots::run::Run;

/// Fig. 11: the human-task indicator, one row per robot.
#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
pub fn draw_intervention(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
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
