"""``lindelta tune``: one controller's gains tuned on a scenario (differential evolution)."""

from __future__ import annotations

from ._args import add_executor_options


def add_parser(sub):
    p = sub.add_parser("tune")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    add_executor_options(p)
    p.add_argument("--force", action="store_true", help="write into a non-empty directory")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..compare.tune import run as run_tune

    return run_tune(args)
