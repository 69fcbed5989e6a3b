r"""AlphaZero-style self-play (Silver et al., 2017, 2018), small enough for a CPU.

One network :math:`f_\theta(s) = (\mathbf{p}, v)` guides a PUCT search
(:class:`rlcourse.mcts.MCTS`); the search's visit counts are a better policy than
:math:`\mathbf{p}`, and the game's outcome a better value than :math:`v`. Each
iteration:

1. **self-play**: the best network so far plays ``games_per_iteration`` games
   against itself. Every move runs ``simulations`` of PUCT with Dirichlet noise
   at the root; the move is drawn in proportion to the visit counts for the first
   ``temperature_moves`` moves (temperature 1), then the most visited is played;
2. **training targets**: each position's visit distribution :math:`\boldsymbol\pi`
   and the final outcome :math:`z` from its mover's view, with the board's
   symmetries as extra samples, go into a replay window;
3. **training**: minibatch steps on
   :math:`L = (z - v)^2 - \boldsymbol\pi^\top \log \mathbf{p}` (plus weight decay);
4. **the gate**: the trained network plays ``gate_games`` against the best one; it
   becomes the new best only if it scores at least ``gate_threshold`` (wins count
   1, draws 1/2).

Searches run for many games at once, and the leaves they reach are evaluated by
the network in one batch (:func:`play_games`); worker processes play separate
batches of games on the two cores.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from rlcourse.checks import check_positive, check_unit_interval
from rlcourse.errors import ConfigError
from rlcourse.games import Game, make_game
from rlcourse.games.base import State
from rlcourse.mcts import MCTS, terminal_value
from rlcourse.nets import PolicyValueNet, flush_denormals

__all__ = ["Config", "PRESETS", "Result", "make_net", "evaluate_states", "play_games", "match_player", "AlphaZeroPlayer",
           "train"]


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
    channels: int = 32
    """Convolution channels of the network."""
    blocks: int = 2
    """Convolution layers after the first."""
    lr: float = 2e-3
    """Adam's learning rate."""
    weight_decay: float = 1e-4
    """L2 penalty on the weights."""
    batch_size: int = 128
    """Positions per training step."""
    train_steps: int = 150
    """Training steps per iteration."""
    window: int = 4
    """Iterations of self-play kept in the replay window."""
    gate_games: int = 20
    """Games of the trained network against the best one per iteration (half of them as first player)."""
    gate_simulations: int = 32
    """Simulations per move in the gate."""
    gate_threshold: float = 0.55
    """Score the trained network needs to replace the best."""
    workers: int = 2
    """Processes playing self-play games side by side (a script that uses more than one needs the usual
    ``if __name__ == "__main__":`` guard, since the workers are started with ``spawn``)."""

    def __post_init__(self):
        make_game(self.game)
        check_positive(self, ("iterations", "games_per_iteration", "simulations", "channels", "batch_size",
                              "train_steps", "window", "gate_games", "gate_simulations", "workers"))
        if self.blocks < 0 or self.temperature_moves < 0:
            raise ConfigError("blocks and temperature_moves must not be negative")
        check_unit_interval("noise_weight", self.noise_weight)
        check_unit_interval("gate_threshold", self.gate_threshold)
        if not (self.lr > 0 and self.c_puct > 0 and self.dirichlet_alpha > 0):
            raise ConfigError("lr, c_puct and dirichlet_alpha must be positive")


#: Settings for Connect Four (tic-tac-toe's are the defaults).
PRESETS = {
    "connect4": dict(iterations=40, games_per_iteration=128, simulations=64, dirichlet_alpha=1.0,
                     temperature_moves=10, channels=64, blocks=4, train_steps=400, batch_size=256, window=8,
                     gate_games=40, gate_simulations=64, workers=2),
}


def make_net(game: Game, config: Config, seed: int | None = None) -> PolicyValueNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed if seed is None else seed)
        return PolicyValueNet(game.rows, game.cols, game.n_actions, config.channels, config.blocks)


@torch.no_grad()
def evaluate_states(net: PolicyValueNet, game: Game, states: list[State]) -> tuple[np.ndarray, np.ndarray]:
    """Priors over legal moves ``(B, n_actions)`` and values to the mover ``(B,)``, in one forward pass.

    Denormal floats are flushed to zero on this thread (see :func:`rlcourse.nets.flush_denormals`).
    """
    flush_denormals()
    planes = torch.as_tensor(np.stack([game.canonical(s) for s in states]))
    logits, values = net(planes)
    mask = torch.as_tensor(np.stack([game.legal_mask(s) for s in states]))
    priors = torch.softmax(logits.masked_fill(~mask, -torch.inf), dim=-1)
    return priors.numpy(), values.numpy()


def outcome_for(winner: int, player: int) -> float:
    """The final outcome z from ``player``'s view."""
    return 0.0 if winner == 0 else (1.0 if winner == player else -1.0)


def play_games(game: Game, nets: dict[int, PolicyValueNet], n_games: int, simulations: int, rng: np.random.Generator,
               c_puct: float = 1.5, dirichlet_alpha: float | None = None, noise_weight: float = 0.25,
               temperature_moves: int = 0, first: list[int] | None = None, record: bool = False,
               openings: list[tuple[int, ...]] | None = None):
    """Play ``n_games`` games at once, every move chosen by a PUCT search, leaves evaluated in batches.

    ``nets`` maps a player (+1 moves first, -1 second) to the network searching for it,
    or to any player object with ``act(game, state, rng)`` (e.g. alpha-beta), which then
    moves without a network search; ``first[i]`` (default all +1) says which key's player
    opens game ``i``, so an arena can alternate. ``openings[i]`` (default none) are moves
    played before game ``i`` starts, as in :func:`rlcourse.arena.match_schedule` (they are
    not recorded, and count towards ``temperature_moves``). Returns the winners (+1/-1/0:
    which key won) and, if ``record``, the training examples ``(planes, pi, z)`` as arrays.
    """
    from rlcourse.arena import opening_position

    first = first or [1] * n_games
    if openings is not None and len(openings) != n_games:
        raise ConfigError(f"play_games needs one opening per game: {n_games} games, {len(openings)} openings")
    states = [opening_position(game, openings[i] if openings else ()) for i in range(n_games)]
    colour = list(first)  # the network (key of nets) that plays X in game i
    history: list[list[tuple[np.ndarray, np.ndarray, int]]] = [[] for _ in range(n_games)]
    searches = [MCTS(game, None, simulations, c_puct, "puct", dirichlet_alpha, noise_weight, rng) for _ in states]
    while True:
        active = [i for i, s in enumerate(states) if s.winner is None]
        if not active:
            break
        owner = {i: nets[colour[i] * states[i].player] for i in active}  # who moves in game i
        for i in [i for i in active if not isinstance(owner[i], PolicyValueNet)]:  # a player without a network
            states[i] = game.next_state(states[i], owner[i].act(game, states[i], rng))
            del owner[i]
        active = list(owner)
        for net in {id(n): n for n in owner.values()}.values():
            games_here = [i for i in active if owner[i] is net]
            priors, _ = evaluate_states(net, game, [states[i] for i in games_here])
            for i, p in zip(games_here, priors):
                searches[i].start(states[i], p)
        for _ in range(simulations):
            paths = {i: searches[i].select_leaf() for i in active}
            pending = [i for i in active if paths[i][-1].state.winner is None]
            for i in active:
                if paths[i][-1].state.winner is not None:
                    searches[i].expand_and_backup(paths[i], None, terminal_value(paths[i][-1].state))
            for net in {id(n): n for n in owner.values()}.values():
                games_here = [i for i in pending if owner[i] is net]
                if games_here:
                    priors, values = evaluate_states(net, game, [paths[i][-1].state for i in games_here])
                    for i, p, v in zip(games_here, priors, values):
                        searches[i].expand_and_backup(paths[i], p, float(v))
        for i in active:
            counts = searches[i].visit_counts()
            if states[i].moves < temperature_moves:
                action = int(rng.choice(game.n_actions, p=counts / counts.sum()))
            else:
                best = np.flatnonzero(counts == counts.max())
                action = int(best[0] if len(best) == 1 else rng.choice(best))
            if record:
                history[i].append((game.canonical(states[i]), counts / counts.sum(), states[i].player))
            states[i] = game.next_state(states[i], action)
    winners = [s.winner * c for s, c in zip(states, colour)]  # +1: the network keyed +1 won
    if not record:
        return winners, None
    planes, pis, zs = [], [], []
    for i, moves in enumerate(history):
        for board, pi, player in moves:
            for b, p in game.symmetries(board, pi):
                planes.append(b)
                pis.append(p)
                zs.append(outcome_for(states[i].winner, player))
    return winners, (np.array(planes, dtype=np.float32), np.array(pis, dtype=np.float32),
                     np.array(zs, dtype=np.float32))


def _self_play_task(game_name: str, net_kwargs: dict, state_dict: dict, n_games: int, config: dict, seed: int):
    """One worker's share of self-play (a module-level function, so that a process pool can run it)."""
    torch.set_num_threads(1)
    game = make_game(game_name)
    net = PolicyValueNet(**net_kwargs)
    net.load_state_dict(state_dict)
    net.eval()
    _, examples = play_games(game, {1: net, -1: net}, n_games, config["simulations"], np.random.default_rng(seed),
                             config["c_puct"], config["dirichlet_alpha"], config["noise_weight"],
                             config["temperature_moves"], record=True)
    return examples


def match(game: Game, net_a: PolicyValueNet, net_b: PolicyValueNet, games: int, simulations: int,
          rng: np.random.Generator, c_puct: float = 1.5, temperature_moves: int = 2) -> tuple[int, int, int]:
    """Wins, draws and losses of ``net_a`` against ``net_b``, each opening half of the games.

    The first ``temperature_moves`` moves are drawn from the visit counts, so that the
    games differ: two fixed networks would otherwise replay the same game again and again.
    """
    first = [1 if i % 2 == 0 else -1 for i in range(games)]
    winners, _ = play_games(game, {1: net_a, -1: net_b}, games, simulations, rng, c_puct,
                            temperature_moves=temperature_moves, first=first)
    return sum(w == 1 for w in winners), sum(w == 0 for w in winners), sum(w == -1 for w in winners)


def match_player(game: Game, net: PolicyValueNet, opponent, games: int, simulations: int, seed: int = 0,
                 c_puct: float = 1.5, random_plies: int = 0, openings: list[tuple[int, ...]] | None = None):
    """:class:`rlcourse.arena.ArenaResult` of ``net`` (PUCT, no noise, most visited move) against a player
    object, the network's searches of all games run together. Who plays X from which opening is
    :func:`rlcourse.arena.arena`'s (:func:`rlcourse.arena.match_schedule`, the same seed draws the same openings):
    without openings the network opens the even-numbered games."""
    from rlcourse.arena import ArenaResult, match_schedule

    rng = np.random.default_rng(seed)
    schedule = match_schedule(game, games, rng, random_plies, openings)
    winners, _ = play_games(game, {1: net, -1: opponent}, games, simulations, rng, c_puct,
                            first=[1 if a_first else -1 for _, a_first in schedule],
                            openings=[opening for opening, _ in schedule])
    return ArenaResult.from_outcomes(winners)


class AlphaZeroPlayer:
    """Plays the most visited move of a PUCT search guided by a network (no noise): for the arena."""

    def __init__(self, net: PolicyValueNet, simulations: int = 64, c_puct: float = 1.5, name: str = "alphazero"):
        self.net, self.simulations, self.c_puct, self.name = net.eval(), simulations, c_puct, name

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        def evaluator(s, _rng):
            priors, values = evaluate_states(self.net, game, [s])
            return priors[0], float(values[0])

        counts = MCTS(game, evaluator, self.simulations, self.c_puct, "puct", rng=rng).search(state)
        best = np.flatnonzero(counts == counts.max())
        return int(rng.choice(best))


@dataclass
class Result:
    """The best network and the history of the run."""

    net: PolicyValueNet
    config: Config
    iterations: list[dict] = field(default_factory=list)
    """One row per iteration, with the games played, positions, losses, gate score, whether the best changed and
    the wall time."""
    games_played: int = 0
    wall_s: float = 0.0

    def summary(self) -> dict:
        return {"algo": "alphazero", "game": self.config.game, "seed": self.config.seed,
                "games_played": self.games_played, "wall_s": round(self.wall_s, 3),
                "iterations": len(self.iterations), "config": asdict(self.config)}


def train(config: Config, callback: Callable[[Result], None] | None = None,
          initial: PolicyValueNet | None = None) -> Result:
    """Run AlphaZero self-play; returns the best network found (the one that passed the last gate).

    ``initial`` continues from a trained network of the configured size instead of
    random weights (the replay window starts empty).
    """
    start = time.perf_counter()
    flush_denormals()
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
    play = dict(simulations=config.simulations, c_puct=config.c_puct, dirichlet_alpha=config.dirichlet_alpha,
                noise_weight=config.noise_weight, temperature_moves=config.temperature_moves)
    pool = None
    if config.workers > 1:
        import concurrent.futures
        import multiprocessing

        pool = concurrent.futures.ProcessPoolExecutor(config.workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        for iteration in range(config.iterations):
            # 1-2. Self-play with the best network; targets with symmetries into the replay window.
            best.eval()
            shares = [config.games_per_iteration // config.workers + (w < config.games_per_iteration % config.workers)
                      for w in range(config.workers)]
            seeds = rng.integers(2**31, size=config.workers)
            state_dict = {k: v.clone() for k, v in best.state_dict().items()}
            if pool is None:
                batches = [_self_play_task(config.game, best.kwargs, state_dict, shares[0], play, int(seeds[0]))]
            else:
                batches = list(pool.map(_self_play_task, [config.game] * config.workers,
                                        [best.kwargs] * config.workers, [state_dict] * config.workers, shares,
                                        [play] * config.workers, [int(s) for s in seeds]))
            window.append(tuple(np.concatenate(parts) for parts in zip(*batches)))
            result.games_played += config.games_per_iteration
            planes, pis, zs = (torch.as_tensor(np.concatenate(parts)) for parts in zip(*window))

            # 3. Training steps on the replay window.
            candidate.train()
            policy_losses, value_losses = [], []
            for _ in range(config.train_steps):
                idx = torch.as_tensor(rng.integers(len(planes), size=min(config.batch_size, len(planes))))
                logits, values = candidate(planes[idx])
                value_loss = ((zs[idx] - values) ** 2).mean()
                policy_loss = -(pis[idx] * torch.log_softmax(logits, -1)).sum(-1).mean()
                optimizer.zero_grad()
                (value_loss + policy_loss).backward()
                optimizer.step()
                policy_losses.append(policy_loss.item())
                value_losses.append(value_loss.item())

            # 4. The gate: the candidate replaces the best only if it beats it.
            candidate.eval()
            wins, draws, losses = match(game, candidate, best, config.gate_games, config.gate_simulations, rng,
                                        config.c_puct)
            score = (wins + 0.5 * draws) / config.gate_games
            accepted = score >= config.gate_threshold
            if accepted:
                best.load_state_dict(candidate.state_dict())
            result.wall_s = time.perf_counter() - start
            result.iterations.append({"iteration": iteration + 1, "games_played": result.games_played,
                                      "positions": len(planes), "policy_loss": float(np.mean(policy_losses)),
                                      "value_loss": float(np.mean(value_losses)), "gate_wins": wins,
                                      "gate_draws": draws, "gate_losses": losses, "gate_score": score,
                                      "accepted": accepted, "wall_s": result.wall_s})
            if callback is not None:
                callback(result)
    finally:
        if pool is not None:
            pool.shutdown()
    result.wall_s = time.perf_counter() - start
    return result
