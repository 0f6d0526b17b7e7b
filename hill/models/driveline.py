"""The segmented triple-U-joint driveline of DeSmidt et al. (Eq. 18).

Two flexible shaft segments joined by three U-joints phased 0, pi/2, 0, with
internal (rotating-frame) damping, mid-span dampers, input and output
misalignment ``delta`` and ``gamma``, load inertia ``mu`` and load torque
``tau``.  Everything here is non-dimensional (ND) as in the paper: time in
units of ``1 / Omega_ND`` (the first pinned-pinned bending frequency), the
shaft speed ``f0 = Omega_0 / Omega_ND``.

Coordinates (Eq. 12), ``eta[k]``:

====  =====================================
k     meaning
====  =====================================
0     v, segment 1, bending mode 1
1     w, segment 1, bending mode 1
2     v, segment 2, bending mode 1
3     w, segment 2, bending mode 1
4     v, segment 1, bending mode 2
5     w, segment 1, bending mode 2
6     v, segment 2, bending mode 2
7     w, segment 2, bending mode 2
8     torsion (first fixed-free twist mode)
====  =====================================

The coupling matrices are transcribed from Appendix A of the paper, laid out
row by row like the printed ones so that they can be compared by eye.  The
nominal matrices M, G and Csd, which the appendix does not print, are derived
from Eq. 16; see ``docs/model.md`` for the derivation and for every judgement
made about the printed text.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..system import PeriodicSystem, _write_real_harmonic
from .quadratic_basis import quadratic_basis

__all__ = ["Driveline", "ValidityWarning", "MATRIX_NAMES", "FORCE_NAMES", "N_DOF"]

#: Number of modal coordinates of Eq. 12.
N_DOF = 9

#: Coordinates of the first bending mode (v1, w1, v2, w2).
BENDING_1 = (0, 1, 2, 3)

#: Coordinates of the second bending mode (v1, w1, v2, w2).
BENDING_2 = (4, 5, 6, 7)

#: Coordinate of the torsion mode.
TORSION = 8

#: (v, w) coordinate pairs of one segment and one bending mode.
VW_PAIRS = ((0, 1), (2, 3), (4, 5), (6, 7))

#: Names of the 9x9 matrices returned by :meth:`Driveline.matrices`.
MATRIX_NAMES = (
    "M", "G", "Csd", "Caux", "K", "Krd",
    "M0", "Mc2", "Ms2", "C0", "Cc2", "Cs2", "K0", "Kc2", "Ks2",
)

#: Names of the forcing vectors returned by :meth:`Driveline.matrices`.
FORCE_NAMES = ("F0", "Fc2", "Fs2")

#: Largest misalignment angle for which Eq. 6 is derived ("delta and
#: gamma <= 10 degrees", Sec. 3), in radians.
MAX_MISALIGNMENT = math.radians(10.0)

#: Slenderness above which ``eps << 1`` (Eq. 23) is considered violated.
EPS_WARN = 0.1

#: Fraction of the Eq. 23 bound ``2/(eps pi^2) sqrt(3/(5(1+nu)))`` above which
#: ``f_phi << bound`` is considered violated.
F_PHI_WARN_FRACTION = 0.3


class ValidityWarning(UserWarning):
    """A parameter violates a validity constraint of the model (Eq. 23)."""


def _check_f0(f0) -> float:
    """Validate a shaft speed: a positive finite real number (not a bool, not complex)."""
    from .._checks import real_number

    return real_number(f0, "f0", positive=True)


# --------------------------------------------------------------------------
# Appendix A, transcribed.  Each function returns the bracketed matrix of one
# term; the prefactor printed in front of it is applied in Driveline._parts.
# Notation: d = delta, g = gamma, p = phi_s, r = 1/(mu pi).
# --------------------------------------------------------------------------

def _A(rows) -> np.ndarray:
    a = np.array(rows, dtype=float)
    assert a.shape == (N_DOF, N_DOF), a.shape
    return a


def appendix_M0(d, g, p, mu):
    """Bracket of M0 (prefactor mu pi^2)."""
    pi, r = math.pi, 1.0 / (mu * math.pi)
    return _A([
        [3*d*d/4, 0, -d*g/4, 0, 3*d*d/2, 0, d*g/2, 0, d/(2*pi)],
        [0, d*d/4, 0, d*g/4, 0, d*d/2, 0, -d*g/2, 0],
        [-d*g/4, 0, 3*g*g/4, 0, -d*g/2, 0, -3*g*g/2, 0, -g/(2*pi)],
        [0, d*g/4, 0, g*g/4, 0, d*g/2, 0, -g*g/2, 0],
        [3*d*d/2, 0, -d*g/2, 0, 3*d*d, 0, d*g, 0, d/pi],
        [0, d*d/2, 0, d*g/2, 0, d*d, 0, -d*g, 0],
        [d*g/2, 0, -3*g*g/2, 0, d*g, 0, 3*g*g, 0, g/pi],
        [0, -d*g/2, 0, -g*g/2, 0, -d*g, 0, g*g, 0],
        [d*r, 0, -g*r, 0, 2*d*r, 0, 2*g*r, 0, 0],
    ])


def appendix_Ms2(d, g, p, mu):
    """Bracket of Ms2 (prefactor mu pi^2)."""
    pi, r = math.pi, 1.0 / (mu * math.pi)
    return _A([
        [0, -d*d/2, 0, -d*g/2, 0, -d*d, 0, d*g, 0],
        [-d*d/2, 0, d*g/2, 0, -d*d, 0, -d*g, 0, -d/(2*pi)],
        [0, d*g/2, 0, g*g/2, 0, d*g, 0, -g*g, g*p/pi],
        [-d*g/2, 0, g*g/2, 0, -d*g, 0, -g*g, 0, -g/(2*pi)],
        [0, -d*d, 0, -d*g, 0, -2*d*d, 0, 2*d*g, 0],
        [-d*d, 0, d*g, 0, -2*d*d, 0, -2*d*g, 0, -d/pi],
        [0, -d*g, 0, -g*g, 0, -2*d*g, 0, 2*g*g, -2*g*p/pi],
        [d*g, 0, -g*g, 0, 2*d*g, 0, 2*g*g, 0, g/pi],
        [0, -d*r, 2*g*p*r, -g*r, 0, -2*d*r, -4*g*p*r, 2*g*r, 0],
    ])


def appendix_Mc2(d, g, p, mu):
    """Bracket of Mc2 (prefactor mu pi^2); printed as "M_e2"."""
    pi, r = math.pi, 1.0 / (mu * math.pi)
    return _A([
        [-d*d, 0, 0, 0, -2*d*d, 0, 0, 0, -d/(2*pi)],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, g*g, 0, 0, 0, -2*g*g, 0, -g/(2*pi)],
        [0, 0, 0, 0, 0, 0, 0, 0, -g*p/pi],
        [-2*d*d, 0, 0, 0, -4*d*d, 0, 0, 0, -d/pi],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, -2*g*g, 0, 0, 0, 4*g*g, 0, g/pi],
        [0, 0, 0, 0, 0, 0, 0, 0, 2*g*p/pi],
        [-d*r, 0, -g*r, -2*g*p*r, -2*d*r, 0, 2*g*r, 4*g*p*r, -g*g*r/pi],
    ])


def appendix_C0(d, g, p, mu):
    """Bracket of C0 (prefactor f0 mu pi^2)."""
    return _A([
        [0, d*d, 0, d*g, 0, 2*d*d, 0, -2*d*g, 0],
        [-d*d, 0, -d*g, 0, -2*d*d, 0, 2*d*g, 0, 0],
        [0, d*g, 0, g*g, 0, 2*d*g, 0, -2*g*g, 0],
        [-d*g, 0, -g*g, 0, -2*d*g, 0, 2*g*g, 0, 0],
        [0, 2*d*d, 0, 2*d*g, 0, 4*d*d, 0, -4*d*g, 0],
        [-2*d*d, 0, -2*d*g, 0, -4*d*d, 0, 4*d*g, 0, 0],
        [0, -2*d*g, 0, -2*g*g, 0, -4*d*g, 0, 4*g*g, 0],
        [2*d*g, 0, 2*g*g, 0, 4*d*g, 0, -4*g*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
    ])


def appendix_C_first(d, g, p, mu):
    """Bracket of the first matrix printed as "C_c2" (prefactor f0 mu pi^2).

    We read it as C_s2 (the coefficient of sin(2 f0 t)); see docs/model.md.
    """
    r = 1.0 / (mu * math.pi)
    return _A([
        [2*d*d, 0, 2*d*g, 0, 4*d*d, 0, -4*d*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [-2*d*g, 0, -2*g*g, 0, -4*d*g, 0, 4*g*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*d, 0, 4*d*g, 0, 8*d*d, 0, -8*d*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*g, 0, 4*g*g, 0, 8*d*g, 0, -8*g*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*r, 0, 4*g*r, 8*g*p*r, 8*d*r, 0, -8*g*r, -16*g*p*r, 2*g*g*r/math.pi],
    ])


def appendix_C_second(d, g, p, mu):
    """Bracket of the second matrix printed as "C_c2" (prefactor f0 mu pi^2).

    We read it as C_c2 (the coefficient of cos(2 f0 t)); see docs/model.md.
    """
    r = 1.0 / (mu * math.pi)
    return _A([
        [0, -2*d*d, 0, -2*d*g, 0, -4*d*d, 0, 4*d*g, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, 2*d*g, 0, 2*g*g, 0, 4*d*g, 0, -4*g*g, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, -4*d*d, 0, -4*d*g, 0, -8*d*d, 0, 8*d*g, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, -4*d*g, 0, -4*g*g, 0, -8*d*g, 0, 8*g*g, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, -4*d*r, 8*g*p*r, -4*g*r, 0, -8*d*r, -16*g*p*r, 8*g*r, 0],
    ])


def appendix_K0_speed(d, g, p, mu):
    """First bracket of K0 (prefactor f0^2 mu pi^2)."""
    return _A([
        [-d*d, 0, -(d+g)**2/2, 0, 2*g*g, 0, -(d-g)**2, 0, 0],
        [0, -d*d, 0, (d-g)**2/2, 0, -4*d*d - 2*g*g, 0, (d+g)**2, 0],
        [-(d+g)**2/2, 0, -g*g, 0, (d-g)**2, 0, -2*d*d, 0, 0],
        [0, (d-g)**2/2, 0, -g*g, 0, -(d+g)**2, 0, 2*d*d + 4*g*g, 0],
        [2*g*g, 0, (d-g)**2, 0, -4*d*d, 0, 2*(d+g)**2, 0, 0],
        [0, -4*d*d - 2*g*g, 0, -(d+g)**2, 0, -4*d*d, 0, -2*(d-g)**2, 0],
        [-(d-g)**2, 0, -2*d*d, 0, 2*(d+g)**2, 0, -4*g*g, 0, 0],
        [0, (d+g)**2, 0, 2*d*d + 4*g*g, 0, -2*(d-g)**2, 0, -4*g*g, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
    ])


def appendix_K0_torque(d, g, p, mu):
    """Second bracket of K0 (prefactor tau pi^2)."""
    return _A([
        [0, 0, 0, -1, 0, 0, 0, -2, 0],
        [0, 0, 1, 0, 0, 0, 2, 0, 0],
        [0, 1, 0, 0, 0, -2, 0, 0, 0],
        [-1, 0, 0, 0, 2, 0, 0, 0, 0],
        [0, 0, 0, 2, 0, 0, 0, 4, 0],
        [0, 0, -2, 0, 0, 0, -4, 0, 0],
        [0, 2, 0, 0, 0, -4, 0, 0, 0],
        [-2, 0, 0, 0, 4, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
    ])


def appendix_Kc2_speed(d, g, p, mu):
    """First bracket of Kc2 (prefactor f0^2 mu pi^2)."""
    r = 1.0 / (mu * math.pi)
    return _A([
        [2*d*d, 0, 2*d*g, 0, 4*d*d, 0, -4*d*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [-2*d*g, 0, -2*g*g, 0, -4*d*g, 0, 4*g*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*d, 0, 4*d*g, 0, 8*d*d, 0, -8*d*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*g, 0, 4*g*g, 0, 8*d*g, 0, -8*g*g, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0],
        [4*d*r, 0, 4*g*r, 8*g*p*r, 8*d*r, 0, -8*g*r, -16*g*p*r, 2*g*g*r/math.pi],
    ])


def appendix_Kc2_torque(d, g, p, mu):
    """Second bracket of Kc2 (prefactor tau pi^2)."""
    pi, r = math.pi, 1.0 / (mu * math.pi)
    return _A([
        [-p, 0, -p, 1, 2*p, -4, -2*p, 2, 0],
        [0, p, 1, p, -4, -2*p, 2, 2*p, 0],
        [-p, 1, p, 0, 2*p, -2, -6*p, 4, 0],
        [1, p, 0, -p, -2, -2*p, 4, 6*p, -g/pi],
        [2*p, -4, 2*p, -2, -4*p, 0, 4*p, -4, 0],
        [-4, -2*p, -2, -2*p, 0, 4*p, -4, -4*p, 0],
        [-2*p, 2, -6*p, 4, 4*p, -4, 4*p, 0, 0],
        [2, 2*p, 4, 6*p, -4, -4*p, 0, -4*p, 2*g/pi],
        [0, 0, 0, -2*g*r, 0, 0, 0, 4*g*r, 0],
    ])


def appendix_Ks2_speed(d, g, p, mu):
    """First bracket of Ks2 (prefactor f0^2 mu pi^2)."""
    r = 1.0 / (mu * math.pi)
    return _A([
        [0, 2*d*d, 0, -(d-g)**2, 0, 4*d*d, 0, -2*(d+g)**2, 0],
        [0, 0, d*d + g*g, 0, 0, 0, 2*(d*d + g*g), 0, 0],
        [0, (d-g)**2, 0, -2*g*g, 0, -2*(d+g)**2, 0, 4*g*g, 0],
        [-(d*d + g*g), 0, 0, 0, 2*(d*d + g*g), 0, 0, 0, 0],
        [0, 4*d*d, 0, 2*(d+g)**2, 0, 8*d*d, 0, 4*(d-g)**2, 0],
        [0, 0, -2*(d*d + g*g), 0, 0, 0, -4*(d*d + g*g), 0, 0],
        [0, 2*(d+g)**2, 0, 4*g*g, 0, -4*(d-g)**2, 0, -8*g*g, 0],
        [-2*(d*d + g*g), 0, 0, 0, 4*(d*d + g*g), 0, 0, 0, 0],
        [0, 4*d*r, -8*g*p*r, 4*g*r, 0, 8*d*r, 16*g*p*r, -8*g*r, 0],
    ])


def appendix_Ks2_torque(d, g, p, mu):
    """Second bracket of Ks2 (prefactor tau pi^2)."""
    pi, r = math.pi, 1.0 / (mu * math.pi)
    return _A([
        [0, -p, -1, -p, 4, 2*p, -2, -2*p, 0],
        [-p, 0, -p, 1, 2*p, -4, -2*p, 2, 0],
        [-1, -p, 0, p, 2, 2*p, -4, -6*p, g/pi],
        [-p, 1, p, 0, 2*p, -2, -6*p, 4, 0],
        [4, 2*p, 2, 2*p, 0, -4*p, 4, 4*p, 0],
        [2*p, -4, 2*p, -2, -4*p, 0, 4*p, -4, 0],
        [-2, -2*p, -4, -6*p, 4, 4*p, 0, 4*p, -2*g/pi],
        [-2*p, 2, -6*p, 4, 4*p, -4, 4*p, 0, 0],
        [0, 0, 2*g*r, 0, 0, 0, -4*g*r, 0, 0],
    ])


def _V(entries) -> np.ndarray:
    v = np.array(entries, dtype=float)
    assert v.shape == (N_DOF,), v.shape
    return v


def appendix_F0(d, g, p, mu):
    """Brackets of F0: (prefactor f0^2 mu pi, prefactor tau pi)."""
    speed = _V([0, d**3/4 + d*g*g/4, 0, d*d*g/4 + g**3/4,
                0, d**3/2 + d*g*g/2, 0, -d*d*g/2 - g**3/2, 0])
    torque = _V([-d/2 + g/2, 0, -d/2 - g/2, 0, -d - g, 0, d - g, 0, 0])
    return speed, torque


def appendix_Fs2(d, g, p, mu):
    """Brackets of Fs2: (prefactor f0^2 mu pi, prefactor tau pi)."""
    r = 1.0 / (mu * math.pi)
    speed = _V([-d**3/2 - d*g*g/2, 0, d*d*g/2 + g**3/2, 0,
                -d**3 - d*g*g, 0, -d*d*g - g**3, 0, -d*d*r - g*g*r])
    torque = _V([-g*p, d/2 + g/2 - g*p*p, g*p, d/2 - g/2 + g*p*p,
                 2*g*p, d - g + 2*g*p*p, 2*g*p, -d - g + 2*g*p*p, -g*g*p*r])
    return speed, torque


def appendix_Fc2(d, g, p, mu):
    """Brackets of Fc2: (prefactor f0^2 mu pi, prefactor tau pi)."""
    r = 1.0 / (mu * math.pi)
    speed = _V([0, 0, 0, 0, 0, 0, 0, 0, -2*g*g*p*r])
    torque = _V([d/2 + g/2 - g*p*p, g*p, d/2 - g/2 + g*p*p, -g*p,
                 d - g + 2*g*p*p, -2*g*p, -d - g + 2*g*p*p, -2*g*p, g*g*r/2])
    return speed, torque


# --------------------------------------------------------------------------
# Derived quantities (Eq. 20-21), as plain functions so that constructors can
# use them before an instance exists.
# --------------------------------------------------------------------------

def torsion_stiffness(nu: float) -> float:
    """ND torsion stiffness ``k_phi = 1 / (2 pi^4 (1 + nu))`` (Eq. 20)."""
    return 1.0 / (2.0 * math.pi**4 * (1.0 + nu))


def max_torque(eps: float, eps_shear: float, nu: float) -> float:
    """ND torque at shear yield ``tau_max = 2 eps_shear / (eps pi^4 (1+nu))`` (Eq. 20)."""
    return 2.0 * eps_shear / (eps * math.pi**4 * (1.0 + nu))


#: Parameters that must be finite and >= 0, and those that must be > 0.
_NONNEGATIVE = ("xi_v", "c_d")
_POSITIVE = ("eps", "eps_shear", "mu")


def misalignment_angles(values) -> dict:
    """``delta`` and ``gamma`` (radians) from misalignment given in degrees.

    Parameters
    ----------
    values : mapping
        May hold ``offset_deg`` (offset misalignment: ``delta = -gamma``),
        ``delta_deg`` and ``gamma_deg`` (each angle alone; these override
        the offset's).

    Returns
    -------
    dict
        The ``Driveline`` fields among ``delta``, ``gamma`` that ``values``
        sets.
    """
    out = {}
    if "offset_deg" in values:
        out["delta"] = math.radians(values["offset_deg"])
        out["gamma"] = -out["delta"]
    if "delta_deg" in values:
        out["delta"] = math.radians(values["delta_deg"])
    if "gamma_deg" in values:
        out["gamma"] = math.radians(values["gamma_deg"])
    return out


#: The model parameters other than ``delta``, ``gamma`` and ``tau``: one
#: quadratic basis of the coefficient groups is kept per set of their values.
_BASIS_FIELDS = ("eps", "xi_v", "eps_shear", "nu", "mu", "c_d")


@functools.lru_cache(maxsize=32)
def _group_basis(key: tuple):
    """The coefficient groups of the models with parameters ``key`` (:data:`_BASIS_FIELDS`),
    as a quadratic basis in ``(delta + gamma, delta - gamma, phi_s)``, or None where they
    are not quadratic.

    The sum and difference of the angles are the basis's variables so that
    the entries that vanish for offset misalignment (``gamma = -delta``:
    the ``(delta + gamma)^2`` terms) vanish exactly there too, as they do in
    the transcription, and those that vanish for ``gamma = delta`` likewise.
    """
    base = Driveline(**dict(zip(_BASIS_FIELDS, key)))
    k_phi = base.k_phi

    def evaluate(x):
        # halving is exact: the samples' angles are the transcription's own
        d, g, p = 0.5 * (x[0] + x[1]), 0.5 * (x[0] - x[1]), x[2]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ValidityWarning)
            # phi_s = -tau / k_phi: tau = -k_phi p gives phi_s = p (exactly at the
            # power-of-two sample steps)
            m = dataclasses.replace(base, delta=d, gamma=g, tau=-k_phi * p)
        return {(coef, part, power): a for (coef, part), terms in m._grouped_exact().items()
                for power, a in terms.items()}

    return quadratic_basis(evaluate, 3)


#: The coefficient groups of :meth:`Driveline.system`, in the order of its
#: work array: M, C, K, each as its mean, cosine and sine part.
_SYSTEM_GROUPS = tuple((coef, part) for coef in ("M", "C", "K") for part in (0, "c", "s"))


@functools.lru_cache(maxsize=32)
def _system_basis(key: tuple):
    """:func:`_group_basis` folded for :meth:`Driveline.system`, or None where there is no basis.

    The basis gives every coefficient group as ``sum_p f0^p A_p(x)``, each
    ``A_p`` linear in the monomials ``m(x)`` of the angles and windup.  Stacked
    by power, the nine groups (``_SYSTEM_GROUPS``) are one product
    ``[f0^p m(x)]_p @ B``: ``powers`` (P,) and ``B`` (P * len(m), 9 * 81).
    """
    basis = _group_basis(key)
    if basis is None or any(shape != (N_DOF, N_DOF) for shape in basis.shapes):
        return None
    powers = sorted({power for (_, _, power) in basis.keys})
    size = N_DOF * N_DOF
    B = np.zeros((len(powers), basis.coef.shape[0], len(_SYSTEM_GROUPS) * size))
    for (coef, part, power), a, b in zip(basis.keys, basis._offsets[:-1], basis._offsets[1:]):
        g = _SYSTEM_GROUPS.index((coef, part))
        B[powers.index(power), :, g * size:(g + 1) * size] += basis.coef[:, a:b]
    return basis, np.array(powers, dtype=float), B.reshape(-1, B.shape[2])


@dataclass(frozen=True)
class Driveline:
    """Parameters of the segmented driveline (ND, Eq. 19-22), with its model.

    Parameters
    ----------
    eps : float
        Slenderness ratio ``d / L`` (> 0).  Paper: 0.012.
    xi_v : float
        ND shaft material loss factor ``xi_v Omega_ND`` (the paper's
        xi_v bar, >= 0).  Paper: 0.004.
    eps_shear : float
        Shear yield strain of the shaft material (> 0).  Paper: 2.7e-3.
    nu : float
        Poisson ratio (-1 < nu <= 0.5).  Paper: 0.3.
    mu : float
        ND load inertia ``J_L / (m L^3)`` (> 0).  Paper: 0.253.
    c_d : float
        ND mid-span damper coefficient (>= 0), as it appears in the printed
        ``C_aux``; see docs/model.md for its factor-2 ambiguity.
    delta, gamma : float
        Input and output misalignment angles in radians.
    tau : float
        ND load torque ``T_L / (m L^3 Omega_ND^2)``.

    Raises
    ------
    ValueError
        If a parameter is not a finite real number, ``eps``, ``eps_shear`` or
        ``mu`` is not positive, ``xi_v`` or ``c_d`` is negative, or ``nu`` is
        outside (-1, 0.5].
    ValidityWarning
        (a warning, not an exception) if the model's validity constraints
        are violated: ``eps > EPS_WARN``, ``|delta|`` or ``|gamma|`` above 10
        degrees, ``|tau| >= tau_max``, or ``f_phi`` above
        ``F_PHI_WARN_FRACTION`` of its Eq. 23 bound.
    """

    eps: float = 0.012
    xi_v: float = 0.004
    eps_shear: float = 2.7e-3
    nu: float = 0.3
    mu: float = 0.253
    c_d: float = 0.0
    delta: float = 0.0
    gamma: float = 0.0
    tau: float = 0.0

    # ------------------------------------------------------------ validation
    def __post_init__(self):
        from .._checks import real_number

        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, real_number(getattr(self, f.name), f.name))
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in _NONNEGATIVE:
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        if not -1.0 < self.nu <= 0.5:
            raise ValueError(f"nu must lie in (-1, 0.5], got {self.nu!r}")
        try:
            self._warn_validity()
        except (OverflowError, ZeroDivisionError):
            raise ValueError("the driveline's parameters are too large or too small for its derived "
                             "quantities (Eq. 20-22) to be represented") from None

    def _warn_validity(self) -> None:
        problems = []
        if self.eps > EPS_WARN:
            problems.append(f"eps = {self.eps:g} is not << 1 (Eq. 23; warned above {EPS_WARN})")
        for name in ("delta", "gamma"):
            angle = getattr(self, name)
            if abs(angle) > MAX_MISALIGNMENT:
                problems.append(
                    f"|{name}| = {math.degrees(abs(angle)):.3g} deg exceeds the 10 deg "
                    "small-misalignment limit of Eq. 6"
                )
        if abs(self.tau) >= self.tau_max:
            problems.append(
                f"|tau| = {abs(self.tau):.4g} is not below tau_max = {self.tau_max:.4g} (Eq. 23)"
            )
        bound = self.f_phi_bound
        if self.f_phi > F_PHI_WARN_FRACTION * bound:
            problems.append(
                f"f_phi = {self.f_phi:.4g} is not << {bound:.4g} (Eq. 23, J_m L << J_L; "
                f"warned above {F_PHI_WARN_FRACTION} of the bound)"
            )
        for text in problems:
            warnings.warn(f"Driveline outside its validity range: {text}",
                          ValidityWarning, stacklevel=4)

    # ---------------------------------------------------------- constructors
    @classmethod
    def offset(cls, degrees: float, **kwargs) -> "Driveline":
        """Offset misalignment: ``delta = radians(degrees)``, ``gamma = -delta``.

        Input and output shafts stay parallel but are offset (Sec. 4.2).

        Parameters
        ----------
        degrees : float
            Misalignment angle in degrees.
        **kwargs
            Any other parameter (not ``delta`` or ``gamma``).

        Returns
        -------
        Driveline

        Raises
        ------
        ValueError
            If ``delta`` or ``gamma`` is also given, or a parameter is invalid.
        """
        if "delta" in kwargs or "gamma" in kwargs:
            raise ValueError("offset() sets delta and gamma itself; do not pass them")
        try:
            angle = math.radians(float(degrees))
        except (TypeError, ValueError):
            raise ValueError(f"degrees must be a real number, got {degrees!r}") from None
        return cls(delta=angle, gamma=-angle, **kwargs)

    @classmethod
    def with_torque_fraction(cls, fraction: float, **kwargs) -> "Driveline":
        """Load torque as a fraction of the yield torque: ``tau = fraction * tau_max``.

        Parameters
        ----------
        fraction : float
            ``tau / tau_max``.
        **kwargs
            Any other parameter (not ``tau``); ``tau_max`` uses the given
            ``eps``, ``eps_shear`` and ``nu``.

        Returns
        -------
        Driveline

        Raises
        ------
        ValueError
            If ``tau`` is also given, or a parameter is invalid.
        """
        if "tau" in kwargs:
            raise ValueError("with_torque_fraction() sets tau itself; do not pass it")
        base = cls(**kwargs)
        try:
            frac = float(fraction)
        except (TypeError, ValueError):
            raise ValueError(f"fraction must be a real number, got {fraction!r}") from None
        return dataclasses.replace(base, tau=frac * base.tau_max)

    def replace(self, **changes) -> "Driveline":
        """A copy with some parameters changed (validated again).

        Parameters
        ----------
        **changes
            New parameter values.

        Returns
        -------
        Driveline
        """
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------ derived (Eq. 20-22)
    @property
    def k_phi(self) -> float:
        """ND torsion stiffness ``1 / (2 pi^4 (1 + nu))`` (Eq. 20)."""
        return torsion_stiffness(self.nu)

    @property
    def tau_max(self) -> float:
        """ND yield torque ``2 eps_shear / (eps pi^4 (1 + nu))`` (Eq. 20)."""
        return max_torque(self.eps, self.eps_shear, self.nu)

    @property
    def tau_fraction(self) -> float:
        """``tau / tau_max``."""
        return self.tau / self.tau_max

    @property
    def phi_s(self) -> float:
        """Static windup at U-joint C, ``-tau / k_phi`` (Eq. 20), radians."""
        return -self.tau / self.k_phi

    @property
    def f1(self) -> float:
        """First ND bending frequency ``1 / sqrt(1 + eps^2 pi^2 / 16)`` (Eq. 21)."""
        return 1.0 / math.sqrt(1.0 + self.eps**2 * math.pi**2 / 16.0)

    @property
    def f2(self) -> float:
        """Second ND bending frequency ``4 / sqrt(1 + eps^2 pi^2 / 4)`` (Eq. 21)."""
        return 4.0 / math.sqrt(1.0 + self.eps**2 * math.pi**2 / 4.0)

    @property
    def f_phi(self) -> float:
        """ND torsion frequency ``sqrt(k_phi / (mu + eps^2 / 12))`` (Eq. 21)."""
        return math.sqrt(self.k_phi / (self.mu + self.eps**2 / 12.0))

    @property
    def f_phi_bound(self) -> float:
        """Right side of Eq. 23, ``2 / (eps pi^2) sqrt(3 / (5 (1 + nu)))``."""
        return 2.0 / (self.eps * math.pi**2) * math.sqrt(3.0 / (5.0 * (1.0 + self.nu)))

    @property
    def r_d(self) -> float:
        """External-to-internal damping ratio ``c_d / xi_v`` (Eq. 22); inf if xi_v = 0."""
        if self.xi_v == 0.0:
            return math.inf if self.c_d > 0 else math.nan
        return self.c_d / self.xi_v

    @property
    def zeta1(self) -> float:
        """First-mode internal damping ratio ``xi_v f1 / 2`` (Sec. 4, Eq. 24)."""
        return 0.5 * self.xi_v * self.f1

    @property
    def gyro(self) -> tuple[float, float]:
        """Gyroscopic coefficients ``(g1, g2)``: ``G[0,1] = g1 f0``, ``G[4,5] = g2 f0``.

        ``g_k = (eps^2/8) (k pi)^2 / (1 + eps^2 (k pi)^2 / 16)`` (derived from
        Eq. 16, see docs/model.md).
        """
        e2 = self.eps**2
        return tuple(
            (e2 / 8.0) * (k * math.pi) ** 2 / (1.0 + e2 * (k * math.pi) ** 2 / 16.0)
            for k in (1, 2)
        )

    def __getstate__(self) -> dict:
        """Pickle the parameters only, not the cached matrices.

        The pickle then depends on the parameters alone, so that it can key
        a resumable sweep's cache (:func:`hill.sweep.sweep_key`) whether or
        not ``system()`` has been called before.

        Returns
        -------
        dict
        """
        names = {f.name for f in dataclasses.fields(self)}
        return {k: v for k, v in self.__dict__.items() if k in names}

    # ------------------------------------------------------------- matrices
    @cached_property
    def _parts(self) -> dict:
        """Each named matrix as a list of ``(power of f0, array)`` terms."""
        d, g, p, mu, tau = self.delta, self.gamma, self.phi_s, self.mu, self.tau
        pi2 = math.pi**2
        n = N_DOF
        f1sq, f2sq = self.f1**2, self.f2**2
        kdiag = np.array([f1sq] * 4 + [f2sq] * 4 + [self.f_phi**2])
        g1, g2 = self.gyro
        G = np.zeros((n, n))
        Krd = np.zeros((n, n))
        for (i, j), gk, kk in zip(VW_PAIRS, (g1, g1, g2, g2), (f1sq, f1sq, f2sq, f2sq)):
            G[i, j], G[j, i] = gk, -gk
            Krd[i, j], Krd[j, i] = self.xi_v * kk, -self.xi_v * kk
        Caux = np.zeros((n, n))
        Caux[BENDING_1, BENDING_1] = self.c_d
        args = (d, g, p, mu)
        F0s, F0t = appendix_F0(*args)
        Fc2s, Fc2t = appendix_Fc2(*args)
        Fs2s, Fs2t = appendix_Fs2(*args)
        parts = {
            "M": [(0, np.eye(n))],
            "G": [(1, G)],
            "Csd": [(0, self.xi_v * np.diag(kdiag))],
            "Caux": [(0, Caux)],
            "K": [(0, np.diag(kdiag))],
            "Krd": [(1, Krd)],
            "M0": [(0, mu * pi2 * appendix_M0(*args))],
            "Mc2": [(0, mu * pi2 * appendix_Mc2(*args))],
            "Ms2": [(0, mu * pi2 * appendix_Ms2(*args))],
            "C0": [(1, mu * pi2 * appendix_C0(*args))],
            "Cc2": [(1, mu * pi2 * appendix_C_second(*args))],
            "Cs2": [(1, mu * pi2 * appendix_C_first(*args))],
            "K0": [(2, mu * pi2 * appendix_K0_speed(*args)),
                   (0, tau * pi2 * appendix_K0_torque(*args))],
            "Kc2": [(2, mu * pi2 * appendix_Kc2_speed(*args)),
                    (0, tau * pi2 * appendix_Kc2_torque(*args))],
            "Ks2": [(2, mu * pi2 * appendix_Ks2_speed(*args)),
                    (0, tau * pi2 * appendix_Ks2_torque(*args))],
            "F0": [(2, mu * math.pi * F0s), (0, tau * math.pi * F0t)],
            "Fc2": [(2, mu * math.pi * Fc2s), (0, tau * math.pi * Fc2t)],
            "Fs2": [(2, mu * math.pi * Fs2s), (0, tau * math.pi * Fs2t)],
        }
        for terms in parts.values():
            for _, a in terms:
                a.setflags(write=False)
        return parts

    @cached_property
    def _grouped(self) -> dict:
        """Eq. 18b coefficients grouped as ``{(coef, part): {power: array}}``.

        From the quadratic basis in ``(delta + gamma, delta - gamma, phi_s)``
        of the model's other parameters (:mod:`hill.models.quadratic_basis`), or from the
        transcribed brackets where no basis holds.
        """
        basis = _group_basis(tuple(getattr(self, name) for name in _BASIS_FIELDS))
        if basis is None:
            return self._grouped_exact()
        out: dict = {}
        x = (self.delta + self.gamma, self.delta - self.gamma, self.phi_s)
        for (coef, part, power), a in basis(x).items():
            out.setdefault((coef, part), {})[power] = a
        return out

    def _grouped_exact(self) -> dict:
        """:attr:`_grouped` from the transcribed Appendix A brackets (:attr:`_parts`)."""
        groups = {
            ("M", 0): ("M", "M0"), ("M", "c"): ("Mc2",), ("M", "s"): ("Ms2",),
            ("C", 0): ("G", "Csd", "Caux", "C0"), ("C", "c"): ("Cc2",), ("C", "s"): ("Cs2",),
            ("K", 0): ("K", "Krd", "K0"), ("K", "c"): ("Kc2",), ("K", "s"): ("Ks2",),
        }
        out = {}
        for key, names in groups.items():
            acc: dict[int, np.ndarray] = {}
            for name in names:
                for power, a in self._parts[name]:
                    acc[power] = acc.get(power, 0.0) + a
            out[key] = acc
        return out

    @staticmethod
    def _combine(terms, f0: float) -> np.ndarray:
        total = None
        for power, a in terms:
            term = a if power == 0 else (f0**power) * a
            total = term.copy() if total is None else total + term
        return total

    def matrices(self, f0: float) -> dict[str, np.ndarray]:
        """The named ND matrices and forcing vectors of Eq. 18 at speed ``f0``.

        Parameters
        ----------
        f0 : float
            ND shaft speed (> 0).

        Returns
        -------
        dict of str to ndarray
            ``M, G, Csd, Caux, K, Krd, M0, Mc2, Ms2, C0, Cc2, Cs2, K0, Kc2,
            Ks2`` (shape (9, 9)) and ``F0, Fc2, Fs2`` (shape (9,)), each with
            its Appendix A prefactor applied.  Fresh, writable arrays.

        Raises
        ------
        ValueError
            If ``f0`` is not a positive finite number.
        """
        f0 = _check_f0(f0)
        return {name: self._combine(terms, f0) for name, terms in self._parts.items()}

    def system(self, f0: float) -> PeriodicSystem:
        """The periodic system of Eq. 18b (forcing dropped), ``omega = 2 f0``.

        ``M(t) = M + M0 + Mc2 cos 2f0t + Ms2 sin 2f0t``,
        ``C(t) = G + Csd + Caux + C0 + Cc2 cos + Cs2 sin``,
        ``K(t) = K + Krd + K0 + Kc2 cos + Ks2 sin``.

        Parameters
        ----------
        f0 : float
            ND shaft speed (> 0).

        Returns
        -------
        hill.PeriodicSystem
            Second-order, 9 degrees of freedom, ``omega = 2 f0``.

        Raises
        ------
        ValueError
            If ``f0`` is not a positive finite number (or ``M(t)`` is
            singular, which only happens far outside the validity range).
        """
        f0 = _check_f0(f0)
        folded = _system_basis(tuple(getattr(self, name) for name in _BASIS_FIELDS))
        if folded is not None:
            return self._system_folded(f0, *folded)
        coef = {}
        try:
            with np.errstate(over="raise", invalid="raise"):
                for name in ("M", "C", "K"):
                    mean, cos, sin = (self._combine(self._grouped[(name, key)].items(), f0) for key in (0, "c", "s"))
                    # X(t) = X0 + Xc cos + Xs sin: harmonics +-1 are (Xc -+ i Xs) / 2
                    x = np.empty((3,) + mean.shape, complex)
                    x[1] = mean
                    _write_real_harmonic(x, 1, 1, cos, sin)
                    coef[name] = x
            omega = PeriodicSystem._check_omega(2.0 * f0)
        except (OverflowError, FloatingPointError):
            raise ValueError(f"f0 = {f0!r} is too large: the driveline's coefficients overflow") from None
        return PeriodicSystem._from_exponential(omega, coef)

    def _system_folded(self, f0: float, basis, powers, B) -> PeriodicSystem:
        """:meth:`system` from the folded basis: all nine groups in one product (0.07 -> 0.02 ms)."""
        mono = basis.monomials((self.delta + self.gamma, self.delta - self.gamma, self.phi_s))
        with np.errstate(over="ignore", invalid="ignore"):
            R = (np.outer(f0**powers, mono).ravel() @ B).reshape(3, 3, N_DOF, N_DOF)
            omega = 2.0 * f0
        if not (np.isfinite(R).all() and math.isfinite(omega)):
            raise ValueError(f"f0 = {f0!r} is too large: the driveline's coefficients overflow")
        # X(t) = X0 + Xc cos + Xs sin: harmonics +-1 are (Xc -+ i Xs) / 2
        X = np.empty((3, 3, N_DOF, N_DOF), complex)
        X[:, 1] = R[:, 0]
        _write_real_harmonic(X.transpose(1, 0, 2, 3), 1, 1, R[:, 1], R[:, 2])  # a view: harmonics first
        omega = PeriodicSystem._check_omega(omega)
        return PeriodicSystem._from_exponential(omega, {"M": X[0], "C": X[1], "K": X[2]})

    def nominal_matrices(self, f0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mass, damping and stiffness of the nominal system, Eq. 18a.

        Parameters
        ----------
        f0 : float
            ND shaft speed (> 0).

        Returns
        -------
        M, C, K : ndarray, shape (9, 9)
            ``M``, ``G + Csd + Caux`` and ``K + Krd``.

        Raises
        ------
        ValueError
            If ``f0`` is not a positive finite number.
        """
        f0 = _check_f0(f0)
        p = self._parts
        c = self._combine(p["G"] + p["Csd"] + p["Caux"], f0)
        k = self._combine(p["K"] + p["Krd"], f0)
        return p["M"][0][1].copy(), c, k

    # ------------------------------------------------------- nominal analysis
    def nominal_ss(self, f0: float):
        """Eq. 18a as a ``control.StateSpace``; see :func:`hill.models.nominal.nominal_ss`.

        The nominal system drops misalignment and load torque (the
        matrices of :meth:`nominal_matrices`).

        Parameters
        ----------
        f0 : float
            ND shaft speed (> 0).

        Returns
        -------
        control.StateSpace
            State ``x = [eta, eta']`` (18 states), input the generalised
            modal forces (9, entering as ``M eta'' + ... = u``), output
            ``eta`` (9).

        Raises
        ------
        ValueError
            If ``f0`` is not a positive finite number.
        """
        from . import nominal
        return nominal.nominal_ss(self, f0)

    def nominal_modes(self, f0: float):
        """Nominal modes at ``f0``; see :func:`hill.models.nominal.nominal_modes`.

        Natural frequencies and damping ratios (from ``control.damp`` of
        :meth:`nominal_ss`) of the nominal system, one mode per conjugate
        pole pair, labelled by family and whirl direction.

        Parameters
        ----------
        f0 : float
            ND shaft speed (> 0).

        Returns
        -------
        hill.models.nominal.NominalModes
            Poles with ``Im >= 0``, sorted by natural frequency, with their
            ``wn``, ``zeta``, ``family`` and ``whirl``.

        Raises
        ------
        ValueError
            If ``f0`` is not a positive finite number.
        """
        from . import nominal
        return nominal.nominal_modes(self, f0)

    def whirl_speeds(self, **kwargs):
        """Nominal whirl speeds ``(f_w1, f_w2, f_w)``; see :func:`hill.models.nominal.whirl_speeds`.

        The i-th whirl speed is the first ``f0`` at which a pole of the i-th
        bending family of the nominal system gets a positive real part
        (Sec. 4.1, Eq. 24), found by bracketing and ``brentq``.  Only the
        nominal matrices are used, so misalignment and torque are ignored.

        Parameters
        ----------
        **kwargs
            Forwarded to :func:`hill.models.nominal.whirl_speeds`; its only
            option is ``f0_max`` (float, default
            ``hill.models.nominal.F0_SEARCH_MAX`` = 1e4), the highest speed
            searched.

        Returns
        -------
        hill.models.nominal.WhirlSpeeds
            Unpacks as ``(f_w1, f_w2, f_w)``; a speed is inf if the family
            stays stable up to ``f0_max`` (always so when ``xi_v = 0``).

        Raises
        ------
        ValueError
            If ``f0_max`` is not a positive finite number.
        TypeError
            On an unknown keyword argument.
        """
        from . import nominal
        return nominal.whirl_speeds(self, **kwargs)

    def campbell(self, f0_values):
        """Campbell-diagram data; see :func:`hill.models.nominal.campbell`.

        Damped frequencies and real parts of the nominal poles against the
        shaft speed, grouped into labelled branches.

        Parameters
        ----------
        f0_values : array_like of float, shape (p,)
            Positive ND shaft speeds (a scalar counts as one speed).

        Returns
        -------
        hill.models.nominal.Campbell
            ``frequency`` and ``growth`` of shape ``(p, b)``, one column per
            branch, with the branch labels ``family`` and ``whirl``.

        Raises
        ------
        ValueError
            If ``f0_values`` is empty or not 1-D, a speed is not positive and
            finite, or the mode labels change in number along the sweep
            (e.g. an overdamped mode appears).
        """
        from . import nominal
        return nominal.campbell(self, f0_values)
