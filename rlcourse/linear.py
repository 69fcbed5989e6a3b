r"""Linear value-function approximation: gradient Monte Carlo, semi-gradient TD, LSTD, SARSA with tiles.

The value of a state is :math:`\hat v(s, \mathbf w) = \mathbf w^\top \mathbf x(s)`
for features :math:`\mathbf x(s) \in \mathbb R^d` (see :mod:`rlcourse.features`).
Learning moves :math:`\mathbf w` along :math:`\mathbf x(s)` by an error times a
step size (Sutton and Barto 2018, chapters 9 to 11):

=========================  ==============================================================================
gradient Monte Carlo       :math:`\mathbf w \leftarrow \mathbf w + \alpha\,[G_t - \hat v(S_t)]\,\mathbf x(S_t)`
semi-gradient TD(0)        :math:`\mathbf w \leftarrow \mathbf w + \alpha\,\rho_t\,[R_{t+1} + \gamma \hat v(S_{t+1}) - \hat v(S_t)]\,\mathbf x(S_t)`
LSTD                       :math:`\mathbf w = \hat A^{-1} \hat b`, :math:`\hat A = \sum_t \mathbf x_t (\mathbf x_t - \gamma \mathbf x_{t+1})^\top`, :math:`\hat b = \sum_t R_{t+1} \mathbf x_t`
=========================  ==============================================================================

with :math:`\hat v = 0` after a termination. For a known chain (transition
matrix :math:`P` among the non-terminal states, expected rewards :math:`r`, a
weighting :math:`\mu` of the states, :math:`D = \operatorname{diag}\mu`), the
expected TD update is :math:`\mathbf b - A \mathbf w` with

.. math::

    A = X^\top D (I - \gamma P) X, \qquad \mathbf b = X^\top D\, r,

and the **TD fixed point** solves :math:`A \mathbf w = \mathbf b`; the best
weights in the value error :math:`\overline{VE}(\mathbf w) = \sum_s \mu(s)
[v(s) - \hat v(s, \mathbf w)]^2` solve :math:`X^\top D X \mathbf w = X^\top D v`.

Shapes: ``X`` ``(S, d)`` holds :math:`\mathbf x(s)` in row ``s``; ``P`` ``(S, S)``;
``r``, ``mu``, ``v`` ``(S,)``; transitions are ``(T, d)`` feature rows (``X_next``
rows are ignored where ``terminated``) and ``(T,)`` rewards.

>>> import numpy as np
>>> # the five-state walk of chapter 6
>>> P, r = random_walk(n_states=5, max_jump=1)
>>> np.linalg.solve(np.eye(5) - P, r).round(4).tolist()  # v = (I - P)^-1 r
[-0.6667, -0.3333, 0.0, 0.3333, 0.6667]
"""

from __future__ import annotations

import csv
import pathlib
from dataclasses import dataclass

import numpy as np

from rlcourse.errors import ConfigError
from rlcourse.features import TileCoder
from rlcourse.files import write_rows
from rlcourse.validation import check_positive, check_positive_finite, check_unit_interval

__all__ = ["random_walk", "WalkData", "walk_episodes", "side_by_side", "on_policy_distribution", "td_matrices", "td_fixed_point",
           "ve_minimiser", "value_error", "gradient_mc", "semi_gradient_td", "lstd", "baird",
           "baird_transitions", "mountain_car_coder", "SarsaResult", "semi_gradient_sarsa",
           "sarsa_mountain_car", "read_curves"]


# --- the 1000-state random walk (Sutton and Barto, example 9.1) ------------------------------------------------


def random_walk(n_states: int = 1000, max_jump: int = 100) -> tuple[np.ndarray, np.ndarray]:
    r"""The random walk's model among its non-terminal states: ``P`` ``(S, S)`` and expected rewards ``r`` ``(S,)``.

    From state :math:`s \in \{0, \dots, S-1\}` a step jumps :math:`k` states left or
    right, :math:`k` uniform on :math:`1..` ``max_jump`` and the side a fair coin. A
    jump past the left end terminates with reward :math:`-1`, past the right end
    with :math:`+1`; every other step pays 0. ``P[s]`` sums to the probability of
    not terminating; ``r[s]`` is :math:`\Pr(\text{right end}) - \Pr(\text{left end})`.
    With :math:`\gamma = 1` the true values are :math:`v = (I - P)^{-1} r`.

    >>> P, r = random_walk(n_states=3, max_jump=1)
    >>> P.tolist(), r.tolist()
    ([[0.0, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.0]], [-0.5, 0.0, 0.5])
    """
    n, m = check_positive("n_states", n_states), check_positive("max_jump", max_jump)
    p = 1.0 / (2 * m)
    s = np.arange(n)
    P = np.zeros((n, n))
    for k in range(1, m + 1):
        left, right = s - k, s + k
        P[s[left >= 0], left[left >= 0]] += p
        P[s[right < n], right[right < n]] += p
    off_left = p * np.clip(m - s, 0, m)  # jumps k > s land past the left end
    off_right = p * np.clip(m - (n - 1 - s), 0, m)
    return P, off_right - off_left


@dataclass
class WalkData:
    """Episodes of the random walk, one row per step, episode after episode, each in time order (all ``(T,)``)."""

    states: np.ndarray
    """:math:`S_t`, ints in ``0..S-1``."""
    next_states: np.ndarray
    """:math:`S_{t+1}`; ``-1`` where the step terminated."""
    rewards: np.ndarray
    """:math:`R_{t+1}`: 0, or :math:`\\pm 1` on the terminating step."""
    episodes: np.ndarray
    """The episode each step belongs to, ``0..N-1``."""

    @property
    def terminated(self) -> np.ndarray:
        return self.next_states < 0

    def transitions(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(X[S_t], R_{t+1}, X[S_{t+1}], terminated)`` for features ``X`` ``(S, d)``; next rows 0 at an end."""
        X = np.asarray(X, dtype=float)
        X_next = np.where(self.terminated[:, None], 0.0, X[np.maximum(self.next_states, 0)])
        return X[self.states], self.rewards, X_next, self.terminated

    def returns(self, gamma: float = 1.0) -> np.ndarray:
        r""":math:`G_t = R_{t+1} + \gamma G_{t+1}` within each episode, ``(T,)``."""
        gamma = check_unit_interval("gamma", gamma)
        ended = self.terminated.tolist()
        out, running = self.rewards.tolist(), 0.0
        for t in range(len(out) - 1, -1, -1):
            running = out[t] + (0.0 if ended[t] else gamma * running)
            out[t] = running
        return np.array(out)


def walk_episodes(n_episodes: int, rng: np.random.Generator, n_states: int = 1000, max_jump: int = 100,
                  start: int | None = None) -> WalkData:
    """Simulate ``n_episodes`` walks from ``start`` (default the middle, ``(S - 1) // 2``), all at once.

    >>> data = walk_episodes(3, np.random.default_rng(0), n_states=5, max_jump=1)
    >>> int(data.terminated.sum()), sorted(set(data.episodes.tolist()))
    (3, [0, 1, 2])
    """
    n_episodes, n = check_positive("n_episodes", n_episodes), check_positive("n_states", n_states)
    m = check_positive("max_jump", max_jump)
    start = (n - 1) // 2 if start is None else start
    if not 0 <= start < n:
        raise ConfigError(f"start must be a state in 0..{n - 1}, got {start!r}")
    position = np.full(n_episodes, start)
    alive = np.ones(n_episodes, bool)
    rows = []  # per time step: (positions, next positions, alive before the step)
    while alive.any():
        jump = rng.integers(1, m + 1, n_episodes) * np.where(rng.random(n_episodes) < 0.5, -1, 1)
        nxt = position + jump
        ended = (nxt < 0) | (nxt >= n)
        rows.append((position.copy(), np.where(ended, np.where(nxt < 0, -2, -1), nxt), alive.copy()))
        alive = alive & ~ended
        position = np.where(ended, position, nxt)
    s, s2, live = (np.stack(x, axis=1) for x in zip(*rows))  # (N, T_max): episode-major
    states, nexts = s[live], s2[live]
    rewards = np.where(nexts == -1, 1.0, np.where(nexts == -2, -1.0, 0.0))
    episodes = np.broadcast_to(np.arange(n_episodes)[:, None], live.shape)[live]
    return WalkData(states, np.where(nexts < 0, -1, nexts), rewards, episodes)


def side_by_side(*runs) -> list[np.ndarray]:
    """Stack the same arrays of several runs along a new axis 1, cut to the shortest run: ``(T, ...)`` -> ``(T, R, ...)``.

    >>> runs = (np.zeros(5), np.ones((5, 2))), (np.zeros(4), np.ones((4, 2)))
    >>> [a.shape for a in side_by_side(*runs)]
    [(4, 2), (4, 2, 2)]
    """
    T = min(len(a) for run in runs for a in run)
    return [np.stack([run[i][:T] for run in runs], axis=1) for i in range(len(runs[0]))]


def on_policy_distribution(P, start) -> np.ndarray:
    r"""The on-policy distribution of an episodic chain: :math:`\mu = \eta / \sum_s \eta(s)`, ``(S,)``.

    :math:`\eta(s)`, the expected number of visits to :math:`s` per episode, solves
    :math:`\eta = h + P^\top \eta` with :math:`h` the start distribution ``(S,)``
    (Sutton and Barto 2018, equation 9.2). ``start`` may be a state index.

    >>> P, _ = random_walk(n_states=3, max_jump=1)
    >>> # 4 visits per episode on average
    >>> on_policy_distribution(P, start=1).round(6).tolist()
    [0.25, 0.5, 0.25]
    """
    P = np.asarray(P, dtype=float)
    h = np.asarray(start, dtype=float)
    if h.ndim == 0:
        h = np.eye(len(P))[int(start)]
    eta = np.linalg.solve(np.eye(len(P)) - P.T, h)
    return eta / eta.sum()


def td_matrices(X, P, r, mu, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The expected TD(0) update :math:`\mathbf b - A\mathbf w`: :math:`A = X^\top D (I - \gamma P) X` ``(d, d)``,
    :math:`\mathbf b = X^\top D r` ``(d,)``, :math:`D = \operatorname{diag}\mu`.

    >>> P2 = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> A, b = td_matrices(np.eye(2), P2, np.array([0.0, 1.0]),
    ...                    np.array([0.5, 0.5]), gamma=1.0)
    >>> A.tolist(), b.tolist()
    ([[0.5, -0.5], [0.0, 0.5]], [0.0, 0.5])
    """
    X, P, r, mu = (np.asarray(a, dtype=float) for a in (X, P, r, mu))
    gamma = check_unit_interval("gamma", gamma)
    DX = mu[:, None] * X
    return DX.T @ (X - gamma * P @ X), DX.T @ r


def td_fixed_point(X, P, r, mu, gamma: float) -> np.ndarray:
    r"""The weights where the expected TD(0) update vanishes, :math:`A \mathbf w_{TD} = \mathbf b`, ``(d,)``.

    >>> # a table: the true values
    >>> P2 = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> td_fixed_point(np.eye(2), P2, np.array([0.0, 1.0]),
    ...                np.array([0.5, 0.5]), gamma=0.5).tolist()
    [0.5, 1.0]
    """
    A, b = td_matrices(X, P, r, mu, gamma)
    return np.linalg.solve(A, b)


def ve_minimiser(X, v, mu) -> np.ndarray:
    r"""The weights of least value error, :math:`\arg\min_{\mathbf w} \sum_s \mu(s) [v(s) - \mathbf x(s)^\top \mathbf w]^2`:
    the solution of :math:`X^\top D X \mathbf w = X^\top D v`, ``(d,)``.

    >>> # one constant feature: the mean
    >>> ve_minimiser(np.ones((2, 1)), np.array([0.0, 1.0]),
    ...              np.array([0.75, 0.25])).tolist()
    [0.25]
    """
    X, v, mu = (np.asarray(a, dtype=float) for a in (X, v, mu))
    DX = mu[:, None] * X
    return np.linalg.solve(DX.T @ X, DX.T @ v)


def value_error(v_hat, v, mu) -> float:
    r""":math:`\overline{VE} = \sum_s \mu(s)\,[v(s) - \hat v(s)]^2`, for ``(S,)`` arrays.

    >>> value_error([0.0, 0.0], [1.0, 2.0], [0.5, 0.5])
    2.5
    """
    v_hat, v, mu = (np.asarray(a, dtype=float) for a in (v_hat, v, mu))
    return float(np.sum(mu * (v - v_hat) ** 2))


# --- learning from samples ---------------------------------------------------------------------------------------


def _rows(X, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim not in (2, 3):
        raise ConfigError(f"{name} must be a (T, d) array of feature rows, or (T, R, d) for R runs side by side, "
                          f"got shape {X.shape}")
    return X


def gradient_mc(X, returns, alpha: float, w=None) -> np.ndarray:
    r"""Gradient Monte Carlo, one update per row in order: :math:`\mathbf w \leftarrow \mathbf w + \alpha [G_t - \mathbf w^\top \mathbf x_t] \mathbf x_t`.

    ``X`` ``(T, d)`` are the features of the visited states, ``returns`` ``(T,)``
    their returns :math:`G_t`; ``w`` ``(d,)`` the initial weights (default 0).
    Independent runs go side by side: ``X`` ``(T, R, d)``, ``returns`` ``(T, R)``,
    ``w`` and the result ``(R, d)``.

    >>> # 0 -> 0.5 -> 0.75
    >>> gradient_mc(np.ones((2, 1)), [1.0, 1.0], alpha=0.5).tolist()
    [0.75]
    """
    X, alpha = _rows(X, "X"), check_positive_finite("alpha", alpha)
    G = np.asarray(returns, dtype=float)
    if G.shape != X.shape[:-1]:
        raise ConfigError(f"returns must have shape {X.shape[:-1]} (one per row of X), got {G.shape}")
    w = np.zeros(X.shape[1:]) if w is None else np.array(w, dtype=float)
    for x, g in zip(X, G):
        w += alpha * (g - (x * w).sum(-1))[..., None] * x
    return w


def semi_gradient_td(X, rewards, X_next, terminated, alpha: float, gamma: float, w=None, rho=None,
                     history: bool = False) -> np.ndarray:
    r"""Semi-gradient TD(0), one update per transition in order.

    .. math::

        \delta_t = R_{t+1} + \gamma (1 - d_t)\, \mathbf w^\top \mathbf x_{t+1} - \mathbf w^\top \mathbf x_t,
        \qquad \mathbf w \leftarrow \mathbf w + \alpha\, \rho_t\, \delta_t\, \mathbf x_t,

    where :math:`d_t` is ``terminated`` and :math:`\rho_t` (``rho``, default 1) the
    importance-sampling ratio :math:`\pi(A_t \mid S_t) / b(A_t \mid S_t)` of
    off-policy learning. The gradient is taken of :math:`\hat v(S_t)` only: the
    target's dependence on :math:`\mathbf w` is ignored, hence *semi*-gradient.
    ``X``, ``X_next`` ``(T, d)``; ``rewards``, ``terminated``, ``rho`` ``(T,)``.
    Returns the final ``(d,)`` weights, or with ``history`` all ``(T + 1, d)``.
    Independent runs go side by side: ``(T, R, d)`` and ``(T, R)`` in, ``(R, d)`` out.

    >>> semi_gradient_td(np.eye(2), [0.0, 1.0], np.eye(2)[[1, 0]], [False, True],
    ...                  alpha=0.5, gamma=1.0).tolist()  # s0 -> s1 -> end, reward 1
    [0.0, 0.5]
    """
    X, X_next = _rows(X, "X"), _rows(X_next, "X_next")
    alpha, gamma = check_positive_finite("alpha", alpha), check_unit_interval("gamma", gamma)
    rewards = np.asarray(rewards, dtype=float)
    keep = gamma * ~np.asarray(terminated, dtype=bool)  # gamma, or 0 after a termination
    rho = np.ones(X.shape[:-1]) if rho is None else np.asarray(rho, dtype=float)
    if not (X.shape == X_next.shape and rewards.shape == keep.shape == rho.shape == X.shape[:-1]):
        raise ConfigError(f"X {X.shape} and X_next {X_next.shape} must match, and rewards, terminated and rho "
                          f"have shape {X.shape[:-1]}: got {rewards.shape}, {keep.shape}, {rho.shape}")
    w = np.zeros(X.shape[1:]) if w is None else np.array(w, dtype=float)
    out = [w.copy()] if history else None
    for x, r, k, x2, p in zip(X, rewards, keep, X_next, rho):
        delta = r + k * (x2 * w).sum(-1) - (x * w).sum(-1)
        w += alpha * (p * delta)[..., None] * x
        if history:
            out.append(w.copy())
    return np.array(out) if history else w


def lstd(X, rewards, X_next, terminated, gamma: float, ridge: float = 0.0) -> np.ndarray:
    r"""Least-squares TD: the weights where the summed TD(0) update of a batch is zero, ``(d,)``.

    .. math::

        \hat A = \sum_t \mathbf x_t \big(\mathbf x_t - \gamma (1 - d_t)\mathbf x_{t+1}\big)^\top,

        \hat{\mathbf b} = \sum_t r_t \mathbf x_t, \qquad
        \mathbf w = (\hat A + \epsilon I)^{-1} \hat{\mathbf b}

    (Bradtke and Barto 1996; Boyan 2002), with :math:`\epsilon` = ``ridge``.

    >>> lstd(np.eye(2), [0.0, 1.0], np.eye(2)[[1, 0]], [False, True],
    ...      gamma=0.5).tolist()
    [0.5, 1.0]
    """
    X, X_next = _rows(X, "X"), _rows(X_next, "X_next")
    gamma = check_unit_interval("gamma", gamma)
    rewards = np.asarray(rewards, dtype=float)
    keep = gamma * ~np.asarray(terminated, dtype=bool)
    if not (X.shape == X_next.shape and len(rewards) == len(keep) == len(X)):
        raise ConfigError(f"X {X.shape} and X_next {X_next.shape} must match, and rewards and terminated have "
                          f"one entry per row: got {len(rewards)}, {len(keep)}")
    A = X.T @ (X - keep[:, None] * X_next) + ridge * np.eye(X.shape[1])
    try:
        return np.linalg.solve(A, X.T @ rewards)
    except np.linalg.LinAlgError:
        raise ConfigError("the LSTD matrix is singular (a feature never seen in the batch?): "
                          "pass ridge > 0, e.g. ridge=1e-6") from None


# --- Baird's counterexample (Sutton and Barto, example 11.1) ----------------------------------------------------


def baird() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Baird's star: features ``X`` ``(7, 8)``, the target policy's ``P`` ``(7, 7)``, the initial weights ``(8,)``.

    States 0..5 are worth :math:`2 w_i + w_7`, state 6 :math:`w_6 + 2 w_7` (0-based).
    The *dashed* action goes to one of states 0..5 uniformly, the *solid* one to
    state 6; every reward is 0, so the true values are 0. The behaviour policy
    takes dashed with probability 6/7 (so it visits the seven states uniformly);
    the target policy always takes solid, so :math:`P` sends every state to state 6.
    The weights start at :math:`(1, 1, 1, 1, 1, 1, 10, 1)` (Baird 1995).

    >>> X, P, w0 = baird()
    >>> (X @ w0).tolist()
    [3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 12.0]
    """
    X = np.zeros((7, 8))
    X[np.arange(6), np.arange(6)] = 2.0
    X[:6, 7] = 1.0
    X[6, 6], X[6, 7] = 1.0, 2.0
    P = np.zeros((7, 7))
    P[:, 6] = 1.0
    return X, P, np.array([1.0, 1, 1, 1, 1, 1, 10, 1])


def baird_transitions(steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""States, next states and importance ratios of ``steps`` steps of the behaviour policy, all ``(T,)``.

    The ratio :math:`\rho = \pi(a \mid s) / b(a \mid s)` is :math:`1 / (1/7) = 7` after
    the solid action and 0 after a dashed one.

    >>> s, s2, rho = baird_transitions(1000, np.random.default_rng(0))
    >>> bool(np.all((rho == 7) == (s2 == 6))), bool(np.all(s[1:] == s2[:-1]))
    (True, True)
    """
    steps = check_positive("steps", steps)
    solid = rng.random(steps) < 1 / 7
    nexts = np.where(solid, 6, rng.integers(0, 6, steps))
    states = np.concatenate([[rng.integers(0, 7)], nexts[:-1]])
    return states, nexts, np.where(solid, 7.0, 0.0)


# --- control: semi-gradient SARSA with tile coding (Sutton and Barto, example 10.1) -----------------------------


def mountain_car_coder(tiles: int = 8, tilings: int = 8) -> TileCoder:
    """A tile coder of MountainCar's position in [-1.2, 0.6] and velocity in [-0.07, 0.07].

    >>> mountain_car_coder().n_features  # 8 tilings of 9 x 9 tiles
    648
    """
    return TileCoder(low=[-1.2, -0.07], high=[0.6, 0.07], tiles=tiles, tilings=tilings)


@dataclass
class SarsaResult:
    """What :func:`semi_gradient_sarsa` learned and how its episodes went."""

    w: np.ndarray
    """``(A, n_features)``: :math:`\\hat q(s, a) = \\sum_{i \\in \\text{tiles}(s)} w_{a, i}`."""
    steps: np.ndarray
    """``(episodes,)``: the length of each episode."""
    reached: np.ndarray
    """``(episodes,)`` bool: the episode terminated (reached the goal) rather than being cut off."""


def _greedy(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    if epsilon and rng.random() < epsilon:
        return int(rng.integers(len(q)))
    best = q == q.max()
    if best.sum() == 1:
        return int(q.argmax())
    return int(rng.choice(np.flatnonzero(best)))  # ties broken at random


def semi_gradient_sarsa(env, coder: TileCoder, episodes: int, alpha: float, gamma: float = 1.0,
                        epsilon: float = 0.0, seed: int = 0) -> SarsaResult:
    r"""Episodic semi-gradient SARSA with binary tile features (Sutton and Barto 2018, section 10.1).

    .. math::

        \mathbf w \leftarrow \mathbf w + \frac{\alpha}{n}\big[R + \gamma (1 - d)\,
        \hat q(S', A', \mathbf w) - \hat q(S, A, \mathbf w)\big] \nabla \hat q(S, A, \mathbf w),

    with :math:`n` = ``coder.tilings`` (``alpha`` is the step per tiling, as in the
    book's :math:`\alpha = 0.5/8`), :math:`A'` the :math:`\epsilon`-greedy action in
    :math:`S'` (ties broken at random), and :math:`d` = terminated: at a
    truncation (a time limit) the target still bootstraps from :math:`\hat q(S', A')`.
    The weights start at 0, which is optimistic when every reward is :math:`-1`:
    that alone drives exploration with :math:`\epsilon = 0`.

    >>> import gymnasium as gym
    >>> run = semi_gradient_sarsa(gym.make("MountainCar-v0"),
    ...                           mountain_car_coder(), episodes=2, alpha=0.5)
    >>> # the first episodes are cut off at 200 steps
    >>> run.w.shape, run.steps.tolist()
    ((3, 648), [200, 200])
    """
    episodes, alpha = check_positive("episodes", episodes), check_positive_finite("alpha", alpha)
    gamma = check_unit_interval("gamma", gamma)
    epsilon = check_unit_interval("epsilon", epsilon)
    rng = np.random.default_rng(seed)
    w = np.zeros((env.action_space.n, coder.n_features))
    step = alpha / coder.tilings
    steps, reached = np.zeros(episodes, int), np.zeros(episodes, bool)
    obs, _ = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            obs, _ = env.reset()
        tiles = coder.indices(obs)
        action = _greedy(w[:, tiles].sum(1), epsilon, rng)
        done, t = False, 0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(action)
            t += 1
            q = w[action, tiles].sum()
            if terminated:
                target = reward
            else:
                tiles2 = coder.indices(obs)
                q2 = w[:, tiles2].sum(1)
                action2 = _greedy(q2, epsilon, rng)
                target = reward + gamma * q2[action2]
            w[action, tiles] += step * (target - q)
            done = terminated or truncated
            if not done:
                tiles, action = tiles2, action2
        steps[episode], reached[episode] = t, terminated
    return SarsaResult(w, steps, reached)


def sarsa_mountain_car(seeds=range(10), episodes: int = 500, alpha: float = 0.2, tiles: int = 8,
                       tilings: int = 8, path=None) -> dict[str, np.ndarray]:
    """Semi-gradient SARSA on ``MountainCar-v0`` for each seed: ``steps`` and ``reached``, ``(seeds, episodes)``.

    With ``path``, also writes a CSV with columns ``seed, episode, steps, reached``
    (the file the function approximation chapter loads; :func:`read_curves` reads it).
    """
    import gymnasium as gym

    seeds = [int(s) for s in seeds]
    runs = [semi_gradient_sarsa(gym.make("MountainCar-v0"), mountain_car_coder(tiles, tilings), episodes, alpha,
                                seed=s) for s in seeds]
    out = {"seeds": np.array(seeds), "steps": np.array([r.steps for r in runs]),
           "reached": np.array([r.reached for r in runs])}
    if path is not None:
        write_rows(path, [[s, e, int(n), int(ok)] for s, run in zip(seeds, runs)
                          for e, (n, ok) in enumerate(zip(run.steps, run.reached))],
                   ["seed", "episode", "steps", "reached"])
    return out


def read_curves(path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`sarsa_mountain_car` back into its ``seeds``, ``steps`` and ``reached`` arrays."""
    with pathlib.Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    seeds = sorted({int(r["seed"]) for r in rows})
    episodes = max(int(r["episode"]) for r in rows) + 1
    steps, reached = np.zeros((len(seeds), episodes), int), np.zeros((len(seeds), episodes), bool)
    for r in rows:
        i, e = seeds.index(int(r["seed"])), int(r["episode"])
        steps[i, e], reached[i, e] = int(r["steps"]), r["reached"] == "1"
    return {"seeds": np.array(seeds), "steps": steps, "reached": reached}
