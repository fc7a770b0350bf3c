"""``lindelta workspace``: workspace numbers, maps and figures of a robot."""

from __future__ import annotations

from ._args import whole_count


def add_parser(sub):
    p = sub.add_parser(
        "workspace",
        description="Reachable volume, largest inscribed vertical cylinder, extent, maps of "
                    "cond(J) and of the force and velocity capability, figures.")
    p.add_argument("config", help="TOML file with a [robot] table (a cycle or an experiment "
                                  "file works)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--points", type=whole_count, default=1_000_000,
                   help="grid size, a whole number (1000 to 2e7; default 1e6)")
    p.add_argument("--force", action="store_true", help="overwrite earlier lindelta results")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..workspace import run as run_workspace

    return run_workspace(args)
