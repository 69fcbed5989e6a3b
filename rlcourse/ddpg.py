r"""Deep deterministic policy gradient, DDPG (Lillicrap et al., 2016), on the deterministic policy gradient
(Silver et al., 2014).

DQN's recipe for continuous actions: a deterministic actor :math:`\mu_\phi(s)`
(:class:`rlcourse.nets.DeterministicActor`) stands in for the argmax, a critic :math:`Q_\theta(s, a)` (:class:`rlcourse.nets.QCritics`, one critic) is
trained towards one-step targets from slowly moving target copies :math:`\mu_{\bar\phi}`, :math:`Q_{\bar\theta}`,

.. math::

    y = r + \gamma\, (1 - d^\text{term})\, Q_{\bar\theta}\big(s', \mu_{\bar\phi}(s')\big),
    \qquad L(\theta) = \frac1B \sum \big(Q_\theta(s, a) - y\big)^2,

and the actor climbs the critic along the action, by the deterministic policy gradient

.. math::

    \nabla_\phi J = \mathbb E_s\big[\nabla_a Q_\theta(s, a)\big|_{a = \mu_\phi(s)}\, \nabla_\phi \mu_\phi(s)\big],

    \text{that is, minimise} \; -\frac1B \sum Q_\theta\big(s, \mu_\phi(s)\big).

It explores by adding Gaussian noise :math:`\mathcal N(0, (\sigma h)^2)` to :math:`\mu_\phi(s)` (``action_noise``
:math:`\sigma`, in units of the action box's half-range :math:`h`), clipped to the bounds. The loop around
the update (acting, replay, bursts of gradient steps, evaluation) is :func:`rlcourse.offpolicy.run`'s;
:mod:`rlcourse.td3` builds its three fixes on this module's :class:`Agent`.

>>> config = Config(seed=0, total_steps=600, learning_starts=300, eval_every=600,
...                 eval_episodes=2)
>>> result = train(config)
>>> result.env_steps, result.gradient_steps, type(result.network).__name__
(600, 320, 'DeterministicActor')
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from rlcourse.nets import DeterministicActor, QCritics
from rlcourse.offpolicy import Batch, OffPolicyConfig, OffPolicyResult, gradient_step, polyak, run
from rlcourse.validation import check_coefficient

__all__ = ["Config", "PRESETS", "Result", "Agent", "train", "ddpg_target"]


def ddpg_target(rewards, next_q, terminated, gamma: float) -> torch.Tensor:
    r"""DDPG's target :math:`y = r + \gamma\,(1 - d^\text{term})\, Q_{\bar\theta}(s', \mu_{\bar\phi}(s'))`,
    all ``(B,)``.

    ``next_q`` is the target critic's value of the target actor's action at :math:`s'`. Only a termination
    zeroes it; a truncation (a time limit) bootstraps, as the episode's future was cut, not ended. Takes
    tensors or arrays; returns a float tensor.

    >>> ddpg_target([1.0, 1.0], [10.0, 10.0], [False, True], gamma=0.9)
    tensor([10.,  1.])
    """
    rewards, next_q = torch.as_tensor(rewards, dtype=torch.float32), torch.as_tensor(next_q, dtype=torch.float32)
    terminated = torch.as_tensor(terminated, dtype=torch.float32)
    return rewards + gamma * (1.0 - terminated) * next_q


#: Hyperparameters per env (Pendulum-v1's are the defaults).
PRESETS = {
    "Pendulum-v1": dict(total_steps=20_000),
    "MountainCarContinuous-v0": dict(total_steps=50_000, gamma=0.99, action_noise=0.5, learning_starts=1000,
                                     buffer_size=50_000, eval_every=1000),
}


@dataclass
class Config(OffPolicyConfig):
    """Hyperparameters of a DDPG run (defaults: tuned for Pendulum-v1; the shared ones:
    :class:`~rlcourse.offpolicy.OffPolicyConfig`); every field is checked when made."""

    algo: ClassVar[str] = "ddpg"
    presets: ClassVar[dict[str, dict]] = PRESETS

    action_noise: float = 0.1
    r"""Standard deviation :math:`\sigma` of the Gaussian exploration noise, in units of the action box's
    half-range."""

    def check(self):
        super().check()
        self.action_noise = check_coefficient("action_noise", self.action_noise)


@dataclass
class Result(OffPolicyResult):
    """What a run returns (:class:`~rlcourse.offpolicy.OffPolicyResult`): the trained deterministic actor and
    its history."""


class Agent:
    """DDPG's networks, optimizers and gradient step; :class:`rlcourse.td3.Agent` changes :meth:`target` and
    the critic count, and delays the actor."""

    critics = 1
    """How many critics (2 in TD3)."""
    policy_delay = 1
    """Critic steps per actor step (2 in TD3)."""

    def __init__(self, config: Config, obs_dim: int, act_dim: int, low, high):
        self.config = config
        self.actor = DeterministicActor(obs_dim, act_dim, config.hidden, low, high)
        self.critic = QCritics(obs_dim, act_dim, config.hidden, critics=self.critics)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params, self.critic_params = list(self.actor.parameters()), list(self.critic.parameters())
        self.actor_optimizer = torch.optim.Adam(self.actor_params, lr=config.lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critic_params, lr=config.lr, fused=True)
        self.low, self.high = np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)
        self.noise_std = np.float32(config.action_noise) * (self.high - self.low) / 2
        self.updates = 0
        self.generator = torch.Generator().manual_seed(config.seed)  # noise drawn in the updates (TD3's)
        self.actor_loss = torch.tensor(float("nan"))
        self.refresh()

    def refresh(self) -> None:
        """Take a new NumPy snapshot of the actor (after a burst of gradient steps)."""
        self.snapshot = self.actor.numpy_actor()
        self.mode = self.snapshot.mode

    def explore(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        r""":math:`\operatorname{clip}(\mu_\phi(s) + \sigma h\, \varepsilon, \text{low}, \text{high})`,
        ``(N, act_dim)``."""
        actions = self.snapshot.mode(obs)
        noise = self.noise_std * rng.standard_normal(actions.shape).astype(np.float32)
        return np.clip(actions + noise, self.low, self.high)

    def target(self, batch: Batch) -> torch.Tensor:
        """The critic's target ``(B,)`` (:func:`ddpg_target`), without gradient."""
        next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))[0]
        return ddpg_target(batch.rewards, next_q, batch.terminated, self.config.gamma)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        r"""One critic step on :math:`\sum_i \frac1B \sum (Q_{\theta_i}(s, a) - y)^2`; every ``policy_delay``-th
        time, one actor step on :math:`-\frac1B \sum Q_{\theta_1}(s, \mu_\phi(s))` and a Polyak step of both
        target networks. Returns the diagnostics (tensors)."""
        config = self.config
        with torch.no_grad():
            y = self.target(batch)
        q = self.critic(batch.obs, batch.actions)  # (critics, B)
        critic_loss = (q - y).square().mean(1).sum()
        gradient_step(self.critic_optimizer, critic_loss, self.critic_params, config.max_grad_norm)
        self.updates += 1
        if self.updates % self.policy_delay == 0:
            self.actor_loss = -self.critic(batch.obs, self.actor(batch.obs))[0].mean()
            gradient_step(self.actor_optimizer, self.actor_loss, self.actor_params, config.max_grad_norm)
            polyak(self.critic_target, self.critic, config.tau)
            polyak(self.actor_target, self.actor, config.tau)
        return {"q_mean": q[0].detach().mean(), "critic_loss": critic_loss.detach(),
                "actor_loss": self.actor_loss.detach()}


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train a deterministic actor and its critic by DDPG (:func:`rlcourse.offpolicy.run`); ``callback(result)``
    after every burst of gradient steps and every evaluation."""
    return run(config, Agent, Result, callback)
