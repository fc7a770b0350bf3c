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
    lindelta --plugin MODULE_OR_FILE ... COMMAND ...   (plug-ins: docs/plugins.md)

Each subcommand is one module (:data:`COMMANDS`) with ``add_parser(sub)``
and the function that runs it; only the module of the command that runs is
imported, when argparse reaches its name, so ``lindelta --help`` and
``lindelta COMMAND --help`` load no numerical library.

Exit status: 0 success; 1 a simulation stopped early (partial results saved,
marked incomplete); 2 bad input (one line ``lindelta: error: ...`` on stderr,
never a traceback); 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from .commands import EXIT_BAD_INPUT, EXIT_FAILED_RUN, EXIT_INTERRUPTED, EXIT_OK
from .commands import error_line as _err
from .errors import LindeltaError, SimulationError

#: every subcommand: name -> (the module that defines its options and runs
#: it, its line in ``lindelta --help``)
COMMANDS = {
    "reproduce": ("lindelta.commands.reproduce",
                  "run the paper's CTC and PID experiments, write Table III, Figures 4-7 and "
                  "the time series"),
    "simulate": ("lindelta.commands.simulate", "run one experiment described in a TOML file"),
    "plot": ("lindelta.commands.plot", "draw the figures of a result directory (any run)"),
    "export-mjcf": ("lindelta.commands.export_mjcf",
                    "write the generated MuJoCo model (MJCF XML)"),
    "animate": ("lindelta.commands.animate", "draw a result as an animated GIF"),
    "view": ("lindelta.commands.view", "replay a result in MuJoCo's interactive viewer"),
    "sweep": ("lindelta.commands.sweep",
              "run many experiments: a base config and the values to vary"),
    "calibrate": ("lindelta.calibration.cli",
                  "geometric calibration: plan measurement poses (--plan) or fit measurements "
                  "(tower angles, radii, offsets, rail tilts, rod lengths)"),
    "workspace": ("lindelta.commands.workspace", "workspace numbers, maps and figures of a robot"),
    "cycle": ("lindelta.commands.cycle", "minimum pick-and-place cycle time against payload"),
    "excite": ("lindelta.identification.cli",
               "design an exciting trajectory for identification (Fourier series optimised "
               "for the regressor's condition number)"),
    "identify": ("lindelta.identification.cli",
                 "identify masses and rail friction from a log (t, q1..q3, f1..f3)"),
    "compare": ("lindelta.commands.compare",
                "run controllers side by side on scenarios and rank them by metric"),
    "tune": ("lindelta.commands.tune",
             "tune one controller's gains on a scenario (differential evolution)"),
}


def _os_message(exc: OSError) -> str:
    name = exc.filename if exc.filename is not None else ""
    why = exc.strerror or str(exc)
    return f"{name}: {why}" if name else why


class _Version(argparse.Action):
    """``--version``: the installed version (read only when asked for)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0,
                         help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from . import __version__

        print(f"lindelta {__version__}", flush=True)
        parser.exit()


class _Into:
    """What a command module's ``add_parser(sub)`` is given: ``sub.add_parser(
    name, **kwargs)`` builds the real sub-parser of ``name`` in place of the
    placeholder that lists it (its line of help is :data:`COMMANDS`')."""

    def __init__(self, action):
        self.action = action

    def add_parser(self, name, **kwargs):
        self.action.module_help[name] = kwargs.pop("help", None)  # (tests: the same line)
        kwargs.pop("aliases", None)
        kwargs.setdefault("prog", f"{self.action._prog_prefix} {name}")
        parser = self.action._parser_class(**kwargs)
        self.action._name_parser_map[name] = parser
        self.action.built.add(name)
        return parser


def _asks_help(args) -> bool:
    for a in args:
        if a == "--":
            return False
        if a in ("-h", "--help"):
            return True
    return False


class _Commands(argparse._SubParsersAction):
    """The sub-parsers, each built when argparse reaches its command's name:
    the plug-ins (``--plugin`` and the installed ones) are loaded first,
    unless help is asked for, so that the command's choices (plant names)
    include theirs; then the command's module adds its options."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.built: set = set()
        self.module_help: dict = {}

    def __call__(self, parser, namespace, values, option_string=None):
        name = values[0]
        if name in COMMANDS and name not in self.built:
            if not _asks_help(values[1:]):
                from . import plugins

                plugins.load_all(getattr(namespace, "plugin", None) or (), what="--plugin")
                plugins.load_installed()
            importlib.import_module(COMMANDS[name][0]).add_parser(_Into(self))
        super().__call__(parser, namespace, values, option_string)


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser. Each subcommand's options are added when
    its name is parsed (:class:`_Commands`); :func:`command_parser` builds one
    at once."""
    ap = argparse.ArgumentParser(
        prog="lindelta",
        description="Model, simulate and control prismatic-input (linear) delta robots.",
        epilog="Exit status: 0 ok, 1 a run stopped early (partial results saved), "
               "2 bad input, 130 interrupted.")
    ap.add_argument("--version", action=_Version)
    ap.add_argument("--plugin", action="append", default=None, metavar="MODULE_OR_FILE",
                    help="load this plug-in before the command: a module name (my_pkg.pd) or "
                         "a .py file that defines controllers, plants or trajectories "
                         "(repeatable; docs/plugins.md)")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", action=_Commands)
    sub.required = True
    for name, (_, summary) in COMMANDS.items():
        sub.add_parser(name, help=summary)
    return ap


def command_parser(ap: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    """The full sub-parser of command ``name`` of ``ap`` (built now if it was not)."""
    action = next(a for a in ap._actions if isinstance(a, _Commands))
    if name not in action.built:
        importlib.import_module(COMMANDS[name][0]).add_parser(_Into(action))
    return action.choices[name]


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

    try:  # parsing loads the plug-ins and the command's module: Ctrl-C may come then too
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
    sim = sys.modules.get("lindelta.simulation")  # (no run can have stopped without it)
    if sim is not None and isinstance(exc, sim.SimulationInterrupted):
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
