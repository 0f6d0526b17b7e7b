"""The quadratic basis of the driveline's coefficient groups (hill.models.quadratic_basis).

The reference is the transcribed Appendix A (``Driveline._grouped_exact``):
the basis is an exact identity for quadratics, so the two may differ only
by the rounding of a sum of ten products of numbers of size <= 1, a few
units of 1e-16 relative to the largest entry (bound used: 1e-14).
"""

import warnings

import numpy as np
import pytest

from hill.models import Driveline, ValidityWarning
from hill.models.driveline import _group_basis
from hill.models.quadratic_basis import quadratic_basis

ROUNDING = 1e-14


def _models(seed, count):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        base = Driveline(c_d=rng.uniform(0.0, 0.2), mu=rng.uniform(0.1, 0.5), eps=rng.uniform(0.008, 0.02))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ValidityWarning)
            yield base.replace(delta=rng.uniform(-0.2, 0.2), gamma=rng.uniform(-0.2, 0.2),
                               tau=rng.uniform(-1.0, 1.0) * base.tau_max)


def test_basis_reproduces_the_transcribed_brackets():
    for model in _models(3, 40):
        fast, exact = model._grouped, model._grouped_exact()
        assert set(fast) == set(exact)
        for key, powers in exact.items():
            assert set(fast[key]) == set(powers)
            for p, a in powers.items():
                assert np.max(np.abs(fast[key][p] - a)) <= ROUNDING * max(1.0, np.max(np.abs(a))), (key, p)


def test_aligned_unloaded_model_is_bitwise_the_transcription():
    """At zero angles and torque the basis returns its own sample: the couplings
    vanish exactly, so the system is constant (its harmonics are trimmed)."""
    model = Driveline(c_d=0.004)
    fast, exact = model._grouped, model._grouped_exact()
    for key, powers in exact.items():
        for p, a in powers.items():
            assert np.array_equal(fast[key][p], a)
    assert model.system(1.0).bandwidth == 0


@pytest.mark.parametrize("gamma_sign", [-1.0, 1.0])
def test_zero_entries_stay_exactly_zero(gamma_sign):
    """Offset misalignment (gamma = -delta) zeros the (delta + gamma)^2 terms, equal
    angles the (delta - gamma)^2 ones, exactly in the transcription and here."""
    d = np.radians(6.0)
    model = Driveline(c_d=0.01, delta=d, gamma=gamma_sign * d, tau=0.5 * Driveline().tau_max)
    fast, exact = model._grouped, model._grouped_exact()
    for key, powers in exact.items():
        for p, a in powers.items():
            assert np.array_equal(fast[key][p] == 0.0, a == 0.0), (key, p)


def test_basis_refuses_a_cubic():
    """An entry of degree three fails the off-star check (no basis, direct evaluation)."""
    assert quadratic_basis(lambda x: {"a": np.array([x[0] * x[1] + x[2] ** 2])}, 3) is not None
    assert quadratic_basis(lambda x: {"a": np.array([x[0] * x[1] * x[2]])}, 3) is None


def test_models_without_a_basis_use_the_transcription(monkeypatch):
    import hill.models.driveline as dl

    monkeypatch.setattr(dl, "_group_basis", lambda key: None)
    model = Driveline.offset(3.0)
    fast, exact = model._grouped, model._grouped_exact()
    assert all(np.array_equal(fast[k][p], exact[k][p]) for k in exact for p in exact[k])


def test_basis_is_kept_per_parameter_set():
    a = Driveline.offset(2.0, c_d=0.003)
    b = Driveline.offset(7.0, c_d=0.003)
    key = lambda m: tuple(getattr(m, f) for f in ("eps", "xi_v", "eps_shear", "nu", "mu", "c_d"))
    assert key(a) == key(b) and _group_basis(key(a)) is _group_basis(key(b))
    assert _group_basis(key(a)) is not None


def _transcribed_system(model, f0, monkeypatch):
    """``model.system(f0)`` built from the transcribed brackets alone (no basis)."""
    import hill.models.driveline as dl

    with monkeypatch.context() as m:
        m.setattr(dl, "_system_basis", lambda key: None)
        m.setattr(dl, "_group_basis", lambda key: None)
        return model.replace().system(f0)  # a fresh model: its cached groups are rebuilt


def test_system_from_the_folded_basis_is_the_transcription(monkeypatch):
    """``Driveline.system`` sums the nine coefficient groups in one product of the
    basis folded by power; it must give the transcription's coefficients to rounding
    (the same bound as the basis itself: a sum of some thirty terms)."""
    rng = np.random.default_rng(7)
    for model in _models(11, 40):
        f0 = rng.uniform(0.05, 4.0)
        try:
            fast = model.system(f0)
        except ValueError:
            # M(t) nearly singular (angles of 0.2 rad at the full torque): refused by both
            with pytest.raises(ValueError, match="M\\(t\\)"):
                _transcribed_system(model, f0, monkeypatch)
            continue
        exact = _transcribed_system(model, f0, monkeypatch)
        for name in "MCK":
            a, b = fast.coefficients[name], exact.coefficients[name]
            assert a.shape == b.shape
            assert np.max(np.abs(a - b)) <= ROUNDING * max(1.0, np.max(np.abs(b))), name


@pytest.mark.parametrize("gamma_sign", [-1.0, 1.0])
def test_folded_system_keeps_the_transcription_zeros(gamma_sign, monkeypatch):
    d = np.radians(6.0)
    model = Driveline(c_d=0.01, delta=d, gamma=gamma_sign * d, tau=0.5 * Driveline().tau_max)
    fast, exact = model.system(1.3), _transcribed_system(model, 1.3, monkeypatch)
    for name in "MCK":
        assert np.array_equal(fast.coefficients[name] == 0.0, exact.coefficients[name] == 0.0), name
