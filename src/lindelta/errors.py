"""lindelta's own exception types.

Every error that lindelta raises on purpose is a :class:`LindeltaError`; the
CLI prints its message (no traceback) and exits with status 2. Subclasses say
which part of the input was wrong.
"""

from __future__ import annotations


class LindeltaError(Exception):
    """Base class of every error lindelta raises on purpose."""


class ParameterError(LindeltaError, ValueError):
    """A robot, model, controller or simulation parameter is not allowed."""


class ConfigError(LindeltaError, ValueError):
    """A configuration file is missing, malformed or holds a bad value."""


class WorkspaceError(LindeltaError, ValueError):
    """A point, joint vector or trajectory leaves the robot's workspace."""


class SimulationError(LindeltaError, RuntimeError):
    """A simulation stopped early (NaN force, diverging plant, broken physics).

    Attributes
    ----------
    result : SimResult or None
        The samples recorded up to the failure, marked incomplete.
    """

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class OutputError(LindeltaError, OSError):
    """An output directory cannot be written or would overwrite results."""
