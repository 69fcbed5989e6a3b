"""Run the book's chapters under nbval as part of ``pytest``.

The chapters are Jupytext MyST notebooks (``book/*.md``). Each one is converted
to ``_build/nbval/NAME.ipynb`` when pytest collects it, and nbval runs that
notebook cell by cell in a fresh kernel of the current environment
(``--nbval-lax``: a cell passes when it runs without error; chapters assert
their own claims).
"""

from __future__ import annotations

import pathlib

import jupytext
import nbformat
from nbval.plugin import IPyNbFile

ROOT = pathlib.Path(__file__).parent
BOOK = ROOT / "book"
BUILD = ROOT / "_build" / "nbval"


def _is_notebook(path: pathlib.Path) -> bool:
    with path.open(encoding="utf-8") as f:
        head = f.read(400)
    return head.startswith("---") and "jupytext:" in head


def pytest_collect_file(file_path: pathlib.Path, parent):
    if file_path.suffix != ".md" or file_path.parent != BOOK or not _is_notebook(file_path):
        return None
    BUILD.mkdir(parents=True, exist_ok=True)
    target = BUILD / f"{file_path.stem}.ipynb"
    nbformat.write(jupytext.read(file_path), target)
    return IPyNbFile.from_parent(parent, path=target, nodeid=str(file_path.relative_to(ROOT)))
