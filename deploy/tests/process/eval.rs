//! `swarm eval`, the Monte-Carlo study of the triggers: timing equal to `swarm sim`'s on the paper
//! scenario, no HDDM episode on never-stuck controls, results that depend on
//! the seed but not on `--jobs`, `eval.json` at schema version 5 (first-alarm
//! scoring, needs-help beside the trap), `rules.json` (the offline rule grid
//! on design and report trials), the output folder, exit code 2 for bad
//! input, and `scripts/eval-conditions.py` across the gust conditions. Studies here are small (20 trials, about a second in debug
//! builds).

use std::path::Path;

use swarm_eval::{self as eval, Family, Outcome, variant};

use crate::common::{python_script, swarm, swarm_bin};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .expect("valid JSON")
}

fn study(dir: &Path, seed: &str, jobs: &str) -> (serde_json::Value, String) {
    let o = swarm(&[
        "eval",
        "--family",
        "local-minima",
        "--trials",
        "20",
        "--seed",
        seed,
        "--jobs",
        jobs,
        "--out",
        dir.to_str().unwrap(),
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (json(&dir.join("eval.json")), String::from_utf8(o.stdout).unwrap())
}

/// Without decision noise, eval's trial of the paper's robot 2 has the
/// episode and goal times `swarm sim` writes for robot 2.
#[test]
fn paper_timing_equals_swarm_sim() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper.toml");
    let o =
        swarm(&["sim", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&out.join("summary.json"));
    let r2 = summary["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == 2)
        .expect("robot 2 in summary.json");
    let sim_on: Vec<f64> =
        r2["episodes"].as_array().unwrap().iter().map(|e| e["on"].as_f64().unwrap()).collect();

    let paper = variant::paper();
    let trial = eval::run_trial(&variant::paper_subject(&paper), 0).unwrap();
    let hddm = &trial.triggers[0];
    assert_eq!(eval::TRIGGERS[0].name, "hddm");
    assert_eq!(eval::TRIGGERS[0].sigma_noise, 0.0);
    assert_eq!(hddm.episodes.len(), sim_on.len());
    for (a, b) in hddm.episodes.iter().zip(&sim_on) {
        assert!((a - b).abs() < 1e-9, "eval {a} vs sim {b}");
    }
    let goal = r2["goal_reached_at"].as_f64().expect("robot 2 reaches its goal");
    assert!((hddm.goal_reached_at.unwrap() - goal).abs() < 1e-9);
    assert!((sim_on[0] - 6.23).abs() < 1e-9, "the README's 6.23 s");
    // Ground truth: a trap without intervention, the HDDM's first alarm after the capture.
    assert!(trial.truth.stuck() && trial.truth.goal_reached_at.is_none());
    assert_eq!(hddm.verdict.outcome, Outcome::TruePositive);
    assert!(hddm.verdict.delay.is_some_and(|d| d > 0.0));
}

/// Controls (one obstacle passed with clearance, or none) are never stuck,
/// and the noiseless HDDM raises nothing on them.
#[test]
fn controls_are_never_stuck_and_never_flagged_by_the_noiseless_hddm() {
    let paper = variant::paper();
    let mut controls = 0;
    for i in 0..120 {
        let v = variant::variant(&paper, Family::LocalMinima, 11, i);
        if !v.kind.is_control() {
            continue;
        }
        controls += 1;
        let t = eval::run_trial(&v, i).unwrap();
        assert!(!t.truth.stuck(), "control trial {i} is stuck: {:?}", t.truth);
        let hddm = &t.triggers[0];
        assert!(hddm.episodes.is_empty(), "hddm fired on control trial {i}: {:?}", hddm.episodes);
        assert_eq!(hddm.verdict.outcome, Outcome::TrueNegative);
        assert_eq!(t.truth.needs_help(5.0), None, "control trial {i} is 5 s late");
        assert!(hddm.needs_help.iter().all(|v| v.outcome == Outcome::TrueNegative));
    }
    assert!(controls >= 15, "only {controls} controls drawn");
}

#[test]
fn results_depend_on_the_seed_and_not_on_jobs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, table_a) = study(&tmp.path().join("a"), "1", "1");
    let (b, table_b) = study(&tmp.path().join("b"), "1", "2");
    let (c, _) = study(&tmp.path().join("c"), "2", "2");
    assert_eq!(a, b, "--jobs changed the results");
    assert_eq!(table_a, table_b);
    assert_ne!(a["triggers"], c["triggers"], "a different seed gave the same results");

    // The schema of eval.json and the table on stdout.
    assert_eq!(a["schema_version"], 6);
    assert_eq!(a["family"], "local-minima");
    assert_eq!(a["trials"], 20);
    assert_eq!(a["seed"], 1);
    let names: Vec<&str> =
        a["triggers"].as_array().unwrap().iter().map(|t| t["trigger"].as_str().unwrap()).collect();
    assert_eq!(names, ["hddm", "hddm-lag", "hddm-0.1", "hddm-0.5", "baseline"]);
    let lateness = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array().unwrap().iter().map(|l| l["lateness_s"].as_f64().unwrap()).collect()
    };
    assert_eq!(lateness(&a["needs_help_trials"]), [2.0, 5.0, 10.0]);
    let stuck = a["stuck_trials"].as_u64().unwrap();
    for c in a["needs_help_trials"].as_array().unwrap() {
        assert!(c["trials"].as_u64().unwrap() >= stuck, "every trap needs help: {c}");
    }
    const RATES: [&str; 6] =
        ["detection_rate", "false_alarm_rate", "early_rate", "delay_p10", "delay_p50", "delay_p90"];
    for t in a["triggers"].as_array().unwrap() {
        for key in RATES.iter().chain(&[
            "nuisance_alarms_per_trial",
            "completion_rate",
            "completion_time_p50",
            "robot_time_lost_s",
            "detection_rate_ci95",
            "false_alarm_rate_ci95",
            "delay_p50_ci95",
            "ppv",
            "alarms_per_robot_hour",
        ]) {
            assert!(t.get(key).is_some(), "{key} missing in {t}");
        }
        assert_eq!(lateness(&t["needs_help"]), [2.0, 5.0, 10.0]);
        for l in t["needs_help"].as_array().unwrap() {
            assert!(RATES.iter().all(|k| l.get(k).is_some()), "{l}");
        }
        let fa = t["false_alarm_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&fa));
        assert!(t["nuisance_alarms_per_trial"].as_f64().unwrap() >= 0.0);
        assert!(table_a.contains(&format!("| {} |", t["trigger"].as_str().unwrap())), "{table_a}");
    }
    paired_tests_and_forecast_are_reported(&a, &table_a);
    let dir = tmp.path().join("a");
    assert_eq!(json(&dir.join("summary.json")), a);
    assert!(dir.join("sweep.json").exists() && dir.join("trials.csv").exists());
    assert!(!tmp.path().join("a.partial").exists());
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 21);
}

/// `eval.json`'s McNemar tests and forecast calibration, and their tables.
fn paired_tests_and_forecast_are_reported(a: &serde_json::Value, table_a: &str) {
    // Every pair of triggers tested on the same trials.
    let paired = a["paired"].as_array().unwrap();
    assert_eq!(paired.len(), 10, "{paired:?}");
    assert!(paired.iter().all(|p| (0.0..=1.0).contains(&p["p_value"].as_f64().unwrap())));
    assert!(table_a.contains("| hddm vs baseline |"), "{table_a}");
    // The forecast's calibration per condition, on the table too.
    let conditions: Vec<&str> = a["forecast"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["condition"].as_str().unwrap())
        .collect();
    assert_eq!(
        conditions,
        [
            "decision noise 0, calm",
            "decision noise 0, windy",
            "decision noise 0.5, calm",
            "decision noise 0.5, windy"
        ]
    );
    for c in a["forecast"].as_array().unwrap() {
        assert!(c["forecasts"].as_u64().unwrap() > 0, "{c}");
        assert_eq!(c["coverage_by_lead"].as_array().unwrap().len(), 4, "{c}");
        let judged = c["coverage"]["judged"].as_u64().unwrap();
        let by_lead: u64 = c["coverage_by_lead"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["judged"].as_u64().unwrap())
            .sum();
        assert_eq!(judged, by_lead, "{c}");
        // The trial bootstrap's interval holds the coverage it is of.
        if let Some(share) = c["coverage"]["share"].as_f64() {
            let ci = &c["coverage"]["ci95"];
            assert!(ci[0].as_f64().unwrap() <= share && share <= ci[1].as_f64().unwrap(), "{c}");
        }
        assert_eq!(c["brier"].as_array().unwrap().len(), 2, "{c}");
        let pit: u64 = c["pit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["share"].as_f64().unwrap_or(0.0))
            .sum::<f64>()
            .round() as u64;
        assert!(judged == 0 || pit == 1, "the PIT bins do not partition the judged passages: {c}");
        // The reliability diagram bins every forecast the Brier score judged.
        for (brier, rel) in
            c["brier"].as_array().unwrap().iter().zip(c["reliability"].as_array().unwrap())
        {
            assert_eq!(brier["lead_s"], rel["lead_s"], "{c}");
            let bins = rel["bins"].as_array().unwrap();
            assert_eq!(bins.len(), 10, "{c}");
            let binned: u64 = bins.iter().map(|b| b["judged"].as_u64().unwrap()).sum();
            assert_eq!(binned, brier["judged"].as_u64().unwrap(), "{c}");
        }
    }
    assert!(table_a.contains("| decision noise 0.5, calm |"), "{table_a}");
}

#[test]
fn quick_is_a_bounded_study_of_every_trigger_traps_and_controls() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("q");
    let o = swarm(
        &["eval", "--family", "local-minima", "--quick", "--no-plots", "--out"]
            .into_iter()
            .chain([dir.to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let q = json(&dir.join("eval.json"));
    assert_eq!(q["trials"], 40);
    let names: Vec<&str> =
        q["triggers"].as_array().unwrap().iter().map(|t| t["trigger"].as_str().unwrap()).collect();
    assert_eq!(names, ["hddm", "hddm-lag", "hddm-0.1", "hddm-0.5", "baseline"]);
    assert!(q["stuck_trials"].as_u64().unwrap() > 0, "no trap among the quick trials: {q}");
    assert!(q["control_trials"].as_u64().unwrap() > 0, "no control among the quick trials: {q}");
    assert!(
        q["forecast"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["coverage"]["judged"].as_u64() > Some(0))
    );
    rule_grid_is_reported(&json(&dir.join("rules.json")), &String::from_utf8_lossy(&o.stdout));
    // The other families run the same bounded study.
    for family in ["narrow-gaps", "u-shaped", "two-traps", "head-on"] {
        let dir = tmp.path().join(family);
        let o = swarm(&[
            "eval",
            "--family",
            family,
            "--quick",
            "--no-plots",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{family}: {}", String::from_utf8_lossy(&o.stderr));
        let q = json(&dir.join("eval.json"));
        assert_eq!((q["family"].as_str(), q["trials"].as_u64()), (Some(family), Some(40)));
        assert_eq!(q["triggers"].as_array().unwrap().len(), names.len(), "{family}");
        assert!(q["control_trials"].as_u64().unwrap() > 0, "{family}: {q}");
        assert_eq!(json(&dir.join("rules.json"))["families"].as_array().unwrap().len(), 8);
        // Only the two-traps family judges a second trap, each trigger on
        // the trials whose first rescue completed, with the table to say so.
        let judged: Vec<u64> = q["second_trap"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["judged"].as_u64().unwrap())
            .collect();
        assert_eq!(judged.len(), names.len(), "{family}");
        let table = String::from_utf8_lossy(&o.stdout);
        if family == "two-traps" {
            assert!(judged.iter().all(|&n| n > 0), "{judged:?}");
            for t in q["second_trap"].as_array().unwrap() {
                let traps = t["traps"].as_u64().unwrap();
                assert!(traps <= t["judged"].as_u64().unwrap(), "{t}");
                // An interval wherever its rate is defined.
                for key in ["detection_rate", "false_alarm_rate", "delay_p50"] {
                    let ci = &t[format!("{key}_ci95")];
                    assert_eq!(t[key].is_null(), ci.is_null(), "{key}: {t}");
                }
            }
            assert!(table.contains("Two traps (the preset re-timed"), "{table}");
        } else {
            assert!(judged.iter().all(|&n| n == 0), "{family}: {judged:?}");
            assert!(!table.contains("Two traps"), "{family}");
        }
        // Only in family head-on is the trap needing help at 5 s, and the
        // table says so.
        let help_at_5 = q["needs_help_trials"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["lateness_s"] == 5.0)
            .map(|c| c["trials"].clone());
        let paced = table.contains("in this family the trap is needing help at 5 s");
        assert_eq!(paced, family == "head-on", "{family}: {table}");
        if paced {
            assert!(q["stuck_trials"].as_u64() > Some(0), "{q}");
            assert_eq!(Some(q["stuck_trials"].clone()), help_at_5, "{q}");
        }
    }
}

/// `rules.json`: every family's grid scored on design and report trials,
/// operating points at 1 / 5 / 10 %, and the hypothesis; its table.
fn rule_grid_is_reported(r: &serde_json::Value, table: &str) {
    assert_eq!(r["schema_version"], 4);
    assert_eq!((r["design_trials"].as_u64(), r["report_trials"].as_u64()), (Some(20), Some(20)));
    let families: Vec<&str> =
        r["families"].as_array().unwrap().iter().map(|f| f["family"].as_str().unwrap()).collect();
    assert_eq!(
        families,
        [
            "hddm",
            "hddm-lag",
            "speed-true",
            "speed-diff",
            "speed-window-0.5",
            "speed-window-1",
            "speed-window-2",
            "cusum-lag"
        ]
    );
    for f in r["families"].as_array().unwrap() {
        let points = f["points"].as_array().unwrap();
        let names = f["parameter_names"].as_array().unwrap().len();
        assert!(points.iter().all(|p| p["parameters"].as_array().unwrap().len() == names), "{f}");
        // The front, recomputed here: a point is on it exactly when no
        // other beats it on the report trials in false alarms, detection and
        // delay (no worse in all, better in one; a missing rate is the worst).
        let key = |p: &serde_json::Value| {
            let r = &p["report"];
            [
                r["false_alarm_rate"].as_f64().unwrap_or(1.0),
                -r["detection_rate"].as_f64().unwrap_or(0.0),
                r["delay_p50"].as_f64().unwrap_or(f64::INFINITY),
            ]
        };
        for p in points {
            let beaten = points.iter().any(|q| {
                let (a, b) = (key(q), key(p));
                a.iter().zip(&b).all(|(x, y)| x <= y) && a.iter().zip(&b).any(|(x, y)| x < y)
            });
            assert_eq!(p["pareto"], !beaten, "{p}");
        }
        let rates: Vec<f64> = f["operating"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["false_alarm_rate"].as_f64().unwrap())
            .collect();
        assert_eq!(rates, [0.01, 0.05, 0.1]);
        // A chosen point stays within its rate on the design trials.
        for o in f["operating"].as_array().unwrap() {
            let Some(chosen) = o["parameters"].as_array() else { continue };
            let p = points.iter().find(|p| p["parameters"].as_array() == Some(chosen)).unwrap();
            assert_eq!(o["design"], p["design"], "{o}");
            let fa = p["design"]["false_alarm_rate"].as_f64().unwrap_or(0.0);
            assert!(fa <= o["false_alarm_rate"].as_f64().unwrap() + 1e-12, "{o} vs {p}");
            assert_eq!(o["report"], p["report"]);
            // The 5 % point ran closed loop on the report trials: its first
            // alarms are the grid's, so the trap's rates are the report's.
            let closed = &o["closed_loop"];
            assert_eq!(closed.is_null(), o["false_alarm_rate"] != 0.05, "{o}");
            if !closed.is_null() {
                for key in ["detection_rate", "false_alarm_rate", "early_rate", "delay_p50"] {
                    assert_eq!(closed[key], p["report"][key], "{key}: {o}");
                }
                let completion = closed["completion_rate"].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&completion), "{o}");
                assert!(closed["nuisance_alarms_per_trial"].as_f64().unwrap() >= 0.0, "{o}");
                assert!(closed.get("robot_time_lost_s").is_some(), "{o}");
            }
            // Its report rates inside their bootstrap intervals.
            for key in ["detection_rate", "false_alarm_rate", "delay_p50"] {
                let Some(x) = p["report"][key].as_f64() else { continue };
                let ci = &o["report_ci95"][format!("{key}_ci95")];
                let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
                assert!(lo <= x && x <= hi, "{key} {x} outside {ci}: {o}");
            }
        }
        assert!(table.contains(&format!("| {} |", f["family"].as_str().unwrap())), "{table}");
    }
    assert!(table.contains("Each rule closed loop at its 5 % point"), "{table}");
    let h = &r["hypothesis"];
    assert!(h.get("holds").is_some() && h.get("best_speed_rule").is_some(), "{h}");
    assert!(table.contains("Hypothesis (report trials, 5 % false alarms)"), "{table}");
}

#[test]
fn a_condition_applies_to_every_trial_and_is_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let dir = tmp.path().join(name);
        let mut args = vec!["eval", "--family", "local-minima", "--trials", "12", "--no-plots"];
        args.extend(extra);
        args.extend(["--out", dir.to_str().unwrap()]);
        let o = swarm(&args);
        assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        (json(&dir.join("eval.json")), std::fs::read_to_string(dir.join("trials.csv")).unwrap())
    };
    let (plain, plain_csv) = run("plain", &[]);
    assert_eq!(plain["condition"]["gust_sigma"], serde_json::Value::Null);
    assert_eq!(plain["condition"]["reaction"]["kind"], "instant");
    assert_eq!(plain["condition"]["position_noise"], 0.0);
    let (noisy, _) =
        run("noisy", &["--gust-sigma", "0.2", "--gust-tau", "3", "--position-noise", "0.05"]);
    assert_eq!(noisy["condition"]["gust_sigma"], 0.2);
    assert_eq!(noisy["condition"]["gust_tau"], 3.0);
    assert_eq!(noisy["condition"]["position_noise"], 0.05);
    // The same variants, seen through noise in stronger gusts: the HDDM's
    // delays move.
    let delays = |r: &serde_json::Value| r["triggers"][0]["delay_p50"].clone();
    assert_ne!(delays(&plain), delays(&noisy), "the condition changed nothing");

    // Obstacle rows with hysteresis change how a held robot moves, so the
    // speed rule's first alarms move; the condition is recorded.
    let (banded, _) = run("banded", &["--avoidance-hysteresis", "0.1"]);
    assert_eq!(banded["condition"]["avoidance_hysteresis"], 0.1);
    assert_eq!(plain["condition"]["avoidance_hysteresis"], 0.0);
    let baseline = |r: &serde_json::Value| r["triggers"][4].clone();
    assert_eq!(baseline(&plain)["trigger"], "baseline");
    assert_ne!(baseline(&plain), baseline(&banded), "the hysteresis changed nothing");
    // A slower operator: the first alarms come before any answer, so they
    // are the same; each trial's own reaction delay is recorded, and the
    // later rescues change when robots arrive.
    let (slow, slow_csv) = run("slow", &["--reaction-median", "2", "--reaction-sigma", "0.5"]);
    let reaction = &slow["condition"]["reaction"];
    assert_eq!((&reaction["kind"], &reaction["median_s"]), (&"log-normal".into(), &2.0.into()));
    assert_eq!(delays(&plain), delays(&slow));
    let column = |csv: &str, name: &str| -> Vec<String> {
        let mut lines = csv.lines();
        let at = lines.next().unwrap().split(',').position(|c| c == name).unwrap();
        lines.map(|l| l.split(',').nth(at).unwrap().to_string()).collect()
    };
    assert!(column(&plain_csv, "reaction_delay").iter().all(|d| d == "0"), "{plain_csv}");
    let drawn: Vec<f64> =
        column(&slow_csv, "reaction_delay").iter().map(|d| d.parse().unwrap()).collect();
    assert!(drawn.iter().all(|&d| d > 0.2 && d < 20.0), "{drawn:?}");
    assert_ne!(column(&plain_csv, "hddm_goal"), column(&slow_csv, "hddm_goal"));
}

#[test]
fn plots_are_written() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("p");
    let o = swarm(&[
        "eval",
        "--family",
        "local-minima",
        "--trials",
        "8",
        "--seed",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["delay_histograms.png", "tradeoff.png", "rules.png", "forecast_reliability.png"] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{f}");
    }
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let out = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--family", "local-minima", "--trials", "0"], "--trials"),
        (vec!["--family", "local-minima", "--jobs", "0"], "--jobs"),
        (vec!["--family", "head-to-head"], "head-on"),
        (vec!["--family", "local-minima", "--quick", "--trials", "5"], "--trials"),
        (vec!["--family", "local-minima", "--gust-sigma", "2"], "--gust-sigma"),
        (vec!["--family", "local-minima", "--gust-sigma", "0.1", "--gust-tau", "0"], "--gust-tau"),
        (vec!["--family", "local-minima", "--gust-tau", "3"], "--gust-sigma"),
        (vec!["--family", "local-minima", "--position-noise", "NaN"], "--position-noise"),
        (vec!["--family", "local-minima", "--reaction-median", "0"], "--reaction-median"),
        (
            vec!["--family", "local-minima", "--avoidance-hysteresis", "1.5"],
            "--avoidance-hysteresis",
        ),
        (vec!["--family", "local-minima", "--reaction-sigma", "0.5"], "--reaction-median"),
    ] {
        let mut all = vec!["eval"];
        all.extend(&args);
        all.extend(["--out", out]);
        let o = swarm(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!Path::new(out).exists() && !tmp.path().join("x.partial").exists());
    }
}

/// The study across gust strengths: every condition's closed-loop and
/// rule-grid delays, the hypothesis per strong-gust condition, and the plot
/// of each rule family against the gusts.
#[test]
fn eval_conditions_tabulates_the_rule_grid_and_draws_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("conditions");
    let args: Vec<std::ffi::OsString> = vec![
        "--swarm".into(),
        swarm_bin().into(),
        "--trials".into(),
        "16".into(),
        "--gusts-only".into(),
        "--out".into(),
        out.clone().into(),
    ];
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsString::as_os_str).collect();
    let o = python_script("eval-conditions.py", &refs);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("The rule grid: median delay at the 5% point"), "{stdout}");
    for gust in ["0.0", "0.05", "0.1", "0.2"] {
        assert!(stdout.contains(&format!("| gusts {gust} m/s |")), "{stdout}");
    }
    assert_eq!(stdout.matches("- gusts 0.").count(), 2, "one verdict per strong gust: {stdout}");
    let svg = std::fs::read_to_string(out.join("conditions.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{svg}");
    for family in ["hddm", "speed-true", "speed-window-2", "cusum-lag"] {
        assert!(svg.contains(&format!(">{family}</text>")), "{family} missing from the plot");
    }
}
