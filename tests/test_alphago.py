"""AlphaGo's recipe: REINFORCE against a snapshot pool learns, the value regression generalizes, the mixed
leaf evaluation is the stated mix, and the search finds a win."""

import numpy as np
import pytest
import torch

from rlcourse import alphago
from rlcourse.arena import RandomPlayer, arena
from rlcourse.errors import ConfigError
from rlcourse.games import TicTacToe
from rlcourse.mcts import RandomPlayouts

GAME = TicTacToe()


def play(moves):
    s = GAME.initial_state()
    for a in moves:
        s = GAME.next_state(s, a)
    return s


@pytest.fixture(scope="module")
def trained():
    """A policy and a value network trained for long enough to be judged (tens of seconds): the tests that use
    it are slow, outside the fast loop."""
    config = alphago.Config(seed=0, iterations=200, games_per_iteration=64, value_games=4000, value_steps=800)
    result = alphago.train(config)
    return config, result


def test_games_record_the_learners_moves_and_outcomes_from_its_view():
    net = alphago.make_net(GAME, alphago.Config(), seed=0)
    games = alphago.play_policy_games(GAME, net, [None] * 6, np.random.default_rng(0))
    assert games.outcomes.shape == (6,)
    for i, positions in enumerate(games.positions):
        final = positions[-1]
        colour = 1 if i % 2 == 0 else -1  # the learner opens the even-numbered games
        assert final.winner is not None and games.outcomes[i] == final.winner * colour
        learner_moves = sum(1 for s in positions[:-1] if s.player == colour)
        assert learner_moves > 0
    assert len(games.actions) == sum(sum(1 for s in p[:-1] if s.player == (1 if i % 2 == 0 else -1))
                                     for i, p in enumerate(games.positions))
    assert games.masks[np.arange(len(games.actions)), games.actions].all()  # every recorded move was legal
    assert set(np.unique(games.z)) <= {-1.0, 0.0, 1.0}


def test_value_targets_take_the_outcome_from_the_movers_view():
    # X wins along the top row: X moved at 0, 1, 2; O at 3, 4.
    positions = [play([0, 3, 1, 4, 2][:k]) for k in range(6)]
    games = alphago.PolicyGames(np.zeros((0, 2, 3, 3)), np.zeros((0, 9), bool), np.zeros(0, int), np.zeros(0),
                                np.array([1.0]), [positions])
    planes, z, ids = alphago.value_targets(GAME, games, np.random.default_rng(0), per_game=None)
    assert z.tolist() == [1.0, -1.0, 1.0, -1.0, 1.0]  # X to move, O to move, ...
    assert ids.tolist() == [0] * 5 and planes.shape == (5, 2, 3, 3)
    one, z_one, _ = alphago.value_targets(GAME, games, np.random.default_rng(0), per_game=1)
    assert one.shape == (1, 2, 3, 3) and z_one[0] in (1.0, -1.0)


@pytest.mark.slow
def test_reinforce_against_the_pool_beats_the_untrained_network(trained):
    config, result = trained
    untrained = alphago.PolicyPlayer(alphago.make_net(GAME, config, config.seed))
    before = arena(GAME, untrained, RandomPlayer(), games=200, seed=1)
    after = arena(GAME, alphago.PolicyPlayer(result.policy_net), RandomPlayer(), games=200, seed=1)
    assert after.wins >= before.wins + 30, (before, after)
    assert result.pool_size == 1 + config.iterations // config.snapshot_every
    assert [row["pool_size"] for row in result.iterations][config.snapshot_every - 1] == 2


@pytest.mark.slow
def test_the_value_network_beats_the_best_constant_on_fresh_games(trained):
    config, result = trained
    games = alphago.play_policy_games(GAME, result.policy_net, [result.policy_net] * 400, np.random.default_rng(5))
    planes, z, _ = alphago.value_targets(GAME, games, np.random.default_rng(6))
    with torch.no_grad():
        mse = float(((result.value_net(torch.as_tensor(planes))[1].numpy() - z) ** 2).mean())
    assert mse < 0.8 * float(np.var(z))
    assert result.value_losses[-1]["test_mse"] < result.value_losses[0]["test_mse"]


@pytest.mark.slow
def test_mixed_estimator_is_the_stated_mix(trained):
    _, result = trained
    s = play([4, 0])
    with torch.no_grad():
        v = float(result.value_net(torch.as_tensor(GAME.canonical(s))[None])[1])
    priors, value = alphago.MixedEstimator(GAME, result.policy_net, result.value_net, mix=0.0)(s, np.random.default_rng(0))
    assert value == pytest.approx(v)
    assert priors.sum() == pytest.approx(1.0) and priors[[0, 4]].sum() == 0  # no weight on occupied squares
    _, playout = RandomPlayouts(GAME)(s, np.random.default_rng(3))
    _, value = alphago.MixedEstimator(GAME, result.policy_net, result.value_net, mix=1.0)(s, np.random.default_rng(3))
    assert value == playout
    _, value = alphago.MixedEstimator(GAME, result.policy_net, result.value_net, mix=0.5)(s, np.random.default_rng(3))
    assert value == pytest.approx(0.5 * v + 0.5 * playout)
    hot, _ = alphago.MixedEstimator(GAME, result.policy_net, result.value_net, prior_temperature=3.0)(
        s, np.random.default_rng(0))
    assert hot.max() <= priors.max() + 1e-9 and hot.sum() == pytest.approx(1.0)  # a flatter prior


@pytest.mark.slow
def test_the_search_takes_a_win_in_one(trained):
    _, result = trained
    s = play([0, 3, 1, 4])  # X to move wins at 2
    player = alphago.AlphaGoPlayer(result.policy_net, result.value_net, simulations=100)
    assert player.act(GAME, s, np.random.default_rng(0)) == 2


def test_same_seed_same_policy():
    config = alphago.Config(seed=3, iterations=3, games_per_iteration=16)
    a, b = alphago.train_policy(config), alphago.train_policy(config)
    for (k, x), y in zip(a.policy_net.state_dict().items(), b.policy_net.state_dict().values()):
        assert torch.equal(x, y), k


@pytest.mark.parametrize("kwargs, match", [
    (dict(snapshot_every=0), "snapshot_every"),
    (dict(entropy_coef=-0.1), "entropy_coef"),
    (dict(holdout=1.0), "holdout"),
    (dict(game="chess"), "chess"),
])
def test_bad_configs_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        alphago.Config(**kwargs)


def test_bad_mix_is_refused():
    policy, value = (alphago.make_net(GAME, alphago.Config(), seed) for seed in (0, 1))  # refused before any use
    with pytest.raises(ConfigError, match="mix"):
        alphago.MixedEstimator(GAME, policy, value, mix=1.5)
    with pytest.raises(ConfigError, match="prior_temperature must be a positive, finite number"):
        alphago.MixedEstimator(GAME, policy, value, prior_temperature=0.0)
