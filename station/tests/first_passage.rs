//! The decision accumulator alone, against the first-passage laws of a
//! drifted Brownian motion (closed-form oracles independent of the code), by
//! seeded Monte Carlo.
//!
//! A constant-rate position error `p~(t) = mu t` fed to an accumulator with
//! decision noise `s` makes `Z` a diffusion `dZ = mu dt + s dW` from 0; the
//! trigger level `d` is then a single absorbing barrier:
//! - passage time: inverse Gaussian, mean `d/mu`, variance `d s^2/mu^3`;
//! - hit by horizon `T`: `Phi((mu T - d)/(s sqrt T)) + e^{2 mu d/s^2} Phi((-d - mu T)/(s sqrt T))`.
//!
//! Tolerances are four standard errors of the estimate. Plain Euler sampling
//! would fail them: it overshoots the mean passage time by about
//! `0.58 s sqrt(dt)/mu` (0.03 s here) and misses hits between samples.

use swarm_station::hddm::DecisionAccumulator;

const DT: f64 = 0.01;

/// Passage time of one path, or `None` if it did not reach `level` by `horizon`.
fn passage(seed: u64, mu: f64, s: f64, level: f64, horizon: f64) -> Option<f64> {
    let mut acc = DecisionAccumulator::new(s, seed);
    acc.update(0.0, 0.0)?;
    let steps = (horizon / DT).round() as u64;
    (1..=steps).find_map(|k| {
        let t = k as f64 * DT;
        let ev = acc.update(t, mu * t).expect("fresh sample");
        // The crossing lies inside the last interval: report its midpoint.
        acc.crossed_up(&ev, level).then_some(t - DT / 2.0)
    })
}

fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

#[test]
fn passage_time_is_inverse_gaussian() {
    let (mu, s, d) = (2.0, 1.0, 1.0);
    let n = 20_000;
    let times: Vec<f64> =
        (0..n).map(|seed| passage(seed, mu, s, d, 8.0).expect("P(miss by 8 s) ~ e^-16")).collect();
    let mean = times.iter().sum::<f64>() / n as f64;
    let var = times.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let (mean_exact, var_exact) = (d / mu, d * s * s / mu.powi(3));
    let se = (var_exact / n as f64).sqrt();
    assert!((mean - mean_exact).abs() < 4.0 * se, "mean {mean} vs {mean_exact} (se {se})");
    // Var of the sample variance for IG: use a generous 10% band.
    assert!((var - var_exact).abs() < 0.1 * var_exact, "var {var} vs {var_exact}");
}

#[test]
fn hit_probability_matches_closed_form() {
    let n = 20_000u64;
    for (mu, s, d, horizon) in [(-0.5, 1.0, 1.0, 4.0), (0.5, 0.8, 2.0, 3.0)] {
        let hits = (0..n)
            .filter(|&seed| passage(1_000_000 + seed, mu, s, d, horizon).is_some())
            .count() as f64;
        let p = hits / n as f64;
        let st = s * horizon.sqrt();
        let exact = phi((mu * horizon - d) / st)
            + (2.0 * mu * d / (s * s)).exp() * phi((-d - mu * horizon) / st);
        let se = (exact * (1.0 - exact) / n as f64).sqrt();
        assert!((p - exact).abs() < 4.0 * se, "mu {mu}: P {p} vs {exact} (se {se})");
    }
}

#[test]
fn different_seeds_give_different_paths() {
    let a = passage(1, 2.0, 1.0, 1.0, 8.0);
    let b = passage(2, 2.0, 1.0, 1.0, 8.0);
    assert_ne!(a, b);
    assert_eq!(a, passage(1, 2.0, 1.0, 1.0, 8.0));
}
