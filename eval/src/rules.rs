//! The rule grid: every rule's first alarm over a grid of its parameters,
//! scored on the no-intervention counterfactual alone.
//!
//! Up to a rule's first alarm the run with the operator *is* the
//! counterfactual (the operator acts only on alarms; the `trial` tests check
//! it), so the first alarm a rule raises on the counterfactual is the one it
//! would raise in the closed loop, and one run per trial scores the whole
//! grid. What the closed loop adds (nuisance alarms, completion) is measured
//! for the station's triggers only, at their operating points.
//!
//! The rules ([`RULE_FAMILIES`]), all with the station's episode logic (a
//! rule's first rising edge is its first alarm; none once the subject is at
//! its goal):
//! - `speed-true`, `speed-diff`, `speed-window-W`: the slow-speed rule
//!   (slower than a bound for a dwell time) on the agent's reported
//!   velocity (the station's baseline), on finite differences of consecutive
//!   seen positions, and on the displacement over the last `W` s divided by
//!   `W` (W = 0.5, 1, 2 s; undefined, so not slow, until `W` s have passed);
//!   each over [`SPEED_BOUNDS`] x [`DWELL_GRID`];
//! - `cusum-lag`: Page's CUSUM on the rate of the signed lag along the path,
//!   `S_k = max(0, S_{k-1} + (dL/dt - k) dt)`, alarm at `S >= h`: the
//!   classical detector of a rise in the mean lag rate by more than `k`;
//!   over [`CUSUM_ALLOWANCES`] x [`CUSUM_HEIGHTS`];
//! - `hddm`, `hddm-lag`: Z without decision noise (the distance to the
//!   preset, the signed lag) reaching a factor of [`THRESHOLD_FACTORS`]
//!   times the designed zeta.
//!
//! Every signal but `speed-true` reads the positions the station sees: with
//! the condition's position noise, drawn here per trial from its own seed as
//! the station draws it (white, Gaussian, per axis and sample).
//!
//! **Design and report seeds.** Even trials are design trials, odd trials
//! report trials. For each family and each false-alarm rate `r` of
//! [`FALSE_ALARM_RATES`], the operating point is chosen on the design trials
//! (the highest detection rate whose false-alarm rate is at most `r`, then
//! the shorter median delay) and its rates are reported on the report
//! trials, which took no part in the choice, with 95 % percentile-bootstrap
//! intervals of its detection rate, false-alarm rate and median delay
//! resampling the report trials (`crate::score::rate_intervals`, the
//! closed-loop triggers' own intervals; seeded by the study seed, the family
//! and the grid point, so deterministic). They are the report trials' sampling
//! error only: the choice made on the design trials is taken as given. The Pareto front of a family is
//! its grid points on the report trials that no other point beats in all of
//! false-alarm rate, detection rate and median delay.

use nalgebra::Vector2;
use serde::Serialize;
use swarm_runtime::scenario::{BaselineConfig, CusumConfig, Evidence, Scenario, SpeedSource};
use swarm_station::TriggerKind;
use swarm_station::hddm::PresetTrajectory;
use swarm_station::seen::SeenPosition;
use swarm_station::speed::SpeedEstimate;
use swarm_station::trigger::{LagCusum, SlowSpeedRule};

use crate::score::{judge, rate_intervals, rates, trigger_summary};
use crate::study::{
    EvalError, EventRates, FALSE_ALARM_RATES, RateIntervals, THRESHOLD_FACTORS, TrialResult,
    TriggerSummary, Verdict,
};

/// Speed bounds of the speed rules' grid (m/s); the paper's is 0.05.
pub const SPEED_BOUNDS: [f64; 6] = [0.02, 0.05, 0.1, 0.2, 0.3, 0.5];
/// Dwell times of the speed rules' grid (s); the paper's is 0.5.
pub const DWELL_GRID: [f64; 6] = [0.1, 0.25, 0.5, 1.0, 2.0, 4.0];
/// Allowances `k` of the CUSUM's grid (m/s of lag rate).
pub const CUSUM_ALLOWANCES: [f64; 4] = [0.1, 0.2, 0.4, 0.6];
/// Alarm heights `h` of the CUSUM's grid (m).
pub const CUSUM_HEIGHTS: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
/// Windows of the windowed-displacement speed rules (s).
pub const WINDOWS: [f64; 3] = [0.5, 1.0, 2.0];

/// What a rule family watches.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Signal {
    /// The reported speed.
    TrueSpeed,
    /// Speed from consecutive seen positions.
    DifferencedSpeed,
    /// Displacement of the seen position over a window (s) per second.
    WindowedSpeed(f64),
    /// Distance from the preset (m).
    Norm,
    /// Signed lag along the path (m).
    Lag,
}

/// How a family turns its signal and a grid point into alarms.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Detector {
    /// [`SlowSpeedRule`] with `(speed bound, dwell)`.
    Slow,
    /// Page's CUSUM of the signal's rate with `(allowance, height)`.
    Cusum,
    /// The signal reaches `factor` times zeta.
    Threshold,
}

/// One family of rules and its grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleFamily {
    /// Name in tables and `rules.json`.
    pub name: &'static str,
    signal: Signal,
    detector: Detector,
}

impl RuleFamily {
    const fn new(name: &'static str, signal: Signal, detector: Detector) -> Self {
        Self { name, signal, detector }
    }

    /// What the grid's two parameters are (the threshold rules have one).
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self.detector {
            Detector::Slow => &["speed_below_m_s", "dwell_s"],
            Detector::Cusum => &["allowance_m_s", "height_m"],
            Detector::Threshold => &["threshold_factor"],
        }
    }

    /// The grid, in table order.
    pub fn grid(&self) -> Vec<Vec<f64>> {
        let pairs = |a: &[f64], b: &[f64]| {
            a.iter().flat_map(|&x| b.iter().map(move |&y| vec![x, y])).collect()
        };
        match self.detector {
            Detector::Slow => pairs(&SPEED_BOUNDS, &DWELL_GRID),
            Detector::Cusum => pairs(&CUSUM_ALLOWANCES, &CUSUM_HEIGHTS),
            Detector::Threshold => THRESHOLD_FACTORS.iter().map(|&f| vec![f]).collect(),
        }
    }

    /// Whether the family is a speed rule (the hypothesis's comparison).
    pub fn is_speed_rule(&self) -> bool {
        self.detector == Detector::Slow
    }

    /// Sets `scenario` up for the station to run this family's rule at grid
    /// point `p` closed loop, as the grid reads it (no decision noise), and
    /// returns the trigger that drives the episodes; `c2_for_factor` gives
    /// the error cost whose threshold is a factor times the designed zeta.
    pub fn configure(
        &self,
        p: &[f64],
        scenario: &mut Scenario,
        c2_for_factor: impl FnOnce(f64) -> Result<f64, EvalError>,
    ) -> Result<TriggerKind, EvalError> {
        scenario.hddm.sigma_noise = 0.0;
        Ok(match self.detector {
            Detector::Threshold => {
                scenario.hddm.evidence =
                    if self.signal == Signal::Lag { Evidence::Lag } else { Evidence::Norm };
                if p[0] != 1.0 {
                    scenario.hddm.c2 = c2_for_factor(p[0])?;
                }
                TriggerKind::Hddm
            }
            Detector::Slow => {
                let (speed, window) = match self.signal {
                    Signal::DifferencedSpeed => (SpeedSource::Differenced, None),
                    Signal::WindowedSpeed(w) => (SpeedSource::Windowed, Some(w)),
                    _ => (SpeedSource::Reported, None),
                };
                scenario.baseline =
                    BaselineConfig { speed_below: p[0], dwell: p[1], speed, window };
                TriggerKind::Baseline
            }
            Detector::Cusum => {
                scenario.cusum = CusumConfig { allowance: p[0], height: p[1] };
                TriggerKind::CusumLag
            }
        })
    }
}

/// The families, in table order.
pub const RULE_FAMILIES: [RuleFamily; 8] = [
    RuleFamily::new("hddm", Signal::Norm, Detector::Threshold),
    RuleFamily::new("hddm-lag", Signal::Lag, Detector::Threshold),
    RuleFamily::new("speed-true", Signal::TrueSpeed, Detector::Slow),
    RuleFamily::new("speed-diff", Signal::DifferencedSpeed, Detector::Slow),
    RuleFamily::new("speed-window-0.5", Signal::WindowedSpeed(WINDOWS[0]), Detector::Slow),
    RuleFamily::new("speed-window-1", Signal::WindowedSpeed(WINDOWS[1]), Detector::Slow),
    RuleFamily::new("speed-window-2", Signal::WindowedSpeed(WINDOWS[2]), Detector::Slow),
    RuleFamily::new("cusum-lag", Signal::Lag, Detector::Cusum),
];

/// The subject's counterfactual as the rules read it, up to its goal.
#[derive(Debug, Clone)]
pub struct Counterfactual<'a> {
    /// Sample times (s), oldest first.
    pub t: &'a [f64],
    /// True positions (m).
    pub positions: &'a [[f64; 2]],
    /// Reported speeds (m/s).
    pub speeds: &'a [f64],
    /// The subject's preset trajectory.
    pub preset: PresetTrajectory,
    /// The designed threshold zeta (m).
    pub threshold: f64,
    /// When the subject reached its goal, if it did.
    pub goal_reached_at: Option<f64>,
    /// Position noise of the station's view (m per axis).
    pub position_noise: f64,
    /// The run's seed, which seeds that noise.
    pub seed: u64,
    /// The subject's robot id (which picks its noise stream).
    pub robot: u32,
}

impl Counterfactual<'_> {
    /// The positions the station sees: its own noise stream, so the
    /// closed-loop runs see the same positions up to their first alarm.
    fn seen(&self) -> Vec<Vector2<f64>> {
        let mut seen = SeenPosition::new(self.position_noise, self.seed, self.robot);
        self.positions.iter().map(|&p| seen.of(Vector2::from(p))).collect()
    }

    /// The samples before the goal.
    fn len(&self) -> usize {
        let goal = self.goal_reached_at.unwrap_or(f64::INFINITY);
        self.t.iter().take_while(|&&t| t < goal).count().min(self.positions.len())
    }

    /// `signal` per sample before the goal, as the station computes it; NaN
    /// where it is undefined.
    fn signal(&self, signal: Signal, seen: &[Vector2<f64>]) -> Vec<f64> {
        let n = self.len();
        let t = self.t;
        let estimate = |speed, window| {
            let config = BaselineConfig { speed_below: 0.0, dwell: 0.0, speed, window };
            // Only the seen positions are read: the reported velocity is not.
            let mut e = SpeedEstimate::new(&config, t.get(1).map_or(1.0, |t1| t1 - t[0]));
            (0..n).map(|k| e.update(t[k], Vector2::zeros(), seen[k])).collect()
        };
        match signal {
            Signal::TrueSpeed => self.speeds[..n].to_vec(),
            Signal::DifferencedSpeed => estimate(SpeedSource::Differenced, None),
            Signal::WindowedSpeed(w) => estimate(SpeedSource::Windowed, Some(w)),
            Signal::Norm => (0..n).map(|k| (self.preset.position(t[k]) - seen[k]).norm()).collect(),
            Signal::Lag => (0..n).map(|k| self.preset.lag(t[k], seen[k])).collect(),
        }
    }

    /// The first alarm of every rule of every family, in [`RULE_FAMILIES`]
    /// and grid order.
    pub fn first_alarms(&self) -> Vec<Vec<Option<f64>>> {
        let seen = self.seen();
        RULE_FAMILIES
            .iter()
            .map(|family| {
                let signal = self.signal(family.signal, &seen);
                family
                    .grid()
                    .iter()
                    .map(|p| first_alarm(family.detector, p, self.t, &signal, self.threshold))
                    .collect()
            })
            .collect()
    }
}

/// The first alarm of `detector` at grid point `p` on `signal` (sampled at `t`).
fn first_alarm(detector: Detector, p: &[f64], t: &[f64], signal: &[f64], zeta: f64) -> Option<f64> {
    match detector {
        Detector::Slow => {
            let mut rule = SlowSpeedRule::new(p[0], p[1]);
            signal.iter().zip(t).find(|&(&s, &t)| rule.update(t, s, false)).map(|(_, &t)| t)
        }
        Detector::Cusum => {
            let mut rule = LagCusum::new(CusumConfig { allowance: p[0], height: p[1] });
            signal.iter().zip(t).find(|&(&s, &t)| rule.update(t, s, false)).map(|(_, &t)| t)
        }
        Detector::Threshold => {
            let level = p[0] * zeta;
            signal.iter().zip(t).find(|&(&z, _)| z >= level).map(|(_, &t)| t)
        }
    }
}

/// Whether trial `index` is a design trial (else a report trial).
pub fn is_design(index: u32) -> bool {
    index.is_multiple_of(2)
}

/// One grid point over the trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RulePoint {
    /// Its parameters, named by the family's `parameter_names`.
    pub parameters: Vec<f64>,
    /// Against the trap, on the design trials.
    pub design: EventRates,
    /// Against the trap, on the report trials.
    pub report: EventRates,
    /// Whether it is on the family's Pareto front (report trials).
    pub pareto: bool,
}

/// A family's operating point at one false-alarm rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// The false-alarm rate it was chosen at.
    pub false_alarm_rate: f64,
    /// Its parameters; `None` when no grid point stays within the rate on
    /// the design trials.
    pub parameters: Option<Vec<f64>>,
    /// Its rates on the design trials (what it was chosen by).
    pub design: Option<EventRates>,
    /// Its rates on the report trials.
    pub report: Option<EventRates>,
    /// Their 95 % bootstrap intervals over the report trials.
    pub report_ci95: Option<RateIntervals>,
    /// The point run closed loop, with the scripted operator, on the
    /// report trials: completion, nuisance alarms, robot-time lost (its
    /// `trap` rates equal `report`: up to the first alarm the run is the
    /// counterfactual). At [`CLOSED_LOOP_RATE`] only; `None` elsewhere.
    pub closed_loop: Option<TriggerSummary>,
}

/// The false-alarm rate whose operating points also run closed loop: one
/// point per family keeps the study's cost at one more run per family and
/// report trial.
pub const CLOSED_LOOP_RATE: f64 = 0.05;

/// One family over the trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyReport {
    /// Family name.
    pub family: &'static str,
    /// What its parameters are.
    pub parameter_names: &'static [&'static str],
    /// Every grid point.
    pub points: Vec<RulePoint>,
    /// The operating point at each of [`FALSE_ALARM_RATES`].
    pub operating: Vec<OperatingPoint>,
}

/// The declared hypothesis, tested on the report trials: the HDDM's median
/// delay at its 5 % operating point is lower than that of the best speed
/// rule. The best speed rule is chosen on the design trials: of the speed
/// families whose 5 % point detects at least as many traps as the HDDM's
/// there, the one with the lowest median delay there; the report trials
/// take no part in the choice.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hypothesis {
    /// The HDDM's median signed delay (s).
    pub hddm_delay_p50: Option<f64>,
    /// The best speed rule family.
    pub best_speed_rule: Option<&'static str>,
    /// Its median signed delay (s).
    pub best_speed_rule_delay_p50: Option<f64>,
    /// `hddm_delay_p50 < best_speed_rule_delay_p50`; `None` if either is
    /// missing (a family without a 5 % point, or whose 5 % point detects
    /// nothing on the report trials).
    pub holds: Option<bool>,
}

/// Version of `rules.json`'s layout. 2: operating points carry their
/// design-trial rates, and the best speed rule is chosen on them. 3:
/// operating points carry bootstrap intervals of their report-trial rates
/// (`report_ci95`). 4: the 5 % operating points carry their closed-loop
/// summaries (`closed_loop`).
pub const RULES_SCHEMA_VERSION: u32 = 4;

/// Mixed into the study seed for the operating points' bootstrap streams.
const RULES_BOOTSTRAP_STREAM: u64 = 0x7275_6c65_5f63_6939;

/// `rules.json`: the whole grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuleReport {
    /// [`RULES_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Design trials.
    pub design_trials: u32,
    /// Report trials.
    pub report_trials: u32,
    /// Per family, in [`RULE_FAMILIES`] order.
    pub families: Vec<FamilyReport>,
    /// The hypothesis.
    pub hypothesis: Hypothesis,
}

/// Whether `a` beats `b` in every one of false-alarm rate, detection rate
/// and median delay, strictly in one.
fn dominates(a: &EventRates, b: &EventRates) -> bool {
    let key = |r: &EventRates| {
        [
            r.false_alarm_rate.unwrap_or(1.0),
            -r.detection_rate.unwrap_or(0.0),
            r.delay_p50.unwrap_or(f64::INFINITY),
        ]
    };
    let (a, b) = (key(a), key(b));
    a.iter().zip(&b).all(|(x, y)| x <= y) && a.iter().zip(&b).any(|(x, y)| x < y)
}

/// The index of the grid point chosen on the design trials at false-alarm
/// rate `rate`.
fn choose(points: &[RulePoint], rate: f64) -> Option<usize> {
    // No negative design trial: nothing shows the point stays within.
    let within =
        |(_, p): &(usize, &RulePoint)| p.design.false_alarm_rate.is_some_and(|r| r <= rate + 1e-12);
    let d = |p: &RulePoint| p.design.detection_rate.unwrap_or(0.0);
    let delay = |p: &RulePoint| p.design.delay_p50.unwrap_or(f64::INFINITY);
    let best = points
        .iter()
        .enumerate()
        .filter(within)
        .max_by(|(_, a), (_, b)| d(a).total_cmp(&d(b)).then(delay(b).total_cmp(&delay(a))));
    best.map(|(g, _)| g)
}

/// Aggregates the trials' first alarms (`TrialResult::rules`) of a study
/// seeded with `seed` (which seeds the bootstrap).
pub fn summarize_rules(trials: &[TrialResult], seed: u64) -> RuleReport {
    let verdicts = |f: usize, g: usize, design: bool| {
        trials
            .iter()
            .filter(move |t| is_design(t.index) == design)
            .map(move |t| judge(t.truth.onset, t.rules[f][g].as_slice()))
    };
    // Per grid point, so a point chosen at two rates has one interval.
    let stream = |f: usize, g: usize| seed ^ RULES_BOOTSTRAP_STREAM ^ ((f as u64) << 16 | g as u64);
    let families: Vec<FamilyReport> = RULE_FAMILIES
        .iter()
        .enumerate()
        .map(|(f, family)| {
            let mut points: Vec<RulePoint> = family
                .grid()
                .into_iter()
                .enumerate()
                .map(|(g, parameters)| RulePoint {
                    parameters,
                    design: rates(verdicts(f, g, true)),
                    report: rates(verdicts(f, g, false)),
                    pareto: false,
                })
                .collect();
            for i in 0..points.len() {
                points[i].pareto = !points.iter().any(|q| dominates(&q.report, &points[i].report));
            }
            let operating = FALSE_ALARM_RATES
                .iter()
                .map(|&rate| {
                    let g = choose(&points, rate);
                    let chosen = g.map(|g| &points[g]);
                    OperatingPoint {
                        false_alarm_rate: rate,
                        parameters: chosen.map(|p| p.parameters.clone()),
                        design: chosen.map(|p| p.design),
                        report: chosen.map(|p| p.report),
                        report_ci95: g.map(|g| {
                            let report: Vec<Verdict> = verdicts(f, g, false).collect();
                            rate_intervals(&report, stream(f, g))
                        }),
                        closed_loop: None,
                    }
                })
                .collect();
            FamilyReport {
                family: family.name,
                parameter_names: family.parameter_names(),
                points,
                operating,
            }
        })
        .collect();
    let count = |design| trials.iter().filter(|t| is_design(t.index) == design).count() as u32;
    RuleReport {
        schema_version: RULES_SCHEMA_VERSION,
        design_trials: count(true),
        report_trials: count(false),
        hypothesis: hypothesis(&families),
        families,
    }
}

/// Where [`CLOSED_LOOP_RATE`] (5 %) is in [`FALSE_ALARM_RATES`].
fn at_5_index() -> usize {
    FALSE_ALARM_RATES.iter().position(|&r| r == CLOSED_LOOP_RATE).expect("5 % is a rate")
}

/// A family's operating point at 5 % false alarms.
fn at_5(f: &FamilyReport) -> &OperatingPoint {
    &f.operating[at_5_index()]
}

/// Each family's 5 % operating point, in [`RULE_FAMILIES`] order: what
/// `crate::trial::run_operating_points` runs closed loop.
pub fn closed_loop_points(report: &RuleReport) -> Vec<Option<Vec<f64>>> {
    report.families.iter().map(|f| at_5(f).parameters.clone()).collect()
}

/// Mixed into the study seed for the closed-loop operating points' streams.
const CLOSED_LOOP_STREAM: u64 = 0x6c6f_6f70_5f70_7473;

/// Summarizes the trials' closed-loop runs at the 5 % points (their
/// `operating`) into `report`, in a study seeded with `seed`.
pub fn summarize_closed_loop(report: &mut RuleReport, trials: &[TrialResult], seed: u64) {
    for (f, family) in report.families.iter_mut().enumerate() {
        let runs: Vec<_> =
            trials.iter().filter_map(|t| Some((t, t.operating.get(f)?.as_ref()?))).collect();
        let point = &mut family.operating[at_5_index()];
        point.closed_loop = (point.parameters.is_some() && !runs.is_empty())
            .then(|| trigger_summary(family.family, &runs, seed ^ CLOSED_LOOP_STREAM ^ f as u64));
    }
}

fn hypothesis(families: &[FamilyReport]) -> Hypothesis {
    let hddm = at_5(&families[0]);
    let hddm_detection = hddm.design.and_then(|r| r.detection_rate).unwrap_or(0.0);
    // The best speed rule is chosen on the design trials too, among those
    // detecting at least as much as the HDDM there (a rule that is fast
    // because it catches fewer traps is not better); only then are the
    // report trials read.
    let best = families
        .iter()
        .zip(&RULE_FAMILIES)
        .filter(|(_, spec)| spec.is_speed_rule())
        .filter_map(|(f, _)| {
            let design = at_5(f).design?;
            (design.detection_rate? >= hddm_detection).then_some((f, design.delay_p50?))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(f, _)| f);
    let report_delay = |f: &FamilyReport| at_5(f).report.and_then(|r| r.delay_p50);
    let hddm_delay_p50 = report_delay(&families[0]);
    let best_speed_rule_delay_p50 = best.and_then(report_delay);
    Hypothesis {
        hddm_delay_p50,
        best_speed_rule: best.map(|f| f.family),
        best_speed_rule_delay_p50,
        holds: hddm_delay_p50.zip(best_speed_rule_delay_p50).map(|(h, b)| h < b),
    }
}

#[cfg(test)]
pub(crate) mod tests;
