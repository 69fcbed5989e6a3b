r"""Advantage actor-critic (A2C): the policy gradient with a learned baseline.

A2C is the synchronous form of the asynchronous advantage actor-critic (A3C) of
Mnih et al. (2016): the envs step together and one update uses all of them.

Repeat until solved or out of budget:

1. collect ``num_steps`` steps from each of ``num_envs`` envs
   (:class:`rlcourse.rollouts.RolloutCollector`);
2. compute the critic's values and GAE advantages :math:`A_t`
   (:func:`rlcourse.rollouts.make_batch`; :math:`\lambda = 1` gives n-step
   returns minus the baseline, :math:`\lambda = 0` the one-step TD error);
3. take one Adam step on the loss

   .. math::

       L = -\frac{1}{B}\sum_t \log\pi_\phi(a_t \mid s_t)\, A_t + c_1 \frac{1}{2B}\sum_t (V_\theta(s_t) - \hat R_t)^2
           - c_2\, \mathcal{H}[\pi_\phi]

   (the middle term is :math:`c_1 L^V`, :func:`rlcourse.losses.value_loss`), with the
   gradient's global norm over both networks clipped to ``max_grad_norm``;

4. evaluate the policy's mode by the protocol every ``eval_every`` env steps.

It is PPO without the ratio, the clip and the epochs: each rollout is used for
exactly one step, then thrown away.

>>> result = train(Config(seed=0, total_steps=2000))
>>> result.env_steps
2000
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import torch

from rlcourse.actor_critic import ActorCriticConfig, Result, explained_variance, make_agent
from rlcourse.envs import make_vec_env
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.losses import reinforce_loss, value_loss
from rlcourse.rollouts import RolloutCollector, make_batch

__all__ = ["Config", "train"]


@dataclass
class Config(ActorCriticConfig):
    """Hyperparameters of an A2C run (defaults: for CartPole-v1; the shared ones:
    :class:`~rlcourse.actor_critic.ActorCriticConfig`); every field is checked when made."""

    algo: ClassVar[str] = "a2c"

    eval_every: int = 4096
    num_steps: int = 16
    """Steps per env per update, :math:`T`."""
    bootstrap_truncation: bool = True
    r"""Bootstrap :math:`V(s_T)` when the time limit cuts an episode; False treats the cut as a death (a mistake, kept to measure it)."""


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train an actor-critic by A2C; ``callback(result)`` is called after every update."""
    start = time.perf_counter()
    envs = make_vec_env(config.env_id, config.num_envs, seed=config.seed)
    agent = make_agent(config, envs.single_observation_space, envs.single_action_space)
    optimizer = torch.optim.Adam(agent.parameters(), lr=config.lr, eps=1e-5, foreach=True)
    collector = RolloutCollector(envs, agent, seed=config.seed)
    schedule = EvaluationSchedule(config, start)
    result = Result(agent, config)
    num_updates = math.ceil(config.total_steps / (config.num_envs * config.num_steps))

    for update in range(num_updates):
        # 1-2. A rollout, the critic's values and the advantages.
        steps = min(config.num_steps, math.ceil((config.total_steps - result.env_steps) / config.num_envs))
        ro = collector.collect(steps)
        result.env_steps += min(ro.steps, config.total_steps - result.env_steps)
        b = make_batch(agent, ro, config.gamma, config.gae_lambda, bootstrap_truncation=config.bootstrap_truncation)
        adv = b.advantages
        if config.normalize_advantages and len(b) > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)

        # 3. One gradient step on the actor-critic loss.
        dist = agent.dist(b.obs)
        pg_loss = reinforce_loss(agent.log_prob(dist, b.actions), adv) / len(b)
        v_loss = value_loss(agent.value(b.obs), b.returns)
        entropy = agent.entropy(dist).mean()
        loss = pg_loss + config.vf_coef * v_loss - config.ent_coef * entropy
        optimizer.zero_grad()
        loss.backward()
        if config.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
        optimizer.step()
        if agent.obs_norm is not None:
            agent.obs_norm.update(ro.obs[:-1][ro.valid])
        result.episode_returns, result.episode_steps = collector.episode_returns, collector.episode_end_steps
        result.diagnostics.append({"env_steps": result.env_steps, "policy_loss": pg_loss.item(),
                                   "value_loss": v_loss.item(), "entropy": entropy.item(),
                                   "explained_variance": explained_variance(b.values.numpy(), b.returns.numpy())})

        # 4. Evaluate by the protocol.
        if schedule.after(result, lambda: agent.numpy_actor().mode, result.env_steps,
                          last=update == num_updates - 1, callback=callback):
            break

    schedule.close(result, envs)
    return result
