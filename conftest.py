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

The test command runs in two pytest-xdist workers (``-n 2 --dist loadscope`` in
``pyproject.toml``; ``-n 0`` runs in one process): each worker takes whole
files (a chapter's cells stay on one worker, in one kernel), the chapters first,
the heaviest first, then the browser test, then the unit tests and doctests. So
that two workers do not clash:

* each worker converts the chapters itself, each file written atomically
  (both write the same bytes; neither reads half a file);
* one worker at a time writes the execution cache (a file lock);
* a chapter's kernel gets ``RLCOURSE_MAX_PROCESSES=1`` and one torch thread
  (``OMP_NUM_THREADS=1``) per core it shares, so a chapter's own pool
  (``workers=2``) does not start processes on the core the other worker uses
  (:func:`rlcourse.backends.local_processes`; the results do not change);
* the browser test waits (the ``executed_chapters`` fixture) until every chapter
  of the run has finished on either worker before it builds the book, so the
  build takes their outputs from the cache rather than executing them again.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import time

import jupytext
import nbformat
import pytest
from nbval.plugin import IPyNbFile

_PASSED = pytest.StashKey[list]()

ROOT = pathlib.Path(__file__).parent
BOOK = ROOT / "book"
BUILD = ROOT / "_build" / "nbval"
EXECUTION_CACHE = ROOT / "_build" / ".jupyter_cache"
FINISHED = BUILD / "finished"
"""Under xdist, ``FINISHED / RUN_ID / NAME``: chapter ``NAME`` of this run has finished (all its cells run)."""

#: The chapters, heaviest first (by their measured times), so that the two workers end together; only the order
#: of the run depends on it. Every chapter is listed (tests/test_conftest.py); one left out would run last.
CHAPTER_ORDER = ("selfplay", "ppo", "connect_four", "offpolicy_actor_critic", "value_based", "reinforce",
                 "actor_critic", "mc_td", "function_approximation", "mcts", "concepts", "bandits", "mdp", "scaling")


def _run_id(config) -> str | None:
    """The id the xdist workers of one run share, or None outside xdist."""
    workerinput = getattr(config, "workerinput", None)
    return None if workerinput is None else str(workerinput["testrunuid"])


@contextlib.contextmanager
def _locked(path: pathlib.Path):
    """Hold an exclusive lock on ``path`` (created if needed) across processes, where the system has ``fcntl``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not on POSIX: no lock (the workers rarely finish a chapter at the same instant)
        yield
        return
    with path.open("a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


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
        from rlcourse.files import write_atomic

        source = self.path
        BUILD.mkdir(parents=True, exist_ok=True)
        converted = BUILD / f"{source.stem}.ipynb"
        write_atomic(converted, nbformat.writes(jupytext.read(source)))  # the other worker may be reading it
        self.path = converted
        try:
            yield from super().collect()
        finally:
            self.path = source

    def setup(self):
        """Start the chapter's kernel; under xdist, with one process and one torch thread per core shared."""
        count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        if count <= 1:
            return super().setup()
        share = str(max(1, (os.cpu_count() or 1) // count))
        saved = {name: os.environ.get(name) for name in ("RLCOURSE_MAX_PROCESSES", "OMP_NUM_THREADS")}
        os.environ.update(RLCOURSE_MAX_PROCESSES=share, OMP_NUM_THREADS=share)  # the kernel inherits them
        try:
            super().setup()
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value


def pytest_collect_file(file_path: pathlib.Path, parent):
    if file_path.suffix == ".md" and file_path.parent == BOOK and _is_notebook(file_path):
        return MystNotebook.from_parent(parent, path=file_path)
    return None


def _cache_executed_chapter(source: pathlib.Path, cells: list) -> None:
    """Store ``source`` with the outputs nbval collected for its code ``cells`` in the book's execution cache."""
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
    with _locked(EXECUTION_CACHE.parent / ".jupyter_cache.lock"):  # the other xdist worker may be writing too
        _store(nb, source)


def _store(nb, source: pathlib.Path) -> None:
    """Put the executed notebook ``nb`` of ``source`` in the execution cache (hold the cache's lock)."""
    from jupyter_cache import get_cache
    from jupyter_cache.base import CacheBundleIn
    from jupyter_cache.cache.db import NbCacheRecord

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
        if not isinstance(parent, MystNotebook):
            return
        siblings = [i for i in item.session.items if i.parent is parent]
        run = _run_id(item.config)
        if call.when == "teardown" and item is siblings[-1] and run is not None:  # cached or not: finished
            (FINISHED / run).mkdir(parents=True, exist_ok=True)
            (FINISHED / run / parent.path.stem).touch()
        if call.when != "call":
            return
        passed = parent.stash.setdefault(_PASSED, [])
        if outcome.get_result().passed:
            passed.append(item)
        if item is siblings[-1] and passed == siblings:  # a partial run (-k) is refused by the cell count
            try:
                _cache_executed_chapter(parent.path, siblings)
            except Exception as error:  # the cache is an optimisation: never fail a test run over it
                print(f"\nnote: could not cache the outputs of {parent.path.name}: {error}")


def pytest_sessionstart(session):
    if _run_id(session.config) is None:  # the controller (or a run in one process): forget earlier runs' marks
        shutil.rmtree(FINISHED, ignore_errors=True)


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


def _order(item) -> tuple:
    """Where ``item`` runs: the chapters (heaviest first), the browser test, then the rest as collected."""
    if isinstance(getattr(item, "parent", None), MystNotebook):
        stem = item.path.stem
        return 0, CHAPTER_ORDER.index(stem) if stem in CHAPTER_ORDER else len(CHAPTER_ORDER)
    return (1, 0) if item.path.name == "test_browser.py" else (2, 0)


def pytest_collection_modifyitems(session, config, items):
    """Run the chapters first, then the browser test once they have filled the execution cache, then the rest
    (see the module's docstring); mark the chapters' cells, the browser test and :data:`SLOW_DOCTESTS` as
    slow."""
    items.sort(key=_order)  # stable: a chapter's cells, and each file's tests, keep their order
    for item in items:
        if (isinstance(getattr(item, "parent", None), MystNotebook) or item.path.name == "test_browser.py"
                or item.nodeid in SLOW_DOCTESTS):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def executed_chapters(request) -> None:
    """Wait until every chapter of this run has finished (on either xdist worker), so that the execution cache
    holds what they produced. In one process the chapters have already run (they come first); under xdist
    the chapters are handed out before the browser test, so none of them waits behind it on its worker. After
    ``RLCOURSE_CHAPTER_WAIT`` seconds (default 1800) it stops waiting: the book build then executes whatever
    is missing itself."""
    run = _run_id(request.config)
    if run is None:
        return
    chapters = {item.path.stem for item in request.session.items if isinstance(item.parent, MystNotebook)}
    deadline = time.monotonic() + float(os.environ.get("RLCOURSE_CHAPTER_WAIT", "1800"))
    while time.monotonic() < deadline:
        if all((FINISHED / run / name).exists() for name in chapters):
            return
        time.sleep(1)
    missing = sorted(name for name in chapters if not (FINISHED / run / name).exists())
    print(f"\nnote: stopped waiting for the chapters {', '.join(missing)}: the book build executes them")
