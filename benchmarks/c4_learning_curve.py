"""The solver error rate of a Connect Four AlphaZero run, iteration by iteration.

    python benchmarks/c4_learning_curve.py RUN_FOLDER [--simulations 64]

Reads the snapshots that ``rlcourse train alphazero`` keeps in
``RUN_FOLDER/iterations/NNNN.safetensors`` and judges each network on the held-aside
split (``train``) of the shipped decisive positions (``rlcourse.strength``):
alone (the policy head's move) and with ``--simulations`` of search, as it
searched in training (the one-ply tactics of its config), with
:func:`rlcourse.strength.held_aside_errors`, which ``rlcourse train alphazero``
now also runs after every iteration. Writes the
curve to ``rlcourse/agents/alphazero-connect4-curve.csv``, beside the shipped
agent (``--out`` to write elsewhere; the Connect Four chapter plots it), and a
summary to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import sys
import time

import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import load_c4_agent, machine, markdown_table, positive_int, write_section  # noqa: E402

from rlcourse.games import ConnectFour  # noqa: E402
from rlcourse.strength import decisive_positions, held_aside_errors  # noqa: E402

#: The curve of the shipped agent's run, kept beside it in the package (the Connect Four chapter plots it).
CURVE = pathlib.Path(__file__).resolve().parents[1] / "rlcourse" / "agents" / "alphazero-connect4-curve.csv"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=pathlib.Path)
    parser.add_argument("--simulations", type=positive_int, default=64)
    parser.add_argument("--out", type=pathlib.Path, default=CURVE)
    args = parser.parse_args()
    torch.set_num_threads(1)
    snapshots = sorted((args.run / "iterations").glob("*.safetensors"))
    if not snapshots:
        sys.exit(f"c4_learning_curve.py: no snapshots in {args.run / 'iterations'}: pass the folder of a "
                 "'rlcourse train alphazero' run")
    # Every snapshot first: a foreign or broken one ends it in one line before any position is judged.
    loaded = [load_c4_agent(path, "c4_learning_curve.py", needs=("iteration", "games_played", "wall_s"),
                            what="the folder of a 'rlcourse train alphazero --game connect4' run, whose "
                                 "iterations/ holds only its snapshots")[:2] for path in snapshots]
    game, positions = ConnectFour(), decisive_positions("train")
    rows = []
    for net, checkpoint in loaded:
        start = time.perf_counter()
        extra = checkpoint["extra"]
        rows.append({"iteration": extra["iteration"], "games_played": extra["games_played"],
                     "wall_s": round(extra["wall_s"], 1),
                     **held_aside_errors(game, net, args.simulations, checkpoint["config"])})
        print(rows[-1], f"({time.perf_counter() - start:.1f} s)", flush=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    shown = [r for r in rows if r["iteration"] in (1, 2, 5) or r["iteration"] % 10 == 0 or r is rows[-1]]
    table = markdown_table(["iteration", "self-play games", "minutes", "error, network alone",
                            f"error, {args.simulations} simulations"],
                           [[r["iteration"], r["games_played"], f"{r['wall_s'] / 60:.0f}",
                             f"{100 * r['error_alone']:.1f}%", f"{100 * r['error_search']:.1f}%"] for r in shown])
    body = f"""## Connect Four: the solver error rate during training

Command: `python benchmarks/c4_learning_curve.py RUN_FOLDER --simulations {args.simulations}` on the snapshots of
`{checkpoint['extra'].get('command', 'rlcourse train alphazero')}`.
Machine: {machine()}.

Error rate on the {len(positions)} held-aside decisive positions (`train` split), every iteration in
`{args.out.name}`:

{table}
"""
    print(body)
    write_section("c4_learning_curve", body)


if __name__ == "__main__":
    main()
