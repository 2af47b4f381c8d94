use super::*;
use crate::study::{GroundTruth, ONSET_RADIUS, Outcome, TriggerTrial, Verdict};
use crate::variant::{VariantKind, VariantParams};

/// A robot on the x axis, on schedule at 1 m/s until `stop` (s), then still;
/// sampled every 0.1 s for 10 s.
fn track(stop: f64) -> (Vec<f64>, Vec<[f64; 2]>, Vec<f64>) {
    let t: Vec<f64> = (0..100).map(|k| f64::from(k) * 0.1).collect();
    let positions = t.iter().map(|&t| [t.min(stop), 0.0]).collect();
    let speeds = t.iter().map(|&t| if t < stop { 1.0 } else { 0.0 }).collect();
    (t, positions, speeds)
}

fn counterfactual<'a>(t: &'a [f64], p: &'a [[f64; 2]], v: &'a [f64]) -> Counterfactual<'a> {
    Counterfactual {
        t,
        positions: p,
        speeds: v,
        preset: PresetTrajectory::new(Vector2::zeros(), Vector2::new(20.0, 0.0), 1.0),
        threshold: 1.0,
        goal_reached_at: None,
        position_noise: 0.0,
        seed: 7,
        robot: 1,
    }
}

fn family(name: &str) -> usize {
    RULE_FAMILIES.iter().position(|f| f.name == name).unwrap()
}

fn grid_index(name: &str, p: &[f64]) -> usize {
    RULE_FAMILIES[family(name)].grid().iter().position(|q| q == p).unwrap()
}

#[test]
fn a_windowed_speed_is_undefined_until_its_window_has_passed() {
    let (t, p, v) = track(100.0);
    let cf = counterfactual(&t, &p, &v);
    let seen = cf.seen();
    let w = cf.signal(Signal::WindowedSpeed(1.0), &seen);
    assert!(w[..10].iter().all(|s| s.is_nan()), "{:?}", &w[..11]);
    assert!(w[10..].iter().all(|s| (s - 1.0).abs() < 1e-9), "{:?}", &w[10..]);
    let d = cf.signal(Signal::DifferencedSpeed, &seen);
    assert!(d[0].is_nan() && (d[1] - 1.0).abs() < 1e-9);
}

/// Stuck at 3 s: every rule alarms after it, none before, each when its
/// own logic says.
#[test]
fn each_rule_alarms_on_a_stuck_robot_when_its_logic_says() {
    let (t, p, v) = track(3.0);
    let alarms = counterfactual(&t, &p, &v).first_alarms();
    let at = |name: &str, q: &[f64]| alarms[family(name)][grid_index(name, q)];
    let near = |x: Option<f64>, y: f64| x.is_some_and(|x| (x - y).abs() < 1e-9);
    // Speed 0 from 3 s; slow for 0.5 s at 3.5 s.
    assert!(near(at("speed-true", &[0.05, 0.5]), 3.5), "{:?}", at("speed-true", &[0.05, 0.5]));
    // The differenced speed is 0 from 3.1 s (the 3.0 sample still moved).
    assert!(near(at("speed-diff", &[0.05, 0.5]), 3.6), "{:?}", at("speed-diff", &[0.05, 0.5]));
    // Over 1 s the displacement falls below 0.05 m from 3.96 s: first at 4.0 s,
    // slow for 1 s at 5.0 s.
    assert!(
        near(at("speed-window-1", &[0.05, 1.0]), 5.0),
        "{:?}",
        at("speed-window-1", &[0.05, 1.0])
    );
    // The lag grows at 1 m/s from 3 s; with allowance 0.2 the CUSUM gains
    // 0.08 m per step from 3.1 s and reaches 1 m at step 13: 4.3 s.
    assert!(near(at("cusum-lag", &[0.2, 1.0]), 4.3), "{:?}", at("cusum-lag", &[0.2, 1.0]));
    // The distance to the preset is t - 3: reaches 1 m (factor 1) at 4.0 s.
    assert!(near(at("hddm", &[1.0]), 4.0), "{:?}", at("hddm", &[1.0]));
    assert!(near(at("hddm-lag", &[2.0]), 5.0), "{:?}", at("hddm-lag", &[2.0]));
    // A robot on schedule raises nothing at the paper's settings.
    let (t, p, v) = track(100.0);
    let calm = counterfactual(&t, &p, &v).first_alarms();
    assert_eq!(calm[family("hddm")][grid_index("hddm", &[1.0])], None);
    assert_eq!(calm[family("speed-diff")][grid_index("speed-diff", &[0.05, 0.5])], None);
    assert_eq!(calm[family("cusum-lag")][grid_index("cusum-lag", &[0.2, 1.0])], None);
}

#[test]
fn no_rule_alarms_after_the_goal() {
    let (t, p, v) = track(3.0);
    let mut cf = counterfactual(&t, &p, &v);
    cf.goal_reached_at = Some(3.2);
    let alarms = cf.first_alarms();
    // The quickest rules alarm within the 0.2 s before the goal; none later.
    assert!(alarms.iter().flatten().flatten().all(|&t| t < 3.2));
    assert!(alarms.iter().flatten().any(Option::is_some));
    assert_eq!(alarms[family("hddm")][grid_index("hddm", &[1.0])], None);
}

#[test]
fn position_noise_is_drawn_from_the_trial_seed() {
    let (t, p, v) = track(100.0);
    let mut cf = counterfactual(&t, &p, &v);
    cf.position_noise = 0.05;
    let (a, b) = (cf.seen(), cf.seen());
    assert_eq!(a, b);
    let spread = a.iter().zip(&p).map(|(s, q)| (s - Vector2::from(*q)).norm()).fold(0.0, f64::max);
    assert!(spread > 0.01 && spread < 0.5, "{spread}");
    cf.seed = 8;
    assert_ne!(cf.seen(), a);
}

fn rates_of(fa: f64, det: f64, delay: f64) -> EventRates {
    EventRates {
        detection_rate: Some(det),
        false_alarm_rate: Some(fa),
        early_rate: None,
        delay_p10: None,
        delay_p50: Some(delay),
        delay_p90: None,
    }
}

#[test]
fn a_point_is_dominated_only_when_beaten_everywhere_and_strictly_somewhere() {
    let a = rates_of(0.05, 0.9, 1.0);
    assert!(dominates(&a, &rates_of(0.1, 0.9, 1.0)));
    assert!(dominates(&a, &rates_of(0.05, 0.8, 1.0)));
    assert!(!dominates(&a, &a));
    assert!(!dominates(&a, &rates_of(0.1, 0.95, 1.0)));
}

#[test]
fn the_operating_point_is_chosen_on_the_design_trials() {
    let point = |design, report| RulePoint { parameters: vec![0.0], design, report, pareto: false };
    let points = [
        point(rates_of(0.02, 0.7, 2.0), rates_of(0.0, 0.0, 9.0)),
        point(rates_of(0.04, 0.9, 3.0), rates_of(0.5, 0.5, 9.0)),
        point(rates_of(0.04, 0.9, 1.0), rates_of(0.5, 0.5, 9.0)),
        point(rates_of(0.2, 1.0, 0.5), rates_of(0.0, 1.0, 0.1)),
    ];
    // Best detection within 5 %, ties to the shorter delay; the report
    // trials' rates play no part.
    assert_eq!(choose(&points, 0.05), Some(2));
    assert_eq!(choose(&points, 0.02), Some(0));
    assert_eq!(choose(&points, 0.01), None);
}

/// A trial of trap onset `onset` (none: no trap) with the rules' first
/// alarms `alarms`, for the tests of the crate.
pub(crate) fn trial(index: u32, onset: Option<f64>, alarms: Vec<Vec<Option<f64>>>) -> TrialResult {
    let verdict = Verdict { outcome: Outcome::TrueNegative, delay: None, nuisance: 0 };
    TrialResult {
        index,
        kind: VariantKind::Pair,
        params: VariantParams::default(),
        seed: u64::from(index),
        threshold: 1.0,
        reaction_delay: 0.0,
        horizon: 30.0,
        truth: GroundTruth {
            goal_reached_at: None,
            reference_goal_at: None,
            rest: [0.0; 2],
            radius: ONSET_RADIUS,
            onset,
            behind: None,
        },
        second_truth: None,
        triggers: vec![TriggerTrial {
            episodes: vec![],
            verdict,
            needs_help: vec![],
            second_trap: None,
            goal_reached_at: None,
        }],
        sweep: vec![],
        operating: vec![],
        forecast: Default::default(),
        rules: alarms,
    }
}

/// Every rule of every family alarms at `at(family)` on traps with onset 5 s,
/// never on the controls; the HDDM family is 1 s faster than the speed rules.
#[test]
fn the_hypothesis_compares_the_hddm_with_the_best_speed_rule() {
    let alarms = |trap: bool| {
        RULE_FAMILIES
            .iter()
            .map(|f| {
                let at = if f.name == "hddm" { 5.5 } else { 6.5 };
                f.grid().iter().map(|_| trap.then_some(at)).collect()
            })
            .collect()
    };
    let trials: Vec<TrialResult> = (0..8)
        .map(|i| {
            if i % 4 < 2 {
                trial(i, Some(5.0), alarms(true))
            } else {
                trial(i, None, alarms(false))
            }
        })
        .collect();
    let report = summarize_rules(&trials, 0);
    assert_eq!((report.design_trials, report.report_trials), (4, 4));
    let h = report.hypothesis;
    assert_eq!(h.hddm_delay_p50, Some(0.5));
    assert_eq!(h.best_speed_rule_delay_p50, Some(1.5));
    assert!(h.best_speed_rule.is_some_and(|n| n.starts_with("speed")));
    assert_eq!(h.holds, Some(true));
    let hddm = &report.families[0];
    assert_eq!(hddm.operating[1].report.unwrap().detection_rate, Some(1.0));
    // Identical points: none dominates another, all on the front.
    assert!(hddm.points.iter().all(|p| p.pareto));
}

/// The best speed rule is the one fastest on the design trials among those
/// detecting as much as the HDDM there, and only its report-trial delay is
/// compared: a rule fast on the report trials alone, or fast because it
/// misses traps, is not picked.
#[test]
fn the_best_speed_rule_is_chosen_on_the_design_trials() {
    let alarms = |index: u32, trap: bool| -> Vec<Vec<Option<f64>>> {
        let design = index.is_multiple_of(2);
        RULE_FAMILIES
            .iter()
            .map(|f| {
                let at = match (f.name, design) {
                    ("speed-true", true) => Some(5.2),
                    ("speed-true", false) => Some(8.0),
                    ("speed-diff", true) => Some(6.0),
                    ("speed-diff", false) => Some(5.1),
                    // Fastest on the design trials, but misses trial 4's trap.
                    ("speed-window-0.5", true) => (index != 4).then_some(5.05),
                    ("hddm", _) => Some(6.5),
                    _ => Some(7.0),
                };
                f.grid().iter().map(|_| if trap { at } else { None }).collect()
            })
            .collect()
    };
    let trials: Vec<TrialResult> = (0..8)
        .map(|i| {
            let trap = i % 4 < 2;
            trial(i, trap.then_some(5.0), alarms(i, trap))
        })
        .collect();
    let h = summarize_rules(&trials, 0).hypothesis;
    assert_eq!(h.best_speed_rule, Some("speed-true"));
    assert!((h.best_speed_rule_delay_p50.unwrap() - 3.0).abs() < 1e-9, "{h:?}");
    assert!((h.hddm_delay_p50.unwrap() - 1.5).abs() < 1e-9, "{h:?}");
    assert_eq!(h.holds, Some(true));
}

/// `n` trials, traps and controls alternating in pairs (so design and report
/// trials hold the same mix): a trap (onset 5 s) is missed once in five, else
/// detected after 0 to 1.8 s; one control in 13 raises a false alarm. Every
/// rule alarms alike.
fn mixed(n: u32) -> Vec<TrialResult> {
    (0..n)
        .map(|i| {
            let k = i / 2;
            let trap = k.is_multiple_of(2);
            let at = if trap {
                (k % 5 != 0).then(|| 5.0 + f64::from(k % 7) * 0.3)
            } else {
                (k % 13 == 1).then_some(3.0)
            };
            let alarms =
                RULE_FAMILIES.iter().map(|f| f.grid().iter().map(|_| at).collect()).collect();
            trial(i, trap.then_some(5.0), alarms)
        })
        .collect()
}

/// The operating points' intervals hold their report-trial rates, narrow
/// with ten times the trials, and depend on the seed alone.
#[test]
fn operating_points_carry_bootstrap_intervals_of_their_report_rates() {
    let at_10 = |r: &RuleReport| r.families[0].operating[2].clone();
    let (few, many) = (summarize_rules(&mixed(80), 4), summarize_rules(&mixed(800), 4));
    let width = |c: Option<[f64; 2]>| c.map_or(f64::NAN, |[lo, hi]| hi - lo);
    for report in [&few, &many] {
        let o = at_10(report);
        let (r, c) = (o.report.unwrap(), o.report_ci95.unwrap());
        for (x, ci) in [
            (r.detection_rate, c.detection_rate_ci95),
            (r.false_alarm_rate, c.false_alarm_rate_ci95),
            (r.delay_p50, c.delay_p50_ci95),
        ] {
            let ([lo, hi], x) = (ci.unwrap(), x.unwrap());
            assert!(lo <= x && x <= hi && lo < hi, "{x} not in [{lo}, {hi}]: {o:?}");
        }
    }
    let (a, b) = (at_10(&few).report_ci95.unwrap(), at_10(&many).report_ci95.unwrap());
    assert!(width(b.detection_rate_ci95) < 0.6 * width(a.detection_rate_ci95), "{a:?} {b:?}");
    assert!(width(b.delay_p50_ci95) < 0.6 * width(a.delay_p50_ci95), "{a:?} {b:?}");
    assert_eq!(summarize_rules(&mixed(80), 4), few, "seeded");
    assert_ne!(at_10(&summarize_rules(&mixed(80), 5)).report_ci95, at_10(&few).report_ci95);
    // No point chosen, no interval.
    let none = &few.families[0].operating[0];
    assert_eq!((none.report, none.report_ci95), (None, None), "{none:?}");
}
