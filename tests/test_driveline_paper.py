"""What Sec. 4 of the paper states, reproduced with the printed model.

Every check runs both Floquet methods: Hill's method (:func:`hill.analyze`)
and the time-domain monodromy matrix (:func:`floquet_ref.analyze`).  Paper
parameters throughout (``Driveline()`` defaults).  Speeds inside instability
zones were located by scanning (see docs/model.md); the assertions only use
the sign of the growth rate, with a margin far above both solvers' errors.
"""

import floquet_ref
import hill
import numpy as np
import pytest

from hill.models import Driveline

#: A growth rate this far from zero has a definite sign: both solvers agree
#: to about 1e-12 here, and the rates asserted are 1e-5 .. 1e-2.
MARGIN = 1e-6

#: Tolerance passed to hill.analyze.  In the strongly misaligned low-speed
#: zones (8 deg, f0 ~ 0.56) its error estimate is the Liouville residual,
#: about 4e-9 (the truncation change is 2e-11), so the default 1e-10 is not
#: reached; 1e-8 is still a hundred times below MARGIN.
HILL_TOL = 1e-8

#: Agreement required between the two methods (absolute, in growth rate):
#: a few times HILL_TOL.
AGREE = 5e-8


def growth(driveline, f0):
    """Growth rate by both methods, checked to agree."""
    system = driveline.system(f0)
    g_hill = hill.analyze(system, tol=HILL_TOL).growth_rate
    g_ref = floquet_ref.analyze(system).growth_rate
    assert g_hill == pytest.approx(g_ref, abs=AGREE), (g_hill, g_ref)
    return g_hill


@pytest.mark.parametrize("c_d", [0.0, 0.003, 0.02])
def test_nominal_stable_below_first_critical_speed(c_d):
    """Sec. 4.1: stable for all subcritical speeds, regardless of damping."""
    for f0 in (0.5, 0.95):
        assert growth(Driveline(c_d=c_d), f0) < -MARGIN


def test_nominal_whirl_speeds():
    """Eq. 24: f_w = 1.75 for c_d = 0.003; the second mode whirls at f2 whatever c_d."""
    d = Driveline(c_d=0.003)
    assert growth(d, 1.74) < -MARGIN and growth(d, 1.76) > MARGIN
    d = Driveline(c_d=0.02)                   # f_w1 = 6: only mode 2 can whirl near 4
    assert growth(d, 0.99 * d.f2) < -MARGIN and growth(d, 1.01 * d.f2) > MARGIN


def test_misalignment_delays_whirl():
    """Sec. 4.2 (Fig. 4a): 2 degrees of offset misalignment, c_d = 0, is stable at 1.05."""
    assert growth(Driveline(), 1.05) > MARGIN
    assert growth(Driveline.offset(2.0), 1.05) < -MARGIN


@pytest.mark.parametrize("degrees", [5.0, 8.0])
def test_misalignment_destabilises_first_torsion_bending_zone(degrees):
    """Near (f_phi + f1)/2 = 0.5625 (Eq. 29b), subcritical, where the aligned line is stable."""
    # The zone is centred on 0.5625 (a scan over 0.54..0.58 in docs/model.md).
    assert growth(Driveline.offset(degrees), 0.5625) > MARGIN
    assert growth(Driveline(), 0.5625) < -MARGIN


def test_misalignment_destabilises_bending_bending_zone_near_f1():
    """Eq. 29a f0 = f1 + rho, below f1 so that it is not the whirl."""
    assert growth(Driveline.offset(5.0), 0.99) > MARGIN
    assert growth(Driveline(), 0.99) < -MARGIN


def test_torque_alone_destabilises_bending_bending_zone_near_f1():
    """Fig. 5: tau = 0.5 tau_max, no misalignment, c_d = 0.004 (f_w = 2)."""
    loaded = Driveline.with_torque_fraction(0.5, c_d=0.004)
    assert growth(loaded, 0.99) > MARGIN
    assert growth(Driveline(c_d=0.004), 0.99) < -MARGIN


def test_second_torsion_bending_zone_ignores_external_damping():
    """Fig. 9: near (f_phi + f2)/2 = 2.0625 the dampers (at the mode-2 node) do nothing.

    The growth rates at c_d = 0.01 and 0.2 agree to 1 %: the dampers still
    act on the first bending mode, which is slightly coupled in by the
    misalignment (measured difference 0.3 %).
    """
    f0 = 2.044
    low = growth(Driveline.offset(5.0, c_d=0.01), f0)
    high = growth(Driveline.offset(5.0, c_d=0.2), f0)
    assert low > MARGIN
    assert high == pytest.approx(low, rel=0.01)


def test_liouville_product_of_multipliers():
    """prod(multipliers) = exp(-int_0^T trace(M^-1 C) dt), by quadrature of the model's M(t), C(t)."""
    d = Driveline.offset(6.0, c_d=0.01, tau=0.3 * Driveline().tau_max)
    f0 = 1.3
    system = d.system(f0)
    T = np.pi / f0
    ts = np.arange(256) * T / 256                 # trapezoid, spectral for periodic
    m = d.matrices(f0)
    integral = 0.0
    for t in ts:
        c, s = np.cos(2 * f0 * t), np.sin(2 * f0 * t)
        M = m["M"] + m["M0"] + m["Mc2"] * c + m["Ms2"] * s
        C = m["G"] + m["Csd"] + m["Caux"] + m["C0"] + m["Cc2"] * c + m["Cs2"] * s
        integral += np.trace(np.linalg.solve(M, C)) * T / 256
    for result in (hill.analyze(system, tol=HILL_TOL), floquet_ref.analyze(system)):
        log_product = np.sum(result.exponents).real * T
        assert log_product == pytest.approx(-integral, rel=1e-8)
