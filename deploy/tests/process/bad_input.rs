//! Bad scenarios and arguments: exit code 2, one line naming the file and the
//! field, no panic, and no run folder (neither DIR nor DIR.partial).

use std::fs;
use std::path::{Path, PathBuf};

use crate::common::{repo_root, scenario, swarm_bin, swarm_on};

/// Applies `edit` to the paper scenario, runs `swarm sim` on it, and checks
/// the failure names `field`.
fn rejects(name: &str, edit: impl Fn(String) -> String, field: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(scenario("paper")).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "{name}: the edit changed nothing");
    let path = tmp.path().join(format!("{name}.toml"));
    fs::write(&path, edited).unwrap();
    let out = tmp.path().join("run");
    let o = swarm_on("sim", &path, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: exit {:?}, stderr: {stderr}", o.status);
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{name}: one line expected, got {lines:?}");
    assert!(lines[0].contains(&format!("{name}.toml")), "{name}: file not named: {}", lines[0]);
    assert!(lines[0].contains(field), "{name}: field `{field}` not named: {}", lines[0]);
    assert!(
        !out.exists() && !tmp.path().join("run.partial").exists(),
        "{name}: a run folder was left"
    );
}

#[test]
fn unknown_field() {
    rejects("unknown", |t| t.replace("kappa = 2.0", "kappa = 2.0\nkapa = 1.0"), "kapa");
}

#[test]
fn missing_field() {
    rejects(
        "missing",
        |t| t.replace("v_max = 1.0             # m/s, move-to-target saturation\n", ""),
        "v_max",
    );
}

#[test]
fn negative_distance() {
    rejects(
        "negdist",
        |t| t.replace("safety_distance = 1.5", "safety_distance = -1.5"),
        "control.safety_distance",
    );
}

#[test]
fn negative_gain() {
    rejects(
        "neggain",
        |t| t.replace("lambda_avoid = 2.0", "lambda_avoid = -2.0"),
        "control.lambda_avoid",
    );
}

#[test]
fn nan_coordinate() {
    rejects(
        "nan",
        |t| t.replace("start = [8.78, 10.24]", "start = [nan, 10.24]"),
        "robots[1].start",
    );
}

#[test]
fn infinite_coordinate() {
    rejects(
        "inf",
        |t| t.replace("position = [13.0, 8.0]", "position = [13.0, inf]"),
        "obstacles[1].position",
    );
}

#[test]
fn robot_starting_inside_an_obstacle() {
    rejects(
        "inside",
        |t| t.replace("start = [8.78, 4.0]", "start = [19.1, 3.2]"),
        "robots[2].start",
    );
}

#[test]
fn human_task_for_a_robot_that_does_not_exist() {
    rejects(
        "norobot",
        |t| t.replace("robot = 2\nwaypoint", "robot = 9\nwaypoint"),
        "operator.tasks[0].robot",
    );
}

#[test]
fn wrong_type() {
    rejects("wrongtype", |t| t.replace("dt = 0.01", "dt = \"fast\""), "dt");
}

#[test]
fn not_toml_at_all() {
    rejects("garbage", |t| format!("{t}\n[[[ not toml"), "line");
}

#[test]
fn missing_scenario_file_and_bad_arguments() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = swarm_on("sim", Path::new("/nonexistent/paper.toml"), &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/paper.toml"));
    let paper = scenario("paper");
    let o = swarm_on("sim", &paper, &out, &["--trigger", "rule"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("hddm, baseline, cusum-lag or none"));
    assert!(!out.exists());
}

#[test]
fn merge_misuse_exits_2_naming_what_is_wrong_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("merged");
    let manifest = repo_root().join("deploy/hosts/demo-shards.toml");
    let missing = tmp.path().join("hostC");
    let west = format!("west={}", tmp.path().join("hostA").display());
    let east = format!("east={}", missing.display());
    let cases: [(&[&str], &str); 4] = [
        (&[], "<SHARD=DIR>"),
        (&["west"], "SHARD=DIR"),
        (&[&west], "no run folder given for shard `east`"),
        (&[&west, &east], "no run folder of shard"),
    ];
    for (shards, why) in cases {
        let o = std::process::Command::new(swarm_bin())
            .args(["merge", "--deployment"])
            .arg(&manifest)
            .arg("--out")
            .arg(&out)
            .args(shards)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{shards:?}: {stderr}");
        assert!(stderr.contains(why) && !stderr.contains("panicked"), "{shards:?}: {stderr}");
    }
    assert!(!out.exists() && !tmp.path().join("merged.partial").exists());
}

#[test]
fn existing_output_is_kept_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    fs::create_dir(&out).unwrap();
    fs::write(out.join("keep.txt"), "earlier result").unwrap();
    let paper = scenario("paper");
    let o = swarm_on("sim", &paper, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    assert_eq!(fs::read_to_string(out.join("keep.txt")).unwrap(), "earlier result");
    let o = swarm_on("sim", &paper, &out, &["--no-plots", "--force"]);
    assert!(o.status.success());
    assert!(out.join("summary.json").exists() && !out.join("keep.txt").exists());
}

#[test]
fn an_hddm_design_without_an_optimum_is_refused_before_the_run() {
    rejects("noopt", |t| t.replace("c2 = 60.0", "c2 = 0.001"), "hddm");
}

#[test]
fn a_name_longer_than_a_topic_allows() {
    rejects(
        "longname",
        |t| t.replace("name = \"paper\"", &format!("name = \"{}\"", "a".repeat(300))),
        "name",
    );
}

#[test]
fn a_gain_of_1e308() {
    rejects(
        "hugegain",
        |t| t.replace("lambda_move = 1.0", "lambda_move = 1e308"),
        "control.lambda_move",
    );
    rejects(
        "hugewind",
        |t| format!("{t}\n[wind]\nmean = [1e308, 0.0]\ngust_sigma = 0.1\ngust_tau = 1.0\n"),
        "wind",
    );
}

#[test]
fn a_point_with_three_values() {
    rejects(
        "threevalues",
        |t| t.replace("start = [8.78, 13.5]", "start = [8.78, 13.5, 3.0]"),
        "robots[0].start",
    );
}

#[test]
fn a_goal_inside_an_obstacles_safety_distance() {
    rejects(
        "goalinside",
        |t| t.replace("goal = [24.0, 4.0]", "goal = [19.5, 3.2]"),
        "robots[2].goal",
    );
}

#[test]
fn a_horizon_beyond_an_hour_at_100_hz() {
    rejects("longhorizon", |t| t.replace("horizon = 30.0", "horizon = 1e6"), "horizon");
}

/// The number of elements of the "huge array" value class.
const HUGE: usize = 100_000;

/// Every numeric field of the paper scenario (with its optional sections
/// filled in) gets every value class, and every array a huge one: `swarm
/// sim` either refuses the file (exit 2, one line naming it) or finishes
/// the run; it never panics or fails another way.
#[test]
fn every_value_class_in_every_numeric_field_is_refused_or_runs() {
    let text =
        fs::read_to_string(scenario("paper")).unwrap().replace("horizon = 30.0", "horizon = 3.0")
            + "\n[inter_robot]\nsafety_distance = 0.5\ngain = 2.0\n\
           [wind]\nmean = [0.05, -0.03]\ngust_sigma = 0.08\ngust_tau = 1.5\n";
    let text = text
        .replace("sigma_noise = 0.0 #", "sigma_noise = 0.1\nnoise_time_constant = 2.0 #")
        .replace("position = [13.0, 10.5]", "position = [13.0, 10.5]\nradius = 0.3")
        .replace("eps = 0.075", "eps = 0.075\ngain = 1.0\ntimeout = 2.5");
    let base: toml::Table = text.parse().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    assert!(
        !refused_or_ran(tmp.path(), 0, "the base", &toml::Value::Table(base.clone())),
        "the base runs"
    );
    let mut cases = Vec::new();
    for path in leaves(&toml::Value::Table(base.clone()), &mut Vec::new()) {
        let classes: [(&str, toml::Value); 8] = [
            ("0", toml::Value::Float(0.0)),
            ("-1", toml::Value::Float(-1.0)),
            ("NaN", toml::Value::Float(f64::NAN)),
            ("inf", toml::Value::Float(f64::INFINITY)),
            ("-inf", toml::Value::Float(f64::NEG_INFINITY)),
            ("1e308", toml::Value::Float(1e308)),
            ("subnormal", toml::Value::Float(5e-324)),
            ("integer -1", toml::Value::Integer(-1)),
        ];
        for (class, value) in classes {
            let mut t = toml::Value::Table(base.clone());
            *at(&mut t, &path) = value;
            cases.push((format!("{} = {class}", shown(&path)), t));
        }
    }
    for path in arrays(&toml::Value::Table(base.clone()), &mut Vec::new()) {
        let mut t = toml::Value::Table(base.clone());
        let slot = at(&mut t, &path);
        let first = slot.as_array().and_then(|a| a.first().cloned()).unwrap();
        *slot = toml::Value::Array(vec![first; HUGE]);
        cases.push((format!("{} = {HUGE} elements", shown(&path)), t));
    }
    assert!(cases.len() > 400, "only {} cases", cases.len());
    let (refused, ran) = std::thread::scope(|s| {
        let workers: Vec<_> = cases
            .chunks(cases.len().div_ceil(2))
            .enumerate()
            .map(|(w, chunk)| {
                let dir = tmp.path().join(format!("w{w}"));
                s.spawn(move || {
                    fs::create_dir(&dir).unwrap();
                    let (mut refused, mut ran) = (0, 0);
                    for (i, (name, value)) in chunk.iter().enumerate() {
                        if refused_or_ran(&dir, i, name, value) {
                            refused += 1;
                        } else {
                            ran += 1;
                        }
                    }
                    (refused, ran)
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    });
    eprintln!("{} cases: {refused} refused, {ran} ran to the end", cases.len());
    assert!(refused > 0 && ran > 0, "both outcomes occur: {refused} refused, {ran} ran");
}

/// Runs `swarm sim` on `value` written as TOML; true if it was refused
/// (exit 2, one line naming the file), false if the run finished. Anything
/// else fails the test, naming the case.
fn refused_or_ran(dir: &Path, i: usize, name: &str, value: &toml::Value) -> bool {
    let path = dir.join(format!("case{i}.toml"));
    fs::write(&path, to_toml(value)).unwrap();
    let out = dir.join(format!("run{i}"));
    let o = swarm_on("sim", &path, &out, &["--no-plots", "--no-record"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{name}: panicked: {stderr}");
    match o.status.code() {
        Some(2) => {
            let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
            assert_eq!(lines.len(), 1, "{name}: one error line expected: {stderr}");
            assert!(lines[0].contains(&format!("case{i}.toml")), "{name}: {}", lines[0]);
            assert!(lines[0].len() < 1000, "{name}: a {}-byte line", lines[0].len());
            assert!(!out.exists(), "{name}: a run folder was left");
            true
        }
        Some(0) => {
            assert!(out.join("summary.json").exists(), "{name}: no summary");
            fs::remove_dir_all(&out).unwrap();
            false
        }
        other => panic!("{name}: exit {other:?}: {stderr}"),
    }
}

/// A path into a TOML value: table keys and array indices.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn shown(path: &[Step]) -> String {
    path.iter()
        .map(|s| match s {
            Step::Key(k) => format!(".{k}"),
            Step::Index(i) => format!("[{i}]"),
        })
        .collect()
}

fn at<'a>(mut v: &'a mut toml::Value, path: &[Step]) -> &'a mut toml::Value {
    for s in path {
        v = match s {
            Step::Key(k) => v.get_mut(k.as_str()).unwrap(),
            Step::Index(i) => v.get_mut(*i).unwrap(),
        };
    }
    v
}

/// The paths of every number in `v`.
fn leaves(v: &toml::Value, path: &mut Vec<Step>) -> Vec<Vec<Step>> {
    walk(v, path, &|v| v.is_float() || v.is_integer())
}

/// The paths of every array in `v`.
fn arrays(v: &toml::Value, path: &mut Vec<Step>) -> Vec<Vec<Step>> {
    walk(v, path, &|v| v.is_array())
}

fn walk(
    v: &toml::Value,
    path: &mut Vec<Step>,
    hit: &dyn Fn(&toml::Value) -> bool,
) -> Vec<Vec<Step>> {
    let mut found = Vec::new();
    if hit(v) {
        found.push(path.clone());
    }
    let children: Vec<(Step, &toml::Value)> = match v {
        toml::Value::Table(t) => t.iter().map(|(k, c)| (Step::Key(k.clone()), c)).collect(),
        toml::Value::Array(a) => a.iter().enumerate().map(|(i, c)| (Step::Index(i), c)).collect(),
        _ => Vec::new(),
    };
    for (step, child) in children {
        path.push(step);
        found.extend(walk(child, path, hit));
        path.pop();
    }
    found
}

/// `v` as TOML text: top-level keys, every table and array inline.
fn to_toml(v: &toml::Value) -> String {
    let toml::Value::Table(t) = v else { unreachable!("a scenario is a table") };
    t.iter().map(|(k, v)| format!("{k} = {}\n", inline(v))).collect()
}

fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) if x.is_nan() => "nan".into(),
        toml::Value::Float(x) if x.is_infinite() => if *x > 0.0 { "inf" } else { "-inf" }.into(),
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Array(a) => {
            format!("[{}]", a.iter().map(inline).collect::<Vec<_>>().join(", "))
        }
        toml::Value::Table(t) => format!(
            "{{ {} }}",
            t.iter().map(|(k, v)| format!("{k} = {}", inline(v))).collect::<Vec<_>>().join(", ")
        ),
        toml::Value::Datetime(d) => d.to_string(),
    }
}

/// `swarm up ARGS...` on the paper scenario (or `scenario_file`) into a
/// fresh folder: exit 2 with `needle` on its error line, no run folder,
/// no lock and no file of the domain left.
fn up_refuses(tag: &str, scenario_file: Option<&Path>, extra: &[&str], needle: &str) {
    let (tmp, d) = (tempfile::tempdir().unwrap(), crate::common::domain(tag));
    let out = tmp.path().join("run");
    let paper = scenario("paper");
    let mut args = vec!["--domain", d.as_str(), "--no-plots"];
    args.extend_from_slice(extra);
    let o = swarm_on("up", scenario_file.unwrap_or(&paper), &out, &args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{tag}: {stderr}");
    let error = stderr.lines().find(|l| l.starts_with("error")).unwrap_or_default();
    assert!(error.contains(needle), "{tag}: `{needle}` not in {stderr}");
    assert!(!out.exists() && !tmp.path().join("run.partial").exists(), "{tag}: a run folder");
    let lock = std::env::temp_dir().join("swarm-hddm").join(format!("{}.lock", d.as_str()));
    assert!(!lock.exists(), "{tag}: a lock was taken");
    let files = fs::read_dir("/dev/shm").unwrap().flatten();
    let left: Vec<_> =
        files.filter(|e| e.file_name().to_string_lossy().contains(d.as_str())).collect();
    assert!(left.is_empty(), "{tag}: shared memory created: {left:?}");
}

#[test]
fn up_refuses_a_start_instant_in_the_past_or_beyond_a_day() {
    up_refuses("past", None, &["--start-at", "1"], "--start-at 1:");
    let now = swarm_runtime::clock::now_ns().to_string();
    up_refuses("now", None, &["--start-at", &now], "in the past");
    up_refuses("max", None, &["--start-at", &u64::MAX.to_string()], "more than a day");
}

#[test]
fn up_refuses_a_manifest_address_that_is_no_ip() {
    let tmp = tempfile::tempdir().unwrap();
    let local =
        fs::read_to_string(crate::common::repo_root().join("deploy/hosts/local.toml")).unwrap();
    let wildcard = std::net::Ipv4Addr::UNSPECIFIED.to_string();
    for (tag, address) in [("name", "robots.local"), ("wild", wildcard.as_str())] {
        let manifest = tmp.path().join(format!("{tag}.toml"));
        fs::write(
            &manifest,
            local.replacen("address = \"127.0.0.1\"", &format!("address = \"{address}\""), 1),
        )
        .unwrap();
        let m = manifest.to_str().unwrap();
        up_refuses(tag, None, &["--deployment", m, "--host", "robots"], "hosts[0].address");
    }
}

#[test]
fn up_refuses_more_robots_than_the_hosts_open_file_limit_allows() {
    let tmp = tempfile::tempdir().unwrap();
    let mut text = fs::read_to_string(scenario("paper")).unwrap();
    let robots = "[[robots]]\nstart = [1.0, 1.0]\ngoal = [2.0, 18.0]\n".repeat(61);
    text = text.replacen("# The threshold", &format!("{robots}\n# The threshold"), 1);
    let path = tmp.path().join("s64.toml");
    fs::write(&path, text).unwrap();
    // The limit binds through the hard open-file limit the child inherits.
    let (d, out) = (crate::common::domain("fdlimit"), tmp.path().join("run"));
    let mut cmd = assert_cmd::Command::new("bash");
    cmd.arg("-c")
        .arg("ulimit -n 1000 && exec \"$0\" up \"$1\" --out \"$2\" --domain \"$3\" --no-plots")
        .args([crate::common::swarm_bin().as_os_str(), path.as_os_str(), out.as_os_str()])
        .arg(d.as_str())
        .timeout(crate::common::TIMEOUT);
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("64 robots need about 1664 open files"), "{stderr}");
    assert!(stderr.contains("at most 36 robots"), "{stderr}");
    assert!(!out.exists() && !tmp.path().join("run.partial").exists());
}

#[test]
fn out_with_a_trailing_slash_over_a_file_or_naming_no_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = scenario("paper");
    let slash = PathBuf::from(format!("{}/run/", tmp.path().display()));
    let o = swarm_on("sim", &paper, &slash, &["--no-plots"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(tmp.path().join("run/summary.json").exists());
    let file = tmp.path().join("file");
    fs::write(&file, "not a run").unwrap();
    let o = swarm_on("sim", &paper, &file, &["--no-plots", "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(file.join("summary.json").exists() && !tmp.path().join("file.replaced").exists());
    for none in [".", ".."] {
        let o = swarm_on("sim", &paper, Path::new(none), &["--no-plots", "--force"]);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("name a folder to create"));
    }
}
