//! Runs a study's trials on worker threads, in two passes: every trial
//! ([`run_trial`]), then the report trials closed loop at each rule
//! family's 5 % operating point, chosen on the design trials of the first
//! pass ([`run_operating_points`]). Workers pull work numbers from an
//! atomic counter; a trial depends only on the study seed and its number,
//! so the results do not depend on the number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use crate::rules::{
    RuleReport, closed_loop_points, is_design, summarize_closed_loop, summarize_rules,
};
use crate::score::summarize;
use crate::study::{EvalError, EvalReport, StudyConfig, SweepCurve, TrialResult};
use crate::trial::{run_operating_points, run_trial};
use crate::variant;

/// How much of the progress bar one trial of the first pass fills against
/// one closed-loop pass of the second (about 30 runs against 8).
const TRIAL_WEIGHT: usize = 4;

/// A finished study.
#[derive(Debug, Clone)]
pub struct Study {
    /// The table (`eval.json`).
    pub report: EvalReport,
    /// The trade-off curves (`sweep.json`).
    pub sweeps: Vec<SweepCurve>,
    /// The rule grid (`rules.json`).
    pub rules: RuleReport,
    /// Every trial, in trial order.
    pub trials: Vec<TrialResult>,
}

/// Runs a study on `config.jobs` threads; `progress` gets the fraction of
/// the work done, from the calling thread, about ten times a second.
pub fn run_study(config: &StudyConfig, progress: &mut dyn FnMut(f64)) -> Result<Study, EvalError> {
    if config.trials == 0 {
        return Err(EvalError::BadInput("--trials must be at least 1".into()));
    }
    if config.jobs == 0 {
        return Err(EvalError::BadInput("--jobs must be at least 1".into()));
    }
    if let Some(problem) = config.condition.problem() {
        return Err(EvalError::BadInput(problem));
    }
    let paper = variant::paper();
    let n = config.trials as usize;
    let variant_of = |i: usize| {
        let mut v = variant::variant(&paper, config.family, config.seed, i as u32);
        config.condition.apply(&mut v);
        v
    };
    let report: Vec<usize> = (0..n).filter(|&i| !is_design(i as u32)).collect();
    let total = (n * TRIAL_WEIGHT + report.len()) as f64;
    let mut trials = parallel(
        n,
        config.jobs,
        &mut |done| progress((done * TRIAL_WEIGHT) as f64 / total),
        |i| run_trial(&variant_of(i), i as u32),
    )?;
    let mut rules = summarize_rules(&trials, config.seed);
    let points = closed_loop_points(&rules);
    let operating = parallel(
        report.len(),
        config.jobs,
        &mut |done| progress((n * TRIAL_WEIGHT + done) as f64 / total),
        |k| run_operating_points(&variant_of(report[k]), &trials[report[k]], &points),
    )?;
    for (k, runs) in report.iter().zip(operating) {
        trials[*k].operating = runs;
    }
    summarize_closed_loop(&mut rules, &trials, config.seed);
    progress(1.0);
    let (report, sweeps) = summarize(config, &trials);
    Ok(Study { report, sweeps, rules, trials })
}

/// `work(0..n)` on `jobs` threads, in order; `done` gets the count finished
/// about ten times a second. The first error stops the workers and is
/// returned.
fn parallel<T: Send>(
    n: usize,
    jobs: usize,
    done_count: &mut dyn FnMut(usize),
    work: impl Fn(usize) -> Result<T, EvalError> + Sync,
) -> Result<Vec<T>, EvalError> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let first_error: Mutex<Option<EvalError>> = Mutex::new(None);
    let jobs = jobs.min(n);
    let running = AtomicUsize::new(jobs);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    match work(i) {
                        Ok(r) => results.lock().expect("no worker panics holding it")[i] = Some(r),
                        Err(e) => {
                            failed.store(true, Ordering::Relaxed);
                            first_error
                                .lock()
                                .expect("no worker panics holding it")
                                .get_or_insert(e);
                        }
                    }
                    done.fetch_add(1, Ordering::Relaxed);
                }
                running.fetch_sub(1, Ordering::Release);
            });
        }
        while running.load(Ordering::Acquire) > 0 {
            done_count(done.load(Ordering::Relaxed));
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    if let Some(e) = first_error.into_inner().expect("workers joined") {
        return Err(e);
    }
    Ok(results
        .into_inner()
        .expect("workers joined")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect())
}
