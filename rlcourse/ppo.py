r"""Proximal policy optimization (Schulman et al., 2017) with the clipped objective.

Repeat until solved or out of budget:

1. collect ``num_steps`` steps from each of ``num_envs`` envs with the current
   policy (:class:`rlcourse.rollouts.RolloutCollector`);
2. compute the critic's values of every observation, the log-probabilities of
   the actions taken, and GAE advantages and returns
   (:func:`rlcourse.returns.gae`: truncations bootstrap, terminations do not);
3. for ``epochs`` (:math:`E`) passes over the rollout in shuffled minibatches,
   step Adam on the loss

   .. math::

       L = -L^\text{clip}(\phi) + c_1 L^V(\theta) - c_2\, \mathcal{H}[\pi_\phi]

   (:func:`rlcourse.losses.ppo_clip_loss` returns :math:`-L^\text{clip}`,
   :func:`rlcourse.losses.value_loss` the mean :math:`L^V`), with the advantages
   normalized per minibatch and the gradient's global norm, over the actor's and
   the critic's parameters together, clipped to ``max_grad_norm``;
4. evaluate the policy's mode by the protocol every ``eval_every`` env steps.

The implementation details of Engstrom et al. (2020) are switches of
:class:`Config`: orthogonal initialization, learning-rate annealing, gradient
clipping, observation and reward normalization, value clipping; and, for
continuous actions, generalized state-dependent exploration (gSDE, Raffin et al.,
2022: :class:`rlcourse.nets.ActorCritic`), which :data:`PRESETS` turns on for
Pendulum-v1.

>>> result = train(Config(seed=0, total_steps=2048))
>>> result.env_steps, len(result.diagnostics)
(2048, 8)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch

from rlcourse.actor_critic import ActorCriticConfig, Result, explained_variance, make_agent
from rlcourse.envs import check_env_spaces, make_env, make_vec_env
from rlcourse.errors import ConfigError
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.losses import ppo_clip_loss, value_loss
from rlcourse.rollouts import RewardScaler, RolloutCollector, make_batch
from rlcourse.validation import check_positive_finite

__all__ = ["Config", "PRESETS", "Result", "train"]


#: Hyperparameters tuned here for envs other than CartPole-v1 (whose are the defaults).
PRESETS = {
    "Pendulum-v1": dict(total_steps=200_000, num_envs=8, num_steps=256, gamma=0.9, gae_lambda=0.95, epochs=20,
                        minibatch_size=256, lr=1e-3, normalize_rewards=True, gsde=True, sde_sample_freq=4,
                        eval_every=10_240),
}


@dataclass
class Config(ActorCriticConfig):
    """Hyperparameters of a PPO run (defaults: tuned for CartPole-v1; the shared ones:
    :class:`~rlcourse.actor_critic.ActorCriticConfig`); every field is checked when made."""

    algo: ClassVar[str] = "ppo"
    presets: ClassVar[dict[str, dict]] = PRESETS

    gamma: float = 0.98
    lr: float = 1e-3
    r"""Adam's learning rate :math:`\alpha` (at the start, if annealed)."""
    max_grad_norm: float | None = 0.5
    """Clip the global norm of the gradient of all parameters, actor's and critic's together, to this (None for
    no clipping)."""
    total_steps: int = 50_000
    gae_lambda: float = 0.8
    vf_coef: float = 0.5
    """Weight :math:`c_1` of the value loss (OpenAI Baselines' default; the PPO paper's Atari setting is 1). The
    actor and the critic are separate networks, so it acts on the actor only through the global-norm clip."""
    ent_coef: float = 0.0
    r"""Weight :math:`c_2` of the entropy bonus (the PPO paper's Atari setting: 0.01; none on MuJoCo)."""
    normalize_advantages: bool = True
    """Standardize advantages within each minibatch."""
    log_std_init: float = 0.0
    """Initial log standard deviation of a Gaussian policy (continuous actions; every entry of the matrix
    with gSDE)."""
    anneal_lr: bool = True
    """Decay the learning rate linearly to 0 over the budget."""
    epochs: int = 20
    """Passes over each rollout, :math:`E` (the PPO paper's :math:`K`)."""
    minibatch_size: int = 256
    """Samples per gradient step; at most :math:`N T`."""
    clip_eps: float = 0.2
    r"""Clip range :math:`\epsilon` of the probability ratio."""
    clip_value: bool = False
    r"""Clip the critic's change per update to :math:`\epsilon` as well."""
    normalize_rewards: bool = False
    """Divide rewards by a running std of the discounted return."""
    gsde: bool = False
    """Whether to explore with generalized state-dependent exploration, a noise linear in the actor's features
    (continuous actions only; :class:`rlcourse.nets.ActorCritic`)."""
    sde_sample_freq: int = 4
    """With gSDE, draw new noise matrices every this many steps (and at the start of each rollout)."""

    def check(self):
        super().check()
        self.clip_eps = check_positive_finite("clip_eps", self.clip_eps)
        if self.minibatch_size > self.num_envs * self.num_steps:
            raise ConfigError(f"minibatch_size {self.minibatch_size} is larger than a rollout "
                              f"(num_envs * num_steps = {self.num_envs * self.num_steps}); lower it or collect more")
        if self.gsde:
            check_env_spaces(self.env_id, "PPO", discrete_only=False)  # an env that exists, before it is made
            env = make_env(self.env_id)
            space = env.action_space
            env.close()
            if not isinstance(space, gym.spaces.Box):
                raise ConfigError(f"gsde needs continuous actions, but {self.env_id} has {space}; set gsde=False")


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train an actor-critic by PPO; ``callback(result)`` is called after every update."""
    start = time.perf_counter()
    envs = make_vec_env(config.env_id, config.num_envs, seed=config.seed)
    agent = make_agent(config, envs.single_observation_space, envs.single_action_space)
    params = list(agent.parameters())  # listed once: agent.parameters() walks the modules at every call
    optimizer = torch.optim.Adam(params, lr=config.lr, eps=1e-5, foreach=True)
    collector = RolloutCollector(envs, agent, seed=config.seed,
                                 noise_every=config.sde_sample_freq if config.gsde else None)
    scaler = RewardScaler(config.num_envs, config.gamma) if config.normalize_rewards else None
    schedule = EvaluationSchedule(config, start)
    result = Result(agent, config)
    batch = config.num_envs * config.num_steps
    num_updates = math.ceil(config.total_steps / batch)
    rng = np.random.default_rng(config.seed)  # minibatch shuffling

    for update in range(num_updates):
        if config.anneal_lr:
            optimizer.param_groups[0]["lr"] = config.lr * (1 - update / num_updates)

        # 1. Collect a rollout (the last one only as long as the budget has left: no overshoot).
        steps = min(config.num_steps, math.ceil((config.total_steps - result.env_steps) / config.num_envs))
        ro = collector.collect(steps)
        result.env_steps += ro.steps

        # 2. Values, old log-probabilities, GAE advantages: one batched pass, no gradient.
        b = make_batch(agent, ro, config.gamma, config.gae_lambda, scaler(ro) if scaler is not None else None)
        n = len(b)

        # 3. E epochs of minibatch updates.
        stats = []
        for _ in range(config.epochs):
            order = torch.as_tensor(rng.permutation(n))
            for lo in range(0, n, config.minibatch_size):
                mb = order[lo:lo + config.minibatch_size]
                dist = agent.dist(b.obs[mb])
                adv = b.advantages[mb]
                if config.normalize_advantages and len(mb) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss, diag = ppo_clip_loss(agent.log_prob(dist, b.actions[mb]), b.log_probs[mb], adv,
                                              config.clip_eps)
                v_loss = value_loss(agent.value(b.obs[mb]), b.returns[mb], b.values[mb],
                                    config.clip_eps if config.clip_value else None)
                entropy = agent.entropy(dist).mean()
                loss = pg_loss + config.vf_coef * v_loss - config.ent_coef * entropy
                optimizer.zero_grad()
                loss.backward()
                if config.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(params, config.max_grad_norm)
                optimizer.step()
                stats.append((diag.approx_kl, diag.clipfrac, pg_loss.item(), v_loss.item(), entropy.item()))
        if agent.obs_norm is not None:
            agent.obs_norm.update(ro.obs[:-1][ro.valid])
        kl, clipfrac, pg, vl, ent = np.mean(stats, axis=0)
        result.diagnostics.append({"env_steps": result.env_steps, "approx_kl": kl, "clipfrac": clipfrac,
                                   "policy_loss": pg, "value_loss": vl, "entropy": ent,
                                   "explained_variance": explained_variance(b.values.numpy(), b.returns.numpy())})
        result.episode_returns, result.episode_steps = collector.episode_returns, collector.episode_end_steps

        # 4. Evaluate the policy's mode by the protocol.
        if schedule.after(result, lambda: agent.numpy_actor().mode, result.env_steps,
                          last=update == num_updates - 1, callback=callback):
            break

    schedule.close(result, envs)
    return result
