"""The ``hill`` command line: results against the library, files, errors, help.

Most tests call :func:`hill.cli.main` in-process (``--jobs 1``) and compare
what it prints or writes with the library called directly; two run the
installed console script, as a user would.
"""

from __future__ import annotations

import io
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.special

import hill
from hill.chart import StabilityChart, stability_chart
from hill.cli import EXAMPLES, build_parser, main
from hill.models import MathieuFactory
from hill.sweep import SerialExecutor

MATHIEU_JSON = {"omega": 2.0, "M": [[1.0]], "K": {"0": [[1.0]], "1": {"cos": [[-2.0]], "sin": [[0.0]]}}}

MATHIEU_TOML = """\
name = "mathieu"
omega = 2.0
M = [[1.0]]

[K]
0 = [[1.0]]

[K.1]
cos = [[-2.0]]
sin = [[0.0]]
"""

SUBCOMMANDS = ("point", "chart", "trace", "table", "campbell", "figures")


def run(argv, capsys):
    """(exit status, stdout text, stderr text) of ``hill ARGV``."""
    out = io.StringIO()
    status = main(argv, out=out)
    return status, out.getvalue(), capsys.readouterr().err


def strict_json(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def mathieu_file(tmp_path):
    path = tmp_path / "mathieu.json"
    path.write_text(json.dumps(MATHIEU_JSON))
    return path


# ------------------------------------------------------------------- point
def test_point_json_matches_both_methods(capsys):
    import floquet_ref

    status, out, err = run(["point", "--f0", "0.5625", "--offset-deg", "5", "--c-d", "0.004",
                            "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    system = hill.Driveline.offset(5.0, c_d=0.004).system(0.5625)
    h = hill.analyze(system, tol=1e-8)
    m = floquet_ref.analyze(system, rtol=1e-10, tol=1e-8)
    assert rec["stable"] is False and rec["method"] == "hill"
    assert rec["harmonics"] == h.harmonics
    lam = np.array([complex(*p) for p in rec["exponents"]])
    np.testing.assert_allclose(lam, h.exponents, atol=1e-12)
    assert rec["growth_rate"] == pytest.approx(h.growth_rate, abs=1e-12)
    mono = rec["monodromy"]
    assert mono["method"] == "monodromy-dop853" and mono["stable"] is False
    assert mono["growth_rate"] == pytest.approx(m.growth_rate, abs=1e-10)
    assert rec["agreement"]["same_verdict"] is True
    assert rec["agreement"]["max_exponent_difference"] < 1e-8
    assert rec["system"]["parameters"]["delta_deg"] == pytest.approx(5.0)
    assert rec["system"]["parameters"]["gamma_deg"] == pytest.approx(-5.0)


def test_point_text_shows_both_sides(capsys):
    status, out, _ = run(["point", "--f0", "0.3", "--c-d", "0.004", "--offset-deg", "2"], capsys)
    assert status == 0
    assert "hill" in out and "monodromy-dop853" in out
    assert "verdict" in out and out.count("stable") >= 2 and "UNSTABLE" not in out
    assert "agreement: exponents within" in out


def test_point_system_file_json_and_toml_agree(tmp_path, mathieu_file, capsys):
    toml = tmp_path / "mathieu.toml"
    toml.write_text(MATHIEU_TOML)
    recs = []
    for path in (mathieu_file, toml):
        status, out, err = run(["point", "--system", str(path), "--method", "hill", "--format", "json"], capsys)
        assert status == 0, err
        recs.append(strict_json(out))
    assert recs[0]["exponents"] == recs[1]["exponents"]
    assert recs[0]["monodromy"] is None
    # a = 1, q = 1 lies inside the first Mathieu tongue: b_1(1) < 1 < a_1(1)
    assert scipy.special.mathieu_b(1, 1.0) < 1.0 < scipy.special.mathieu_a(1, 1.0)
    assert recs[0]["stable"] is False
    s = hill.PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[1.0]], 1: ([[-2.0]], [[0.0]])})
    assert recs[0]["growth_rate"] == pytest.approx(hill.analyze(s, tol=1e-8).growth_rate, abs=1e-12)


def test_point_first_order_file_monodromy_only(tmp_path, capsys):
    path = tmp_path / "first.json"
    path.write_text(json.dumps({"omega": 1.0, "A": {"0": [[-0.5, 1.0], [0.0, -0.25]],
                                                    "1": {"sin": [[0.0, 0.0], [0.3, 0.0]]}}}))
    status, out, err = run(["point", "--system", str(path), "--method", "monodromy", "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    assert rec["method"] == "monodromy-dop853" and rec["hill"] is None and rec["harmonics"] is None
    # Liouville: the exponents sum to the mean trace of A
    assert sum(p[0] for p in rec["exponents"]) == pytest.approx(-0.75, abs=1e-8)


# ------------------------------------------------------------------- chart
def test_chart_over_system_file_matches_mathieu_factory(tmp_path, mathieu_file, capsys):
    prefix = tmp_path / "out" / "m"
    status, out, err = run(["chart", "--system", str(mathieu_file), "--x", "K.1.cos[0][0]=-0.5:-6:6",
                            "--y", "K.0[0][0]=-1:6:6", "--jobs", "1", "--quiet", "--out", str(prefix),
                            "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    for suffix in (".png", ".npz", ".csv"):
        assert (tmp_path / "out" / ("m" + suffix)).stat().st_size > 0
    chart = StabilityChart.load(f"{prefix}.npz")
    # K.1.cos = -2 q: the same chart in Mathieu's own (q, a)
    ref = stability_chart(MathieuFactory(), ("q", np.linspace(0.25, 3.0, 6)), ("a", np.linspace(-1, 6, 6)),
                          executor=SerialExecutor(), progress=False)
    np.testing.assert_array_equal(chart.stable, ref.stable)
    np.testing.assert_allclose(chart.growth, ref.growth, atol=1e-10)
    assert rec["stable"] == chart.stable.tolist()
    assert 0 < rec["unstable_fraction"] < 1
    rows = (tmp_path / "out" / "m.csv").read_text().splitlines()
    assert len(rows) == 1 + 36 and rows[0].startswith("K.1.cos[0][0],K.0[0][0],growth_rate")


def test_chart_driveline_labels_the_torsion_bending_zone(tmp_path, capsys):
    status, out, err = run(["chart", "--f0", "0.54:0.585:4", "--offset-deg", "0:6:2", "--c-d", "0.004",
                            "--jobs", "1", "--quiet", "--out", str(tmp_path / "c")], capsys)
    assert status == 0, err
    chart = StabilityChart.load(tmp_path / "c.npz")
    assert chart.x_name == "f0" and chart.y_name == "offset_deg"
    assert not chart.unstable[0].any() and chart.unstable[1].any()
    assert "(f_phi+f1)/2, torsion-bending" in out
    assert chart.fixed["c_d"] == 0.004


def test_chart_failed_point_and_strict_json(tmp_path, mathieu_file, capsys):
    # (q, a) = (0, 0) is x'' = 0, a Jordan block: the point fails and is reported
    status, out, err = run(["chart", "--system", str(mathieu_file), "--x", "K.1.cos[0][0]=0:-1:2",
                            "--y", "K.0[0][0]=0:1:2", "--jobs", "1", "--quiet", "--out",
                            str(tmp_path / "n"), "--format", "json"], capsys)
    assert status == 0
    rec = strict_json(out)
    assert rec["failed"] == [[True, False], [False, False]]
    assert "1 of 4 points failed" in err


def test_json_values_are_standard():
    from hill.cli import _clean

    assert _clean({"a": np.array([1.0, np.nan, np.inf]), "b": np.float64(2.5), "c": np.bool_(True),
                   "d": (np.int32(3), 1 + 2j)}) == {"a": [1.0, None, None], "b": 2.5, "c": True,
                                                     "d": [3, [1.0, 2.0]]}


def test_chart_progress_is_reported(tmp_path, mathieu_file, capsys, monkeypatch):
    import hill.sweep

    monkeypatch.setattr(hill.sweep, "PROGRESS_DELAY", 0.0)
    monkeypatch.setattr(hill.sweep, "PROGRESS_INTERVAL", 0.0)
    status, _, err = run(["chart", "--system", str(mathieu_file), "--x", "omega=1:3:3", "--y",
                          "K.0[0][0]=0.5:2:3", "--jobs", "1", "--out", str(tmp_path / "p")], capsys)
    assert status == 0
    assert "9/9 points" in err


# ------------------------------------------------------------------- trace
def test_trace_system_file_follows_mathieu_curves(tmp_path, mathieu_file, capsys):
    prefix = tmp_path / "t"
    status, out, err = run(["trace", "--system", str(mathieu_file), "--x", "K.1.cos[0][0]=-0.5:-3:4",
                            "--y", "K.0[0][0]=0.2:2.5:4", "--jobs", "1", "--quiet", "--xtol", "1e-6",
                            "--out", str(prefix), "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    assert rec["boundaries"]
    saved = strict_json((tmp_path / "t.json").read_text())
    assert saved["boundaries"] == rec["boundaries"]
    pts = np.array([p for b in rec["boundaries"] for p in b["points"]])
    q, a = -pts[:, 0] / 2, pts[:, 1]
    curves = np.array([scipy.special.mathieu_a(m, q) for m in (0, 1, 2)]
                      + [scipy.special.mathieu_b(m, q) for m in (1, 2)])
    # vertices are solved to xtol = 1e-6 of each range (2.5e-6 in the cos
    # coefficient, 2.3e-6 in a), a-error at most ~1e-5 with slopes da/dq of a few
    assert np.abs(curves - a).min(axis=0).max() < 1e-4
    assert all(any(b["certified"]) for b in rec["boundaries"])
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert len(lines) == 1 + len(pts)
    assert (tmp_path / "t.png").stat().st_size > 0


@pytest.mark.parametrize("extra, message", [(["--xtol", "0"], "--xtol must be positive"),
                                            (["--chord", "-1"], "chord must be a positive number"),
                                            (["--algorithm", "rows"], "unknown option")])
def test_trace_options_are_checked(mathieu_file, capsys, extra, message):
    status, out, err = run(["trace", "--system", str(mathieu_file), "--x", "K.0[0][0]=0.5:7:3",
                            "--y", "K.1.cos[0][0]=-0.5:-3:3", "--jobs", "1", "--quiet"] + extra, capsys)
    assert status != 0 and message in err and len(err.strip().splitlines()) <= 2


# ------------------------------------------------------------------- table
def test_table_prediction_records_match_library(capsys):
    from hill.resonance import predict

    status, out, err = run(["table", "--f0", "0.05:4", "--offset-deg", "6", "--c-d", "0.004", "--no-verify",
                            "--format", "json"], capsys)
    assert status == 0, err
    model = hill.Driveline.offset(6.0, c_d=0.004)
    assert strict_json(out) == strict_json(json.dumps(predict(model, (0.05, 4.0), k_max=2).to_records()))


def test_table_verified_zone(capsys):
    status, out, err = run(["table", "--f0", "0.55:0.58:2", "--offset-deg", "6", "--c-d", "0.004",
                            "--points", "4", "--format", "json"], capsys)
    assert status == 0, err
    (row,) = strict_json(out)
    assert row["formula"] == "(f_phi+f1)/2" and row["unstable"] is True and row["confirmed"] is True
    assert row["growth_rate"] > 0 and 0.55 <= row["f0_lo"] < 0.5624 < row["f0_hi"] <= 0.58
    assert "verifying" in err


def test_table_tips_over_a_misalignment_range(capsys):
    # --offset-deg as a range: the zones are traced over it and each row gets
    # its tip, the least misalignment at which it appears.  Checked by Hill's
    # method at points independent of the tracer: 0.05 deg below the tip the
    # speeds around it are stable, 0.3 deg above it the tip's speed is not
    # (the tip is a traced vertex, within the chord tolerance, 5e-4 deg, of
    # the curve's lowest point)
    status, out, err = run(["table", "--f0", "0.5:0.63", "--offset-deg", "0:10", "--c-d", "0.004", "--no-verify",
                            "--format", "json", "--quiet"], capsys)
    assert status == 0, err
    rows = strict_json(out)
    (row,) = [r for r in rows if r["formula"] == "(f_phi+f1)/2"]
    assert row["tip_parameter"] == "offset_deg" and 0.0 < row["tip"] < 2.0
    f0, y = row["tip_f0"], row["tip"]
    below = [hill.analyze(hill.Driveline.offset(y - 0.05, c_d=0.004).system(f), tol=1e-8).stable
             for f in np.linspace(f0 - 0.01, f0 + 0.01, 11)]
    assert all(below)
    assert not hill.analyze(hill.Driveline.offset(y + 0.3, c_d=0.004).system(f0), tol=1e-8).stable
    status, out, err = run(["table", "--f0", "0.5:0.63", "--c-d", "0:0.01"], capsys)
    assert status != 0 and "only one of" in err


def test_table_tips_survive_csv():
    from hill.resonance import ResonanceTable, predict
    from hill.zones import Zone

    table = predict(hill.Driveline(c_d=0.004), (0.5, 0.63), k_max=2)
    row = table.find("(f_phi+f1)/2")
    zone = Zone(id="1", label=f"{row.formula}, {row.families}", formula=row.formula, kind="sum",
                families=row.families, f0_predicted=row.f0, tip=(0.5625, 0.6958), x_lo=0.5, x_hi=0.6,
                curves=(0,), certified=True)
    tipped = table.with_tips([zone], "offset_deg")
    assert tipped.find("(f_phi+f1)/2").tip == (0.5625, 0.6958)
    assert all(r.tip is None for r in tipped.rows if r.formula != "(f_phi+f1)/2")
    back = ResonanceTable.from_csv(tipped.to_csv())
    assert back.tip_parameter == "offset_deg" and back.to_records() == tipped.to_records()
    assert "least offset_deg" in tipped.to_markdown()
    with pytest.raises(ValueError, match="parameter"):
        table.with_tips([zone], "")


@pytest.mark.parametrize("fmt, marker, formula", [
    ("markdown", "| f0 | formula", "(f_phi+f1)/2"), ("csv", "f0,formula,kind", "(f_phi+f1)/2"),
    ("latex", r"\begin{tabular}", r"(f\_phi+f1)/2")])
def test_table_formats(fmt, marker, formula, tmp_path, capsys):
    path = tmp_path / "table.txt"
    status, out, _ = run(["table", "--f0", "0.5:0.65", "--no-verify", "--format", fmt, "--out", str(path)], capsys)
    assert status == 0
    assert out.startswith(marker) and formula in out
    assert path.read_text() == out


# ---------------------------------------------------------------- campbell
def test_campbell_json(tmp_path, capsys):
    png = tmp_path / "campbell.png"
    status, out, err = run(["campbell", "--f0", "0.1:3:12", "--c-d", "0.004", "--out", str(png),
                            "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    model = hill.Driveline(c_d=0.004)
    w = model.whirl_speeds()
    assert rec["whirl_speeds"]["f_w1"] == pytest.approx(w.f_w1)
    assert rec["whirl_speeds"]["f_w"] == pytest.approx(w.f_w)
    assert len(rec["f0"]) == 12 and len(rec["branches"]) == 9
    data = model.campbell(np.linspace(0.1, 3, 12))
    np.testing.assert_allclose([b["frequency"] for b in rec["branches"]], data.frequency.T)
    assert png.stat().st_size > 0


# ----------------------------------------------------------------- figures
def test_figures_panel_3(tmp_path, capsys):
    status, out, err = run(["figures", "--out", str(tmp_path), "--panels", "3",
                            "--quiet", "--jobs", "1", "--format", "json"], capsys)
    assert status == 0, err
    rec = strict_json(out)
    assert set(rec["panels"]) == {"3"}
    assert (tmp_path / "fig3.png").stat().st_size > 0 and (tmp_path / "summary.md").exists()


# ------------------------------------------------------------------ errors
ERRORS = [
    (["point", "--f0", "nan"], "--f0: must be a finite number"),
    (["point", "--f0", "inf"], "--f0: must be a finite number"),
    (["point", "--f0", "abc"], "--f0: not a number"),
    (["point"], "--f0 is required"),
    (["point", "--f0", "1", "--foo", "3"], "unknown option '--foo'"),
    (["point", "--f0", "1:2"], "takes a single value, not the range"),
    (["point", "--f0", "-1"], "--f0 must be positive"),
    (["point", "--f0", "1", "--mu", "-1"], "mu must be positive"),
    (["point", "--f0", "1", "--offset-deg", "2", "--delta-deg", "1"], "--offset-deg sets delta and gamma"),
    (["point", "--f0", "1", "--tau", "0.1", "--tau-frac", "0.1"], "same torque"),
    (["point", "--f0", "1", "--offset-deg", "12", "--strict"], "10 deg small-misalignment limit"),
    (["point", "--f0", "1", "--tol", "0"], "--tol must be positive"),
    (["point", "--system", "no-such-file.json"], "No such file or directory"),
    (["chart", "--f0", "1:0:5", "--offset-deg", "0:10:3"], "STOP must be larger than START"),
    (["chart", "--f0", "0.1:1:x", "--offset-deg", "0:1:3"], "COUNT must be a whole number"),
    (["chart", "--f0", "0.1:1:1", "--offset-deg", "0:1:3"], "COUNT must be at least 2"),
    (["chart", "--f0", "0.1:1:2:4", "--offset-deg", "0:1:3"], "bad range"),
    (["chart", "--f0", "0.1:1:3"], "exactly two parameters"),
    (["chart", "--f0", "0.1:1:3", "--offset-deg", "0:1:3", "--c-d", "0:1:3"], "at most 2 ranges"),
    (["chart", "--f0", "0.1:1:3", "--mu", "0.1:0.3:3"], "--mu cannot be swept"),
    (["chart", "--c-d", "0:1:3", "--offset-deg", "0:1:3"], "--f0 is needed"),
    (["chart", "--f0", "0.1:1:3", "--offset-deg", "0:12:3", "--strict"], "10 deg"),
    (["chart", "--f0", "0.1:1:3", "--offset-deg", "0:1:3", "--method", "euler"], "invalid choice"),
    (["table", "--f0", "0.5:0.6", "--c-d", "0:0.01"], "may be a range (for each zone's tip)"),
    (["figures", "--out", "x", "--panels", "11z"], "unknown panel '11z'"),
    (["frobnicate"], "invalid choice"),
]


@pytest.mark.parametrize("argv, message", ERRORS, ids=[" ".join(a) for a, _ in ERRORS])
def test_user_errors_one_line(argv, message, capsys):
    status, out, err = run(argv, capsys)
    assert status != 0
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert message in lines[0] and "error" in lines[0]
    assert "Traceback" not in err


def test_system_file_errors(tmp_path, capsys):
    cases = [
        ({"M": [[1.0]], "K": [[1.0]]}, "'omega'"),
        ({"omega": 1.0, "K": [[1.0]]}, "M is missing"),
        ({"omega": 1.0, "M": [[1.0]], "K": [[1.0, 2.0]]}, "square matrix"),
        ({"omega": 1.0, "M": [[1.0]], "K": {"1": [[1.0]]}}, '"cos"'),
        ({"omega": 1.0, "M": [[1.0]], "K": [[1.0]], "Q": [[1.0]]}, "unknown key 'Q'"),
        ({"omega": -1.0, "M": [[1.0]], "K": [[1.0]]}, "omega must be a positive"),
        ({"omega": 1.0, "M": [[0.0]], "K": [[1.0]]}, "singular"),
        ({"omega": 1.0, "A": [[1.0]], "K": [[1.0]]}, "not both"),
    ]
    for k, (data, message) in enumerate(cases):
        path = tmp_path / f"bad{k}.json"
        path.write_text(json.dumps(data))
        status, _, err = run(["point", "--system", str(path)], capsys)
        assert status == 1 and message in err and len(err.strip().splitlines()) == 1, (data, err)
    path = tmp_path / "broken.json"
    path.write_text("{omega: 1")
    status, _, err = run(["point", "--system", str(path)], capsys)
    assert status == 1 and "not valid JSON" in err


def test_system_axes_errors(mathieu_file, capsys):
    base = ["chart", "--system", str(mathieu_file), "--jobs", "1", "--quiet"]
    cases = [
        (["--x", "K.2[0][0]=0:1:3", "--y", "omega=1:2:3"], "needs .cos or .sin"),
        (["--x", "K.0[1][0]=0:1:3", "--y", "omega=1:2:3"], "index out of range"),
        (["--x", "Z.0=0:1:3", "--y", "omega=1:2:3"], "bad entry path"),
        (["--x", "A.0=0:1:3", "--y", "omega=1:2:3"], "coefficients M, C, K"),
        (["--x", "omega=0:1:3", "--y", "K.0=1:2:3"], "omega range must stay positive"),
        (["--x", "K.0=0:1:3"], "--y is missing"),
        (["--x", "K.0=0:1:3", "--y", "K.0=0:1:3"], "same entry"),
        (["--x", "K.0=0:1:3", "--y", "omega=1:2:3", "--f0", "1"], "--system replaces the driveline"),
    ]
    for extra, message in cases:
        status, _, err = run(base + extra, capsys)
        assert status == 1 and message in err and len(err.strip().splitlines()) == 1, (extra, err)


def test_validity_warning_is_one_line_and_not_fatal(capsys):
    status, out, err = run(["point", "--f0", "0.3", "--delta-deg", "12", "--method", "hill",
                            "--format", "json"], capsys)
    assert status == 0
    assert strict_json(out)["system"]["parameters"]["delta_deg"] == pytest.approx(12.0)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "warning" in lines[0] and "10 deg" in lines[0]


# -------------------------------------------------------------------- help
@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_help_has_a_worked_example_that_parses(command, capsys):
    status, _, _ = run([command, "--help"], capsys)
    assert status == 0
    parser = build_parser()
    examples = [line.strip() for line in EXAMPLES[command].splitlines() if line.strip().startswith("hill ")]
    assert examples
    for line in examples:
        args = parser.parse_args(shlex.split(line)[1:])
        assert args.command == command


def test_help_output_shows_example(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["chart", "--help"])
    text = capsys.readouterr().out
    assert "examples:" in text and "hill chart --f0 0.05:4:80" in text and "--offset-deg" in text


# --------------------------------------------------------- console script
def _script() -> Path:
    path = Path(sys.executable).with_name("hill")
    assert path.exists(), "the hill console script is not installed (pip install -e .)"
    return path


def test_console_script_runs(tmp_path, mathieu_file):
    proc = subprocess.run([str(_script()), "point", "--system", str(mathieu_file), "--format", "json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert strict_json(proc.stdout)["stable"] is False


def test_console_script_error_has_no_traceback():
    proc = subprocess.run([str(_script()), "chart", "--f0", "0:1:oops", "--offset-deg", "0:1:2"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stdout == "" and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
