"""The ``hill`` command line.

Subcommands (each has ``--help`` with a worked example)::

    hill point     Floquet exponents at one parameter set, Hill and monodromy side by side
    hill chart     brute-force stability chart over two parameters -> PNG, .npz, .csv
    hill trace     traced stability boundaries -> PNG, .csv and .json polylines
    hill table     the annotated resonance table, verified by Hill's method
    hill campbell  the nominal Campbell diagram and whirl speeds
    hill figures   the paper's Figures 3-9 into a folder

Driveline parameters are options named after the paper (``--f0``,
``--offset-deg``, ...) with the paper's defaults; ranges are
``START:STOP:COUNT``.  ``--format json`` writes a machine-readable result to
standard output.  A user error prints one line on standard error and exits
with status 1 (2 for a malformed command line); see ``docs/cli.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import signal
import sys
import textwrap
import time
import warnings

import numpy as np

from .cli_params import PARAMETERS, CliError, Range, driveline_setup, option, parse_value
from .result import ConvergenceWarning
from .trace import TraceSettings

__all__ = ["main", "build_parser", "CliError"]

#: Default Floquet tolerance of the command line (absolute, on the exponents).
DEFAULT_TOL = 1e-8

#: Default relative tolerance of the DOP853 reference on the command line;
#: its error estimate then sits near 1e-10, below DEFAULT_TOL.
DEFAULT_RTOL = 1e-10

#: Speed range of ``hill table`` and of ``hill campbell`` when none is given.
DEFAULT_F0_RANGE = "0.05:4:80"

#: Exit status of a user error (argparse uses 2 for a malformed command line).
EXIT_USER_ERROR = 1


# ------------------------------------------------------------------ parser
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and no abbreviated options.

    ``allow_abbrev=False``: ``--x 0.04`` would otherwise be read as
    ``--xi-v 0.04`` without a word.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message):  # noqa: D401 - argparse hook
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


#: Width of the help text (fixed, so that the help and docs/cli.md do not depend on the terminal).
HELP_WIDTH = 96


def _formatter(prog):
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=30, width=HELP_WIDTH)


EXAMPLES = {
    "point": """\
examples:
  # the first torsion-bending zone of the paper's Fig. 4(d): unstable
  hill point --f0 0.5625 --offset-deg 5 --c-d 0.004

  # the same as JSON, Hill's method only
  hill point --f0 0.5625 --offset-deg 5 --c-d 0.004 --method hill --format json

  # any periodic system from a file (Mathieu's equation, a = 1, q = 1)
  hill point --system mathieu.json

output: exponents, multipliers, growth rate, verdict, error estimate and time of
each method, and how far the two methods agree (exponents compared modulo i omega).""",
    "chart": """\
examples:
  # Fig. 4(d) at coarse resolution: speed against offset misalignment
  hill chart --f0 0.05:4:80 --offset-deg 0:10:11 --c-d 0.004 --out fig4d

  # torque against speed near the first bending speed, 2 worker processes
  hill chart --f0 0.8:1.2:41 --tau-frac 0:1:11 --c-d 0.002 --jobs 2 --out torque

  # a system file: Mathieu's (q, a) plane, K(t) = a - 2 q cos(2t)
  hill chart --system mathieu.json --x "K.1.cos[0][0]=0:-10:41" --y "K.0[0][0]=-2:10:49"

Exactly two parameters must be ranges START:STOP:COUNT; the first range given
is the horizontal axis.  A range starting with '-' needs '=': --offset-deg=-5:5:11.
Writes OUT.png (the chart), OUT.npz (hill.chart.StabilityChart.load) and OUT.csv.""",
    "trace": """\
examples:
  # the boundaries of Fig. 4(d), seeded by the default 25 x 9 scan
  hill trace --f0 0.05:4 --offset-deg 0:10 --c-d 0.004 --out fig4d-trace

  # one zone, with a finer scan
  hill trace --f0 0.5:0.63:9 --offset-deg 0:10:5 --c-d 0.004 --out tongue

  # Mathieu's transition curves from a system file
  hill trace --system mathieu.json --x "K.1.cos[0][0]=0:-10:9" --y "K.0[0][0]=-1:6:8"

The COUNT of each range is the coarse scan resolution along that axis
(default 25 x 9); each curve is then followed along the critical Floquet
exponent and certified by full analyses (docs/charts.md).  Writes OUT.png,
OUT.csv (boundary, point, x, y) and OUT.json (polylines).""",
    "table": """\
examples:
  # Eq. 28 candidates between f0 = 0.05 and 4, verified at 6 deg, c_d = 0.004
  hill table --f0 0.05:4 --offset-deg 6 --c-d 0.004

  # one zone, as CSV; prediction only
  hill table --f0 0.5:0.65 --offset-deg 6 --c-d 0.004 --format csv --no-verify

  # each zone's tip: the least misalignment at which it appears (traced over 0-10 deg;
  # the table itself is verified at the range's top, 10 deg)
  hill table --f0 0.4:1.4 --offset-deg 0:10 --c-d 0.004

--f0 START:STOP[:COUNT] is the speed interval; COUNT is the coarse verification
scan (default 40).  One of --offset-deg, --delta-deg, --gamma-deg, --tau-frac may
also be a range: the zones are traced over it and each row gets its tip.
Formats: markdown, csv, latex, json (the list of records).""",
    "campbell": """\
examples:
  hill campbell --f0 0.05:4.5:90 --c-d 0.004 --out campbell.png
  hill campbell --c-d 0.004 --format json

Prints the whirl speeds f_w1, f_w2 (Eq. 24) and the nominal damped frequency of
every branch; misalignment and torque do not enter the nominal system.""",
    "figures": """\
examples:
  # all of Figures 3-9 from traced boundaries
  hill figures --out figs

  # two panels, with a brute-force 40 x 10 grid drawn faintly beneath as a check
  hill figures --out figs --panels 4d 8a --grid 40 10 --cache figs/cache

Writes fig<panel>.png per panel, summary.md and summary.json.""",
}


def _add_driveline_options(p, ranges: bool, names=tuple(PARAMETERS)):
    g = p.add_argument_group(
        "driveline parameters (ND, the paper's Sec. 4 defaults)"
        + ("; each a number or a range START:STOP:COUNT" if ranges else ""))
    for name in names:
        meaning, default = PARAMETERS[name]
        dflt = "required" if default is None else f"default {default:g}"
        if name == "f0" and ranges:
            dflt = "required"
        g.add_argument(option(name), dest=name, metavar="X" if not ranges else "X|A:B:N",
                       help=f"{meaning} ({dflt})")
    return g


def _add_method_options(p, both: bool = False):
    g = p.add_argument_group("Floquet method")
    choices = ("hill", "monodromy", "both") if both else ("hill", "monodromy")
    g.add_argument("--method", choices=choices, default=choices[-1] if both else "hill",
                   help="Hill's method or the time-domain monodromy matrix"
                        + (" (default: both, side by side)" if both else " (default hill)"))
    g.add_argument("--tol", type=float, default=DEFAULT_TOL,
                   help=f"absolute tolerance on the exponents (default {DEFAULT_TOL:g})")
    g.add_argument("--harmonics", type=int, default=None, metavar="N",
                   help="fixed Hill truncation (default: adaptive to --tol)")
    g.add_argument("--integrator", choices=("dop853", "gauss"), default="dop853",
                   help="monodromy integrator (default dop853)")
    g.add_argument("--rtol", type=float, default=None,
                   help=f"DOP853 relative tolerance (default {DEFAULT_RTOL:g})")
    g.add_argument("--steps", type=int, default=None, metavar="N",
                   help="Gauss-Legendre steps per period (default: the integrator's)")
    g.add_argument("--strict", action="store_true",
                   help="treat validity warnings (Eq. 23, misalignment > 10 deg) as errors")
    return g


def _add_run_options(p, jobs=True, quiet=True):
    if jobs:
        p.add_argument("--jobs", type=int, default=None, metavar="N",
                       help="worker processes (default: all cores; 1 runs in this process)")
    if quiet:
        p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _add_system_options(p, axes: bool):
    g = p.add_argument_group("generic system (instead of the driveline)")
    g.add_argument("--system", metavar="FILE",
                   help="JSON or TOML file of Fourier coefficient matrices (see docs/cli.md)")
    if axes:
        g.add_argument("--x", metavar="PATH=A:B:N", help="horizontal axis: an entry path and its range, "
                       "e.g. K.1.cos[0][0]=0:-10:41 or omega=1:3:21")
        g.add_argument("--y", metavar="PATH=A:B:N", help="vertical axis, as --x")


def build_parser() -> argparse.ArgumentParser:
    """The ``hill`` argument parser with all subcommands.

    Returns
    -------
    argparse.ArgumentParser
    """
    top = _Parser(prog="hill", formatter_class=_formatter,
                  description="Floquet stability of linear time-periodic systems by Hill's method, "
                              "with the segmented U-joint driveline of DeSmidt et al. as a model.",
                  epilog="Run 'hill SUBCOMMAND --help' for the options and a worked example of each.")
    from . import __version__

    top.add_argument("--version", action="version", version=f"hill {__version__}")
    sub = top.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    sub.required = True

    def add(name, help_, description):
        return sub.add_parser(name, help=help_, description=textwrap.fill(description, HELP_WIDTH),
                              epilog=EXAMPLES[name], formatter_class=_formatter)

    p = add("point", "Floquet exponents at one parameter set, Hill and monodromy side by side",
            "Floquet exponents, multipliers and stability verdict of the driveline at one speed "
            "(or of a system file), by Hill's method and by the time-domain monodromy matrix, "
            "with timings and agreement.")
    _add_driveline_options(p, ranges=False)
    _add_system_options(p, axes=False)
    _add_method_options(p, both=True)
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(run=_run_point)

    p = add("chart", "brute-force stability chart over two parameters",
            "Floquet verdict on every point of a grid over two parameters (in parallel, "
            "resumable with --cache); writes the chart as PNG, .npz and .csv.")
    _add_driveline_options(p, ranges=True)
    _add_system_options(p, axes=True)
    _add_method_options(p)
    _add_run_options(p)
    p.add_argument("--out", default="chart", metavar="PREFIX", help="output file prefix (default 'chart')")
    p.add_argument("--cache", default=None, metavar="DIR", help="resumable chunk cache directory")
    _add_max_points(p)
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(run=_run_chart)

    p = add("trace", "traced stability boundaries over two parameters",
            "Transition curves between stable and unstable parameters, followed along the critical "
            "Floquet exponent from a coarse scan and certified; writes PNG, CSV and JSON polylines.")
    _add_driveline_options(p, ranges=True)
    _add_system_options(p, axes=True)
    _add_method_options(p)
    _add_run_options(p)
    p.add_argument("--out", default="trace", metavar="PREFIX", help="output file prefix (default 'trace')")
    p.add_argument("--xtol", type=float, default=None,
                   help=f"corrector tolerance, fraction of the axis ranges (default {TraceSettings.xtol:g})")
    p.add_argument("--chord", type=float, default=None,
                   help=f"largest chord deviation of the polylines, fraction of the axis ranges "
                        f"(default {TraceSettings.chord:g})")
    p.add_argument("--no-hints", action="store_true",
                   help="seed from the scan only, not from the model's predicted resonances")
    _add_max_points(p)
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(run=_run_trace)

    p = add("table", "the annotated resonance table, verified by Hill's method",
            "Parametric-resonance candidates of Eq. 28 over a speed interval, each zone probed "
            "with Hill's method for the given misalignment, torque and damping: unstable or not, "
            "its boundaries, largest growth rate and the modes taking part.")
    _add_driveline_options(p, ranges=True)
    p.add_argument("--k-max", type=int, default=2, metavar="K", help="largest k of Eq. 28 (default 2)")
    p.add_argument("--no-verify", action="store_true", help="prediction only, no Hill verification")
    p.add_argument("--window", type=float, default=0.05, help="relative detuning window (default 0.05)")
    p.add_argument("--points", type=int, default=None, metavar="N",
                   help="Hill samples per detuning window (default 12)")
    p.add_argument("--tol", type=float, default=DEFAULT_TOL,
                   help=f"Hill tolerance (default {DEFAULT_TOL:g})")
    p.add_argument("--strict", action="store_true",
                   help="treat validity warnings as errors")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the table to FILE")
    _add_run_options(p, jobs=False)
    p.add_argument("--format", choices=("markdown", "csv", "latex", "json", "text"), default="markdown")
    p.set_defaults(run=_run_table)

    p = add("campbell", "the nominal Campbell diagram and whirl speeds",
            "Nominal (time-invariant, Eq. 18a) damped frequencies of every branch against speed, "
            "and the whirl speeds of Eq. 24.")
    _add_driveline_options(p, ranges=True, names=("f0", "c_d", "mu", "eps", "xi_v"))
    p.add_argument("--out", default=None, metavar="FILE.png", help="draw the Campbell diagram")
    p.add_argument("--format", choices=("text", "json", "csv"), default="text")
    p.add_argument("--strict", action="store_true", help="treat validity warnings as errors")
    p.set_defaults(run=_run_campbell)

    p = add("figures", "the paper's Figures 3-9",
            "Every panel of the paper's Figures 3-9 (stability charts, whirl map, Campbell diagram), "
            "one PNG each, with a per-panel summary of the zones found.")
    _add_driveline_options(p, ranges=False, names=("mu", "eps", "xi_v"))
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--grid", nargs=2, type=int, default=None, metavar=("NX", "NY"),
                   help="also compute each chart on an NX x NY grid, drawn faintly beneath as a check")
    p.add_argument("--panels", nargs="+", default=None, metavar="NAME",
                   help="subset of panels, e.g. 3 4d 8a (default: all)")
    p.add_argument("--cache", default=None, metavar="DIR", help="resumable cache directory of the check grids")
    p.add_argument("--tol", type=float, default=DEFAULT_TOL, help=f"Floquet tolerance (default {DEFAULT_TOL:g})")
    p.add_argument("--strict", action="store_true", help="treat validity warnings as errors")
    _add_run_options(p)
    _add_max_points(p)
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(run=_run_figures)
    return top


# ----------------------------------------------------------------- helpers
def _clean(value):
    """Plain JSON values: NaN and inf become None, arrays lists, numpy scalars Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, complex):
        return [_clean(value.real), _clean(value.imag)]
    return value


def _dump_json(obj, out) -> None:
    json.dump(_clean(obj), out, indent=1, allow_nan=False)
    out.write("\n")


def _pairs(z) -> list:
    return [[float(c.real), float(c.imag)] for c in np.asarray(z, complex)]


def _positive(value, name, integer=False):
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0) or (integer and value < 1):
        raise CliError(f"{name} must be positive, got {value!r}")
    return value


def _check_common(args) -> None:
    for name in ("tol", "rtol", "window", "xtol"):
        if getattr(args, name, None) is not None:
            _positive(getattr(args, name), option(name))
    for name in ("harmonics", "steps", "jobs", "k_max", "points"):
        if getattr(args, name, None) is not None:
            _positive(getattr(args, name), option(name), integer=True)
    _unused_flags(args)
    if getattr(args, "harmonics", None) is not None and args.harmonics > MAX_CLI_HARMONICS:
        raise CliError(f"--harmonics {args.harmonics} is more than {MAX_CLI_HARMONICS}: the Hill matrix "
                       f"would need about {_hill_bytes(args.harmonics) / 1e9:.3g} GB per point")
    if getattr(args, "out", None) is not None and args.command in ("chart", "trace", "campbell", "table", "figures"):
        _check_output(args.out, folder=args.command == "figures")


def _unused_flags(args) -> None:
    """A flag that the chosen method or integrator would ignore is an error, not a silent no-op."""
    method = getattr(args, "method", None)
    if method is None:
        return
    monodromy = method in ("monodromy", "both")
    if method == "monodromy" and getattr(args, "harmonics", None) is not None:
        raise CliError("--harmonics belongs to Hill's method; --method monodromy does not use it")
    if not monodromy and (args.rtol is not None or args.steps is not None or args.integrator != "dop853"):
        raise CliError("--integrator, --rtol and --steps belong to the monodromy method (--method monodromy)")
    if monodromy and args.integrator == "dop853" and args.steps is not None:
        raise CliError("--steps belongs to --integrator gauss; DOP853 chooses its own steps (see --rtol)")
    if monodromy and args.integrator == "gauss" and args.rtol is not None:
        raise CliError("--rtol belongs to --integrator dop853; the Gauss integrator takes --steps")


#: Largest chart run without ``--max-points``: 200,000 points, about an hour
#: on 2 cores at the driveline's cost of a point.
MAX_CHART_POINTS = 200_000

#: Cost of one driveline point used for the estimate (measured: 10-25 ms on
#: this 2-core machine with the structured solver).
SECONDS_PER_POINT = 0.02

def _check_work(points: int, args, evaluations_per_point: int = 1) -> None:
    """Refuse a job of more than ``--max-points`` Floquet evaluations, with an estimate."""
    limit = args.max_points
    _positive(limit, "--max-points", integer=True)
    total = points * evaluations_per_point
    if total > limit:
        workers = getattr(args, "jobs", None) or os.cpu_count() or 1
        hours = total * SECONDS_PER_POINT / workers / 3600
        raise CliError(f"{total:.3g} Floquet evaluations are more than --max-points {limit} (about "
                       f"{hours:.3g} h on {workers} worker(s) at {SECONDS_PER_POINT * 1e3:.0f} ms each); "
                       "raise --max-points to run it anyway")


def _add_max_points(p) -> None:
    p.add_argument("--max-points", type=int, default=MAX_CHART_POINTS, metavar="N",
                   help=f"refuse jobs of more Floquet evaluations (default {MAX_CHART_POINTS}; "
                        "the refusal gives an estimate of the time it would take)")


#: Largest ``--harmonics`` accepted: a 9-DOF Hill matrix of 2 * 18 (2N + 1)
#: rows at N = 500 takes 1.3 GB and minutes per dense eigensolve.
MAX_CLI_HARMONICS = 500


def _hill_bytes(N: int, state: int = 18) -> float:
    """Memory of one dense complex Hill matrix of a 9-DOF system (16 bytes an entry)."""
    return 16.0 * (state * (2 * N + 1)) ** 2


def _check_output(path: str, folder: bool = False) -> None:
    """Refuse an output path that cannot be written, before any work is done."""
    if not path or not os.path.basename(os.path.normpath(path)) or path.endswith(os.sep) and not folder:
        raise CliError(f"--out {path!r} is not a file name")
    target = os.path.abspath(path if folder else os.path.dirname(os.path.abspath(path)))
    probe = target
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise CliError(f"--out {path!r}: {probe} is a file, not a folder")
    if folder and os.path.exists(target) and not os.path.isdir(target):
        raise CliError(f"--out {path!r} is a file, not a folder")
    if not os.access(probe, os.W_OK):
        raise CliError(f"--out {path!r}: {probe} is not writable")


def _analyzer_options(args, method: str) -> dict:
    if method == "hill":
        return {} if args.harmonics is None else {"harmonics": args.harmonics}
    opts = {"method": args.integrator}
    if args.integrator == "dop853":
        opts["rtol"] = DEFAULT_RTOL if args.rtol is None else args.rtol
    elif args.steps is not None:
        opts["steps"] = args.steps
    return opts


def _executor(jobs):
    """An executor for ``--jobs`` (None: the library's default pool)."""
    if jobs is None:
        return contextlib.nullcontext(None)
    from .sweep import SerialExecutor

    if jobs == 1:
        return contextlib.nullcontext(SerialExecutor())
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=jobs)


def _warn(command: str, text: str) -> None:
    print(f"hill {command}: warning: {text}", file=sys.stderr)


def _no_driveline_options(args, command: str) -> None:
    given = [option(n) for n in PARAMETERS if getattr(args, n, None) is not None]
    if given:
        raise CliError(f"--system replaces the driveline; drop {', '.join(given)}")


def _range_from(text: str, name: str) -> Range:
    # a user range may run downwards (e.g. K.1.cos = 0:-10): parse_value insists on
    # STOP > START for driveline parameters, so accept either order here
    parts = text.split(":")
    if len(parts) in (2, 3):
        from .cli_params import parse_number

        a, b = parse_number(parts[0], name), parse_number(parts[1], name)
        if a > b:
            flipped = ":".join([parts[1], parts[0]] + parts[2:])
            r = parse_value(flipped, name, allow_range=True)
            return Range(r.stop, r.start, r.count)
    r = parse_value(text, name, allow_range=True)
    if not isinstance(r, Range):
        raise CliError(f"{name}: needs a range START:STOP:COUNT, got {text!r}")
    return r


def _system_axes(args):
    """Factory and axes for ``--system FILE --x PATH=R --y PATH=R``."""
    from .cli_system import FileSystemFactory, load_system_file, parse_entry_path

    spec = load_system_file(args.system)
    out = []
    for which, text in (("--x", args.x), ("--y", args.y)):
        if text is None:
            raise CliError(f"--system needs both --x and --y (PATH=START:STOP:COUNT); {which} is missing")
        if "=" not in text:
            raise CliError(f"{which}: write PATH=START:STOP:COUNT, e.g. K.1.cos[0][0]=0:-10:41; got {text!r}")
        path, rng = text.split("=", 1)
        try:
            entry = parse_entry_path(path, spec)
        except ValueError as exc:
            raise CliError(f"{which}: {exc}") from None
        out.append((entry, _range_from(rng, which)))
    (ex, rx), (ey, ry) = out
    if ex == ey:
        raise CliError(f"--x and --y are the same entry {ex.text!r}")
    if "omega" in (ex.text, ey.text):
        r = rx if ex.text == "omega" else ry
        if min(r.start, r.stop) <= 0:
            raise CliError(f"omega range must stay positive, got {r}")
    return FileSystemFactory(spec, ex, ey), (ex.text, rx), (ey.text, ry)


def _driveline_axes(args, command: str):
    """Factory and axes from the driveline options (exactly two ranges)."""
    from .models import driveline_factory

    if getattr(args, "x", None) is not None or getattr(args, "y", None) is not None:
        raise CliError("--x and --y go with --system; for the driveline give two parameters as ranges")
    setup = driveline_setup(args, max_axes=2, strict=args.strict)
    if len(setup.axes) != 2:
        raise CliError(f"give exactly two parameters as ranges START:STOP:COUNT (got {len(setup.axes)}), "
                       "e.g. --f0 0.05:4:80 --offset-deg 0:10:11")
    (xn, xr), (yn, yr) = setup.axes.items()
    if "f0" not in setup.axes and setup.f0 is None:
        raise CliError("--f0 is needed: a fixed speed, or a range as one of the axes")
    for text in setup.warnings:
        _warn(command, text)
    fixed = {"f0": setup.f0} if setup.f0 is not None else {}
    factory = driveline_factory(setup.base, x=xn, y=yn, **fixed)
    return factory, (xn, xr), (yn, yr), setup


# ------------------------------------------------------------------- point
def _distance(a, b, omega) -> float:
    from scipy.optimize import linear_sum_assignment

    d = np.asarray(a)[:, None] - np.asarray(b)[None, :]
    im = d.imag - omega * np.round(d.imag / omega)
    cost = np.hypot(d.real, im)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def _side(result, seconds: float) -> dict:
    rec = {
        "method": result.method,
        "stable": bool(result.stable),
        "growth_rate": result.growth_rate,
        "exponents": _pairs(result.exponents),
        "multipliers": _pairs(result.multipliers),
        "harmonics": result.harmonics,
        "error_estimate": result.error_estimate,
        "converged": bool(result.converged),
        "crossing": result.crossing,
        "seconds": seconds,
    }
    if result.method == "hill":
        rec["matrix_size"] = result.info.get("matrix_size")
    else:
        for key in ("nfev", "steps"):
            if key in result.info:
                rec[key] = result.info[key]
    return rec


def _run_point(args, out) -> int:
    import floquet_ref

    from .solver import analyze

    _check_common(args)
    if args.system:
        from .cli_system import load_system_file

        _no_driveline_options(args, "point")
        spec = load_system_file(args.system)
        system = spec.system()
        described = {"kind": "file", "file": os.fspath(args.system), "name": spec.name,
                     "order": spec.order, "n": spec.n}
    else:
        setup = driveline_setup(args, max_axes=0, strict=args.strict)
        if setup.f0 is None:
            raise CliError("--f0 is required (the ND shaft speed), e.g. --f0 0.5625")
        for text in setup.warnings:
            _warn("point", text)
        system = setup.base.system(setup.f0)
        described = {"kind": "driveline", "parameters": setup.describe()}
    described.update(omega=system.omega, period=system.period, state_dim=system.state_dim)

    runs = {}
    methods = ("hill", "monodromy") if args.method == "both" else (args.method,)
    for method in methods:
        t = time.perf_counter()
        if method == "hill":
            res = analyze(system, tol=args.tol, **_analyzer_options(args, "hill"))
        else:
            res = floquet_ref.analyze(system, tol=args.tol, **_analyzer_options(args, "monodromy"))
        runs[method] = (res, time.perf_counter() - t)
    primary = methods[0]
    record = {"system": described, **_side(*runs[primary])}
    other = "monodromy" if primary == "hill" else "hill"
    record[other] = _side(*runs[other]) if other in runs else None
    if len(runs) == 2:
        h, m = runs["hill"][0], runs["monodromy"][0]
        record["agreement"] = {
            "max_exponent_difference": _distance(h.exponents, m.exponents, system.omega),
            "growth_rate_difference": abs(h.growth_rate - m.growth_rate),
            "same_verdict": bool(h.stable == m.stable),
            "speedup": runs["monodromy"][1] / max(runs["hill"][1], 1e-12),
        }
    else:
        record["agreement"] = None
    for method, (res, _) in runs.items():
        if not res.converged:
            _warn("point", f"{res.method} missed tol={args.tol:g}: error estimate {res.error_estimate:.2e}")
    if args.format == "json":
        _dump_json(record, out)
    else:
        _print_point(record, runs, out)
    return 0


def _print_point(record, runs, out) -> None:
    s = record["system"]
    if s["kind"] == "driveline":
        p = s["parameters"]
        print(f"driveline at f0 = {p['f0']:g}: delta = {p['delta_deg']:g} deg, gamma = {p['gamma_deg']:g} deg, "
              f"tau = {p['tau_frac']:g} tau_max, c_d = {p['c_d']:g}, xi_v = {p['xi_v']:g}, "
              f"mu = {p['mu']:g}, eps = {p['eps']:g}", file=out)
    else:
        print(f"system {s['name']} ({s['file']}): order {s['order']}, n = {s['n']}", file=out)
    print(f"omega = {s['omega']:.6g}, period = {s['period']:.6g}, {s['state_dim']} exponents", file=out)
    sides = [(name, _side(res, sec)) for name, (res, sec) in runs.items()]
    width = 24
    print(f"{'':22}" + "".join(f"{rec['method']:>{width}}" for _, rec in sides), file=out)
    rows = [
        ("verdict", lambda r: "stable" if r["stable"] else "UNSTABLE"),
        ("growth rate", lambda r: f"{r['growth_rate']:+.6e}"),
        ("dominant multiplier", lambda r: r["crossing"]),
        ("error estimate", lambda r: f"{r['error_estimate']:.1e}"),
        ("converged", lambda r: "yes" if r["converged"] else "NO"),
        ("harmonics / steps", lambda r: str(r["harmonics"]) if r["harmonics"] is not None
         else f"{r.get('steps') or r.get('nfev', '-')} {'steps' if r.get('steps') else 'evaluations'}"),
        ("time", lambda r: f"{1e3 * r['seconds']:.1f} ms"),
    ]
    for label, fn in rows:
        print(f"{label:22}" + "".join(f"{fn(rec):>{width}}" for _, rec in sides), file=out)
    agree = record["agreement"]
    if agree:
        print(f"agreement: exponents within {agree['max_exponent_difference']:.1e} (mod i omega), "
              f"verdicts {'agree' if agree['same_verdict'] else 'DISAGREE'}, "
              f"Hill {agree['speedup']:.1f}x faster" if agree["speedup"] >= 1 else
              f"agreement: exponents within {agree['max_exponent_difference']:.1e} (mod i omega), "
              f"verdicts {'agree' if agree['same_verdict'] else 'DISAGREE'}, "
              f"monodromy {1 / agree['speedup']:.1f}x faster", file=out)
    print("exponents (re, im):", file=out)
    columns = [rec["exponents"] for _, rec in sides]
    for k in range(len(columns[0])):
        print("  " + "   ".join(f"{c[k][0]:+.9e} {c[k][1]:+.9e}i" for c in columns), file=out)


# ------------------------------------------------------------------- chart
def _chart_csv(chart, path) -> None:
    from .sweep import CROSSINGS

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([chart.x_name, chart.y_name, "growth_rate", "stable", "crossing", "error_estimate",
                    "harmonics", "failed"])
        for iy, y in enumerate(chart.y):
            for ix, x in enumerate(chart.x):
                code = int(chart.crossing[iy, ix])
                w.writerow([repr(float(x)), repr(float(y)), repr(float(chart.growth[iy, ix])),
                            bool(chart.stable[iy, ix]), CROSSINGS[code] if code >= 0 else "failed",
                            repr(float(chart.error[iy, ix])), int(chart.harmonics[iy, ix]),
                            bool(chart.failed[iy, ix])])


def _plot_traced(traced, path, setup, title) -> None:
    """The PNG of ``hill trace``: the layout of ``hill figures`` (ids, key, family colours)."""
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import traced_figure
    from .zones import panel_zones, traced_zones

    table = None
    if setup is not None and "f0" in (traced.x_name, traced.y_name):
        from .resonance import predict

        lo, hi = traced.x_range if traced.x_name == "f0" else traced.y_range
        table = predict(setup.base, (max(lo, 1e-3), hi), k_max=2)
    zones = traced_zones(traced, table)
    traced_figure([traced], [zones], panel_zones([zones]), ["unstable (traced)"], title, path=path)


def _plot(draw, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    draw(ax)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _zones(chart, setup):
    """Labelled unstable zones of a driveline chart with speed on x (else [])."""
    if setup is None or chart.x_name != "f0":
        return []
    from .zones import grid_zones
    from .resonance import predict

    model = setup.base
    table = predict(model, (float(chart.x[0]), float(chart.x[-1])), k_max=2)
    return grid_zones(chart, table, model)


def _run_chart(args, out) -> int:
    from .chart import stability_chart

    _check_common(args)
    setup = None
    if args.system:
        _no_driveline_options(args, "chart")
        factory, (xn, xr), (yn, yr) = _system_axes(args)
    else:
        factory, (xn, xr), (yn, yr), setup = _driveline_axes(args, "chart")
    if xr.count is None or yr.count is None:
        raise CliError("chart ranges need a point count: START:STOP:COUNT")
    _check_work(xr.count * yr.count, args)
    with _executor(args.jobs) as ex:
        chart = stability_chart(factory, (xn, xr.values()), (yn, yr.values()), method=args.method,
                                executor=ex, cache=args.cache, progress=not args.quiet, tol=args.tol,
                                options=_analyzer_options(args, args.method))
    files = {"png": f"{args.out}.png", "npz": f"{args.out}.npz", "csv": f"{args.out}.csv"}
    _makedirs(args.out)
    chart.save(files["npz"])
    _chart_csv(chart, files["csv"])
    zs = _zones(chart, setup)
    resonances = None
    if zs:
        resonances = [(z["f0_at_y_min"], z["label"]) for z in zs if z["label"]]
    _plot(lambda ax: chart.plot(ax=ax, resonances=resonances,
                                title=f"{chart.x_name} x {chart.y_name}: unstable {chart.unstable_fraction():.1%}"),
          files["png"])
    failed = int(chart.failed.sum())
    if failed:
        _warn("chart", f"{failed} of {chart.evaluations} points failed (shown red); "
                       f"first reason: {chart.failure_reason[0]}")
    if args.format == "json":
        _dump_json({"x_name": chart.x_name, "x": chart.x, "y_name": chart.y_name, "y": chart.y,
                    "stable": chart.stable, "growth_rate": chart.growth, "failed": chart.failed,
                    "unstable_fraction": chart.unstable_fraction(), "method": chart.method,
                    "fixed": chart.fixed, "timings": chart.timings, "zones": zs, "files": files}, out)
    else:
        t = chart.timings
        print(f"chart {chart.x_name} x {chart.y_name}: {chart.x.size} x {chart.y.size} points, "
              f"unstable {chart.unstable_fraction():.1%}, failed {failed}, {t['wall']:.1f} s on "
              f"{t['workers']} worker(s) ({chart.method})", file=out)
        for z in zs:
            label = f"  [{z['label']}]" if z["label"] else ""
            print(f"  unstable zone f0 {z['f0_lo']:.3f}-{z['f0_hi']:.3f}, from {chart.y_name} = "
                  f"{z['y_min']:.3g}{label}", file=out)
        print("wrote " + ", ".join(files.values()), file=out)
    return 0


def _makedirs(prefix: str) -> None:
    folder = os.path.dirname(prefix)
    if folder:
        os.makedirs(folder, exist_ok=True)


# ------------------------------------------------------------------- trace
def _run_trace(args, out) -> int:
    from .trace import trace_boundaries

    _check_common(args)
    if args.system:
        _no_driveline_options(args, "trace")
        factory, (xn, xr), (yn, yr) = _system_axes(args)
        setup = None
    else:
        factory, (xn, xr), (yn, yr), setup = _driveline_axes(args, "trace")
    scan = (xr.count or TraceSettings.scan[0], yr.count or TraceSettings.scan[1])
    _check_work(scan[0] * scan[1], args)
    x_range = (min(xr.start, xr.stop), max(xr.start, xr.stop))
    y_range = (min(yr.start, yr.stop), max(yr.start, yr.stop))
    tune = {"scan": scan, "hints": not args.no_hints}
    if args.xtol is not None:
        tune["xtol"] = args.xtol
    if args.chord is not None:
        tune["chord"] = args.chord
    try:
        settings = TraceSettings(**tune)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    with _executor(args.jobs) as ex:
        traced = trace_boundaries(factory, x_range, y_range, names=(xn, yn), settings=settings,
                                  method=args.method, tol=args.tol,
                                  options=_analyzer_options(args, args.method),
                                  executor=ex, progress=not args.quiet)
    files = {"png": f"{args.out}.png", "csv": f"{args.out}.csv", "json": f"{args.out}.json"}
    _makedirs(args.out)
    lines = [{"index": k, "label": b.label, "crossing": b.crossing, "theta": b.theta, "closed": b.closed,
              "ends": list(b.ends), "points": b.points, "certified": b.certified, "errors": b.errors}
             for k, b in enumerate(traced)]
    with open(files["csv"], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["boundary", "point", xn, yn, "crossing", "label"])
        for k, b in enumerate(traced):
            for i, (x, y) in enumerate(b.points):
                w.writerow([k, i, repr(float(x)), repr(float(y)), b.crossing, b.label])
    summary = {"x_name": xn, "y_name": yn, "x_range": x_range, "y_range": y_range,
               "settings": traced.settings, "evaluations": traced.evaluations, "info": traced.info,
               "timings": traced.timings, "boundaries": lines, "files": files, "scan": scan}
    with open(files["json"], "w") as fh:
        _dump_json(summary, fh)
    _plot_traced(traced, files["png"], setup=setup,
                 title=f"{len(traced)} traced boundaries ({traced.evaluations} evaluations)")
    if args.format == "json":
        _dump_json(summary, out)
    else:
        how = f"scan {scan[0]} x {scan[1]}"
        print(f"traced {len(traced)} boundaries over {xn} x {yn}: {traced.evaluations} evaluations "
              f"({how}), {traced.timings['wall']:.1f} s", file=out)
        for k, b in enumerate(traced):
            label = f"  [{b.label}]" if b.label else ""
            print(f"  {k}: {len(b.points)} points, crossing {b.crossing}, {xn} {b.x.min():.4g}..{b.x.max():.4g}, "
                  f"{yn} {b.y.min():.4g}..{b.y.max():.4g}, ends {'/'.join(b.ends)}{label}", file=out)
        print("wrote " + ", ".join(files.values()), file=out)
    return 0


# ------------------------------------------------------------------- table
#: Parameters ``hill table`` may take as a range (besides ``--f0``): each zone's
#: tip, the least value at which it appears, is traced over it.
TIP_AXES = ("offset_deg", "delta_deg", "gamma_deg", "tau_frac")


def _run_table(args, out) -> int:
    from .resonance import predict

    _check_common(args)
    if args.f0 is None:
        args.f0 = DEFAULT_F0_RANGE
    setup = driveline_setup(args, max_axes=2, strict=args.strict)
    others = set(setup.axes) - {"f0"}
    if "f0" not in setup.axes or others - set(TIP_AXES):
        raise CliError("hill table: --f0 is the speed interval START:STOP[:COUNT]; besides it only one of "
                       f"{', '.join('--' + a.replace('_', '-') for a in TIP_AXES)} may be a range (for each zone's tip)")
    for text in setup.warnings:
        _warn("table", text)
    r = setup.axes["f0"]
    model = setup.base
    tip_axis = others.pop() if others else None
    if tip_axis is not None:
        from .models import driveline_factory

        yr = setup.axes[tip_axis]
        y_range = (min(yr.start, yr.stop), max(yr.start, yr.stop))
        if not y_range[1] > y_range[0]:
            raise CliError(f"hill table: the --{tip_axis.replace('_', '-')} range must not be empty")
        factory = driveline_factory(model, x="f0", y=tip_axis)
        model = factory.model(0.5 * (r.start + r.stop), y_range[1])[0]  # verified at the range's top
    table = predict(model, (r.start, r.stop), k_max=args.k_max)
    zones = None
    if tip_axis is not None:
        from .trace import trace_boundaries
        from .zones import traced_zones

        if not args.quiet:
            print(f"hill table: tracing the zones over f0 x {tip_axis} for their tips ...", file=sys.stderr, flush=True)
        with _executor(getattr(args, "jobs", None)) as ex:
            traced = trace_boundaries(factory, (min(r.start, r.stop), max(r.start, r.stop)), y_range,
                                      executor=ex, tol=args.tol)
        zones = traced_zones(traced, table)
    if not args.no_verify:
        if not args.quiet:
            print(f"hill table: verifying {len(table)} predicted zones with Hill's method ...",
                  file=sys.stderr, flush=True)
        kw = {"window": args.window, "tol": args.tol}
        if r.count is not None:
            kw["scan_points"] = r.count
        if args.points is not None:
            kw["points"] = args.points
        table = table.verify(model, **kw)
        if not args.quiet and "time" in table.info:
            print(f"hill table: {table.info.get('evaluations', '?')} Floquet evaluations, "
                  f"{table.info['time']:.1f} s", file=sys.stderr)
    if zones is not None:  # after verification, which rebuilds the rows
        table = table.with_tips(zones, tip_axis)
    if args.format == "json":
        buf = io.StringIO()
        _dump_json(table.to_records(), buf)
        text = buf.getvalue()
    else:
        text = {"markdown": table.to_markdown, "csv": table.to_csv, "latex": table.to_latex,
                "text": lambda: str(table) + "\n"}[args.format]()
    out.write(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    return 0


# ----------------------------------------------------------------- campbell
def _run_campbell(args, out) -> int:
    if args.f0 is None:
        args.f0 = DEFAULT_F0_RANGE
    setup = driveline_setup(args, max_axes=1, strict=args.strict)
    if "f0" not in setup.axes:
        raise CliError("hill campbell: --f0 is the speed range START:STOP:COUNT")
    for text in setup.warnings:
        _warn("campbell", text)
    speeds = setup.axes["f0"].values(default_count=80)
    model = setup.base
    data = model.campbell(speeds)
    whirl = model.whirl_speeds()
    branches = [{"family": getattr(f, "value", str(f)), "whirl": getattr(w, "value", str(w)),
                 "frequency": data.frequency[:, j], "growth": data.growth[:, j]}
                for j, (f, w) in enumerate(zip(data.family, data.whirl))]
    if args.out:
        _makedirs(args.out)
        from .plotting import plot_campbell

        _plot(lambda ax: plot_campbell(model, speeds, ax=ax), args.out)
    ws = {"f_w1": whirl.f_w1, "f_w2": whirl.f_w2, "f_w": whirl.f_w}
    nat = {"f1": model.f1, "f2": model.f2, "f_phi": model.f_phi}
    if args.format == "json":
        _dump_json({"whirl_speeds": ws, "natural_frequencies": nat, "f0": speeds, "branches": branches,
                    "png": args.out}, out)
        return 0
    if args.format == "csv":
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["f0"] + [f"{b['family']} {b['whirl']} {k}" for k, b in enumerate(branches)])
        for i, f0 in enumerate(speeds):
            w.writerow([repr(float(f0))] + [repr(float(b["frequency"][i])) for b in branches])
        return 0
    print(f"natural frequencies: f1 = {model.f1:.6f}, f2 = {model.f2:.6f}, f_phi = {model.f_phi:.6f}", file=out)
    print(f"whirl speeds (Eq. 24): f_w1 = {whirl.f_w1:.6f}, f_w2 = {whirl.f_w2:.6f}, f_w = {whirl.f_w:.6f}",
          file=out)
    labels = [f"{b['family'][:9]} {b['whirl'][:4]}" for b in branches]
    print(f"{'f0':>8} " + " ".join(f"{lab:>15}" for lab in labels), file=out)
    step = max(1, len(speeds) // 20)
    for i in range(0, len(speeds), step):
        print(f"{speeds[i]:8.4f} " + " ".join(f"{abs(b['frequency'][i]):15.5f}" for b in branches), file=out)
    if args.out:
        print(f"wrote {args.out}", file=out)
    return 0


# ------------------------------------------------------------------ figures
def _run_figures(args, out) -> int:
    from .figures import PANELS, make_figures

    _check_common(args)
    setup = driveline_setup(args, max_axes=0, strict=args.strict)
    for text in setup.warnings:
        _warn("figures", text)
    panels = args.panels
    if panels:
        unknown = [p for p in panels if p not in PANELS]
        if unknown:
            raise CliError(f"unknown panel {unknown[0]!r}; choose from {' '.join(PANELS)}")
    grid = tuple(args.grid) if args.grid else None
    if grid is not None:
        if min(grid) < 2:
            raise CliError(f"--grid must be at least 2 2, got {grid[0]} {grid[1]}")
        _check_work(grid[0] * grid[1], args, len(panels or PANELS))
    t = time.perf_counter()
    with _executor(args.jobs) as ex:
        results = make_figures(args.out, panels, model=setup.base, executor=ex, grid=grid, cache=args.cache,
                               progress=not args.quiet, tol=args.tol)
    seconds = time.perf_counter() - t
    if args.format == "json":
        _dump_json({"folder": args.out, "seconds": seconds, "panels": {
            name: {"caption": r.panel.caption, "png": r.png, "text": r.text, "seconds": r.seconds,
                   "zones": [[z.to_record() for z in zs] for zs in r.zones]}
            for name, r in results.items()}}, out)
    else:
        for name, r in results.items():
            print(f"Fig. {name}: {r.text}", file=out)
        print(f"wrote {len(results)} panels to {args.out} in {seconds:.0f} s", file=out)
    return 0


# --------------------------------------------------------------------- main
def main(argv=None, out=None) -> int:
    """Run the ``hill`` command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).
    out : file-like, optional
        Where results go (default ``sys.stdout``); progress, warnings and
        errors go to ``sys.stderr``.

    Returns
    -------
    int
        Exit status: 0 on success, 1 on a user error (one line on stderr),
        2 on a malformed command line, 130 when interrupted.
    """
    out = out or sys.stdout
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:  # argparse: --help, --version or a usage error
        return int(exc.code or 0)
    command = args.command
    if extra:
        word = "option" if extra[0].startswith("-") else "argument"
        print(f"hill {command}: error: unknown {word} {extra[0]!r} (see hill {command} --help)",
              file=sys.stderr)
        return 2
    previous = _terminate_as_interrupt()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            status = args.run(args, out)
        seen = set()
        for w in caught:
            text = str(w.message)
            if text in seen or issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning)):
                continue
            seen.add(text)
            if issubclass(w.category, ConvergenceWarning) and command in ("chart", "trace", "figures", "table"):
                continue  # failed points are reported by the chart itself
            _warn(command, text.splitlines()[0] if text else w.category.__name__)
        return status
    except BrokenPipeError:  # output piped into e.g. head, which closed early
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        cache = getattr(args, "cache", None)
        where = f"; finished chunks are in {cache}, run the same command again to resume" if cache else ""
        print(f"hill {command}: interrupted{where}", file=sys.stderr)
        return 130
    except Exception as exc:  # every failure is one line, whatever it is
        print(f"hill {command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_interrupt():
    """While a command runs, SIGTERM interrupts it like Ctrl-C (workers stopped, cache kept).

    Returns the previous handler (None where signals cannot be set, e.g. off
    the main thread).
    """
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):
        return None


def _one_line(exc: BaseException) -> str:
    """A readable one-line description of an exception."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.strerror or type(exc).__name__}: {exc.filename}"
    if isinstance(exc, MemoryError):
        return "not enough memory for this job (fewer points or harmonics?)"
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    text = str(exc).splitlines()[0] if str(exc) else ""
    if isinstance(exc, (CliError, ValueError)):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
