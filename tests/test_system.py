"""PeriodicSystem: construction, evaluation and validation."""

import math
import numpy as np
import pytest

import hill


def test_fourier_convention_matches_cos_sin():
    # X(t) = X0 + Xc cos(w t) + Xs sin(w t), evaluated independently here
    rng = np.random.default_rng(1)
    X0, Xc, Xs, Xc2, Xs2 = (rng.standard_normal((3, 3)) for _ in range(5))
    s = hill.PeriodicSystem.from_fourier(1.7, M=np.eye(3), K={0: X0, 1: (Xc, Xs), 2: (Xc2, Xs2)})
    for t in (0.0, 0.3, 2.1):
        w = 1.7 * t
        expect = X0 + Xc * np.cos(w) + Xs * np.sin(w) + Xc2 * np.cos(2 * w) + Xs2 * np.sin(2 * w)
        M, C, K = s.at(t)
        np.testing.assert_allclose(K, expect, rtol=0, atol=1e-14)  # rounding of a few terms
        np.testing.assert_array_equal(C, 0.0)
        np.testing.assert_array_equal(M, np.eye(3))
    assert s.n == 3 and s.state_dim == 6 and s.bandwidth == 2
    assert s.period == pytest.approx(2 * np.pi / 1.7, rel=1e-15)


def test_first_order_and_state_matrix():
    A0 = np.array([[0.0, 1.0], [-2.0, -0.1]])
    s = hill.PeriodicSystem.first_order(3.0, {0: A0, 1: (0.1 * np.eye(2), 0 * np.eye(2))})
    np.testing.assert_allclose(s.at(0.0), A0 + 0.1 * np.eye(2), atol=1e-15)
    np.testing.assert_allclose(s.state_matrix(0.0), s.at(0.0), atol=0)
    assert s.order == 1 and s.n == 2 and s.state_dim == 2


def test_second_order_state_matrix_uses_mass():
    M = np.array([[2.0, 0.0], [0.0, 4.0]])
    K = np.array([[2.0, -1.0], [-1.0, 4.0]])
    s = hill.PeriodicSystem.from_fourier(1.0, M=M, K=K)
    A = s.state_matrix(0.0)
    np.testing.assert_allclose(A[2:, :2], -np.linalg.solve(M, K), atol=1e-15)
    np.testing.assert_allclose(A[:2, 2:], np.eye(2))


def test_immutable():
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], K=[[1.0]])
    with pytest.raises(Exception):
        s.omega = 2.0
    with pytest.raises(ValueError):
        s.coefficients["K"][0, 0, 0] = 5.0  # read-only array


def test_shifted_moves_time_origin():
    s = hill.PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[1.0]], 1: ([[0.3]], [[0.1]])})
    s2 = s.shifted(0.4)
    np.testing.assert_allclose(s2.at(0.1)[2], s.at(0.5)[2], atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(omega=0.0, M=[[1.0]], K=[[1.0]]), "omega"),
        (dict(omega=-1.0, M=[[1.0]], K=[[1.0]]), "omega"),
        (dict(omega=float("nan"), M=[[1.0]], K=[[1.0]]), "omega"),
        (dict(omega=1.0, M=[[1.0]], K=None), "K is required"),
        (dict(omega=1.0, M=[[1.0, 0.0]], K=[[1.0]]), "M\\[0\\] must be a square"),
        (dict(omega=1.0, M=np.eye(2), K=[[1.0]]), "K is 1x1 but M is 2x2"),
        (dict(omega=1.0, M=np.eye(2), C=np.eye(3), K=np.eye(2)), "C is 3x3"),
        (dict(omega=1.0, M=[[1.0]], K=[[np.inf]]), "K\\[0\\] has non-finite"),
        (dict(omega=1.0, M=[[1.0]], K={0: [[1.0]], 1: [[1.0]]}), "pair"),
        (dict(omega=1.0, M=[[1.0]], K={-1: [[1.0]]}), "keys must be harmonic"),
        (dict(omega=1.0, M=[[0.0]], K=[[1.0]]), "M\\(t\\) is singular"),
        # mean is fine but the modulated mass crosses zero at t = 0
        (dict(omega=1.0, M={0: [[1.0]], 1: ([[-1.0]], [[0.0]])}, K=[[1.0]]), "M\\(t\\) is singular"),
        (dict(omega=1.0, M=[["a"]], K=[[1.0]]), "numeric"),
    ],
)
def test_validation_errors_name_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hill.PeriodicSystem.from_fourier(**kwargs)


def test_complex_coefficients_allowed():
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], K={0: [[1.0 + 0.1j]]})
    assert not s.is_real
    assert np.iscomplexobj(s.at(0.0)[2])


def test_mass_mean_bound_is_sufficient_and_falls_back_to_sampling():
    """The one-SVD mass test (Weyl's bound about the mean) and the Cholesky floor never accept a bad mass.

    Where it accepts, the condition number on a fine sampling of the period
    must be within the limit; where the modulation is too large for it
    (``I + diag(0.95, -0.95) cos t + [[0, 1], [-1, 0]] sin t``: the 2-norms
    of its harmonics add to e = 1.38 > sigma_min(M_0) = 1, and
    sigma_min(M(t)) dips to 0.05, below both Cholesky floors), the sampled
    check must still accept the mass (its true condition is 39, at t = 0).
    """
    from hill.system import MAX_MASS_CONDITION, PeriodicSystem, _evaluate_many

    rng = np.random.default_rng(4)
    accepted = 0
    for _ in range(40):
        M0 = rng.standard_normal((4, 4)) + 4 * np.eye(4)
        Mc, Ms = (rng.uniform(0, 0.6) * rng.standard_normal((4, 4)) for _ in range(2))
        try:
            s = hill.PeriodicSystem.from_fourier(1.0, M={0: M0, 1: (Mc, Ms)}, K=np.eye(4))
        except ValueError:
            continue
        if PeriodicSystem._mass_certified_by_mean(s.coefficients["M"]) or \
                s._mass_certified_by_floor(s.coefficients["M"]):
            accepted += 1
            sv = np.linalg.svd(_evaluate_many(s.coefficients["M"], 1.0, np.linspace(0, 2 * np.pi, 4001)),
                               compute_uv=False)
            assert np.all(sv[:, 0] / sv[:, -1] <= MAX_MASS_CONDITION)
            assert sv[:, -1].min() > 0
    assert accepted >= 5  # the draw has small modulations too: the fast path is exercised
    wide = {0: np.eye(2), 1: (np.diag([0.95, -0.95]), np.array([[0.0, 1.0], [-1.0, 0.0]]))}
    s = hill.PeriodicSystem.from_fourier(1.0, M=wide, K=np.eye(2))
    assert not PeriodicSystem._mass_certified_by_mean(s.coefficients["M"])
    # the floors need sigma_min(M(t)) > sigma_min(M_0) / 2 = 0.5 or, failing that, > / 8 = 0.125
    # at every sample: not here (0.05 at t = 0) ...
    assert not s._mass_certified_by_floor(s.coefficients["M"])
    assert s._mass_floor > 0  # ... and the sampled check certified it
    # I + 0.45 diag(+-1) cos t: the 2-norms of the harmonics add to e = 0.45, so the
    # mean test certifies sigma_min(M(t)) >= 0.55, which is exact (at t = 0, pi);
    # the Frobenius norms (0.675 each, 1.35 > 1) could not have; the floor test agrees
    nine = {0: np.eye(9), 1: (0.45 * np.diag((-1.0) ** np.arange(9)), np.zeros((9, 9)))}
    s9 = hill.PeriodicSystem.from_fourier(1.0, M=nine, K=np.eye(9))
    assert PeriodicSystem._mass_certified_by_mean(s9.coefficients["M"]) == pytest.approx(0.55, rel=1e-12)
    assert s9._mass_certified_by_floor(s9.coefficients["M"])
    # the driveline at 9.9 deg and half the maximum torque dips to a quarter of its mean's
    # sigma_min: the eighth floor certifies it, and what it proves (sigma_min(M(t)) >= s / 2)
    # holds on a dense sampling
    from hill.models import Driveline, driveline_factory

    d = driveline_factory(Driveline(c_d=0.003), x="f0", y="offset_deg", tau_frac=0.5)(1.0, 9.9)
    Md = d.coefficients["M"]
    assert d._mass_certified_by_floor(Md)
    sv = np.linalg.svd(_evaluate_many(Md, d.omega, np.linspace(0, d.period, 4001)), compute_uv=False)
    mean_min = np.linalg.svd(Md, compute_uv=False)[1, -1]
    assert sv[:, -1].min() < 0.5 * mean_min  # the half floor could not have certified it
    assert sv[:, -1].min() >= 0.125 * mean_min / 2
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M={0: np.eye(2), 1: (np.diag([1.0, 0.5]), np.zeros((2, 2)))},
                                         K=np.eye(2))


def test_remembered_mass_certificate_is_for_that_mass_only():
    # a certified mass is remembered; a singular one differing from it in one
    # entry must still be refused (the key is the coefficients themselves)
    ok = {0: np.eye(2), 1: (np.diag([0.5, 0.2]), np.zeros((2, 2)))}
    hill.PeriodicSystem.from_fourier(1.0, M=ok, K=np.eye(2))
    hill.PeriodicSystem.from_fourier(3.0, M=ok, K=np.eye(2))  # same M(t), other omega
    bad = {0: np.eye(2), 1: (np.diag([0.5, 1.0]), np.zeros((2, 2)))}
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M=bad, K=np.eye(2))


def test_mass_check_bisects_to_a_dip_and_refuses_a_singular_mass():
    # The driveline at tau = tau_max (the edge of its validity, Figs. 8d, 9d):
    # at 8 deg offset M(t) dips but stays regular; at 9 deg det M(t) changes
    # sign within the period, so M(t) is singular somewhere, whatever the
    # samples.  The check must accept the first and refuse the second; an
    # independent dense sampling decides which is which.
    from hill.models import Driveline, driveline_factory
    from hill.system import MAX_MASS_CONDITION, _evaluate_many

    f = driveline_factory(Driveline(), x="f0", y="offset_deg", tau_frac=1.0)
    regular = f(0.55, 8.0)
    ts = np.linspace(0.0, regular.period, 20001)
    sv = np.linalg.svd(_evaluate_many(regular.coefficients["M"], regular.omega, ts), compute_uv=False)
    assert sv[:, -1].min() > 0 and (sv[:, 0] / sv[:, -1]).max() <= MAX_MASS_CONDITION
    with pytest.raises(ValueError, match="singular"):
        f(0.55, 9.0)
    # the same mass, evaluated without the check: det M(t) changes sign
    model, f0 = f.model(0.55, 9.0)
    M0, Mc, Ms = (model._combine(model._grouped[("M", key)].items(), f0) for key in (0, "c", "s"))
    t = np.linspace(0.0, np.pi / f0, 20001)
    det = np.linalg.det(M0 + np.cos(2 * f0 * t)[:, None, None] * Mc + np.sin(2 * f0 * t)[:, None, None] * Ms)
    assert det.min() < 0 < det.max()


@pytest.mark.parametrize("n, H, real", [(1, 1, True), (3, 1, True), (4, 2, False), (9, 1, True)])
def test_second_order_mass_floor_is_a_lower_bound_over_its_interval(n, H, real):
    """The midpoint floors of the bisected mass check never exceed sigma_min(M(t)) on their intervals.

    Masses with a dip built in (sigma_min(M(t0)) set to 1e-3 .. 1e-1, the
    regime of the driveline at tau = tau_max), random midpoints and
    half-widths; the reference is a dense sampling of each interval, which
    can only overestimate the minimum, so a floor above it is a false
    certificate.
    """
    from hill.system import _evaluate_many

    rng = np.random.default_rng(n * 10 + H)
    omega = 1.7
    certified = 0
    for trial in range(12):
        X = rng.standard_normal((2 * H + 1, n, n)) + (0 if real else 1j * rng.standard_normal((2 * H + 1, n, n)))
        if real:  # exponential coefficients of a real M(t): X_{-h} = conj(X_h)
            X[:H] = np.conj(X[:H:-1])
            X[H] = X[H].real
        t0 = rng.uniform(0, 2 * np.pi / omega)
        U, sv, Vh = np.linalg.svd(_evaluate_many(X, omega, np.array([t0]))[0])
        dip = 10.0 ** rng.uniform(-3, -1)
        # move the mean so that M(t0)'s smallest singular value is dip (real stays real)
        X[H] = X[H] - (sv[-1] - dip) * np.outer(U[:, -1], Vh[-1])
        if real:
            X[H] = X[H].real
        s = hill.PeriodicSystem.from_fourier(omega, M=np.eye(n), K=np.eye(n))  # a system to call the method on
        object.__setattr__(s, "coefficients", {**s.coefficients, "M": X})
        s.__dict__.pop("_exactly_real", None)
        ts = t0 + rng.uniform(-0.3, 0.3, 6)
        r = 10.0 ** rng.uniform(-4, -1.5, 6)
        k = np.abs(np.arange(-H, H + 1))
        top = np.linalg.svd(X, compute_uv=False)[:, 0]
        L, L2 = omega * float(k @ top), omega ** 2 * float(k ** 2 @ top)
        _, smin, floors = s._mass_midpoints(X, ts, r, L, L2)
        for c, h, f in zip(ts, r, floors):
            dense = np.linalg.svd(_evaluate_many(X, omega, np.linspace(c - h, c + h, 2001)), compute_uv=False)[:, -1]
            assert f <= dense.min() * (1 + 1e-12), (f, dense.min())
            certified += f > 0
    assert certified > 10  # the bound decides intervals, not only refuses them


def test_tiny_singular_mass_is_refused():
    # m (1 + cos t) with m = 2.4e-293 (found by the fuzz test): singular at
    # t = pi; the squares in a Frobenius norm underflowed, the modulation
    # looked like zero and the mean test certified it
    m = 2.4393957707621618e-293
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M={0: [[m]], 1: ([[m]], [[0.0]])}, K=[[1.0]])
    Mc = np.array([[[m / 2]], [[m]], [[m / 2]]], dtype=complex)
    assert not hill.PeriodicSystem._mass_certified_by_mean(Mc)
    # the same shape at ordinary size is refused too, and a regular tiny mass accepted
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[1.0]], [[0.0]])}, K=[[1.0]])
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: [[m]], 1: ([[0.5 * m]], [[0.0]])}, K=[[1.0]])
    assert s.n == 1


def test_mass_with_zero_mean_is_analysed_or_flagged_never_a_traceback():
    # M(t) a rotation (orthogonal at every t, mean zero): the structured
    # chain meets an exactly singular block; the dense path must take over
    # and the result say whether it converged (here it does not at the
    # default truncation limit: the monodromy differs by 0.1)
    import warnings

    s = hill.PeriodicSystem.from_fourier(1.0, M={0: np.zeros((2, 2)), 1: (np.eye(2), np.array([[0, 1.0], [-1, 0]]))},
                                         K=np.eye(2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        r = hill.analyze(s, tol=1e-6)
    assert "structured" not in r.info["eigensolvers"][-1]
    assert r.converged == (r.error_estimate <= 1e-6)


def test_real_mass_sampling_matches_complex_and_complex_masses_keep_the_complex_path():
    """The mass check's real evaluation of ``M(t)`` equals the complex sum; complex masses are not taken for real."""
    from hill.system import _evaluate_many, _evaluate_many_real, _is_exactly_real

    rng = np.random.default_rng(11)
    spec = {0: rng.standard_normal((3, 3)) + 8 * np.eye(3),
            1: (rng.standard_normal((3, 3)), rng.standard_normal((3, 3))),
            3: (rng.standard_normal((3, 3)), rng.standard_normal((3, 3)))}
    s = hill.PeriodicSystem.from_fourier(1.7, M=spec, K=np.eye(3))
    Mc = s.coefficients["M"]
    assert _is_exactly_real(Mc)
    ts = rng.uniform(0, s.period, 9)
    # the two sums differ only by rounding: a few eps times the sum of |M_h|
    bound = 16 * np.finfo(float).eps * np.abs(Mc).sum(axis=0).max()
    assert np.abs(_evaluate_many_real(Mc, s.omega, ts) - _evaluate_many(Mc, s.omega, ts)).max() <= bound
    # and both equal the user's cosine/sine series
    t = ts[0]
    direct = spec[0] + spec[1][0] * np.cos(1.7 * t) + spec[1][1] * np.sin(1.7 * t) \
        + spec[3][0] * np.cos(5.1 * t) + spec[3][1] * np.sin(5.1 * t)
    assert np.abs(_evaluate_many_real(Mc, s.omega, ts[:1])[0] - direct).max() <= bound
    c = hill.PeriodicSystem.from_fourier(1.0, M={0: np.eye(2), 1: (0.1j * np.eye(2), np.zeros((2, 2)))},
                                         K=np.eye(2))
    assert not _is_exactly_real(c.coefficients["M"])


def test_masses_near_a_checked_one_are_certified_from_it_and_singular_ones_still_refused():
    """Weyl's inequality from an anchor: the derived floor is a true lower bound; a singular mass never passes."""
    from hill import system as sysmod

    sysmod._MASS_ANCHORS.clear()
    sysmod._CERTIFIED_MASSES.clear()
    rng = np.random.default_rng(7)
    M0 = rng.standard_normal((5, 5)) + 5 * np.eye(5)
    Mc, Ms = 0.4 * rng.standard_normal((5, 5)), 0.4 * rng.standard_normal((5, 5))
    base = hill.PeriodicSystem.from_fourier(1.3, M={0: M0, 1: (Mc, Ms)}, K=np.eye(5))
    assert len(sysmod._MASS_ANCHORS) == 1  # the full check ran and left an anchor
    ts = np.linspace(0.0, base.period, 2001)
    for size in (1e-9, 1e-5, 1e-3):
        D = size * rng.standard_normal((3, 5, 5))
        near = hill.PeriodicSystem.from_fourier(1.3, M={0: M0 + D[0], 1: (Mc + D[1], Ms + D[2])}, K=np.eye(5))
        Mnear = near.coefficients["M"]
        derived = sysmod._floor_from_anchors(Mnear)
        assert 0 < derived <= base._mass_floor  # certified from the anchor, never above its floor
        assert near._mass_floor == derived
        sv = np.linalg.svd(sysmod._evaluate_many(Mnear, 1.3, ts), compute_uv=False)
        assert sv[:, -1].min() >= derived  # a true lower bound
    assert len(sysmod._MASS_ANCHORS) == 1  # derived certificates do not become anchors
    # I + 0.7 diag(1, -1) cos t is certified (sigma_min 0.3); I + diag(1, -1) cos t, singular
    # at t = 0, is 0.42 away in the anchor's metric, above a quarter of its floor: the full check refuses it
    hill.PeriodicSystem.from_fourier(1.0, M={0: np.eye(2), 1: (0.7 * np.diag([1.0, -1.0]), np.zeros((2, 2)))},
                                     K=np.eye(2))
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M={0: np.eye(2), 1: (np.diag([1.0, -1.0]), np.zeros((2, 2)))},
                                         K=np.eye(2))


def test_balanced_coordinates_keep_a_certified_mass_floor():
    """``hill.solver._scaled`` carries the mass floor over as ``min(d)^2`` times it: a true lower bound there."""
    from hill.solver import _balancing, _scaled
    from hill.system import _evaluate_many

    rng = np.random.default_rng(3)
    n = 14
    M0 = np.diag(10.0 ** rng.uniform(-3, 2, n)) + 0.01 * rng.standard_normal((n, n))
    Mc = 0.05 * np.diag(np.diag(M0)) * rng.uniform(-1, 1, n)
    K = np.diag(10.0 ** rng.uniform(0, 4, n))
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: M0, 1: (Mc, np.zeros((n, n)))}, K=K)
    d = _balancing(s)
    assert d is not None and d.min() < d.max()  # coordinates of very different scales
    b = _scaled(s, d)
    sv = np.linalg.svd(_evaluate_many(b.coefficients["M"], 1.0, np.linspace(0, b.period, 1001)), compute_uv=False)
    assert 0 < b._mass_floor <= sv[:, -1].min()
    assert b._mass_floor == pytest.approx(s._mass_floor * d.min() ** 2, rel=1e-15)


@pytest.mark.parametrize("a", [0.3, 0.9, 0.99])
def test_mean_trace_of_a_nearly_singular_mass_matches_the_closed_form(a):
    """M(t) = 1 + a cos t, C = c: mean of trace(-M^-1 C) = -c / sqrt(1 - a^2)
    (the mean of 1 / (1 + a cos t)).  Near a = 1 the integrand's poles approach
    the real axis and the trapezoidal rule converges slowly (rate
    (1 - sqrt(1 - a^2)) / a per sample: 0.87 at a = 0.99, so 128 samples
    leave 1.3e-7 of 4.96); the doubling rule must keep going.  Bound: a few ulps of
    the result (the trapezoidal sum of a few hundred terms)."""
    c = 0.7
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[a]], [[0.0]])}, C=[[c]], K=[[1.0]])
    exact = -c / np.sqrt(1.0 - a * a)
    assert abs(s.mean_trace() - exact) <= 1e-14 * abs(exact)


@pytest.mark.parametrize("size", [1e-300, 1e-200, 1e-120, 1.0, 1e120, 1e250])
def test_anchor_distance_is_the_sum_of_frobenius_norms_at_every_scale(size):
    """``sum_h |D_h|_F`` of the anchor test against numpy's norm of a unit matrix, scaled exactly by a power of two."""
    from hill.system import _frobenius_sum

    rng = np.random.default_rng(3)
    E = rng.standard_normal((3, 4, 4)) + 1j * rng.standard_normal((3, 4, 4))
    exact = float(np.sum(np.linalg.norm(E, axis=(1, 2))))
    scale = 2.0 ** round(math.log2(size))  # scaling by a power of two is exact
    # the squares of the scaled entries underflow or overflow at the ends of this
    # range; the sum must not: relative error at the rounding of a few dozen terms
    assert _frobenius_sum(E * scale) == pytest.approx(exact * scale, rel=1e-14)
    assert _frobenius_sum(np.zeros((3, 4, 4), complex)) == 0.0
    assert _frobenius_sum(np.full((3, 4, 4), np.inf + 0j)) == np.inf
