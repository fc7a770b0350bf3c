"""The reports of a sweep, built at the end by reading ``runs.jsonl`` back
(nothing of the runs is kept in memory):

* ``summary.csv``: one row per finished run, in index order, written with the
  standard library's :mod:`csv` (RFC 4180 quoting);
* ``summary.md``: the best complete runs, the spread, the runs that failed;
* ``heatmap_rmse.png``: Y and total RMSE over a grid of exactly two keys.

A run counts as *complete* only when its record says ``"complete": true``:
runs that stopped early, were refused, or ended incomplete (a joint limit, a
workspace exit, a tracking-error bound) are counted as failed and are never
ranked or drawn as data.
"""

from __future__ import annotations

import csv
import heapq
import json
import math
from pathlib import Path

import numpy as np

from .._util import is_real as _is_real
from ..io import OutputDir, atomic_open, atomic_savefig, atomic_write_text
from .journal import read_runs, record_at as _record_at
from .spec import SweepSpec

__all__ = ["write_summaries", "summary_md", "heatmap", "is_complete"]

# --------------------------------------------------------------------------- #
# Summaries (read back from runs.jsonl: nothing of the runs is kept in memory).
_CORE = (("rmse_x_m", ("rmse_m", "x")), ("rmse_y_m", ("rmse_m", "y")),
         ("rmse_z_m", ("rmse_m", "z")), ("rmse_norm_m", ("rmse_norm_m",)),
         ("joint_rmse_1_m", ("joint_rmse_m", 0)), ("joint_rmse_2_m", ("joint_rmse_m", 1)),
         ("joint_rmse_3_m", ("joint_rmse_m", 2)), ("max_abs_error_m", ("max_abs_error_m",)),
         ("max_abs_force_n", ("max_abs_force_n",)))
_SKIP = {"rmse_m", "joint_rmse_m", "complete", "message", "rmse_norm_m", "n_samples",
         "duration_s"}


def _get(m, path):
    try:
        for p in path:
            m = m[p]
        return m
    except (KeyError, IndexError, TypeError):
        return None


def is_complete(rec: dict) -> bool:
    """Whether a run record is a complete run (the only kind that is data):
    its ``complete`` flag is true, and so is its metrics' flag when given."""
    m = rec.get("metrics")
    return rec.get("complete") is True and not (isinstance(m, dict)
                                               and m.get("complete") is False)


def _csv_cell(v):
    """A value as the text of its CSV cell (the csv module does the quoting)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def write_summaries(spec: SweepSpec, out: OutputDir, runs_path: Path) -> dict:
    """Write summary.csv, summary.md and (a grid over two keys) the heat map.

    Returns
    -------
    dict  name -> Path of each file, and ``"_stats"``: n_complete, n_failed
          and the best records.
    """
    offsets, _ = read_runs(runs_path, spec)
    n = spec.n_runs
    y = np.full(n, np.nan)
    tot = np.full(n, np.nan)
    wall = np.full(n, np.nan)
    best: list = []  # heap of (-rmse_norm, index), the 10 best
    failures: list = []
    n_complete = n_failed = 0
    csv_path = out.file("summary.csv")
    with open(runs_path, "rb") as rf, atomic_open(csv_path) as cf_:
        extra_cols = []  # plant diagnostics: the numeric metrics of the first run that has any
        for off in offsets[offsets >= 0]:
            m = _record_at(rf, off).get("metrics")
            if m:
                extra_cols = [k for k, v in m.items() if k not in _SKIP
                              and k not in dict(_CORE) and (v is None or _is_real(v))]
                break
        header = (["id", "index"] + list(spec.keys) + ["complete", "wall_s"]
                  + [c for c, _ in _CORE] + extra_cols + ["message"])
        w = csv.writer(cf_, lineterminator="\n")
        w.writerow(header)
        for i in range(n):
            off = offsets[i]
            if off < 0:
                continue
            rec = _record_at(rf, off)
            m = rec.get("metrics") or {}
            wall[i] = rec.get("wall_s") or np.nan
            if is_complete(rec):
                n_complete += 1
                yv, tv = _get(m, ("rmse_m", "y")), m.get("rmse_norm_m")
                y[i] = np.nan if yv is None else yv
                tot[i] = np.nan if tv is None else tv
                if tv is not None:
                    item = (-tv, -i)
                    if len(best) < 10:
                        heapq.heappush(best, item)
                    else:
                        heapq.heappushpop(best, item)
            else:
                n_failed += 1
                if len(failures) < 5:
                    failures.append((rec["id"], rec["overrides"], rec.get("message", "")))
            row = ([rec["id"], i] + [rec["overrides"].get(k) for k in spec.keys]
                   + [is_complete(rec), rec.get("wall_s")]
                   + [_get(m, pth) for _, pth in _CORE] + [m.get(c) for c in extra_cols]
                   + [rec.get("message", "")])
            w.writerow([_csv_cell(v) for v in row])
        best_recs = []
        for neg, negi in sorted(best, reverse=True):
            r = _record_at(rf, offsets[-negi])
            best_recs.append({"id": r["id"], "index": r["index"], "overrides": r["overrides"],
                              "metrics": r["metrics"]})
    n_missing = int((offsets < 0).sum())
    files = {"sweep.json": out.path / "sweep.json", "runs.jsonl": runs_path,
             "summary.csv": csv_path}
    md = summary_md(spec, best_recs, y, tot, wall, n_complete, n_failed, n_missing, failures)
    files["summary.md"] = atomic_write_text(out.file("summary.md"), md)
    if spec.mode == "grid" and len(spec.axes) == 2:
        files["heatmap_rmse.png"] = heatmap(spec, y, tot, out.file("heatmap_rmse.png"))
    files["_stats"] = {"n_complete": n_complete, "n_failed": n_failed, "best": best_recs}
    return files


def _unit(spec: SweepSpec, key: str) -> str:
    """Unit of a dotted experiment key from the config schema ('' if none)."""
    try:  # the schema's units; none if this version of the schema has no such table
        from ..config import SCHEMA
    except ImportError:
        return ""

    parts = key.split(".")
    table, leaf = parts[0], parts[-1]
    if len(parts) == 3 and table == "controller" and parts[1] == "model_robot":
        table = "robot"
    sch = SCHEMA.get(table)
    if sch is None:
        return ""
    k = sch["common"].get(leaf)
    if k is None and "by_type" in sch:
        t = spec.base.resolved.get(table, {}).get("type")
        k = sch["by_type"].get(t, {}).get(leaf)
    return getattr(k, "unit", "") or ""


def _label(spec, key) -> str:
    u = _unit(spec, key)
    return f"{key} ({u})" if u else key


def _fmt_v(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return json.dumps(v) if not isinstance(v, str) else v


def _mm(v) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v * 1e3:.4g}"


def _mm3(p) -> str:
    return "(" + ", ".join(f"{1e3 * x:.4g}" for x in p) + ") mm"


def _start(exp):
    """(where the run starts, in words; its initial error p_ref(0) - p(0), m,
    or None when there is none to give) of one experiment."""
    start = exp.resolved["simulation"]["start"]
    if start == "reference":
        return "on the reference, moving with it", np.zeros(3), None
    if start == "paper":
        p0 = np.array([0.0, 0.0, exp.robot.z_min])
        where = f"at rest at (0, 0, z_min) = {_mm3(p0)}"
    else:
        p0 = np.asarray(start, float)
        where = f"at rest at {_mm3(p0)}"
    try:
        p_ref0 = np.asarray(exp.trajectory.evaluate(np.zeros(1))[0], float).reshape(3)
    except Exception:  # a trajectory that cannot say where it starts: say what is known
        return where, None, None
    return where, p_ref0 - p0, p_ref0


def _probe_values(axis) -> list:
    if axis.kind == "uniform":
        return [axis.low, 0.5 * (axis.low + axis.high)]
    return list(axis.values[:1]) + list(axis.values[-1:])


def start_text(spec: SweepSpec) -> str:
    """Where the runs start and how far from their reference (the base
    experiment's [simulation] start and trajectory), and which swept keys
    change that from run to run (each tried at two of its values)."""
    exp = spec.base
    where, e, p_ref0 = _start(exp)
    varied = []
    for a in spec.axes:
        for v in _probe_values(a):
            try:
                _, e2, _ = _start(exp.with_overrides({a.key: v}))
            except Exception:  # a value valid only with other keys: say it may change it
                e2 = None
            if e is None or e2 is None or not np.allclose(e2, e, rtol=0, atol=1e-12):
                varied.append(a.key)
                break
    but = (" for the base experiment; the swept " + ", ".join(f"`{k}`" for k in varied)
           + (" changes" if len(varied) == 1 else " change") + " it from run to run.") \
        if varied else "."
    if p_ref0 is None and e is not None:
        return f"the runs start {where} (no initial error)" + but
    if e is None:
        return f"the runs start {where}" + but
    return (f"the runs start {where}, {1e3 * np.linalg.norm(e):.4g} mm from the reference's "
            f"start {_mm3(p_ref0)} (error in X, Y, Z: {_mm3(e)})" + but)


def summary_md(spec, best, y, tot, wall, n_complete, n_failed, n_missing, failures) -> str:
    L = [f"# Sweep {spec.name or Path(spec.source).stem}", ""]
    if spec.description:
        L += [spec.description, ""]
    L += [f"- sweep file: `{spec.source}` (hash `{spec.hash[:12]}`)",
          f"- base experiment: `{spec.base.source}`; plant `{spec.base.plant_type}`, "
          f"controller `{spec.base.controller_type}`",
          f"- mode: {spec.mode}, "
          + (" x ".join(f"{a.key} ({len(a.values)})" for a in spec.axes) if spec.mode == "grid"
             else f"{spec.samples} samples, seed {spec.seed}: "
             + ", ".join(f"{a.key} ~ " + (f"U({a.low:g}, {a.high:g})" if a.kind == "uniform"
                                          else f"choice of {len(a.values)}")
                         for a in spec.axes)),
          f"- runs: {spec.n_runs}; complete {n_complete}; failed (stopped early, ended incomplete "
          f"or refused) {n_failed}"
          + (f"; not run yet {n_missing}" if n_missing else ""),
          f"- median wall time per run: {np.nanmedian(wall):.3g} s" if np.isfinite(wall).any()
          else "- no run finished", ""]
    if spec.fixed:
        L += ["Fixed for every run: " + ", ".join(f"`{k} = {_fmt_v(v)}`"
                                                 for k, v in spec.fixed.items()), ""]
    L += ["RMSE is the task-space RMSE over every control sample of the run, its start "
          f"included: {start_text(spec)} `total` is the RMSE of the 3-D error |p_ref - p|. "
          "Only runs that completed are ranked.", "",
          f"## Best {len(best)} runs (lowest total RMSE)", ""]
    head = ["rank", "id"] + [_label(spec, k) for k in spec.keys] + \
        ["X RMSE (mm)", "Y RMSE (mm)", "Z RMSE (mm)", "total RMSE (mm)", "max |f| (N)"]
    L += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r, rec in enumerate(best, 1):
        m = rec["metrics"]
        f = m.get("max_abs_force_n")
        L.append("| " + " | ".join(
            [str(r), f"`{rec['id']}`"] + [_fmt_v(rec["overrides"][k]) for k in spec.keys]
            + [_mm(_get(m, ("rmse_m", ax))) for ax in "xyz"] + [_mm(m.get("rmse_norm_m")),
                                                                "-" if f is None else f"{f:.4g}"])
            + " |")
    if best and spec.mode == "grid":
        pos = spec.grid_index(best[0]["index"])
        edge = [f"{a.key} = {_fmt_v(a.values[i])} is the {'lowest' if i == 0 else 'highest'} "
                f"value swept" for a, i in zip(spec.axes, pos)
                if len(a.values) > 2 and i in (0, len(a.values) - 1)]
        if edge:
            L += ["", "The best run lies on the edge of the grid (" + "; ".join(edge)
                  + "): the optimum may lie outside the range swept."]
    L += ["", "## Spread over the complete runs", "",
          "| metric | min | 10 % | median | 90 % | max |", "|---|---|---|---|---|---|"]
    for name, arr in (("Y RMSE (mm)", y), ("total RMSE (mm)", tot)):
        a = arr[np.isfinite(arr)] * 1e3
        if a.size:
            q = np.percentile(a, [0, 10, 50, 90, 100])
            L.append(f"| {name} | " + " | ".join(f"{v:.4g}" for v in q) + " |")
        else:
            L.append(f"| {name} | - | - | - | - | - |")
    if failures:
        L += ["", f"## Failed runs: stopped early, ended incomplete or refused ({n_failed}; the first "
                  f"{len(failures)})", ""]
        for rid, ov, msg in failures:
            shown = ", ".join(f"{k} = {_fmt_v(v)}" for k, v in ov.items())
            L.append(f"- `{rid}` ({shown}): {' '.join(str(msg).split())}")
    L.append("")
    return "\n".join(L)


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    x = np.log10(v) if log else v
    mid = 0.5 * (x[1:] + x[:-1])
    e = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]]) \
        if len(x) > 1 else np.array([x[0] - 0.5, x[0] + 0.5])
    return 10 ** e if log else e


def _axis_geometry(values):
    """(plot coordinates, cell edges, log?, tick labels or None) of one grid axis."""
    vals = list(values)
    if all(_is_real(v) for v in vals) and len(vals) > 0:
        a = np.asarray(vals, dtype=float)
        if len(a) == 1 or np.all(np.diff(a) > 0):
            log = bool(len(a) > 2 and a[0] > 0 and a[-1] / a[0] > 20
                       and np.ptp(np.diff(np.log(a))) < np.ptp(np.diff(a)) / a.mean())
            return a, _edges(a, log), log, None
    pos = np.arange(len(vals), dtype=float)
    return pos, _edges(pos, False), False, [_fmt_v(v) for v in vals]


def heatmap(spec: SweepSpec, y, tot, path) -> Path:
    # no pyplot and no layout engine (as lindelta's other figures): a Figure on
    # the Agg canvas with fixed margins; constrained layout drew it twice and
    # took more than half of the heat map's time
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    a0, a1 = spec.axes
    x, xe, xlog, xt = _axis_geometry(a0.values)
    yy, ye, ylog, yt = _axis_geometry(a1.values)
    shape = spec.shape
    fig = Figure(figsize=(12.5, 5.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.15, top=0.80, wspace=0.32)
    both = np.concatenate([y, tot]) * 1e3
    fin_all = both[np.isfinite(both)]
    log_c = bool(fin_all.size and fin_all.min() > 0 and fin_all.max() / fin_all.min() > 5)
    for ax, arr, title, long in ((axes[0], y, "Y RMSE", "Y RMSE"),
                                 (axes[1], tot, "total task RMSE",
                                  "total task RMSE (RMS of |p_ref - p|)")):
        Z = (arr.reshape(shape) * 1e3).T  # rows: second key, columns: first key
        fin = Z[np.isfinite(Z)]
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.75")
        if not fin_all.size:
            norm = Normalize(0, 1)
        elif log_c:  # one colour scale for both panels
            norm = LogNorm(vmin=fin_all.min(), vmax=fin_all.max())
        else:
            norm = Normalize(vmin=fin_all.min(), vmax=fin_all.max())
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap=cmap, norm=norm,
                             shading="flat")
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label(f"{title} (mm)" + (", log scale" if log_c else ""))
        if log_c:
            cb.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            cb.ax.yaxis.set_minor_formatter(FuncFormatter(
                lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "25" else ""))
        plain = FuncFormatter(lambda v, _: f"{v:g}")
        if xlog:
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(plain)
        if ylog:
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(plain)
        if xt is not None:
            ax.set_xticks(x, xt, rotation=45, ha="right")
        if yt is not None:
            ax.set_yticks(yy, yt)
        ax.set_xlabel(_label(spec, a0.key))
        ax.set_ylabel(_label(spec, a1.key))
        sub = long
        if fin.size:
            j, i = np.unravel_index(np.nanargmin(Z), Z.shape)
            ax.plot(x[i], yy[j], marker="*", ms=14, mfc="white", mec="black")
            sub += (f"\nbest {fin.min():.4g} mm at {a0.key} = {_fmt_v(a0.values[i])}, "
                    f"{a1.key} = {_fmt_v(a1.values[j])}")
        n_bad = int((~np.isfinite(Z)).sum())
        if n_bad:
            sub += f"\n(grey: {n_bad} runs stopped early or failed)"
        ax.set_title(sub, fontsize=10)
    fig.suptitle(f"{spec.name or Path(spec.source).stem}: {spec.base.controller_type.upper()} "
                 f"on the {spec.base.plant_type} plant, {spec.n_runs} runs "
                 f"({spec.base.resolved['simulation']['duration']:g} s each)", fontsize=11)
    atomic_savefig(fig, path, dpi=110)
    return Path(path)
