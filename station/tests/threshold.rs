//! Tests of the Bayes-risk threshold (`swarm_station::threshold`) against
//! independent oracles: the two-barrier first-passage formulas evaluated with
//! mpmath (fixtures written by `scripts/ddm_fixture.py`), finite differences,
//! the `x0 = 0` optimality condition `sinh(2 th) + 2 th = C a`, known optima
//! of the paper's designs computed independently, and a dense brute-force
//! scan of `dB/dzt`.

use swarm_station::threshold::{NormalizedDdm, ThresholdDesign, ThresholdError, ThresholdSolution};

const TWO_BARRIER: &str = include_str!("fixtures/ddm_two_barrier.csv");
const OPTIMA: &str = include_str!("fixtures/bayes_optima.csv");

/// Data rows of a fixture CSV (comments and the header dropped), as columns
/// of f64 parsed from the decimal strings.
fn rows(csv: &str) -> Vec<Vec<f64>> {
    csv.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| l.split(',').map(|v| v.trim().parse::<f64>().unwrap()).collect())
        .collect()
}

fn ddm(a: f64, xt: f64, cost_ratio: f64) -> NormalizedDdm {
    NormalizedDdm { a, xt, cost_ratio, c1: 1.0 }
}

fn design(drift: f64, sigma: f64, c1: f64, c2: f64, p0: f64) -> ThresholdDesign {
    ThresholdDesign { drift, sigma, c1, c2, p0 }
}

/// `|got - want| <= 1e-12` and `<= 1e-9 |want|` (both).
fn assert_close(what: &str, got: f64, want: f64, row: &[f64]) {
    let err = (got - want).abs();
    assert!(
        got.is_finite() && err <= 1e-12 && err <= 1e-9 * want.abs(),
        "{what}: got {got:e}, oracle {want:e} (abs err {err:e}, rel {:e}) at (A, c, x0, z) = {row:?}",
        err / want.abs()
    );
}

#[test]
fn error_rate_and_decision_time_match_the_two_barrier_oracle() {
    let rows = rows(TWO_BARRIER);
    // The fixture must cover what this test claims to cover.
    assert!(rows.len() > 500, "fixture has only {} rows", rows.len());
    let tiny = rows.iter().filter(|r| r[4] > 0.0 && r[4] < 1e-30).count();
    let min_er = rows.iter().map(|r| r[4]).filter(|&e| e > 0.0).fold(1.0, f64::min);
    assert!(tiny >= 50 && min_er < 1e-200, "{tiny} rows below 1e-30, min {min_er:e}");
    assert!(rows.iter().any(|r| r[2] == 0.0) && rows.iter().any(|r| r[2] == r[3]));

    for row in &rows {
        let &[drift, c, x0, z, er, dt, ..] = row.as_slice() else {
            panic!("bad row {row:?}");
        };
        let m = ddm((drift / c).powi(2), x0 / drift, 1.0);
        let zt = z / drift;
        assert_close("ER", m.error_rate(zt), er, row);
        assert_close("DT", m.decision_time(zt), dt, row);
    }
}

#[test]
fn derivatives_match_the_two_barrier_oracle() {
    // Including zt = xt exactly and zt - xt = 2^-20 z, where the finite
    // differences below cannot reach.
    for row in &rows(TWO_BARRIER) {
        let &[drift, c, x0, z, _, _, d_er, d_dt] = row.as_slice() else {
            panic!("bad row {row:?}");
        };
        let m = ddm((drift / c).powi(2), x0 / drift, 1.0);
        let zt = z / drift;
        // The fixture differentiates in z = drift * zt.
        let (d_er, d_dt) = (d_er * drift, d_dt * drift);
        let got = m.d_error_rate(zt);
        let rel = (got - d_er).abs() / d_er.abs();
        assert!(got == d_er || rel <= 1e-12, "dER {got:e} vs {d_er:e} (rel {rel:e}) at {row:?}");
        // dDT loses ~ eps / (a (zt + xt)) relative when the drift is
        // negligible over the interval (module doc); 4x margin.
        let got = m.d_decision_time(zt);
        let rel = (got - d_dt).abs() / d_dt.abs();
        let allowed = 1e-12 + 4.0 * f64::EPSILON / (m.a * (zt + m.xt)).min(1.0);
        assert!(
            got == d_dt || rel <= allowed.min(1e-9),
            "dDT {got:e} vs {d_dt:e} (rel {rel:e}) at {row:?}"
        );
    }
}

/// Five-point central difference, `O(h^4)`.
fn central(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    (f(x - 2.0 * h) - 8.0 * f(x - h) + 8.0 * f(x + h) - f(x + 2.0 * h)) / (12.0 * h)
}

type Eval = fn(&NormalizedDdm, f64) -> f64;

#[test]
fn derivatives_match_finite_differences() {
    let eps = f64::EPSILON;
    let mut checked = 0;
    for &a in &[1e-3, 0.1, 1.0 / 1.44, 1.0, 5.0, 50.0] {
        for &xt in &[0.0, 0.001, 0.05, 0.5, 2.0] {
            for &d in &[1e-4_f64, 1e-2, 0.1, 0.5, 1.0, 3.0, 10.0] {
                for &cost in &[10.0, 60.0] {
                    let m = ddm(a, xt, cost);
                    // The functions vary on the scale min(d, 1/(2a)). A
                    // power-of-two step and a point on its lattice make the
                    // stencil's abscissas exact.
                    let h = (1e-3 * d.min(0.5 / a)).log2().floor().exp2();
                    let zt = ((xt + d) / h).round() * h;
                    // Rounding noise of the finite difference, 1.5 |error of
                    // f| / h with a 10x margin: ER is relatively accurate to
                    // ~ eps (1 + 2a (zt + xt)), DT absolutely to ~ eps (zt - xt).
                    let noise_er = 15.0 * eps * m.error_rate(zt) * (1.0 + 2.0 * a * (zt + xt)) / h;
                    let noise_dt = 30.0 * eps * (m.decision_time(zt) + (zt - xt)) / h;
                    let cases: [(&str, Eval, Eval, f64); 3] = [
                        ("dER", NormalizedDdm::error_rate, NormalizedDdm::d_error_rate, noise_er),
                        (
                            "dDT",
                            NormalizedDdm::decision_time,
                            NormalizedDdm::d_decision_time,
                            noise_dt,
                        ),
                        (
                            "dB",
                            NormalizedDdm::bayes_risk,
                            NormalizedDdm::d_bayes_risk,
                            noise_dt + cost * noise_er,
                        ),
                    ];
                    for (what, f, df, noise) in cases {
                        let an = df(&m, zt);
                        let fd = central(|x| f(&m, x), zt, h);
                        // 1e-6 relative, or, where the derivative passes
                        // through zero or is tiny, 1e-6 of min(1, 1e-2 |f| /
                        // scale); plus the finite difference's own noise.
                        let scale = h * 1e3;
                        let floor = (f(&m, zt).abs() / scale).min(1.0) * 1e-2;
                        let tol = 1e-6 * an.abs().max(floor) + noise;
                        assert!(
                            an.is_finite() && (fd - an).abs() <= tol,
                            "{what}: analytic {an:e}, finite difference {fd:e} (tol {tol:e}) at a={a} xt={xt} zt={zt} C={cost}"
                        );
                        // The check is not vacuous: tol stays well below |an|
                        // wherever the derivative is not near a zero.
                        if an.abs() > floor {
                            assert!(tol <= 1e-4 * an.abs(), "{what}: loose tol {tol:e} vs {an:e}");
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert_eq!(checked, 6 * 5 * 7 * 2 * 3);
}

#[test]
fn x0_zero_optimum_satisfies_sinh_condition() {
    for &drift in &[1.0, 0.7] {
        for &sigma in &[0.3, 1.0, 1.2, 3.0] {
            for &cost in &[0.1, 1.0, 10.0, 60.0, 1e4] {
                let d = design(drift, sigma, 1.0, cost, 0.0);
                let sol = d.solve().unwrap();
                let a = d.normalized().unwrap().a;
                let th = a * sol.threshold / drift;
                let lhs = (2.0 * th).sinh() + 2.0 * th;
                let rel = (lhs - cost * a).abs() / (cost * a);
                assert!(
                    rel <= 1e-10,
                    "sinh(2th)+2th = {lhs} vs C a = {} (rel {rel:e}) for drift {drift} sigma {sigma} C {cost}",
                    cost * a
                );
            }
        }
    }
}

#[test]
fn known_values() {
    let s = design(1.0, 1.0, 1.0, 10.0, 0.0).solve().unwrap();
    assert_eq!(format!("{:.4}", s.threshold), "1.3437", "{s:?}");
    let s = design(1.0, 1.2, 1.0, 50.0, 0.0).solve().unwrap();
    assert_eq!(format!("{:.3}", s.threshold), "2.963", "{s:?}");
    let s = design(1.0, 1.2, 1.0, 60.0, 0.1).solve().unwrap();
    assert_eq!(format!("{:.3}", s.threshold), "3.002", "{s:?}");
}

#[test]
fn optima_match_the_mpmath_fixture() {
    let rows = rows(OPTIMA);
    assert!(rows.len() >= 8);
    for row in &rows {
        let &[drift, sigma, c1, c2, p0, zeta, risk] = row.as_slice() else {
            panic!("bad row {row:?}");
        };
        let s: ThresholdSolution = design(drift, sigma, c1, c2, p0).solve().unwrap();
        // The optimum is a root of dB, whose accuracy is limited by the
        // rounding of dB itself: ~1e-14 relative here.
        let rel = (s.threshold - zeta).abs() / zeta;
        assert!(rel <= 1e-12, "zeta {} vs {zeta} (rel {rel:e}) for {row:?}", s.threshold);
        let rel = (s.bayes_risk - risk).abs() / risk;
        assert!(rel <= 1e-13, "B {} vs {risk} (rel {rel:e}) for {row:?}", s.bayes_risk);
        let m = design(drift, sigma, c1, c2, p0).normalized().unwrap();
        let zt = s.threshold / drift;
        assert!((s.error_rate - m.error_rate(zt)).abs() <= 1e-13 * s.error_rate);
        assert!((s.decision_time - m.decision_time(zt)).abs() <= 1e-14 * s.decision_time);
        assert!((s.bayes_risk - c1 * s.decision_time - c2 * s.error_rate).abs() <= 1e-14 * risk);
    }
}

#[test]
fn optimum_is_a_strict_local_minimum_with_a_sign_change() {
    for &(sigma, cost, p0) in
        &[(1.0, 10.0, 0.0), (1.2, 50.0, 0.0), (1.2, 60.0, 0.1), (0.5, 50.0, 0.1), (2.0, 1e3, 1.0)]
    {
        let d = design(1.0, sigma, 1.0, cost, p0);
        let m = d.normalized().unwrap();
        let zt = d.solve().unwrap().threshold;
        let b = m.bayes_risk(zt);
        let h = 1e-4 * (zt - m.xt);
        assert!(m.bayes_risk(zt - h) > b && m.bayes_risk(zt + h) > b, "not a minimum at {zt}");
        assert!(m.d_bayes_risk(zt - h) < 0.0 && m.d_bayes_risk(zt + h) > 0.0);
        assert!(m.d_bayes_risk(zt).abs() <= 1e-12 * (1.0 + cost), "dB = {}", m.d_bayes_risk(zt));
        // With x0 > 0 the boundary is lower still: the optimum is interior.
        if p0 > 0.0 {
            assert!(m.bayes_risk(m.xt + 1e-9) < b);
        }
    }
}

/// Every interior local minimum of B on a dense grid (`- -> +` sign changes
/// of dB refined by bisection), as `(zt, B)`.
fn brute_force_minima(m: &NormalizedDdm, hi: f64) -> Vec<(f64, f64)> {
    const N: usize = 20_000;
    let mut out = Vec::new();
    let at = |i: usize| {
        // Half of the points log-spaced from 1e-12 hi, half linear.
        let t = i as f64 / N as f64;
        if i < N / 2 {
            m.xt + hi * 10f64.powf(-12.0 * (1.0 - 2.0 * t))
        } else {
            m.xt + hi * (2.0 * t - 1.0).max(1e-12)
        }
    };
    let mut grid: Vec<f64> = (0..=N).map(at).collect();
    grid.sort_by(f64::total_cmp);
    for w in grid.windows(2) {
        let (mut lo, mut up) = (w[0], w[1]);
        if m.d_bayes_risk(lo) < 0.0 && m.d_bayes_risk(up) >= 0.0 {
            for _ in 0..200 {
                let mid = 0.5 * (lo + up);
                if mid <= lo || mid >= up {
                    break;
                }
                if m.d_bayes_risk(mid) < 0.0 { lo = mid } else { up = mid }
            }
            out.push((up, m.bayes_risk(up)));
        }
    }
    out
}

#[test]
fn solver_agrees_with_a_dense_scan() {
    let (mut found, mut none) = (0, 0);
    for &drift in &[1.0, 3.0] {
        for &sigma in &[0.3, 0.7, 1.2, 2.0, 5.0] {
            for &cost in &[0.5, 2.0, 10.0, 60.0, 1e3] {
                for &p0 in &[0.0, 0.01, 0.1, 0.5, 2.0] {
                    let d = design(drift, sigma, 1.0, cost, p0);
                    let m = d.normalized().unwrap();
                    // Far beyond any plausible optimum: 20 x the x0 = 0 bound.
                    let hi = 20.0 * (cost * m.a).asinh() / (2.0 * m.a);
                    let minima = brute_force_minima(&m, hi);
                    let best = minima.iter().copied().min_by(|x, y| x.1.total_cmp(&y.1));
                    match (d.solve(), best) {
                        (Ok(s), Some((zt, _))) => {
                            let got = s.threshold / drift;
                            assert!(
                                (got - zt).abs() <= 1e-9 * zt,
                                "solver {got} vs scan {zt} ({minima:?}) for {d:?}"
                            );
                            found += 1;
                        }
                        (Err(ThresholdError::NoInteriorOptimum { .. }), None) => none += 1,
                        (got, scan) => panic!("solver {got:?} vs scan {scan:?} for {d:?}"),
                    }
                }
            }
        }
    }
    // Both outcomes must actually occur in this grid.
    assert!(found >= 100 && none >= 10, "found {found}, none {none}");
}

#[test]
fn solver_finds_minima_next_to_the_fold() {
    // Near the critical cost ratio C_c a local maximum and the minimum of B
    // merge (a fold), so both sign changes of dB crowd into one grid cell.
    for &(sigma, p0) in &[(1.0, 0.1), (1.2, 0.1), (0.5, 0.3), (2.0, 1.0), (1.0, 0.01)] {
        let has_min = |cost: f64| {
            let m = design(1.0, sigma, 1.0, cost, p0).normalized().unwrap();
            let hi = 20.0 * (cost * m.a).asinh() / (2.0 * m.a);
            !brute_force_minima(&m, hi).is_empty()
        };
        // Bisect log C for the scan's critical ratio.
        let (mut lo, mut hi) = (1e-2_f64, 1e4_f64);
        assert!(!has_min(lo) && has_min(hi));
        for _ in 0..40 {
            let mid = (lo * hi).sqrt();
            if has_min(mid) { hi = mid } else { lo = mid }
        }
        for delta in [1e-2, 1e-3, 1e-4] {
            let d = design(1.0, sigma, 1.0, hi * (1.0 + delta), p0);
            let m = d.normalized().unwrap();
            let scan = brute_force_minima(&m, 20.0 * (d.c2 * m.a).asinh() / (2.0 * m.a));
            let zt = scan.iter().copied().min_by(|x, y| x.1.total_cmp(&y.1)).unwrap().0;
            let got = d.solve().unwrap_or_else(|e| panic!("{e} for {d:?} (scan: {zt})"));
            assert!((got.threshold - zt).abs() <= 1e-9 * zt, "{got:?} vs {zt} for {d:?}");
            let d = design(1.0, sigma, 1.0, lo * (1.0 - delta), p0);
            assert!(
                matches!(d.solve(), Err(ThresholdError::NoInteriorOptimum { .. })),
                "{d:?}: {:?}",
                d.solve()
            );
        }
    }
}

#[test]
fn no_interior_optimum_is_reported() {
    // x0 > 0 and cheap errors: B increases on the whole range.
    let d = design(1.0, 1.0, 1.0, 0.5, 0.5);
    let m = d.normalized().unwrap();
    let err = d.solve().unwrap_err();
    let ThresholdError::NoInteriorOptimum { lower, upper } = err else {
        panic!("{err:?}");
    };
    assert_eq!(lower, 0.5);
    assert!(upper > lower);
    // Really monotone: dB > 0 on a dense grid over (xt, 10 upper].
    for i in 1..=100_000 {
        let zt = lower + (10.0 * upper - lower) * (i as f64 / 1e5).powi(3);
        assert!(m.d_bayes_risk(zt) > 0.0, "dB <= 0 at {zt}");
    }
    let msg = err.to_string();
    assert!(msg.contains("no interior local minimum") && msg.contains("raise c2/c1"), "{msg}");
    assert!(msg.contains(&format!("({lower}, {upper}]")), "{msg}");
}

#[test]
fn invalid_parameters_are_named() {
    let good = design(1.0, 1.2, 1.0, 60.0, 0.1);
    assert!(good.solve().is_ok());
    type Field = fn(&mut ThresholdDesign) -> &mut f64;
    let cases: [(&str, Field, &[f64]); 5] = [
        ("drift", |d| &mut d.drift, &[0.0, -1.0, f64::NAN, f64::INFINITY]),
        ("sigma", |d| &mut d.sigma, &[0.0, -1.0, f64::NAN, f64::INFINITY]),
        ("c1", |d| &mut d.c1, &[0.0, -1.0, f64::NAN, f64::INFINITY]),
        ("c2", |d| &mut d.c2, &[0.0, -1.0, f64::NAN, f64::INFINITY]),
        ("p0", |d| &mut d.p0, &[-1e-300, -1.0, f64::NAN, f64::INFINITY]),
    ];
    for (name, field, bad) in cases {
        for &v in bad {
            let mut d = good;
            *field(&mut d) = v;
            for err in [d.solve().unwrap_err(), d.normalized().unwrap_err()] {
                match &err {
                    ThresholdError::InvalidParameter { name: n, value, .. } => {
                        assert_eq!(*n, name);
                        assert!(value.to_bits() == v.to_bits(), "{err}");
                    }
                    other => panic!("{other:?}"),
                }
                let msg = err.to_string();
                assert!(msg.contains(name) && !msg.contains('\n'), "{msg}");
            }
        }
    }
    // p0 = 0 is valid; ratios that overflow are caught too.
    assert!(design(1.0, 1.0, 1.0, 10.0, 0.0).solve().is_ok());
    let err = design(1e200, 1e-200, 1.0, 1.0, 0.0).normalized().unwrap_err();
    assert!(
        matches!(err, ThresholdError::InvalidParameter { name: "(drift/sigma)^2", .. }),
        "{err}"
    );
    let err = design(1.0, 1.0, 1e-200, 1e200, 0.0).normalized().unwrap_err();
    assert!(matches!(err, ThresholdError::InvalidParameter { name: "c2/c1", .. }), "{err}");
}

#[test]
fn no_overflow_or_nan_at_extremes() {
    // Large a zt: every exponential underflows to its limit.
    let m = ddm(1e4, 0.0, 10.0);
    assert_eq!(m.error_rate(10.0), 0.0);
    assert_eq!(m.decision_time(10.0), 10.0);
    assert_eq!(m.d_error_rate(10.0), 0.0);
    assert_eq!(m.d_decision_time(10.0), 1.0);
    assert_eq!(m.d_bayes_risk(10.0), 1.0);
    let m = ddm(1e4, 3.0, 10.0);
    assert_eq!(m.decision_time(10.0), 7.0);
    // x0 = 0, zt -> 0: ER(0+) = 1/2, dER(0+) = -a/2.
    let m = ddm(2.0, 0.0, 10.0);
    assert_eq!(m.error_rate(0.0), 0.5);
    assert_eq!(m.decision_time(0.0), 0.0);
    assert_eq!(m.d_error_rate(0.0), -1.0);
    assert!((m.error_rate(1e-300) - 0.5).abs() < 1e-15);
    // zt -> xt and tiny zt - xt, for several magnitudes of xt and a.
    for &a in &[1e-6, 1.0, 1e4] {
        for &xt in &[1e-300, 1e-12, 1.0, 1e3] {
            let m = ddm(a, xt, 10.0);
            assert_eq!(m.error_rate(xt), 0.0);
            assert_eq!(m.decision_time(xt), 0.0);
            for zt in [xt, xt * (1.0 + 4.0 * f64::EPSILON), xt + 1e-300, xt * 1.5, 1e300] {
                for v in [
                    m.error_rate(zt),
                    m.decision_time(zt),
                    m.d_error_rate(zt),
                    m.d_decision_time(zt),
                    m.bayes_risk(zt),
                ] {
                    assert!(v.is_finite(), "{v} at a={a} xt={xt} zt={zt}");
                }
                assert!(!m.d_bayes_risk(zt).is_nan(), "at a={a} xt={xt} zt={zt}");
                assert!((0.0..=0.5).contains(&m.error_rate(zt)) && m.decision_time(zt) >= 0.0);
            }
        }
    }
    // NaN in, NaN out (no clamping hides it).
    let m = ddm(1.0, 0.1, 10.0);
    for f in [
        NormalizedDdm::error_rate,
        NormalizedDdm::decision_time,
        NormalizedDdm::d_error_rate,
        NormalizedDdm::d_decision_time,
        NormalizedDdm::bayes_risk,
        NormalizedDdm::d_bayes_risk,
    ] {
        assert!(f(&m, f64::NAN).is_nan());
    }
    // Below xt the decision is immediate and correct.
    let m = ddm(1.0, 1.0, 10.0);
    assert_eq!((m.error_rate(0.5), m.decision_time(0.5)), (0.0, 0.0));
    // Extreme but valid designs solve or report cleanly.
    for d in [
        design(1.0, 1e-3, 1.0, 1.0, 0.0),
        design(1.0, 1e3, 1.0, 1.0, 0.0),
        design(1.0, 1.0, 1.0, 1e300, 0.0),
        design(1.0, 1.0, 1e300, 1.0, 0.0),
        design(1.0, 1.0, 1.0, 1e6, 1e-12),
    ] {
        let s = d.solve().unwrap();
        assert!(s.threshold.is_finite() && s.threshold > 0.0, "{d:?}: {s:?}");
        assert!(s.error_rate.is_finite() && s.decision_time.is_finite(), "{d:?}: {s:?}");
    }
}
