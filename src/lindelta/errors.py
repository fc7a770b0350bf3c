"""lindelta's own exception types.

Every error that lindelta raises on purpose is a :class:`LindeltaError`; the
CLI prints its message (no traceback) and exits with status 2. Subclasses say
which part of the input was wrong.
"""

from __future__ import annotations


class LindeltaError(Exception):
    """Base class of every error lindelta raises on purpose."""


class ParameterError(LindeltaError, ValueError):
    """A robot, model, controller or simulation parameter is not allowed.

    Attributes
    ----------
    keys : tuple of str
        The parameter names the error is about (may be empty), as data: the
        configuration layer maps them to file, table and key without reading
        the message.
    reason : str
        What is wrong, without the parameter's name (the message is
        ``"<name> <reason>"`` when one key is given).
    """

    def __init__(self, message: str, keys=(), reason: str | None = None):
        super().__init__(message)
        self.keys = (keys,) if isinstance(keys, str) else tuple(keys)
        self.reason = message if reason is None else reason


class ConfigError(LindeltaError, ValueError):
    """A configuration file is missing, malformed or holds a bad value.

    Attributes
    ----------
    source : str or None
        The file (or ``<dict>`` / override description) the value came from.
    table : str or None
        Dotted table name, e.g. ``"controller"`` or ``"controller.model_robot"``.
    key : str or None
        The offending key in that table.
    reason : str
        The message without the ``source: [table] key:`` prefix.
    """

    def __init__(self, message: str, source=None, table=None, key=None, reason=None):
        super().__init__(message)
        self.source, self.table, self.key = source, table, key
        self.reason = message if reason is None else reason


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


class Interrupted(KeyboardInterrupt):
    """A Ctrl-C that says what it left: ``str()`` is the message for the user
    (what is saved where, and how to go on). It is a KeyboardInterrupt, so
    code that catches that catches this too; the CLI prints the message and
    exits with status 130."""

    @classmethod
    def runs_saved(cls, saved: int, total: int, where, note: str = "") -> "Interrupted":
        """A sweep's or comparison's Ctrl-C: how many of its runs are in its
        journal, and that the same command resumes."""
        return cls(f"interrupted; {saved} of {total} runs are saved in {where}{note}: run the "
                   f"same command again to resume")
