"""The ``lindelta`` console script's entry point, outside the package.

Importing :mod:`lindelta` loads numpy, numba and the plug-ins, which takes a
second or two; a Ctrl-C in that time would end in a KeyboardInterrupt
traceback before :func:`lindelta.cli.main` could catch it, and MuJoCo's
import starts a short-lived Python subprocess (GLFW's library probe) that a
terminal's Ctrl-C, sent to the whole process group, would make print one of
its own. So SIGINT is blocked while lindelta and its plug-ins import (a
blocked signal stays blocked in the children started meanwhile) and
unblocked afterwards, when a Ctrl-C that came in the meantime is delivered
here: the CLI's one line "lindelta: interrupted", exit status 130. Once
the command has returned, SIGINT is ignored: its exit status stands.
"""

# First, with the C module alone: ``signal`` itself imports enum and
# functools, time in which a Ctrl-C would still end in a traceback. What
# remains unguarded is the interpreter's own start-up, before this file runs.
import _signal

_BLOCKED = hasattr(_signal, "pthread_sigmask")
_OLD_MASK = _signal.pthread_sigmask(_signal.SIG_BLOCK, {_signal.SIGINT}) if _BLOCKED else None

import sys  # noqa: E402


def main() -> int:
    try:
        try:
            from lindelta.cli import main as cli_main
            from lindelta.plants import mujoco as _mujoco  # noqa: F401  (imports MuJoCo)
        finally:
            if _BLOCKED:
                _signal.pthread_sigmask(_signal.SIG_SETMASK, _OLD_MASK)  # a pending Ctrl-C lands here
    except KeyboardInterrupt:
        print("lindelta: interrupted", file=sys.stderr, flush=True)
        return 130
    try:
        return cli_main()
    finally:
        # The command is done and its exit status stands. A Ctrl-C in the
        # interpreter's shutdown that follows (threads joined, atexit, and
        # then Python's own SIGINT handler reset to the default) would print
        # "Exception ignored ... KeyboardInterrupt" or end the process by
        # SIGINT (exit -2) after a complete run: the campaign saw one such
        # sweep. Ignored, not blocked, so that no other thread can take it.
        _signal.signal(_signal.SIGINT, _signal.SIG_IGN)
