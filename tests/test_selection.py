"""The exponent-selection rule in the hard cases where published rules fail."""

import numpy as np
import scipy.special

import floquet_ref
import hill
from hill.hill_matrix import hill_spectrum
from hill.selection import select_exponents

from .references import mathieu, wrapped_error


def _smallest_imag_rule(spec, s, omega):
    """The classic rule: the s eigenvalues of smallest |Im|."""
    return np.argsort(np.abs(spec.eigenvalues.imag))[:s]


def _fixed_window_count(spec, s, n):
    """How many eigenvalues the fixed window (-1/2, 1/2] of centroids takes."""
    c = select_exponents(spec, s, n, 1.0).centroid
    return int(((c > -0.5) & (c <= 0.5)).sum())


def test_high_frequency_mode_defeats_smallest_imag_but_not_window():
    # x'' + 0.02 x' + (w^2 + 0.5 w cos t) x = 0 with w = 25.7 omega: the
    # smallest-|Im| copy has its eigenvector at harmonic ~ -26, outside the
    # truncation N = 6, so its exponent is wrong; the window rule picks the
    # copy centred at harmonic 0.  Reference: the DOP853 monodromy.
    w = 25.7
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.02]], K={0: [[w * w]], 1: ([[0.5 * w]], [[0.0]])})
    ref = floquet_ref.analyze(s).exponents
    spec = hill_spectrum(s, 6)
    ours = select_exponents(spec, 2, 1, 1.0)
    naive = _smallest_imag_rule(spec, 2, 1.0)
    fold = lambda lam: hill.canonical_exponents(lam, 1.0)
    # the window rule at N = 6 is right to the truncation error (~1e-9 here)
    assert wrapped_error(fold(spec.eigenvalues[ours.index]), ref, 1.0) < 1e-6
    # the naive rule is wrong by more than a thousand times that
    assert wrapped_error(fold(spec.eigenvalues[naive]), ref, 1.0) > 1e-3


def test_negative_multiplier_tie_defeats_fixed_window_but_not_gap_window():
    # Inside Mathieu's first tongue the eigenvectors are symmetric about
    # harmonic -1/2: centroids sit at exactly +-1/2 (to rounding), so a fixed
    # window (-1/2, 1/2] takes a class twice or drops it, depending on the
    # sign of the rounding.  The gap-placed window always takes two.
    q = 1.0
    a = 0.5 * (scipy.special.mathieu_a(1, q) + scipy.special.mathieu_b(1, q))
    spec = hill_spectrum(mathieu(a, q), 8)
    ours = select_exponents(spec, 2, 1, 2.0)
    assert ours.rule == "centroid-window" and ours.index.size == 2
    lam = hill.canonical_exponents(spec.eigenvalues[ours.index], 2.0)
    # one growing and one decaying class, not one of them twice
    assert lam.real.max() > 0.1 and lam.real.min() < -0.1
    # the centroids really are on the tie: within 1e-6 of +-1/2
    c = ours.centroid
    central = c[np.abs(c) < 1]
    assert np.all(np.abs(np.abs(central) - 0.5) < 1e-6)
    # across the tongue the fixed window miscounts (takes 0, 1 or 4) at some
    # points, while the gap-placed window takes exactly 2 at every one
    lo, hi = scipy.special.mathieu_b(1, q), scipy.special.mathieu_a(1, q)
    fixed, gap = [], []
    for a in np.linspace(lo, hi, 23)[1:-1]:
        spec = hill_spectrum(mathieu(a, q), 8)
        fixed.append(_fixed_window_count(spec, 2, 1))
        gap.append(select_exponents(spec, 2, 1, 2.0).index.size)
    assert any(k != 2 for k in fixed)
    assert all(k == 2 for k in gap)


def test_greedy_fallback_takes_distinct_classes():
    # At a badly under-resolved truncation (Mathieu q = 10 with N = 3) the
    # eigenvectors are so distorted that the window does not hold exactly s
    # eigenvalues; the greedy fallback must still return s distinct classes:
    # for an undamped equation, a pair whose real parts sum to zero
    # (Liouville) rather than one class twice.
    spec = hill_spectrum(mathieu(18.0, 10.0), 3)
    sel = select_exponents(spec, 2, 1, 2.0)
    assert sel.rule == "greedy"
    lam = spec.eigenvalues[sel.index]
    assert len(set(sel.index.tolist())) == 2
    assert abs(lam.real.sum()) < 1e-8  # rounding of a 14 x 14 eigenproblem
    # and the adaptive solver goes on to a truncation where the window rule
    # holds, agreeing with the time-domain reference (both to ~1e-9)
    r = hill.analyze(mathieu(18.0, 10.0))
    assert r.info["selection"] == "centroid-window"
    assert wrapped_error(r.exponents, floquet_ref.analyze(mathieu(18.0, 10.0)).exponents, 2.0) < 1e-8
