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
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from rlcourse.envs import make_env
from rlcourse.errors import ConfigError
from rlcourse.evaluation import EVAL_SEED_OFFSET, STATISTICS, Evaluator, record_evaluation, solved_threshold
from rlcourse.losses import reinforce_loss
from rlcourse.nets import CategoricalPolicy
from rlcourse.returns import discounted_returns, normalize
from rlcourse.validation import (check_coefficient, check_env_spaces, check_gamma, check_hidden, check_learning_rate,
                                 check_max_grad_norm, check_non_negative, check_positive, discrete_actions,
                                 flat_observations)

__all__ = ["Config", "Result", "train"]


@dataclass
class Config:
    """Hyperparameters of a REINFORCE run; every field is checked when the config is made."""

    env_id: str = "CartPole-v1"
    """Gymnasium id; needs flat Box observations and Discrete actions."""
    seed: int = 0
    """Seeds the network, the action sampling and the training env; the evaluation env gets ``seed + 1_000_000``."""
    gamma: float = 0.995
    r"""Discount :math:`\gamma \in [0, 1]`."""
    lr: float = 0.005
    r"""Adam's learning rate :math:`\alpha > 0`."""
    hidden: tuple[int, ...] = (16, 16)
    """Hidden layer sizes of the policy network."""
    normalize_returns: bool = True
    r"""Use :math:`(R_t - \bar R) / \sigma_R` in the loss instead of :math:`R_t`."""
    ent_coef: float = 0.01
    r"""Weight :math:`c_2 \ge 0` of the entropy bonus :math:`c_2 \sum_t H(\pi_\phi(\cdot \mid s_t))`, summed over
    the steps like the loss. It keeps the policy from turning deterministic at a mediocre level, where its
    gradient vanishes and a run can stall for hundreds of episodes."""
    max_grad_norm: float | None = 1.0
    """Clip the gradient's global norm to this before each Adam step (None for no clipping). One episode's
    gradient is noisy, and its norm grows with the episode's length; clipping keeps a rare large one from
    moving the policy far in one step."""
    max_episodes: int = 400
    """Training budget in episodes."""
    total_steps: int = 200_000
    """Training budget in env steps (the default, 400 full CartPole episodes, leaves the episode budget to bind)."""
    eval_every: int = 10
    """Evaluate the greedy policy every this many episodes."""
    eval_episodes: int = 20
    """Episodes per evaluation."""
    solved_on: str = "min"
    """What of an evaluation's returns must reach the env's threshold for the run to count as solved
    (:func:`rlcourse.evaluation.solved_by`): ``"min"``, every episode (the default), or ``"mean"``, their
    mean (the protocol's rule, which a policy that sometimes falls early passes on a lucky draw too often)."""
    solved_after: int = 1
    """Evaluations in a row that must pass to count as solved."""
    stop_when_solved: bool = True
    """Stop as soon as the run is solved."""

    def __post_init__(self):
        check_non_negative(self, ("seed",))
        self.gamma = check_gamma(self.gamma)
        self.hidden = check_hidden(self.hidden)
        self.lr = check_learning_rate(self.lr)
        check_positive(self, ("max_episodes", "total_steps", "eval_every", "eval_episodes", "solved_after"))
        self.ent_coef = check_coefficient("ent_coef", self.ent_coef)
        self.max_grad_norm = check_max_grad_norm(self.max_grad_norm)
        if self.solved_on not in STATISTICS:
            raise ConfigError(f"solved_on must be one of {', '.join(map(repr, STATISTICS))}, got {self.solved_on!r}")
        check_env_spaces(self.env_id, "REINFORCE", discrete_only=True)  # fails here, not mid-run


@dataclass
class Result:
    """What a run returns: the trained policy and its history."""

    policy: CategoricalPolicy
    config: Config
    episode_returns: list[float] = field(default_factory=list)
    """Undiscounted return of each training episode."""
    episode_steps: list[int] = field(default_factory=list)
    """Cumulative env steps at the end of each training episode."""
    evaluations: list[dict] = field(default_factory=list)
    """One row per evaluation, with ``episode``, ``env_steps``, ``wall_s``, ``mean``, ``std``."""
    solved: bool = False
    wall_s: float = 0.0

    @property
    def episodes(self) -> int:
        return len(self.episode_returns)

    @property
    def env_steps(self) -> int:
        return self.episode_steps[-1] if self.episode_steps else 0

    @property
    def final_eval_mean(self) -> float:
        return self.evaluations[-1]["mean"] if self.evaluations else float("nan")

    def summary(self) -> dict:
        """The JSON summary printed by ``rlcourse train --json``."""
        return {
            "algo": "reinforce", "env": self.config.env_id, "seed": self.config.seed,
            "solved": self.solved, "episodes": self.episodes, "env_steps": self.env_steps,
            "wall_s": round(self.wall_s, 3), "final_eval_mean": self.final_eval_mean,
            "config": asdict(self.config),
        }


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
    evaluator = Evaluator(config.env_id, config.eval_episodes, seed=config.seed + EVAL_SEED_OFFSET)
    threshold = solved_threshold(config.env_id)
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

        # 4. Evaluate the greedy policy by the protocol.
        out_of_budget = episode == config.max_episodes or env_steps >= config.total_steps
        if episode % config.eval_every == 0 or out_of_budget:
            if record_evaluation(result, evaluator, policy.numpy_actor().mode, start, threshold,
                                 config.solved_after, config.solved_on, episode=episode, env_steps=env_steps):
                result.solved = True
        if callback is not None:
            callback(result)
        if (result.solved and config.stop_when_solved) or out_of_budget:
            break

    env.close()
    evaluator.close()
    result.wall_s = time.perf_counter() - start
    return result
