import numpy as np
import pytest
import torch

from rlcourse.errors import ConfigError
from rlcourse.nets import CategoricalPolicy, PolicyValueNet, denormals_flushed


def test_reference_design():
    policy = CategoricalPolicy(4, 2)
    linears = [m for m in policy.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(4, 16), (16, 16), (16, 2)]
    assert sum(isinstance(m, torch.nn.Tanh) for m in policy.modules()) == 2


def test_log_prob_matches_torch_categorical():
    torch.manual_seed(0)
    policy = CategoricalPolicy(3, 5, hidden=(8,))
    obs, actions = torch.randn(6, 3), torch.randint(0, 5, (6,))
    expected = torch.distributions.Categorical(logits=policy(obs)).log_prob(actions)
    torch.testing.assert_close(policy.log_prob(obs, actions), expected)


def test_sample_follows_the_probabilities():
    policy = CategoricalPolicy(1, 2, hidden=(4,))
    with torch.no_grad():
        for p in policy.parameters():
            p.zero_()
        policy.net[-1].bias.copy_(torch.tensor([0.0, np.log(3.0)]))  # pi = (0.25, 0.75)
    generator = torch.Generator().manual_seed(0)
    actions = policy.sample(np.zeros((20_000, 1), dtype=np.float32), generator)
    assert abs(actions.mean() - 0.75) < 0.01
    assert policy.mode(np.zeros((2, 1), dtype=np.float32)).tolist() == [1, 1]


@pytest.mark.parametrize("hidden", [(0,), (16, -1), ()])
def test_bad_hidden_sizes(hidden):
    with pytest.raises(ConfigError, match="hidden sizes must be positive integers"):
        CategoricalPolicy(4, 2, hidden=hidden)


def test_numpy_actor_matches_the_torch_network():
    torch.manual_seed(1)
    for hidden, activation in [((16, 16), torch.nn.Tanh), ((7,), torch.nn.ReLU)]:
        policy = CategoricalPolicy(5, 3, hidden=hidden)
        policy.net = __import__("rlcourse.nets", fromlist=["mlp"]).mlp([5, *hidden, 3], activation)
        actor = policy.numpy_actor()
        obs = np.random.default_rng(0).normal(size=(64, 5)).astype(np.float32)
        np.testing.assert_allclose(actor.logits(obs), policy(torch.as_tensor(obs)).detach().numpy(), atol=1e-5)
        np.testing.assert_array_equal(actor.mode(obs), policy.mode(obs))
        assert actor.mode(obs[0]) == policy.mode(obs[:1])[0]


def test_numpy_actor_samples_the_softmax_and_is_a_snapshot():
    policy = CategoricalPolicy(1, 3, hidden=(4,))
    with torch.no_grad():
        for p in policy.parameters():
            p.zero_()
        policy.net[-1].bias.copy_(torch.log(torch.tensor([0.2, 0.3, 0.5])))
    actor = policy.numpy_actor()
    rng = np.random.default_rng(0)
    counts = np.bincount([actor.sample(np.zeros(1, dtype=np.float32), rng) for _ in range(30_000)], minlength=3)
    np.testing.assert_allclose(counts / counts.sum(), [0.2, 0.3, 0.5], atol=0.01)
    with torch.no_grad():
        policy.net[-1].bias.zero_()  # a later change of the network does not reach the snapshot
    assert actor.logits(np.zeros(1, dtype=np.float32)).argmax() == 2


def test_numpy_actor_refuses_unknown_layers():
    policy = CategoricalPolicy(2, 2)
    policy.net = torch.nn.Sequential(torch.nn.Linear(2, 4), torch.nn.Sigmoid(), torch.nn.Linear(4, 2))
    with pytest.raises(TypeError, match="supports Linear, Tanh and ReLU layers, not Sigmoid"):
        policy.numpy_actor()


# Denormal flushing: on inside the block, and the thread's previous mode back after it.

TINY = torch.tensor([1], dtype=torch.int32).view(torch.float32)  # the smallest float32, about 1.4e-45 (denormal)


def flushing() -> bool:
    """The mode seen by torch arithmetic (the package probes it with NumPy instead)."""
    return (TINY * 1.0).item() == 0.0


@pytest.fixture
def mode():
    """Sets this thread's flush mode for a test and puts back the CPU default (kept) after it."""
    if not torch.set_flush_denormal(False):
        pytest.skip("this CPU cannot flush denormals")
    yield torch.set_flush_denormal
    torch.set_flush_denormal(False)


def test_denormals_are_flushed_inside_the_block_and_kept_after_it(mode):
    assert TINY.item() > 0 and not flushing()  # the CPU default: 1.4e-45 * 1 is 1.4e-45
    with denormals_flushed():
        assert flushing()
        assert (torch.tensor([1.0e-30]) * 1.0e-10).item() == 0.0  # 1e-40 is denormal: flushed to zero
    assert not flushing()
    assert (torch.tensor([1.0e-30]) * 1.0e-10).item() > 0


def test_an_inner_block_leaves_the_outer_block_flushing_and_an_error_still_restores(mode):
    with denormals_flushed():
        with denormals_flushed():
            pass
        assert flushing()
    assert not flushing()
    with pytest.raises(ValueError):
        with denormals_flushed():
            raise ValueError
    assert not flushing()
    mode(True)  # the caller's own choice is kept too
    with denormals_flushed():
        pass
    assert flushing()


def tiny_tictactoe_net():
    from rlcourse.games import TicTacToe

    return TicTacToe(), PolicyValueNet(rows=3, cols=3, n_actions=9, channels=4, blocks=1).eval()


@pytest.mark.parametrize("before", [False, True])
@pytest.mark.parametrize("name", ["alphazero.predict", "alphago.move_probabilities"])
def test_a_forward_pass_flushes_and_leaves_the_mode_as_it_found_it(mode, before, name):
    from rlcourse import alphago, alphazero

    forward = {"alphazero.predict": alphazero.predict, "alphago.move_probabilities": alphago.move_probabilities}[name]
    game, net = tiny_tictactoe_net()
    seen = []
    net.register_forward_hook(lambda module, inputs, outputs: seen.append(flushing()))
    mode(before)
    forward(net, game, [game.initial_state()])
    assert seen == [True]
    assert flushing() == before


def test_alphazero_training_flushes_throughout_and_restores_the_mode(mode):
    from rlcourse import alphazero

    seen = []
    config = alphazero.Config(seed=0, iterations=2, games_per_iteration=2, simulations=2, train_steps=1, workers=1)
    alphazero.train(config, callback=lambda result: seen.append(flushing()))
    assert seen == [True, True]
    assert not flushing()
