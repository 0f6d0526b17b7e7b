"""The cos/sin (real) basis transforms of the Hill matrix against the dense unitary ``T``."""

import numpy as np
import pytest

from hill.hill_matrix import _exponential_rows, _real_cols, _real_rows


def _real_basis_transform(N: int) -> np.ndarray:
    """The definition: unitary ``T`` with exponential coordinates (``k = -N..N``)
    = ``T`` @ real ones ``[k=0, c_1, s_1, c_2, s_2, ...]``, where
    ``exp(i k w t) = (cos k w t + i sin k w t)``, so ``Y_{+-k} = (c_k -+ i s_k) / sqrt 2``."""
    K = 2 * N + 1
    T = np.zeros((K, K), dtype=complex)
    T[N, 0] = 1.0
    r = 1.0 / np.sqrt(2.0)
    for k in range(1, N + 1):
        T[N + k, 2 * k - 1] = r
        T[N - k, 2 * k - 1] = r
        T[N + k, 2 * k] = -1j * r
        T[N - k, 2 * k] = 1j * r
    return T


@pytest.mark.parametrize("N, s", [(1, 1), (3, 2), (5, 4)])
def test_fast_transforms_equal_the_kronecker_products(N, s):
    # _real_basis_transform (above) is the definition: exponential = T @ real.  The
    # fast transforms must equal the dense products with T (x) I_s to
    # rounding (entries O(1), so 1e-14 absolute).
    rng = np.random.default_rng(N * 10 + s)
    K = 2 * N + 1
    T = np.kron(_real_basis_transform(N), np.eye(s))
    X = rng.standard_normal((K * s, K * s)) + 1j * rng.standard_normal((K * s, K * s))
    Y = rng.standard_normal((K * s, 3)) + 1j * rng.standard_normal((K * s, 3))
    assert np.allclose(T.conj().T @ T, np.eye(K * s), atol=1e-14)  # unitary
    assert np.abs(_real_rows(X, N, s) - T.conj().T @ X).max() < 1e-14
    assert np.abs(_real_cols(X, N, s) - X @ T).max() < 1e-14
    assert np.abs(_exponential_rows(Y, N, s) - T @ Y).max() < 1e-14


def test_real_signal_has_real_coordinates():
    # Y_{-k} = conj(Y_k) (a real periodic signal) maps to real cos/sin
    # coordinates: the property the real-basis eigensolver relies on.
    N, s = 4, 3
    rng = np.random.default_rng(0)
    half = rng.standard_normal((N, s)) + 1j * rng.standard_normal((N, s))
    Y = np.concatenate([np.conj(half[::-1]), rng.standard_normal((1, s)), half]).reshape(-1, 1)
    assert np.abs(_real_rows(Y, N, s).imag).max() < 1e-15
