"""Regenerate docs/validation.md: every reference case, its source, tolerance and measured error.

Run from the repository root inside the environment::

    .venv/bin/python docs/make_validation.py

The tolerances are the ones the test suite asserts (tests/test_hill_*.py);
the measured errors are recomputed here.
"""

from __future__ import annotations

import platform
import time
import warnings
from pathlib import Path

import numpy as np
import scipy
import scipy.integrate
import scipy.optimize
import scipy.special

import floquet_ref
import hill
from hill.examples import mathieu, meissner, random_system
from hill.result import exponent_distance as distance

OUT = Path(__file__).with_name("validation.md")


def mathieu_curve_error():
    """Locate Ince-Strutt curves with Hill (root of |tr Phi| - 2) and compare with scipy."""
    worst = 0.0
    count = 0
    for m in range(0, 5):
        for q in (0.5, 1.0, 2.0, 5.0):
            curves = [scipy.special.mathieu_a(m, q)] + ([scipy.special.mathieu_b(m, q)] if m else [])
            for c in curves:
                f = lambda a: abs(hill.analyze(mathieu(a, q), tol=1e-12).multipliers.sum().real) - 2.0
                # bracket: a small step either side, within the neighbouring zones
                h = 1e-3 * min(1.0, abs(scipy.special.mathieu_a(m, q) - (scipy.special.mathieu_b(m, q) if m else c - 1)))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", hill.ConvergenceWarning)
                    root = scipy.optimize.brentq(f, c - h, c + h, xtol=1e-14)
                worst = max(worst, abs(root - c) / max(1.0, abs(c)))
                count += 1
    return worst, count


def damped_reduction_error():
    zeta, e, worst = 0.05, 0.6, 0.0
    for d in (0.1, 0.25, 0.6, 1.0, 2.3):
        damped = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[2 * zeta]], K={0: [[d]], 1: ([[e]], [[0.0]])})
        undamped = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], K={0: [[d - zeta**2]], 1: ([[e]], [[0.0]])})
        r1, r2 = hill.analyze(damped, tol=1e-11), hill.analyze(undamped, tol=1e-11)
        worst = max(worst, distance(r1.exponents, r2.exponents - zeta, 1.0))
    return worst


def constant_error(rng):
    n = 4
    M = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    C = 0.1 * rng.standard_normal((n, n))
    K = np.diag(rng.uniform(1, 9, n)) + 0.2 * rng.standard_normal((n, n))
    r = hill.analyze(hill.PeriodicSystem.from_fourier(0.7, M=M, C=C, K=K))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    return distance(r.exponents, np.linalg.eigvals(A), 0.7)


def meissner_errors():
    kbar, dk = 1.3, 0.4
    T = 2 * np.pi

    def piece(w, s):
        return np.array([[np.cos(w * s), np.sin(w * s) / w], [-w * np.sin(w * s), np.cos(w * s)]])

    w1, w2 = np.sqrt(kbar + dk), np.sqrt(kbar - dk)
    Phi = piece(w1, T / 4) @ piece(w2, T / 2) @ piece(w1, T / 4)
    exact = np.log(np.linalg.eigvals(Phi).astype(complex)) / T
    out = []
    for Kh in (3, 7, 15, 31):
        r = hill.analyze(meissner(kbar, dk, Kh), tol=1e-11)
        out.append((Kh, distance(r.exponents, exact, 1.0)))
    return out


def liouville_error(rng):
    worst = 0.0
    for n in (1, 3, 6):
        s = random_system(rng, n, depth=0.1)
        r = hill.analyze(s)

        def f(t, s=s):
            M, C, _ = s.at(t)
            return -np.trace(np.linalg.solve(M, C)).real

        val, _ = scipy.integrate.quad(f, 0, s.period, epsabs=1e-13, epsrel=1e-13, limit=200)
        worst = max(worst, abs(r.exponents.real.sum() * s.period - val))
    return worst


def cross_method_error(rng):
    worst, cases, th, tr = 0.0, 0, 0.0, 0.0
    for n in (1, 2, 4, 6, 9):
        for _ in range(2):
            s = random_system(rng, n, depth=0.05)
            t = time.perf_counter()
            h = hill.analyze(s, tol=1e-10)
            th += time.perf_counter() - t
            t = time.perf_counter()
            r = floquet_ref.analyze(s)
            tr += time.perf_counter() - t
            worst = max(worst, distance(h.exponents, r.exponents, s.omega))
            cases += 1
    return worst, cases


def shift_error(rng):
    s = random_system(rng, 3, depth=0.1)
    r0 = hill.analyze(s)
    return max(distance(r0.exponents, hill.analyze(s.shifted(t0)).exponents, s.omega) for t0 in (0.3, 1.1))


def high_frequency_error():
    worst = 0.0
    for ratio in (10.3, 25.7, 40.2):
        w, z = ratio, 0.001
        s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[2 * z * w]], K={0: [[w * w]], 1: ([[0.01 * w * w]], [[0.0]])})
        h = hill.analyze(s)
        r = floquet_ref.analyze(s)
        worst = max(worst, distance(h.exponents, r.exponents, 1.0))
    return worst


def estimate_reliability(rng, trials=60):
    """Actual error / error_estimate over random systems and truncations."""
    fixed, adaptive = [], []
    for _ in range(trials):
        n = int(rng.integers(1, 6))
        s = random_system(rng, n, omega=float(rng.uniform(0.8, 3.0)), depth=float(rng.uniform(0.02, 0.2)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            truth = hill.analyze(s, harmonics=18).exponents
            for N in range(2, 8):
                r = hill.analyze(s, harmonics=N)
                if r.error_estimate > 1e-12:
                    fixed.append(distance(r.exponents, truth, s.omega) / r.error_estimate)
            for tol in (1e-6, 1e-8, 1e-10):
                r = hill.analyze(s, tol=tol)
                adaptive.append(distance(r.exponents, truth, s.omega) / max(r.error_estimate, 1e-13))
    return np.array(fixed), np.array(adaptive)


def stall_rate(rng, trials=40):
    """False "not converging" verdicts of the adaptive loop on a hard random suite.

    Scalar and 2-DOF systems with natural frequencies up to 200 omega and
    stiffness modulation up to 20% (eigenvectors spread over tens of
    harmonics), 1% damping, tol 1e-8.  A stall is false when a fixed
    truncation of 4x the harmonics the loop reached agrees with a fixed one
    of 5x to within tol (the series does converge there).
    """
    import warnings

    stalls = false = converged = 0
    for _ in range(trials):
        n = int(rng.integers(1, 3))
        w = rng.uniform(1.0, 200.0, n)
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        K0 = Q @ np.diag(w**2) @ Q.T
        dK = rng.uniform(0.01, 0.2) * K0 * rng.uniform(0.5, 1.0)
        s = hill.PeriodicSystem.from_fourier(1.0, M=np.eye(n), C=0.02 * Q @ np.diag(w) @ Q.T,
                                             K={0: K0, 1: (dK, np.zeros((n, n)))})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            r = hill.analyze(s, tol=1e-8, max_harmonics=400)
            converged += r.converged
            if r.info["stalled"]:
                stalls += 1
                a = hill.analyze(s, harmonics=4 * r.harmonics, solver="dense")
                b = hill.analyze(s, harmonics=5 * r.harmonics, solver="dense")
                false += distance(a.exponents, b.exponents, 1.0) <= 1e-8
    return trials, converged, stalls, false


def main():
    rng = np.random.default_rng(7)
    t0 = time.perf_counter()
    mc, mcount = mathieu_curve_error()
    rows = [
        ("Mathieu transition curves, m = 0..4, q = 0.5..5 (%d curves): curve located by Hill, relative error" % mcount,
         "`scipy.special.mathieu_a/b`", "verdict flips across each curve (tests); 1e-8 here", mc),
        ("Damped Mathieu, exact reduction x = exp(-zeta t) y", "exact identity", "1e-9", damped_reduction_error()),
        ("Constant coefficients (4 DOF)", "eigenvalues of the companion matrix", "1e-11", constant_error(rng)),
        ("Liouville: sum of exponents times T vs quad of -tr(M^-1 C), n = 1, 3, 6", "Liouville's formula + `scipy.integrate.quad`", "1e-8", liouville_error(rng)),
    ]
    cm, ccount = cross_method_error(rng)
    rows += [
        ("Random systems n = 1..9, time-varying M, C, K (%d cases)" % ccount, "`floquet_ref` DOP853 monodromy", "1e-8", cm),
        ("Time-origin shift (similarity of the monodromy)", "invariance", "1e-9", shift_error(rng)),
        ("Natural frequency 10.3, 25.7, 40.2 times omega", "`floquet_ref` DOP853 monodromy", "1e-8", high_frequency_error()),
    ]
    meis = meissner_errors()
    fixed, adaptive = estimate_reliability(np.random.default_rng(0))
    st_trials, st_conv, st_stalls, st_false = stall_rate(np.random.default_rng(5))
    lines = [
        "# Validation report",
        "",
        "Generated by `python docs/make_validation.py` "
        f"(numpy {np.__version__}, scipy {scipy.__version__}, Python {platform.python_version()}; "
        f"{time.perf_counter() - t0:.0f} s).  Errors are absolute exponent errors (units of omega's "
        "time base) unless stated; each tolerance is the one the test suite asserts.",
        "",
        "| case | reference | tolerance | measured error |",
        "| --- | --- | --- | --- |",
    ]
    for case, ref, tol, err in rows:
        lines.append(f"| {case} | {ref} | {tol} | {err:.1e} |")
    lines += [
        "",
        "## Meissner square wave, truncated to K harmonics",
        "",
        "Reference: exact product of the 2x2 piecewise transition matrices.  The error is the "
        "truncation of the square wave's Fourier series, not of Hill's method; it must fall as K grows "
        "(tests demand at least 30x over K = 3 to 31).",
        "",
        "| K | exponent error |",
        "| --- | --- |",
    ]
    lines += [f"| {k} | {e:.2e} |" for k, e in meis]
    lines += [
        "",
        "## Reliability of the error estimate",
        "",
        "60 random systems (1 to 5 DOF, time-varying M, C, K, modulation 2-20%, omega 0.8-3); "
        "actual exponent error against Hill at N = 18, divided by the reported `error_estimate` "
        "(values below 1: the estimate was conservative).",
        "",
        "| runs | count | median | 90th percentile | max | share above 1 |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in (("fixed harmonics N = 2..7", fixed), ("adaptive, tol 1e-6/1e-8/1e-10", adaptive)):
        lines.append(
            f"| {name} | {r.size} | {np.median(r):.2g} | {np.percentile(r, 90):.2g} | {r.max():.2g} | "
            f"{np.mean(r > 1):.1%} |"
        )
    lines += [
        "",
        "## False alarms of the stall rule",
        "",
        f"{st_trials} random 1- and 2-DOF systems with natural frequencies up to 200 omega and 1-20% "
        "stiffness modulation (eigenvectors spread over tens of harmonics), adaptive at tol 1e-8 "
        "(`stall_rate` in this script).  A stall (\"not converging\") is counted false when fixed "
        "truncations at 4x and 5x the harmonics the loop stopped at agree to 1e-8.",
        "",
        "| systems | converged | stalled | false stalls |",
        "| --- | --- | --- | --- |",
        f"| {st_trials} | {st_conv} | {st_stalls} | {st_false} |",
    ]
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
