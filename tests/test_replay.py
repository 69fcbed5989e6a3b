"""The replay buffer: a ring that wraps by hand and in one call, uniform sampling of what it holds, bad input."""

import numpy as np
import pytest

from rlcourse.errors import ConfigError
from rlcourse.replay import ReplayBuffer


def add_one(buffer, t, terminated=False, truncated=False):
    buffer.add([[t, -t]], [t % 2], [float(t)], [[t + 1, -t - 1]], [terminated], [truncated])


def test_the_ring_buffer_wraps_around_by_hand():
    buffer = ReplayBuffer(capacity=3, obs_dim=2)
    for t in range(3):
        add_one(buffer, t)
    assert len(buffer) == 3 and buffer.position == 0  # full; the next one overwrites slot 0
    add_one(buffer, 3, terminated=True)
    add_one(buffer, 4, truncated=True)
    # Slots 0 and 1 now hold transitions 3 and 4, slot 2 still transition 2.
    assert buffer.rewards.tolist() == [3.0, 4.0, 2.0]
    assert buffer.obs.tolist() == [[3, -3], [4, -4], [2, -2]]
    assert buffer.next_obs.tolist() == [[4, -4], [5, -5], [3, -3]]
    assert buffer.actions.tolist() == [1, 0, 0]
    assert buffer.terminated.tolist() == [True, False, False]
    assert buffer.truncated.tolist() == [False, True, False]
    assert len(buffer) == 3 and buffer.position == 2


def test_a_batch_of_transitions_wraps_in_one_call():
    buffer = ReplayBuffer(capacity=4, obs_dim=1)
    buffer.add(np.arange(3)[:, None], [0, 0, 0], [0.0, 1.0, 2.0], np.arange(1, 4)[:, None], [False] * 3, [False] * 3)
    buffer.add(np.arange(3, 6)[:, None], [1, 1, 1], [3.0, 4.0, 5.0], np.arange(4, 7)[:, None], [False] * 3,
               [False] * 3)
    assert buffer.rewards.tolist() == [4.0, 5.0, 2.0, 3.0] and buffer.position == 2 and len(buffer) == 4


def test_sampling_is_uniform_over_what_is_held_and_refuses_too_large_a_batch():
    buffer = ReplayBuffer(capacity=10, obs_dim=1)
    for t in range(4):
        buffer.add([[t]], [0], [float(t)], [[t]], [False], [False])
    with pytest.raises(ConfigError, match="cannot sample a batch of 5 from a replay buffer that holds 4"):
        buffer.sample(5, np.random.default_rng(0))
    batch = buffer.sample(4, np.random.default_rng(0), batches=10_000)
    assert len(batch) == 40_000 and set(batch.rewards.tolist()) == {0.0, 1.0, 2.0, 3.0}  # never an empty slot
    counts = np.bincount(batch.rewards.astype(int), minlength=4)
    assert np.all(np.abs(counts / 40_000 - 0.25) < 0.01)
    # a sampled transition is one row of the buffer, its fields together
    assert np.array_equal(batch.obs[:, 0], batch.rewards)


def test_a_bad_capacity_is_refused():
    for capacity in (0, -1, 2.5, True):
        with pytest.raises(ConfigError, match="capacity"):
            ReplayBuffer(capacity, 4)


def test_continuous_actions_keep_their_shape_and_dtype_and_travel_with_their_row():
    buffer = ReplayBuffer(capacity=3, obs_dim=1, action_shape=(2,), action_dtype=np.float32)
    for t in range(4):  # the fourth overwrites slot 0
        buffer.add([[t]], [[0.5 * t, -0.25 * t]], [float(t)], [[t + 1]], [False], [t == 3])
    assert buffer.actions.dtype == np.float32 and buffer.actions.shape == (3, 2)
    assert buffer.actions.tolist() == [[1.5, -0.75], [0.5, -0.25], [1.0, -0.5]]  # not rounded to ints
    batch = buffer.sample(3, np.random.default_rng(1), batches=50)
    assert batch.actions.shape == (150, 2) and batch.actions.dtype == np.float32
    assert np.array_equal(batch.actions[:, 0], 0.5 * batch.rewards)  # each action with its own transition
    assert np.array_equal(batch.truncated, batch.rewards == 3.0)


def test_the_default_is_still_dqns_scalar_int64_actions():
    buffer = ReplayBuffer(capacity=2, obs_dim=1)
    buffer.add([[0.0], [1.0]], np.array([1, 0]), [0.0, 0.0], [[0.0], [0.0]], [False] * 2, [False] * 2)
    assert buffer.actions.dtype == np.int64 and buffer.actions.shape == (2,) and buffer.actions.tolist() == [1, 0]


def test_an_action_of_the_wrong_shape_is_refused():
    buffer = ReplayBuffer(capacity=4, obs_dim=1, action_shape=(2,), action_dtype=np.float32)
    with pytest.raises(ValueError):
        buffer.add([[0.0]], [[1.0, 2.0, 3.0]], [0.0], [[0.0]], [False], [False])
