"""The arena's openings (each played twice, colours swapped) and the score's interval and Elo difference."""

import json
import math
import zlib

import numpy as np
import pytest

from rlcourse import alphazero
from rlcourse.arena import (Z95, ArenaResult, RandomPlayer, arena, elo_difference, match_schedule, opening_position,
                            random_openings)
from rlcourse.cli import main
from rlcourse.errors import ConfigError
from rlcourse.games import ConnectFour, TicTacToe


class Recorder:
    """Plays a move that depends only on the board, and logs every position it is asked to move in."""

    name = "recorder"

    def __init__(self):
        self.seen = []

    def act(self, game, state, rng):
        self.seen.append(state)
        legal = game.legal_actions(state)
        return int(legal[zlib.crc32(state.board.tobytes()) % len(legal)])

    def games(self):
        """The positions it saw, cut into games (the arena plays them one after another)."""
        games = []
        for state in self.seen:
            if not games or state.moves <= games[-1][-1].moves:
                games.append([])
            games[-1].append(state)
        return games


def stones_of(game, opening):
    board = opening_position(game, opening).board
    return board != 0, board


@pytest.mark.parametrize("game, plies", [(TicTacToe(), 1), (TicTacToe(), 4), (ConnectFour(), 2), (ConnectFour(), 6)])
def test_colours_swap_in_each_pair_and_each_game_starts_from_its_opening(game, plies):
    a, b = Recorder(), Recorder()
    arena(game, a, b, games=12, seed=3, random_plies=plies)
    openings = random_openings(game, 6, plies, np.random.default_rng(3))  # drawn first from the arena's rng
    for player, colours in ((a, [1, -1] * 6), (b, [-1, 1] * 6)):
        games = player.games()
        assert len(games) == 12
        assert [g[0].player for g in games] == colours  # A is X in game 2k, O in game 2k + 1
        assert all(s.player == g[0].player for g in games for s in g)
        for k, g in enumerate(games):
            mask, board = stones_of(game, openings[k // 2])
            first = g[0]
            assert first.moves in (plies, plies + 1)  # to move after the opening, or after the other's reply
            assert np.array_equal(first.board[mask], board[mask])


@pytest.mark.parametrize("game, plies", [(TicTacToe(), 1), (TicTacToe(), 5), (TicTacToe(), 7), (ConnectFour(), 2),
                                         (ConnectFour(), 12)])
def test_openings_are_legal_open_and_reproducible(game, plies):
    openings = random_openings(game, 40, plies, np.random.default_rng(7))
    assert openings == random_openings(game, 40, plies, np.random.default_rng(7))
    assert openings != random_openings(game, 40, plies, np.random.default_rng(8))
    for opening in openings:
        assert len(opening) == plies
        state = opening_position(game, opening)  # every move legal (next_state checks)
        assert state.winner is None
        for move in game.legal_actions(state):  # the side to move has no win in one
            assert game.next_state(state, move).winner is None or game.next_state(state, move).winner == 0


def test_one_ply_openings_cover_every_first_move():
    openings = random_openings(TicTacToe(), 300, 1, np.random.default_rng(0))
    counts = np.bincount([o[0] for o in openings], minlength=9)
    assert counts.min() > 15 and counts.sum() == 300  # about 33 each


def test_no_openings_is_the_alternating_arena():
    game = TicTacToe()
    assert match_schedule(game, 3, None) == [((), True), ((), False), ((), True)]
    a, b = Recorder(), Recorder()
    result = arena(game, a, b, games=9, seed=4)
    games = a.games()
    assert [g[0].player for g in games] == [1, -1] * 4 + [1]  # A is X in the even-numbered games
    assert [g[0].moves for g in games] == [0, 1] * 4 + [0]  # from the empty board: A first, or after B's first move
    assert all(np.array_equal(g[0].board, game.initial_state().board) for g in games[::2])
    # The recorders play the same moves whichever colour they have: every game is the first one, and A's
    # outcome flips with its colour (an odd number of games: not played in pairs).
    first = arena(game, Recorder(), Recorder(), games=1)
    x = first.wins - first.losses
    assert result == ArenaResult.from_outcomes([x, -x] * 4 + [x]) and result.pairs is None


def test_explicit_openings_are_cycled():
    game = ConnectFour()
    schedule = match_schedule(game, 6, None, openings=[[3, 3], (0,)])
    assert schedule == [((3, 3), True), ((3, 3), False), ((0,), True), ((0,), False), ((3, 3), True), ((3, 3), False)]
    a = Recorder()
    arena(game, a, Recorder(), games=4, openings=[(3, 3)])
    assert all(g[0].board[5, 3] == 1 and g[0].board[4, 3] == -1 for g in a.games())


@pytest.mark.parametrize("kwargs, message", [
    (dict(games=5, random_plies=2), "number must be even; got 5"),
    (dict(games=4, random_plies=-1), "whole number, 0 or more, got -1"),
    (dict(games=5, random_plies=-1), "whole number, 0 or more, got -1"),
    (dict(games=4, random_plies=1.5), "whole number, 0 or more, got 1.5"),
    (dict(games=4, random_plies=8), "tictactoe allows at most 7 random plies"),
    (dict(games=0), "games must be a positive whole number, got 0"),
    (dict(games=4, random_plies=1, openings=[(0,)]), "not both"),
    (dict(games=4, openings=[]), "the list of openings is empty"),
    (dict(games=4, openings=[(0, 0)]), r"opening 1 \[0, 0\]: illegal move 0"),
    (dict(games=4, openings=[(0, 3, 1, 4, 2)]), "ends the game"),
])
def test_bad_openings(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        arena(TicTacToe(), RandomPlayer(), RandomPlayer(), **kwargs)


def agresti_coull(successes, n, z=Z95):
    """The textbook interval of a binomial proportion (Agresti and Coull, 1998)."""
    n_tilde = n + z * z
    p = (successes + z * z / 2) / n_tilde
    half = z * math.sqrt(p * (1 - p) / n_tilde)
    return max(0.0, p - half), min(1.0, p + half)


def test_interval_by_hand():
    # 10 wins, 10 losses: m~ = 23.84, s~ = 0.5, sigma~^2 = 1/4: 0.5 +- 1.96 * sqrt(0.25 / 23.84) = 0.5 +- 0.2007
    assert ArenaResult(10, 0, 10).score_interval == pytest.approx((0.2993, 0.7007), abs=1e-4)
    # 20 draws: the pseudo-units are 1.92 wins and 1.92 losses; sigma~^2 = 2 * 1.92 * 0.25 / 23.84 = 0.0403
    half = Z95 * math.sqrt(2 * (Z95**2 / 2) * 0.25 / (20 + Z95**2) ** 2)
    assert ArenaResult(0, 20, 0).score_interval == pytest.approx((0.5 - half, 0.5 + half))
    assert ArenaResult(0, 20, 0).score_interval == pytest.approx((0.4194, 0.5806), abs=1e-4)
    # 20 wins: s~ = 21.92 / 23.84 = 0.9194, half 0.1093: [0.81, 1]
    assert ArenaResult(20, 0, 0).score_interval == pytest.approx((0.8102, 1.0), abs=1e-4)
    assert ArenaResult(20, 0, 0).score == 1.0 and ArenaResult(0, 20, 0).score == 0.5


@pytest.mark.parametrize("wins, losses", [(10, 10), (20, 0), (0, 20), (17, 3), (63, 37), (1, 99)])
def test_interval_without_draws_is_the_textbook_agresti_coull(wins, losses):
    assert ArenaResult(wins, 0, losses).score_interval == pytest.approx(agresti_coull(wins, wins + losses))
    # pairs that each scored 2 or 0 points are binomial trials too, one a pair
    pairs = ArenaResult(2 * wins, 0, 2 * losses, pairs=(losses, 0, 0, 0, wins))
    assert pairs.score_interval == pytest.approx(agresti_coull(wins, wins + losses))


def test_pairs_see_the_correlation_of_a_pair():
    # every pair a win and a loss (the first player always wins): each pair scores 1/2, as if both were draws
    split = ArenaResult.from_outcomes([1, -1] * 20)
    assert split.pairs == (0, 0, 20, 0, 0)
    games_only = ArenaResult(20, 0, 20)
    low, high = split.score_interval
    assert high - low < 0.6 * (games_only.score_interval[1] - games_only.score_interval[0])
    assert split.score_interval == pytest.approx(ArenaResult(0, 20, 0).score_interval)  # as 20 draws
    assert ArenaResult.from_outcomes([1, 0, -1]).pairs is None  # an odd number: no pairs, games are the units


def test_interval_covers_the_true_score_about_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    for probabilities in [(0.5, 0.3, 0.2), (0.8, 0.15, 0.05)]:
        true = probabilities[0] + probabilities[1] / 2
        covered = []
        for _ in range(1000):
            outcomes = rng.choice([1, 0, -1], size=60, p=probabilities)
            # 30 pairs as the units; 59 games as the units
            for result in (ArenaResult.from_outcomes(outcomes), ArenaResult.from_outcomes(outcomes[:59])):
                low, high = result.score_interval
                covered.append(low <= true <= high)
        assert 0.93 < np.mean(covered) < 0.99


def test_elo():
    assert elo_difference(0.76) == pytest.approx(200, abs=1)
    assert elo_difference(0.5) == 0 and elo_difference(0.24) == pytest.approx(-elo_difference(0.76))
    assert elo_difference(1 / 11) == pytest.approx(-400)  # 10 to 1 odds
    r = ArenaResult(76, 0, 24)
    assert r.elo == pytest.approx(200, abs=1)
    low, high = r.elo_interval
    assert low < r.elo < high and r.elo_error == pytest.approx((high - low) / 2)
    assert (elo_difference(r.score_interval[0]), elo_difference(r.score_interval[1])) == pytest.approx((low, high))


def test_a_perfect_score_reports_the_interval_bound():
    r = ArenaResult(20, 0, 0)
    assert math.isinf(r.elo_interval[1]) and math.isinf(r.elo_error)
    assert r.elo == pytest.approx(elo_difference(r.score_interval[0])) and 200 < r.elo < 300
    assert ArenaResult(0, 0, 20).elo == pytest.approx(-r.elo)
    d = r.as_dict()
    assert d["elo_error"] is None and d["elo_interval"][1] is None and d["elo"] == pytest.approx(252.1)
    json.dumps(d, allow_nan=False)  # valid JSON: no Infinity
    assert str(r).endswith("Elo +252 or more (95%)")
    assert "Elo +0 ± 148" in str(ArenaResult(10, 0, 10))


def test_as_dict_keys():
    d = arena(TicTacToe(), RandomPlayer(), RandomPlayer(), games=8, seed=0, random_plies=1).as_dict()
    assert {"wins", "draws", "losses", "games", "pairs", "score", "score_interval", "elo", "elo_error"} <= set(d)
    assert sum(d["pairs"]) == 4 and d["games"] == 8
    json.dumps(d, allow_nan=False)


def test_batched_match_player_pairs_as_the_arena():
    # with board-determined players on both sides, play_games must play the very games the arena plays
    game = ConnectFour()
    for plies in (0, 2):
        expected = arena(game, Recorder(), Recorder(), games=16, seed=11, random_plies=plies)
        assert alphazero.match_player(game, Recorder(), Recorder(), games=16, simulations=1, seed=11,
                                      random_plies=plies) == expected
        assert expected.pairs is not None
    # and a network's searches start from the openings too
    openings = random_openings(game, 3, 2, np.random.default_rng(5))
    net = alphazero.make_net(game, alphazero.Config(game="connect4", channels=4, blocks=0))
    opponent = Recorder()
    result = alphazero.match_player(game, net, opponent, games=6, simulations=2, seed=5, random_plies=2)
    assert result.games == 6 and sum(result.pairs) == 3
    assert {s.player for s in opponent.seen} == {1, -1}
    assert min(s.moves for s in opponent.seen) == 2
    for state in [s for s in opponent.seen if s.moves in (2, 3)]:
        assert any(np.array_equal(state.board[m], b[m]) for m, b in (stones_of(game, o) for o in openings))


@pytest.mark.parametrize("args, message", [
    (["--random-plies", "-1"], "argument --random-plies: expected a whole number >= 0, got -1"),
    (["--random-plies", "x"], "expected a whole number, got 'x'"),
    (["--random-plies", "2", "--games", "9"], "number must be even; got 9"),
    (["--random-plies", "8"], "tictactoe allows at most 7 random plies"),
    (["--openings", "missing.txt"], "cannot read the openings file 'missing.txt'"),
    (["--openings", "OPENINGS", "--random-plies", "1"], "not allowed with argument"),
])
def test_arena_cli_bad_input(args, message, tmp_path, capsys):
    args = [str(tmp_path / "o.txt") if a == "OPENINGS" else a for a in args]
    (tmp_path / "o.txt").write_text("4\n")
    assert main(["arena", "--game", "tictactoe", "random", "random", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: error: ") and message in err[0]


@pytest.mark.parametrize("text, message", [
    ("0 0\n", "illegal move 0"), ("4 x\n", "line 1: an opening is whole numbers"), ("# nothing\n\n", "no openings in"),
])
def test_arena_cli_bad_openings_file(text, message, tmp_path, capsys):
    path = tmp_path / "openings.txt"
    path.write_text(text)
    assert main(["arena", "--game", "tictactoe", "random", "random", "--openings", str(path), "--games", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_arena_cli_json_has_the_interval(tmp_path, capsys):
    assert main(["arena", "--game", "connect4", "alphabeta:1", "random", "--games", "8", "--random-plies", "2",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["random_plies"] == 2 and result["games"] == 8 and len(result["score_interval"]) == 2
    assert result["score_interval"][0] <= result["score"] <= 1 and "elo" in result and "elo_error" in result
    path = tmp_path / "openings.txt"
    path.write_text("# centre and corner\n4\n0, 8\n")
    assert main(["arena", "--game", "tictactoe", "minimax", "random", "--games", "4", "--openings", str(path)]) == 0
    out = capsys.readouterr().out
    assert "from the openings of" in out and "(95%)" in out


def test_train_alphazero_refuses_an_odd_number_of_evaluation_games_before_training(tmp_path, capsys):
    assert main(["train", "alphazero", "--eval-games", "3", "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "number must be even; got 3" in err[0]
    assert not any(tmp_path.iterdir())  # nothing trained, nothing written
