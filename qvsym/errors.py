"""The qvsym exception hierarchy.

Every error a user can cause or meet has one of these types, and its message is one line
that says what was wrong and what to do about it. The command line prints that line and
exits with code 2 (bad input) or 1 (a numerical failure that was reported).
"""

__all__ = [
    "QvsymError",
    "InputError",
    "ModelError",
    "GenerationError",
    "ConvergenceError",
]


class QvsymError(Exception):
    """Base class of all qvsym errors."""

    exit_code = 2


class InputError(QvsymError, ValueError):
    """A value given by the user is unusable (a range, an option, a parameter value)."""


class ModelError(InputError):
    """A model declaration is invalid (unknown symbol, bad syntax, non-periodic force ...)."""


class GenerationError(QvsymError):
    """Code generation refused or failed (for example a term with no closed form)."""


class ConvergenceError(QvsymError):
    """A numerical method did not converge or diverged.

    ``partial`` holds what was computed before the failure (a partial curve, a partial
    simulation), so that the work is kept.
    """

    exit_code = 1

    def __init__(self, message, partial=None):
        super().__init__(message)
        self.partial = partial
