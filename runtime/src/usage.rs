//! What this process has used so far: CPU time of all its threads and its
//! peak resident memory, from `getrusage(RUSAGE_SELF)`.
//!
//! Every role reports these at exit (agents, station, recorder, bridge), so
//! a benchmark can put each process's cost beside the others' from the run
//! folder alone. All threads count: a bridge does its work on zenoh's
//! threads, not its main one. Neither call allocates or fails: an
//! unreadable figure is `NaN` (CPU) or 0 (memory), which reports show as
//! unknown rather than as free.
//!
//! ```
//! let before = swarm_runtime::usage::cpu_seconds();
//! let mut x = 0u64;
//! for i in 0..1_000_000u64 { x = x.wrapping_add(i * i); }
//! std::hint::black_box(x);
//! assert!(swarm_runtime::usage::cpu_seconds() >= before);
//! assert!(swarm_runtime::usage::peak_rss_kb() > 0);
//! ```

use nix::sys::resource::{UsageWho, getrusage};

/// CPU time (user + system) all threads of this process have used (s).
pub fn cpu_seconds() -> f64 {
    getrusage(UsageWho::RUSAGE_SELF).map_or(f64::NAN, |u| {
        let s = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
        s(u.user_time()) + s(u.system_time())
    })
}

/// Peak resident set size of this process (KiB); 0 if unknown.
pub fn peak_rss_kb() -> u64 {
    getrusage(UsageWho::RUSAGE_SELF).map_or(0, |u| u64::try_from(u.max_rss()).unwrap_or(0))
}
