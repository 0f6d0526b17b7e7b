"""The Koopman-Hill projection against the time-domain monodromy matrix."""

import numpy as np
import pytest

import floquet_ref
import hill
from hill import koopman

from .references import mathieu, random_system, wrapped_error


@pytest.mark.parametrize(
    "system",
    [
        mathieu(1.0, 1.0),  # inside the first tongue: multipliers -exp(+-mu T)
        mathieu(3.0, 2.0),
        random_system(np.random.default_rng(1), 3, omega=2.0, depth=0.05),
    ],
    ids=["mathieu-tongue", "mathieu-stable", "random-3"],
)
def test_monodromy_converges_to_the_time_domain_one(system):
    # The projection's error falls geometrically with N (measured 1e-3,
    # 3e-10, 1e-13 at N = 4, 8, 12 on Mathieu q = 1): at N = 12 it is at the
    # DOP853 reference's own level, and it decreases from N = 4 to 12.
    ref = floquet_ref.analyze(system)
    errors = [wrapped_error(koopman.exponents(system, N), ref.exponents, system.omega) for N in (4, 8, 12)]
    assert errors[0] > errors[2]
    assert errors[2] <= 1e-11 + ref.error_estimate
    Phi = koopman.monodromy(system, 12)
    assert Phi.shape == (system.state_dim, system.state_dim) and np.isrealobj(Phi)
    # Liouville: det(Phi) = exp(T * mean trace of A(t))
    assert np.linalg.det(Phi) == pytest.approx(np.exp(system.period * system.mean_trace().real), rel=1e-9)


def test_bad_truncation_is_refused():
    with pytest.raises(ValueError, match="harmonics"):
        koopman.monodromy(mathieu(1.0, 1.0), 0)


def test_timings_split_the_solve():
    s = random_system(np.random.default_rng(4), 4, omega=2.0, depth=0.03)
    r = hill.analyze(s)
    t = r.info["timings"]
    assert t and all(v >= 0 for v in t.values())
    assert set(t) <= {"start", "structured", "structured-failed", "dense-eig", "selection", "correction"}
    assert sum(t.values()) <= r.info["time"]
