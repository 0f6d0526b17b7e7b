"""Reference systems with published or exact answers, for tests, benchmarks and notebooks."""

from __future__ import annotations

import numpy as np

from .system import PeriodicSystem

__all__ = ["mathieu", "meissner", "random_system"]


def mathieu(a: float, q: float) -> PeriodicSystem:
    """Mathieu's equation ``x'' + (a - 2 q cos 2t) x = 0`` (omega = 2).

    Its transition curves are ``scipy.special.mathieu_a`` and ``mathieu_b``.

    Parameters
    ----------
    a, q : float
        The Ince-Strutt chart's parameters.

    Returns
    -------
    PeriodicSystem
    """
    return PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])})


def meissner(kbar: float, dk: float, harmonics: int, omega: float = 1.0) -> PeriodicSystem:
    """Square-wave stiffness ``x'' + (kbar + dk sgn(cos omega t)) x = 0``, truncated.

    The square wave's Fourier series ``(4/pi) sum_{j odd} (-1)^((j-1)/2)
    cos(j omega t) / j`` is kept up to harmonic ``harmonics``; the exact
    monodromy of the untruncated equation is a product of 2x2 matrices.

    Parameters
    ----------
    kbar, dk : float
        Mean stiffness and jump half-height.
    harmonics : int
        Highest odd harmonic kept.
    omega : float, optional
        Frequency of the square wave.

    Returns
    -------
    PeriodicSystem
    """
    K = {0: [[kbar]]}
    for j in range(1, harmonics + 1, 2):
        K[j] = ([[dk * 4.0 / np.pi * (-1) ** ((j - 1) // 2) / j]], [[0.0]])
    return PeriodicSystem.from_fourier(omega, M=[[1.0]], K=K)


def random_system(rng, n, *, omega=2.0, depth=0.03, freq=(1.0, 4.0), vary_mass=True) -> PeriodicSystem:
    """A random, well-conditioned second-order system with periodic M, C and K.

    Natural frequencies are uniform in ``freq`` with 1% modal damping
    (``C0 = 0.02 Q diag(w) Q^T``); each coefficient gets a first harmonic whose
    cosine and sine matrices have 2-norm ``depth`` times that of the mean
    term.

    Parameters
    ----------
    rng : numpy.random.Generator
    n : int
        Degrees of freedom.
    omega : float, optional
        Coefficient frequency.
    depth : float, optional
        Relative modulation depth.
    freq : (float, float), optional
        Range of the natural frequencies.
    vary_mass : bool, optional
        Whether M varies in time too.

    Returns
    -------
    PeriodicSystem
    """
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w = rng.uniform(*freq, n)
    K0 = Q @ np.diag(w**2) @ Q.T
    C0 = 0.02 * Q @ np.diag(w) @ Q.T
    M0 = np.eye(n)

    def mod(X0):
        R = rng.standard_normal((n, n))
        return depth * np.linalg.norm(X0, 2) * R / np.linalg.norm(R, 2)

    M = {0: M0, 1: (mod(M0), mod(M0))} if vary_mass else {0: M0}
    return PeriodicSystem.from_fourier(
        omega, M=M, C={0: C0, 1: (mod(C0), mod(C0))}, K={0: K0, 1: (mod(K0), mod(K0))}
    )
