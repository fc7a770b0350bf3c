"""Interactive replay of a result in MuJoCo's viewer (``lindelta view DIR``).

:func:`view` reads the slider positions of every run of a result directory
and plays them, one run after another, on the MuJoCo model of the run's
robot (:class:`lindelta.plants.mujoco.MujocoPlant`): each frame sets the
sliders and solves the closed chain for the rest of the mechanism, so the
replay shows the recorded motion whatever plant computed it.

The viewer needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``) that GLFW can
open; without one it says so and points to ``lindelta animate``, which
needs none.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..errors import LindeltaError, WorkspaceError


def _read_timeseries(path: Path):
    """(t (N,) s, q (N, 3) m) of a lindelta time series CSV."""
    from ..experiments.outputs import read_timeseries_csv

    ts = read_timeseries_csv(path)
    try:
        return ts["t_s"], np.column_stack([ts[f"q{i}_m"] for i in (1, 2, 3)])
    except KeyError as exc:
        raise LindeltaError(f"{path} has no column {exc.args[0]!r}") from None


def _check_window_system() -> None:
    """Raise LindeltaError unless GLFW can open the display: MuJoCo's viewer
    otherwise ends the whole process ("could not initialize GLFW") without an
    error the caller can catch."""
    import warnings

    where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    try:
        import glfw
    except Exception as exc:  # pragma: no cover - glfw comes with mujoco
        raise LindeltaError(f"the MuJoCo viewer cannot start: no GLFW ({exc})") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        raise LindeltaError(f"the MuJoCo viewer cannot open a window on display {where!r} "
                            f"(GLFW could not initialise: is a display server running there?); "
                            f"use 'lindelta animate' to make a GIF instead")
    glfw.terminate()


def view(result_dir, speed: float = 1.0) -> None:
    """Replay a result directory in MuJoCo's interactive viewer.

    Reads the runs of ``result_dir`` with
    :func:`lindelta.experiments.results.load_run` (each run's time series,
    columns t, q1, q2, q3, and the robot), or, in a directory without
    results.json or whose results.json records no run, every
    ``timeseries*.csv`` with the paper's robot, and plays
    the runs one after another in real time (times ``speed``).

    Raises
    ------
    LindeltaError
        if the directory holds no time series, or no display is available.
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise LindeltaError(f"{result_dir} is not a directory")
    robot, files = None, []
    if (result_dir / "results.json").is_file():
        from ..experiments.results import load_run

        rd = load_run(result_dir)
        files = [r.timeseries_path for r in rd.runs.values() if r.timeseries_path.is_file()]
        robot = rd.run().robot if rd.runs else None
    if not files:  # no results.json, or one that records no run: every timeseries*.csv
        files = sorted(result_dir.glob("timeseries*.csv"))
    if not files:
        raise LindeltaError(f"{result_dir} holds no timeseries*.csv file to replay (write one "
                            f"with 'lindelta reproduce' or 'lindelta simulate')")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise LindeltaError("no display: the MuJoCo viewer needs a graphical session "
                            "(DISPLAY or WAYLAND_DISPLAY is not set); use 'lindelta animate' "
                            "to make a GIF instead")
    runs = [_read_timeseries(f) for f in files]
    from ..params import RobotParams
    from ..plants.mujoco import MujocoPlant

    plant = MujocoPlant(robot or RobotParams.paper())
    _check_window_system()
    try:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(plant.model, plant.data)
    except Exception as exc:  # the viewer cannot start (no GL, no GLFW, ...)
        raise LindeltaError(f"the MuJoCo viewer cannot start: {exc}") from None
    with handle as v:
        for t, q in runs:
            t0 = time.perf_counter()
            for k in range(t.size):
                if not v.is_running():
                    return
                try:
                    plant.reset(q[k], np.zeros(3))
                except WorkspaceError:
                    continue
                v.sync()
                lag = (t[k] - t[0]) / speed - (time.perf_counter() - t0)
                if lag > 0:
                    time.sleep(lag)
