"""``lindelta plot``: the figures of a result directory."""

from __future__ import annotations

from . import EXIT_OK
from ._args import parse_zoom


def add_parser(sub):
    p = sub.add_parser("plot")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.add_argument("--out", metavar="OUTDIR", default=None,
                   help="where to write the figures (default: DIR/figures)")
    p.add_argument("--zoom", metavar="T0,T1", default=None,
                   help="time window (s) of the zoom column (default: the last 90%% of the run)")
    p.add_argument("--force", action="store_true",
                   help="overwrite figures lindelta wrote there before (never other files)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..experiments.results import plot_run

    zoom = parse_zoom(args.zoom)
    written = plot_run(args.dir, args.out, zoom=zoom, force=args.force)
    print(f"wrote {len(written)} figures to {written[0].parent if written else args.out}")
    return EXIT_OK
