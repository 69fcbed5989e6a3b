r"""Players behind one interface, and an arena that plays any two against each other.

A player is any object with a ``name`` and ``act(game, state, rng) -> action``.
:func:`make_player` builds one from its command-line name: ``random``,
``minimax`` (perfect, tic-tac-toe), ``alphabeta:DEPTH``, ``mcts:SIMULATIONS``,
``alphazero`` (the shipped agent) or a checkpoint's path.

>>> from rlcourse.games import TicTacToe
>>> result = arena(TicTacToe(), make_player("minimax"), make_player("random"),
...                games=20, seed=0)
>>> result.losses, result.wins + result.draws
(0, 20)

Two near-deterministic players replay the same few games from the empty board,
so a hundred games measure little. Engine testers play from many openings instead,
each twice with the colours swapped: with ``random_plies=N`` opening ``k`` is N
random legal moves (:func:`~rlcourse.games.random_openings`), A plays X in game
``2k`` and O in game ``2k + 1``, and :class:`ArenaResult` reports the score with
its 95% interval and the Elo difference it implies.

>>> result = arena(TicTacToe(), make_player("minimax"), make_player("random"),
...                games=20, seed=0, random_plies=1)
>>> result.losses, result.pairs is not None
(0, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rlcourse.errors import ConfigError, IllegalMoveError, shown
from rlcourse.games import Game, opening_position, random_openings
from rlcourse.games.openings import check_plies
from rlcourse.mcts import MCTSPlayer
from rlcourse.minimax import AlphaBetaPlayer, MinimaxPlayer

__all__ = ["RandomPlayer", "ARENA_SIMULATIONS", "make_player", "play_game", "match_schedule", "elo_difference",
           "ArenaResult", "arena",
           # from rlcourse.games
           "opening_position", "random_openings"]

Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile: a two-sided 95% interval is the estimate plus or minus Z95 standard errors."""


#: Simulations per move of a trained network in the arena and in the checks of its strength, per game.
ARENA_SIMULATIONS = {"tictactoe": 64, "connect4": 256}


class RandomPlayer:
    """Uniformly random legal moves."""

    name = "random"

    def act(self, game: Game, state, rng: np.random.Generator) -> int:
        return int(rng.choice(game.legal_actions(state)))


MAX_DEPTH = 42
"""The deepest alpha-beta search a player spec asks for: a Connect Four game has at most 42 moves."""
MAX_SIMULATIONS = 1_000_000
"""The most simulations per move a player spec (or ``--simulations``) asks for: minutes a move already."""


def make_player(spec: str, game: Game | None = None, simulations: int | None = None):
    """A player from its command-line name: ``random``, ``minimax``, ``alphabeta:DEPTH``, ``mcts:SIMULATIONS``,
    ``alphazero`` (the agent shipped with the package for ``game``) or the path of a checkpoint
    (``*.safetensors``).

    A network player searches ``simulations`` per move (default: the game's
    :data:`ARENA_SIMULATIONS`), with the one-ply tactics of the run that trained it
    (:meth:`rlcourse.puct.AlphaZeroPlayer.as_trained`).
    """
    name, _, arg = spec.partition(":")
    if spec == "alphazero" or spec.endswith((".safetensors", ".pt")):
        # torch only for a network player: the arena and the search players need none (the MCTS chapter)
        from rlcourse.checkpoints import load_policy, shipped_agent
        from rlcourse.puct import AlphaZeroPlayer

        if game is None:
            raise ConfigError(f"the player {shown(spec)} needs the game it plays")
        if simulations is not None and not 1 <= simulations <= MAX_SIMULATIONS:
            raise ConfigError(f"simulations must be from 1 to {MAX_SIMULATIONS}, got {shown(simulations)}")
        net, checkpoint = load_policy(shipped_agent(game.name) if spec == "alphazero" else spec, env_id=game.name)
        return AlphaZeroPlayer.as_trained(net, checkpoint.get("config"), simulations or ARENA_SIMULATIONS[game.name],
                                          name=spec)
    if name == "random" and not arg:
        return RandomPlayer()
    if name == "minimax" and not arg:
        if game is not None and game.name != "tictactoe":
            raise ConfigError(f"minimax searches the whole game tree, which only tic-tac-toe allows here; "
                              f"use alphabeta:DEPTH for {game.name}")
        return MinimaxPlayer()
    if name in ("alphabeta", "mcts"):
        most = MAX_DEPTH if name == "alphabeta" else MAX_SIMULATIONS
        if not (arg.isascii() and arg.isdigit() and len(arg) <= len(str(most))) or not 1 <= int(arg) <= most:
            raise ConfigError(f"{name} needs a whole number from 1 to {most} after the colon, e.g. "
                              f"{name}:{4 if name == 'alphabeta' else 200}; got {shown(spec)}")
        return AlphaBetaPlayer(int(arg)) if name == "alphabeta" else MCTSPlayer(int(arg))
    raise ConfigError(f"unknown player {shown(spec)}; use random, minimax, alphabeta:DEPTH, mcts:SIMULATIONS, "
                      f"alphazero or the path of a checkpoint (.safetensors)")


def play_game(game: Game, first, second, rng: np.random.Generator, opening: Sequence[int] = ()) -> int:
    """Play one game from the position after ``opening``; +1 if ``first`` (X) won, -1 if ``second`` won, 0 a draw."""
    state = opening_position(game, opening)
    players = {1: first, -1: second}
    while state.winner is None:
        state = game.next_state(state, players[state.player].act(game, state, rng))
    return state.winner


def match_schedule(game: Game, games: int, rng: np.random.Generator, random_plies: int = 0,
                   openings: Sequence[Sequence[int]] | None = None) -> list[tuple[tuple[int, ...], bool]]:
    """Game ``i``'s opening and whether A plays X (the side that moved first) in it.

    Without openings (``random_plies=0``, no list) every game starts on the empty
    board and A plays X in the even-numbered games; ``rng`` is not used. With
    openings, pair ``k`` (games ``2k`` and ``2k + 1``) plays opening ``k`` (random,
    or the explicit list cycled), A as X then as O, so ``games`` must be even.

    >>> from rlcourse.games import TicTacToe
    >>> match_schedule(TicTacToe(), 4, np.random.default_rng(0),
    ...                openings=[(4,), (0, 8)])
    [((4,), True), ((4,), False), ((0, 8), True), ((0, 8), False)]
    """
    if not isinstance(games, (int, np.integer)) or games < 1:
        raise ConfigError(f"games must be a positive whole number, got {games!r}")
    check_plies(game, random_plies)
    if random_plies and openings is not None:
        raise ConfigError("give random plies or a list of openings, not both")
    if not random_plies and openings is None:
        return [((), i % 2 == 0) for i in range(games)]
    if games % 2:
        raise ConfigError(f"with openings the games come in pairs (each opening twice, colours swapped), so their "
                          f"number must be even; got {games}")
    if openings is None:
        book = random_openings(game, games // 2, random_plies, rng)
    else:
        book = [tuple(int(a) for a in o) for o in openings]
        if not book:
            raise ConfigError("the list of openings is empty")
        for k, opening in enumerate(book):
            try:
                state = opening_position(game, opening)
            except IllegalMoveError as err:
                raise ConfigError(f"opening {k + 1} {list(opening)}: {err}") from None
            if state.winner is not None:
                raise ConfigError(f"opening {k + 1} {list(opening)} ends the game ({game.describe_outcome(state)})")
    return [(book[(i // 2) % len(book)], i % 2 == 0) for i in range(games)]


def elo_difference(score: float) -> float:
    r"""The Elo difference :math:`-400 \log_{10}(1/s - 1)` whose expected score is ``s`` (+-inf at 1 and 0).

    >>> round(elo_difference(0.76), 1), elo_difference(0.5), elo_difference(1.0)
    (200.2, 0.0, inf)
    """
    if score >= 1:
        return math.inf
    if score <= 0:
        return -math.inf
    return 400 * math.log10(score / (1 - score))  # = -400 log10(1/s - 1), without a -0.0 at s = 1/2


@dataclass(frozen=True)
class ArenaResult:
    r"""Results for player A: wins, draws and losses, the score, its 95% interval and the Elo difference.

    The **score** is :math:`s = (W + D/2) / n` over :math:`n` games. Its interval
    treats the match as :math:`m` independent units, each scoring :math:`y \in [0, 1]`:

    - **pairs**, when the games were played in pairs (``pairs`` holds how many pairs
      A scored 0, 1/2, 1, 3/2 and 2 points in: the pentanomial model of fishtest);
      a pair's unit score is its points / 2. The two games of a pair share their
      opening and are correlated, so the pair, not the game, is the independent unit;
    - **games** otherwise (the trinomial model): :math:`y \in \{1, 1/2, 0\}`.

    The interval is Agresti and Coull's (1998): add :math:`z^2/2` units that scored 1
    and :math:`z^2/2` that scored 0 (:math:`z = 1.96`; about two of each), then take the
    normal interval of the mean of the :math:`\tilde m = m + z^2` units:

    .. math:: \tilde s = \frac{\sum_j y_j + z^2/2}{\tilde m}, \quad
              \tilde\sigma^2 = \frac{1}{\tilde m} \sum_{j \in \text{units and pseudo-units}} (y_j - \tilde s)^2,
              \quad \tilde s \pm z \, \tilde\sigma / \sqrt{\tilde m},

    clipped to [0, 1]. With wins and losses only, this is the textbook Agresti-Coull
    interval; unlike the plain normal (Wald) interval it does not shrink to a point
    when every game has the same result (all wins, all draws). The **Elo difference**
    is :func:`elo_difference` of the score; its **error** is half the width of the
    interval's ends mapped to Elo (infinite when an end is 0 or 1). At a score of 1
    (or 0) the Elo difference is infinite: ``elo`` then reports the Elo of the
    interval's lower (upper) end, the most the games can claim.

    By hand, 10 wins and 10 losses (no pairs): :math:`\tilde m = 20 + 3.84 = 23.84`,
    :math:`\tilde s = (10 + 1.92) / 23.84 = 0.5`, :math:`\tilde\sigma^2 = 0.25`, so the
    interval is :math:`0.5 \pm 1.96 \sqrt{0.25 / 23.84} = 0.5 \pm 0.20`:

    >>> r = ArenaResult(wins=10, draws=0, losses=10)
    >>> r.score, [round(x, 3) for x in r.score_interval], r.elo
    (0.5, [0.299, 0.701], 0.0)
    >>> print(ArenaResult(63, 30, 7))
    63 wins, 30 draws, 7 losses: score 0.78 [0.71, 0.83] (95%), Elo +220 ± 62
    >>> print(ArenaResult(20, 0, 0))  # doctest: +NORMALIZE_WHITESPACE
    20 wins, 0 draws, 0 losses: score 1.00 [0.81, 1.00] (95%),
    Elo +252 or more (95%)
    """

    wins: int
    draws: int
    losses: int
    pairs: tuple[int, int, int, int, int] | None = None
    """Pairs (games ``2k``, ``2k + 1``) in which A scored 0, 1/2, 1, 3/2 and 2 points; None if not played in pairs."""

    @classmethod
    def from_outcomes(cls, outcomes: Sequence[int]) -> ArenaResult:
        """The result of A's outcomes (+1 win, 0 draw, -1 loss) in game order; games 2k and 2k+1 form a pair if
        their number is even."""
        outcomes = [int(o) for o in outcomes]
        pairs = None
        if len(outcomes) % 2 == 0:
            points = [(a + 1) + (b + 1) for a, b in zip(outcomes[::2], outcomes[1::2])]  # half-points: 0..4
            pairs = tuple(points.count(k) for k in range(5))
        return cls(outcomes.count(1), outcomes.count(0), outcomes.count(-1), pairs)

    @property
    def games(self) -> int:
        return self.wins + self.draws + self.losses

    @property
    def score(self) -> float:
        """Wins plus half the draws, per game."""
        return (self.wins + 0.5 * self.draws) / self.games if self.games else math.nan

    def _units(self) -> tuple[np.ndarray, np.ndarray]:
        """The unit scores and how many units scored each: pairs if recorded, else games."""
        if self.pairs is not None:
            return np.array([0.0, 0.25, 0.5, 0.75, 1.0]), np.array(self.pairs, dtype=float)
        return np.array([1.0, 0.5, 0.0]), np.array([self.wins, self.draws, self.losses], dtype=float)

    @property
    def score_interval(self) -> tuple[float, float]:
        """The 95% Agresti-Coull interval of the score (see the class docstring)."""
        values, counts = self._units()
        if not counts.sum():
            return (math.nan, math.nan)
        values, counts = np.append(values, [1.0, 0.0]), np.append(counts, [Z95**2 / 2, Z95**2 / 2])
        m = counts.sum()
        centre = float((counts * values).sum() / m)
        half = Z95 * math.sqrt(float((counts * (values - centre) ** 2).sum()) / m / m)
        return (max(0.0, centre - half), min(1.0, centre + half))

    @property
    def elo_interval(self) -> tuple[float, float]:
        """The ends of the score's interval as Elo differences (+-inf at 1 and 0)."""
        low, high = self.score_interval
        return (elo_difference(low), elo_difference(high))

    @property
    def elo(self) -> float:
        """The Elo difference of the score; at a score of 1 (0), that of the interval's lower (upper) end."""
        low, high = self.elo_interval
        return low if self.score == 1 else high if self.score == 0 else elo_difference(self.score)

    @property
    def elo_error(self) -> float:
        """Half the width of :attr:`elo_interval` (inf when an end is infinite)."""
        low, high = self.elo_interval
        return (high - low) / 2

    def __str__(self) -> str:
        low, high = self.score_interval
        text = (f"{self.wins} wins, {self.draws} draws, {self.losses} losses: "
                f"score {self.score:.2f} [{low:.2f}, {high:.2f}] (95%), Elo ")
        elo_low, elo_high = self.elo_interval
        if self.score in (0.0, 1.0):
            return text + f"{self.elo:+.0f} or {'more' if self.score == 1 else 'less'} (95%)"
        if math.isinf(self.elo_error):
            bound = f"{elo_low:+.0f} or more" if math.isfinite(elo_low) else f"{elo_high:+.0f} or less"
            return text + f"{self.elo:+.0f} (95%: {bound})"
        return text + f"{self.elo:+.0f} ± {self.elo_error:.0f}"

    def as_dict(self) -> dict:
        """The counts, the score and its interval, the Elo difference with its error and interval (JSON-ready:
        an infinite Elo value is None)."""
        def finite(x: float, digits: int):
            return round(float(x), digits) if math.isfinite(x) else None

        return {"wins": self.wins, "draws": self.draws, "losses": self.losses, "games": self.games,
                "pairs": None if self.pairs is None else list(self.pairs), "score": finite(self.score, 4),
                "score_interval": [finite(x, 4) for x in self.score_interval], "elo": finite(self.elo, 1),
                "elo_error": finite(self.elo_error, 1), "elo_interval": [finite(x, 1) for x in self.elo_interval]}


def arena(game: Game, player_a, player_b, games: int, seed: int = 0, random_plies: int = 0,
          openings: Sequence[Sequence[int]] | None = None, progress: bool = False) -> ArenaResult:
    """Play ``games`` games of A against B (see :func:`match_schedule` for who plays X from which opening).

    Without openings, A plays X in the even-numbered games from the empty board. With
    ``random_plies=N`` (or an explicit list of ``openings``, cycled), games ``2k`` and
    ``2k + 1`` start from opening ``k``, A as X then as O. Everything is drawn from
    ``np.random.default_rng(seed)``: the openings first, then the players' moves. ``progress`` shows a
    progress bar of the games on stderr.
    """
    rng = np.random.default_rng(seed)
    schedule = match_schedule(game, games, rng, random_plies, openings)
    if progress:
        from tqdm.auto import tqdm  # only when asked: the arena imports no more than NumPy

        schedule = tqdm(schedule, desc=f"{getattr(player_a, 'name', 'A')} vs {getattr(player_b, 'name', 'B')}",
                        unit="game")
    outcomes = [play_game(game, player_a, player_b, rng, opening) if a_first
                else -play_game(game, player_b, player_a, rng, opening) for opening, a_first in schedule]
    return ArenaResult.from_outcomes(outcomes)
