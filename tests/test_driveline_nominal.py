"""Nominal (Eq. 18a) analysis of the driveline with python-control."""

import math

import control
import numpy as np
import pytest

from hill.models import Driveline
from hill.models.nominal import ModeFamily, Whirl, nominal_state_matrix


def test_state_space_model():
    d = Driveline(c_d=0.003)
    ss = d.nominal_ss(1.2)
    assert isinstance(ss, control.StateSpace)
    assert ss.nstates == 18 and ss.ninputs == 9 and ss.noutputs == 9
    poles = np.sort_complex(ss.poles())
    assert np.allclose(poles, np.sort_complex(np.linalg.eigvals(nominal_state_matrix(d, 1.2))))
    # Static gain from modal force to displacement is (K + Krd)^-1.
    _, _, K = d.nominal_matrices(1.2)
    assert np.allclose(ss.dcgain(), np.linalg.inv(K), rtol=1e-9)


@pytest.mark.parametrize("c_d", [0.0, 0.003, 0.05])
def test_poles_come_in_conjugate_pairs(c_d):
    """A real rotor: the spectrum is closed under conjugation."""
    poles = Driveline(c_d=c_d).nominal_ss(2.5).poles()
    assert np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj()), atol=1e-12)


@pytest.mark.parametrize("f0", [0.3, 1.0, 2.2, 3.9])
def test_undamped_aligned_rotor_is_conservative(f0):
    """xi_v = c_d = 0: M, G, K only (gyroscopic conservative), poles on the imaginary axis."""
    poles = Driveline(xi_v=0.0, c_d=0.0).nominal_ss(f0).poles()
    assert np.max(np.abs(poles.real)) < 1e-12 * np.max(np.abs(poles))


def test_modes_labels_and_damping():
    d = Driveline()
    modes = d.nominal_modes(0.01)
    counts = {fam: sum(f == fam for f in modes.family) for fam in ModeFamily}
    assert counts == {ModeFamily.BENDING_1: 4, ModeFamily.BENDING_2: 4, ModeFamily.TORSION: 1}
    # At (almost) rest the internal damping gives the first-mode ratio xi_v f1 / 2
    # of Eq. 24 to within the speed-induced change O(f0 / f1) = 1 %.
    zeta1 = [z for z, f in zip(modes.zeta, modes.family) if f == ModeFamily.BENDING_1]
    assert np.allclose(zeta1, d.zeta1, rtol=0.02)
    wn_t = [w for w, f in zip(modes.wn, modes.family) if f == ModeFamily.TORSION]
    assert wn_t[0] == pytest.approx(d.f_phi, rel=1e-6)


def test_campbell_forward_stiffens_backward_softens():
    d = Driveline(c_d=0.003)
    c = d.campbell(np.linspace(0.2, 3.0, 8))
    assert c.frequency.shape == (8, 9)
    fwd1 = c.branch(ModeFamily.BENDING_1, Whirl.FORWARD)
    bwd1 = c.branch(ModeFamily.BENDING_1, Whirl.BACKWARD)
    fwd2 = c.branch(ModeFamily.BENDING_2, Whirl.FORWARD)
    assert len(fwd1) == len(bwd1) == len(fwd2) == 2      # one per segment
    assert np.all(np.diff(c.frequency[:, fwd1], axis=0) > 0)
    assert np.all(np.diff(c.frequency[:, bwd1], axis=0) < 0)
    assert np.all(np.diff(c.frequency[:, fwd2], axis=0) > 0)
    # Gyroscopic splitting is O(eps^2): about G[0,1] f0 = 1.8e-4 f0 at f0 = 3.
    split = c.frequency[-1, fwd1[0]] - c.frequency[-1, bwd1[0]]
    assert split == pytest.approx(d.gyro[0] * 3.0, rel=0.01)


@pytest.mark.parametrize("c_d", [0.0, 0.003, 0.01])
def test_whirl_speeds_match_eq24(c_d):
    """f_w1 = f1 + c_d / (2 zeta), f_w2 = f2 (Eq. 24).

    Eq. 24 neglects the gyroscopic term: the forward whirl frequency is
    f1 + G[0,1] f0 / 2 (about 9e-5 f0 higher), which moves the onset by that
    relative amount; 1e-3 bounds it up to f0 = 4.
    """
    d = Driveline(c_d=c_d)
    f_w1, f_w2, f_w = d.whirl_speeds()
    assert f_w1 == pytest.approx(d.f1 + c_d / (2 * d.zeta1), rel=1e-3)
    assert f_w2 == pytest.approx(d.f2, rel=1e-3)
    assert f_w == min(f_w1, f_w2)
    # The onset is a root, not a grid point: the first-family growth changes sign there.
    modes_after = d.nominal_modes(f_w1 * (1 + 1e-6))
    modes_before = d.nominal_modes(f_w1 * (1 - 1e-6))
    assert modes_after.family_growth_rate(ModeFamily.BENDING_1) > 0
    assert modes_before.family_growth_rate(ModeFamily.BENDING_1) < 0
    # The mode that goes unstable whirls forward.
    k = int(np.argmax(modes_after.poles.real))
    assert modes_after.whirl[k] == Whirl.FORWARD


def test_mid_span_dampers_do_not_touch_the_second_mode():
    """The dampers sit at the node of mode 2: f_w2 does not depend on c_d."""
    a = Driveline(c_d=0.0).whirl_speeds().f_w2
    b = Driveline(c_d=0.5).whirl_speeds(f0_max=10.0).f_w2
    assert a == pytest.approx(b, rel=1e-9)


def test_no_internal_damping_no_whirl():
    w = Driveline(xi_v=0.0, c_d=0.01).whirl_speeds()
    assert math.isinf(w.f_w1) and math.isinf(w.f_w2) and math.isinf(w.f_w)


def test_paper_overall_whirl_speed_is_1_75():
    """Sec. 4.2: c_d = 0.003 gives f_w = 1.75 (two digits as printed)."""
    assert round(Driveline(c_d=0.003).whirl_speeds().f_w, 2) == 1.75
