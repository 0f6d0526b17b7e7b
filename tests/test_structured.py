"""The structured solver (Newton on the matrix continued fraction) on the hard cases.

Every case is checked against two references nobody here tuned: the dense
eigen-decomposition of the same truncation (``solver="dense"``) and the
time-domain monodromy matrix (``floquet_ref``, DOP853).  Where a case is
expected to stay on the structured path, the test also asserts that it did,
so that a silent fallback to the dense path cannot make it pass.
"""

import warnings

import numpy as np
import pytest
import scipy.special

import floquet_ref
import hill
from hill.correction import pencil_denominators, truncation_corrections
from hill.hill_matrix import hill_spectrum
from hill.structured import Chain, mean_start, solve_structured
from hill.solver import _structured_eigenpairs

from hill.models import driveline_factory

from .references import mathieu, random_system, wrapped_error


def _both(system, tol=1e-10, **kw):
    # "structured" also below the size threshold of "auto", so that the
    # small hard cases run on the structured solver
    return hill.analyze(system, tol=tol, solver="structured", **kw), hill.analyze(system, tol=tol, solver="dense", **kw)


def _agree(fast, dense, ref, omega):
    # each result is within its own error estimate of the truth, so two of
    # them differ by at most the sum of the estimates
    assert fast.converged and dense.converged
    assert wrapped_error(fast.exponents, dense.exponents, omega) <= fast.error_estimate + dense.error_estimate
    assert wrapped_error(fast.exponents, ref.exponents, omega) <= fast.error_estimate + ref.error_estimate


FIRST_ORDER = hill.PeriodicSystem.first_order(
    1.3, {0: np.array([[0.0, 1.0], [-2.0, -0.05]]), 1: (np.array([[0.0, 0.0], [0.8, 0.0]]), np.zeros((2, 2)))}
)


@pytest.mark.parametrize(
    "s",
    [
        random_system(np.random.default_rng(2), 9, omega=2.0, depth=0.03),
        random_system(np.random.default_rng(2), 9, omega=2.0, depth=0.03, vary_mass=False),
        FIRST_ORDER,
    ],
    ids=["varying-mass", "constant-mass", "first-order"],
)
def test_eigenpairs_equal_the_dense_decomposition_of_the_same_truncation(s):
    # Same truncated problem, two algorithms: eigenvalues agree to rounding
    # (eps * |pencil| * condition ~ 1e-13 here) and eigenvectors are parallel.
    N = 4
    chain = Chain(s)
    sol = solve_structured(chain, N, *mean_start(s))
    assert sol.converged.all()
    spec = hill_spectrum(s, N)
    d = np.abs(sol.eigenvalues[:, None] - spec.eigenvalues[None, :]).min(axis=1)
    assert d.max() < 1e-12
    # the polynomial-form correction is the first-order-form one, to rounding
    a = truncation_corrections(s, N, sol.eigenvalues, sol.V, sol.W)
    b = chain.truncation_correction(sol.eigenvalues, sol.Q, sol.Z, pencil_denominators(s, N, sol.V, sol.W), N)
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()


@pytest.mark.parametrize("vary_mass", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_random_systems_stay_structured_and_agree(seed, vary_mass):
    s = random_system(np.random.default_rng(seed), 6, omega=2.0, depth=0.03, vary_mass=vary_mass)
    fast, dense = _both(s)
    _agree(fast, dense, floquet_ref.analyze(s), s.omega)
    assert "structured" in fast.info["eigensolvers"]


def test_high_natural_frequency_ratio():
    # omega_n / omega = 25.7: the centred copy lives at harmonic 0 and its
    # exponent has Im ~ 25.7 omega before folding (smallest-|Im| fails here).
    w = 25.7
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.02]], K={0: [[w * w]], 1: ([[0.5 * w]], [[0.0]])})
    fast, dense = _both(s)
    _agree(fast, dense, floquet_ref.analyze(s), s.omega)
    assert fast.info["eigensolvers"][-1] == "structured"


def test_negative_multipliers_inside_the_first_mathieu_tongue():
    # Inside the first tongue the two exponents share Im = omega/2 (negative
    # real multipliers), the case where the two classes' copies tie.  Cold,
    # the mean system's starts +-i fold onto each other; warm-started from a
    # neighbour inside the tongue both classes must come out.
    q = 1.0
    a = 0.5 * (scipy.special.mathieu_a(1, q) + scipy.special.mathieu_b(1, q))
    inside = hill.analyze(mathieu(a, q))
    s = mathieu(a + 0.01, q)
    fast = hill.analyze(s, guess=inside, solver="structured")
    dense = hill.analyze(s, solver="dense")
    _agree(fast, dense, floquet_ref.analyze(s), s.omega)
    assert fast.info["eigensolvers"][0] == "structured"
    assert fast.exponents.real.max() > 0.1 and fast.exponents.real.min() < -0.1
    assert np.allclose(np.abs(fast.exponents.imag), 1.0, atol=1e-8)


def test_near_degenerate_exponents_entering_a_tongue():
    # Seed 2 at omega = 2.02 sits inside a -1 tongue whose two real classes
    # come from one complex pair at omega = 2: warm-started from there, both
    # starts converge to one class and Liouville's formula must supply the
    # other (the repair path); the answer must be the dense one.
    s0 = random_system(np.random.default_rng(2), 9, omega=2.0, depth=0.03)
    s1 = random_system(np.random.default_rng(2), 9, omega=2.02, depth=0.03)
    prev = hill.analyze(s0, tol=1e-8)
    fast = hill.analyze(s1, tol=1e-8, guess=prev)
    dense = hill.analyze(s1, tol=1e-8, solver="dense")
    _agree(fast, dense, floquet_ref.analyze(s1, tol=1e-8), s1.omega)
    assert fast.info["eigensolvers"] == ["structured"]
    edge = np.abs(np.abs(fast.exponents.imag) - 1.01) < 1e-9
    assert edge.sum() == 2  # two distinct real-multiplier classes


def test_time_varying_and_nearly_singular_mass():
    # M(t) = 1 + 0.9 cos t: condition 19 over the period, far from the
    # constant-mass folding; the pencil form must give the monodromy's answer.
    # Both solvers under-estimate the error here by 1.3x (the same numbers to
    # 1e-14: it is the first-order estimate, not the solver); the factor-2
    # bound of tests/test_hill_references.py is what is asserted.
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[0.9]], [[0.0]])}, C=[[0.05]], K=[[1.7]])
    fast, dense = _both(s)
    ref = floquet_ref.analyze(s, rtol=1e-13, atol=1e-15)
    assert wrapped_error(fast.exponents, dense.exponents, s.omega) <= fast.error_estimate + dense.error_estimate
    assert wrapped_error(fast.exponents, ref.exponents, s.omega) <= 2 * fast.error_estimate + ref.error_estimate
    assert "structured" in fast.info["eigensolvers"]


def test_first_order_system():
    # x' = A(t) x with a one-harmonic A (a damped, parametrically forced
    # oscillator written in first order, complex-free)
    A = {0: [[0.0, 1.0], [-1.7, -0.03]], 1: ([[0.0, 0.0], [0.4, 0.0]], [[0.0, 0.0], [0.1, 0.0]])}
    s = hill.PeriodicSystem.first_order(2.0, A=A)
    fast, dense = _both(s)
    _agree(fast, dense, floquet_ref.analyze(s), s.omega)
    assert "structured" in fast.info["eigensolvers"]


def test_complex_system_solves_every_class():
    # a complex coefficient (no conjugate symmetry): every start is solved
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.04]], K={0: [[3.1]], 1: ([[0.3 + 0.2j]], [[0.1j]])})
    fast, dense = _both(s)
    _agree(fast, dense, floquet_ref.analyze(s), s.omega)
    assert "structured" in fast.info["eigensolvers"]


def test_driveline_agrees_with_dense_and_time_domain():
    s = hill.Driveline.offset(5.0, c_d=0.004).system(0.5625)
    fast, dense = _both(s, tol=1e-8)
    _agree(fast, dense, floquet_ref.analyze(s, tol=1e-8), s.omega)
    assert not fast.stable


def test_crowded_classes_of_the_driveline_are_solved_jointly(monkeypatch):
    # f0 = 1: eight exponents within 0.01 omega of the real axis and eight at
    # the strip edge (similar segments).  Separate Newton runs from a
    # neighbouring point collide or stall there (the dense path used to
    # decide); the joint Rayleigh-Ritz step of a cluster must find every
    # class, on the structured path, cold and warm.
    import hill.solver as solver

    d = hill.Driveline.offset(5.0, c_d=0.004)
    s = d.system(1.0)
    prev = hill.analyze(d.system(1.0 / 1.01), tol=1e-8)
    dense = hill.analyze(s, tol=1e-8, solver="dense")
    lam = dense.exponents
    gap = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(lam.size, np.inf))
    assert np.sum(gap.min(axis=1) < 0.01 * s.omega) >= 12  # the case is as crowded as stated
    ref = floquet_ref.analyze(s, tol=1e-8)
    cold = hill.analyze(s, tol=1e-8)
    warm = hill.analyze(s, tol=1e-8, guess=prev)
    for fast in (cold, warm):
        _agree(fast, dense, ref, s.omega)
        assert fast.info["eigensolvers"][-1] == "structured"
    assert warm.info["eigensolvers"] == ["structured"]
    assert "structured-failed" not in warm.info["timings"]
    # without clusters the same warm start fails the class check at N = 5
    # (so the assertions above do test the joint step)
    monkeypatch.setattr(solver, "CLUSTER_RADIUS", 0.0)
    start = prev.info["start"]
    assert _structured_eigenpairs(s, prev.harmonics, start, Chain(s), 1e-8) is None


@pytest.mark.parametrize("i", [5, 9])
def test_warm_start_whose_classes_cross_the_window_edge_is_repaired_in_place(i):
    # Fig. 4(d) at 8 deg, a step of 0.1 in f0: classes near the strip edge
    # move their centroids past +-1/2.  A real system's classes come with
    # conjugates (centroid -c), so the repair moves them into [-1/2, 1/2);
    # the largest-gap window used before split such pairs and these points
    # went back to a dense start.  The repaired set must be the dense
    # path's, and the time-domain monodromy's, exponents.
    from hill.models import driveline_factory

    fac = driveline_factory(hill.Driveline(c_d=0.004), x="f0", y="offset_deg")
    F = np.linspace(0.05, 4.0, 40)
    s = fac(F[i], 8.0)
    warm = hill.analyze(s, tol=1e-8, guess=hill.analyze(fac(F[i - 1], 8.0), tol=1e-8))
    assert warm.info["eigensolvers"] == ["structured"]
    assert "structured-failed" not in warm.info["timings"]
    _agree(warm, hill.analyze(s, tol=1e-8, solver="dense"), floquet_ref.analyze(s, tol=1e-8), s.omega)


def test_step_bound_after_a_joint_step_covers_the_newton_error(monkeypatch):
    # The Newton stop rule bounds the step not taken by e_k^2 / e_{k-1};
    # a Rayleigh-Ritz replacement is not a Newton step and must not serve as
    # e_{k-1}.  With it, the driveline warm-started at f0 = 1.5 stopped with
    # an exponent 1.3e-11 from the dense eigenvalue of the same truncation
    # and an error estimate of 7e-12.  Against the dense path at the same
    # truncation (same correction formula) the difference is the Newton
    # error plus the dense eigensolver's rounding (1e-14 here; 1e-13 allowed).
    import hill.structured as structured

    used = []
    take = structured._take_ritz
    monkeypatch.setattr(structured, "_take_ritz", lambda *a, **k: used.append(1) or take(*a, **k))
    d = hill.Driveline.offset(5.0, c_d=0.004)
    s = d.system(1.5)
    warm = hill.analyze(s, tol=1e-8, guess=hill.analyze(d.system(1.5 / 1.01), tol=1e-8))
    assert used and "structured" in warm.info["eigensolvers"]
    same = hill.analyze(s, harmonics=warm.harmonics, solver="dense")
    assert wrapped_error(warm.exponents, same.exponents, s.omega) <= warm.error_estimate + 1e-13


def _first_order_of(s):
    """``x' = A(t) x`` of a constant-mass second-order system (A has its one harmonic)."""
    n = s.n
    Mi = np.linalg.inv(s.fourier("M", 1)[1])
    K, C = s.fourier("K", 1), s.fourier("C", 1)
    A = np.zeros((3, 2 * n, 2 * n), complex)
    A[1, :n, n:] = np.eye(n)
    for h in range(3):
        A[h, n:, :n], A[h, n:, n:] = -Mi @ K[h], -Mi @ C[h]
    return hill.PeriodicSystem.first_order(s.omega, {0: A[1].real, 1: ((A[2] + A[0]).real, (1j * (A[2] - A[0])).real)})


def test_joint_cluster_step_on_a_first_order_system(monkeypatch):
    # The joint step's projected problem is linear for x' = A x (a standard
    # eigenproblem of the projected A); a 6-DOF system at 20% modulation,
    # warm-started 5% away, takes it, and must give the dense path's and
    # the monodromy's exponents.
    import hill.structured as structured

    used = []
    take = structured._take_ritz
    monkeypatch.setattr(structured, "_take_ritz", lambda *a, **k: used.append(1) or take(*a, **k))
    make = lambda d: _first_order_of(random_system(np.random.default_rng(3), 6, omega=2.0, depth=d, vary_mass=False))
    s = make(0.2)
    fast = hill.analyze(s, tol=1e-8, guess=hill.analyze(make(0.21), tol=1e-8))
    assert used and fast.info["eigensolvers"] == ["structured"]
    _agree(fast, hill.analyze(s, tol=1e-8, solver="dense"), floquet_ref.analyze(s, tol=1e-8), s.omega)


def test_unrepairable_starts_are_refused_and_the_dense_path_decides():
    # All starts equal: every Newton run lands on one class, which the class
    # check must refuse (a silent duplicate would drop classes).
    s = random_system(np.random.default_rng(1), 3, omega=2.0, depth=0.03)
    lam, v = mean_start(s)
    bad = (np.full_like(lam, lam[0]), np.repeat(v[:1], lam.size, axis=0))
    assert _structured_eigenpairs(s, 4, bad, Chain(s)) is None
    r = hill.analyze(s, harmonics=4)
    assert wrapped_error(r.exponents, hill.analyze(s, harmonics=4, solver="dense").exponents, s.omega) < 1e-12
    # the size threshold of "auto": a 1-DOF system goes dense, "structured" forces it
    assert hill.analyze(mathieu(3.0, 1.0)).info["eigensolvers"][0] == "eig-real"
    assert "structured" in hill.analyze(mathieu(3.0, 1.0), solver="structured").info["eigensolvers"]


def test_guess_from_a_system_of_another_size_is_refused():
    small = hill.analyze(mathieu(1.0, 0.5))
    big = random_system(np.random.default_rng(0), 2, omega=2.0)
    with pytest.raises(ValueError, match="exponents"):
        hill.analyze(big, guess=small)
    with pytest.raises(ValueError, match="solver"):
        hill.analyze(big, solver="fast")


def test_wider_bandwidth_takes_the_dense_path():
    # two harmonics couple harmonic 1 to -1 across the centre: no chain
    s = hill.PeriodicSystem.from_fourier(
        1.0, M=[[1.0]], C=[[0.02]], K={0: [[1.3]], 1: ([[0.2]], [[0.0]]), 2: ([[0.1]], [[0.0]])}
    )
    r = hill.analyze(s, solver="structured")
    assert "structured" not in r.info["eigensolvers"]
    with pytest.raises(ValueError, match="bandwidth"):
        Chain(s)


def test_nearly_singular_mass_is_reported_the_same_way():
    # M(t) = 1 + 0.9999 cos t dips to 1e-4: no affordable truncation resolves
    # it; the structured path must give up as the dense one does, with the
    # warning, not return a confident number
    s = hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[0.9999]], [[0.0]])}, C=[[0.01]], K=[[2.0]])
    with pytest.warns(hill.ConvergenceWarning, match="not converging"):
        fast = hill.analyze(s, tol=1e-8, solver="structured")
    assert not fast.converged and fast.info["stalled"]
    assert "structured" in fast.info["eigensolvers"]


def test_structured_agrees_with_dense_on_a_random_suite():
    # 60 random systems (2-7 DOF, omega 0.5-4, natural frequencies 0.5-5,
    # modulation 1-30%, with and without time-varying mass, tol 1e-6..1e-10)
    # and a warm-started driveline speed row with torque: the default solver
    # and the dense one agree within twice the sum of their error estimates
    # (adaptive estimates were exceeded by at most 1.2x in validation.md),
    # with the same verdicts.  300 such systems and 210 driveline points
    # showed no disagreement when this was written.
    rng = np.random.default_rng(123)
    for k in range(60):
        n = int(rng.integers(2, 8))
        omega, depth, vary = float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.01, 0.3)), bool(rng.integers(0, 2))
        s = random_system(np.random.default_rng(k), n, omega=omega, depth=depth, freq=(0.5, 5.0), vary_mass=vary)
        tol = [1e-6, 1e-8, 1e-10][k % 3]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            a = hill.analyze(s, tol=tol)
            d = hill.analyze(s, tol=tol, solver="dense")
        assert wrapped_error(a.exponents, d.exponents, omega) <= 2 * (a.error_estimate + d.error_estimate) + 1e-12, k
        assert a.stable == d.stable or abs(a.growth_rate) <= a.error_estimate + d.error_estimate, k
    drive = hill.Driveline.offset(4.0, c_d=0.004).with_torque_fraction(0.5)
    prev = None
    for f0 in np.linspace(0.1, 3.5, 20):
        s = drive.system(f0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            a = hill.analyze(s, tol=1e-8, guess=prev)
            d = hill.analyze(s, tol=1e-8, solver="dense")
        prev = a if a.converged else None
        assert wrapped_error(a.exponents, d.exponents, s.omega) <= 2 * (a.error_estimate + d.error_estimate) + 1e-12, f0
        assert a.stable == d.stable or abs(a.growth_rate) <= a.error_estimate + d.error_estimate, f0


def test_conjugate_pair_near_the_real_axis_is_split_after_one_newton_step(monkeypatch):
    # The driveline at f0 = 0.505 (3 deg offset), warm from f0 = 0.5045: the
    # first bending modes fold to within 0.01 omega of the real axis, inside
    # the self-conjugate band, so both members of each pair are solved; their
    # first Newton steps (about 1e-3 of their distance to the axis) show they
    # stay complex, and the second members become mirrors.  The result must be
    # the same eigenpairs within the two results' own error estimates, for
    # fewer factorised exponents, and agree with the time domain.
    import hill.structured as structured

    fac = driveline_factory(c_d=0.004)
    prev = hill.analyze(fac(0.505 * 0.999, 3.0), tol=1e-8)
    s = fac(0.505, 3.0)
    work = []
    factor = structured.Chain.factor
    monkeypatch.setattr(structured.Chain, "factor", lambda self, lam, N: (work.append(lam.size), factor(self, lam, N))[1])
    split = hill.analyze(s, tol=1e-8, guess=prev)
    with_split = sum(work)
    work.clear()
    monkeypatch.setattr(structured, "PAIR_SPLIT", np.inf)
    whole = hill.analyze(s, tol=1e-8, guess=prev)
    assert split.info["eigensolvers"] == whole.info["eigensolvers"] == ["structured"]
    assert with_split < sum(work)
    assert wrapped_error(split.exponents, whole.exponents, s.omega) <= split.error_estimate + whole.error_estimate
    ref = floquet_ref.analyze(s)
    assert wrapped_error(split.exponents, ref.exponents, s.omega) <= split.error_estimate + ref.error_estimate


def test_two_negative_multipliers_about_to_meet_are_solved_jointly(monkeypatch):
    # Fig. 4(d) on its -1 boundary near f0 = 1 (6.51 deg), warm from 0.01 deg
    # away: two real negative multipliers, 1.4e-3 apart at the start and
    # 1.6e-5 apart at the point (about to meet and leave the line as a
    # complex pair).  Separate Newton runs from those starts crawl towards
    # the near-double root (steps shrinking by less than PAIR_STALL) and
    # stop unconverged, and the dense path decided; the joint step on the
    # two Newton vectors must resolve both on the structured path.
    import hill.structured as structured

    fac = driveline_factory(c_d=0.004)
    f0, deg = 1.0020340648609785, 6.509859190982164
    prev = hill.analyze(fac(f0, deg + 0.01), tol=1e-8)
    s = fac(f0, deg)
    dense = hill.analyze(s, tol=1e-8, solver="dense")

    def at_minus_one(r):  # exponents whose multipliers are real and negative (to 1e-9 omega)
        im = np.mod(r.exponents.imag, r.omega) - 0.5 * r.omega
        return np.sort(r.exponents.real[np.abs(im) < 1e-9 * r.omega])

    before, after = at_minus_one(prev), at_minus_one(dense)
    assert before.size == after.size == 2 and 1e-3 < np.ptp(before) and np.ptp(after) < 2e-5
    warm = hill.analyze(s, tol=1e-8, guess=prev)
    assert warm.info["eigensolvers"] == ["structured"]
    _agree(warm, dense, floquet_ref.analyze(s, tol=1e-8), s.omega)
    np.testing.assert_allclose(at_minus_one(warm), after, atol=warm.error_estimate + dense.error_estimate)
    # without the joint step the same start stalls and the dense path decides
    monkeypatch.setattr(structured, "PAIR_STALL", np.inf)
    assert hill.analyze(s, tol=1e-8, guess=prev).info["eigensolvers"] != ["structured"]


def test_negative_multipliers_at_the_tie_of_their_two_copies_are_taken_by_their_mirrors(monkeypatch):
    # Fig. 4(d) at f0 = 3.534, 7.79 deg, warm from f0 - 0.01: real negative
    # multipliers (each its own conjugate class) whose two central copies, at
    # centroids +1/2 and -1/2, tie.  Found on opposite sides, they spread the
    # centroids over exactly one harmonic and fail the class check; the
    # mirror of the one at +1/2 is the same class's other copy, an exact
    # eigenpair of the symmetric truncation, so no repair and no Newton step
    # is needed.  Without it the same start is repaired twice and the dense
    # path decides.
    import hill.solver as solver

    fac = driveline_factory(c_d=0.004)
    f0, deg = 3.5339739947118387, 7.789458902327917
    prev = hill.analyze(fac(f0 - 0.01, deg), tol=1e-8)
    s = fac(f0, deg)
    dense = hill.analyze(s, tol=1e-8, solver="dense")
    im = np.mod(dense.exponents.imag, s.omega) - 0.5 * s.omega
    assert np.sum(np.abs(im) < 1e-9 * s.omega) >= 2  # real negative multipliers, as stated
    warm = hill.analyze(s, tol=1e-8, guess=prev)
    assert warm.info["eigensolvers"] == ["structured"] and "structured-failed" not in warm.info["timings"]
    _agree(warm, dense, floquet_ref.analyze(s, tol=1e-8), s.omega)
    monkeypatch.setattr(solver, "TIE_CENTROID", -1.0)
    assert hill.analyze(s, tol=1e-8, guess=prev).info["eigensolvers"] != ["structured"]
