//! What a study leaves in its folder: `eval.json` (and the same as
//! `summary.json`), `sweep.json`, `trials.csv`, the plots, and the markdown
//! table printed for people.

use std::fmt::Write as _;
use std::path::Path;

use swarm_runtime::json::write_json;

use crate::plots;
use crate::study::{EvalError, EvalReport, Study, TRIGGERS, TrialResult};

fn fmt_opt(x: Option<f64>, unit: &str) -> String {
    x.map_or_else(|| "-".to_string(), |x| format!("{x:.2}{unit}"))
}

fn fmt_rate(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |x| format!("{:.1}%", 100.0 * x))
}

/// The results table as markdown, with a line saying what was run.
pub fn markdown_table(report: &EvalReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "family {}, {} trials ({} stuck without intervention, {} controls), seed {}\n",
        report.family, report.trials, report.stuck_trials, report.control_trials, report.seed
    );
    s.push_str("| trigger | detection rate | false-alarm rate | delay p50 | delay p90 | completion rate | completion time p50 |\n");
    s.push_str("|---|---|---|---|---|---|---|\n");
    for t in &report.triggers {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            t.trigger,
            fmt_rate(t.detection_rate),
            fmt_rate(Some(t.false_alarm_rate)),
            fmt_opt(t.delay_p50, " s"),
            fmt_opt(t.delay_p90, " s"),
            fmt_rate(Some(t.completion_rate)),
            fmt_opt(t.completion_time_p50, " s"),
        );
    }
    let _ = writeln!(
        s,
        "| (no intervention) | - | - | - | - | {} | - |",
        fmt_rate(Some(report.no_intervention_completion_rate))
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
         stuck,onset,rest_x,rest_y,goal_no_intervention",
    );
    for t in &TRIGGERS {
        let n = t.name;
        let _ = write!(s, ",{n}_episodes,{n}_first_on,{n}_false_alarm,{n}_delay,{n}_goal");
    }
    s.push('\n');
    for t in trials {
        let p = &t.params;
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
            t.truth.stuck(),
            csv_opt(t.truth.onset),
            t.truth.rest[0],
            t.truth.rest[1],
            csv_opt(t.truth.goal_reached_at),
        );
        for r in &t.triggers {
            let _ = write!(
                s,
                ",{},{},{},{},{}",
                r.episodes.len(),
                csv_opt(r.episodes.first().copied()),
                r.verdict.false_alarm,
                csv_opt(r.verdict.delay),
                csv_opt(r.goal_reached_at)
            );
        }
        s.push('\n');
    }
    s
}

/// Writes `eval.json` (and the same as `summary.json`, the run-folder
/// convention), `sweep.json`, `trials.csv` and the plots into `dir`.
pub fn write_outputs(dir: &Path, study: &Study, plots: bool) -> Result<(), EvalError> {
    write_json(&dir.join("eval.json"), &study.report).map_err(EvalError::Write)?;
    write_json(&dir.join("summary.json"), &study.report).map_err(EvalError::Write)?;
    write_json(&dir.join("sweep.json"), &study.sweeps).map_err(EvalError::Write)?;
    let csv = dir.join("trials.csv");
    std::fs::write(&csv, trials_csv(&study.trials)).map_err(io_err(&csv))?;
    if plots {
        plots::write_plots(dir, study)?;
    }
    Ok(())
}
