"""The ``rlcourse`` command line.

::

    rlcourse train reinforce --env CartPole-v1 --seed 0 --out runs/cartpole --json
    rlcourse train ppo --env Pendulum-v1 --seed 0
    rlcourse train dqn --env CartPole-v1 --seed 0
    rlcourse evaluate runs/cartpole/policy.safetensors --episodes 100 --json
    rlcourse sweep ppo --env CartPole-v1 --seeds 0-9 --set lr=3e-4,1e-3 --out runs/lr-sweep
    rlcourse sweep ppo --env Pendulum-v1 --seeds 0-4 --set total_steps=16384 \\
        --variant default --variant gsde=false

``train`` shows a progress bar on stderr, trains until the env is solved by
the protocol (:mod:`rlcourse.evaluation`) or the budget is spent, and writes
into ``--out``: ``policy.safetensors`` (the checkpoint), ``learning_curve.png``,
``learning_curve.csv`` (one row per training episode),
``evaluations.csv`` and, for A2C and PPO, ``diagnostics.csv`` (one row per
update: approximate KL, clip fraction, explained variance, losses, entropy; for DQN,
one row per burst of gradient steps: epsilon, loss, mean Q). With ``--json`` the last line on stdout is one JSON
object summarizing the run. An ``--out`` that holds a run already is refused unless ``--overwrite``; without
``--out``, a repeated command moves on to a new folder (``runs/ppo-Pendulum-v1-seed0-2``). SIGTERM is handled
as Ctrl-C: the work so far is saved (exit status 143).

Bad input (an unknown env, an unsupported action space, a hyperparameter out
of range, a missing or foreign checkpoint) ends with one line on stderr,
``rlcourse: error: ...``, and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import re
import shlex
import sys

from rlcourse.errors import RLCourseError

__all__ = ["main", "positive_int", "non_negative_int", "seed_int"]


_MOST_DIGITS = 30
"""The longest whole number read (2**63 - 1 has 19 digits; the check says so for 20 to 30); longer text is refused
before ``int`` reads it (Python's ``int`` refuses 4,301 digits or more)."""


def _whole_number(text: str, check) -> int:
    """An argparse ``type``'s whole number, checked by ``check`` of :mod:`rlcourse.validation` (the configs' own
    rule); anything else is an :class:`argparse.ArgumentTypeError`, which argparse reports as the usage and one
    ``error:`` line, exit status 2."""
    from rlcourse.errors import ConfigError, shown

    digits = text.strip().lstrip("+-")
    if len(digits) > _MOST_DIGITS and digits.isascii() and digits.isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number below 2**63, got a number of {len(digits)} "
                                         f"digits")
    try:
        value = int(text) if len(text) <= 4 * _MOST_DIGITS else None
    except ValueError:
        value = None
    if value is None:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {shown(text)}")
    try:
        return check("", value)
    except ConfigError as err:
        raise argparse.ArgumentTypeError("expected " + str(err).split(" must be ", 1)[1]) from None


def positive_int(text: str) -> int:
    """An argparse ``type`` for a count (games, episodes, simulations): a whole number from 1 to 2**63 - 1; the
    command line's and the benchmark scripts' alike.

    >>> positive_int("0")
    Traceback (most recent call last):
    argparse.ArgumentTypeError: expected a positive whole number, got 0
    """
    from rlcourse.validation import check_positive

    return _whole_number(text, check_positive)


def non_negative_int(text: str) -> int:
    """An argparse ``type`` for a count that may be 0: a whole number from 0 to 2**63 - 1."""
    from rlcourse.validation import check_non_negative

    return _whole_number(text, check_non_negative)


def seed_int(text: str) -> int:
    """An argparse ``type`` for a seed: :func:`rlcourse.validation.check_seed`'s rule, a whole number from 0 to
    2**63 - 1 (NumPy refuses negative seeds; torch's ``manual_seed`` overflows at 2**64).

    >>> seed_int("18446744073709551616")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    argparse.ArgumentTypeError: expected a whole number from 0 to 2**63 - 1,
    got 18446744073709551616
    """
    from rlcourse.validation import check_seed

    return _whole_number(text, check_seed)


def _finite_float(text: str) -> float:
    from rlcourse.errors import shown

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {shown(text)}")
    return value


def _finite_or_none(text: str) -> float | None:
    """A number, or ``none`` (for a clipping norm: no clipping; whether the number is positive is the config's to
    say)."""
    if text.strip().lower() == "none":
        return None
    try:
        return _finite_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected a finite number or none, got {_shown(text)}") from None


def _positive_seconds(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _sizes(text: str) -> tuple[int, ...]:
    """Layer sizes, ``16,16`` or (as ``sweep --set`` writes them) ``16x16``; each a whole number of at most 30
    digits (the config checks the rest: :func:`rlcourse.validation.check_hidden`)."""
    parts = text.replace("x", ",").split(",")
    try:
        if any(len(h.strip()) > _MOST_DIGITS for h in parts):
            raise ValueError
        return tuple(int(h) for h in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes separated by commas such as 16,16 (each below 2**63), got "
                                         f"{_shown(text)}") from None


def _shown(text: str) -> str:
    from rlcourse.errors import shown

    return shown(text)


def _path(text: str) -> pathlib.Path:
    """An argparse ``type`` for a file or folder: any text but a NUL character, which no file name can hold (the
    system calls would refuse it with a ``ValueError``)."""
    if "\x00" in text:
        raise argparse.ArgumentTypeError(f"a path cannot hold a NUL character, got {_shown(text)}")
    return pathlib.Path(text)


def _plain_text(doc: str) -> str:
    """A field's docstring as help text: its first sentence, without reStructuredText's markup."""
    first = " ".join(doc.split()).split(". ")[0].rstrip(".")
    first = re.sub(r":\w+:`~?(?:[\w.]*\.)?([^`]+)`", r"\1", first)  # :math:`c_2`, :class:`~a.B` -> c_2, B
    first = re.sub(r"\\(\w+)", r"\1", first)  # \gamma -> gamma
    return first.replace("``", "").replace("%", "%%")


#: Flags kept from before the flags came from the config: the field they set to False.
_FALSE_FLAGS = {"stop_when_solved": ("--no-stop", "keep training after the env is solved"),
                "double_q": ("--no-double", "plain DQN targets instead of Double DQN")}


def _config_flags(parser: argparse.ArgumentParser, config_class) -> None:
    """One flag per field of a learner's config: ``--total-steps`` for ``total_steps`` (``--env`` for ``env_id``),
    of the field's type, with its docstring as help. A flag not given leaves the field to the config (or to the
    env's preset); booleans take ``--x`` and ``--no-x``."""
    from rlcourse.learner import field_docs, field_types

    docs, defaults = field_docs(config_class), {f.name: f.default for f in dataclasses.fields(config_class)}
    preset_fields = {k for preset in config_class.presets.values() for k in preset}
    for name, kind in field_types(config_class).items():
        default = defaults[name]
        shown = ("none" if default is None else ",".join(map(str, default)) if isinstance(default, tuple)
                 else str(default).replace("%", "%%"))
        text = f"{_plain_text(docs.get(name, name))} (default: {shown}"
        text += ", or the env's preset)" if name in preset_fields else ")"
        flag = "--" + name.replace("_", "-")
        if name == "env_id":
            parser.add_argument("--env", dest="env_id", default=default, help=f"Gymnasium env id (default: {shown})")
            continue
        if kind is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS, help=text)
            if name in _FALSE_FLAGS:
                alias, alias_help = _FALSE_FLAGS[name]
                parser.add_argument(alias, dest=name, action="store_const", const=False, default=argparse.SUPPRESS,
                                    help=alias_help)
            continue
        parse = {int: seed_int if name == "seed" else non_negative_int if name in config_class.counts_from_zero
                 else positive_int,
                 float: _finite_float, float | None: _finite_or_none, tuple[int, ...]: _sizes, str: str}.get(kind)
        if parse is None:
            raise TypeError(f"{config_class.__qualname__}.{name}: no command-line flag for a field of type {kind}")
        parser.add_argument(flag, type=parse, default=argparse.SUPPRESS, help=text,
                            choices=config_class.choices.get(name), metavar=flag[2:].upper().replace("-", "_"))


def _run_flags(parser: argparse.ArgumentParser, name: str) -> None:
    """The flags of ``rlcourse train NAME`` that are not the config's: where the run goes and what it prints."""
    parser.add_argument("--out", type=_path, default=None,
                        help=f"output folder (default: runs/{name}-ENV-seedSEED, or the first of its -2, -3, ... "
                             f"that holds no run)")
    parser.add_argument("--overwrite", action="store_true", help="replace the run that the output folder holds")
    parser.add_argument("--checkpoint-every", type=_positive_seconds, default=None, metavar="SECONDS",
                        help="write the policy and the curves so far every SECONDS of training, so that a killed "
                             "run keeps its work (default: 300)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _one_line(text: str) -> str:
    """``text`` with every control character (a newline, a carriage return, ...) written as its escape, so that
    an error message stays one line whatever the user typed."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: what is wrong, and where the help is.

    The parser of ``rlcourse train NAME`` (made with ``learner=NAME``) adds the learner's flags
    (:func:`_config_flags`) when it first parses, that is when NAME is being trained or asked for help:
    ``rlcourse --help`` imports no learner.
    """

    def __init__(self, *args, learner: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._learner = learner

    def parse_known_args(self, args=None, namespace=None):
        if self._learner is not None:
            from rlcourse.learner import LEARNERS

            _config_flags(self, LEARNERS[self._learner].config)
            _run_flags(self, self._learner)
            self._learner = None
        return super().parse_known_args(args, namespace)

    def error(self, message: str):
        self.exit(2, f"rlcourse: error: {_one_line(message)} (see '{self.prog} --help')\n")


def _parser() -> argparse.ArgumentParser:
    from rlcourse import __version__
    from rlcourse.backends import BACKENDS
    from rlcourse.games import GAMES
    from rlcourse.learner import LEARNERS, env_learners

    parser = _Parser(prog="rlcourse", description="Train and evaluate the agents of the RL course.")
    parser.add_argument("--version", action="version", version=f"rlcourse {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    train = commands.add_parser("train", help="train an agent")
    algos = train.add_subparsers(dest="algo", required=True, metavar="ALGO")
    for name in env_learners():
        algos.add_parser(name, help=LEARNERS[name].help, learner=name)  # its flags: when it parses

    az = algos.add_parser("alphazero", help=LEARNERS["alphazero"].help)
    az.add_argument("--game", choices=list(GAMES), default="tictactoe", help="the game (default: %(default)s)")
    az.add_argument("--seed", type=seed_int, default=0, help="random seed (default: %(default)s)")
    az.add_argument("--budget", type=positive_int, default=None, metavar="ITERATIONS",
                    help="self-play iterations (default: the game's preset)")
    az.add_argument("--simulations", type=positive_int, default=None, help="MCTS simulations per self-play move")
    az.add_argument("--workers", type=positive_int, default=None,
                    help="self-play workers (processes, or Ray tasks of one CPU each)")
    az.add_argument("--backend", choices=list(BACKENDS), default="local",
                    help="where self-play runs: this machine's processes, or Ray tasks (default: %(default)s)")
    az.add_argument("--address", default=None, metavar="ADDR",
                    help="with --backend ray, the Ray cluster to join (default: a new Ray instance on 127.0.0.1)")
    az.add_argument("--lr", type=_finite_float, default=None, help="Adam's learning rate (default: the game's preset)")
    az.add_argument("--eval-games", type=positive_int, default=100,
                    help="final evaluation games against minimax (tic-tac-toe) or alphabeta:4, from random openings "
                         "(1 ply for tic-tac-toe, 2 for Connect Four) each played twice with colours swapped, so an "
                         "even number (default: %(default)s)")
    az.add_argument("--init", type=_path, default=None, metavar="CHECKPOINT",
                    help="continue from the network in this checkpoint (same game and size) instead of random weights")
    az.add_argument("--out", type=_path, default=None, help="output folder (default: "
                    "runs/alphazero-GAME-seedSEED, or the first of its -2, -3, ... that holds no run)")
    az.add_argument("--overwrite", action="store_true", help="replace the run that the output folder holds")
    az.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    az.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    ar = commands.add_parser("arena", help="play two players against each other")
    ar.add_argument("--game", choices=list(GAMES), required=True, help="the game")
    ar.add_argument("player_a", help="random, minimax, alphabeta:DEPTH, mcts:SIMS, alphazero, or a checkpoint path")
    ar.add_argument("player_b", help="the opponent, in the same form")
    ar.add_argument("--games", type=positive_int, default=100, help="games, A first in half of them (default: %(default)s)")
    start = ar.add_mutually_exclusive_group()
    start.add_argument("--random-plies", type=non_negative_int, default=0, metavar="N",
                       help="start each pair of games (colours swapped) from N random legal moves; --games must be "
                            "even (default: %(default)s, every game from the empty board)")
    start.add_argument("--openings", type=_path, default=None, metavar="FILE",
                       help="start each pair of games from an opening of FILE (one a line: moves separated by spaces "
                            "or commas; # comments), cycled; --games must be even")
    ar.add_argument("--seed", type=seed_int, default=0, help="random seed (default: %(default)s)")
    ar.add_argument("--simulations", type=positive_int, default=None,
                    help="MCTS simulations per move of a network player (default: 64 for tic-tac-toe, 256 for "
                         "Connect Four)")
    ar.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    ar.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    pl = commands.add_parser("play", help="play against the trained agent in the terminal")
    pl.add_argument("game", choices=list(GAMES), help="the game")
    pl.add_argument("--opponent", default="alphazero", help="who you play (default: the shipped agent)")
    pl.add_argument("--second", action="store_true", help="let the agent move first")
    pl.add_argument("--simulations", type=positive_int, default=None,
                    help="the agent's simulations per move (default: 64 for tic-tac-toe, 256 for Connect Four)")
    pl.add_argument("--seed", type=seed_int, default=0, help="random seed (default: %(default)s)")

    ev = commands.add_parser("evaluate", help="evaluate a saved policy by the protocol")
    ev.add_argument("checkpoint", type=_path, help="a policy.safetensors written by 'rlcourse train'")
    ev.add_argument("--episodes", type=positive_int, default=100, help="evaluation episodes (default: %(default)s)")
    ev.add_argument("--env", default=None, help="env id to check the checkpoint against (default: its own)")
    ev.add_argument("--seed", type=seed_int, default=2_000_000, help="seed of the evaluation env (default: %(default)s)")
    ev.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    ev.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    sw = commands.add_parser("sweep", help="train a learner on a grid of seeds x settings (or an ablation of "
                                           "variants) and tabulate the runs")
    sw.add_argument("algo", choices=env_learners(), help="the learner")
    sw.add_argument("--env", default="CartPole-v1", help="Gymnasium env id (default: %(default)s)")
    sw.add_argument("--seeds", type=_seeds, default=list(range(10)), help="seeds such as 0-9 or 0,3,5 (default: 0-9)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2,...", dest="settings",
                    help="a config field and its values (repeat for a grid), such as lr=0.001,0.005 or hidden=16x16")
    sw.add_argument("--variant", action="append", default=[], metavar="KEY=V[,KEY=V...]", dest="variants",
                    help="an ablation: one variant, a change of one or more fields (repeat, one change at a time); "
                         "'default' is the unchanged baseline, such as --variant default --variant gsde=false")
    sw.add_argument("--backend", choices=list(BACKENDS), default="local",
                    help="where the runs go: this machine, or Ray tasks (default: %(default)s)")
    sw.add_argument("--address", default=None, metavar="ADDR",
                    help="with --backend ray, the Ray cluster to join (default: a new Ray instance on 127.0.0.1)")
    sw.add_argument("--workers", type=positive_int, default=1,
                    help="with --backend local, runs side by side in processes (default: %(default)s)")
    sw.add_argument("--out", type=_path, default=None, help="output folder (default: runs/sweep-ALGO-ENV); "
                    "the runs it holds already, by this version with the same config, are kept and skipped")
    sw.add_argument("--overwrite", action="store_true", help="run every run again, replacing the ones kept")
    sw.add_argument("--json", action="store_true", help="print a JSON summary as the last line of stdout")
    sw.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def _seeds(text: str) -> list[int]:
    from rlcourse.sweep import parse_seeds

    try:
        return parse_seeds(text)
    except RLCourseError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _check_workers(workers: int | None) -> None:
    """``--workers`` of the local backend: at most this machine's CPUs (more processes only queue for them, each
    with its own copy of the work in memory)."""
    import os

    from rlcourse.errors import ConfigError

    cpus = os.cpu_count() or 1
    if workers is not None and workers > cpus:
        raise ConfigError(f"--workers {workers} is more than this machine's {cpus} CPUs; use --workers {cpus} or "
                          f"fewer, or --backend ray --address ADDR for a cluster's")


def _sweep(args) -> dict:
    from rlcourse.errors import ConfigError
    from rlcourse.sweep import parse_setting, parse_variant, sweep

    def once(pairs, twice):
        """The pairs as a dict; a key given twice is ``twice(key)``, one line."""
        parsed: dict = {}
        for key, value in pairs:
            if key in parsed:
                raise ConfigError(twice(key))
            parsed[key] = value
        return parsed

    settings = once((parse_setting(args.algo, text) for text in args.settings),
                    lambda key: f"--set {key} is given twice; list all its values in one: --set {key}=V1,V2,...")
    variants = once((parse_variant(args.algo, text) for text in args.variants),
                    lambda name: f"--variant {name} is given twice")
    if args.backend == "local":
        _check_workers(args.workers)
    out = args.out or pathlib.Path("runs") / f"sweep-{args.algo}-{args.env}"
    result = sweep(args.algo, args.env, args.seeds, settings, out, backend=args.backend, workers=args.workers,
                   address=args.address, progress=not args.no_progress, variants=variants or None,
                   overwrite=args.overwrite)
    if not args.json:
        print(result.markdown() + f"\nwrote {out}/ (runs.csv, summary.csv, summary.md, learning_curves.png)")
    return {"out": str(out), "runs": len(result.records), "table": result.table()}


def _config(args):
    """The learner (AlphaZero's module, or a :class:`~rlcourse.learner.Learner`) and the config the flags ask
    for: the env's preset, with the flags given over it."""
    if args.algo == "alphazero":
        from rlcourse import alphazero

        if args.backend == "local":
            _check_workers(args.workers)
        given = {k: v for k, v in {"iterations": args.budget, "simulations": args.simulations,
                                   "workers": args.workers, "lr": args.lr}.items() if v is not None}
        return alphazero, alphazero.Config(game=args.game, seed=args.seed,
                                           **{**alphazero.PRESETS.get(args.game, {}), **given})
    from rlcourse.learner import learner

    spec = learner(args.algo)
    names = [f.name for f in dataclasses.fields(spec.config)]
    given = {name: getattr(args, name) for name in names if name != "env_id" and hasattr(args, name)}
    return spec, spec.config.for_env(args.env_id, **given)


def _out(args, default: pathlib.Path) -> pathlib.Path:
    """The run folder of ``train``: ``--out``, or ``default``, or (if ``default`` holds a run and ``--overwrite``
    is not given) the first of ``default-2``, ``default-3``, ... that holds none, said on stderr."""
    from rlcourse.runs import fresh_folder

    if args.out is not None or args.overwrite:
        return args.out or default
    fresh = fresh_folder(default)
    if fresh != default:
        print(f"rlcourse: {default} holds a run already; writing to {fresh} (--overwrite replaces it)",
              file=sys.stderr)
    return fresh


def _train_alphazero(args) -> dict:
    from rlcourse.runs import train_alphazero

    _, config = _config(args)
    out = _out(args, pathlib.Path("runs") / f"alphazero-{args.game}-seed{args.seed}")
    summary = train_alphazero(config, out, eval_games=args.eval_games, progress=not args.no_progress,
                              command="rlcourse " + shlex.join(args.argv), initial=args.init,
                              backend=args.backend, address=args.address, overwrite=args.overwrite)
    if not args.json:
        final = summary["final_eval"]
        print(f"{summary['games_played']} self-play games in {summary['wall_s']:.1f} s; against {final['opponent']} "
              f"({final['random_plies']} random plies a pair of games): {summary['final_eval_text']}; "
              f"wrote {summary['out']}/")
    return {k: v for k, v in summary.items() if k != "final_eval_text"}


def _read_openings(path: pathlib.Path) -> list[tuple[int, ...]]:
    """Openings from a text file: one a line, moves separated by spaces or commas; blanks and # comments skipped."""
    from rlcourse.errors import ConfigError

    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise ConfigError(f"cannot read the openings file {str(path)!r}: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"the openings file {str(path)!r} is not text (UTF-8): write one opening a line, "
                          f"e.g. '3 3'") from None
    openings = []
    for number, line in enumerate(lines, start=1):
        moves = line.split("#")[0].replace(",", " ").split()
        if not moves:
            continue
        try:
            openings.append(tuple(int(m) for m in moves))
        except ValueError:
            raise ConfigError(f"{path}, line {number}: an opening is whole numbers (moves) separated by spaces or "
                              f"commas, got {line.strip()!r}") from None
    if not openings:
        raise ConfigError(f"no openings in {str(path)!r}: write one a line, e.g. '3 3' for Connect Four")
    return openings


def _arena(args) -> dict:
    import torch

    from rlcourse.arena import arena, make_player
    from rlcourse.games import make_game

    torch.set_num_threads(1)
    game = make_game(args.game)
    openings = None if args.openings is None else _read_openings(args.openings)
    a, b = make_player(args.player_a, game, args.simulations), make_player(args.player_b, game, args.simulations)
    result = arena(game, a, b, games=args.games, seed=args.seed, random_plies=args.random_plies, openings=openings,
                   progress=not args.no_progress)
    if not args.json:
        start = (f" from {args.random_plies} random plies" if args.random_plies else
                 f" from the openings of {args.openings}" if openings else "")
        each = " (each opening twice, colours swapped)" if start else ", A first in half"
        print(f"{args.player_a} against {args.player_b} at {args.game}, {result.games} games{start}{each}: {result}")
    return {"game": args.game, "player_a": args.player_a, "player_b": args.player_b,
            "random_plies": args.random_plies, "openings": None if args.openings is None else str(args.openings),
            **result.as_dict()}


def _play(args, input_fn=None) -> dict:
    import numpy as np
    import torch

    from rlcourse.arena import make_player
    from rlcourse.games import make_game

    input_fn = input_fn or input  # looked up now, so that a test can replace it
    torch.set_num_threads(1)
    game = make_game(args.game)
    agent = make_player(args.opponent, game, args.simulations)
    rng = np.random.default_rng(args.seed)
    human = -1 if args.second else 1
    state = game.initial_state()
    what = "a column 0-6" if game.name == "connect4" else "a cell 0-8 (row by row)"
    print(f"You are {'X' if human == 1 else 'O'}; type {what}, or q to quit.")
    while state.winner is None:
        print(game.render(state) + "\n")
        if state.player == human:
            text = input_fn("your move: ").strip()
            if text.lower() in ("q", "quit", "exit"):
                print("bye")
                return {"game": game.name, "result": "quit"}
            # "-1", "²", "", "abc" or 5,000 digits (which int() refuses): not a move
            action = int(text) if text.isascii() and text.isdigit() and len(text) <= 3 else -1
            if not (0 <= action < game.n_actions and game.legal_mask(state)[action]):
                legal = " ".join(str(a) for a in game.legal_actions(state))
                print(f"{_shown(text)} is not a legal move here; type one of {legal}, or q to quit")
                continue
            state = game.next_state(state, action)
        else:
            action = agent.act(game, state, rng)
            print(f"{agent.name} plays {action}")
            state = game.next_state(state, action)
    print(game.render(state))
    verdict = "a draw" if state.winner == 0 else ("you win" if state.winner == human else "you lose")
    print(verdict)
    return {"game": game.name, "result": verdict}


def _train(args) -> dict:
    from rlcourse.runs import train_learner

    _, config = _config(args)
    out = _out(args, pathlib.Path("runs") / f"{args.algo}-{config.env_id}-seed{config.seed}")
    every = {} if args.checkpoint_every is None else {"checkpoint_seconds": args.checkpoint_every}
    summary = train_learner(args.algo, config, out, progress=not args.no_progress,
                            command="rlcourse " + shlex.join(args.argv), overwrite=args.overwrite, **every)
    if not args.json:
        verdict = "solved" if summary["solved"] else "not solved"
        print(f"{verdict} after {summary['episodes']} episodes ({summary['env_steps']} env steps, "
              f"{summary['wall_s']:.1f} s); last evaluation {summary['final_eval_mean']:.1f}; wrote {summary['out']}/")
    return summary


def _evaluate(args) -> dict:
    import torch

    from rlcourse.checkpoints import check_fits_env, load_policy
    from rlcourse.errors import CheckpointError
    from rlcourse.evaluation import evaluate

    torch.set_num_threads(1)
    if args.env is not None:
        from rlcourse.envs import check_env_id

        check_env_id(args.env)  # an unknown id (or none, '') is said as such, not as another env's checkpoint
    policy, meta = load_policy(args.checkpoint, env_id=args.env)
    if meta.get("algo") == "alphazero":
        raise CheckpointError(f"{str(args.checkpoint)!r} is a board-game agent ({meta.get('env_id')}); evaluate it "
                              f"in the arena: rlcourse arena --game {meta.get('env_id')} {args.checkpoint} alphabeta:4")
    check_fits_env(policy, meta["env_id"], args.checkpoint)
    result = evaluate(policy.mode, meta["env_id"], episodes=args.episodes, seed=args.seed,
                      progress=not args.no_progress)
    summary = {"checkpoint": str(args.checkpoint), "algo": meta["algo"], "env": meta["env_id"],
               "mean_return": result.mean, "std_return": result.std, "episodes": result.episodes}
    if not args.json:
        print(f"{meta['env_id']}: mean return {result.mean:.1f} +/- {result.std:.1f} over {result.episodes} episodes")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (130 after Ctrl-C, 143 after SIGTERM)."""
    try:
        args = _parser().parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # recorded in checkpoints
    except SystemExit as exit_:  # --help, --version, or a usage error already printed
        return int(exit_.code or 0)
    import signal
    import threading

    terminated = [False]

    def on_sigterm(signum, frame):
        """SIGTERM (``kill``, ``timeout``, a batch scheduler) as Ctrl-C, so that the work so far is saved as on
        Ctrl-C; a second one, while that is written, is ignored."""
        if not terminated[0]:
            terminated[0] = True
            raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()  # only it may set a signal handler
    previous = signal.signal(signal.SIGTERM, on_sigterm) if main_thread else None
    try:
        return _dispatch(args, terminated)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def _dispatch(args, terminated: list) -> int:
    """Run the command ``args`` asks for; returns the exit status."""
    try:
        if args.command == "train":
            summary = _train_alphazero(args) if args.algo == "alphazero" else _train(args)
        elif args.command == "arena":
            summary = _arena(args)
        elif args.command == "play":
            summary = _play(args)
        elif args.command == "sweep":
            summary = _sweep(args)
        else:
            summary = _evaluate(args)
    except RLCourseError as err:
        print(f"rlcourse: error: {_one_line(str(err))}", file=sys.stderr)
        return 2
    except OSError as err:  # a file or folder that cannot be read or written
        where = f" ({err.filename})" if err.filename else ""
        print(f"rlcourse: error: {_one_line(str(err.strerror or err) + where)}", file=sys.stderr)
        return 2
    except MemoryError:  # a size that passed the checks and still did not fit
        print("rlcourse: error: out of memory; use smaller sizes (--hidden, --buffer-size, --num-envs, "
              "--episodes) or a machine with more memory", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, EOFError) as err:
        how = "terminated (SIGTERM)" if terminated[0] else "interrupted"
        print(f"rlcourse: {how}{'; ' + str(err) if str(err) else ''}", file=sys.stderr)
        return 143 if terminated[0] else 130
    if getattr(args, "json", False):
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
