r"""AlphaGo's recipe (Silver et al., 2016), at the scale of tic-tac-toe.

AlphaGo trained separate networks, then searched with them. Here are the three
parts that learn from self-play:

1. **the RL policy network** :math:`p_\rho(a \mid s)`, improved by REINFORCE in
   self-play. Each iteration it plays ``games_per_iteration`` games, half of them
   as first player, each against an opponent drawn uniformly from a *pool of its
   own earlier snapshots* (the current weights join the pool every
   ``snapshot_every`` iterations). Each of its moves is reinforced by the game's
   outcome :math:`z \in \{-1, 0, 1\}` from its view:

   .. math:: \Delta\rho \propto \sum_t (z - b)\, \nabla_\rho \log p_\rho(a_t \mid s_t),

   with :math:`b` the mean outcome of the batch (a baseline: less variance, same
   expectation). Playing a pool rather than only its latest self keeps the policy
   from chasing one opponent's weaknesses in circles;
2. **the value network** :math:`v_\theta(s)`, fitted by regression,
   :math:`\min_\theta \sum (z - v_\theta(s))^2`, on positions from games of the RL
   policy against itself, *one position per game*: the positions of one game share
   its outcome and are strongly correlated, and AlphaGo's value network overfitted
   when trained on whole games;
3. **the search**: PUCT (:class:`rlcourse.mcts.MCTS`) with the policy network's
   priors, and leaves evaluated by a mix of the value network and the outcome
   :math:`z_L` of a playout from the leaf (:class:`MixedEstimator`):

   .. math:: V(s_L) = (1 - \lambda)\, v_\theta(s_L) + \lambda\, z_L.

AlphaGo's first stage, supervised learning of the policy from 30 million positions
of human games, is left out: the policy starts from random weights. AlphaGo's
playouts used a fast linear rollout policy; here they are uniformly random. Both
networks use :class:`rlcourse.nets.PolicyValueNet`'s architecture; the policy
network trains only its policy head and the value network only its value head.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np
import torch

from rlcourse.validation import (check_coefficient, check_counts_and_flags, check_learning_rate, check_positive_finite,
                                 check_unit_interval)
from rlcourse.errors import ConfigError
from rlcourse.games import Game, make_game
from rlcourse.games.base import State
from rlcourse.losses import reinforce_loss
from rlcourse.mcts import MCTS, RandomPlayouts
from rlcourse.nets import PolicyValueNet, denormals_flushed

__all__ = ["Config", "Result", "PolicyGames", "make_net", "move_probabilities", "play_policy_games", "value_targets",
           "train_policy", "train_value", "train", "MixedEstimator", "AlphaGoPlayer", "PolicyPlayer"]


@dataclass
class Config:
    """Hyperparameters of the AlphaGo recipe (defaults: tic-tac-toe); every field is checked when made."""

    game: str = "tictactoe"
    """``tictactoe`` or ``connect4``."""
    seed: int = 0
    """Seeds both networks, the games and the minibatches."""
    iterations: int = 300
    """REINFORCE iterations of the policy network."""
    games_per_iteration: int = 128
    """Games per REINFORCE iteration, half as first player."""
    snapshot_every: int = 10
    """:math:`K`: the policy's weights join the opponent pool every K iterations."""
    policy_lr: float = 1e-3
    """Adam's learning rate for the policy network."""
    entropy_coef: float = 0.1
    r"""Weight :math:`c_2` of an entropy bonus :math:`c_2\, \mathcal{H}[p_\rho(\cdot \mid s)]` (an addition to
    AlphaGo's recipe): without it the policy soon plays one fixed game against itself, and the value network then
    has nothing to learn from."""
    channels: int = 32
    """Convolution channels of both networks."""
    blocks: int = 2
    """Convolution layers after the first."""
    value_games: int = 6000
    """Self-play games of the final policy, one training position from each."""
    value_steps: int = 1500
    """Minibatch steps of the value regression."""
    value_batch_size: int = 256
    """Positions per value step."""
    value_lr: float = 1e-3
    """Adam's learning rate for the value network."""
    holdout: float = 0.1
    """Share of the value positions kept aside to measure the regression's error on unseen games."""

    def __post_init__(self):
        make_game(self.game)
        check_counts_and_flags(self, ("seed", "blocks"))
        self.entropy_coef = check_coefficient("entropy_coef", self.entropy_coef)
        self.policy_lr = check_learning_rate("policy_lr", self.policy_lr)
        self.value_lr = check_learning_rate("value_lr", self.value_lr)
        self.holdout = check_unit_interval("holdout", self.holdout)
        if not 0 < self.holdout < 1 or round(self.value_games * self.holdout) < 1:
            raise ConfigError(f"holdout must keep some games aside and some to train on; got {self.holdout} of "
                              f"{self.value_games} games")


def make_net(game: Game, config: Config, seed: int) -> PolicyValueNet:
    """A fresh network of the configured size, its weights drawn from ``seed``."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return PolicyValueNet(game.rows, game.cols, game.n_actions, config.channels, config.blocks)


def _clone(net: PolicyValueNet) -> PolicyValueNet:
    copy = PolicyValueNet(**net.kwargs)
    copy.load_state_dict(net.state_dict())
    return copy.eval()


@torch.no_grad()
def move_probabilities(net: PolicyValueNet | None, game: Game, states: list[State]) -> np.ndarray:
    """:math:`p(a \\mid s)` over legal moves, ``(B, n_actions)``; ``net=None`` is the uniformly random player.

    The forward pass flushes denormal floats to zero and restores the thread's mode after it
    (:func:`rlcourse.nets.denormals_flushed`).
    """
    mask = np.stack([game.legal_mask(s) for s in states])
    if net is None:
        return mask / mask.sum(1, keepdims=True)
    with denormals_flushed():
        logits, _ = net(torch.as_tensor(np.stack([game.canonical(s) for s in states])))
        return torch.softmax(logits.masked_fill(~torch.as_tensor(mask), -torch.inf), dim=-1).numpy()


@dataclass
class PolicyGames:
    """A batch of finished games between a learner and its opponents."""

    planes: np.ndarray
    """``(M, 2, rows, cols)``: every position where the learner moved."""
    masks: np.ndarray
    """``(M, n_actions)`` bool: the legal moves there."""
    actions: np.ndarray
    """``(M,)``: the learner's moves."""
    z: np.ndarray
    """``(M,)``: the final outcome of each move's game from the learner's view."""
    outcomes: np.ndarray
    """``(n_games,)``: +1 the learner won, 0 a draw, -1 it lost."""
    positions: list[list[State]]
    """Every position of every game (both players'), in order, for value targets."""

    def score(self) -> float:
        """The learner's score: wins count 1, draws 1/2."""
        return float(np.mean((self.outcomes + 1) / 2))


def play_policy_games(game: Game, learner: PolicyValueNet | None, opponents: list, rng: np.random.Generator,
                      learner_first: list[bool] | None = None, greedy: bool = False) -> PolicyGames:
    """Play one game per entry of ``opponents`` (a network, or None for random moves), all at once.

    Moves are drawn from each network's :func:`move_probabilities` (the most probable
    if ``greedy``); the positions of all games where the same network moves go through
    it in one batch. ``learner_first[i]`` (default: alternate, even games first) says
    whether the learner opens game ``i``.
    """
    n = len(opponents)
    if n == 0:
        raise ConfigError("play_policy_games needs at least one opponent")
    learner_first = [i % 2 == 0 for i in range(n)] if learner_first is None else list(learner_first)
    learner_colour = [1 if f else -1 for f in learner_first]
    states = [game.initial_state() for _ in range(n)]
    positions: list[list[State]] = [[s] for s in states]
    record: list[tuple[int, State, int]] = []  # (game, position, learner's move)
    while True:
        active = [i for i in range(n) if states[i].winner is None]
        if not active:
            break
        movers: dict[int, tuple[object, list[int]]] = {}  # id(network) -> (network, games where it moves)
        for i in active:
            net = learner if states[i].player == learner_colour[i] else opponents[i]
            movers.setdefault(id(net), (net, []))[1].append(i)
        for net, games in movers.values():
            probs = move_probabilities(net, game, [states[i] for i in games])
            for i, p in zip(games, probs):
                a = int(p.argmax()) if greedy else int(rng.choice(game.n_actions, p=p))
                if states[i].player == learner_colour[i]:
                    record.append((i, states[i], a))
                states[i] = game.next_state(states[i], a)
                positions[i].append(states[i])
    outcomes = np.array([s.winner * c for s, c in zip(states, learner_colour)], dtype=np.float32)
    rows, cols = game.rows, game.cols
    return PolicyGames(
        planes=np.array([game.canonical(s) for _, s, _ in record], dtype=np.float32).reshape(-1, 2, rows, cols),
        masks=np.array([game.legal_mask(s) for _, s, _ in record], dtype=bool).reshape(-1, game.n_actions),
        actions=np.array([a for _, _, a in record], dtype=np.int64),
        z=np.array([outcomes[i] for i, _, _ in record], dtype=np.float32),
        outcomes=outcomes, positions=positions)


def value_targets(game: Game, games: PolicyGames, rng: np.random.Generator,
                  per_game: int | None = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions ``(P, 2, rows, cols)``, outcomes :math:`z` from their mover's view ``(P,)``, and game ids ``(P,)``.

    ``per_game=1`` takes one unfinished position of each game at random (AlphaGo's
    choice); ``None`` takes all of them. The outcome is the game's, seen by the
    player to move in the position.
    """
    planes, zs, ids = [], [], []
    for i, positions in enumerate(games.positions):
        winner = positions[-1].winner
        live = positions[:-1]
        chosen = live if per_game is None else [live[j] for j in rng.choice(len(live), per_game, replace=False)]
        for s in chosen:
            planes.append(game.canonical(s))
            zs.append(0.0 if winner == 0 else (1.0 if winner == s.player else -1.0))
            ids.append(i)
    return np.array(planes, dtype=np.float32), np.array(zs, dtype=np.float32), np.array(ids)


@dataclass
class Result:
    """The two networks and what happened while training them."""

    policy_net: PolicyValueNet
    value_net: PolicyValueNet | None
    config: Config
    iterations: list[dict] = field(default_factory=list)
    """One row per REINFORCE iteration, with the score against the pool, pool size, loss and wall time."""
    value_losses: list[dict] = field(default_factory=list)
    """The training and held-out mean squared errors, every 50 value steps."""
    pool_size: int = 0
    games_played: int = 0
    wall_s: float = 0.0

    algo: ClassVar[str] = "alphago"
    """The recipe's name, in summaries and checkpoints' records."""

    @property
    def network(self) -> PolicyValueNet:
        """The policy network, which plays and which a checkpoint holds (the value network is saved apart)."""
        return self.policy_net

    def summary(self) -> dict:
        return {"algo": self.algo, "game": self.config.game, "seed": self.config.seed,
                "games_played": self.games_played, "pool_size": self.pool_size, "wall_s": round(self.wall_s, 3),
                "config": asdict(self.config)}


@denormals_flushed()
def train_policy(config: Config, callback: Callable[[dict], None] | None = None) -> Result:
    """REINFORCE against a pool of snapshots; returns a :class:`Result` without a value network.

    Denormal floats are flushed to zero for the whole run, and the thread's mode is restored when it returns
    (:func:`rlcourse.nets.denormals_flushed`).
    """
    start = time.perf_counter()
    game = make_game(config.game)
    rng = np.random.default_rng(config.seed)
    policy = make_net(game, config, config.seed)
    optimizer = torch.optim.Adam([p for name, p in policy.named_parameters() if not name.startswith("value_head")],
                                 lr=config.policy_lr)
    pool = [_clone(policy)]
    result = Result(policy, None, config)
    for iteration in range(config.iterations):
        opponents = [pool[j] for j in rng.integers(len(pool), size=config.games_per_iteration)]
        policy.eval()
        games = play_policy_games(game, policy, opponents, rng)
        policy.train()
        logits, _ = policy(torch.as_tensor(games.planes))
        log_probs = torch.log_softmax(logits.masked_fill(~torch.as_tensor(games.masks), -torch.inf), dim=-1)
        taken = log_probs.gather(1, torch.as_tensor(games.actions)[:, None]).squeeze(1)
        advantage = torch.as_tensor(games.z - games.outcomes.mean())
        entropy = -(log_probs.exp() * log_probs.nan_to_num(neginf=0.0)).sum(-1).mean()
        loss = reinforce_loss(taken, advantage) / len(taken) - config.entropy_coef * entropy
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        result.games_played += config.games_per_iteration
        if (iteration + 1) % config.snapshot_every == 0:
            pool.append(_clone(policy))
        row = {"iteration": iteration + 1, "games_played": result.games_played, "score_vs_pool": games.score(),
               "wins": int((games.outcomes == 1).sum()), "draws": int((games.outcomes == 0).sum()),
               "losses": int((games.outcomes == -1).sum()), "pool_size": len(pool), "loss": loss.item(), "entropy": entropy.item(),
               "wall_s": time.perf_counter() - start}
        result.iterations.append(row)
        if callback is not None:
            callback(row)
    policy.eval()
    result.pool_size = len(pool)
    result.wall_s = time.perf_counter() - start
    return result


@denormals_flushed()
def train_value(config: Config, policy: PolicyValueNet, rng: np.random.Generator | None = None,
                per_game: int | None = 1) -> tuple[PolicyValueNet, list[dict]]:
    """Regress :math:`z` on positions from ``config.value_games`` games of ``policy`` against itself.

    Returns the value network and its learning curve: every 50 steps, the mean
    squared error on a minibatch of training positions and on the positions of the
    held-out games (never trained on). Denormal floats are flushed to zero, as in :func:`train_policy`.
    """
    game = make_game(config.game)
    rng = rng if rng is not None else np.random.default_rng(config.seed + 1)
    games = play_policy_games(game, policy, [policy] * config.value_games, rng)
    planes, zs, ids = value_targets(game, games, rng, per_game)
    held_out = ids >= config.value_games - round(config.value_games * config.holdout)
    train_x, train_z = torch.as_tensor(planes[~held_out]), torch.as_tensor(zs[~held_out])
    test_x, test_z = torch.as_tensor(planes[held_out]), torch.as_tensor(zs[held_out])
    value = make_net(game, config, config.seed + 1)
    optimizer = torch.optim.Adam([p for name, p in value.named_parameters() if not name.startswith("policy_head")],
                                 lr=config.value_lr)
    curve = []
    for step in range(config.value_steps):
        idx = torch.as_tensor(rng.integers(len(train_x), size=min(config.value_batch_size, len(train_x))))
        value.train()
        loss = ((value(train_x[idx])[1] - train_z[idx]) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if (step + 1) % 50 == 0 or step + 1 == config.value_steps:
            value.eval()
            with torch.no_grad():
                test = float(((value(test_x)[1] - test_z) ** 2).mean())
            curve.append({"step": step + 1, "train_mse": loss.item(), "test_mse": test,
                          "positions": len(train_x)})
    return value.eval(), curve


def train(config: Config, callback: Callable[[dict], None] | None = None) -> Result:
    """The policy network by REINFORCE against its pool, then the value network on its self-play games."""
    result = train_policy(config, callback)
    start = time.perf_counter()
    result.value_net, result.value_losses = train_value(config, result.policy_net)
    result.games_played += config.value_games
    result.wall_s += time.perf_counter() - start
    return result


class MixedEstimator:
    r"""AlphaGo's leaf evaluation for :class:`rlcourse.mcts.MCTS`: priors :math:`p_\rho(\cdot \mid s_L)` and
    value :math:`(1 - \lambda)\, v_\theta(s_L) + \lambda\, z_L`, :math:`z_L` the outcome of one random playout.

    ``mix`` is :math:`\lambda`: 0 trusts the value network alone, 1 the playout alone
    (AlphaGo used 0.5). The playout is skipped when its weight is 0, the network when its is.
    """

    def __init__(self, game: Game, policy_net: PolicyValueNet, value_net: PolicyValueNet, mix: float = 0.5,
                 prior_temperature: float = 1.0):
        mix = check_unit_interval("mix", mix)
        prior_temperature = check_positive_finite("prior_temperature", prior_temperature)
        self.game, self.policy_net, self.value_net, self.mix = game, policy_net.eval(), value_net.eval(), mix
        self.prior_temperature = prior_temperature
        self.playouts = RandomPlayouts(game)

    @torch.no_grad()
    @denormals_flushed()  # both networks' forward passes; the thread's mode is restored on return
    def __call__(self, state: State, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        priors = move_probabilities(self.policy_net, self.game, [state])[0]
        if self.prior_temperature != 1.0:
            priors = priors ** (1.0 / self.prior_temperature)
            priors /= priors.sum()
        value = 0.0
        if self.mix < 1:
            value += (1 - self.mix) * float(self.value_net(torch.as_tensor(self.game.canonical(state))[None])[1])
        if self.mix > 0:
            value += self.mix * self.playouts(state, rng)[1]
        return priors, value


class AlphaGoPlayer:
    """Plays the most visited move of a PUCT search with a :class:`MixedEstimator`."""

    def __init__(self, policy_net: PolicyValueNet, value_net: PolicyValueNet, simulations: int = 64,
                 mix: float = 0.5, c_puct: float = 1.5, prior_temperature: float = 1.0, name: str | None = None):
        self.policy_net, self.value_net, self.simulations, self.mix, self.c_puct = (
            policy_net, value_net, simulations, mix, c_puct)
        self.prior_temperature = prior_temperature
        self.name = name or f"alphago:{simulations}:mix={mix}"

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        estimator = MixedEstimator(game, self.policy_net, self.value_net, self.mix, self.prior_temperature)
        counts = MCTS(game, estimator, self.simulations, self.c_puct, "puct", rng=rng).search(state)
        return int(rng.choice(np.flatnonzero(counts == counts.max())))


class PolicyPlayer:
    """Plays a policy network's most probable move, with no search (``greedy=False``: samples it)."""

    def __init__(self, net: PolicyValueNet, greedy: bool = True, name: str = "policy"):
        self.net, self.greedy, self.name = net.eval(), greedy, name

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        p = move_probabilities(self.net, game, [state])[0]
        return int(p.argmax()) if self.greedy else int(rng.choice(game.n_actions, p=p))
