"""Running an experiment: the run folder, its checkpoints and curves, the final evaluation.

What ``rlcourse train`` does, as functions that a notebook can call too (the
command line only parses its flags into a config and calls one of these):

* :func:`train_learner` trains REINFORCE, A2C, PPO or DQN and writes ``policy.safetensors``,
  ``learning_curve.csv``, ``learning_curve.png``, ``evaluations.csv`` and (A2C,
  PPO, DQN) ``diagnostics.csv``;
* :func:`train_alphazero` runs self-play, keeps ``latest.safetensors`` and a
  snapshot per iteration, records the held-aside strength curve, plays the final
  evaluation match and writes ``policy.safetensors`` and ``iterations.csv``.

Both check the run folder before any training starts (:func:`prepare_out`), and
both keep the work of an interrupted run: on Ctrl-C they write what was learned
so far and raise :class:`~rlcourse.errors.TrainingInterrupted`, which says where.

>>> import tempfile, pathlib
>>> from rlcourse import reinforce
>>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
>>> summary = train_learner("reinforce", reinforce.Config(max_episodes=3),
...                         out, progress=False)
>>> files = sorted(p.name for p in out.iterdir())
>>> summary["episodes"], files  # doctest: +NORMALIZE_WHITESPACE
(3, ['evaluations.csv', 'learning_curve.csv', 'learning_curve.png',
     'policy.safetensors'])
"""

from __future__ import annotations

import copy
import os
import pathlib
import sys
import tempfile
import time
from typing import TYPE_CHECKING

from rlcourse.errors import ConfigError, TrainingInterrupted
from rlcourse.files import write_csv, write_figure
from rlcourse.learner import learner
from rlcourse.validation import check_positive_finite

if TYPE_CHECKING:
    from rlcourse.backends import Backend

__all__ = ["prepare_out", "holds_run", "fresh_folder", "RUN_FILES", "CHECKPOINT_SECONDS", "train_learner", "train_alphazero", "FINAL_EVAL_RANDOM_PLIES", "FINAL_EVAL_OPPONENT"]

#: Random plies of each opening of AlphaZero's final evaluation (each opening played twice, colours swapped).
#: Tic-tac-toe has 9 one-ply openings, all of them draws with perfect play, and leaves most of the game to play;
#: Connect Four's 49 two-ply openings keep a game of 40 moves. Without them a deterministic agent replays a few
#: games.
FINAL_EVAL_RANDOM_PLIES = {"tictactoe": 1, "connect4": 2}

#: The opponent of AlphaZero's final evaluation, per game.
FINAL_EVAL_OPPONENT = {"tictactoe": "minimax", "connect4": "alphabeta:4"}


#: The files (and the folder ``iterations/``) that a run writes into its folder: a folder holding one of
#: them holds a run, which :func:`prepare_out` does not mix with a new one.
RUN_FILES = ("record.json", "policy.safetensors", "latest.safetensors", "learning_curve.csv", "learning_curve.png", "evaluations.csv", "diagnostics.csv", "iterations.csv",
             "iterations")


def holds_run(out) -> bool:
    """Whether the folder ``out`` holds the files of a run (one of :data:`RUN_FILES`)."""
    out = pathlib.Path(out)
    return out.is_dir() and any((out / name).exists() for name in RUN_FILES)


def fresh_folder(out) -> pathlib.Path:
    """``out`` if it holds no run, else the first of ``out-2``, ``out-3``, ... that holds none (the folder
    a repeated command's default ``--out`` moves on to)."""
    out = pathlib.Path(out)
    number = 2
    candidate = out
    while holds_run(candidate) or (candidate.exists() and not candidate.is_dir()):
        candidate = out.with_name(f"{out.name}-{number}")
        number += 1
    return candidate


def _clear_run(out: pathlib.Path) -> None:
    """Remove the files of an earlier run from ``out`` (:data:`RUN_FILES`, and the snapshots in
    ``iterations/``); nothing else in the folder is touched."""
    for name in RUN_FILES:
        path = out / name
        if name == "iterations" and path.is_dir():
            for snapshot in path.glob("*.safetensors"):
                snapshot.unlink()
            if not any(path.iterdir()):
                path.rmdir()
        elif path.is_file() or path.is_symlink():
            path.unlink()


def prepare_out(out, overwrite: bool = False) -> pathlib.Path:
    """Make the run folder ``out`` and check that files can be written in it, before any work starts.

    A folder that holds a run already (:func:`holds_run`) is refused, so that the files of two runs never mix
    (a PPO run's ``diagnostics.csv`` beside a later REINFORCE run's curves, an older run's snapshots beside an
    interrupted one's); with ``overwrite``, the old run's files are removed first.

    Raises :class:`~rlcourse.errors.ConfigError` (one line, naming the folder) if ``out``
    is an existing file, holds a run (without ``overwrite``), cannot be created, or is not writable.
    """
    out = pathlib.Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"the output folder {str(out)!r} is an existing file; pass a folder with --out")
    if holds_run(out) and not overwrite:
        raise ConfigError(f"the output folder {str(out)!r} holds a run already; pass another folder with --out, "
                          f"or --overwrite to replace that run")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".rlcourse-write-test.")
        os.close(fd)
        os.unlink(probe)
        if overwrite:
            _clear_run(out)
    except OSError as err:
        raise ConfigError(f"cannot write in the output folder {str(out)!r} ({err.strerror or err}); pass a "
                          f"writable folder with --out") from None
    return out


def _plain(config: dict) -> dict:
    """A config as plain data for a checkpoint (tuples as lists)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in config.items()}


def _write_learner_run(algo: str, result, out: pathlib.Path, extra: dict | None = None) -> dict:
    from rlcourse.checkpoints import SUFFIX, save
    from rlcourse.evaluation import solved_threshold
    from rlcourse.plotting import learning_curve_figure

    by_episode = result.config.by_episode
    summary = result.summary()
    save(out / f"policy{SUFFIX}", result.network, algo=algo, env_id=result.config.env_id, config=_plain(summary["config"]),
         extra={**{k: summary[k] for k in ("solved", "episodes", "env_steps", "wall_s", "final_eval_mean")},
                **(extra or {})})
    curve = [{"episode": i, "env_steps": steps, "return": ret}
             for i, (ret, steps) in enumerate(zip(result.episode_returns, result.episode_steps), start=1)]
    write_csv(out / "learning_curve.csv", curve, ["episode", "env_steps", "return"])
    write_csv(out / "evaluations.csv", result.evaluations, ["env_steps", "mean"])
    if not by_episode and result.diagnostics:
        write_csv(out / "diagnostics.csv", result.diagnostics, list(result.diagnostics[0]))
    figure = learning_curve_figure(result, title=f"{algo.upper()} on {result.config.env_id}, seed {result.config.seed}",
                                   threshold=solved_threshold(result.config.env_id),
                                   x="episode" if by_episode else "env_steps")
    write_figure(out / "learning_curve.png", figure, dpi=120)  # made without pyplot: the collector frees it
    summary["out"] = str(out)
    return summary


#: Seconds between the checkpoints that a learner's run writes while it trains (:func:`train_learner`): a run
#: killed outright (SIGKILL, a power cut) loses at most this much work.
CHECKPOINT_SECONDS = 300.0


def train_learner(algo: str, config, out, progress: bool = True, command: str | None = None,
                  overwrite: bool = False, checkpoint_seconds: float = CHECKPOINT_SECONDS) -> dict:
    """Train ``algo`` (a learner of :data:`rlcourse.learner.LEARNERS`: ``reinforce``, ``a2c``, ``ppo``, ``dqn``)
    with ``config`` and write the run into ``out``.

    ``out`` must not hold a run already, unless ``overwrite`` (:func:`prepare_out`).
    Every ``checkpoint_seconds`` of training the policy and the curves so far are written too (the
    checkpoint's record says ``partial``), each file atomically, so a run killed outright keeps all but the
    last period's work.
    Returns the run's summary (what ``rlcourse train --json`` prints). On Ctrl-C (and on SIGTERM, which the
    command line turns into Ctrl-C), the
    policy as it was after the last finished episode (REINFORCE), update (A2C, PPO) or burst of gradient
    steps or evaluation (DQN)
    and the curves so far are written, and :class:`~rlcourse.errors.TrainingInterrupted`
    says where.
    """
    import torch
    from tqdm import tqdm  # text on stderr: in a notebook without ipywidgets, tqdm.auto warns on import

    spec = learner(algo)
    if not isinstance(config, spec.config):
        raise ConfigError(f"train_learner({algo!r}, ...) needs a {spec.module}.Config, got a "
                          f"{type(config).__module__}.{type(config).__name__}")
    out = prepare_out(out, overwrite)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small networks: one thread is fastest, and leaves a core for the envs
    by_episode = config.by_episode
    bar = tqdm(total=config.max_episodes if by_episode else config.total_steps, unit="ep" if by_episode else "step",
               desc=f"{algo} {config.env_id}", disable=not progress, file=sys.stderr)
    last: dict = {}
    extra = {"command": command} if command else {}
    checkpoint_seconds = check_positive_finite("checkpoint_seconds", checkpoint_seconds)
    saved = [time.monotonic()]

    def callback(result):
        bar.update((result.episodes if by_episode else result.env_steps) - bar.n)
        if result.evaluations:
            bar.set_postfix(eval=f"{result.final_eval_mean:.1f}", refresh=False)
        last["result"], last["weights"] = result, copy.deepcopy(result.network.state_dict())  # a consistent copy
        if time.monotonic() - saved[0] >= checkpoint_seconds:  # the periodic checkpoint, between two updates
            _write_learner_run(algo, result, out, {**extra, "partial": True})
            saved[0] = time.monotonic()

    try:
        result = spec.train(config, callback=callback)
    except KeyboardInterrupt:
        bar.close()
        if "result" not in last:
            raise TrainingInterrupted("before the first episode ended; nothing to save") from None
        result = last["result"]
        result.network.load_state_dict(last["weights"])
        summary = _write_learner_run(algo, result, out, {**extra, "interrupted": True})
        raise TrainingInterrupted(f"wrote the policy after {result.episodes} episodes ({result.env_steps} env steps) "
                                  f"and the curves so far to {summary['out']}/") from None
    finally:
        bar.close()
        torch.set_num_threads(threads)  # as the caller had it (a notebook's later cells are not changed)
    return _write_learner_run(algo, result, out, extra)


def train_alphazero(config, out, eval_games: int = 100, progress: bool = True, command: str | None = None,
                    initial: str | os.PathLike | None = None, backend: str | Backend = "local",
                    address: str | None = None, overwrite: bool = False) -> dict:
    """Run AlphaZero with ``config`` into ``out``, then its final evaluation; returns the summary.

    After every iteration the network is saved as ``latest.safetensors`` and
    ``iterations/NNNN.safetensors`` (so an interrupted run, by Ctrl-C, SIGTERM or even SIGKILL, keeps every
    finished iteration), with its error
    rates on the held-aside positions (:func:`rlcourse.strength.held_aside_errors`).
    The final evaluation plays :data:`FINAL_EVAL_OPPONENT` for ``eval_games`` games from
    random openings of :data:`FINAL_EVAL_RANDOM_PLIES` plies, searching
    :data:`rlcourse.arena.ARENA_SIMULATIONS`. ``initial`` is a checkpoint to continue
    from (same game and network size). ``backend`` is where self-play runs: ``local`` or
    ``ray`` (with ``config.workers`` workers, on the Ray cluster at ``address`` if given), or a
    :class:`~rlcourse.backends.Backend` object, which the caller closes. ``out`` must not hold a run
    already, unless ``overwrite`` (:func:`prepare_out`; ``initial`` is read before the old files go).
    """
    import numpy as np
    import torch
    from tqdm import tqdm  # text on stderr: in a notebook without ipywidgets, tqdm.auto warns on import

    from rlcourse import alphazero
    from rlcourse.arena import make_player, match_schedule
    from rlcourse.checkpoints import SUFFIX, load_policy, save
    from rlcourse.games import make_game
    from rlcourse.strength import held_aside_errors

    game = make_game(config.game)
    eval_plies = FINAL_EVAL_RANDOM_PLIES[config.game]
    match_schedule(game, eval_games, np.random.default_rng(0), eval_plies)  # a bad eval_games fails now
    initial_net, init_extra = None, None
    if initial is not None:
        initial_net, init_checkpoint = load_policy(initial, env_id=config.game)
        # What made the starting network, so that the new checkpoint tells its whole training.
        init_extra = {k: init_checkpoint["extra"].get(k) for k in ("games_played", "wall_s", "init", "init_extra")}
    from rlcourse.backends import check_backend, make_backend

    owned = isinstance(backend, str)  # made here, so closed here
    if owned:
        check_backend(backend, address)
    out = prepare_out(out, overwrite)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # many small forward passes: one thread is fastest
    try:
        backend = make_backend(backend, config.workers, address) if owned else backend
        opponent = FINAL_EVAL_OPPONENT[config.game]
        bar = tqdm(total=config.iterations, unit="it", desc=f"alphazero {config.game}", disable=not progress,
                   file=sys.stderr)

        def record(result, **more):
            return dict(algo="alphazero", env_id=config.game, config=_plain(result.summary()["config"]),
                        extra={"games_played": result.games_played, "wall_s": result.wall_s,
                               "self_play_s": result.self_play_s, "command": command,
                               "backend": result.backend, "workers": result.workers, **more})

        def callback(result):
            bar.update(1)
            last = result.iterations[-1]
            # The learning curve by perfect play, on positions held aside from every reported figure.
            last.update(held_aside_errors(game, result.net, config.simulations, config))
            bar.set_postfix(games=result.games_played, error=f"{last['error_alone']:.3f}", refresh=False)
            # the snapshot says how it did on the held-aside positions, so that a run stopped early can be compared
            held_aside = {k: v for k, v in last.items() if k.startswith(("error_", "missed_"))}
            kept = record(result, iteration=last["iteration"], held_aside=held_aside)
            save(out / f"latest{SUFFIX}", result.net, **kept)
            save(out / "iterations" / f"{last['iteration']:04d}{SUFFIX}", result.net, **kept)

        try:
            result = alphazero.train(config, callback=callback, initial=initial_net, backend=backend)
        except KeyboardInterrupt:
            where = out / f"latest{SUFFIX}" if (out / f"latest{SUFFIX}").exists() else None
            raise TrainingInterrupted(f"the network after the last finished iteration is in {where}" if where else
                                      "before the first iteration ended; nothing to save") from None
        finally:
            bar.close()
            if owned:
                backend.close()
        final = alphazero.match_player(game, result.net, make_player(opponent, game), games=eval_games,
                                       simulations=alphazero.ARENA_SIMULATIONS[config.game], seed=config.seed + 1,
                                       random_plies=eval_plies, win_in_one=config.win_in_one,
                                       block_in_one=config.block_in_one)
        final_eval = {"opponent": opponent, "random_plies": eval_plies,
                      "simulations": alphazero.ARENA_SIMULATIONS[config.game], **final.as_dict()}
        summary = {**result.summary(), "final_eval": final_eval, "final_eval_text": str(final)}
        save(out / f"policy{SUFFIX}", result.net, **record(result, final_eval=final_eval, iterations=result.iterations,
                                                       init=None if initial is None else str(initial),
                                                       init_extra=init_extra))
        write_csv(out / "iterations.csv", result.iterations, ["iteration"])
        summary["out"] = str(out)
        return summary
    finally:
        torch.set_num_threads(threads)  # as the caller had it (a notebook's later cells are not changed)
