"""``hill.analyze_many``: the dense path batched over systems gives what ``hill.analyze`` gives."""

import warnings

import numpy as np
import pytest
import scipy.special

import hill
from hill import batch, solver
from hill.selection import _window

from .references import mathieu, random_system, wrapped_error


def _agree(many, one):
    """Same truncation, verdict and convergence; exponents equal within the reference's error estimate.

    Both solve the same truncated Hill matrix (same N, same selection rule);
    they differ only in rounding: another LAPACK driver for the eigenvalues
    and inverse iteration for the left eigenvectors, both within the
    rounding part that the error estimate already holds.
    """
    assert many.harmonics == one.harmonics
    assert many.converged == one.converged
    assert many.stable == one.stable
    assert many.info["selection"] == one.info["selection"]
    assert wrapped_error(many.exponents, one.exponents, one.omega) <= max(one.error_estimate, 1e-13)
    # the estimates are computed from the same quantities, so they agree to
    # well within their own size (a factor 2 leaves room for rounding-level
    # left vectors in the condition numbers)
    assert many.error_estimate <= 2 * one.error_estimate + 1e-15
    assert one.error_estimate <= 2 * many.error_estimate + 1e-15


def _exact_stable(a, q):
    """Ince-Strutt verdict from scipy: stable bands (a_m, b_m+1)."""
    return any(scipy.special.mathieu_a(m, q) < a < scipy.special.mathieu_b(m + 1, q) for m in range(8))


def _curve_distance(a, q):
    """Distance in a from the nearest transition curve (scipy)."""
    curves = [scipy.special.mathieu_a(m, q) for m in range(8)] + [scipy.special.mathieu_b(m, q) for m in range(1, 8)]
    return min(abs(a - c) for c in curves)


def test_mathieu_grid_matches_analyze_and_the_exact_chart():
    A = np.linspace(-2.0, 10.0, 13)
    Q = np.linspace(0.5, 5.0, 11)
    systems = [mathieu(a, q) for a in A for q in Q]
    many = hill.analyze_many(systems)
    assert len(many) == len(systems)
    wrong = 0
    for s, (a, q), r in zip(systems, [(a, q) for a in A for q in Q], many):
        assert r.info["batch"] >= 1  # every Mathieu point is solved in a stack
        _agree(r, hill.analyze(s))
        # 1e-3 from a curve the verdict is far from rounding (growth rates ~1e-2)
        if _curve_distance(a, q) > 1e-3:
            wrong += r.stable != _exact_stable(a, q)
    assert wrong == 0


def test_column_sweep_with_guesses_matches_analyze_with_the_same_guesses():
    A = np.linspace(-1.0, 9.0, 9)
    prev_many = prev_one = None
    for q in np.linspace(0.5, 4.0, 6):
        systems = [mathieu(a, q) for a in A]
        many = hill.analyze_many(systems, guess=prev_many)
        one = [hill.analyze(s, guess=g) for s, g in zip(systems, prev_one or [None] * len(systems))]
        for m, o in zip(many, one):
            _agree(m, o)
            assert m.info["single_level"] == o.info["single_level"]
        prev_many, prev_one = many, one
    assert any(r.info["single_level"] for r in many)  # the warm starts were used


def _hard_cases():
    q = 1.0
    a = 0.5 * (scipy.special.mathieu_a(1, q) + scipy.special.mathieu_b(1, q))
    w = 10.3
    cases = {
        # inside the first (odd) tongue: a negative real multiplier, exponents on the strip edge
        "negative multiplier": mathieu(a, q),
        # near a transition curve: nearly defective exponents
        "near a curve": mathieu(float(scipy.special.mathieu_a(1, 2.0)) + 1e-7, 2.0),
        # natural frequency 10.3 omega: the central copy is far from Im = 0
        "omega_n / omega = 10.3": hill.PeriodicSystem.from_fourier(
            1.0, M=[[1.0]], C=[[2e-3 * w]], K={0: [[w * w]], 1: ([[0.01 * w * w]], [[0.0]])}),
        # a time-varying mass (the LU-reduced pencil)
        "time-varying mass": hill.PeriodicSystem.from_fourier(
            2.0, M={0: [[1.0]], 1: ([[0.2]], [[0.1]])}, C=[[0.02]], K={0: [[1.3]], 1: ([[0.3]], [[0.0]])}),
        # two harmonics in the stiffness (a bandwidth-2 system, dense at any size)
        "two harmonics": hill.PeriodicSystem.from_fourier(
            2.0, M=[[1.0]], C=[[0.01]], K={0: [[0.8]], 1: ([[0.4]], [[0.0]]), 2: ([[0.2]], [[0.1]])}),
        # a first-order system with a complex coefficient (the complex eig path)
        "complex first order": hill.PeriodicSystem.first_order(
            1.5, A={0: [[-0.01 + 0.3j, 1.0], [-1.0, -0.02]], 1: ([[0.2, 0.0], [0.1j, 0.0]], [[0.0, 0.1], [0.0, 0.0]])}),
        # four states, one harmonic: the structured path, handed to hill.analyze
        "structured": random_system(np.random.default_rng(5), 2, omega=2.0, depth=0.03),
    }
    return cases


def test_hard_cases_in_one_batch_match_analyze():
    cases = _hard_cases()
    many = hill.analyze_many(list(cases.values()))
    for (name, s), m in zip(cases.items(), many):
        _agree(m, hill.analyze(s))
        assert ("batch" in m.info) == (name != "structured"), name
    # the complex system took the complex eigensolver, the mass the LU reduction
    names = list(cases)
    assert many[names.index("complex first order")].info["eigensolver"] == "eig-complex"
    assert many[names.index("time-varying mass")].info["eigensolver"] == "lu-eig-real"


def test_stacked_levels_equal_the_dense_levels():
    # level records of the stack against hill.solver._dense, including a
    # badly under-resolved truncation (N = 2 at q = 5) that needs the greedy rule
    systems = [mathieu(a, q) for a, q in ((10.0, 5.0), (2.923076923076923, 5.0), (1.0, 0.6), (-1.5, 3.0))]
    for N in (2, 3, 6):
        stacked = batch._dense_levels(systems, N, {})
        for s, run in zip(systems, stacked):
            ref = solver._dense(s, N)
            assert run is not None
            assert run["rule"] == ref["rule"] and run["N"] == ref["N"]
            assert wrapped_error(run["exponents"], ref["exponents"], s.omega) <= 1e-12 + ref["rounding"]
            assert run["perturbative"] == ref["perturbative"]
            # corrections of size ~1e-15 are pure rounding in both
            assert run["correction"] == pytest.approx(ref["correction"], rel=1e-6, abs=1e-14)
    assert any(r["rule"] == "greedy" for r in batch._dense_levels(systems, 2, {}))


def test_vectorised_windows_equal_the_selection_window():
    rng = np.random.default_rng(0)
    cases = [rng.uniform(-3, 3, (50, 14)), np.round(rng.uniform(-3, 3, (50, 14)) * 2) / 2,  # ties at +-1/2
             rng.uniform(2, 3, (5, 6))]  # no central centroid at all
    for c in cases:
        index, found = batch._windows(c, 4)
        for p in range(c.shape[0]):
            lo, hi = _window(c[p])
            chosen = np.flatnonzero((c[p] >= lo) & (c[p] < hi))
            assert found[p] == (chosen.size == 4)
            if found[p]:
                assert np.array_equal(index[p], chosen)


def test_singular_matrix_in_a_stack_spoils_only_its_own_solution():
    A = np.stack([np.eye(3), np.zeros((3, 3)), 2 * np.eye(3)])
    b = np.ones((3, 3, 1))
    x = batch._solve_each(A, b)
    assert np.allclose(x[0], 1) and np.all(np.isnan(x[1])) and np.allclose(x[2], 0.5)


def test_nearly_singular_mass_warns_once_for_the_batch():
    bad = hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[0.9999]], [[0.0]])}, C=[[0.01]], K=[[2.0]])
    with pytest.warns(hill.ConvergenceWarning, match=r"1 of 3 systems missed tol; systems\[1\].*not converging"):
        many = hill.analyze_many([mathieu(1.0, 0.5), bad, mathieu(3.0, 1.0)], tol=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        ref = hill.analyze(bad, tol=1e-8)
    assert not many[1].converged and many[1].info["stalled"] and many[1].harmonics == ref.harmonics
    assert many[0].converged and many[2].converged


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"systems\[1\] must be a hill.PeriodicSystem"):
        hill.analyze_many([mathieu(1.0, 1.0), "mathieu"])
    with pytest.raises(ValueError, match="guess has 1 entries for 2 systems"):
        hill.analyze_many([mathieu(1.0, 1.0)] * 2, guess=[None])
    with pytest.raises(ValueError, match="guess must be a sequence"):
        hill.analyze_many([mathieu(1.0, 1.0)], guess=3)
    with pytest.raises(ValueError, match="tol must be a positive number"):
        hill.analyze_many([mathieu(1.0, 1.0)], tol=-1.0)
    with pytest.raises(ValueError, match="guess must be a positive integer"):
        hill.analyze_many([mathieu(1.0, 1.0)], guess=[0])
    assert hill.analyze_many([]) == ()


def test_docstring_example_runs():
    import doctest

    failures, tried = doctest.testmod(batch)
    assert tried >= 5 and failures == 0


def test_chart_chunks_of_small_systems_are_batched_like_the_chain():
    # A chart chunk of Mathieu points goes through hill.analyze_many (its
    # first point alone, the rest warm-started from it); its records agree
    # with the warm chain's within the two results' error estimates, the
    # same verdicts.  A chunk of structured systems (4 states), or one with
    # an option analyze_many does not take, stays on the chain (None)
    import os

    from hill.models import MathieuFactory, TwoDofFactory
    from hill.sweep import _run_batch, _run_chain

    fac = MathieuFactory()
    pts = [(q, 3.0) for q in np.linspace(0.5, 5.0, 12)]
    batched = _run_batch(fac, pts, 1e-10, {}, os.getpid())
    chained = _run_chain(fac, pts, None, "hill", 1e-10, {}, os.getpid())
    assert batched is not None and len(batched) == len(pts)
    for (rb, why_b, _), (rc, why_c, _) in zip(batched, chained):
        assert why_b == why_c == ""
        assert rb[1] == rc[1]  # verdict
        assert abs(rb[0] - rc[0]) <= rb[4] + rc[4] + 1e-15  # growth within both estimates
    assert _run_batch(TwoDofFactory(), [(1.0, 0.1), (1.1, 0.1)], 1e-8, {}, os.getpid()) is None
    assert _run_batch(fac, pts, 1e-10, {"solver": "dense"}, os.getpid()) is None
    assert _run_batch(fac, pts, 1e-10, {"max_harmonics": 30}, os.getpid()) is not None


def test_a_failed_point_in_a_batched_chunk_fails_alone():
    # a factory that cannot build one point: that point is failed with its
    # reason, the others are analysed as without it
    import os

    from hill.sweep import _run_batch

    def factory(x, y):
        if x == 2.0:
            raise ValueError("no system at x = 2")
        return mathieu(y, x)

    pts = [(1.0, 3.0), (2.0, 3.0), (3.0, 3.0)]
    out = _run_batch(factory, pts, 1e-10, {}, os.getpid())
    assert [o[1] for o in out] == ["", "ValueError: no system at x = 2", ""]
    assert out[1][0][-1] and not out[0][0][-1] and not out[2][0][-1]  # the failed flag
    assert out[2][2].stable == hill.analyze(mathieu(3.0, 3.0)).stable
