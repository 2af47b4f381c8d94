#!/usr/bin/env python3
"""Regenerate the high-precision fixtures of station/tests/threshold.rs:

- station/tests/fixtures/ddm_two_barrier.csv: the error rate and mean
  decision time of the two-barrier DDM over a grid of inputs;
- station/tests/fixtures/bayes_optima.csv: Bayes-risk-optimal thresholds of a
  few designs (the paper's known values among them), found here
  independently: sign changes of a numerical dB/dzt of the oracle B on a fine
  grid, refined by mpmath.findroot.

The oracle is the textbook first-passage result of the drift-diffusion
model: for dX = A dt + c dW between barriers -z and +z, started at x0,
with nu = 2A/c^2,

    P_b  = (1 - e^{-nu (x0 + z)}) / (1 - e^{-nu 2z})   (hit +z first)
    ER   = 1 - P_b                                       (hit -z first)
    E[T] = (2z P_b - (x0 + z)) / A

evaluated with mpmath at 50 significant digits. Because ER = 1 - P_b cancels
(ER reaches 1e-300 here), the working precision is raised by the number of
digits the subtraction loses, and every row is cross-checked against the
cancellation-free form ER = (e^{-nu(x0+z)} - e^{-2 nu z}) / (1 - e^{-2 nu z}).

Inputs are IEEE doubles, written with repr() so that a Rust parse gives the
very same double, and converted to mpmath exactly: the fixture is then exact
for the inputs the test actually uses. The drift A is a power of two, so the
test's conversion zt = z/A, xt = x0/A is exact too.

Usage: python3 scripts/ddm_fixture.py  (needs `pip install mpmath`)
"""

import os
import sys

import mpmath
from mpmath import mp, mpf

DIGITS = 50
FIXTURES = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "station", "tests", "fixtures"
)

# Rows whose ER would underflow a double's normal range are left out: the
# test checks relative accuracy, which subnormals cannot have.
ER_FLOOR = mpf("1e-300")


def oracle(A, c, x0, z):
    """(ER, DT) at DIGITS significant digits for double inputs."""
    A, c, x0, z = (mpf(v) for v in (A, c, x0, z))
    with mp.workdps(DIGITS + 10):
        nu = 2 * A / c**2
        # Digits lost in 1 - P_b ~ e^{-nu(x0+z)}, plus those lost in E[T]
        # when x0 is near z (2z P_b ~ x0 + z).
        lost = int(nu * (x0 + z) / mpmath.log(10)) + 1
        gap = (z - x0) / z if z > 0 else mpf(1)
        if gap > 0:
            lost += max(0, int(-mpmath.log10(gap))) + 1
    with mp.workdps(DIGITS + 20 + lost):
        nu = 2 * A / c**2
        p_b = (1 - mpmath.exp(-nu * (x0 + z))) / (1 - mpmath.exp(-nu * 2 * z))
        er = 1 - p_b
        dt = (2 * z * p_b - (x0 + z)) / A
        # Independent, cancellation-free evaluation of ER.
        er2 = (mpmath.exp(-nu * (x0 + z)) - mpmath.exp(-2 * nu * z)) / (
            1 - mpmath.exp(-2 * nu * z)
        )
        if er != 0 and abs(er - er2) > abs(er) * mpf(10) ** (-DIGITS):
            sys.exit(f"ER cross-check failed at {(A, c, x0, z)}: {er} vs {er2}")

        # z-derivatives of the same oracle, numerically (mpmath.diff picks a
        # step suited to the working precision). One-sided at z = x0, where
        # the domain ends.
        def er_of(zz):
            return 1 - (1 - mpmath.exp(-nu * (x0 + zz))) / (1 - mpmath.exp(-nu * 2 * zz))

        def dt_of(zz):
            pb = (1 - mpmath.exp(-nu * (x0 + zz))) / (1 - mpmath.exp(-nu * 2 * zz))
            return (2 * zz * pb - (x0 + zz)) / A

        if z == 0:
            der = ddt = None  # the x0 = z = 0 corner is not sampled
        else:
            direction = 1 if z == x0 else 0
            der = mpmath.diff(er_of, z, direction=direction)
            ddt = mpmath.diff(dt_of, z, direction=direction)
        return +er, +dt, +der, +ddt


def rows():
    drifts = [1.0, 0.5, 2.0]  # powers of two: z/A and x0/A are exact
    # a = (A/c)^2 from 1e-4 (almost pure diffusion) to ~1600 (ER ~ 1e-300).
    sigmas = [100.0, 3.0, 1.2, 1.0, 0.5, 0.25, 0.1, 0.05]
    zs = [0.01, 0.3, 1.0, 3.0, 10.0]
    for A in drifts:
        for c in sigmas:
            for z in zs:
                # x0 from 0 (the classical DDM) up to and at z, including a
                # start 2^-20 z below the upper barrier.
                for x0 in [0.0, 0.1 * z, 0.5 * z, 0.9 * z, z - z * 2.0**-20, z]:
                    er, dt, der, ddt = oracle(A, c, x0, z)
                    if 0 < er < ER_FLOOR:
                        continue
                    yield A, c, x0, z, er, dt, der, ddt


# Designs (drift, sigma, c1, c2, p0) for bayes_optima.csv. The first three
# are the known optima of the paper's designs (1.3437, 2.963, 3.002).
DESIGNS = [
    (1.0, 1.0, 1.0, 10.0, 0.0),
    (1.0, 1.2, 1.0, 50.0, 0.0),
    (1.0, 1.2, 1.0, 60.0, 0.1),
    (1.0, 1.2, 2.0, 120.0, 0.1),
    (2.0, 1.0, 1.0, 200.0, 0.5),
    (0.5, 0.3, 1.0, 30.0, 0.05),
    (1.0, 2.0, 0.5, 400.0, 1.0),
    (1.0, 1.0, 1.0, 1000.0, 0.001),
]


def optimum(drift, sigma, c1, c2, p0):
    """(zeta*, B*) of the interior local minimum of B with the least B."""
    with mp.workdps(DIGITS + 20):
        A, c, x0 = mpf(drift), mpf(sigma), mpf(p0)

        def risk(z):
            er, dt = oracle_mp(A, c, x0, z)
            return c1 * dt + c2 * er

        def d_risk(z):
            return mpmath.diff(risk, z)

        # For x0 = 0 the optimum is below asinh(C a)/(2a) (in zt); scan far
        # beyond it, finely near x0 where B's local maximum sits.
        a = (A / c) ** 2
        hi = x0 + 4 * drift * mpmath.asinh(mpf(c2) / c1 * a) / (2 * a)
        n = 2000
        grid = [x0 + (hi - x0) * mpf(10) ** (-6 + 6 * mpf(i) / n) for i in range(n + 1)]
        best = None
        prev = None
        for z in grid:
            f = d_risk(z)
            if prev is not None and prev[1] < 0 <= f:
                root = mpmath.findroot(d_risk, (prev[0], z), solver="anderson")
                b = risk(root)
                if best is None or b < best[1]:
                    best = (root, b)
            prev = (z, f)
        if best is None:
            sys.exit(f"no interior optimum for design {(drift, sigma, c1, c2, p0)}")
        if d_risk(hi) <= 0:
            sys.exit(f"scan range too short for design {(drift, sigma, c1, c2, p0)}")
        return +best[0], +best[1]


def oracle_mp(A, c, x0, z):
    """(ER, DT) at the current precision (mpf inputs, no cancellation guard:
    used only where ER is moderate)."""
    nu = 2 * A / c**2
    p_b = (1 - mpmath.exp(-nu * (x0 + z))) / (1 - mpmath.exp(-nu * 2 * z))
    return 1 - p_b, (2 * z * p_b - (x0 + z)) / A


def fmt(x):
    return mpmath.nstr(x, 25, min_fixed=0, max_fixed=0)


def write(name, lines):
    path = os.path.join(FIXTURES, name)
    os.makedirs(FIXTURES, exist_ok=True)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote {os.path.normpath(path)}")


def main():
    mp.dps = DIGITS
    lines = [
        "# Two-barrier DDM oracle: barriers -z, +z, start x0, drift A, noise c.",
        "# er = P(hit -z first) = 1 - P_b, dt = E[T] = (2z P_b - (x0+z))/A,",
        "# P_b = (1 - e^{-nu(x0+z)})/(1 - e^{-2 nu z}), nu = 2A/c^2;",
        "# d_er, d_dt: their derivatives with respect to z (mpmath.diff).",
        f"# Generated by scripts/ddm_fixture.py with mpmath {mpmath.__version__}, "
        f"{DIGITS} significant digits; inputs are exact doubles (repr).",
        "A,c,x0,z,er,dt,d_er,d_dt",
    ]
    for A, c, x0, z, er, dt, der, ddt in rows():
        lines.append(
            ",".join([repr(A), repr(c), repr(x0), repr(z), fmt(er), fmt(dt), fmt(der), fmt(ddt)])
        )
    write("ddm_two_barrier.csv", lines)

    lines = [
        "# Bayes-risk-optimal thresholds: the interior local minimum of",
        "# B = c1 E[T] + c2 ER (oracle formulas above, zeta in metres) with the",
        "# least B, from a numerical dB/dzeta scanned on a log grid and refined",
        f"# by mpmath.findroot; generated by scripts/ddm_fixture.py, {DIGITS} digits.",
        "drift,sigma,c1,c2,p0,zeta,bayes_risk",
    ]
    for design in DESIGNS:
        zeta, b = optimum(*design)
        lines.append(",".join([repr(v) for v in design] + [fmt(zeta), fmt(b)]))
    write("bayes_optima.csv", lines)


if __name__ == "__main__":
    main()
