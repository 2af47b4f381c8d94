//! The trajectory figure (the paper's Fig. 5 and 8): the paths in the plane
//! with obstacles to scale, safety circles, starts, goals, the parts driven
//! under a human task and the task waypoints, on equal axes.

use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plots::kit::{
    DrawResult, Entry, GUIDE_COLOR, MARGIN_BOTTOM, MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP,
    NOTE_COLOR, NOTE_SIZE, OBSTACLE_COLOR, Root, Swatch, X_LABEL_AREA, Y_LABEL_AREA, chart_builder,
    chart_text, circle_points, draw_legend, draw_line, draw_mesh, fit_legend, fmt_num, font,
    layout, legend_capacity, legend_width, note_centre, robot_color, sane_range, usable,
    usable_runs,
};
use crate::plots::run::Run;
use crate::record::TraceRow;

/// Fig. 5/8: the plane.
#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
pub fn draw_trajectories(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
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

    let ((x0, x1), (y0, y1), scale) = equal_axes(run, &chart_area);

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

/// The axes of the plane: everything drawn, with a margin, widened to equal
/// aspect on `chart_area`; returns the x and y ranges and the metres per pixel.
fn equal_axes(run: &Run<'_>, chart_area: &Root<'_>) -> ((f64, f64), (f64, f64), f64) {
    let sc = run.scenario;
    let d = sc.control.safety_distance;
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
    ((x0, x1), (y0, y1), scale)
}
