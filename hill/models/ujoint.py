"""Misaligned U-joints (Cardan joints): the periodic terms they add to a model.

A U-joint ``P`` joins a driving shaft ``i - 1`` to a driven shaft ``i``.  To
second order in the angles, the driven shaft turns by (Eq. 5b of DeSmidt et
al., ``docs/rotors.md``)

    Delta = sin(2 theta) / 4 (a^2 - b^2) - cos(2 theta) / 2 a b
            + 1/2 (theta_v + v'_i)(theta_w - w'_{i-1})
            - 1/2 (theta_w + w'_i)(theta_v - v'_{i-1})

more than the driving shaft, where ``a = v'_i - v'_{i-1} + theta_v`` and
``b = w'_i - w'_{i-1} + theta_w`` are the joint's total misalignments (static
``theta_v``, ``theta_w`` plus the elastic slopes of the two shafts at the
joint) and ``theta = Omega t + psi + phi_w + phi_hat`` is the driving yoke's
angle (the joint's phase ``psi``, a static windup ``phi_w`` and the elastic
twist ``phi_hat`` of the driving shaft at the joint).

The model's coordinates ``q`` enter through linear functionals: the slopes
are ``slopes @ q`` (four rows: ``v'_{i-1}``, ``w'_{i-1}``, ``v'_i``, ``w'_i``)
and the twist is ``twist @ q``, so one block serves a finite-element rotor
(:meth:`hill.models.Rotor.hinge_slopes`) and a modal model
(:func:`driveline_chain`, the paper's Eq. 12 shapes).

* :class:`UJoint`: one joint, its increment ``Delta`` and the gradient and
  Hessian of ``Delta`` in ``q`` at ``q = 0``;
* :class:`UJointChain`: joints in series from a shaft driven at the constant
  speed ``Omega`` to a load; the output angle
  ``phi_L = Omega t + sum_P Delta_P + output_twist @ q``, the stiffness and
  forcing of a resistive load torque ``T`` (the generalised force
  ``-T dphi_L/dq``, Eq. 14-15) and the inertia, damping, stiffness and
  forcing of a load inertia ``J_L`` (``J_L Omega_L' dOmega_L/dq'``, Eq. 15
  with Eq. 17);
* :func:`driveline_chain`: the paper's joints A, B, C on its modal
  coordinates.

Harmonics are counted in multiples of the shaft speed, as in
:class:`hill.models.PeriodicTerm`: the torque terms have ``k = 2``, the load
inertia terms ``k = 2`` and ``4``.  The derivation and what is left out are in
``docs/rotors.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import real_number
from .periodic_terms import PeriodicTerm

__all__ = ["UJoint", "UJointChain", "driveline_chain"]

#: Samples of the shaft angle over half a revolution from which the harmonics
#: are read by a discrete Fourier transform.  Eight samples of a real series
#: with period ``pi / Omega`` give its harmonics up to ``6 Omega`` exactly (no
#: aliasing); the products of two ``2 Omega`` series built here reach ``4 Omega``.
SAMPLES = 8

#: Harmonics (in multiples of the speed) of the terms built here.
HARMONICS = (2, 4)


def _row_matrix(value, name: str, rows: int | None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if rows is None:
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"{name} must be a non-empty vector over the model's coordinates, got shape {a.shape}")
    elif a.ndim != 2 or a.shape[0] != rows or a.shape[1] == 0:
        raise ValueError(f"{name} must have shape ({rows}, n): one row per slope, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite entries")
    a = a.copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class UJoint:
    """One U-joint between a driving shaft ``i - 1`` and a driven shaft ``i`` (Eq. 5b).

    Attributes
    ----------
    slopes : ndarray, shape (4, n)
        Rows giving, as ``slopes @ q``, the slopes at the joint of the driving
        shaft ``v'_{i-1,P}``, ``w'_{i-1,P}`` and of the driven shaft
        ``v'_{i,P}``, ``w'_{i,P}``.  ``v`` and ``w`` are the two transverse
        directions, ``w`` 90 degrees ahead of ``v`` in the sense of rotation
        (``x`` and ``y`` of :class:`hill.models.Rotor`, ``m2`` and ``m3`` of
        the paper).  Each shaft's slopes are measured from its own nominal
        axis.
    theta_v, theta_w : float, optional
        Static misalignment of the driven shaft's nominal axis from the
        driving shaft's, radians (default 0): the driven axis is the driving
        one turned by the small rotation that tilts it by ``theta_v`` towards
        ``v`` and ``theta_w`` towards ``w``.
    phase : float, optional
        ``psi_P``: angle of the driving yoke's cross arm from ``v`` when the
        driving shaft is at angle 0, radians (default 0).
    windup : float, optional
        Static elastic windup of the driving shaft at the joint, radians,
        added to the phase (default 0; the paper's ``phi_s`` terms).
    twist : ndarray, shape (n,), optional
        Row giving the elastic twist of the driving shaft at the joint as
        ``twist @ q``, which adds to the driving angle; None (default) for a
        torsionally rigid driving shaft.

    Raises
    ------
    ValueError
        If ``slopes`` is not a finite ``(4, n)`` array, ``twist`` not a finite
        vector of length ``n``, or an angle not a finite real number.
    """

    slopes: np.ndarray
    theta_v: float = 0.0
    theta_w: float = 0.0
    phase: float = 0.0
    windup: float = 0.0
    twist: np.ndarray | None = field(default=None)

    def __post_init__(self):
        object.__setattr__(self, "slopes", _row_matrix(self.slopes, "UJoint.slopes", 4))
        for name in ("theta_v", "theta_w", "phase", "windup"):
            object.__setattr__(self, name, real_number(getattr(self, name), f"UJoint.{name}"))
        if self.twist is not None:
            t = _row_matrix(self.twist, "UJoint.twist", None)
            if t.size != self.n:
                raise ValueError(f"UJoint.twist has {t.size} entries but slopes has {self.n} columns")
            object.__setattr__(self, "twist", t)

    @property
    def n(self) -> int:
        """Number of model coordinates."""
        return self.slopes.shape[1]

    # --------------------------------------------------------- kinematics
    def _twist(self) -> np.ndarray:
        return np.zeros(self.n) if self.twist is None else self.twist

    def _angle(self, angle) -> np.ndarray:
        """``2 theta`` at ``q = 0`` for driving angles ``angle``."""
        return 2.0 * (np.asarray(angle, dtype=float) + self.phase + self.windup)

    def increment(self, angle, q) -> float:
        """The driven shaft's angle less the driving shaft's, Eq. 5b.

        Parameters
        ----------
        angle : float
            Rigid angle of the driving shaft (``Omega t`` for one driven at
            constant speed), radians, without the phase, windup and twist.
        q : array_like, shape (n,)
            Model coordinates.

        Returns
        -------
        float
            ``Delta``, radians.

        Raises
        ------
        ValueError
            If ``q`` is not a finite vector of length ``n``.
        """
        q = self._coordinates(q)
        vp, wp, v, w = self.slopes @ q
        a, b = v - vp + self.theta_v, w - wp + self.theta_w
        two = 2.0 * (real_number(angle, "angle") + self.phase + self.windup + self._twist() @ q)
        tv, tw = self.theta_v, self.theta_w
        return float(math.sin(two) / 4 * (a * a - b * b) - math.cos(two) / 2 * a * b
                     + 0.5 * (tv + v) * (tw - wp) - 0.5 * (tw + w) * (tv - vp))

    def _coordinates(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be a finite vector of length {self.n}, got shape {q.shape}")
        return q

    def _rows(self):
        """The slope rows ``(v', w', v, w)``, the relative tilts ``(v - v', w - w')`` and the twist row."""
        rvp, rwp, rv, rw = self.slopes
        return rvp, rwp, rv, rw, rv - rvp, rw - rwp, self._twist()

    def _partials(self, angle):
        """Partial derivatives of Delta in (a, b, theta) at q = 0, and Delta itself ("0"), each shaped like ``angle``."""
        two = self._angle(angle)
        s, c = np.sin(two), np.cos(two)
        a, b = self.theta_v, self.theta_w
        return {
            "a": s * a / 2 - c * b / 2, "b": -s * b / 2 - c * a / 2,
            "t": c * (a * a - b * b) / 2 + s * a * b,
            "aa": s / 2, "bb": -s / 2, "ab": -c / 2,
            "at": c * a + s * b, "bt": s * a - c * b,
            "tt": -s * (a * a - b * b) + 2 * c * a * b,
            "0": s / 4 * (a * a - b * b) - c / 2 * a * b,
        }

    def gradient(self, angle) -> np.ndarray:
        """``dDelta/dq`` at ``q = 0``.

        Parameters
        ----------
        angle : float or array_like
            Rigid driving angles (see :meth:`increment`).

        Returns
        -------
        ndarray, shape angle.shape + (n,)
        """
        p = self._partials(angle)
        rvp, rwp, rv, rw, ea, eb, t = self._rows()
        geometric = 0.5 * (self.theta_w * (rv + rvp) - self.theta_v * (rw + rwp))
        return p["a"][..., None] * ea + p["b"][..., None] * eb + geometric + p["t"][..., None] * t

    def hessian(self, angle) -> np.ndarray:
        """``d^2 Delta / dq^2`` at ``q = 0``: the load torque's stiffness per unit torque.

        Parameters
        ----------
        angle : float or array_like
            Rigid driving angles (see :meth:`increment`).

        Returns
        -------
        ndarray, shape angle.shape + (n, n)
            Symmetric.
        """
        p = self._partials(angle)
        rvp, rwp, rv, rw, ea, eb, t = self._rows()

        def sym(x, y):
            return np.outer(x, y) + np.outer(y, x)

        geometric = 0.5 * (sym(rw, rvp) - sym(rv, rwp))
        parts = (("aa", np.outer(ea, ea)), ("bb", np.outer(eb, eb)), ("ab", sym(ea, eb)),
                 ("at", sym(ea, t)), ("bt", sym(eb, t)), ("tt", np.outer(t, t)))
        out = geometric + sum(p[key][..., None, None] * X for key, X in parts)
        return np.broadcast_to(out, np.shape(p["aa"]) + geometric.shape).copy()

    def _nominal(self, angle) -> np.ndarray:
        """``Delta`` at ``q = 0``: the nominal speed fluctuation's angle."""
        return self._partials(angle)["0"]


def _series(samples: np.ndarray) -> dict:
    """Harmonics ``{0: mean, k: (cos, sin)}`` (k in multiples of the speed) of values
    sampled at the shaft angles ``pi j / SAMPLES``, ``j = 0 .. SAMPLES - 1``."""
    F = np.fft.fft(samples, axis=0) / SAMPLES
    out = {0: F[0].real.copy()}
    for m, k in enumerate(HARMONICS, start=1):
        out[k] = (2.0 * F[m].real, -2.0 * F[m].imag)
    return out


def _derivative(series: dict, angles: np.ndarray, speed: float, order: int) -> np.ndarray:
    """The ``order``-th time derivative of a series in multiples of ``speed``, at the shaft angles.

    ``d^m/dt^m cos(k W t) = (k W)^m cos(k W t + m pi / 2)``, and the same for ``sin``.
    """
    out = 0.0
    for k in HARMONICS:
        c, s = series[k]
        turned = k * angles + 0.5 * order * np.pi
        out = out + (k * speed) ** order * (np.multiply.outer(np.cos(turned), c) + np.multiply.outer(np.sin(turned), s))
    return out


def _angles() -> np.ndarray:
    return np.pi * np.arange(SAMPLES) / SAMPLES


def _clean(series: dict) -> dict:
    """Zero the rounding the transform leaves where a harmonic vanishes exactly.

    Entries below ``8 eps`` of the series' largest entry are set to zero, so
    that a harmonic that is absent (the ``4 Omega`` of the torque terms) does
    not reach :func:`hill.models.assemble` as a matrix of rounding errors.
    """
    parts = [series[0]] + [x for k in HARMONICS for x in series[k]]
    floor = 8 * np.finfo(float).eps * max(np.abs(x).max() for x in parts)
    out = {0: np.where(np.abs(series[0]) > floor, series[0], 0.0)}
    for k in HARMONICS:
        out[k] = tuple(np.where(np.abs(x) > floor, x, 0.0) for x in series[k])
    return out


def _term(coefficient: str, series: dict) -> PeriodicTerm:
    harmonics = {k: v for k, v in series.items() if k and (np.any(v[0]) or np.any(v[1]))}
    return PeriodicTerm(coefficient, series[0], harmonics)


def _forcing(series: dict) -> dict:
    return {0: series[0], **{k: v for k, v in series.items() if k and (np.any(v[0]) or np.any(v[1]))}}


@dataclass(frozen=True)
class UJointChain:
    """U-joints in series from a shaft driven at constant speed to a load.

    The load's angle is ``phi_L = Omega t + sum_P Delta_P(q) + output_twist @ q``
    (Eq. 5 applied joint after joint, as in Eq. 6a), each joint's driving
    angle being ``Omega t`` plus its phase, windup and twist: the speed
    fluctuation that upstream joints add to a joint's driving angle changes
    the terms here only at second order in the angles times the dynamic
    slopes, and is left out (``docs/rotors.md``).

    Attributes
    ----------
    joints : tuple of UJoint
        The joints, all over the same ``n`` coordinates.
    output_twist : ndarray, shape (n,), optional
        Row giving the elastic twist between the last joint and the load, as
        ``output_twist @ q`` (None: none).

    Raises
    ------
    ValueError
        If there is no joint, a joint is not a :class:`UJoint`, the joints'
        sizes differ, or ``output_twist`` is not a finite vector of length
        ``n``.
    """

    joints: tuple
    output_twist: np.ndarray | None = field(default=None)

    def __post_init__(self):
        joints = (self.joints,) if isinstance(self.joints, UJoint) else tuple(self.joints)
        if not joints:
            raise ValueError("a UJointChain needs at least one UJoint")
        if any(not isinstance(j, UJoint) for j in joints):
            raise ValueError("UJointChain.joints must hold UJoint objects")
        if len({j.n for j in joints}) != 1:
            raise ValueError(f"the joints act on different numbers of coordinates: {[j.n for j in joints]}")
        object.__setattr__(self, "joints", joints)
        if self.output_twist is not None:
            t = _row_matrix(self.output_twist, "UJointChain.output_twist", None)
            if t.size != self.n:
                raise ValueError(f"UJointChain.output_twist has {t.size} entries but the joints have {self.n} coordinates")
            object.__setattr__(self, "output_twist", t)

    @property
    def n(self) -> int:
        """Number of model coordinates."""
        return self.joints[0].n

    def _out(self) -> np.ndarray:
        return np.zeros(self.n) if self.output_twist is None else self.output_twist

    def output_angle(self, angle, q) -> float:
        """The load's angle less the input's, ``sum_P Delta_P + output_twist @ q``.

        Parameters
        ----------
        angle : float
            Input shaft angle ``Omega t``, radians.
        q : array_like, shape (n,)
            Model coordinates.

        Returns
        -------
        float
            Radians.

        Raises
        ------
        ValueError
            If ``q`` is not a finite vector of length ``n``.
        """
        q = self.joints[0]._coordinates(q)
        return sum(j.increment(angle, q) for j in self.joints) + float(self._out() @ q)

    def gradient(self, angle) -> np.ndarray:
        """``dphi_L/dq`` at ``q = 0``.

        Parameters
        ----------
        angle : float or array_like
            Input shaft angles ``Omega t``.

        Returns
        -------
        ndarray, shape angle.shape + (n,)
        """
        return sum(j.gradient(angle) for j in self.joints) + self._out()

    def hessian(self, angle) -> np.ndarray:
        """``d^2 phi_L / dq^2`` at ``q = 0``.

        Parameters
        ----------
        angle : float or array_like
            Input shaft angles ``Omega t``.

        Returns
        -------
        ndarray, shape angle.shape + (n, n)
        """
        return sum(j.hessian(angle) for j in self.joints)

    def torque_terms(self, torque: float) -> tuple[PeriodicTerm, dict]:
        """Stiffness and forcing of a resistive load torque ``T`` (Eq. 14-15).

        The torque's generalised force is ``-T dphi_L/dq``; linearised at
        ``q = 0`` it is ``-T g(t) - T H(t) q`` with ``g`` the gradient and
        ``H`` the Hessian of ``phi_L``.  On the left of the equations of
        motion ``M q'' + C q' + (K + T H(t)) q = -T g(t)``.

        Parameters
        ----------
        torque : float
            ``T``, resisting the rotation for ``T > 0`` (any sign allowed).

        Returns
        -------
        stiffness : PeriodicTerm
            ``T H(t)``: a mean and the harmonic ``k = 2`` (``2 Omega``).
        forcing : dict
            ``{0: f_mean, 2: (f_cos, f_sin)}`` of ``-T g(t)``, harmonics in
            multiples of the speed (divide the keys by ``omega / Omega`` for
            :func:`hill.forced_response`).

        Raises
        ------
        ValueError
            If ``torque`` is not a finite real number.
        """
        T = real_number(torque, "torque")
        x = _angles()
        H = _clean(_series(T * self.hessian(x)))
        f = _clean(_series(-T * self.gradient(x)))
        return _term("K", H), _forcing(f)

    def load_inertia_terms(self, inertia: float, speed: float) -> tuple[list, dict]:
        """Inertia, damping, stiffness and forcing of a load inertia ``J_L`` (Eq. 15, 17).

        With Eq. 17 the load inertia's term in the equations of motion is
        ``J_L Omega_L' dphi_L/dq``.  Writing ``phi_L = Omega t + phi_0(t) +
        g(t) @ q + q @ H(t) @ q / 2 + ...`` and linearising at ``q = 0``::

            M(t) = J_L g g^T,    C(t) = 2 J_L g g'^T,
            K(t) = J_L (g g''^T + phi_0'' H),   forcing -J_L phi_0'' g,

        with primes time derivatives at the speed ``Omega``.  Products of two
        ``2 Omega`` series: harmonics 0, ``2 Omega`` and ``4 Omega``, all kept.

        Parameters
        ----------
        inertia : float
            ``J_L`` (>= 0).
        speed : float
            Shaft speed ``Omega`` (> 0).

        Returns
        -------
        terms : list of PeriodicTerm
            The ``"M"``, ``"C"`` and ``"K"`` terms.
        forcing : dict
            ``{0: f_mean, 2: (...), 4: (...)}`` of ``-J_L phi_0'' g``.

        Raises
        ------
        ValueError
            If ``inertia`` is negative or ``speed`` not positive.
        """
        J = real_number(inertia, "inertia")
        if J < 0:
            raise ValueError(f"inertia must be >= 0, got {J!r}")
        W = real_number(speed, "speed", positive=True)
        x = _angles()
        g = self.gradient(x)
        dg, ddg = (_derivative(_series(g), x, W, order) for order in (1, 2))
        acc = _derivative(_series(sum(j._nominal(x) for j in self.joints)), x, W, 2)   # phi_0''
        H = self.hessian(x)
        M = _series(J * g[:, :, None] * g[:, None, :])
        C = _series(2 * J * g[:, :, None] * dg[:, None, :])
        K = _series(J * (g[:, :, None] * ddg[:, None, :] + acc[:, None, None] * H))
        f = _series(-J * acc[:, None] * g)
        terms = [_term(name, _clean(s)) for name, s in (("M", M), ("C", C), ("K", K))]
        return terms, _forcing(_clean(f))


#: Slopes of the paper's Eq. 12 mode shapes at the joints, per unit modal
#: coordinate: ``(joint, slope) -> {coordinate: factor}``.  Segment 1 holds
#: v, w of mode 1 in coordinates 0, 1 and of mode 2 in 4, 5; segment 2 holds
#: them in 2, 3 and 6, 7; ``d/dx L sin(k pi x / L) = k pi cos(k pi x / L)``.
_MODAL_SLOPES = {
    ("A", "v_in"): {}, ("A", "w_in"): {},
    ("A", "v_out"): {0: math.pi, 4: 2 * math.pi}, ("A", "w_out"): {1: math.pi, 5: 2 * math.pi},
    ("B", "v_in"): {0: -math.pi, 4: 2 * math.pi}, ("B", "w_in"): {1: -math.pi, 5: 2 * math.pi},
    ("B", "v_out"): {2: math.pi, 6: 2 * math.pi}, ("B", "w_out"): {3: math.pi, 7: 2 * math.pi},
    ("C", "v_in"): {2: -math.pi, 6: 2 * math.pi}, ("C", "w_in"): {3: -math.pi, 7: 2 * math.pi},
    ("C", "v_out"): {}, ("C", "w_out"): {},
}


def driveline_chain(delta: float, gamma: float, windup: float = 0.0, twist_at_c: float = 0.5) -> UJointChain:
    """The paper's joints A, B, C on its nine modal coordinates (Eq. 3, 12).

    Joint A (phase 0) joins the fixed input shaft to segment 1 with the
    misalignment ``theta_w = delta``; B (phase ``pi / 2``) joins the two
    segments, aligned; C (phase 0) joins segment 2 to the fixed output
    shaft with ``theta_w = gamma`` (Eq. 6a).  The paper's offset case is
    ``gamma = -delta``, its angular case ``gamma = delta``
    (``hill.models.Driveline.offset`` sets the first).

    Parameters
    ----------
    delta, gamma : float
        Input and output misalignments, radians.
    windup : float, optional
        Static windup ``phi_s`` at joint C (default 0); joint B, halfway
        along the twist mode ``x / (2L)``, gets half of it.
    twist_at_c : float, optional
        Elastic twist at joint C per unit torsion coordinate ``eta_8``
        (default 0.5, the scale the printed Appendix A implies;
        ``docs/model.md``); B gets half of it.  The load's angle includes
        the twist at C.

    Returns
    -------
    UJointChain
        Over 9 coordinates.

    Raises
    ------
    ValueError
        If an argument is not a finite real number.
    """
    delta, gamma = real_number(delta, "delta"), real_number(gamma, "gamma")
    windup, tip = real_number(windup, "windup"), real_number(twist_at_c, "twist_at_c")

    def rows(joint):
        out = np.zeros((4, 9))
        for r, name in enumerate(("v_in", "w_in", "v_out", "w_out")):
            for i, f in _MODAL_SLOPES[(joint, name)].items():
                out[r, i] = f
        return out

    def twist(value):
        t = np.zeros(9)
        t[8] = value
        return t

    joints = (UJoint(rows("A"), theta_w=delta),
              UJoint(rows("B"), phase=0.5 * math.pi, windup=0.5 * windup, twist=twist(0.5 * tip)),
              UJoint(rows("C"), theta_w=gamma, windup=windup, twist=twist(tip)))
    return UJointChain(joints, output_twist=twist(tip))
