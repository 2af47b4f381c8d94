//! The trials of a study: randomized one-robot variants of the paper
//! scenario (its local minimum between two obstacles,
//! with never-stuck controls), built in memory.
//!
//! Every variant keeps one robot, the subject (robot 1 of the variant), built
//! from the paper's robot 2 and its obstacle pair. The paper has no
//! inter-robot avoidance and its robots 1 and 3 never come near robot 2's
//! obstacles, so robot 2 alone behaves exactly as it does among the three
//! (`paper_subject` checks this in the tests); one robot per trial is three
//! times cheaper and leaves no doubt whose episode is whose.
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
use swarm_runtime::scenario::{HumanTaskConfig, Obstacle, Point, Scenario, WindConfig};

/// The paper scenario's text, embedded so `swarm eval` needs no file.
pub const PAPER_TOML: &str = include_str!("../../deploy/scenarios/paper.toml");

/// The robot id of the subject in every variant.
pub const SUBJECT: u32 = 1;

/// The paper's robot that variants are built from.
pub const PAPER_ROBOT: u32 = 2;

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
}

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
        }
    }

    /// The pair's spacing range (m).
    fn spacing(self) -> std::ops::Range<f64> {
        match self {
            Self::LocalMinima | Self::UShaped => LOCAL_MINIMA_SPACING,
            Self::NarrowGaps => NARROW_GAP_SPACING,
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
            other => Err(format!(
                "unknown family `{other}`: the families are local-minima, narrow-gaps and u-shaped"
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
}

impl VariantKind {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Pair => "pair",
            Self::Cup => "cup",
            Self::Single => "single",
            Self::Empty => "empty",
        }
    }

    /// Whether the kind is a control built never to be stuck.
    pub fn is_control(self) -> bool {
        matches!(self, Self::Single | Self::Empty)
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
}

/// One trial's scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// What kind of field it is.
    pub kind: VariantKind,
    /// The one-robot scenario (the subject is robot [`SUBJECT`]).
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
        // A draw whose waypoint or start is unusable is redrawn (rare).
        if let Some(v) = obstacle_pair(paper, family, &mut rng) {
            return v;
        }
    }
}

fn obstacle_pair(paper: &Scenario, family: Family, rng: &mut ChaCha8Rng) -> Option<Variant> {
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
        VariantKind::Empty | VariantKind::Paper | VariantKind::Cup => Vec::new(),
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
    let usable =
        [robot.start, robot.goal, waypoint].iter().all(|&p| s.waypoint_problem(p).is_none());
    usable.then_some(Variant {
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
        },
        seed,
    })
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
        assert!("two-traps".parse::<Family>().unwrap_err().contains("u-shaped"));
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
                VariantKind::Paper | VariantKind::Cup => unreachable!(),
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
