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


# ---- PPO ------------------------------------------------------------------------------------

import math  # noqa: E402

import pytest  # noqa: E402

from rlcourse.losses import ppo_clip_loss, value_loss  # noqa: E402


def clip_grad(ratio, advantage, eps=0.2):
    """d loss / d log pi for one sample whose probability ratio is `ratio`."""
    log_prob = torch.tensor([math.log(ratio)], requires_grad=True)
    loss, _ = ppo_clip_loss(log_prob, torch.zeros(1), torch.tensor([advantage]), eps)
    loss.backward()
    return log_prob.grad.item()


@pytest.mark.parametrize("ratio, advantage, clipped", [
    (1.5, 1.0, True),    # good action already made much more likely: no further push
    (0.5, 1.0, False),   # good action made less likely: the loss still pulls it back up
    (0.5, -1.0, True),   # bad action already made much less likely: no further push
    (1.5, -1.0, False),  # bad action made more likely: the loss still pushes it down
    (1.1, 1.0, False),   # inside the clip range: the plain surrogate
    (0.9, -1.0, False),
])
def test_clip_gradient_vanishes_only_past_the_clip_in_the_favoured_direction(ratio, advantage, clipped):
    grad = clip_grad(ratio, advantage)
    if clipped:
        assert grad == 0.0
    else:
        assert grad == pytest.approx(-ratio * advantage)  # d(-r A)/d log pi = -r A
        assert math.copysign(1, -grad) == math.copysign(1, advantage)  # descent raises log pi iff A > 0


def test_clip_loss_matches_a_naive_loop_and_reports_diagnostics():
    rng = torch.Generator().manual_seed(0)
    new, old, adv = torch.randn(50, generator=rng) * 0.3, torch.randn(50, generator=rng) * 0.3, torch.randn(50, generator=rng)
    loss, diag = ppo_clip_loss(new, old, adv, 0.2)
    terms, outside, kl = [], 0, 0.0
    for n, o, a in zip(new.tolist(), old.tolist(), adv.tolist()):
        r = math.exp(n - o)
        terms.append(min(r * a, min(max(r, 0.8), 1.2) * a))
        outside += abs(r - 1) > 0.2
        kl += (r - 1) - (n - o)
    assert loss.item() == pytest.approx(-sum(terms) / 50, rel=1e-5)
    assert diag.clipfrac == pytest.approx(outside / 50)
    assert diag.approx_kl == pytest.approx(kl / 50, rel=1e-4)
    same, diag0 = ppo_clip_loss(old, old, adv, 0.2)
    assert diag0.approx_kl == 0 and diag0.clipfrac == 0
    assert same.item() == pytest.approx(-adv.mean().item(), rel=1e-6)
    with pytest.raises(ValueError, match="clip_eps must be a positive, finite number, got 0"):
        ppo_clip_loss(new, old, adv, 0)


def test_value_loss_and_its_clipping():
    values, returns, old = torch.tensor([2.0], requires_grad=True), torch.tensor([0.0]), torch.tensor([1.0])
    assert value_loss(values, returns).item() == 2.0  # (2 - 0)^2 / 2
    # old value 1, new 2, clip 0.5: clipped prediction 1.5; max((2)^2, (1.5)^2) / 2 = 2
    loss = value_loss(values, returns, old, clip_eps=0.5)
    assert loss.item() == 2.0
    # moving towards the target past the clip earns nothing more: the clipped term dominates
    closer = torch.tensor([-1.0], requires_grad=True)  # old 1, target -2: new -1 moved 2 towards it
    loss = value_loss(closer, torch.tensor([-2.0]), old, clip_eps=0.5)
    loss.backward()
    assert loss.item() == pytest.approx(0.5 * 2.5**2) and closer.grad.item() == 0.0
    with pytest.raises(ValueError, match="needs old_values"):
        value_loss(values, returns, clip_eps=0.5)
