//! `swarm eval`: a Monte-Carlo study of the triggers on randomized variants
//! of the paper scenario.
//!
//! Per trial ([`run_trial`]):
//! 1. **Ground truth** from the no-intervention counterfactual (`--trigger
//!    none`), judged with hindsight and independent of every trigger's rule
//!    ([`GroundTruth`]): a subject that reaches its goal is never stuck;
//!    otherwise it is stuck from the *onset*, the first time it comes within
//!    [`ONSET_RADIUS`] of the point where it finally rests, to the end.
//! 2. **Each trigger** of [`TRIGGERS`] with the scripted operator: `hddm` (no
//!    decision noise), `hddm-0.1` and `hddm-0.5` (the random-walk noise model
//!    of the decision information: Z gains a Wiener increment
//!    `sigma_noise * dW` each step, `sigma_noise` 0.1 and 0.5), and `baseline`. An episode
//!    is a *false alarm* on a never-stuck trial, or when it opens before the
//!    onset; the first episode at or after the onset is the *detection*, its
//!    delay `on - onset` ([`judge`]).
//! 3. **Sweeps** for the speed-accuracy trade-off, each trigger run again
//!    with the operator and judged the same way: the HDDM threshold scaled by
//!    [`THRESHOLD_FACTORS`] of the designed zeta, and the baseline's dwell
//!    time over [`DWELLS`]; the scenario's own setting is the table's run.
//!    The threshold is always *designed* (the station has no override): a
//!    factor is reached by solving for the error cost `c2` whose Bayes-risk
//!    optimum is the scaled zeta, which is what moving along the trade-off
//!    means.
//!
//! Every simulation is [`swarm_sim::lockstep::simulate`] itself, the oracle. Trials run
//! on `jobs` threads ([`runner`]); a trial depends only on the study seed and
//! its number, so results do not depend on `jobs`. Scoring and rates:
//! [`score`]; files written: [`report`].

pub mod plots;
pub mod report;
pub mod runner;
pub mod score;
pub mod study;
pub mod trial;
pub mod variant;

pub use report::{markdown_table, trials_csv, write_outputs};
pub use runner::run_study;
pub use score::{judge, percentile, summarize};
pub use study::{
    DWELLS, EvalError, EvalReport, GroundTruth, ONSET_RADIUS, Study, StudyConfig, SweepCurve,
    SweepPoint, THRESHOLD_FACTORS, TRIGGERS, TrialResult, TriggerSpec, TriggerSummary,
    TriggerTrial, Verdict,
};
pub use trial::{TrackRecorder, c2_for_threshold, run_trial};
pub use variant::{Family, SUBJECT, Variant, VariantKind};
