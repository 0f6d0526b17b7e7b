"""Tests of the time-domain reference :mod:`floquet_ref` against closed forms.

References (see /work/shared/REFERENCES.md): the Ince-Strutt chart from
``scipy.special.mathieu_a`` / ``mathieu_b``, the matrix exponential for
constant coefficients (``scipy.linalg.expm``), Liouville's formula, and the
stability function of the two-stage Gauss method, the (2,2) Pade approximant
of exp (Hairer and Wanner, Solving ODEs II, Sec. IV.3).  No expected number
is produced by this project's own code.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.special
from scipy.optimize import linear_sum_assignment

from hill import ConvergenceWarning, FloquetResult, PeriodicSystem, canonical_exponents

import floquet_ref

METHODS = sorted(floquet_ref.INTEGRATORS)

#: DOP853 at the default rtol=1e-12: its global error is a modest multiple of
#: the tolerance (tolerance proportionality, Hairer, Norsett and Wanner I,
#: Sec. II.4); 1e3 x rtol leaves room for error growth over one period of the
#: O(1)-norm systems used here (|A| T < 15).
DOP853_REL_TOL = 1e-9

#: Local error constant of the two-stage Gauss method for constant A:
#: exp(z) - R22(z) = z^5 / 720 + O(z^6) (Pade error constant k! j! /
#: ((k+j)! (k+j+1)!) with k = j = 2).
PADE22_ERROR_CONSTANT = 1.0 / 720.0

#: Pure rounding: the Gauss step map for constant A is the (2,2) Pade
#: approximant up to a few eps per step; 200 steps, a balanced product and
#: a solve of condition ~1 give well under 1e3 eps ~ 2e-13.
GAUSS_PADE_REL_TOL = 1e-12


def gauss_rel_tol(system: PeriodicSystem, steps: int) -> float:
    """Tolerance on |dPhi| / |Phi| for the Gauss scheme with ``steps`` steps.

    Per step the error is about (h rho)^5 / 720 with rho = max_t |A(t)|
    (the Pade constant; exact for constant A, the leading term for smooth
    A(t) whose harmonics are slower than rho); over steps = T / h steps that
    is rho T (h rho)^4 / 720.  A factor 10 of safety covers the time
    dependence, and DOP853_REL_TOL is the floor (the reference's accuracy).
    """
    ts = np.linspace(0.0, system.period, 64, endpoint=False)
    rho = max(np.linalg.norm(system.state_matrix(t), 2) for t in ts)
    T = system.period
    h = T / steps
    return max(DOP853_REL_TOL, 10.0 * rho * T * (h * rho) ** 4 * PADE22_ERROR_CONSTANT)


def rel_tol(system: PeriodicSystem, method: str, steps: int) -> float:
    """Relative tolerance on Phi for either method (see the constants)."""
    return DOP853_REL_TOL if method == "dop853" else gauss_rel_tol(system, steps)


def mathieu(a: float, q: float) -> PeriodicSystem:
    """x'' + (a - 2 q cos 2t) x = 0, coefficient period pi (omega = 2)."""
    return PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])})


def match(a, b) -> np.ndarray:
    """Largest distance between two sets of complex numbers after optimal pairing."""
    a, b = np.asarray(a), np.asarray(b)
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return np.abs(a[rows] - b[cols])


def folded_distance(x, y, omega):
    """|x - y| with the imaginary part taken modulo omega (exponents are so defined)."""
    d = np.asarray(x) - np.asarray(y)
    im = d.imag - omega * np.round(d.imag / omega)
    return np.hypot(d.real, im)


@pytest.fixture
def rng():
    return np.random.default_rng(20240613)


# -------------------------------------------------- the A(t) evaluator
@pytest.mark.parametrize("kind", ["first-real", "first-complex", "const-mass", "varying-mass"])
def test_state_matrix_agrees_with_system(kind, rng):
    """The fast evaluator reproduces PeriodicSystem.state_matrix (its definition)."""
    from floquet_ref.state_matrix import StateMatrix

    n = 2
    r = lambda: rng.standard_normal((n, n))  # noqa: E731
    if kind.startswith("first"):
        cx = 1j if kind == "first-complex" else 0.0
        system = PeriodicSystem.first_order(1.3, {0: r() + cx * r(), 2: (r(), r() + cx * r())})
    else:
        M = {0: 4 * np.eye(n) + r()}
        if kind == "varying-mass":
            M[1] = (0.5 * r(), 0.5 * r())
        system = PeriodicSystem.from_fourier(1.3, M=M, C={0: r(), 1: (r(), r())}, K={0: r(), 3: (r(), r())})
    A = StateMatrix(system)
    ts = np.array([0.0, 0.4, 2.9, -7.1])
    expected = np.array([system.state_matrix(t) for t in ts])
    # Same sums in another order: agreement to a few ulps of |A| ~ 10.
    np.testing.assert_allclose(A.many(ts), expected, rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.array([A(t) for t in ts]), expected, rtol=0, atol=1e-13)
    assert A.dtype == expected.dtype


# --------------------------------------------------------------- constant A
def companion(M, C, K):
    n = M.shape[0]
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -np.linalg.solve(M, K)
    A[n:, n:] = -np.linalg.solve(M, C)
    return A


def test_constant_first_order_matches_expm(rng):
    A = 0.5 * rng.standard_normal((4, 4))
    system = PeriodicSystem.first_order(2.0, A)
    exact = scipy.linalg.expm(A * system.period)
    phi = floquet_ref.monodromy(system)
    assert phi.dtype == float
    assert np.linalg.norm(phi - exact) <= DOP853_REL_TOL * np.linalg.norm(exact)

    res = floquet_ref.analyze(system)
    expected = canonical_exponents(np.linalg.eigvals(A), system.omega)
    # Exponents of Phi: the multiplier error divided by |mu| T; the floor is
    # the estimate the result itself reports, which must cover the truth.
    assert match(res.exponents, expected).max() <= res.error_estimate


def test_spread_exponents_are_flagged(rng):
    """Multipliers spread over ~1e10: the small ones are set by rounding in Phi.

    eig determines a multiplier mu only to ~eps |Phi|, so log(mu) / T is
    poor for |mu| << |Phi|; the result must say so rather than claim 1e-8.
    """
    A = rng.standard_normal((4, 4))  # real parts about -2 .. 2.8, T = 4.8
    system = PeriodicSystem.first_order(1.3, A)
    with pytest.warns(ConvergenceWarning):
        res = floquet_ref.analyze(system, tol=1e-8)
    expected = canonical_exponents(np.linalg.eigvals(A), system.omega)
    assert match(res.exponents, expected).max() <= res.error_estimate


def test_constant_second_order_matches_expm(rng):
    n = 2
    M = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    C = 0.1 * rng.standard_normal((n, n))
    K = np.diag([1.0, 4.0]) + 0.2 * rng.standard_normal((n, n))
    system = PeriodicSystem.from_fourier(1.7, M=M, C=C, K=K)
    A = companion(M, C, K)
    exact = scipy.linalg.expm(A * system.period)
    phi = floquet_ref.monodromy(system)
    assert np.linalg.norm(phi - exact) <= DOP853_REL_TOL * np.linalg.norm(exact)
    res = floquet_ref.analyze(system)
    expected = canonical_exponents(np.linalg.eigvals(A), system.omega)
    assert match(res.exponents, expected).max() <= res.error_estimate


def test_gauss_step_map_is_pade_22(rng):
    """For constant A the 2-stage Gauss step is R22(hA) (Hairer-Wanner II, IV.3)."""
    A = rng.standard_normal((3, 3))
    system = PeriodicSystem.first_order(1.0, A)
    steps = 200
    h = system.period / steps
    I = np.eye(3)
    Z = h * A
    R = np.linalg.solve(I - Z / 2 + Z @ Z / 12, I + Z / 2 + Z @ Z / 12)
    expected = np.linalg.matrix_power(R, steps)
    phi = floquet_ref.monodromy(system, method="gauss", steps=steps)
    assert np.linalg.norm(phi - expected) <= GAUSS_PADE_REL_TOL * np.linalg.norm(expected)


# ------------------------------------------------------ exact time-varying
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("a, b", [(-0.3, 0.8), (0.2 + 0.5j, 0.4 - 0.9j)])
def test_scalar_periodic_exact(method, a, b):
    """x' = (a + b cos wt) x has Phi(T) = exp(a T) (the cosine integrates to 0)."""
    w = 1.5
    system = PeriodicSystem.first_order(w, {0: [[a]], 1: ([[b]], [[0.0]])})
    T = system.period
    exact = np.exp(a * T)
    phi = floquet_ref.monodromy(system, method=method, steps=400, t0=0.37)
    assert phi.dtype == (complex if np.iscomplexobj(a) else float)
    assert abs(phi[0, 0] - exact) <= rel_tol(system, method, 400) * abs(exact)
    res = floquet_ref.analyze(system, method=method, steps=400)
    # The reported error estimate must match the true exponent error.  The
    # Richardson estimate (gauss) is asymptotically exact, not a bound: it
    # can fall short by its O(h^2) relative correction, which a factor 2
    # covers; the DOP853 estimate is built to be conservative.
    assert folded_distance(res.exponents[0], a, w) <= 2.0 * res.error_estimate


@pytest.mark.parametrize("method", METHODS)
def test_commuting_matrix_family(method, rng):
    """A(t) = f(t) B with scalar periodic f: Phi(T) = expm(B * integral of f)."""
    B = rng.standard_normal((3, 3))
    w = 2.0
    f0, f1, g2 = 0.4, 0.7, -0.5  # f = f0 + f1 cos wt + g2 sin 2wt
    system = PeriodicSystem.first_order(w, {0: f0 * B, 1: (f1 * B, 0 * B), 2: (0 * B, g2 * B)})
    exact = scipy.linalg.expm(B * f0 * system.period)
    phi = floquet_ref.monodromy(system, method=method, steps=400)
    tol = rel_tol(system, method, 400)
    assert np.linalg.norm(phi - exact) <= tol * np.linalg.norm(exact)


@pytest.mark.parametrize("rtol", [1e-6, 1e-9, 1e-12])
def test_dop853_estimate_covers_true_error(rtol, rng):
    """The error estimate against the exact exponents f0 * eig(B) of A = f(t) B."""
    B = rng.standard_normal((3, 3))
    system = PeriodicSystem.first_order(2.0, {0: 0.4 * B, 1: (0.7 * B, 0 * B)})
    expected = canonical_exponents(0.4 * np.linalg.eigvals(B), system.omega)
    res = floquet_ref.analyze(system, rtol=rtol, atol=1e-2 * rtol, tol=1.0)
    # Built to be conservative; a factor 2 allows for its being an estimate.
    assert match(res.exponents, expected).max() <= 2.0 * res.error_estimate


# ----------------------------------------------------------------- Mathieu
def mathieu_cases():
    """(q, m, kind) for m = 0..4, q in {0.5, 2, 5}; kind 'a' or 'b' (b from m = 1)."""
    return [
        (q, m, kind)
        for q in (0.5, 2.0, 5.0)
        for m in range(5)
        for kind in ("a", "b")
        if not (kind == "b" and m == 0)
    ]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("q, m, kind", mathieu_cases())
def test_mathieu_transition_curves(q, m, kind, method):
    a_m = [scipy.special.mathieu_a(k, q) for k in range(m + 2)]
    b_m = [np.nan] + [scipy.special.mathieu_b(k, q) for k in range(1, m + 2)]
    # Ince-Strutt (q > 0): tongue m lies between b_m and a_m; stable bands are
    # (a_0, b_1), (a_1, b_2), ...  So below a_m and above b_m is unstable.
    if kind == "a":
        curve = a_m[m]
        neighbours = [b_m[m + 1] - a_m[m]] + ([a_m[m] - b_m[m]] if m else [])
        unstable_side = -1
    else:
        curve = b_m[m]
        neighbours = [a_m[m] - b_m[m], b_m[m] - a_m[m - 1]]
        unstable_side = +1
    # Step off the curve by 1e-3 (1 + |curve|), but by at most a quarter of
    # the narrower adjacent region, so each point stays in its own region
    # (high-order tongues at small q are narrower than 1e-3).
    delta = min(1e-3 * (1 + abs(curve)), 0.25 * min(neighbours))
    steps = 400  # Gauss: trace error ~1e-12 here, below the smallest margin ~1e-10
    margin = {}
    for side in (-1, +1):
        phi = floquet_ref.monodromy(mathieu(curve + side * delta, q), method=method, steps=steps)
        margin[side] = abs(np.trace(phi)) - 2.0
    assert margin[-1] * margin[+1] < 0, "the verdict must change across the curve"
    assert margin[unstable_side] > 0 and margin[-unstable_side] < 0

    # On the curve itself the multipliers are a double +1 (even m) or -1
    # (odd m).  The trace is a smooth function of Phi, so it is as accurate as
    # Phi: 1e-8 covers 1e4 x rtol (|Phi| grows to ~e^5 at q = 5) and the
    # accuracy of scipy's characteristic values.  The multipliers of the
    # Jordan block are only as accurate as the square root of that: 1e-4.
    sign = (-1) ** m
    phi = floquet_ref.monodromy(mathieu(curve, q), method="dop853")
    assert abs(np.trace(phi) - 2 * sign) <= 1e-8
    assert np.all(np.abs(np.linalg.eigvals(phi) - sign) <= 1e-4)


# --------------------------------------------------------------- Liouville
def random_first_order(rng, n=3, harmonics=2, complex_=False):
    def mat():
        x = rng.standard_normal((n, n))
        if complex_:
            x = x + 1j * rng.standard_normal((n, n))
        return 0.3 * x

    spec = {0: mat()}
    for k in range(1, harmonics + 1):
        spec[k] = (mat(), mat())
    return spec


def assert_liouville(system, method, expected, steps=400):
    phi = floquet_ref.monodromy(system, method=method, steps=steps)
    # First-order perturbation: d det / det = tr(Phi^-1 dPhi), bounded by
    # d cond(Phi) |dPhi| / |Phi|.
    bound = system.state_dim * np.linalg.cond(phi) * rel_tol(system, method, steps)
    assert abs(np.linalg.det(phi) - expected) <= bound * abs(expected), method


@pytest.mark.parametrize("complex_", [False, True])
def test_liouville_first_order(rng, complex_):
    spec = random_first_order(rng, complex_=complex_)
    system = PeriodicSystem.first_order(1.1, spec)
    # The harmonics integrate to zero over a period: integral tr A = T tr A0.
    expected = np.exp(system.period * np.trace(spec[0]))
    for method in METHODS:
        assert_liouville(system, method, expected)
    res = floquet_ref.analyze(system)
    # Liouville modulo i omega, to the accuracy of the exponents themselves.
    assert res.info["liouville_residual"] <= len(res.exponents) * res.error_estimate


def test_liouville_time_varying_mass(rng):
    n, w = 2, 1.4
    M0 = 3.0 * np.eye(n) + 0.3 * rng.standard_normal((n, n))
    Mc, Ms = (0.4 * rng.standard_normal((n, n)) for _ in range(2))
    C0, Cc, Cs = (0.3 * rng.standard_normal((n, n)) for _ in range(3))
    K0 = np.diag([2.0, 5.0])
    Kc, Ks = (0.5 * rng.standard_normal((n, n)) for _ in range(2))
    system = PeriodicSystem.from_fourier(
        w, M={0: M0, 1: (Mc, Ms)}, C={0: C0, 1: (Cc, Cs)}, K={0: K0, 1: (Kc, Ks)}
    )
    assert not system.mass_is_constant

    def trace_a(t):  # tr A(t) = -tr(M(t)^-1 C(t)), built here from the inputs
        M = M0 + Mc * np.cos(w * t) + Ms * np.sin(w * t)
        C = C0 + Cc * np.cos(w * t) + Cs * np.sin(w * t)
        return -np.trace(np.linalg.solve(M, C))

    integral, _ = scipy.integrate.quad(trace_a, 0.0, system.period, epsabs=1e-13, epsrel=1e-13)
    expected = np.exp(integral)
    for method in METHODS:
        assert_liouville(system, method, expected)


# ---------------------------------------------------------- Gauss order 4
def test_gauss_error_falls_like_steps_to_minus_4():
    system = mathieu(1.5, 2.0)
    reference = floquet_ref.monodromy(system, method="dop853", rtol=1e-13, atol=1e-15)
    err = {
        N: np.linalg.norm(floquet_ref.monodromy(system, method="gauss", steps=N) - reference)
        for N in (50, 100)
    }
    # A symmetric method's error expands in even powers: C h^4 + D h^6, so the
    # ratio is 16 (1 + O(h^2)); with h |A| ~ 0.2 that is within 16 +- 2.
    assert 14.0 <= err[50] / err[100] <= 18.0


def test_gauss_richardson_estimate_is_accurate(rng):
    A = 0.5 * rng.standard_normal((4, 4))
    system = PeriodicSystem.first_order(2.0, A)
    expected = canonical_exponents(np.linalg.eigvals(A), system.omega)
    res = floquet_ref.analyze(system, method="gauss", steps=100, tol=1.0)
    true = match(res.exponents, expected).max()
    # Richardson with N/2 is asymptotically exact; the O(h^2) correction to
    # the 16:1 ratio allows a factor 2 either way.
    assert 0.5 * true <= res.error_estimate <= 2.0 * true


# ------------------------------------------------------------ the result
@pytest.mark.parametrize("method", METHODS)
def test_result_fields(method, rng):
    n = 2
    system = PeriodicSystem.from_fourier(
        2.0,
        M=np.eye(n),
        C=0.05 * np.eye(n),
        K={0: np.diag([1.0, 3.0]), 1: (0.3 * rng.standard_normal((n, n)), np.zeros((n, n)))},
    )
    res = floquet_ref.analyze(system, method=method)
    assert isinstance(res, FloquetResult)
    assert res.method == f"monodromy-{method}"
    assert res.harmonics is None and res.harmonic_content is None
    assert res.converged and res.error_estimate <= res.tol
    assert res.exponents.shape == (2 * n,)
    # canonical strip and ordering
    assert np.all(res.exponents.imag > -system.omega / 2)
    assert np.all(res.exponents.imag <= system.omega / 2)
    assert np.all(np.diff(res.exponents.real) <= 1e-10 * system.omega)
    assert res.participation.shape == (2 * n, n)
    np.testing.assert_allclose(res.participation.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    for key in ("monodromy", "nfev", "steps", "elapsed", "liouville_residual"):
        assert key in res.info
    # Real system: exponents come in conjugate pairs modulo i omega.
    conj = canonical_exponents(np.conj(res.exponents), system.omega)
    assert match(res.exponents, conj).max() <= 2 * res.error_estimate
    # det(Phi) = exp(-T tr(M^-1 C)): the Liouville residual is tiny.
    assert res.info["liouville_residual"] <= len(res.exponents) * res.error_estimate


def test_participation_of_decoupled_system():
    system = PeriodicSystem.from_fourier(
        1.0, M=np.eye(2), K={0: np.diag([0.3, 2.2]), 1: (np.diag([0.1, 0.2]), np.zeros((2, 2)))}
    )
    res = floquet_ref.analyze(system)
    # Each Floquet solution lives on one coordinate: shares are 0 or 1.
    share = res.participation
    np.testing.assert_allclose(np.sort(share, axis=1), [[0.0, 1.0]] * 4, atol=1e-10)


def test_exponents_independent_of_time_origin(rng):
    """Shifting t0 changes Phi by a similarity only (REFERENCES, invariants)."""
    system = PeriodicSystem.first_order(1.0, random_first_order(rng))
    a = floquet_ref.analyze(system)
    b = floquet_ref.analyze(system, t0=1.234)
    assert match(a.exponents, b.exponents).max() <= a.error_estimate + b.error_estimate


def test_not_converged_warns():
    with pytest.warns(ConvergenceWarning, match="exceeds tol"):
        res = floquet_ref.analyze(mathieu(1.5, 2.0), method="gauss", steps=4)
    assert not res.converged


def test_work_is_bounded():
    """A regression that makes DOP853 much slower fails (scipy's test style)."""
    res = floquet_ref.analyze(mathieu(1.5, 2.0))
    # 8th order at rtol 1e-12 over one period of an O(1) system: some tens
    # of steps of 12 evaluations; 3000 evaluations is a generous ceiling.
    assert res.info["nfev"] <= 3000


# -------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"method": "rk4"}, "method"),
        ({"method": None}, "method"),
        ({"rtol": 0.0}, "rtol"),
        ({"rtol": -1e-8}, "rtol"),
        ({"rtol": 1e-20}, "rtol"),
        ({"atol": 0.0}, "atol"),
        ({"atol": float("nan")}, "atol"),
        ({"steps": 0}, "steps"),
        ({"steps": 2.5}, "steps"),
        ({"steps": True}, "steps"),
        ({"t0": float("inf")}, "t0"),
    ],
)
@pytest.mark.parametrize("func", [floquet_ref.monodromy, floquet_ref.analyze])
def test_bad_inputs(func, kwargs, name):
    with pytest.raises(ValueError, match=name):
        func(mathieu(1.0, 0.5), **kwargs)


def test_unknown_method_lists_valid_ones():
    with pytest.raises(ValueError) as info:
        floquet_ref.monodromy(mathieu(1.0, 0.5), method="rk4")
    for name in METHODS:
        assert name in str(info.value)


@pytest.mark.parametrize("tol", [0.0, -1.0, "1e-8"])
def test_bad_tol(tol):
    with pytest.raises(ValueError, match="tol"):
        floquet_ref.analyze(mathieu(1.0, 0.5), tol=tol)


@pytest.mark.parametrize("func", [floquet_ref.monodromy, floquet_ref.analyze])
def test_not_a_system(func):
    with pytest.raises(TypeError, match="PeriodicSystem"):
        func(np.eye(2))
