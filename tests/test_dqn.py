"""DQN: its targets (termination and truncation apart, Double DQN), the target network's update, its config
checks, its loss by hand, and its learning."""

import numpy as np
import pytest
import torch

from rlcourse import dqn
from rlcourse.errors import ConfigError, UnsupportedSpaceError

# --- the targets ---


def test_td_target_by_hand_a_normal_step_a_termination_and_a_truncation():
    rewards, next_values = [1.0, 1.0, 1.0], [10.0, 10.0, 10.0]
    terminated, truncated = [False, True, False], [False, False, True]
    y = dqn.td_target(rewards, next_values, terminated, truncated, gamma=0.9)
    assert y.tolist() == pytest.approx([1 + 0.9 * 10, 1.0, 1 + 0.9 * 10])  # 10, 1, 10: the truncation bootstraps
    wrong = dqn.td_target(rewards, next_values, terminated, truncated, gamma=0.9, bootstrap_truncation=False)
    assert wrong.tolist() == pytest.approx([10.0, 1.0, 1.0])  # the mistake: the time limit as a death


def test_td_target_takes_tensors_and_keeps_gradients_out():
    y = dqn.td_target(torch.tensor([0.5]), torch.tensor([2.0], requires_grad=True).detach(), torch.tensor([False]),
                      torch.tensor([False]), gamma=0.5)
    assert y.dtype == torch.float32 and y.item() == pytest.approx(1.5)


def test_double_q_target_by_hand():
    # The online network prefers action 1 in the first next state and action 0 in the second;
    # the target network values those actions at 3 and 4 (its own max would be 5 and 6).
    online = [[1.0, 2.0], [7.0, 0.0]]
    target = [[5.0, 3.0], [4.0, 6.0]]
    y = dqn.double_q_target([1.0, 0.0], online, target, [False, False], [False, False], gamma=0.5)
    assert y.tolist() == pytest.approx([1 + 0.5 * 3, 0.5 * 4])
    plain = dqn.td_target([1.0, 0.0], torch.tensor(target).max(-1).values, [False, False], [False, False], 0.5)
    assert plain.tolist() == pytest.approx([1 + 0.5 * 5, 0.5 * 6])  # plain DQN's max is higher
    ended = dqn.double_q_target([1.0, 0.0], online, target, [True, False], [False, True], gamma=0.5)
    assert ended.tolist() == pytest.approx([1.0, 2.0])  # termination: r; truncation: bootstrapped


def test_double_q_target_with_one_network_is_the_plain_max():
    # Without a target network (theta_bar = theta), Double DQN's correction vanishes: the same
    # weights pick and value, so the target is the max. The book's no-target ablation relies on it.
    next_q = torch.tensor([[1.0, 2.0], [7.0, 0.0], [-1.0, -3.0]])
    rewards, terminated, truncated = [1.0, 0.0, 2.0], [False, False, True], [False, True, False]
    double = dqn.double_q_target(rewards, next_q, next_q, terminated, truncated, gamma=0.5)
    plain = dqn.td_target(rewards, next_q.max(-1).values, terminated, truncated, gamma=0.5)
    assert torch.equal(double, plain)
    assert double.tolist() == pytest.approx([1 + 0.5 * 2, 0.5 * 7, 2.0])


def test_update_target_hard_and_polyak():
    torch.manual_seed(0)
    online, target = torch.nn.Linear(2, 1), torch.nn.Linear(2, 1)
    before = target.weight.detach().clone()
    dqn.update_target(target, online, 0.25)
    torch.testing.assert_close(target.weight, 0.75 * before + 0.25 * online.weight)
    dqn.update_target(target, online, 1.0)
    assert torch.equal(target.weight, online.weight) and torch.equal(target.bias, online.bias)


# --- DQN ---


def test_config_checks():
    with pytest.raises(ConfigError, match="batch_size 512 is larger than the replay buffer"):
        dqn.Config(batch_size=512, buffer_size=256)
    with pytest.raises(ConfigError, match="tau"):
        dqn.Config(tau=0.0)
    with pytest.raises(UnsupportedSpaceError, match="continuous actions.*train PPO instead: rlcourse train ppo"):
        dqn.Config(env_id="Pendulum-v1")
    with pytest.raises(ConfigError, match="gradient_steps must be a positive whole number"):
        dqn.Config(gradient_steps=0)
    with pytest.raises(ConfigError, match="seed must be a whole number from 0 to 2\\*\\*63 - 1, got -3"):
        dqn.Config(seed=-3)
    with pytest.raises(ConfigError, match="solved_on must be one of 'mean', 'min', got 'median'"):
        dqn.Config(solved_on="median")
    with pytest.raises(ConfigError, match="solved_after must be a positive whole number"):
        dqn.Config(solved_after=0)


def test_the_stopping_rule_is_the_protocols_unless_asked_for_a_stricter_one():
    assert dqn.Config().solved_rule == ("mean", 1)
    assert dqn.Config(solved_on="min", solved_after=2).solved_rule == ("min", 2)
    # the schedule that ends DQN's loop reads the rule from the config
    from rlcourse.evaluation import EvaluationSchedule

    schedule = EvaluationSchedule(dqn.Config(solved_on="min", solved_after=3), 0.0)
    assert (schedule.statistic, schedule.consecutive) == ("min", 3)
    schedule.evaluator.close()


def test_the_q_network_acts_by_its_argmax_in_numpy_as_in_torch():
    from rlcourse.nets import QNetwork

    q_net = QNetwork(4, 3, hidden=(8,))
    obs = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32)
    actor = q_net.numpy_actor()
    np.testing.assert_allclose(actor.logits(obs), q_net(torch.as_tensor(obs)).detach().numpy(), atol=1e-5)
    assert np.array_equal(actor.mode(obs), q_net.mode(obs))


def test_a_short_run_is_reproducible_and_keeps_the_budget():
    config = dqn.Config(seed=3, total_steps=1600, learning_starts=400, eval_every=800, stop_when_solved=False)
    a, b = dqn.train(config), dqn.train(config)
    assert a.env_steps == 1600 and len(a.evaluations) == 2 and a.gradient_steps > 0
    assert a.episode_returns == b.episode_returns and a.diagnostics == b.diagnostics
    assert a.summary()["algo"] == "dqn" and set(a.diagnostics[0]) == {"env_steps", "epsilon", "loss", "q_mean"}


@pytest.mark.slow
def test_dqn_really_improves_on_a_fixed_seed():
    result = dqn.train(dqn.Config(seed=0, total_steps=12_000, eval_every=3000, stop_when_solved=False))
    first, best = result.evaluations[0]["mean"], max(e["mean"] for e in result.evaluations)
    assert best > 150 and best > 5 * min(first, 30)  # a random greedy policy scores about 10-40


def test_dqn_loss_by_hand():
    """A network whose output is Q(s, .) = (2, 5) everywhere: the targets and the Huber loss on paper."""
    from rlcourse.nets import QNetwork

    q_net = QNetwork(2, 2, hidden=(3,))
    with torch.no_grad():
        last = q_net.net[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([2.0, 5.0]))
    obs = torch.zeros(2, 2)
    actions, rewards = torch.tensor([0, 1]), torch.tensor([1.0, 1.0])
    terminated, truncated = torch.tensor([True, False]), torch.tensor([False, False])
    config = dqn.Config(gamma=0.9)
    # y = (1, 1 + 0.9 * 5) = (1, 5.5); Q(s, a) = (2, 5); errors (1, 0.5): Huber 0.5 and 0.125, mean 0.3125
    loss, q = dqn.dqn_loss(q_net, q_net, obs, actions, rewards, obs, terminated, truncated, config)
    assert q.tolist() == [2.0, 5.0] and loss.item() == pytest.approx(0.3125)
    squared = dqn.Config(gamma=0.9, huber=False)
    loss, _ = dqn.dqn_loss(q_net, q_net, obs, actions, rewards, obs, terminated, truncated, squared)
    assert loss.item() == pytest.approx((1.0 + 0.25) / 2)
