"""Integrators of the matrix equation ``Phi' = A(t) Phi`` over one period.

The contract every integrator meets:

1. It is a frozen dataclass whose fields are its settings, built from the
   front end's options by the class method ``from_options(system, rtol, atol,
   steps)``, which picks the options it uses and ignores the others.
2. ``propagate(A, t0, period, bandwidth)`` integrates ``Phi' = A(t) Phi``
   from ``Phi(t0) = I`` to ``t0 + period`` (``bandwidth``, the highest
   harmonic, may limit the step) and returns a :class:`Propagation` holding
   ``Phi(t0 + period)``, the number of ``A(t)`` evaluations, the steps and
   the wall time.
3. ``comparison()`` returns the same method with other settings, whose answer
   differs from this one's by an amount that measures this one's error, and
   ``error_factor(other)`` is the number that turns that difference into an
   error estimate for this one; ``settings()`` returns the settings as a
   dict for the result's ``info``.
4. It never inverts a Fourier series: ``A`` is a
   :class:`~floquet_ref.state_matrix.StateMatrix`, which solves with
   ``M(t)`` itself.

:data:`INTEGRATORS` maps method names to the classes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.integrate import solve_ivp

from hill.system import PeriodicSystem

from .state_matrix import StateMatrix

__all__ = ["Propagation", "Dop853", "GaussLegendre", "INTEGRATORS"]

#: Smallest rtol solve_ivp accepts without clipping it (100 machine epsilons,
#: the floor scipy.integrate's RK solvers enforce with a warning).
MIN_RTOL = 100 * np.finfo(float).eps

#: The DOP853 comparison run uses an rtol and atol this many times looser.
#: Two decades keep the comparison run's error well above rounding yet in
#: the asymptotic regime of the error controller.
DOP853_COMPARISON_LOOSENING = 100.0

#: The comparison run's rtol is never looser than this (a 100x tighter run
#: is used instead).  Looser than about 1e-6 the step count of DOP853 on an
#: O(1) problem is set by the step limit and the starting step rather than by
#: the tolerance, so the error no longer scales with rtol (seen when
#: calibrating against 6400-step Gauss references: a 1e-4 run is hardly less
#: accurate than a 1e-6 one).
DOP853_MAX_COMPARISON_RTOL = 1e-6

#: Safety factor on tolerance proportionality.  DOP853's global error is
#: roughly proportional to the tolerance (Hairer, Norsett and Wanner, Solving
#: ODEs I, Sec. II.4 and II.10); proportionality is only approximate, so the
#: difference is scaled by ``safety * rtol / rtol_comparison`` with safety 10
#: (assume the error falls by at least 10x when the tolerance falls by 100x).
DOP853_PROPORTIONALITY_SAFETY = 10.0

#: DOP853 takes at least this many steps per period of the highest harmonic,
#: so that the error controller samples every coefficient oscillation
#: (4 points per period is twice the Nyquist rate).
DOP853_MIN_STEPS_PER_HARMONIC = 4

#: Default steps per period of the Gauss scheme (at least): 200 steps of a
#: 4th-order scheme give errors near 1e-9 relative for an O(1) system.
GAUSS_DEFAULT_STEPS = 200

#: The default number of Gauss steps is also at least this many per period of
#: the highest harmonic, so a many-harmonic system is resolved.
GAUSS_STEPS_PER_HARMONIC = 32

#: Order of the two-stage Gauss-Legendre method (2s for s stages).
GAUSS_ORDER = 4

_SQRT3 = np.sqrt(3.0)
#: Butcher tableau of the two-stage Gauss-Legendre collocation method.
_GAUSS_C = np.array([0.5 - _SQRT3 / 6, 0.5 + _SQRT3 / 6])
_GAUSS_A = np.array([[0.25, 0.25 - _SQRT3 / 6], [0.25 + _SQRT3 / 6, 0.25]])
_GAUSS_B = np.array([0.5, 0.5])


@dataclass(frozen=True)
class Propagation:
    """The outcome of integrating ``Phi' = A Phi`` over one period.

    Attributes
    ----------
    matrix : ndarray, shape (d, d)
        ``Phi(t0 + period)`` with ``Phi(t0) = I``.
    nfev : int
        Number of ``A(t)`` evaluations.
    steps : int
        Number of time steps taken.
    elapsed : float
        Wall time in seconds.
    """

    matrix: np.ndarray
    nfev: int
    steps: int
    elapsed: float


@dataclass(frozen=True)
class Dop853:
    """Adaptive 8th-order Dormand-Prince (scipy's ``solve_ivp``, ``"DOP853"``).

    The ``d x d`` matrix equation is integrated as one vector system of size
    ``d^2``, in complex arithmetic when the system is complex.

    Attributes
    ----------
    rtol, atol : float
        Tolerances handed to ``solve_ivp``.
    """

    rtol: float
    atol: float
    name: ClassVar[str] = "dop853"

    @classmethod
    def from_options(cls, system: PeriodicSystem, rtol: float, atol: float, steps) -> "Dop853":
        """Build from the front end's options (``steps`` is not used).

        Parameters
        ----------
        system : hill.PeriodicSystem
            The system (not used).
        rtol, atol : float
            Tolerances, already validated as positive.
        steps : int or None
            Ignored.

        Returns
        -------
        Dop853

        Raises
        ------
        ValueError
            If ``rtol`` is below :data:`MIN_RTOL`.
        """
        if rtol < MIN_RTOL:
            raise ValueError(
                f"rtol={rtol:g} is below {MIN_RTOL:.3g} (100 machine epsilons), "
                "the smallest tolerance solve_ivp honours"
            )
        return cls(float(rtol), float(atol))

    def propagate(self, A: StateMatrix, t0: float, period: float, bandwidth: int = 0) -> Propagation:
        """Integrate over one period.

        Parameters
        ----------
        A : StateMatrix
            The state matrix.
        t0 : float
            Start time.
        period : float
            Length of the interval.
        bandwidth : int
            Highest harmonic of the coefficients (limits the step size).

        Returns
        -------
        Propagation

        Raises
        ------
        RuntimeError
            If ``solve_ivp`` fails.
        """
        d = A.dim
        start = time.perf_counter()

        def rhs(t, y):
            return (A(t) @ y.reshape(d, d)).reshape(-1)

        max_step = period / (DOP853_MIN_STEPS_PER_HARMONIC * max(1, bandwidth))
        sol = solve_ivp(
            rhs,
            (t0, t0 + period),
            np.eye(d, dtype=A.dtype).reshape(-1),
            method="DOP853",
            rtol=self.rtol,
            atol=self.atol,
            max_step=max_step,
        )
        if not sol.success:
            raise RuntimeError(f"DOP853 integration of the monodromy failed: {sol.message}")
        matrix = sol.y[:, -1].reshape(d, d)
        steps = sol.t.size - 1  # accepted steps
        return Propagation(matrix, int(sol.nfev), steps, time.perf_counter() - start)

    def comparison(self) -> "Dop853":
        """The same integrator at other tolerances, for the error estimate.

        Normally rtol and atol :data:`DOP853_COMPARISON_LOOSENING` times
        looser; if that would pass :data:`DOP853_MAX_COMPARISON_RTOL` (a loose
        main run), that many times tighter instead.

        Returns
        -------
        Dop853
        """
        factor = DOP853_COMPARISON_LOOSENING
        if self.rtol * factor > DOP853_MAX_COMPARISON_RTOL:
            factor = 1.0 / factor
        return Dop853(self.rtol * factor, self.atol * factor)

    def error_factor(self, other: "Dop853") -> float:
        """Factor turning ``|self - other|`` into an error estimate for ``self``.

        Against a looser run: ``safety * rtol / rtol_other`` (the global error
        taken proportional to the tolerance, with the safety factor
        :data:`DOP853_PROPORTIONALITY_SAFETY`).  Against a tighter run the
        difference is itself the estimate (factor 1).

        Parameters
        ----------
        other : Dop853
            The comparison run's integrator.

        Returns
        -------
        float
        """
        if other.rtol <= self.rtol:
            return 1.0
        return min(1.0, DOP853_PROPORTIONALITY_SAFETY * self.rtol / other.rtol)

    def settings(self) -> dict:
        """The settings, for a result's ``info``.

        Returns
        -------
        dict
        """
        return {"rtol": self.rtol, "atol": self.atol}


@dataclass(frozen=True)
class GaussLegendre:
    """Fixed-step two-stage Gauss-Legendre collocation (order 4).

    For the linear equation each step is the exact linear map
    ``Phi_{k+1} = S_k Phi_k``; the stage equations are solved for all steps
    at once and the step maps are multiplied in a balanced tree.  The method
    is symmetric and symplectic, so the multipliers of a Hamiltonian system
    stay on the unit circle and its error expands in even powers of the step.

    Attributes
    ----------
    steps : int
        Steps per period.
    """

    steps: int
    name: ClassVar[str] = "gauss"

    @classmethod
    def from_options(cls, system: PeriodicSystem, rtol, atol, steps) -> "GaussLegendre":
        """Build from the front end's options (``rtol`` and ``atol`` are not used).

        Parameters
        ----------
        system : hill.PeriodicSystem
            The system; its bandwidth sets the default number of steps.
        rtol, atol : float
            Ignored.
        steps : int or None
            Steps per period, already validated; None for the default
            ``max(GAUSS_DEFAULT_STEPS, GAUSS_STEPS_PER_HARMONIC * bandwidth)``.

        Returns
        -------
        GaussLegendre
        """
        if steps is None:
            steps = max(GAUSS_DEFAULT_STEPS, GAUSS_STEPS_PER_HARMONIC * system.bandwidth)
        return cls(int(steps))

    def propagate(self, A: StateMatrix, t0: float, period: float, bandwidth: int = 0) -> Propagation:
        """Integrate over one period.

        Parameters
        ----------
        A : StateMatrix
            The state matrix.
        t0 : float
            Start time.
        period : float
            Length of the interval.
        bandwidth : int
            Not used (the step count is fixed).

        Returns
        -------
        Propagation
        """
        start = time.perf_counter()
        d, N = A.dim, self.steps
        h = period / N
        left = t0 + h * np.arange(N)
        nodes = (left[:, None] + h * _GAUSS_C[None, :]).reshape(-1)
        As = A.many(nodes).reshape(N, 2, d, d)
        # Stage equations for Phi_k = I:  K_i = A_i (I + h sum_j a_ij K_j).
        lhs = np.zeros((N, 2 * d, 2 * d), dtype=As.dtype)
        eye = np.eye(d)
        for i in range(2):
            for j in range(2):
                block = -h * _GAUSS_A[i, j] * As[:, i]
                if i == j:
                    block = block + eye
                lhs[:, i * d : (i + 1) * d, j * d : (j + 1) * d] = block
        stages = np.linalg.solve(lhs, As.reshape(N, 2 * d, d)).reshape(N, 2, d, d)
        maps = eye + h * np.einsum("i,kiab->kab", _GAUSS_B, stages)
        matrix = _ordered_product(maps)
        return Propagation(matrix, 2 * N, N, time.perf_counter() - start)

    def comparison(self) -> "GaussLegendre":
        """The same scheme with half the steps (twice the steps if ``steps == 1``).

        Returns
        -------
        GaussLegendre
        """
        return GaussLegendre(self.steps // 2 if self.steps >= 2 else 2 * self.steps)

    def error_factor(self, other: "GaussLegendre") -> float:
        """Richardson factor turning ``|self - other|`` into ``self``'s error.

        With error ``C N^-4``, ``|E(N)| = |diff| / |(N/N')^4 - 1|``; 1/15 for
        ``N' = N/2``.

        Parameters
        ----------
        other : GaussLegendre
            The comparison run's integrator.

        Returns
        -------
        float
        """
        return 1.0 / abs((self.steps / other.steps) ** GAUSS_ORDER - 1.0)

    def settings(self) -> dict:
        """The settings, for a result's ``info``.

        Returns
        -------
        dict
        """
        return {"steps": self.steps}


def _ordered_product(maps: np.ndarray) -> np.ndarray:
    """``maps[N-1] @ ... @ maps[1] @ maps[0]``, by pairwise (tree) reduction."""
    while maps.shape[0] > 1:
        if maps.shape[0] % 2:
            maps = np.concatenate([maps, np.eye(maps.shape[1], dtype=maps.dtype)[None]])
        maps = maps[1::2] @ maps[0::2]
    return maps[0]


#: Method name to integrator class.
INTEGRATORS = {cls.name: cls for cls in (Dop853, GaussLegendre)}
