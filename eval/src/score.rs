//! Scoring: a trigger's alarms judged against the hindsight truth, and the
//! trials aggregated into the table and the trade-off curves.
//!
//! Only a trigger's *first* alarm is judged ([`judge`]): up to it the run
//! with the operator is the no-intervention counterfactual the truth comes
//! from (the operator acts only on alarms, and the robots' wind does not
//! share a random stream with the station's decision noise); after it the
//! run has left the counterfactual, so the later alarms are not judged but
//! counted as nuisance alarms. On a trial with the event the first alarm is a
//! true positive whenever it comes, its delay signed against the onset; no
//! alarm is a miss. On a trial without it any alarm is a false positive.
//!
//! The detection rate is over the trials with the event, the false-alarm
//! rate over the trials without it, the early rate over the detections, the
//! nuisance alarms and the completion rate (subject reaches its goal with the
//! trigger and the scripted operator) over all trials. Percentiles
//! interpolate linearly between order statistics.

use swarm_station::TriggerKind;

use crate::forecast::{ForecastCalibration, ForecastTally};
use crate::inference::{PairedTest, bootstrap_ci95, mcnemar, percentile};
use crate::study::{
    DWELLS, DelayAtFalseAlarms, EvalReport, EventRates, FALSE_ALARM_RATES, FORECAST_NOISE,
    LatenessRates, NEEDS_HELP_LATENESS, NeedsHelpCount, Outcome, RateIntervals, SCHEMA_VERSION,
    SecondTrapSummary, StudyConfig, SweepCurve, SweepPoint, THRESHOLD_FACTORS, TRIGGERS,
    TrialResult, TriggerSummary, TriggerTrial, Verdict, robot_time_lost,
};
use crate::variant;

/// Judges alarm times (episode `on`s, oldest first) against an event with
/// `onset` (`None` = the trial has no such event).
pub fn judge(onset: Option<f64>, alarms: &[f64]) -> Verdict {
    let nuisance = alarms.len().saturating_sub(1) as u32;
    let (outcome, delay) = match (onset, alarms.first()) {
        (Some(onset), Some(&t)) => (Outcome::TruePositive, Some(t - onset)),
        (Some(_), None) => (Outcome::Missed, None),
        (None, Some(_)) => (Outcome::FalsePositive, None),
        (None, None) => (Outcome::TrueNegative, None),
    };
    Verdict { outcome, delay, nuisance }
}
fn ratio(n: usize, d: usize) -> Option<f64> {
    (d > 0).then(|| n as f64 / d as f64)
}
/// Rates of the verdicts of one trigger against one event, one per trial.
pub fn rates(verdicts: impl IntoIterator<Item = Verdict>) -> EventRates {
    let mut count = [0usize; 4];
    let mut delays = Vec::new();
    for v in verdicts {
        count[v.outcome as usize] += 1;
        delays.extend(v.delay);
    }
    let [tp, fp, missed, tn] = count;
    let early = delays.iter().filter(|&&d| d < 0.0).count();
    EventRates {
        detection_rate: ratio(tp, tp + missed),
        false_alarm_rate: ratio(fp, fp + tn),
        early_rate: ratio(early, delays.len()),
        delay_p10: percentile(&mut delays, 0.1),
        delay_p50: percentile(&mut delays, 0.5),
        delay_p90: percentile(&mut delays, 0.9),
    }
}
/// The 95 % percentile-bootstrap intervals of the detection rate, the
/// false-alarm rate and the median signed delay of `verdicts` (one per
/// trial), resampling trials; each rate from its own stream of `seed`.
pub fn rate_intervals(verdicts: &[Verdict], seed: u64) -> RateIntervals {
    let ci = |k: u64, stat: fn(&EventRates) -> Option<f64>| {
        bootstrap_ci95(verdicts, seed ^ (k << 32), |v| stat(&rates(v.iter().copied())))
    };
    RateIntervals {
        detection_rate_ci95: ci(1, |r| r.detection_rate),
        false_alarm_rate_ci95: ci(2, |r| r.false_alarm_rate),
        delay_p50_ci95: ci(3, |r| r.delay_p50),
    }
}
/// The summary of trigger `name`'s closed-loop runs, one per trial with
/// its trial, in a study seeded with `seed` (which seeds its intervals).
pub fn trigger_summary(
    name: &str,
    runs: &[(&TrialResult, &TriggerTrial)],
    seed: u64,
) -> TriggerSummary {
    let n = runs.len();
    let mut goals: Vec<f64> = runs.iter().filter_map(|(_, r)| r.goal_reached_at).collect();
    let nuisance: u32 = runs.iter().map(|(_, r)| r.verdict.nuisance).sum();
    let verdicts: Vec<Verdict> = runs.iter().map(|(_, r)| r.verdict).collect();
    let trap = rates(verdicts.iter().copied());
    let count = |o: Outcome| verdicts.iter().filter(|v| v.outcome == o).count();
    let alarmed = count(Outcome::TruePositive) + count(Outcome::FalsePositive);
    let alarms = alarmed + nuisance as usize;
    let robot_hours = runs.iter().map(|(t, _)| t.horizon).sum::<f64>() / 3600.0;
    TriggerSummary {
        trigger: name.to_string(),
        trap,
        intervals: rate_intervals(&verdicts, seed),
        ppv: ratio(count(Outcome::TruePositive), alarmed),
        alarms_per_robot_hour: if robot_hours > 0.0 { alarms as f64 / robot_hours } else { 0.0 },
        needs_help: NEEDS_HELP_LATENESS
            .iter()
            .enumerate()
            .map(|(k, &lateness_s)| LatenessRates {
                lateness_s,
                rates: rates(runs.iter().map(|(_, r)| r.needs_help[k])),
            })
            .collect(),
        nuisance_alarms_per_trial: ratio(nuisance as usize, n).unwrap_or(0.0),
        completion_rate: ratio(goals.len(), n).unwrap_or(0.0),
        completion_time_p50: percentile(&mut goals, 0.5),
        robot_time_lost_s: robot_time_lost(runs.iter().map(|(t, r)| (*t, r.goal_reached_at))),
    }
}
/// Mixed into the study seed for the second trap's bootstrap streams.
const SECOND_TRAP_STREAM: u64 = 0x7365_636f_6e64_5f63;

/// Trigger `i`'s verdicts on the second trap over the trials that judged
/// it, in a study seeded with `seed`.
fn second_trap(trials: &[TrialResult], i: usize, seed: u64) -> SecondTrapSummary {
    let verdicts: Vec<Verdict> = trials.iter().filter_map(|t| t.triggers[i].second_trap).collect();
    let traps = trials
        .iter()
        .filter(|t| t.triggers[i].second_trap.is_some())
        .filter(|t| t.second_truth.is_some_and(|s| s.stuck()))
        .count();
    SecondTrapSummary {
        trigger: TRIGGERS[i].name.to_string(),
        judged: verdicts.len() as u32,
        traps: traps as u32,
        rates: rates(verdicts.iter().copied()),
        intervals: rate_intervals(&verdicts, seed ^ SECOND_TRAP_STREAM ^ i as u64),
    }
}
/// Aggregates trials into the table and the sweep curves.
pub fn summarize(config: &StudyConfig, trials: &[TrialResult]) -> (EvalReport, Vec<SweepCurve>) {
    let n = trials.len();
    let triggers = TRIGGERS
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let runs: Vec<_> = trials.iter().map(|t| (t, &t.triggers[i])).collect();
            trigger_summary(spec.name, &runs, config.seed ^ i as u64)
        })
        .collect();
    let dwell = variant::paper().baseline.dwell;
    let sweeps: Vec<SweepCurve> = TRIGGERS
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let baseline = spec.kind == TriggerKind::Baseline;
            let params: &[f64] = if baseline { &DWELLS } else { &THRESHOLD_FACTORS };
            let points: Vec<SweepPoint> = params
                .iter()
                .enumerate()
                .map(|(j, &parameter)| SweepPoint {
                    parameter,
                    rates: rates(trials.iter().map(|t| t.sweep[i][j])),
                })
                .collect();
            SweepCurve {
                trigger: spec.name.to_string(),
                parameter: if baseline { "dwell_s" } else { "threshold_factor" },
                design: if baseline { dwell } else { 1.0 },
                delay_at_false_alarms: FALSE_ALARM_RATES
                    .iter()
                    .map(|&rate| DelayAtFalseAlarms { rate, delay_p50: delay_at(&points, rate) })
                    .collect(),
                points,
            }
        })
        .collect();
    let count = |f: &dyn Fn(&TrialResult) -> bool| trials.iter().filter(|t| f(t)).count();
    let report = EvalReport {
        schema_version: SCHEMA_VERSION,
        family: config.family.name().to_string(),
        trials: n as u32,
        seed: config.seed,
        condition: config.condition,
        stuck_trials: count(&|t| t.truth.stuck()) as u32,
        control_trials: count(&|t| t.kind.is_control()) as u32,
        needs_help_trials: NEEDS_HELP_LATENESS
            .iter()
            .map(|&l| NeedsHelpCount {
                lateness_s: l,
                trials: count(&|t| t.truth.needs_help(l).is_some()) as u32,
            })
            .collect(),
        no_intervention_completion_rate: ratio(count(&|t| t.truth.goal_reached_at.is_some()), n)
            .unwrap_or(0.0),
        no_intervention_robot_time_lost_s: robot_time_lost(
            trials.iter().map(|t| (t, t.truth.goal_reached_at)),
        ),
        triggers,
        second_trap: (0..TRIGGERS.len()).map(|i| second_trap(trials, i, config.seed)).collect(),
        forecast: forecast_calibration(trials, config.seed),
        paired: paired_tests(trials),
    };
    (report, sweeps)
}

/// The median delay where the sweep's false-alarm rate is `rate`,
/// interpolated linearly between the two neighbouring points of the curve
/// (ordered by false-alarm rate); `None` outside the rates it spans.
pub fn delay_at(points: &[SweepPoint], rate: f64) -> Option<f64> {
    let mut known: Vec<(f64, f64)> =
        points.iter().filter_map(|p| p.rates.false_alarm_rate.zip(p.rates.delay_p50)).collect();
    known.sort_by(|a, b| a.0.total_cmp(&b.0));
    known.windows(2).find_map(|w| {
        let ((f0, d0), (f1, d1)) = (w[0], w[1]);
        if !(f0..=f1).contains(&rate) {
            return None;
        }
        Some(if f1 > f0 { d0 + (rate - f0) / (f1 - f0) * (d1 - d0) } else { d0.min(d1) })
    })
}

/// McNemar's test of every pair of triggers on the trap.
fn paired_tests(trials: &[TrialResult]) -> Vec<PairedTest> {
    let right: Vec<Vec<bool>> = (0..TRIGGERS.len())
        .map(|i| {
            trials
                .iter()
                .map(|t| {
                    matches!(
                        t.triggers[i].verdict.outcome,
                        Outcome::TruePositive | Outcome::TrueNegative
                    )
                })
                .collect()
        })
        .collect();
    let mut out = Vec::new();
    for a in 0..TRIGGERS.len() {
        for b in a + 1..TRIGGERS.len() {
            out.push(mcnemar((TRIGGERS[a].name, &right[a]), (TRIGGERS[b].name, &right[b])));
        }
    }
    out
}

/// Mixed into the study seed for the forecast's bootstrap streams.
const FORECAST_BOOTSTRAP_STREAM: u64 = 0x666f_7265_6361_7374;

/// The forecast's calibration over `trials` of a study seeded with `seed`,
/// per decision noise and wind.
fn forecast_calibration(trials: &[TrialResult], seed: u64) -> Vec<ForecastCalibration> {
    let mut out = Vec::with_capacity(4);
    for (run, noise) in [0.0, FORECAST_NOISE].into_iter().enumerate() {
        for (windy, wind) in [(false, "calm"), (true, "windy")] {
            let tallies: Vec<ForecastTally> = trials
                .iter()
                .filter(|t| (t.params.wind > 0.0) == windy)
                .map(|t| t.forecast[run])
                .collect();
            let stream = seed ^ FORECAST_BOOTSTRAP_STREAM ^ out.len() as u64;
            let condition = format!("decision noise {noise}, {wind}");
            out.push(ForecastCalibration::of(condition, &tallies, stream));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRAP: Option<f64> = Some(6.0);

    #[test]
    fn the_delay_at_a_false_alarm_rate_is_interpolated_along_the_sweep() {
        let point = |parameter, fa, delay| SweepPoint {
            parameter,
            rates: EventRates {
                false_alarm_rate: Some(fa),
                delay_p50: Some(delay),
                ..rates(std::iter::empty())
            },
        };
        // A higher threshold: fewer false alarms, later detections.
        let curve = [point(0.5, 0.2, 1.0), point(1.0, 0.1, 2.0), point(2.0, 0.0, 4.0)];
        assert_eq!(delay_at(&curve, 0.05), Some(3.0));
        assert_eq!(delay_at(&curve, 0.1), Some(2.0));
        assert_eq!(delay_at(&curve, 0.15), Some(1.5));
        assert_eq!(delay_at(&curve, 0.3), None, "beyond the sweep");
    }

    /// An HDDM alarm 1 s before the capture, while the robot still creeps
    /// into the trap, is the detection. The old scoring made it a false alarm
    /// *and* the trial a miss (`false_alarm: true, delay: None`).
    #[test]
    fn an_early_alarm_on_a_trap_is_a_detection_with_a_negative_delay() {
        let v = judge(TRAP, &[5.0]);
        assert_eq!(v, Verdict { outcome: Outcome::TruePositive, delay: Some(-1.0), nuisance: 0 });
        let r = rates([v]);
        assert_eq!(
            (r.detection_rate, r.false_alarm_rate, r.early_rate),
            (Some(1.0), None, Some(1.0))
        );
    }

    /// A baseline alarm at 5.5 s, a rescue, and the rule firing again at 9 s
    /// while the rescued robot crawls round the obstacle: the first alarm is
    /// the detection and the re-alarm a nuisance. The old scoring counted
    /// the re-alarm as the detection (`delay: Some(3.0)`) and the first
    /// alarm as a false alarm.
    #[test]
    fn a_re_alarm_after_a_rescue_is_a_nuisance_not_the_detection() {
        let v = judge(TRAP, &[5.5, 9.0, 9.6]);
        assert_eq!(v, Verdict { outcome: Outcome::TruePositive, delay: Some(-0.5), nuisance: 2 });
        // Only the first alarm decides, however late the others come.
        assert_eq!(judge(TRAP, &[6.5, 7.0]).delay, Some(0.5));
    }

    /// On a control every alarm is false, but the trial counts one false
    /// positive; the rest are nuisance alarms.
    #[test]
    fn alarms_on_a_control_are_one_false_positive() {
        let v = judge(None, &[3.0, 8.0]);
        assert_eq!(v, Verdict { outcome: Outcome::FalsePositive, delay: None, nuisance: 1 });
        assert_eq!(judge(None, &[]).outcome, Outcome::TrueNegative);
        assert_eq!(judge(TRAP, &[]).outcome, Outcome::Missed);
    }

    /// Detection over the trials with the event, false alarms over the
    /// trials without it (the old rate was over all trials).
    #[test]
    fn rates_have_the_right_denominators() {
        let r = rates([
            judge(TRAP, &[7.0]),
            judge(TRAP, &[4.0]),
            judge(TRAP, &[]),
            judge(None, &[2.0]),
            judge(None, &[]),
            judge(None, &[]),
            judge(None, &[]),
        ]);
        assert_eq!(r.detection_rate, Some(2.0 / 3.0));
        assert_eq!(r.false_alarm_rate, Some(0.25));
        assert_eq!(r.early_rate, Some(0.5));
        assert_eq!(r.delay_p50, Some(-0.5));
    }

    #[test]
    fn percentiles_interpolate() {
        assert_eq!(percentile(&mut [], 0.5), None);
        assert_eq!(percentile(&mut [3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert!((percentile(&mut [0.0, 10.0], 0.9).unwrap() - 9.0).abs() < 1e-12);
    }
}
