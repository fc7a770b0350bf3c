"""The outputs of a comparison: ranked tables (Markdown, CSV), a heat map of
controllers by scenario, and the error traces of every run by scenario."""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from ..io import atomic_savefig, atomic_write_text, safe_name
from .metrics import METRICS

#: metrics drawn in the overview figure (those of them the spec asks for)
OVERVIEW = ("rmse", "max_error", "rms_force", "force_tv")


def _value(rec, metric):
    v = (rec.get("metrics") or {}).get(metric)
    return math.nan if v is None or not rec.get("complete") else float(v)


def _fmt(v) -> str:
    """A value as its cell; NaN (a run that stopped early) as 'stopped'."""
    return "stopped" if not np.isfinite(v) else f"{v:.3g}"


def _label(rec, metric) -> str:
    """The cell of a run without a value: 'stopped' only for a run that
    stopped early; a complete run whose metric is undefined says why."""
    if not rec.get("complete"):
        return "stopped"
    return "not settled" if metric == "settling_time" else "n/a"


def grid(spec, records, metric) -> np.ndarray:
    """(n_controllers, n_scenarios) values; NaN where a run has none (it
    stopped early, or its metric is undefined: see :func:`labels`)."""
    by = {r["id"]: r for r in records}
    C, S = list(spec.controllers), list(spec.scenarios)
    return np.array([[_value(by[f"{c}|{s}"], metric) for s in S] for c in C])


def labels(spec, records, metric) -> list:
    """(n_controllers, n_scenarios) text of each cell, the value formatted or
    why there is none."""
    by = {r["id"]: r for r in records}
    out = []
    for c in spec.controllers:
        row = []
        for s in spec.scenarios:
            rec = by[f"{c}|{s}"]
            v = _value(rec, metric)
            row.append(_fmt(v) if np.isfinite(v) else _label(rec, metric))
        out.append(row)
    return out


def ranking(spec, records, metric):
    """Rows (controller, values per scenario, mean rank, cell texts) sorted best first.

    In each scenario the controllers are ranked 1.. by the metric (lower is
    better); ties share the lower rank. A run without a value (stopped early,
    or a complete run whose metric is undefined, e.g. never settled) ranks
    last: rank n of n controllers, however many share it.
    """
    C = list(spec.controllers)
    G = grid(spec, records, metric)
    T = labels(spec, records, metric)
    ranks = np.empty_like(G)
    for j in range(G.shape[1]):
        col = G[:, j]
        for i in range(len(C)):
            ranks[i, j] = (1 + np.sum(col[np.isfinite(col)] < col[i])
                           if np.isfinite(col[i]) else len(C))
    mean = ranks.mean(axis=1)
    order = sorted(range(len(C)), key=lambda i: (mean[i], C[i]))
    return [(C[i], G[i], mean[i], T[i]) for i in order]


def markdown(spec, records, metric) -> str:
    unit, meaning = METRICS[metric]
    S = list(spec.scenarios)
    lines = [f"## {metric} ({unit}): {meaning}", "",
             "| rank | controller | " + " | ".join(S) + " | mean rank |",
             "|---:|---|" + "---:|" * len(S) + "---:|"]
    for k, (c, vals, mr, text) in enumerate(ranking(spec, records, metric), 1):
        lines.append(f"| {k} | {c} | " + " | ".join(text) + f" | {mr:.2f} |")
    return "\n".join(lines) + "\n"


def write_reports(spec, records, out) -> None:
    metrics = spec.options["metrics"]
    # the long table: one row per run
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["controller", "scenario", "complete", "message"] + list(METRICS))
    by = {r["id"]: r for r in records}
    for r in spec.runs:
        rec = by[r.id]
        m = rec.get("metrics") or {}
        w.writerow([r.controller, r.scenario, rec["complete"], rec["message"]]
                   + ["" if m.get(k) is None else repr(float(m[k])) for k in METRICS])
    atomic_write_text(out.file("metrics.csv"), buf.getvalue())
    # ranked tables
    head = [f"# Controller comparison: {spec.description or spec.source}", "",
            f"Plant: {spec.plant_type}. Errors are the platform's |p_ref - p|, after a "
            f"settling window of {spec.options['window']:g} s; settling band "
            f"{spec.options['settle_tol']:g} m. Lower is better; 'stopped' marks a run that "
            f"stopped early, 'not settled' a complete run that never stayed in the band, "
            f"'n/a' a complete run whose metric is undefined (each ranked last).", "",
            "Scenarios: " + "; ".join(f"**{k}**: {v.get('description', '') or k}"
                                      for k, v in spec.scenarios.items()), ""]
    atomic_write_text(out.file("ranking.md"),
                      "\n".join(head) + "\n" + "\n".join(markdown(spec, records, m)
                                                         for m in metrics))
    for m in metrics:
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["rank", "controller"] + list(spec.scenarios) + ["mean_rank"])
        for k, (c, vals, mr, _) in enumerate(ranking(spec, records, m), 1):
            w.writerow([k, c] + ["" if not np.isfinite(v) else repr(float(v)) for v in vals]
                       + [f"{mr:.4g}"])
        atomic_write_text(out.file(f"ranking_{m}.csv"), buf.getvalue())
    overview(spec, records, out, [m for m in OVERVIEW if m in metrics] or metrics[:4])
    traces(spec, records, out)


def overview(spec, records, out, metrics) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    C, S = list(spec.controllers), list(spec.scenarios)
    n = len(metrics)
    cols = 2 if n > 1 else 1
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(1.2 * len(S) * cols + 3.5,
                                                  0.45 * len(C) * rows + 1.8),
                             squeeze=False)
    for ax, m in zip(axes.ravel(), metrics):
        G = grid(spec, records, m)
        T = labels(spec, records, m)
        pos = G[np.isfinite(G) & (G > 0)]
        norm = LogNorm(pos.min(), pos.max()) if pos.size and pos.max() > pos.min() else None
        im = ax.imshow(np.where(np.isfinite(G) & (G > 0), G, np.nan), cmap="viridis_r",
                       norm=norm, aspect="auto")
        for i in range(len(C)):
            for j in range(len(S)):
                v = G[i, j]
                ax.text(j, i, T[i][j], ha="center",
                        va="center", fontsize=7,
                        color="k" if not np.isfinite(v) or norm is None or
                        norm(v) < 0.5 else "w")
        ax.set_xticks(range(len(S)), S, rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(C)), C, fontsize=8)
        unit = METRICS[m][0]
        ax.set_title(f"{m} ({unit}), log colour scale" if norm is not None else f"{m} ({unit})",
                     fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02).set_label(unit, fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"Controllers by scenario on the {spec.plant_type} plant (lower is better)",
                 fontsize=10)
    # fixed margins (tight_layout measures every label: seconds per figure)
    W, H = fig.get_size_inches()
    fig.subplots_adjust(left=1.3 / W, right=1 - 0.3 / W, bottom=0.9 / H, top=1 - 0.55 / H,
                        wspace=0.45, hspace=0.9 * 0.9 / (H / rows))
    atomic_savefig(fig, out.file("overview.png"), dpi=110)
    plt.close(fig)


def traces(spec, records, out) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {r["id"]: r for r in records}
    for s, sc in spec.scenarios.items():
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        for c in spec.controllers:
            rec = by[f"{c}|{s}"]
            t = np.asarray(rec["trace_t"], float)
            e = np.asarray(rec["trace_e"], float)
            label = c + ("" if rec["complete"] else " (stopped)")
            ax.semilogy(t, np.maximum(e, 1e-12), lw=1.0, label=label)
        if spec.options["window"] > 0:
            ax.axvline(spec.options["window"], color="0.5", ls="--", lw=0.8,
                       label="settling window")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|p_ref - p| (m)")
        ax.set_title(f"Tracking error, scenario {s!r}" +
                     (f": {sc.get('description')}" if sc.get("description") else ""),
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.subplots_adjust(left=0.11, right=0.98, bottom=0.12, top=0.92)
        atomic_savefig(fig, out.file(f"traces_{safe_name(s)}.png"), dpi=100)
        plt.close(fig)
