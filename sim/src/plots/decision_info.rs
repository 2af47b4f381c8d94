//! The decision-information figure (the paper's Fig. 7 and 10): the HDDM
//! decision information Z of each robot against the threshold, with the
//! intervention episodes (request markers, shaded human tasks).

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plots::kit::{
    DrawResult, Entry, GUIDE_COLOR, NOTE_SIZE, Root, Swatch, Y_LABEL_AREA, chart_builder,
    chart_text, clip_y, draw_legend, draw_line, draw_mesh, fit_legend, fmt_num, font, layout,
    legend_capacity, legend_width, note_centre, robot_color, sane_range, usable,
};
use crate::plots::run::Run;

/// Fig. 7/10: decision information against the threshold, with the episodes.
#[allow(clippy::too_many_lines, reason = "one figure drawn top to bottom")]
pub fn draw_decision_info(root: &Root<'_>, run: &Run<'_>) -> DrawResult {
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
