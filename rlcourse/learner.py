r"""The learner contract: what every learner's config and result share, and the registry of learners.

A *learner* (REINFORCE, A2C, PPO, DQN, DDPG, TD3, SAC) is one module holding

* a ``Config``, a dataclass that subclasses :class:`LearnerConfig`: the shared
  fields (seed, :math:`\gamma`, learning rate, network size, budget, evaluation
  schedule, stopping rule, gradient clipping) come from the base, with their
  docstrings and checks; the module adds its own fields and checks (:meth:`LearnerConfig.check`);
* ``train(config, callback=None)``, which returns a result that subclasses
  :class:`LearnerResult` (the trained :attr:`~LearnerResult.network`, the curves,
  :meth:`~LearnerResult.summary`);

and one line of :data:`LEARNERS`, its name and where it lives. Everything that
runs learners reads that registry: :func:`rlcourse.runs.train_learner`,
:func:`rlcourse.sweep.sweep`, the command line (``rlcourse train NAME``, whose
flags come from the config's fields) and the checkpoints
(:func:`rlcourse.checkpoints.policy_classes`). The registry names modules and does
not import them, so ``rlcourse --help`` imports no learner.

>>> learner("ppo").config.for_env("Pendulum-v1").gsde  # PPO's preset
True
>>> sorted(name for name, spec in LEARNERS.items() if spec.kind == "env")
['a2c', 'ddpg', 'dqn', 'ppo', 'reinforce', 'sac', 'td3']
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import importlib
import inspect
import textwrap
import typing
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, ClassVar

from rlcourse.envs import check_env_spaces
from rlcourse.errors import ConfigError
from rlcourse.validation import (STATISTICS, check_choice, check_counts_and_flags, check_hidden,
                                 check_learning_rate, check_max_grad_norm, check_unit_interval, field_types)

if TYPE_CHECKING:
    import torch

__all__ = ["LearnerConfig", "ReplayConfig", "LearnerResult", "Learner", "LEARNERS", "learner", "env_learners", "field_types",
           "field_docs"]


@dataclass
class LearnerConfig:
    """The fields every learner's config has; a learner's ``Config`` subclasses it, sets its own defaults and adds
    its own fields. Every field is checked when the config is made (:meth:`check` adds the learner's checks)."""

    algo: ClassVar[str] = ""
    """The learner's name, as in ``LEARNERS``, in summaries and in checkpoints' records."""
    presets: ClassVar[dict[str, dict]] = {}
    """Fields tuned for an env other than the defaults' (env id -> field -> value); :meth:`for_env` applies them."""
    by_episode: ClassVar[bool] = False
    """Whether the learner counts its progress in episodes (REINFORCE) rather than in env steps."""
    discrete_only: ClassVar[bool] = True
    """Whether the learner needs Discrete actions (else it takes Box actions too)."""
    continuous_only: ClassVar[bool] = False
    """Whether the learner needs continuous (Box) actions; a Discrete env is refused with a pointer to DQN or
    PPO."""
    continuous_alternative: ClassVar[str | None] = None
    """The learner to name, for continuous actions, when a ``discrete_only`` learner refuses them."""
    counts_from_zero: ClassVar[tuple[str, ...]] = ("seed",)
    """The whole-number fields that may be 0; every other ``int`` field must be positive."""
    choices: ClassVar[dict[str, tuple]] = {"solved_on": STATISTICS}
    """The fields that take one of a few values (field -> the values; a learner that adds its own keeps these)."""

    env_id: str = "CartPole-v1"
    """The Gymnasium id (flat Box observations)."""
    seed: int = 0
    """Seeds the networks, the action sampling and the training envs; the evaluation env gets
    ``seed + 1_000_000``."""
    gamma: float = 0.99
    r"""Discount :math:`\gamma \in [0, 1]`."""
    lr: float = 1e-3
    r"""Adam's learning rate :math:`\alpha > 0`."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the network(s)."""
    max_grad_norm: float | None = 0.5
    """Clip the gradient's global norm to this before each Adam step (None for no clipping)."""
    total_steps: int = 100_000
    """Budget in env steps (all envs together)."""
    eval_every: int = 2048
    """Evaluate every this many env steps (the protocol asks for at most 8192)."""
    eval_episodes: int = 20
    """Episodes per evaluation."""
    stop_when_solved: bool = True
    """Stop as soon as the run is solved (by ``solved_on`` and ``solved_after``)."""
    solved_on: str = "mean"
    """What of an evaluation's returns must reach the env's threshold for the run to count as solved
    (:func:`rlcourse.evaluation.solved_by`): ``"mean"``, their mean (the protocol's rule), or ``"min"``, every
    episode."""
    solved_after: int = 1
    """Evaluations in a row that must pass to count as solved."""

    @classmethod
    def for_env(cls, env_id: str, **overrides) -> LearnerConfig:
        """The config tuned for ``env_id`` (its :attr:`presets`, the defaults elsewhere), with ``overrides``."""
        return cls(env_id=env_id, **{**cls.presets.get(env_id, {}), **overrides})

    def __post_init__(self):
        check_counts_and_flags(self, self.counts_from_zero)
        self.gamma = check_unit_interval("gamma", self.gamma)
        self.hidden = check_hidden("hidden", self.hidden)
        self.lr = check_learning_rate("lr", self.lr)
        self.max_grad_norm = check_max_grad_norm("max_grad_norm", self.max_grad_norm)
        for name, values in self.choices.items():
            check_choice(name, getattr(self, name), values)
        self.check()
        # Last, as it makes the env once: a bad field fails first, and fast; the env fails here, not mid-run.
        check_env_spaces(self.env_id, self.algo.upper(), self.discrete_only, self.continuous_alternative,
                         self.continuous_only)

    def check(self) -> None:
        """The learner's own checks of its own fields (none here); a check may coerce a value, and raises
        :class:`~rlcourse.errors.ConfigError` on a bad one."""

    @property
    def solved_rule(self) -> tuple[str, int]:
        """``(statistic, consecutive)``: the rule by which a run counts as solved
        (:func:`rlcourse.evaluation.solved_by`), ``solved_on`` of ``solved_after`` evaluations in a row (by
        default the protocol's, one evaluation's mean)."""
        return self.solved_on, self.solved_after


@dataclass
class ReplayConfig(LearnerConfig):
    """The fields of a learner that trains from a replay buffer (DQN, and DDPG, TD3 and SAC through
    :class:`rlcourse.offpolicy.OffPolicyConfig`): how it collects, stores and samples transitions, and how its
    target networks follow. Each learner sets its own defaults."""

    counts_from_zero: ClassVar[tuple[str, ...]] = ("seed", "learning_starts")

    num_envs: int = 1
    """Envs stepped side by side."""
    buffer_size: int = 100_000
    """Capacity of the replay buffer, in transitions (env steps)."""
    learning_starts: int = 1000
    """Env steps of exploration stored before the first gradient step."""
    batch_size: int = 256
    """Transitions per gradient step, :math:`B`."""
    train_every: int = 64
    """Env steps between two bursts of gradient steps."""
    gradient_steps: int = 64
    """Gradient steps per burst (each on a fresh batch)."""
    tau: float = 0.005
    r"""Target update :math:`\bar\theta \leftarrow (1 - \tau)\bar\theta + \tau\theta`; 1 is a hard copy."""

    def check(self) -> None:
        """The replay fields' checks: ``tau`` in (0, 1], and a batch no larger than the buffer; a learner that
        adds its own checks calls this one too."""
        self.tau = check_unit_interval("tau", self.tau)
        if self.tau == 0:
            raise ConfigError("tau must be in (0, 1]: with tau 0 the target networks never move")
        if self.batch_size > self.buffer_size:
            raise ConfigError(f"batch_size {self.batch_size} is larger than the replay buffer "
                              f"(buffer_size {self.buffer_size}); lower it or enlarge the buffer")


@dataclass
class LearnerResult:
    """What a learner's run returns: the trained network and its history."""

    network: torch.nn.Module
    """The trained network (what a checkpoint holds)."""
    config: LearnerConfig
    """The config of the run."""
    episode_returns: list[float] = field(default_factory=list)
    """Undiscounted return of each finished training episode."""
    episode_steps: list[int] = field(default_factory=list)
    """Env steps taken (all envs together) when each of those episodes finished."""
    evaluations: list[dict] = field(default_factory=list)
    """One row per evaluation, with ``env_steps``, ``wall_s``, ``mean``, ``std``, ``min``."""
    diagnostics: list[dict] = field(default_factory=list)
    """One row per update, with ``env_steps`` and the learner's own numbers (losses, entropy, ...)."""
    env_steps: int = 0
    """Env steps taken so far (all envs together)."""
    solved: bool = False
    """Whether the run is solved, by the learner's rule (:attr:`LearnerConfig.solved_rule`)."""
    wall_s: float = 0.0
    """Seconds since the start of the run."""

    @property
    def algo(self) -> str:
        """The learner that made this result (its config's :attr:`~LearnerConfig.algo`)."""
        return self.config.algo

    @property
    def episodes(self) -> int:
        """Finished training episodes."""
        return len(self.episode_returns)

    @property
    def final_eval_mean(self) -> float:
        """The mean return of the last evaluation (NaN before the first)."""
        return self.evaluations[-1]["mean"] if self.evaluations else float("nan")

    def summary(self) -> dict:
        """The JSON summary printed by ``rlcourse train --json``."""
        return {"algo": self.algo, "env": self.config.env_id, "seed": self.config.seed, "solved": self.solved,
                "episodes": self.episodes, "env_steps": self.env_steps, "wall_s": round(self.wall_s, 3),
                "final_eval_mean": self.final_eval_mean, "config": asdict(self.config)}


@dataclass(frozen=True)
class Learner:
    """One entry of :data:`LEARNERS`: where a learner lives, imported only when it is used."""

    module: str
    """The module that holds the learner's ``Config`` and ``train``, such as ``rlcourse.ppo``."""
    network: str
    """The class of the network it trains, as ``module.Class`` (checkpoints rebuild it)."""
    help: str
    """One line for ``rlcourse train --help``."""
    kind: str = "env"
    """``env`` (trained on a Gymnasium env by :func:`rlcourse.runs.train_learner`) or ``game`` (self-play on a
    board game, by :func:`rlcourse.runs.train_alphazero`)."""

    @property
    def config(self) -> type:
        """The learner's config class (imports its module)."""
        return importlib.import_module(self.module).Config

    @property
    def train(self):
        """The learner's ``train(config, callback=None)`` (imports its module)."""
        return importlib.import_module(self.module).train

    def network_class(self) -> type:
        """The class of the network the learner trains (imports its module)."""
        module, _, name = self.network.rpartition(".")
        return getattr(importlib.import_module(module), name)


#: Every learner, by name. Adding a learner is its module and one line here.
LEARNERS: dict[str, Learner] = {
    "reinforce": Learner("rlcourse.reinforce", "rlcourse.nets.CategoricalPolicy",
                         "REINFORCE with a softmax policy (discrete actions)"),
    "a2c": Learner("rlcourse.a2c", "rlcourse.nets.ActorCritic",
                   "advantage actor-critic with GAE (discrete or continuous actions)"),
    "ppo": Learner("rlcourse.ppo", "rlcourse.nets.ActorCritic",
                   "PPO with the clipped objective (discrete or continuous actions)"),
    "dqn": Learner("rlcourse.dqn", "rlcourse.nets.QNetwork",
                   "deep Q-network with Double DQN and a replay buffer (discrete actions)"),
    "ddpg": Learner("rlcourse.ddpg", "rlcourse.nets.DeterministicActor",
                    "deep deterministic policy gradient with replay (continuous actions)"),
    "td3": Learner("rlcourse.td3", "rlcourse.nets.DeterministicActor",
                   "TD3: DDPG with clipped double Q, delayed actor and target smoothing (continuous actions)"),
    "sac": Learner("rlcourse.sac", "rlcourse.nets.SquashedGaussianActor",
                   "soft actor-critic with automatic temperature (continuous actions)"),
    "alphazero": Learner("rlcourse.alphazero", "rlcourse.nets.PolicyValueNet",
                         "AlphaZero-style self-play for a board game", kind="game"),
}


def env_learners() -> list[str]:
    """The names of the learners trained on a Gymnasium env (what ``train_learner`` and sweeps run)."""
    return [name for name, spec in LEARNERS.items() if spec.kind == "env"]


def learner(name: str, kind: str = "env") -> Learner:
    """The registered learner ``name`` of this ``kind``; an unknown name is a one-line
    :class:`~rlcourse.errors.ConfigError` that lists the known ones.

    >>> learner("sarsa")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: unknown learner 'sarsa';
    use reinforce, a2c, ppo, dqn, ddpg, td3 or sac
    """
    spec = LEARNERS.get(name)
    if spec is None or spec.kind != kind:
        names = [n for n, s in LEARNERS.items() if s.kind == kind]
        other = "" if spec is None else f" ({name} trains with rlcourse train {name})"
        raise ConfigError(f"unknown learner {name!r}; use {', '.join(names[:-1])} or {names[-1]}{other}")
    return spec


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass ``cls`` and of its bases (the text after the field's line),
    by field name; what ``rlcourse train NAME --help`` shows.

    >>> field_docs(LearnerConfig)["eval_episodes"]
    'Episodes per evaluation.'
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs
