"""The driveline's parameters and Eq. 18 matrices (no Floquet solver needed).

The 200-odd transcribed entries are checked by facts that do not re-read the
transcription: closed forms of Eq. 20-21, the nominal matrices recomputed
from Eq. 16 by quadrature of the Eq. 12 mode shapes, the vanishing and
scaling of the coupling terms, the symmetry the Lagrangian derivation implies,
the inertia and damping couplings rebuilt from the U-joint kinematics of
Eq. 6a, and a few entries computed by hand at an arbitrary parameter point.
"""

import math
import warnings

import numpy as np
import pytest

from hill.models import Driveline, ValidityWarning
from hill.models.driveline import MATRIX_NAMES

COUPLING = ("M0", "Mc2", "Ms2", "C0", "Cc2", "Cs2", "K0", "Kc2", "Ks2")
INERTIA = ("M0", "Mc2", "Ms2")
BEND = slice(0, 8)
PI = math.pi

#: A parameter point unlike the paper's, for hand-computed entries.
ODD = dict(delta=0.03, gamma=-0.02, mu=0.3, tau=0.001)

#: Relative tolerance for comparing a formula with the same formula evaluated
#: differently (a few roundings of O(1) numbers).
EXACT = 1e-12


def close(a, b, rtol=EXACT, scale=None):
    a, b = np.asarray(a, float), np.asarray(b, float)
    if scale is None:
        scale = max(np.abs(a).max(initial=0), np.abs(b).max(initial=0), 1e-300)
    return np.allclose(a, b, rtol=0, atol=rtol * scale)


# ------------------------------------------------------------ Eq. 20-22
def test_paper_parameters_and_derived_values():
    d = Driveline()
    assert (d.eps, d.xi_v, d.eps_shear, d.nu, d.mu) == (0.012, 0.004, 2.7e-3, 0.3, 0.253)
    assert (d.c_d, d.delta, d.gamma, d.tau) == (0.0, 0.0, 0.0, 0.0)
    assert d.k_phi == pytest.approx(1 / (2 * PI**4 * 1.3), rel=EXACT)
    assert d.tau_max == pytest.approx(2 * 2.7e-3 / (0.012 * PI**4 * 1.3), rel=EXACT)
    # f1 = (1 + eps^2 pi^2 / 16)^(-1/2): also the ratio of modal stiffness
    # (EI pi^4 / 2L) to modal inertia (m L^3/2 + I_m pi^2 L / 2) in ND units.
    assert d.f1 == pytest.approx(1 / math.sqrt(1 + (0.012 * PI / 4) ** 2), rel=EXACT)
    assert d.f2 == pytest.approx(4 / math.sqrt(1 + (0.012 * PI / 2) ** 2), rel=EXACT)
    # The paper: mu = 0.253 "corresponds to f_phi = 0.125" (three digits).
    assert round(d.f_phi, 3) == 0.125
    assert d.r_d == 0.0 and Driveline(c_d=0.002).r_d == pytest.approx(0.5)
    # Windup at the yield torque: tau_max / k_phi = 4 eps_shear / eps (shear
    # strain eps_shear = (d/2) phi / (2L) at the surface).
    at_max = Driveline.with_torque_fraction(0.5)
    assert at_max.phi_s == pytest.approx(-0.5 * 4 * 2.7e-3 / 0.012, rel=1e-12)
    assert at_max.tau_fraction == pytest.approx(0.5)


def test_offset_and_torque_constructors():
    d = Driveline.offset(2.0, c_d=0.003)
    assert d.delta == pytest.approx(math.radians(2)) and d.gamma == -d.delta
    assert d.c_d == 0.003
    t = Driveline.with_torque_fraction(0.25, eps=0.02)
    assert t.tau == pytest.approx(0.25 * 2 * 2.7e-3 / (0.02 * PI**4 * 1.3))
    r = d.replace(c_d=0.01)
    assert r.c_d == 0.01 and r.delta == d.delta and d.c_d == 0.003
    with pytest.raises(ValueError, match="delta"):
        Driveline.offset(1.0, delta=0.1)
    with pytest.raises(ValueError, match="tau"):
        Driveline.with_torque_fraction(0.5, tau=0.1)


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize("name, value", [
    ("mu", -0.1), ("mu", 0.0), ("eps", 0.0), ("eps", -1e-3), ("xi_v", -1e-4),
    ("c_d", -1e-3), ("eps_shear", 0.0), ("nu", -1.0), ("nu", 0.7),
    ("delta", math.nan), ("gamma", math.inf), ("tau", math.nan), ("mu", "abc"),
])
def test_invalid_parameters_raise_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        Driveline(**{name: value})


@pytest.mark.parametrize("f0", [0.0, -1.0, math.nan, math.inf, "x"])
def test_invalid_speed_raises(f0):
    d = Driveline.offset(1.0)
    for call in (d.matrices, d.system, d.nominal_matrices):
        with pytest.raises(ValueError, match="f0"):
            call(f0)


@pytest.mark.parametrize("kwargs, text", [
    (dict(eps=0.2), "eps"),
    (dict(delta=math.radians(11)), "delta"),
    (dict(gamma=-math.radians(12)), "gamma"),
    (dict(tau=0.004), "tau_max"),           # tau_max = 0.00355
    (dict(mu=1e-4), "f_phi"),               # f_phi = 6.2 > 0.3 * 11.47
])
def test_validity_constraints_warn(kwargs, text):
    with pytest.warns(ValidityWarning, match=text):
        Driveline(**kwargs)


def test_paper_parameters_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Driveline.offset(10.0)
        Driveline.with_torque_fraction(0.99, c_d=0.5)


# ------------------------------------------------------------ nominal matrices
def _mode_shape_integrals(eps, n=4001):
    """Eq. 16 for M and G by quadrature of the Eq. 12 mode shapes, ND (L = 1, m = 1)."""
    x = np.linspace(0.0, 1.0, n)
    w = np.full(n, 1.0 / (n - 1)); w[0] = w[-1] = 0.5 / (n - 1)   # trapezoid
    # Per segment: v uses coordinates (0, 4) / (2, 6), w uses (1, 5) / (3, 7).
    coords = {("v", 0): (0, 4), ("w", 0): (1, 5), ("v", 1): (2, 6), ("w", 1): (3, 7)}
    M = np.zeros((9, 9)); G = np.zeros((9, 9))
    Im, Jm = eps**2 / 16, eps**2 / 8            # I_m = m d^2/16, J_m = m d^2/8
    for seg in (0, 1):
        Pv = np.zeros((9, n)); Pw = np.zeros((9, n)); dPv = np.zeros((9, n)); dPw = np.zeros((9, n))
        for k, c in enumerate(coords[("v", seg)], start=1):
            Pv[c] = np.sin(k * PI * x); dPv[c] = k * PI * np.cos(k * PI * x)
        for k, c in enumerate(coords[("w", seg)], start=1):
            Pw[c] = np.sin(k * PI * x); dPw[c] = k * PI * np.cos(k * PI * x)
        M += (Pv * w) @ Pv.T + (Pw * w) @ Pw.T + Im * ((dPv * w) @ dPv.T + (dPw * w) @ dPw.T)
        G += Jm * ((dPv * w) @ dPw.T - (dPw * w) @ dPv.T)       # per unit f0
    return M, G


def test_nominal_matrices_follow_from_eq16():
    d = Driveline(c_d=0.003)
    m = d.matrices(1.7)
    Mq, Gq = _mode_shape_integrals(d.eps)
    # Modal inertia of each row: bending from quadrature, torsion J_L + 2 J_m L/3.
    inertia = np.diag(Mq).copy()
    inertia[8] = d.mu + d.eps**2 / 12
    assert np.allclose(Mq[:8, :8], np.diag(inertia[:8]), atol=1e-9)   # orthogonal modes
    assert close(m["M"], np.eye(9))
    assert close(m["G"], 1.7 * Gq / inertia[:, None], rtol=1e-6)      # quadrature error
    assert np.allclose(m["G"], -m["G"].T)
    assert close(m["K"], np.diag([d.f1**2] * 4 + [d.f2**2] * 4 + [d.f_phi**2]))
    assert close(m["Csd"], d.xi_v * m["K"])
    assert close(m["Caux"], np.diag([0.003] * 4 + [0.0] * 5))
    assert close(m["Krd"], -m["Krd"].T)
    assert m["Krd"][0, 1] == pytest.approx(d.xi_v * 1.7 * d.f1**2)
    assert m["Krd"][4, 5] == pytest.approx(d.xi_v * 1.7 * d.f2**2)
    assert m["G"][0, 1] == pytest.approx((d.eps**2 / 8) * PI**2 * 1.7 / (1 + d.eps**2 * PI**2 / 16))


# ------------------------------------------------------------ structure
def test_all_couplings_vanish_when_aligned_and_unloaded():
    m = Driveline(c_d=0.01).matrices(1.3)
    for name in COUPLING + ("F0", "Fc2", "Fs2"):
        assert not np.any(m[name]), name


def test_couplings_scale_with_misalignment_as_printed():
    """Bending-bending entries are quadratic, torsion-bending linear in (delta, gamma)."""
    a = Driveline(delta=0.02, gamma=-0.03).matrices(1.0)
    b = Driveline(delta=0.04, gamma=-0.06).matrices(1.0)
    for name in COUPLING:
        assert close(b[name][BEND, BEND], 4 * a[name][BEND, BEND]), name
        assert close(b[name][BEND, 8], 2 * a[name][BEND, 8]), name
        assert close(b[name][8, BEND], 2 * a[name][8, BEND]), name
        assert close(b[name][8, 8], 4 * a[name][8, 8]), name
    # What is left after removing the delta-only and gamma-only parts is
    # bilinear: doubling either angle doubles it.
    def mixed(dd, gg):
        full, d_only, g_only = (Driveline(delta=x, gamma=y).matrices(1.0)
                                for x, y in ((dd, gg), (dd, 0.0), (0.0, gg)))
        return {n: full[n] - d_only[n] - g_only[n] for n in COUPLING}
    base, twice_d, twice_g = mixed(0.02, 0.03), mixed(0.04, 0.03), mixed(0.02, 0.06)
    for name in COUPLING:
        assert close(twice_d[name], 2 * base[name]), name
        assert close(twice_g[name], 2 * base[name]), name
    assert np.any(base["M0"]) and np.any(base["K0"])
    # Speed dependence: inertia none, damping f0, misalignment stiffness f0^2.
    s1 = Driveline(delta=0.02, gamma=-0.03).matrices(0.5)
    for name, power in (("M0", 0), ("Ms2", 0), ("C0", 1), ("Cc2", 1), ("K0", 2), ("Ks2", 2)):
        assert close(s1[name], 0.5**power * a[name]), name


def test_torque_terms_scale_with_tau_and_phi_s():
    """Aligned: K0 is linear in tau; Kc2, Ks2 are tau * (const + phi_s * const)."""
    t = [Driveline(tau=k * 5e-4).matrices(1.0) for k in (1, 2, 3)]
    for name in ("M0", "Mc2", "Ms2", "C0", "Cc2", "Cs2"):
        assert not np.any(t[0][name]), name
    assert close(t[1]["K0"], 2 * t[0]["K0"])
    for name in ("Kc2", "Ks2"):
        # Quadratic in tau (phi_s ~ tau): the third difference vanishes and
        # the second difference is the phi_s part.
        second = t[2][name] - 2 * t[1][name] + t[0][name]
        assert close(t[2][name] - 3 * t[1][name] + 3 * t[0][name], 0.0,
                     scale=np.abs(t[2][name]).max())
        assert np.any(second)
        # No constant-in-tau and no phi_s part on the torsion row/column when aligned.
        assert not np.any(t[0][name][8]) and not np.any(t[0][name][:, 8])


def test_printed_zero_rows_and_columns():
    m = Driveline(**ODD).matrices(1.1)
    assert not np.any(m["K0"][8]) and not np.any(m["K0"][:, 8])
    assert not np.any(m["C0"][8]) and not np.any(m["C0"][:, 8])
    for name in ("Cc2", "Cs2"):                  # w rows carry no periodic damping
        assert not np.any(m[name][[1, 3, 5, 7]]), name
        assert not np.any(m[name][:8, 8]), name
    assert m["M0"][8, 8] == 0.0 and m["Ms2"][8, 8] == 0.0


def test_symmetry_implied_by_the_lagrangian():
    """Inertia and torque-Hessian terms are symmetric after row scaling; C0 is skew.

    M(t) comes from J_L (dOmega_L/d eta')(dOmega_L/d eta')^T and the torque
    stiffness from T_L times the Hessian of phi_L: both symmetric before each
    row is divided by its modal inertia.  The printed torsion row / column
    ratio is 2/mu (see docs/model.md on the torsion coordinate's scale).
    """
    d = Driveline(**ODD)
    m = d.matrices(1.0)
    m_speed = Driveline(**{**ODD, "tau": 0.0}).matrices(1.0)
    m2 = d.matrices(2.0)
    unscale = np.diag([1.0] * 8 + [d.mu / 2])
    for name in INERTIA:
        S = unscale @ m[name]
        assert close(S, S.T), name
    # K = f0^2 (speed part) + (torque part): separate them with two speeds.
    torque_part = {name: (4 * m[name] - m2[name]) / 3 for name in ("K0", "Kc2", "Ks2")}
    for name, part in torque_part.items():
        assert np.any(part)
        S = unscale @ part
        assert close(S, S.T), name
    assert close(m["C0"], -m["C0"].T)
    assert close(m_speed["K0"], m_speed["K0"].T)


def _kinematic_coefficients(d, g, p):
    """Coefficients of eta in phi_L (Eq. 6a): a_i(t) = alpha_i + A_i cos 2f0t + B_i sin 2f0t.

    Kept to the paper's order: first order in phi_s.  Slopes at the joints
    of the Eq. 12 shapes: v'_{1,A} = pi eta0 + 2 pi eta4, w'_{1,A} = pi eta1
    + 2 pi eta5, v'_{2,C} = -pi eta2 + 2 pi eta6, w'_{2,C} = -pi eta3 + 2 pi eta7.
    """
    per_slope = {                          # (alpha, A, B) per unit slope
        "v1A": (d / 2, -d / 2, 0.0),
        "w1A": (0.0, 0.0, -d / 2),
        "v2C": (g / 2, g / 2, -p * g),
        "w2C": (0.0, p * g, g / 2),
    }
    slope_of = [("v1A", PI), ("w1A", PI), ("v2C", -PI), ("w2C", -PI),
                ("v1A", 2 * PI), ("w1A", 2 * PI), ("v2C", 2 * PI), ("w2C", 2 * PI)]
    coef = np.zeros((3, 9))
    for i, (name, factor) in enumerate(slope_of):
        coef[:, i] = factor * np.array(per_slope[name])
    return coef


def test_inertia_and_damping_couplings_follow_from_ujoint_kinematics():
    """Rebuild M0, Mc2, Ms2, C0, Cc2, Cs2 from Eq. 6a and compare.

    Row i of the coupling is J_L Omega_L' a_i with Omega_L = sum (a_j eta_j)'
    so M(t) = s a a^T, C(t) = 2 s a a'^T; keep the 2 f0 harmonics (the paper
    drops 4 f0) and second order in (delta, gamma, phi_s).  Row scale s is
    mu / (1/2) for bending; for torsion the printed matrices imply a tip value
    1/2 of the torsion shape (a_8 = 1/2, s = 1/(1/2)^2).
    """
    d, g, mu = ODD["delta"], ODD["gamma"], ODD["mu"]
    dl = Driveline(**ODD)
    p = dl.phi_s
    m = dl.matrices(1.0)
    tip = 0.5
    scale = np.array([2 * mu] * 8 + [1 / tip**2])

    def build(coef):
        al, A, B = coef
        S = scale[:, None]
        return {
            "M0": S * (np.outer(al, al) + 0.5 * (np.outer(A, A) + np.outer(B, B))),
            "Mc2": S * (np.outer(al, A) + np.outer(A, al)),
            "Ms2": S * (np.outer(al, B) + np.outer(B, al)),
            "C0": 2 * S * (np.outer(A, B) - np.outer(B, A)),
            "Cc2": 4 * S * np.outer(al, B),
            "Cs2": -4 * S * np.outer(al, A),
        }

    with_p = _kinematic_coefficients(d, g, p)
    with_p[:, 8] = (tip, 0.0, 0.0)
    without_p = _kinematic_coefficients(d, g, 0.0)
    without_p[:, 8] = (tip, 0.0, 0.0)
    tb, bb = build(with_p), build(without_p)     # torsion-bending / bending-bending
    # Torsion diagonal: a_8 = tip (1 - (gamma^2/2) cos 2f0t + ...), so
    # Mc2[8,8] = -gamma^2 and C_s2[8,8] = 2 gamma^2 (f0 = 1).
    diag88 = {"M0": 0.0, "Mc2": -g * g, "Ms2": 0.0, "C0": 0.0, "Cc2": 0.0, "Cs2": 2 * g * g}
    for name in bb:
        expected = bb[name].copy()
        expected[8, :8] = tb[name][8, :8]
        expected[:8, 8] = tb[name][:8, 8]
        expected[8, 8] = diag88[name]
        assert close(m[name], expected), name


def test_torsion_row_of_stiffness_follows_from_kinematics():
    """Row 8 is J_L Omega_L': K = s a a''^T, so K_c2 = -4 f0^2 M_c2 off the diagonal."""
    dl = Driveline(**{**ODD, "tau": 0.0})
    m = dl.matrices(1.3)
    assert close(m["Kc2"][8, :8], -4 * 1.3**2 * m["Mc2"][8, :8])
    assert close(m["Ks2"][8, :8], -4 * 1.3**2 * m["Ms2"][8, :8])
    assert close(m["Cs2"][8, :8], -4 * 1.3 * m["Mc2"][8, :8])
    assert close(m["Cc2"][8, :8], 4 * 1.3 * m["Ms2"][8, :8])
    assert m["Kc2"][8, 8] == pytest.approx(2 * 1.3**2 * dl.gamma**2, rel=EXACT)


def test_hand_computed_entries():
    """Entries evaluated by hand from the printed formulas at delta=0.03, gamma=-0.02, mu=0.3, tau=0.001."""
    d, g, mu, tau = 0.03, -0.02, 0.3, 0.001
    dl = Driveline(**ODD)
    p = -tau / (1 / (2 * PI**4 * 1.3))           # phi_s = -tau / k_phi
    f0 = 1.2
    m = dl.matrices(f0)
    # Kc2[4,0]: f0^2 mu pi^2 (4 delta^2) + tau pi^2 (2 phi_s)
    assert m["Kc2"][4, 0] == pytest.approx(f0**2 * mu * PI**2 * 4 * d**2 + tau * PI**2 * 2 * p, rel=1e-13)
    # Ms2[8,6]: mu pi^2 (-4 gamma phi_s / (mu pi))
    assert m["Ms2"][8, 6] == pytest.approx(-4 * PI * g * p, rel=1e-13)
    # K0[1,5]: f0^2 mu pi^2 (-4 delta^2 - 2 gamma^2) + 0
    assert m["K0"][1, 5] == pytest.approx(f0**2 * mu * PI**2 * (-4 * d**2 - 2 * g**2), rel=1e-13)
    # K0[3,4]: f0^2 mu pi^2 * 0 + tau pi^2 * 2
    assert m["K0"][3, 4] == pytest.approx(2 * tau * PI**2, rel=1e-13)
    # Ks2[2,8]: tau pi^2 gamma / pi
    assert m["Ks2"][2, 8] == pytest.approx(tau * PI * g, rel=1e-13)
    # Ks2[6,5]: f0^2 mu pi^2 (-4 (delta - gamma)^2) + tau pi^2 (4 phi_s)
    assert m["Ks2"][6, 5] == pytest.approx(-4 * f0**2 * mu * PI**2 * (d - g) ** 2 + 4 * tau * PI**2 * p, rel=1e-13)
    # Mc2[3,8] (printed "M_e2"): mu pi^2 (-gamma phi_s / pi)
    assert m["Mc2"][3, 8] == pytest.approx(-mu * PI * g * p, rel=1e-13)
    # M0[6,2]: mu pi^2 (-3 gamma^2 / 2)
    assert m["M0"][6, 2] == pytest.approx(-1.5 * mu * PI**2 * g**2, rel=1e-13)
    # Forcing Fs2[5]: f0^2 mu pi * 0 + tau pi (delta - gamma + 2 gamma phi_s^2)
    assert m["Fs2"][5] == pytest.approx(tau * PI * (d - g + 2 * g * p * p), rel=1e-13)
    # F0[7]: f0^2 mu pi (-delta^2 gamma/2 - gamma^3/2) + tau pi * 0 ... plus (delta - gamma) at [6]
    assert m["F0"][7] == pytest.approx(f0**2 * mu * PI * (-d * d * g / 2 - g**3 / 2), rel=1e-13)
    assert m["F0"][6] == pytest.approx(tau * PI * (d - g), rel=1e-13)
    # Fc2[8]: f0^2 mu pi (-2 gamma^2 phi_s / (mu pi)) + tau pi gamma^2 / (2 mu pi)
    assert m["Fc2"][8] == pytest.approx(-2 * f0**2 * g * g * p + tau * g * g / (2 * mu), rel=1e-13)


# ------------------------------------------------------------ the periodic system
def test_system_assembles_eq18b():
    dl = Driveline(**ODD, c_d=0.002)
    f0 = 0.8
    s = dl.system(f0)
    m = dl.matrices(f0)
    assert s.omega == pytest.approx(2 * f0) and s.n == 9 and s.is_real
    t = 0.37
    c, sn = math.cos(2 * f0 * t), math.sin(2 * f0 * t)
    M, C, K = s.at(t)
    assert close(M, m["M"] + m["M0"] + m["Mc2"] * c + m["Ms2"] * sn)
    assert close(C, m["G"] + m["Csd"] + m["Caux"] + m["C0"] + m["Cc2"] * c + m["Cs2"] * sn)
    assert close(K, m["K"] + m["Krd"] + m["K0"] + m["Kc2"] * c + m["Ks2"] * sn)


def test_matrices_are_fresh_copies():
    dl = Driveline(**ODD)
    a = dl.matrices(1.0)
    a["K0"][:] = 0.0
    assert np.any(dl.matrices(1.0)["K0"])
    assert set(a) == set(MATRIX_NAMES) | {"F0", "Fc2", "Fs2"}


def test_system_building_is_fast():
    """Sweeps build thousands of systems; the f0-independent parts are cached."""
    import time
    dl = Driveline.offset(4.0, c_d=0.003)
    dl.system(1.0)
    start = time.perf_counter()
    for f0 in np.linspace(0.5, 3.0, 100):
        dl.system(f0)
    per_call = (time.perf_counter() - start) / 100
    assert per_call < 0.02            # about 2 ms measured; generous for slow CI


@pytest.mark.parametrize("degrees", [2.0, 10.0])
def test_undamped_model_preserves_phase_volume(degrees):
    """Without xi_v and c_d the model comes from T, V and a constant torque
    (a Lagrangian), so int_0^T trace(M^-1 C) dt = 0 (multipliers' product 1).

    This also decides which printed "C_c2" is the sine term: the other
    reading gives a net trace of 5e-6 (2 deg) to 1.4e-2 (10 deg).
    """
    dl = Driveline.offset(degrees, xi_v=0.0, tau=0.4 * Driveline().tau_max)
    f0 = 1.0
    m = dl.matrices(f0)
    n = 256
    ts = np.arange(n) * (PI / f0) / n
    total = 0.0
    for t in ts:
        c, s = math.cos(2 * f0 * t), math.sin(2 * f0 * t)
        M = m["M"] + m["M0"] + m["Mc2"] * c + m["Ms2"] * s
        C = m["G"] + m["C0"] + m["Cc2"] * c + m["Cs2"] * s
        total += np.trace(np.linalg.solve(M, C)) / n
    assert abs(total) < 1e-14            # rounding of O(1e-2) entries
