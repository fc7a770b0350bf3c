"""``lindelta tune``: one controller's gains tuned on a scenario (differential evolution)."""

from __future__ import annotations

from ._args import WORKERS_HELP, workers


def add_parser(sub):
    p = sub.add_parser("tune")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--workers", type=workers, default=None, help=WORKERS_HELP)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster at this scheduler address (tcp://host:port; "
                        'needs pip install "lindelta[cluster]")')
    p.add_argument("--force", action="store_true", help="write into a non-empty directory")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..compare.tune import run as run_tune

    return run_tune(args)
