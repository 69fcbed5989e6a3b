import numpy as np
import pytest
import torch

from rlcourse.errors import ConfigError
from rlcourse.nets import CategoricalPolicy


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
