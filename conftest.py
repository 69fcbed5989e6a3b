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


class MystNotebook(IPyNbFile):
    """An nbval notebook read from a Jupytext MyST file.

    The node keeps the ``.md`` path, so ``pytest book/reinforce.md`` selects a
    chapter and the kernel starts in ``book/`` as it does in the book build;
    nbval reads the converted ``.ipynb`` while it collects the cells.
    """

    def collect(self):
        source = self.path
        BUILD.mkdir(parents=True, exist_ok=True)
        converted = BUILD / f"{source.stem}.ipynb"
        nbformat.write(jupytext.read(source), converted)
        self.path = converted
        try:
            yield from super().collect()
        finally:
            self.path = source


def pytest_collect_file(file_path: pathlib.Path, parent):
    if file_path.suffix == ".md" and file_path.parent == BOOK and _is_notebook(file_path):
        return MystNotebook.from_parent(parent, path=file_path)
    return None
