"""Sphinx configuration of the hill documentation.

Build (the test suite does this, with warnings as errors)::

    .venv/bin/python -m sphinx -W -b html docs docs/_build/html

Markdown pages are read by MyST, docstrings by numpydoc.  The CLI reference
(``cli.md``) renders each subcommand's ``--help`` with the ``hill-help``
directive defined below, so it cannot drift from the parser.
"""

from __future__ import annotations

import sys
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the docs describe this checkout, installed or not

project = "hill"
author = "the hill developers"
copyright = "the hill developers"  # noqa: A001 - Sphinx's name
release = version = "0.1.0"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "resonance_example.md", "figures/summary.md", "**/.ipynb_checkpoints"]

myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path: list[str] = []
# the source of docs pages is in the repository; no need to copy it
html_copy_source = False
html_show_sourcelink = False


class HillHelp(Directive):
    """``hill-help SUBCOMMAND``: the ``--help`` text of ``hill SUBCOMMAND`` (or of ``hill``)."""

    required_arguments = 1

    def run(self):
        from hill.cli import build_parser

        parser = build_parser()
        name = self.arguments[0]
        if name != "hill":
            sub = next(a for a in parser._actions if a.dest == "command")
            if name not in sub.choices:
                raise self.error(f"unknown hill subcommand {name!r}")
            parser = sub.choices[name]
        text = parser.format_help()
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


def setup(app):
    app.add_directive("hill-help", HillHelp)
    return {"parallel_read_safe": True}
