import numpy as np
import pytest
import torch

from rlcourse import alphazero, checkpoints
from rlcourse.arena import RandomPlayer, arena
from rlcourse.errors import CheckpointError, ConfigError
from rlcourse.games import ConnectFour, TicTacToe
from rlcourse.mcts import MCTS
from rlcourse.strength import exhaustive_check


def position(game, moves):
    s = game.initial_state()
    for a in moves:
        s = game.next_state(s, a)
    return s


def test_predict_masks_illegal_moves():
    game = TicTacToe()
    net = alphazero.make_net(game, alphazero.Config())
    s = game.next_state(game.next_state(game.initial_state(), 4), 0)
    priors, values = alphazero.predict(net, game, [s, game.initial_state()])
    assert priors.shape == (2, 9) and values.shape == (2,)
    assert priors[0, 4] == 0 and priors[0, 0] == 0
    np.testing.assert_allclose(priors.sum(1), 1.0, rtol=1e-5)
    assert np.all(np.abs(values) <= 1)


def test_self_play_records_targets_from_each_movers_view():
    game = TicTacToe()
    net = alphazero.make_net(game, alphazero.Config())
    winners, (planes, pis, zs, qs) = alphazero.play_games(game, {1: net, -1: net}, 4, 8, np.random.default_rng(0),
                                                          dirichlet_alpha=1.0, temperature_moves=9, record=True)
    assert planes.shape[1:] == (2, 3, 3) and len(planes) == len(pis) == len(zs) == len(qs)
    assert len(planes) % 8 == 0  # every position with its 8 symmetries
    np.testing.assert_allclose(pis.sum(1), 1.0, rtol=1e-5)
    assert set(np.unique(zs)) <= {-1.0, 0.0, 1.0} and np.all(np.abs(qs) <= 1)
    # Every example's z is its game's outcome for the player to move there. The games come one after another,
    # each from the empty board, each position with its 8 symmetries; the mover is X when the stones are even.
    stones = planes[::8].sum(axis=(1, 2, 3))
    game_of = np.cumsum(stones == 0) - 1
    assert stones[0] == 0 and game_of[-1] == 3
    for k, (n, g) in enumerate(zip(stones, game_of)):
        mover = 1 if n % 2 == 0 else -1
        assert np.all(zs[8 * k:8 * k + 8] == alphazero.outcome_for(winners[g], mover))
        assert np.all(qs[8 * k:8 * k + 8] == qs[8 * k])  # a position's symmetries share its root value


def test_search_batch_is_the_single_search_run_side_by_side():
    game = ConnectFour()
    net = alphazero.make_net(game, alphazero.Config(game="connect4", channels=8, blocks=1))
    states = [position(game, moves) for moves in [(), (3,), (3, 3, 2), (0, 6, 1, 5)]]

    def estimator(s, _rng):
        priors, values = alphazero.predict(net, game, [s])
        return priors[0], float(values[0])

    one_by_one = [MCTS(game, estimator, 24, 1.5, "puct", rng=np.random.default_rng(1)).search(s) for s in states]
    for s, expected in zip(states, one_by_one):
        counts, q = alphazero.search_batch(net, game, [s], 24, np.random.default_rng(1))
        np.testing.assert_array_equal(counts[0], expected)
        assert -1 <= q[0] <= 1
    together, _ = alphazero.search_batch(net, game, states, 24, np.random.default_rng(1))
    assert together.shape == (4, 7) and np.all(together.sum(1) == 24)


@pytest.mark.parametrize("game, moves, best", [
    (TicTacToe(), (0, 3, 1, 4), 2), (TicTacToe(), (0, 4, 8, 2), 6),  # a win in one; a block
    (ConnectFour(), (0, 0, 1, 1, 2, 2), 3), (ConnectFour(), (0, 3, 0, 4, 6, 5), 2),
    (ConnectFour(), (6, 2, 0, 2, 0, 2), 2),
])
def test_win_in_one_takes_wins_and_blocks_threats_whatever_the_network(game, moves, best):
    s = position(game, moves)
    for seed in range(3):  # untrained networks of three seeds, a small search
        net = alphazero.make_net(game, alphazero.Config(game=game.name, channels=8, blocks=1), seed=seed)
        player = alphazero.AlphaZeroPlayer(net, 16, win_in_one=True)
        assert player.act(game, s, np.random.default_rng(0)) == best


@pytest.mark.parametrize("game", [TicTacToe(), ConnectFour()])
def test_one_ply_tactics_are_exact_by_brute_force(game):
    rng, seen = np.random.default_rng(5), {"win": 0, "block": 0, "lost": 0}
    for _ in range(300):
        s = game.initial_state()
        while s.winner is None:
            moves, value = alphazero.one_ply_tactics(game, s)
            legal = game.legal_actions(s).tolist()
            wins = [a for a in legal if game.next_state(s, a).winner == s.player]
            # Moves after which the opponent has a win at once, by playing every reply.
            losing = [a for a in legal if any(game.next_state(game.next_state(s, a), b).winner == -s.player
                                               for b in game.legal_actions(game.next_state(s, a)).tolist()
                                               if game.next_state(s, a).winner is None)]
            if wins:
                assert (moves, value) == (wins, 1.0)
                seen["win"] += 1
            elif value == -1.0:
                assert moves is None and losing == legal
                seen["lost"] += 1
            elif moves is not None:
                assert value is None and len(moves) == 1 and set(legal) - set(moves) <= set(losing)
                seen["block"] += 1
            else:
                assert value is None and set(losing) != set(legal)
            s = game.next_state(s, int(rng.choice(legal)))
    assert min(seen.values()) > 10  # every case came up


@pytest.mark.parametrize("win_in_one, block_in_one", [(True, False), (True, True)])
def test_search_with_tactics_never_expands_a_move_they_rule_out(win_in_one, block_in_one):
    game = ConnectFour()
    s = position(game, (0, 3, 0, 4, 6, 5))  # X to move: O threatens column 2 only, X cannot win
    net = alphazero.make_net(game, alphazero.Config(game="connect4", channels=8, blocks=1))
    counts, q = alphazero.search_batch(net, game, [s], 32, np.random.default_rng(0), win_in_one=win_in_one,
                                       block_in_one=block_in_one)
    assert counts.sum() == 32 and counts[0, 2] > 0
    if block_in_one:  # the block is the only child of the root
        assert counts[0, 2] == 32
    s = position(game, (1, 6, 2, 6, 3))  # O to move, X threatens columns 0 and 4: lost whatever O plays
    counts, q = alphazero.search_batch(net, game, [s], 32, np.random.default_rng(0), win_in_one=win_in_one,
                                       block_in_one=block_in_one)
    if block_in_one:  # every reply is proved lost within two plies, so the root's value is exactly -1
        assert q[0] == -1.0


@pytest.mark.slow
def test_fewer_games_than_workers_still_trains():
    config = alphazero.Config(seed=0, iterations=1, games_per_iteration=1, simulations=2, train_steps=1, workers=2)
    assert alphazero.train(config).games_played == 1


@pytest.mark.slow
@pytest.mark.parametrize("residual", [False, True])
def test_same_network_for_any_worker_count(residual):
    """The residual trunk's batch-norm statistics travel with the weights to the workers too."""
    config = dict(seed=3, iterations=2, games_per_iteration=40, games_per_chunk=16, train_steps=5, simulations=8,
                  residual=residual)
    one = alphazero.train(alphazero.Config(**config, workers=1)).net.state_dict()
    two = alphazero.train(alphazero.Config(**config, workers=2)).net.state_dict()
    assert all(torch.equal(one[k], two[k]) for k in one)
    assert any("running_mean" in k for k in one) == residual


def test_a_residual_network_trains_its_batch_norm_and_searches_with_its_statistics():
    config = alphazero.Config(seed=0, iterations=1, games_per_iteration=4, simulations=4, train_steps=3, workers=1,
                              residual=True, blocks=1, channels=8)
    net = alphazero.train(config).net
    norm = net.trunk[1]
    assert not net.training and int(norm.num_batches_tracked) == 3  # three training steps, and eval mode after
    assert not torch.equal(norm.running_mean, torch.zeros_like(norm.running_mean))
    game = TicTacToe()
    start = game.initial_state()
    planes = torch.as_tensor(np.stack([game.canonical(start), game.canonical(game.next_state(start, 4))]))
    with torch.no_grad():  # eval mode: the running statistics, so a position's value does not depend on its batch
        alone, together = net(planes[:1])[1], net(planes)[1][:1]
        assert torch.allclose(alone, together, atol=1e-6)
        net.train()  # the batch's own statistics: the other position changes it
        assert not torch.allclose(net(planes[:1])[1], net(planes)[1][:1], atol=1e-3)


def test_training_steps_run_on_train_threads_and_the_setting_is_restored(monkeypatch):
    seen = []
    step = torch.optim.Adam.step

    def spy(self, *args, **kwargs):  # records the thread count at each training step
        seen.append(torch.get_num_threads())
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", spy)
    before = torch.get_num_threads()
    config = alphazero.Config(seed=0, iterations=1, games_per_iteration=2, simulations=2, train_steps=3, workers=1,
                              train_threads=before + 1)
    alphazero.train(config)
    assert seen == [before + 1] * 3
    assert torch.get_num_threads() == before


@pytest.mark.slow
def test_alphazero_learns_tictactoe_quickly():
    """A short run: judged against perfect play in every reachable position, not against one opponent."""
    game, table = TicTacToe(), {}
    config = alphazero.Config(seed=0, iterations=5, games_per_iteration=48, train_steps=100, workers=1)
    result = alphazero.train(config)
    assert result.games_played == 240 and len(result.iterations) == 5
    assert result.iterations[-1]["value_loss"] < result.iterations[0]["value_loss"]

    def errors(net, simulations):
        player = alphazero.AlphaZeroPlayer(net, simulations)
        return exhaustive_check(game, lambda states: player.moves(game, states), table).errors

    untrained = alphazero.make_net(game, config)
    # Measured on seeds 0-5: untrained 100-136 errors alone and 54-167 with search; trained 6-13 and 0-4.
    assert errors(result.net, 0) < errors(untrained, 0) / 4
    assert errors(result.net, 32) <= 12


@pytest.mark.slow
def test_the_gate_keeps_the_best_network_when_on():
    config = alphazero.Config(seed=0, iterations=2, games_per_iteration=8, simulations=4, train_steps=2, gate=True,
                              gate_games=4, gate_simulations=4, gate_threshold=1.0, workers=1)
    result = alphazero.train(config)
    untrained = alphazero.make_net(TicTacToe(), config)
    rows = result.iterations
    assert all(row["gate_wins"] + row["gate_draws"] + row["gate_losses"] == 4 for row in rows)
    assert all(row["accepted"] == (row["gate_score"] >= 1.0) for row in rows)
    if not any(row["accepted"] for row in rows):  # a score of 1.0 is needed: the untrained network stays
        assert all(torch.equal(a, b) for a, b in zip(result.net.state_dict().values(), untrained.state_dict().values()))


def test_checkpoint_refuses_another_games_network(tmp_path):
    net = alphazero.make_net(ConnectFour(), alphazero.Config(game="connect4", channels=8, blocks=1))
    path = checkpoints.save(tmp_path / "c4.safetensors", net, algo="alphazero", env_id="connect4")
    loaded, meta = checkpoints.load_policy(path, env_id="connect4")
    x = torch.zeros(1, 2, 6, 7)
    torch.testing.assert_close(loaded(x)[0], net(x)[0])
    with pytest.raises(CheckpointError, match="holds a policy for connect4, not tictactoe"):
        checkpoints.load_policy(path, env_id="tictactoe")


@pytest.mark.parametrize("kwargs, message", [
    ({"game": "go"}, "unknown game 'go'"), ({"simulations": 0}, "simulations must be a positive whole number"),
    ({"gate_threshold": 1.5}, r"gate_threshold must be in \[0, 1\]"), ({"lr": 0}, "must be a positive"),
    ({"q_mix": 2}, r"q_mix must be in \[0, 1\]"), ({"games_per_chunk": 0}, "games_per_chunk must be a positive"),
    ({"iterations": 2.5}, "iterations must be a positive whole number, got 2.5"),
    ({"workers": True}, "workers must be a positive whole number, got True"),
    ({"opening_plies": -1}, "opening_plies must be a whole number, 0 or more, got -1"),
    ({"train_threads": 0}, "train_threads must be a positive whole number, got 0"),
    ({"blocks": 1.0}, "blocks must be a whole number, 0 or more, got 1.0"),
    ({"lr": float("inf")}, "the learning rate must be a positive, finite number, got inf"),
    ({"c_puct": float("nan")}, "c_puct must be a positive, finite number, got nan"),
])
def test_bad_config(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        alphazero.Config(**kwargs)


def test_train_can_start_from_a_trained_network_of_the_same_size():
    from rlcourse.errors import ConfigError
    from rlcourse.games import make_game

    config = alphazero.Config(seed=0, iterations=1, games_per_iteration=2, simulations=2, train_steps=1, gate_games=2,
                              gate_simulations=2, workers=1)
    start = alphazero.make_net(make_game("tictactoe"), config, seed=5)
    result = alphazero.train(config, initial=start)
    if not result.iterations[0]["accepted"]:  # the gate kept the initial network: it must be returned unchanged
        assert all(torch.equal(a, b) for a, b in zip(result.net.state_dict().values(), start.state_dict().values()))
    wrong = alphazero.make_net(make_game("tictactoe"), alphazero.Config(channels=8), seed=0)
    with pytest.raises(ConfigError, match="same game, channels and blocks"):
        alphazero.train(config, initial=wrong)
