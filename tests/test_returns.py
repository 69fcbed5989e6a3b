import numpy as np
import pytest

from rlcourse.errors import ConfigError
from rlcourse.returns import discounted_returns, normalize


def naive_returns(rewards, gamma):
    """The definition, summed forwards: R_t = sum_k gamma^(k-t) r_k."""
    T = len(rewards)
    return np.array([sum(gamma ** (k - t) * rewards[k] for k in range(t, T)) for t in range(T)])


def test_hand_worked_example():
    # rewards 1, 0, 2 with gamma 0.5:
    # R_2 = 2;  R_1 = 0 + 0.5 * 2 = 1;  R_0 = 1 + 0.5 * 1 = 1.5
    np.testing.assert_allclose(discounted_returns([1.0, 0.0, 2.0], 0.5), [1.5, 1.0, 2.0])


def test_cartpole_rewards_of_ones():
    # A CartPole episode of T steps: R_t = (1 - gamma^(T - t)) / (1 - gamma)
    gamma, T = 0.99, 50
    t = np.arange(T)
    np.testing.assert_allclose(discounted_returns(np.ones(T), gamma), (1 - gamma ** (T - t)) / (1 - gamma))


@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.9, 0.99, 1.0])
def test_agrees_with_the_naive_sum(gamma):
    rng = np.random.default_rng(0)
    for T in (1, 2, 7, 60):
        rewards = rng.normal(size=T)
        np.testing.assert_allclose(discounted_returns(rewards, gamma), naive_returns(rewards, gamma), atol=1e-12)


def test_gamma_edges():
    rewards = [3.0, -1.0, 2.0]
    np.testing.assert_allclose(discounted_returns(rewards, 0.0), rewards)  # only the immediate reward
    np.testing.assert_allclose(discounted_returns(rewards, 1.0), [4.0, 1.0, 2.0])  # plain sums to the end


def test_batch_of_episodes_matches_one_at_a_time():
    rewards = np.random.default_rng(1).normal(size=(9, 4))
    batch = discounted_returns(rewards, 0.9)
    for n in range(4):
        np.testing.assert_allclose(batch[:, n], discounted_returns(rewards[:, n], 0.9))


def test_empty_episode_and_bad_input():
    assert discounted_returns([], 0.9).shape == (0,)
    with pytest.raises(ConfigError, match=r"gamma must be in \[0, 1\], got 1.5"):
        discounted_returns([1.0], 1.5)
    with pytest.raises(ConfigError, match="gamma"):
        discounted_returns([1.0], -0.1)
    with pytest.raises(ConfigError, match="shape"):
        discounted_returns(np.zeros((2, 2, 2)), 0.9)


def test_normalize():
    x = normalize([1.0, 2.0, 3.0, 10.0])
    assert abs(x.mean()) < 1e-12 and abs(x.std() - 1) < 1e-6
    assert np.all(np.isfinite(normalize([5.0, 5.0])))  # constant input: no division by zero
