"""The evaluation protocol: when is an environment "solved"?

Every learner in the course is judged the same way (``shared/BENCHMARKS.md``):
at each evaluation point, play ``episodes`` fresh episodes (20 by default) on
a separate evaluation env with its own seed, acting with the distribution's
mode (the argmax for discrete actions); the env counts as solved when their
mean return reaches the threshold below. A learner's config may ask for a
stricter rule (:func:`solved_by`): every episode of an evaluation at the
threshold, or several passing evaluations in a row.

The episodes of one evaluation run side by side in a vector env, so an
evaluation of CartPole costs one batched forward pass per time step rather
than one per episode and step.

>>> SOLVED_AT["CartPole-v1"]
475.0
>>> evaluator = Evaluator("CartPole-v1", episodes=5, seed=123)
>>> # push towards the lean
>>> result = evaluator(lambda obs: (obs[:, 2] > 0).astype(int))
>>> result.episodes, bool(result.mean > 25)
(5, True)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rlcourse.envs import check_env_id, make_vec_env
from rlcourse.validation import STATISTICS, check_choice, check_positive

__all__ = ["SOLVED_AT", "EVAL_SEED_OFFSET", "STATISTICS", "solved_threshold", "solved_by", "EvalResult",
           "Evaluator", "evaluate", "record_evaluation", "EvaluationSchedule"]

#: Mean return over 20 greedy evaluation episodes at which an env counts as solved.
SOLVED_AT = {"CartPole-v1": 475.0, "Pendulum-v1": -200.0, "Acrobot-v1": -100.0}

#: An evaluation env for a run with seed ``s`` is seeded with ``s + EVAL_SEED_OFFSET``,
#: far away from every training seed.
EVAL_SEED_OFFSET = 1_000_000


def solved_threshold(env_id: str) -> float | None:
    """The protocol's threshold for ``env_id``, else Gymnasium's ``reward_threshold`` (may be None)."""
    if env_id in SOLVED_AT:
        return SOLVED_AT[env_id]
    return check_env_id(env_id).reward_threshold




def solved_by(evaluations: Sequence[Mapping[str, float]], threshold: float | None, consecutive: int = 1,
              statistic: str = "mean") -> bool:
    r"""Whether a run is solved after its latest evaluation: its last ``consecutive`` evaluations all have
    ``statistic`` (``"mean"`` or ``"min"`` of their returns) at or above ``threshold``.

    With :math:`G_{k,1}, \dots, G_{k,n}` the returns of evaluation :math:`k`, :math:`s_k` their mean (or
    their minimum) and :math:`c` = ``consecutive``, the run is solved at evaluation :math:`k` when
    :math:`k \ge c` and :math:`\min(s_{k-c+1}, \dots, s_k) \ge` ``threshold``. The protocol is the mean
    with :math:`c = 1`: the first passing evaluation. The mean of :math:`n = 20` returns is fooled by a
    policy that usually balances and sometimes falls early; asking every episode to reach the threshold
    (the minimum) is not, and a larger :math:`c` asks the policy to stay above the line while it keeps
    training, at the cost of at least :math:`c - 1` more evaluation intervals.

    Args:
        evaluations: the run's evaluation rows so far, oldest first, each with the keys ``"mean"`` and
            ``"min"`` (as :func:`record_evaluation` writes them).
        threshold: the env's threshold (:func:`solved_threshold`); ``None`` is never reached.
        consecutive: :math:`c \ge 1`.
        statistic: ``"mean"`` or ``"min"``.

    >>> runs = [{"mean": 476.0, "min": 20.0}, {"mean": 470.0, "min": 310.0},
    ...         {"mean": 496.0, "min": 480.0}]
    >>> # a lucky mean
    >>> solved_by(runs[:1], 475.0), solved_by(runs[:1], 475.0, statistic="min")
    (True, False)
    >>> (solved_by(runs, 475.0, statistic="min"),
    ...  solved_by(runs, 475.0, consecutive=2))
    (True, False)
    """
    consecutive = check_positive("consecutive", consecutive)
    statistic = check_choice("statistic", statistic, STATISTICS)
    if threshold is None or len(evaluations) < consecutive:
        return False
    return min(e[statistic] for e in evaluations[-consecutive:]) >= threshold


@dataclass(frozen=True)
class EvalResult:
    """The returns of one evaluation, one per episode."""

    returns: np.ndarray

    @property
    def episodes(self) -> int:
        return len(self.returns)

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        return float(np.std(self.returns))

    @property
    def min(self) -> float:
        return float(np.min(self.returns))


class Evaluator:
    """Plays ``episodes`` episodes at a time on its own vector env.

    The env is seeded once, when the evaluator is made; each call continues its
    random stream, so every evaluation sees fresh initial states and a fixed
    seed gives the same sequence of evaluations.

    Args:
        env_id: the Gymnasium id.
        episodes: episodes per evaluation, all played at once.
        seed: seed of the evaluation env (use one no training env uses).
    """

    def __init__(self, env_id: str, episodes: int = 20, seed: int = EVAL_SEED_OFFSET):
        self.env_id, self.episodes = env_id, check_positive("episodes", episodes)
        self.envs = make_vec_env(env_id, self.episodes, seed=seed)

    def __call__(self, act: Callable[[np.ndarray], np.ndarray],
                 finished: Callable[[int], object] | None = None) -> EvalResult:
        """Play one episode per copy with ``act`` (a batch of observations to a batch of actions);
        ``finished(n)``, if given, is called when ``n`` more episodes have ended (a progress bar's update)."""
        obs, _ = self.envs.reset()
        returns = np.zeros(self.episodes)
        done = np.zeros(self.episodes, dtype=bool)
        while not done.all():
            obs, reward, terminated, truncated, _ = self.envs.step(act(obs))
            returns += np.where(done, 0.0, reward)
            ended = (terminated | truncated) & ~done
            done |= ended
            if finished is not None and ended.any():
                finished(int(ended.sum()))
        return EvalResult(returns)

    def close(self) -> None:
        self.envs.close()


EVAL_BATCH = 100
"""The most env copies :func:`evaluate` makes at once; more episodes are played in batches of this many."""


def evaluate(act: Callable[[np.ndarray], np.ndarray], env_id: str, episodes: int = 20,
             seed: int = EVAL_SEED_OFFSET, progress: bool = False) -> EvalResult:
    """One evaluation of ``episodes`` fresh episodes; see :class:`Evaluator`.

    At most ``EVAL_BATCH`` env copies exist at once: more episodes are played in batches on the same
    copies (each batch continues their random stream; the last batch's surplus episodes are dropped), so
    ``episodes`` up to ``EVAL_BATCH`` give the same returns as one :class:`Evaluator`. ``progress`` shows
    a progress bar of the episodes on stderr.
    """
    episodes = check_positive("episodes", episodes)
    evaluator = Evaluator(env_id, min(episodes, EVAL_BATCH), seed)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=episodes, desc=f"evaluate {env_id}", unit="episode")
    try:
        returns: list[np.ndarray] = []
        while sum(map(len, returns)) < episodes:
            left = episodes - sum(map(len, returns))
            batch = evaluator(act, None if bar is None else lambda n: bar.update(min(n, episodes - bar.n)))
            returns.append(batch.returns[:left])
        return EvalResult(np.concatenate(returns))
    finally:
        evaluator.close()
        if bar is not None:
            bar.close()


def record_evaluation(result, evaluator: Evaluator, act: Callable[[np.ndarray], np.ndarray], start: float,
                      threshold: float | None, consecutive: int = 1, statistic: str = "mean", **where) -> bool:
    """One evaluation point of a training run: evaluate ``act``, stamp ``result.wall_s`` (seconds since
    ``start``, a ``time.perf_counter()`` reading), append ``{**where, "wall_s", "mean", "std", "min"}`` to
    ``result.evaluations``, and return whether the run is now solved by the rule ``consecutive``,
    ``statistic`` (:func:`solved_by`; the defaults are the protocol's: this evaluation's mean)."""
    ev = evaluator(act)
    result.wall_s = time.perf_counter() - start
    result.evaluations.append({**where, "wall_s": result.wall_s, "mean": ev.mean, "std": ev.std, "min": ev.min})
    return solved_by(result.evaluations, threshold, consecutive, statistic)


class EvaluationSchedule:
    """When a training loop evaluates, how it records the evaluation, and when it stops: the part of a
    learner's loop that every learner shares.

    The loop calls :meth:`after` once per unit of training (an update, an episode, a burst of gradient steps),
    and stops when it returns True; :meth:`close` ends the run. The evaluations follow the protocol: every
    ``config.eval_every`` env steps (episodes, for a learner whose config says ``by_episode``) and at the end of
    the budget, ``config.eval_episodes`` greedy episodes on an env seeded with
    ``config.seed +`` :data:`EVAL_SEED_OFFSET`, the run solved by the config's rule
    (:attr:`~rlcourse.learner.LearnerConfig.solved_rule`).

    Args:
        config: the learner's config (a :class:`~rlcourse.learner.LearnerConfig`).
        start: the run's ``time.perf_counter()`` at its start (wall times count from it).

    >>> from rlcourse.learner import LearnerConfig, LearnerResult
    >>> config = LearnerConfig(eval_every=100, eval_episodes=2)
    >>> schedule = EvaluationSchedule(config, time.perf_counter())
    >>> result = LearnerResult(None, config)
    >>> def push_left(obs):  # the pole falls at once: never solved
    ...     return np.zeros(len(obs), dtype=int)
    >>> for steps in (50, 100, 150, 200):
    ...     result.env_steps = steps
    ...     stop = schedule.after(result, lambda: push_left, steps)
    >>> # evaluated at 100 and 200 steps
    >>> [row["env_steps"] for row in result.evaluations], stop
    ([100, 200], False)
    >>> schedule.close(result)
    """

    def __init__(self, config, start: float):
        self.config, self.start = config, start
        self.evaluator = Evaluator(config.env_id, config.eval_episodes, seed=config.seed + EVAL_SEED_OFFSET)
        self.threshold = solved_threshold(config.env_id)
        self.statistic, self.consecutive = config.solved_rule
        self.next = config.eval_every
        """The progress (env steps, or episodes) at which the next evaluation is due."""

    def due(self, progress: int, last: bool = False) -> bool:
        """Whether an evaluation is due at ``progress`` env steps (episodes, for a ``by_episode`` learner), or
        because this is the ``last`` unit of the budget."""
        return progress >= self.next or last

    def evaluate(self, result, act: Callable[[np.ndarray], np.ndarray], **where) -> None:
        """Evaluate ``act`` now, append the row (``where``, then ``env_steps``, ``wall_s``, ``mean``, ``std``,
        ``min``) to ``result.evaluations``, and mark ``result.solved`` once the rule is met."""
        self.next += self.config.eval_every
        reached = record_evaluation(result, self.evaluator, act, self.start, self.threshold, self.consecutive,
                                    self.statistic, **where, env_steps=result.env_steps)
        result.solved = result.solved or reached  # solved once the rule was met

    def after(self, result, actor: Callable[[], Callable[[np.ndarray], np.ndarray]], progress: int,
              last: bool = False, callback: Callable | None = None, **where) -> bool:
        """After one unit of training: evaluate if due (``actor()`` makes the acting function, only then),
        call ``callback(result)``, and return whether the loop should stop (solved, and the config says to
        stop when solved)."""
        if self.due(progress, last):
            self.evaluate(result, actor(), **where)
        if callback is not None:
            callback(result)
        return result.solved and self.config.stop_when_solved

    def close(self, result, *envs) -> None:
        """End the run: close the evaluation env and the training ``envs``, and stamp ``result.wall_s``."""
        for env in envs:
            env.close()
        self.evaluator.close()
        result.wall_s = time.perf_counter() - self.start
