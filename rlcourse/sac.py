r"""Soft actor-critic, SAC (Haarnoja et al., 2018a, 2018b): off-policy actor-critic for maximum entropy.

SAC maximises the return plus the policy's entropy, weighted by a temperature :math:`\alpha`,
:math:`J(\pi) = \sum_t \mathbb E\big[r_t + \alpha\, \mathcal H(\pi(\cdot \mid s_t))\big]`. Its pieces:

* **A squashed Gaussian actor** (:class:`rlcourse.nets.SquashedGaussianActor`): :math:`u \sim
  \mathcal N(\mu_\phi(s), \sigma_\phi(s)^2)`, :math:`a = c + h \tanh(u)`, sampled by the reparameterization
  trick (:func:`squashed_sample`) so that the actor's loss has a gradient through :math:`a`; its
  log-probability carries the change-of-variables term of the tanh (:func:`squashed_log_prob`).
* **Two critics and the soft Bellman backup** (:class:`rlcourse.nets.QCritics`): with :math:`a' \sim
  \pi_\phi(\cdot \mid s')` and target copies :math:`Q_{\bar\theta_i}` (Polyak-averaged),
  :math:`y = r + \gamma (1 - d^\text{term}) \big(\min_i Q_{\bar\theta_i}(s', a') - \alpha \log \pi_\phi(a' \mid
  s')\big)` (:func:`soft_q_target`), and :math:`L(\theta) = \sum_i \frac1B \sum (Q_{\theta_i}(s, a) - y)^2`.
* **The actor's loss**: :math:`L(\phi) = \frac1B \sum \big(\alpha \log \pi_\phi(\tilde a \mid s) - \min_i
  Q_{\theta_i}(s, \tilde a)\big)`, :math:`\tilde a` reparameterized.
* **Automatic temperature** (``alpha=None``): :math:`\log\alpha` descends :func:`temperature_loss`, which raises
  :math:`\alpha` while the policy's entropy is below the target :math:`\bar{\mathcal H}` (``target_entropy``,
  by default :math:`-\dim \mathcal A`) and lowers it above.

The log-probabilities SAC uses are those of the tanh's output :math:`\tanh(u) \in (-1, 1)^d`, without the
constant :math:`-\sum_i \log h_i` of the rescaling to the env's bounds (as Stable-Baselines3 and Spinning Up):
the gradients do not see it, and the default target entropy :math:`-d` is meant for that scale. The loop
around the update is :func:`rlcourse.offpolicy.run`'s; it explores by sampling the actor.

>>> config = Config(seed=0, total_steps=600, learning_starts=300, eval_every=600,
...                 eval_episodes=2)
>>> result = train(config)
>>> result.env_steps, sorted(result.diagnostics[-1])  # doctest: +NORMALIZE_WHITESPACE
(600, ['actor_loss', 'alpha', 'critic_loss', 'entropy', 'env_steps', 'q_mean'])
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch.nn.functional import softplus

from rlcourse.ddpg import ddpg_target
from rlcourse.nets import QCritics, SquashedGaussianActor
from rlcourse.offpolicy import Batch, OffPolicyConfig, OffPolicyResult, gradient_step, polyak, run
from rlcourse.validation import check_finite, check_positive_finite

__all__ = ["Config", "PRESETS", "Result", "Agent", "train", "squashed_log_prob", "squashed_sample", "soft_q_target",
           "temperature_loss"]

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def squashed_log_prob(u, mean, log_std, scale=None) -> torch.Tensor:
    r"""The log-density of a tanh-squashed Gaussian action, ``(B,)``.

    With :math:`u \sim \mathcal N(\mu, \operatorname{diag}\sigma^2)` and :math:`a = \tanh(u)` (times the
    half-range ``scale`` :math:`h` if given), the change of variables divides the density by
    :math:`|\det \partial a / \partial u| = \prod_i h_i (1 - \tanh(u_i)^2)`:

    .. math::

        \log \pi(a \mid s) &= \sum_i \Big[\log \mathcal N(u_i; \mu_i, \sigma_i)
            - \log\big(1 - \tanh(u_i)^2\big)\Big] \\
        &\quad \Big(- \sum_i \log h_i \text{ with a scale}\Big),

    with the stable form :math:`\log(1 - \tanh(u)^2) = 2(\log 2 - u - \operatorname{softplus}(-2u))`, which
    stays finite where :math:`\tanh(u)` rounds to :math:`\pm 1`.

    Args:
        u: the pre-tanh sample, ``(B, act_dim)``.
        mean, log_std: :math:`\mu` and :math:`\log\sigma`, ``(B, act_dim)``.
        scale: the half-range :math:`h` of the action box, a float or ``(act_dim,)``; None for the density of
            :math:`\tanh(u)` itself, in :math:`(-1, 1)^d` (what SAC uses).

    >>> # at u = 0 the tanh does not stretch: the Gaussian's density at its
    >>> # mean, log(1/sqrt(2 pi))
    >>> squashed_log_prob(torch.zeros(1, 1), torch.zeros(1, 1), torch.zeros(1, 1))
    tensor([-0.9189])
    """
    u, mean = torch.as_tensor(u, dtype=torch.float32), torch.as_tensor(mean, dtype=torch.float32)
    log_std = torch.as_tensor(log_std, dtype=torch.float32)
    gaussian = -0.5 * ((u - mean) / log_std.exp()).square() - log_std - _LOG_SQRT_2PI
    log_det = 2.0 * (math.log(2.0) - u - softplus(-2.0 * u))  # log(1 - tanh(u)^2)
    log_prob = (gaussian - log_det).sum(-1)
    if scale is not None:
        log_prob = log_prob - torch.log(torch.as_tensor(scale, dtype=torch.float32)).expand(u.shape[-1]).sum()
    return log_prob


def squashed_sample(mean: torch.Tensor, log_std: torch.Tensor, center, half_range,
                    generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    r"""A reparameterized draw :math:`a = c + h \tanh(\mu + \sigma \varepsilon)`, :math:`\varepsilon \sim
    \mathcal N(0, I)`, with its log-probability (:func:`squashed_log_prob`, without the rescaling's constant):
    ``mean``, ``log_std`` ``(B, act_dim)`` -> ``a`` ``(B, act_dim)``, ``log_prob`` ``(B,)``. The action is a
    differentiable function of :math:`\mu` and :math:`\sigma`.

    >>> mean, log_std = torch.zeros(4, 1), torch.full((4, 1), -30.0)
    >>> a, log_prob = squashed_sample(mean, log_std, 0.0, 2.0)
    >>> # sigma ~ 0: the action is c + h tanh(mu) = 0
    >>> a.abs().max().item() < 1e-6, log_prob.shape
    (True, torch.Size([4]))
    """
    u = mean + log_std.exp() * torch.randn(mean.shape, generator=generator)
    return center + half_range * torch.tanh(u), squashed_log_prob(u, mean, log_std)


def soft_q_target(rewards, next_q1, next_q2, next_log_prob, terminated, gamma: float, alpha) -> torch.Tensor:
    r"""The soft Bellman target :math:`y = r + \gamma (1 - d^\text{term}) \big(\min(Q_{\bar\theta_1}(s', a'),
    Q_{\bar\theta_2}(s', a')) - \alpha \log\pi_\phi(a' \mid s')\big)`, :math:`a' \sim \pi_\phi(\cdot \mid s')`;
    all ``(B,)``. The entropy bonus is part of the next state's soft value, so it goes with it: zeroed at a
    termination, kept at a truncation.

    >>> soft_q_target([1.0, 1.0], [3.0, 3.0], [5.0, 5.0], [-2.0, -2.0], [False, True],
    ...               gamma=0.5, alpha=0.5)
    tensor([3., 1.])
    """
    next_q1, next_q2, next_log_prob = (torch.as_tensor(x, dtype=torch.float32) for x in (next_q1, next_q2,
                                                                                          next_log_prob))
    soft_value = torch.minimum(next_q1, next_q2) - torch.as_tensor(alpha, dtype=torch.float32) * next_log_prob
    return ddpg_target(rewards, soft_value, terminated, gamma)


def temperature_loss(log_alpha: torch.Tensor, log_prob: torch.Tensor, target_entropy: float) -> torch.Tensor:
    r"""The temperature's loss :math:`J(\alpha) = -\frac1B \sum \log\alpha \,\big(\log\pi(a \mid s) +
    \bar{\mathcal H}\big)`, the log-probabilities held constant.

    Its gradient in :math:`\log\alpha` is :math:`\hat{\mathcal H} - \bar{\mathcal H}`, with
    :math:`\hat{\mathcal H} = -\frac1B\sum\log\pi` the batch's entropy estimate: a descent step raises
    :math:`\alpha` when the entropy is below the target (more weight on entropy) and lowers it above.

    >>> log_alpha = torch.zeros((), requires_grad=True)
    >>> # entropy estimate -mean(log_prob) = -1, below the target 0
    >>> log_prob = torch.tensor([0.5, 1.5])
    >>> temperature_loss(log_alpha, log_prob, target_entropy=0.0).backward()
    >>> log_alpha.grad  # negative: a descent step raises alpha
    tensor(-1.)
    """
    return -(log_alpha * (log_prob + target_entropy).detach()).mean()


#: Hyperparameters per env (Pendulum-v1's are the defaults). MountainCarContinuous-v0's are the RL Zoo's without
#: its gSDE exploration, and do not solve it: the one seed tried never reached the flag in 50,000 env steps
#: (``benchmarks/RESULTS.md``, section ``offpolicy_seeds``).
PRESETS = {
    "Pendulum-v1": dict(total_steps=20_000),
    "MountainCarContinuous-v0": dict(total_steps=50_000, gamma=0.9999, tau=0.01, lr=3e-4, buffer_size=50_000,
                                     learning_starts=0, batch_size=512, train_every=32, gradient_steps=32,
                                     alpha=0.1),
}


@dataclass
class Config(OffPolicyConfig):
    """Hyperparameters of a SAC run (defaults: tuned for Pendulum-v1; the shared ones:
    :class:`~rlcourse.offpolicy.OffPolicyConfig`); every field is checked when made."""

    algo: ClassVar[str] = "sac"
    presets: ClassVar[dict[str, dict]] = PRESETS

    alpha: float | None = None
    r"""A fixed temperature :math:`\alpha > 0`; None tunes it automatically towards ``target_entropy``."""
    target_entropy: float | None = None
    r"""The target entropy :math:`\bar{\mathcal H}` of automatic tuning; None for :math:`-\dim\mathcal A`."""
    init_alpha: float = 1.0
    r"""The temperature :math:`\alpha` at the start of automatic tuning."""

    def check(self):
        super().check()
        if self.alpha is not None:
            self.alpha = check_positive_finite("alpha", self.alpha)
        if self.target_entropy is not None:
            self.target_entropy = check_finite("target_entropy", self.target_entropy)
        self.init_alpha = check_positive_finite("init_alpha", self.init_alpha)


@dataclass
class Result(OffPolicyResult):
    """What a run returns (:class:`~rlcourse.offpolicy.OffPolicyResult`): the trained squashed Gaussian actor and
    its history; its ``diagnostics`` add ``alpha`` and ``entropy`` (:math:`-\\frac1B\\sum\\log\\pi`)."""


class Agent:
    """SAC's networks, optimizers and gradient step."""

    def __init__(self, config: Config, obs_dim: int, act_dim: int, low, high):
        self.config = config
        self.actor = SquashedGaussianActor(obs_dim, act_dim, config.hidden, low, high)
        self.critic = QCritics(obs_dim, act_dim, config.hidden, critics=2)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params, self.critic_params = list(self.actor.parameters()), list(self.critic.parameters())
        self.actor_optimizer = torch.optim.Adam(self.actor_params, lr=config.lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critic_params, lr=config.lr, fused=True)
        self.auto_alpha = config.alpha is None
        self.target_entropy = -float(act_dim) if config.target_entropy is None else config.target_entropy
        self.log_alpha = torch.tensor(math.log(config.init_alpha if self.auto_alpha else config.alpha),
                                      requires_grad=self.auto_alpha)
        if self.auto_alpha:
            self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.lr, fused=True)
        self.generator = torch.Generator().manual_seed(config.seed)  # the reparameterized draws
        self.refresh()

    def refresh(self) -> None:
        """Take a new NumPy snapshot of the actor (after a burst of gradient steps)."""
        self.snapshot = self.actor.numpy_actor()
        self.mode = self.snapshot.mode

    def explore(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        r"""A draw from the policy, :math:`a = c + h \tanh(u)`, ``(N, act_dim)``, from the NumPy snapshot."""
        return self.snapshot.sample(obs, rng)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterized action ``(B, act_dim)`` and its log-probability ``(B,)`` at ``obs``."""
        return squashed_sample(*self.actor(obs), self.actor.center, self.actor.half_range, self.generator)

    def target(self, batch: Batch, alpha: torch.Tensor, next_action: torch.Tensor | None = None,
               next_log_prob: torch.Tensor | None = None) -> torch.Tensor:
        r"""The critics' soft target ``(B,)`` (:func:`soft_q_target`) at a draw :math:`a' \sim \pi_\phi(\cdot \mid
        s')` and its log-probability (a fresh one unless given); call it without gradient."""
        if next_action is None:
            next_action, next_log_prob = self.sample(batch.next_obs)
        next_q = self.critic_target(batch.next_obs, next_action)  # (2, B)
        return soft_q_target(batch.rewards, next_q[0], next_q[1], next_log_prob, batch.terminated, self.config.gamma,
                             alpha)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One step for the critics, the actor and (if automatic) the temperature, then a Polyak step of the
        target critics. Returns the diagnostics (tensors)."""
        config, B = self.config, len(batch.rewards)
        alpha = self.log_alpha.detach().exp()
        # One pass of the actor over s and s' together: a ~ pi(.|s) for its own loss, a' ~ pi(.|s') for the target.
        actions, log_probs = self.sample(torch.cat([batch.obs, batch.next_obs]))
        action, log_prob = actions[:B], log_probs[:B]
        with torch.no_grad():
            y = self.target(batch, alpha, actions[B:], log_probs[B:])
        q = self.critic(batch.obs, batch.actions)  # (2, B)
        critic_loss = (q - y).square().mean(1).sum()
        gradient_step(self.critic_optimizer, critic_loss, self.critic_params, config.max_grad_norm)

        actor_loss = (alpha * log_prob - self.critic(batch.obs, action).min(0).values).mean()
        gradient_step(self.actor_optimizer, actor_loss, self.actor_params, config.max_grad_norm)
        if self.auto_alpha:
            gradient_step(self.alpha_optimizer, temperature_loss(self.log_alpha, log_prob, self.target_entropy),
                          [self.log_alpha], None)
        polyak(self.critic_target, self.critic, config.tau)
        return {"q_mean": q[0].detach().mean(), "critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                "alpha": alpha, "entropy": -log_prob.detach().mean()}


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train a squashed Gaussian actor and two critics by SAC (:func:`rlcourse.offpolicy.run`);
    ``callback(result)`` after every burst of gradient steps and every evaluation."""
    return run(config, Agent, Result, callback)
