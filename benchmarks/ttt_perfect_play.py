"""AlphaZero on tic-tac-toe, judged exhaustively by perfect play, seed by seed.

    python benchmarks/ttt_perfect_play.py [--seeds 10] [--first-seed 0] [--simulations 64]

For each seed, trains ``rlcourse.alphazero`` with the tic-tac-toe defaults
(``Config(seed=SEED)``, two worker processes) and checks the trained player in
every position reachable with it as X or as O against any opponent
(``rlcourse.strength.exhaustive_check``): with the arena's search (PUCT,
``--simulations`` per move, no noise, most visited move) and with the network
alone (the policy head's favourite move). A position counts as an error when a
move the player may play there worsens its minimax value.

Prints a per-seed table and writes it to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, non_negative_int, positive_int, write_section  # noqa: E402

from rlcourse import alphazero  # noqa: E402
from rlcourse.games import TicTacToe  # noqa: E402
from rlcourse.strength import exhaustive_check  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=non_negative_int, default=0, help="seeds first-seed, ..., first-seed + seeds - 1")
    parser.add_argument("--simulations", type=positive_int, default=alphazero.ARENA_SIMULATIONS["tictactoe"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    game, table = TicTacToe(), {}
    rows, perfect_search, perfect_raw, seconds = [], 0, 0, []
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for seed in seeds:
        config = alphazero.Config(seed=seed)
        start = time.perf_counter()
        result = alphazero.train(config)
        seconds.append(time.perf_counter() - start)
        player = alphazero.AlphaZeroPlayer.as_trained(result.net, config, args.simulations)
        searched = exhaustive_check(game, lambda states: player.moves(game, states), table)
        raw_player = alphazero.AlphaZeroPlayer(result.net, 0)
        raw = exhaustive_check(game, lambda states: raw_player.moves(game, states), table)
        perfect_search += searched.perfect
        perfect_raw += raw.perfect
        rows.append([seed, f"{seconds[-1]:.0f}", result.games_played,
                     f"{searched.errors} / {searched.positions}", f"{raw.errors} / {raw.positions}"])
        print(f"seed {seed}: {seconds[-1]:.0f} s; with search: {searched}; network alone: {raw}", flush=True)
    seconds.sort()
    table_md = markdown_table(["seed", "training s", "self-play games", f"errors with search ({args.simulations} "
                               "simulations) / positions", "errors, network alone / positions"], rows)
    body = f"""## AlphaZero on tic-tac-toe, checked exhaustively against perfect play

Command: `python benchmarks/ttt_perfect_play.py --seeds {args.seeds} --first-seed {args.first_seed} --simulations {args.simulations}`
Machine: {machine()}.

Every position reachable with the trained player as X or as O against any opponent; an error is a position
where a move the player may play worsens the minimax value. Training: `alphazero.Config(seed=SEED)`, two
worker processes.

{table_md}

Perfect with search: **{perfect_search}/{args.seeds}** seeds ({seeds.start} to {seeds.stop - 1}; goal: at least 9
of 10); the network alone:
{perfect_raw}/{args.seeds}. Median training time {seconds[len(seconds) // 2]:.0f} s, longest {seconds[-1]:.0f} s
(budget: 120 s on 2 cores).
"""
    print(body)
    write_section(f"ttt_perfect_play_seeds{seeds.start}-{seeds.stop - 1}", body)


if __name__ == "__main__":
    main()
