"""The exceptions rlcourse raises for bad input.

Every error names the bad value and says what would be accepted, so that the
command line can print it as one line. They all derive from
:class:`RLCourseError`; most also derive from the built-in exception a Python
user would expect (``ValueError`` for a bad value, ``TypeError`` for a space
of the wrong kind). :func:`shown` writes a bad value as a message shows it.
"""

import math



class RLCourseError(Exception):
    """Base class of the errors that rlcourse raises for bad input."""


class ConfigError(RLCourseError, ValueError):
    """A hyperparameter or option outside its valid range."""


class UnknownEnvError(RLCourseError, ValueError):
    """An environment id that Gymnasium does not know."""


class UnsupportedSpaceError(RLCourseError, TypeError):
    """An environment whose observation or action space an agent cannot handle."""


class CheckpointError(RLCourseError):
    """A checkpoint that is missing, unreadable, or does not match the request."""


class IllegalMoveError(RLCourseError, ValueError):
    """A move that the rules do not allow in the current position."""


class PositionError(RLCourseError, ValueError):
    """A board or move string that no legal game reaches, or a finished game where a move is asked for."""


class RemoteError(RLCourseError, RuntimeError):
    """Work that raised on a Ray worker: the remote cause, in one line."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, after the work so far was saved: the message says where (exit status 130)."""


class BackendError(RLCourseError, RuntimeError):
    """Work that the workers of a backend cannot finish: an actor that cannot start, a chunk that kills every
    worker it is given. The message names the cause."""


def shown(value, most: int = 60) -> str:
    """``value`` as a message shows it: a whole number of more than ``most`` digits by its length only (Python
    refuses to write an int of 4,301 digits or more as text), and any other text cut to ``most`` characters.

    >>> shown(10**5000), shown("x" * 100, most=5)
    ('a whole number of 5001 digits', "'xxxxx...' (100 characters)")
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value).bit_length() > 3 * most:
        digits = int(abs(value).bit_length() * math.log10(2)) + 1
        if 10 ** (digits - 1) > abs(value):
            digits -= 1
        return f"a whole number of {digits} digits"
    if isinstance(value, (tuple, list)):
        inner = ", ".join(shown(v, most) for v in value[:8]) + (", ..." if len(value) > 8 else "")
        return f"({inner}{',' if len(value) == 1 else ''})" if isinstance(value, tuple) else f"[{inner}]"
    text = value if isinstance(value, str) else None
    if text is not None and len(text) > most:
        return f"{text[:most]!r}"[:-1] + f"...' ({len(text)} characters)"
    return repr(value) if text is not None else str(value)
