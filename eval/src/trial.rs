//! One trial of the study: the no-intervention counterfactual and the same
//! robot's no-intervention run without obstacles (and without family
//! `head-on`'s peer), which give the ground
//! truth; every trigger of [`TRIGGERS`] with the scripted operator; and the
//! sweeps. Every run is [`simulate`] itself, the oracle; a trial depends only
//! on its variant.

use std::sync::Arc;

use swarm_runtime::scenario::Scenario;
use swarm_sim::lockstep::{SimConfig, simulate};
use swarm_sim::record::{Discard, EventRow, Recorder, RobotResult, RunOutcome, TraceRow};
use swarm_station::TriggerKind;
use swarm_station::episode::EpisodeOutcome;
use swarm_station::threshold::{ThresholdDesign, ThresholdError};

use swarm_station::hddm::PresetTrajectory;

use crate::forecast::ForecastTally;
use crate::rules::{Counterfactual, RULE_FAMILIES};
use crate::score::judge;
use crate::study::{
    DWELLS, EvalError, FORECAST_NOISE, GroundTruth, NEEDS_HELP_LATENESS, THRESHOLD_FACTORS,
    TRIGGERS, TrialResult, TriggerTrial, Verdict,
};
use crate::variant::{SUBJECT, Variant, VariantKind};

/// A recorder keeping one robot's positions and decision information.
#[derive(Debug, Default)]
pub struct TrackRecorder {
    robot: u32,
    /// `(t, position)` per step, oldest first.
    pub track: Vec<(f64, [f64; 2])>,
    /// `(t, Z)` per step, oldest first.
    pub z: Vec<(f64, f64)>,
    /// Reported speed (m/s) per step, oldest first.
    pub speed: Vec<f64>,
}

impl TrackRecorder {
    /// Keeps robot `robot`'s positions.
    pub fn new(robot: u32) -> Self {
        Self {
            robot,
            track: Vec::with_capacity(4096),
            z: Vec::with_capacity(4096),
            speed: Vec::with_capacity(4096),
        }
    }
}

impl Recorder for TrackRecorder {
    fn tick(&mut self, rows: &[TraceRow], _: &[EventRow]) -> std::io::Result<()> {
        for r in rows.iter().filter(|r| r.robot == self.robot) {
            self.track.push((r.t, [r.x, r.y]));
            self.z.push((r.t, r.decision_info));
            self.speed.push(r.vx.hypot(r.vy));
        }
        Ok(())
    }
}
fn with_noise(scenario: &Scenario, sigma_noise: f64) -> Arc<Scenario> {
    let mut s = scenario.clone();
    s.hddm.sigma_noise = sigma_noise;
    Arc::new(s)
}
fn subject(outcome: &RunOutcome) -> &RobotResult {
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
/// The error cost of every threshold factor of the sweep (the design's
/// own at 1) for variant `v` whose designed threshold is `threshold`.
fn sweep_costs(v: &Variant, threshold: f64, index: u32) -> Result<Vec<f64>, EvalError> {
    let h = v.scenario.hddm;
    let design = ThresholdDesign::of(&h);
    THRESHOLD_FACTORS
        .iter()
        .map(|&factor| {
            if factor == 1.0 {
                return Ok(h.c2);
            }
            let target = factor * threshold;
            c2_for_threshold(design, target).map_err(|source| EvalError::Sweep {
                trial: index,
                target,
                source,
            })
        })
        .collect()
}

/// The no-intervention counterfactual of variant `v` (no decision noise),
/// its recorded track and the ground truth it gives against the same robot
/// with no obstacles and no peer (judged by pace for family `head-on`'s
/// meetings).
pub fn counterfactual(
    v: &Variant,
    index: u32,
) -> Result<(GroundTruth, TrackRecorder, RunOutcome), EvalError> {
    let sim = |scenario: Arc<Scenario>, rec: &mut dyn Recorder| {
        simulate(scenario, SimConfig { seed: v.seed, trigger: TriggerKind::None }, rec, &mut |_| {})
            .map_err(|source| EvalError::Sim { trial: index, source })
    };
    let quiet = with_noise(&v.scenario, 0.0);
    let mut rec = TrackRecorder::new(SUBJECT);
    let cf = sim(quiet.clone(), &mut rec)?;
    let mut open = (*quiet).clone();
    open.obstacles.clear();
    // Family head-on's peer goes too: the reference is the robot alone.
    open.robots.truncate(1);
    let mut reference_rec = TrackRecorder::new(SUBJECT);
    let reference = sim(Arc::new(open), &mut reference_rec)?;
    let mut truth = GroundTruth::from_track(
        &rec.track,
        subject(&cf).goal_reached_at,
        subject(&reference).goal_reached_at,
    );
    if v.kind.is_meeting() {
        let robot = &v.scenario.robots[SUBJECT as usize - 1];
        truth = truth.judged_by_pace(&rec.track, &reference_rec.track, robot.start, robot.goal);
    }
    Ok((truth, rec, cf))
}

/// Runs one trial: the counterfactual and the obstacle-free run, every
/// trigger, the sweeps.
pub fn run_trial(v: &Variant, index: u32) -> Result<TrialResult, EvalError> {
    let sim = |scenario: Arc<Scenario>, trigger: TriggerKind, rec: &mut dyn Recorder| {
        simulate(scenario, SimConfig { seed: v.seed, trigger }, rec, &mut |_| {})
            .map_err(|source| EvalError::Sim { trial: index, source })
    };
    let (truth, rec, cf) = counterfactual(v, index)?;
    let threshold = cf.threshold.threshold;
    // The forecast along the counterfactual, without and with decision
    // noise (the noisy one is its own run: the noise is drawn there).
    let mut noisy = TrackRecorder::new(SUBJECT);
    sim(with_noise(&v.scenario, FORECAST_NOISE), TriggerKind::None, &mut noisy)?;
    let forecast =
        [ForecastTally::of_run(&rec.z, threshold), ForecastTally::of_run(&noisy.z, threshold)];
    let rules = rule_alarms(v, &rec, threshold, subject(&cf).goal_reached_at);

    let second = second_truth(v, index)?;
    let mut triggers = Vec::with_capacity(TRIGGERS.len());
    for spec in &TRIGGERS {
        let judged = Judged { truth: &truth, second: second.as_ref() };
        triggers.push(judged.closed_loop(v, index, spec.scenario(&v.scenario), spec.kind)?);
    }

    let c2s = sweep_costs(v, threshold, index)?;
    let mut sweep = Vec::with_capacity(TRIGGERS.len());
    for (spec, at_design) in TRIGGERS.iter().zip(&triggers) {
        let mut verdicts = Vec::with_capacity(THRESHOLD_FACTORS.len());
        for j in 0..THRESHOLD_FACTORS.len() {
            let mut s = spec.scenario(&v.scenario);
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
            let episodes: Vec<f64> = subject(&out).episodes.iter().map(|e| e.on).collect();
            verdicts.push(judge(truth.onset, &episodes));
        }
        sweep.push(verdicts);
    }

    Ok(TrialResult {
        index,
        kind: v.kind,
        params: v.params,
        seed: v.seed,
        threshold,
        reaction_delay: v.scenario.operator.reaction_delay,
        horizon: v.scenario.horizon,
        truth,
        second_truth: second,
        triggers,
        sweep,
        forecast,
        rules,
        operating: Vec::new(),
    })
}

/// What a closed-loop run of a trial is judged against.
#[derive(Debug, Clone, Copy)]
struct Judged<'a> {
    truth: &'a GroundTruth,
    second: Option<&'a GroundTruth>,
}

impl Judged<'_> {
    /// Variant `v` (trial `index`) run as `scenario` with `trigger` and the
    /// scripted operator, judged.
    fn closed_loop(
        self,
        v: &Variant,
        index: u32,
        scenario: Scenario,
        trigger: TriggerKind,
    ) -> Result<TriggerTrial, EvalError> {
        let out = simulate(
            Arc::new(scenario),
            SimConfig { seed: v.seed, trigger },
            &mut Discard,
            &mut |_| {},
        )
        .map_err(|source| EvalError::Sim { trial: index, source })?;
        let r = subject(&out);
        let episodes: Vec<f64> = r.episodes.iter().map(|e| e.on).collect();
        let help = NEEDS_HELP_LATENESS.iter().map(|&l| self.truth.needs_help(l));
        Ok(TriggerTrial {
            verdict: judge(self.truth.onset, &episodes),
            needs_help: help.map(|onset| judge(onset, &episodes)).collect(),
            second_trap: self.second.and_then(|truth| judge_second_trap(truth, r)),
            episodes,
            goal_reached_at: r.goal_reached_at,
        })
    }
}

/// Trial `trial` (of variant `v`) closed loop at every rule family's
/// operating point `points` (in [`RULE_FAMILIES`] order; `None` where the
/// family has none), judged as the triggers are.
pub fn run_operating_points(
    v: &Variant,
    trial: &TrialResult,
    points: &[Option<Vec<f64>>],
) -> Result<Vec<Option<TriggerTrial>>, EvalError> {
    let judged = Judged { truth: &trial.truth, second: trial.second_truth.as_ref() };
    let design = ThresholdDesign::of(&v.scenario.hddm);
    let c2_for_factor = |factor: f64| {
        let target = factor * trial.threshold;
        c2_for_threshold(design, target).map_err(|source| EvalError::Sweep {
            trial: trial.index,
            target,
            source,
        })
    };
    RULE_FAMILIES
        .iter()
        .zip(points)
        .map(|(family, point)| {
            let Some(p) = point else { return Ok(None) };
            let mut scenario = v.scenario.clone();
            let trigger = family.configure(p, &mut scenario, c2_for_factor)?;
            judged.closed_loop(v, trial.index, scenario, trigger).map(Some)
        })
        .collect()
}

/// The second trap's truth of a variant with a second pair
/// ([`VariantKind::TwoPairs`]; `None` for any other): the ground truth of
/// the no-intervention run of the same variant (both pairs, no decision
/// noise) whose robot starts at the first task's waypoint, where the first
/// rescue leaves it (the task ends within its `eps` of it), at time 0. Its
/// onset is a time since that start. A trap there is whatever catches the
/// robot after the rescue: mostly the second pair, but the first one again
/// where its task's waypoint does not clear it. The wind of that run is
/// drawn afresh from the trial's seed, not continued from the closed-loop
/// run's; it has no needs-help event.
pub fn second_truth(v: &Variant, index: u32) -> Result<Option<GroundTruth>, EvalError> {
    if v.kind != VariantKind::TwoPairs {
        return Ok(None);
    }
    let mut s = (*with_noise(&v.scenario, 0.0)).clone();
    s.robots[SUBJECT as usize - 1].start = s.operator.tasks[0].waypoint;
    let mut rec = TrackRecorder::new(SUBJECT);
    let out = simulate(
        Arc::new(s),
        SimConfig { seed: v.seed, trigger: TriggerKind::None },
        &mut rec,
        &mut |_| {},
    )
    .map_err(|source| EvalError::Sim { trial: index, source })?;
    Ok(Some(GroundTruth::from_track(&rec.track, subject(&out).goal_reached_at, None)))
}

/// A closed-loop run `r` judged against the second trap `truth`
/// ([`second_truth`]): the robot is released when its first completed
/// episode closes, which must be episode 1 (whose task is the first
/// trap's: the second counterfactual starts at its waypoint); the first
/// alarm after the release is judged against the release time plus the
/// second trap's onset, later ones are nuisance alarms. `None` when no
/// episode 1 completed (the run never reached the second stage the truth
/// is about).
pub fn judge_second_trap(truth: &GroundTruth, r: &RobotResult) -> Option<Verdict> {
    let release = r.episodes.iter().find(|e| e.outcome == EpisodeOutcome::Completed)?;
    if release.number != 1 {
        return None;
    }
    let released_at = release.off?;
    let later: Vec<f64> = r.episodes.iter().map(|e| e.on).filter(|&on| on > released_at).collect();
    Some(judge(truth.onset.map(|onset| released_at + onset), &later))
}

/// The first alarms of the offline rule grid on the counterfactual `rec`.
fn rule_alarms(
    v: &Variant,
    rec: &TrackRecorder,
    threshold: f64,
    goal_reached_at: Option<f64>,
) -> Vec<Vec<Option<f64>>> {
    let robot = &v.scenario.robots[SUBJECT as usize - 1];
    let (t, positions): (Vec<f64>, Vec<[f64; 2]>) = rec.track.iter().copied().unzip();
    Counterfactual {
        t: &t,
        positions: &positions,
        speeds: &rec.speed,
        preset: PresetTrajectory::new(
            robot.start.into(),
            robot.goal.into(),
            v.scenario.preset_speed(robot),
        ),
        threshold,
        goal_reached_at,
        position_noise: v.scenario.hddm.position_noise,
        seed: v.seed,
        robot: SUBJECT,
    }
    .first_alarms()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rules::RuleFamily;
    use crate::study::Outcome;
    use crate::variant;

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
        assert_eq!(hddm.verdict.outcome, Outcome::TruePositive);
        let delay = hddm.verdict.delay.unwrap();
        assert!((0.0..1.0).contains(&delay), "{delay}");
        // A trap needs help at every lateness; the obstacle-free robot arrives.
        assert!(trial.truth.reference_goal_at.is_some());
        assert!(hddm.needs_help.iter().all(|v| v.outcome == Outcome::TruePositive));
    }

    /// On a two-traps mission where both counterfactuals fail, the HDDM
    /// with re-timing raises an alarm on the second trap after the first
    /// rescue; without re-timing Z stays above the threshold after the
    /// rescue, the station never re-arms and the same trap is missed.
    #[test]
    fn with_re_timing_the_hddm_detects_a_second_trap_it_misses_without() {
        let paper = variant::paper();
        let hddm = |v: &Variant, retime: bool| {
            let mut s = v.scenario.clone();
            s.hddm.retime_after_intervention = retime;
            let config = SimConfig { seed: v.seed, trigger: TriggerKind::Hddm };
            let out = simulate(Arc::new(s), config, &mut Discard, &mut |_| {}).unwrap();
            subject(&out).clone()
        };
        let mut checked = 0;
        for i in 0..60 {
            let v = variant::variant(&paper, variant::Family::TwoTraps, 4, i);
            let Some(truth) = second_truth(&v, i).unwrap() else { continue };
            checked += 1;
            if !truth.stuck() {
                continue;
            }
            let on = judge_second_trap(&truth, &hddm(&v, true));
            if on.map(|v| v.outcome) != Some(Outcome::TruePositive) {
                continue;
            }
            let off = judge_second_trap(&truth, &hddm(&v, false)).expect("the first rescue");
            assert_eq!(off.outcome, Outcome::Missed, "trial {i}: {off:?}");
            assert!(on.unwrap().delay.is_some(), "trial {i}");
            return;
        }
        panic!("no second trap detected with re-timing in {checked} two-pair variants");
    }

    /// Up to a trigger's first alarm the run with the operator is the
    /// counterfactual, which is why only the first alarm is judged.
    #[test]
    fn the_operator_run_follows_the_counterfactual_until_the_first_alarm() {
        let paper = variant::paper();
        let track = |v: &Variant, noise: f64, trigger: TriggerKind| {
            let mut rec = TrackRecorder::new(SUBJECT);
            let out = simulate(
                with_noise(&v.scenario, noise),
                SimConfig { seed: v.seed, trigger },
                &mut rec,
                &mut |_| {},
            )
            .unwrap();
            (rec.track, subject(&out).episodes.first().map(|e| e.on), subject(&out).goal_reached_at)
        };
        // A windy trap.
        let (windy, cf) = (0..60)
            .map(|i| variant::variant(&paper, variant::Family::LocalMinima, 5, i))
            .filter(|v| v.scenario.wind.is_some() && v.kind == variant::VariantKind::Pair)
            .find_map(|v| {
                let (cf, _, goal) = track(&v, 0.0, TriggerKind::None);
                goal.is_none().then_some((v, cf))
            })
            .expect("a windy trap in 60 draws");
        for (noise, trigger) in [(0.5, TriggerKind::Hddm), (0.0, TriggerKind::Baseline)] {
            let (run, first, _) = track(&windy, noise, trigger);
            let first = first.expect("an alarm");
            let k = run.iter().take_while(|(t, _)| *t <= first).count();
            assert!(k > 100, "{trigger:?} alarm at {first}");
            assert_eq!(run[..k], cf[..k], "{trigger:?}");
        }
    }

    /// The rule grid scores each family on the counterfactual alone; that is
    /// right only if the station, running the same rule closed loop, raises
    /// its first episode exactly at the grid's first alarm. Checked under
    /// position noise and wind, where the station's own noise stream and
    /// its speed estimates must be what the grid reads.
    #[test]
    fn every_family_s_offline_first_alarm_is_the_closed_loop_s_first_episode() {
        let paper = variant::paper();
        let point = |f: &RuleFamily| match f.parameter_names().len() {
            1 => vec![1.0],
            _ if f.is_speed_rule() => vec![0.5, 0.1],
            _ => vec![0.2, 1.0],
        };
        let points: Vec<Option<Vec<f64>>> = RULE_FAMILIES.iter().map(|f| Some(point(f))).collect();
        let mut alarms = [0; RULE_FAMILIES.len()];
        for i in 0..8 {
            let mut v = variant::variant(&paper, variant::Family::LocalMinima, 3, i);
            v.scenario.hddm.position_noise = 0.001;
            let trial = run_trial(&v, i).unwrap();
            let closed = run_operating_points(&v, &trial, &points).unwrap();
            for (f, family) in RULE_FAMILIES.iter().enumerate() {
                let g = family.grid().iter().position(|q| *q == point(family)).unwrap();
                let first = closed[f].as_ref().unwrap().episodes.first().copied();
                assert_eq!(first, trial.rules[f][g], "trial {i}, {}", family.name);
                alarms[f] += usize::from(first.is_some());
            }
        }
        assert!(alarms.iter().all(|&n| n > 0), "every family alarms somewhere: {alarms:?}");
    }

    /// Meeting the peer inside the gap, some subjects need help that the
    /// same variant without the peer does not: the peer, not the gap, makes
    /// the event.
    #[test]
    fn the_peer_in_the_gap_makes_a_subject_need_help() {
        let paper = variant::paper();
        let mut made = 0;
        for i in 0..40 {
            let v = variant::variant(&paper, variant::Family::HeadOn, 2, i);
            if v.kind != VariantKind::GapMeeting || !counterfactual(&v, i).unwrap().0.stuck() {
                continue;
            }
            let mut alone = v.clone();
            alone.scenario.robots.truncate(1);
            made += usize::from(!counterfactual(&alone, i).unwrap().0.stuck());
        }
        assert!(made >= 2, "{made}");
    }
}
