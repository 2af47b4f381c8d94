//! Runs a study's trials on worker threads. Workers pull trial numbers from
//! an atomic counter; a trial depends only on the study seed and its number,
//! so the results do not depend on the number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use crate::score::summarize;
use crate::study::{EvalError, Study, StudyConfig, TrialResult};
use crate::trial::run_trial;
use crate::variant;

/// Runs a study on `config.jobs` threads; `progress` gets the fraction of
/// trials done, from the calling thread, about ten times a second.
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
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new(vec![None; n]);
    let first_error: Mutex<Option<EvalError>> = Mutex::new(None);
    let jobs = config.jobs.min(n);
    let running = AtomicUsize::new(jobs);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    let mut v = variant::variant(&paper, config.family, config.seed, i as u32);
                    config.condition.apply(&mut v);
                    match run_trial(&v, i as u32) {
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
            progress(done.load(Ordering::Relaxed) as f64 / n as f64);
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    if let Some(e) = first_error.into_inner().expect("workers joined") {
        return Err(e);
    }
    progress(1.0);
    let trials = results
        .into_inner()
        .expect("workers joined")
        .into_iter()
        .map(|r| r.expect("every trial ran"))
        .collect();
    Ok(summarize(config, trials))
}
