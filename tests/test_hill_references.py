"""Hill's method against exact references nobody here wrote.

See ../shared/REFERENCES.md for the sources of each reference.
"""

import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.special

import hill

from .references import mathieu, meissner, random_system, wrapped_error

ORDERS_Q = [(m, q) for m in range(0, 5) for q in (0.1, 0.5, 1.0, 2.0, 5.0)]


def _curves(m, q):
    """Transition curves of tongue m: (lower, upper) in a (Ince-Strutt chart)."""
    if m == 0:
        return None, scipy.special.mathieu_a(0, q)
    return scipy.special.mathieu_b(m, q), scipy.special.mathieu_a(m, q)


def _offset(m, q, curve, fraction):
    """A step from ``curve`` of ``fraction`` of the narrower of the two zones it
    separates (the tongue and the adjacent stable band), so that the points
    either side stay in those zones (at q = 5 the band (a_0, b_1) is only
    0.01 wide)."""
    lo, hi = _curves(m, q)
    tongue = (hi - lo) if lo is not None else 1.0 + abs(hi)
    if curve == hi:
        band = scipy.special.mathieu_b(m + 1, q) - hi
    else:
        band = lo - scipy.special.mathieu_a(m - 1, q)
    return fraction * min(tongue, band)


def _trace_minus_two(result):
    # |trace(monodromy)| - 2 from the multipliers of the 1-DOF system
    return abs(result.multipliers.sum().real) - 2.0


def _resolvable(m, q):
    # Inside a tongue of width W at an offset d from its edge the exponent is
    # sigma ~ sqrt(d W), so |tr Phi| - 2 ~ (sigma T)^2 ~ d W T^2.  With
    # d = 1e-3 W that is above the 1e-13 rounding of the trace only for
    # W > ~1e-5; only tongue 4 at q = 0.1 (W = 8.7e-8) is narrower.
    lo, hi = _curves(m, q)
    return lo is None or hi - lo > 1e-5


@pytest.mark.parametrize("m, q", [mq for mq in ORDERS_Q if _resolvable(*mq)])
def test_mathieu_trace_changes_sign_across_each_curve(m, q):
    # Exactly on a curve the multipliers form a Jordan block, so test the sign
    # of |tr Phi| - 2 just either side (REFERENCES.md).  The offset is 1e-3 of
    # the tongue width (or of the curve value for the m=0 curve), small enough
    # to stay next to the curve.
    lo, hi = _curves(m, q)
    for curve in [c for c in (lo, hi) if c is not None]:
        d = _offset(m, q, curve, 1e-3)
        inside = 1 if curve == hi else -1  # the tongue lies below a_m, above b_m
        r_in = hill.analyze(mathieu(curve - inside * d, q))
        r_out = hill.analyze(mathieu(curve + inside * d, q))
        assert _trace_minus_two(r_in) > 0 > _trace_minus_two(r_out)
        # odd tongues: multiplier -1 (Im = omega/2); even: +1 (Im = 0)
        expect_im = 1.0 if m % 2 else 0.0
        np.testing.assert_allclose(r_in.exponents.imag, expect_im, atol=1e-8)
        assert r_in.crossing == ("-1" if m % 2 else "+1")


@pytest.mark.parametrize("m, q", [(m, q) for m, q in ORDERS_Q if m <= 2 or q >= 1.0])
def test_mathieu_verdict_flips_across_each_curve(m, q):
    # The verdict needs a growth rate above STABILITY_TOL*omega = 2e-9; the
    # growth inside a tongue at 1e-2 of its width is of order the width
    # itself, so tongues narrower than ~1e-6 (m >= 3 at small q: width ~ q^m)
    # are left to the trace test above.
    lo, hi = _curves(m, q)
    for curve in [c for c in (lo, hi) if c is not None]:
        d = _offset(m, q, curve, 1e-2)
        inside = 1 if curve == hi else -1
        assert not hill.analyze(mathieu(curve - inside * d, q)).stable
        assert hill.analyze(mathieu(curve + inside * d, q)).stable


def test_odd_tongue_exponents_sit_on_the_strip_edge():
    # Inside tongue 1 the multipliers are real, negative and reciprocal
    # (det = 1 for an undamped equation): exponents sigma + i and -sigma + i.
    q = 1.0
    a = 0.5 * (scipy.special.mathieu_a(1, q) + scipy.special.mathieu_b(1, q))
    r = hill.analyze(mathieu(a, q))
    assert r.converged
    np.testing.assert_allclose(r.exponents.imag, [1.0, 1.0], atol=1e-12)  # snapped edge
    assert r.exponents.real[0] == pytest.approx(-r.exponents.real[1], abs=1e-10)
    assert r.exponents.real[0] > 0.1
    np.testing.assert_allclose(r.multipliers.real < 0, True)


def test_damped_mathieu_exact_reduction():
    # x'' + 2 zeta x' + (d + e cos t) x = 0; x = exp(-zeta t) y gives
    # y'' + (d - zeta^2 + e cos t) y = 0 exactly, so the exponents shift by
    # -zeta.  Tolerance 1e-9: both sides converge to tol 1e-11 each and the
    # shift is exact.
    zeta, e = 0.05, 0.6
    for d in (0.1, 0.25, 0.6, 1.0, 2.3):
        damped = hill.PeriodicSystem.from_fourier(
            1.0, M=[[1.0]], C=[[2 * zeta]], K={0: [[d]], 1: ([[e]], [[0.0]])}
        )
        undamped = hill.PeriodicSystem.from_fourier(
            1.0, M=[[1.0]], K={0: [[d - zeta**2]], 1: ([[e]], [[0.0]])}
        )
        r1 = hill.analyze(damped, tol=1e-11)
        r2 = hill.analyze(undamped, tol=1e-11)
        assert wrapped_error(r1.exponents, r2.exponents - zeta, 1.0) < 1e-9


def test_damped_mathieu_on_a_curve_is_stable():
    # On the reduced equation's transition curve the undamped growth is zero,
    # so the damped system decays at exactly -zeta.  Mapping t = 2 tau:
    # y'' + (d' + e cos t) y = 0  <->  a = 4 d', q = -2 e.
    zeta, q = 0.02, 0.8
    d_reduced = scipy.special.mathieu_a(1, q) / 4.0
    e = -q / 2.0
    sysm = hill.PeriodicSystem.from_fourier(
        1.0, M=[[1.0]], C=[[2 * zeta]], K={0: [[d_reduced + zeta**2]], 1: ([[e]], [[0.0]])}
    )
    with warnings.catch_warnings():
        # a Jordan block: exponents only to ~sqrt(eps), which is expected here
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        r = hill.analyze(sysm)
    assert r.stable
    # growth rate -zeta to the sqrt(eps) ~ 1e-8 accuracy of a defective pair
    assert r.growth_rate == pytest.approx(-zeta, abs=1e-6)


def test_constant_coefficients_give_companion_eigenvalues(rng):
    n = 4
    M = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    C = 0.1 * rng.standard_normal((n, n))
    K = np.diag(rng.uniform(1, 9, n)) + 0.2 * rng.standard_normal((n, n))
    r = hill.analyze(hill.PeriodicSystem.from_fourier(0.7, M=M, C=C, K=K))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    # eigenvalues of a well-conditioned 8x8 matrix: rounding ~1e-14 times its norm
    assert wrapped_error(r.exponents, np.linalg.eigvals(A), 0.7) < 1e-11


def _meissner_exact(w1, w2, T):
    """Monodromy of x'' + k(t) x = 0 with k = w1^2 on [0,T/4) u [3T/4,T), w2^2 else."""

    def piece(w, s):
        return np.array([[np.cos(w * s), np.sin(w * s) / w], [-w * np.sin(w * s), np.cos(w * s)]])

    return piece(w1, T / 4) @ piece(w2, T / 2) @ piece(w1, T / 4)


def test_meissner_square_wave_converges_to_exact_product():
    # k(t) = kbar + dk sgn(cos t): the square wave's Fourier series is
    # (4/pi) sum_{j odd} (-1)^((j-1)/2) cos(j t)/j; truncated to K harmonics
    # the Hill exponents approach the exact piecewise monodromy as K grows.
    kbar, dk, omega = 1.3, 0.4, 1.0
    Phi = _meissner_exact(np.sqrt(kbar + dk), np.sqrt(kbar - dk), 2 * np.pi)
    exact = hill.canonical_exponents(np.log(np.linalg.eigvals(Phi).astype(complex)) / (2 * np.pi), omega)
    errors = []
    for Kh in (3, 7, 15, 31):
        r = hill.analyze(meissner(kbar, dk, Kh, omega), tol=1e-11)
        errors.append(wrapped_error(r.exponents, exact, omega))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    # The truncated series converges slowly (REFERENCES.md: about the cube of
    # the order); over an 8x increase in K demand at least a 30x smaller error.
    assert errors[-1] < errors[0] / 30, errors


def _liouville_integral(system):
    # exp(-int_0^T trace(M^-1 C) dt) computed by adaptive quadrature
    def f(t):
        M, C, _ = system.at(t)
        return -np.trace(np.linalg.solve(M, C)).real

    val, _ = scipy.integrate.quad(f, 0, system.period, epsabs=1e-13, epsrel=1e-13, limit=200)
    return val


@pytest.mark.parametrize("n", [1, 3, 6])
def test_liouville_product_of_multipliers(rng, n):
    s = random_system(rng, n, depth=0.1)
    r = hill.analyze(s)
    log_det = r.exponents.real.sum() * s.period
    # both sides accurate to ~1e-10 (tol of analyze times 2n, quad's 1e-13)
    assert log_det == pytest.approx(_liouville_integral(s), abs=1e-8)


def test_liouville_first_order(rng):
    n = 4
    A0 = rng.standard_normal((n, n)) - 2 * np.eye(n)
    A1 = 0.3 * rng.standard_normal((n, n))
    s = hill.PeriodicSystem.first_order(1.5, {0: A0, 1: (A1, 0.5 * A1)})
    r = hill.analyze(s)
    assert r.exponents.size == n
    # int_0^T trace A dt = T trace(A0); exponent sum to ~n*tol
    assert r.exponents.real.sum() == pytest.approx(np.trace(A0), abs=1e-8)


def test_time_shift_invariance(rng):
    s = random_system(rng, 3, depth=0.1)
    r0 = hill.analyze(s)
    for t0 in (0.3, 1.1):
        r1 = hill.analyze(s.shifted(t0))
        # a similarity of the monodromy: same exponents to the solver tol
        assert wrapped_error(r0.exponents, r1.exponents, s.omega) < 1e-9


def test_near_degenerate_exponents_are_all_kept():
    # Two uncoupled Mathieu oscillators almost equal (1e-9 apart) inside tongue
    # 1: the four exponents are two nearly equal pairs +-sigma + i, and each
    # must appear, not one twice.
    q = 1.0
    a = 0.5 * (scipy.special.mathieu_a(1, q) + scipy.special.mathieu_b(1, q))
    single = hill.analyze(mathieu(a, q)).exponents
    for delta in (1e-9, 0.0):
        s = hill.PeriodicSystem.from_fourier(
            2.0, M=np.eye(2), K={0: np.diag([a, a + delta]), 1: (-2 * q * np.eye(2), 0 * np.eye(2))}
        )
        r = hill.analyze(s)
        assert r.exponents.size == 4
        # exponents move by ~delta / (2 sigma) < 1e-8 between the two oscillators
        assert wrapped_error(r.exponents, np.concatenate([single, single]), 2.0) < 1e-7
        assert r.exponents.real.sum() == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("ratio", [10.3, 25.7, 40.2])
def test_natural_frequency_many_times_omega(ratio):
    # x'' + 2 z w x' + (w^2 + eps w^2 cos t) x = 0, w = ratio * omega.
    # Reference: one-dimensional averaging is not exact, so compare with the
    # closed-form *constant-coefficient* limit as eps -> 0 and the Liouville
    # sum, which hold for any eps: Re(l1 + l2) = -2 z w exactly.
    omega, z = 1.0, 0.001
    w = ratio * omega
    s = hill.PeriodicSystem.from_fourier(
        omega, M=[[1.0]], C=[[2 * z * w]], K={0: [[w * w]], 1: ([[0.01 * w * w]], [[0.0]])}
    )
    r = hill.analyze(s)
    assert r.converged
    assert r.exponents.real.sum() == pytest.approx(-2 * z * w, abs=1e-9)
    # off resonance (2w/omega not an integer) the exponents stay at
    # -z w +- i w (mod omega) up to the O(eps^2) frequency shift
    free = np.array([-z * w + 1j * w * np.sqrt(1 - z * z), -z * w - 1j * w * np.sqrt(1 - z * z)])
    assert wrapped_error(r.exponents, free, omega) < 1e-3 * w
    # and the selected eigenvectors are concentrated in one harmonic
    assert r.harmonic_content.max(axis=(1, 2)).min() > 0.9


def test_fixed_harmonics_reports_estimate_and_warns():
    s = mathieu(1.5, 5.0)
    with pytest.warns(hill.ConvergenceWarning, match="did not reach"):
        r = hill.analyze(s, harmonics=3, tol=1e-12)
    assert not r.converged and r.harmonics == 3 and r.error_estimate > 1e-12
    r2 = hill.analyze(s, harmonics=20, tol=1e-8)
    assert r2.converged and r2.error_estimate < 1e-8


def test_max_harmonics_cap_warns_not_silently():
    with pytest.warns(hill.ConvergenceWarning):
        r = hill.analyze(mathieu(1.5, 5.0), tol=1e-13, max_harmonics=4)
    assert not r.converged


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(harmonics=0), "harmonics must be a positive integer"),
        (dict(harmonics=2.5), "harmonics must be a positive integer"),
        (dict(tol=-1.0), "tol must be a positive"),
        (dict(tol="x"), "tol must be a positive"),
        (dict(max_harmonics=0), "max_harmonics"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hill.analyze(mathieu(1.0, 1.0), **kwargs)


def test_not_a_system():
    with pytest.raises(ValueError, match="PeriodicSystem"):
        hill.analyze(np.eye(2))


def test_result_is_immutable_and_self_describing():
    r = hill.analyze(mathieu(1.0, 0.5))
    with pytest.raises(Exception):
        r.exponents[0] = 0.0
    with pytest.raises(Exception):
        r.method = "x"
    assert r.method == "hill" and r.harmonics >= 2 and r.tol == 1e-10
    np.testing.assert_allclose(r.multipliers, np.exp(r.exponents * np.pi))
    np.testing.assert_allclose(r.participation.sum(axis=1), 1.0)
    assert "selection" in r.info and "history" in r.info


@pytest.mark.parametrize(
    "name",
    ["mathieu-q1", "mathieu-q5", "random-5", "time-varying-mass", "first-order"],
)
def test_error_estimate_bounds_the_true_error(name):
    # The reported error_estimate is a first-order estimate of the truncation
    # error (plus rounding).  Against converged answers (Hill at a truncation
    # where the estimate is at rounding level) the actual error exceeded it
    # in 1.5% of 269 truncations of 60 random systems (docs/validation.md),
    # when a weak distant resonance was not yet inside the truncation; from
    # N = 3 on, these reference systems stay within a factor 2, and a larger
    # excess would mean the estimate is broken.  The floor 1e-13 is the
    # rounding level of the eigen-decompositions.
    rng = np.random.default_rng(11)
    systems = {
        "mathieu-q1": mathieu(1.0, 1.0),
        "mathieu-q5": mathieu(1.5, 5.0),
        "random-5": random_system(rng, 5, depth=0.1),
        "time-varying-mass": hill.PeriodicSystem.from_fourier(
            1.0, M={0: [[1.0]], 1: ([[0.3]], [[0.0]])}, C=[[0.02]], K={0: [[1.1]], 2: ([[0.0]], [[0.4]])}
        ),
        "first-order": hill.PeriodicSystem.first_order(
            1.3, {0: np.array([[0.0, 1.0], [-2.0, -0.05]]), 1: (np.array([[0.0, 0.0], [0.8, 0.0]]), np.zeros((2, 2)))}
        ),
    }
    s = systems[name]
    truth = hill.analyze(s, harmonics=16, tol=1e-6).exponents
    for N in range(3, 9):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            r = hill.analyze(s, harmonics=N)
        actual = wrapped_error(r.exponents, truth, s.omega)
        assert actual <= max(2 * r.error_estimate, 1e-13), (N, actual, r.error_estimate)


def test_floquet_reference_confirms_driveline_like_estimate():
    # The same check against the independent time-domain method, on a 3-DOF
    # system with strong (15%) modulation of a time-varying mass; factor 2
    # as above, floor 1e-10 from the reference's own accuracy.
    import floquet_ref

    s = random_system(np.random.default_rng(5), 3, depth=0.15)
    ref = floquet_ref.analyze(s, rtol=1e-12).exponents  # accurate to ~1e-11
    for N in range(2, 7):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            r = hill.analyze(s, harmonics=N)
        assert wrapped_error(r.exponents, ref, s.omega) <= max(2 * r.error_estimate, 1e-10)


def test_constant_coefficients_with_repeated_eigenvalues_converge():
    # An isotropic oscillator pair has exactly repeated exponents (zero gap);
    # every truncation of a constant system is exact, so the result must be
    # converged with a rounding-level estimate, not an infinite one.
    s = hill.PeriodicSystem.from_fourier(1.0, M=np.eye(2), C=0.01 * np.eye(2), K=np.diag([2.0, 2.0]))
    r = hill.analyze(s)
    assert r.converged and r.error_estimate < 1e-12
    lam = np.linalg.eigvals(np.array([[0.0, 1.0], [-2.0, -0.01]]))
    assert wrapped_error(r.exponents, np.concatenate([lam, lam]), 1.0) < 1e-12


def test_nearly_singular_mass_gives_up_quickly_and_says_so():
    # (1 + 0.9999 cos t) x'' + 0.01 x' + 2 x = 0: M(t) dips to 1e-4, so the
    # solution has bursts of fast oscillation that no affordable truncation
    # resolves.  The adaptive loop must stop when the changes stop shrinking
    # (not grow N to the 2400-row limit) and warn that it did not converge.
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[0.9999]], [[0.0]])}, C=[[0.01]], K=[[2.0]])
    with pytest.warns(hill.ConvergenceWarning, match="not converging"):
        r = hill.analyze(s, tol=1e-8)
    assert not r.converged and r.info["stalled"]
    assert r.harmonics < 200  # the limit for a 1-DOF system is 599
