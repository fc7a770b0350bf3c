"""``lindelta animate``: a result as an animated GIF."""

from __future__ import annotations

from pathlib import Path

from . import EXIT_OK
from ._args import positive_int
from ._outputs import refuse_existing_file, result_dir


def add_parser(sub):
    p = sub.add_parser("animate")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.add_argument("--out", required=True, metavar="anim.gif")
    p.add_argument("--run", default=None, metavar="NAME",
                   help="which run of the directory (ctc or pid of a 'reproduce' directory; "
                        "default: the first)")
    p.add_argument("--fps", type=positive_int, default=None, help="frames per second")
    p.add_argument("--force", action="store_true",
                   help="replace an existing GIF (never a file of another kind)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..errors import OutputError

    out = Path(args.out)
    if out.suffix.lower() != ".gif":
        raise OutputError(f"--out {args.out!r}: animate writes an animated GIF; the file name "
                          f"must end in .gif (got {out.suffix or 'no suffix'!r})")
    rd = result_dir(args.dir)
    refuse_existing_file(out, args.force, "gif")
    from ..viz.animate import animate

    kwargs = {}
    if args.run is not None:
        kwargs["run"] = args.run
    if args.fps is not None:
        kwargs["fps"] = args.fps
    animate(rd, out, **kwargs)
    print(f"wrote {out}")
    return EXIT_OK
