"""Connect Four: how well an agent's value head fits games it has not trained on, and how it values draws.

    python benchmarks/c4_value_fit.py [--agent CHECKPOINT ...] [--games 128] [--no-write]

For each checkpoint (default: the shipped agent), ``--games`` fresh self-play games are played with the run's own
self-play settings (``alphazero.self_play_chunk``, seeded apart from any training seed), and the network's losses on
them are set beside the training losses that the run recorded for its last iteration (on its replay window):

- value loss, :math:`(t - v)^2` with the run's target :math:`t = (1 - m) z + m \\hat q`;
- policy loss, :math:`-\\boldsymbol\\pi^\\top \\log \\mathbf{p}`;
- the share of the fresh games that end in a draw.

A fresh-game value loss well above the training one means the value head fits its window more than the game: more
games per iteration (fewer reuses of each position) is the usual cure. Then, on every decisive position of the
shipped set whose best result is a draw, the mean value after a drawing move and after a losing one (from the
mover's view; the solver's labels), to show whether the head tells a held draw from a loss.
Prints a table; writes it to RESULTS.md unless ``--no-write``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np
import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))  # the shared _report helpers beside this script
from _report import load_c4_agent, machine, markdown_table, positive_int, write_section  # noqa: E402

from rlcourse.alphazero import Config, self_play_chunk, self_play_settings  # noqa: E402
from rlcourse.checkpoints import shipped_agent  # noqa: E402
from rlcourse.games import ConnectFour  # noqa: E402
from rlcourse.strength import decisive_positions, values_after_moves  # noqa: E402

FRESH_SEED = 10_000  # the fresh games' seed: no run draws its chunk seeds this way


def fresh_losses(game, net, config: Config, games: int) -> dict:
    planes, pi, z, q = self_play_chunk(game, net, games, self_play_settings(config), seed=FRESH_SEED)
    with torch.no_grad():
        logits, v = net(torch.as_tensor(planes))
    target = (1 - config.q_mix) * z + config.q_mix * q
    return {"value_loss": float(((torch.as_tensor(target) - v) ** 2).mean()),
            "policy_loss": float(-(torch.as_tensor(pi) * torch.log_softmax(logits, -1)).sum(-1).mean()),
            "draw_share": float(np.mean(z == 0))}


def values_on_draws(game, net) -> dict:
    """Mean value, to the mover, after a drawing move and after a losing one, where a draw is the best."""
    after = values_after_moves(game, net, [p for p in decisive_positions("all") if p.outcome == 0])
    return {"draw_moves": len(after["D"]), "loss_moves": len(after["L"]),
            "value_after_draw": float(after["D"].mean()), "value_after_loss": float(after["L"].mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", type=pathlib.Path, nargs="+", default=[shipped_agent("connect4")])
    parser.add_argument("--games", type=positive_int, default=128)
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    torch.set_num_threads(1)
    game = ConnectFour()
    # Every file first, so that a bad one (or one without the run's training record) ends it in one line before
    # any game is played.
    agents = [load_c4_agent(path, "c4_value_fit.py", needs=("iterations",)) for path in args.agent]
    rows = []
    for net, checkpoint, name in agents:
        config = Config(**checkpoint["config"])
        last = checkpoint["extra"]["iterations"][-1]
        fresh = fresh_losses(game, net, config, args.games)
        draws = values_on_draws(game, net)
        rows.append([f"{config.games_per_iteration} games/iteration, {config.train_steps} steps"
                     f" ({name})",
                     f"{last['value_loss']:.3f}", f"{fresh['value_loss']:.3f}",
                     f"{fresh['value_loss'] / last['value_loss']:.2f}",
                     f"{last['policy_loss']:.3f}", f"{fresh['policy_loss']:.3f}", f"{fresh['draw_share']:.1%}",
                     f"{draws['value_after_draw']:+.2f} ({draws['draw_moves']})",
                     f"{draws['value_after_loss']:+.2f} ({draws['loss_moves']})"])
    header = ["agent", "value loss, training window", "value loss, fresh games", "ratio",
              "policy loss, training", "policy loss, fresh", "positions from drawn games",
              "value after a drawing move", "value after a losing move"]
    table = markdown_table(header, rows)
    print(table)
    if not args.no_write:
        write_section("c4_value_fit", "\n\n".join([
            "## Connect Four: the value head on fresh games and on held draws",
            f"Command: `python benchmarks/c4_value_fit.py --games {args.games}` (with `--agent` for each run).",
            f"Machine: {machine()}.",
            f"{args.games} fresh self-play games per agent (the run's settings, seed {FRESH_SEED}); training "
            "losses are the run's own for its last iteration. The last two columns are means over the draw-best "
            "positions of the whole set (train and test), with the number of moves in brackets.",
            table]))


if __name__ == "__main__":
    main()
