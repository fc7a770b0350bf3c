"""The paper's Figures 4-7 from simulated runs.

Each figure function takes ``runs``, a mapping ``{"ctc": SimResult, "pid":
SimResult}`` (either may be missing), and returns a
:class:`matplotlib.figure.Figure`. Figures are built without pyplot (no global
state, no display needed, Agg canvas); save them with :func:`save` (atomic,
:func:`lindelta.io.atomic_savefig`).

Errors are plotted in millimetres (the labels say so); positions in
millimetres, forces in newtons, time in seconds.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io import atomic_savefig

#: Line style of each run: label, colour, line style, width.
STYLE = {
    "ctc": dict(label="CTC", color="tab:blue", linestyle="-", linewidth=1.4),
    "pid": dict(label="PID", color="tab:orange", linestyle="--", linewidth=1.4),
}
REF_STYLE = dict(label="desired", color="black", linestyle=":", linewidth=1.2)
DPI = 130


def _new(figsize) -> Figure:
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _order(runs):
    return [(k, runs[k]) for k in ("ctc", "pid") if k in runs] + \
           [(k, v) for k, v in runs.items() if k not in ("ctc", "pid")]


def _style(name):
    return STYLE.get(name, dict(label=name.upper(), linewidth=1.2))


def _suffix(plant):
    return f" ({plant} plant)" if plant else ""


def _incomplete_note(ax, runs):
    bad = [STYLE.get(k, {}).get("label", k) for k, r in _order(runs) if not r.complete]
    if bad:
        ax.text(0.99, 0.02, "INCOMPLETE run: " + ", ".join(bad), transform=ax.transAxes,
                ha="right", va="bottom", color="red", fontsize=9)


def fig4_trajectory(runs, plant: str = "") -> Figure:
    """Fig. 4: the desired helix and the paths of the platform, in 3-D and from above.

    Left: 3-D view (X, Y, Z in mm) of the desired path and the actual paths
    under CTC and PID. Right: the same seen along Z (X-Y plane), where the
    start transient from (0, 0) to the helix at (0, r0) and the tracking
    differences are visible.
    """
    fig = _new((11.0, 5.0))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    ordered = _order(runs)
    for name, res in ordered:
        p = res.p * 1e3
        st = _style(name)
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], **st)
        ax2.plot(p[:, 0], p[:, 1], **st)
    # the desired path last, on top, so it stays visible under a close track
    ref = ordered[0][1].p_ref * 1e3 if ordered else np.empty((0, 3))
    ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], **REF_STYLE)
    ax2.plot(ref[:, 0], ref[:, 1], **REF_STYLE)
    if ordered and len(ordered[0][1].p):
        p0 = ordered[0][1].p[0] * 1e3
        ax3.scatter([p0[0]], [p0[1]], [p0[2]], color="red", s=18, zorder=5, label="start")
        ax2.plot([p0[0]], [p0[1]], "o", color="red", markersize=4, label="start")
    ax3.set_xlabel("X (mm)")
    ax3.set_ylabel("Y (mm)")
    ax3.set_zlabel("Z (mm)")
    ax3.set_title("Platform path in 3-D")
    ax3.view_init(elev=22, azim=-60)
    ax3.legend(loc="upper left", fontsize=8)
    ax2.set_xlabel("X (mm)")
    ax2.set_ylabel("Y (mm)  (gravity along -Y)")
    ax2.set_title("Seen along Z (X-Y plane)")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="center", fontsize=8)
    _incomplete_note(ax2, runs)
    fig.suptitle("Fig. 4  Desired helical trajectory and platform paths" + _suffix(plant))
    return fig


def _stacked(runs, series, labels, ylabel_fmt, title, scale, plant, zoom_from=None) -> Figure:
    """Three stacked panels (one per component) of series(run) * scale against time;
    with ``zoom_from``, a second column shows the same after ``zoom_from`` s with
    its own vertical scale (the start transient hides the steady tracking error)."""
    ncol = 1 if zoom_from is None else 2
    fig = _new((8.0 if ncol == 1 else 11.5, 7.0))
    axes = np.atleast_2d(fig.subplots(3, ncol, sharex="col", squeeze=False))
    for i in range(3):
        for j in range(ncol):
            ax = axes[i, j]
            for name, res in _order(runs):
                y = series(res)[:, i] * scale
                t = res.t
                if j == 1:
                    m = t >= zoom_from
                    t, y = t[m], y[m]
                ax.plot(t, y, **_style(name))
            if j == 0:  # in the zoom column a zero line would undo the zoom
                ax.axhline(0.0, color="grey", linewidth=0.6)
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylabel_fmt.format(labels[i]))
    if ncol == 2:
        axes[0, 0].set_title("whole run")
        axes[0, 1].set_title(f"after the start transient (t >= {zoom_from:g} s), own scale")
        axes[0, 1].set_xlim(zoom_from, max(float(r.t[-1]) for _, r in _order(runs))
                            if runs else zoom_from + 1)
    handles, labels_ = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels_, loc="outside lower center", ncols=len(handles), fontsize=9,
               frameon=False)
    for j in range(ncol):
        axes[-1, j].set_xlabel("time t (s)")
    _incomplete_note(axes[-1, 0], runs)
    fig.suptitle(title + _suffix(plant))
    return fig


def fig5_joint_errors(runs, plant: str = "", zoom_from: float | None = 1.0) -> Figure:
    """Fig. 5: joint errors q_ref,i - q_i (mm) of the three sliders, CTC vs PID;
    with ``zoom_from``, a second column after ``zoom_from`` s."""
    return _stacked(runs, lambda r: r.q_ref - r.q, ("q_1", "q_2", "q_3"),
                    "error ${}$ (mm)", "Fig. 5  Joint errors of the three sliders, "
                    "$q_{ref} - q$", 1e3, plant, zoom_from)


def fig6_task_errors(runs, plant: str = "", zoom_from: float | None = 1.0) -> Figure:
    """Fig. 6: platform position errors p_ref - p (mm) in X, Y, Z, CTC vs PID;
    with ``zoom_from``, a second column after ``zoom_from`` s."""
    return _stacked(runs, lambda r: r.p_ref - r.p, ("X", "Y", "Z"),
                    "error {} (mm)", "Fig. 6  Platform position errors in X, Y and Z, "
                    "$p_{ref} - p$", 1e3, plant, zoom_from)


def fig7_forces(runs, plant: str = "", zoom_from: float | None = 0.5) -> Figure:
    """Fig. 7: actuator forces f_1..f_3 (N), CTC vs PID; with ``zoom_from``, a
    second column after ``zoom_from`` s (the start spike hides the rest)."""
    return _stacked(runs, lambda r: r.f, ("f_1", "f_2", "f_3"), "force ${}$ (N)",
                    "Fig. 7  Actuator forces on the three sliders", 1.0, plant, zoom_from)


FIGURES = {
    "fig4_trajectory.png": fig4_trajectory,
    "fig5_joint_errors.png": fig5_joint_errors,
    "fig6_task_errors.png": fig6_task_errors,
    "fig7_forces.png": fig7_forces,
}


def save(fig: Figure, path) -> None:
    """Save ``fig`` to ``path`` atomically (PNG at the figure's dpi)."""
    atomic_savefig(fig, path, dpi=DPI)
