r"""What the two actor-critic learners, A2C (:mod:`rlcourse.a2c`) and PPO (:mod:`rlcourse.ppo`), share.

Both configure the same fields (:class:`ActorCriticConfig`), build the same
:class:`~rlcourse.nets.ActorCritic` from their config (:func:`make_agent`), report
the critic's fit the same way (:func:`explained_variance`) and return the same
:class:`Result`; they differ only in their update, which each module writes out
top to bottom.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch

from rlcourse.envs import action_kind, flat_observations
from rlcourse.learner import LearnerConfig, LearnerResult
from rlcourse.nets import ActorCritic
from rlcourse.validation import check_coefficient, check_finite, check_unit_interval

__all__ = ["ActorCriticConfig", "make_agent", "explained_variance", "Result"]


@dataclass
class ActorCriticConfig(LearnerConfig):
    """The fields A2C's and PPO's configs share, beyond every learner's (:class:`~rlcourse.learner.LearnerConfig`):
    the vector of envs, GAE, the loss's weights and the network's options."""

    discrete_only: ClassVar[bool] = False

    env_id: str = "CartPole-v1"
    """The Gymnasium id (flat Box observations, Discrete or Box actions)."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden sizes of the actor and of the critic."""
    eval_every: int = 2048
    """Evaluate every this many env steps, rounded up to whole rollouts (the protocol asks for at most 8192)."""
    stop_when_solved: bool = True
    """Stop at the first evaluation that reaches the env's threshold."""
    num_envs: int = 8
    """Envs stepped side by side, :math:`N`."""
    num_steps: int = 32
    """Steps per env per rollout, :math:`T`; a rollout holds :math:`N T` samples."""
    gae_lambda: float = 0.95
    r"""GAE's :math:`\lambda`."""
    vf_coef: float = 0.5
    """Weight :math:`c_1` of the value loss."""
    ent_coef: float = 0.0
    """Weight :math:`c_2` of the entropy bonus."""
    normalize_advantages: bool = False
    """Standardize the advantages of each batch."""
    orthogonal_init: bool = True
    """Orthogonal initialization of both networks."""
    normalize_obs: bool = False
    """Standardize observations with running statistics (saved with the agent)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of a Gaussian policy (continuous actions)."""

    def check(self):
        self.gae_lambda = check_unit_interval("gae_lambda", self.gae_lambda)
        self.vf_coef = check_coefficient("vf_coef", self.vf_coef)
        self.ent_coef = check_coefficient("ent_coef", self.ent_coef)
        self.log_std_init = check_finite("log_std_init", self.log_std_init)


def make_agent(config, obs_space: gym.Space, action_space: gym.Space) -> ActorCritic:
    """The actor-critic a config (A2C's or PPO's) asks for, initialized from ``config.seed`` without touching the
    global RNG."""
    algo = config.algo.upper()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        return ActorCritic(flat_observations(obs_space, config.env_id, algo),
                           **action_kind(action_space, config.env_id, algo), hidden=config.hidden,
                           orthogonal_init=config.orthogonal_init, normalize_obs=config.normalize_obs,
                           log_std_init=config.log_std_init, gsde=getattr(config, "gsde", False))


def explained_variance(predicted: np.ndarray, target: np.ndarray) -> float:
    r""":math:`1 - \operatorname{Var}[y - \hat y] / \operatorname{Var}[y]`: 1 for a perfect critic, 0 for a constant one.

    >>> explained_variance(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]))
    1.0
    """
    var = np.var(target)
    return float("nan") if var == 0 else float(1 - np.var(target - predicted) / var)


@dataclass
class Result(LearnerResult):
    """What a run returns: the trained agent (``network``, also called ``agent``) and its history;
    ``diagnostics`` has one row per update, with ``env_steps``, ``approx_kl`` and ``clipfrac`` (PPO),
    ``explained_variance``, losses and ``entropy``. ``solved`` stays True once an evaluation has reached the
    env's threshold."""

    @property
    def agent(self) -> ActorCritic:
        """The trained actor-critic, ``network``."""
        return self.network
