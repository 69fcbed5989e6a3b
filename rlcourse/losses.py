r"""Policy-gradient losses.

Minimizing a loss with gradient descent is how PyTorch improves a network, so
each objective we want to *maximize* is returned here with its sign flipped.
The book's convention: PPO's clipped surrogate :math:`L^\text{clip}` is an
*objective*, to be maximized; the critic's :math:`L^V` and everything this module
returns are *losses*, to be minimized (:func:`rlcourse.losses.ppo_clip_loss` returns
:math:`-L^\text{clip}`).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from rlcourse.errors import ConfigError
from rlcourse.validation import check_positive_finite

__all__ = ["reinforce_loss", "ppo_clip_loss", "value_loss", "ClipDiagnostics"]


def reinforce_loss(log_probs: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    r"""The REINFORCE loss :math:`L(\phi) = -\sum_t \log \pi_\phi(a_t \mid s_t)\, R_t`.

    Its gradient is minus the policy-gradient estimate
    :math:`\sum_t R_t \nabla_\phi \log \pi_\phi(a_t \mid s_t)`, so a descent
    step on :math:`L` is an ascent step on the expected return. The returns
    are weights, not functions of :math:`\phi`: no gradient flows into them.

    Args:
        log_probs: :math:`\log \pi_\phi(a_t \mid s_t)`, shape ``(T,)``.
        returns: :math:`R_t` (often normalized), shape ``(T,)``.

    >>> log_probs = torch.log(torch.tensor([0.5, 0.25]))
    >>> reinforce_loss(log_probs, torch.tensor([1.0, 2.0]))
    tensor(3.4657)
    """
    if log_probs.shape != returns.shape:
        raise ConfigError(f"log_probs {tuple(log_probs.shape)} and returns {tuple(returns.shape)} must have the "
                          "same shape")
    return -(log_probs * returns.detach()).sum()


class ClipDiagnostics(NamedTuple):
    """What the PPO policy loss reports besides its value (plain floats)."""

    approx_kl: float
    r"""Estimate of :math:`\mathrm{KL}(\pi_\text{old} \,\|\, \pi_\phi)`: the mean of :math:`(r - 1) - \log r`."""
    clipfrac: float
    r"""Share of samples whose ratio lies outside :math:`[1-\epsilon, 1+\epsilon]`."""


def ppo_clip_loss(log_probs: torch.Tensor, old_log_probs: torch.Tensor, advantages: torch.Tensor,
                  clip_eps: float) -> tuple[torch.Tensor, ClipDiagnostics]:
    r"""PPO's clipped surrogate loss :math:`-L^\text{clip}` (Schulman et al., 2017), with its diagnostics.

    With the probability ratio :math:`r_t(\phi) = \exp(\log\pi_\phi(a_t \mid s_t) - \log\pi_{\phi_\text{old}}(a_t \mid s_t))`,
    the clipped surrogate *objective* (to be maximized) is

    .. math::

        L^\text{clip}(\phi) = \frac{1}{B} \sum_t \min\big(r_t A_t,\;
        \operatorname{clip}(r_t, 1-\epsilon, 1+\epsilon)\, A_t\big),

    and this function returns the loss :math:`-L^\text{clip}(\phi)`.

    The minimum makes the objective a pessimistic bound on :math:`\frac1B\sum_t r_t A_t`:
    once the ratio has moved past the clip in the direction the advantage favours,
    the sample's gradient vanishes; in the unfavoured direction it is the
    importance-weighted :math:`r_t A_t \nabla_\phi \log\pi_\phi(a_t \mid s_t)`.
    Nothing stops a ratio from leaving :math:`[1-\epsilon, 1+\epsilon]`; the clip
    only removes the incentive to push it further, and ``clipfrac`` reports how
    many samples are outside.

    Args:
        log_probs: :math:`\log\pi_\phi(a_t \mid s_t)` under the current parameters, ``(B,)``.
        old_log_probs: the same under the policy that collected the data, ``(B,)`` (no gradient).
        advantages: :math:`A_t`, ``(B,)`` (no gradient).
        clip_eps: :math:`\epsilon > 0`.

    >>> loss, diag = ppo_clip_loss(torch.log(torch.tensor([0.6, 0.3])),
    ...                            torch.log(torch.tensor([0.5, 0.5])),
    ...                            torch.tensor([1.0, -1.0]), clip_eps=0.1)
    >>> # ratios 1.2 (clipped to 1.1) and 0.6 (clipped to 0.9)
    >>> round(loss.item(), 4), diag.clipfrac
    (-0.1, 1.0)
    """
    clip_eps = check_positive_finite("clip_eps", clip_eps)
    log_ratio = log_probs - old_log_probs.detach()
    ratio = log_ratio.exp()
    advantages = advantages.detach()
    surrogate = torch.min(ratio * advantages, ratio.clamp(1 - clip_eps, 1 + clip_eps) * advantages)
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean().item()
        clipfrac = ((ratio - 1).abs() > clip_eps).float().mean().item()
    return -surrogate.mean(), ClipDiagnostics(approx_kl, clipfrac)


def value_loss(values: torch.Tensor, returns: torch.Tensor, old_values: torch.Tensor | None = None,
               clip_eps: float | None = None) -> torch.Tensor:
    r"""Regression loss of the critic, :math:`L^V(\theta) = \frac{1}{2B}\sum_t (V_\theta(s_t) - \hat R_t)^2`, optionally clipped.

    A mean over the batch, not a sum. With ``clip_eps`` and ``old_values`` (PPO's
    value clipping), a sample stops rewarding a move of its value once the value has
    moved more than :math:`\epsilon` from the old one towards the target (it is not
    forbidden to move further):
    :math:`\frac{1}{2B}\sum_t\max\big((V - \hat R)^2, (V_\text{old} + \operatorname{clip}(V - V_\text{old}, -\epsilon, \epsilon) - \hat R)^2\big)`.

    Args:
        values: :math:`V_\theta(s_t)`, ``(B,)``.
        returns: the targets :math:`\hat R_t`, ``(B,)`` (no gradient).
        old_values: :math:`V_\text{old}(s_t)` from the rollout, ``(B,)``; needed with ``clip_eps``.
        clip_eps: :math:`\epsilon`, or None for no clipping.

    >>> value_loss(torch.tensor([1.0, 2.0]), torch.tensor([0.0, 0.0]))
    tensor(1.2500)
    """
    returns = returns.detach()
    unclipped = (values - returns) ** 2
    if clip_eps is None:
        return 0.5 * unclipped.mean()
    if old_values is None:
        raise ConfigError("value clipping needs old_values")
    old_values = old_values.detach()
    clipped = (old_values + (values - old_values).clamp(-clip_eps, clip_eps) - returns) ** 2
    return 0.5 * torch.max(unclipped, clipped).mean()
