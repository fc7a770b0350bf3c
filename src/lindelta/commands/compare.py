"""``lindelta compare``: controllers side by side on scenarios, ranked by metric."""

from __future__ import annotations

from ._args import add_executor_options


def add_parser(sub):
    p = sub.add_parser("compare")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    add_executor_options(p)
    p.add_argument("--force", action="store_true",
                   help="start over in a directory that holds another comparison")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..compare.run import run as run_compare

    return run_compare(args)
