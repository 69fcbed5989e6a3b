r"""What DDPG, TD3 and SAC share: the off-policy actor-critic's config, its training loop, and its small steps.

The three learners (:mod:`rlcourse.ddpg`, :mod:`rlcourse.td3`, :mod:`rlcourse.sac`)
differ only in their networks and in one gradient step (their ``Agent.update``);
the loop around it is one, written here once:

1. act in ``num_envs`` envs: uniformly at random in the action box for the first
   ``learning_starts`` env steps, then with the agent's exploration
   (``agent.explore``: a NumPy snapshot of the actor, no PyTorch call per step);
2. store each real transition :math:`(s, a, r, s', d^\text{term}, d^\text{trunc})` in the replay buffer
   (:class:`rlcourse.replay.ReplayBuffer`, continuous actions);
3. every ``train_every`` env steps, once ``learning_starts`` steps are stored, take ``gradient_steps``
   gradient steps (``agent.update``), each on a fresh uniform batch of ``batch_size``: the batches of a burst
   are drawn in one call and converted to tensors once; then refresh the actor's snapshot
   (``agent.refresh``) and record the burst's last diagnostics;
4. evaluate the deterministic action (:meth:`~rlcourse.nets.NumpyTanhActor.mode`) by the protocol every
   ``eval_every`` env steps (:class:`rlcourse.evaluation.EvaluationSchedule`).

A termination ends the return; a truncation (Pendulum's time limit, its only
end) does not: every target bootstraps from :math:`s'` unless :math:`d^\text{term}`.
With ``train_every == gradient_steps`` there is one gradient step per env step, as in
the papers, in bursts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from rlcourse.envs import continuous_actions, flat_observations, make_vec_env
from rlcourse.evaluation import EvaluationSchedule
from rlcourse.learner import LearnerResult, ReplayConfig
from rlcourse.replay import ReplayBuffer, VectorRecorder

__all__ = ["OffPolicyConfig", "OffPolicyResult", "Batch", "polyak", "gradient_step", "burst", "run"]


@dataclass
class OffPolicyConfig(ReplayConfig):
    """The fields DDPG, TD3 and SAC share (defaults: tuned for Pendulum-v1; the replay fields:
    :class:`~rlcourse.learner.ReplayConfig`)."""

    discrete_only: ClassVar[bool] = False
    continuous_only: ClassVar[bool] = True

    env_id: str = "Pendulum-v1"
    lr: float = 1e-3
    r"""Adam's learning rate :math:`\alpha` for the actor and the critics."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the actor and of each critic."""
    max_grad_norm: float | None = None
    """Clip each network's gradient norm to this before its Adam step (None for no clipping, the papers')."""
    total_steps: int = 20_000
    eval_every: int = 1000
    """Evaluate the deterministic action every this many env steps."""
    learning_starts: int = 1000
    """Env steps of uniformly random actions stored before the first gradient step."""
    gradient_steps: int = 64
    """Gradient steps per burst (each on a fresh batch); as many as ``train_every``: one per env step."""
    tau: float = 0.005
    r"""Polyak averaging of the target networks, :math:`\bar\theta \leftarrow (1 - \tau)\bar\theta + \tau\theta`,
    after each gradient step (each actor step, with a policy delay)."""


@dataclass
class OffPolicyResult(LearnerResult):
    """What a run returns: the trained actor (``network``, also ``actor``) and its history; ``diagnostics`` has
    one row per burst of gradient steps, with ``env_steps`` and the numbers of the burst's last step
    (``q_mean``, the mean :math:`Q_{\\theta_1}(s, a)` of its batch, ``critic_loss``, ``actor_loss``, ...)."""

    gradient_steps: int = 0
    """Gradient steps taken so far (critic steps)."""

    @property
    def actor(self) -> torch.nn.Module:
        """The trained actor, ``network``."""
        return self.network


@dataclass
class Batch:
    """One batch of transitions as tensors: ``obs``, ``next_obs`` ``(B, obs_dim)``, ``actions`` ``(B, act_dim)``,
    ``rewards``, ``terminated`` ``(B,)`` (floats, 1.0 at a termination)."""

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor

    def __getitem__(self, rows: slice) -> Batch:
        return Batch(self.obs[rows], self.actions[rows], self.rewards[rows], self.next_obs[rows],
                     self.terminated[rows])


@torch.no_grad()
def polyak(target: torch.nn.Module, online: torch.nn.Module, tau: float) -> None:
    r"""Move the target network towards the online one, :math:`\bar\theta \leftarrow \bar\theta + \tau(\theta -
    \bar\theta)`, every tensor at once (one fused ``lerp`` over the list).

    >>> a, b = torch.nn.Linear(1, 1), torch.nn.Linear(1, 1)
    >>> _ = a.weight.data.fill_(0.0), b.weight.data.fill_(1.0)
    >>> polyak(a, b, 0.25); a.weight.item()
    0.25
    """
    torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), tau)


def gradient_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor, params: list[torch.Tensor],
                  max_grad_norm: float | None) -> None:
    """One Adam step on ``loss`` for ``params`` only: the backward pass computes no gradient for any other
    tensor (the actor's loss goes through the critics, whose weights it must not move)."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward(inputs=params)
    if max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm, foreach=True)
    optimizer.step()


def burst(agent, buffer: ReplayBuffer, rng: np.random.Generator, config: OffPolicyConfig) -> dict[str, float]:
    """``config.gradient_steps`` calls of ``agent.update``, on batches drawn all at once and converted to tensors
    once, then ``agent.refresh()``; returns the last update's diagnostics as floats."""
    K, B = config.gradient_steps, config.batch_size
    drawn = buffer.sample(B, rng, batches=K)
    batches = Batch(*(torch.from_numpy(x) for x in (drawn.obs, drawn.actions, drawn.rewards, drawn.next_obs,
                                                     drawn.terminated.astype(np.float32))))
    for k in range(K):
        numbers = agent.update(batches[k * B:(k + 1) * B])
    agent.refresh()
    return {name: float(value) for name, value in numbers.items()}


def run(config: OffPolicyConfig, make_agent: Callable, result_class: type,
        callback: Callable | None = None) -> OffPolicyResult:
    """The off-policy loop (steps 1-4 above) around ``make_agent(config, obs_dim, act_dim, low, high)``, an
    agent with ``actor``, ``explore(obs, rng)``, ``update(batch) -> dict``, ``refresh()`` and ``mode(obs)``;
    ``callback(result)`` after every burst of gradient steps and every evaluation."""
    start = time.perf_counter()
    envs = make_vec_env(config.env_id, config.num_envs, seed=config.seed)
    algo = config.algo.upper()
    obs_dim = flat_observations(envs.single_observation_space, config.env_id, algo)
    act_dim = continuous_actions(envs.single_action_space, config.env_id, algo)  # checked by Config already
    low, high = envs.single_action_space.low, envs.single_action_space.high
    with torch.random.fork_rng(devices=[]):  # seed the initialization without touching the caller's RNG
        torch.manual_seed(config.seed)
        agent = make_agent(config, obs_dim, act_dim, low, high)
    buffer = ReplayBuffer(config.buffer_size, obs_dim, action_shape=(act_dim,), action_dtype=np.float32)
    rng = np.random.default_rng(config.seed)  # exploration and replay sampling
    schedule = EvaluationSchedule(config, start)
    result = result_class(agent.actor, config)
    obs, _ = envs.reset()
    recorder = VectorRecorder(buffer, config.num_envs)
    next_burst = max(config.learning_starts, config.batch_size)

    while result.env_steps < config.total_steps:
        # 1. Act: uniformly at random at first, then with the agent's exploration.
        if result.env_steps < config.learning_starts:
            actions = rng.uniform(low, high, size=(config.num_envs, act_dim)).astype(np.float32)
        else:
            actions = agent.explore(obs, rng)
        next_obs, rewards, terminated, truncated, _ = envs.step(actions)
        result.env_steps += config.num_envs

        # 2. Store the real transitions (not the autoreset steps), and the episode statistics.
        recorder.record(result, obs, actions, rewards, next_obs, terminated, truncated)
        obs = next_obs

        # 3. A burst of gradient steps, then a new snapshot of the actor.
        if result.env_steps >= next_burst and len(buffer) >= config.batch_size:
            next_burst += config.train_every
            result.diagnostics.append({"env_steps": result.env_steps, **burst(agent, buffer, rng, config)})
            result.gradient_steps += config.gradient_steps
            if callback is not None:
                callback(result)

        # 4. Evaluate the deterministic action by the protocol.
        last = result.env_steps >= config.total_steps
        if schedule.due(result.env_steps, last) and schedule.after(result, lambda: agent.mode, result.env_steps,
                                                                   last, callback):
            break

    schedule.close(result, envs)
    return result
