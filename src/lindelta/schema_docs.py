"""The key reference of ``docs/configuration.md``, generated from the schemas.

Every input file's tables are declared once, as :class:`lindelta.schema.Schema`
(or :class:`~lindelta.schema.Tagged`, a table with a ``type``) in the module
that reads them; this module writes their :meth:`~lindelta.schema.Schema.markdown`
between the markers of the reference, leaving the prose around them as it is::

    python -m lindelta.schema_docs            # rewrite docs/configuration.md
    python -m lindelta.schema_docs --check    # exit 1 if it is not up to date

A marker names the table (``<!-- keys: experiment.robot -->`` ...
``<!-- end keys -->``); :func:`tables` lists the names.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

#: the reference, from the package's source tree
DEFAULT_PATH = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"
COMMAND = "python -m lindelta.schema_docs"
_BLOCK = re.compile(r"(<!-- keys: (?P<name>[\w.]+) -->\n)(?P<body>.*?)(<!-- end keys -->)",
                    re.S)


def tables() -> dict:
    """Block name -> the schema (Schema or Tagged) it shows, for every table of
    every input file: experiment (and robot) files, sweep, compare, tune,
    cycle and geometry files."""
    from . import config, cycle
    from .calibration import report as calibration
    from .compare import spec as compare, tune
    from .sweep import spec as sweep

    out = {"experiment.top": config.TOP}
    for name in ("robot", "trajectory", "controller", "plant", "simulation", "sensor"):
        out[f"experiment.{name}"] = config.SCHEMA.table(name)
    out.update({f"robot_file.{k}": s for k, s in cycle.PLANNING.items()})
    out.update({"sweep.top": sweep.TOP, "sweep.sweep": sweep.SWEEP,
                "sweep.grid": sweep.GRID_RANGE, "sweep.random": sweep.RANDOM_DRAW,
                "compare.top": compare.COMPARE_FILE, "compare.compare": compare.COMPARE,
                "compare.scenario": compare.SCENARIO, "tune.top": tune.TUNE_FILE,
                "tune.tune": tune.TUNE, "geometry.top": calibration.GEOMETRY_FILE})
    return out


def render(text: str) -> str:
    """``text`` with every marked block replaced by its table's markdown."""
    known = tables()

    def one(m):
        name = m.group("name")
        if name not in known:
            raise KeyError(f"docs: unknown keys block {name!r}; known: {', '.join(known)}")
        return f"{m.group(1)}\n{known[name].markdown()}\n\n{m.group(4)}"
    return _BLOCK.sub(one, text)


def missing(text: str) -> list:
    """Tables of :func:`tables` that ``text`` has no block for."""
    have = {m.group("name") for m in _BLOCK.finditer(text)}
    return [n for n in tables() if n not in have]


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    check = "--check" in args
    paths = [a for a in args if a != "--check"]
    path = Path(paths[0]) if paths else DEFAULT_PATH
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        print(f"lindelta.schema_docs: cannot read {path} ({exc.strerror}); give the path of "
              f"docs/configuration.md of a source tree", file=sys.stderr)
        return 2
    new = render(text)
    gone = missing(text)
    if gone:
        print(f"{path}: no block for {', '.join(gone)}", file=sys.stderr)
        return 1
    if check:
        if new != text:
            print(f"{path} is not what the schemas give; run: {COMMAND}", file=sys.stderr)
            return 1
        return 0
    if new != text:
        path.write_text(new, encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
