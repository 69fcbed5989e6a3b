"""Time the README's commands on a fresh clone: install, test, and book builds.

    python benchmarks/book_times.py

Clones the repository's committed HEAD into a temporary folder, makes a fresh
virtual environment, and times (shared/BENCHMARKS.md, "The book"):

* the README's install command (reported separately),
* the README's test command (``pytest``: unit tests, doctests, every chapter),
* each chapter alone under nbval (budget: 2 minutes each),
* a full book build with every notebook executed, a rebuild from the cache, and a
  rebuild after a code change in one chapter (only that chapter executes).

Prints a table and writes it to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, write_section  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]


def timed(cmd: str, cwd: pathlib.Path, env: dict) -> float:
    start = time.perf_counter()
    subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    work = pathlib.Path(tempfile.mkdtemp())
    clone = work / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    subprocess.run([sys.executable, "-m", "venv", str(work / "venv")], check=True)
    env = {**os.environ, "PATH": f"{work / 'venv' / 'bin'}:{os.environ['PATH']}", "VIRTUAL_ENV": str(work / "venv")}
    install = 'pip install -e ".[dev]" -c constraints.txt'
    rows = [[f"install: `{install}`", f"{timed(install, clone, env):.0f}"]]
    rows.append(["test: `pytest` (everything)", f"{timed('pytest', clone, env):.0f}"])
    for chapter in sorted((clone / "book").glob("*.md")):
        if "jupytext:" in chapter.read_text()[:400]:
            rows.append([f"one chapter: `pytest book/{chapter.name}`",
                         f"{timed(f'pytest book/{chapter.name}', clone, env):.0f}"])
    rows.append(["book, full build: `jupyter-book build .` (every notebook executed)",
                 f"{timed('rm -rf _build && jupyter-book build . -W -n --keep-going', clone, env):.0f}"])
    rows.append(["book, rebuild with nothing changed (notebooks from the cache)",
                 f"{timed('jupyter-book build . -W -n --keep-going', clone, env):.0f}"])
    with open(clone / "book" / "concepts.md", "a", encoding="utf-8") as f:  # new code: only this chapter re-runs
        f.write("\n```{code-cell} ipython3\nassert 1 + 1 == 2\n```\n")
    rows.append(["book, rebuild after a code change in one chapter (only that chapter executes)",
                 f"{timed('jupyter-book build . -W -n --keep-going', clone, env):.0f}"])
    body = f"""## The README's commands on a fresh clone

Command: `python benchmarks/book_times.py`
Machine: {machine()}.

{markdown_table(["step", "seconds"], rows)}

Budgets: the test command within 10 minutes, each chapter within 2 minutes.
"""
    print(body)
    write_section("book_times", body)


if __name__ == "__main__":
    main()
