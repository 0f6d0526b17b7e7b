"""Single-threaded BLAS for the small dense problems of Hill's method.

A Hill matrix of a few hundred rows is too small to gain from a
multithreaded BLAS, and on a machine whose cores are shared (parallel
sweeps, other processes) OpenBLAS's spinning threads make it many times
slower: measured here on a 2-core machine under load, a 162 x 162 ``eig``
took 138 ms with the default two threads and 32 ms with one.  Below
:data:`SINGLE_THREAD_MAX_SIZE` rows the eigensolves therefore run with one
BLAS thread, through ``threadpoolctl`` (the reason it is a dependency).
"""

from __future__ import annotations

import contextlib

#: Matrices with fewer rows than this are factorised with one BLAS thread.
#: Past ~1000 rows the O(n^3) work is large enough for threads to pay off.
SINGLE_THREAD_MAX_SIZE = 1000

_controller = None


def _get_controller():
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


def blas_thread_limit() -> int:
    """Threads BLAS may use in this process now (1 inside :func:`blas_threads_for` or a sweep's worker).

    Returns
    -------
    int
    """
    return max((lib.num_threads or 1 for lib in _get_controller().select(user_api="blas").lib_controllers),
               default=1)


def blas_threads_for(size: int):
    """Context limiting BLAS to one thread when ``size`` is small.

    Parameters
    ----------
    size : int
        Rows of the matrix about to be factorised.

    Returns
    -------
    context manager
    """
    if size >= SINGLE_THREAD_MAX_SIZE:
        return contextlib.nullcontext()
    return _get_controller().limit(limits=1, user_api="blas")
