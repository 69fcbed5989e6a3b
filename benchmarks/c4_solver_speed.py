"""Speed of the pure-Python Connect Four solver (rlcourse.solver) on positions from random games.

    python benchmarks/c4_solver_speed.py [--positions 6]

For each ply (10, 14, 20, 30): positions from seeded uniformly random games that
have not ended, each solved weakly (the outcome, ``Solver.outcome``) and move by
move (``Solver.move_outcomes``, what labelling the decisive set costs), each
with a fresh transposition table. Also the exact score (``Solver.score``) of the
lines of Pons' test sets quoted in tests/test_solver.py. Prints a table and
writes it to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, non_negative_int, positive_int, write_section  # noqa: E402

from rlcourse.games import ConnectFour  # noqa: E402
from rlcourse.solver import Position, Solver  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def positions_at(game, ply: int, n: int, seed: int) -> list[Position]:
    rng, out = np.random.default_rng([seed, ply]), []
    while len(out) < n:
        s = game.initial_state()
        while s.winner is None and s.moves < ply:
            s = game.next_state(s, int(rng.choice(game.legal_actions(s))))
        if s.winner is None:
            out.append(Position.from_state(s))
    return out


def timed(method, pos):
    solver = Solver()
    start = time.perf_counter()
    getattr(solver, method)(pos)
    return time.perf_counter() - start, solver.nodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--positions", type=positive_int, default=6, help="positions per ply")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    args = parser.parse_args()
    game = ConnectFour()
    rows = []
    for ply in (30, 20, 14, 10):
        for method in ("outcome", "move_outcomes"):
            runs = [timed(method, p) for p in positions_at(game, ply, args.positions, args.seed)]
            seconds, nodes = [r[0] for r in runs], [r[1] for r in runs]
            rows.append([ply, f"`{method}`", len(runs), f"{statistics.median(seconds) * 1000:,.1f}",
                         f"{max(seconds) * 1000:,.1f}", f"{statistics.median(nodes):,.0f}",
                         f"{sum(nodes) / sum(seconds):,.0f}"])
            print(rows[-1], flush=True)
    sys.path.insert(0, str(ROOT / "tests"))
    from test_solver import TEST_L2_R1, TEST_L3_R1  # the published lines, kept in one place

    for name, text in (("Test_L3_R1", TEST_L3_R1), ("Test_L2_R1", TEST_L2_R1)):
        lines = [line.split() for line in text.strip().splitlines()]
        runs = [timed("score", Position.from_moves(moves)) for moves, _ in lines]
        seconds, nodes = [r[0] for r in runs], [r[1] for r in runs]
        rows.append([f"Pons {name}", "`score` (exact)", len(runs), f"{statistics.median(seconds) * 1000:,.1f}",
                     f"{max(seconds) * 1000:,.1f}", f"{statistics.median(nodes):,.0f}",
                     f"{sum(nodes) / sum(seconds):,.0f}"])
        print(rows[-1], flush=True)
    table = markdown_table(["ply", "solve", "positions", "median ms", "max ms", "median nodes", "nodes/s"], rows)
    print(table)
    write_section("c4_solver_speed", f"""## Connect Four solver speed (pure Python)

Command: `python benchmarks/c4_solver_speed.py --positions {args.positions}`
Machine: {machine()}.

Positions from uniformly random games that have not ended at that ply (seed {args.seed}); a fresh transposition
table per position. `outcome` is the weak solve (win, draw or loss), `move_outcomes` the weak solve of every move
(what labelling a decisive position costs). The machine was shared with other jobs: times are noisy.

{table}
""")


if __name__ == "__main__":
    main()
