"""Players behind one interface, and an arena that plays any two against each other.

A player is any object with a ``name`` and ``act(game, state, rng) -> action``.
:func:`make_player` builds one from its command-line name: ``random``,
``minimax`` (perfect, tic-tac-toe), ``alphabeta:DEPTH`` or ``mcts:SIMULATIONS``.

>>> from rlcourse.games import TicTacToe
>>> result = arena(TicTacToe(), make_player("minimax"), make_player("random"), games=20, seed=0)
>>> result.losses, result.wins + result.draws
(0, 20)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlcourse.errors import ConfigError
from rlcourse.games.base import Game

__all__ = ["RandomPlayer", "make_player", "play_game", "ArenaResult", "arena"]


class RandomPlayer:
    """Uniformly random legal moves."""

    name = "random"

    def act(self, game: Game, state, rng: np.random.Generator) -> int:
        return int(rng.choice(game.legal_actions(state)))


def make_player(spec: str, game: Game | None = None):
    """A player from its name: ``random``, ``minimax``, ``alphabeta:DEPTH``, ``mcts:SIMULATIONS``."""
    from rlcourse.mcts import MCTSPlayer
    from rlcourse.minimax import AlphaBetaPlayer, MinimaxPlayer

    name, _, arg = spec.partition(":")
    if name == "random" and not arg:
        return RandomPlayer()
    if name == "minimax" and not arg:
        if game is not None and game.name != "tictactoe":
            raise ConfigError(f"minimax searches the whole game tree, which only tic-tac-toe allows here; "
                              f"use alphabeta:DEPTH for {game.name}")
        return MinimaxPlayer()
    if name in ("alphabeta", "mcts"):
        if not arg.isdigit() or int(arg) < 1:
            raise ConfigError(f"{name} needs a positive whole number after the colon, e.g. "
                              f"{name}:{4 if name == 'alphabeta' else 200}; got {spec!r}")
        return AlphaBetaPlayer(int(arg)) if name == "alphabeta" else MCTSPlayer(int(arg))
    raise ConfigError(f"unknown player {spec!r}; use random, minimax, alphabeta:DEPTH or mcts:SIMULATIONS")


def play_game(game: Game, first, second, rng: np.random.Generator) -> int:
    """Play one game; return +1 if ``first`` won, -1 if ``second`` won, 0 for a draw."""
    state = game.initial_state()
    players = {1: first, -1: second}
    while state.winner is None:
        state = game.next_state(state, players[state.player].act(game, state, rng))
    return state.winner


@dataclass(frozen=True)
class ArenaResult:
    """Results for player A."""

    wins: int
    draws: int
    losses: int

    @property
    def games(self) -> int:
        return self.wins + self.draws + self.losses

    def as_dict(self) -> dict:
        return {"wins": self.wins, "draws": self.draws, "losses": self.losses, "games": self.games}


def arena(game: Game, player_a, player_b, games: int, seed: int = 0) -> ArenaResult:
    """Play ``games`` games, A first in the even-numbered ones and second in the others."""
    if games < 1:
        raise ConfigError(f"games must be a positive whole number, got {games}")
    rng = np.random.default_rng(seed)
    wins = draws = losses = 0
    for i in range(games):
        a_first = i % 2 == 0
        outcome = play_game(game, player_a, player_b, rng) if a_first else -play_game(game, player_b, player_a, rng)
        wins, draws, losses = wins + (outcome == 1), draws + (outcome == 0), losses + (outcome == -1)
    return ArenaResult(wins, draws, losses)
