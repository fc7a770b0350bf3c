"""Figures of any run: platform path, joint errors, task-space errors, forces.

Each figure function takes ``runs``, a mapping ``{name: result}`` (a
:class:`~lindelta.simulation.SimResult`, or a
:class:`~lindelta.experiments.results.RunSeries` read back from a result
directory), and a :class:`PlotInfo` that says what was run (plant,
trajectory kind, the robot's gravity, a legend label per run), and returns a
:class:`matplotlib.figure.Figure`. Nothing here is written for one
experiment: titles and labels come from ``info``, and the zoom window of the
time plots is a parameter. :func:`draw_all` draws and saves every figure.

Errors and positions are plotted in millimetres, forces in newtons, time in
seconds (the labels say so). Labels are plain text with Unicode subscripts
(no mathtext: its parser alone costs a fifth of a second per process).

Speed: figures are built without pyplot on the Agg canvas, with a
fixed layout (margins in inches, no layout engine: constrained layout drew
each figure twice and cost half the time), one shared style, and every line
decimated per pixel column before it is drawn (:func:`decimate`: the first,
last, smallest and largest sample of each column, so the drawn envelope is
the same as with every sample) and every path to the points more than a
quarter of a pixel apart (:func:`thin_path`); the three time figures are
drawn on one figure in turn (its axes and ticks are made once: that is most
of a figure's cost); PNGs are written unfiltered at zlib level 1
(:func:`png_bytes`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..io import atomic_savefig, atomic_write_bytes

#: Line style of the runs of the paper (and of any run of that controller type).
STYLE = {
    "ctc": dict(label="CTC", color="tab:blue", linestyle="-", linewidth=1.4),
    "pid": dict(label="PID", color="tab:orange", linestyle="--", linewidth=1.4),
}
#: Colours of other runs, in order.
CYCLE = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
REF_STYLE = dict(label="reference", color="black", linestyle=":", linewidth=1.2)
DPI = 130
#: The one style of every figure (matplotlib rcParams names).
RC = {"font.size": 9.0, "axes.titlesize": 9.5, "axes.labelsize": 9.0, "xtick.labelsize": 8.0,
      "ytick.labelsize": 8.0, "legend.fontsize": 8.0, "figure.titlesize": 11.0}
#: zlib level of the PNG files (:func:`png_bytes`).
PNG_LEVEL = 1

#: Figure names (file stem -> function); reproduce writes them as the paper's
#: figures 4-7 (:data:`lindelta.experiments.reproduce.PAPER_FIGURES`).
FIGURE_NAMES = ("trajectory", "joint_errors", "task_errors", "forces")


@dataclass
class PlotInfo:
    """What was run, for titles and labels.

    Attributes
    ----------
    plant : str
        Plant type ("mujoco", "rigid-rod", ...); "" if unknown.
    trajectory : str
        Trajectory type ("helix", "hold", ...); "" if unknown.
    gravity : (3,) m/s^2
        The robot's gravity vector, base frame (sets "up" in the 3-D view).
    legends : dict
        run name -> legend label (default: the name in capitals).
    controllers : dict
        run name -> a description of its controller (the subtitle).
    """

    plant: str = ""
    trajectory: str = ""
    gravity: tuple = (0.0, 0.0, -9.81)
    legends: dict = field(default_factory=dict)
    controllers: dict = field(default_factory=dict)

    @classmethod
    def from_configs(cls, configs: dict) -> "PlotInfo":
        """From resolved run configurations ``{name: Experiment.resolved}``."""
        from ..params import RobotParams
        from .words import controller_words

        plants, trajs, legends, ctrls, grav = [], [], {}, {}, None
        for name, cfg in configs.items():
            cfg = cfg or {}
            plants.append(str((cfg.get("plant") or {}).get("type") or ""))
            trajs.append(str((cfg.get("trajectory") or {}).get("type") or ""))
            ctrls[name] = controller_words(cfg, name)
            legends[name] = name.upper()
            if grav is None and isinstance(cfg.get("robot"), dict):
                rob = cfg["robot"]
                grav = rob.get("gravity", RobotParams.paper().gravity) if rob else None
        return cls(plant=_join(plants), trajectory=_join(trajs),
                   gravity=tuple(grav) if grav is not None else RobotParams.paper().gravity,
                   legends=legends, controllers=ctrls)

    @classmethod
    def from_run_dir(cls, run_dir) -> "PlotInfo":
        """From a :class:`~lindelta.experiments.results.RunDir` (its runs'
        configurations, and the robot each records)."""
        info = cls.from_configs({n: r.config for n, r in run_dir.runs.items()})
        if run_dir.runs:
            info.gravity = tuple(run_dir.run().robot.gravity)
        if not info.plant:
            info.plant = run_dir.plant
        return info


def _join(words) -> str:
    seen = []
    for w in words:
        if w and w not in seen:
            seen.append(w)
    return " / ".join(seen)


# --------------------------------------------------------------------------- #
# per-pixel decimation

def decimate(t, y, t0: float, t1: float, n_px: int):
    """The samples of a line y(t) that can be seen at ``n_px`` pixel columns.

    Splits [t0, t1] into ``n_px`` columns and keeps, in time order, the
    first, last, smallest and largest sample of each column (the M4 rule):
    drawn at that width, the line covers the same pixels as with every
    sample. NaN samples are kept (they break the line as before). Samples
    outside [t0, t1] are dropped except the nearest one on each side (so the
    line reaches the edge).

    Parameters
    ----------
    t : (N,) increasing
    y : (N,)
    t0, t1 : float, the horizontal range drawn
    n_px : int, pixel columns of that range

    Returns
    -------
    (t, y) with at most about 4 n_px + 2 samples.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    lo = max(int(np.searchsorted(t, t0, side="left")) - 1, 0)
    hi = min(int(np.searchsorted(t, t1, side="right")) + 1, t.size)
    t, y = t[lo:hi], y[lo:hi]
    n_px = max(int(n_px), 1)
    if t.size <= 4 * n_px or t1 <= t0:
        return t, y
    col = np.clip(((t - t0) / (t1 - t0) * n_px).astype(np.int64), -1, n_px)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    ends = np.r_[starts[1:], t.size] - 1
    yy = np.where(np.isnan(y), np.inf, y)
    keep = np.zeros(t.size, dtype=bool)
    keep[starts] = True
    keep[ends] = True
    # the smallest and largest sample of each column (ties: all of them)
    order = np.arange(t.size)
    seg = np.repeat(np.arange(starts.size), ends - starts + 1)
    mins = np.minimum.reduceat(yy, starts)
    maxs = np.maximum.reduceat(np.where(np.isnan(y), -np.inf, y), starts)
    keep[order[yy == mins[seg]]] = True
    keep[order[np.where(np.isnan(y), -np.inf, y) == maxs[seg]]] = True
    keep |= np.isnan(y)
    return t[keep], y[keep]


def thin_path(points, tol: float):
    """The points of a path (N, k) at least ``tol`` of path length apart.

    Keeps the first sample, the last, every non-finite one (they break the
    line), and the first sample after each further ``tol`` of path length:
    the dropped samples lie within ``tol`` of a kept one, so a path drawn
    with a pen of about a pixel looks the same when ``tol`` is a fraction of
    a pixel.

    Parameters
    ----------
    points : (N, k) float
    tol : float, in the units of ``points``

    Returns
    -------
    (M, k) float, M <= N, in the original order.
    """
    pts = np.asarray(points, dtype=float)
    if pts.shape[0] <= 2 or not tol > 0:
        return pts
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    bad = ~np.isfinite(step)
    s = np.concatenate([[0.0], np.cumsum(np.where(bad, 0.0, step))])
    cell = np.floor(s / tol)
    keep = np.r_[True, cell[1:] != cell[:-1]]
    keep[-1] = True
    keep |= ~np.all(np.isfinite(pts), axis=1)
    keep[1:] |= bad
    return pts[keep]


# --------------------------------------------------------------------------- #
def _new(figsize, margins) -> Figure:
    """A figure with fixed margins (inches: left, right, bottom, top)."""
    import matplotlib as mpl

    with mpl.rc_context(RC):
        fig = Figure(figsize=figsize, dpi=DPI)
    FigureCanvasAgg(fig)
    w, h = figsize
    left, right, bottom, top = margins
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h)
    return fig


def _order(runs):
    return [(k, runs[k]) for k in ("ctc", "pid") if k in runs] + \
           [(k, v) for k, v in runs.items() if k not in ("ctc", "pid")]


def _style(name, info, k):
    st = dict(STYLE.get(name) or dict(color=CYCLE[k % len(CYCLE)], linestyle="-", linewidth=1.3))
    st["label"] = info.legends.get(name) or st.get("label") or name.upper()
    return st


def _incomplete_note(ax, runs, info):
    bad = [info.legends.get(k) or k.upper() for k, r in _order(runs) if not r.complete]
    if bad:
        ax.text(0.99, 0.02, "INCOMPLETE run: " + ", ".join(bad), transform=ax.transAxes,
                ha="right", va="bottom", color="red", fontsize=9)


def _subtitle(info, runs) -> str:
    parts = []
    if info.trajectory:
        parts.append(f"{info.trajectory} trajectory")
    if info.plant:
        parts.append(f"{info.plant} plant")
    from .words import gravity_words

    parts.append(f"gravity along {gravity_words(info.gravity)}")
    ctrls = [info.controllers[n] for n, _ in _order(runs) if n in info.controllers]
    if ctrls:
        parts.append(" vs ".join(ctrls))
    return "; ".join(parts)


def _titles(fig, title, info, runs):
    with _rc():
        fig.suptitle(title, y=1 - 0.10 / fig.get_figheight(), va="top", fontsize=11)
        sub = getattr(fig, "_lindelta_subtitle", None)
        if sub is None:
            fig._lindelta_subtitle = fig.text(0.5, 1 - 0.36 / fig.get_figheight(), "",
                                              ha="center", va="top", fontsize=8.5, color="0.25")
        fig._lindelta_subtitle.set_text(_subtitle(info, runs))


def _rc():
    import matplotlib as mpl

    return mpl.rc_context(RC)


def _axes_px(fig, ax) -> int:
    """Width of ``ax`` in pixels at the figure's dpi."""
    return max(int(ax.get_position().width * fig.get_figwidth() * fig.dpi), 1)


def _vertical(g):
    """(axis for the 3-D view's vertical, whether that axis must be inverted):
    the picture's "up" is -g."""
    g = np.asarray(g, dtype=float)
    if not np.any(g):
        return "z", False
    k = int(np.argmax(np.abs(g)))
    return "xyz"[k], bool(g[k] > 0)  # g along +axis: up is -axis, so invert it


def fig_trajectory(runs, info: PlotInfo | None = None, zoom=None, title_prefix: str = "",
                   reuse: Figure | None = None) -> Figure:
    """The reference and the platform paths, in 3-D and seen along Z.

    Left: 3-D view (X, Y, Z in mm), drawn with "up" against gravity (-g at
    the top of the picture, so a wall-mounted robot with g along -Y shows Y
    upwards). Right: the same paths seen along Z (X-Y plane, equal scales),
    where a start transient and the tracking differences are visible.
    ``zoom`` and ``reuse`` are accepted for a uniform signature and unused.
    """
    info = info or PlotInfo()
    with _rc():
        fig = _new((11.0, 5.4), (0.25, 0.2, 0.85, 0.75))
        gs = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.0), wspace=0.22)
        ax3 = fig.add_subplot(gs[0, 0], projection="3d")
        ax2 = fig.add_subplot(gs[0, 1])
        ordered = _order(runs)
        ref = ordered[0][1].p_ref * 1e3 if ordered else np.empty((0, 3))
        allp = np.vstack([r.p * 1e3 for _, r in ordered] + [ref]) if ordered else ref
        finite = allp[np.all(np.isfinite(allp), axis=1)]
        span = float(np.max(np.ptp(finite, axis=0))) if finite.size else 1.0
        px = _axes_px(fig, ax2)
        tol3, tol2 = 0.25 * span / px, 0.25 * span / px
        for k, (name, res) in enumerate(ordered):
            st = _style(name, info, k)
            p = thin_path(res.p * 1e3, tol3)
            ax3.plot(p[:, 0], p[:, 1], p[:, 2], **st)
            p2 = thin_path(res.p[:, :2] * 1e3, tol2)
            ax2.plot(p2[:, 0], p2[:, 1], **st)
        # the reference last, on top, so it stays visible under a close track;
        # a reference that does not move (a hold) is a marker
        rfin = ref[np.all(np.isfinite(ref), axis=1)]
        if rfin.shape[0] and float(np.max(np.ptp(rfin, axis=0))) <= tol2:
            mk = dict(color="black", marker="x", markersize=7, linestyle="none",
                      label="reference")
            ax3.plot(rfin[-1:, 0], rfin[-1:, 1], rfin[-1:, 2], **mk)
            ax2.plot(rfin[-1:, 0], rfin[-1:, 1], **mk)
        else:
            r3 = thin_path(ref, tol3)
            ax3.plot(r3[:, 0], r3[:, 1], r3[:, 2], **REF_STYLE)
            r2 = thin_path(ref[:, :2], tol2)
            ax2.plot(r2[:, 0], r2[:, 1], **REF_STYLE)
        if finite.size:
            # each axis spans at least a tenth of the largest span: a path that
            # hardly moves along an axis is not blown up to fill it
            lo, hi = finite.min(axis=0), finite.max(axis=0)
            half = np.maximum(hi - lo, max(0.1 * span, 1e-9)) * 0.55
            mid = 0.5 * (lo + hi)
            ax3.set_xlim(mid[0] - half[0], mid[0] + half[0])
            ax3.set_ylim(mid[1] - half[1], mid[1] + half[1])
            ax3.set_zlim(mid[2] - half[2], mid[2] + half[2])
        if ordered and len(ordered[0][1].p):
            p0 = ordered[0][1].p[0] * 1e3
            ax3.scatter([p0[0]], [p0[1]], [p0[2]], color="red", s=18, zorder=5, label="start")
            ax2.plot([p0[0]], [p0[1]], "o", color="red", markersize=4, label="start")
        ax3.set_xlabel("X (mm)")
        ax3.set_ylabel("Y (mm)")
        ax3.set_zlabel("Z (mm)")
        vert, invert = _vertical(info.gravity)
        kw = {"vertical_axis": vert} if vert != "z" else {}
        ax3.view_init(elev=22, azim=-60 if vert == "z" else -130, **kw)
        if invert:
            getattr(ax3, f"invert_{vert}axis")()
        from .words import gravity_words

        ax3.set_title(f"3-D, up = against gravity (g along {gravity_words(info.gravity)})", y=1.0)
        for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
            axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
        ax2.set_xlabel("X (mm)")
        ax2.set_ylabel("Y (mm)")
        ax2.set_title("Seen along Z (X-Y plane)", y=1.0)
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(True, alpha=0.3)
        # one legend for both views, under them
        handles, names = ax2.get_legend_handles_labels()
        if handles:
            fig.legend(handles, names, loc="lower center", ncols=len(handles), frameon=False,
                       bbox_to_anchor=(0.5, 0.01))
        _incomplete_note(ax2, runs, info)
        _titles(fig, f"{title_prefix}Reference and platform paths", info, runs)
    return fig


def _window(runs, zoom):
    """(t_first, t_last, zoom window or None) of the runs."""
    ts = [r.t for _, r in _order(runs) if len(r.t)]
    if not ts:
        return 0.0, 1.0, None
    t_first = min(float(t[0]) for t in ts)
    t_last = max(float(t[-1]) for t in ts)
    if zoom is False:
        return t_first, t_last, None
    if zoom is None:
        if t_last <= t_first:
            return t_first, t_last, None
        return t_first, t_last, (t_first + 0.1 * (t_last - t_first), t_last)
    z0, z1 = (float(v) for v in zoom)
    return t_first, t_last, (z0, z1)


def _stacked_axes(ncol: int, reuse: Figure | None):
    """A figure of 3 x ncol time panels: ``reuse`` emptied of its data when it
    is such a figure (its axes, ticks and texts are kept: creating them is
    most of a figure's drawing time), else a new one."""
    held = getattr(reuse, "_lindelta_stack", None)
    if held is not None and held[0] == ncol:
        fig, axes = reuse, held[1]
        for ax in axes.flat:
            for art in list(ax.lines) + list(ax.texts):
                art.remove()
            ax.relim()
            ax.set_autoscaley_on(True)
        for lg in list(fig.legends):
            lg.remove()
        return fig, axes
    fig = _new((8.0 if ncol == 1 else 11.5, 7.0), (0.8, 0.2, 0.95, 0.95))
    axes = np.atleast_2d(fig.subplots(3, ncol, sharex="col", squeeze=False,
                                      gridspec_kw=dict(hspace=0.12, wspace=0.16)))
    fig._lindelta_stack = (ncol, axes)
    return fig, axes


def _stacked(runs, series, labels, ylabel_fmt, title, scale, info, zoom,
             reuse: Figure | None = None) -> Figure:
    """Three stacked panels (one per component) of series(run) * scale against
    time; with a zoom window (t0, t1), a second column shows that window with
    its own vertical scale (a start transient hides the steady error).
    ``reuse``: a figure this function returned before, drawn again with this
    data (see :func:`_stacked_axes`)."""
    t_first, t_last, win = _window(runs, zoom)
    ncol = 1 if win is None else 2
    with _rc():
        fig, axes = _stacked_axes(ncol, reuse)
        for j in range(ncol):
            a, b = (t_first, t_last) if j == 0 else win
            if b <= a:
                b = a + 1.0
            pad = 0.0 if j == 1 else 0.02 * (b - a)
            px = _axes_px(fig, axes[0, j])
            for i in range(3):
                ax = axes[i, j]
                for k, (name, res) in enumerate(_order(runs)):
                    y = np.asarray(series(res), dtype=float)[:, i] * scale
                    tt, yy = decimate(res.t, y, a, b, px)
                    ax.plot(tt, yy, **_style(name, info, k))
                if j == 0:  # in the zoom column a zero line would undo the zoom
                    ax.axhline(0.0, color="grey", linewidth=0.6)
                ax.grid(True, alpha=0.3)
                ax.xaxis.set_major_locator(MaxNLocator(nbins=8, steps=[1, 2, 2.5, 5, 10]))
                ax.yaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
                ax.set_xlim(a - pad, b + pad)
                if j == 0:
                    ax.set_ylabel(ylabel_fmt.format(labels[i]))
                if j == 1:
                    # own vertical scale: from the samples in the window only
                    vals = [np.asarray(series(r), dtype=float)[(r.t >= a) & (r.t <= b), i] * scale
                            for _, r in _order(runs)]
                    vals = np.concatenate(vals) if vals else np.empty(0)
                    vals = vals[np.isfinite(vals)]
                    if vals.size:
                        lo, hi = float(vals.min()), float(vals.max())
                        m = 0.05 * (hi - lo) if hi > lo else max(abs(hi), 1e-12) * 0.05 + 1e-12
                        ax.set_ylim(lo - m, hi + m)
        if ncol == 2:
            # a fixed title position (y given): no tight-bbox search at each draw
            axes[0, 0].set_title("whole run", y=1.0)
            axes[0, 1].set_title(f"window {win[0]:g} s <= t <= {win[1]:g} s, own scale", y=1.0)
        handles, labels_ = axes[0, 0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels_, loc="lower center", ncols=len(handles),
                       frameon=False, bbox_to_anchor=(0.5, 0.01))
        for j in range(ncol):
            axes[-1, j].set_xlabel("time t (s)")
        _incomplete_note(axes[-1, 0], runs, info)
        _titles(fig, title, info, runs)
    return fig


def fig_joint_errors(runs, info: PlotInfo | None = None, zoom=None, title_prefix: str = "",
                     reuse: Figure | None = None) -> Figure:
    """Joint errors q_ref,i - q_i (mm) of the three sliders; ``zoom`` =
    (t0, t1) s adds a column of that window (None: the last 90 % of the run;
    False: none)."""
    return _stacked(runs, lambda r: r.q_ref - r.q, ("q₁", "q₂", "q₃"),
                    "error {} (mm)", f"{title_prefix}Joint errors of the three sliders, "
                    "q_ref − q", 1e3, info or PlotInfo(), zoom, reuse)


def fig_task_errors(runs, info: PlotInfo | None = None, zoom=None, title_prefix: str = "",
                    reuse: Figure | None = None) -> Figure:
    """Platform position errors p_ref - p (mm) in X, Y, Z; ``zoom`` as in
    :func:`fig_joint_errors`."""
    return _stacked(runs, lambda r: r.p_ref - r.p, ("X", "Y", "Z"),
                    "error {} (mm)", f"{title_prefix}Platform position errors in X, Y and Z, "
                    "p_ref − p", 1e3, info or PlotInfo(), zoom, reuse)


def fig_forces(runs, info: PlotInfo | None = None, zoom=None, title_prefix: str = "",
               reuse: Figure | None = None) -> Figure:
    """Actuator forces f_1..f_3 (N) on the sliders; ``zoom`` as in
    :func:`fig_joint_errors`."""
    return _stacked(runs, lambda r: r.f, ("f₁", "f₂", "f₃"), "force {} (N)",
                    f"{title_prefix}Actuator forces on the three sliders", 1.0,
                    info or PlotInfo(), zoom, reuse)


#: name -> figure function; each is called as ``func(runs, info, zoom=...,
#: title_prefix=..., reuse=...)``.
FIGURES = {
    "trajectory": fig_trajectory,
    "joint_errors": fig_joint_errors,
    "task_errors": fig_task_errors,
    "forces": fig_forces,
}


def png_bytes(rgb, dpi: float = DPI) -> bytes:
    """A PNG file of an RGB image, lossless.

    Rows are stored unfiltered (PNG filter type 0) and compressed with zlib
    at level 1. Pillow's PNG writer tries five filters on every row and
    keeps the best, which costs three times as long on these figures for
    files of the same size (measured: 72 ms and 142 kB against 20 ms and
    147 kB for a 1495 x 910 time plot).

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    dpi : float
        Recorded in the file (pHYs chunk, pixels per metre).

    Returns
    -------
    bytes
    """
    import struct
    import zlib

    rgb = np.asarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    raw = np.zeros((h, 1 + 3 * w), dtype=np.uint8)  # a 0 byte (filter None) before each row
    raw[:, 1:] = rgb.reshape(h, 3 * w)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    ppm = int(round(dpi / 0.0254))
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))
            + chunk(b"tEXt", b"Software\x00lindelta")
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), PNG_LEVEL))
            + chunk(b"IEND", b""))


def save(fig: Figure, path) -> None:
    """Save ``fig`` to ``path`` atomically, as PNG at the figure's dpi.

    The figure is drawn once on its Agg canvas and its pixels written as a
    24-bit RGB PNG by :func:`png_bytes` (the figures are opaque: no alpha
    channel). Other suffixes go through matplotlib's savefig.
    """
    from pathlib import Path

    path = Path(path)
    if path.suffix.lower() != ".png":
        atomic_savefig(fig, path, dpi=DPI)
        return
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[:, :, :3]
    atomic_write_bytes(path, png_bytes(rgb, fig.dpi))


def draw_all(runs, info: PlotInfo, path_of, zoom=None, title_prefix=None) -> list:
    """Draw and save every figure of :data:`FIGURES`.

    Parameters
    ----------
    runs : dict name -> result
    info : PlotInfo
    path_of : callable
        name -> the path to write that figure to.
    zoom : (t0, t1) s, None (automatic) or False (no zoom column)
    title_prefix : dict, optional
        name -> text put before the figure's title (e.g. "Fig. 4  ").

    Returns
    -------
    list of the paths written.
    """
    written = []
    last = None
    for name, func in FIGURES.items():
        last = func(runs, info, zoom=zoom, title_prefix=(title_prefix or {}).get(name, ""),
                    reuse=last)
        path = path_of(name)
        save(last, path)
        written.append(path)
    return written


def figures(runs, info: PlotInfo, zoom=None, title_prefix=None) -> dict:
    """Every figure of :data:`FIGURES`, each its own Figure (nothing written).

    Parameters are those of :func:`draw_all`. Returns dict name -> Figure.
    """
    return {name: func(runs, info, zoom=zoom, title_prefix=(title_prefix or {}).get(name, ""))
            for name, func in FIGURES.items()}


def plot_info(described: dict) -> PlotInfo:
    """The :class:`PlotInfo` of one run from
    :func:`lindelta.experiments.results.describe`."""
    info = PlotInfo.from_configs({described["name"]: described["config"]})
    info.gravity = tuple(described["robot"].gravity)
    if not info.plant:
        info.plant = described["plant"]
    return info
