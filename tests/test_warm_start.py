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


@pytest.mark.parametrize("bad", [0, -2, 2.5, True, "4"])
def test_bad_guess_is_refused(bad):
    with pytest.raises(ValueError, match="guess must be a positive integer"):
        hill.analyze(mathieu(1.0, 0.2), guess=bad)
