r"""REINFORCE (Williams, 1992): the Monte Carlo policy gradient.

Repeat until solved or out of budget:

1. roll out one episode :math:`s_0, a_0, r_0, \dots, s_{T-1}, a_{T-1}, r_{T-1}`
   with :math:`a_t \sim \pi_\phi(\cdot \mid s_t)`;
2. compute the returns :math:`R_t = r_t + \gamma R_{t+1}` backwards
   (:func:`rlcourse.returns.discounted_returns`) and normalize them;
3. take one Adam step on
   :math:`L(\phi) = -\sum_t \log \pi_\phi(a_t \mid s_t) R_t - c_2 \sum_t H(\pi_\phi(\cdot \mid s_t))`
   (:func:`rlcourse.losses.reinforce_loss` and an entropy bonus of weight ``ent_coef``),
   with the gradient's norm clipped to ``max_grad_norm``;
4. every ``eval_every`` episodes, evaluate the greedy policy by the protocol
   (:mod:`rlcourse.evaluation`); by default the run is solved when every
   episode of an evaluation reaches the env's threshold (``solved_on``), once
   (``solved_after``).

The budget is ``max_episodes`` episodes or ``total_steps`` env steps, whichever
runs out first; an episode that reaches the step budget is cut there and, like
an episode cut by the env's time limit, still makes its update.

Acting needs no gradient, so the rollout acts with a NumPy snapshot of the
network (:class:`rlcourse.nets.NumpyActor`), and the log-probabilities are
recomputed in one batched, differentiable forward pass of the whole episode at
update time: the same gradient, at a fraction of the per-step cost.

>>> result = train(Config(seed=0, max_episodes=20))
>>> result.episodes, len(result.evaluations)
(20, 2)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from rlcourse.envs import discrete_actions, flat_observations, make_env
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.learner import LearnerConfig, LearnerResult
from rlcourse.losses import reinforce_loss
from rlcourse.nets import CategoricalPolicy
from rlcourse.returns import discounted_returns, normalize
from rlcourse.validation import check_coefficient

__all__ = ["Config", "Result", "train"]


@dataclass
class Config(LearnerConfig):
    """Hyperparameters of a REINFORCE run (the shared ones: :class:`~rlcourse.learner.LearnerConfig`); every field
    is checked when the config is made."""

    algo: ClassVar[str] = "reinforce"
    by_episode: ClassVar[bool] = True

    env_id: str = "CartPole-v1"
    """Gymnasium id; needs flat Box observations and Discrete actions."""
    gamma: float = 0.995
    lr: float = 0.005
    hidden: tuple[int, ...] = (16, 16)
    """Hidden layer sizes of the policy network."""
    max_grad_norm: float | None = 1.0
    """Clip the gradient's global norm to this before each Adam step (None for no clipping). One episode's
    gradient is noisy, and its norm grows with the episode's length; clipping keeps a rare large one from
    moving the policy far in one step."""
    total_steps: int = 200_000
    """Training budget in env steps (the default, 400 full CartPole episodes, leaves the episode budget to bind)."""
    eval_every: int = 10
    """Evaluate the greedy policy every this many episodes."""
    normalize_returns: bool = True
    r"""Use :math:`(R_t - \bar R) / \sigma_R` in the loss instead of :math:`R_t`."""
    ent_coef: float = 0.01
    r"""Weight :math:`c_2 \ge 0` of the entropy bonus :math:`c_2 \sum_t H(\pi_\phi(\cdot \mid s_t))`, summed over
    the steps like the loss. It keeps the policy from turning deterministic at a mediocre level, where its
    gradient vanishes and a run can stall for hundreds of episodes."""
    max_episodes: int = 400
    """Training budget in episodes."""
    solved_on: str = "min"
    """What of an evaluation's returns must reach the env's threshold for the run to count as solved
    (:func:`rlcourse.evaluation.solved_by`): ``"min"``, every episode (the default), or ``"mean"``, their
    mean (the protocol's rule, which a policy that sometimes falls early passes on a lucky draw too often)."""

    def check(self):
        self.ent_coef = check_coefficient("ent_coef", self.ent_coef)


@dataclass
class Result(LearnerResult):
    """What a run returns: the trained policy (``network``, also called ``policy``) and its history;
    ``episode_steps`` are the cumulative env steps at the end of each training episode."""

    @property
    def policy(self) -> CategoricalPolicy:
        """The trained policy, ``network``."""
        return self.network


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train a policy by REINFORCE; ``callback(result)`` is called after every episode."""
    start = time.perf_counter()
    env = make_env(config.env_id, seed=config.seed)
    obs_dim = flat_observations(env.observation_space, config.env_id, "REINFORCE")
    n_actions = discrete_actions(env.action_space, config.env_id, "REINFORCE")  # checked by Config already
    with torch.random.fork_rng(devices=[]):  # seed the initialization without touching the caller's RNG
        torch.manual_seed(config.seed)
        policy = CategoricalPolicy(obs_dim, n_actions, config.hidden)
    rng = np.random.default_rng(config.seed)  # the action sampling
    optimizer = torch.optim.Adam(policy.parameters(), lr=config.lr)
    schedule = EvaluationSchedule(config, start)
    result = Result(policy, config)
    env_steps = 0

    for episode in range(1, config.max_episodes + 1):
        # 1. Roll out one episode with the current policy.
        actor = policy.numpy_actor()  # a snapshot of the current weights
        observations, actions, rewards = [], [], []
        obs, _ = env.reset()
        done = False
        while not done and env_steps + len(rewards) < config.total_steps:
            action = actor.sample(obs, rng)
            observations.append(obs)
            actions.append(action)
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            done = terminated or truncated
        env_steps += len(rewards)

        # 2. Returns, computed backwards, then normalized.
        returns = discounted_returns(rewards, config.gamma)
        if config.normalize_returns and len(returns) > 1:
            returns = normalize(returns)

        # 3. One gradient step on the REINFORCE loss.
        log_pi = torch.log_softmax(policy(torch.as_tensor(np.array(observations))), dim=-1)  # (T, n_actions)
        log_probs = log_pi.gather(-1, torch.as_tensor(actions).unsqueeze(-1)).squeeze(-1)  # (T,)
        entropy = -(log_pi.exp() * log_pi).sum(-1)  # (T,)
        loss = (reinforce_loss(log_probs, torch.as_tensor(returns, dtype=torch.float32))
                - config.ent_coef * entropy.sum())
        optimizer.zero_grad()
        loss.backward()
        if config.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(policy.parameters(), config.max_grad_norm)
        optimizer.step()

        result.episode_returns.append(float(sum(rewards)))
        result.episode_steps.append(env_steps)
        result.env_steps = env_steps

        # 4. Evaluate the greedy policy by the protocol.
        out_of_budget = episode == config.max_episodes or env_steps >= config.total_steps
        if schedule.after(result, lambda: policy.numpy_actor().mode, episode, last=out_of_budget,
                          callback=callback, episode=episode) or out_of_budget:
            break

    schedule.close(result, env)
    return result
