//! The study's vocabulary: the triggers it compares and the sweeps, what one
//! trial produced (its hindsight ground truth and each trigger's verdicts),
//! the aggregated table and curves, and the study's errors. Plain data,
//! serialized as it is into `eval.json` (versioned by [`SCHEMA_VERSION`]) and
//! `sweep.json`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;
use swarm_runtime::scenario::{Evidence, Point, Scenario, WindConfig, distance};
use swarm_sim::lockstep::SimError;
use swarm_station::TriggerKind;
use swarm_station::threshold::ThresholdError;

use crate::forecast::{ForecastCalibration, ForecastTally};
use crate::inference::PairedTest;
use crate::variant::{Family, Variant, VariantKind, VariantParams};

/// Version of `eval.json`'s layout. 2: first-alarm scoring, signed delays,
/// nuisance alarms, the needs-help event; false-alarm rates over the
/// negative trials. 3: the intervention forecast's calibration
/// (`forecast`), the `hddm-lag` trigger, bootstrap intervals, positive
/// predictive value, alarms per robot-hour, McNemar's tests (`paired`).
/// 4: the operator's reaction time and the obstacle rows' hysteresis in
/// `condition`, the forecast's coarse PIT histogram (`forecast[].pit`) and
/// reliability diagram (`forecast[].reliability`). 5: the forecast's
/// shares and reliability bins carry 95 % bootstrap intervals resampling
/// trials (`ci95`, `observed_ci95`), and the second trap of family
/// `two-traps` per trigger (`second_trap`). 6: the robot-time lost per
/// trial, per trigger (`robot_time_lost_s`) and without intervention
/// (`no_intervention_robot_time_lost_s`).
pub const SCHEMA_VERSION: u32 = 6;
/// The decision noise of the second run the forecast is judged on (the
/// first has none, as the counterfactual).
pub const FORECAST_NOISE: f64 = 0.5;
/// Smallest capture radius (m): the subject is captured once this close to
/// where it finally rests.
pub const ONSET_RADIUS: f64 = 0.01;
/// The capture radius is at least this many times the position jitter at rest.
pub const JITTER_FACTOR: f64 = 3.0;
/// The final stretch of the counterfactual (s) whose mean position is the rest
/// point and whose RMS distance from it is the position jitter.
pub const REST_WINDOW: f64 = 2.0;
/// Lateness (s) against the obstacle-free run beyond which an arriving
/// subject needs help; the study's declared value is 5 s, the others its sweep.
pub const NEEDS_HELP_LATENESS: [f64; 3] = [2.0, 5.0, 10.0];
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
    /// What the HDDM's Z accumulates (`[hddm] evidence`).
    pub evidence: Evidence,
}

impl TriggerSpec {
    /// `scenario` as this trigger runs it: its decision noise and evidence.
    pub fn scenario(&self, scenario: &Scenario) -> Scenario {
        let mut s = scenario.clone();
        s.hddm.sigma_noise = self.sigma_noise;
        s.hddm.evidence = self.evidence;
        s
    }
}

/// The triggers every study reports, in table order: the HDDM on the
/// paper's evidence (the distance to the preset) without and with decision
/// noise, on the signed lag along the path, and the baseline.
pub const TRIGGERS: [TriggerSpec; 5] = [
    TriggerSpec {
        name: "hddm",
        kind: TriggerKind::Hddm,
        sigma_noise: 0.0,
        evidence: Evidence::Norm,
    },
    TriggerSpec {
        name: "hddm-lag",
        kind: TriggerKind::Hddm,
        sigma_noise: 0.0,
        evidence: Evidence::Lag,
    },
    TriggerSpec {
        name: "hddm-0.1",
        kind: TriggerKind::Hddm,
        sigma_noise: 0.1,
        evidence: Evidence::Norm,
    },
    TriggerSpec {
        name: "hddm-0.5",
        kind: TriggerKind::Hddm,
        sigma_noise: 0.5,
        evidence: Evidence::Norm,
    },
    TriggerSpec {
        name: "baseline",
        kind: TriggerKind::Baseline,
        sigma_noise: 0.0,
        evidence: Evidence::Norm,
    },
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
/// The hindsight ground truth of one trial, from its no-intervention
/// counterfactual and the same robot's run without obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundTruth {
    /// When the subject reached its goal without intervention.
    pub goal_reached_at: Option<f64>,
    /// When it reached its goal with no obstacles and no intervention.
    pub reference_goal_at: Option<f64>,
    /// Its mean position over the last [`REST_WINDOW`] of the counterfactual.
    pub rest: Point,
    /// The capture radius (m): [`ONSET_RADIUS`], or [`JITTER_FACTOR`] times
    /// the RMS distance from `rest` over that window if larger.
    pub radius: f64,
    /// The trap's onset, the capture time: the first time within `radius` of
    /// `rest`; `None` = no trap (the counterfactual reaches its goal). In
    /// family `head-on` the trap is the needs-help event at
    /// [`HEAD_ON_LATENESS`] and this its onset ([`GroundTruth::judged_by_pace`]).
    pub onset: Option<f64>,
    /// Family `head-on`: per lateness of [`NEEDS_HELP_LATENESS`], when the
    /// counterfactual first falls that far behind the reference
    /// ([`behind_onset`]); `None` in the other families.
    pub behind: Option<[Option<f64>; NEEDS_HELP_LATENESS.len()]>,
}

/// The lateness (s) whose needs-help event is family `head-on`'s trap: the
/// study's declared 5 s.
pub const HEAD_ON_LATENESS: f64 = NEEDS_HELP_LATENESS[1];

/// The first time `t` of `track` at which its progress from `start` towards
/// `goal` (its displacement projected on the start-goal line) is below the
/// progress of `reference` at `t - lateness` (its last sample at or before
/// that time; past its end, its last: it rests at its goal); `None` if the
/// track never falls that far behind. Both tracks are `(t, position)`,
/// oldest first; times before the reference's first are not judged.
pub fn behind_onset(
    track: &[(f64, Point)],
    reference: &[(f64, Point)],
    start: Point,
    goal: Point,
    lateness: f64,
) -> Option<f64> {
    let length = distance(start, goal);
    let unit = [(goal[0] - start[0]) / length, (goal[1] - start[1]) / length];
    let progress = |p: Point| (p[0] - start[0]) * unit[0] + (p[1] - start[1]) * unit[1];
    track.iter().find_map(|&(t, p)| {
        // A tolerance of a microsecond keeps "at or before" exact on a
        // sampled clock.
        let k = reference.partition_point(|&(r, _)| r <= t - lateness + 1e-6);
        let (_, then) = *reference.get(k.checked_sub(1)?)?;
        (progress(p) < progress(then)).then_some(t)
    })
}

impl GroundTruth {
    /// Whether the trial is a trap (the counterfactual fails).
    pub fn stuck(&self) -> bool {
        self.onset.is_some()
    }

    /// The ground truth of a counterfactual trajectory `(t, position)`,
    /// oldest first, whose goal was reached at `goal_reached_at`; the
    /// obstacle-free run reached it at `reference_goal_at`.
    pub fn from_track(
        track: &[(f64, Point)],
        goal_reached_at: Option<f64>,
        reference_goal_at: Option<f64>,
    ) -> Self {
        let t_end = track.last().map_or(0.0, |&(t, _)| t);
        let window: Vec<Point> =
            track.iter().filter(|&&(t, _)| t >= t_end - REST_WINDOW).map(|&(_, p)| p).collect();
        let n = window.len().max(1) as f64;
        let rest = window.iter().fold([0.0; 2], |m, p| [m[0] + p[0] / n, m[1] + p[1] / n]);
        let jitter = (window.iter().map(|&p| distance(p, rest).powi(2)).sum::<f64>() / n).sqrt();
        let radius = ONSET_RADIUS.max(JITTER_FACTOR * jitter);
        let onset = match goal_reached_at {
            Some(_) => None,
            None => track.iter().find(|&&(_, p)| distance(p, rest) <= radius).map(|&(t, _)| t),
        };
        Self { goal_reached_at, reference_goal_at, rest, radius, onset, behind: None }
    }

    /// The truth of family `head-on`, judged by pace: the counterfactual
    /// `track` from `start` to `goal` against the `reference` track (the
    /// same robot with no obstacles and no peer), [`GroundTruth::behind`]
    /// filled in and the trap made the needs-help event at
    /// [`HEAD_ON_LATENESS`]. The capture time does not fit a creeping
    /// deadlock: two robots face to face in a gap slow down over tens of
    /// seconds and creep free, so the first time within a radius of the
    /// final resting point comes late or never and says nothing about when
    /// the robot stopped keeping pace; the time it falls behind the
    /// reference does.
    pub fn judged_by_pace(
        self,
        track: &[(f64, Point)],
        reference: &[(f64, Point)],
        start: Point,
        goal: Point,
    ) -> Self {
        let behind = NEEDS_HELP_LATENESS.map(|l| behind_onset(track, reference, start, goal, l));
        let paced = Self { behind: Some(behind), ..self };
        Self { onset: paced.needs_help(HEAD_ON_LATENESS), ..paced }
    }

    /// How much later (s) the counterfactual arrives than the obstacle-free
    /// run; `None` unless both arrive.
    pub fn lateness(&self) -> Option<f64> {
        Some(self.goal_reached_at? - self.reference_goal_at?)
    }

    /// The onset of the needs-help event at `lateness` (s), `None` = the
    /// subject does not need help: a trap needs help from its capture, or from
    /// the time it is `lateness` behind the obstacle-free run if earlier; an
    /// arriving subject needs help, from that time, if it arrives more than
    /// `lateness` later than the obstacle-free run. Judged by pace (family
    /// `head-on`, `lateness` one of [`NEEDS_HELP_LATENESS`]): the subject
    /// needs help if it fails or arrives more than `lateness` late, from
    /// the time it first falls `lateness` behind the reference (or, if it
    /// never does by its progress, hovering beside its goal, from the
    /// reference's arrival plus `lateness`).
    pub fn needs_help(&self, lateness: f64) -> Option<f64> {
        let behind = self.reference_goal_at.map(|r| r + lateness);
        if let Some(paced) = self.behind {
            // The pace is judged at the lateness of NEEDS_HELP_LATENESS; any
            // other lateness falls back to the reference's arrival.
            let by_pace =
                NEEDS_HELP_LATENESS.iter().position(|&l| l == lateness).and_then(|k| paced[k]);
            let late =
                self.goal_reached_at.is_none() || self.lateness().is_some_and(|l| l > lateness);
            return late.then(|| by_pace.or(behind)).flatten();
        }
        match (self.onset, behind) {
            (Some(capture), Some(b)) => Some(capture.min(b)),
            (Some(capture), None) => Some(capture),
            (None, Some(b)) => self.lateness().is_some_and(|l| l > lateness).then_some(b),
            (None, None) => None,
        }
    }
}
/// How a trigger's first alarm on one trial is judged against one event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// An alarm on a trial with the event.
    TruePositive,
    /// An alarm on a trial without it.
    FalsePositive,
    /// No alarm on a trial with the event.
    Missed,
    /// No alarm on a trial without it.
    TrueNegative,
}

impl Outcome {
    /// Name in `trials.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Self::TruePositive => "tp",
            Self::FalsePositive => "fp",
            Self::Missed => "missed",
            Self::TrueNegative => "tn",
        }
    }
}
/// A trigger's alarms on one trial judged against one event: the first alarm
/// decides, the rest are nuisance alarms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    /// What the first alarm was.
    pub outcome: Outcome,
    /// First alarm minus the event's onset (s), signed (negative = before the
    /// onset); only for a true positive.
    pub delay: Option<f64>,
    /// Alarms after the first.
    pub nuisance: u32,
}
/// One trigger on one trial, with the scripted operator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriggerTrial {
    /// Episode `on` times of the subject.
    pub episodes: Vec<f64>,
    /// Judged against the trap.
    pub verdict: Verdict,
    /// Judged against needs-help, per [`NEEDS_HELP_LATENESS`] entry.
    pub needs_help: Vec<Verdict>,
    /// Judged against the second trap (family `two-traps`,
    /// `crate::trial::judge_second_trap`); `None` when the trial has no
    /// second pair or the run never completed the first trap's task.
    pub second_trap: Option<Verdict>,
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
    /// The scripted operator's reaction delay in this trial (s).
    pub reaction_delay: f64,
    /// The variant's horizon (s): how long a run that never arrives ran.
    pub horizon: f64,
    /// Hindsight truth.
    pub truth: GroundTruth,
    /// The second trap's truth (family `two-traps`): from the
    /// no-intervention run starting at the first task's waypoint, its times
    /// counted from that start (`crate::trial::second_truth`).
    pub second_truth: Option<GroundTruth>,
    /// Per trigger, in [`TRIGGERS`] order.
    pub triggers: Vec<TriggerTrial>,
    /// Sweeps judged against the trap, per trigger in [`TRIGGERS`] order: the
    /// HDDM triggers per [`THRESHOLD_FACTORS`] entry, the baseline per
    /// [`DWELLS`] entry.
    pub sweep: Vec<Vec<Verdict>>,
    /// The forecast along the counterfactual: without decision noise and
    /// with [`FORECAST_NOISE`].
    pub forecast: [ForecastTally; 2],
    /// The first alarm of every rule of the offline grid on the
    /// counterfactual, per family of [`crate::rules::RULE_FAMILIES`] and
    /// grid point (`rules.json` holds their rates).
    #[serde(skip)]
    pub rules: Vec<Vec<Option<f64>>>,
    /// Closed loop at each rule family's 5 % operating point, in
    /// `RULE_FAMILIES` order (`None` where the family has none); empty on a
    /// design trial, which chose the points (`rules.json` holds their
    /// summaries).
    #[serde(skip)]
    pub operating: Vec<Option<TriggerTrial>>,
}
/// What every trial of a study runs under, on top of its variant's own
/// draw: stronger gusts, a station that sees the positions through noise,
/// an operator who takes time to answer, and obstacle rows with
/// hysteresis. The default changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Condition {
    /// Gusts of this stationary deviation per axis (m/s) in every trial,
    /// on the variant's mean wind (if any); `None`: the variant's own
    /// (gusts of up to 0.01 m/s in half of the trials).
    pub gust_sigma: Option<f64>,
    /// The gusts' correlation time (s), with `gust_sigma`.
    pub gust_tau: f64,
    /// `[hddm] position_noise` of every trial (m).
    pub position_noise: f64,
    /// How long the scripted operator takes to answer an alert.
    pub reaction: ReactionTime,
    /// `[control] avoidance_hysteresis` of every trial (m): 0, the paper's
    /// switch at D, or a band that removes the one-step drop-outs (and the
    /// velocity spikes) of a robot held at a trap.
    pub avoidance_hysteresis: f64,
}

impl Default for Condition {
    fn default() -> Self {
        Self {
            gust_sigma: None,
            gust_tau: 1.0,
            position_noise: 0.0,
            reaction: ReactionTime::Instant,
            avoidance_hysteresis: 0.0,
        }
    }
}

/// The scripted operator's reaction time: the paper's answer on the next
/// step, or a log-normal draw per trial.
///
/// Log-normal because a person's time to notice an alert, judge it and send
/// a task is positive and right-skewed, and the log-normal is the simplest
/// law with both (reaction times are classically fitted by it or by the
/// ex-Gaussian). Its parameters are chosen, not fitted: the suggested median
/// of 2 s with sigma 0.5 puts 80% of the answers between 1.05 and 3.8 s, a
/// supervisory console's look-decide-click rather than a key-press reflex.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ReactionTime {
    /// `[operator] reaction_delay = 0`: the answer on the next step.
    Instant,
    /// A per-trial reaction delay `median * exp(sigma * N(0, 1))`, drawn
    /// from the trial's seed alone (every trigger of a trial meets the same
    /// operator; the variant's draw does not change).
    LogNormal {
        /// The median reaction time (s).
        median_s: f64,
        /// The deviation of its logarithm.
        sigma: f64,
    },
}

impl ReactionTime {
    /// The suggested log-normal's median (s).
    pub const MEDIAN_S: f64 = 2.0;
    /// The suggested log-normal's sigma.
    pub const SIGMA: f64 = 0.5;

    /// The reaction delay (s) of the trial whose run seed is `trial_seed`.
    pub fn draw(&self, trial_seed: u64) -> f64 {
        match *self {
            Self::Instant => 0.0,
            Self::LogNormal { median_s, sigma } => {
                // Its own stream, so the trial's other draws are untouched.
                let mut rng = ChaCha8Rng::seed_from_u64(trial_seed ^ REACTION_STREAM);
                let z: f64 = rng.sample(StandardNormal);
                median_s * (sigma * z).exp()
            }
        }
    }
}

/// Mixed into a trial's seed for its reaction-time stream.
const REACTION_STREAM: u64 = 0x7265_6163_7469_6f6e;

impl Condition {
    /// Why this condition cannot be run, if it cannot: gusts of 0 to
    /// 0.5 m/s with a time constant of (0, 60] s, position noise of 0 to
    /// 0.5 m, a reaction median of (0, 30] s with sigma in [0, 1.5], a
    /// hysteresis of 0 to 1 m.
    pub fn problem(&self) -> Option<String> {
        let within = |x: f64, lo: f64, hi: f64, open: bool| {
            x.is_finite() && (if open { x > lo } else { x >= lo }) && x <= hi
        };
        if let Some(g) = self.gust_sigma.filter(|&g| !within(g, 0.0, 0.5, false)) {
            return Some(format!("--gust-sigma {g}: must be in [0, 0.5] m/s"));
        }
        if !within(self.gust_tau, 0.0, 60.0, true) {
            return Some(format!("--gust-tau {}: must be in (0, 60] s", self.gust_tau));
        }
        if !within(self.position_noise, 0.0, 0.5, false) {
            return Some(format!(
                "--position-noise {}: must be in [0, 0.5] m",
                self.position_noise
            ));
        }
        if !within(self.avoidance_hysteresis, 0.0, 1.0, false) {
            return Some(format!(
                "--avoidance-hysteresis {}: must be in [0, 1] m",
                self.avoidance_hysteresis
            ));
        }
        if let ReactionTime::LogNormal { median_s, sigma } = self.reaction {
            if !within(median_s, 0.0, 30.0, true) {
                return Some(format!("--reaction-median {median_s}: must be in (0, 30] s"));
            }
            if !within(sigma, 0.0, 1.5, false) {
                return Some(format!("--reaction-sigma {sigma}: must be in [0, 1.5]"));
            }
        }
        None
    }

    /// `variant` under this condition.
    pub fn apply(&self, variant: &mut Variant) {
        let scenario = &mut variant.scenario;
        if let Some(gust_sigma) = self.gust_sigma {
            let mean = scenario.wind.as_ref().map_or([0.0, 0.0], |w| w.mean);
            scenario.wind = Some(WindConfig { mean, gust_sigma, gust_tau: self.gust_tau });
        }
        scenario.hddm.position_noise = self.position_noise;
        scenario.operator.reaction_delay = self.reaction.draw(variant.seed);
        scenario.control.avoidance_hysteresis = self.avoidance_hysteresis;
    }
}

/// A study to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyConfig {
    /// Variant family.
    pub family: Family,
    /// Number of trials, > 0.
    pub trials: u32,
    /// Study seed.
    pub seed: u64,
    /// Worker threads, > 0.
    pub jobs: usize,
    /// What every trial runs under.
    pub condition: Condition,
}
/// How a trigger's first alarms fare against one event over the trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EventRates {
    /// True positives / trials with the event; `None` without such trials.
    pub detection_rate: Option<f64>,
    /// False positives / trials without the event; `None` without such trials.
    pub false_alarm_rate: Option<f64>,
    /// Detections before the onset / detections.
    pub early_rate: Option<f64>,
    /// 10th percentile of the signed detection delay (s).
    pub delay_p10: Option<f64>,
    /// Median signed detection delay (s).
    pub delay_p50: Option<f64>,
    /// 90th percentile of the signed detection delay (s).
    pub delay_p90: Option<f64>,
}
/// 95 % percentile-bootstrap intervals of [`EventRates`]' headline rates,
/// resampling trials (`crate::score::rate_intervals`); `None` where the rate
/// itself is undefined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateIntervals {
    /// Of the detection rate.
    pub detection_rate_ci95: Option<[f64; 2]>,
    /// Of the false-alarm rate.
    pub false_alarm_rate_ci95: Option<[f64; 2]>,
    /// Of the median signed delay (s).
    pub delay_p50_ci95: Option<[f64; 2]>,
}
/// [`EventRates`] against needs-help at one lateness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatenessRates {
    /// The lateness (s).
    pub lateness_s: f64,
    /// The rates.
    #[serde(flatten)]
    pub rates: EventRates,
}
/// One row of the results table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriggerSummary {
    /// Trigger name.
    pub trigger: String,
    /// Against the trap.
    #[serde(flatten)]
    pub trap: EventRates,
    /// Against needs-help, per [`NEEDS_HELP_LATENESS`] entry.
    pub needs_help: Vec<LatenessRates>,
    /// 95 % bootstrap intervals of the trap's rates (over trials).
    #[serde(flatten)]
    pub intervals: RateIntervals,
    /// Positive predictive value of a first alarm: the share of trials
    /// alarmed that have a trap.
    pub ppv: Option<f64>,
    /// Every alarm (first and later) per robot-hour of the runs with the
    /// operator: the operator's workload.
    pub alarms_per_robot_hour: f64,
    /// Alarms after the first, per trial.
    pub nuisance_alarms_per_trial: f64,
    /// Trials whose subject reached its goal / trials.
    pub completion_rate: f64,
    /// Median goal time of the completed trials (s).
    pub completion_time_p50: Option<f64>,
    /// Robot-time lost per trial (s, mean): the run's arrival, or its
    /// horizon if it never arrives, after the same robot's arrival with no
    /// obstacles ([`robot_time_lost`]).
    pub robot_time_lost_s: Option<f64>,
}

/// Mean robot-time lost (s) by the runs whose arrivals `runs` gives, each
/// with its trial: each run's arrival, or the trial's horizon if it never
/// arrives, minus the obstacle-free reference's arrival. A trial whose
/// reference never arrives (the mission itself does not fit the horizon)
/// is left out; `None` if every trial is.
pub fn robot_time_lost<'a>(
    runs: impl IntoIterator<Item = (&'a TrialResult, Option<f64>)>,
) -> Option<f64> {
    let lost: Vec<f64> = runs
        .into_iter()
        .filter_map(|(t, arrival)| Some(arrival.unwrap_or(t.horizon) - t.truth.reference_goal_at?))
        .collect();
    (!lost.is_empty()).then(|| lost.iter().sum::<f64>() / lost.len() as f64)
}
/// A trigger's first alarms after the first rescue, against the second trap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SecondTrapSummary {
    /// Trigger name.
    pub trigger: String,
    /// Trials judged: those with a second pair whose run completed the
    /// first trap's task.
    pub judged: u32,
    /// Of them, those whose second counterfactual fails (the second trap).
    pub traps: u32,
    /// The rates over the judged trials.
    #[serde(flatten)]
    pub rates: EventRates,
    /// Their 95 % bootstrap intervals over the judged trials.
    #[serde(flatten)]
    pub intervals: RateIntervals,
}
/// How many trials need help at one lateness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NeedsHelpCount {
    /// The lateness (s).
    pub lateness_s: f64,
    /// Trials that need help.
    pub trials: u32,
}
/// `eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Variant family.
    pub family: String,
    /// Number of trials.
    pub trials: u32,
    /// Study seed.
    pub seed: u64,
    /// What every trial ran under.
    pub condition: Condition,
    /// Trap trials (the counterfactual fails).
    pub stuck_trials: u32,
    /// Control trials (one obstacle or none).
    pub control_trials: u32,
    /// Trials needing help, per [`NEEDS_HELP_LATENESS`] entry.
    pub needs_help_trials: Vec<NeedsHelpCount>,
    /// Trials whose subject reaches its goal without intervention / trials.
    pub no_intervention_completion_rate: f64,
    /// Robot-time lost per trial without intervention (s, mean; see
    /// [`robot_time_lost`]): what the triggers' operators win back.
    pub no_intervention_robot_time_lost_s: Option<f64>,
    /// One row per trigger.
    pub triggers: Vec<TriggerSummary>,
    /// Per trigger, in [`TRIGGERS`] order: the second trap (family
    /// `two-traps`; nothing judged in the other families).
    pub second_trap: Vec<SecondTrapSummary>,
    /// The forecast's calibration per condition (decision noise 0 and
    /// [`FORECAST_NOISE`], calm and windy trials).
    pub forecast: Vec<ForecastCalibration>,
    /// McNemar's test of every pair of triggers on the trap: a trial is
    /// judged right by a trigger when its first alarm is a detection or it
    /// raises none on a trial without a trap.
    pub paired: Vec<PairedTest>,
}
/// One point of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Threshold factor or dwell time (s).
    pub parameter: f64,
    /// Against the trap.
    #[serde(flatten)]
    pub rates: EventRates,
}
/// The false-alarm rates at which each swept trigger's delay is compared.
pub const FALSE_ALARM_RATES: [f64; 3] = [0.01, 0.05, 0.1];
/// A swept trigger's median delay at one false-alarm rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DelayAtFalseAlarms {
    /// The false-alarm rate.
    pub rate: f64,
    /// The median signed delay there (s), interpolated along the sweep;
    /// `None` where the sweep does not reach that rate.
    pub delay_p50: Option<f64>,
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
    /// The median delay at each of [`FALSE_ALARM_RATES`].
    pub delay_at_false_alarms: Vec<DelayAtFalseAlarms>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_time_lost_counts_a_run_that_never_arrives_at_its_horizon() {
        let trial = |goal: Option<f64>, reference: Option<f64>, horizon: f64| {
            let truth = GroundTruth {
                goal_reached_at: goal,
                reference_goal_at: reference,
                rest: [0.0; 2],
                radius: ONSET_RADIUS,
                onset: None,
                behind: None,
            };
            let mut t = crate::rules::tests::trial(0, None, vec![]);
            t.truth = truth;
            t.horizon = horizon;
            t
        };
        // 3 s late; never arriving in 30 s against 16 s (14 s); a
        // 40 s horizon (24 s); a reference that never arrives: left out.
        let trials = [
            trial(Some(19.0), Some(16.0), 30.0),
            trial(None, Some(16.0), 30.0),
            trial(None, Some(16.0), 40.0),
            trial(Some(20.0), None, 30.0),
        ];
        fn arrivals(trials: &[TrialResult]) -> Vec<(&TrialResult, Option<f64>)> {
            trials.iter().map(|t| (t, t.truth.goal_reached_at)).collect()
        }
        let lost = robot_time_lost(arrivals(&trials)).unwrap();
        assert!((lost - (3.0 + 14.0 + 24.0) / 3.0).abs() < 1e-12, "{lost}");
        assert_eq!(robot_time_lost(arrivals(&trials[3..])), None);
    }

    #[test]
    fn onset_is_the_first_time_within_a_centimetre_of_the_rest() {
        let track: Vec<(f64, Point)> =
            (0..100).map(|k| (k as f64 * 0.1, [(k.min(50)) as f64 * 0.003, 0.0])).collect();
        let truth = GroundTruth::from_track(&track, None, Some(16.0));
        assert!((truth.rest[0] - 0.15).abs() < 1e-12);
        assert_eq!(truth.radius, ONSET_RADIUS);
        // 0.15 - 0.003 k <= 0.01  <=>  k >= 46.7.
        assert!((truth.onset.unwrap() - 4.7).abs() < 1e-12);
        assert_eq!(GroundTruth::from_track(&track, Some(3.0), Some(2.0)).onset, None);
    }

    /// At rest with a +-5 cm jitter, the capture radius is 3 x 5 cm: the
    /// robot is captured when it first comes within 15 cm, not 1 cm.
    #[test]
    fn the_capture_radius_is_three_times_the_jitter() {
        let track: Vec<(f64, Point)> = (0..100)
            .map(|k| {
                let t = k as f64 * 0.1;
                let x = if k < 50 { t - 5.0 } else { 0.05 * if k % 2 == 0 { 1.0 } else { -1.0 } };
                (t, [x, 0.0])
            })
            .collect();
        let truth = GroundTruth::from_track(&track, None, None);
        assert!(truth.rest[0].abs() < 0.005, "{:?}", truth.rest);
        assert!((truth.radius - 0.15).abs() < 1e-3, "{}", truth.radius);
        // x = t - 5 is within 0.15 of 0 from t = 4.85, the first sample 4.9.
        assert!((truth.onset.unwrap() - 4.9).abs() < 1e-9, "{:?}", truth.onset);
    }

    /// Judged by pace against a reference at 1 m/s from (0, 0) to (10, 0):
    /// a robot stopping at x = 3 (0.5 m off the line, which does not count)
    /// is 5 s behind from the first sample after t = 8 s; one starting 4 s
    /// late never is, though 2 s behind from just after t = 2 s.
    #[test]
    fn the_pace_onset_is_when_the_counterfactual_falls_behind_the_reference() {
        let at = |k: u32| f64::from(k) * 0.1;
        let reference: Vec<(f64, Point)> =
            (0..=200).map(|k| (at(k), [at(k.min(100)), 0.0])).collect();
        let stops: Vec<(f64, Point)> = (0..=300).map(|k| (at(k), [at(k.min(30)), 0.5])).collect();
        let slow: Vec<(f64, Point)> =
            (0..=200).map(|k| (at(k), [at(k.saturating_sub(40).min(100)), 0.0])).collect();
        let (start, goal) = ([0.0, 0.0], [10.0, 0.0]);
        let onset = behind_onset(&stops, &reference, start, goal, 5.0).unwrap();
        assert!((onset - 8.1).abs() < 1e-9, "{onset}");
        assert_eq!(behind_onset(&slow, &reference, start, goal, 5.0), None);
        let judged = |track: &[(f64, Point)], goal_at| {
            GroundTruth::from_track(track, goal_at, Some(10.0))
                .judged_by_pace(track, &reference, start, goal)
        };
        let stuck = judged(&stops, None);
        assert!((stuck.onset.unwrap() - 8.1).abs() < 1e-9, "{stuck:?}");
        // Arriving 4 s late: help at 2 s from when it first was 2 s behind,
        // none at 5 s (so no trap) or 10 s.
        let late = judged(&slow, Some(14.0));
        assert_eq!((late.onset, late.needs_help(5.0), late.needs_help(10.0)), (None, None, None));
        assert!((late.needs_help(2.0).unwrap() - 2.1).abs() < 1e-9, "{late:?}");
        // A lateness the pace was not judged at: the arrival decides, no panic.
        assert_eq!(late.needs_help(3.0), Some(13.0), "{late:?}");
        assert_eq!(late.needs_help(4.5), None);
    }

    #[test]
    fn needs_help_is_a_trap_or_a_late_arrival() {
        let at = |goal, onset| GroundTruth {
            goal_reached_at: goal,
            reference_goal_at: Some(16.0),
            rest: [0.0; 2],
            radius: ONSET_RADIUS,
            onset,
            behind: None,
        };
        // A trap needs help from its capture, or once 2 s behind if earlier.
        assert_eq!(at(None, Some(7.0)).needs_help(5.0), Some(7.0));
        assert_eq!(at(None, Some(20.0)).needs_help(2.0), Some(18.0));
        // Arriving 6 s late needs help at 2 and 5 s from 18 and 21 s, not at 10 s.
        let late = at(Some(22.0), None);
        assert_eq!(late.lateness(), Some(6.0));
        assert_eq!(late.needs_help(2.0), Some(18.0));
        assert_eq!(late.needs_help(5.0), Some(21.0));
        assert_eq!(late.needs_help(10.0), None);
        assert_eq!(at(Some(16.5), None).needs_help(2.0), None);
    }

    /// The log-normal operator: its draws have the declared median and
    /// spread, depend on the trial's seed alone, and reach the scenario;
    /// the instant one leaves the paper's answer on the next step.
    #[test]
    fn reaction_times_are_log_normal_per_trial() {
        let law = ReactionTime::LogNormal { median_s: 2.0, sigma: 0.5 };
        let mut draws: Vec<f64> =
            (0..4000).map(|k| law.draw(crate::variant::trial_seed(7, k))).collect();
        draws.sort_by(f64::total_cmp);
        let q = |p: f64| draws[(p * draws.len() as f64) as usize];
        // Quantiles of 2 exp(0.5 z): p10 1.05, p50 2, p90 3.79 s; the
        // sampling error of 4,000 draws is about 2%.
        assert!((q(0.5) - 2.0).abs() < 0.08, "median {}", q(0.5));
        assert!((q(0.1) - 1.054).abs() < 0.06, "p10 {}", q(0.1));
        assert!((q(0.9) - 3.794).abs() < 0.2, "p90 {}", q(0.9));
        assert!(draws[0] > 0.0);
        assert_eq!(law.draw(42), law.draw(42));
        assert_ne!(law.draw(42), law.draw(43));

        let paper = crate::variant::paper();
        let mut v = crate::variant::variant(&paper, Family::LocalMinima, 0, 3);
        let before = v.clone();
        let condition = Condition { reaction: law, ..Condition::default() };
        assert_eq!(condition.problem(), None);
        condition.apply(&mut v);
        assert_eq!(v.scenario.operator.reaction_delay, law.draw(before.seed));
        assert_eq!(v.scenario.obstacles, before.scenario.obstacles);
        let mut instant = before.clone();
        Condition::default().apply(&mut instant);
        assert_eq!(instant.scenario.operator.reaction_delay, 0.0);

        for (median_s, sigma) in
            [(0.0, 0.5), (f64::NAN, 0.5), (31.0, 0.5), (2.0, -0.1), (2.0, f64::INFINITY)]
        {
            let bad = Condition {
                reaction: ReactionTime::LogNormal { median_s, sigma },
                ..Condition::default()
            };
            assert!(bad.problem().is_some(), "{median_s} {sigma} accepted");
        }
    }
}
