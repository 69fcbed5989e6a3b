r"""AlphaZero-style self-play (Silver et al., 2017, 2018), small enough for a CPU.

One network :math:`f_\theta(s) = (\mathbf{p}, v)` guides a PUCT search
(:mod:`rlcourse.puct`); the search's visit counts are a better policy than
:math:`\mathbf{p}`, and the game's outcome a better value than :math:`v`. Each
iteration:

1. **self-play**: the playing network plays ``games_per_iteration`` games
   against itself. With the default ``gate=False`` (AlphaZero) that is the
   latest trained network; with ``gate=True`` (AlphaGo Zero) it is the last one
   that passed the gate (step 4). Every move runs ``simulations`` of PUCT with
   Dirichlet noise at the root; the move is drawn in proportion to the visit
   counts for the first ``temperature_moves`` moves (temperature 1), then the
   most visited is played;
2. **training targets**: each position's visit distribution :math:`\boldsymbol\pi`,
   the final outcome :math:`z` from its mover's view and the root's search value
   :math:`\hat q`, with the board's symmetries as extra samples, go into a replay
   window;
3. **training**: minibatch steps on
   :math:`L = (z' - v)^2 - \boldsymbol\pi^\top \log \mathbf{p}` (plus weight decay), with
   the value target :math:`z' = (1 - m)\, z + m \hat q` (:math:`m` is ``q_mix``);
4. **the next playing network**: with ``gate=False`` the trained network
   plays the next iteration's games, unconditionally. With ``gate=True`` it
   first plays ``gate_games`` against the playing network, and replaces it only
   if it scores at least ``gate_threshold`` (wins count 1, draws 1/2). A
   network that fails the gate is not thrown away: training goes on from its
   weights, and it meets the gate again after the next iteration.

Searches run for many games at once, and the leaves they reach are evaluated by
the network in one batch (:func:`rlcourse.puct.play_games`); workers play separate
batches of games, on this machine's cores or on a Ray cluster
(:mod:`rlcourse.backends`). This module is the training loop; the search and the
trained network's player (:class:`~rlcourse.puct.AlphaZeroPlayer`) are
:mod:`rlcourse.puct`'s, and are importable from here too.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np
import torch

from rlcourse.arena import ARENA_SIMULATIONS, ArenaResult, match_schedule
from rlcourse.backends import Backend, LocalBackend, remote_error
from rlcourse.errors import ConfigError
from rlcourse.games import Game, make_game
from rlcourse.nets import PolicyValueNet, denormals_flushed
from rlcourse.puct import (AlphaZeroPlayer, one_ply_tactics, outcome_for, play_games, predict, search_batch,
                           self_play_chunk)
from rlcourse.validation import (check_coefficient, check_counts_and_flags, check_learning_rate, check_positive_finite,
                                 check_unit_interval)

__all__ = ["Config", "PRESETS", "Result", "make_net", "match_player", "self_play_settings", "chunk_sizes", "train",
           # the search and the player, from rlcourse.puct, and the arena's simulations, from rlcourse.arena
           "ARENA_SIMULATIONS", "predict", "one_ply_tactics", "search_batch", "play_games", "self_play_chunk",
           "AlphaZeroPlayer"]


@dataclass
class Config:
    """Hyperparameters of an AlphaZero run (defaults: tic-tac-toe); every field is checked when made."""

    game: str = "tictactoe"
    """``tictactoe`` or ``connect4``."""
    seed: int = 0
    """Seeds the network, self-play and the gate."""
    iterations: int = 30
    """Self-play / train / gate rounds."""
    games_per_iteration: int = 64
    """Self-play games per iteration (all workers together)."""
    simulations: int = 32
    """PUCT simulations per move in self-play."""
    c_puct: float = 1.5
    r"""Exploration constant :math:`c_\text{puct}`."""
    dirichlet_alpha: float = 0.5
    r"""Root noise :math:`\text{Dir}(\alpha)` in self-play."""
    noise_weight: float = 0.25
    r"""Weight :math:`\varepsilon` of the root noise."""
    temperature_moves: int = 9
    """Moves per game drawn in proportion to the visit counts; later ones are the most visited."""
    opening_plies: int = 2
    """Each self-play game opens with :math:`k` uniformly random moves, :math:`k` drawn uniformly from 0 to this
    (not recorded as examples): positions that the network itself would rarely play into, such as an opponent's
    bad reply, get played out and learned too."""
    win_in_one: bool = False
    """Search only the winning moves of a position whose mover can win at once, and value it exactly, without
    the network (:func:`rlcourse.puct.one_ply_tactics`)."""
    block_in_one: bool = False
    """Search only the block of a position whose mover faces one threat to win at once, and value a position
    facing two exactly, as lost (:func:`rlcourse.puct.one_ply_tactics`)."""
    channels: int = 32
    """Convolution channels of the network."""
    blocks: int = 2
    """Convolution layers after the first (with ``residual``: residual blocks of two convolutions each)."""
    residual: bool = False
    """A residual trunk with batch normalization (:class:`rlcourse.nets.PolicyValueNet`) instead of the plain one."""
    lr: float = 2e-3
    """Adam's learning rate at the first iteration."""
    lr_final: float = 1.0
    """The last iteration's learning rate as a fraction of ``lr``, reached by a cosine (1: constant)."""
    weight_decay: float = 1e-4
    """L2 penalty on the weights."""
    batch_size: int = 128
    """Positions per training step."""
    train_steps: int = 150
    """Training steps per iteration."""
    train_threads: int = 1
    """Torch threads for the training steps, which run while the self-play workers wait (the result depends on
    this number, not on ``workers``)."""
    window: int = 4
    """Iterations of self-play kept in the replay window."""
    q_mix: float = 0.5
    r"""Weight :math:`m` of the root value in the value target, :math:`(1 - m) z + m \hat q` (0: the outcome alone)."""
    gate: bool = False
    """Whether a trained network must beat the best one to replace it (AlphaGo Zero); off, every trained network
    plays the next iteration's games (AlphaZero)."""
    gate_games: int = 20
    """Games of the trained network against the best one per iteration (half of them as first player)."""
    gate_simulations: int = 32
    """Simulations per move in the gate."""
    gate_threshold: float = 0.55
    """Score the trained network needs to replace the best."""
    games_per_chunk: int = 32
    """Self-play games played as one batch from one seed, the unit of work of a worker (so that the result does
    not depend on how many workers there are)."""
    workers: int = 2
    """Workers playing self-play games side by side, as processes or, with the Ray backend, as Ray tasks of one
    CPU each (:mod:`rlcourse.backends`; a script that uses more than one process needs the usual
    ``if __name__ == "__main__":`` guard, since the processes are started with ``spawn``)."""

    def __post_init__(self):
        make_game(self.game)
        check_counts_and_flags(self, ("seed", "blocks", "temperature_moves", "opening_plies"))
        for name in ("noise_weight", "gate_threshold", "q_mix", "lr_final"):
            setattr(self, name, check_unit_interval(name, getattr(self, name)))
        self.lr = check_learning_rate("lr", self.lr)
        self.c_puct = check_positive_finite("c_puct", self.c_puct)
        self.dirichlet_alpha = check_positive_finite("dirichlet_alpha", self.dirichlet_alpha)
        self.weight_decay = check_coefficient("weight_decay", self.weight_decay)  # 0 turns the penalty off


#: Settings for Connect Four (tic-tac-toe's are the defaults).
PRESETS = {
    "connect4": dict(iterations=40, games_per_iteration=384, train_threads=2, simulations=64, dirichlet_alpha=1.0,
                     temperature_moves=10, channels=64, blocks=4, train_steps=400, batch_size=256, window=8,
                     lr_final=0.1, win_in_one=True, block_in_one=True, opening_plies=8, gate_games=40, gate_simulations=64,
                     workers=2),
}


def make_net(game: Game, config: Config, seed: int | None = None) -> PolicyValueNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed if seed is None else seed)
        return PolicyValueNet(game.rows, game.cols, game.n_actions, config.channels, config.blocks, config.residual)


def self_play_settings(config: Config) -> dict:
    """The part of ``config`` that self-play needs (what :func:`rlcourse.puct.self_play_chunk` calls ``play``)."""
    return dict(simulations=config.simulations, c_puct=config.c_puct, dirichlet_alpha=config.dirichlet_alpha,
                noise_weight=config.noise_weight, temperature_moves=config.temperature_moves,
                win_in_one=config.win_in_one, block_in_one=config.block_in_one, opening_plies=config.opening_plies)


def chunk_sizes(config: Config) -> list[int]:
    """How an iteration's games are split into chunks: ``games_per_chunk`` each, the rest in a last one.

    >>> chunk_sizes(Config(games_per_iteration=40, games_per_chunk=16))
    [16, 16, 8]
    """
    sizes = [config.games_per_chunk] * (config.games_per_iteration // config.games_per_chunk)
    if config.games_per_iteration % config.games_per_chunk:
        sizes.append(config.games_per_iteration % config.games_per_chunk)
    return sizes


def match(game: Game, net_a: PolicyValueNet, net_b: PolicyValueNet, games: int, simulations: int,
          rng: np.random.Generator, c_puct: float = 1.5, temperature_moves: int = 2,
          win_in_one: bool = False, block_in_one: bool = False):
    """:class:`rlcourse.arena.ArenaResult` of ``net_a`` against ``net_b``, each opening half of the games (the gate).

    The first ``temperature_moves`` moves are drawn from the visit counts, so that the
    games differ: two fixed networks would otherwise replay the same game again and again.
    """
    first = [1 if i % 2 == 0 else -1 for i in range(games)]
    winners, _ = play_games(game, {1: net_a, -1: net_b}, games, simulations, rng, c_puct,
                            temperature_moves=temperature_moves, first=first, win_in_one=win_in_one,
                            block_in_one=block_in_one)
    return ArenaResult.from_outcomes(winners)


def match_player(game: Game, net: PolicyValueNet, opponent, games: int, simulations: int, seed: int = 0,
                 c_puct: float = 1.5, random_plies: int = 0, openings: list[tuple[int, ...]] | None = None,
                 win_in_one: bool = False, block_in_one: bool = False):
    """:class:`rlcourse.arena.ArenaResult` of ``net`` (PUCT, no noise, most visited move) against a player
    object, the network's searches of all games run together. Who plays X from which opening is
    :func:`rlcourse.arena.arena`'s (:func:`rlcourse.arena.match_schedule`, the same seed draws the same openings):
    without openings the network opens the even-numbered games."""
    rng = np.random.default_rng(seed)
    schedule = match_schedule(game, games, rng, random_plies, openings)
    winners, _ = play_games(game, {1: net, -1: opponent}, games, simulations, rng, c_puct,
                            first=[1 if a_first else -1 for _, a_first in schedule],
                            openings=[opening for opening, _ in schedule], win_in_one=win_in_one,
                            block_in_one=block_in_one)
    return ArenaResult.from_outcomes(winners)


@dataclass
class Result:
    """The network a run ends with and the history of the run."""

    network: PolicyValueNet
    """The playing network at the end, which is the last trained one (``gate=False``) or the last one that
    passed the gate (``gate=True``): what a checkpoint holds, as every learner's result names it."""
    config: Config
    iterations: list[dict] = field(default_factory=list)
    """One row per iteration, with the games played, positions, losses, gate score, whether the trained network
    became the playing one (``accepted``), the time its self-play took and the wall time since the start."""
    games_played: int = 0
    wall_s: float = 0.0
    self_play_s: float = 0.0
    """Wall time spent in self-play (all iterations)."""
    backend: str = "local"
    """Where the self-play games ran (:mod:`rlcourse.backends`)."""
    workers: int = 1
    """How many workers played them."""

    algo: ClassVar[str] = "alphazero"
    """The learner's name, as in :data:`rlcourse.learner.LEARNERS` and checkpoints' records."""

    @property
    def net(self) -> PolicyValueNet:
        """The same network as :attr:`network` (the name earlier versions used)."""
        return self.network

    def summary(self) -> dict:
        games_per_s = self.games_played / self.self_play_s if self.self_play_s > 0 else None
        return {"algo": self.algo, "game": self.config.game, "seed": self.config.seed,
                "games_played": self.games_played, "wall_s": round(self.wall_s, 3),
                "iterations": len(self.iterations), "backend": self.backend, "workers": self.workers,
                "self_play_s": round(self.self_play_s, 3),
                "games_per_s": None if games_per_s is None else round(games_per_s, 3),
                "config": asdict(self.config)}


def learning_rate(config: Config, iteration: int) -> float:
    r"""The learning rate of iteration ``iteration`` (from 0): a cosine from ``lr`` down to ``lr * lr_final``,
    :math:`\eta_i = \eta\,(f + (1 - f)\,\tfrac12 (1 + \cos(\pi i / (I - 1))))`.

    >>> config = Config(lr=1e-3, lr_final=0.1, iterations=3)
    >>> [round(learning_rate(config, i), 6) for i in range(3)]
    [0.001, 0.00055, 0.0001]
    """
    if config.iterations == 1:
        return config.lr
    f = config.lr_final
    return config.lr * (f + (1 - f) * 0.5 * (1 + math.cos(math.pi * iteration / (config.iterations - 1))))


@denormals_flushed()
def train(config: Config, callback: Callable[[Result], None] | None = None,
          initial: PolicyValueNet | None = None, backend: Backend | None = None) -> Result:
    """Run AlphaZero self-play; the result's ``net`` is the network that would play the next games.

    With ``gate=False`` (the default) that is the last trained network; with
    ``gate=True``, the last one that passed the gate (the initial network, if none
    did). See the module's docstring for the steps of an iteration.

    ``initial`` continues from a trained network of the configured size instead of
    random weights (the replay window starts empty). ``backend`` is where the self-play
    games run (a :class:`~rlcourse.backends.Backend`, which the caller closes; default: this
    machine, ``config.workers`` processes, closed on return); the result does not depend on
    it. Denormal floats are flushed to zero for the whole run (``callback`` included), and
    the thread's mode is restored when it returns (:func:`rlcourse.nets.denormals_flushed`).
    """
    start = time.perf_counter()
    game = make_game(config.game)
    best = make_net(game, config)
    if initial is not None:
        if initial.kwargs != best.kwargs:
            raise ConfigError(f"the initial network has shape {initial.kwargs}, but this run's config makes "
                              f"{best.kwargs}; pass a checkpoint trained with the same game, channels and blocks")
        best.load_state_dict(initial.state_dict())
    candidate = make_net(game, config)
    candidate.load_state_dict(best.state_dict())
    optimizer = torch.optim.Adam(candidate.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    rng = np.random.default_rng(config.seed)
    window: deque = deque(maxlen=config.window)
    result = Result(best, config)
    play = self_play_settings(config)
    owned = backend is None  # made here, so closed here
    if owned:
        backend = LocalBackend(config.workers)
    result.backend, result.workers = backend.name, backend.workers
    try:
        for iteration in range(config.iterations):
            # 1-2. Self-play with the playing network (the latest, or the gate's pick); targets with symmetries
            # into the replay window. The games are split into fixed chunks, each with its own seed: the backend
            # only decides where a chunk runs.
            best.eval()
            sizes = chunk_sizes(config)
            seeds = [int(x) for x in rng.integers(2**31, size=len(sizes))]
            played = time.perf_counter()
            try:
                chunks = backend.self_play(config.game, best, list(zip(sizes, seeds)), play)
            except Exception as err:  # on Ray: pages of remote traceback, said in one line
                if (remote := remote_error(err)) is None:
                    raise
                raise remote from None
            played = time.perf_counter() - played
            result.self_play_s += played
            window.append(tuple(np.concatenate(parts) for parts in zip(*chunks)))
            result.games_played += config.games_per_iteration
            planes, pis, zs, qs = (torch.as_tensor(np.concatenate(parts)) for parts in zip(*window))
            targets = (1 - config.q_mix) * zs + config.q_mix * qs  # the value target: z, or z mixed with q

            # 3. Training steps on the replay window, at this iteration's learning rate.
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(config, iteration)
            candidate.train()
            policy_losses, value_losses = [], []
            threads = torch.get_num_threads()
            torch.set_num_threads(config.train_threads)
            for _ in range(config.train_steps):
                idx = torch.as_tensor(rng.integers(len(planes), size=min(config.batch_size, len(planes))))
                logits, values = candidate(planes[idx])
                value_loss = ((targets[idx] - values) ** 2).mean()
                policy_loss = -(pis[idx] * torch.log_softmax(logits, -1)).sum(-1).mean()
                optimizer.zero_grad()
                (value_loss + policy_loss).backward()
                optimizer.step()
                policy_losses.append(policy_loss.item())
                value_losses.append(value_loss.item())
            torch.set_num_threads(threads)

            # 4. The gate (if on): the candidate replaces the best only if it beats it.
            candidate.eval()
            wins = draws = losses = score = None
            accepted = True
            if config.gate:
                gate_match = match(game, candidate, best, config.gate_games, config.gate_simulations, rng,
                                   config.c_puct, win_in_one=config.win_in_one, block_in_one=config.block_in_one)
                wins, draws, losses, score = gate_match.wins, gate_match.draws, gate_match.losses, gate_match.score
                accepted = score >= config.gate_threshold
            if accepted:
                best.load_state_dict(candidate.state_dict())
            result.wall_s = time.perf_counter() - start
            result.iterations.append({"iteration": iteration + 1, "games_played": result.games_played,
                                      "positions": len(planes), "lr": learning_rate(config, iteration),
                                      "policy_loss": float(np.mean(policy_losses)),
                                      "value_loss": float(np.mean(value_losses)), "gate_wins": wins,
                                      "gate_draws": draws, "gate_losses": losses, "gate_score": score,
                                      "accepted": accepted, "self_play_s": played, "wall_s": result.wall_s})
            if callback is not None:
                callback(result)
    finally:
        if owned:
            backend.close()
    result.wall_s = time.perf_counter() - start
    return result
