"""Parallel, chunked and resumable evaluation of Floquet verdicts at many points.

This module is the machinery under :func:`hill.chart.stability_chart` and
:func:`hill.trace.trace_boundaries`; it knows nothing about grids or curves.
A *factory* ``factory(x, y) -> PeriodicSystem`` is evaluated at a list of
points, the points are cut into chunks, the chunks are submitted to any
:class:`concurrent.futures.Executor`, and each finished chunk can be written
to a cache directory atomically, so that a killed sweep resumes where it
stopped.

Every point yields one :data:`RECORD_FIELDS` record.  A point whose system
cannot be built, whose solver raises, or whose result misses the requested
tolerance is *failed*: its reason is kept, and it is never stable.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import pickle
import sys
import tempfile
import time
import warnings
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .result import STABILITY_TOL, ConvergenceWarning

__all__ = [
    "ANALYZERS",
    "CROSSINGS",
    "FAILED",
    "RECORD_FIELDS",
    "SerialExecutor",
    "evaluate_point",
    "run_points",
    "limit_blas_threads",
    "WarmStarts",
]

#: Crossing names, indexed by the integer code stored in charts.
CROSSINGS = ("+1", "-1", "complex")

#: Crossing code of a failed point.
FAILED = -1

#: Fields of one point record, in the order of the arrays returned by
#: :func:`run_points`.
RECORD_FIELDS = ("growth", "stable", "crossing", "theta", "error", "harmonics", "seconds", "failed")

#: Longest failure reason kept (characters); longer ones are cut.
MAX_REASON = 300

#: Below this many points a sweep runs in the calling process: starting
#: worker processes costs more than it saves.
MIN_POINTS_FOR_POOL = 8

#: Target number of chunks of a sweep (more chunks: finer resume and better
#: load balance; fewer: less overhead per chunk): 8 per worker on an
#: 8-core machine, independent of the worker count so that the chunking,
#: and with it a resumable cache and every warm start inside a chunk, is
#: the same on any machine.
TARGET_CHUNKS = 64

#: Largest chunk, in points, so that a killed sweep loses little work.
MAX_CHUNK = 64

#: Seconds a sweep must have run before the progress reporter starts writing.
PROGRESS_DELAY = 2.0

#: Seconds between two progress lines.
PROGRESS_INTERVAL = 0.5

#: Version of the cache layout; a cache written by another layout is refused.
CACHE_VERSION = 2


# ----------------------------------------------------------------- analyzers
def _analyze_hill(system, tol: float, options: dict):
    from .solver import analyze

    return analyze(system, tol=tol, **options)


def _analyze_monodromy(system, tol: float, options: dict):
    import floquet_ref

    return floquet_ref.analyze(system, tol=tol, **options)


#: Floquet method name to ``analyzer(system, tol, options) -> FloquetResult``.
ANALYZERS: dict[str, Callable] = {"hill": _analyze_hill, "monodromy": _analyze_monodromy}


def check_method(method: str) -> str:
    """Validate a method name against :data:`ANALYZERS`."""
    if method not in ANALYZERS:
        raise ValueError(f"method must be one of {sorted(ANALYZERS)}, got {method!r}")
    return method


def evaluate_point(factory, x: float, y: float, method: str = "hill", tol: float = 1e-8,
                   options: dict | None = None):
    """Evaluate one point and never raise.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> hill.PeriodicSystem``.
    x, y : float
        The point.
    method : {"hill", "monodromy"}
        Floquet method (see :data:`ANALYZERS`).
    tol : float
        Requested accuracy of the exponents.
    options : dict, optional
        Further keyword arguments of the analyzer.

    Returns
    -------
    record : tuple
        ``(growth, stable, crossing, theta, error, harmonics, seconds,
        failed)`` as in :data:`RECORD_FIELDS`; ``crossing`` is an index into
        :data:`CROSSINGS` or :data:`FAILED`; ``harmonics`` is -1 for the
        time-domain method.
    reason : str
        Empty for a good point, otherwise why it failed.
    result : hill.FloquetResult or None
        The full result (None if none was produced).
    """
    t0 = time.perf_counter()
    result = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            system = factory(x, y)
            result = ANALYZERS[method](system, tol, options or {})
        not_converged = [w for w in caught if issubclass(w.category, ConvergenceWarning)]
        for w in caught:
            if not issubclass(w.category, ConvergenceWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        reason = ""
        if not_converged or not result.converged:
            reason = (
                str(not_converged[0].message) if not_converged
                else f"error estimate {result.error_estimate:.2e} above tol {tol:.1e}"
            )
    except Exception as exc:  # a failed point must never abort the sweep
        reason = f"{type(exc).__name__}: {exc}"
    return _record(result, reason, time.perf_counter() - t0)


def _record(result, reason: str, seconds: float):
    """The ``(record, reason, result)`` triple of :func:`evaluate_point` for a result (or None) and its reason."""
    if result is None:
        return (np.nan, False, FAILED, np.nan, np.nan, -1, seconds, True), reason[:MAX_REASON], None
    failed = bool(reason)
    growth = result.growth_rate
    stable = bool(not failed and growth <= STABILITY_TOL * result.omega)
    crossing = FAILED if failed else CROSSINGS.index(result.crossing)
    harmonics = -1 if result.harmonics is None else int(result.harmonics)
    record = (growth, stable, crossing, result.theta, result.error_estimate, harmonics, seconds, failed)
    return record, reason[:MAX_REASON], result


# ------------------------------------------------------------ BLAS threads
_BLAS_LIMITED = False


def limit_blas_threads(n: int = 1) -> bool:
    """Limit every loaded BLAS library of this process to ``n`` threads, once.

    Environment variables such as ``OPENBLAS_NUM_THREADS`` are read only when
    the library loads, which in a worker process has already happened (numpy
    is imported by the parent, or by unpickling the task); ``threadpoolctl``
    sets the running libraries instead.  Each worker of a parallel sweep uses
    one thread, so the workers do not oversubscribe the cores.

    Parameters
    ----------
    n : int
        Threads per BLAS call.

    Returns
    -------
    bool
        Whether a BLAS library was found and limited (also True if this
        process was limited before).
    """
    global _BLAS_LIMITED
    if _BLAS_LIMITED:
        return True
    from threadpoolctl import threadpool_limits

    import scipy.linalg  # noqa: F401  (load scipy's BLAS too before limiting)

    limits = threadpool_limits(limits=n, user_api="blas")
    _BLAS_LIMITED = bool(limits.get_original_num_threads())
    return _BLAS_LIMITED


# ---------------------------------------------------------------- executors
class SerialExecutor(Executor):
    """An :class:`~concurrent.futures.Executor` that runs each task at once, in-process.

    Useful for debugging, for tests, and for factories that cannot be
    pickled.
    """

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Run ``fn(*args, **kwargs)`` now and return its finished future.

        Parameters
        ----------
        fn : callable
            The task.
        *args, **kwargs
            Its arguments.

        Returns
        -------
        concurrent.futures.Future
            Done, holding the result or the exception raised.
        """
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, like any executor
            future.set_exception(exc)
        return future


def default_workers() -> int:
    """Number of worker processes of the default executor: all local cores."""
    return os.cpu_count() or 1


class WarmStarts:
    """Results of evaluated points, to warm-start a new point from the nearest one.

    Parameters
    ----------
    method : str
        Floquet method; only Hill results carry start data.
    options : dict
        Analyzer options; a fixed ``harmonics`` or an explicit ``guess``
        turns warm starts off.
    scale : (float, float), optional
        Axis units for the distance (``|dx| / sx + |dy| / sy``).
    """

    def __init__(self, method: str, options: dict, scale=(1.0, 1.0)):
        self.enabled = method == "hill" and "harmonics" not in options and "guess" not in options
        self.scale = np.asarray(scale, float)
        self._points: list = []
        self._results: list = []

    def add(self, point, result) -> None:
        """Keep ``result`` (a converged result of ``point``) as a start.

        Parameters
        ----------
        point : (float, float)
        result : hill.FloquetResult
        """
        if self.enabled:
            self._points.append(np.asarray(point, float) / self.scale)
            self._results.append(result)

    def options(self, options: dict, point) -> dict:
        """``options`` with ``guess`` the result of the nearest kept point (if any).

        Parameters
        ----------
        options : dict
            Analyzer options of the new evaluation.
        point : (float, float)
            Where it is.

        Returns
        -------
        dict
        """
        if not (self.enabled and self._points):
            return options
        d = np.abs(np.asarray(self._points) - np.asarray(point, float) / self.scale).sum(axis=1)
        return {**options, "guess": self._results[int(np.argmin(d))]}


def _die_with_parent() -> None:
    """Pool worker initializer: ask Linux to kill this worker when its parent dies.

    ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: a sweep whose process is SIGKILLed
    leaves no worker behind.  A no-op where prctl is not available.
    """
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except Exception:  # not Linux: nothing to do
        return
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _run_chunk(factory, points, method, tol, options, parent_pid, keep: bool = False):
    """Worker task: evaluate a chunk of points; returns (records, reasons), and the results if ``keep``.

    With Hill's method each point is warm-started from the last converged
    point of the chunk (``analyze(..., guess=result)``): its exponents and
    eigenvectors start the structured solver.  A point's result then depends
    on its chunk's earlier points, but only within ``tol`` (every result is
    verified and meets ``tol`` by its own estimate either way), so charts of
    any chunking or worker count agree within their error estimates.
    """
    out = _run_batch(factory, points, tol, options, parent_pid) if method == "hill" else None
    if out is None:
        out = _run_chain(factory, points, None, method, tol, options, parent_pid, keep=keep)
    records, reasons = [record for record, _, _ in out], [reason for _, reason, _ in out]
    return (records, reasons, [result for _, _, result in out]) if keep else (records, reasons)


#: Options of a Hill sweep under which a chunk may be solved as one batch
#: (:func:`hill.analyze_many` takes them); any other keeps the chain.
BATCH_OPTIONS = frozenset({"max_harmonics"})


def _run_batch(factory, points, tol, options, parent_pid):
    """A chart chunk of small systems solved as one :func:`hill.analyze_many` batch, or None.

    Where every system of the chunk takes the dense path (two or three
    states, or more than one harmonic: :mod:`hill.batch`), its first point
    is analysed alone and the rest in one batch warm-started from it (its
    truncation, by the warm start's rule); per point that is about a third
    of a warm chain's time on the Mathieu grid.  None (the chunk goes to the
    chain of :func:`_run_chain`) for any other system or option, and if the
    batch raises, so that a failed point never aborts the chunk.  Each
    point's ``seconds`` is its system's construction and its share of the
    batch.
    """
    from .batch import _batchable, analyze_many
    from .solver import _unconverged_message, analyze

    if not set(options or {}) <= BATCH_OPTIONS or len(points) < 2:
        return None
    if os.getpid() != parent_pid:
        limit_blas_threads(1)
    systems, built, reasons = [], [], {}
    for i, (x, y) in enumerate(points):
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ConvergenceWarning)
                system = factory(float(x), float(y))
            for w in caught:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        except Exception as exc:  # the point fails, as in evaluate_point
            system, reasons[i] = None, f"{type(exc).__name__}: {exc}"
        if system is not None and not _batchable(system):
            return None
        systems.append(system)
        built.append(time.perf_counter() - t0)
    good = [i for i, s in enumerate(systems) if s is not None]
    results = {}
    if good:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                first = analyze(systems[good[0]], tol=tol, **options)
                rest = analyze_many([systems[i] for i in good[1:]], tol=tol,
                                    guess=[first if first.converged else None] * (len(good) - 1), **options)
        except Exception:
            return None
        results = dict(zip(good, (first,) + rest))
    out = []
    for i in range(len(points)):
        r = results.get(i)
        reason = reasons.get(i, "")
        if r is not None and not r.converged:
            reason = _unconverged_message(r)
        out.append(_record(r, reason, built[i] + (r.info["time"] if r is not None else 0.0)))
    return out


def _run_chain(factory, points, guess, method, tol, options, parent_pid, keep: bool = True):
    """Worker task: evaluate points in order, each warm-started from the last converged one.

    The first point starts from ``guess`` (a result, or None).  Returns the
    ``(record, reason, result)`` triple of :func:`evaluate_point` per point,
    with the full results if ``keep`` (a caller that keeps them: the
    tracer's probe), else None in their place (a chart's chunk, whose
    results of large models would be megabytes each).
    """
    if os.getpid() != parent_pid:
        limit_blas_threads(1)
    options = options or {}
    warm = method == "hill" and "harmonics" not in options and "guess" not in options
    out = []
    previous = guess if warm else None
    last = []  # the chain's last two converged (point, result), newest last
    for x, y in points:
        point = np.array([float(x), float(y)])
        start = _extrapolated_start(last, point) if len(last) == 2 else previous
        opts = options if start is None else {**options, "guess": start}
        record, reason, result = evaluate_point(factory, float(x), float(y), method, tol, opts)
        if warm and result is not None and result.converged:
            previous = result
            last = (last + [(point, result)])[-2:]
        out.append((record, reason, result if keep else None))
    return out


#: A chain's next point is extrapolated from its last two only when it lies
#: ahead of them on their line: the step ratio ``t`` within (0, 2], and the
#: part of the new step off that line at most this fraction of the step.
EXTRAPOLATION_OFF_LINE = 0.1

#: An exponent is extrapolated only when its change between the two results,
#: times ``max(t, 1)``, is below this fraction of its distance to the nearest
#: other start exponent: a change as large as that is a reordered or shifted
#: class, not a smooth motion.
EXTRAPOLATION_SEPARATION = 0.25


def _extrapolated_start(last, point):
    """The newest result of a chain with its start exponents moved on to ``point``.

    ``last`` holds the chain's two last converged ``(point, result)``.  Along
    a line (a chart's row, a traced curve's certified vertices) the exponents
    move smoothly: the start ``lam_1 + t (lam_1 - lam_0)``, ``t`` the ratio of
    the steps, is second-order accurate where ``lam_1`` alone is first-order,
    and saves the structured solver about one Newton step.  Each new
    exponent is matched to the nearest old one (the results sort their
    exponents, so positions move); one whose change is not small next to its
    separation from the others keeps ``lam_1``, and the eigenvectors are
    ``result_1``'s.
    The analysis verifies the result either way: a start only changes how
    fast it converges, and the result within ``tol``.
    """
    (p0, r0), (p1, r1) = last
    d0, d1 = p1 - p0, point - p1
    n0 = float(d0 @ d0)
    s0, s1 = r0.info.get("start"), r1.info.get("start")
    if not n0 > 0 or s0 is None or s1 is None or s0[0].shape != s1[0].shape:
        return r1
    t = float(d1 @ d0) / n0
    if not (0.0 < t <= 2.0 and np.linalg.norm(d1 - t * d0) <= EXTRAPOLATION_OFF_LINE * np.linalg.norm(d1)):
        return r1
    lam1, Q1 = s1
    lam0 = s0[0]
    change = lam1 - lam0[np.argmin(np.abs(lam1[:, None] - lam0[None, :]), axis=1)]  # to the nearest old one
    gaps = np.abs(lam1[:, None] - lam1[None, :])
    np.fill_diagonal(gaps, np.inf)
    smooth = np.abs(change) * max(t, 1.0) <= EXTRAPOLATION_SEPARATION * gaps.min(axis=1, initial=np.inf)
    if not smooth.any():
        return r1
    lam = lam1 + np.where(smooth, t * change, 0.0)
    return dataclasses.replace(r1, info={**r1.info, "start": (lam, Q1)})


# -------------------------------------------------------------------- cache
def sweep_key(factory, points: np.ndarray, method: str, tol: float, options: dict,
              chunk_size: int) -> str:
    """Hash identifying a sweep: factory, points, method and settings.

    Parameters
    ----------
    factory : callable
        Must be picklable (its pickle is hashed).
    points : ndarray, shape (m, 2)
    method : str
    tol : float
    options : dict
    chunk_size : int

    Returns
    -------
    str
        Hex digest.
    """
    h = hashlib.sha256()
    h.update(pickle.dumps(factory, protocol=4))
    h.update(np.ascontiguousarray(points, dtype=float).tobytes())
    h.update(json.dumps([method, repr(float(tol)), sorted((k, repr(v)) for k, v in options.items()),
                         int(chunk_size), CACHE_VERSION]).encode())
    return h.hexdigest()


def _atomic_save(path: str, **arrays) -> None:
    directory = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class CacheWarning(UserWarning):
    """A sweep cache held something it could not use; that part is recomputed."""


class ChunkCache:
    """A directory of finished chunks of one sweep, each proving what it holds.

    Every chunk file records the sweep key, its chunk index and its point
    range, and is checked against them on loading; a chunk that does not
    load (truncated, corrupted), or belongs to another sweep or another
    place in this one, is deleted and recomputed, with a
    :class:`CacheWarning` naming the file.  So is everything under a missing
    or foreign manifest: a cache can cost time, never hand back another
    sweep's numbers.  Writes are atomic (a temporary file, then a rename).

    Parameters
    ----------
    directory : str or os.PathLike
        Created if missing.
    key : str
        :func:`sweep_key` of the sweep.  One sweep at a time may use a
        directory: stale temporary files (of a killed writer) are removed on
        opening.
    """

    MANIFEST = "sweep.json"

    def __init__(self, directory, key: str):
        self.directory = os.fspath(directory)
        if os.path.exists(self.directory) and not os.path.isdir(self.directory):
            raise ValueError(f"cache {self.directory!r} is a file, not a directory")
        os.makedirs(self.directory, exist_ok=True)
        manifest = os.path.join(self.directory, self.MANIFEST)
        old = None
        if os.path.exists(manifest):
            try:
                with open(manifest) as fh:
                    old = json.load(fh)
            except (OSError, ValueError):
                old = None
        if not isinstance(old, dict) or old.get("key") != key:
            if os.path.exists(manifest) or any(n.startswith("chunk-") for n in os.listdir(self.directory)):
                what = "belongs to another sweep" if isinstance(old, dict) else "is missing or unreadable"
                warnings.warn(f"cache {manifest}: the manifest {what}; its chunks are checked one by one "
                              "and recomputed where they do not match", CacheWarning, stacklevel=3)
            fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".tmp-")
            with os.fdopen(fd, "w") as fh:
                json.dump({"key": key, "version": CACHE_VERSION}, fh)
            os.replace(tmp, manifest)
        self.key = key
        # temporary files of a writer that was killed mid-write (one sweep
        # writes to a cache at a time)
        for name in os.listdir(self.directory):
            if name.startswith(".tmp-"):
                try:
                    os.unlink(os.path.join(self.directory, name))
                except OSError:
                    pass

    def _path(self, index: int) -> str:
        return os.path.join(self.directory, f"chunk-{index:06d}.npz")

    def load(self, index: int, start: int, stop: int):
        """Records and reasons of chunk ``index`` (points ``start:stop``), or None.

        None when the chunk is not there, or is there but unusable (then it is
        deleted, with a :class:`CacheWarning`).
        """
        path = self._path(index)
        if not os.path.exists(path):
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = (str(data["key"]), int(data["index"]), int(data["start"]), int(data["stop"]))
                if meta != (self.key, index, start, stop):
                    raise _Foreign(meta)
                columns = [data[name] for name in RECORD_FIELDS]
                reasons = [str(r) for r in data["reasons"]]
            if any(len(c) != stop - start for c in columns) or len(reasons) != stop - start:
                raise ValueError("wrong length")
        except _Foreign:
            self._discard(path, "belongs to another sweep or another range of points")
            return None
        except Exception as exc:  # a damaged file: zip, CRC, EOF, missing field, ...
            self._discard(path, f"cannot be read ({type(exc).__name__})")
            return None
        records = [tuple(c[i].item() for c in columns) for i in range(len(reasons))]
        return records, reasons

    def _discard(self, path: str, why: str) -> None:
        warnings.warn(f"cache {path} {why}; recomputing it", CacheWarning, stacklevel=4)
        try:
            os.unlink(path)
        except OSError:
            pass

    def store(self, index: int, start: int, stop: int, records, reasons) -> None:
        """Write chunk ``index`` (points ``start:stop``) atomically, with its key and range."""
        columns = _columns(records)
        _atomic_save(self._path(index), reasons=np.array(reasons, dtype=str), key=np.array(self.key),
                     index=np.array(index), start=np.array(start), stop=np.array(stop), **columns)


class _Foreign(Exception):
    """A chunk file of another sweep or range."""


_DTYPES = dict(growth=float, stable=bool, crossing=np.int8, theta=float, error=float,
               harmonics=np.int32, seconds=float, failed=bool)


def _columns(records) -> dict[str, np.ndarray]:
    return {name: np.array([r[i] for r in records], dtype=_DTYPES[name])
            for i, name in enumerate(RECORD_FIELDS)}


# ----------------------------------------------------------------- progress
class Progress:
    """A one-line progress reporter on stderr, silent for short sweeps.

    Parameters
    ----------
    total : int
        Number of points.
    label : str
        Prefix of the line.
    enabled : bool
        False: never write.
    stream : file, optional
        Default ``sys.stderr``.
    """

    def __init__(self, total: int, label: str = "sweep", enabled: bool = True, stream=None):
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream or sys.stderr
        self.done = 0
        self.start = time.perf_counter()
        self._last = -np.inf
        self._written = False

    def update(self, n: int) -> None:
        """Count ``n`` more finished points and maybe write a line."""
        self.done += n
        now = time.perf_counter()
        elapsed = now - self.start
        if not self.enabled or elapsed < PROGRESS_DELAY or now - self._last < PROGRESS_INTERVAL:
            return
        self._last = now
        frac = self.done / max(self.total, 1)
        left = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        self.stream.write(
            f"\r{self.label}: {self.done}/{self.total} points ({100 * frac:.0f}%), "
            f"{elapsed:.0f} s elapsed, ~{left:.0f} s left   "
        )
        self.stream.flush()
        self._written = True

    def close(self) -> None:
        """Finish the line, if one was written."""
        if self._written:
            self.stream.write(f"\r{self.label}: {self.done}/{self.total} points, "
                              f"{time.perf_counter() - self.start:.1f} s{' ' * 20}\n")
            self.stream.flush()


# -------------------------------------------------------------------- sweep
@dataclass(frozen=True)
class SweepOutcome:
    """Records of every point of a sweep, in input order.

    Attributes
    ----------
    columns : dict of str to ndarray, shape (m,)
        One array per name of :data:`RECORD_FIELDS`.
    reasons : list of str
        Failure reason per point ("" if good).
    timings : dict
        ``wall`` (s), ``evaluation`` (s summed over points, including cached
        ones), ``workers``, ``chunks``, ``chunks_from_cache``, ``chunk_size``.
    results : list or None
        With ``keep_results``, each point's result (None where it failed,
        and for points loaded from the cache); None otherwise.
    """

    columns: dict
    reasons: list
    timings: dict
    results: list | None = None


def choose_chunk_size(n_points: int, workers: int | None = None) -> int:
    """Chunk size giving about :data:`TARGET_CHUNKS` chunks, at most :data:`MAX_CHUNK` points.

    It depends on the number of points only (``workers`` is ignored), so that
    a cache written with one worker count resumes with any other.
    """
    return int(max(1, min(MAX_CHUNK, -(-n_points // TARGET_CHUNKS))))


def run_points(
    factory,
    points: Sequence[tuple[float, float]],
    method: str = "hill",
    tol: float = 1e-8,
    options: dict | None = None,
    executor: Executor | None = None,
    cache=None,
    progress: bool = True,
    chunk_size: int | None = None,
    label: str = "sweep",
    keep_results: bool = False,
) -> SweepOutcome:
    """Evaluate a factory at many points, in parallel chunks, optionally resumable.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> PeriodicSystem``; picklable for a process pool.
    points : sequence of (float, float), length m
    method : {"hill", "monodromy"}
    tol : float
        Requested accuracy of the exponents.
    options : dict, optional
        Further keyword arguments of the analyzer.
    executor : concurrent.futures.Executor, optional
        Default: a :class:`~concurrent.futures.ProcessPoolExecutor` with
        :func:`default_workers` processes, made and shut down here (or the
        calling process, for fewer than :data:`MIN_POINTS_FOR_POOL` points).
    cache : str or os.PathLike, optional
        Directory for finished chunks; an interrupted sweep resumes from it.
    progress : bool
        Report progress on stderr for sweeps longer than
        :data:`PROGRESS_DELAY` seconds.
    chunk_size : int, optional
        Points per chunk; default :func:`choose_chunk_size` (a function of
        the number of points only).  Part of the cache key.
    label : str
        Prefix of the progress line.
    keep_results : bool
        Return every point's full result too (``SweepOutcome.results``;
        sent back from the workers, tens of kilobytes a point for the
        driveline, megabytes for large models).

    Returns
    -------
    SweepOutcome
    """
    check_method(method)
    options = dict(options or {})
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    m = len(pts)
    own_executor = executor is None
    if own_executor:
        workers = default_workers() if m >= MIN_POINTS_FOR_POOL else 1
    else:
        workers = getattr(executor, "_max_workers", None) or default_workers()
    if chunk_size is None:
        chunk_size = choose_chunk_size(m)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    chunk_size = int(chunk_size)
    bounds = [(i, min(i + chunk_size, m)) for i in range(0, m, chunk_size)]
    store = ChunkCache(cache, sweep_key(factory, pts, method, tol, options, chunk_size)) if cache else None

    t0 = time.perf_counter()
    results: dict[int, tuple] = {}
    kept: dict[int, list] = {}  # chunk -> its points' full results (keep_results)
    if store is not None:
        for c, (lo, hi) in enumerate(bounds):
            loaded = store.load(c, lo, hi)
            if loaded is not None:
                results[c] = loaded
    from_cache = len(results)
    pending = [c for c in range(len(bounds)) if c not in results]
    bar = Progress(m, label, progress)
    bar.update(sum(len(results[c][0]) for c in results))

    if pending:
        if own_executor:
            executor = (SerialExecutor() if workers == 1
                        else ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent))
        interrupted = False
        try:
            parent = os.getpid()
            futures = {
                executor.submit(_run_chunk, factory, pts[bounds[c][0]:bounds[c][1]].tolist(),
                                method, tol, options, parent, keep_results): c
                for c in pending
            }
            for future in as_completed(futures):
                c = futures[future]
                records, reasons, *full = future.result()
                if store is not None:
                    store.store(c, bounds[c][0], bounds[c][1], records, reasons)
                results[c] = (records, reasons)
                if full:
                    kept[c] = full[0]
                bar.update(len(records))
        except BaseException:
            interrupted = True
            raise
        finally:
            if own_executor:
                if interrupted:
                    # killed or interrupted: stop the workers now, not after their chunk
                    for proc in list(getattr(executor, "_processes", {}).values()):
                        with contextlib.suppress(Exception):
                            proc.terminate()
                executor.shutdown(wait=not interrupted, cancel_futures=True)
    bar.close()
    records = [r for c in range(len(bounds)) for r in results[c][0]]
    reasons = [r for c in range(len(bounds)) for r in results[c][1]]
    full_results = ([r for c in range(len(bounds)) for r in kept.get(c, [None] * len(results[c][0]))]
                    if keep_results else None)
    columns = _columns(records) if records else {n: np.array([], dtype=_DTYPES[n]) for n in RECORD_FIELDS}
    timings = {
        "wall": time.perf_counter() - t0,
        "evaluation": float(columns["seconds"].sum()),
        "workers": int(workers),
        "chunks": len(bounds),
        "chunks_from_cache": from_cache,
        "chunk_size": chunk_size,
    }
    return SweepOutcome(columns, reasons, timings, full_results)
