"""Argument types and values shared by the subcommands."""

from __future__ import annotations

import argparse
import math


def positive_int(text: str) -> int:
    """An integer >= 1 (``animate --fps``, ``excite --periods``, ...)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def workers(text: str) -> int:
    """``--workers N`` of sweep, compare and tune: local worker processes, an
    integer >= 0; 0 runs everything in this process."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0 (0: run in this process), "
                                         f"got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0 (0: run in this process), "
                                         f"got {v}")
    return v


#: the help of ``--workers`` (sweep, compare, tune)
WORKERS_HELP = "local worker processes (default: all cores; 0: this process)"


def add_executor_options(p) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``, the same for sweep,
    compare and tune (where their runs go: :mod:`lindelta.sweep.executors`)."""
    p.add_argument("--workers", type=workers, default=None, help=WORKERS_HELP)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster at this scheduler address (tcp://host:port; "
                        'needs pip install "lindelta[cluster]")')


def whole_count(text: str) -> int:
    """A whole number written as 200000 or 2e5 (``workspace --points``)."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v != int(v):
        raise argparse.ArgumentTypeError(f"must be a whole number such as 200000 or 2e5, got "
                                         f"{text!r}")
    return int(v)


def parse_set(items) -> dict:
    """``--set table.key=VALUE`` pairs; VALUE is read as a TOML value
    (number, string in quotes, list, true/false), or as a bare string."""
    import tomllib

    from ..errors import ConfigError

    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set controller.kp=2000")
        key, _, text = item.partition("=")
        key, text = key.strip(), text.strip()
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out[key] = value
    return out


def parse_zoom(text):
    """``--zoom T0,T1`` (s) as a (t0, t1) pair; None when not given."""
    from ..errors import ConfigError

    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--zoom {text!r}: expected two times in seconds, T0,T1 "
                          f"(e.g. --zoom 1,10)") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ConfigError(f"--zoom {text!r}: expected finite times with T0 < T1 (s)")
    return t0, t1
