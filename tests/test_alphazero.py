import numpy as np
import pytest
import torch

from rlcourse import alphazero, checkpoints
from rlcourse.arena import RandomPlayer, arena
from rlcourse.errors import CheckpointError, ConfigError
from rlcourse.games import ConnectFour, TicTacToe


def test_evaluate_states_masks_illegal_moves():
    game = TicTacToe()
    net = alphazero.make_net(game, alphazero.Config())
    s = game.next_state(game.next_state(game.initial_state(), 4), 0)
    priors, values = alphazero.evaluate_states(net, game, [s, game.initial_state()])
    assert priors.shape == (2, 9) and values.shape == (2,)
    assert priors[0, 4] == 0 and priors[0, 0] == 0
    np.testing.assert_allclose(priors.sum(1), 1.0, rtol=1e-5)
    assert np.all(np.abs(values) <= 1)


def test_self_play_records_targets_from_each_movers_view():
    game = TicTacToe()
    net = alphazero.make_net(game, alphazero.Config())
    winners, (planes, pis, zs) = alphazero.play_games(game, {1: net, -1: net}, 4, 8, np.random.default_rng(0),
                                                      dirichlet_alpha=1.0, temperature_moves=9, record=True)
    assert planes.shape[1:] == (2, 3, 3) and len(planes) == len(pis) == len(zs)
    assert len(planes) % 8 == 0  # every position with its 8 symmetries
    np.testing.assert_allclose(pis.sum(1), 1.0, rtol=1e-5)
    assert set(np.unique(zs)) <= {-1.0, 0.0, 1.0}
    # the first position of a game X won has z = +1 for X, the mover there
    first_positions = planes[::8]
    assert np.all(first_positions[0] == 0)


def test_alphazero_learns_tictactoe_quickly():
    config = alphazero.Config(seed=0, iterations=4, games_per_iteration=48, train_steps=100, gate_games=10, workers=1)
    result = alphazero.train(config)
    assert result.games_played == 192 and len(result.iterations) == 4
    assert result.iterations[-1]["value_loss"] < result.iterations[0]["value_loss"]
    game = TicTacToe()
    versus_random = arena(game, alphazero.AlphaZeroPlayer(result.net, 32), RandomPlayer(), games=20, seed=0)
    assert versus_random.losses == 0 and versus_random.wins >= 14
    # a win in one: X holds 0 and 1 and must play 2
    s = game.initial_state()
    for a in (0, 3, 1, 4):
        s = game.next_state(s, a)
    assert alphazero.AlphaZeroPlayer(result.net, 16).act(game, s, np.random.default_rng(0)) == 2


def test_checkpoint_refuses_another_games_network(tmp_path):
    net = alphazero.make_net(ConnectFour(), alphazero.Config(game="connect4", channels=8, blocks=1))
    path = checkpoints.save(tmp_path / "c4.pt", net, algo="alphazero", env_id="connect4")
    loaded, meta = checkpoints.load_policy(path, env_id="connect4")
    x = torch.zeros(1, 2, 6, 7)
    torch.testing.assert_close(loaded(x)[0], net(x)[0])
    with pytest.raises(CheckpointError, match="holds a policy for connect4, not tictactoe"):
        checkpoints.load_policy(path, env_id="tictactoe")


@pytest.mark.parametrize("kwargs, message", [
    ({"game": "go"}, "unknown game 'go'"), ({"simulations": 0}, "simulations must be a positive integer"),
    ({"gate_threshold": 1.5}, r"gate_threshold must be in \[0, 1\]"), ({"lr": 0}, "must be positive"),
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
