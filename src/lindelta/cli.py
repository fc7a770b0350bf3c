"""The ``lindelta`` command line.

Subcommands::

    lindelta reproduce --out DIR [--plant mujoco|rigid-rod] [--force]
    lindelta simulate CONFIG.toml --out DIR [--set KEY=VALUE ...] [--plots] [--force]
    lindelta export-mjcf --out robot.xml [--config CONFIG.toml] [--force]
    lindelta plot DIR [--out OUTDIR] [--zoom T0,T1] [--force]
    lindelta animate DIR --out anim.gif [--run ctc|pid] [--fps N] [--force]
    lindelta view DIR
    lindelta sweep SWEEP.toml --out DIR [--workers N] [--scheduler ADDRESS]
                   [--worker-timeout S] [--force]
    lindelta calibrate --plan CONFIG.toml --out DIR | MEASUREMENTS.csv --config CONFIG.toml --out DIR
    lindelta workspace CONFIG.toml --out DIR [--points N] [--force]
    lindelta cycle CONFIG.toml --out DIR [--verify] [--force]
    lindelta excite CONFIG.toml --out DIR [--period S] [--harmonics K] [--force]
    lindelta identify LOG.csv --out DIR --robot ROBOT.toml [--model exact|lumped] [--force]
    lindelta compare CONFIG.toml --out DIR [--workers N] [--force]
    lindelta tune CONFIG.toml --out DIR [--workers N] [--force]
    lindelta --version

Exit status: 0 success; 1 a simulation stopped early (partial results saved,
marked incomplete); 2 bad input (one line ``lindelta: error: ...`` on stderr,
never a traceback); 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tomllib
from pathlib import Path

from . import __version__
from .errors import ConfigError, LindeltaError, OutputError, SimulationError
from .simulation import SimulationInterrupted

EXIT_OK, EXIT_FAILED_RUN, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _UserPathError(Exception):
    """An OSError on a path the user gave, already worded for the terminal."""


def _err(msg: str) -> None:
    line = " ".join(str(msg).split())  # always one line
    print(f"lindelta: error: {line}", file=sys.stderr, flush=True)


def _os_message(exc: OSError) -> str:
    name = exc.filename if exc.filename is not None else ""
    why = exc.strerror or str(exc)
    return f"{name}: {why}" if name else why


# --------------------------------------------------------------------------- #
def _parse_set(items) -> dict:
    """``--set table.key=VALUE`` pairs; VALUE is read as a TOML value
    (number, string in quotes, list, true/false), or as a bare string."""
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


def _cmd_reproduce(args) -> int:
    from .experiments.reproduce import table_results, format_table, reproduce

    results = reproduce(args.out, plant=args.plant, force=args.force)
    print(format_table(table_results(results)))
    return EXIT_OK


def _cmd_simulate(args) -> int:
    import time

    from .config import load_experiment, run_experiment
    from .experiments.outputs import write_timeseries_csv
    from .experiments.results import results_document, run_entry, write_results
    from .io import OutputDir

    exp = load_experiment(args.config)
    if args.set:
        exp = exp.with_overrides(_parse_set(args.set))
    if args.zoom is not None and not args.plots:
        raise ConfigError("--zoom applies to the figures: pass --plots with it")
    zoom = _parse_zoom(args.zoom)
    for note in exp.warnings:  # e.g. a pick-and-place cycle scaled to fit (results.json too)
        print(f"lindelta: warning: {note}", file=sys.stderr, flush=True)
    out = OutputDir(args.out, force=args.force)  # after validation: bad input writes nothing
    # claim the output names now: a name taken by a file lindelta did not write
    # is refused before the simulation runs, not after it
    csv_path, json_path = out.file("timeseries.csv"), out.file("results.json")
    if args.plots:
        from .experiments.plots import FIGURE_NAMES

        fig_paths = {n: out.file(f"{n}.png") for n in FIGURE_NAMES}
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
    res = exp.resolved
    name = str(res["controller"]["type"])
    doc = results_document("simulate", {name: run_entry(result, res, csv_path.name, wall)},
                           res["plant"]["type"], bool(result.complete),
                           message=result.message or "", source=exp.source,
                           warnings=list(exp.warnings))
    try:  # actuator requirements of the run (issue 11): peak/RMS force, speed, power
        from .sizing import sizing
        doc["runs"][name]["sizing"] = sizing(result, robot=exp.robot)
    except LindeltaError as exc:  # e.g. a run that stopped before two samples
        doc["runs"][name]["sizing"] = {"error": str(exc)}
    write_timeseries_csv(csv_path, result, run=name, plant=res["plant"]["type"])
    if args.plots:
        from .experiments import plots

        plots.draw_all({name: result}, plots.PlotInfo.from_configs({name: res}),
                       fig_paths.__getitem__, zoom=zoom)
    write_results(json_path, doc)
    out.finish()
    if failure:
        _err(f"{failure}; the samples up to then are saved in {args.out} marked incomplete "
             f"(\"complete\": false in results.json)")
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED_RUN
    m = doc["runs"][name]["metrics"].get("rmse_m", {})
    if isinstance(m, dict) and m:
        shown = ", ".join(f"{k} {v * 1e3:.4g} mm" for k, v in m.items()
                          if isinstance(v, (int, float)) and math.isfinite(v))
        print(f"{exp.source}: {res['controller']['type']} on {res['plant']['type']}, "
              f"task-space RMSE {shown}; results in {args.out}")
    else:
        print(f"results in {args.out}")
    return EXIT_OK


def _parse_zoom(text):
    """``--zoom T0,T1`` (s) as a (t0, t1) pair; None when not given."""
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


def _cmd_plot(args) -> int:
    from .experiments.plots import plot_run

    zoom = _parse_zoom(args.zoom)
    written = plot_run(args.dir, args.out, zoom=zoom, force=args.force)
    print(f"wrote {len(written)} figures to {written[0].parent if written else args.out}")
    return EXIT_OK


#: What a single-file output of lindelta looks like, for ``--force``: a test
#: on the first bytes of an existing file and what the test looks for.
_HEAD_BYTES = 4096
_MJCF_MARK = "<!-- generated by lindelta"  # build_mjcf's second line


def _is_lindelta_mjcf(head: bytes) -> bool:
    """An MJCF file written by lindelta's export: ``<mujoco`` first (after an
    optional BOM or XML declaration) and build_mjcf's "generated by lindelta"
    comment in the first lines."""
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff \t\r\n")
    if text.startswith("<?xml"):
        text = text.partition("?>")[2].lstrip()
    return text.startswith("<mujoco") and _MJCF_MARK in text


def _is_gif(head: bytes) -> bool:
    """A GIF written by 'lindelta animate' (GIF signature and lindelta's comment)."""
    from .viz.animate import GIF_MARK

    return head[:6] in (b"GIF87a", b"GIF89a") and GIF_MARK in head


_KINDS = {"mjcf": (_is_lindelta_mjcf, "an MJCF model written by 'lindelta export-mjcf' "
                                      f"(no {_MJCF_MARK!r} header)"),
          "gif": (_is_gif, "a GIF written by 'lindelta animate' (no GIF signature with "
                           "lindelta's comment)")}


def _refuse_existing_file(path: Path, force: bool, kind: str, what: str = "output file") -> None:
    """Refuse to write ``path`` over a file lindelta did not write.

    Without ``force`` any existing file is refused. With ``force`` an existing
    regular file is replaced only if it looks like the same kind of output
    (``kind``: "mjcf", a model written by lindelta's export; "gif", a GIF);
    anything else (another file, a symbolic link, a directory, a device) is
    refused with a message saying which file and why."""
    looks_like, not_what = _KINDS[kind]
    if path.is_symlink():
        raise OutputError(f"{what} {str(path)!r} is a symbolic link; lindelta does not replace "
                          f"it (remove it or choose another --out)")
    if path.exists() and path.is_dir():
        raise OutputError(f"{what} {str(path)!r} is a directory")
    if path.exists() and not force:
        raise OutputError(f"{what} {str(path)!r} already exists; pass --force to overwrite it")
    if path.exists():
        if not path.is_file():
            raise OutputError(f"refusing to overwrite {str(path)!r}: not a regular file")
        try:
            with open(path, "rb") as fh:
                head = fh.read(_HEAD_BYTES)
        except OSError as exc:
            raise OutputError(f"refusing to overwrite {str(path)!r}: cannot read it to check "
                              f"that lindelta wrote it ({exc.strerror or exc})") from None
        if not looks_like(head):
            raise OutputError(f"refusing to overwrite {str(path)!r} even with --force: it is not "
                              f"{not_what}, so lindelta did not write it; move it away or "
                              f"choose another --out")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {str(path)!r}: directory {str(parent)!r} is not writable")


def _cmd_export_mjcf(args) -> int:
    from .params import RobotParams

    out = Path(args.out)
    robot = RobotParams.paper()
    if args.config:
        from .config import load_robot

        robot = load_robot(args.config)
    _refuse_existing_file(out, args.force, "mjcf")
    from .plants.mujoco import export_mjcf

    export_mjcf(robot, out)
    print(f"wrote {out}")
    return EXIT_OK


def _result_dir(path: str) -> Path:
    """The directory of a run with a time series (read and checked by the
    loader, whose messages name what the directory is instead)."""
    from .experiments.results import load_run

    rd = load_run(path)
    if rd.kind == "sweep":
        raise OutputError(f"{path!r} is a sweep: it keeps metrics, not time series; to see one "
                          f"of its runs, run that run's 'config' (a line of runs.jsonl) with "
                          f"'lindelta simulate'")
    return rd.path


def _cmd_animate(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() != ".gif":
        raise OutputError(f"--out {args.out!r}: animate writes an animated GIF; the file name "
                          f"must end in .gif (got {out.suffix or 'no suffix'!r})")
    rd = _result_dir(args.dir)
    _refuse_existing_file(out, args.force, "gif")
    from .viz.animate import animate

    kwargs = {}
    if args.run is not None:
        kwargs["run"] = args.run
    if args.fps is not None:
        kwargs["fps"] = args.fps
    animate(rd, out, **kwargs)
    print(f"wrote {out}")
    return EXIT_OK


def _cmd_view(args) -> int:
    rd = _result_dir(args.dir)
    from .viz.viewer import view

    view(rd)
    # MuJoCo's passive viewer can crash (SIGSEGV) while the interpreter tears
    # down after the window has closed (seen here on Xvfb with software
    # OpenGL; google-deepmind/mujoco#1265). The replay is over and nothing is
    # left to write, so end the process at once rather than report a crash.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(EXIT_OK)


def _cmd_sweep(args) -> int:
    try:
        from .sweep import run_sweep
    except ModuleNotFoundError as exc:
        if exc.name in ("lindelta.sweep",):
            raise LindeltaError("'lindelta sweep' is not available in this version of lindelta "
                                "(the module lindelta.sweep is not installed)") from None
        raise
    p = Path(args.sweep)
    if not p.is_file():
        raise ConfigError(f"{args.sweep}: sweep file does not exist" if not p.exists()
                          else f"{args.sweep}: is not a file")
    summary = run_sweep(p, args.out, workers=args.workers, scheduler=args.scheduler,
                        force=args.force, worker_timeout=args.worker_timeout)
    fields = ("n_runs", "n_resumed", "n_computed", "n_complete", "n_failed", "wall_s")
    if all(hasattr(summary, f) for f in fields):
        print(f"{summary.n_runs} runs ({summary.n_resumed} already done, {summary.n_computed} "
              f"computed now): {summary.n_complete} complete, {summary.n_failed} stopped early "
              f"or refused; {summary.wall_s:.1f} s; results in {args.out}")
    return EXIT_OK


# --------------------------------------------------------------------------- #
def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="lindelta",
        description="Model, simulate and control prismatic-input (linear) delta robots.",
        epilog="Exit status: 0 ok, 1 a run stopped early (partial results saved), "
               "2 bad input, 130 interrupted.")
    ap.add_argument("--version", action="version", version=f"lindelta {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("reproduce", help="run the paper's CTC and PID experiments, write "
                                         "Table III, Figures 4-7 and the time series")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--plant", choices=_plant_names(), default="mujoco",
                   help="simulated plant (default: mujoco)")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("simulate", help="run one experiment described in a TOML file")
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
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("plot", help="draw the figures of a result directory (any run)")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.add_argument("--out", metavar="OUTDIR", default=None,
                   help="where to write the figures (default: DIR/figures)")
    p.add_argument("--zoom", metavar="T0,T1", default=None,
                   help="time window (s) of the zoom column (default: the last 90%% of the run)")
    p.add_argument("--force", action="store_true",
                   help="overwrite figures lindelta wrote there before (never other files)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("export-mjcf", help="write the generated MuJoCo model (MJCF XML)")
    p.add_argument("--out", required=True, metavar="robot.xml")
    p.add_argument("--config", metavar="CONFIG.toml",
                   help="take the robot from this file's [robot] table (a robot-only file "
                        "is enough; default Table I)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing file written by 'lindelta export-mjcf' (never "
                        "another file)")
    p.set_defaults(func=_cmd_export_mjcf)

    p = sub.add_parser("animate", help="draw a result as an animated GIF")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.add_argument("--out", required=True, metavar="anim.gif")
    p.add_argument("--run", default=None, metavar="NAME",
                   help="which run of the directory (ctc or pid of a 'reproduce' directory; "
                        "default: the first)")
    p.add_argument("--fps", type=_positive_int, default=None, help="frames per second")
    p.add_argument("--force", action="store_true",
                   help="replace an existing GIF (never a file of another kind)")
    p.set_defaults(func=_cmd_animate)

    p = sub.add_parser("view", help="replay a result in MuJoCo's interactive viewer")
    p.add_argument("dir", metavar="DIR", help="a result directory")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("sweep", help="run many experiments: a base config and the values "
                                     "to vary")
    p.add_argument("sweep", metavar="SWEEP.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster at this scheduler address")
    p.add_argument("--worker-timeout", type=float, default=60.0, metavar="SECONDS",
                   help="with --scheduler: how long to wait for a Dask worker (default 60)")
    p.add_argument("--force", action="store_true",
                   help="write into a directory that holds another sweep's results")
    p.set_defaults(func=_cmd_sweep)

    from .calibration.cli import add_parser as _add_calibrate  # lindelta calibrate

    _add_calibrate(sub)
    # workspace analysis and pick-and-place cycle time (lindelta.workspace, lindelta.cycle)
    from . import cycle as _cycle, workspace as _workspace
    _workspace.add_parser(sub)
    _cycle.add_parser(sub)

    from .identification import cli as _ident_cli  # excite, identify (issue 10)

    _ident_cli.add_parser(sub)
    from .compare import run as _compare, tune as _tune  # controller bench (issue 9)
    _compare.add_parser(sub)
    _tune.add_parser(sub)
    return ap


def _plant_names():
    """The registered plants (the CLI's choices come from the registry)."""
    from .plants import PLANTS
    from .plants import mujoco  # noqa: F401  (registers itself)
    return sorted(PLANTS)


def _interrupted_text(exc: KeyboardInterrupt, after: int) -> str:
    """What a Ctrl-C left: the command's own account (errors.Interrupted), or
    the output directories it left marked incomplete (a Ctrl-C while a
    command wrote its results: a finished simulation's CSV, its figures),
    of the runs started after the ``after``-th (this call's); or, when it
    came after every directory was finished, that they are complete."""
    from .errors import Interrupted
    from .io import finished_outputs, fresh_run, unfinished_outputs

    seen, e = set(), exc
    while e is not None and id(e) not in seen:  # a second Ctrl-C hides the first
        if isinstance(e, Interrupted) and str(e):
            return str(e)
        seen.add(id(e))
        e = e.__context__
    def are(paths):  # "DIR is" / "DIR1 and DIR2 are"
        return f"{' and '.join(map(str, paths))} {'is' if len(paths) == 1 else 'are'}"

    left = unfinished_outputs(after)
    if not left:
        done = finished_outputs(after)
        if done:  # e.g. while a sweep's worker pool shut down
            return f"interrupted after its results were written: {are(done)} complete"
        return "interrupted"
    # a sweep or comparison keeps its finished runs in runs.jsonl and resumes
    # without --force (with it, it starts over); any other run is redone
    resumable = [p for p in left if (p / "runs.jsonl").is_file()]
    redo = [p for p in left if p not in resumable]
    parts = []
    if resumable:
        parts.append(f"{are(resumable)} left marked incomplete (the file RUNNING) with its "
                     f"finished runs saved: run the same command again, without --force, "
                     f"to resume")
    fresh = [p for p in redo if fresh_run(p)]
    redo = [p for p in redo if p not in fresh]
    if fresh:  # nothing there but this run's files: no --force needed
        parts.append(f"{are(fresh)} left marked incomplete (the file RUNNING) with only this "
                     f"run's files: run the same command again to redo it there")
    if redo:
        parts.append(f"{are(redo)} left marked incomplete (the file RUNNING), and what is "
                     f"there may mix this run's files with an earlier run's: run the command "
                     f"again, with --force, to redo it")
    return "interrupted before its results were all written: " + "; ".join(parts)


#: argparse destinations that name outputs, not inputs
_OUTPUT_ARGS = frozenset({"out", "func", "command"})


def _writer(args) -> str:
    """The command recorded as the writer of an output directory's files:
    the subcommand (calibrate's plan and fit are two commands: a fit never
    removes the plan it measured)."""
    name = str(getattr(args, "command", "") or "")
    if name == "calibrate" and getattr(args, "plan", None):
        return "calibrate --plan"
    return name


def _input_files(args) -> list:
    """The files a command line names as inputs (a config, a log, the
    measurements): every argument but ``--out`` that is an existing file."""
    out = []
    for key, value in vars(args).items():
        if key in _OUTPUT_ARGS:
            continue
        for v in (value if isinstance(value, (list, tuple)) else [value]):
            if isinstance(v, (str, os.PathLike)) and str(v) and os.path.isfile(v):
                out.append(v)
    return out


class _Warnings:
    """How the command line shows warnings: lindelta's own (UserWarning) at
    once, one line ``lindelta: warning: ...`` each; numpy's floating-point
    RuntimeWarnings (an overflow inside a run that then stops, a mean over
    no samples) held back: after an error they are dropped, since the
    error's one line says what went wrong; after success they are
    summarised in one line."""

    def __init__(self):
        self.numeric: list = []

    def show(self, message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split())
        if issubclass(category, RuntimeWarning):
            self.numeric.append(f"{text} ({Path(str(filename)).name}:{lineno})")
            return
        print(f"lindelta: warning: {text}", file=sys.stderr, flush=True)

    def summary(self, code: int) -> None:
        if code == EXIT_OK and self.numeric:
            n = len(self.numeric)
            print(f"lindelta: warning: {n} floating-point warning{'s' if n > 1 else ''} from "
                  f"numpy during the command (first: {self.numeric[0]})", file=sys.stderr,
                  flush=True)


def _released_text(restored) -> str:
    """What a Ctrl-C or an error left of the directories it had claimed and
    not written to: nothing."""
    return (f"; {' and '.join(map(str, restored))} "
            f"{'is' if len(restored) == 1 else 'are'} as before (nothing was written)"
            if restored else "")


def main(argv=None) -> int:
    """Entry point of the ``lindelta`` console script; returns the exit status.

    argparse usage errors exit with status 2. A command that ends with an
    error or a Ctrl-C before it wrote an output leaves its output directory
    as it found it (:meth:`lindelta.io.OutputDir.abort`)."""
    import warnings

    from .io import abort_open_outputs, clear_inputs, open_serial, set_command, starts

    first, opened = starts(), open_serial()
    shown = _Warnings()
    with warnings.catch_warnings():
        warnings.showwarning = shown.show
        try:
            code = _main(argv, first, opened, abort_open_outputs)
        finally:
            set_command(None)
            clear_inputs()
    shown.summary(code)
    return code


def _main(argv, first, opened, abort) -> int:
    from .io import protect_inputs, set_command

    try:  # building the parser imports the plug-ins (MuJoCo): Ctrl-C may come then too
        args = build_parser().parse_args(argv)
        set_command(_writer(args))
        protect_inputs(*_input_files(args))
        return args.func(args)
    except BaseException as exc:  # whatever ends the command: release what it claimed
        restored = abort(opened)
        return _exit_status(exc, first, restored)


def _exit_status(exc: BaseException, first: int, restored) -> int:
    """The one line and the exit status of a command that ended with ``exc``
    (its outputs already released); an exception lindelta does not know is
    raised again."""
    if isinstance(exc, KeyboardInterrupt):
        text = _interrupted_text(exc, first)
        if text == "interrupted" and restored:
            text += " before it wrote any result" + _released_text(restored)
        print(f"lindelta: {text}", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    if isinstance(exc, SimulationInterrupted):
        _err(exc)
        return EXIT_INTERRUPTED
    if isinstance(exc, SimulationError):
        _err(exc)
        return EXIT_FAILED_RUN
    if isinstance(exc, LindeltaError):
        _err(exc)
        return EXIT_BAD_INPUT
    if isinstance(exc, OSError):
        # a path the user gave cannot be read or written (permissions, missing
        # directories, full disk): say which and why, without a traceback
        _err(_os_message(exc))
        return EXIT_BAD_INPUT
    if (isinstance(exc, ModuleNotFoundError) and exc.name
            and exc.name.startswith("lindelta.")):
        _err(f"this part of lindelta is not installed: module {exc.name} is missing")
        return EXIT_BAD_INPUT
    raise exc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
