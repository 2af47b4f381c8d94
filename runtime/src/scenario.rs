//! Scenario files: the configuration every process of a run reads.
//!
//! A scenario is data (copper-rs style): the arena, obstacles, robots with their
//! start, goal and preset speed, the control gains, the HDDM design parameters,
//! the baseline rule and the scripted operator's answers. [`Scenario::load`]
//! guarantees that a returned scenario is complete and sane: every number
//! finite, every distance and gain in range, no robot starting inside an
//! obstacle, every human task for a robot that exists. Anything else is a
//! [`ScenarioError`] naming the file and the field (unknown fields included),
//! so a typo never silently becomes a default.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

use crate::bounds::{Bounds, MAX_STEPS};
use crate::shown::Shown;

/// A 2-D point or vector as written in scenario files: `[x, y]` in metres.
pub type Point = [f64; 2];

/// The longest scenario name: the name is part of every topic
/// (`swarm/<name>/operator/<operator>/action`), which must stay well inside
/// iceoryx2's 255-byte service names.
pub const MAX_NAME_LEN: usize = 64;

/// The most robots a scenario may hold: robot ids, service tables and the
/// station's per-robot state are sized by it before a run starts, so an
/// absurd count fails here instead of exhausting the host half-way through.
/// The station status's set of lost robots ([`crate::msg::RobotSet`]) has
/// one bit for each, so no robot of a valid scenario goes unreported;
/// raising this changes that message's layout (bump its version).
pub const MAX_ROBOTS: usize = 4096;

/// The most obstacles a scenario may hold: every robot checks each of them
/// every step.
pub const MAX_OBSTACLES: usize = 4096;

/// Reads a [`Point`] from exactly two numbers: a third value is an error,
/// never silently dropped.
fn exact_point<'de, D: Deserializer<'de>>(d: D) -> Result<Point, D::Error> {
    let values = Vec::<f64>::deserialize(d)?;
    <Point>::try_from(values.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(values.len(), &"two numbers [x, y]"))
}

/// One complete, validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in summaries and service names.
    pub name: String,
    /// Free text for people.
    #[serde(default)]
    pub description: String,
    /// Control period in seconds.
    pub dt: f64,
    /// Simulated duration in seconds.
    pub horizon: f64,
    /// The rectangle robots, waypoints and goals must lie in.
    pub arena: Arena,
    /// Task gains and limits shared by every robot.
    pub control: ControlConfig,
    /// Inter-robot avoidance; absent means robots ignore each other.
    #[serde(default)]
    pub inter_robot: Option<InterRobotConfig>,
    /// Seeded gust disturbance added to every robot's velocity; absent means calm.
    #[serde(default)]
    pub wind: Option<WindConfig>,
    /// Point obstacles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The robots, numbered 1.. in file order.
    pub robots: Vec<RobotConfig>,
    /// The human drift-diffusion model's design parameters.
    pub hddm: HddmConfig,
    /// The rule-based baseline trigger.
    pub baseline: BaselineConfig,
    /// The CUSUM trigger (`cusum-lag`); absent means its defaults.
    #[serde(default, skip_serializing_if = "is_default")]
    pub cusum: CusumConfig,
    /// The scripted operator.
    #[serde(default)]
    pub operator: OperatorConfig,
}

/// Axis-aligned arena in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arena {
    /// Lower-left corner.
    #[serde(deserialize_with = "exact_point")]
    pub min: Point,
    /// Upper-right corner.
    #[serde(deserialize_with = "exact_point")]
    pub max: Point,
}

impl Arena {
    /// Whether `p` lies inside the arena (borders included).
    pub fn contains(&self, p: Point) -> bool {
        (0..2).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// How obstacle-avoidance rows are activated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// Every obstacle closer than the safety distance is a row of the task.
    #[default]
    Stacked,
    /// Only obstacles closer than the safety distance that the robot is heading into.
    SetBased,
}

/// What the HDDM accumulates as a robot's position error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Evidence {
    /// The distance to the preset position (the paper): being ahead of
    /// schedule or beside the path counts as much as being behind.
    #[default]
    Norm,
    /// The signed lag along the path: how far the robot is behind the
    /// preset position (negative ahead of it); a sideways offset does not
    /// count.
    Lag,
}

/// The robot tasks a priority list may name (the human task is always first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Obstacle avoidance (eq. 9-11).
    Obstacles,
    /// Inter-robot avoidance: other robots as obstacles.
    Robots,
    /// Move to target (eq. 6-8).
    Target,
}

fn default_priority() -> Vec<TaskKind> {
    vec![TaskKind::Obstacles, TaskKind::Robots, TaskKind::Target]
}

/// Gains and limits of the NSBC stack and controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Obstacle safety distance D (m).
    pub safety_distance: f64,
    /// Move-to-target gain Lambda_m (1/s).
    pub lambda_move: f64,
    /// Move-to-target speed limit (m/s).
    pub v_max: f64,
    /// Obstacle-avoidance gain Lambda_a (1/s).
    pub lambda_avoid: f64,
    /// Default human-task gain Lambda_h (1/s).
    pub lambda_human: f64,
    /// Tracking gain kappa of the controller (1/s).
    pub kappa: f64,
    /// Obstacle activation rule.
    #[serde(default)]
    pub activation: Activation,
    /// A goal counts as reached within this distance (m).
    pub goal_tolerance: f64,
    /// Obstacles farther than this are not sensed (m).
    pub sensor_range: f64,
    /// Robot task priority, highest first.
    #[serde(default = "default_priority")]
    pub priority: Vec<TaskKind>,
    /// Hysteresis h (m) of obstacle rows: a row switches on at d < D and
    /// off only at d >= D + h (in between it holds the distance, never
    /// pulling the robot in). 0, the default, is the paper's switch at D,
    /// whose one-step drop-outs at a trap give the robot velocity spikes.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub avoidance_hysteresis: f64,
}

/// Whether `x` is 0 (a default left out of the serialized scenario).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Inter-robot avoidance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterRobotConfig {
    /// Safe distance between robots (m).
    pub safety_distance: f64,
    /// Task gain (1/s).
    pub gain: f64,
}

/// Gusty wind: mean plus an Ornstein-Uhlenbeck gust per robot, seeded by the run seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindConfig {
    /// Mean wind velocity (m/s).
    #[serde(deserialize_with = "exact_point")]
    pub mean: Point,
    /// Stationary standard deviation of each gust component (m/s).
    pub gust_sigma: f64,
    /// Gust correlation time (s).
    pub gust_tau: f64,
}

fn default_obstacle_radius() -> f64 {
    0.3
}

/// A point obstacle with a physical radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre (m).
    #[serde(deserialize_with = "exact_point")]
    pub position: Point,
    /// Physical radius (m); nothing may start or be sent inside it.
    #[serde(default = "default_obstacle_radius")]
    pub radius: f64,
}

/// One robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Start position (m).
    #[serde(deserialize_with = "exact_point")]
    pub start: Point,
    /// Goal (m).
    #[serde(deserialize_with = "exact_point")]
    pub goal: Point,
    /// Speed of the preset trajectory (m/s); defaults to `control.v_max`.
    #[serde(default)]
    pub preset_speed: Option<f64>,
}

/// The HDDM's threshold design (eq. 14-17) and its decision noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HddmConfig {
    /// Initial velocity error v~0 (m/s): the DDM drift.
    pub drift: f64,
    /// Noise sigma used to design the threshold (m/sqrt(s)).
    pub sigma: f64,
    /// Cost weight of decision time.
    pub c1: f64,
    /// Cost weight of errors.
    pub c2: f64,
    /// Initial position error p~0 (m): the DDM start point.
    pub p0: f64,
    /// Noise of the person's reading added to the accumulator (m/sqrt(s)); 0 = none.
    #[serde(default)]
    pub sigma_noise: f64,
    /// Time constant (s) of a leaky decision noise, which forgets: its
    /// spread settles at `sigma_noise sqrt(tau / 2)`. Absent: the random
    /// walk of the paper's DDM, whose spread grows like `sigma_noise
    /// sqrt(t)` (so false alarms grow with run length).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_time_constant: Option<f64>,
    /// Whether a completed human task re-times the robot's preset
    /// trajectory: from where the task left the robot, at the same speed,
    /// starting when it ended. The position error (and with it Z) falls
    /// back, so a second trap on the same mission raises its own episode.
    /// Off (the paper): the preset keeps its schedule, Z stays above the
    /// threshold after a rescue and the tracker never re-arms.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub retime_after_intervention: bool,
    /// What Z accumulates: `"norm"` (the paper, the default) or `"lag"`.
    #[serde(default, skip_serializing_if = "is_default")]
    pub evidence: Evidence,
    /// Standard deviation (m, per axis) of a seeded Gaussian noise on the
    /// positions the station judges, drawn afresh for every sample: a
    /// station that sees the robots through a noisy localization. The
    /// rules' speed and the run's trace keep the true values. 0 (the
    /// default): the exact positions.
    #[serde(default, skip_serializing_if = "is_default")]
    pub position_noise: f64,
    /// The level of P(Z reaches the threshold within 5 s) at which the
    /// station's forecast raises an info-tier pre-alert about the episode
    /// to come (cleared when the probability falls below half the level:
    /// a forecast renewed at 10 Hz that hovers at the level does not
    /// flicker), in (0, 1). Absent (the default): no pre-alert, because
    /// the study finds the forecast not calibrated on its calm family.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pre_alert: Option<f64>,
}

/// Whether `v` is its type's default (left out of a written scenario).
fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// The rule-based baseline: a robot moving slower than a bound for a dwell time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineConfig {
    /// Speed bound (m/s).
    pub speed_below: f64,
    /// Dwell time (s).
    pub dwell: f64,
    /// Which speed the rule reads (`reported`, the paper's, by default).
    #[serde(default, skip_serializing_if = "is_default")]
    pub speed: SpeedSource,
    /// The window (s) of `speed = "windowed"`; read with it only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<f64>,
}

/// The speed the baseline rule reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedSource {
    /// The velocity the agent reports with its state (the paper's rule):
    /// it never sees position noise, and a robot that reports a velocity
    /// it does not make fools it.
    #[default]
    Reported,
    /// Distance between consecutive seen positions over their time apart.
    Differenced,
    /// Displacement of the seen position over the last `window` seconds,
    /// per second: slower to react than `differenced`, but its position
    /// noise shrinks with the window.
    Windowed,
}

/// Page's CUSUM on the rate of the signed lag along the path (trigger
/// `cusum-lag`): `S_k = max(0, S_(k-1) + (dL/dt - allowance) dt)`, firing
/// at `S >= height`, the classical detector of a rise in the mean lag rate
/// by more than the allowance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CusumConfig {
    /// Lag rate (m/s) that accumulates no evidence.
    pub allowance: f64,
    /// Accumulated lag (m) at which it fires.
    pub height: f64,
}

impl Default for CusumConfig {
    /// The local-minima study's operating point at 5 % false alarms
    /// (`swarm eval`, `rules.json`).
    fn default() -> Self {
        Self { allowance: 0.1, height: 4.0 }
    }
}

/// The scripted operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    /// Seconds of sim time between a request and the answer.
    #[serde(default)]
    pub reaction_delay: f64,
    /// Human tasks per robot (at most one per robot and episode); a robot
    /// without one is supervised (no task).
    #[serde(default)]
    pub tasks: Vec<HumanTaskConfig>,
}

/// A human intervention task (eq. 18-21): drive to a waypoint, not speed-limited.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanTaskConfig {
    /// Robot id, 1-based.
    pub robot: u32,
    /// The robot's episode (1-based) this task answers; absent: every
    /// episode no other task of the robot names.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<u32>,
    /// Where the person sends the robot (m).
    #[serde(deserialize_with = "exact_point")]
    pub waypoint: Point,
    /// Task gain Lambda_h; defaults to `control.lambda_human`.
    #[serde(default)]
    pub gain: Option<f64>,
    /// The task ends within this distance of the waypoint (m).
    pub eps: f64,
    /// The task is aborted after this many seconds (s); absent means never.
    #[serde(default)]
    pub timeout: Option<f64>,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: path.to_path_buf(),
            field: String::new(),
            message: format!("cannot read the file: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates scenario text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Self, ScenarioError> {
        let err = |field: String, message: String| ScenarioError {
            file: origin.to_path_buf(),
            field,
            message,
        };
        let scenario: Scenario =
            crate::toml_file::from_toml(text).map_err(|(field, message)| err(field, message))?;
        scenario.validate().map_err(|(field, message)| err(field, message))?;
        Ok(scenario)
    }

    /// Number of robots.
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// Robot `id` (1-based), or `None` if there is no such robot.
    pub fn robot(&self, id: u32) -> Option<&RobotConfig> {
        (id as usize).checked_sub(1).and_then(|i| self.robots.get(i))
    }

    /// Preset speed of robot config `r`.
    pub fn preset_speed(&self, r: &RobotConfig) -> f64 {
        r.preset_speed.unwrap_or(self.control.v_max)
    }

    /// The scripted human task for episode `episode` of robot `id`, if the
    /// scenario gives one: the task that names the episode, else the
    /// robot's task that names none.
    pub fn human_task(&self, id: u32, episode: u32) -> Option<&HumanTaskConfig> {
        let of_robot = || self.operator.tasks.iter().filter(move |t| t.robot == id);
        of_robot()
            .find(|t| t.episode == Some(episode))
            .or_else(|| of_robot().find(|t| t.episode.is_none()))
    }

    /// The bounds received samples and commands are checked against.
    pub fn bounds(&self) -> Bounds {
        Bounds::new(self.arena.min, self.arena.max, self.horizon, self.dt)
    }

    /// Number of control steps in the horizon.
    pub fn steps(&self) -> u64 {
        (self.horizon / self.dt).round() as u64
    }

    /// Why `p` may not be a waypoint: outside the arena or inside an obstacle.
    pub fn waypoint_problem(&self, p: Point) -> Option<String> {
        if !p.iter().all(|v| v.is_finite()) {
            return Some(format!("{} is not a finite position", shown_point(p)));
        }
        if !self.arena.contains(p) {
            let (min, max) = (self.arena.min, self.arena.max);
            return Some(format!(
                "{} is outside the arena [{}, {}] x [{}, {}]",
                shown_point(p),
                Shown(min[0]),
                Shown(max[0]),
                Shown(min[1]),
                Shown(max[1])
            ));
        }
        self.obstacles.iter().enumerate().find_map(|(i, o)| {
            let d = distance(p, o.position);
            (d < o.radius).then(|| {
                format!(
                    "({}, {}) is inside obstacles[{i}] at ({}, {}) (distance {d:.3} m < radius {} m)",
                    p[0], p[1], o.position[0], o.position[1], o.radius
                )
            })
        })
    }

    /// The first field that breaks a rule, with what is wrong, checked in
    /// the order the fields appear in a scenario file.
    fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        self.validate_name(&mut v);
        self.validate_time(&mut v);
        self.validate_arena(&mut v);
        self.validate_control(&mut v);
        self.validate_world(&mut v);
        self.validate_robots(&mut v);
        self.validate_station(&mut v);
        self.validate_operator(&mut v);
        v.finish()
    }

    fn validate_name(&self, v: &mut Validator) {
        let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if self.name.is_empty() || self.name.len() > MAX_NAME_LEN || !self.name.chars().all(valid) {
            let shown: String = self.name.chars().take(MAX_NAME_LEN + 1).collect();
            v.fail(
                "name",
                format!(
                    "`{shown}`{} ({} bytes): use 1 to {MAX_NAME_LEN} letters, digits, `_` or `-` \
                     (it is part of every topic name)",
                    if shown.len() < self.name.len() { "..." } else { "" },
                    self.name.len()
                ),
            );
        }
    }

    fn validate_time(&self, v: &mut Validator) {
        v.positive("dt", self.dt);
        v.positive("horizon", self.horizon);
        if v.ok() && self.horizon < self.dt {
            v.fail(
                "horizon",
                format!(
                    "{} s is shorter than one step dt = {} s",
                    Shown(self.horizon),
                    Shown(self.dt)
                ),
            );
        }
        if v.ok() && self.steps() > MAX_STEPS {
            v.fail(
                "horizon",
                format!(
                    "{} s holds {} steps of dt = {} s, more than {MAX_STEPS} (an hour at 100 Hz); \
                     shorten the horizon or raise dt",
                    self.horizon,
                    self.steps(),
                    self.dt
                ),
            );
        }
    }

    fn validate_arena(&self, v: &mut Validator) {
        v.point("arena.min", self.arena.min);
        v.point("arena.max", self.arena.max);
        if v.ok() && !(0..2).all(|i| self.arena.min[i] < self.arena.max[i]) {
            v.fail("arena", "min must be below max on both axes".into());
        }
    }

    fn validate_control(&self, v: &mut Validator) {
        let c = &self.control;
        let bounds = self.bounds();
        v.positive("control.safety_distance", c.safety_distance);
        v.check("control.safety_distance", || bounds.distance_problem(c.safety_distance));
        for (field, gain) in [
            ("control.lambda_move", c.lambda_move),
            ("control.lambda_avoid", c.lambda_avoid),
            ("control.lambda_human", c.lambda_human),
        ] {
            v.positive(field, gain);
            v.check(field, || bounds.gain_problem(gain));
        }
        v.positive("control.v_max", c.v_max);
        v.check("control.v_max", || bounds.speed_problem(c.v_max, c.safety_distance));
        v.non_negative("control.kappa", c.kappa);
        v.check("control.kappa", || {
            (c.kappa > 0.0).then(|| bounds.gain_problem(c.kappa)).flatten()
        });
        v.positive("control.goal_tolerance", c.goal_tolerance);
        v.positive("control.sensor_range", c.sensor_range);
        v.non_negative("control.avoidance_hysteresis", c.avoidance_hysteresis);
        v.check("control.avoidance_hysteresis", || {
            let h = c.avoidance_hysteresis;
            (h > 0.0).then(|| bounds.distance_problem(h)).flatten()
        });
        if !c.priority.contains(&TaskKind::Target) {
            v.fail("control.priority", "must contain \"target\"".into());
        }
        for (i, k) in c.priority.iter().enumerate() {
            if c.priority[..i].contains(k) {
                v.fail("control.priority", format!("{k:?} is listed twice"));
            }
        }
    }

    /// Inter-robot avoidance, wind and obstacles.
    fn validate_world(&self, v: &mut Validator) {
        let bounds = self.bounds();
        if let Some(ir) = &self.inter_robot {
            v.positive("inter_robot.safety_distance", ir.safety_distance);
            v.check("inter_robot.safety_distance", || bounds.distance_problem(ir.safety_distance));
            v.positive("inter_robot.gain", ir.gain);
            v.check("inter_robot.gain", || bounds.gain_problem(ir.gain));
        }
        if let Some(w) = &self.wind {
            v.point("wind.mean", w.mean);
            v.non_negative("wind.gust_sigma", w.gust_sigma);
            v.positive("wind.gust_tau", w.gust_tau);
            // The wind moves a robot as its own speed does: its mean plus three
            // deviations of each gust component must obey the same step rule.
            let strongest = w.mean[0].hypot(w.mean[1]) + 3.0 * w.gust_sigma * 2f64.sqrt();
            v.check("wind", || bounds.speed_problem(strongest, self.control.safety_distance));
        }
        let safety = self.control.safety_distance;
        if self.obstacles.len() > MAX_OBSTACLES {
            v.fail(
                "obstacles",
                format!("{} obstacles: at most {MAX_OBSTACLES}", self.obstacles.len()),
            );
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            v.point(&format!("obstacles[{i}].position"), o.position);
            v.non_negative(&format!("obstacles[{i}].radius"), o.radius);
            if v.ok() && o.radius >= safety {
                v.fail(
                    &format!("obstacles[{i}].radius"),
                    format!(
                        "{} m is not below control.safety_distance = {} m",
                        Shown(o.radius),
                        Shown(safety)
                    ),
                );
            }
        }
    }

    fn validate_robots(&self, v: &mut Validator) {
        if self.robots.is_empty() {
            v.fail("robots", "at least one robot is needed".into());
        }
        if self.robots.len() > MAX_ROBOTS {
            v.fail(
                "robots",
                format!(
                    "{} robots: at most {MAX_ROBOTS} (the station status names lost robots \
                     up to that id)",
                    self.robots.len()
                ),
            );
        }
        let v_max = self.control.v_max;
        for (i, r) in self.robots.iter().enumerate() {
            for (name, p) in [("start", r.start), ("goal", r.goal)] {
                let field = format!("robots[{i}].{name}");
                v.point(&field, p);
                v.check(&field, || self.waypoint_problem(p));
            }
            v.check(&format!("robots[{i}].goal"), || self.unreachable_goal(r.goal));
            if let Some(s) = r.preset_speed {
                let field = format!("robots[{i}].preset_speed");
                v.positive(&field, s);
                if v.ok() && s > v_max {
                    v.fail(
                        &field,
                        format!("{} m/s is above control.v_max = {} m/s", Shown(s), Shown(v_max)),
                    );
                }
            }
        }
    }

    /// The HDDM and the baseline trigger.
    fn validate_station(&self, v: &mut Validator) {
        let h = &self.hddm;
        for (field, value) in
            [("hddm.drift", h.drift), ("hddm.sigma", h.sigma), ("hddm.c1", h.c1), ("hddm.c2", h.c2)]
        {
            v.positive(field, value);
        }
        v.non_negative("hddm.p0", h.p0);
        v.non_negative("hddm.sigma_noise", h.sigma_noise);
        v.non_negative("hddm.position_noise", h.position_noise);
        if h.position_noise > 0.0 {
            let bounds = self.bounds();
            v.check("hddm.position_noise", || bounds.distance_problem(h.position_noise));
        }
        if let Some(tau) = h.noise_time_constant {
            v.positive("hddm.noise_time_constant", tau);
        }
        if let Some(level) = h.pre_alert
            && v.finite("hddm.pre_alert", level)
            && !(level > 0.0 && level < 1.0)
        {
            v.fail("hddm.pre_alert", format!("{} is not a probability in (0, 1)", Shown(level)));
        }
        let b = &self.baseline;
        v.positive("baseline.speed_below", b.speed_below);
        v.positive("baseline.dwell", b.dwell);
        match (b.speed, b.window) {
            (SpeedSource::Windowed, None) => {
                v.fail("baseline.window", "speed = \"windowed\" needs a window (s)".into());
            }
            (SpeedSource::Windowed, Some(w)) => {
                let dt = self.dt;
                v.positive("baseline.window", w);
                v.check("baseline.window", || {
                    (w < dt).then(|| format!("{} s is shorter than one step dt = {dt} s", Shown(w)))
                });
            }
            (_, Some(_)) => v.fail(
                "baseline.window",
                "is read only with speed = \"windowed\"; remove it or set that speed".into(),
            ),
            (_, None) => {}
        }
        v.non_negative("cusum.allowance", self.cusum.allowance);
        v.positive("cusum.height", self.cusum.height);
    }

    fn validate_operator(&self, v: &mut Validator) {
        v.non_negative("operator.reaction_delay", self.operator.reaction_delay);
        for (i, t) in self.operator.tasks.iter().enumerate() {
            let f = |name: &str| format!("operator.tasks[{i}].{name}");
            if self.robot(t.robot).is_none() {
                v.fail(
                    &f("robot"),
                    format!(
                        "robot {} does not exist (robots are 1..={})",
                        t.robot,
                        self.robots.len()
                    ),
                );
            }
            if self.operator.tasks[..i].iter().any(|u| (u.robot, u.episode) == (t.robot, t.episode))
            {
                let which = t.episode.map_or(String::new(), |e| format!(" for episode {e}"));
                v.fail(&f("robot"), format!("robot {} has two tasks{which}", t.robot));
            }
            if t.episode == Some(0) {
                v.fail(&f("episode"), "episodes are numbered from 1".to_owned());
            }
            v.point(&f("waypoint"), t.waypoint);
            v.check(&f("waypoint"), || self.waypoint_problem(t.waypoint));
            let bounds = self.bounds();
            if let Some(g) = t.gain {
                v.positive(&f("gain"), g);
                v.check(&f("gain"), || bounds.gain_problem(g));
            }
            v.positive(&f("eps"), t.eps);
            v.check(&f("eps"), || bounds.eps_problem(t.eps));
            if let Some(to) = t.timeout {
                v.positive(&f("timeout"), to);
                v.check(&f("timeout"), || bounds.timeout_problem(to));
            }
        }
    }
}

impl Scenario {
    /// Why a robot cannot settle at `goal`, if it cannot: within an
    /// obstacle's safety distance, obstacle avoidance (above move-to-target)
    /// pushes it out, so it would never arrive. A human task's waypoint may
    /// lie there: the human task ranks above avoidance.
    fn unreachable_goal(&self, goal: Point) -> Option<String> {
        let safety = self.control.safety_distance;
        self.obstacles.iter().enumerate().find_map(|(i, o)| {
            let d = distance(goal, o.position);
            (d < safety).then(|| {
                format!(
                    "({}, {}) lies {d:.3} m from obstacles[{i}] at ({}, {}), inside \
                     control.safety_distance = {safety} m: avoidance keeps the robot out, so it \
                     never arrives",
                    goal[0], goal[1], o.position[0], o.position[1]
                )
            })
        })
    }
}

/// `(x, y)` for a message (see [`Shown`]).
fn shown_point(p: Point) -> String {
    format!("({}, {})", Shown(p[0]), Shown(p[1]))
}

/// Euclidean distance of two points.
pub fn distance(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Collects the first validation failure.
#[derive(Default)]
struct Validator {
    first: Option<(String, String)>,
}

impl Validator {
    fn ok(&self) -> bool {
        self.first.is_none()
    }
    fn fail(&mut self, field: &str, message: String) {
        if self.first.is_none() {
            self.first = Some((field.to_string(), message));
        }
    }
    /// Runs `problem` only if nothing failed so far (it may rely on earlier checks).
    fn check(&mut self, field: &str, problem: impl FnOnce() -> Option<String>) {
        if let Some(message) = self.ok().then(problem).flatten() {
            self.fail(field, message);
        }
    }
    fn finite(&mut self, field: &str, x: f64) -> bool {
        if !x.is_finite() {
            self.fail(field, format!("{} is not a finite number", Shown(x)));
        }
        x.is_finite()
    }
    fn positive(&mut self, field: &str, x: f64) {
        if self.finite(field, x) && x <= 0.0 {
            self.fail(field, format!("{} must be greater than 0", Shown(x)));
        }
    }
    fn non_negative(&mut self, field: &str, x: f64) {
        if self.finite(field, x) && x < 0.0 {
            self.fail(field, format!("{} must not be negative", Shown(x)));
        }
    }
    fn point(&mut self, field: &str, p: Point) {
        for (axis, x) in ["x", "y"].iter().zip(p) {
            if !x.is_finite() {
                self.fail(field, format!("{axis} = {} is not a finite number", Shown(x)));
            }
        }
    }
    fn finish(self) -> Result<(), (String, String)> {
        self.first.map_or(Ok(()), Err)
    }
}

/// A scenario that cannot be used, with the file and field to fix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioError {
    /// The scenario file.
    pub file: PathBuf,
    /// The offending field, e.g. `robots[1].start`; empty if the file as a whole is bad.
    pub field: String,
    /// What is wrong, in one line.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let message = self.message.replace('\n', " ");
        if self.field.is_empty() {
            write!(f, "{}: {message}", self.file.display())
        } else {
            write!(f, "{}: {}: {message}", self.file.display(), self.field)
        }
    }
}

impl std::error::Error for ScenarioError {}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../deploy/scenarios/paper.toml");

    #[test]
    fn human_task_limits_are_those_of_the_bounds() {
        let origin = Path::new("paper.toml");
        assert!(Scenario::parse(PAPER, origin).is_ok());
        let huge = PAPER.replace("lambda_human = 1.0", "lambda_human = 1e300");
        let e = Scenario::parse(&huge, origin).unwrap_err();
        assert_eq!(e.field, "control.lambda_human", "{e}");
        let wide = PAPER.replace("eps = 0.075", "eps = 1e300");
        let e = Scenario::parse(&wide, origin).unwrap_err();
        assert!(e.field.ends_with(".eps"), "{e}");
    }

    #[test]
    fn a_task_may_name_its_episode_and_the_others_fall_back_to_the_one_that_does_not() {
        let origin = Path::new("paper.toml");
        let second =
            "[[operator.tasks]]\nrobot = 2\nepisode = 2\nwaypoint = [20.0, 9.0]\neps = 0.1\n";
        let s = Scenario::parse(&format!("{PAPER}\n{second}"), origin).unwrap();
        assert_eq!(s.human_task(2, 1).unwrap().waypoint, [14.0, 9.0]);
        assert_eq!(s.human_task(2, 2).unwrap().waypoint, [20.0, 9.0]);
        assert_eq!(s.human_task(2, 3).unwrap().waypoint, [14.0, 9.0]);
        assert!(s.human_task(1, 1).is_none());
        let twice = format!("{PAPER}\n{second}\n{second}");
        let e = Scenario::parse(&twice, origin).unwrap_err();
        assert_eq!(e.field, "operator.tasks[2].robot", "{e}");
        assert!(e.message.contains("two tasks for episode 2"), "{e}");
        let zero = format!("{PAPER}\n{}", second.replace("episode = 2", "episode = 0"));
        assert_eq!(Scenario::parse(&zero, origin).unwrap_err().field, "operator.tasks[1].episode");
    }

    #[test]
    fn retiming_is_off_by_default_and_left_out_of_a_written_scenario() {
        let origin = Path::new("paper.toml");
        let paper = Scenario::parse(PAPER, origin).unwrap();
        assert!(!paper.hddm.retime_after_intervention);
        assert!(!serde_json::to_string(&paper.hddm).unwrap().contains("retime"));
        let on = PAPER
            .replace("sigma_noise = 0.0", "sigma_noise = 0.0\nretime_after_intervention = true");
        assert!(Scenario::parse(&on, origin).unwrap().hddm.retime_after_intervention);
    }

    #[test]
    fn the_evidence_is_the_norm_by_default_and_left_out_of_a_written_scenario() {
        let origin = Path::new("paper.toml");
        let paper = Scenario::parse(PAPER, origin).unwrap();
        assert_eq!(paper.hddm.evidence, Evidence::Norm);
        assert!(!serde_json::to_string(&paper.hddm).unwrap().contains("evidence"));
        let with = |e: &str| {
            PAPER.replace("sigma_noise = 0.0", &format!("sigma_noise = 0.0\nevidence = {e}"))
        };
        assert_eq!(Scenario::parse(&with("\"lag\""), origin).unwrap().hddm.evidence, Evidence::Lag);
        let e = Scenario::parse(&with("\"sideways\""), origin).unwrap_err();
        assert!(e.to_string().contains("evidence"), "{e}");
    }

    #[test]
    fn a_leaky_noise_needs_a_positive_time_constant_and_is_off_by_default() {
        let origin = Path::new("paper.toml");
        assert_eq!(Scenario::parse(PAPER, origin).unwrap().hddm.noise_time_constant, None);
        let with = |tau: &str| {
            PAPER.replace(
                "sigma_noise = 0.0",
                &format!("sigma_noise = 0.1\nnoise_time_constant = {tau}"),
            )
        };
        assert_eq!(
            Scenario::parse(&with("2.5"), origin).unwrap().hddm.noise_time_constant,
            Some(2.5)
        );
        for bad in ["0.0", "-1.0", "nan", "inf"] {
            let e = Scenario::parse(&with(bad), origin).unwrap_err();
            assert_eq!(e.field, "hddm.noise_time_constant", "{bad}: {e}");
        }
    }

    #[test]
    fn the_pre_alert_is_off_by_default_and_a_probability() {
        let origin = Path::new("paper.toml");
        assert_eq!(Scenario::parse(PAPER, origin).unwrap().hddm.pre_alert, None);
        let with = |level: &str| {
            PAPER.replace("sigma_noise = 0.0", &format!("sigma_noise = 0.0\npre_alert = {level}"))
        };
        assert_eq!(Scenario::parse(&with("0.8"), origin).unwrap().hddm.pre_alert, Some(0.8));
        for bad in ["0.0", "1.0", "-0.5", "1e308", "nan", "inf"] {
            let e = Scenario::parse(&with(bad), origin).unwrap_err();
            assert_eq!(e.field, "hddm.pre_alert", "{bad}: {e}");
        }
    }

    #[test]
    fn position_noise_is_off_by_default_and_checked() {
        let origin = Path::new("paper.toml");
        assert_eq!(Scenario::parse(PAPER, origin).unwrap().hddm.position_noise, 0.0);
        let with = |m: &str| {
            PAPER.replace("sigma_noise = 0.0", &format!("sigma_noise = 0.0\nposition_noise = {m}"))
        };
        assert_eq!(Scenario::parse(&with("0.02"), origin).unwrap().hddm.position_noise, 0.02);
        for bad in ["-0.01", "nan", "inf", "1e308"] {
            let e = Scenario::parse(&with(bad), origin).unwrap_err();
            assert_eq!(e.field, "hddm.position_noise", "{bad}: {e}");
        }
    }
    #[test]
    fn the_baseline_reads_the_reported_speed_by_default_and_a_window_only_when_windowed() {
        let origin = Path::new("paper.toml");
        let paper = Scenario::parse(PAPER, origin).unwrap();
        assert_eq!((paper.baseline.speed, paper.baseline.window), (SpeedSource::Reported, None));
        let written = serde_json::to_string(&paper).unwrap();
        assert!(!written.contains("window") && !written.contains("cusum"), "{written}");
        let with = |extra: &str| PAPER.replace("dwell = 0.5", &format!("dwell = 0.5\n{extra}"));
        let s = Scenario::parse(&with("speed = \"windowed\"\nwindow = 1.0"), origin).unwrap();
        assert_eq!((s.baseline.speed, s.baseline.window), (SpeedSource::Windowed, Some(1.0)));
        let s = Scenario::parse(&with("speed = \"differenced\""), origin).unwrap();
        assert_eq!(s.baseline.speed, SpeedSource::Differenced);
        for bad in [
            "speed = \"windowed\"",
            "speed = \"windowed\"\nwindow = 0.001",
            "speed = \"windowed\"\nwindow = nan",
            "speed = \"windowed\"\nwindow = -1.0",
            "window = 1.0",
        ] {
            let e = Scenario::parse(&with(bad), origin).unwrap_err();
            assert_eq!(e.field, "baseline.window", "{bad}: {e}");
        }
        assert!(Scenario::parse(&with("speed = \"gps\""), origin).is_err());
    }

    #[test]
    fn the_cusum_has_defaults_and_checks_its_parameters() {
        let origin = Path::new("paper.toml");
        assert_eq!(Scenario::parse(PAPER, origin).unwrap().cusum, CusumConfig::default());
        let with = |a: &str, h: &str| format!("{PAPER}\n[cusum]\nallowance = {a}\nheight = {h}\n");
        let s = Scenario::parse(&with("0.2", "1.0"), origin).unwrap();
        assert_eq!(s.cusum, CusumConfig { allowance: 0.2, height: 1.0 });
        for (a, h, field) in [
            ("-0.1", "1.0", "cusum.allowance"),
            ("0.2", "0.0", "cusum.height"),
            ("nan", "1.0", "cusum.allowance"),
            ("0.2", "1e400", "cusum.height"),
        ] {
            match Scenario::parse(&with(a, h), origin) {
                Err(e) => {
                    assert!(e.field == field || e.to_string().contains("cusum"), "{a} {h}: {e}")
                }
                Ok(_) => panic!("{a} {h} accepted"),
            }
        }
    }

    #[test]
    fn more_robots_than_the_status_can_name_lost_are_refused() {
        let origin = Path::new("paper.toml");
        let (head, rest) = PAPER.split_once("[[robots]]").unwrap();
        let tail = &rest[rest.find("[hddm]").unwrap()..];
        let robot = "[[robots]]\nstart = [8.78, 4.0]\ngoal = [24.0, 4.0]\n";
        let many = |n: usize| format!("{head}{}{tail}", robot.repeat(n));
        let at_limit = Scenario::parse(&many(MAX_ROBOTS), origin);
        assert_eq!(at_limit.map(|s| s.robot_count()).ok(), Some(MAX_ROBOTS));
        let e = Scenario::parse(&many(MAX_ROBOTS + 1), origin).unwrap_err();
        assert_eq!(e.field, "robots", "{e}");
        assert!(e.message.contains("4097 robots: at most 4096"), "{e}");
        assert!(e.message.contains("station status"), "{e}");
    }
}
