"""The ``lindelta`` console script's entry point, outside the package.

Importing :mod:`lindelta.cli` is cheap (the package's names are imported on
first use): each command imports what it uses when it starts, inside
:func:`lindelta.cli.main`, where a Ctrl-C is a KeyboardInterrupt that the
CLI turns into its one line "lindelta: interrupted", exit status 130; the
one import that starts a child process (MuJoCo's, whose GLFW probe would
print a traceback of its own on a terminal's Ctrl-C) blocks SIGINT itself
(:mod:`lindelta.plants.mujoco`). Here SIGINT is blocked while the command
line module imports, before it could catch a Ctrl-C, and unblocked
afterwards, when a Ctrl-C that came in the meantime is delivered: the same
line, the same status. Once the command has returned, SIGINT is ignored:
its exit status stands.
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
