"""The ``rlcourse`` command line.

::

    rlcourse train reinforce --env CartPole-v1 --seed 0 --out runs/cartpole --json
    rlcourse train ppo --env Pendulum-v1 --seed 0
    rlcourse evaluate runs/cartpole/policy.pt --episodes 100 --json

``train`` shows a progress bar on stderr, trains until the env is solved by
the protocol (:mod:`rlcourse.evaluation`) or the budget is spent, and writes
into ``--out``: ``policy.pt`` (the checkpoint), ``learning_curve.png``,
``learning_curve.csv`` (one row per training episode),
``evaluations.csv`` and, for A2C and PPO, ``diagnostics.csv`` (one row per
update: approximate KL, clip fraction, explained variance, losses, entropy). With ``--json`` the last line on stdout is one JSON
object summarizing the run.

Bad input (an unknown env, an unsupported action space, a hyperparameter out
of range, a missing or foreign checkpoint) ends with one line on stderr,
``rlcourse: error: ...``, and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys

from rlcourse.errors import RLCourseError

__all__ = ["main"]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {value}")
    return value


def _hidden(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(h) for h in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes separated by commas such as 16,16, got {text!r}") from None


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: what is wrong, and where the help is."""

    def error(self, message: str):
        self.exit(2, f"rlcourse: error: {message} (see '{self.prog} --help')\n")


def _parser() -> argparse.ArgumentParser:
    from rlcourse import __version__
    from rlcourse.reinforce import Config as ReinforceConfig  # the single source of the defaults

    parser = _Parser(prog="rlcourse", description="Train and evaluate the agents of the RL course.")
    parser.add_argument("--version", action="version", version=f"rlcourse {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    train = commands.add_parser("train", help="train an agent")
    algos = train.add_subparsers(dest="algo", required=True, metavar="ALGO")
    rf = algos.add_parser("reinforce", help="REINFORCE with a softmax policy (discrete actions)")
    rf.add_argument("--env", default=ReinforceConfig.env_id, help="Gymnasium env id (default: %(default)s)")
    rf.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    rf.add_argument("--max-episodes", type=_positive_int, default=ReinforceConfig.max_episodes, help="episode budget (default: %(default)s)")
    rf.add_argument("--gamma", type=float, default=ReinforceConfig.gamma, help="discount in [0, 1] (default: %(default)s)")
    rf.add_argument("--lr", type=float, default=ReinforceConfig.lr, help="Adam learning rate (default: %(default)s)")
    rf.add_argument("--hidden", type=_hidden, default=ReinforceConfig.hidden,
                    help="hidden layer sizes, comma-separated (default: %s)" % ",".join(map(str, ReinforceConfig.hidden)))
    rf.add_argument("--no-stop", action="store_true", help="keep training after the env is solved")
    rf.add_argument("--out", type=pathlib.Path, default=None,
                    help="output folder (default: runs/reinforce-ENV-seedSEED)")
    rf.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    rf.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    for name, module_help in [("a2c", "advantage actor-critic with GAE (discrete or continuous actions)"),
                              ("ppo", "PPO with the clipped objective (discrete or continuous actions)")]:
        ac = algos.add_parser(name, help=module_help)
        ac.add_argument("--env", default="CartPole-v1", help="Gymnasium env id (default: %(default)s)")
        ac.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
        ac.add_argument("--total-steps", type=_positive_int, default=None,
                        help="budget in env steps (default: the env's preset, else the config's)")
        ac.add_argument("--gamma", type=float, default=None, help="discount in [0, 1] (default: preset)")
        ac.add_argument("--lr", type=float, default=None, help="Adam learning rate (default: preset)")
        ac.add_argument("--hidden", type=_hidden, default=None, help="hidden layer sizes (default: 64,64)")
        ac.add_argument("--num-envs", type=_positive_int, default=None, help="envs stepped side by side")
        if name == "ppo":
            ac.add_argument("--clip-eps", type=float, default=None, help="clip range epsilon > 0 (default: 0.2)")
            ac.add_argument("--minibatch-size", type=_positive_int, default=None,
                            help="samples per gradient step, at most num_envs * num_steps")
        ac.add_argument("--no-stop", action="store_true", help="keep training after the env is solved")
        ac.add_argument("--out", type=pathlib.Path, default=None, help=f"output folder (default: runs/{name}-ENV-seedSEED)")
        ac.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
        ac.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    ev = commands.add_parser("evaluate", help="evaluate a saved policy by the protocol")
    ev.add_argument("checkpoint", type=pathlib.Path, help="a policy.pt written by 'rlcourse train'")
    ev.add_argument("--episodes", type=_positive_int, default=100, help="evaluation episodes (default: %(default)s)")
    ev.add_argument("--env", default=None, help="env id to check the checkpoint against (default: its own)")
    ev.add_argument("--seed", type=int, default=2_000_000, help="seed of the evaluation env (default: %(default)s)")
    ev.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    return parser


def _config(args):
    """The algorithm's module and the config the flags ask for."""
    if args.algo == "reinforce":
        from rlcourse import reinforce

        return reinforce, reinforce.Config(env_id=args.env, seed=args.seed, gamma=args.gamma, lr=args.lr,
                                           hidden=args.hidden, max_episodes=args.max_episodes,
                                           stop_when_solved=not args.no_stop)
    from rlcourse import a2c, ppo

    flags = {"total_steps": args.total_steps, "gamma": args.gamma, "lr": args.lr, "hidden": args.hidden,
             "num_envs": args.num_envs, "clip_eps": getattr(args, "clip_eps", None),
             "minibatch_size": getattr(args, "minibatch_size", None)}
    given = {k: v for k, v in flags.items() if v is not None}
    if args.algo == "ppo":
        return ppo, ppo.Config.for_env(args.env, seed=args.seed, stop_when_solved=not args.no_stop, **given)
    return a2c, a2c.Config(env_id=args.env, seed=args.seed, stop_when_solved=not args.no_stop, **given)


def _train(args) -> dict:
    import torch
    from tqdm.auto import tqdm

    from rlcourse.checkpoints import save
    from rlcourse.evaluation import solved_threshold
    from rlcourse.plotting import learning_curve_figure

    module, config = _config(args)
    torch.set_num_threads(1)  # small networks: one thread is fastest, and leaves a core for the envs
    out = args.out or pathlib.Path("runs") / f"{args.algo}-{args.env}-seed{args.seed}"
    by_episode = args.algo == "reinforce"
    total = config.max_episodes if by_episode else config.total_steps
    bar = tqdm(total=total, unit="ep" if by_episode else "step", desc=f"{args.algo} {args.env}",
               disable=args.no_progress, file=sys.stderr)

    def progress(result):
        bar.update((result.episodes if by_episode else result.env_steps) - bar.n)
        if result.evaluations:
            bar.set_postfix(eval=f"{result.final_eval_mean:.1f}", refresh=False)

    try:
        result = module.train(config, callback=progress)
    finally:
        bar.close()
    summary = result.summary() if by_episode else result.summary(args.algo)
    policy = result.policy if by_episode else result.agent
    save(out / "policy.pt", policy, algo=args.algo, env_id=args.env,
         config={k: (list(v) if isinstance(v, tuple) else v) for k, v in summary["config"].items()},
         extra={k: summary[k] for k in ("solved", "episodes", "env_steps", "wall_s", "final_eval_mean")})
    with open(out / "learning_curve.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode", "env_steps", "return"])
        for i, (ret, steps) in enumerate(zip(result.episode_returns, result.episode_steps), start=1):
            writer.writerow([i, steps, ret])
    rows = result.evaluations
    with open(out / "evaluations.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["env_steps", "mean"])
        writer.writeheader()
        writer.writerows(rows)
    if not by_episode and result.diagnostics:
        with open(out / "diagnostics.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(result.diagnostics[0]))
            writer.writeheader()
            writer.writerows(result.diagnostics)
    learning_curve_figure(result, title=f"{args.algo.upper() if args.algo != 'reinforce' else 'REINFORCE'} on "
                          f"{args.env}, seed {args.seed}", threshold=solved_threshold(args.env),
                          x="episode" if by_episode else "env_steps").savefig(out / "learning_curve.png", dpi=120)
    summary["out"] = str(out)
    if not args.json:
        verdict = "solved" if result.solved else "not solved"
        print(f"{verdict} after {result.episodes} episodes ({result.env_steps} env steps, {result.wall_s:.1f} s); "
              f"last evaluation {result.final_eval_mean:.1f}; wrote {out}/")
    return summary


def _evaluate(args) -> dict:
    import torch

    from rlcourse.checkpoints import load_policy
    from rlcourse.evaluation import evaluate

    torch.set_num_threads(1)
    policy, meta = load_policy(args.checkpoint, env_id=args.env)
    result = evaluate(policy.mode, meta["env_id"], episodes=args.episodes, seed=args.seed)
    summary = {"checkpoint": str(args.checkpoint), "algo": meta["algo"], "env": meta["env_id"],
               "mean_return": result.mean, "std_return": result.std, "episodes": result.episodes}
    if not args.json:
        print(f"{meta['env_id']}: mean return {result.mean:.1f} +/- {result.std:.1f} over {result.episodes} episodes")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exit_:  # --help, --version, or a usage error already printed
        return int(exit_.code or 0)
    try:
        if args.command == "train":
            summary = _train(args)
        else:
            summary = _evaluate(args)
    except RLCourseError as err:
        print(f"rlcourse: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rlcourse: interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
