"""``lindelta view``: replay a result in MuJoCo's interactive viewer."""

from __future__ import annotations

import os
import sys

from . import EXIT_OK
from ._outputs import result_dir


def add_parser(sub):
    p = sub.add_parser("view")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    rd = result_dir(args.dir)
    from ..viz.viewer import view

    view(rd)
    # MuJoCo's passive viewer can crash (SIGSEGV) while the interpreter tears
    # down after the window has closed (seen here on Xvfb with software
    # OpenGL; google-deepmind/mujoco#1265). The replay is over and nothing is
    # left to write, so end the process at once rather than report a crash.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(EXIT_OK)
