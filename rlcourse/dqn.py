r"""Deep Q-networks (Mnih et al., 2015), with Double DQN (van Hasselt et al., 2016).

A Q-network :math:`Q_\theta(s, a)` is trained towards the one-step targets of
Q-learning, computed with a slowly moving copy of itself, the target network
:math:`Q_{\bar\theta}`:

.. math::

    y = r + \gamma\, (1 - d^\text{term})\, Q_{\bar\theta}\big(s', a^*\big),

    a^* = \arg\max_{a'} Q_{\bar\theta}(s', a') \quad\text{(DQN)},

    a^* = \arg\max_{a'} Q_\theta(s', a') \quad\text{(Double DQN)}.

Repeat until solved or out of budget:

1. act :math:`\epsilon`-greedily in ``num_envs`` envs (:func:`rlcourse.exploration.epsilon_greedy_action`, with
   :math:`\epsilon` on the linear schedule :func:`rlcourse.exploration.linear_schedule`), with a NumPy
   snapshot of the network: no PyTorch call per step;
2. store each real transition :math:`(s, a, r, s', d^\text{term}, d^\text{trunc})` in the
   replay buffer (:class:`rlcourse.replay.ReplayBuffer`);
3. every ``train_every`` env steps, once ``learning_starts`` steps are stored, take
   ``gradient_steps`` Adam steps, each on a fresh uniform batch of ``batch_size``
   transitions, on the Huber loss (or the squared error) between :math:`Q_\theta(s, a)`
   and :math:`y` (:func:`dqn_loss`, with :func:`td_target` or :func:`double_q_target`),
   and every ``target_every`` gradient steps move the target network towards the online
   one (:func:`update_target`: a hard copy, or Polyak averaging);
4. evaluate the greedy policy by the protocol every ``eval_every`` env steps.

A termination (the pole fell) ends the return; a truncation (the time limit) does
not, so its target bootstraps from the final observation :math:`s'`.

>>> result = train(Config(seed=0, total_steps=2000, learning_starts=500))
>>> result.env_steps, result.gradient_steps > 0
(2000, True)
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from rlcourse.envs import discrete_actions, flat_observations, make_vec_env
from rlcourse.exploration import epsilon_greedy_action, linear_schedule
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.learner import LearnerResult, ReplayConfig
from rlcourse.nets import QNetwork
from rlcourse.replay import ReplayBuffer, VectorRecorder
from rlcourse.validation import check_unit_interval

__all__ = ["Config", "Result", "train", "td_target", "double_q_target", "update_target", "dqn_loss"]


# --- the maths, as small pure functions ---------------------------------------------------------------------


def td_target(rewards, next_values, terminated, truncated, gamma: float, bootstrap_truncation: bool = True):
    r"""The one-step target :math:`y = r + \gamma (1 - d^\text{term})\, v'`, all ``(B,)``.

    ``next_values`` is :math:`v' = \max_{a'} Q_{\bar\theta}(s', a')` (or the Double-DQN
    value, :func:`double_q_target`). A termination zeroes it: nothing follows the end of
    the episode. A truncation keeps it: the time limit stopped the episode, not the task,
    and the final observation :math:`s'` still has a future. ``bootstrap_truncation=False``
    treats a truncation as a termination: a mistake, kept as a switch so that the book
    can measure what it costs. Takes tensors or arrays; returns a float tensor.

    >>> td_target([1.0, 1.0, 1.0], [10.0, 10.0, 10.0], [False, True, False],
    ...           [False, False, True], 0.9)
    tensor([10.,  1., 10.])
    """
    rewards, next_values = torch.as_tensor(rewards, dtype=torch.float32), torch.as_tensor(next_values)
    ended = torch.as_tensor(terminated, dtype=torch.bool)
    if not bootstrap_truncation:
        ended = ended | torch.as_tensor(truncated, dtype=torch.bool)
    return rewards + gamma * torch.where(ended, 0.0, next_values.to(rewards.dtype))


def double_q_target(rewards, next_q_online, next_q_target, terminated, truncated, gamma: float,
                    bootstrap_truncation: bool = True):
    r"""The Double-DQN target: the online network picks the next action, the target network values it,

    .. math::

        a^* = \arg\max_{a'} Q_\theta(s', a'), \qquad
        y = r + \gamma\, (1 - d^\text{term})\, Q_{\bar\theta}(s', a^*).

    ``next_q_online`` and ``next_q_target`` are ``(B, A)``; the rest and the result ``(B,)``.
    Plain DQN takes :math:`\max_{a'} Q_{\bar\theta}(s', a')`: the same network picks and
    values, so its noise is picked for being high, and the max over-estimates.

    >>> # a* = 1: y = 3, not 5
    >>> double_q_target([0.0], [[1.0, 2.0]], [[5.0, 3.0]], [False], [False], 1.0)
    tensor([3.])
    """
    next_q_online, next_q_target = torch.as_tensor(next_q_online), torch.as_tensor(next_q_target)
    best = next_q_online.argmax(-1, keepdim=True)
    return td_target(rewards, next_q_target.gather(-1, best).squeeze(-1), terminated, truncated, gamma,
                     bootstrap_truncation)


@torch.no_grad()
def update_target(target: torch.nn.Module, online: torch.nn.Module, tau: float) -> None:
    r"""Move the target network's weights towards the online network's: :math:`\bar\theta \leftarrow (1 - \tau)
    \bar\theta + \tau \theta`. :math:`\tau = 1` is DQN's hard copy; a small :math:`\tau` is Polyak averaging.

    >>> a, b = torch.nn.Linear(1, 1), torch.nn.Linear(1, 1)
    >>> update_target(a, b, 1.0); bool(torch.equal(a.weight, b.weight))
    True
    """
    torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), tau)


# --- the learner ----------------------------------------------------------------------------------------------


@dataclass
class Config(ReplayConfig):
    """Hyperparameters of a DQN run (defaults: for CartPole-v1; the shared ones:
    :class:`~rlcourse.learner.LearnerConfig` and :class:`~rlcourse.learner.ReplayConfig`); every field is
    checked when the config is made."""

    algo: ClassVar[str] = "dqn"
    continuous_alternative: ClassVar[str | None] = "ppo"
    counts_from_zero: ClassVar[tuple[str, ...]] = ("seed", "learning_starts", "eps_decay_steps")

    env_id: str = "CartPole-v1"
    """The Gymnasium id (flat Box observations, Discrete actions)."""
    seed: int = 0
    """Seeds the network, the exploration, the replay sampling and the training envs."""
    lr: float = 2.3e-3
    hidden: tuple[int, ...] = (128, 128)
    """Hidden sizes of the Q-network (ReLU)."""
    max_grad_norm: float | None = 10.0
    total_steps: int = 50_000
    """Budget in env steps (all envs together), rounded up to whole steps of the ``num_envs`` envs."""
    eval_every: int = 2048
    """Evaluate the greedy policy every this many env steps."""
    num_envs: int = 4
    buffer_size: int = 50_000
    learning_starts: int = 1000
    """Env steps of pure exploration stored before the first gradient step."""
    batch_size: int = 64
    train_every: int = 128
    gradient_steps: int = 64
    tau: float = 1.0
    target_every: int = 64
    """Gradient steps between two target updates (with the defaults, once per burst)."""
    double_q: bool = True
    """Use Double DQN targets, in which the online network picks the next action and the target network values it."""
    huber: bool = True
    """Huber loss (quadratic within 1 of the target, linear beyond); False for the squared error."""
    eps_start: float = 1.0
    r"""Exploration :math:`\epsilon` at the first step."""
    eps_end: float = 0.05
    r"""Exploration :math:`\epsilon` at the end of the schedule and after it."""
    eps_decay_steps: int = 5_000
    r"""Env steps over which :math:`\epsilon` falls linearly from ``eps_start`` to ``eps_end`` (5,000: on the
    tuning seeds 100-105, the median env steps to solve fell from 22,528 with 10,000 to 16,384;
    ``benchmarks/RESULTS.md``)."""
    bootstrap_truncation: bool = True
    """Bootstrap from the final observation at a time limit; False treats the cut as a death (a mistake, kept to
    measure it)."""

    def check(self):
        super().check()
        for name in ("eps_start", "eps_end"):
            setattr(self, name, check_unit_interval(name, getattr(self, name)))


@dataclass
class Result(LearnerResult):
    """What a run returns: the trained Q-network (``network``, also called ``q_net``) and its history;
    ``episode_returns`` are with the exploration, and ``diagnostics`` has one row per burst of gradient steps,
    with ``env_steps``, ``epsilon``, and the ``loss`` and mean :math:`Q_\theta(s, a)` (``q_mean``) of the
    burst's last batch."""

    gradient_steps: int = 0
    """Gradient steps taken so far."""

    @property
    def q_net(self) -> QNetwork:
        """The trained Q-network, ``network``."""
        return self.network


def dqn_loss(q_net: QNetwork, target_net: QNetwork, obs, actions, rewards, next_obs, terminated, truncated,
             config: Config) -> tuple[torch.Tensor, torch.Tensor]:
    r"""DQN's loss on a batch: :math:`\frac1B \sum \ell\big(y - Q_\theta(s, a)\big)`, with the targets :math:`y`
    computed without gradient from the target network (:func:`double_q_target` or :func:`td_target`, as
    ``config.double_q`` says) and :math:`\ell` the Huber loss, or the squared error if ``config.huber`` is False.

    ``obs`` and ``next_obs`` are ``(B, obs_dim)``, the rest ``(B,)``. Returns the loss (a scalar
    with a gradient) and :math:`Q_\theta(s, a)` ``(B,)``.

    >>> q_net = QNetwork(2, 2)
    >>> batch = torch.zeros(3, 2), torch.zeros(3, dtype=torch.long), torch.ones(3)
    >>> ended = torch.ones(3, dtype=torch.bool)
    >>> cut = torch.zeros(3, dtype=torch.bool)
    >>> loss, q = dqn_loss(q_net, q_net, *batch, torch.zeros(3, 2), ended, cut,
    ...                    Config())
    >>> # terminated: the targets are the rewards, 1
    >>> q.shape, bool(loss.requires_grad)
    (torch.Size([3]), True)
    """
    with torch.no_grad():
        next_target = target_net(next_obs)  # (B, A)
        if config.double_q:
            y = double_q_target(rewards, q_net(next_obs), next_target, terminated, truncated, config.gamma,
                                config.bootstrap_truncation)
        else:
            y = td_target(rewards, next_target.max(-1).values, terminated, truncated, config.gamma,
                          config.bootstrap_truncation)
    q = q_net(obs).gather(-1, actions[:, None]).squeeze(-1)  # Q(s, a) of the actions taken
    loss_fn = torch.nn.functional.smooth_l1_loss if config.huber else torch.nn.functional.mse_loss
    return loss_fn(q, y), q


def train(config: Config, callback: Callable[[Result], None] | None = None) -> Result:
    """Train a Q-network by DQN; ``callback(result)`` is called after every burst of gradient steps and
    every evaluation."""
    start = time.perf_counter()
    envs = make_vec_env(config.env_id, config.num_envs, seed=config.seed)
    obs_dim = flat_observations(envs.single_observation_space, config.env_id, "DQN")
    n_actions = discrete_actions(envs.single_action_space, config.env_id, "DQN", "ppo")  # checked by Config already
    with torch.random.fork_rng(devices=[]):  # seed the initialization without touching the caller's RNG
        torch.manual_seed(config.seed)
        q_net = QNetwork(obs_dim, n_actions, config.hidden)
    target_net = copy.deepcopy(q_net).requires_grad_(False)
    optimizer = torch.optim.Adam(q_net.parameters(), lr=config.lr, fused=True)  # one kernel for all the weights
    buffer = ReplayBuffer(config.buffer_size, obs_dim)
    rng = np.random.default_rng(config.seed)  # exploration and replay sampling
    schedule = EvaluationSchedule(config, start)
    result = Result(q_net, config)
    N = config.num_envs
    obs, _ = envs.reset()
    recorder = VectorRecorder(buffer, N)
    actor = q_net.numpy_actor()
    next_train = max(config.learning_starts, config.batch_size)

    while result.env_steps < config.total_steps:
        # 1. Act epsilon-greedily with the NumPy snapshot.
        epsilon = linear_schedule(result.env_steps, config.eps_start, config.eps_end, config.eps_decay_steps)
        actions = epsilon_greedy_action(actor.logits(obs), epsilon, rng)
        next_obs, rewards, terminated, truncated, _ = envs.step(actions)
        result.env_steps += N

        # 2. Store the real transitions (not the autoreset steps), and the episode statistics.
        recorder.record(result, obs, actions, rewards, next_obs, terminated, truncated)
        obs = next_obs

        # 3. A burst of gradient steps, on batches drawn all at once and converted to tensors once.
        if result.env_steps >= next_train and len(buffer) >= config.batch_size:
            next_train += config.train_every
            K, B = config.gradient_steps, config.batch_size
            batch = buffer.sample(B, rng, batches=K)
            b_obs, b_next = torch.from_numpy(batch.obs), torch.from_numpy(batch.next_obs)  # (K * B, obs_dim)
            b_actions, b_rewards = torch.from_numpy(batch.actions), torch.from_numpy(batch.rewards)
            b_term, b_trunc = torch.from_numpy(batch.terminated), torch.from_numpy(batch.truncated)
            for k in range(K):
                mb = slice(k * B, (k + 1) * B)
                loss, q = dqn_loss(q_net, target_net, b_obs[mb], b_actions[mb], b_rewards[mb], b_next[mb],
                                   b_term[mb], b_trunc[mb], config)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if config.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(q_net.parameters(), config.max_grad_norm, foreach=True)
                optimizer.step()
                result.gradient_steps += 1
                if result.gradient_steps % config.target_every == 0:
                    update_target(target_net, q_net, config.tau)
            actor = q_net.numpy_actor()
            result.diagnostics.append({"env_steps": result.env_steps, "epsilon": epsilon,  # the burst's last batch
                                       "loss": loss.item(), "q_mean": q.detach().mean().item()})
            if callback is not None:
                callback(result)

        # 4. Evaluate the greedy policy by the protocol.
        last = result.env_steps >= config.total_steps
        if schedule.due(result.env_steps, last) and schedule.after(result, lambda: actor.mode, result.env_steps,
                                                                   last, callback):
            break

    schedule.close(result, envs)
    return result
