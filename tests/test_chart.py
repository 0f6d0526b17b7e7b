"""Stability charts: verdicts, failures, save/load, parallel and resumable sweeps."""

import os
import pickle
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.special import mathieu_a, mathieu_b

import hill
from hill.chart import StabilityChart, stability_chart
from hill.models import MathieuFactory, driveline_factory
from hill.sweep import SerialExecutor, limit_blas_threads

ROOT = Path(__file__).resolve().parents[1]

#: Mathieu grid used throughout: (q, a) points, cheap and with exact answers.
Q = np.linspace(0.2, 3.0, 8)
A = np.linspace(-1.5, 6.5, 9)


def exact_mathieu_stable(q, a):
    """Ince-Strutt verdict from scipy: stable bands (a0, b1), (a1, b2), ..."""
    bands = [(mathieu_a(m, q), mathieu_b(m + 1, q)) for m in range(6)]
    return any(lo < a < hi for lo, hi in bands)


class FailingFactory:
    """Mathieu at q = x / 2, except that x == 1 raises."""

    def __call__(self, x, y):
        if x == 1.0:
            raise RuntimeError("no system here")
        return MathieuFactory()(0.5 * x, y)


@pytest.fixture(scope="module")
def mathieu_chart():
    return stability_chart(MathieuFactory(), ("q", Q), ("a", A), executor=SerialExecutor(), progress=False)


def test_chart_matches_ince_strutt(mathieu_chart):
    c = mathieu_chart
    assert c.shape == (A.size, Q.size)
    expected = np.array([[exact_mathieu_stable(q, a) for q in Q] for a in A])
    # grid points lie off the curves by more than the solver's error
    assert np.array_equal(c.stable, expected)
    assert not c.failed.any()
    # multipliers of a's odd tongues are -1, even +1
    iy, ix = np.argwhere(~c.stable)[0]
    assert c.crossing_name(iy, ix) in hill.chart.CROSSINGS
    assert c.fixed == {"zeta": 0.0}
    assert c.method == "hill" and c.settings["tol"] == 1e-8


def test_chart_roundtrip_bit_for_bit(mathieu_chart, tmp_path):
    path = tmp_path / "chart.npz"
    mathieu_chart.save(path)
    back = StabilityChart.load(path)
    assert back.same_as(mathieu_chart)
    assert back.timings == mathieu_chart.timings
    with pytest.raises(ValueError):
        np.savez(tmp_path / "other.npz", a=np.zeros(2))
        StabilityChart.load(tmp_path / "other.npz")


def test_chart_is_frozen(mathieu_chart):
    with pytest.raises(Exception):
        mathieu_chart.growth[0, 0] = 1.0
    with pytest.raises(Exception):
        mathieu_chart.method = "x"


def test_failures_recorded_never_stable():
    c = stability_chart(FailingFactory(), ("x", [0.5, 1.0, 1.5]), ("a", [0.2, 3.0]),
                        executor=SerialExecutor(), progress=False,
                        options={"max_harmonics": 2}, tol=1e-14)
    assert c.failed[:, 1].all() and not c.stable[:, 1].any()
    assert all("no system here" in r for (iy, ix), r in c.failures.items() if ix == 1)
    # non-converged points (tol unreachable at 2 harmonics) are failed too, with the reason
    assert c.failed.all() and not c.stable.any()
    assert any("did not reach" in r for r in c.failure_reason)


def test_monodromy_method_agrees(mathieu_chart):
    q, a = Q[::3], A[::2]
    c = stability_chart(MathieuFactory(), ("q", q), ("a", a), method="monodromy",
                        executor=SerialExecutor(), progress=False)
    assert c.method == "monodromy"
    sub = mathieu_chart.stable[::2, ::3]
    assert np.array_equal(c.stable, sub)
    assert (c.harmonics == -1).all()


def test_default_process_pool_matches_serial(mathieu_chart):
    c = stability_chart(MathieuFactory(), ("q", Q), ("a", A), progress=False)
    assert c.timings["workers"] == (os.cpu_count() or 1)
    # chunks differ with the worker count and each point is warm-started
    # from its chunk's previous one, so the growth rates agree to the two
    # charts' error estimates (each within its own of the truth), and the
    # verdicts exactly (no grid point lies that close to a boundary)
    assert np.all(np.abs(c.growth - mathieu_chart.growth) <= c.error + mathieu_chart.error)
    assert np.array_equal(c.stable, mathieu_chart.stable)


def test_progress_reporter_writes_only_when_slow(capsys):
    stability_chart(MathieuFactory(), ("q", Q[:2]), ("a", A[:2]), executor=SerialExecutor())
    assert capsys.readouterr().err == ""


def test_bad_arguments():
    with pytest.raises(ValueError):
        stability_chart(MathieuFactory(), ("q", Q), ("a", A), method="euler")
    with pytest.raises(ValueError):
        stability_chart(MathieuFactory(), ("q", []), ("a", A))
    with pytest.raises(ValueError):
        driveline_factory(x="speed")
    with pytest.raises(ValueError):
        driveline_factory(x="offset_deg", y="tau_frac")  # f0 nowhere


def test_driveline_factory_picklable_and_parameters():
    from hill.models import Driveline

    f = driveline_factory(c_d=0.004)
    g = pickle.loads(pickle.dumps(f))
    assert g == f
    d, f0 = f.model(1.5, 3.0)
    assert f0 == 1.5 and d.delta == pytest.approx(np.radians(3.0)) and d.gamma == -d.delta
    assert d.c_d == 0.004
    t = driveline_factory(x="f0", y="tau_frac", offset_deg=0.0, c_d=0.01)
    d, _ = t.model(1.0, 0.5)
    assert d.tau == pytest.approx(0.5 * Driveline().tau_max)
    r = driveline_factory(x="f0", y="r_d")
    d, _ = r.model(1.0, 2.0)
    assert d.c_d == pytest.approx(2.0 * d.xi_v)
    system = f(1.2, 2.0)
    assert system.omega == pytest.approx(2.4) and system.n == 9
    assert f.fixed["c_d"] == 0.004 and f.fixed["x"] == "f0"


def test_blas_limit_runs():
    # True where an OpenBLAS is loaded (numpy's wheels); never raises
    assert limit_blas_threads(1) in (True, False)


SWEEP_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from hill.chart import stability_chart
    from hill.models import MathieuFactory
    from hill.sweep import SerialExecutor
    chart = stability_chart(MathieuFactory(), ("q", np.linspace(0.1, 3, 80)), ("a", np.linspace(-1, 9, 25)),
                            executor=SerialExecutor(), cache=sys.argv[1], progress=False, chunk_size=8)
    chart.save(sys.argv[2])
""")


def _chunks(directory):
    return sorted(p.name for p in Path(directory).glob("chunk-*.npz"))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_killed_sweep_resumes(tmp_path, seed):
    # SIGKILL at a random moment (seeded): after 4 to 40 finished chunks and
    # a random fraction of the next one
    rng = np.random.default_rng(seed)
    after, extra = int(rng.integers(4, 41)), float(rng.uniform(0.0, 0.01))
    cache = tmp_path / "cache"
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, str(script), str(cache), str(tmp_path / "a.npz")], env=env)
    deadline = time.monotonic() + 40
    while len(_chunks(cache) if cache.exists() else []) < after and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(extra)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = _chunks(cache)
    assert after <= len(done) < 250, "the sweep should have been killed part way"
    stamps = {name: (cache / name).stat().st_mtime_ns for name in done}
    # resume: finished chunks are reused untouched, the rest computed
    subprocess.run([sys.executable, str(script), str(cache), str(tmp_path / "b.npz")], env=env, check=True)
    assert {n: (cache / n).stat().st_mtime_ns for n in done} == stamps
    resumed = StabilityChart.load(tmp_path / "b.npz")
    assert resumed.timings["chunks_from_cache"] >= len(done)
    # an uninterrupted sweep gives the same chart
    subprocess.run([sys.executable, str(script), str(tmp_path / "fresh"), str(tmp_path / "c.npz")],
                   env=env, check=True)
    assert resumed.same_as(StabilityChart.load(tmp_path / "c.npz"))
    assert not list(cache.glob(".tmp-*"))


POOL_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from hill.chart import stability_chart
    from hill.models import MathieuFactory
    chart = stability_chart(MathieuFactory(), ("q", np.linspace(0.1, 3, 60)), ("a", np.linspace(-1, 9, 40)),
                            cache=sys.argv[1], progress=False, chunk_size=4)
""")


def _gone(pids, seconds=10.0):
    import psutil

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        alive = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_sweep_leaves_no_worker(tmp_path, sig):
    # the pool's workers die with their parent (SIGKILL: the kernel's
    # parent-death signal; SIGTERM: the sweep stops them)
    import psutil

    cache = tmp_path / "cache"
    script = tmp_path / "pool.py"
    script.write_text(POOL_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, str(script), str(cache)], env=env)
    deadline = time.monotonic() + 60
    while len(_chunks(cache) if cache.exists() else []) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    assert workers, "the sweep should run on a pool"
    os.kill(proc.pid, sig)
    proc.wait(timeout=30)
    assert _gone(workers), "pool workers outlived the killed sweep"


def test_cli_chart_terminated_says_where_the_cache_is(tmp_path):
    import psutil

    cache = tmp_path / "cache"
    hill_exe = Path(sys.executable).with_name("hill")
    proc = subprocess.Popen([str(hill_exe), "chart", "--f0", "0.3:1.2:40", "--offset-deg", "0:10:20", "--c-d",
                             "0.004", "--cache", str(cache), "--out", str(tmp_path / "c"), "--quiet"],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(_chunks(cache) if cache.exists() else []) < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1].startswith("hill chart: interrupted; finished chunks are in")
    assert _gone(workers)


def _cached(factory, cache, **kw):
    return stability_chart(factory, ("q", Q[:4]), ("a", A[:4]), executor=SerialExecutor(),
                           cache=cache, progress=False, chunk_size=3, **kw)


def test_cache_of_another_sweep_is_recomputed_not_reused(tmp_path):
    # The manifest of another sweep: a warning names it, and every chunk is
    # recomputed (their keys do not match), so the chart is the true one.
    _cached(MathieuFactory(), tmp_path)
    truth = _cached(MathieuFactory(0.1), None)
    with pytest.warns(hill.sweep.CacheWarning, match="another sweep"):
        c = _cached(MathieuFactory(0.1), tmp_path)
    assert np.array_equal(c.growth, truth.growth)
    assert c.timings["chunks_from_cache"] == 0


def test_missing_manifest_does_not_hand_back_foreign_chunks(tmp_path):
    # The case: copy a cache, delete its sweep.json, run another
    # sweep on it.  Its chunks carry their own key and are refused.
    _cached(MathieuFactory(), tmp_path)
    os.unlink(tmp_path / "sweep.json")
    truth = _cached(MathieuFactory(0.1), None)
    with pytest.warns(hill.sweep.CacheWarning):
        c = _cached(MathieuFactory(0.1), tmp_path)
    assert np.array_equal(c.growth, truth.growth)
    assert c.timings["chunks_from_cache"] == 0


def test_swapped_chunk_is_recomputed(tmp_path):
    truth = _cached(MathieuFactory(), tmp_path)
    chunks = sorted(tmp_path.glob("chunk-*.npz"))
    shutil.copy(chunks[0], chunks[1])  # chunk 0's content under chunk 1's name
    with pytest.warns(hill.sweep.CacheWarning, match="another range"):
        c = _cached(MathieuFactory(), tmp_path)
    assert np.array_equal(c.growth, truth.growth)
    assert c.timings["chunks_from_cache"] == len(chunks) - 1


@pytest.mark.parametrize("damage", ["empty", "truncated", "flipped byte"])
def test_damaged_chunk_is_recomputed(tmp_path, damage):
    truth = _cached(MathieuFactory(), tmp_path)
    path = sorted(tmp_path.glob("chunk-*.npz"))[1]
    data = path.read_bytes()
    if damage == "empty":
        data = b""
    elif damage == "truncated":
        data = data[: len(data) // 2]
    else:
        i = len(data) // 3
        data = data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1 :]
    path.write_bytes(data)
    with pytest.warns(hill.sweep.CacheWarning, match=str(path.name)):
        c = _cached(MathieuFactory(), tmp_path)
    assert np.array_equal(c.growth, truth.growth)
    # and the next resume reads everything from the cache again, silently
    with warnings.catch_warnings():
        warnings.simplefilter("error", hill.sweep.CacheWarning)
        again = _cached(MathieuFactory(), tmp_path)
    assert again.timings["chunks_from_cache"] == again.timings["chunks"]


def test_resume_with_another_worker_count(tmp_path):
    # chunking depends on the points only, so a cache written serially
    # resumes on a process pool
    first = stability_chart(MathieuFactory(), ("q", Q), ("a", A), executor=SerialExecutor(),
                            cache=tmp_path, progress=False)
    second = stability_chart(MathieuFactory(), ("q", Q), ("a", A), cache=tmp_path, progress=False)
    assert second.timings["chunks_from_cache"] == second.timings["chunks"]
    assert np.array_equal(first.growth, second.growth)


def test_sweep_key_does_not_depend_on_model_caches():
    # A resumable sweep is keyed by the pickle of its factory; the model's
    # cached matrices (built on the first system() call) must not change it,
    # or a resumed sweep would refuse its own cache.
    from hill.models import Driveline
    from hill.sweep import sweep_key

    model = Driveline.offset(3.0, c_d=0.004)
    factory = driveline_factory(model)
    points = np.array([[0.5, 1.0], [0.6, 2.0]])
    before = sweep_key(factory, points, "hill", 1e-8, {}, 4)
    factory(0.5, 1.0)
    model.system(0.7)
    assert sweep_key(factory, points, "hill", 1e-8, {}, 4) == before


def test_driveline_label_whirl_only_for_zones_of_the_aligned_shaft():
    # Fig. 4(d) (c_d = 0.004, f_w = 2.0): the whirl zone reaches zero
    # misalignment just above f_w; misalignment closes it at 1.2 deg, and
    # the zone above it touches down at 1.61 deg, f0 = 2.066 (traced points),
    # which is the (f_phi+f2)/2 combination zone (Eq. 28: 2.0621), not whirl,
    # although it lies within the label tolerance of f_w.
    from hill.trace import Boundary

    fac = driveline_factory(c_d=0.004)
    whirl = Boundary(points=[[2.0006, 0.0], [2.2, 0.9], [3.0, 1.1]], crossing="complex", theta=0.2)
    upper = Boundary(points=[[2.03, 4.0], [2.0661, 1.61], [2.2, 6.9]], crossing="complex", theta=0.2)
    assert fac.label(whirl) == "whirl"
    label = fac.label(upper)
    assert label != "whirl" and label.startswith("(f_phi+f2)/2"), label


@pytest.mark.parametrize("factory", [MathieuFactory(), driveline_factory(c_d=0.004)], ids=["batched", "chained"])
def test_sweep_keeps_each_points_result_on_request(tmp_path, factory):
    # keep_results sends every point's full result back (the tracer's scan
    # reuses them): the records are those results' own numbers, in input
    # order, on both the batched chunks of small systems and the warm
    # chains; points loaded from the cache have none
    from hill.sweep import run_points

    pts = [(q, a) for q in (0.6, 1.4) for a in (0.2, 1.0, 4.0)] if isinstance(factory, MathieuFactory) \
        else [(f0, 5.0) for f0 in (0.3, 0.31, 0.32)]
    out = run_points(factory, pts, executor=SerialExecutor(), progress=False, chunk_size=3,
                     keep_results=True, cache=tmp_path)
    assert len(out.results) == len(pts)
    for r, growth, harmonics in zip(out.results, out.columns["growth"], out.columns["harmonics"]):
        assert r.growth_rate == growth and r.harmonics == harmonics
    assert run_points(factory, pts, executor=SerialExecutor(), progress=False, chunk_size=3).results is None
    again = run_points(factory, pts, executor=SerialExecutor(), progress=False, chunk_size=3,
                       keep_results=True, cache=tmp_path)
    assert again.results == [None] * len(pts) and again.timings["chunks_from_cache"] == again.timings["chunks"]
