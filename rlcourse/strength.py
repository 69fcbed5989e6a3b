r"""Judging a Connect Four player by perfect play: its error rate on decisive positions.

A position is *decisive* if its moves do not all lead to the same outcome under
perfect play (:mod:`rlcourse.solver`): some move wins and another draws or loses,
or some draws and another loses. A move is an **error** if its outcome class is
below the position's (a win turned into a draw or a loss, a draw into a loss).
Two errors are counted apart, since they need no search at all to avoid:

* a **missed win**: the mover could win at once and played something else;
* a **missed block**: the opponent threatens to win at exactly one column, the mover
  cannot win at once, and did not play that column.

The package ships a set of decisive positions from random games, labelled by the
solver (``rlcourse/data/connect4_decisive.csv``, built by
``benchmarks/c4_decisive_positions.py``), in two splits: ``train``, a third of it,
for learning curves during training, and ``test`` for reported figures only.

The error rate :math:`\hat p = k / n` comes with Wilson's 95% interval,

.. math:: \frac{\hat p + z^2/2n \pm z \sqrt{\hat p (1 - \hat p)/n + z^2/4n^2}}{1 + z^2/n}, \quad z = 1.96,

which stays inside [0, 1] and is sensible at :math:`k = 0`.

>>> import numpy as np
>>> from rlcourse.arena import RandomPlayer
>>> from rlcourse.games import ConnectFour
>>> positions = decisive_positions("test")[:50]
>>> result = solver_errors(ConnectFour(), RandomPlayer(), positions, seed=0)
>>> result.positions, 0.2 < result.error_rate < 0.9
(50, True)
>>> wilson_interval(0, 10)  # no error in 10 positions: the rate is still below 0.28 only
(0.0, 0.2775)
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from rlcourse.errors import ConfigError, IllegalMoveError, PositionError
from rlcourse.games.base import Game, State
from rlcourse.solver import Position, Solver, column_mask, playable, state_from_moves, winning_spots

__all__ = ["DecisivePosition", "label", "decisive_positions", "SolverErrors", "wilson_interval", "solver_errors",
           "NetworkPlayer", "network_moves"]

CLASS_LETTERS = {1: "W", 0: "D", -1: "L"}
SPLITS = ("train", "test", "all")


@dataclass(frozen=True)
class DecisivePosition:
    """A position and the outcome class of each of its moves, for the player to move."""

    moves: str
    """The move string, columns 1-7 (Pons' notation)."""
    outcome: int
    """The position's outcome under perfect play: +1, 0, -1."""
    columns: str
    """One character per column: ``W``, ``D``, ``L``, the mover's outcome after playing it, or ``-`` (full)."""
    win_now: bool
    """The mover has a move that wins at once."""
    must_block: bool
    """The opponent threatens to win at exactly one column, and the mover cannot win at once."""
    split: str = "test"

    @property
    def ply(self) -> int:
        return len(self.moves)

    def state(self) -> State:
        return state_from_moves(self.moves)

    def action_outcome(self, action: int) -> int:
        """The outcome class of playing column ``action`` (0-6)."""
        letter = self.columns[action] if 0 <= action < len(self.columns) else "-"
        if letter == "-":
            raise IllegalMoveError(f"action {action!r} is not legal after {self.moves!r}; legal columns: "
                                   f"{[c for c, x in enumerate(self.columns) if x != '-']}")
        return {"W": 1, "D": 0, "L": -1}[letter]

    @property
    def decisive(self) -> bool:
        return len(set(self.columns) - {"-"}) > 1


def label(moves: str, solver: Solver | None = None, split: str = "test") -> DecisivePosition:
    """Solve every move of the position after ``moves`` (decisive or not: see :attr:`DecisivePosition.decisive`)."""
    state = state_from_moves(moves)
    if state.winner is not None:
        raise PositionError(f"the game is over after {moves!r}; there is no move to judge")
    pos = Position.from_state(state)
    outcomes = (solver or Solver()).move_outcomes(pos)
    threats = winning_spots(pos.current ^ pos.mask, pos.mask) & playable(pos.mask)
    win_now = pos.can_win_next()
    return DecisivePosition(
        moves=moves, outcome=max(outcomes.values()),
        columns="".join(CLASS_LETTERS[outcomes[c]] if c in outcomes else "-" for c in range(7)),
        win_now=win_now, must_block=not win_now and threats != 0 and threats & (threats - 1) == 0, split=split)


def decisive_positions(split: str = "test", path=None) -> list[DecisivePosition]:
    """The shipped decisive positions of ``split`` (``train``, ``test`` or ``all``), or those of a CSV at ``path``."""
    if split not in SPLITS:
        raise ConfigError(f"split must be one of {', '.join(SPLITS)}; got {split!r}")
    if path is None:
        text = resources.files("rlcourse").joinpath("data/connect4_decisive.csv").read_text()
    else:
        with open(path) as f:
            text = f.read()
    rows = csv.DictReader(text.splitlines())
    return [DecisivePosition(r["moves"], int(r["outcome"]), r["columns"], r["win_now"] == "1",
                             r["must_block"] == "1", r["split"])
            for r in rows if split == "all" or r["split"] == split]


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval for a proportion ``k / n`` (rounded to 4 places)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


@dataclass(frozen=True)
class SolverErrors:
    """A player's errors on a set of decisive positions."""

    positions: int
    errors: int
    """Moves that worsened the outcome class."""
    win_positions: int
    """Positions where the mover could win at once."""
    missed_wins: int
    block_positions: int
    """Positions with a single threat to block (and no win at once)."""
    missed_blocks: int

    @property
    def error_rate(self) -> float:
        return self.errors / self.positions

    @property
    def interval(self) -> tuple[float, float]:
        """Wilson's 95% interval of the error rate."""
        return wilson_interval(self.errors, self.positions)

    @property
    def missed_win_rate(self) -> float:
        return self.missed_wins / self.win_positions if self.win_positions else math.nan

    @property
    def missed_block_rate(self) -> float:
        return self.missed_blocks / self.block_positions if self.block_positions else math.nan

    def as_dict(self) -> dict:
        return {"positions": self.positions, "errors": self.errors, "error_rate": self.error_rate,
                "interval": list(self.interval), "win_positions": self.win_positions,
                "missed_wins": self.missed_wins, "block_positions": self.block_positions,
                "missed_blocks": self.missed_blocks}


def solver_errors(game: Game, player, positions: list[DecisivePosition], seed: int = 0) -> SolverErrors:
    """Score ``player``'s move in each of ``positions`` against the solver's labels.

    ``player`` is any player (``act(game, state, rng)``, one position at a time), or
    one with ``act_batch(game, states, rng) -> actions`` that moves in every position
    at once (:class:`NetworkPlayer`). A position that is not decisive is refused: every
    move would score the same there.
    """
    if not positions:
        raise ConfigError("no positions to score")
    for p in positions:
        if not p.decisive:
            raise ConfigError(f"position {p.moves!r} is not decisive (its moves: {p.columns}); every move scores "
                              f"the same there")
    rng = np.random.default_rng(seed)
    states = [p.state() for p in positions]
    if hasattr(player, "act_batch"):
        actions = list(player.act_batch(game, states, rng))
    else:
        actions = [player.act(game, s, rng) for s in states]
    errors = missed_wins = missed_blocks = 0
    for p, s, a in zip(positions, states, actions):
        a = game.check_action(s, a)
        errors += p.action_outcome(a) < p.outcome
        if p.win_now:
            missed_wins += game.next_state(s, a).winner != s.player
        if p.must_block:
            pos = Position.from_state(s)
            threat = winning_spots(pos.current ^ pos.mask, pos.mask) & playable(pos.mask)
            missed_blocks += not threat & column_mask(a)
    return SolverErrors(len(positions), int(errors), sum(p.win_now for p in positions), int(missed_wins),
                        sum(p.must_block for p in positions), int(missed_blocks))


def network_moves(net, game: Game, states: list[State], simulations: int, rng: np.random.Generator,
                  c_puct: float = 1.5) -> list[int]:
    """The move of a network in each of ``states``: the most visited after ``simulations`` of PUCT (no noise),
    as :class:`rlcourse.alphazero.AlphaZeroPlayer` plays, but with the leaves of all searches evaluated in one
    batch per simulation; ``simulations=0`` plays the policy head's most likely move, without search."""
    from rlcourse.alphazero import evaluate_states
    from rlcourse.mcts import MCTS, terminal_value

    if simulations < 0:
        raise ConfigError(f"simulations must be 0 (the raw policy) or more, got {simulations}")
    priors, _ = evaluate_states(net, game, states)
    if simulations == 0:
        return [_pick(row, rng) for row in priors]
    searches = [MCTS(game, None, simulations, c_puct, "puct", rng=rng) for _ in states]
    for search, s, p in zip(searches, states, priors):
        search.start(s, p)
    for _ in range(simulations):
        paths = [search.select_leaf() for search in searches]
        pending = []
        for i, path in enumerate(paths):
            if path[-1].state.winner is not None:
                searches[i].expand_and_backup(path, None, terminal_value(path[-1].state))
            else:
                pending.append(i)
        if pending:
            leaf_priors, values = evaluate_states(net, game, [paths[i][-1].state for i in pending])
            for i, p, v in zip(pending, leaf_priors, values):
                searches[i].expand_and_backup(paths[i], p, float(v))
    return [_pick(search.visit_counts(), rng) for search in searches]


def _pick(scores: np.ndarray, rng: np.random.Generator) -> int:
    best = np.flatnonzero(scores == scores.max())
    return int(best[0] if len(best) == 1 else rng.choice(best))


class NetworkPlayer:
    """A policy-value network as a player that moves in many positions at once (see :func:`network_moves`)."""

    def __init__(self, net, simulations: int, c_puct: float = 1.5, name: str | None = None):
        if simulations < 0:
            raise ConfigError(f"simulations must be 0 (the raw policy) or more, got {simulations}")
        self.net, self.simulations, self.c_puct = net.eval(), simulations, c_puct
        self.name = name or (f"alphazero:{simulations}" if simulations else "network (no search)")

    def act_batch(self, game: Game, states: list[State], rng: np.random.Generator) -> list[int]:
        return network_moves(self.net, game, states, self.simulations, rng, self.c_puct)

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        return self.act_batch(game, [state], rng)[0]
