#!/usr/bin/env python3
"""Set up the project's virtual environment and run its main jobs.

Usage::

    python3 dev.py demo   # set up .venv if needed, then run the main job
    python3 dev.py test   # set up .venv if needed, then run the whole test suite

Both commands are idempotent: the environment in ``.venv`` is created once
and reinstalled only when ``pyproject.toml`` changes.  Only the Python
standard library is used here, so a fresh machine needs nothing but python3.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".installed-pyproject-sha256"


def _venv_python() -> Path:
    sub = "Scripts" if os.name == "nt" else "bin"
    return VENV / sub / ("python.exe" if os.name == "nt" else "python")


def _pyproject_hash() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def ensure_env() -> Path:
    """Create ``.venv`` and install the project with its test extra, once."""
    py = _venv_python()
    if not py.exists():
        print("dev.py: creating virtual environment in .venv", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    want = _pyproject_hash()
    if not STAMP.exists() or STAMP.read_text().strip() != want:
        print("dev.py: installing the project and its test dependencies", flush=True)
        subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
        subprocess.run(
            [str(py), "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]"], check=True
        )
        STAMP.write_text(want)
    return py


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"demo", "test"}:
        print(__doc__.strip())
        return 2
    py = ensure_env()
    if argv[0] == "demo":
        cmd = [str(py), "-m", "hill.demo", *argv[1:]]
    else:
        cmd = [str(py), "-m", "pytest", *argv[1:]]
    return subprocess.call(cmd, cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
