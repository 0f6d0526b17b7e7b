"""Reference systems for the tests, built from published formulas."""

import numpy as np

import hill


def mathieu(a: float, q: float) -> hill.PeriodicSystem:
    """x'' + (a - 2 q cos 2t) x = 0 (coefficient period pi, omega = 2)."""
    return hill.PeriodicSystem.from_fourier(
        2.0, M=[[1.0]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])}
    )


def random_system(rng, n, *, omega=2.0, depth=0.03, freq=(1.0, 4.0), vary_mass=True):
    """Random well-conditioned second-order system with periodic M, C, K.

    Natural frequencies uniform in ``freq``; each harmonic term has norm
    ``depth`` times the norm of the mean term (a modulation of ``depth``).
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
    return hill.PeriodicSystem.from_fourier(
        omega, M=M, C={0: C0, 1: (mod(C0), mod(C0))}, K={0: K0, 1: (mod(K0), mod(K0))}
    )


def wrapped_error(a, b, omega):
    """Largest distance between two exponent sets (matched, Im modulo omega)."""
    from scipy.optimize import linear_sum_assignment

    a = np.asarray(a)[:, None]
    b = np.asarray(b)[None, :]
    d = a - b
    im = d.imag - omega * np.round(d.imag / omega)
    cost = np.hypot(d.real, im)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())
