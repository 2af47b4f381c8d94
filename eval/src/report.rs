//! What a study leaves in its folder: `eval.json` (and the same as
//! `summary.json`), `sweep.json`, `trials.csv`, the plots, and the markdown
//! table printed for people.

use std::fmt::Write as _;
use std::path::Path;

use swarm_runtime::json::write_json;

use crate::plots;
use crate::rules::RuleReport;
use crate::runner::Study;
use crate::study::{
    Condition, EvalError, EvalReport, EventRates, NEEDS_HELP_LATENESS, RateIntervals, ReactionTime,
    SweepCurve, TRIGGERS, TrialResult, TriggerSummary,
};
use crate::variant::Family;

fn fmt_opt(x: Option<f64>, unit: &str) -> String {
    x.map_or_else(|| "-".to_string(), |x| format!("{x:.2}{unit}"))
}

fn fmt_rate(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |x| format!("{:.1}%", 100.0 * x))
}

/// An interval, of a rate (in %) or of a delay (in s).
/// Detection, false alarms and median delay, each with its interval.
fn with_intervals(r: &EventRates, c: &RateIntervals) -> [String; 3] {
    [
        format!("{} [{}]", fmt_rate(r.detection_rate), fmt_ci(c.detection_rate_ci95, true)),
        format!("{} [{}]", fmt_rate(r.false_alarm_rate), fmt_ci(c.false_alarm_rate_ci95, true)),
        format!("{} [{}]", fmt_opt(r.delay_p50, " s"), fmt_ci(c.delay_p50_ci95, false)),
    ]
}

fn fmt_ci(c: Option<[f64; 2]>, rate: bool) -> String {
    match c {
        Some([lo, hi]) if rate => format!("{:.1}-{:.1}%", 100.0 * lo, 100.0 * hi),
        // Delays are signed: "to", so -1.92 to -1.64 s does not read as a dash.
        Some([lo, hi]) => format!("{lo:.2} to {hi:.2} s"),
        None => "-".to_string(),
    }
}

/// What every trial ran under, in words.
fn condition_line(c: &Condition) -> String {
    let gusts = c.gust_sigma.map_or_else(
        || "each variant's own gusts".to_string(),
        |g| format!("gusts {g} m/s (tau {} s)", c.gust_tau),
    );
    let operator = match c.reaction {
        ReactionTime::Instant => "an operator answering on the next step".to_string(),
        ReactionTime::LogNormal { median_s, sigma } => format!(
            "an operator answering after a log-normal reaction time (median {median_s} s, sigma {sigma})"
        ),
    };
    let hysteresis = if c.avoidance_hysteresis > 0.0 {
        format!(", obstacle rows with {} m hysteresis", c.avoidance_hysteresis)
    } else {
        String::new()
    };
    format!("{gusts}, position noise {} m, {operator}{hysteresis}", c.position_noise)
}

/// The results tables as markdown (the trap, then needs-help at each
/// lateness), with a line saying what was run.
pub fn markdown_table(report: &EvalReport, sweeps: &[SweepCurve]) -> String {
    let mut s = String::new();
    let negatives = report.trials - report.stuck_trials;
    let _ = writeln!(
        s,
        "family {}, {} trials ({} traps without intervention, {} controls), seed {}; {}\n",
        report.family,
        report.trials,
        report.stuck_trials,
        report.control_trials,
        report.seed,
        condition_line(&report.condition)
    );
    let _ = writeln!(
        s,
        "Trap (first alarm judged; false alarms over the {negatives} trials without a trap){}:\n",
        if report.family == Family::HeadOn.name() {
            "; in this family the trap is needing help at 5 s: failing, or arriving more than 5 s after the subject alone, from when it first falls 5 s behind it"
        } else {
            ""
        }
    );
    closed_loop_table(&mut s, &report.triggers);
    let _ = writeln!(
        s,
        "| (no intervention) | - | - | - | - | - | - | - | {} | - | {} |",
        fmt_rate(Some(report.no_intervention_completion_rate)),
        fmt_opt(report.no_intervention_robot_time_lost_s, " s")
    );
    s.push_str("\nNeeds help (a trap, or arriving more than L later than the same robot with no obstacles and no other robot): detection / false alarms / delay p50\n\n| trigger |");
    for c in &report.needs_help_trials {
        let _ = write!(s, " L = {} s ({} trials) |", c.lateness_s, c.trials);
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(report.needs_help_trials.len()));
    s.push('\n');
    for t in &report.triggers {
        let _ = write!(s, "| {} |", t.trigger);
        for l in &t.needs_help {
            let r = &l.rates;
            let _ = write!(
                s,
                " {} / {} / {} |",
                fmt_rate(r.detection_rate),
                fmt_rate(r.false_alarm_rate),
                fmt_opt(r.delay_p50, " s")
            );
        }
        s.push('\n');
    }
    second_trap_table(&mut s, report);
    workload_table(&mut s, report, sweeps);
    forecast_table(&mut s, report);
    s
}

/// The closed-loop table's header and one row per trigger (the trap, the
/// nuisance alarms, completion and robot-time lost).
fn closed_loop_table<'a>(s: &mut String, triggers: impl IntoIterator<Item = &'a TriggerSummary>) {
    s.push_str("| trigger | detection rate | false-alarm rate | early | delay p10 | delay p50 | delay p90 | nuisance alarms / trial | completion rate | completion time p50 | robot-time lost / trial |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for t in triggers {
        let r = &t.trap;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} |",
            t.trigger,
            fmt_rate(r.detection_rate),
            fmt_rate(r.false_alarm_rate),
            fmt_rate(r.early_rate),
            fmt_opt(r.delay_p10, " s"),
            fmt_opt(r.delay_p50, " s"),
            fmt_opt(r.delay_p90, " s"),
            t.nuisance_alarms_per_trial,
            fmt_rate(Some(t.completion_rate)),
            fmt_opt(t.completion_time_p50, " s"),
            fmt_opt(t.robot_time_lost_s, " s"),
        );
    }
}

/// Per trigger, the first trap beside the second (family `two-traps`);
/// nothing when no trial judged a second trap.
fn second_trap_table(s: &mut String, report: &EvalReport) {
    if report.second_trap.iter().all(|t| t.judged == 0) {
        return;
    }
    s.push_str("\nTwo traps (the preset re-timed after each rescue): the first trap is the table's above; the second is judged on the trials whose run completed the first trap's task, by the first alarm after that rescue against the no-intervention run from the rescue's waypoint:\n\n");
    s.push_str("| trigger | first: detection / delay p50 | second: judged (traps) | detection [95%] | false alarms [95%] | delay p50 [95%] |\n");
    s.push_str("|---|---|---|---|---|---|\n");
    for (first, second) in report.triggers.iter().zip(&report.second_trap) {
        let (r, c) = (&second.rates, &second.intervals);
        let _ = writeln!(
            s,
            "| {} | {} / {} | {} ({}) | {} |",
            first.trigger,
            fmt_rate(first.trap.detection_rate),
            fmt_opt(first.trap.delay_p50, " s"),
            second.judged,
            second.traps,
            with_intervals(r, c).join(" | "),
        );
    }
}

/// Bootstrap intervals, predictive value and workload per trigger, and
/// McNemar's tests between them.
fn workload_table(s: &mut String, report: &EvalReport, sweeps: &[SweepCurve]) {
    s.push_str("\nTrap, 95% bootstrap intervals over trials, positive predictive value of a first alarm, and every alarm per robot-hour (the operator's workload):\n\n");
    s.push_str("| trigger | detection | false alarms | delay p50 | PPV | alarms / robot-hour |\n");
    s.push_str("|---|---|---|---|---|---|\n");
    for t in &report.triggers {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} |",
            t.trigger,
            fmt_ci(t.intervals.detection_rate_ci95, true),
            fmt_ci(t.intervals.false_alarm_rate_ci95, true),
            fmt_ci(t.intervals.delay_p50_ci95, false),
            fmt_rate(t.ppv),
            t.alarms_per_robot_hour,
        );
    }
    s.push_str("\nMedian delay at a false-alarm rate of 1 / 5 / 10%, interpolated along each sweep (- where the sweep does not reach it):\n\n| trigger | swept | delay |\n|---|---|---|\n");
    for c in sweeps {
        let at: Vec<String> =
            c.delay_at_false_alarms.iter().map(|d| fmt_opt(d.delay_p50, " s")).collect();
        let _ = writeln!(s, "| {} | {} | {} |", c.trigger, c.parameter, at.join(" / "));
    }
    s.push_str("\nMcNemar's exact test on the trap (right: the first alarm detects a trap, or no alarm without one):\n\n| triggers | only the first right | only the second right | p |\n|---|---|---|---|\n");
    for p in &report.paired {
        let _ =
            writeln!(s, "| {} vs {} | {} | {} | {:.2e} |", p.a, p.b, p.a_only, p.b_only, p.p_value);
    }
}

/// The forecast's calibration, one row per condition.
fn forecast_table(s: &mut String, report: &EvalReport) {
    s.push_str("\nIntervention forecast along the no-intervention runs ([p10, p90] coverage, target 80 %, with its 95% bootstrap interval resampling trials (a run's forecasts are autocorrelated, so not the binomial one), per median-ETA band 0-2 / 2-5 / 5-10 / 10-60 s; the passages below p10 / to p50 / to p90 / beyond, target 10 / 40 / 40 / 10 %; Brier score of P(within 5 s) against the naive distance / drift, and its skill):\n\n");
    s.push_str("| condition | forecasts | coverage [95%] (judged) | by lead | below p50 | PIT | Brier 5 s | naive | skill |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for c in &report.forecast {
        let by_lead: Vec<String> = c.coverage_by_lead.iter().map(|b| fmt_rate(b.share)).collect();
        let pit: Vec<String> = c.pit.iter().map(|b| fmt_rate(b.share)).collect();
        let b = &c.brier[0];
        let _ = writeln!(
            s,
            "| {} | {} | {} [{}] ({}) | {} | {} | {} | {} | {} | {} |",
            c.condition,
            c.forecasts,
            fmt_rate(c.coverage.share),
            fmt_ci(c.coverage.ci95, true),
            c.coverage.judged,
            by_lead.join(" / "),
            fmt_rate(c.below_median.share),
            pit.join(" / "),
            fmt_opt(b.brier, ""),
            fmt_opt(b.naive_brier, ""),
            fmt_opt(b.skill, ""),
        );
    }
}

/// The offline rule grid as markdown: each family's operating point at
/// 1 / 5 / 10 % false alarms chosen on the design trials, its rates on the
/// report trials, and the hypothesis.
pub fn rules_table(rules: &RuleReport) -> String {
    let mut s = format!(
        "\nRule grid on the no-intervention runs: operating points chosen on {} design trials, rates on {} report trials (detection / false alarms / delay p50, each with its 95% bootstrap interval over the report trials; - where no grid point stays within the rate on the design trials):\n\n",
        rules.design_trials, rules.report_trials
    );
    s.push_str(
        "| rule | grid points | Pareto front | at 1 % | at 5 % | at 10 % | parameters at 5 % |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|\n");
    for f in &rules.families {
        let cells: Vec<String> = f
            .operating
            .iter()
            .map(|o| {
                let (Some(r), Some(c)) = (o.report, o.report_ci95) else { return "-".to_string() };
                with_intervals(&r, &c).join(" / ")
            })
            .collect();
        let at_5 = f.operating.get(1).and_then(|o| o.parameters.as_ref()).map_or_else(
            || "-".to_string(),
            |p| {
                f.parameter_names
                    .iter()
                    .zip(p)
                    .map(|(n, v)| format!("{n} {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        );
        let front = f.points.iter().filter(|p| p.pareto).count();
        let _ = writeln!(
            s,
            "| {} | {} | {front} | {} | {at_5} |",
            f.family,
            f.points.len(),
            cells.join(" | ")
        );
    }
    let closed: Vec<&TriggerSummary> = rules
        .families
        .iter()
        .flat_map(|f| f.operating.iter().filter_map(|o| o.closed_loop.as_ref()))
        .collect();
    if !closed.is_empty() {
        let _ = writeln!(
            s,
            "\nEach rule closed loop at its 5 % point, with the scripted operator, on the {} report trials (the trap's rates are those above: up to the first alarm the run is the no-intervention one):\n",
            rules.report_trials
        );
        closed_loop_table(&mut s, closed);
    }
    let h = &rules.hypothesis;
    let verdict = match h.holds {
        Some(true) => "holds",
        Some(false) => "does not hold",
        None => {
            "cannot be tested (the HDDM or every speed rule lacks a 5 % point, or detects nothing there)"
        }
    };
    let _ = writeln!(
        s,
        "\nHypothesis (report trials, 5 % false alarms): the HDDM's median delay ({}) is below the best speed rule's ({}: {}): {verdict}.",
        fmt_opt(h.hddm_delay_p50, " s"),
        h.best_speed_rule.unwrap_or("-"),
        fmt_opt(h.best_speed_rule_delay_p50, " s"),
    );
    s
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    move |source| EvalError::Io { path: path.to_path_buf(), source }
}

fn csv_opt(x: Option<f64>) -> String {
    x.map_or_else(String::new, |x| format!("{x}"))
}

/// The per-trial table `trials.csv`.
pub fn trials_csv(trials: &[TrialResult]) -> String {
    let mut s = String::from(
        "trial,kind,seed,spacing,center_x,center_y,tilt,offset,preset_speed,design_sigma,threshold,wind,\
         reaction_delay,stuck,onset,rest_x,rest_y,radius,goal_no_intervention,goal_no_obstacles,\
         second_onset",
    );
    for t in &TRIGGERS {
        let n = t.name;
        let _ = write!(s, ",{n}_episodes,{n}_first_on,{n}_outcome,{n}_delay,{n}_goal,{n}_second");
        for l in NEEDS_HELP_LATENESS {
            let _ = write!(s, ",{n}_help_{l}s");
        }
    }
    s.push('\n');
    for t in trials {
        let p = &t.params;
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            t.index,
            t.kind.name(),
            t.seed,
            p.spacing,
            p.center[0],
            p.center[1],
            p.tilt,
            p.offset,
            p.preset_speed,
            p.design_sigma,
            t.threshold,
            p.wind,
            t.reaction_delay,
            t.truth.stuck(),
            csv_opt(t.truth.onset),
            t.truth.rest[0],
            t.truth.rest[1],
            t.truth.radius,
            csv_opt(t.truth.goal_reached_at),
            csv_opt(t.truth.reference_goal_at),
            // The second trap's onset, from its counterfactual's start.
            csv_opt(t.second_truth.and_then(|s| s.onset)),
        );
        for r in &t.triggers {
            let _ = write!(
                s,
                ",{},{},{},{},{},{}",
                r.episodes.len(),
                csv_opt(r.episodes.first().copied()),
                r.verdict.outcome.name(),
                csv_opt(r.verdict.delay),
                csv_opt(r.goal_reached_at),
                r.second_trap.map_or("", |v| v.outcome.name()),
            );
            for v in &r.needs_help {
                let _ = write!(s, ",{}", v.outcome.name());
            }
        }
        s.push('\n');
    }
    s
}

/// Writes `eval.json` (and the same as `summary.json`, the run-folder
/// convention), `sweep.json`, `rules.json` (`rules`, the grid of the
/// study's trials), `trials.csv` and the plots into `dir`.
pub fn write_outputs(dir: &Path, study: &Study, plots: bool) -> Result<(), EvalError> {
    let rules = &study.rules;
    write_json(&dir.join("eval.json"), &study.report).map_err(EvalError::Write)?;
    write_json(&dir.join("rules.json"), rules).map_err(EvalError::Write)?;
    write_json(&dir.join("summary.json"), &study.report).map_err(EvalError::Write)?;
    write_json(&dir.join("sweep.json"), &study.sweeps).map_err(EvalError::Write)?;
    let csv = dir.join("trials.csv");
    std::fs::write(&csv, trials_csv(&study.trials)).map_err(io_err(&csv))?;
    if plots {
        plots::write_plots(dir, study, rules)?;
    }
    Ok(())
}
