"""The notebooks: generated from notebooks/build_notebooks.py, stored without outputs, and run.

Each notebook is executed with nbclient on a fresh kernel.  A cell that
raises fails the test, and so does a notebook that takes longer than its
budget (they take 10-25 s each on a 2-core machine).
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

#: Wall-clock budget per notebook, seconds (about three times the measured time,
#: for a loaded machine).
BUDGET = 90.0


def _builder():
    spec = importlib.util.spec_from_file_location("build_notebooks", NOTEBOOKS / "build_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BUILDER = _builder()
NAMES = sorted(BUILDER.NOTEBOOKS)


def test_four_notebooks_are_committed():
    assert len(NAMES) == 4
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_generated_and_has_no_outputs(name):
    path = NOTEBOOKS / name
    assert path.read_text() == BUILDER.render(BUILDER.NOTEBOOKS[name]), (
        f"{name} differs from notebooks/build_notebooks.py; regenerate it")
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None


@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs_within_budget(name, tmp_path):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = NotebookClient(nb, timeout=BUDGET, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - start
    assert elapsed < BUDGET, f"{name} took {elapsed:.0f} s"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if "image/png" in o.get("data", {})]
    assert images, f"{name} drew no figure"
