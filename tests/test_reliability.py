"""Each defect of the reliability issue, as a test: a clear error or a correct result."""

import io
import json
import warnings
from contextlib import redirect_stderr

import numpy as np
import pytest

import hill
from hill.cli import main as cli_main

from .references import wrapped_error


def _cli(argv):
    err = io.StringIO()
    with redirect_stderr(err):
        status = cli_main(argv, out=io.StringIO())
    return status, err.getvalue()


def test_high_natural_frequency_is_not_a_false_stall():
    # natural frequency 200 omega with 10% stiffness modulation: the changes
    # grow over the first levels, which is not a stall; the loop must go on
    # to a truncation that converges (N = 20 is accurate to 1e-10)
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.01]], K={0: [[40000.0]], 1: ([[4000.0]], [[0.0]])})
    r = hill.analyze(s, tol=1e-8)
    ref = hill.analyze(s, harmonics=30, solver="dense", tol=1e-8)
    assert r.converged and not r.info["stalled"]
    assert wrapped_error(r.exponents, ref.exponents, 1.0) <= r.error_estimate + ref.error_estimate


def test_mass_singular_between_samples_is_refused():
    # 1 + cos(t - 0.1) vanishes at t = 0.1 + pi, between the samples; its
    # 1 x 1 condition number is 1 at every sample
    with pytest.raises(ValueError, match="singular"):
        hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[np.cos(0.1)]], [[np.sin(0.1)]])}, K=[[1.0]])
    # a mass that dips to 1e-4 but stays certified is accepted
    hill.PeriodicSystem.from_fourier(1.0, M={0: [[1.0]], 1: ([[0.9999]], [[0.0]])}, K=[[1.0]])


def test_max_harmonics_bounds_the_first_truncation():
    K = {0: [[2.0]], 100: ([[0.01]], [[0.0]])}
    s = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], K=K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        r = hill.analyze(s, max_harmonics=20)
    assert r.harmonics <= 20
    with pytest.raises(ValueError, match="rows"):
        hill.analyze(s, harmonics=100000)


@pytest.mark.parametrize("bad", [True, 1 + 1e-9j, np.complex128(0.5 + 0.1j), float("nan"), -1.0])
def test_bools_and_complex_numbers_are_refused(bad):
    with pytest.raises(ValueError):
        hill.Driveline().system(bad)
    with pytest.raises(ValueError):
        hill.PeriodicSystem.from_fourier(bad, M=[[1.0]], K=[[1.0]])


def test_complex_with_zero_imaginary_part_is_real():
    assert hill.Driveline().system(np.complex128(0.5 + 0j)).omega == 1.0


def test_huge_omega_is_an_error_not_an_overflow():
    s = hill.PeriodicSystem.from_fourier(1e300, M=[[1.0]], K={0: [[1.0]], 1: ([[0.1]], [[0.0]])})
    with pytest.raises(ValueError, match="overflow"):
        hill.analyze(s)


def test_system_file_duplicate_and_huge_harmonics(tmp_path):
    base = {"omega": 1.0, "M": [[1.0]]}
    for K, message in (
        ({"0": [[2.0]], "1": {"cos": [[0.1]], "sin": [[0]]}, "01": {"cos": [[0.5]], "sin": [[0]]}}, "twice"),
        ({"0": [[2.0]], "100000": {"cos": [[0.1]], "sin": [[0]]}}, "above"),
    ):
        path = tmp_path / "s.json"
        path.write_text(json.dumps({**base, "K": K}))
        status, err = _cli(["point", "--system", str(path)])
        assert status == 1 and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv, message",
    [
        (["point", "--f0", "0.5625", "--x", "0.04"], "unknown option '--x'"),
        (["trace", "--chord", "0", "--f0", "0.5:0.6", "--offset-deg", "0:10"], "chord must be a positive number"),
        (["point", "--f0", "1e-300"], "would not finish"),
        (["point", "--f0", "1e200"], "too large"),
        (["point", "--f0", "0.5", "--harmonics", "100000"], "more than"),
        (["point", "--f0", "0.5", "--method", "hill", "--rtol", "1e-9"], "belong to the monodromy"),
        (["point", "--f0", "0.5", "--steps", "100"], "--steps belongs to --integrator gauss"),
        (["chart", "--f0", "0.3:1:3", "--offset-deg", "0:5:2", "--out", ""], "not a file name"),
        (["chart", "--f0", "0.3:1.2:100000000", "--offset-deg", "0:10:100000000"], "raise --max-points"),
        (["trace", "--f0", "0.05:4:100000", "--offset-deg", "0:10:100000"], "raise --max-points"),
        (["figures", "--out", "figs", "--grid", "10000", "1000"], "raise --max-points"),
        (["point", "--f0", "0.5", "--eps", "1e300"], "too large or too small"),
        (["trace", "--f0", "0.5:0.6:1", "--offset-deg", "0:10"], "COUNT must be at least 2"),
    ],
)
def test_cli_errors_are_one_line(argv, message, tmp_path):
    status, err = _cli(argv)
    lines = err.strip().splitlines()
    assert status in (1, 2) and message in lines[-1] and lines[-1].startswith(f"hill {argv[0]}: error: ")
    assert "Traceback" not in err


def test_cli_output_checked_before_the_work(tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    cache = tmp_path / "cache"
    status, err = _cli(["chart", "--f0", "0.3:1.2:20", "--offset-deg", "0:10:10", "--cache", str(cache),
                        "--out", str(blocker / "chart")])
    assert status == 1 and "is a file, not a folder" in err
    assert not cache.exists()  # refused before any point was computed


def test_hostile_system_files_are_one_line_errors(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)  # RecursionError in the parser
    slow = tmp_path / "slow.json"
    slow.write_text(json.dumps({"omega": 1e-300, "M": [[1.0]], "K": {"0": [[1.0]], "1": {"cos": [[0.1]], "sin": [[0.0]]}}}))
    for path, message in ((deep, "nested too deeply"), (slow, "would not finish")):
        status, err = _cli(["point", "--system", str(path)])
        lines = err.strip().splitlines()
        assert status == 1 and message in lines[-1] and lines[-1].startswith("hill point: error: ")
        assert "Traceback" not in err
