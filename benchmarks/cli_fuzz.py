"""A long run of the command-line fuzz test, with fresh random cases: how many were tried, how many failed.

    python benchmarks/cli_fuzz.py [--cases 2000]

Runs ``tests/test_cli_fuzz.py`` under pytest with ``RLCOURSE_FUZZ_CASES`` cases and
``RLCOURSE_FUZZ_RANDOM=1`` (the test command itself replays the same 50 cases on every
run), reads Hypothesis' statistics, prints a table and writes it to benchmarks/RESULTS.md.
A failure is printed in full by pytest (Hypothesis shrinks it to a small argument list).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, positive_int, write_section  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=positive_int, default=2000)
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "tests/test_cli_fuzz.py",
                           "--hypothesis-show-statistics"], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "RLCOURSE_FUZZ_CASES": str(args.cases), "RLCOURSE_FUZZ_RANDOM": "1"})
    seconds = time.perf_counter() - start
    out = done.stdout + done.stderr
    counts = re.search(r"(\d+) passing, (\d+) failing, and (\d+) invalid", out)
    if counts is None:
        sys.exit(f"could not read Hypothesis' statistics:\n{out[-3000:]}")
    passing, failing, invalid = (int(x) for x in counts.groups())
    events = re.findall(r"\* ([\d.]+)%, (.+)", out)
    print(out[-4000:] if done.returncode else "")
    table = markdown_table(["cases run", "failing", "rejected by the generator", "pytest", "wall time"],
                           [[passing + failing, failing, invalid, "passed" if done.returncode == 0 else "FAILED",
                             f"{seconds:.0f} s"]])
    spread = markdown_table(["what ran", "share of cases"], [[what, f"{share}%"] for share, what in events[:20]])
    print(table)
    print(spread)
    if not args.no_write:
        write_section("cli_fuzz", f"""## The command line, fuzzed

`python benchmarks/cli_fuzz.py --cases {args.cases}` ({machine()}): Hypothesis generates argument lists
for every subcommand (valid, invalid and mixed) and typed moves for `play`, runs each through
`rlcourse.cli.main`, and requires exit 0, or exit 2 with exactly one `rlcourse: error: ...` line and
no traceback (`tests/test_cli_fuzz.py`). Fresh random cases (the test command replays 120 fixed ones).

{table}

What the cases ran, and how they ended:

{spread}

Found and fixed while writing the test: an infinite `--lr` (NaN weights, then a traceback in PPO's
distribution and in AlphaZero's search), `alphabeta:D` on tic-tac-toe (it indexed Connect Four's
lines), a binary `--openings` file (a UnicodeDecodeError), and an argument holding a carriage return,
which argparse echoed into the error line and so split it in two (control characters are now escaped).
""")
    sys.exit(done.returncode)


if __name__ == "__main__":
    main()
