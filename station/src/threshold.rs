//! The Bayes-risk-optimal decision threshold of the HDDM (the paper's eq.
//! 14-17, corrected: evaluated in the normalized two-barrier form of Bogacz
//! et al. (2006) described below, with the start `x0 = p~0` kept).
//!
//! The station's accumulator is the drift-diffusion model `dx = A dt + c dW`
//! with barriers `-z` and `+z` and start `x0`; in HDDM terms `A = v~0`,
//! `c = sigma`, `z = zeta`, `x0 = p~0`. In the normalized form of Bogacz et al.
//! (2006), `a = (A/c)^2`, `xt = x0/A`, `zt = z/A`, the error rate `ER(zt)`
//! (probability of reaching `-z` first) and the mean decision time `DT(zt)`
//! give the Bayes risk `B = c1 DT + c2 ER`, and the wanted threshold is the
//! interior local minimum of `B` on `(xt, oo)`.
//!
//! What this module guarantees:
//! - [`NormalizedDdm`] evaluates `ER`, `DT` and their `zt`-derivatives without
//!   overflow or NaN for every `zt >= xt` (large `a zt`, `zt -> xt`, and
//!   `x0 = 0, zt -> 0` with `ER(0+) = 1/2` included). `ER` is accurate to a few
//!   ulps times `1 + 2a(zt + xt)` *relative*, down to the underflow limit;
//!   `DT` is evaluated as `(zt - xt) - 2 zt ER` (equal to `zt (1 - 2 ER) - xt`)
//!   which keeps it relatively accurate as `zt -> xt`; only when
//!   `a (zt + xt) << 1` (almost no drift over the whole interval) do `DT` and
//!   `dDT/dzt` lose relative digits, about `eps / (a (zt + xt))`.
//! - [`ThresholdDesign::solve`] validates every parameter, brackets the
//!   sign changes of `dB/dzt` from `-` to `+` on a log-spaced grid in
//!   `zt - xt`, refines each with Brent's method to near machine precision
//!   and returns the one with the least `B`; it reports
//!   [`ThresholdError::NoInteriorOptimum`] when there is none. The grid's
//!   range is not a guess: every interior minimum provably lies in
//!   `zt - xt in (d_e, d_b)` with closed-form `d_e`, `d_b` (see
//!   `Kernel::minimum_bounds`), so no minimum beyond the grid can be missed.
//!   Near a fold (a local maximum and the minimum of `B` about to merge, both
//!   sign changes inside one grid cell) a grid-local minimum of `dB/dzt` that
//!   is still `>= 0` is searched (golden section) for a negative dip, so such
//!   shallow minima are found too. The only blind spot is a minimum closer to
//!   `d_e` than `1e-9` of the optimum's scale. A solve costs about 24
//!   evaluations per decade of that range (~230 for the paper's design) plus
//!   ~10 for Brent, and never allocates.
//!
//! Note: the trivial boundary `zt -> xt` (intervene at once) is where `B -> 0`
//! for `x0 > 0`, so it is the *global* minimum; it is deliberately not
//! returned.

use serde::Serialize;
use swarm_runtime::shown::Shown;
use thiserror::Error;

/// Grid density of the bracketing search, points per decade of `zt - xt`
/// (neighbouring points differ by 10^(1/24) ~ 1.10).
const POINTS_PER_DECADE: f64 = 24.0;
/// The grid reaches down to `10^-LOW_DECADES` times the optimum's scale: the
/// structure of `B` near `xt` (its local maximum) can sit far below the
/// optimum when `x0` is small.
const LOW_DECADES: i32 = 9;
/// Cap on the grid size for extreme designs (`a` many decades below 1).
const MAX_GRID_POINTS: usize = 4096;

/// Design parameters in HDDM terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdDesign {
    /// Drift `v~0 = A` (initial velocity error), m/s, `> 0`.
    pub drift: f64,
    /// Noise intensity `c = sigma` of the designed DDM, `> 0`.
    pub sigma: f64,
    /// Cost weight `c1` of decision time, `> 0`.
    pub c1: f64,
    /// Cost weight `c2` of an error, `> 0`.
    pub c2: f64,
    /// Initial decision information `p~0 = x0`, metres, `>= 0`.
    pub p0: f64,
}

/// The Bayes-risk-optimal threshold and the DDM's behaviour at it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThresholdSolution {
    /// The threshold `zeta = zt * drift`, metres.
    pub threshold: f64,
    /// Error rate `ER` at the threshold (probability of hitting `-zeta` first).
    pub error_rate: f64,
    /// Mean decision time `DT` at the threshold, seconds.
    pub decision_time: f64,
    /// Bayes risk `B = c1 DT + c2 ER` at the threshold.
    pub bayes_risk: f64,
}

/// Why no threshold could be designed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ThresholdError {
    /// A parameter (or a quantity derived from parameters) is not finite or
    /// out of range.
    #[error("invalid threshold design parameter {name} = {}: {rule}", Shown(*value))]
    InvalidParameter {
        /// The parameter's name, e.g. `"sigma"` or `"(drift/sigma)^2"`.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// `B(zt)` has no interior local minimum on `(lower, upper]`.
    #[error(
        "no Bayes-risk-optimal threshold: B = c1 DT + c2 ER has no interior local minimum \
         for zt = zeta/drift in ({}, {}] (dB/dzt never turns from negative to \
         positive) and provably increases beyond, so the only optimum is the trivial one, \
         zt -> p0/drift = {}, i.e. intervene at once; errors cost too little relative \
         to decision time: raise c2/c1 or lower sigma",
        Shown(*lower),
        Shown(*upper),
        Shown(*lower)
    )]
    NoInteriorOptimum {
        /// Lower end of the searched range, `xt = p0/drift` (excluded).
        lower: f64,
        /// Upper end of the searched range in `zt` units (included); beyond
        /// it `B` provably increases.
        upper: f64,
    },
}

impl ThresholdDesign {
    /// The design of a scenario's `[hddm]` section (the station's threshold).
    pub fn of(h: &swarm_runtime::scenario::HddmConfig) -> Self {
        Self { drift: h.drift, sigma: h.sigma, c1: h.c1, c2: h.c2, p0: h.p0 }
    }

    /// The Bayes-risk-optimal threshold: the interior local minimum of `B`
    /// with the least `B`, or [`ThresholdError::NoInteriorOptimum`].
    pub fn solve(&self) -> Result<ThresholdSolution, ThresholdError> {
        let ddm = self.normalized()?;
        let kernel = Kernel::new(&ddm);
        let (d, terms) = kernel.interior_minimum()?;
        Ok(ThresholdSolution {
            threshold: (ddm.xt + d) * self.drift,
            error_rate: terms.er,
            decision_time: terms.dt,
            bayes_risk: ddm.c1 * (terms.dt + ddm.cost_ratio * terms.er),
        })
    }

    /// The validated normalized DDM: `a = (drift/sigma)^2`, `xt = p0/drift`,
    /// `cost_ratio = c2/c1`.
    pub fn normalized(&self) -> Result<NormalizedDdm, ThresholdError> {
        positive("drift", self.drift)?;
        positive("sigma", self.sigma)?;
        positive("c1", self.c1)?;
        positive("c2", self.c2)?;
        let p0 = self.p0;
        require(p0.is_finite() && p0 >= 0.0, "p0", p0, "must be finite and >= 0")?;
        // The inputs may each be fine while their ratios over- or underflow.
        let a = (self.drift / self.sigma).powi(2);
        require(
            a.is_normal() && (4.0 * a).is_finite(),
            "(drift/sigma)^2",
            a,
            "must be a positive normal number with 4a finite (drift/sigma out of range)",
        )?;
        let xt = self.p0 / self.drift;
        require(xt.is_finite(), "p0/drift", xt, "must be finite")?;
        let cost_ratio = self.c2 / self.c1;
        require(
            cost_ratio.is_normal(),
            "c2/c1",
            cost_ratio,
            "must be a positive normal number (c2/c1 out of range)",
        )?;
        Ok(NormalizedDdm { a, xt, cost_ratio, c1: self.c1 })
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), ThresholdError> {
    require(value.is_finite() && value > 0.0, name, value, "must be finite and > 0")
}

/// `Ok` when `ok`, else the error that parameter `name` of `value` breaks `rule`.
fn require(
    ok: bool,
    name: &'static str,
    value: f64,
    rule: &'static str,
) -> Result<(), ThresholdError> {
    if ok { Ok(()) } else { Err(ThresholdError::InvalidParameter { name, value, rule }) }
}

/// The DDM in Bogacz et al. (2006) normalized form: `a = (A/c)^2`,
/// `xt = x0/A`, functions of `zt = z/A`.
///
/// The functions are meant for `zt >= xt`. For `zt < xt` the accumulator
/// starts beyond the upper threshold, so the decision is immediate and
/// correct: they return 0. Values built by hand are not validated; use
/// [`ThresholdDesign::normalized`] for that.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalizedDdm {
    /// `a = (A/c)^2`, the squared signal-to-noise ratio, `> 0`.
    pub a: f64,
    /// `xt = x0/A`, the normalized start, `>= 0`.
    pub xt: f64,
    /// `C = c2/c1`.
    pub cost_ratio: f64,
    /// `c1`, the cost weight of decision time.
    pub c1: f64,
}

impl NormalizedDdm {
    /// Error rate: the probability of reaching `-z` before `+z`,
    /// `ER = e^{-2a(zt+xt)} (1 - e^{-2a(zt-xt)}) / (1 - e^{-4a zt})`.
    pub fn error_rate(&self, zt: f64) -> f64 {
        self.terms(zt).er
    }

    /// Mean decision time `DT = zt (1 - 2 ER) - xt` (seconds when the drift
    /// is in m/s).
    pub fn decision_time(&self, zt: f64) -> f64 {
        self.terms(zt).dt
    }

    /// `dER/dzt`.
    pub fn d_error_rate(&self, zt: f64) -> f64 {
        self.terms(zt).der
    }

    /// `dDT/dzt = (1 - 2 ER) - 2 zt dER/dzt`.
    pub fn d_decision_time(&self, zt: f64) -> f64 {
        self.terms(zt).ddt
    }

    /// Bayes risk `B = c1 DT + c2 ER`.
    pub fn bayes_risk(&self, zt: f64) -> f64 {
        let t = self.terms(zt);
        self.c1 * (t.dt + self.cost_ratio * t.er)
    }

    /// `dB/dzt = c1 dDT/dzt + c2 dER/dzt`.
    pub fn d_bayes_risk(&self, zt: f64) -> f64 {
        let t = self.terms(zt);
        self.c1 * (t.ddt + self.cost_ratio * t.der)
    }

    fn terms(&self, zt: f64) -> Terms {
        let d = zt - self.xt;
        if d < 0.0 {
            return Terms::default();
        }
        Kernel::new(self).terms(d)
    }
}

/// `ER`, `DT` and their derivatives at one point.
#[derive(Debug, Clone, Copy, Default)]
struct Terms {
    er: f64,
    dt: f64,
    der: f64,
    ddt: f64,
}

/// Per-DDM constants, so that one evaluation at `d = zt - xt` costs a single
/// `exp` or `expm1`.
#[derive(Debug, Clone, Copy)]
struct Kernel {
    /// `u = 2a = nu A`: `u d` is the exponent per unit of normalized distance.
    u: f64,
    a: f64,
    xt: f64,
    /// `r = e^{-u xt}`.
    r: f64,
    /// `1 - r`, from `expm1` so it stays accurate for small `u xt`.
    em_x: f64,
    cost_ratio: f64,
}

impl Kernel {
    fn new(ddm: &NormalizedDdm) -> Self {
        let u = 2.0 * ddm.a;
        let ux = u * ddm.xt;
        Self {
            u,
            a: ddm.a,
            xt: ddm.xt,
            r: (-ux).exp(),
            em_x: -(-ux).exp_m1(),
            cost_ratio: ddm.cost_ratio,
        }
    }

    /// All terms at `d = zt - xt >= 0`.
    ///
    /// With `s = e^{-u zt}`, `r = e^{-u xt}`:
    /// `ER = r s (1 - e^{-u d}) / ((1 - s)(1 + s))`, and
    /// `dER/dzt = u (2 s^2 - r s (1 + s^2)) / (1 - s^2)^2`
    ///         `= u s / (1+s)^2 * (2 s (1-r)/(1-s)^2 - r)`,
    /// the last form free of the cancellation in `2 s^2 - r s (1 + s^2)` that
    /// the direct form suffers for small `u zt`. No factor `e^{+...}` appears,
    /// so nothing overflows; for large `u zt` the terms underflow to their
    /// limits `ER = 0`, `DT = d`, `dER = 0`, `dDT = 1`.
    fn terms(&self, d: f64) -> Terms {
        let ud = self.u * d;
        // Take whichever of e^{-ud}, 1 - e^{-ud} is < 1/2 from the library
        // and the other by subtraction: both stay relatively accurate.
        let (e_d, em_d) = if ud < std::f64::consts::LN_2 {
            let m = -(-ud).exp_m1();
            (1.0 - m, m)
        } else {
            let e = (-ud).exp();
            (e, 1.0 - e)
        };
        let zt = self.xt + d;
        let s = self.r * e_d;
        // 1 - s = (1 - r) + r (1 - e^{-ud}): a sum of non-negative terms.
        let em_z = self.em_x + self.r * em_d;
        let one_plus_s = 1.0 + s;
        // (1 - e^{-ud}) / (1 - s) lies in [0, 1]; its limit is 1 when
        // x0 = 0 and zt -> 0, which gives ER(0+) = 1/2.
        let frac = if em_z > 0.0 { em_d / em_z } else { 1.0 };
        let er = self.r * s * frac / one_plus_s;
        // DT = zt (1 - 2 ER) - xt, grouped so that zt - xt = d is exact (the
        // naive grouping loses ~1e-5 relative at zt - xt = 2^-20 zt). True
        // DT >= 0, so a rounding-negative value is clamped (NaN passes).
        let dt = d - 2.0 * zt * er;
        let dt = if dt < 0.0 { 0.0 } else { dt };
        let pre = self.u * s / (one_plus_s * one_plus_s);
        // g = 2 s (1-r)/(1-s)^2 and zt g; zt/(1-s) <= zt + 1/u stays finite
        // even where g itself is huge (tiny xt, zt -> xt), so dDT never
        // becomes inf - inf.
        let (g, zt_g) = if self.em_x > 0.0 {
            let t = 2.0 * s * (self.em_x / em_z);
            (t / em_z, t * (zt / em_z))
        } else {
            (0.0, 0.0)
        };
        let der = pre * (g - self.r);
        let ddt = (1.0 - 2.0 * er) - 2.0 * pre * (zt_g - self.r * zt);
        Terms { er, dt, der, ddt }
    }

    /// `dB/dzt / c1` at `d`.
    fn d_risk(&self, d: f64) -> f64 {
        let t = self.terms(d);
        t.ddt + self.cost_ratio * t.der
    }

    /// The scale of the optimum for `x0 = 0`, whose optimum solves
    /// `sinh(2 th) + 2 th = C a` (`th = a zt`) and so lies in
    /// `(scale/8, scale/4)` with `scale = 2 asinh(C a) / a`.
    fn optimum_scale(&self) -> f64 {
        let ca = self.cost_ratio * self.a;
        let scale = if ca.is_finite() {
            2.0 * ca.asinh() / self.a
        } else {
            // asinh(x) = ln(2x) for huge x, without forming x.
            2.0 * (std::f64::consts::LN_2 + self.cost_ratio.ln() + self.a.ln()) / self.a
        };
        if scale.is_normal() {
            scale
        } else {
            // C a underflowed (asinh(x) ~ x): the scale is 2C.
            2.0 * self.cost_ratio
        }
    }

    /// `(d_e, d_b)`: every interior minimum of `B` lies in `d in (d_e, d_b)`.
    ///
    /// Proof sketch. `DT` is nondecreasing in `zt` (the exit time from a
    /// wider interval is pathwise longer), so `dB < 0` needs `dER < 0`.
    /// - Lower end: with `y = e^{-u d}`, `dER < 0` iff
    ///   `2 y (1 - r) < (1 - r y)^2` iff `r^2 y^2 - 2y + 1 > 0` iff
    ///   `y < 1/(1 + sqrt(1 - r^2))`, i.e. `d > d_e = ln(1 + sqrt(1 - r^2))/u`;
    ///   on `(0, d_e]` `B` does not decrease, so a minimum needs `d > d_e`.
    /// - Upper end: where `dER < 0`, `dDT = 1 - 2 ER - 2 zt dER >= 1 - 2 ER`,
    ///   and `ER <= r s`, `dER >= -u s r`, so
    ///   `dB/c1 >= 1 - r s (2 + C u) = 1 - e^{-u (d + 2 xt)} (2 + C u)`, which
    ///   is positive for `d > d_b = ln(2 + C u)/u - 2 xt`.
    fn minimum_bounds(&self) -> (f64, f64) {
        let one_minus_r2 = -(-2.0 * self.u * self.xt).exp_m1();
        let d_e = one_minus_r2.sqrt().ln_1p() / self.u;
        let cu = self.cost_ratio * self.u;
        let log_term =
            if cu.is_finite() { (2.0 + cu).ln() } else { self.cost_ratio.ln() + self.u.ln() };
        (d_e, log_term / self.u - 2.0 * self.xt)
    }

    /// The interior local minimum of `B` with the least `B`, as
    /// `(d = zt - xt, terms there)`.
    fn interior_minimum(&self) -> Result<(f64, Terms), ThresholdError> {
        let (d_e, d_b) = self.minimum_bounds();
        let none =
            ThresholdError::NoInteriorOptimum { lower: self.xt, upper: self.xt + d_e.max(d_b) };
        // Search t = d - d_e on a log grid up to just beyond d_b (a margin
        // for rounding; dB > 0 there by the bound).
        let t_hi = (d_b - d_e) * (1.0 + 1e-6);
        if t_hi <= 0.0 || t_hi.is_nan() {
            return Err(none);
        }
        let t_lo = t_hi.min(self.optimum_scale()) * 10f64.powi(-LOW_DECADES);
        let intervals = (POINTS_PER_DECADE * (t_hi / t_lo).log10()).ceil();
        let intervals = (intervals as usize).clamp(16, MAX_GRID_POINTS - 1);
        let step = (t_hi / t_lo).powf(1.0 / intervals as f64);

        let mut best: Option<(f64, Terms, f64)> = None;
        let mut consider = |lo: f64, hi: f64, f_lo: f64, f_hi: f64| {
            let d = brent_root(|x| self.d_risk(x), lo, hi, f_lo, f_hi);
            let terms = self.terms(d);
            let b = terms.dt + self.cost_ratio * terms.er;
            if best.is_none_or(|(_, _, bb)| b < bb) {
                best = Some((d, terms, b));
            }
        };
        let mut t = t_lo;
        let mut d0 = d_e + t;
        let mut f0 = self.d_risk(d0);
        // The grid point before d0, for spotting a grid-local minimum of dB.
        let mut prev: Option<(f64, f64)> = None;
        for i in 1..=intervals {
            t = if i == intervals { t_hi } else { t * step };
            let d1 = d_e + t;
            let f1 = self.d_risk(d1);
            if f0 < 0.0 && f1 >= 0.0 {
                consider(d0, d1, f0, f1);
            } else if let Some((dm, fm)) = prev
                && f0 >= 0.0
                && fm > f0
                && f1 >= f0
            {
                // dB dips between dm and d1 without a negative grid value:
                // near a fold (a maximum and a minimum of B about to merge)
                // both sign changes may sit in one cell. Look inside.
                if let Some((dn, fn_)) = dip_below_zero(|x| self.d_risk(x), dm, d1) {
                    consider(dn, d1, fn_, f1);
                }
            }
            prev = Some((d0, f0));
            d0 = d1;
            f0 = f1;
        }
        best.map(|(d, t, _)| (d, t)).ok_or(none)
    }
}

/// Golden-section search for a point where `f < 0` in `[a, b]`, `f` unimodal
/// there with `f >= 0` at the grid points; stops at the first negative value
/// or when the bracket is `1e-10` relative (`f`'s minimum is then known to
/// ~`1e-20` relative, far below rounding).
fn dip_below_zero(f: impl Fn(f64) -> f64, a: f64, b: f64) -> Option<(f64, f64)> {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let (mut a, mut b) = (a, b);
    let mut x1 = b - INV_PHI * (b - a);
    let mut x2 = a + INV_PHI * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..100 {
        if f1 < 0.0 {
            return Some((x1, f1));
        }
        if f2 < 0.0 {
            return Some((x2, f2));
        }
        if b - a <= 1e-10 * b.abs() {
            break;
        }
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - INV_PHI * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + INV_PHI * (b - a);
            f2 = f(x2);
        }
    }
    None
}

/// Brent's (1973) root finder (`zeroin`): inverse quadratic interpolation and
/// secant steps safeguarded by bisection, so it converges superlinearly on
/// smooth functions and never worse than bisection. Requires
/// `f(a) < 0 <= f(b)`; returns a point within about `4 eps |x|` of a root.
fn brent_root(f: impl Fn(f64) -> f64, a: f64, b: f64, fa: f64, fb: f64) -> f64 {
    const MAX_ITER: usize = 200;
    let (mut a, mut b, mut fa, mut fb) = (a, b, fa, fb);
    if fb == 0.0 {
        return b;
    }
    // c is the point with f(c) of opposite sign to f(b).
    let (mut c, mut fc) = (a, fa);
    let mut step = b - a;
    let mut prev_step = step;
    for _ in 0..MAX_ITER {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            step = b - a;
            prev_step = step;
        }
        // Keep b the best estimate.
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * f64::MIN_POSITIVE;
        let half = 0.5 * (c - b);
        if half.abs() <= tol || fb == 0.0 {
            return b;
        }
        if prev_step.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                // Secant.
                (2.0 * half * s, 1.0 - s)
            } else {
                // Inverse quadratic interpolation.
                let qa = fa / fc;
                let r = fb / fc;
                (
                    s * (2.0 * half * qa * (qa - r) - (b - a) * (r - 1.0)),
                    (qa - 1.0) * (r - 1.0) * (s - 1.0),
                )
            };
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            // Accept the interpolation only if it stays well inside the
            // bracket and shrinks faster than bisection would.
            if 2.0 * p < (3.0 * half * q - (tol * q).abs()).min((prev_step * q).abs()) {
                prev_step = step;
                step = p / q;
            } else {
                step = half;
                prev_step = half;
            }
        } else {
            step = half;
            prev_step = half;
        }
        a = b;
        fa = fb;
        b += if step.abs() > tol { step } else { tol.copysign(half) };
        fb = f(b);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_roots_to_machine_precision() {
        let r = brent_root(|x| x * x - 2.0, 0.0, 2.0, -2.0, 2.0);
        assert!((r - std::f64::consts::SQRT_2).abs() <= 4.0 * f64::EPSILON);
        // The Dottie number, x = cos x.
        let r = brent_root(|x: f64| x - x.cos(), 0.0, 1.0, -1.0, 1.0 - 1.0f64.cos());
        assert!((r - 0.739_085_133_215_160_6).abs() <= 4.0 * f64::EPSILON, "{r}");
    }

    /// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn minimum_bounds_hold() {
        // dER >= 0 on (0, d_e], dER < 0 just beyond, and dB > 0 beyond d_b,
        // over random designs spanning many decades.
        let mut state = 42;
        for _ in 0..2000 {
            let ddm = NormalizedDdm {
                a: 10f64.powf(-3.0 + 5.0 * uniform(&mut state)),
                xt: if uniform(&mut state) < 0.2 {
                    0.0
                } else {
                    10f64.powf(-6.0 + 7.0 * uniform(&mut state))
                },
                cost_ratio: 10f64.powf(-1.0 + 5.0 * uniform(&mut state)),
                c1: 1.0,
            };
            let k = Kernel::new(&ddm);
            let (d_e, d_b) = k.minimum_bounds();
            for i in 1..=50 {
                let f = f64::from(i) / 50.0;
                // (Not at d_e itself, where dER = 0 up to rounding.)
                if ddm.xt > 0.0 && i < 50 {
                    assert!(k.terms(d_e * f).der >= 0.0, "{ddm:?} at {}", d_e * f);
                }
                let beyond = d_b.max(0.0) * (1.0 + 1e-6) + f * f * 100.0 / k.u;
                assert!(k.d_risk(beyond) > 0.0, "{ddm:?} at {beyond} (d_b {d_b})");
            }
            // (Unless dER underflows to 0 there.)
            if ddm.xt > 0.0 && k.u * ddm.xt < 300.0 {
                assert!(k.terms(d_e * 1.02).der < 0.0, "{ddm:?}");
            }
        }
    }

    #[test]
    fn kernel_limits() {
        let ddm = NormalizedDdm { a: 1.0, xt: 0.0, cost_ratio: 10.0, c1: 1.0 };
        let t = Kernel::new(&ddm).terms(0.0);
        assert_eq!(t.er, 0.5);
        assert_eq!(t.dt, 0.0);
        assert_eq!(t.der, -0.5);
        assert_eq!(t.ddt, 0.0);
    }
}
