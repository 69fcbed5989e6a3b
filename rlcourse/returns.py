r"""Returns: what the agent is trying to maximize.

The discounted return from step :math:`t` of an episode that ends after
step :math:`T-1` is

.. math::

    R_t = \sum_{k=t}^{T-1} \gamma^{k-t} r_k = r_t + \gamma R_{t+1}, \qquad R_T = 0,

computed backwards in one pass. :math:`\gamma \in [0, 1]` can be read as the
probability that the episode survives one more step.
"""

from __future__ import annotations

import numpy as np

from rlcourse.errors import ConfigError

__all__ = ["discounted_returns", "normalize", "check_gamma"]


def check_gamma(gamma: float) -> float:
    """Return ``gamma`` as a float, or raise :class:`ConfigError` if it is outside [0, 1]."""
    gamma = float(gamma)
    if not 0.0 <= gamma <= 1.0:
        raise ConfigError(f"gamma must be in [0, 1], got {gamma}")
    return gamma


def discounted_returns(rewards, gamma: float) -> np.ndarray:
    r"""Discounted returns :math:`R_t = r_t + \gamma R_{t+1}` of one episode.

    Args:
        rewards: :math:`r_0, \dots, r_{T-1}`, shape ``(T,)``, or ``(T, N)`` for
            ``N`` episodes of the same length side by side.
        gamma: the discount :math:`\gamma \in [0, 1]`.

    Returns:
        :math:`R_0, \dots, R_{T-1}` as float64, the shape of ``rewards``. The
        episode is taken to end after its last reward (:math:`R_T = 0`).

    >>> discounted_returns([1.0, 1.0, 1.0], gamma=0.5)
    array([1.75, 1.5 , 1.  ])
    >>> discounted_returns([0.0, 0.0, 1.0], gamma=0.9)
    array([0.81, 0.9 , 1.  ])
    """
    gamma = check_gamma(gamma)
    rewards = np.asarray(rewards, dtype=np.float64)
    if rewards.ndim not in (1, 2):
        raise ConfigError(f"rewards must have shape (T,) or (T, N), got {rewards.shape}")
    returns = np.empty_like(rewards)
    running = np.zeros(rewards.shape[1:])
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def normalize(x, eps: float = 1e-8) -> np.ndarray:
    r"""Shift and scale ``x`` to mean 0 and standard deviation 1: :math:`(x - \bar x) / (\sigma_x + \epsilon)`.

    >>> normalize([1.0, 2.0, 3.0]).round(4)
    array([-1.2247,  0.    ,  1.2247])
    """
    x = np.asarray(x, dtype=np.float64)
    return (x - x.mean()) / (x.std() + eps)
