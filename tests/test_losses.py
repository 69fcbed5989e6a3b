import torch

from rlcourse.losses import reinforce_loss
from rlcourse.nets import CategoricalPolicy


def test_hand_worked_gradient():
    # One state, two actions, the logits theta are the parameters: pi = softmax(theta).
    # d/dtheta log pi(a) = onehot(a) - pi, so dL/dtheta = -sum_t R_t (onehot(a_t) - pi).
    theta = torch.tensor([0.0, 0.0], requires_grad=True)  # pi = (0.5, 0.5)
    log_pi = torch.log_softmax(theta, -1)
    actions, returns = torch.tensor([0, 1, 0]), torch.tensor([1.0, -1.0, 2.0])
    loss = reinforce_loss(log_pi[actions], returns)
    loss.backward()
    # t=0: -1 * (0.5, -0.5); t=1: +1 * (-0.5, 0.5); t=2: -2 * (0.5, -0.5)  ->  (-2, 2)
    torch.testing.assert_close(theta.grad, torch.tensor([-2.0, 2.0]))
    # log(0.5) * (1 - 1 + 2) with the minus sign: 2 log 2
    torch.testing.assert_close(loss, torch.tensor(2.0 * torch.log(torch.tensor(2.0)).item()))


def test_descent_step_makes_rewarded_actions_more_likely():
    torch.manual_seed(0)
    policy = CategoricalPolicy(4, 2)
    obs = torch.randn(8, 4)
    actions = torch.zeros(8, dtype=torch.long)  # always action 0, positively rewarded
    before = policy.log_prob(obs, actions).detach()
    loss = reinforce_loss(policy.log_prob(obs, actions), torch.ones(8))
    torch.optim.SGD(policy.parameters(), lr=0.1).zero_grad()
    loss.backward()
    with torch.no_grad():
        for p in policy.parameters():
            p -= 0.1 * p.grad
    assert torch.all(policy.log_prob(obs, actions) > before)


def test_returns_carry_no_gradient():
    returns = torch.tensor([1.0, 2.0], requires_grad=True)
    log_probs = torch.tensor([-0.1, -0.2], requires_grad=True)
    reinforce_loss(log_probs, returns).backward()
    assert returns.grad is None
    torch.testing.assert_close(log_probs.grad, torch.tensor([-1.0, -2.0]))


def test_shape_mismatch_is_refused():
    import pytest

    with pytest.raises(ValueError, match="same shape"):
        reinforce_loss(torch.zeros(3), torch.zeros(4))
