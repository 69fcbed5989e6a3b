"""The ``Game`` interface and the immutable ``State`` shared by every game."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from rlcourse.errors import IllegalMoveError

__all__ = ["State", "Game"]


@dataclass(frozen=True, eq=False)
class State:
    """A position: ``board`` (read-only int8, +1 first player, -1 second, 0 empty) and who moves next."""

    board: np.ndarray
    player: int
    """The player to move, +1 or -1."""
    moves: int
    """Stones on the board."""
    winner: int | None
    """+1 or -1 once someone has won, 0 for a draw, None while the game goes on."""

    def key(self) -> bytes:
        """A hashable identity of the position (board and player), for transposition tables."""
        return self.board.tobytes() + (b"+" if self.player == 1 else b"-")


class Game(ABC):
    """Rules of a two-player, zero-sum, perfect-information board game. See :mod:`rlcourse.games`."""

    name: str
    rows: int
    cols: int
    n_actions: int

    def initial_state(self) -> State:
        board = np.zeros((self.rows, self.cols), dtype=np.int8)
        board.flags.writeable = False
        return State(board, 1, 0, None)

    @abstractmethod
    def legal_mask(self, state: State) -> np.ndarray:
        """``(n_actions,)`` bool: which actions are legal (all False once the game is over)."""

    def legal_actions(self, state: State) -> np.ndarray:
        return np.flatnonzero(self.legal_mask(state))

    def winning_actions(self, state: State) -> list[int]:
        """The moves that win at once for the player to move (none once the game is over).

        The generic version plays every legal move; games override it with a direct check.
        """
        return [int(a) for a in self.legal_actions(state)
                if self.next_state(state, int(a)).winner == state.player]

    @abstractmethod
    def _play(self, board: np.ndarray, action: int, player: int) -> tuple[int, int]:
        """Put ``player``'s stone for ``action`` on a writable ``board``; return the (row, col) it landed on."""

    @abstractmethod
    def _wins_through(self, board: np.ndarray, row: int, col: int) -> bool:
        """Whether the stone at (row, col) completes a winning line."""

    def check_action(self, state: State, action) -> int:
        """``action`` as an int, or :class:`~rlcourse.errors.IllegalMoveError` naming the legal ones."""
        if state.winner is not None:
            raise IllegalMoveError(f"the game is over ({self.describe_outcome(state)}); no move is legal")
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise IllegalMoveError(f"a move must be a whole number, got {action!r}") from None
        if a != action or not 0 <= a < self.n_actions or not self.legal_mask(state)[a]:
            raise IllegalMoveError(f"illegal move {action!r} in {self.name}; legal moves: "
                                   f"{self.legal_actions(state).tolist()}")
        return a

    def next_state(self, state: State, action: int) -> State:
        a = self.check_action(state, action)
        board = state.board.copy()
        row, col = self._play(board, a, state.player)
        board.flags.writeable = False
        moves = state.moves + 1
        if self._wins_through(board, row, col):
            winner = state.player
        elif moves == self.rows * self.cols:
            winner = 0
        else:
            winner = None
        return State(board, -state.player, moves, winner)

    def outcome(self, state: State) -> int | None:
        return state.winner

    def is_terminal(self, state: State) -> bool:
        return state.winner is not None

    def canonical(self, state: State) -> np.ndarray:
        """``(2, rows, cols)`` float32: plane 0 the stones of the player to move, plane 1 the opponent's."""
        return np.stack([state.board == state.player, state.board == -state.player]).astype(np.float32)

    @abstractmethod
    def symmetries(self, planes: np.ndarray, policy: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each symmetry of the board applied to ``planes`` ``(C, rows, cols)`` and to ``policy`` ``(n_actions,)``."""

    def describe_outcome(self, state: State) -> str:
        return {1: "X won", -1: "O won", 0: "a draw", None: "not over"}[state.winner]

    def render(self, state: State) -> str:
        symbols = {1: "X", -1: "O", 0: "."}
        rows = [" ".join(symbols[int(v)] for v in row) for row in state.board]
        return "\n".join(rows)
