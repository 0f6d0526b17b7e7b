"""Fast evaluation of the first-order state matrix ``A(t)`` of a periodic system.

The integrators call ``A(t)`` thousands of times, so the Fourier arrays of the
:class:`hill.PeriodicSystem` are rearranged once, here, into flat arrays that
one matrix product per call turns into ``A(t)``:

* a real coefficient is stored as its mean and its cosine and sine amplitudes
  (``X(t) = X0 + sum_k Xc_k cos(k omega t) + Xs_k sin(k omega t)``), so a
  real system is integrated in real arithmetic;
* a complex coefficient keeps its exponential coefficients ``X_h``;
* a second-order system with a constant mass matrix ``M`` is turned into the
  Fourier series of ``A(t)`` itself (``M^-1 K(t)`` has the Fourier
  coefficients ``M^-1 K_h``), so it costs no more than a first-order one;
* with a time-varying ``M(t)`` the series of ``M``, ``C`` and ``K`` are
  evaluated at ``t`` and ``M(t) [A21 A22] = -[K(t) C(t)]`` is solved at every
  evaluation.  A Fourier series of ``M`` is never inverted.
"""

from __future__ import annotations

import numpy as np

from hill.system import PeriodicSystem

__all__ = ["FourierSeries", "StateMatrix"]


class FourierSeries:
    """A square-matrix Fourier series prepared for fast evaluation.

    Parameters
    ----------
    coef : ndarray, shape (2H+1, n, n)
        Complex exponential coefficients, index ``h + H`` holding harmonic
        ``h`` (the layout of :attr:`hill.PeriodicSystem.coefficients`).
    omega : float
        Fundamental angular frequency.
    real : bool
        Evaluate as a real series (``X_{-h} = conj(X_h)`` is assumed, as
        checked by :attr:`hill.PeriodicSystem.is_real`).
    """

    def __init__(self, coef: np.ndarray, omega: float, real: bool):
        coef = np.asarray(coef)
        H = (coef.shape[0] - 1) // 2
        n = coef.shape[1]
        self.shape = (n, n)
        self.real = bool(real)
        self.dtype = np.dtype(float if self.real else complex)
        if self.real:
            positive = coef[H + 1 :].reshape(H, n * n)
            self._mean = coef[H].real.reshape(n * n).copy()
            self._freqs = omega * np.arange(1, H + 1)
            self._cos = 2.0 * positive.real
            self._sin = -2.0 * positive.imag
        else:
            self._mean = coef[H].reshape(n * n).astype(complex)
            self._freqs = omega * np.arange(-H, H + 1)
            self._exp = coef.reshape(2 * H + 1, n * n).astype(complex)
        self._constant = H == 0

    def __call__(self, t: float) -> np.ndarray:
        """The matrix at one time.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        ndarray, shape (n, n)
            Real when the series is real.
        """
        if self._constant:
            return self._mean.reshape(self.shape)
        theta = self._freqs * t
        if self.real:
            flat = self._mean + np.cos(theta) @ self._cos + np.sin(theta) @ self._sin
        else:
            flat = np.exp(1j * theta) @ self._exp
        return flat.reshape(self.shape)

    def many(self, ts) -> np.ndarray:
        """The matrix at many times at once.

        Parameters
        ----------
        ts : array_like, shape (m,)
            Times.

        Returns
        -------
        ndarray, shape (m, n, n)
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        if self._constant:
            return np.broadcast_to(self._mean, (ts.size, self._mean.size)).reshape(
                (ts.size,) + self.shape
            ).copy()
        theta = np.outer(ts, self._freqs)
        if self.real:
            flat = self._mean + np.cos(theta) @ self._cos + np.sin(theta) @ self._sin
        else:
            flat = np.exp(1j * theta) @ self._exp
        return flat.reshape((ts.size,) + self.shape)


class StateMatrix:
    """``A(t)`` of a :class:`hill.PeriodicSystem`, for ``x' = A(t) x``.

    For a second-order system the state is ``x = [q, q']`` and
    ``A = [[0, I], [-M^-1 K, -M^-1 C]]``.

    Parameters
    ----------
    system : hill.PeriodicSystem
        The system; its Fourier arrays are read once, here.

    Attributes
    ----------
    dim : int
        State dimension.
    dtype : numpy.dtype
        ``float64`` for a real system, ``complex128`` otherwise.
    """

    def __init__(self, system: PeriodicSystem):
        real = system.is_real
        self.dim = system.state_dim
        self.dtype = np.dtype(float if real else complex)
        self._n = system.n
        self._varying_mass = False
        if system.order == 1:
            coef = system.fourier("A")
        elif system.mass_is_constant:
            coef = self._companion_coefficients(system)
        else:
            self._varying_mass = True
            self._M = FourierSeries(system.fourier("M"), system.omega, real)
            self._C = FourierSeries(system.fourier("C"), system.omega, real)
            self._K = FourierSeries(system.fourier("K"), system.omega, real)
            self._template = np.zeros((self.dim, self.dim), dtype=self.dtype)
            self._template[: self._n, self._n :] = np.eye(self._n)
            return
        self._A = FourierSeries(coef, system.omega, real)

    @staticmethod
    def _companion_coefficients(system: PeriodicSystem) -> np.ndarray:
        """Fourier coefficients of ``A(t)`` for a constant mass matrix."""
        n = system.n
        H = max(system.bandwidth_of("C"), system.bandwidth_of("K"))
        M0 = system.fourier("M")[0]
        Cc = system.fourier("C", H)
        Kc = system.fourier("K", H)
        coef = np.zeros((2 * H + 1, 2 * n, 2 * n), dtype=complex)
        coef[H, :n, n:] = np.eye(n)
        # Solve M0 X_h = K_h for every harmonic at once (n x (2H+1)n right side).
        rhs = np.concatenate([Kc, Cc], axis=2)  # (2H+1, n, 2n)
        sol = np.linalg.solve(M0, rhs.transpose(1, 0, 2).reshape(n, -1))
        coef[:, n:, :] = -sol.reshape(n, 2 * H + 1, 2 * n).transpose(1, 0, 2)
        return coef

    def __call__(self, t: float) -> np.ndarray:
        """``A(t)``.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        ndarray, shape (dim, dim)
        """
        if not self._varying_mass:
            return self._A(t)
        n = self._n
        A = self._template.copy()
        rhs = np.concatenate([self._K(t), self._C(t)], axis=1)
        A[n:, :] = -np.linalg.solve(self._M(t), rhs)
        return A

    def many(self, ts) -> np.ndarray:
        """``A(t)`` at many times at once.

        Parameters
        ----------
        ts : array_like, shape (m,)
            Times.

        Returns
        -------
        ndarray, shape (m, dim, dim)
        """
        if not self._varying_mass:
            return self._A.many(ts)
        n = self._n
        ts = np.asarray(ts, dtype=float).reshape(-1)
        A = np.zeros((ts.size, 2 * n, 2 * n), dtype=self.dtype)
        A[:, :n, n:] = np.eye(n)
        rhs = np.concatenate([self._K.many(ts), self._C.many(ts)], axis=2)
        A[:, n:, :] = -np.linalg.solve(self._M.many(ts), rhs)
        return A
