"""Exceptions raised by covplan; each names the argument, the rule and the value seen."""


class CovplanError(Exception):
    """Base class of every error raised by covplan."""


class InvalidGridError(CovplanError, ValueError):
    """The grid (array, ASCII text or spacing) breaks a rule."""


class InvalidProblemError(CovplanError, ValueError):
    """Start, goal or coverage set of a problem breaks a rule."""


class InvalidPathError(CovplanError, ValueError):
    """A path is not a valid cover walk of its problem."""


class InvalidOptionError(CovplanError, ValueError):
    """An option of a method (a field of its parameters) is unknown or breaks its rule."""


class UnknownMethodError(CovplanError, KeyError):
    """``covplan.solve`` was asked for a method that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class InvalidSeedError(CovplanError, TypeError, ValueError):
    """A ``seed`` is not an int >= 0, a numpy Generator or None."""
