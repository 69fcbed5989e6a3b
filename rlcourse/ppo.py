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

import gymnasium as gym
import numpy as np
import torch

from rlcourse.actor_critic import Result, explained_variance, make_agent
from rlcourse.validation import (check_coefficient, check_env_spaces, check_finite, check_gamma, check_hidden,
                                 check_learning_rate, check_max_grad_norm, check_non_negative, check_positive,
                                 check_unit_interval)
from rlcourse.envs import make_vec_env
from rlcourse.errors import ConfigError
from rlcourse.evaluation import EVAL_SEED_OFFSET, Evaluator, record_evaluation, solved_threshold
from rlcourse.losses import ppo_clip_loss, value_loss
from rlcourse.rollouts import RewardScaler, RolloutCollector, make_batch

__all__ = ["Config", "PRESETS", "Result", "train", "make_agent", "explained_variance"]


@dataclass
class Config:
    """Hyperparameters of a PPO run (defaults: tuned for CartPole-v1); every field is checked when made."""

    env_id: str = "CartPole-v1"
    """The Gymnasium id (flat Box observations, Discrete or Box actions)."""
    seed: int = 0
    """Seeds the networks, the action sampling and the training envs; the evaluation env gets ``seed + 1_000_000``."""
    total_steps: int = 50_000
    """Budget in env steps (all envs together)."""
    num_envs: int = 8
    """Envs stepped side by side, :math:`N`."""
    num_steps: int = 32
    """Steps per env per rollout, :math:`T`; a rollout holds :math:`N T` samples."""
    gamma: float = 0.98
    r"""Discount :math:`\gamma`."""
    gae_lambda: float = 0.8
    r"""GAE's :math:`\lambda`."""
    lr: float = 1e-3
    r"""Adam's learning rate :math:`\alpha` (at the start, if annealed)."""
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
    vf_coef: float = 0.5
    """Weight :math:`c_1` of the value loss (OpenAI Baselines' default; the PPO paper's Atari setting is 1). The
    actor and the critic are separate networks, so it acts on the actor only through the global-norm clip."""
    ent_coef: float = 0.0
    r"""Weight :math:`c_2` of the entropy bonus (the PPO paper's Atari setting: 0.01; none on MuJoCo)."""
    max_grad_norm: float | None = 0.5
    """Clip the global norm of the gradient of all parameters, actor's and critic's together, to this (None for
    no clipping)."""
    normalize_advantages: bool = True
    """Standardize advantages within each minibatch."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden sizes of the actor and of the critic."""
    orthogonal_init: bool = True
    """Orthogonal initialization of both networks."""
    normalize_obs: bool = False
    """Standardize observations with running statistics (saved with the agent)."""
    normalize_rewards: bool = False
    """Divide rewards by a running std of the discounted return."""
    log_std_init: float = 0.0
    """Initial log standard deviation of a Gaussian policy (continuous actions; every entry of the matrix
    with gSDE)."""
    gsde: bool = False
    """Whether to explore with generalized state-dependent exploration, a noise linear in the actor's features
    (continuous actions only; :class:`rlcourse.nets.ActorCritic`)."""
    sde_sample_freq: int = 4
    """With gSDE, draw new noise matrices every this many steps (and at the start of each rollout)."""
    eval_every: int = 2048
    """Evaluate every this many env steps, rounded up to whole rollouts (the protocol asks for at most 8192)."""
    eval_episodes: int = 20
    """Episodes per evaluation."""
    stop_when_solved: bool = True
    """Stop at the first evaluation that reaches the env's threshold."""

    @classmethod
    def for_env(cls, env_id: str, **overrides) -> Config:
        """The config tuned for ``env_id`` (see :data:`PRESETS`; the defaults elsewhere), with ``overrides``."""
        return cls(env_id=env_id, **{**PRESETS.get(env_id, {}), **overrides})

    def __post_init__(self):
        check_non_negative(self, ("seed",))
        self.gamma = check_gamma(self.gamma)
        self.hidden = check_hidden(self.hidden)
        self.gae_lambda = check_unit_interval("gae_lambda", self.gae_lambda)
        self.lr = check_learning_rate(self.lr)
        self.vf_coef = check_coefficient("vf_coef", self.vf_coef)
        self.ent_coef = check_coefficient("ent_coef", self.ent_coef)
        self.log_std_init = check_finite("log_std_init", self.log_std_init)
        self.max_grad_norm = check_max_grad_norm(self.max_grad_norm)
        if not (isinstance(self.clip_eps, (int, float, np.floating)) and not isinstance(self.clip_eps, bool)
                and 0 < self.clip_eps < math.inf):
            raise ConfigError(f"the clip epsilon must be positive and finite, got {self.clip_eps!r}")
        self.clip_eps = float(self.clip_eps)
        check_positive(self, ("total_steps", "num_envs", "num_steps", "epochs", "minibatch_size", "eval_every",
                              "eval_episodes", "sde_sample_freq"))
        if self.minibatch_size > self.num_envs * self.num_steps:
            raise ConfigError(f"minibatch_size {self.minibatch_size} is larger than a rollout "
                              f"(num_envs * num_steps = {self.num_envs * self.num_steps}); lower it or collect more")
        check_env_spaces(self.env_id, "PPO", discrete_only=False)
        if self.gsde:
            from rlcourse.envs import make_env

            env = make_env(self.env_id)
            space = env.action_space
            env.close()
            if not isinstance(space, gym.spaces.Box):
                raise ConfigError(f"gsde needs continuous actions, but {self.env_id} has {space}; set gsde=False")


#: Hyperparameters tuned here for envs other than CartPole-v1 (whose are the defaults).
PRESETS = {
    "Pendulum-v1": dict(total_steps=200_000, num_envs=8, num_steps=256, gamma=0.9, gae_lambda=0.95, epochs=20,
                        minibatch_size=256, lr=1e-3, normalize_rewards=True, gsde=True, sde_sample_freq=4,
                        eval_every=10_240),
}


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
    evaluator = Evaluator(config.env_id, config.eval_episodes, seed=config.seed + EVAL_SEED_OFFSET)
    threshold = solved_threshold(config.env_id)
    result = Result(agent, config)
    batch = config.num_envs * config.num_steps
    num_updates = math.ceil(config.total_steps / batch)
    rng = np.random.default_rng(config.seed)  # minibatch shuffling
    next_eval = config.eval_every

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
        if result.env_steps >= next_eval or update == num_updates - 1:
            next_eval += config.eval_every
            reached = record_evaluation(result, evaluator, agent.numpy_actor().mode, start, threshold,
                                        env_steps=result.env_steps)
            result.solved = result.solved or reached  # solved once an evaluation reached the threshold
        if callback is not None:
            callback(result)
        if result.solved and config.stop_when_solved:
            break

    envs.close()
    evaluator.close()
    result.wall_s = time.perf_counter() - start
    return result
