r"""Policy-gradient losses.

Minimizing a loss with gradient descent is how PyTorch improves a network, so
each objective we want to *maximize* is written here with its sign flipped.
"""

from __future__ import annotations

import torch

__all__ = ["reinforce_loss"]


def reinforce_loss(log_probs: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    r"""The REINFORCE loss :math:`L(\phi) = -\sum_t \log \pi_\phi(a_t \mid s_t)\, R_t`.

    Its gradient is minus the policy-gradient estimate
    :math:`\sum_t R_t \nabla_\phi \log \pi_\phi(a_t \mid s_t)`, so a descent
    step on :math:`L` is an ascent step on the expected return. The returns
    are weights, not functions of :math:`\phi`: no gradient flows into them.

    Args:
        log_probs: :math:`\log \pi_\phi(a_t \mid s_t)`, shape ``(T,)``.
        returns: :math:`R_t` (often normalized), shape ``(T,)``.

    >>> reinforce_loss(torch.log(torch.tensor([0.5, 0.25])), torch.tensor([1.0, 2.0]))
    tensor(3.4657)
    """
    if log_probs.shape != returns.shape:
        raise ValueError(f"log_probs {tuple(log_probs.shape)} and returns {tuple(returns.shape)} must have the same shape")
    return -(log_probs * returns.detach()).sum()
