"""One transition curve, followed by predictor-corrector continuation.

A curve is the zero set of the bordered scalar ``g`` of
:mod:`hill.trace.operator` (``F(w) = 0``):

* a multiplier at ``+1`` or ``-1``: ``w = (u, v)``, the chart point in unit
  coordinates, and ``F = Re g`` at ``lam = 0`` (integer or half-integer
  harmonics; with symmetric bordering vectors ``g`` is real);
* a complex pair ``exp(+-i theta T)``: ``w = (u, v, t)`` with the crossing
  frequency ``theta = t omega`` as third unknown, and ``F = (Re g, Im g)``
  at ``lam = i t omega``.

The tangent is the null vector of the Jacobian ``dF/dw``, whose parameter
columns are ``-y^H dT x`` with ``dT`` the change of the Hill operator
between the factory's systems at ``w`` and ``w + h e_i`` (no
factorisation), and whose ``t`` column is ``-i omega y^H T'(lam) x``.  The
corrector is Newton's method on ``F = 0`` plus the pseudo-arclength
condition, with Broyden updates of the Jacobian between its steps: one LU
factorisation of ``T`` a step.  The step length follows the curvature
measured by the corrector (chord deviation below ``chord``), and shrinks on a
failed or too sharp step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .operator import HillOperator, bordered_solve, symmetrize

__all__ = ["BoundaryEquation", "Vertex", "correct", "follow", "follow_branch"]

#: Crossing kinds and the (half, real) structure of their equation.
KINDS = {"+1": (False, True), "-1": (True, True), "complex": (False, False)}


@dataclass
class Vertex:
    """A solved point of the boundary equation."""

    w: np.ndarray  # unknowns (u, v[, t])
    F: np.ndarray
    g: complex
    x: np.ndarray
    y: np.ndarray
    lam: complex
    system: object
    op: HillOperator
    lu: tuple
    J: np.ndarray | None = None
    sensitivity: np.ndarray | None = None  # d Re(lam) / d(x, y) in parameter units
    data: dict = field(default_factory=dict)
    #: where F, the null vectors and the factors were computed, when not at ``w``
    #: (the corrector's last Newton step taken without a new evaluation)
    solved_at: np.ndarray | None = None

    @property
    def base(self) -> np.ndarray:
        """The point of the vertex's operator and null vectors (``w`` unless ``solved_at`` is set)."""
        return self.w if self.solved_at is None else self.solved_at

    def light(self) -> "Vertex":
        """A copy without its factors and system, and an operator reduced to its harmonic set.

        What is kept (the point, null vectors, Jacobian, sensitivity, and
        the harmonic layout that :func:`symmetrize` needs) is all that a
        solved vertex is used for once its curve has been followed; it
        pickles in a few kilobytes instead of a few hundred.
        """
        return Vertex(self.w, self.F, self.g, self.x, self.y, self.lam, None,
                      None if self.op is None else self.op.layout(), None, self.J, self.sensitivity, dict(self.data),
                      self.solved_at)


class BoundaryEquation:
    """``F(w) = 0`` of one crossing kind for a chart factory.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> PeriodicSystem``.
    origin, scale : (float, float)
        Chart point ``p = origin + scale * (u, v)``.
    kind : {"+1", "-1", "complex"}
    N : int
        Harmonics each side of the Hill operator.
    fd_step : float
        Unit-coordinate step of the coefficient differences in the Jacobian.
    """

    def __init__(self, factory, origin, scale, kind: str, N: int, fd_step: float = 1e-7):
        if kind not in KINDS:
            raise ValueError(f"unknown crossing kind {kind!r}")
        self.factory = factory
        self.origin = np.asarray(origin, float)
        self.scale = np.asarray(scale, float)
        self.kind = kind
        self.half, self.real = KINDS[kind]
        self.N = int(N)
        self.fd_step = float(fd_step)
        self.dim = 2 if self.real else 3
        self.evaluations = 0  # LU factorisations
        self.systems = 0  # factory calls

    def point(self, w) -> tuple[float, float]:
        p = self.origin + self.scale * np.asarray(w[:2], float)
        return float(p[0]), float(p[1])

    def _system(self, w):
        self.systems += 1
        return self.factory(*self.point(w))

    def lam(self, w, omega: float) -> complex:
        return 0.0 if self.real else 1j * float(w[2]) * omega

    def evaluate(self, w, borders) -> Vertex:
        """Solve the bordered system at ``w`` with bordering vectors ``(b, c)``."""
        w = np.array(w, float)
        try:
            system = self._system(w)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            # outside the family's valid parameters: not a point of the curve
            return Vertex(w, np.full(self.dim - 1, np.nan), complex("nan"), None, None, 0.0, None, None, None)
        op = HillOperator(system, self.N, self.half)
        lam = self.lam(w, system.omega)
        lu = op.factor(lam)
        self.evaluations += 1
        with np.errstate(all="ignore"):  # an exactly singular pivot is a root, not an error
            g, x, y = bordered_solve(lu, *borders)
        return Vertex(w, self._F(g), g, x, y, lam, system, op, lu)

    def _F(self, g) -> np.ndarray:
        return np.array([g.real]) if self.real else np.array([g.real, g.imag])

    def rebordered(self, v: Vertex, borders) -> Vertex:
        """The same point solved with other bordering vectors (same factors)."""
        g, x, y = bordered_solve(v.lu, *borders)
        return Vertex(v.w, self._F(g), g, x, y, v.lam, v.system, v.op, v.lu, solved_at=v.solved_at)

    def borders_from(self, v: Vertex, old=None):
        """Bordering vectors ``(b, c)`` from the null vectors at ``v``, aligned with ``old``."""
        b, c = v.y / np.linalg.norm(v.y), v.x / np.linalg.norm(v.x)
        if self.real:
            b, c = symmetrize(v.op, b), symmetrize(v.op, c)
        if old is not None:
            # keep the orientation (the sign of g) continuous along the curve
            b = b * _phase(np.vdot(b, old[0]), self.real)
            c = c * _phase(np.vdot(c, old[1]), self.real)
        return b, c

    def jacobian(self, v: Vertex) -> np.ndarray:
        """``dF/dw`` at a solved point, and the exponent's sensitivity (stored on ``v``)."""
        cols = []
        for i in range(2):
            h = self.fd_step
            w = v.base.copy()  # differences from the point of v's operator
            w[i] += h
            try:
                op_i = HillOperator(self._system(w), self.N, self.half)
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                w[i] -= 2 * h  # at the family's edge: the backward difference
                op_i = HillOperator(self._system(w), self.N, self.half)
                h = -h
            # y^H (T_i - T) x, split into the change of the coefficients and
            # the change of the frequencies i nu omega (omega may be an axis)
            # (lam = i t omega moves with omega too)
            d_i, d_0 = op_i._powers(self.lam(w, op_i.system.omega)), v.op._powers(v.lam)
            op_0, dcoef = _common_blocks(v.op, op_i)
            form = op_0.form(v.y, v.x, v.lam, coef=dcoef, powers=d_i) + v.op.form(v.y, v.x, v.lam, powers=d_i - d_0)
            cols.append(-form / h)
        denom = v.op.form(v.y, v.x, v.lam, derivative=True)  # y^H T'(lam) x
        if not self.real:
            cols.append(-1j * v.system.omega * denom)
        dg = np.array(cols)
        J = np.vstack([dg.real]) if self.real else np.vstack([dg.real, dg.imag])
        # d lam = dg / (y^H T' x): first-order perturbation of the crossing exponent
        with np.errstate(divide="ignore", invalid="ignore"):
            v.sensitivity = (dg[:2] / denom).real / self.scale
        v.J = J
        return J


def _common_blocks(op, op_i):
    """``(operator, op_i.coef - op.coef)`` on the wider of the two block bandwidths.

    The bandwidth changes where a modulation vanishes (zero misalignment):
    the narrower operator's blocks are padded with zero harmonics.
    """
    H = max(op.H, op_i.H)

    def pad(o):
        extra = H - o.H
        return np.pad(o.coef, ((0, 0), (extra, extra), (0, 0), (0, 0))) if extra else o.coef

    return (op if op.H == H else op_i), pad(op_i) - pad(op)


def _phase(s: complex, real: bool) -> complex:
    if s == 0:
        return 1.0
    if real:
        return 1.0 if s.real >= 0 else -1.0
    return np.conj(s) / abs(s)


def tangent(J: np.ndarray, previous=None) -> np.ndarray:
    """Unit null vector of ``J`` ((d-1) x d), oriented along ``previous``."""
    if J.shape[1] == 2:
        t = np.array([-J[0, 1], J[0, 0]])
    else:
        t = np.cross(J[0], J[1])
    norm = np.linalg.norm(t)
    if not np.isfinite(norm) or norm == 0:
        return np.full(J.shape[1], np.nan)
    t = t / norm
    if previous is not None and np.dot(t, previous) < 0:
        t = -t
    return t


def correct(eq: BoundaryEquation, w0, J, borders, a, a0, xtol: float, max_steps: int, monotone: bool = True):
    """Newton (Broyden-updated) on ``F(w) = 0, a . w = a0`` from ``w0``.

    With ``monotone`` (continuation steps) it gives up as soon as a Newton
    step grows; without (seeds, which start far from the root) it runs its
    ``max_steps``.  The iteration stops when a Newton step is
    within ``xtol``, or when the contraction ``rho`` of the last two steps
    bounds the error of the next iterate, ``rho / (1 - rho) |dw| <= xtol``
    (the stopping test of Newton iterations in implicit integrators,
    Hairer and Wanner, Solving ODEs II, IV.8); that iterate is returned
    without a new factorisation (its ``solved_at`` is the last point
    solved).  On Fig. 4(d) and 5(a) that took the corrector's LU
    factorisations from 7199 to 5954 and 14293 to 9859, and the charts' CPU
    time by 9%.  (Refreshing the Jacobian when a step contracted by less
    than 10x took the factorisations further down, to 5450 and 9864, but a
    Jacobian costs 1.7 evaluations here, 0.48 against 0.28 ms: no faster.)

    Returns
    -------
    vertex : Vertex
        The last point solved (or the last iterate, see above).
    converged : bool
    """
    J = np.array(J, float)
    v = eq.evaluate(w0, borders)
    last = math.inf
    for _ in range(max_steps):
        dw = _newton_step(J, a, v, a0)
        if dw is None:
            return v, False
        size = float(np.max(np.abs(dw)))
        if size <= xtol:
            # the Newton step estimates the distance to the root: v is within xtol
            return v, _inside(v.w, 0.05)
        rho = size / last  # 0 at the first step, which has no contraction to go on
        if 0 < rho < 1 and rho / (1 - rho) * size <= xtol:
            w = v.w + dw
            return replace(v, w=w, solved_at=v.base), _inside(w, 0.05)
        if monotone and size > last:  # growing steps: diverging, or too far for the Jacobian
            return v, False
        last = size
        nv = eq.evaluate(v.w + dw, borders)
        if not np.all(np.isfinite(nv.F)):
            return v, False
        denom = float(np.dot(dw, dw))
        if denom > 0:
            J = J + np.outer(nv.F - v.F - J @ dw, dw) / denom
        v = nv
        if not _inside(v.w, 0.05):
            return v, False
    return v, False


def _newton_step(J, a, v, a0):
    """The Newton step of ``F(w) = 0, a . w = a0`` at ``v`` with Jacobian ``J`` (None if not finite)."""
    A = np.vstack([J, a])
    r = np.concatenate([v.F, [np.dot(a, v.w) - a0]])
    if not np.all(np.isfinite(A)) or not np.all(np.isfinite(r)):
        return None
    try:
        return np.linalg.solve(A, -r)
    except np.linalg.LinAlgError:
        return None


@dataclass
class FollowSettings:
    chord: float
    max_step: float
    min_step: float
    max_turn: float
    xtol: float
    max_points: int
    max_newton: int = 6


def _edge_hit(w, t, h):
    """First domain edge the step ``w + s t`` (0 < s <= h) meets: (s, axis, value) or None."""
    best = None
    for i in range(2):
        if t[i] > 0 and w[i] + h * t[i] > 1:
            s, value = (1 - w[i]) / t[i], 1.0
        elif t[i] < 0 and w[i] + h * t[i] < 0:
            s, value = -w[i] / t[i], 0.0
        else:
            continue
        if best is None or s < best[0]:
            best = (s, i, value)
    return best


def follow(eq: BoundaryEquation, start: Vertex, borders, direction: int, h0: float,
           settings: FollowSettings):
    """Follow the curve from a solved ``start`` in one direction.

    Returns
    -------
    vertices : list of Vertex
        After ``start``.
    end : str
        ``"edge"``, ``"closed"``, ``"lost"`` or ``"length"``.
    """
    v = start
    t = t0 = tangent(v.J) * direction
    h = h0
    bend = np.zeros_like(t)
    out: list = []
    while True:
        if len(out) >= settings.max_points:
            return out, "length"
        if not np.all(np.isfinite(t)):
            return out, "lost"
        hit = _edge_hit(v.w, t, h)
        if hit is not None:
            s, axis, value = hit
            a = np.zeros(eq.dim)
            a[axis] = 1.0
            if s <= settings.xtol:  # already on the edge, leaving it
                return out, "edge"
            nv, ok = correct(eq, v.w + s * t, v.J, borders, a, value, settings.xtol, settings.max_newton)
            if ok and np.linalg.norm(nv.w[:2] - (v.w[:2] + s * t[:2])) <= 0.3 * max(s, settings.min_step) + settings.xtol:
                nb = eq.borders_from(nv, borders)
                nv = eq.rebordered(nv, nb)
                eq.jacobian(nv)
                out.append(nv)
                return out, "edge"
            h = 0.5 * min(h, s)
            if h < settings.min_step:
                return out, "lost"
            continue
        # second-order predictor: the tangent's turn per unit length over the last step
        wp = v.w + h * t + (0.5 * h * h) * bend
        nv, ok = correct(eq, wp, v.J, borders, t, float(np.dot(t, wp)), settings.xtol, settings.max_newton)
        disp = float(np.linalg.norm(nv.w[:2] - wp[:2])) if ok else math.inf
        if ok and disp <= 0.3 * h and _inside(nv.w):
            nb = eq.borders_from(nv, borders)
            nv2 = eq.rebordered(nv, nb)
            eq.jacobian(nv2)
            nt = tangent(nv2.J, t)
            turn = math.acos(max(-1.0, min(1.0, float(np.dot(nt, t))))) if np.all(np.isfinite(nt)) else math.pi
            if turn <= settings.max_turn or h <= 4 * settings.min_step:
                out.append(nv2)
                bend = (nt - t) / float(np.linalg.norm(nv2.w - v.w))
                borders, v, t = nb, nv2, nt
                # closed: back at the start, heading the way the branch left it
                # (a tongue's other side passes near the start heading the other way)
                if len(out) >= 3 and np.linalg.norm(v.w[:2] - start.w[:2]) < 1.5 * h and \
                        np.dot(start.w[:2] - v.w[:2], t[:2]) > 0 and np.dot(t, t0) > math.cos(settings.max_turn):
                    return out, "closed"
                # chord deviation of a circle of curvature k over a step h is k h^2 / 8;
                # the corrector's displacement from the tangent is k h^2 / 2
                kappa = max(2 * disp / h**2, turn / h, 1e-12)
                h = min(settings.max_step, 2 * h, max(0.5 * h, math.sqrt(8 * settings.chord / kappa)))
                continue
        h *= 0.5
        if h < settings.min_step:
            return out, "lost"


def follow_branch(eq: BoundaryEquation, start: Vertex, borders, direction: int, h0: float,
                  settings: FollowSettings, parent_pid: int | None = None):
    """:func:`follow` as a pool task: light vertices back, with the equation's counters.

    Returns ``(vertices, end, factorisations, systems)``.
    """
    import os

    if parent_pid is not None and os.getpid() != parent_pid:
        from ..sweep import limit_blas_threads

        limit_blas_threads(1)
    eq.evaluations = eq.systems = 0
    verts, end = follow(eq, start, borders, direction, h0, settings)
    return [v.light() for v in verts], end, eq.evaluations, eq.systems


def _inside(w, slack: float = 1e-9) -> bool:
    return bool(np.all(w[:2] >= -slack) and np.all(w[:2] <= 1 + slack))
