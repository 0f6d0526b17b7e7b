"""The U-joint building block (hill/models/ujoint.py) and hinged rotors.

References nobody here wrote:

* the exact Cardan-joint kinematics, built from vectors: the driving yoke's
  cross arm ``a`` (perpendicular to the driving axis, turning with the
  driving angle) and the driven yoke's arm ``b``, perpendicular to ``a`` and
  to the driven axis, fix the driven angle; for a joint bent in one plane
  this is the textbook ``tan(phi_out) = tan(phi_in) / cos(beta)``;
* the torque-driven parts of the paper's coupling matrices (Appendix A, as
  transcribed in ``hill/models/driveline.py``), rebuilt from the block with
  the paper's Eq. 12 mode slopes;
* the time-domain monodromy matrix of ``floquet_ref`` for a finite-element
  rotor with a U-joint hinge under torque, and the continuum frequencies of
  hinged beams.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import floquet_ref
import hill
from hill.models import (Bearing, Disk, Driveline, PeriodicTerm, Rotor, UJoint, UJointChain, assemble,
                         driveline_chain)
from hill.models import driveline as transcription

from .references import time_domain_equivalent
from .test_rotor import _matched

PI = math.pi

#: A parameter point unlike the paper's (as in test_driveline_matrices.py).
ODD = dict(delta=0.03, gamma=-0.02, mu=0.3)

#: The paper's two misalignment cases and the odd point: (delta, gamma).
CASES = {"offset": (0.05, -0.05), "angular": (0.05, 0.05), "odd": (ODD["delta"], ODD["gamma"])}

#: Relative tolerance for one formula evaluated two ways (a few roundings of
#: O(1) numbers, and the discrete Fourier transform's, about 1e-16).
EXACT = 1e-12


# ------------------------------------------------------------ exact kinematics
def _rotation(r) -> np.ndarray:
    """Rotation matrix of the rotation vector ``r`` (Rodrigues)."""
    r = np.asarray(r, float)
    angle = np.linalg.norm(r)
    if angle == 0.0:
        return np.eye(3)
    k = r / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _tilt(v, w) -> np.ndarray:
    """Frame of a shaft tilted by the slopes (v, w) from the axis e1: the one rotation
    about an axis perpendicular to e1 that takes e1 there (columns: axis, then the
    transverse directions the angles are measured in)."""
    return _rotation([0.0, -w, v])


def _exact_increment(angle, s_in, s_out, theta) -> float:
    """Driven angle less driving angle of a Cardan joint, exactly.

    The driving shaft's frame is its slopes' tilt of the reference; the
    driven shaft's is the static misalignment's tilt of the reference, then
    its slopes' tilt in that frame.  The cross arm ``a`` is at ``angle`` from
    the driving frame's first transverse axis; the driven arm ``b = e_out x a``
    is then at ``angle + pi / 2`` when everything is aligned, so the driven
    angle is b's angle less ``pi / 2``.
    """
    F_in = _tilt(*s_in)
    F_out = _tilt(*theta) @ _tilt(*s_out)
    a = math.cos(angle) * F_in[:, 1] + math.sin(angle) * F_in[:, 2]
    b = np.cross(F_out[:, 0], a)
    out = math.atan2(b @ F_out[:, 2], b @ F_out[:, 1]) - 0.5 * PI
    return (out - angle + PI) % (2 * PI) - PI


def _exact_joint_increment(joint: UJoint, angle, q) -> float:
    """:func:`_exact_increment` of a :class:`UJoint`'s slopes, angles and twist at ``q``."""
    vp, wp, v, w = joint.slopes @ q
    twist = 0.0 if joint.twist is None else joint.twist @ q
    return _exact_increment(angle + joint.phase + joint.windup + twist, (vp, wp), (v, w),
                            (joint.theta_v, joint.theta_w))


@pytest.mark.parametrize("beta", [0.05, 0.3, 0.8])
def test_exact_reference_is_the_textbook_joint_bent_in_one_plane(beta):
    """tan(phi_out) = tan(phi_in) / cos(beta), phi measured from the plane of the bend.

    Bent towards w instead, the angles are measured from the normal to that
    plane: tan(phi_out) = tan(phi_in) cos(beta).  Rounding only (1e-12).
    """
    for phi in np.linspace(-1.4, 1.4, 15):
        out = phi + _exact_increment(phi, (0, 0), (0, 0), (beta, 0))
        assert math.tan(out) == pytest.approx(math.tan(phi) / math.cos(beta), rel=1e-12, abs=1e-12)
        out = phi + _exact_increment(phi, (0, 0), (0, 0), (0, beta))
        assert math.tan(out) == pytest.approx(math.tan(phi) * math.cos(beta), rel=1e-12, abs=1e-12)


#: The joint's configurations: which of the driving slopes, driven slopes and
#: static misalignment are present (the paper's A: rigid driving shaft; B:
#: aligned; C: rigid driven shaft; and both shafts moving and misaligned).
CONFIGURATIONS = {"A": (0, 1, 1), "B": (1, 1, 0), "C": (1, 0, 1), "general": (1, 1, 1)}


@pytest.mark.parametrize("config", CONFIGURATIONS)
def test_eq5b_error_falls_as_the_fourth_power_of_the_angles(config):
    """Eq. 5b is the expansion of the exact increment to second order; the increment is
    even in the angles (turning the whole joint half a revolution about its axis
    reverses every angle and leaves it), so the error is fourth order: the log-log
    slope of the largest error over 30 random configurations at angle sizes h, h/2,
    h/4 is 4.  Measured 3.98-4.04 at h = 0.08 (the sixth-order term bends it by
    O(h^2)); a second-order mistake would give 3 or 2, hence the band 3.8-4.2.
    """
    rng = np.random.default_rng(7)
    present = np.repeat(CONFIGURATIONS[config], 2).astype(float)
    directions = rng.standard_normal((30, 6)) * present
    angles = rng.uniform(0, 2 * PI, 30)
    rows = np.eye(4)                       # the slopes are the coordinates
    sizes = np.array([0.08, 0.04, 0.02])
    errors = []
    for h in sizes:
        worst = 0.0
        for x, phi in zip(directions * h, angles):
            joint = UJoint(rows, theta_v=x[4], theta_w=x[5])
            q = x[:4]
            worst = max(worst, abs(joint.increment(phi, q) - _exact_increment(phi, x[0:2], x[2:4], x[4:6])))
        errors.append(worst)
    slope = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    assert 3.8 < slope < 4.2, (errors, slope)


def _random_joint(rng, n=5, angle=0.05, twist=True, **kw) -> UJoint:
    return UJoint(rng.standard_normal((4, n)), theta_v=angle * rng.standard_normal(),
                  theta_w=angle * rng.standard_normal(), phase=rng.uniform(0, PI), windup=0.3 * rng.standard_normal(),
                  twist=rng.standard_normal(n) if twist else None, **kw)


def _fd_hessian(f, n, h):
    """Central second differences of ``f`` at 0."""
    H = np.zeros((n, n))
    E = np.eye(n) * h
    for i in range(n):
        for j in range(n):
            H[i, j] = (f(E[i] + E[j]) - f(E[i] - E[j]) - f(E[j] - E[i]) + f(-E[i] - E[j])) / (4 * h * h)
    return H


def test_gradient_and_hessian_are_the_derivatives_of_eq5b():
    """Against central differences of the block's own Eq. 5b (step 1e-4: truncation
    h^2 f'''' about 1e-8 for O(1) derivatives, rounding eps / h^2 about 2e-8; 1e-6)."""
    rng = np.random.default_rng(3)
    joint = _random_joint(rng)
    h = 1e-4
    for angle in (0.0, 0.7, 2.1):
        f = lambda q: joint.increment(angle, q)
        grad = np.array([(f(e) - f(-e)) / (2 * h) for e in np.eye(joint.n) * h])
        assert np.allclose(joint.gradient(angle), grad, atol=1e-6)
        assert np.allclose(joint.hessian(angle), _fd_hessian(f, joint.n, h), atol=1e-6)


def test_torque_stiffness_is_the_hessian_of_the_exact_output_angle_when_aligned():
    """T times the exact kinematics' Hessian, by central differences, equals the block's
    stiffness exactly at zero static misalignment: Eq. 5b's error is of fourth
    order in all angles together, so its Hessian in the slopes and twist is of
    second order in the static misalignment and vanishes with it.  Step 5e-5 in
    coordinates whose slopes are O(3) per unit: the fourth-order terms leave a
    truncation error of about (3 h)^2 T = 6e-8 of the entries (measured 3.9e-6 at
    h = 2e-4, 16 times this), rounding 1e-16 / h^2 T = 1e-7; tolerance 1e-6 of
    the largest entry."""
    rng = np.random.default_rng(11)
    joint = _random_joint(rng, angle=0.0)
    T = 2.5
    stiffness, _ = UJointChain(joint).torque_terms(T)
    for angle in (0.0, 0.4, 1.9):
        exact = T * _fd_hessian(lambda q: _exact_joint_increment(joint, angle, q), joint.n, 5e-5)
        block = stiffness.mean + sum(c * math.cos(k * angle) + s * math.sin(k * angle)
                                     for k, (c, s) in stiffness.harmonics.items())
        scale = np.abs(block).max()
        assert np.allclose(block, exact, rtol=0, atol=1e-6 * scale), np.abs(block - exact).max() / scale


def test_torque_stiffness_error_is_second_order_in_the_misalignment():
    """With static misalignment the block's Hessian differs from the exact one by
    O(theta^2): log-log slope 2 over theta = 0.08, 0.04, 0.02 (measured 2.00;
    the band 1.8-2.2 allows the fourth-order term; a first-order mistake in the
    torsion-bending terms, which are proportional to the misalignment, would
    give 1)."""
    rng = np.random.default_rng(5)
    base = _random_joint(rng, angle=1.0)
    sizes = np.array([0.08, 0.04, 0.02])
    errors = []
    for h in sizes:
        joint = UJoint(base.slopes, theta_v=h * base.theta_v, theta_w=h * base.theta_w, phase=base.phase,
                       windup=base.windup, twist=base.twist)
        worst = 0.0
        for angle in (0.3, 1.1, 2.5):
            exact = _fd_hessian(lambda q: _exact_joint_increment(joint, angle, q), joint.n, 2e-4)
            worst = max(worst, np.abs(joint.hessian(angle) - exact).max())
        errors.append(worst)
    slope = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    assert 1.8 < slope < 2.2, (errors, slope)


def test_torque_terms_are_the_hessian_and_gradient_at_every_angle():
    """The term's mean and 2 Omega harmonic reproduce T H(Omega t) and the forcing
    -T g(Omega t) (to rounding); no 4 Omega harmonic; the stiffness is symmetric."""
    rng = np.random.default_rng(2)
    chain = UJointChain([_random_joint(rng), _random_joint(rng, twist=False)], output_twist=rng.standard_normal(5))
    T = -0.7
    K, F = chain.torque_terms(T)
    assert set(K.harmonics) == {2} and set(F) == {0, 2}
    for angle in np.linspace(0, PI, 7):
        c, s = math.cos(2 * angle), math.sin(2 * angle)
        H = K.mean + c * K.harmonics[2][0] + s * K.harmonics[2][1]
        assert np.allclose(H, T * chain.hessian(angle), rtol=0, atol=EXACT * np.abs(H).max())
        assert np.allclose(H, H.T, rtol=0, atol=EXACT * np.abs(H).max())
        f = F[0] + c * F[2][0] + s * F[2][1]
        assert np.allclose(f, -T * chain.gradient(angle), rtol=0, atol=EXACT * np.abs(f).max())


def test_load_inertia_terms_are_the_linearised_lagrange_term():
    """J_L Omega_L' dphi_L/dq linearised, against the exact (non-linear) Lagrange term by
    differences: phi_L(t, q) from the block's Eq. 5b, Omega_L' = d^2 phi_L / dt^2 of
    a motion through eps (u, v, w) (displacement, velocity, acceleration) at t, and
    the term's derivative in eps at 0.  Central differences: eps = 2e-5 (the cubic
    remainder is eps^2 times about 1e3 of the linear term here: 6e-4 measured at
    eps = 1e-3, so 4e-7 now); time step 1e-3 (truncation about 1e-6, rounding of
    an O(1e-2) angle over dt^2 and eps, 1e-6); agreement to 2e-5 of the largest
    term."""
    rng = np.random.default_rng(4)
    chain = UJointChain([_random_joint(rng, angle=0.1), _random_joint(rng, angle=0.1, twist=False)],
                        output_twist=rng.standard_normal(5))
    J, W = 0.8, 1.7
    (M, C, K), F = chain.load_inertia_terms(J, W)
    n = chain.n

    def series(term, t):
        return term.mean + sum(c * math.cos(k * W * t) + s * math.sin(k * W * t) for k, (c, s) in term.harmonics.items())

    def lagrange_term(t, q, qd, qdd, dt=1e-3):
        """J_L Omega_L' dphi_L/dq of the motion through (q, qd, qdd) at t, by differences in time."""
        def phi(tau):
            x = q + qd * (tau - t) + 0.5 * qdd * (tau - t) ** 2
            return chain.output_angle(W * tau, x)   # less the input's W tau, whose acceleration is 0
        acc = (phi(t + dt) - 2 * phi(t) + phi(t - dt)) / dt**2
        h = 1e-6
        grad = np.array([(chain.output_angle(W * t, q + e) - chain.output_angle(W * t, q - e)) / (2 * h)
                         for e in np.eye(n) * h])
        return J * acc * grad

    for t in (0.2, 0.9):
        u, v, w = rng.standard_normal((3, n))
        eps = 2e-5
        linear = (lagrange_term(t, eps * u, eps * v, eps * w) - lagrange_term(t, -eps * u, -eps * v, -eps * w)) / (2 * eps)
        zero = lagrange_term(t, 0 * u, 0 * v, 0 * w)
        predicted = series(M, t) @ w + series(C, t) @ v + series(K, t) @ u
        forcing = F[0] + sum(c * math.cos(k * W * t) + s * math.sin(k * W * t) for k, (c, s) in ((k, F[k]) for k in F if k))
        scale = np.abs(predicted).max()
        assert np.allclose(linear, predicted, rtol=0, atol=2e-5 * scale), np.abs(linear - predicted).max() / scale
        assert np.allclose(-zero, forcing, rtol=0, atol=1e-5 * max(np.abs(forcing).max(), 1e-300))


# ------------------------------------------------------------ the paper's model
def _printed_rows(mu) -> np.ndarray:
    """The row scaling of the printed ND matrices: 1 / (modal inertia 1/2) for bending,
    1 / (mu t_C^2) with the twist t_C = 1/2 at C for torsion (docs/model.md)."""
    return np.diag([2.0] * 8 + [4.0 / mu])


def _torque_brackets(delta, gamma, windup, mu):
    """The block's torque stiffness of joints A, B, C, as the printed ``tau pi^2`` brackets."""
    K, _ = driveline_chain(delta, gamma, windup=windup).torque_terms(1.0)
    S = _printed_rows(mu) / PI**2
    return {"K0": S @ K.mean, "Kc2": S @ K.harmonics[2][0], "Ks2": S @ K.harmonics[2][1]}


PRINTED_TORQUE = {"K0": transcription.appendix_K0_torque, "Kc2": transcription.appendix_Kc2_torque,
                  "Ks2": transcription.appendix_Ks2_torque}


@pytest.mark.parametrize("case", CASES)
def test_papers_torque_brackets_follow_from_the_block(case):
    """Without static windup every printed entry of the torque brackets of K0, Kc2, Ks2
    is the block's, to rounding, except Ks2[8, 8]: the block has T (t_C gamma)^2
    sin 2 Omega t there (the torsion-torsion term of Eq. 5b's phase dependence,
    second order in the misalignment), which the paper drops."""
    d, g = CASES[case]
    mu = ODD["mu"]
    mine = _torque_brackets(d, g, 0.0, mu)
    expected_88 = {"K0": 0.0, "Kc2": 0.0, "Ks2": g * g / (mu * PI**2)}
    for name, bracket in PRINTED_TORQUE.items():
        printed = bracket(d, g, 0.0, mu)
        block = mine[name]
        assert block[8, 8] == pytest.approx(expected_88[name], rel=EXACT, abs=1e-300), name
        block[8, 8] = printed[8, 8] = 0.0
        assert np.allclose(block, printed, rtol=0, atol=EXACT * np.abs(printed).max()), name


@pytest.mark.parametrize("case", CASES)
def test_papers_static_windup_terms_follow_from_the_block_with_half_the_windup_at_b(case):
    """The printed torque brackets are affine in phi_s; their phi_s coefficient in the
    bending rows and columns is the block's derivative in the windup at C when
    joint B, halfway along the twist mode, has half the windup (central differences,
    step 1e-6: the block is a trigonometric polynomial in the windup, truncation
    1e-12, rounding 1e-10; 1e-8 of the largest entry).  The printed torsion row and
    column have no phi_s term; the block's is T gamma phi_s (third order, dropped
    by the paper): here it is only checked to vanish with gamma."""
    d, g = CASES[case]
    mu, h = ODD["mu"], 1e-6
    plus, minus = _torque_brackets(d, g, h, mu), _torque_brackets(d, g, -h, mu)
    for name, bracket in PRINTED_TORQUE.items():
        printed = bracket(d, g, 1.0, mu) - bracket(d, g, 0.0, mu)
        block = (plus[name] - minus[name]) / (2 * h)
        scale = np.abs(printed).max() if name != "K0" else 1.0
        assert np.allclose(block[:8, :8], printed[:8, :8], rtol=0, atol=1e-8 * scale), name
        assert not np.any(printed[8]) and not np.any(printed[:, 8]), name
    no_gamma = _torque_brackets(d, 0.0, h, mu)["Kc2"] - _torque_brackets(d, 0.0, -h, mu)["Kc2"]
    assert np.abs(no_gamma[8]).max() < 1e-12 and np.abs(no_gamma[:, 8]).max() < 1e-12


#: Scale factors of the misalignment at which the block's load inertia terms are
#: sampled to split them into powers of the angles (degrees 0 to 4).
POWERS_AT = np.array([-2.0, -1.0, 1.0, 2.0, 3.0])


def _inertia_by_degree(delta, gamma, mu, f0):
    """The block's load-inertia terms (printed scaling) split into homogeneous parts of
    degree 0..4 in (delta, gamma): ``{(name, harmonic part): array (5, 9, 9)}``."""
    samples = []
    for s in POWERS_AT:
        terms, _ = driveline_chain(s * delta, s * gamma).load_inertia_terms(mu, f0)
        S = _printed_rows(mu)
        out = {}
        for t in terms:
            out[(t.coefficient, 0)] = S @ t.mean
            for k, (c, si) in t.harmonics.items():
                out[(t.coefficient, ("c", k))] = S @ c
                out[(t.coefficient, ("s", k))] = S @ si
        samples.append(out)
    V = np.vander(POWERS_AT, 5, increasing=True)
    return {key: np.linalg.solve(V, np.array([x[key] for x in samples]).reshape(5, -1)).reshape(5, 9, 9)
            for key in samples[0]}


PRINTED_INERTIA = {("M", 0): "M0", ("M", ("c", 2)): "Mc2", ("M", ("s", 2)): "Ms2",
                   ("C", 0): "C0", ("C", ("c", 2)): "Cc2", ("C", ("s", 2)): "Cs2",
                   ("K", 0): "K0", ("K", ("c", 2)): "Kc2", ("K", ("s", 2)): "Ks2"}


@pytest.mark.parametrize("case", CASES)
def test_papers_load_inertia_couplings_follow_from_the_block(case):
    """J_L Omega_L' dphi_L/dq of the block, kept (like the paper) to second order in
    the angles and to the 2 Omega harmonic, is every printed inertia and damping
    coupling and the speed brackets of the stiffness couplings (tau = 0, no windup),
    entry by entry; the block's degree-0 part is the torsion mode's own load inertia
    (the nominal M[8, 8] = 1).  The split into degrees is a 5-point Vandermonde solve
    (condition about 50) on entries whose largest is 1: rounding 1e-14 absolute;
    tolerance 1e-12 of each printed matrix's largest entry (1e-4 or more)."""
    d, g = CASES[case]
    mu, f0 = ODD["mu"], 1.3
    printed = Driveline(delta=d, gamma=g, mu=mu).matrices(f0)
    parts = _inertia_by_degree(d, g, mu, f0)
    for key, name in PRINTED_INERTIA.items():
        by_degree = parts[key]
        low = by_degree[0]
        expected_low = np.zeros((9, 9))
        if key == ("M", 0):
            expected_low[8, 8] = 1.0
        assert np.allclose(low, expected_low, rtol=0, atol=1e-13), name
        kept = by_degree[1] + by_degree[2]
        scale = np.abs(printed[name]).max()
        assert np.allclose(kept, printed[name], rtol=0, atol=1e-12 * scale), (name, np.abs(kept - printed[name]).max() / scale)


# ------------------------------------------------------------ hinged rotors


def _frequencies(rotor, count):
    return np.sqrt(np.sort(scipy.linalg.eigh(rotor.stiffness(), rotor.mass(), eigvals_only=True)))[:count]


def test_hinge_makes_a_supported_two_span_beam_two_pinned_pinned_spans():
    """Pinned at both ends and at a hinge in the middle, each span is a pinned-pinned
    beam: the lowest four frequencies (two per plane) are those of one span modelled
    alone, to rounding (1e-10 relative), and near the continuum's pi^2 for a unit
    span (the cubic elements' error with 4 per span is 2.6e-4; 1e-3).  Without the
    hinge the second pair is the clamped-pinned span's, 15.418 (the continuum
    3.9266^2; 1e-3)."""
    hinged = Rotor.uniform(8, length=2.0, EI=1.0, mass_per_length=1.0, pinned=(0, 4, 8), hinges=(4,))
    straight = Rotor.uniform(8, length=2.0, EI=1.0, mass_per_length=1.0, pinned=(0, 4, 8))
    span = Rotor.uniform(4, length=1.0, EI=1.0, mass_per_length=1.0, pinned=(0, 4))
    assert hinged.n == straight.n + 2
    f_span = _frequencies(span, 2)
    f = _frequencies(hinged, 4)
    assert np.allclose(f, [f_span[0]] * 4, rtol=1e-10)
    assert np.allclose(f, PI**2, rtol=1e-3)
    assert np.allclose(_frequencies(straight, 4)[2:], 3.92660231**2, rtol=1e-3)


def test_hinge_carries_no_bending_moment():
    """A kink at the hinge (left shaft still, right shaft turned rigidly about the
    hinge in both planes) costs no strain energy: K q = 0 without bearings."""
    rot = Rotor.uniform(4, length=2.0, EI=1.0, mass_per_length=1.0, hinges=(2,))
    z = np.linspace(0.0, 2.0, 5)
    q = np.zeros(rot.n)
    base = [0, 4, 8, 14, 18]                    # x of each node; node 2 has six coordinates
    sx, sy = 0.3, -0.2                           # slopes dx/dz, dy/dz of the right shaft
    for node in (3, 4):
        b = base[node]
        q[b], q[b + 1], q[b + 2], q[b + 3] = sx * (z[node] - 1.0), sy * (z[node] - 1.0), -sy, sx
    q[base[2] + 4], q[base[2] + 5] = -sy, sx     # the right-hand tilts at the hinge
    assert np.allclose(rot.hinge_slopes(2) @ q, [0.0, 0.0, sx, sy])
    K = rot.stiffness()
    assert np.abs(K @ q).max() < 1e-12 * np.abs(K).max()
    straight = Rotor.uniform(4, length=2.0, EI=1.0, mass_per_length=1.0)
    # the straight shaft has no such mode: its smallest non-rigid stiffness is positive
    assert np.sort(np.linalg.eigvalsh(straight.stiffness()))[4] > 1e-3


@pytest.mark.parametrize("speed", [3.0, 9.0])
def test_hinged_asymmetric_rotor_multipliers_are_minus_exp_mu_T(speed):
    """The hinge's tilts turn with the shaft (a third pair at the node), so the exact
    rotating-frame reference applies: multipliers to 1e-8 (as test_rotor.py)."""
    rot = Rotor.uniform(4, length=2.0, EI=1.0, mass_per_length=1.0, asymmetry=0.1, hinges=(2,),
                        disks=[Disk(1, mass=0.5, Id=0.02, Ip=0.04)],
                        bearings=[Bearing(0, k=300.0, c=0.3), Bearing(2, k=300.0, c=0.3), Bearing(4, k=300.0, c=0.3)])
    assert len(rot.pairs) * 2 == rot.n == 22
    r = hill.analyze(rot.system(speed), tol=1e-9)
    exact = -np.exp(rot.rotating_frame_exponents(speed) * PI / speed)
    assert r.converged and _matched(r.multipliers, exact) < 1e-8


def _ujoint_rotor(damping=0.05):
    """Two shafts of two elements each, joined by a U-joint hinge at node 2, on three bearings."""
    return Rotor.uniform(4, length=2.0, EI=1.0, mass_per_length=1.0, hinges=(2,),
                         bearings=[Bearing(node, k=500.0, c=damping) for node in (0, 2, 4)])


@pytest.mark.parametrize("speed, unstable", [(9.3, True), (8.0, False)])
def test_rotor_with_ujoint_under_torque_agrees_with_the_time_domain(speed, unstable):
    """Torque through a misaligned U-joint hinge: one 2 Omega harmonic, so the
    structured solver takes it; multipliers against floquet_ref's monodromy matrix
    to 1e-8 (both estimates about 1e-12; the two agree to 1e-11).  Near Omega =
    omega_1 = 9.35 (2 Omega at the sum of two first-mode frequencies, the paper's
    Fig. 7 zone) the torque destabilises the rotor, which is stable without it."""
    rot = _ujoint_rotor()
    joint = UJoint(rot.hinge_slopes(2), theta_v=0.02, theta_w=0.05)
    K, _ = UJointChain(joint).torque_terms(0.2)
    s = rot.system(speed, periodic=[K])
    r = hill.analyze(s, tol=1e-9)
    ref = floquet_ref.analyze(time_domain_equivalent(s))
    assert r.converged and ref.converged
    assert any("structured" in e for e in r.info["eigensolvers"])
    assert _matched(r.multipliers, ref.multipliers) < 1e-8
    assert (np.abs(r.multipliers).max() > 1.0) == unstable
    assert np.abs(hill.analyze(rot.system(speed), tol=1e-9).multipliers).max() < 1.0


def test_undamped_rotor_with_ujoint_under_torque_is_hamiltonian():
    """T times a Hessian is a symmetric stiffness: without damping the system is
    Hamiltonian and its multipliers come in pairs (m, 1/m); to 1e-8."""
    rot = _ujoint_rotor(damping=0.0)
    K, _ = UJointChain(UJoint(rot.hinge_slopes(2), theta_w=0.05)).torque_terms(0.2)
    m = hill.analyze(rot.system(9.3, periodic=[K]), tol=1e-10).multipliers
    assert np.abs(m).max() > 1.0
    assert _matched(m, 1.0 / m) < 1e-8


def test_rotor_with_ujoint_and_load_inertia_agrees_with_the_time_domain():
    """A load inertia behind the joint adds M(t), C(t), K(t) at 2 and 4 Omega (the
    dense path): multipliers against floquet_ref to 1e-8 (Hill asked for 1e-8: its
    estimate is 1.5e-9 here, just above 1e-9)."""
    rot = _ujoint_rotor()
    chain = UJointChain(UJoint(rot.hinge_slopes(2), theta_w=0.08))
    torque, _ = chain.torque_terms(0.1)
    inertia, _ = chain.load_inertia_terms(0.5, 7.0)
    s = rot.system(7.0, periodic=[torque, *inertia])
    assert s.bandwidth_of("M") == 2
    r = hill.analyze(s, tol=1e-8)
    ref = floquet_ref.analyze(time_domain_equivalent(s))
    assert r.converged and ref.converged
    assert _matched(r.multipliers, ref.multipliers) < 1e-8


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize("call, match", [
    (lambda: UJoint(np.zeros((3, 4))), "slopes"),
    (lambda: UJoint(np.full((4, 2), np.nan)), "non-finite"),
    (lambda: UJoint(np.zeros((4, 3)), twist=np.zeros(2)), "twist"),
    (lambda: UJoint(np.zeros((4, 3)), theta_w=float("inf")), "theta_w"),
    (lambda: UJoint(np.eye(4)).increment(0.0, np.zeros(3)), "q must"),
    (lambda: UJointChain(()), "at least one"),
    (lambda: UJointChain([UJoint(np.zeros((4, 3))), UJoint(np.zeros((4, 4)))]), "different numbers"),
    (lambda: UJointChain([np.zeros((4, 3))]), "UJoint objects"),
    (lambda: UJointChain(UJoint(np.zeros((4, 3))), output_twist=np.zeros(4)), "output_twist"),
    (lambda: UJointChain(UJoint(np.zeros((4, 3)))).torque_terms(float("nan")), "torque"),
    (lambda: UJointChain(UJoint(np.zeros((4, 3)))).load_inertia_terms(-1.0, 2.0), "inertia"),
    (lambda: UJointChain(UJoint(np.zeros((4, 3)))).load_inertia_terms(1.0, 0.0), "speed"),
    (lambda: driveline_chain("a", 0.0), "delta"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(0,)), "interior"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(4,)), "interior"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(2, 2)), "repeats"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(1.5,)), "hinges"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(2,), disks=[Disk(2, 1.0, Id=0.1)]), "hinge node 2"),
    (lambda: Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(2,)).hinge_slopes(1), "not a hinge"),
])
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_disk_with_mass_only_may_sit_at_a_hinge():
    rot = Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(2,), disks=[Disk(2, 1.0)])
    i = 8                                       # x of node 2
    assert rot.mass()[i, i] - Rotor.uniform(4, 1.0, 1.0, 1.0, hinges=(2,)).mass()[i, i] == pytest.approx(1.0)


# ------------------------------------------------------------ the driveline rebuilt
def _driveline_from_the_block(d: Driveline, f0: float):
    """The paper's nominal model (Eq. 18a) plus the block's torque and load-inertia terms
    of joints A, B, C, in the printed row scaling: Eq. 18b without its truncations
    (exact windup phase, third and fourth order in the angles, 4 Omega kept)."""
    M, C, K = d.replace(delta=0.0, gamma=0.0, tau=0.0).nominal_matrices(f0)
    S = _printed_rows(d.mu)
    chain = driveline_chain(d.delta, d.gamma, windup=d.phi_s)
    terms = [chain.torque_terms(d.tau)[0]]
    if d.delta or d.gamma:
        terms += chain.load_inertia_terms(d.mu, f0)[0]
    scaled = []
    for t in terms:
        mean = S @ t.mean
        if t.coefficient == "M":
            mean[8, 8] -= 1.0                    # the nominal M already holds J_L on the torsion mode
        scaled.append(PeriodicTerm(t.coefficient, mean, {k: (S @ c, S @ s) for k, (c, s) in t.harmonics.items()}))
    return assemble(f0, M, C, K, scaled)


def _growth(system):
    return float(np.max(hill.analyze(system, tol=1e-9).exponents.real))


def test_driveline_rebuilt_from_the_block_converges_to_the_printed_model_with_the_angle():
    """The torsion-bending zone near (f_phi + f1)/2 (offset misalignment, no torque):
    the peak growth rates of the printed model and of the one rebuilt from the block
    differ by the terms the paper drops (third order in the angles and the 4 Omega
    harmonic), so the relative difference must shrink with the angle (measured 22.6 %
    at 8 deg, 6.6 % at 5 deg, 0.76 % at 3 deg; bound 2 % at 3 deg)."""
    differences = []
    for degrees, f0 in ((8.0, 0.566), (5.0, 0.563), (3.0, 0.562)):
        d = Driveline.offset(degrees)
        printed, block = _growth(d.system(f0)), _growth(_driveline_from_the_block(d, f0))
        assert printed > 0 and block > 0, degrees
        differences.append(abs(block - printed) / printed)
    assert differences[0] > differences[1] > differences[2]
    assert differences[2] < 0.02


def test_driveline_rebuilt_from_the_block_has_the_papers_torque_zone():
    """Aligned, tau = 0.5 tau_max, c_d = 0.004 (Fig. 7): unstable at f0 = 0.991 in both
    models, stable at 0.95; the growth rates differ by 6.1 % (the block's exact
    windup phase against the paper's first order in phi_s = -0.45 rad; bound 10 %)."""
    d = Driveline.with_torque_fraction(0.5, c_d=0.004)
    printed, block = _growth(d.system(0.991)), _growth(_driveline_from_the_block(d, 0.991))
    assert printed > 0 and block > 0
    assert abs(block - printed) < 0.1 * printed
    assert _growth(_driveline_from_the_block(d, 0.95)) < 0
