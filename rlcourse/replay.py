r"""A replay buffer: the last ``capacity`` transitions, in a ring of NumPy arrays, sampled uniformly.

Off-policy learners such as DQN (:mod:`rlcourse.dqn`) learn from transitions
:math:`(s, a, r, s', d^\text{term})` collected by older versions of their policy.
The buffer keeps the most recent ``capacity`` of them: once it is full, each new
transition overwrites the oldest one. The arrays are allocated once, so adding
and sampling cost no allocation per step.

===============  ====================  ===========================================================
array            shape                 meaning
===============  ====================  ===========================================================
``obs``          ``(capacity, d)``     :math:`s`, the observation acted on
``actions``      ``(capacity, *A)``    :math:`a`, the action taken (``A = action_shape``: ``()`` for a
                                       discrete action, ``(act_dim,)`` for a continuous one)
``rewards``      ``(capacity,)``       :math:`r`
``next_obs``     ``(capacity, d)``     :math:`s'`; after a termination or a truncation, the episode's
                                       final observation (not the first one of the next episode)
``terminated``   ``(capacity,)``       :math:`d^\text{term}`: the episode ended for real at :math:`s'`
``truncated``    ``(capacity,)``       :math:`d^\text{trunc}`: a time limit cut the episode at :math:`s'`
===============  ====================  ===========================================================

The two ends are kept apart because they mean different things to a target: a
truncation bootstraps from :math:`s'`, a termination does not (see
:func:`rlcourse.dqn.td_target`).

>>> buffer = ReplayBuffer(capacity=3, obs_dim=1)
>>> # five transitions into three slots: 3 and 4 overwrite 0 and 1
>>> for t in range(5):
...     buffer.add([[t]], [0], [float(t)], [[t + 1]], [False], [False])
>>> len(buffer), buffer.rewards.tolist()
(3, [3.0, 4.0, 2.0])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlcourse.errors import ConfigError
from rlcourse.validation import check_memory

__all__ = ["ReplayBuffer", "Transitions", "VectorRecorder"]


@dataclass
class Transitions:
    """A sampled batch of ``B`` transitions, as NumPy arrays (see the table above for the fields)."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray

    def __len__(self) -> int:
        return len(self.rewards)


class ReplayBuffer:
    """A ring buffer of the last ``capacity`` transitions (a size in transitions, that is, env steps).

    Args:
        capacity: how many transitions it holds.
        obs_dim: the size of an observation vector.
        action_shape: the shape of one action: ``()`` for a discrete action (DQN), ``(act_dim,)`` for a
            continuous one (DDPG, TD3, SAC).
        action_dtype: the dtype actions are stored as: ``np.int64`` for discrete actions, ``np.float32`` for
            continuous ones.

    >>> buffer = ReplayBuffer(4, obs_dim=3, action_shape=(1,), action_dtype=np.float32)
    >>> buffer.add(np.zeros((2, 3)), [[0.5], [-2.0]], [1.0, 2.0], np.ones((2, 3)),
    ...            [False, False], [False, True])
    >>> batch = buffer.sample(2, np.random.default_rng(0))
    >>> buffer.actions[:2].tolist(), batch.actions.shape
    ([[0.5], [-2.0]], (2, 1))
    """

    def __init__(self, capacity: int, obs_dim: int, action_shape: tuple[int, ...] = (),
                 action_dtype: type | np.dtype = np.int64):
        if not isinstance(capacity, (int, np.integer)) or isinstance(capacity, bool) or capacity < 1:
            raise ConfigError(f"a replay buffer's capacity must be a positive whole number of steps, got "
                              f"{capacity!r}")
        self.capacity, self.obs_dim = int(capacity), int(obs_dim)
        # two float32 observations, an int64 action, a float32 reward and two flags a transition
        check_memory(f"a replay buffer of {self.capacity} transitions", self.capacity * (8 * self.obs_dim + 14),
                     "lower buffer_size (--buffer-size)")
        self.obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.action_shape = tuple(int(n) for n in action_shape)
        self.actions = np.zeros((self.capacity, *self.action_shape), dtype=action_dtype)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=bool)
        self.truncated = np.zeros(self.capacity, dtype=bool)
        self.position = 0
        """Where the next transition goes."""
        self.size = 0
        """How many slots hold a transition (at most ``capacity``)."""

    def __len__(self) -> int:
        return self.size

    def add(self, obs, actions, rewards, next_obs, terminated, truncated) -> None:
        """Store ``n`` transitions: ``obs`` and ``next_obs`` ``(n, obs_dim)``, ``actions`` ``(n, *action_shape)``,
        the rest ``(n,)``.

        They go to the slots ``position, position + 1, ...`` modulo ``capacity``,
        overwriting the oldest transitions once the buffer is full.
        """
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        n = len(obs)
        if n > self.capacity:
            raise ConfigError(f"cannot add {n} transitions at once to a replay buffer of capacity {self.capacity}")
        slots = (self.position + np.arange(n)) % self.capacity
        self.obs[slots] = obs
        self.next_obs[slots] = np.asarray(next_obs, dtype=np.float32).reshape(-1, self.obs_dim)
        self.actions[slots] = np.asarray(actions, dtype=self.actions.dtype).reshape(n, *self.action_shape)
        self.rewards[slots] = rewards
        self.terminated[slots] = terminated
        self.truncated[slots] = truncated
        self.position = int((self.position + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator, batches: int = 1) -> Transitions:
        """``batch_size`` transitions drawn uniformly, with replacement, from those held.

        ``batches > 1`` draws that many independent batches in one call, concatenated
        (``batches * batch_size`` transitions, batch ``k`` in rows ``k * batch_size`` to
        ``(k + 1) * batch_size``): the same draws, with one call's overhead. Raises
        :class:`~rlcourse.errors.ConfigError` if the buffer holds fewer than ``batch_size``
        transitions (a learner should wait until it does).
        """
        if batch_size > self.size:
            raise ConfigError(f"cannot sample a batch of {batch_size} from a replay buffer that holds "
                              f"{self.size} transitions; wait until it holds at least {batch_size}")
        idx = rng.integers(0, self.size, size=batch_size * batches)
        return Transitions(self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx],
                           self.terminated[idx], self.truncated[idx])


class VectorRecorder:
    """Stores the steps of a vector env in a replay buffer, and the finished episodes' returns in a result.

    With Gymnasium's next-step autoreset, the step after an episode ends only resets that env: its
    "transition" joins two episodes, so it is not stored (see :mod:`rlcourse.rollouts`). Everything else is:
    a truncated step's ``next_obs`` is the episode's final observation.

    >>> from types import SimpleNamespace
    >>> buffer = ReplayBuffer(8, obs_dim=1)
    >>> result = SimpleNamespace(episode_returns=[], episode_steps=[], env_steps=0)
    >>> recorder = VectorRecorder(buffer, num_envs=1)
    >>> # the third step is the autoreset: not stored
    >>> for t, end in enumerate([False, True, False]):
    ...     result.env_steps += 1
    ...     recorder.record(result, [[t]], [0], [1.0], [[t + 1]], np.array([False]),
    ...                     np.array([end]))
    >>> len(buffer), result.episode_returns, result.episode_steps
    (2, [2.0], [2])
    """

    def __init__(self, buffer: ReplayBuffer, num_envs: int):
        self.buffer = buffer
        self.resetting = np.zeros(num_envs, dtype=bool)
        """Whether each env's next step is an autoreset."""
        self.running_return = np.zeros(num_envs)

    def record(self, result, obs, actions, rewards, next_obs, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """Store one step of the ``N`` envs (arrays with ``N`` rows) except the autoreset ones, and append each
        episode that ended at this step to ``result.episode_returns`` and ``result.episode_steps`` (at
        ``result.env_steps``, which the caller has already advanced)."""
        real = ~self.resetting
        obs, actions, next_obs = np.asarray(obs), np.asarray(actions), np.asarray(next_obs)
        rewards = np.asarray(rewards)
        self.buffer.add(obs[real], actions[real], rewards[real], next_obs[real], terminated[real], truncated[real])
        self.running_return += np.where(real, rewards, 0.0)
        self.resetting = terminated | truncated
        for n in np.flatnonzero(self.resetting):
            result.episode_returns.append(float(self.running_return[n]))
            result.episode_steps.append(result.env_steps)
        self.running_return[self.resetting] = 0.0
