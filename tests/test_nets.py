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
