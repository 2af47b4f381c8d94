use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::*;

/// The mixture's density, integrated over time: an independent route to
/// the closed-form CDF (the inverse-Gaussian density is Gaussian in the
/// drift, so its average over `N(m, s2)` is a density in closed form).
fn cdf_by_density(d: f64, m: f64, s2: f64, sigma2: f64, t: f64) -> f64 {
    let density = |u: f64| {
        let v = sigma2 + s2 * u;
        d / (2.0 * PI * u.powi(3) * v).sqrt() * (-(d - m * u).powi(2) / (2.0 * u * v)).exp()
    };
    // Trapezoids in log time from 1e-6 s, where the density vanishes.
    let (lo, hi, n) = ((1e-6f64).ln(), t.ln(), 200_000);
    let h = (hi - lo) / n as f64;
    let f = |k: usize| {
        let u = (lo + k as f64 * h).exp();
        density(u) * u
    };
    h * ((f(0) + f(n)) / 2.0 + (1..n).map(f).sum::<f64>())
}

#[test]
fn the_closed_form_is_the_integral_of_the_mixture_density() {
    // Rising, falling and flat drifts; certain and uncertain; near and far.
    for &(d, m, s2, sigma2) in &[
        (1.0, 0.5, 0.0, 0.04),
        (2.0, 0.3, 0.02, 0.09),
        (0.5, -0.2, 0.05, 0.01),
        (3.0, 0.0, 0.1, 0.25),
        (0.2, 2.0, 0.5, 0.01),
    ] {
        for t in [0.3, 1.0, 5.0, 20.0] {
            let closed = first_passage_cdf(d, m, s2, sigma2, t);
            let integral = cdf_by_density(d, m, s2, sigma2, t);
            assert!(
                (closed - integral).abs() < 1e-6,
                "d {d} m {m} s2 {s2} sigma2 {sigma2} t {t}: {closed} vs {integral}"
            );
        }
    }
}

#[test]
fn a_falling_z_is_a_defective_law_with_no_eta() {
    let mut trend = Trend::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut z = 1.0;
    for k in 0..300 {
        let n: f64 = rng.sample(StandardNormal);
        z += -0.4 * 0.01 + 0.005 * n;
        trend.update(k as f64 * 0.01, z);
    }
    let f = trend.forecast(2.0).unwrap();
    assert!(f.p_within[1] < 0.2, "{f:?}");
    assert!(f.eta.iter().all(|e| e.is_nan()), "{f:?}");
    // Above the threshold: reached now.
    let f = trend.forecast(z - 0.1).unwrap();
    assert_eq!((f.p_within, f.eta), ([1.0; 2], [0.0; 3]));
}

#[test]
fn no_forecast_before_a_second_of_samples_and_none_from_bad_input() {
    let mut trend = Trend::default();
    for k in 0..50 {
        trend.update(k as f64 * 0.01, 0.1);
    }
    assert_eq!(trend.forecast(1.0), None, "half a second");
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e308, -1e308, 5e-324, 0.0] {
        let mut trend = Trend::default();
        for k in 0..300 {
            let z = if k % 7 == 3 { bad } else { 0.01 * k as f64 };
            trend.update(k as f64 * 0.01, z);
            trend.update(k as f64 * 0.01, z); // not newer: ignored
        }
        for threshold in [bad, 1.0, 1e308] {
            if let Some(f) = trend.forecast(threshold) {
                let all = f.p_within.iter().chain(&f.eta);
                assert!(all.clone().all(|x| x.is_nan() || x.is_finite()), "{bad}: {f:?}");
                assert!(f.p_within.iter().all(|p| (0.0..=1.0).contains(p)), "{bad}: {f:?}");
            }
        }
    }
}

/// One synthetic path: forecast after two seconds of samples, then the
/// truth (time from then to the first passage; infinite beyond the horizon).
struct Trial {
    forecast: Forecast,
    passage: f64,
}

/// Paths of known drift and diffusion, drawn from a wide prior so the
/// drift estimate's Gaussian spread is the whole uncertainty about it.
fn synthetic_trials(count: usize) -> Vec<Trial> {
    let mut rng = ChaCha8Rng::seed_from_u64(20_201_216);
    // Far enough that no path crosses in its two seconds of warm-up.
    let (dt, warm_up, threshold): (f64, usize, f64) = (0.01, 200, 20.0);
    (0..count)
        .map(|_| {
            let mu = rng.random_range(-1.0..6.0);
            let sigma: f64 = rng.random_range(0.1..0.5);
            let mut trend = Trend::default();
            let mut z = 0.0;
            trend.update(0.0, z);
            for k in 1..=warm_up {
                let n: f64 = rng.sample(StandardNormal);
                z += mu * dt + sigma * dt.sqrt() * n;
                trend.update(k as f64 * dt, z);
            }
            let forecast = trend.forecast(threshold).unwrap();
            let mut passage = f64::INFINITY;
            for k in 1..=(HORIZON / dt) as usize {
                let n: f64 = rng.sample(StandardNormal);
                let next = z + mu * dt + sigma * dt.sqrt() * n;
                // The continuous path between two samples crosses with the
                // Brownian bridge's probability.
                let bridge =
                    (-2.0 * (threshold - z) * (threshold - next) / (sigma * sigma * dt)).exp();
                // Timed within the step (a fast robot's passages spread
                // over a few steps only): where the chord meets the level,
                // or the step's middle for a crossing between samples.
                if next >= threshold {
                    passage = (k as f64 - 1.0 + (threshold - z) / (next - z)) * dt;
                    break;
                }
                if rng.random::<f64>() < bridge {
                    passage = (k as f64 - 0.5) * dt;
                    break;
                }
                z = next;
            }
            Trial { forecast, passage }
        })
        .collect()
}

/// The 99 % binomial interval of a frequency with probability `p` over `n`.
fn binomial_99(p: f64, n: usize) -> (f64, f64) {
    let half = 2.576 * (p * (1.0 - p) / n as f64).sqrt();
    (p - half, p + half)
}

#[test]
fn on_paths_of_known_drift_the_forecast_is_calibrated() {
    let trials = synthetic_trials(6000);
    // Where the forecast gives every ETA, [p10, p90] holds the passage 80 %
    // of the time and the median splits the passages in half (calibration
    // holds given the forecast, so choosing by it is fair).
    let with_eta: Vec<&Trial> = trials.iter().filter(|tr| !tr.forecast.eta[2].is_nan()).collect();
    assert!(with_eta.len() >= 3000, "{} forecasts with an ETA", with_eta.len());
    let share = |inside: &dyn Fn(&Trial) -> bool| {
        with_eta.iter().filter(|tr| inside(tr)).count() as f64 / with_eta.len() as f64
    };
    let coverage =
        share(&|tr| tr.forecast.eta[0] <= tr.passage && tr.passage <= tr.forecast.eta[2]);
    let (lo, hi) = binomial_99(0.8, with_eta.len());
    eprintln!("{} forecasts with an ETA: [p10, p90] coverage {coverage:.4}", with_eta.len());
    assert!((lo..=hi).contains(&coverage), "[p10, p90] coverage {coverage}, 99 % {lo}..{hi}");
    let below_median = share(&|tr| tr.passage <= tr.forecast.eta[1]);
    let (lo, hi) = binomial_99(0.5, with_eta.len());
    assert!((lo..=hi).contains(&below_median), "below p50 {below_median}, 99 % {lo}..{hi}");
    // P(within H) is the frequency of a passage within H, in each band of
    // what it says.
    for (i, lead) in LEADS.iter().enumerate() {
        for band in [(0.0, 0.1), (0.1, 0.9), (0.9, 1.0 + 1e-9)] {
            let said: Vec<&Trial> = trials
                .iter()
                .filter(|tr| (band.0..band.1).contains(&tr.forecast.p_within[i]))
                .collect();
            assert!(said.len() >= 250, "band {band:?} within {lead} s: {} trials", said.len());
            let mean =
                said.iter().map(|tr| tr.forecast.p_within[i]).sum::<f64>() / said.len() as f64;
            let hits = said.iter().filter(|tr| tr.passage <= *lead).count();
            let freq = hits as f64 / said.len() as f64;
            let (lo, hi) = binomial_99(mean, said.len());
            eprintln!(
                "within {lead} s, said {band:?}: {} trials, mean {mean:.3}, happened {freq:.3}",
                said.len()
            );
            assert!(
                (lo..=hi).contains(&freq),
                "within {lead} s, band {band:?}: said {mean:.3}, happened {freq:.3} ({lo:.3}..{hi:.3})"
            );
        }
    }
}
