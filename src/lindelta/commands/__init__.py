"""The subcommands of the ``lindelta`` command line, one module each.

Each module defines ``add_parser(sub)``, which adds the subcommand's options
to an argparse sub-parsers object and sets ``func`` to the function that runs
it, ``run(args) -> exit status``. The modules import nothing heavy at module
level: :mod:`lindelta.cli` imports only the module of the command that is
run, and ``--help`` imports none of numpy, numba, scipy, matplotlib or
MuJoCo. (``calibrate``, ``excite`` and ``identify`` live with their
analyses, in :mod:`lindelta.calibration.cli` and
:mod:`lindelta.identification.cli`, with the same two functions.)
"""

import sys

#: exit statuses of the command line
EXIT_OK, EXIT_FAILED_RUN, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def error_line(msg) -> None:
    """Print ``lindelta: error: MSG`` on stderr, always as one line."""
    line = " ".join(str(msg).split())
    print(f"lindelta: error: {line}", file=sys.stderr, flush=True)
