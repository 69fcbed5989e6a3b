"""Tic-tac-toe: 3x3, three in a row wins. Action ``a`` is the cell ``(a // 3, a % 3)``, row by row.

>>> game = TicTacToe()
>>> s = game.initial_state()
>>> for a in (4, 0, 8, 2, 1, 7, 6, 3, 5):
...     s = game.next_state(s, a)
>>> print(game.render(s))
O X O
O X X
X O X
>>> game.outcome(s)  # a draw
0
"""

from __future__ import annotations

import numpy as np

from rlcourse.games.base import Game, State

__all__ = ["TicTacToe"]

_LINES = ((0, 1, 2), (3, 4, 5), (6, 7, 8), (0, 3, 6), (1, 4, 7), (2, 5, 8), (0, 4, 8), (2, 4, 6))


class TicTacToe(Game):
    name, rows, cols, n_actions = "tictactoe", 3, 3, 9

    def legal_mask(self, state: State) -> np.ndarray:
        if state.winner is not None:
            return np.zeros(9, dtype=bool)
        return state.board.reshape(-1) == 0

    def _play(self, board, action, player):
        row, col = divmod(action, 3)
        board[row, col] = player
        return row, col

    def _wins_through(self, board, row, col):
        p = board[row, col]
        return bool((board[row] == p).all() or (board[:, col] == p).all()
                    or (row == col and (np.diag(board) == p).all())
                    or (row + col == 2 and (np.diag(board[:, ::-1]) == p).all()))

    def winning_actions(self, state: State) -> list[int]:
        if state.winner is not None:
            return []
        cells, p = state.board.reshape(-1).tolist(), state.player
        return [a for a in range(9) if cells[a] == 0 and any(
            all(cells[b] == p for b in line if b != a) for line in _LINES if a in line)]

    def symmetries(self, planes, policy):
        out = []
        grid = policy.reshape(3, 3)
        for k in range(4):
            for flip in (False, True):
                b, g = np.rot90(planes, k, axes=(1, 2)), np.rot90(grid, k)
                if flip:
                    b, g = b[:, :, ::-1], g[:, ::-1]
                out.append((np.ascontiguousarray(b), np.ascontiguousarray(g).reshape(-1)))
        return out
