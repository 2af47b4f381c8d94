//! `swarm eval`: a Monte-Carlo study of the triggers on randomized variants
//! of the paper scenario (issue 6).
//!
//! Per trial ([`run_trial`]):
//! 1. **Ground truth** from the no-intervention counterfactual (`--trigger
//!    none`), judged with hindsight and independent of every trigger's rule
//!    ([`GroundTruth`]): a subject that reaches its goal is never stuck;
//!    otherwise it is stuck from the *onset*, the first time it comes within
//!    [`ONSET_RADIUS`] of the point where it finally rests, to the end.
//! 2. **Each trigger** of [`TRIGGERS`] with the scripted operator: `hddm` (no
//!    decision noise), `hddm-0.1` and `hddm-0.5` (the random-walk noise model
//!    of DESIGN §6 with `sigma_noise` 0.1 and 0.5), and `baseline`. An episode
//!    is a *false alarm* on a never-stuck trial, or when it opens before the
//!    onset; the first episode at or after the onset is the *detection*, its
//!    delay `on - onset` ([`judge`]).
//! 3. **Sweeps** for the speed-accuracy trade-off, each trigger run again
//!    with the operator and judged the same way: the HDDM threshold scaled by
//!    [`THRESHOLD_FACTORS`] of the designed zeta, and the baseline's dwell
//!    time over [`DWELLS`]; the scenario's own setting is the table's run.
//!    The threshold is always *designed* (the station has no override): a
//!    factor is reached by solving for the error cost `c2` whose Bayes-risk
//!    optimum is the scaled zeta, which is what moving along the trade-off
//!    means.
//!
//! Every simulation is [`swarm_sim::lockstep::simulate`] itself, the oracle. Trials run
//! on `jobs` threads pulling trial numbers from an atomic counter; a trial
//! depends only on the study seed and its number, so results do not depend
//! on `jobs`.
//!
//! Rates: the detection rate is over stuck trials, the false-alarm rate over
//! all trials (a trial counts once however many false alarms it has), the
//! completion rate over all trials (subject reaches its goal in the run with
//! the trigger and the scripted operator). Percentiles interpolate linearly
//! between order statistics.

pub mod plots;
pub mod variant;

use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::Serialize;
use swarm_runtime::scenario::{Scenario, distance};
use swarm_station::TriggerKind;
use swarm_station::threshold::{ThresholdDesign, ThresholdError};

use swarm_sim::lockstep::{Discard, EventRow, Recorder, SimConfig, SimError, SimOutcome, simulate};
use swarm_sim::trace::TraceRow;
pub use variant::{Family, SUBJECT, Variant, VariantKind};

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

/// A recorder keeping one robot's positions.
#[derive(Debug, Default)]
pub struct TrackRecorder {
    robot: u32,
    /// `(t, position)` per step, oldest first.
    pub track: Vec<(f64, [f64; 2])>,
}

impl TrackRecorder {
    /// Keeps robot `robot`'s positions.
    pub fn new(robot: u32) -> Self {
        Self { robot, track: Vec::with_capacity(4096) }
    }
}

impl Recorder for TrackRecorder {
    fn tick(&mut self, rows: &[TraceRow], _: &[EventRow]) -> std::io::Result<()> {
        self.track.extend(rows.iter().filter(|r| r.robot == self.robot).map(|r| (r.t, [r.x, r.y])));
        Ok(())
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
    pub params: variant::VariantParams,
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

fn with_noise(scenario: &Scenario, sigma_noise: f64) -> Arc<Scenario> {
    let mut s = scenario.clone();
    s.hddm.sigma_noise = sigma_noise;
    Arc::new(s)
}

fn subject(outcome: &SimOutcome) -> &swarm_sim::lockstep::RobotResult {
    &outcome.robots[SUBJECT as usize - 1]
}

/// The error cost `c2` whose Bayes-risk-optimal threshold is `target` (m),
/// other design parameters as in `design` (bisection in `ln c2`; zeta grows
/// with `c2`).
pub fn c2_for_threshold(design: ThresholdDesign, target: f64) -> Result<f64, ThresholdError> {
    let zeta =
        |ln_c2: f64| ThresholdDesign { c2: ln_c2.exp(), ..design }.solve().map(|s| s.threshold);
    let (mut lo, mut hi) = (design.c2.ln() - 12.0, design.c2.ln() + 12.0);
    // The top must reach the target; the bottom may have no optimum at all.
    let top = zeta(hi)?;
    if top < target {
        return Err(ThresholdError::InvalidParameter {
            name: "c2",
            value: hi.exp(),
            rule: "even this error cost designs a lower threshold",
        });
    }
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        match zeta(mid) {
            Ok(z) if z >= target => hi = mid,
            _ => lo = mid,
        }
    }
    Ok(hi.exp())
}

/// Runs one trial: the counterfactual, every trigger, the sweeps.
pub fn run_trial(v: &Variant, index: u32) -> Result<TrialResult, EvalError> {
    let sim = |scenario: Arc<Scenario>, trigger: TriggerKind, rec: &mut dyn Recorder| {
        simulate(scenario, SimConfig { seed: v.seed, trigger }, rec, &mut |_| {})
            .map_err(|source| EvalError::Sim { trial: index, source })
    };
    let quiet = with_noise(&v.scenario, 0.0);
    let mut rec = TrackRecorder::new(SUBJECT);
    let cf = sim(quiet.clone(), TriggerKind::None, &mut rec)?;
    let truth = GroundTruth::from_track(&rec.track, subject(&cf).goal_reached_at);
    let threshold = cf.threshold.threshold;

    let mut triggers = Vec::with_capacity(TRIGGERS.len());
    for spec in &TRIGGERS {
        let out = sim(with_noise(&v.scenario, spec.sigma_noise), spec.kind, &mut Discard)?;
        let r = subject(&out);
        let episodes: Vec<f64> = r.episodes.iter().map(|e| e.on).collect();
        triggers.push(TriggerTrial {
            verdict: judge(&truth, episodes.iter().copied()),
            episodes,
            goal_reached_at: r.goal_reached_at,
        });
    }

    let h = v.scenario.hddm;
    let design = ThresholdDesign { drift: h.drift, sigma: h.sigma, c1: h.c1, c2: h.c2, p0: h.p0 };
    // The error cost of every threshold factor (the design's own at 1).
    let mut c2s = Vec::with_capacity(THRESHOLD_FACTORS.len());
    for &factor in &THRESHOLD_FACTORS {
        c2s.push(if factor == 1.0 {
            h.c2
        } else {
            let target = factor * threshold;
            c2_for_threshold(design, target).map_err(|source| EvalError::Sweep {
                trial: index,
                target,
                source,
            })?
        });
    }
    let mut sweep = Vec::with_capacity(TRIGGERS.len());
    for (spec, at_design) in TRIGGERS.iter().zip(&triggers) {
        let mut verdicts = Vec::with_capacity(THRESHOLD_FACTORS.len());
        for j in 0..THRESHOLD_FACTORS.len() {
            let mut s = v.scenario.clone();
            s.hddm.sigma_noise = spec.sigma_noise;
            let design_point = if spec.kind == TriggerKind::Baseline {
                s.baseline.dwell = DWELLS[j];
                DWELLS[j] == v.scenario.baseline.dwell
            } else {
                s.hddm.c2 = c2s[j];
                THRESHOLD_FACTORS[j] == 1.0
            };
            if design_point {
                verdicts.push(at_design.verdict);
                continue;
            }
            let out = sim(Arc::new(s), spec.kind, &mut Discard)?;
            verdicts.push(judge(&truth, subject(&out).episodes.iter().map(|e| e.on)));
        }
        sweep.push(verdicts);
    }

    Ok(TrialResult {
        index,
        kind: v.kind,
        params: v.params,
        seed: v.seed,
        threshold,
        truth,
        triggers,
        sweep,
    })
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

/// Runs a study on `config.jobs` threads; `progress` gets the fraction of
/// trials done, from the calling thread, about ten times a second.
pub fn run_study(config: &StudyConfig, progress: &mut dyn FnMut(f64)) -> Result<Study, EvalError> {
    if config.trials == 0 {
        return Err(EvalError::BadInput("--trials must be at least 1".into()));
    }
    if config.jobs == 0 {
        return Err(EvalError::BadInput("--jobs must be at least 1".into()));
    }
    let paper = variant::paper();
    let n = config.trials as usize;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new(vec![None; n]);
    let first_error: Mutex<Option<EvalError>> = Mutex::new(None);
    let jobs = config.jobs.min(n);
    let running = AtomicUsize::new(jobs);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    let v = variant::variant(&paper, config.family, config.seed, i as u32);
                    match run_trial(&v, i as u32) {
                        Ok(r) => results.lock().expect("no worker panics holding it")[i] = Some(r),
                        Err(e) => {
                            failed.store(true, Ordering::Relaxed);
                            first_error
                                .lock()
                                .expect("no worker panics holding it")
                                .get_or_insert(e);
                        }
                    }
                    done.fetch_add(1, Ordering::Relaxed);
                }
                running.fetch_sub(1, Ordering::Release);
            });
        }
        while running.load(Ordering::Acquire) > 0 {
            progress(done.load(Ordering::Relaxed) as f64 / n as f64);
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    if let Some(e) = first_error.into_inner().expect("workers joined") {
        return Err(e);
    }
    progress(1.0);
    let trials = results
        .into_inner()
        .expect("workers joined")
        .into_iter()
        .map(|r| r.expect("every trial ran"))
        .collect();
    Ok(summarize(config, trials))
}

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

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), EvalError> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| EvalError::Io { path: path.to_path_buf(), source: e.into() })?;
    text.push('\n');
    std::fs::write(path, text).map_err(io_err(path))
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
    write_json(&dir.join("eval.json"), &study.report)?;
    write_json(&dir.join("summary.json"), &study.report)?;
    write_json(&dir.join("sweep.json"), &study.sweeps)?;
    let csv = dir.join("trials.csv");
    std::fs::write(&csv, trials_csv(&study.trials)).map_err(io_err(&csv))?;
    if plots {
        plots::write_plots(dir, study)?;
    }
    Ok(())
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
    fn onset_is_the_first_time_within_a_centimetre_of_the_rest() {
        let track: Vec<(f64, [f64; 2])> =
            (0..100).map(|k| (k as f64 * 0.1, [(k.min(50)) as f64 * 0.003, 0.0])).collect();
        let truth = GroundTruth::from_track(&track, None);
        assert!((truth.rest[0] - 0.15).abs() < 1e-12);
        // 0.15 - 0.003 k <= 0.01  <=>  k >= 46.7.
        assert!((truth.onset.unwrap() - 4.7).abs() < 1e-12);
        assert_eq!(GroundTruth::from_track(&track, Some(3.0)).onset, None);
    }

    #[test]
    fn percentiles_interpolate() {
        assert_eq!(percentile(&mut [], 0.5), None);
        assert_eq!(percentile(&mut [3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert!((percentile(&mut [0.0, 10.0], 0.9).unwrap() - 9.0).abs() < 1e-12);
    }

    #[test]
    fn c2_search_hits_the_scaled_threshold() {
        let design = ThresholdDesign { drift: 1.0, sigma: 1.2, c1: 1.0, c2: 60.0, p0: 0.1 };
        let zeta = design.solve().unwrap().threshold;
        for f in [0.5, 2.0] {
            let c2 = c2_for_threshold(design, f * zeta).unwrap();
            let z = ThresholdDesign { c2, ..design }.solve().unwrap().threshold;
            assert!((z / (f * zeta) - 1.0).abs() < 1e-3, "{f}: {z}");
        }
    }

    /// Eval's timing on the paper's robot 2 equals the full three-robot `simulate`'s.
    #[test]
    fn paper_subject_times_equal_the_full_simulation() {
        let paper = variant::paper();
        let trial = run_trial(&variant::paper_subject(&paper), 0).unwrap();
        let full = simulate(
            Arc::new(paper.clone()),
            SimConfig { seed: 0, trigger: TriggerKind::Hddm },
            &mut Discard,
            &mut |_| {},
        )
        .unwrap();
        let r2 = &full.robots[1];
        let hddm = &trial.triggers[0];
        assert_eq!(hddm.episodes, r2.episodes.iter().map(|e| e.on).collect::<Vec<_>>());
        assert_eq!(hddm.goal_reached_at, r2.goal_reached_at);
        assert!((hddm.episodes[0] - 6.23).abs() < 1e-9);
        assert!(trial.truth.stuck(), "{:?}", trial.truth);
        let delay = hddm.verdict.delay.unwrap();
        assert!(!hddm.verdict.false_alarm && (0.0..1.0).contains(&delay), "{delay}");
    }
}
