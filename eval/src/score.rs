//! Scoring: a trigger's alarms judged against the hindsight truth, and the
//! trials aggregated into the table and the trade-off curves.
//!
//! The detection rate is over stuck trials, the false-alarm rate over all
//! trials (a trial counts once however many false alarms it has), the
//! completion rate over all trials (subject reaches its goal in the run with
//! the trigger and the scripted operator). Percentiles interpolate linearly
//! between order statistics.

use swarm_station::TriggerKind;

use crate::study::{
    DWELLS, EvalReport, GroundTruth, Study, StudyConfig, SweepCurve, SweepPoint, THRESHOLD_FACTORS,
    TRIGGERS, TrialResult, TriggerSummary, Verdict,
};
use crate::variant;

/// Judges alarm times (episode `on`s or firing times) against the truth.
pub fn judge(truth: &GroundTruth, alarms: impl IntoIterator<Item = f64>) -> Verdict {
    let mut verdict = Verdict { false_alarm: false, delay: None };
    for t in alarms {
        match truth.onset {
            Some(onset) if t >= onset => {
                if verdict.delay.is_none() {
                    verdict.delay = Some(t - onset);
                }
            }
            _ => verdict.false_alarm = true,
        }
    }
    verdict
}
/// Linear-interpolation percentile of `values` (sorted in place); `q` in [0, 1].
pub fn percentile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let h = (values.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    Some(values[lo] + (h - lo as f64) * (values[hi] - values[lo]))
}
fn ratio(n: usize, d: usize) -> Option<f64> {
    (d > 0).then(|| n as f64 / d as f64)
}
struct Rates {
    false_alarm_rate: f64,
    detection_rate: Option<f64>,
    delay_p50: Option<f64>,
    delay_p90: Option<f64>,
}
fn rates(trials: &[TrialResult], verdict: impl Fn(&TrialResult) -> Verdict) -> Rates {
    let stuck = trials.iter().filter(|t| t.truth.stuck()).count();
    let false_alarms = trials.iter().filter(|t| verdict(t).false_alarm).count();
    let mut delays: Vec<f64> = trials.iter().filter_map(|t| verdict(t).delay).collect();
    Rates {
        false_alarm_rate: ratio(false_alarms, trials.len()).unwrap_or(0.0),
        detection_rate: ratio(delays.len(), stuck),
        delay_p50: percentile(&mut delays, 0.5),
        delay_p90: percentile(&mut delays, 0.9),
    }
}
/// Aggregates trials into the table and the sweep curves.
pub fn summarize(config: &StudyConfig, trials: Vec<TrialResult>) -> Study {
    let n = trials.len();
    let triggers = TRIGGERS
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let r = rates(&trials, |t| t.triggers[i].verdict);
            let mut goals: Vec<f64> =
                trials.iter().filter_map(|t| t.triggers[i].goal_reached_at).collect();
            TriggerSummary {
                trigger: spec.name.to_string(),
                detection_rate: r.detection_rate,
                false_alarm_rate: r.false_alarm_rate,
                delay_p50: r.delay_p50,
                delay_p90: r.delay_p90,
                completion_rate: ratio(goals.len(), n).unwrap_or(0.0),
                completion_time_p50: percentile(&mut goals, 0.5),
            }
        })
        .collect();
    let point = |parameter: f64, r: Rates| SweepPoint {
        parameter,
        false_alarm_rate: r.false_alarm_rate,
        detection_rate: r.detection_rate,
        delay_p50: r.delay_p50,
        delay_p90: r.delay_p90,
    };
    let dwell = variant::paper().baseline.dwell;
    let sweeps: Vec<SweepCurve> = TRIGGERS
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let baseline = spec.kind == TriggerKind::Baseline;
            let params: &[f64] = if baseline { &DWELLS } else { &THRESHOLD_FACTORS };
            SweepCurve {
                trigger: spec.name.to_string(),
                parameter: if baseline { "dwell_s" } else { "threshold_factor" },
                design: if baseline { dwell } else { 1.0 },
                points: params
                    .iter()
                    .enumerate()
                    .map(|(j, &p)| point(p, rates(&trials, |t| t.sweep[i][j])))
                    .collect(),
            }
        })
        .collect();
    let report = EvalReport {
        family: config.family.name().to_string(),
        trials: n as u32,
        seed: config.seed,
        stuck_trials: trials.iter().filter(|t| t.truth.stuck()).count() as u32,
        control_trials: trials.iter().filter(|t| t.kind.is_control()).count() as u32,
        no_intervention_completion_rate: ratio(
            trials.iter().filter(|t| t.truth.goal_reached_at.is_some()).count(),
            n,
        )
        .unwrap_or(0.0),
        triggers,
    };
    Study { report, sweeps, trials }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn judge_follows_the_definitions() {
        let never = GroundTruth { goal_reached_at: Some(20.0), rest: [24.0, 10.0], onset: None };
        assert_eq!(judge(&never, []), Verdict { false_alarm: false, delay: None });
        assert!(judge(&never, [5.0]).false_alarm);
        let stuck = GroundTruth { goal_reached_at: None, rest: [12.0, 9.0], onset: Some(6.0) };
        assert_eq!(judge(&stuck, [6.5, 9.0]), Verdict { false_alarm: false, delay: Some(0.5) });
        assert_eq!(judge(&stuck, [6.0]).delay, Some(0.0));
        assert_eq!(judge(&stuck, [5.0, 7.0]), Verdict { false_alarm: true, delay: Some(1.0) });
    }

    #[test]
    fn percentiles_interpolate() {
        assert_eq!(percentile(&mut [], 0.5), None);
        assert_eq!(percentile(&mut [3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert!((percentile(&mut [0.0, 10.0], 0.9).unwrap() - 9.0).abs() < 1e-12);
    }
}
