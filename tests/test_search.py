import numpy as np
import pytest

from rlcourse.arena import arena, make_player, play_game
from rlcourse.errors import ConfigError
from rlcourse.games import ConnectFour, TicTacToe
from rlcourse.mcts import MCTS, MCTSPlayer, Node, RandomPlayouts
from rlcourse.minimax import AlphaBetaPlayer, MinimaxPlayer, alphabeta, connect_four_heuristic, solve


def position(game, moves):
    s = game.initial_state()
    for a in moves:
        s = game.next_state(s, a)
    return s


# positions: (game, moves so far, the move that wins or blocks)
WIN_IN_ONE = [(TicTacToe(), (0, 3, 1, 4), 2), (TicTacToe(), (4, 0, 2, 1), 6),
              (ConnectFour(), (0, 0, 1, 1, 2, 2), 3), (ConnectFour(), (0, 1, 0, 1, 0, 1), 0)]
BLOCK_IN_ONE = [(TicTacToe(), (0, 4, 8, 2), 6), (TicTacToe(), (0, 3, 8, 4), 5),
                (ConnectFour(), (0, 3, 0, 4, 6, 5), 2), (ConnectFour(), (6, 2, 0, 2, 0, 2), 2)]


@pytest.mark.parametrize("game, moves, best", WIN_IN_ONE + BLOCK_IN_ONE)
def test_mcts_finds_the_winning_move_and_blocks_the_losing_one(game, moves, best):
    s = position(game, moves)
    counts = MCTS(game, RandomPlayouts(game), n_simulations=2000, rng=np.random.default_rng(0)).search(s)
    assert int(counts.argmax()) == best, counts
    assert counts.sum() == 2000


@pytest.mark.parametrize("game, moves, best", WIN_IN_ONE + BLOCK_IN_ONE)
def test_alphabeta_finds_them_too(game, moves, best):
    s = position(game, moves)
    player = AlphaBetaPlayer(2, heuristic=connect_four_heuristic if isinstance(game, ConnectFour) else lambda s: 0.0)
    assert player.act(game, s, np.random.default_rng(0)) == best


def test_minimax_values_of_known_positions():
    game = TicTacToe()
    assert solve(game, game.initial_state()) == 0  # perfect play draws
    assert solve(game, position(game, (0, 3, 1, 4))) == 1  # X to move wins at 2
    assert solve(game, position(game, (0, 1))) == 1  # O answered a corner with an edge: X forces a win
    assert solve(game, position(game, (4, 0, 8))) == 0  # O can still hold
    assert solve(game, position(game, (0, 4, 8, 2))) == 1  # X blocks at 6, which also forks 3 and 7


def test_backup_alternates_signs():
    # X wins immediately at 2 from this position: every simulation through that child backs up a win for X
    game = TicTacToe()
    s = position(game, (0, 3, 1, 4))
    search = MCTS(game, RandomPlayouts(game), n_simulations=50, rng=np.random.default_rng(0))
    search.search(s)
    winning_child = search.root.children[2]
    assert winning_child.q == 1.0  # from the view of X, who moved into it
    # below any other child, O (to move) can win at 5; its node stores O's view: a win
    other = search.root.children[8]
    if other.children and other.children[5].visits:
        assert other.children[5].q == 1.0
    assert isinstance(search.root, Node) and search.root.visits == 51


def test_perfect_minimax_never_loses_and_draws_itself():
    game = TicTacToe()
    assert arena(game, MinimaxPlayer(), make_player("random"), games=100, seed=1).losses == 0
    result = arena(game, MinimaxPlayer(), MinimaxPlayer(), games=10, seed=2)
    assert result.draws == 10


def test_arena_alternates_starts_and_is_reproducible():
    game = ConnectFour()
    a = arena(game, AlphaBetaPlayer(2), make_player("random"), games=20, seed=3)
    assert a == arena(game, AlphaBetaPlayer(2), make_player("random"), games=20, seed=3)
    assert a.wins >= 18 and a.games == 20

    class First:
        name = "first-legal"

        def act(self, game, state, rng):
            return int(game.legal_actions(state)[0])

    # first-legal against itself: the starter of tic-tac-toe wins down the first column... every time
    outcome = play_game(TicTacToe(), First(), First(), np.random.default_rng(0))
    result = arena(TicTacToe(), First(), First(), games=4)
    assert outcome == 1 and (result.wins, result.losses) == (2, 2)


def test_mcts_beats_random_at_connect_four():
    result = arena(ConnectFour(), MCTSPlayer(100), make_player("random"), games=6, seed=4)
    assert result.wins >= 5


def test_alphabeta_depth_matters():
    game = ConnectFour()
    result = arena(game, AlphaBetaPlayer(3), AlphaBetaPlayer(1), games=8, seed=5)
    assert result.wins > result.losses


@pytest.mark.parametrize("spec, message", [
    ("alphabeta", "alphabeta needs a whole number from 1 to 42"), ("mcts:0", "mcts needs a whole number from 1 to 1000000"),
    ("mcts:x", "mcts needs"), ("stockfish", "unknown player 'stockfish'"),
])
def test_bad_player_names(spec, message):
    with pytest.raises(ConfigError, match=message):
        make_player(spec)
    with pytest.raises(ConfigError, match="only tic-tac-toe"):
        make_player("minimax", ConnectFour())


@pytest.mark.parametrize("rule", ["uct", "puct"])
def test_selection_picks_the_child_of_highest_documented_score(rule):
    from rlcourse.mcts import puct_score, uct_score

    rng = np.random.default_rng(0)
    game = ConnectFour()
    search = MCTS(game, RandomPlayouts(game), rule=rule, c=1.3, rng=rng)
    for trial in range(500):
        node = Node(game.initial_state())
        node.children = {a: Node(None, float(p), a) for a, p in enumerate(rng.dirichlet(np.ones(7)))}
        for child in node.children.values():
            child.visits = int(rng.integers(0 if trial % 2 else 1, 20))  # some trees with unvisited children
            child.value_sum = float(rng.uniform(-child.visits, child.visits))
        node.visits = 1 + sum(c.visits for c in node.children.values())
        if rule == "uct":
            scores = [uct_score(c.q, node.visits, c.visits, 1.3) for c in node.children.values()]
        else:
            scores = [puct_score(c.q, c.prior, node.visits, c.visits, 1.3) for c in node.children.values()]
        chosen = search._select_child(node)
        first_best = list(node.children.values())[scores.index(max(scores))]
        assert chosen is first_best


@pytest.mark.parametrize("game", [TicTacToe(), ConnectFour()])
def test_the_same_seed_gives_the_same_search(game):
    def counts(seed):
        return MCTS(game, RandomPlayouts(game), n_simulations=300, rng=np.random.default_rng(seed)).search(
            game.initial_state())

    assert np.array_equal(counts(0), counts(0)) and not np.array_equal(counts(0), counts(1))


def test_ties_are_broken_at_random():
    # from the empty board the first simulations each try an unvisited child: a random one, not the first
    game = TicTacToe()
    firsts = set()
    for seed in range(20):
        search = MCTS(game, RandomPlayouts(game), n_simulations=1, rng=np.random.default_rng(seed))
        firsts.add(int(search.search(game.initial_state()).argmax()))
    assert len(firsts) >= 5


def test_alphabeta_plays_tictactoe_with_its_own_heuristic():
    from rlcourse.arena import opening_position

    game, rng = TicTacToe(), np.random.default_rng(0)
    for moves, best in [((0, 3, 1, 4), 2), ((0, 4, 8, 2), 6)]:  # a win in one; the only block
        for depth in (1, 2, 3):
            if depth == 1 and best == 6:
                continue  # one ply cannot see the threat
            assert make_player(f"alphabeta:{depth}", game).act(game, opening_position(game, moves), rng) == best
    result = arena(game, make_player("alphabeta:9"), make_player("minimax"), games=10, seed=0, random_plies=1)
    assert result.losses == 0  # searching to the end is perfect play
