"""Hill's method against the time-domain monodromy reference on random systems."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import floquet_ref
import hill

from .references import random_system, wrapped_error


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 9),
    seed=st.integers(0, 2**32 - 1),
    omega=st.floats(0.7, 3.0),
    depth=st.floats(0.0, 0.08),
    vary_mass=st.booleans(),
)
def test_random_systems_agree_to_1e8(n, seed, omega, depth, vary_mass):
    # Well-conditioned random systems (natural frequencies 1..4, modulation up
    # to 8% in M, C and K).  Hill converged to 1e-10 and DOP853 at rtol 1e-12
    # are each accurate to ~1e-10 for simple exponents; 1e-8 is the issue's
    # agreement target and leaves room for exponents whose condition number
    # is up to ~100 (close pairs).
    rng = np.random.default_rng(seed)
    s = random_system(rng, n, omega=omega, depth=depth, vary_mass=vary_mass)
    h = hill.analyze(s, tol=1e-10)
    r = floquet_ref.analyze(s, tol=1e-8)
    assert h.exponents.shape == r.exponents.shape == (2 * n,)
    assert wrapped_error(h.exponents, r.exponents, omega) < 1e-8
    assert h.stable == r.stable


def test_mathieu_with_time_varying_mass_agrees():
    # (1 + 0.3 cos t) x'' + 0.02 x' + (1.1 + 0.4 sin 2t) x = 0: time-varying
    # mass enters Hill as a pencil; the monodromy integrates M(t)^-1 directly.
    s = hill.PeriodicSystem.from_fourier(
        1.0,
        M={0: [[1.0]], 1: ([[0.3]], [[0.0]])},
        C=[[0.02]],
        K={0: [[1.1]], 2: ([[0.0]], [[0.4]])},
    )
    h = hill.analyze(s)
    r = floquet_ref.analyze(s)
    assert wrapped_error(h.exponents, r.exponents, 1.0) < 1e-9  # both to ~1e-10
