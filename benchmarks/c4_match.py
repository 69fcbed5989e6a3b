"""Connect Four: a long match of AlphaZero agents against alphabeta:4, from random openings.

    python benchmarks/c4_match.py [--agent CHECKPOINT ...] [--seeds 11 12 13 14] [--no-write]

Each seed is a 100-game match as the training command's final evaluation plays it
(``alphazero.match_player``: 2 random opening plies, each opening played twice with the
colours swapped, the arena's 256 simulations and the run's one-ply tactics), from openings
that the run's own evaluation (seed ``config.seed + 1``) did not use. The total comes with
Wilson's 95% interval on the score (a draw counts half). Prints a table; writes it to
RESULTS.md unless ``--no-write``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))  # the shared _report helpers beside this script
from _report import load_c4_agent, machine, markdown_table, write_section  # noqa: E402

from rlcourse import alphazero  # noqa: E402
from rlcourse.arena import make_player  # noqa: E402
from rlcourse.checkpoints import shipped_agent  # noqa: E402
from rlcourse.games import ConnectFour  # noqa: E402
from rlcourse.strength import wilson_interval  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", type=pathlib.Path, nargs="+", default=[shipped_agent("connect4")])
    parser.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13, 14])
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    torch.set_num_threads(1)
    game = ConnectFour()
    # Every file first, so that a bad one (or one without the run's final evaluation) ends it in one line before
    # any match is played.
    agents = [(path, *load_c4_agent(path, "c4_match.py", needs=("final_eval",))) for path in args.agent]
    rows = []
    for path, net, checkpoint, name in agents:
        config = checkpoint["config"]
        wins = draws = losses = 0
        for seed in args.seeds:
            r = alphazero.match_player(game, net, make_player("alphabeta:4", game), games=100,
                                       simulations=alphazero.ARENA_SIMULATIONS["connect4"], seed=seed,
                                       random_plies=2, win_in_one=config["win_in_one"],
                                       block_in_one=config["block_in_one"])
            print(f"{path.name} seed {seed}: {r}", flush=True)
            wins, draws, losses = wins + r.wins, draws + r.draws, losses + r.losses
        games = wins + draws + losses
        # Wilson's interval on the score, a draw counted as half a win (as ArenaResult's score)
        low, high = wilson_interval(round(wins + draws / 2), games)
        rows.append([f"{name} ({config['games_per_iteration']} games/iteration)", games, wins, draws, losses,
                     f"{(wins + draws / 2) / games:.3f} [{low:.3f}, {high:.3f}]",
                     f"{checkpoint['extra']['final_eval']['score']:.3f}"])
    table = markdown_table(["agent", "games", "wins", "draws", "losses", "score [95% Wilson]",
                            "the run's own 100-game final evaluation"], rows)
    print(table)
    if not args.no_write:
        write_section("c4_match", "\n\n".join([
            "## Connect Four: long matches against alphabeta:4",
            f"Command: `python benchmarks/c4_match.py --agent ... --seeds {' '.join(map(str, args.seeds))}`.",
            f"Machine: {machine()}.",
            f"{len(args.seeds)} matches of 100 games per agent (seeds {', '.join(map(str, args.seeds))}), each as "
            "the training command's final evaluation plays it: 2 random opening plies, each opening twice with the "
            "colours swapped, 256 simulations. The interval treats the games as independent (the paired games of "
            "an opening are not), so it is a little narrow.",
            table]))


if __name__ == "__main__":
    main()
