//! `swarm eval`: a Monte-Carlo study of the triggers on randomized variants
//! of the paper scenario.
//!
//! Per trial ([`run_trial`]):
//! 1. **Ground truth** from the no-intervention counterfactual (`--trigger
//!    none`), judged with hindsight and independent of every trigger's rule
//!    ([`GroundTruth`]). A *trap*: the counterfactual does not reach the
//!    goal; its onset is the capture time, the first time the subject is
//!    within the capture radius of its rest point (its mean position over the
//!    last [`REST_WINDOW`]; the radius is [`ONSET_RADIUS`] or
//!    [`JITTER_FACTOR`] times the position jitter there, whichever is
//!    larger). A second event, *needs help* at a lateness `L` of
//!    [`NEEDS_HELP_LATENESS`] (declared: 5 s; swept: 2, 5, 10 s): a trap, or
//!    a counterfactual arriving more than `L` later than the same robot's
//!    no-intervention run without obstacles; its onset is the capture, or the
//!    time the subject is `L` behind that run if earlier. In family
//!    `head-on` (the subject meeting a scripted peer) the trap *is* needs
//!    help at 5 s, both judged by pace against the subject alone (no
//!    obstacles, no peer): it fails or arrives more than `L` late, from
//!    the first time its progress along its line is below the reference's
//!    `L` earlier ([`GroundTruth::judged_by_pace`]); a creeping deadlock
//!    has no meaningful capture time.
//! 2. **Each trigger** of [`TRIGGERS`] with the scripted operator: `hddm` (no
//!    decision noise), `hddm-lag` (no noise; Z accumulates the signed lag
//!    along the path instead of the distance to the preset),
//!    `hddm-0.1` and `hddm-0.5` (the random-walk noise model
//!    of the decision information: Z gains a Wiener increment
//!    `sigma_noise * dW` each step, `sigma_noise` 0.1 and 0.5), and
//!    `baseline`. Only the first episode is judged against each event
//!    ([`judge`]): a true positive on a trial with the event (its delay
//!    `on - onset` signed), a false positive on one without, a miss if there
//!    is none; later episodes are nuisance alarms.
//! 3. **Sweeps** for the speed-accuracy trade-off, each trigger run again
//!    with the operator and judged the same way against the trap: the HDDM threshold scaled by
//!    [`THRESHOLD_FACTORS`] of the designed zeta, and the baseline's dwell
//!    time over [`DWELLS`]; the scenario's own setting is the table's run.
//!    The threshold is always *designed* (the station has no override): a
//!    factor is reached by solving for the error cost `c2` whose Bayes-risk
//!    optimum is the scaled zeta, which is what moving along the trade-off
//!    means.
//! 4. **The second trap** (family `two-traps`, the preset re-timed after
//!    each rescue): a second no-intervention counterfactual from the first
//!    task's waypoint gives its truth ([`second_truth`]); each trigger's run
//!    that completed the first trap's task is judged by its first alarm after
//!    that rescue against the rescue's end plus that counterfactual's onset
//!    ([`judge_second_trap`]). The first trap is step 2's verdict.
//!
//! 5. **The rule grid** ([`rules`]): every rule family's first alarm over
//!    its grid, read off the counterfactual alone (up to the first alarm the
//!    closed-loop run is the counterfactual, so this scores the whole grid
//!    with one run). Once every trial has run, each family's operating point
//!    at 5 % false alarms, chosen on the design trials, runs closed loop
//!    with the scripted operator on the report trials
//!    ([`run_operating_points`]): the station runs the same rule
//!    (`[baseline] speed`, `--trigger cusum-lag`, a designed threshold) on
//!    the same seen positions, so its first alarm is the grid's, and the run
//!    adds what only a closed loop shows: nuisance alarms, completion,
//!    robot-time lost.
//!
//! Every simulation is [`swarm_sim::lockstep::simulate`] itself, the oracle. Trials run
//! on `jobs` threads ([`runner`]); a trial depends only on the study seed and
//! its number, so results do not depend on `jobs`. Scoring and rates:
//! [`score`]; files written: [`report`].

pub mod forecast;
pub mod inference;
pub mod plots;
pub mod report;
pub mod rules;
pub mod runner;
pub mod score;
pub mod study;
pub mod trial;
pub mod variant;

pub use inference::percentile;
pub use report::{markdown_table, rules_table, trials_csv, write_outputs};
pub use runner::{Study, run_study};
pub use score::{judge, rate_intervals, rates, summarize};
pub use study::{
    Condition, DWELLS, EvalError, EvalReport, EventRates, GroundTruth, JITTER_FACTOR,
    LatenessRates, NEEDS_HELP_LATENESS, NeedsHelpCount, ONSET_RADIUS, Outcome, REST_WINDOW,
    RateIntervals, ReactionTime, SCHEMA_VERSION, SecondTrapSummary, StudyConfig, SweepCurve,
    SweepPoint, THRESHOLD_FACTORS, TRIGGERS, TrialResult, TriggerSpec, TriggerSummary,
    TriggerTrial, Verdict,
};
pub use trial::{
    TrackRecorder, c2_for_threshold, judge_second_trap, run_operating_points, run_trial,
    second_truth,
};
pub use variant::{Family, SUBJECT, Variant, VariantKind};
