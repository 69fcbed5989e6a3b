"""Build the set of decisive Connect Four positions, labelled by the solver.

    python benchmarks/c4_decisive_positions.py [--target 1500] [--seed 0] [--max-minutes M]

Game ``i`` is played with ``numpy.random.default_rng([seed, i])``: a ply drawn
uniformly from 10 to 30, then that many uniformly random legal moves. The position
reached is skipped if the game ended on the way or at it, or if an earlier game
reached the same position. Otherwise :func:`rlcourse.strength.label` labels
every legal move, and the position is kept if it is *decisive*: its moves'
outcome classes are not all equal. A kept position goes to the ``train`` split
(held aside for learning curves) with probability 1/3, else to ``test``.

Rows are appended to ``rlcourse/data/connect4_decisive.csv`` as they are found
and the last game done is written to a ``.progress`` file beside it, so a stopped
run resumes where it was (with the same seed). Columns:

=============  ===============================================================
``moves``      the move string, columns 1-7 (Pons' notation)
``ply``        moves played
``outcome``    the position's outcome for the player to move: 1, 0, -1
``columns``    7 characters, one per column: W, D, L (the mover's outcome after playing it) or ``-`` (full)
``win_now``    1 if the mover has a move that wins at once
``must_block`` 1 if the opponent threatens to win at one column only, and the mover cannot win at once
``split``      ``train`` or ``test``
``game``       the game index ``i`` that produced it
=============  ===============================================================
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import time

import numpy as np

from rlcourse.games import ConnectFour
from rlcourse.solver import Position, Solver
from rlcourse.strength import label

OUT = pathlib.Path(__file__).resolve().parents[1] / "rlcourse" / "data" / "connect4_decisive.csv"
FIELDS = ["moves", "ply", "outcome", "columns", "win_now", "must_block", "split", "game"]


def random_position(game: ConnectFour, seed: int, index: int):
    """Game ``index``'s position and move string, and its split draw; the position is None if the game ended."""
    rng = np.random.default_rng([seed, index])
    ply = int(rng.integers(10, 31))
    state, moves = game.initial_state(), ""
    for _ in range(ply):
        action = int(rng.choice(game.legal_actions(state)))
        state, moves = game.next_state(state, action), moves + str(action + 1)
        if state.winner is not None:
            return None, moves, None
    return state, moves, ("train" if rng.random() < 1 / 3 else "test")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=int, default=1500, help="decisive positions to collect")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-minutes", type=float, default=None, help="stop (resumably) after this long")
    parser.add_argument("--out", type=pathlib.Path, default=OUT)
    args = parser.parse_args()

    game = ConnectFour()
    progress = args.out.with_suffix(".progress")
    seen, rows = set(), 0
    if args.out.exists() and progress.exists():
        start = int(progress.read_text().split()[0]) + 1
        with args.out.open() as f:
            rows = sum(1 for _ in csv.DictReader(f))
    else:
        start = 0
        with args.out.open("w", newline="") as f:
            csv.writer(f).writerow(FIELDS)
    # Positions of earlier games count as seen, decisive or not: replay them (random play is cheap).
    for i in range(start):
        state, _, _ = random_position(game, args.seed, i)
        if state is not None:
            seen.add(Position.from_state(state).key())
    t0, solve_s = time.perf_counter(), 0.0
    i = start
    while rows < args.target:
        if args.max_minutes is not None and time.perf_counter() - t0 > 60 * args.max_minutes:
            print(f"stopped after {args.max_minutes} minutes; run again to resume")
            break
        state, moves, split = random_position(game, args.seed, i)
        if state is not None and (key := Position.from_state(state).key()) not in seen:
            seen.add(key)
            t = time.perf_counter()
            p = label(moves, Solver(), split)
            solve_s += time.perf_counter() - t
            if p.decisive:
                with args.out.open("a", newline="") as f:
                    csv.writer(f).writerow([p.moves, p.ply, p.outcome, p.columns, int(p.win_now), int(p.must_block),
                                            p.split, i])
                rows += 1
        progress.write_text(f"{i} {rows}\n")
        if i % 50 == 0:
            print(f"game {i}: {rows} decisive positions, {solve_s:.0f} s solving, "
                  f"{time.perf_counter() - t0:.0f} s in all", flush=True)
        i += 1
    print(f"done: {rows} decisive positions from games {start}..{i - 1}, {solve_s:.0f} s solving this run, "
          f"{time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
