"""Pure MCTS against OpenSpiel's: simulations per second, side by side.

    python benchmarks/mcts_vs_openspiel.py [--simulations 2000] [--rounds 11]

For tic-tac-toe and Connect Four, one search from the initial position by each of

* rlcourse's pure MCTS: ``MCTS(game, RandomPlayouts(game), rule="uct", c=1.4)``;
* OpenSpiel's Python ``open_spiel.python.algorithms.mcts.MCTSBot`` with
  ``RandomRolloutEvaluator(n_rollouts=1)``;
* OpenSpiel's C++ ``pyspiel.MCTSBot`` with ``pyspiel.RandomRolloutEvaluator(1, seed)``,

all UCT with the same exploration constant, the same number of simulations, one
random playout per leaf, and OpenSpiel's MCTS-Solver off (``solve=False``: with it
on, a search can stop early once the root is proven, and the backup does more work).
The three run in turn in one process, their order rotating from round to round, with
a new seed each round; the table gives the median simulations per second over rounds
and the median of the per-round ratios. Also: the move each search would play in the
last round (the most visited), as a check that the three search the same game.

Prints the table and writes it to benchmarks/RESULTS.md. Needs ``pip install open-spiel``
(the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

import numpy as np
import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, positive_int, write_section  # noqa: E402

import pyspiel  # noqa: E402
from open_spiel.python.algorithms import mcts as os_mcts  # noqa: E402

from rlcourse.games import ConnectFour, TicTacToe  # noqa: E402
from rlcourse.mcts import MCTS, RandomPlayouts  # noqa: E402

C = 1.4  # UCT's exploration constant, rlcourse's default, given to all three
GAMES = [(TicTacToe(), "tic_tac_toe"), (ConnectFour(), "connect_four")]


def ours(game, simulations: int, seed: int) -> tuple[float, int]:
    """(seconds, the most visited move) of one rlcourse search from the initial position."""
    search = MCTS(game, RandomPlayouts(game), simulations, c=C, rule="uct", rng=np.random.default_rng(seed))
    start = time.perf_counter()
    counts = search.search(game.initial_state())
    return time.perf_counter() - start, int(counts.argmax())


def openspiel_python(os_game, simulations: int, seed: int) -> tuple[float, int]:
    evaluator = os_mcts.RandomRolloutEvaluator(n_rollouts=1, random_state=np.random.RandomState(seed))
    bot = os_mcts.MCTSBot(os_game, C, simulations, evaluator, solve=False, random_state=np.random.RandomState(seed))
    state = os_game.new_initial_state()
    start = time.perf_counter()
    root = bot.mcts_search(state)
    elapsed = time.perf_counter() - start
    assert root.explore_count == simulations
    return elapsed, int(root.best_child().action)


def openspiel_cpp(os_game, simulations: int, seed: int) -> tuple[float, int]:
    evaluator = pyspiel.RandomRolloutEvaluator(1, seed)
    bot = pyspiel.MCTSBot(os_game, evaluator, C, simulations, 10_000, False, seed, False)
    state = os_game.new_initial_state()
    start = time.perf_counter()
    root = bot.mcts_search(state)
    elapsed = time.perf_counter() - start
    assert root.explore_count == simulations
    return elapsed, int(root.best_child().action)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--simulations", type=positive_int, default=2000)
    parser.add_argument("--rounds", type=positive_int, default=11)
    args = parser.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()[0]
    names = ["rlcourse", "OpenSpiel Python", "OpenSpiel C++"]
    rows = []
    for game, os_name in GAMES:
        os_game = pyspiel.load_game(os_name)
        runners = {"rlcourse": lambda s: ours(game, args.simulations, s),
                   "OpenSpiel Python": lambda s: openspiel_python(os_game, args.simulations, s),
                   "OpenSpiel C++": lambda s: openspiel_cpp(os_game, args.simulations, s)}
        rate = {name: [] for name in names}
        moves = {}
        ours(game, 50, 0)  # warm up imports and caches
        for r in range(args.rounds):
            order = names[r % 3:] + names[:r % 3]
            for name in order:
                seconds, move = runners[name](1000 + r)
                rate[name].append(args.simulations / seconds)
                moves[name] = move  # OpenSpiel numbers the moves as we do: cells row by row, columns
        ratio_py = statistics.median(a / b for a, b in zip(rate["rlcourse"], rate["OpenSpiel Python"]))
        ratio_cpp = statistics.median(a / b for a, b in zip(rate["rlcourse"], rate["OpenSpiel C++"]))
        rows.append([game.name] + [f"{statistics.median(rate[n]):,.0f}" for n in names]
                    + [f"{ratio_py:.2f}x", f"{ratio_cpp:.3f}x", " / ".join(str(moves[n]) for n in names)])
        print(rows[-1], flush=True)
    body = f"""## Pure MCTS against OpenSpiel's

Command: `python benchmarks/mcts_vs_openspiel.py --simulations {args.simulations} --rounds {args.rounds}`
Machine: {machine()}, open-spiel {_version("open_spiel")}. Load average (1 minute) at the start: {load:.1f}
(other jobs share the machine: absolute rates move with it, ratios measured side by side much less).

Simulations per second of one search of {args.simulations:,} simulations from the initial position (UCT,
c = {C}, one random playout per leaf, OpenSpiel's solver off), median over {args.rounds} rounds with the three
run in turn in one process (rotating order, a new seed each round); the ratios are medians of the per-round
ratios of rlcourse's rate to OpenSpiel's. Last column: the move each would play, in the last round.

{markdown_table(["game", "rlcourse", "OpenSpiel Python MCTSBot", "OpenSpiel C++ MCTSBot",
                 "rlcourse / Python", "rlcourse / C++", "move (rlcourse / Python / C++)"], rows)}
"""
    print(body)
    write_section("mcts_vs_openspiel", body)


def _version(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package.replace("_", "-"))
    except PackageNotFoundError:
        return "unknown"


if __name__ == "__main__":
    main()
