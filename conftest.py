"""Run the book's chapters under nbval as part of ``pytest``.

The chapters are Jupytext MyST notebooks (``book/*.md``). Each one is converted
to ``_build/nbval/NAME.ipynb`` when pytest collects it, and nbval runs that
notebook cell by cell in a fresh kernel of the current environment
(``--nbval-lax``: a cell passes when it runs without error; chapters assert
their own claims).

When every cell of a chapter has passed, its executed notebook (the outputs
nbval collected) goes into the book build's execution cache,
``_build/.jupyter_cache``, under the key that ``jupyter-book build`` computes
from the chapter's code. The book built right after the tests (the browser
test does) then reuses those outputs instead of executing every chapter a
second time. The cache is keyed by the code, so a changed chapter re-executes.
"""

from __future__ import annotations

import pathlib
import shutil

import jupytext
import nbformat
import pytest
from nbval.plugin import IPyNbFile

_PASSED = pytest.StashKey[list]()

ROOT = pathlib.Path(__file__).parent
BOOK = ROOT / "book"
BUILD = ROOT / "_build" / "nbval"
EXECUTION_CACHE = ROOT / "_build" / ".jupyter_cache"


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


def _cache_executed_chapter(source: pathlib.Path, cells: list) -> None:
    """Store ``source`` with the outputs nbval collected for its code ``cells`` in the book's execution cache."""
    from jupyter_cache import get_cache
    from jupyter_cache.base import CacheBundleIn
    from jupyter_cache.cache.db import NbCacheRecord
    from myst_nb.core.read import read_myst_markdown_notebook

    nb = read_myst_markdown_notebook(source.read_text(encoding="utf-8"), path=source)  # as the build reads it
    code = [c for c in nb.cells if c.cell_type == "code"]
    if len(code) != len(cells) or any(c.source.strip() != item.cell.source.strip() for c, item in zip(code, cells)):
        return  # the two readers disagree about the cells: let the build execute the chapter itself
    for count, (cell, item) in enumerate(zip(code, cells), start=1):
        cell.outputs = [nbformat.from_dict(out) for out in (item.test_outputs or [])]
        cell.execution_count = count
        for out in cell.outputs:
            if out.get("output_type") == "execute_result":
                out["execution_count"] = count
    cache = get_cache(str(EXECUTION_CACHE))
    _, hashkey = cache.create_hashed_notebook(nb)
    try:  # an earlier record of the same code: replace it
        cache.remove_cache(cache.match_cache_notebook(nb).pk)
    except KeyError:
        pass
    shutil.rmtree(EXECUTION_CACHE / "executed" / hashkey, ignore_errors=True)  # a folder left by an interrupted run
    for record in cache.list_cache_records():  # a record whose notebook is gone would stop the book build
        folder = EXECUTION_CACHE / "executed" / record.hashkey
        if not folder.is_dir() or not any(folder.iterdir()):
            NbCacheRecord.remove_record(record.pk, cache.db)
            shutil.rmtree(folder, ignore_errors=True)
    cache.cache_notebook_bundle(CacheBundleIn(nb, str(source)), check_validity=False, overwrite=True)


class _ChapterCache:
    """A global plugin (a conftest's own report hooks would only see items under its folder, and nbval's cell
    items live under ``_build/nbval``): caches each chapter once all of its cells have passed."""

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_makereport(self, item, call):
        outcome = yield
        parent = getattr(item, "parent", None)
        if not isinstance(parent, MystNotebook) or call.when != "call":
            return
        passed = parent.stash.setdefault(_PASSED, [])
        if outcome.get_result().passed:
            passed.append(item)
        siblings = [i for i in item.session.items if i.parent is parent]
        if item is siblings[-1] and passed == siblings:  # a partial run (-k) is refused by the cell count
            try:
                _cache_executed_chapter(parent.path, siblings)
            except Exception as error:  # the cache is an optimisation: never fail a test run over it
                print(f"\nnote: could not cache the outputs of {parent.path.name}: {error}")


def pytest_configure(config):
    config.pluginmanager.register(_ChapterCache(), "rlcourse-chapter-cache")
    config.addinivalue_line("markers", "slow: a chapter, the browser test, or a test or doctest that trains a "
                                       "learner for seconds or starts processes; `pytest -m \"not slow\"` is the fast "
                                       "loop for editing the package")


#: The doctests that train a learner (every learner module's example, a run, the sweeps), by node id: the
#: module's path and the docstring's dotted name. Slow, like the tests that train. (No doctest starts processes:
#: ``backends``' example plays its games in this process, in a few milliseconds.)
SLOW_DOCTESTS = frozenset({
    "rlcourse/reinforce.py::rlcourse.reinforce",
    "rlcourse/a2c.py::rlcourse.a2c",
    "rlcourse/ppo.py::rlcourse.ppo",
    "rlcourse/dqn.py::rlcourse.dqn",
    "rlcourse/ddpg.py::rlcourse.ddpg",
    "rlcourse/td3.py::rlcourse.td3",
    "rlcourse/sac.py::rlcourse.sac",
    "rlcourse/runs.py::rlcourse.runs",
    "rlcourse/sweep.py::rlcourse.sweep",
    "rlcourse/sweep.py::rlcourse.sweep.sweep_in_memory",
})


def pytest_collection_modifyitems(session, config, items):
    """Run the browser test last, after the chapters have filled the execution cache; mark the chapters' cells,
    the browser test and :data:`SLOW_DOCTESTS` as slow."""
    items.sort(key=lambda item: item.path.name == "test_browser.py")
    for item in items:
        if (isinstance(getattr(item, "parent", None), MystNotebook) or item.path.name == "test_browser.py"
                or item.nodeid in SLOW_DOCTESTS):
            item.add_marker(pytest.mark.slow)
