"""A toy learner, to show that a learner is one module and one registry line (tests/test_learner.py).

Hill climbing on a linear policy: perturb the weights with Gaussian noise of
scale ``noise``, play one episode, and keep the perturbed weights if the episode
scored at least as well as the best so far.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from rlcourse.envs import discrete_actions, flat_observations, make_env
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.learner import LearnerConfig, LearnerResult
from rlcourse.validation import check_positive_finite


@dataclass
class Config(LearnerConfig):
    """Hyperparameters of a hill-climbing run."""

    algo: ClassVar[str] = "toy"

    total_steps: int = 5_000
    eval_every: int = 1_000
    eval_episodes: int = 5
    noise: float = 0.5
    """Scale of the Gaussian perturbation of the weights."""

    def check(self):
        self.noise = check_positive_finite("noise", self.noise)


class LinearPolicy(torch.nn.Module):
    """Logits ``obs @ weight.T``; acts by their argmax."""

    def __init__(self, obs_dim: int, n_actions: int):
        super().__init__()
        self.kwargs = {"obs_dim": obs_dim, "n_actions": n_actions}  # what a checkpoint rebuilds it from
        self.weight = torch.nn.Parameter(torch.zeros(n_actions, obs_dim), requires_grad=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs @ self.weight.T

    def mode(self, obs: np.ndarray) -> np.ndarray:
        return self(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()


@dataclass
class Result(LearnerResult):
    """What a run returns."""


def train(config: Config, callback=None) -> Result:
    """Hill-climb a linear policy; ``callback(result)`` after every episode."""
    start = time.perf_counter()
    env = make_env(config.env_id, seed=config.seed)
    policy = LinearPolicy(flat_observations(env.observation_space, config.env_id, "TOY"),
                          discrete_actions(env.action_space, config.env_id, "TOY"))
    rng = np.random.default_rng(config.seed)
    schedule = EvaluationSchedule(config, start)
    result = Result(policy, config)
    best, best_return = policy.weight.clone(), -np.inf
    while result.env_steps < config.total_steps:
        policy.weight.copy_(best + config.noise * torch.as_tensor(rng.standard_normal(best.shape), dtype=torch.float32))
        obs, _ = env.reset()
        done, episode_return = False, 0.0
        while not done and result.env_steps < config.total_steps:
            obs, reward, terminated, truncated, _ = env.step(int(policy.mode(obs[None])[0]))
            episode_return += reward
            result.env_steps += 1
            done = terminated or truncated
        if episode_return >= best_return:
            best, best_return = policy.weight.clone(), episode_return
        policy.weight.copy_(best)
        result.episode_returns.append(episode_return)
        result.episode_steps.append(result.env_steps)
        if schedule.after(result, lambda: policy.mode, result.env_steps,
                          last=result.env_steps >= config.total_steps, callback=callback):
            break
    schedule.close(result, env)
    return result
