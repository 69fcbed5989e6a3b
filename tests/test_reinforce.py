import numpy as np
import pytest
import torch

from rlcourse import reinforce
from rlcourse.errors import ConfigError, UnknownEnvError, UnsupportedSpaceError


@pytest.mark.slow
def test_learns_cartpole_on_a_fixed_seed():
    result = reinforce.train(reinforce.Config(seed=0, max_episodes=250))
    assert result.solved, result.evaluations
    worst = [e["min"] for e in result.evaluations]
    assert worst[-1] >= 475 > max(worst[:-1])  # the default rule: the first evaluation with every episode at 475
    assert min(e["mean"] for e in result.evaluations) < 250  # it was not solved from the start
    assert np.mean(result.episode_returns[-10:]) > 3 * np.mean(result.episode_returns[:10])
    # The protocol's rule (the mean) ends the same run at its first passing mean, no later.
    first = reinforce.train(reinforce.Config(seed=0, max_episodes=250, solved_on="mean"))
    n = len(first.evaluations)
    assert first.evaluations[-1]["mean"] >= 475 > max(e["mean"] for e in first.evaluations[:-1])
    assert [e["mean"] for e in first.evaluations] == [e["mean"] for e in result.evaluations[:n]]
    assert first.episode_returns == result.episode_returns[:first.episodes]
    assert first.episodes <= result.episodes


def test_the_step_budget_cuts_the_last_episode():
    kwargs = dict(seed=1, eval_every=5, eval_episodes=3, stop_when_solved=False)
    full = reinforce.train(reinforce.Config(max_episodes=8, **kwargs))
    k = next(i for i, ret in enumerate(full.episode_returns) if i >= 3 and ret > 5)  # an episode of more than 5 steps
    budget = full.episode_steps[k] - 5  # 5 steps before its end
    cut = reinforce.train(reinforce.Config(max_episodes=8, total_steps=budget, **kwargs))
    assert cut.episodes == k + 1 and cut.env_steps == budget
    assert cut.episode_returns[:k] == full.episode_returns[:k]  # the same run until the budget runs out
    assert cut.episode_returns[k] == full.episode_returns[k] - 5
    assert cut.evaluations[-1]["episode"] == k + 1 and cut.evaluations[-1]["env_steps"] == budget  # a last one


def test_gradient_clipping(monkeypatch):
    seen = []  # (the gradient's norm before clipping, the cap), once per update
    clip = torch.nn.utils.clip_grad_norm_

    def spy(parameters, max_norm, *args, **kwargs):
        parameters = list(parameters)
        norm = clip(parameters, max_norm, *args, **kwargs)
        after = torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in parameters]))
        seen.append((float(norm), max_norm, float(after)))
        return norm

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", spy)
    kwargs = dict(seed=1, max_episodes=6, eval_every=6, eval_episodes=2)
    reinforce.train(reinforce.Config(max_grad_norm=0.5, **kwargs))
    assert len(seen) == 6 and {cap for _, cap, _ in seen} == {0.5}
    assert any(norm > 0.5 for norm, _, _ in seen)  # some updates were clipped...
    assert all(after <= 0.5 + 1e-5 for _, _, after in seen)  # ...to the cap
    seen.clear()
    reinforce.train(reinforce.Config(max_grad_norm=None, **kwargs))
    assert seen == []


@pytest.mark.slow
def test_same_seed_same_numbers_and_callers_rng_untouched():
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    a = reinforce.train(reinforce.Config(seed=3, max_episodes=15))
    assert torch.rand(1) == before  # training does not consume the global RNG
    b = reinforce.train(reinforce.Config(seed=3, max_episodes=15))
    c = reinforce.train(reinforce.Config(seed=4, max_episodes=15))
    assert a.episode_returns == b.episode_returns
    assert [e["mean"] for e in a.evaluations] == [e["mean"] for e in b.evaluations]
    assert a.episode_returns != c.episode_returns


def test_bookkeeping():
    result = reinforce.train(reinforce.Config(seed=1, max_episodes=25, eval_every=10, eval_episodes=3,
                                              stop_when_solved=False))
    assert result.episodes == 25
    assert [e["episode"] for e in result.evaluations] == [10, 20, 25]  # and one at the end of the budget
    assert result.env_steps == sum(result.episode_returns)  # CartPole pays 1 per step
    assert result.episode_steps == sorted(result.episode_steps)
    summary = result.summary()
    assert {"algo", "env", "seed", "solved", "episodes", "env_steps", "wall_s", "final_eval_mean"} <= set(summary)


@pytest.mark.parametrize("kwargs, message", [
    ({"gamma": 1.01}, r"gamma must be in \[0, 1\], got 1.01"),
    ({"gamma": -0.5}, "gamma must be in"),
    ({"lr": 0.0}, "the learning rate must be a positive, finite number, got 0.0"),
    ({"lr": -1e-3}, "the learning rate must be a positive"),
    ({"hidden": (16, 0)}, "hidden sizes must be positive integers"),
    ({"max_episodes": 0}, "max_episodes must be a positive whole number"),
    ({"total_steps": 0}, "total_steps must be a positive whole number"),
    ({"solved_after": 0}, "solved_after must be a positive whole number"),
    ({"solved_on": "median"}, "solved_on must be one of 'mean', 'min', got 'median'"),
    ({"max_grad_norm": 0.0}, "max_grad_norm must be a positive, finite number, got 0.0"),
    ({"ent_coef": -0.1}, "ent_coef must be a finite number >= 0, got -0.1"),
    ({"seed": -1}, "seed must be a whole number from 0 to 2\\*\\*63 - 1, got -1"),
    ({"seed": "0"}, "seed must be a whole number from 0 to 2\\*\\*63 - 1, got '0'"),
])
def test_bad_config(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        reinforce.Config(**kwargs)


def test_bad_envs():
    with pytest.raises(UnknownEnvError, match="did you mean 'CartPole-v1'"):
        reinforce.Config(env_id="Cartpole-v1")
    with pytest.raises(UnsupportedSpaceError, match="Discrete action space, but Pendulum-v1 has Box"):
        reinforce.Config(env_id="Pendulum-v1")
