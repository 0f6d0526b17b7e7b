"""Documentation: the Sphinx build (warnings are errors) and documented parameters.

* ``sphinx-build -W -b html docs`` into a temporary folder must succeed, and the
  API page must hold every public callable listed below.
* Every parameter of every public function, method and class constructor must
  be described in its numpydoc ``Parameters`` section (or, for a dataclass,
  ``Attributes``); the docstrings are read with :mod:`numpydoc.docscrape`.
* The system-file examples of ``docs/cli.md`` must load and run.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import floquet_ref
import hill
import hill.chart
import hill.examples
import hill.figures
import hill.models
import hill.sweep
import hill.cli
import hill.cli_params
import hill.cli_system
import hill.forced
import hill.plotting
import hill.resonance
import hill.trace
import hill.zones

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

#: Seconds the docs build may take (it takes about 10 s here).
BUILD_BUDGET = 60.0

#: Modules whose ``__all__`` is the public API walked by the parameter test.
PUBLIC_MODULES = (hill, floquet_ref, hill.examples, hill.models, hill.sweep, hill.figures, hill.resonance, hill.chart, hill.trace, hill.plotting, hill.zones, hill.forced,
                  hill.cli, hill.cli_system, hill.cli_params)

#: Public parameters known to be undocumented: none.  Kept as the mechanism
#: for a module that must land before its docstrings; an entry must still be
#: undocumented (so the list only shrinks).
KNOWN_UNDOCUMENTED = frozenset()


# ------------------------------------------------------------------ build
@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           str(DOCS), str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    return proc, out, time.perf_counter() - start


def test_docs_build_without_warnings(built):
    proc, out, seconds = built
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert proc.stderr.strip() == "", proc.stderr[-4000:]
    assert seconds < BUILD_BUDGET, f"docs build took {seconds:.0f} s"
    for page in ("index", "quickstart", "cli", "method", "model", "validation", "charts", "resonance",
                 "forced", "api"):
        assert (out / f"{page}.html").exists(), page


def test_api_page_documents_the_public_api(built):
    _, out, _ = built
    text = (out / "api.html").read_text()
    for name in ("hill.PeriodicSystem", "hill.PeriodicSystem.from_fourier", "hill.PeriodicSystem.first_order",
                 "hill.analyze", "hill.analyze_many", "hill.FloquetResult", "floquet_ref.analyze", "floquet_ref.monodromy",
                 "hill.Driveline", "hill.Driveline.offset", "hill.forced_response",
                 "hill.resonance.predict", "hill.resonance.verify", "hill.resonance.ResonanceTable.verify",
                 "hill.resonance.ResonanceTable.to_markdown", "hill.chart.stability_chart",
                 "hill.chart.StabilityChart.load", "hill.models.driveline_factory",
                 "hill.models.DrivelineFactory.hints", "hill.models.TwoDofFactory",
                 "hill.trace.trace_boundaries", "hill.cli.main"):
        assert f'id="{name}"' in text, name


def test_cli_reference_is_the_parsers_help(built):
    _, out, _ = built
    import html

    text = html.unescape(re.sub(r"<[^>]+>", "", (out / "cli.html").read_text()))
    parser = hill.cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        first = p.format_help().splitlines()[0]
        assert first in text, name
        assert hill.cli.EXAMPLES[name].splitlines()[2].strip() in text, name


# -------------------------------------------------------- parameter check
def _documented(doc, sections=("Parameters", "Other Parameters")) -> set[str]:
    names = set()
    for section in sections:
        for item in doc[section]:
            for part in item.name.split(","):
                part = part.strip().lstrip("*")
                if part:
                    names.add(part)
    return names


def _signature_names(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def _public_members(cls):
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, (classmethod, staticmethod)):
            yield name, member.__func__
        elif inspect.isfunction(member):
            yield name, member


def _public_callables():
    seen = set()
    for module in PUBLIC_MODULES:
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if inspect.ismodule(obj) or not callable(obj) or id(obj) in seen:
                continue
            if inspect.isclass(obj) and issubclass(obj, BaseException):
                continue
            seen.add(id(obj))
            qual = f"{obj.__module__}.{obj.__qualname__}"
            yield qual, obj


def _missing():
    """``{"module.qualname(param)"}`` for every undocumented public parameter."""
    missing = set()
    for qual, obj in _public_callables():
        if inspect.isclass(obj):
            doc = ClassDoc(obj, config={"show_class_members": False})
            described = _documented(doc)
            if dataclasses.is_dataclass(obj):
                described |= _documented(doc, ("Attributes",))
            own_init = "__init__" in vars(obj) and not dataclasses.is_dataclass(obj)
            if own_init or dataclasses.is_dataclass(obj):
                for p in _signature_names(obj):
                    if p not in described:
                        missing.add(f"{qual}({p})")
            for name, method in _public_members(obj):
                params = _signature_names(method)
                if not params:
                    continue
                mdoc = FunctionDoc(method)
                have = _documented(mdoc)
                for p in params:
                    if p not in have:
                        missing.add(f"{qual}.{name}({p})")
        else:
            have = _documented(FunctionDoc(obj))
            for p in _signature_names(obj):
                if p not in have:
                    missing.add(f"{qual}({p})")
    return missing


def test_walker_finds_an_undocumented_parameter():
    def documented(a, b):
        """Add.

        Parameters
        ----------
        a : float
        """

    assert _documented(FunctionDoc(documented)) == {"a"}
    assert [p for p in _signature_names(documented) if p not in _documented(FunctionDoc(documented))] == ["b"]


def test_every_public_parameter_is_documented():
    missing = _missing()
    new = sorted(missing - KNOWN_UNDOCUMENTED)
    assert not new, "undocumented public parameters:\n" + "\n".join(new)
    fixed = sorted(KNOWN_UNDOCUMENTED - missing)
    assert not fixed, "documented now, remove from KNOWN_UNDOCUMENTED:\n" + "\n".join(fixed)


# ------------------------------------------------------- cli.md examples
def _blocks(lang: str) -> list[str]:
    text = (DOCS / "cli.md").read_text()
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def test_cli_page_system_files_run(tmp_path, capsys):
    (json_text,) = _blocks("json")
    (toml_text,) = _blocks("toml")
    results = []
    for suffix, text in ((".json", json_text), (".toml", toml_text)):
        path = tmp_path / f"system{suffix}"
        path.write_text(text)
        out = __import__("io").StringIO()
        assert hill.cli.main(["point", "--system", str(path), "--method", "hill", "--format", "json"], out=out) == 0
        results.append(json.loads(out.getvalue()))
    # the two examples are the same damped Mathieu system
    assert results[0]["exponents"] == results[1]["exponents"]
    system = hill.PeriodicSystem.from_fourier(2.0, M=[[1.0]], C=[[0.1]], K={0: [[1.0]], 1: ([[-2.0]], [[0.0]])})
    assert results[0]["growth_rate"] == pytest.approx(hill.analyze(system, tol=1e-8).growth_rate, abs=1e-12)
