//! The figures drawn from synthetic runs and odd data.

use super::*;

/// The paper's scenario (deploy/scenarios/paper.toml).
const PAPER: &str = include_str!("../../../deploy/scenarios/paper.toml");

fn paper() -> Scenario {
    Scenario::parse(PAPER, Path::new("test.toml")).expect("test scenario parses")
}

/// Velocity toward `goal` (saturated at 1 m/s) with the obstacles within D
/// as constraints: the approach component to an active obstacle is removed,
/// a small push restores D, and two blocking obstacles stop the robot
/// (the paper's local minimum).
fn avoid(sc: &Scenario, p: [f64; 2], goal: [f64; 2]) -> [f64; 2] {
    let d = sc.control.safety_distance;
    let g = [goal[0] - p[0], goal[1] - p[1]];
    let n = g[0].hypot(g[1]).max(1e-9);
    let mut v = [g[0] / n * n.min(1.0), g[1] / n * n.min(1.0)];
    let active: Vec<[f64; 2]> = sc
        .obstacles
        .iter()
        .filter_map(|o| {
            let r = [p[0] - o.position[0], p[1] - o.position[1]];
            let dist = r[0].hypot(r[1]);
            (dist < d).then(|| [r[0] / dist, r[1] / dist])
        })
        .collect();
    for _ in 0..3 {
        for u in &active {
            let along = v[0] * u[0] + v[1] * u[1];
            if along < 0.0 {
                v = [v[0] - along * u[0], v[1] - along * u[1]];
            }
        }
    }
    if active.iter().any(|u| v[0] * u[0] + v[1] * u[1] < -1e-6) {
        v = [0.0, 0.0];
    }
    v
}

/// A crude but realistic run of `sc`: robot 2 gets stuck between the first
/// two obstacles, its position error crosses 3 m, the human task sends it
/// to its waypoint, then it carries on. Rows interleaved as in a live run.
fn synthetic_run(sc: &Scenario) -> (Vec<TraceRow>, Vec<EpisodeSpan>) {
    let steps = sc.steps() as usize;
    let mut per_robot = Vec::new();
    let mut episodes = Vec::new();
    for (i, robot) in sc.robots.iter().enumerate() {
        let id = i as u32 + 1;
        let task = sc.human_task(id, 1);
        let mut p = robot.start;
        let mut episode: Option<EpisodeSpan> = None;
        let len = swarm_runtime::scenario::distance(robot.start, robot.goal);
        let mut rows = Vec::with_capacity(steps);
        for k in 0..steps {
            let t = k as f64 * sc.dt;
            let s = (t * sc.preset_speed(robot)).min(len) / len;
            let preset = [
                robot.start[0] + s * (robot.goal[0] - robot.start[0]),
                robot.start[1] + s * (robot.goal[1] - robot.start[1]),
            ];
            let z = swarm_runtime::scenario::distance(p, preset);
            if task.is_some() && episode.is_none() && z > 3.0 {
                episode = Some(EpisodeSpan { robot: id, on: t, applied_at: Some(t), off: None });
            }
            let mut human = false;
            if let (Some(task), Some(ep)) = (task, episode.as_mut()) {
                if ep.off.is_none()
                    && swarm_runtime::scenario::distance(p, task.waypoint) < task.eps
                {
                    ep.off = Some(t);
                }
                human = ep.off.is_none();
            }
            let v = match task {
                Some(task) if human => [task.waypoint[0] - p[0], task.waypoint[1] - p[1]],
                _ => avoid(sc, p, robot.goal),
            };
            rows.push(TraceRow {
                t,
                robot: id,
                x: p[0],
                y: p[1],
                vx: v[0],
                vy: v[1],
                decision_info: z,
                threshold: 3.0,
                human,
            });
            p = [p[0] + v[0] * sc.dt, p[1] + v[1] * sc.dt];
        }
        per_robot.push(rows);
        episodes.extend(episode);
    }
    let rows = (0..steps).flat_map(|k| per_robot.iter().map(move |r| r[k])).collect();
    (rows, episodes)
}

fn assert_pngs(paths: &[PathBuf], min_bytes: u64) {
    assert_eq!(paths.len(), 4);
    for (path, name) in
        paths.iter().zip([TRAJECTORIES, OBSTACLE_DISTANCES, DECISION_INFO, INTERVENTION])
    {
        assert_eq!(path.file_name().and_then(|n| n.to_str()), Some(name));
        let bytes = std::fs::read(path).expect("plot written");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
        assert!(bytes.len() as u64 > min_bytes, "{} is only {} bytes", path.display(), bytes.len());
    }
}

#[test]
fn writes_four_readable_pngs() {
    let sc = paper();
    let (rows, episodes) = synthetic_run(&sc);
    assert_eq!(episodes.len(), 1, "robot 2 triggers once: {episodes:?}");
    let dir = tempfile::tempdir().unwrap();
    let paths = write_plots(dir.path(), &sc, &rows, &episodes).unwrap();
    assert_pngs(&paths, 20_000);
}

#[test]
fn creates_the_folder() {
    let sc = paper();
    let (rows, episodes) = synthetic_run(&sc);
    let dir = tempfile::tempdir().unwrap();
    let nested = dir.path().join("a/b");
    let paths = write_plots(&nested, &sc, &rows[..300], &episodes).unwrap();
    assert!(paths.iter().all(|p| p.starts_with(&nested) && p.exists()));
}

#[test]
fn empty_rows_still_write_plots() {
    let sc = paper();
    let dir = tempfile::tempdir().unwrap();
    let paths = write_plots(dir.path(), &sc, &[], &[]).unwrap();
    assert_pngs(&paths, 5_000);
}

#[test]
fn nan_and_odd_values_do_not_panic() {
    let sc = paper();
    let (mut rows, mut episodes) = synthetic_run(&sc);
    for (i, row) in rows.iter_mut().enumerate() {
        match i % 7 {
            0 => row.x = f64::NAN,
            1 => row.decision_info = f64::NAN,
            2 => row.threshold = f64::INFINITY,
            3 => row.y = -1e300,
            4 if i % 5 == 0 => row.t = f64::NAN,
            _ => {}
        }
    }
    rows.push(TraceRow {
        t: 1.0,
        robot: 0,
        x: 5.0,
        y: 5.0,
        vx: 0.0,
        vy: 0.0,
        decision_info: 1.0,
        threshold: 3.0,
        human: true,
    });
    rows.push(TraceRow {
        t: 2.0,
        robot: u32::MAX,
        x: f64::NAN,
        y: 1.0,
        vx: 0.0,
        vy: 0.0,
        decision_info: -1e12,
        threshold: f64::NAN,
        human: false,
    });
    episodes.push(EpisodeSpan {
        robot: 7,
        on: f64::NAN,
        applied_at: Some(f64::INFINITY),
        off: None,
    });
    episodes.push(EpisodeSpan { robot: 3, on: 1e6, applied_at: None, off: Some(-5.0) });
    let dir = tempfile::tempdir().unwrap();
    let paths = write_plots(dir.path(), &sc, &rows, &episodes).unwrap();
    assert_pngs(&paths, 5_000);

    // Every value missing, single time stamp.
    let all_nan: Vec<TraceRow> = (1..=3)
        .map(|robot| TraceRow {
            t: 0.0,
            robot,
            x: f64::NAN,
            y: f64::NAN,
            vx: f64::NAN,
            vy: f64::NAN,
            decision_info: f64::NAN,
            threshold: f64::NAN,
            human: false,
        })
        .collect();
    let paths = write_plots(dir.path(), &sc, &all_nan, &[]).unwrap();
    assert_pngs(&paths, 5_000);
}

/// The paper's scenario with only its first robot, which gets the human task.
fn one_robot() -> Scenario {
    let one = PAPER.replace(
        "[[robots]]\nstart = [8.78, 10.24]\ngoal = [24.0, 10.24]\npreset_speed = 1.0\n[[robots]]\nstart = [8.78, 4.0]\ngoal = [24.0, 4.0]\npreset_speed = 1.0\n",
        "",
    );
    let sc =
        Scenario::parse(&one.replace("robot = 2\n", "robot = 1\n"), Path::new("one.toml")).unwrap();
    assert_eq!(sc.robots.len(), 1);
    sc
}

/// The paper's obstacles crossed by 64 robots, 0.29 m apart.
fn sixty_four_robots() -> Scenario {
    let head = PAPER.split("[[robots]]").next().unwrap();
    let tail = &PAPER[PAPER.find("[hddm]").unwrap()..];
    let mut many = head.to_string();
    for i in 0..64 {
        let y = 0.5 + 0.29 * f64::from(i);
        many.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [29.0, {y}]\n"));
    }
    many.push_str(tail);
    let sc = Scenario::parse(&many, Path::new("many.toml")).unwrap();
    assert_eq!(sc.robots.len(), 64);
    sc
}

#[test]
fn one_robot_and_sixty_four_robots() {
    let dir = tempfile::tempdir().unwrap();
    for sc in [one_robot(), sixty_four_robots()] {
        let (rows, episodes) = synthetic_run(&sc);
        assert_pngs(&write_plots(dir.path(), &sc, &rows, &episodes).unwrap(), 10_000);
    }
}

#[test]
fn unwritable_path_is_an_error_naming_the_file() {
    let sc = paper();
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"not a folder").unwrap();
    let err = write_plots(&blocker, &sc, &[], &[]).unwrap_err();
    let PlotError::Write { path, .. } = &err;
    assert_eq!(path, &blocker);
    assert!(err.to_string().contains("file"), "{err}");
}

/// Writes the plots of synthetic runs into `$TMPDIR/swarm-plots-demo/{paper,one,many,empty}`
/// to look at: `cargo test -p swarm-sim --lib plots::tests::demo_plots -- --ignored`.
#[test]
#[ignore = "writes files outside a temp dir; run by hand to look at the plots"]
fn demo_plots() {
    let root = std::env::temp_dir().join("swarm-plots-demo");
    for (name, sc) in [("paper", paper()), ("one", one_robot()), ("many", sixty_four_robots())] {
        let (rows, episodes) = synthetic_run(&sc);
        let start = std::time::Instant::now();
        write_plots(&root.join(name), &sc, &rows, &episodes).unwrap();
        let elapsed = start.elapsed();
        assert!(elapsed.as_secs_f64() < 5.0, "plotting {name} took {elapsed:?}");
    }
    write_plots(&root.join("empty"), &paper(), &[], &[]).unwrap();
}
