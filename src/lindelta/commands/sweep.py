"""``lindelta sweep``: many experiments, a base config and the values to vary."""

from __future__ import annotations

from pathlib import Path

from . import EXIT_OK
from ._args import add_executor_options


def add_parser(sub):
    p = sub.add_parser("sweep")
    p.add_argument("sweep", metavar="SWEEP.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    add_executor_options(p)
    p.add_argument("--worker-timeout", type=float, default=60.0, metavar="SECONDS",
                   help="with --scheduler: how long to wait for a Dask worker (default 60)")
    p.add_argument("--force", action="store_true",
                   help="write into a directory that holds another sweep's results")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..errors import ConfigError
    from ..sweep import run_sweep

    p = Path(args.sweep)
    if not p.is_file():
        raise ConfigError(f"{args.sweep}: sweep file does not exist" if not p.exists()
                          else f"{args.sweep}: is not a file")
    summary = run_sweep(p, args.out, workers=args.workers, scheduler=args.scheduler,
                        force=args.force, worker_timeout=args.worker_timeout)
    print(f"{summary.n_runs} runs ({summary.n_resumed} already done, {summary.n_computed} "
          f"computed now): {summary.n_complete} complete, {summary.n_failed} stopped early "
          f"or refused; {summary.wall_s:.1f} s{_compile_note(summary)}; results in {args.out}")
    return EXIT_OK


def _compile_note(summary) -> str:
    """ " (2.1 s of it compiling)" when numba compiled in this process (the
    first run after an installation or an edit of lindelta's sources)."""
    c = getattr(summary, "compile_s", None)
    return f" ({c:.1f} s of it compiling)" if isinstance(c, (int, float)) and c >= 0.05 else ""

