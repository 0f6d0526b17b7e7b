"""Finite-element rotors with asymmetric shafts against exact references.

* The Jeffcott rotor's growth rate between its critical speeds, in closed
  form from its rotating-frame characteristic polynomial (written out here,
  not taken from the library).
* Isotropic rotors with asymmetric shafts (2 DOF and refined beam models):
  the fixed-frame Floquet multipliers over ``T = pi / Omega`` are
  ``-exp(mu T)`` for the eigenvalues ``mu`` of the constant rotating-frame
  system (derivation in docs/rotors.md).
* A 40-DOF rotor with an asymmetric shaft *and* a periodic support (no
  rotating frame makes it constant) against the time-domain monodromy
  matrix of ``floquet_ref``.
* Convergence with element refinement towards the continuum: a pinned-pinned
  uniform shaft, whose first mode pair is exactly a Jeffcott rotor.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import floquet_ref
import hill
from hill.models import (Bearing, Disk, PeriodicTerm, Rotor, ShaftElement, assemble, jeffcott,
                         periodic_support, rotating_frame_matrix, rotating_term)

from .references import time_domain_equivalent

#: The issue's accuracy for the exact references; every Hill run below is
#: asked for a tenth of it, so its own error estimate leaves that margin.
EXACT_TOL = 1e-8


def _matched(a, b):
    """Largest distance between two sets of complex numbers after optimal matching."""
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    i, j = linear_sum_assignment(d)
    return float(d[i, j].max())


def _exact_multipliers(A_rot, speed):
    """-exp(mu T), T = pi / speed, for the eigenvalues mu of the rotating frame."""
    return -np.exp(np.linalg.eigvals(A_rot) * np.pi / speed)


def _jeffcott_growth(m, k1, k2, speed):
    """Largest Re(mu) of the undamped Jeffcott rotor in the rotating frame (closed form).

    m xi'' - 2 m W eta' + (k1 - m W^2) xi = 0 and m eta'' + 2 m W xi' +
    (k2 - m W^2) eta = 0 give mu^4 + (a + b + 4 W^2) mu^2 + a b = 0 with
    a = k1/m - W^2, b = k2/m - W^2: a positive root mu^2 exists iff a b < 0.
    """
    a, b = k1 / m - speed**2, k2 / m - speed**2
    p = a + b + 4 * speed**2
    roots = (-p + np.array([1, -1]) * np.sqrt(complex(p * p - 4 * a * b))) / 2
    return float(np.max(np.sqrt(roots).real))


# ------------------------------------------------------------------ Jeffcott
@pytest.mark.parametrize("speed", [0.7, 1.05, 1.15, 1.4, 3.0])
def test_jeffcott_multipliers_are_minus_exp_mu_T(speed):
    m, k1, k2, c = 1.0, 1.0, 1.5, 0.0
    s = jeffcott(speed, m, k1, k2, c)
    assert s.omega == pytest.approx(2 * speed) and s.bandwidth == 1
    r = hill.analyze(s, tol=0.1 * EXACT_TOL)
    exact = _exact_multipliers(rotating_frame_matrix(speed, m * np.eye(2), c * np.eye(2),
                                                     np.diag([k1, k2]), [(0, 1)]), speed)
    assert r.converged
    assert _matched(r.multipliers, exact) < EXACT_TOL


@pytest.mark.parametrize("speed,unstable", [(0.9, False), (1.01, True), (1.1, True), (1.2, True), (1.3, False)])
def test_undamped_jeffcott_is_unstable_exactly_between_its_critical_speeds(speed, unstable):
    # critical speeds sqrt(k1/m) = 1 and sqrt(k2/m) = 1.2247
    m, k1, k2 = 1.0, 1.0, 1.5
    r = hill.analyze(jeffcott(speed, m, k1, k2), tol=0.1 * EXACT_TOL)
    assert r.stable is (not unstable)
    # the closed form: the growth rate is Re(mu), since |-exp(mu T)| = exp(Re(mu) T)
    assert abs(r.growth_rate - _jeffcott_growth(m, k1, k2, speed)) < EXACT_TOL


def test_damped_jeffcott_multipliers():
    speed, m, k1, k2, c = 1.1, 2.0, 2.0, 3.0, 0.05
    r = hill.analyze(jeffcott(speed, m, k1, k2, c), tol=0.1 * EXACT_TOL)
    exact = _exact_multipliers(rotating_frame_matrix(speed, m * np.eye(2), c * np.eye(2),
                                                     np.diag([k1, k2]), [(0, 1)]), speed)
    assert _matched(r.multipliers, exact) < EXACT_TOL


# ------------------------------------------------------------------ beam rotors
def _rotor(n_elements, asymmetry=0.1, **kw):
    """A uniform shaft on damped isotropic bearings with a gyroscopic disk at mid-span."""
    return Rotor.uniform(n_elements, 1.0, 1.0, 1.0, asymmetry=asymmetry,
                         disks=[Disk(n_elements // 2, 1.0, 0.02, 0.04)],
                         bearings=[Bearing(0, 200.0, 0.5), Bearing(n_elements, 200.0, 0.5)], **kw)


@pytest.mark.parametrize("n_elements,speed", [(4, 2.0), (8, 2.0), (8, 8.0), (8, 25.0)])
def test_beam_rotor_multipliers_are_minus_exp_mu_T(n_elements, speed):
    rot = _rotor(n_elements)
    s = rot.system(speed)
    assert s.omega == pytest.approx(2 * speed) and s.bandwidth == 1 and s.n == rot.n
    r = hill.analyze(s, tol=0.1 * EXACT_TOL)
    assert r.converged
    assert _matched(r.multipliers, _exact_multipliers(rot.rotating_frame_matrix(speed), speed)) < EXACT_TOL


def test_beam_rotor_with_principal_axes_turned_and_mixed_sections():
    els = [ShaftElement(0.25, 1.0, 1.0, 0.15, 0.4), ShaftElement(0.25, 1.2, 1.0),
           ShaftElement(0.25, 1.0, 0.8, -0.1, 1.1), ShaftElement(0.25, 0.9, 1.0, 0.05)]
    rot = Rotor(tuple(els), (Disk(2, 0.5, 0.01, 0.03),), (Bearing(0, 100.0, 0.2), Bearing(4, 150.0, 0.1)))
    speed = 4.0
    r = hill.analyze(rot.system(speed), tol=0.1 * EXACT_TOL)
    assert _matched(r.multipliers, _exact_multipliers(rot.rotating_frame_matrix(speed), speed)) < EXACT_TOL


def test_round_shaft_has_constant_coefficients():
    rot = _rotor(4, asymmetry=0.0)
    s = rot.system(3.0)
    assert s.bandwidth == 0 and s.omega == pytest.approx(3.0)
    assert rot.periodic_terms() == []


def test_asymmetric_section_has_zero_mean_and_only_twice_the_speed():
    rot = _rotor(3)
    term = rot.periodic_terms()[0]
    assert set(term.harmonics) == {2}
    # the deviatoric part averages out over a revolution: the mean is the round shaft's
    assert np.abs(term.mean).max() < 1e-12 * np.abs(rot.stiffness()).max()
    # K(t) from the system equals R(W t) K_rot R(W t)^T sampled directly (rounding only)
    speed, t = 2.0, 0.37
    _, _, K = rot.system(speed).at(t)
    from hill.models.periodic_terms import _rotation

    R = _rotation(rot.n, rot.pairs, speed * t)
    direct = rot.stiffness() + R @ rot.asymmetric_stiffness() @ R.T
    np.testing.assert_allclose(K, direct, rtol=0, atol=1e-12 * np.abs(direct).max())


def test_isotropic_element_matrices_commute_with_rotation():
    # a sign error in the tilt convention would make the round shaft anisotropic
    from hill.models.periodic_terms import _rotation

    rot = _rotor(3, asymmetry=0.0)
    for angle in (0.3, 1.2, 2.5):
        R = _rotation(rot.n, rot.pairs, angle)
        for X in (rot.mass(), rot.stiffness(), rot.gyroscopic(), rot.damping()):
            np.testing.assert_allclose(R @ X @ R.T, X, rtol=0, atol=1e-12 * max(1.0, np.abs(X).max()))


# ------------------------------------------------------------------ time domain


@pytest.mark.slow
def test_40_dof_rotor_with_periodic_support_agrees_with_time_domain():
    rot = _rotor(9)
    assert rot.n == 40
    support = periodic_support(rot.n, [0, 1], 50.0, 2, phase=0.3)  # twice a revolution at bearing 0
    s = rot.system(8.0, periodic=[support])
    r = hill.analyze(s, tol=1e-9)
    ref = floquet_ref.analyze(time_domain_equivalent(s))
    # both estimates are ~1e-10 (Hill's rounding floor is 1.2e-10 here, so it
    # is asked for 1e-9); the multipliers have modulus <= 1, so exponent
    # errors of 1e-10 over T = 0.39 are multiplier errors below 1e-10
    assert r.converged and ref.converged
    assert _matched(r.multipliers, ref.multipliers) < 1e-8


# ------------------------------------------------------------------ refinement
def test_refined_shaft_converges_to_the_continuum_growth_rate():
    # A pinned-pinned uniform shaft: its first mode sin(pi z / L) is exact in
    # both planes, so the continuum is a Jeffcott rotor with k_i / m =
    # (pi / L)^4 EI (1 +- a) / m.  Cubic elements with consistent mass converge
    # like h^4 in the eigenvalues: the error must fall about 16-fold per halving.
    EI, m, L, a = 1.0, 1.0, 1.0, 0.2
    w1 = (np.pi / L) ** 2 * np.sqrt(EI / m)
    speed = w1
    exact = _jeffcott_growth(1.0, w1**2 * (1 + a), w1**2 * (1 - a), speed)
    errors = []
    for n in (2, 4, 8, 16):
        rot = Rotor.uniform(n, L, EI, m, asymmetry=a, pinned=(0, n))
        # 1e-9: a thousandth of the smallest discretisation error measured
        r = hill.analyze(rot.system(speed), tol=1e-9)
        errors.append(abs(r.growth_rate - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # measured 13.3, 15.7, 15.9; 12 leaves margin below the asymptotic 16
    assert np.all(ratios > 12), (errors, ratios)
    assert errors[-1] < 2e-6


# ------------------------------------------------------------------ building blocks
def test_periodic_support_is_the_cosine_it_says():
    n, W, t = 6, 1.7, 0.41
    term = periodic_support(n, [1, 4], 3.0, 3, phase=0.5)
    s = assemble(W, np.eye(n), np.zeros((n, n)), 10 * np.eye(n), [term])
    assert s.omega == pytest.approx(3 * W)
    _, _, K = s.at(t)
    expect = 10 * np.eye(n)
    expect[[1, 4], [1, 4]] += 3.0 * np.cos(3 * W * t + 0.5)
    np.testing.assert_allclose(K, expect, rtol=0, atol=1e-13)


def test_assemble_uses_the_common_divisor_of_the_harmonics():
    n = 4
    a = periodic_support(n, [0], 1.0, 2)
    b = periodic_support(n, [1], 1.0, 4)
    s = assemble(1.0, np.eye(n), np.zeros((n, n)), 5 * np.eye(n), [a, b])
    assert s.omega == pytest.approx(2.0) and s.bandwidth == 2


@pytest.mark.parametrize("call,match", [
    (lambda: ShaftElement(1.0, 1.0, 1.0, asymmetry=1.0), "asymmetry"),
    (lambda: ShaftElement(-1.0, 1.0, 1.0), "length"),
    (lambda: Disk(-1, 1.0), "node"),
    (lambda: Bearing(0, -1.0), "k"),
    (lambda: Rotor((ShaftElement(1.0, 1.0, 1.0),), (Disk(3, 1.0),)), "nodes 0..1"),
    (lambda: Rotor(()), "at least one"),
    (lambda: Rotor.uniform(0, 1.0, 1.0, 1.0), "n_elements"),
    (lambda: periodic_support(4, [5], 1.0, 1), "dofs"),
    (lambda: periodic_support(4, [0], 1.0, 0), "harmonic"),
    (lambda: rotating_term(np.ones((3, 3)), [(0, 1)]), "couples"),
    (lambda: rotating_term(np.eye(2), [(0, 0)]), "distinct"),
    (lambda: PeriodicTerm("Q", np.eye(2)), "coefficient"),
    (lambda: assemble(1.0, np.eye(2), np.eye(2), np.eye(3)), "one size"),
    (lambda: assemble(-1.0, np.eye(2), np.eye(2), np.eye(2)), "speed"),
    (lambda: rotating_frame_matrix(1.0, np.diag([1.0, 2.0]), np.eye(2), np.eye(2), [(0, 1)]), "isotropic"),
    (lambda: jeffcott(1.0, 1.0, 1.0, 1.0, damping=-1.0), "damping"),
])
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@dataclasses.dataclass(frozen=True)
class _AsymmetricRotorFactory:
    """A 20-coordinate beam rotor over (speed, asymmetry of every element): a plain chart factory."""

    axes = ("speed", "asymmetry")

    def rotor(self, asymmetry):
        return Rotor.uniform(4, length=1.0, EI=1.0, mass_per_length=1.0, asymmetry=asymmetry,
                             disks=[Disk(2, mass=1.0, Id=0.02, Ip=0.04)],
                             bearings=[Bearing(0, k=200.0, c=0.5), Bearing(4, k=200.0, c=0.5)])

    def __call__(self, speed, asymmetry):
        return self.rotor(asymmetry).system(speed)


def test_tracing_a_beam_rotor_chart_follows_the_exact_rotating_frame_boundary():
    """``hill.trace_boundaries`` on a finite-element rotor, unchanged, against the rotating-frame reference.

    The damped rotor is unstable between its two first critical speeds once
    the asymmetry overcomes the bearings' damping; the zone's two edges are
    where a real rotating-frame exponent ``mu`` crosses zero (fixed-frame
    multiplier -1).  Every certified vertex must have the exact growth rate
    change sign 1e-6 (of the axis ranges) either side along the curve's
    normal: the exact growth moves by |grad| * 1e-6 there, at least 1.7e-4 on
    this chart, far above the rounding of the refined rotating-frame
    eigenvalues (~1e-13).  And the
    traced regions must classify a grid of exact verdicts.
    """
    from hill.sweep import SerialExecutor

    fac = _AsymmetricRotorFactory()
    x_range, y_range = (3.0, 8.0), (0.02, 0.3)
    bl = hill.trace_boundaries(fac, x_range, y_range, settings=hill.TraceSettings(scan=(9, 5)),
                               executor=SerialExecutor())
    assert fac(5.0, 0.1).n == 20
    assert [b.crossing for b in bl] == ["-1", "-1"]
    assert all(b.ends == ("edge", "edge") for b in bl)

    def exact_growth(p):
        return float(fac.rotor(p[1]).rotating_frame_exponents(p[0]).real.max())

    span = np.array([x_range[1] - x_range[0], y_range[1] - y_range[0]])
    checked = 0
    for b in bl:
        u = b.points / span
        for i in range(1, len(u) - 1):
            if not b.certified[i]:
                continue
            chord = u[i + 1] - u[i - 1]
            normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
            lo, hi = (exact_growth(b.points[i] + s * 1e-6 * normal * span) for s in (-1, 1))
            assert lo * hi < 0, (b.points[i], lo, hi)
            checked += 1
    assert checked >= 8
    xs, ys = np.meshgrid(np.linspace(3.05, 7.95, 50), np.linspace(0.025, 0.295, 12))
    exact = np.array([[exact_growth((x, y)) > 0 for x, y in zip(rx, ry)] for rx, ry in zip(xs, ys)])
    assert exact.any() and not exact.all()
    # cells whose verdict differs: only where a cell centre lies within the
    # traced polylines' chord error of the boundary, none on this grid
    assert np.array_equal(bl.unstable(xs, ys), exact)
