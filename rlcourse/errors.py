"""The exceptions rlcourse raises for bad input.

Every error names the bad value and says what would be accepted, so that the
command line can print it as one line. They all derive from
:class:`RLCourseError`; most also derive from the built-in exception a Python
user would expect (``ValueError`` for a bad value, ``TypeError`` for a space
of the wrong kind).
"""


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


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, after the work so far was saved: the message says where (exit status 130)."""


class BackendError(RLCourseError, RuntimeError):
    """Work that the workers of a backend cannot finish: an actor that cannot start, a chunk that kills every
    worker it is given. The message names the cause."""
