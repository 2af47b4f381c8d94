//! The trials of a study: randomized one-robot variants of the paper
//! scenario (its local minimum between two obstacles,
//! with never-stuck controls), built in memory.
//!
//! Every variant keeps one robot, the subject (robot 1 of the variant), built
//! from the paper's robot 2 and its obstacle pair. The paper has no
//! inter-robot avoidance and its robots 1 and 3 never come near robot 2's
//! obstacles, so robot 2 alone behaves exactly as it does among the three
//! (`paper_subject` checks this in the tests); one robot per trial is three
//! times cheaper and leaves no doubt whose episode is whose. Family
//! `head-on` alone adds a second robot, a scripted peer with no human task,
//! whose episodes are not judged.
//!
//! Family `local-minima` draws, per trial, from a `ChaCha8Rng` seeded by the
//! study seed and the trial number only (so results do not depend on how many
//! threads ran them):
//! - the kind: an obstacle pair (75%), or a control that is never stuck: one
//!   obstacle of the pair passed at a lateral distance of at least
//!   [`SINGLE_CLEARANCE`] (12.5%), or no obstacle at all (12.5%);
//! - the pair's spacing (1.8-3.4 m, the D-circles overlap below 2 D = 3 m;
//!   family `narrow-gaps`: 2.8-4.5 m, the same draw otherwise; family
//!   `u-shaped`: the same pair closed into a cup by two arms, below),
//!   its centre (x 11.5-15, y 7.5-11) and tilt (±20°);
//! - the robot's lateral offset from the pair's centre (±2 m): it travels
//!   along +x from x = 8.78 to x = 24 as in the paper;
//! - the preset speed (0.9-1 m/s, at most `control.v_max` = 1), the gains
//!   Lambda_m (0.8-1.2), Lambda_a (1.5-2.5), kappa (1.5-2.5), the sigma that
//!   designs the threshold (1.0-1.4, so zeta is 2.25-3.79 m);
//! - wind in half of the trials: a mean of up to 0.03 m/s in any direction
//!   and gusts of up to 0.01 m/s.
//!
//! Family `u-shaped` adds to every pair two arms, one past each end of the
//! pair and [`U_ARM_BACK`] back towards the robot, so a robot that would
//! slide round an end of the pair runs into a wall instead: the cup's mouth
//! faces the robot. The arms' offsets are drawn from their own stream, so
//! every other draw is the `local-minima` one.
//!
//! Family `two-traps` puts a second trap on the way from the first rescue to
//! the goal (`deploy/scenarios/two-traps.toml` is one such mission): the goal
//! moves to x = [`TWO_TRAPS_GOAL_X`] (the arena to [`TWO_TRAPS_ARENA_X`], the
//! horizon to [`TWO_TRAPS_HORIZON`] s) for every kind, and every pair gets a
//! second pair ([`VariantKind::TwoPairs`]), the first one's copy placed
//! across the way from the first task's waypoint `W1` to the goal as the
//! first sits across the start's way: [`SECOND_TRAP_AHEAD`] along that line
//! from `W1` (drawn from its own stream), as far off it as the first pair's
//! centre is off the start's line, with the same spacing and the same tilt
//! from the line; its own human task (episode 2) follows the same rule. The
//! station re-times the preset after each completed task
//! (`[hddm] retime_after_intervention`), the option the second trap needs.
//! Every other draw is the `local-minima` one.
//!
//! Family `head-on` (the one family with two robots) takes the
//! `narrow-gaps` draw with the pair's spacing from [`HEAD_ON_SPACING`] and
//! adds a scripted peer, robot [`PEER`], on the opposite mission along the
//! same line: it starts where the two meet and goes to the subject's start
//! x, at the subject's preset speed, [`HEAD_ON_PEER_LATERAL`] off the
//! subject's line. Inter-robot avoidance is on ([`HEAD_ON_INTER_ROBOT`]).
//! From the trial's own head-on stream: the subject's line is
//! [`HEAD_ON_OFFSET`] off the pair's centre (through the gap, not round
//! it), and the meeting point, where both robots would be at the same time
//! at their preset speeds, [`HEAD_ON_MEETING`] along the travel from the
//! pair's centre. A pair ([`VariantKind::GapMeeting`], 75 %) makes the two
//! meet inside the gap, whose lane between the obstacles' influence circles
//! (spacing - 2 D, under 1 m) is narrower than the robots' safety distance:
//! one robot passes alone, two only by creeping past each other, or not at
//! all. The controls ([`VariantKind::OpenMeeting`], 25 %: the `narrow-gaps`
//! share of controls, so the kind is the shared draw, and about 250 hard
//! negatives per 1,000 trials, enough for a false-alarm rate on them to a
//! few points) drop the obstacles and keep the meeting: two robots meeting
//! head-on in open space swerve and slow but never arrive 5 s late (seed
//! 1, 1,000 trials: 264 open meetings, the latest 2.5 s late), so they are
//! the hard negatives of a speed rule. The peer has no human task: the station's
//! alarms about it change nothing. The subject's human task is a sidestep
//! out of the gap's axis on its own side of the pair: [`HEAD_ON_BACK`] back
//! from the pair's centre against the travel and [`HEAD_ON_SIDESTEP`] along
//! the pair's axis away from the peer's side of the line, so the peer passes
//! while the subject waits clear of both the gap and the peer's path.
//!
//! The scripted operator's task follows the geometry as in the paper (robot 2
//! to (14, 9) past the pair at (13, 9.25)): the waypoint is the pair's centre
//! plus 1 m along the travel direction and -0.25 m along the pair's axis,
//! checked with [`Scenario::waypoint_problem`]; controls keep the waypoint of
//! the pair they were drawn from.

use std::path::Path;
use std::str::FromStr;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use swarm_runtime::scenario::{
    HumanTaskConfig, InterRobotConfig, Obstacle, Point, RobotConfig, Scenario, WindConfig,
};

/// The paper scenario's text, embedded so `swarm eval` needs no file.
pub const PAPER_TOML: &str = include_str!("../../deploy/scenarios/paper.toml");

/// The robot id of the subject in every variant.
pub const SUBJECT: u32 = 1;

/// The paper's robot that variants are built from.
pub const PAPER_ROBOT: u32 = 2;

/// The robot id of the scripted peer of family `head-on`.
pub const PEER: u32 = 2;

/// Smallest lateral distance (m) between a single-obstacle control's path and
/// its obstacle: closer, the robot crawls round it head-on.
pub const SINGLE_CLEARANCE: f64 = 0.6;

/// The parsed paper scenario (deploy/scenarios/paper.toml).
pub fn paper() -> Scenario {
    Scenario::parse(PAPER_TOML, Path::new("deploy/scenarios/paper.toml"))
        .expect("the embedded paper scenario is valid")
}

/// A family of variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// The paper's local minimum between two obstacles, randomized, with
    /// never-stuck controls.
    LocalMinima,
    /// The same draw with the pair's gap widened to about where the
    /// obstacles' influence circles meet and beyond ([`NARROW_GAP_SPACING`]): a robot squeezes
    /// through slowly, is deflected round, or is caught; the slow passes are
    /// the hard negatives of a speed rule.
    NarrowGaps,
    /// The `local-minima` pair closed into a cup by two arms facing the
    /// robot: deeper traps, and more of the robots that would slide round
    /// the pair's ends caught.
    UShaped,
    /// The `local-minima` variants with a second pair across the way from
    /// the first rescue to a farther goal, and the preset re-timed after
    /// each rescue.
    TwoTraps,
    /// Two robots meeting head-on inside a gap that one passes alone, with
    /// open-space meetings as the hard negatives; the event is "needs help".
    HeadOn,
}

/// Spacing in family `head-on` (m): wider than 2 D = 3 m, so one robot
/// passes alone, and narrow enough that the lane between the influence
/// circles is narrower than [`HEAD_ON_INTER_ROBOT`]'s safety distance.
pub const HEAD_ON_SPACING: std::ops::Range<f64> = 3.0..3.9;
/// The subject's line's offset from the pair's centre in family `head-on` (m).
pub const HEAD_ON_OFFSET: std::ops::Range<f64> = -0.3..0.3;
/// The peer's line's offset from the subject's in family `head-on` (m),
/// either side.
pub const HEAD_ON_PEER_LATERAL: std::ops::Range<f64> = 0.0..0.6;
/// Where the robots would meet at their preset speeds, along the travel
/// from the pair's centre (m): from just short of the gap's middle to its
/// far mouth.
pub const HEAD_ON_MEETING: std::ops::Range<f64> = -0.5..1.0;
/// The inter-robot avoidance of family `head-on`: a safety distance of 1 m
/// and the obstacles' task gain.
pub const HEAD_ON_INTER_ROBOT: InterRobotConfig =
    InterRobotConfig { safety_distance: 1.0, gain: 2.0 };
/// How far back from the pair's centre the subject's sidestep is (m): out of
/// the obstacles' influence (D = 1.5 m) on its own side.
pub const HEAD_ON_BACK: f64 = 2.0;
/// How far along the pair's axis the sidestep is (m): clear of the peer's
/// line by more than the safety distance.
pub const HEAD_ON_SIDESTEP: f64 = 1.5;
/// Mixed into a trial's seed for the stream of the head-on draws.
const HEAD_ON_STREAM: u64 = 0x6865_6164_2d6f_6e21;

/// The goal's x in family `two-traps` (m): room for the second pair.
pub const TWO_TRAPS_GOAL_X: f64 = 34.0;
/// The arena's largest x in family `two-traps` (m).
pub const TWO_TRAPS_ARENA_X: f64 = 36.0;
/// The horizon in family `two-traps` (s): two traps, two rescues.
pub const TWO_TRAPS_HORIZON: f64 = 40.0;
/// How far the second pair's centre is along the way from the first
/// task's waypoint to the goal (m): beyond the first pair's reach (D =
/// 1.5 m), with room for the robot to get up to speed.
pub const SECOND_TRAP_AHEAD: std::ops::Range<f64> = 6.0..9.0;
/// Mixed into a trial's seed for the stream of the second pair's draw.
const SECOND_STREAM: u64 = 0x7365_636f_6e64_2121;

/// How far the cup's arms stand back from the pair towards the robot (m),
/// along the travel direction.
pub const U_ARM_BACK: std::ops::Range<f64> = 1.0..1.6;
/// How far past each end of the pair its arm stands, along the pair's axis (m).
pub const U_ARM_OUT: std::ops::Range<f64> = 0.3..0.8;
/// Mixed into a trial's seed for the stream of the arms' draws.
const ARM_STREAM: u64 = 0x7573_6861_7065_6421;

/// Spacing of the pair's obstacles in the `local-minima` family (m): their
/// D-circles (D = 1.5 m) overlap below 2 D = 3 m.
pub const LOCAL_MINIMA_SPACING: std::ops::Range<f64> = 1.8..3.4;
/// Spacing in the `narrow-gaps` family (m): from just short of the circles
/// meeting to a gap of 1.5 m between them.
pub const NARROW_GAP_SPACING: std::ops::Range<f64> = 2.8..4.5;

impl Family {
    /// The name used on the command line and in `eval.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::LocalMinima => "local-minima",
            Self::NarrowGaps => "narrow-gaps",
            Self::UShaped => "u-shaped",
            Self::TwoTraps => "two-traps",
            Self::HeadOn => "head-on",
        }
    }

    /// The pair's spacing range (m).
    fn spacing(self) -> std::ops::Range<f64> {
        match self {
            Self::LocalMinima | Self::UShaped | Self::TwoTraps => LOCAL_MINIMA_SPACING,
            Self::NarrowGaps => NARROW_GAP_SPACING,
            Self::HeadOn => HEAD_ON_SPACING,
        }
    }
}

impl FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "local-minima" => Ok(Self::LocalMinima),
            "narrow-gaps" => Ok(Self::NarrowGaps),
            "u-shaped" => Ok(Self::UShaped),
            "two-traps" => Ok(Self::TwoTraps),
            "head-on" => Ok(Self::HeadOn),
            other => Err(format!(
                "unknown family `{other}`: the families are local-minima, narrow-gaps, u-shaped, two-traps and head-on"
            )),
        }
    }
}

/// What a variant's obstacle field is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum VariantKind {
    /// The paper itself (robot 2 and all four obstacles), unrandomized.
    Paper,
    /// An obstacle pair: stuck or not, depending on the draw.
    Pair,
    /// Control: one obstacle, passed with clearance.
    Single,
    /// Control: no obstacle.
    Empty,
    /// The pair closed into a cup by two arms (family `u-shaped`).
    Cup,
    /// The pair and a second one on the way from its rescue to the goal
    /// (family `two-traps`).
    TwoPairs,
    /// The pair with the peer meeting the subject inside its gap (family
    /// `head-on`).
    GapMeeting,
    /// Control: no obstacle, the peer meeting the subject in open space
    /// (family `head-on`).
    OpenMeeting,
}

impl VariantKind {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Pair => "pair",
            Self::Cup => "cup",
            Self::TwoPairs => "two-pairs",
            Self::GapMeeting => "gap-meeting",
            Self::OpenMeeting => "open-meeting",
            Self::Single => "single",
            Self::Empty => "empty",
        }
    }

    /// Whether the kind is a meeting of family `head-on`, whose truth is
    /// judged by pace against the subject alone (`GroundTruth::judged_by_pace`).
    pub fn is_meeting(self) -> bool {
        matches!(self, Self::GapMeeting | Self::OpenMeeting)
    }

    /// Whether the kind is a control built never to be stuck (an open
    /// meeting has no obstacle to be stuck at; whether the peer delays it
    /// enough to need help is the trial's truth).
    pub fn is_control(self) -> bool {
        matches!(self, Self::Single | Self::Empty | Self::OpenMeeting)
    }
}

/// The drawn parameters of a variant, for the per-trial table.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VariantParams {
    /// Distance between the pair's obstacles (m).
    pub spacing: f64,
    /// Pair centre (m).
    pub center: Point,
    /// Tilt of the pair's axis from the y axis (rad).
    pub tilt: f64,
    /// The robot's lateral offset from the pair's centre (m).
    pub offset: f64,
    /// Preset speed (m/s).
    pub preset_speed: f64,
    /// Sigma used to design the threshold.
    pub design_sigma: f64,
    /// Mean wind speed (m/s); 0 = calm.
    pub wind: f64,
    /// The second pair's centre (m; family `two-traps`).
    pub second_center: Option<Point>,
    /// The peer's start (m; family `head-on`).
    pub peer_start: Option<Point>,
}

/// One trial's scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// What kind of field it is.
    pub kind: VariantKind,
    /// The scenario (the subject is robot [`SUBJECT`]; family `head-on`'s
    /// peer robot [`PEER`]).
    pub scenario: Scenario,
    /// What was drawn.
    pub params: VariantParams,
    /// Run seed for the simulations of this trial (wind, decision noise).
    pub seed: u64,
}

/// The paper's robot 2 alone with all four obstacles and its human task.
pub fn paper_subject(paper: &Scenario) -> Variant {
    let mut s = paper.clone();
    let robot = *paper.robot(PAPER_ROBOT).expect("the paper has a robot 2");
    s.robots = vec![robot];
    s.operator.tasks = paper
        .operator
        .tasks
        .iter()
        .filter(|t| t.robot == PAPER_ROBOT)
        .map(|t| HumanTaskConfig { robot: SUBJECT, ..*t })
        .collect();
    let [a, b] = [paper.obstacles[0].position, paper.obstacles[1].position];
    let center = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let params = VariantParams {
        spacing: swarm_runtime::scenario::distance(a, b),
        center,
        tilt: 0.0,
        offset: robot.start[1] - center[1],
        preset_speed: paper.preset_speed(&robot),
        design_sigma: paper.hddm.sigma,
        wind: 0.0,
        second_center: None,
        peer_start: None,
    };
    Variant { kind: VariantKind::Paper, scenario: s, params, seed: 0 }
}

/// SplitMix64 step.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of trial `index` of a study seeded with `study_seed`.
pub fn trial_seed(study_seed: u64, index: u32) -> u64 {
    splitmix(splitmix(study_seed ^ 0x6576_616c) ^ u64::from(index))
}

/// Trial `index` of `family` in a study seeded with `study_seed`, built from `paper`.
pub fn variant(paper: &Scenario, family: Family, study_seed: u64, index: u32) -> Variant {
    let mut rng = ChaCha8Rng::seed_from_u64(trial_seed(study_seed, index));
    loop {
        let mut v = obstacle_pair(paper, family, &mut rng);
        if family == Family::HeadOn {
            head_on(&mut v);
        }
        // A draw whose waypoint or start is unusable is redrawn (rare).
        if usable(&v.scenario) {
            return v;
        }
    }
}

fn obstacle_pair(paper: &Scenario, family: Family, rng: &mut ChaCha8Rng) -> Variant {
    let seed: u64 = rng.random();
    let u: f64 = rng.random();
    let mut kind = if u < 0.125 {
        VariantKind::Empty
    } else if u < 0.25 {
        VariantKind::Single
    } else {
        VariantKind::Pair
    };
    let spacing = rng.random_range(family.spacing());
    let center = [rng.random_range(11.5..15.0), rng.random_range(7.5..11.0)];
    let tilt: f64 = rng.random_range(-0.35..0.35);
    let axis = [tilt.sin(), tilt.cos()];
    let along = |c: Point, k: f64| [c[0] + k * axis[0], c[1] + k * axis[1]];
    let pair = [along(center, spacing / 2.0), along(center, -spacing / 2.0)];
    let mut offset = rng.random_range(-2.0..2.0);
    let keep = usize::from(rng.random_bool(0.5));
    let clearance =
        rng.random_range(SINGLE_CLEARANCE..2.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let preset_speed = rng.random_range(0.9..1.0_f64).min(paper.control.v_max);
    let lambda_move = rng.random_range(0.8..1.2);
    let lambda_avoid = rng.random_range(1.5..2.5);
    let kappa = rng.random_range(1.5..2.5);
    let design_sigma = rng.random_range(1.0..1.4);
    let windy = rng.random_bool(0.5);
    let wind_speed = rng.random_range(0.0..0.03);
    let wind_dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let gust_sigma = rng.random_range(0.0..0.01);

    let base = paper.robot(PAPER_ROBOT).expect("the paper has a robot 2");
    let mut s = paper.clone();
    s.obstacles = match kind {
        VariantKind::Pair if family == Family::UShaped => {
            kind = VariantKind::Cup;
            cup(paper, pair, axis, seed)
        }
        VariantKind::Pair => pair.iter().map(|&p| obstacle(paper, p)).collect(),
        VariantKind::Single => {
            // Pass the kept obstacle at a lateral distance of `clearance`.
            offset = pair[keep][1] + clearance - center[1];
            vec![obstacle(paper, pair[keep])]
        }
        // Empty; the draw makes no other kind.
        _ => Vec::new(),
    };
    let y = center[1] + offset;
    let mut robot = *base;
    robot.start = [base.start[0], y];
    robot.goal = [base.goal[0], y];
    robot.preset_speed = Some(preset_speed);
    s.robots = vec![robot];
    s.control.lambda_move = lambda_move;
    s.control.lambda_avoid = lambda_avoid;
    s.control.kappa = kappa;
    s.hddm.sigma = design_sigma;
    s.wind = windy.then(|| WindConfig {
        mean: [wind_speed * wind_dir.cos(), wind_speed * wind_dir.sin()],
        gust_sigma,
        gust_tau: 1.0,
    });
    let task = paper.human_task(PAPER_ROBOT, 1).expect("the paper has robot 2's task");
    let waypoint = [center[0] + 1.0 - 0.25 * axis[0], center[1] - 0.25 * axis[1]];
    s.operator.tasks = vec![HumanTaskConfig { robot: SUBJECT, waypoint, ..*task }];
    let second_center = (family == Family::TwoTraps)
        .then(|| two_traps(paper, &mut s, &mut kind, [spacing, tilt, offset], seed))
        .flatten();
    Variant {
        kind,
        scenario: s,
        params: VariantParams {
            spacing,
            center,
            tilt,
            offset,
            preset_speed,
            design_sigma,
            wind: if windy { wind_speed } else { 0.0 },
            second_center,
            peer_start: None,
        },
        seed,
    }
}

/// Whether every robot's start and goal and every task's waypoint are usable.
fn usable(s: &Scenario) -> bool {
    let ends = s.robots.iter().flat_map(|r| [r.start, r.goal]);
    let tasks = s.operator.tasks.iter().map(|t| t.waypoint);
    ends.chain(tasks).all(|p| s.waypoint_problem(p).is_none())
}

/// Turns the `narrow-gaps` variant `v` into its `head-on` meeting (module
/// docs), drawn from the trial's head-on stream.
fn head_on(v: &mut Variant) {
    let mut rng = ChaCha8Rng::seed_from_u64(v.seed ^ HEAD_ON_STREAM);
    let offset = rng.random_range(HEAD_ON_OFFSET);
    let lateral =
        rng.random_range(HEAD_ON_PEER_LATERAL) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let (center, tilt) = (v.params.center, v.params.tilt);
    let meeting = center[0] + rng.random_range(HEAD_ON_MEETING);
    let s = &mut v.scenario;
    if v.kind == VariantKind::Pair {
        v.kind = VariantKind::GapMeeting;
    } else {
        v.kind = VariantKind::OpenMeeting;
        s.obstacles.clear();
    }
    let subject = &mut s.robots[0];
    let y = center[1] + offset;
    (subject.start[1], subject.goal[1]) = (y, y);
    // Both at the same preset speed: the peer starts as far past the
    // meeting point as the subject starts short of it.
    let peer_start = [2.0 * meeting - subject.start[0], y + lateral];
    let peer = RobotConfig { start: peer_start, goal: [subject.start[0], y + lateral], ..*subject };
    s.robots.push(peer);
    s.inter_robot = Some(HEAD_ON_INTER_ROBOT);
    let (axis, forward) = ([tilt.sin(), tilt.cos()], [tilt.cos(), -tilt.sin()]);
    let side = if lateral > 0.0 { -HEAD_ON_SIDESTEP } else { HEAD_ON_SIDESTEP };
    s.operator.tasks[0].waypoint = [
        center[0] - HEAD_ON_BACK * forward[0] + side * axis[0],
        center[1] - HEAD_ON_BACK * forward[1] + side * axis[1],
    ];
    (v.params.offset, v.params.peer_start) = (offset, Some(peer_start));
}

/// Turns the `local-minima` scenario `s` of `kind` into its `two-traps`
/// mission (module docs), given the first pair's `[spacing, tilt, offset]`;
/// the second pair's centre, if it has one.
fn two_traps(
    paper: &Scenario,
    s: &mut Scenario,
    kind: &mut VariantKind,
    [spacing, tilt, offset]: [f64; 3],
    seed: u64,
) -> Option<Point> {
    s.robots[0].goal[0] = TWO_TRAPS_GOAL_X;
    s.arena.max[0] = TWO_TRAPS_ARENA_X;
    s.horizon = TWO_TRAPS_HORIZON;
    s.hddm.retime_after_intervention = true;
    if *kind != VariantKind::Pair {
        return None;
    }
    *kind = VariantKind::TwoPairs;
    let first = s.operator.tasks[0];
    let (pair, next) = second_pair(s.robots[0].goal, first.waypoint, spacing, tilt, offset, seed);
    s.obstacles.extend(pair.iter().map(|&p| obstacle(paper, p)));
    // Each trap's answer, as in deploy/scenarios/two-traps.toml.
    s.operator.tasks = vec![
        HumanTaskConfig { episode: Some(1), ..first },
        HumanTaskConfig { episode: Some(2), waypoint: next, ..first },
    ];
    Some([(pair[0][0] + pair[1][0]) / 2.0, (pair[0][1] + pair[1][1]) / 2.0])
}

/// The second pair of a `two-traps` variant and its task's waypoint: the
/// first pair's geometry (`spacing`, `tilt` from the way, the robot's line
/// `offset` from its centre) carried over to the way from the first task's
/// `waypoint` to `goal`, [`SECOND_TRAP_AHEAD`] along it (drawn from the
/// trial's second stream).
fn second_pair(
    goal: Point,
    waypoint: Point,
    spacing: f64,
    tilt: f64,
    offset: f64,
    seed: u64,
) -> ([Point; 2], Point) {
    let ahead = ChaCha8Rng::seed_from_u64(seed ^ SECOND_STREAM).random_range(SECOND_TRAP_AHEAD);
    let (dx, dy) = (goal[0] - waypoint[0], goal[1] - waypoint[1]);
    let norm = dx.hypot(dy);
    let (c, s) = (dx / norm, dy / norm);
    // The first stage's frame (travel +x, left +y) turned onto the way.
    let turn = |v: Point| [v[0] * c - v[1] * s, v[0] * s + v[1] * c];
    let at = |p: Point, v: Point, k: f64| [p[0] + k * v[0], p[1] + k * v[1]];
    let (way, left, axis) = (turn([1.0, 0.0]), turn([0.0, 1.0]), turn([tilt.sin(), tilt.cos()]));
    let center = at(at(waypoint, way, ahead), left, -offset);
    let pair = [at(center, axis, spacing / 2.0), at(center, axis, -spacing / 2.0)];
    (pair, at(at(center, way, 1.0), axis, -0.25))
}

/// The pair `pair` (its axis `axis`) and the cup's two arms, drawn from the
/// trial's arm stream.
fn cup(paper: &Scenario, pair: [Point; 2], axis: Point, seed: u64) -> Vec<Obstacle> {
    let mut arms = ChaCha8Rng::seed_from_u64(seed ^ ARM_STREAM);
    let forward = [axis[1], -axis[0]];
    let mut cup: Vec<Obstacle> = pair.iter().map(|&p| obstacle(paper, p)).collect();
    for (end, side) in pair.iter().zip([1.0, -1.0]) {
        let back = arms.random_range(U_ARM_BACK);
        let out = side * arms.random_range(U_ARM_OUT);
        let arm = [
            end[0] + out * axis[0] - back * forward[0],
            end[1] + out * axis[1] - back * forward[1],
        ];
        cup.push(obstacle(paper, arm));
    }
    cup
}

fn obstacle(paper: &Scenario, position: Point) -> Obstacle {
    Obstacle { position, radius: paper.obstacles[0].radius }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::scenario::distance;

    #[test]
    fn variants_are_reproducible_and_differ() {
        let p = paper();
        let a = variant(&p, Family::LocalMinima, 1, 3);
        assert_eq!(a, variant(&p, Family::LocalMinima, 1, 3));
        assert_ne!(a, variant(&p, Family::LocalMinima, 1, 4));
        assert_ne!(a, variant(&p, Family::LocalMinima, 2, 3));
    }

    /// The families share every draw but the pair's spacing.
    #[test]
    fn narrow_gaps_widen_the_pair_and_nothing_else() {
        let p = paper();
        for i in 0..100 {
            let (a, b) =
                (variant(&p, Family::LocalMinima, 3, i), variant(&p, Family::NarrowGaps, 3, i));
            assert!(LOCAL_MINIMA_SPACING.contains(&a.params.spacing), "{:?}", a.params);
            assert!(NARROW_GAP_SPACING.contains(&b.params.spacing), "{:?}", b.params);
            assert_eq!((a.kind, a.params.center, a.seed), (b.kind, b.params.center, b.seed));
            if a.kind == VariantKind::Pair {
                let d = |v: &Variant| {
                    swarm_runtime::scenario::distance(
                        v.scenario.obstacles[0].position,
                        v.scenario.obstacles[1].position,
                    )
                };
                assert!((d(&b) - b.params.spacing).abs() < 1e-9);
            }
        }
        assert_eq!("narrow-gaps".parse::<Family>(), Ok(Family::NarrowGaps));
        assert!("head-to-head".parse::<Family>().unwrap_err().contains("head-on"));
    }

    /// A cup is the `local-minima` pair, unchanged, with two arms standing
    /// back towards the robot past its ends; every other draw is shared.
    #[test]
    fn u_shaped_closes_the_pair_into_a_cup() {
        let p = paper();
        let mut cups = 0;
        for i in 0..200 {
            let (a, u) =
                (variant(&p, Family::LocalMinima, 5, i), variant(&p, Family::UShaped, 5, i));
            assert_eq!((a.params, a.seed), (u.params, u.seed));
            if a.kind != VariantKind::Pair {
                assert_eq!((a.kind, &a.scenario), (u.kind, &u.scenario));
                continue;
            }
            cups += 1;
            assert_eq!(u.kind, VariantKind::Cup);
            assert_eq!(u.scenario.obstacles[..2], a.scenario.obstacles[..]);
            assert_eq!(u.scenario.operator.tasks, a.scenario.operator.tasks);
            let c = a.params.center;
            let forward = [a.params.tilt.cos(), -a.params.tilt.sin()];
            for (arm, end) in u.scenario.obstacles[2..].iter().zip(&a.scenario.obstacles) {
                let d = [arm.position[0] - end.position[0], arm.position[1] - end.position[1]];
                let back = -(d[0] * forward[0] + d[1] * forward[1]);
                assert!(U_ARM_BACK.contains(&back), "{back}");
                // Past its end of the pair, not between the two.
                let from_centre = |q: Point| {
                    let v = [q[0] - c[0], q[1] - c[1]];
                    (v[0] * forward[1] - v[1] * forward[0]).abs()
                };
                let out = from_centre(arm.position) - from_centre(end.position);
                assert!(U_ARM_OUT.contains(&out), "{out}");
            }
        }
        assert!(cups > 120, "{cups}");
        assert_eq!("u-shaped".parse::<Family>(), Ok(Family::UShaped));
    }

    /// A two-traps variant is the `local-minima` one with the goal moved on,
    /// the re-timing on and, on a pair, the second pair and its task placed
    /// across the way from the first waypoint to the goal as the first pair
    /// sits across the start's way.
    #[test]
    fn two_traps_add_a_second_pair_across_the_way_from_the_first_rescue() {
        let p = paper();
        let mut pairs = 0;
        for i in 0..200 {
            let (a, t) =
                (variant(&p, Family::LocalMinima, 9, i), variant(&p, Family::TwoTraps, 9, i));
            let (sa, st) = (&a.scenario, &t.scenario);
            assert_eq!(a.params, VariantParams { second_center: None, ..t.params });
            assert_eq!(a.seed, t.seed);
            let (ra, rt) = (sa.robots[0], st.robots[0]);
            assert_eq!((rt.start, rt.goal), (ra.start, [TWO_TRAPS_GOAL_X, ra.goal[1]]));
            assert!(st.hddm.retime_after_intervention && !sa.hddm.retime_after_intervention);
            assert_eq!((st.horizon, st.arena.max[0]), (TWO_TRAPS_HORIZON, TWO_TRAPS_ARENA_X));
            assert_eq!(st.obstacles[..sa.obstacles.len()], sa.obstacles[..]);
            assert_eq!(st.operator.tasks[0].waypoint, sa.operator.tasks[0].waypoint);
            if a.kind != VariantKind::Pair {
                assert_eq!(
                    (t.kind, st.obstacles.len(), st.operator.tasks.len()),
                    (a.kind, sa.obstacles.len(), 1)
                );
                continue;
            }
            pairs += 1;
            assert_eq!(
                (t.kind, st.obstacles.len(), st.operator.tasks.len()),
                (VariantKind::TwoPairs, 4, 2)
            );
            let [w1, w2] = [st.operator.tasks[0].waypoint, st.operator.tasks[1].waypoint];
            assert_eq!(
                st.operator.tasks.iter().map(|t| t.episode).collect::<Vec<_>>(),
                [Some(1), Some(2)]
            );
            // In the frame of the way from w1 to the goal: the second
            // centre's distance along it and off it, as the first's off the
            // start's line.
            let (g, c2) = (rt.goal, t.params.second_center.unwrap());
            let norm = (g[0] - w1[0]).hypot(g[1] - w1[1]);
            let u = [(g[0] - w1[0]) / norm, (g[1] - w1[1]) / norm];
            let d = [c2[0] - w1[0], c2[1] - w1[1]];
            let (ahead, left) = (d[0] * u[0] + d[1] * u[1], -d[0] * u[1] + d[1] * u[0]);
            assert!(SECOND_TRAP_AHEAD.contains(&ahead), "{ahead}");
            assert!((left + a.params.offset).abs() < 1e-9, "{left} vs {}", a.params.offset);
            let [o3, o4] = [st.obstacles[2].position, st.obstacles[3].position];
            assert!((distance(o3, o4) - a.params.spacing).abs() < 1e-9);
            assert!((distance(o3, c2) - distance(o4, c2)).abs() < 1e-9);
            // The second task's waypoint by the first's rule: 1 m on along
            // the way from the centre and 0.25 m back along the pair's axis.
            let (w, tilt) = ([w2[0] - c2[0], w2[1] - c2[1]], a.params.tilt);
            let (on, off) = (w[0] * u[0] + w[1] * u[1], -w[0] * u[1] + w[1] * u[0]);
            assert!((on - (1.0 - 0.25 * tilt.sin())).abs() < 1e-9, "{w2:?}");
            assert!((off + 0.25 * tilt.cos()).abs() < 1e-9, "{w2:?}");
        }
        assert!(pairs > 120, "{pairs}");
        assert_eq!("two-traps".parse::<Family>(), Ok(Family::TwoTraps));
    }

    /// A head-on variant is the `narrow-gaps` draw with the spacing from its
    /// own range, the subject's line through the gap, the peer on the
    /// opposite mission along it meeting the subject at the gap, inter-robot
    /// avoidance on and the sidestep task; a control loses its obstacles.
    #[test]
    fn head_on_adds_a_peer_meeting_the_subject_at_the_gap() {
        let p = paper();
        let mut kinds = [0usize; 2];
        for i in 0..200 {
            let (a, h) =
                (variant(&p, Family::NarrowGaps, 11, i), variant(&p, Family::HeadOn, 11, i));
            let (sa, sh) = (&a.scenario, &h.scenario);
            assert!(HEAD_ON_SPACING.contains(&h.params.spacing), "{:?}", h.params);
            let shared = |v: &Variant| {
                let q = v.params;
                (v.seed, q.center, q.tilt, q.preset_speed, q.design_sigma, q.wind)
            };
            assert_eq!(shared(&a), shared(&h));
            assert_eq!((&sh.control, sh.hddm, sh.wind), (&sa.control, sa.hddm, sa.wind));
            assert_eq!((sa.inter_robot, sh.inter_robot), (None, Some(HEAD_ON_INTER_ROBOT)));
            assert!(HEAD_ON_OFFSET.contains(&h.params.offset), "{:?}", h.params);
            let [me, peer] = [sh.robots[SUBJECT as usize - 1], sh.robots[PEER as usize - 1]];
            assert_eq!(sh.robots.len(), 2);
            let y = h.params.center[1] + h.params.offset;
            assert_eq!(
                (me.start, me.goal),
                ([sa.robots[0].start[0], y], [sa.robots[0].goal[0], y])
            );
            assert_eq!(me.preset_speed, sa.robots[0].preset_speed);
            // Opposite mission along the same line, at the same preset speed,
            // meeting at the gap.
            assert_eq!(Some(peer.start), h.params.peer_start);
            assert_eq!(
                (peer.goal[0], peer.goal[1], peer.preset_speed),
                (me.start[0], peer.start[1], me.preset_speed)
            );
            assert!(HEAD_ON_PEER_LATERAL.contains(&(peer.start[1] - y).abs()));
            let meeting = (peer.start[0] + me.start[0]) / 2.0 - h.params.center[0];
            assert!(HEAD_ON_MEETING.contains(&meeting), "{meeting}");
            // The sidestep: back from the centre, on the side away from the peer.
            let w = sh.operator.tasks[0].waypoint;
            let (c, tilt) = (h.params.center, h.params.tilt);
            let d = [w[0] - c[0], w[1] - c[1]];
            let (ahead, along) =
                (d[0] * tilt.cos() - d[1] * tilt.sin(), d[0] * tilt.sin() + d[1] * tilt.cos());
            assert!((ahead + HEAD_ON_BACK).abs() < 1e-9, "{ahead}");
            assert!((along.abs() - HEAD_ON_SIDESTEP).abs() < 1e-9, "{along}");
            assert!(along * (peer.start[1] - y) <= 0.0, "{along} vs {:?}", peer.start);
            assert_eq!(sh.operator.tasks.len(), 1);
            if a.kind == VariantKind::Pair {
                kinds[0] += 1;
                assert_eq!(h.kind, VariantKind::GapMeeting);
                let gap = distance(sh.obstacles[0].position, sh.obstacles[1].position);
                assert!((gap - h.params.spacing).abs() < 1e-9 && sh.obstacles.len() == 2);
            } else {
                kinds[1] += 1;
                assert_eq!(h.kind, VariantKind::OpenMeeting);
                assert!(sh.obstacles.is_empty() && h.kind.is_control());
            }
        }
        assert!(kinds[0] > 120 && kinds[1] > 25, "{kinds:?}");
        assert_eq!("head-on".parse::<Family>(), Ok(Family::HeadOn));
    }

    #[test]
    fn variants_are_sane() {
        let p = paper();
        let mut kinds = [0usize; 5];
        for i in 0..400 {
            let v = variant(&p, Family::LocalMinima, 7, i);
            let s = &v.scenario;
            assert_eq!(s.robot_count(), 1);
            let r = s.robots[0];
            assert!(s.preset_speed(&r) <= s.control.v_max);
            for q in [r.start, r.goal, s.operator.tasks[0].waypoint] {
                assert!(s.waypoint_problem(q).is_none());
            }
            kinds[v.kind as usize] += 1;
            match v.kind {
                VariantKind::Pair => assert_eq!(s.obstacles.len(), 2),
                VariantKind::Single => {
                    assert_eq!(s.obstacles.len(), 1);
                    assert!(
                        (r.start[1] - s.obstacles[0].position[1]).abs() >= SINGLE_CLEARANCE - 1e-12
                    );
                }
                VariantKind::Empty => assert!(s.obstacles.is_empty()),
                VariantKind::Paper
                | VariantKind::Cup
                | VariantKind::TwoPairs
                | VariantKind::GapMeeting
                | VariantKind::OpenMeeting => unreachable!(),
            }
        }
        assert!(kinds[1] > 250 && kinds[2] > 25 && kinds[3] > 25, "{kinds:?}");
    }

    #[test]
    fn paper_subject_is_robot_2_with_its_task() {
        let p = paper();
        let v = paper_subject(&p);
        assert_eq!(v.scenario.robots, vec![p.robots[1]]);
        assert_eq!(v.scenario.human_task(SUBJECT, 1).unwrap().waypoint, [14.0, 9.0]);
        assert!((v.params.center[1] - 9.25).abs() < 1e-12);
        // The paper's geometry rule gives the paper's waypoint.
        let c = v.params.center;
        assert_eq!([c[0] + 1.0, c[1] - 0.25], [14.0, 9.0]);
    }
}
