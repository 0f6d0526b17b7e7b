"""``analyze(..., guess=N)``: a warm start that may stop after one truncation."""

import numpy as np
import pytest

import floquet_ref
import hill
from hill.models import driveline_factory

from .references import mathieu, random_system, wrapped_error


def test_converged_guess_is_accepted_alone_and_agrees_with_the_time_domain():
    # Mathieu inside its first tongue (a = 1, q = 0.6): the adaptive run
    # converges at some N; warm-started there, one truncation must meet
    # tol by its own estimate, and the exponents must agree with the
    # monodromy matrix (DOP853 at rtol 1e-12) to within the two methods'
    # own error estimates added.
    s = mathieu(1.0, 0.6)
    cold = hill.analyze(s, tol=1e-10)
    warm = hill.analyze(s, tol=1e-10, guess=cold.harmonics)
    ref = floquet_ref.analyze(s)
    assert warm.info["single_level"] and warm.info["history"] == []
    assert warm.converged and warm.harmonics == cold.harmonics
    assert wrapped_error(warm.exponents, ref.exponents, s.omega) <= warm.error_estimate + ref.error_estimate


def test_too_small_guess_continues_adaptively():
    # N = 1 cannot resolve a 4-DOF system with frequencies up to 4 omega to
    # 1e-10: the warm start must not stop there, and must end where a cold
    # start ends (the same tolerance, so agreement to 2 tol).
    s = random_system(np.random.default_rng(3), 4, omega=1.0, depth=0.08)
    cold = hill.analyze(s, tol=1e-10)
    warm = hill.analyze(s, tol=1e-10, guess=1)
    assert not warm.info["single_level"] and len(warm.info["history"]) >= 1
    assert warm.converged
    assert wrapped_error(warm.exponents, cold.exponents, s.omega) < 2e-10


@pytest.mark.parametrize("seed", range(12))
def test_single_level_estimates_hold_on_random_systems(seed):
    # The acceptance rule (first-order correction valid for every exponent,
    # correction + rounding + Liouville within tol) is only as good as the
    # estimate: check it against the time domain on random systems warm
    # started one harmonic below their cold-start truncation; the
    # reference's (DOP853, rtol 1e-12) own error estimate is added.
    rng = np.random.default_rng(100 + seed)
    s = random_system(rng, int(rng.integers(1, 6)), omega=float(rng.uniform(0.8, 2.5)), depth=0.06)
    cold = hill.analyze(s, tol=1e-8)
    warm = hill.analyze(s, tol=1e-8, guess=max(1, cold.harmonics - 1))
    ref = floquet_ref.analyze(s)
    assert wrapped_error(warm.exponents, ref.exponents, s.omega) <= warm.error_estimate + ref.error_estimate
    assert warm.stable == ref.stable


def test_driveline_point_warm_started_from_a_neighbour():
    # Two driveline points 1e-3 apart in f0 (Fig. 4(d) domain): the second,
    # warm-started at the first one's truncation, is accepted after one
    # eigensolve and agrees with the time domain within its estimate.
    fac = driveline_factory(c_d=0.004)
    first = hill.analyze(fac(0.966, 7.5), tol=1e-8)
    s = fac(0.967, 7.5)
    warm = hill.analyze(s, tol=1e-8, guess=first.harmonics)
    ref = floquet_ref.analyze(s)
    assert warm.info["single_level"]
    assert wrapped_error(warm.exponents, ref.exponents, s.omega) <= warm.error_estimate + ref.error_estimate


def test_warm_start_through_a_near_degenerate_cluster_keeps_every_class():
    """The driveline at f0 = 0.5625 (5 deg, c_d = 0.004), warm-started from f0 / 1.01 (the speed sweep of bench_core).

    Its f1 cluster holds four classes within 0.006 omega (two bending
    planes, +-) whose conjugates fold next to them; from 1% away one start
    converged onto the mirror of another's class.  The repair must restart
    only one of the two (not both, onto the missed class and its mirror) and
    from the central copy of its Ritz pair, so that the structured solve
    succeeds without the dense restart, and the exponents agree with the
    time domain within the two error estimates.
    """
    d = hill.Driveline.offset(5.0, c_d=0.004)
    prev = hill.analyze(d.system(0.5625 / 1.01), tol=1e-8)
    s = d.system(0.5625)
    warm = hill.analyze(s, tol=1e-8, guess=prev)
    ref = floquet_ref.analyze(s)
    assert "structured-failed" not in warm.info["timings"], warm.info["timings"]
    assert warm.converged
    assert wrapped_error(warm.exponents, ref.exponents, s.omega) <= warm.error_estimate + ref.error_estimate


@pytest.mark.parametrize("point", [(0.3, 9.0), (1.5, 8.0), (3.0, 9.5)])
def test_over_resolved_guess_starts_at_a_smaller_truncation(point):
    # A neighbour analysed at 10 harmonics (first-order corrections 1e-19
    # to 1e-26 there) is a start for its exponents, not a truncation to
    # keep: the warm analysis begins where the neighbour's eigenvectors say
    # the edge is resolved, is accepted there alone, and agrees with the
    # time domain within the two estimates.  On the code before, it ran at
    # 10 harmonics.
    fac = driveline_factory(c_d=0.004)
    x, y = point
    first = hill.analyze(fac(x, y), tol=1e-8, harmonics=10)
    s = fac(x * 1.001, y)
    warm = hill.analyze(s, tol=1e-8, guess=first)
    ref = floquet_ref.analyze(s)
    assert warm.harmonics < 10 and warm.info["single_level"] and warm.converged
    assert wrapped_error(warm.exponents, ref.exponents, s.omega) <= warm.error_estimate + ref.error_estimate


def test_resolved_guess_keeps_its_truncation():
    # A guess whose own edge is not over-resolved (the adaptive result of
    # a point) is started at its truncation, as before.
    fac = driveline_factory(c_d=0.004)
    first = hill.analyze(fac(1.5, 8.0), tol=1e-8)
    warm = hill.analyze(fac(1.5015, 8.0), tol=1e-8, guess=first)
    assert warm.harmonics >= first.harmonics


@pytest.mark.parametrize("bad", [0, -2, 2.5, True, "4"])
def test_bad_guess_is_refused(bad):
    with pytest.raises(ValueError, match="guess must be a positive integer"):
        hill.analyze(mathieu(1.0, 0.2), guess=bad)


def test_chain_start_is_extrapolated_along_a_line():
    """The next start of a chain, from its last two results, is second-order accurate:
    along a row of the driveline chart its exponents are much closer to the new
    point's than the last result's are (first order)."""
    from hill.models import Driveline, driveline_factory
    from hill.sweep import _extrapolated_start

    fac = driveline_factory(Driveline(c_d=0.004), x="f0", y="offset_deg")
    pts = [np.array([f0, 5.0]) for f0 in (1.30, 1.31, 1.32)]
    r0 = hill.analyze(fac(*pts[0]), tol=1e-10)
    r1 = hill.analyze(fac(*pts[1]), tol=1e-10, guess=r0)  # a chain: r1 started from r0
    r2 = hill.analyze(fac(*pts[2]), tol=1e-10)
    start = _extrapolated_start([(pts[0], r0), (pts[1], r1)], pts[2])
    omega = r2.omega
    truth = r2.info["start"][0]

    def err(lam):
        d = lam[:, None] - truth[None, :]
        d = np.abs(d - 1j * omega * np.round(d.imag / omega))
        return d.min(axis=1).max()

    first, second = err(r1.info["start"][0]), err(start.info["start"][0])
    # a smooth motion over steps h = 0.01: the first-order error ~ |lam'| h, the
    # second-order one ~ |lam''| h^2 / 2 (the worst of the 18 exponents measured
    # 3.7e-4 against 2.6e-5 here); a start no better than the last result fails
    assert second < 0.1 * first, (first, second)
    assert start.info["start"][1] is r1.info["start"][1]  # the newest eigenvectors
    # behind the last point, or off the line: the last result unchanged
    assert _extrapolated_start([(pts[0], r0), (pts[1], r1)], pts[0]) is r1
    assert _extrapolated_start([(pts[0], r0), (pts[1], r1)], pts[1] + np.array([0.0, 0.05])) is r1


def test_chain_start_keeps_exponents_that_jump():
    """An exponent whose change is not small next to its separation from the others
    (a reordered or shifted class) is not extrapolated."""
    from dataclasses import replace

    from hill.sweep import _extrapolated_start

    r = hill.analyze(hill.examples.mathieu(1.0, 0.5))
    lam, Q = r.info["start"]
    moved = lam.copy()
    moved[0] = moved[0] + 0.6 * np.min(np.abs(lam[0] - lam[1:]))  # a jump, not a motion
    r0 = replace(r, info={**r.info, "start": (moved, Q)})
    out = _extrapolated_start([(np.array([0.0, 0.0]), r0), (np.array([1.0, 0.0]), r)], np.array([2.0, 0.0]))
    assert out is r or np.allclose(out.info["start"][0][0], lam[0])
