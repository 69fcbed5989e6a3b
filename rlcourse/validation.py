"""Validation: every check of a hyperparameter or a network size, in one place.

Each check raises an error of :mod:`rlcourse.errors` (:class:`~rlcourse.errors.ConfigError`,
:class:`~rlcourse.errors.UnknownEnvError`, :class:`~rlcourse.errors.UnsupportedSpaceError`) with a message
that names the bad value and what would be accepted, so that a config fails when it is made rather than minutes
into a run, and the command line can print it as one line.

Every check has one shape, ``check_X(name, value, ...) -> value``: ``name`` is what the message calls the value
(the field's name), and the value comes back coerced (an ``int`` for a count, a ``float`` for a number, a tuple
for layer sizes), so that a config writes ``self.gamma = check_unit_interval("gamma", self.gamma)``. The rule for
numbers is one and strict (:func:`is_number`): an int or a float, NumPy's included; a bool or a string such as
``"0.9"`` is refused rather than converted.

The checks of an env id and of an env's spaces live with the envs they check, in :mod:`rlcourse.envs`
(:func:`~rlcourse.envs.check_env_id`, :func:`~rlcourse.envs.check_env_spaces`, ...): this module imports no env
library, so a module that checks only numbers (features, Blackjack, Monte Carlo) does not load Gymnasium.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import typing
from collections.abc import Sequence

import numpy as np

from rlcourse.errors import ConfigError, shown

__all__ = ["MAX_WHOLE", "MAX_LAYERS", "STATISTICS", "is_number", "check_positive", "check_seed", "check_memory", "available_memory",
           "check_non_negative", "check_unit_interval", "check_step_size",
           "check_learning_rate", "check_positive_finite", "check_finite", "check_coefficient", "check_max_grad_norm",
           "check_hidden", "check_flag", "check_choice", "field_types", "check_counts_and_flags"]


def is_number(value) -> bool:
    """The one rule for what counts as a number: an int or a float (NumPy's too), and not a bool or a string.

    ``"0.9"`` is text and ``True`` a flag; neither is turned into a number.

    >>> is_number(0.9), is_number(np.float32(0.9)), is_number("0.9"), is_number(True)
    (True, True, False, False)
    """
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _is_whole(value) -> bool:
    """An int (a NumPy integer too), and not a bool: ``2.5``, ``"3"`` and ``True`` are not counts."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


MAX_WHOLE = 2**63 - 1
"""A count or a seed is at most this, :math:`2^{63} - 1`, what a 64-bit signed integer holds (torch's
``manual_seed`` and NumPy's int64 take no more)."""


MAX_LAYERS = 100
"""The most hidden layers (or residual blocks) a network may have; the course's have two to four."""


def _refuse(name: str, what: str, value) -> ConfigError:
    """The one-line error: ``{name} must be {what}, got {value}``, saying so when the value is not a number."""
    shown_ = shown(value)
    kind = "" if is_number(value) or value is None else f" (a {type(value).__name__}, not a number)"
    return ConfigError(f"{name} must be {what}, got {shown_}{kind}")


def check_positive(name: str, value) -> int:
    """``value`` must be a whole number from 1 to :data:`MAX_WHOLE` (a count); returns it as an ``int``.

    >>> check_positive("epochs", np.int64(3))
    3
    >>> check_positive("epochs", 2.5)
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: epochs must be a positive whole number, got 2.5
    """
    if not _is_whole(value) or value < 1:
        raise _refuse(name, "a positive whole number", value)
    if value > MAX_WHOLE:
        raise _refuse(name, "a positive whole number below 2**63", value)
    return int(value)


def check_non_negative(name: str, value) -> int:
    """``value`` must be a whole number from 0 to :data:`MAX_WHOLE` (a count that may be 0); returns it as an
    ``int``."""
    if not _is_whole(value) or value < 0:
        raise _refuse(name, "a whole number, 0 or more", value)
    if value > MAX_WHOLE:
        raise _refuse(name, "a whole number below 2**63", value)
    return int(value)


def check_seed(name: str, value) -> int:
    """A seed: a whole number from 0 to :data:`MAX_WHOLE` (NumPy refuses negative seeds, and torch's
    ``manual_seed`` overflows at 2**64); the one rule for seeds, a config's and the command line's.

    >>> check_seed("seed", 2**63)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: seed must be a whole number from 0 to 2**63 - 1,
    got 9223372036854775808
    """
    if not _is_whole(value) or not 0 <= value <= MAX_WHOLE:
        raise _refuse(name, "a whole number from 0 to 2**63 - 1", value)
    return int(value)


def available_memory() -> int:
    """The bytes of memory this machine has free now (Linux's ``MemAvailable``; elsewhere the free pages, or
    16 GiB if the system does not say)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 16 * 2**30


def check_memory(name: str, value: int, fix: str) -> int:
    """Refuse ``name`` (what is to be allocated) if its ``value`` bytes are more than half the memory free now
    (:func:`available_memory`), before anything is allocated: the one-line error names the size, the bound and
    ``fix``; returns ``value``.

    >>> check_memory("a replay buffer", 10**18, "lower buffer_size")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: a replay buffer needs 1000000000.0 GB...
    """
    free = available_memory()
    if value > free / 2:
        raise ConfigError(f"{name} needs {value / 1e9:.1f} GB, more than half the {free / 1e9:.1f} GB this "
                          f"machine has free; {fix}")
    return value


def check_unit_interval(name: str, value) -> float:
    """``value`` must be a number in [0, 1] (a discount, a probability, a weight); returns it as a ``float``.

    >>> check_unit_interval("gamma", 1)
    1.0
    >>> check_unit_interval("gamma", "0.9")
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: gamma must be in [0, 1], got '0.9' (a str, not a number)
    """
    if not (is_number(value) and 0 <= value <= 1):
        raise _refuse(name, "in [0, 1]", value)
    return float(value)


def check_step_size(name: str, value) -> float:
    """``value`` must be a number in (0, 1] (a tabular step size, such as alpha); returns it as a ``float``."""
    if not (is_number(value) and 0 < value <= 1):
        raise _refuse(name, "in (0, 1]", value)
    return float(value)


def check_positive_finite(name: str, value) -> float:
    """``value`` must be a positive, finite number; returns it as a ``float``."""
    if not (is_number(value) and 0 < value < math.inf):
        raise _refuse(name, "a positive, finite number", value)
    return float(value)


def check_learning_rate(name: str, value) -> float:
    """A learning rate must be a positive, finite number (an infinite one turns every weight into NaN).

    >>> check_learning_rate("value_lr", float("inf"))  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: the learning rate value_lr must be a positive,
    finite number, got inf
    """
    return check_positive_finite("the learning rate" if name == "lr" else f"the learning rate {name}", value)


def check_finite(name: str, value) -> float:
    """``value`` must be a finite number, of either sign (a logarithm, such as a policy's initial log standard
    deviation); returns it as a ``float``.

    >>> check_finite("log_std_init", -0.5)
    -0.5
    >>> check_finite("log_std_init", float("nan"))
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: log_std_init must be a finite number, got nan
    """
    if not (is_number(value) and math.isfinite(value)):
        raise _refuse(name, "a finite number", value)
    return float(value)


def check_coefficient(name: str, value) -> float:
    """``value`` must be a finite number, 0 or more (a loss term's weight, such as the entropy bonus's or the value
    loss's); returns it as a ``float``.

    >>> check_coefficient("vf_coef", 0.5)
    0.5
    >>> check_coefficient("vf_coef", -1)
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: vf_coef must be a finite number >= 0, got -1
    """
    if not (is_number(value) and 0 <= value < math.inf):
        raise _refuse(name, "a finite number >= 0", value)
    return float(value)


def check_max_grad_norm(name: str, value) -> float | None:
    """A gradient-clipping norm must be a positive, finite number, or None for no clipping (a negative one
    would flip the gradient, and 0 would erase it).

    >>> (check_max_grad_norm("max_grad_norm", None) is None,
    ...  check_max_grad_norm("max_grad_norm", 1))
    (True, 1.0)
    >>> check_max_grad_norm("max_grad_norm", -0.5)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: max_grad_norm must be a positive, finite number,
    got -0.5
    """
    return None if value is None else check_positive_finite(name, value)


def check_hidden(name: str, value: int | Sequence[int]) -> tuple[int, ...]:
    """``value`` must be layer sizes, positive whole numbers (one size alone is one layer); returns them as a
    tuple of ``int``.

    >>> check_hidden("hidden", [64, np.int64(64)])
    (64, 64)
    >>> check_hidden("hidden", (16, 0))  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: hidden sizes must be positive integers below 2**63,
    got (16, 0)

    A size is at most :data:`MAX_WHOLE`, and there are at most :data:`MAX_LAYERS` of them; whether the network fits in memory is checked where it is built
    (:func:`rlcourse.nets.mlp`).
    """
    sizes = (value,) if _is_whole(value) else tuple(value) if isinstance(value, (Sequence, np.ndarray)) else None
    if not sizes or any(not _is_whole(h) or not 0 < h <= MAX_WHOLE for h in sizes):
        raise ConfigError(f"{name} sizes must be positive integers below 2**63, got {shown(value)}")
    if len(sizes) > MAX_LAYERS:
        raise ConfigError(f"{name} must be at most {MAX_LAYERS} layers, got {len(sizes)}")
    return tuple(int(h) for h in sizes)


def check_flag(name: str, value) -> bool:
    """``value`` must be True or False (a NumPy bool too); ``"no"`` and ``0`` are not flags.

    >>> check_flag("gate", "no")
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: gate must be True or False, got 'no'
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must be True or False, got {value!r}")
    return bool(value)


STATISTICS = ("mean", "min")
"""The statistics of an evaluation's returns that a stopping rule may compare with the threshold, the mean
(the protocol) or the minimum (every episode must reach the threshold): the values of a config's ``solved_on``
and of :func:`rlcourse.evaluation.solved_by`'s ``statistic``."""


def check_choice(name: str, value, choices: Sequence):
    """``value`` must be one of ``choices``; returns it.

    >>> check_choice("statistic", "median", ("mean", "min"))
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: statistic must be one of 'mean', 'min', got 'median'
    """
    flags = any(isinstance(c, (bool, np.bool_)) for c in choices)
    if value not in choices or (isinstance(value, (bool, np.bool_)) and not flags):  # True == 1, but not a choice 1
        raise ConfigError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


@functools.cache
def field_types(cls: type) -> dict[str, object]:
    """The fields of a dataclass ``cls`` and their types (resolved from the annotations' text), in order.

    >>> from rlcourse.learner import LearnerConfig
    >>> field_types(LearnerConfig)["max_grad_norm"]
    float | None
    """
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def check_counts_and_flags(config, counts_from_zero: tuple[str, ...] = ("seed",)) -> None:
    """Check every ``int`` field of the dataclass ``config`` (:func:`check_positive`, or :func:`check_non_negative`
    for those named in ``counts_from_zero``) and every ``bool`` field (:func:`check_flag`), by the field's type,
    and write back the coerced values; the one check a config's ``__post_init__`` runs over all its fields."""
    for name, kind in field_types(type(config)).items():
        if kind is int:
            check = (check_seed if name == "seed" else check_non_negative if name in counts_from_zero
                     else check_positive)
            setattr(config, name, check(name, getattr(config, name)))
        elif kind is bool:
            setattr(config, name, check_flag(name, getattr(config, name)))
