//! The obstacle-distance figure (the paper's Fig. 6 and 9): the distance of
//! each robot to each obstacle it comes within 2 D of, against time, with
//! the line at the safety distance D and closest approaches inside D marked.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plots::kit::{
    DrawResult, Entry, NOTE_SIZE, OBSTACLE_COLOR, Root, Swatch, Y_LABEL_AREA, chart_builder,
    chart_text, clip_y, draw_legend, draw_line, draw_mesh, fit_legend, fmt_num, font, layout,
    legend_capacity, legend_width, note_centre, robot_color, usable,
};
use crate::plots::run::Run;

/// Fig. 6/9: distances to the obstacles each robot comes near.
#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
pub fn draw_obstacle_distances(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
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
