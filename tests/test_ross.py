"""ROSS rotors as periodic systems (``hill.models.from_ross``).

With ROSS installed (the ``test`` extra installs it), small ROSS rotors are
built inside the tests and checked against ROSS's own state matrix and
against the exact rotating-frame multipliers of an asymmetric section.
Without ROSS those tests skip; the duck-typed tests below always run and
check the coordinate mapping against :class:`hill.models.Rotor`.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import hill
from hill.models import Bearing, Disk, Rotor, rotating_frame_matrix
from hill.models.ross import _turning_pairs, from_ross, ross_asymmetric_section, ross_coordinates


def _matched(a, b):
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    i, j = linear_sum_assignment(d)
    return float(d[i, j].max())


# ------------------------------------------------------------------ a fake ROSS rotor
class _FakeShaft:
    """What from_ross reads of a ROSS shaft element."""

    def __init__(self, node, K12):
        self.n = node
        self._K = K12
        names = [f"{d}_{k}" for k in (node, node + 1) for d in ("x", "y", "z", "alpha", "beta", "theta")]
        self.dof_global_index = {name: 6 * node + i for i, name in enumerate(names)}

    def K(self):
        return self._K


class _FakeRotor:
    """A hill Rotor's matrices in ROSS's 6-coordinate node layout (axial/torsion unit springs)."""

    number_dof = 6

    def __init__(self, rotor: Rotor):
        self.lat = np.array([6 * k + d for k in range(rotor.n // 4) for d in (0, 1, 3, 4)])
        N = 6 * (rotor.n // 4)
        self._n = N

        def embed(X, fill=0.0):
            Y = np.eye(N) * fill
            Y[np.ix_(self.lat, self.lat)] = X
            return Y

        self._M, self._C, self._K, self._G = embed(rotor.mass(), 1.0), embed(rotor.damping()), \
            embed(rotor.stiffness(), 1.0), embed(rotor.gyroscopic())
        # element stiffness of each shaft element: the round element alone
        self.shaft_elements = []
        for e, el in enumerate(rotor.elements):
            single = Rotor((el,))
            K12 = np.zeros((12, 12))
            loc = np.array([0, 1, 3, 4, 6, 7, 9, 10])
            K12[np.ix_(loc, loc)] = single.stiffness()
            self.shaft_elements.append(_FakeShaft(e, K12))

    def M(self, frequency=None):
        return self._M

    def C(self, frequency):
        return self._C

    def K(self, frequency):
        return self._K

    def G(self):
        return self._G


def _hill_rotor(asymmetry=0.0):
    return Rotor.uniform(4, 1.0, 1.0, 1.0, asymmetry=asymmetry, disks=[Disk(2, 1.0, 0.02, 0.04)],
                         bearings=[Bearing(0, 200.0, 0.5), Bearing(4, 200.0, 0.5)])


def test_duck_typed_rotor_gives_the_same_system_as_hill_rotor():
    # not ROSS: a stand-in with ROSS's layout, built from hill's own Rotor
    speed, a = 3.0, 0.15
    fake = _FakeRotor(_hill_rotor())
    s = from_ross(fake, speed, [ross_asymmetric_section(fake, [0, 1, 2, 3], a)])
    ref = _hill_rotor(a).system(speed)
    assert ross_coordinates(fake)[:5] == ["x_0", "y_0", "alpha_0", "beta_0", "x_1"]
    assert s.omega == pytest.approx(ref.omega) and s.bandwidth == 1
    for name in ("M", "C", "K"):
        # the two routes build the deviatoric term independently (ROSS element
        # blocks split by plane, against hill's plane matrices): rounding only
        np.testing.assert_allclose(s.coefficients[name], ref.coefficients[name], rtol=0,
                                   atol=1e-12 * np.abs(ref.coefficients[name]).max())


def test_duck_typed_all_dofs_keeps_the_axial_and_torsion_coordinates():
    fake = _FakeRotor(_hill_rotor())
    assert from_ross(fake, 2.0, dofs="all").n == 30
    with pytest.raises(ValueError, match="dofs"):
        from_ross(fake, 2.0, dofs="bending")
    with pytest.raises(ValueError, match="speed"):
        from_ross(fake, 0.0)
    with pytest.raises(ValueError, match="elements"):
        ross_asymmetric_section(fake, [7], 0.1)
    with pytest.raises(ValueError, match="asymmetry"):
        ross_asymmetric_section(fake, [0], 1.5)


# ------------------------------------------------------------------ real ROSS
@pytest.fixture(scope="module")
def rs():
    ross = pytest.importorskip("ross")  # prints REFPROP notes on import: kept out of the test log
    return ross


def _ross_rotor(rs, n=6, c=50.0):
    with contextlib.redirect_stdout(io.StringIO()):
        steel = rs.Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
        shaft = [rs.ShaftElement(L=0.25, idl=0.0, odl=0.05, material=steel, shear_effects=False,
                                 rotary_inertia=True, gyroscopic=True) for _ in range(n)]
        disk = [rs.DiskElement.from_geometry(n=n // 2, material=steel, width=0.07, i_d=0.05, o_d=0.28)]
        bearings = [rs.BearingElement(n=0, kxx=1e6, cxx=c), rs.BearingElement(n=n, kxx=1e6, cxx=c)]
        return rs.Rotor(shaft, disk, bearings)


def test_ross_mean_system_has_the_lateral_eigenvalues_of_ross(rs):
    rotor = _ross_rotor(rs)
    speed = 200.0
    s = from_ross(rotor, speed)
    assert s.bandwidth == 0 and s.n == 28
    r = hill.analyze(s, tol=1e-6)
    ross_eigs = np.linalg.eigvals(rotor.A(speed))  # ROSS's own state matrix, all 42 coordinates
    # lateral and axial/torsional coordinates are uncoupled, so every lateral
    # exponent is one of ROSS's (multipliers over T, modulus <= 1; LAPACK's
    # eigenvalues of the 84-row matrix are good to ~1e-12 of them)
    dist = np.abs(r.multipliers[:, None] - np.exp(ross_eigs * r.period)[None, :]).min(axis=1)
    assert dist.max() < 1e-9


@pytest.mark.parametrize("speed", [100.0, 420.0, 740.0])
def test_ross_asymmetric_section_multipliers_are_minus_exp_mu_T(rs, speed):
    rotor = _ross_rotor(rs)
    term = ross_asymmetric_section(rotor, [2, 3], 0.4)
    s = from_ross(rotor, speed, [term])
    assert s.omega == pytest.approx(2 * speed)
    # tol in rad/s: multipliers change by T dlam = (pi / speed) dlam < 3e-8
    r = hill.analyze(s, tol=1e-5)
    M, C, K0 = s.at(0.0)  # at t = 0 the rotating frame coincides with the fixed one
    A = rotating_frame_matrix(speed, M, C, K0, _turning_pairs(ross_coordinates(rotor)))
    assert _matched(r.multipliers, -np.exp(np.linalg.eigvals(A) * np.pi / speed)) < 1e-8


def test_ross_rotor_is_unstable_next_to_its_first_critical_speed(rs):
    rotor = _ross_rotor(rs, c=20.0)
    term = ross_asymmetric_section(rotor, [2, 3], 0.4)
    with contextlib.redirect_stdout(io.StringIO()):
        first = float(np.sort(rotor.run_modal(0.0).wn)[0])  # ROSS's first natural frequency, 116 rad/s
    inside = hill.analyze(from_ross(rotor, first, [term]), tol=1e-5)
    below = hill.analyze(from_ross(rotor, 0.8 * first, [term]), tol=1e-5)
    assert not inside.stable and below.stable
