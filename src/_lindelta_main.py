"""The ``lindelta`` console script's entry point, outside the package.

Importing :mod:`lindelta` loads numpy, numba and the plug-ins, which takes a
second or two; a Ctrl-C in that time would end in a KeyboardInterrupt
traceback before :func:`lindelta.cli.main` could catch it. This module
imports nothing heavy itself, so it can turn that Ctrl-C into the CLI's own
"interrupted" line and exit status 130.
"""

import sys


def main() -> int:
    try:
        from lindelta.cli import main as cli_main
    except KeyboardInterrupt:
        print("lindelta: interrupted", file=sys.stderr, flush=True)
        return 130
    return cli_main()
