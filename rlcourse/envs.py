"""Making Gymnasium environments, with validation and seeding.

Every learner in the package gets its environments, and the checks of an env
id (:func:`check_env_id`) and of an env's spaces (:func:`check_env_spaces`,
:func:`discrete_actions`, :func:`flat_observations`, :func:`action_kind`), from
here, so that an unknown id or an unsupported space fails the same way
everywhere: with a one-line message that names the problem and the fix.

>>> env = make_env("CartPole-v1", seed=0)
>>> env.observation_space.shape, env.action_space.n
((4,), np.int64(2))
>>> make_env("CartPol-v1")  # doctest: +NORMALIZE_WHITESPACE
Traceback (most recent call last):
...
rlcourse.errors.UnknownEnvError: unknown environment id 'CartPol-v1';
did you mean 'CartPole-v1'? (gymnasium.pprint_registry() lists every id)
"""

from __future__ import annotations

import difflib
import functools

import gymnasium as gym
import numpy as np

from rlcourse.errors import ConfigError, UnknownEnvError, UnsupportedSpaceError

__all__ = [
    "make_env",
    "make_vec_env",
    "check_env_id",
    "discrete_actions",
    "flat_observations",
    "action_kind",
    "continuous_actions",
    "check_env_spaces",
    "CartPoleRandomization",
]


def check_env_id(env_id: str) -> gym.envs.registration.EnvSpec:
    """Return Gymnasium's spec for ``env_id``, or raise :class:`~rlcourse.errors.UnknownEnvError`."""
    if not isinstance(env_id, str) or env_id not in gym.registry:
        close = difflib.get_close_matches(str(env_id), list(gym.registry), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UnknownEnvError(
            f"unknown environment id {env_id!r}{hint} "
            "(gymnasium.pprint_registry() lists every id)"
        )
    return gym.spec(env_id)


def _make(env_id: str, **kwargs) -> gym.Env:
    check_env_id(env_id)
    try:
        return gym.make(env_id, **kwargs)
    except gym.error.DependencyNotInstalled as err:
        raise UnknownEnvError(
            f"environment {env_id!r} needs a package that is not installed: {err}"
        ) from None


def make_env(env_id: str, seed: int | None = None, **kwargs) -> gym.Env:
    """Make one environment and seed its first reset and its action space.

    Gymnasium seeds an env through its first ``reset(seed=...)``; later resets
    continue the same random stream, so one seed fixes every episode of a run.
    ``kwargs`` go to :func:`gymnasium.make` (e.g. ``render_mode="rgb_array"``).
    """
    env = _make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def make_vec_env(env_id: str, num_envs: int, seed: int | None = None) -> gym.vector.VectorEnv:
    """Make ``num_envs`` copies of an env behind Gymnasium's vector API.

    Envs that ship a native vectorized implementation (CartPole does: all
    copies step together in NumPy) use it; others run one after another in a
    :class:`gymnasium.vector.SyncVectorEnv`, whose copy ``i`` is seeded with
    ``seed + i`` (a native vector env draws all copies from one stream seeded
    with ``seed``). The first reset is done here, seeded. Autoreset follows Gymnasium 1.x's default: the step after an
    episode ends resets that copy.
    """
    spec = check_env_id(env_id)
    mode = "vector_entry_point" if spec.vector_entry_point is not None else "sync"
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode)
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    return envs


# The spaces a learner can learn from: a refusal names the space and what would do instead.


def discrete_actions(space: gym.Space, env_id: str, algo: str, continuous_alternative: str | None = None) -> int:
    """Return the number of actions of a ``Discrete`` space, or explain the refusal.

    For continuous (Box) actions, a ``continuous_alternative`` (such as ``"ppo"``) is named in the refusal.

    >>> box = gym.spaces.Box(-1, 1, (1,))
    >>> discrete_actions(box, "Pendulum-v1", "DQN", "ppo")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.UnsupportedSpaceError: DQN needs a Discrete action space
    (it takes an argmax over the actions), but Pendulum-v1 has continuous
    actions, Box(-1.0, 1.0, (1,), float32); train PPO instead:
    rlcourse train ppo --env Pendulum-v1
    """
    if isinstance(space, gym.spaces.Discrete) and int(space.start) == 0:
        return int(space.n)
    if continuous_alternative is not None and isinstance(space, gym.spaces.Box):
        raise UnsupportedSpaceError(
            f"{algo} needs a Discrete action space (it takes an argmax over the actions), but {env_id} has "
            f"continuous actions, {space}; train {continuous_alternative.upper()} instead: rlcourse train "
            f"{continuous_alternative} --env {env_id}")
    raise UnsupportedSpaceError(
        f"{algo} here needs a Discrete action space, but {env_id} has {space}; "
        "pick an env with discrete actions (CartPole-v1, Acrobot-v1, LunarLander-v3)"
    )


def flat_observations(space: gym.Space, env_id: str, algo: str) -> int:
    """Return the size of a flat ``Box`` observation space, or explain the refusal."""
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1 and np.issubdtype(space.dtype, np.floating):
        return int(space.shape[0])
    raise UnsupportedSpaceError(
        f"{algo} here needs a flat Box observation space (a vector of floats), but "
        f"{env_id} has {space}; flatten it with gymnasium.wrappers.FlattenObservation first"
    )


def action_kind(space: gym.Space, env_id: str, algo: str) -> dict:
    """``{"n_actions": n}`` for a Discrete space (:func:`discrete_actions`), ``{"act_dim": d}`` for a flat Box,
    else a clear refusal."""
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        return {"act_dim": int(space.shape[0])}
    if isinstance(space, gym.spaces.Discrete):
        return {"n_actions": discrete_actions(space, env_id, algo)}
    raise UnsupportedSpaceError(f"{algo} here needs a Discrete or a flat Box action space, but {env_id} has {space}")


def continuous_actions(space: gym.Space, env_id: str, algo: str,
                       discrete_alternatives: tuple[str, ...] = ("dqn", "ppo")) -> int:
    """Return the size of a flat, bounded ``Box`` action space, or explain the refusal in one line; a Discrete
    space is refused with a pointer to the ``discrete_alternatives``.

    >>> continuous_actions(gym.spaces.Discrete(2), "CartPole-v1", "SAC")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.UnsupportedSpaceError: SAC needs a continuous (Box) action space
    (its actor outputs real numbers), but CartPole-v1 has discrete actions,
    Discrete(2); train DQN or PPO instead: rlcourse train dqn --env CartPole-v1
    """
    if isinstance(space, gym.spaces.Discrete):
        names = " or ".join(name.upper() for name in discrete_alternatives)
        raise UnsupportedSpaceError(
            f"{algo} needs a continuous (Box) action space (its actor outputs real numbers), but {env_id} has "
            f"discrete actions, {space}; train {names} instead: rlcourse train {discrete_alternatives[0]} "
            f"--env {env_id}")
    if (isinstance(space, gym.spaces.Box) and len(space.shape) == 1 and np.all(np.isfinite(space.low))
            and np.all(np.isfinite(space.high))):
        return int(space.shape[0])
    raise UnsupportedSpaceError(f"{algo} here needs a flat Box action space with finite bounds, but {env_id} "
                                f"has {space}; rescale it with gymnasium.wrappers.RescaleAction first")


@functools.lru_cache(maxsize=None)
def check_env_spaces(env_id: str, algo: str, discrete_only: bool, continuous_alternative: str | None = None,
                     continuous_only: bool = False) -> None:
    """The env must exist, observe a flat vector, and act in a space the algorithm supports.

    ``continuous_alternative`` names the learner to use instead when a ``discrete_only``
    algorithm meets continuous actions (see :func:`discrete_actions`); a ``continuous_only`` one refuses
    discrete actions (:func:`continuous_actions`).

    Checking the spaces means making the env once; the answer is kept per env id, so
    that making a config again (a sweep makes dozens) costs nothing. A refusal is not
    kept: it is raised again, at the same cost, each time.
    """
    check_env_id(env_id)
    env = make_env(env_id)
    try:
        flat_observations(env.observation_space, env_id, algo)
        if discrete_only:
            discrete_actions(env.action_space, env_id, algo, continuous_alternative)
        elif continuous_only:
            continuous_actions(env.action_space, env_id, algo)
        else:
            action_kind(env.action_space, env_id, algo)
    finally:
        env.close()


class CartPoleRandomization(gym.Wrapper, gym.utils.RecordConstructorArgs):
    r"""CartPole whose physics are redrawn at every reset: domain randomization.

    Each of the pole's half-length, the pole's mass, the cart's mass and the
    push force is multiplied by a factor drawn log-uniformly from
    :math:`[1/k, k]` (``spread`` :math:`= k \ge 1`), independently, at every
    ``reset``. The factors come from the env's own random generator, so
    ``reset(seed=...)`` fixes them. Observations, actions, rewards,
    termination and truncation are CartPole's own; ``info["physics"]`` holds
    the values in force for the episode.

    >>> env = CartPoleRandomization(gym.make("CartPole-v1"), spread=2.0)
    >>> _, info = env.reset(seed=0)
    >>> sorted(info["physics"])
    ['force_mag', 'length', 'masscart', 'masspole']
    >>> # nominal 0.5, within a factor of 2
    >>> 0.25 <= info["physics"]["length"] <= 1.0
    True
    """

    NOMINAL = {"length": 0.5, "masspole": 0.1, "masscart": 1.0, "force_mag": 10.0}

    def __init__(self, env: gym.Env, spread: float = 2.0, params: tuple[str, ...] | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, spread=spread, params=params)
        gym.Wrapper.__init__(self, env)
        if not hasattr(env.unwrapped, "polemass_length"):
            raise UnsupportedSpaceError(f"CartPoleRandomization wraps CartPole only, got {env.unwrapped}")
        if spread < 1.0:
            raise ConfigError(f"spread must be at least 1 (1 means no randomization), got {spread}")
        unknown = set(params or ()) - set(self.NOMINAL)
        if unknown:
            raise ConfigError(f"unknown physical parameters {sorted(unknown)}; choose from {sorted(self.NOMINAL)}")
        self.spread, self.params = float(spread), tuple(params or self.NOMINAL)

    def set_physics(self, **values: float) -> None:
        """Set physical parameters by name, keeping CartPole's derived quantities consistent."""
        cartpole = self.env.unwrapped
        for name, value in values.items():
            setattr(cartpole, name, float(value))
        cartpole.total_mass = cartpole.masspole + cartpole.masscart
        cartpole.polemass_length = cartpole.masspole * cartpole.length

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        log_k = np.log(self.spread)
        rng = self.env.unwrapped.np_random
        physics = {name: self.NOMINAL[name] * float(np.exp(rng.uniform(-log_k, log_k))) if name in self.params
                   else self.NOMINAL[name] for name in self.NOMINAL}
        self.set_physics(**physics)
        return obs, {**info, "physics": physics}
