import numpy as np
import pytest

from rlcourse.errors import ConfigError, IllegalMoveError
from rlcourse.games import ConnectFour, TicTacToe, make_game

pettingzoo_classic = pytest.importorskip("pettingzoo.classic", reason="PettingZoo is the rules oracle (dev extra)")


def pz_to_ours_tictactoe(a):
    return (a % 3) * 3 + a // 3  # PettingZoo numbers tic-tac-toe cells column by column


def play_against_oracle(game, pz_env, to_ours, games, seed):
    rng = np.random.default_rng(seed)
    from_ours = {to_ours(a): a for a in range(game.n_actions)}
    for g in range(games):
        pz_env.reset(seed=seed + g)
        state = game.initial_state()
        while True:
            agent = pz_env.agent_selection
            obs, _, term, trunc, _ = pz_env.last()
            if term or trunc:
                break
            pz_mask = obs["action_mask"].astype(bool)
            ours = game.legal_mask(state)
            assert np.array_equal(np.array([pz_mask[from_ours[a]] for a in range(game.n_actions)]), ours)
            assert (agent == pz_env.possible_agents[0]) == (state.player == 1)
            action = int(rng.choice(game.legal_actions(state)))
            state = game.next_state(state, action)
            pz_env.step(from_ours[action])
        assert game.is_terminal(state)
        first, second = pz_env.possible_agents
        rewards = pz_env.rewards
        expected = 1 if rewards[first] > 0 else -1 if rewards[second] > 0 else 0
        assert game.outcome(state) == expected


def test_tictactoe_rules_agree_with_pettingzoo():
    play_against_oracle(TicTacToe(), pettingzoo_classic.tictactoe_v3.env(), pz_to_ours_tictactoe, 300, seed=0)


def test_connect_four_rules_agree_with_pettingzoo():
    play_against_oracle(ConnectFour(), pettingzoo_classic.connect_four_v3.env(), lambda a: a, 200, seed=1)


def test_illegal_moves_are_refused_with_the_legal_ones_named():
    game = TicTacToe()
    s = game.next_state(game.initial_state(), 4)
    with pytest.raises(IllegalMoveError, match=r"illegal move 4 in tictactoe; legal moves: \[0, 1, 2, 3, 5, 6, 7, 8\]"):
        game.next_state(s, 4)
    with pytest.raises(IllegalMoveError, match="illegal move 9"):
        game.next_state(s, 9)
    with pytest.raises(IllegalMoveError, match="a move must be a whole number, got 'x'"):
        game.next_state(s, "x")
    c4 = ConnectFour()
    s = c4.initial_state()
    for _ in range(6):
        s = c4.next_state(s, 0)
    with pytest.raises(IllegalMoveError, match=r"illegal move 0 in connect4; legal moves: \[1, 2, 3, 4, 5, 6\]"):
        c4.next_state(s, 0)
    for a in (1, 1, 2, 2, 3):  # X's bottom row: columns 0 to 3
        s = c4.next_state(s, a)
    assert s.winner == 1
    with pytest.raises(IllegalMoveError, match="the game is over"):
        c4.next_state(s, 5)
    with pytest.raises(ConfigError, match="unknown game 'chess'"):
        make_game("chess")


def test_states_are_immutable_and_canonical_from_the_movers_view():
    game = TicTacToe()
    s0 = game.initial_state()
    s1 = game.next_state(s0, 0)
    assert s0.board.sum() == 0 and not s1.board.flags.writeable
    with pytest.raises(ValueError):
        s1.board[0, 0] = 5
    planes = game.canonical(s1)  # O to move: X's stone is the opponent's
    assert planes.shape == (2, 3, 3) and planes[1, 0, 0] == 1 and planes[0].sum() == 0


def test_connect_four_wins_in_every_direction():
    c4 = ConnectFour()
    lines = {"vertical": [0, 1, 0, 1, 0, 1, 0], "diagonal": [0, 1, 1, 2, 2, 3, 2, 3, 3, 6, 3],
             "anti-diagonal": [6, 5, 5, 4, 4, 3, 4, 3, 3, 0, 3]}
    for name, moves in lines.items():
        s = c4.initial_state()
        for a in moves:
            s = c4.next_state(s, a)
        assert s.winner == 1, name


@pytest.mark.parametrize("game", [TicTacToe(), ConnectFour()])
def test_symmetries_map_legal_policies_to_legal_policies(game):
    rng = np.random.default_rng(0)
    s = game.initial_state()
    for _ in range(3):
        s = game.next_state(s, int(rng.choice(game.legal_actions(s))))
    planes, policy = game.canonical(s), game.legal_mask(s).astype(np.float32)
    syms = game.symmetries(planes, policy)
    assert len(syms) == (8 if isinstance(game, TicTacToe) else 2)
    for b, p in syms:
        # a cell is legal exactly where both planes are empty (tic-tac-toe) / the top row is empty (connect four)
        empty = (b.sum(0) == 0)
        legal = empty.reshape(-1) if isinstance(game, TicTacToe) else empty[0]
        assert np.array_equal(p.astype(bool), legal)
