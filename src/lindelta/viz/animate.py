"""Animated GIF of the robot moving through a result.

:func:`animate` reads a result directory (the time series CSV written by
``lindelta reproduce`` or ``lindelta simulate``, and ``results.json`` for the
robot's parameters) and draws, frame by frame:

* left, a 3-D view of the robot in the base frame of SPEC.md (mm): the three
  rails (parallel to Z, at the tower angles), the sliders, the carriage arms,
  the two rods of each parallelogram, the platform, the reference path and
  the path travelled so far; gravity is drawn as an arrow, and the view puts
  "down" (-g) at the bottom of the picture, so the wall-mounted robot of the
  paper (g along -Y) appears with its rails horizontal, as it hangs;
* right, the platform seen along Z (X-Y, mm): the reference helix, the path
  travelled so far and the current reference point, where the tracking error
  is visible;
* a title with the run, the plant, the time and the current position error.

Speed: the static scene is rendered once; each frame redraws only the moving
artists onto a copy of it (blitting on the Agg canvas) and is quantised to a
fixed palette, so 10 s of motion at 20 fps takes a few seconds. The GIF is
written with Pillow (frame duration 1/fps, rounded to the GIF's 10 ms unit)
and atomically (:func:`lindelta.io.atomic_write_bytes`).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

from ..errors import OutputError, ParameterError
from ..experiments.outputs import load_result_robot, read_timeseries_csv, stack
from ..io import atomic_write_bytes
from ..params import RobotParams

MM = 1e3
#: 3-D view angles (deg) when the vertical of the picture is -g along a base axis
#: other than Z (the paper's wall-mounted robot: Y up, rails horizontal).
VIEW_ELEV, VIEW_AZIM = 28.0, -120.0





def _timeseries_path(result_dir: Path, run: str) -> Path:
    for name in (f"timeseries_{run}.csv", "timeseries.csv"):
        if (result_dir / name).is_file():
            return result_dir / name
    raise OutputError(f"{str(result_dir)!r} has no timeseries_{run}.csv (nor timeseries.csv): "
                      f"not a lindelta result directory, or no run {run!r}")


def robot_points(robot: RobotParams, q, p):
    """Points of the drawn robot at one state, base frame, m.

    Parameters
    ----------
    robot : RobotParams
    q : (3,) slider positions, m
    p : (3,) platform position, m

    Returns
    -------
    dict of arrays: ``B`` (3, 3) slider joints on the rails, ``C`` (3, 3)
    carriage joints, ``rods`` (6, 2, 3) the rods' end points (two per limb,
    ``parallelogram_width`` apart along t_i = e_z x e_i), ``bars`` (3, 2, 3)
    the carriage cross bars between the rods' upper joints, ``platform``
    (6, 3) the platform's rod joints in order around the platform.
    """
    e = robot.e
    tdir = np.stack([-e[:, 1], e[:, 0], np.zeros(3)], axis=1)
    uz = np.array([0.0, 0.0, 1.0])
    q = np.asarray(q, dtype=float)
    p = np.asarray(p, dtype=float)
    B = robot.a * e + q[:, None] * uz
    C = B - robot.c * e
    D = p + robot.d * e
    hw = 0.5 * robot.parallelogram_width
    rods = np.empty((6, 2, 3))
    bars = np.empty((3, 2, 3))
    plat = np.empty((6, 3))
    for i in range(3):
        for s, sgn in enumerate((-1.0, 1.0)):
            rods[2 * i + s, 0] = C[i] + sgn * hw * tdir[i]
            rods[2 * i + s, 1] = D[i] + sgn * hw * tdir[i]
        bars[i, 0], bars[i, 1] = rods[2 * i, 0], rods[2 * i + 1, 0]
    # order the platform joints by angle about P (a convex hexagon or triangle)
    ends = rods[:, 1]
    ang = np.arctan2(ends[:, 1] - p[1], ends[:, 0] - p[0])
    plat[:] = ends[np.argsort(ang)]
    return {"B": B, "C": C, "rods": rods, "bars": bars, "platform": plat}


def _vertical_axis(g):
    """The base axis closest to -g, for the 3-D view's vertical ('x', 'y' or 'z'),
    and whether 'down' is that axis's negative direction."""
    g = np.asarray(g, dtype=float)
    if not np.any(g):
        return "z", True
    k = int(np.argmax(np.abs(g)))
    return "xyz"[k], g[k] < 0


def animate(result_dir, out_path, run: str = "ctc", fps: float = 20, duration=None,
            robot: RobotParams | None = None, dpi: int = 80) -> Path:
    """Write an animated GIF of the robot moving through a result.

    Parameters
    ----------
    result_dir : str or Path
        A result directory with ``timeseries_<run>.csv`` (from ``lindelta
        reproduce``) or ``timeseries.csv`` (from ``lindelta simulate``), and
        optionally ``results.json`` (its ``config.robot`` gives the robot).
    out_path : str or Path
        The GIF to write (replaced atomically).
    run : str
        Which run of a reproduce directory ("ctc" or "pid").
    fps : float
        Frames per second of motion (the GIF plays in real time).
    duration : float or None, s
        Animate the first ``duration`` seconds of the run (default: all of it).
    robot : RobotParams or None
        Overrides the robot read from results.json (default: Table I).
    dpi : int
        Resolution; the image is 10 x 5 inches (800 x 400 pixels at 80 dpi).

    Returns
    -------
    Path of the GIF. It has ``floor(T * fps) + 1`` frames for T seconds of motion.
    """
    result_dir = Path(result_dir)
    out_path = Path(out_path)
    if not result_dir.is_dir():
        raise OutputError(f"result directory {str(result_dir)!r} does not exist")
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise ParameterError(f"fps must be a number > 0, got {fps!r}") from None
    if not (math.isfinite(fps) and 0 < fps <= 100):
        raise ParameterError(f"fps must be in (0, 100], got {fps!r}")
    rob_json, results = load_result_robot(result_dir)
    robot = robot or rob_json
    ts = read_timeseries_csv(_timeseries_path(result_dir, run))
    t = ts["t_s"]
    if t.size < 1:
        raise OutputError(f"the time series of run {run!r} in {str(result_dir)!r} is empty")
    q = stack(ts, "q", "m")
    p = stack(ts, "p", "m", axes=True)
    p_ref = stack(ts, "p_ref", "m", axes=True)
    t_end = float(t[-1])
    if duration is not None:
        try:
            duration = float(duration)
        except (TypeError, ValueError):
            raise ParameterError(f"duration must be a number of seconds, got {duration!r}") from None
        if not (math.isfinite(duration) and duration >= 0):
            raise ParameterError(f"duration must be >= 0 s, got {duration!r}")
        t_end = min(t_end, float(t[0]) + duration)
    n_frames = int(math.floor((t_end - t[0]) * fps + 1e-9)) + 1
    t_frames = t[0] + np.arange(n_frames) / fps
    idx = np.clip(np.searchsorted(t, t_frames - 1e-9), 0, t.size - 1)

    plant = (results or {}).get("plant") or "?"
    if isinstance(plant, dict):
        plant = plant.get("type", "?")
    incomplete = results is not None and not _run_complete(results, run)
    label = f"{run.upper()} on the {plant} plant" + (" (INCOMPLETE run)" if incomplete else "")

    frames = _render(robot, t, q, p, p_ref, idx, label, dpi)
    frame_ms = int(round(1000.0 / fps / 10.0)) * 10 or 10
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:],
                   duration=frame_ms, loop=0, disposal=1, optimize=False)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out_path, buf.getvalue())
    return out_path


def _run_complete(results: dict, run: str) -> bool:
    runs = results.get("runs")
    if isinstance(runs, dict) and run in runs:
        return bool(runs[run].get("complete", results.get("complete", True)))
    return bool(results.get("complete", True))


def _render(robot, t, q, p, p_ref, idx, label, dpi):
    """Frames (PIL images, palette mode) of the animation at sample indices idx."""
    fig = Figure(figsize=(10.0, 5.0), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes([-0.03, 0.01, 0.66, 0.9], projection="3d")
    ax2 = fig.add_axes([0.67, 0.17, 0.30, 0.66])

    # ---- static scene ------------------------------------------------------
    e = robot.e
    A = robot.a * e
    # rails from the base plane to a little beyond the highest slider position
    # (platform at z_max, centred)
    rail_top = max(robot.z_max - math.sqrt(robot.L ** 2 - robot.R ** 2), float(np.nanmax(q))) \
        + 0.05
    for i in range(3):
        ax.plot([A[i, 0] * MM] * 2, [A[i, 1] * MM] * 2, [0.0, rail_top * MM],
                color="0.35", linewidth=2.2)
        ax.text(A[i, 0] * MM, A[i, 1] * MM, rail_top * MM * 1.04,
                f"rail {i + 1}", color="0.2", fontsize=8, ha="center")
    tri = np.vstack([A, A[:1]]) * MM
    ax.plot(tri[:, 0], tri[:, 1], np.zeros(4), color="0.55", linewidth=1.0)
    ax.plot(p_ref[:, 0] * MM, p_ref[:, 1] * MM, p_ref[:, 2] * MM, color="0.45",
            linestyle=":", linewidth=1.0, label="reference")
    # gravity arrow, beside the robot
    g = robot.g
    gn = np.linalg.norm(g)
    if gn > 0:
        base = np.array([-robot.a, robot.a, 0.9 * rail_top]) * MM
        tip = base + g / gn * 0.12 * MM
        ax.plot(*zip(base, tip), color="purple", linewidth=1.8)
        ax.scatter(*[[v] for v in tip], color="purple", marker="v" if g[1] < 0 else "o", s=18)
        ax.text(*(tip + np.array([0.0, -0.02, 0.0]) * MM), "g", color="purple", fontsize=9)
    span = np.array([2.2 * robot.a, 2.2 * robot.a, 1.1 * rail_top]) * MM
    ax.set_xlim(-1.1 * robot.a * MM, 1.1 * robot.a * MM)
    ax.set_ylim(-1.1 * robot.a * MM, 1.1 * robot.a * MM)
    ax.set_zlim(0.0, 1.1 * rail_top * MM)
    ax.set_box_aspect(span)
    ax.set_xlabel("X (mm)", fontsize=8, labelpad=-2)
    ax.set_ylabel("Y (mm)", fontsize=8, labelpad=-2)
    ax.set_zlabel("Z (mm)", fontsize=8, labelpad=-2)
    ax.tick_params(labelsize=6, pad=0)
    vert, _ = _vertical_axis(g)
    kw = {"vertical_axis": vert} if vert != "z" else {}
    ax.view_init(elev=VIEW_ELEV, azim=VIEW_AZIM if vert != "z" else -50, **kw)

    ax2.plot(p_ref[:, 0] * MM, p_ref[:, 1] * MM, color="0.45", linestyle=":", linewidth=1.0,
             label="reference")
    lim = max(np.nanmax(np.abs(p_ref[:, :2] - p_ref[:, :2].mean(0))),
              np.nanmax(np.abs(p[:, :2] - p_ref[:, :2].mean(0)))) * MM * 1.15
    cx, cy = p_ref[:, :2].mean(0) * MM
    ax2.set_xlim(cx - lim, cx + lim)
    ax2.set_ylim(cy - lim, cy + lim)
    ax2.set_aspect("equal")
    ax2.set_xlabel("X (mm)", fontsize=8)
    ax2.set_ylabel("Y (mm)", fontsize=8)
    ax2.tick_params(labelsize=7)
    ax2.grid(True, alpha=0.3)
    ax2.set_title("platform seen along Z", fontsize=9)

    # ---- moving artists (animated: left out of the background) ------------
    an = dict(animated=True)
    sliders = ax.plot([], [], [], "s", color="tab:red", markersize=6, **an)[0]
    arms = [ax.plot([], [], [], color="tab:red", linewidth=2.0, **an)[0] for _ in range(3)]
    bars = [ax.plot([], [], [], color="tab:red", linewidth=1.5, **an)[0] for _ in range(3)]
    rods = [ax.plot([], [], [], color="tab:blue", linewidth=1.6, **an)[0] for _ in range(6)]
    plat = Poly3DCollection([np.zeros((6, 3))], facecolor="tab:green", edgecolor="darkgreen",
                            alpha=0.85, **an)
    ax.add_collection3d(plat)
    trail = ax.plot([], [], [], color="tab:orange", linewidth=1.4, label="travelled", **an)[0]
    trail2 = ax2.plot([], [], color="tab:orange", linewidth=1.2, label="travelled", **an)[0]
    ref_pt = ax2.plot([], [], "o", color="0.3", markersize=4, label="reference now", **an)[0]
    pt2 = ax2.plot([], [], "o", color="tab:green", markersize=5, label="platform", **an)[0]
    # the title's fixed part is drawn once; only time and error change per frame
    fig.text(0.5, 0.975, f"lindelta: {label}", ha="right", va="top", fontsize=11)
    title = fig.text(0.51, 0.975, "", ha="left", va="top", fontsize=11, **an)
    ax2.legend(handles=[ax2.lines[0], trail2, ref_pt, pt2], loc="upper center",
               bbox_to_anchor=(0.5, -0.13), ncols=2, fontsize=7, frameon=False)
    fig.text(0.5, 0.915, "rails (grey), sliders and carriages (red), parallelogram rods "
             "(blue), platform (green), reference (dotted), travelled path (orange)",
             ha="center", fontsize=8, color="0.3")

    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    movers3d = [sliders, *arms, *bars, *rods, trail]

    def draw(k):
        pts = robot_points(robot, q[k], p[k])
        B, C = pts["B"] * MM, pts["C"] * MM
        sliders.set_data_3d(B[:, 0], B[:, 1], B[:, 2])
        for i in range(3):
            arms[i].set_data_3d(*np.stack([B[i], C[i]], axis=1))
            bars[i].set_data_3d(*(pts["bars"][i] * MM).T)
        for j in range(6):
            rods[j].set_data_3d(*(pts["rods"][j] * MM).T)
        plat.set_verts([pts["platform"] * MM])
        tr = p[: k + 1] * MM
        trail.set_data_3d(tr[:, 0], tr[:, 1], tr[:, 2])
        trail2.set_data(tr[:, 0], tr[:, 1])
        ref_pt.set_data([p_ref[k, 0] * MM], [p_ref[k, 1] * MM])
        pt2.set_data([p[k, 0] * MM], [p[k, 1] * MM])
        err = float(np.linalg.norm(p_ref[k] - p[k])) * MM
        title.set_text(f"t = {t[k]:5.2f} s    |p_ref - p| = {err:.3f} mm")

        canvas.restore_region(background)
        plat.do_3d_projection()
        ax.draw_artist(plat)
        for art in movers3d:
            ax.draw_artist(art)
        for art in (trail2, ref_pt, pt2):
            ax2.draw_artist(art)
        fig.draw_artist(title)
        rgba = np.asarray(canvas.buffer_rgba())
        return Image.fromarray(rgba[:, :, :3].copy())

    # one palette for all frames, from the last frame (every colour is on it:
    # the whole travelled path is drawn there)
    palette = draw(idx[-1]).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = [draw(k).quantize(palette=palette, dither=Image.Dither.NONE) for k in idx]
    return frames
