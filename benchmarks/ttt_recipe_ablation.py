"""What each choice of the tic-tac-toe AlphaZero recipe buys, judged exhaustively by perfect play.

    python benchmarks/ttt_recipe_ablation.py [--seeds 5] [--first-seed 100]

Trains the recipe (``alphazero.Config()``) and variants with one choice undone,
on the same seeds (by default 100 onwards: seeds the recipe was not tuned on),
and checks each trained player in every reachable position
(``rlcourse.strength.exhaustive_check``), with the arena's search and alone.
Prints a table and writes it to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, non_negative_int, positive_int, write_section  # noqa: E402

from rlcourse import alphazero  # noqa: E402
from rlcourse.games import TicTacToe  # noqa: E402
from rlcourse.strength import exhaustive_check  # noqa: E402

VARIANTS = {
    "the recipe": {},
    "no random self-play openings (opening_plies=0)": {"opening_plies": 0},
    "value target z alone (q_mix=0)": {"q_mix": 0.0},
    "with the 55% gate (gate=True)": {"gate": True},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=5)
    parser.add_argument("--first-seed", type=non_negative_int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(1)
    game, table = TicTacToe(), {}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    sims = alphazero.ARENA_SIMULATIONS["tictactoe"]
    rows = []
    for name, change in VARIANTS.items():
        perfect, searched_errors, alone_errors, seconds = 0, [], [], []
        for seed in seeds:
            start = time.perf_counter()
            net = alphazero.train(alphazero.Config(seed=seed, **change)).net
            seconds.append(time.perf_counter() - start)
            players = alphazero.AlphaZeroPlayer(net, sims), alphazero.AlphaZeroPlayer(net, 0)
            searched, alone = (exhaustive_check(game, lambda states, p=p: p.moves(game, states), table)
                               for p in players)
            perfect += searched.perfect
            searched_errors.append(searched.errors)
            alone_errors.append(alone.errors)
            print(f"{name}, seed {seed}: with search {searched}; alone {alone}", flush=True)
        rows.append([name, f"{perfect}/{len(seeds)}", " ".join(map(str, searched_errors)),
                     " ".join(map(str, alone_errors)), f"{statistics.median(seconds):.0f}"])
    table_md = markdown_table(["variant", "perfect with search", f"errors with search ({sims} simulations), by seed",
                               "errors of the network alone, by seed", "median training s"], rows)
    body = f"""## The tic-tac-toe recipe, one choice at a time

Command: `python benchmarks/ttt_recipe_ablation.py --seeds {args.seeds} --first-seed {args.first_seed}`
Machine: {machine()}.

Each variant undoes one choice of `alphazero.Config()` and trains on seeds {seeds.start} to {seeds.stop - 1};
errors are positions, among all those the player can face as X or as O, where its move worsens the minimax value.

{table_md}
"""
    print(body)
    write_section("ttt_recipe_ablation", body)


if __name__ == "__main__":
    main()
