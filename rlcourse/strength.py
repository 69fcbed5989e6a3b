r"""Judging a player by perfect play, not by its score against one opponent.

Tic-tac-toe is small enough to check exhaustively: :func:`exhaustive_check`
walks every position that can arise with the player as X, or as O, against
*any* opponent (the opponent's every legal move is followed), asks the player
for its move in each, and compares the move with the exact minimax value
(:func:`rlcourse.minimax.solve`). A move is an **error** when it worsens the
position's game-theoretic value for the mover: a win thrown to a draw or a
loss, a draw thrown to a loss. A player with no error is perfect: it draws
against perfect play and wins every position an opponent's mistake has made
winnable. A match against one opponent samples a few lines of this tree; the
check covers all of them.

A player is given to the check as ``moves(states) -> list of move lists``: for
each position, every move the player may play there (several when it breaks
ties at random), so a batched searcher can answer a whole level of the tree in
one call.

>>> from rlcourse.games import TicTacToe
>>> from rlcourse.minimax import optimal_actions
>>> game, table = TicTacToe(), {}
>>> perfect = exhaustive_check(game, lambda states: [optimal_actions(game, s, table) for s in states], table)
>>> perfect.errors, perfect.positions > 1000
(0, True)
>>> first_legal = exhaustive_check(game, lambda states: [[int(game.legal_actions(s)[0])] for s in states], table)
>>> first_legal.errors > 0
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rlcourse.games.base import Game, State
from rlcourse.minimax import solve

__all__ = ["PerfectPlayReport", "exhaustive_check", "argmax_moves"]


@dataclass
class PerfectPlayReport:
    """What :func:`exhaustive_check` found, for the player as first mover (X) and as second (O)."""

    positions: int = 0
    """Distinct positions where the player had to move (both sides together)."""
    errors: int = 0
    """Positions where a move the player may play worsens the game-theoretic value."""
    by_side: dict = field(default_factory=dict)
    """``{"first": (positions, errors), "second": (positions, errors)}``."""
    examples: list = field(default_factory=list)
    """Up to ten errors as ``(moves that led to the position, the bad move, value before, value after)``."""

    @property
    def perfect(self) -> bool:
        return self.errors == 0

    def __str__(self) -> str:
        sides = ", ".join(f"as {side}: {e} of {n}" for side, (n, e) in self.by_side.items())
        return f"{self.errors} errors in {self.positions} positions ({sides})"


def exhaustive_check(game: Game, moves: Callable[[list[State]], Sequence[Sequence[int]]],
                     table: dict | None = None) -> PerfectPlayReport:
    """Check the player's move in every position reachable with it as either side against any opponent.

    ``moves`` answers a list of positions with, for each, the moves the player may
    play there. ``table`` is a transposition table for :func:`~rlcourse.minimax.solve`
    (pass one to reuse it across checks). The walk goes level by level, so that
    ``moves`` is called once per ply with every position of that ply.
    """
    table = {} if table is None else table
    report = PerfectPlayReport()
    for side, player in (("first", 1), ("second", -1)):
        start = game.initial_state()
        frontier = {start.key(): (start, ())}
        if player == -1:  # the opponent opens with every legal move
            frontier = {}
            for a in game.legal_actions(start):
                s = game.next_state(start, int(a))
                frontier[s.key()] = (s, (int(a),))
        positions = errors = 0
        while frontier:
            states = [s for s, _ in frontier.values()]
            answers = moves(states)
            following: dict[bytes, tuple[State, tuple]] = {}
            for (s, line), choices in zip(frontier.values(), answers):
                positions += 1
                value = solve(game, s, table)
                bad = False
                for a in choices:
                    after = game.next_state(s, int(a))
                    kept = -solve(game, after, table)
                    if kept < value:
                        bad = True
                        if len(report.examples) < 10:
                            report.examples.append((line, int(a), value, kept))
                    if after.winner is not None:
                        continue
                    for b in game.legal_actions(after):  # every reply the opponent has
                        reply = game.next_state(after, int(b))
                        if reply.winner is None:
                            following.setdefault(reply.key(), (reply, line + (int(a), int(b))))
                errors += bad
            frontier = following
        report.by_side[side] = (positions, errors)
        report.positions += positions
        report.errors += errors
    return report


def argmax_moves(scores: np.ndarray, legal: np.ndarray) -> list[int]:
    """Every legal move with the highest score (``scores``, ``legal``: ``(n_actions,)``), the moves a player that
    breaks ties at random may play."""
    masked = np.where(legal, scores, -np.inf)
    return [int(a) for a in np.flatnonzero(masked == masked.max())]
