//! The study's vocabulary: the triggers it compares and the sweeps, what one
//! trial produced (its hindsight ground truth and each trigger's verdict),
//! the aggregated table and curves, and the study's errors. Plain data,
//! serialized as it is into `eval.json` and `sweep.json`.

use serde::Serialize;
use swarm_runtime::scenario::distance;
use swarm_sim::lockstep::SimError;
use swarm_station::TriggerKind;
use swarm_station::threshold::ThresholdError;

use crate::variant::{Family, VariantKind, VariantParams};

/// The subject is stuck once within this distance (m) of where it finally rests.
pub const ONSET_RADIUS: f64 = 0.01;
/// Threshold factors of the HDDM sweep (times the designed zeta).
pub const THRESHOLD_FACTORS: [f64; 9] = [0.5, 0.625, 0.75, 0.875, 1.0, 1.25, 1.5, 1.75, 2.0];
/// Dwell times of the baseline sweep (s); the paper scenario's is 0.5 s.
pub const DWELLS: [f64; 9] = [0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0];
/// One trigger of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriggerSpec {
    /// Name in tables and `eval.json`.
    pub name: &'static str,
    /// The station's rule.
    pub kind: TriggerKind,
    /// Decision noise of the HDDM accumulator (m/sqrt(s)).
    pub sigma_noise: f64,
}
/// The triggers every study reports, in table order.
pub const TRIGGERS: [TriggerSpec; 4] = [
    TriggerSpec { name: "hddm", kind: TriggerKind::Hddm, sigma_noise: 0.0 },
    TriggerSpec { name: "hddm-0.1", kind: TriggerKind::Hddm, sigma_noise: 0.1 },
    TriggerSpec { name: "hddm-0.5", kind: TriggerKind::Hddm, sigma_noise: 0.5 },
    TriggerSpec { name: "baseline", kind: TriggerKind::Baseline, sigma_noise: 0.0 },
];
/// Why a study could not run or be written.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A simulation failed.
    #[error("trial {trial}: {source}")]
    Sim {
        /// Trial number.
        trial: u32,
        /// The failure.
        source: SimError,
    },
    /// No error cost gives the swept threshold.
    #[error("trial {trial}: no error cost c2 designs a threshold of {target:.4} m: {source}")]
    Sweep {
        /// Trial number.
        trial: u32,
        /// The wanted threshold (m).
        target: f64,
        /// Why.
        source: ThresholdError,
    },
    /// Bad study parameters.
    #[error("{0}")]
    BadInput(String),
    /// Writing a JSON output failed (the error names the file).
    #[error(transparent)]
    Write(std::io::Error),
    /// Writing outputs failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A plot failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
/// The hindsight ground truth of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundTruth {
    /// When the subject reached its goal without intervention.
    pub goal_reached_at: Option<f64>,
    /// Where it was at the end of the counterfactual.
    pub rest: [f64; 2],
    /// When it became stuck; `None` = never stuck.
    pub onset: Option<f64>,
}

impl GroundTruth {
    /// Whether the trial is stuck.
    pub fn stuck(&self) -> bool {
        self.onset.is_some()
    }

    /// The ground truth of a counterfactual trajectory `(t, position)`,
    /// oldest first, whose goal was reached at `goal_reached_at`.
    pub fn from_track(track: &[(f64, [f64; 2])], goal_reached_at: Option<f64>) -> Self {
        let rest = track.last().map_or([f64::NAN; 2], |&(_, p)| p);
        let onset = match goal_reached_at {
            Some(_) => None,
            None => {
                track.iter().find(|&&(_, p)| distance(p, rest) <= ONSET_RADIUS).map(|&(t, _)| t)
            }
        };
        Self { goal_reached_at, rest, onset }
    }
}
/// How a trigger's alarms on one trial are judged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    /// Some alarm on a never-stuck trial, or before the onset.
    pub false_alarm: bool,
    /// Delay (s) of the first alarm at or after the onset.
    pub delay: Option<f64>,
}
/// One trigger on one trial, with the scripted operator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriggerTrial {
    /// Episode `on` times of the subject.
    pub episodes: Vec<f64>,
    /// The judgement.
    pub verdict: Verdict,
    /// When the subject reached its goal.
    pub goal_reached_at: Option<f64>,
}
/// Everything one trial produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialResult {
    /// Trial number.
    pub index: u32,
    /// Kind of variant.
    pub kind: VariantKind,
    /// What was drawn.
    pub params: VariantParams,
    /// Run seed.
    pub seed: u64,
    /// The designed threshold (m).
    pub threshold: f64,
    /// Hindsight truth.
    pub truth: GroundTruth,
    /// Per trigger, in [`TRIGGERS`] order.
    pub triggers: Vec<TriggerTrial>,
    /// Sweeps, per trigger in [`TRIGGERS`] order: the HDDM triggers per
    /// [`THRESHOLD_FACTORS`] entry, the baseline per [`DWELLS`] entry.
    pub sweep: Vec<Vec<Verdict>>,
}
/// A study to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudyConfig {
    /// Variant family.
    pub family: Family,
    /// Number of trials, > 0.
    pub trials: u32,
    /// Study seed.
    pub seed: u64,
    /// Worker threads, > 0.
    pub jobs: usize,
}
/// One row of the results table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriggerSummary {
    /// Trigger name.
    pub trigger: String,
    /// Stuck trials detected / stuck trials; `None` without stuck trials.
    pub detection_rate: Option<f64>,
    /// Trials with a false alarm / trials.
    pub false_alarm_rate: f64,
    /// Median detection delay (s).
    pub delay_p50: Option<f64>,
    /// 90th percentile of the detection delay (s).
    pub delay_p90: Option<f64>,
    /// Trials whose subject reached its goal / trials.
    pub completion_rate: f64,
    /// Median goal time of the completed trials (s).
    pub completion_time_p50: Option<f64>,
}
/// `eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Variant family.
    pub family: String,
    /// Number of trials.
    pub trials: u32,
    /// Study seed.
    pub seed: u64,
    /// Trials stuck without intervention.
    pub stuck_trials: u32,
    /// Control trials (one obstacle or none).
    pub control_trials: u32,
    /// Trials whose subject reaches its goal without intervention / trials.
    pub no_intervention_completion_rate: f64,
    /// One row per trigger.
    pub triggers: Vec<TriggerSummary>,
}
/// One point of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Threshold factor or dwell time (s).
    pub parameter: f64,
    /// Trials with a false alarm / trials.
    pub false_alarm_rate: f64,
    /// Stuck trials detected / stuck trials.
    pub detection_rate: Option<f64>,
    /// Median detection delay (s).
    pub delay_p50: Option<f64>,
    /// 90th percentile of the detection delay (s).
    pub delay_p90: Option<f64>,
}
/// One swept trigger.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepCurve {
    /// Trigger name.
    pub trigger: String,
    /// What is swept: `threshold_factor` or `dwell_s`.
    pub parameter: &'static str,
    /// The scenario's own value of the parameter (the operating point).
    pub design: f64,
    /// Points in parameter order.
    pub points: Vec<SweepPoint>,
}
/// A finished study.
#[derive(Debug, Clone)]
pub struct Study {
    /// The table.
    pub report: EvalReport,
    /// The trade-off curves (`sweep.json`).
    pub sweeps: Vec<SweepCurve>,
    /// Every trial, in trial order.
    pub trials: Vec<TrialResult>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn onset_is_the_first_time_within_a_centimetre_of_the_rest() {
        let track: Vec<(f64, [f64; 2])> =
            (0..100).map(|k| (k as f64 * 0.1, [(k.min(50)) as f64 * 0.003, 0.0])).collect();
        let truth = GroundTruth::from_track(&track, None);
        assert!((truth.rest[0] - 0.15).abs() < 1e-12);
        // 0.15 - 0.003 k <= 0.01  <=>  k >= 46.7.
        assert!((truth.onset.unwrap() - 4.7).abs() < 1e-12);
        assert_eq!(GroundTruth::from_track(&track, Some(3.0)).onset, None);
    }
}
