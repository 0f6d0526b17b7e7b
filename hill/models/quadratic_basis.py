"""Matrices that are quadratic polynomials in a few parameters, rebuilt from samples.

Every Appendix A coupling matrix of the driveline is, entry by entry, a
polynomial of total degree at most two in the misalignment angles ``delta``,
``gamma`` and the static windup ``phi_s`` (the torque terms are ``tau``
times brackets affine in ``phi_s`` and ``gamma``, and ``tau = -k_phi
phi_s``).  A chart or a tracer asks for those matrices at thousands of
angles; evaluating the transcribed brackets each time costs 0.2 ms, while
the ten coefficient matrices of the quadratic, found once from ten samples,
give the same matrices in one small matrix product.

The coefficients come from exact difference formulas on a star of samples
at a power-of-two step ``h`` (so that the scalings by ``h`` are exact): at
the origin, at ``+-h`` along each axis and at ``h`` along each pair of axes.
Entries that vanish at every sample stay exactly zero, and the value at the
origin is the sampled one bitwise.  An eleventh sample off the star checks
that the matrices are quadratic; if they are not (a transcription changed),
:func:`quadratic_basis` returns None and the caller evaluates directly.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["QuadraticBasis", "quadratic_basis"]

#: Sample step (a power of two: the difference formulas scale exactly).
STEP = 0.125

#: Largest difference between the basis and a direct evaluation at the check
#: point, relative to the largest entry there: rounding of sums of a few
#: dozen terms of size <= 1 is ~1e-15; a missing cubic term of the size of the
#: others is ~1e-3 at the check point.
CHECK_TOLERANCE = 1e-12


def check_point(dim: int) -> np.ndarray:
    """The off-star check sample: entries of different sizes and signs, within one step."""
    return STEP * np.sin(1.3 + 2.1 * np.arange(dim))


class QuadraticBasis:
    """Coefficients of a dict of matrices quadratic in ``d`` parameters.

    Parameters
    ----------
    keys : list
        The dict's keys, in order.
    shapes : list of tuple
        Each key's array shape.
    coef : ndarray, shape (1 + 2d + d(d-1)/2, total)
        Rows: constant, linear terms, squares, then the products of pairs
        ``(i, j)``, ``i < j``; columns: the arrays' entries, concatenated.
    dim : int
        Number of parameters ``d``.
    """

    def __init__(self, keys, shapes, coef, dim: int):
        self.keys, self.shapes = list(keys), list(shapes)
        self.coef = coef
        self.dim = int(dim)
        self._pairs = list(itertools.combinations(range(self.dim), 2))
        if coef.shape[0] != 1 + 2 * self.dim + len(self._pairs):
            raise ValueError(f"{coef.shape[0]} coefficient rows do not fit a quadratic in {dim} parameters")
        self._offsets = np.cumsum([0] + [int(np.prod(s)) for s in self.shapes])

    def monomials(self, x) -> np.ndarray:
        """``(1, x_i, x_i^2, x_i x_j)`` in the order of the coefficient rows."""
        x = [float(v) for v in x]
        return np.array([1.0] + x + [v * v for v in x] + [x[i] * x[j] for i, j in self._pairs])

    def __call__(self, x) -> dict:
        """The matrices at ``x`` (fresh, read-only arrays)."""
        flat = self.monomials(x) @ self.coef
        flat.setflags(write=False)
        return {k: flat[a:b].reshape(s) for k, s, a, b in zip(self.keys, self.shapes, self._offsets[:-1],
                                                             self._offsets[1:])}


def quadratic_basis(evaluate, dim: int) -> QuadraticBasis | None:
    """The quadratic basis of ``evaluate(x) -> {key: array}``, checked off the star.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(x)`` for ``x`` a tuple of ``dim`` floats; every call must
        return the same keys with arrays of the same shapes.
    dim : int
        Number of parameters.

    Returns
    -------
    QuadraticBasis or None
        None when the check sample disagrees (``evaluate`` is not quadratic).
    """
    h = STEP
    e = np.eye(dim) * h

    def flat(x):
        out = evaluate(tuple(float(v) for v in x))
        return out, np.concatenate([np.asarray(out[k], float).ravel() for k in out])

    origin, f0 = flat(np.zeros(dim))
    keys = list(origin)
    shapes = [np.shape(origin[k]) for k in keys]
    plus = [flat(e[i])[1] for i in range(dim)]
    minus = [flat(-e[i])[1] for i in range(dim)]
    lin = [(p - m) / (2 * h) for p, m in zip(plus, minus)]
    sq = [(p + m - 2 * f0) / (2 * h * h) for p, m in zip(plus, minus)]
    cross = []
    for i, j in itertools.combinations(range(dim), 2):
        fij = flat(e[i] + e[j])[1]
        cross.append((fij - f0 - h * (lin[i] + lin[j]) - h * h * (sq[i] + sq[j])) / (h * h))
    basis = QuadraticBasis(keys, shapes, np.array([f0] + lin + sq + cross), dim)
    x = check_point(dim)
    direct = flat(x)[1]
    got = np.concatenate([np.asarray(v).ravel() for v in basis(x).values()])
    if not np.max(np.abs(got - direct), initial=0.0) <= CHECK_TOLERANCE * max(np.max(np.abs(direct), initial=0.0), 1.0):
        return None
    return basis
