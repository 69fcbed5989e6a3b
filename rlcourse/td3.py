r"""Twin delayed DDPG, TD3 (Fujimoto et al., 2018): DDPG (:mod:`rlcourse.ddpg`) with three fixes for its
over-estimation of :math:`Q`.

1. **Clipped double Q** (``clipped_double_q``): two critics, and the target takes the smaller of their
   target copies' values, :math:`y = r + \gamma (1 - d^\text{term}) \min_{i=1,2} Q_{\bar\theta_i}(s', a')`
   (:func:`clipped_double_q_target`); the actor follows the first critic.
2. **Delayed policy updates** (``policy_delay`` :math:`d`): the actor and the target networks move once every
   :math:`d` critic steps, so the actor climbs a critic that has had time to settle.
3. **Target-policy smoothing** (``target_noise`` :math:`\sigma'`, ``target_noise_clip`` :math:`c`): the target
   action is the target actor's, plus clipped Gaussian noise, clipped to the bounds,
   :math:`a' = \operatorname{clip}(\mu_{\bar\phi}(s') + \operatorname{clip}(\varepsilon, -c, c), \text{low},
   \text{high})`, :math:`\varepsilon \sim \mathcal N(0, \sigma'^2)` (:func:`smoothed_target_action`), so the
   target averages :math:`Q` over a small neighbourhood of actions instead of trusting a sharp peak.
   :math:`\sigma'` and :math:`c` are in units of the action box's half-range, as in the paper's code.

Each fix is a field, so that each can be switched off alone (all three off is DDPG with TD3's defaults).

>>> config = Config(seed=0, total_steps=600, learning_starts=300, eval_every=600,
...                 eval_episodes=2)
>>> result = train(config)
>>> result.env_steps, result.gradient_steps, len(result.diagnostics) > 0
(600, 320, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import torch

from rlcourse import ddpg
from rlcourse.offpolicy import Batch, run
from rlcourse.validation import check_coefficient

__all__ = ["Config", "PRESETS", "Result", "Agent", "train", "smoothed_target_action", "clipped_double_q_target"]


def smoothed_target_action(next_action, noise, noise_clip, low, high) -> torch.Tensor:
    r"""TD3's target action :math:`a' = \operatorname{clip}\big(\mu_{\bar\phi}(s') + \operatorname{clip}(\varepsilon,
    -c, c),\ \text{low}, \text{high}\big)`.

    ``next_action`` :math:`\mu_{\bar\phi}(s')` and ``noise`` :math:`\varepsilon` are ``(B, act_dim)``;
    ``noise_clip`` :math:`c`, ``low`` and ``high`` are floats or ``(act_dim,)``. Returns ``(B, act_dim)``.

    >>> noise = [[0.3], [-2.0], [0.1]]
    >>> smoothed_target_action([[0.9], [0.0], [-0.5]], noise, 0.5, -1.0, 1.0)
    tensor([[ 1.0000],
            [-0.5000],
            [-0.4000]])
    """
    next_action = torch.as_tensor(next_action, dtype=torch.float32)
    noise = torch.as_tensor(noise, dtype=torch.float32)
    c = torch.as_tensor(noise_clip, dtype=torch.float32)
    low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
    return torch.minimum(torch.maximum(next_action + torch.minimum(torch.maximum(noise, -c), c), low), high)


def clipped_double_q_target(rewards, next_q1, next_q2, terminated, gamma: float) -> torch.Tensor:
    r"""The clipped double-Q target :math:`y = r + \gamma\,(1 - d^\text{term}) \min(Q_{\bar\theta_1}(s', a'),
    Q_{\bar\theta_2}(s', a'))`, all ``(B,)``; a truncation bootstraps, only a termination zeroes the future.

    >>> q1, q2 = [10.0, 4.0], [6.0, 8.0]
    >>> clipped_double_q_target([1.0, 1.0], q1, q2, [False, True], gamma=0.5)
    tensor([4., 1.])
    """
    return ddpg.ddpg_target(rewards, torch.minimum(torch.as_tensor(next_q1, dtype=torch.float32),
                                                   torch.as_tensor(next_q2, dtype=torch.float32)),
                            terminated, gamma)


#: Hyperparameters per env (Pendulum-v1's are the defaults).
PRESETS = ddpg.PRESETS


@dataclass
class Config(ddpg.Config):
    """Hyperparameters of a TD3 run (DDPG's, :class:`rlcourse.ddpg.Config`, and the three fixes); every field is
    checked when made."""

    algo: ClassVar[str] = "td3"
    presets: ClassVar[dict[str, dict]] = PRESETS

    clipped_double_q: bool = True
    """Two critics, and targets from the smaller of their values; False keeps one critic, as DDPG."""
    policy_delay: int = 2
    """Critic steps per actor step (and per target-network step), :math:`d`; 1 is DDPG's."""
    target_noise: float = 0.2
    r"""Standard deviation :math:`\sigma'` of the target-policy smoothing noise, in units of the action box's
    half-range; 0 turns smoothing off."""
    target_noise_clip: float = 0.5
    r"""The smoothing noise is clipped to :math:`[-c, c]`, :math:`c` in units of the half-range."""

    def check(self):
        super().check()
        self.target_noise = check_coefficient("target_noise", self.target_noise)
        self.target_noise_clip = check_coefficient("target_noise_clip", self.target_noise_clip)


@dataclass
class Result(ddpg.Result):
    """What a run returns (:class:`~rlcourse.offpolicy.OffPolicyResult`): the trained deterministic actor and
    its history."""


class Agent(ddpg.Agent):
    """DDPG's agent (:class:`rlcourse.ddpg.Agent`) with TD3's target (:meth:`target`), critic count and delay."""

    def __init__(self, config: Config, obs_dim: int, act_dim: int, low, high):
        self.critics = 2 if config.clipped_double_q else 1
        self.policy_delay = config.policy_delay
        super().__init__(config, obs_dim, act_dim, low, high)
        self.half_range = self.actor.half_range
        self.bounds = torch.as_tensor(self.low), torch.as_tensor(self.high)

    def target(self, batch: Batch) -> torch.Tensor:
        """The critics' target ``(B,)``: at the smoothed target action, from the smaller target critic."""
        config = self.config
        next_action = self.actor_target(batch.next_obs)
        if config.target_noise > 0:
            noise = torch.randn(next_action.shape, generator=self.generator) * (config.target_noise * self.half_range)
            next_action = smoothed_target_action(next_action, noise, config.target_noise_clip * self.half_range,
                                                 *self.bounds)
        next_q = self.critic_target(batch.next_obs, next_action)  # (critics, B)
        if self.critics == 1:
            return ddpg.ddpg_target(batch.rewards, next_q[0], batch.terminated, config.gamma)
        return clipped_double_q_target(batch.rewards, next_q[0], next_q[1], batch.terminated, config.gamma)


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train a deterministic actor and its critics by TD3 (:func:`rlcourse.offpolicy.run`); ``callback(result)``
    after every burst of gradient steps and every evaluation."""
    return run(config, Agent, Result, callback)
