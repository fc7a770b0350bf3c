"""``lindelta simulate``: one experiment described in a TOML file."""

from __future__ import annotations

import math
import sys

from ..errors import ConfigError, SimulationError
from . import EXIT_FAILED_RUN, EXIT_INTERRUPTED, EXIT_OK, error_line
from ._args import parse_set, parse_zoom


def add_parser(sub):
    p = sub.add_parser("simulate")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override one config value, e.g. --set plant.type=rigid-rod "
                        "--set simulation.duration=2 (repeatable; VALUE is a TOML value)")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.add_argument("--plots", action="store_true",
                   help="also draw the run's figures into DIR (as 'lindelta plot' does)")
    p.add_argument("--zoom", metavar="T0,T1", default=None,
                   help="with --plots: the time window (s) of the figures' zoom column")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    import time

    from ..config import load_experiment, run_experiment
    from ..experiments.results import run_files, save_run
    from ..io import OutputDir
    from ..simulation import SimulationInterrupted

    exp = load_experiment(args.config)
    if args.set:
        exp = exp.with_overrides(parse_set(args.set))
    if args.zoom is not None and not args.plots:
        raise ConfigError("--zoom applies to the figures: pass --plots with it")
    zoom = parse_zoom(args.zoom)
    for note in exp.warnings:  # e.g. a pick-and-place cycle scaled to fit (results.json too)
        print(f"lindelta: warning: {note}", file=sys.stderr, flush=True)
    out = OutputDir(args.out, force=args.force)  # after validation: bad input writes nothing
    # claim the output names now: a name taken by a file lindelta did not write
    # is refused before the simulation runs, not after it
    run_files(out, plots=args.plots)
    out.start()
    failure, interrupted = None, False
    t0 = time.perf_counter()
    try:
        result = run_experiment(exp)
    except SimulationError as exc:
        if exc.result is None:
            raise
        failure, result = str(exc), exc.result
        interrupted = isinstance(exc, SimulationInterrupted)
    wall = time.perf_counter() - t0
    doc = save_run(result, out, experiment=exp, wall_time_s=wall, plots=args.plots, zoom=zoom)
    out.finish()
    if failure:
        error_line(f"{failure}; the samples up to then are saved in {args.out} marked incomplete "
             f"(\"complete\": false in results.json)")
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED_RUN
    res = exp.resolved
    name = next(iter(doc["runs"]))
    m = doc["runs"][name]["metrics"].get("rmse_m", {})
    if isinstance(m, dict) and m:
        shown = ", ".join(f"{k} {v * 1e3:.4g} mm" for k, v in m.items()
                          if isinstance(v, (int, float)) and math.isfinite(v))
        print(f"{exp.source}: {res['controller']['type']} on {res['plant']['type']}, "
              f"task-space RMSE {shown}; results in {args.out}")
    else:
        print(f"results in {args.out}")
    return EXIT_OK
