"""Where a game starts: the position after a list of moves, and random openings.

A match between two near-deterministic players, and a batch of self-play games,
start from openings so that their games differ: :func:`random_openings` draws
them, :func:`opening_position` plays one out from the empty board.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rlcourse.errors import ConfigError
from rlcourse.games.base import Game, State
from rlcourse.validation import check_non_negative

__all__ = ["opening_position", "check_plies", "random_openings"]


def opening_position(game: Game, opening: Sequence[int]) -> State:
    """The position after the moves of ``opening`` from the empty board."""
    state = game.initial_state()
    for action in opening:
        state = game.next_state(state, action)
    return state


def check_plies(game: Game, plies) -> None:
    """Raise :class:`~rlcourse.errors.ConfigError` unless ``plies`` random moves can open ``game``: a whole
    number, 0 or more, that leaves the game open with at least two moves left."""
    plies = check_non_negative("the random plies of an opening", plies)
    cells = game.rows * game.cols
    if plies > cells - 2:
        raise ConfigError(f"{game.name} allows at most {cells - 2} random plies before a game (the game must still "
                          f"be open, with at least two moves left); got {plies}")


def random_openings(game: Game, n: int, plies: int, rng: np.random.Generator) -> list[tuple[int, ...]]:
    """``n`` openings of ``plies`` uniformly random legal moves each, drawn from ``rng``.

    An opening that ends the game, or that leaves the player to move a win in one,
    is drawn again: both colours must get a game. The openings are independent
    draws, so with few possible openings (tic-tac-toe, one ply: nine) some repeat.

    >>> from rlcourse.games import ConnectFour
    >>> random_openings(ConnectFour(), 3, 2, np.random.default_rng(0))
    [(5, 4), (3, 1), (2, 0)]
    """
    check_plies(game, plies)
    openings: list[tuple[int, ...]] = []
    tries = 0
    while len(openings) < n:
        tries += 1
        if tries > 1000 + 100 * n:
            raise ConfigError(f"found only {len(openings)} of {n} openings of {plies} random plies in {tries - 1} "
                              f"tries that leave {game.name} open with no win in one; use fewer plies")
        state, moves = game.initial_state(), []
        while len(moves) < plies and state.winner is None:
            moves.append(int(rng.choice(game.legal_actions(state))))
            state = game.next_state(state, moves[-1])
        if state.winner is None and not game.winning_actions(state):
            openings.append(tuple(moves))
    return openings
