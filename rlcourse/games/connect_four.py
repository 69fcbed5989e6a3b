"""Connect Four: 6 rows by 7 columns; a stone drops to the lowest empty cell of its column; four in a row
(across, down or diagonal) wins. Action ``a`` is column ``a``; row 0 is the top.

>>> game = ConnectFour()
>>> s = game.initial_state()
>>> for a in (3, 3, 4, 4, 5, 5, 6):  # X completes the bottom row from column 3 to 6
...     s = game.next_state(s, a)
>>> game.outcome(s), game.legal_actions(s).size
(1, 0)
"""

from __future__ import annotations

import numpy as np

from rlcourse.games.base import Game, State

__all__ = ["ConnectFour"]


class ConnectFour(Game):
    name, rows, cols, n_actions = "connect4", 6, 7, 7

    def legal_mask(self, state: State) -> np.ndarray:
        if state.winner is not None:
            return np.zeros(7, dtype=bool)
        return state.board[0] == 0

    def _play(self, board, action, player):
        row = int(np.flatnonzero(board[:, action] == 0)[-1])  # the lowest empty cell
        board[row, action] = player
        return row, action

    def _wins_through(self, board, row, col):
        p = board[row, col]
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            count = 1
            for sign in (1, -1):
                r, c = row + sign * dr, col + sign * dc
                while 0 <= r < 6 and 0 <= c < 7 and board[r, c] == p:
                    count += 1
                    r, c = r + sign * dr, c + sign * dc
            if count >= 4:
                return True
        return False

    def winning_actions(self, state: State) -> list[int]:
        if state.winner is not None:
            return []
        board, p, wins = state.board.tolist(), state.player, []
        for col in range(7):
            if board[0][col] != 0:
                continue
            row = 5
            while board[row][col] != 0:
                row -= 1
            for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
                count = 1
                for sign in (1, -1):
                    r, c = row + sign * dr, col + sign * dc
                    while 0 <= r < 6 and 0 <= c < 7 and board[r][c] == p:
                        count += 1
                        r, c = r + sign * dr, c + sign * dc
                if count >= 4:
                    wins.append(col)
                    break
        return wins

    def symmetries(self, planes, policy):
        return [(planes, policy), (np.ascontiguousarray(planes[:, :, ::-1]), np.ascontiguousarray(policy[::-1]))]

    def render(self, state: State) -> str:
        return super().render(state) + "\n" + " ".join(str(c) for c in range(7))
