"""Result files: provenance and the per-run time series (CSV).

The time series CSV has one row per control sample and SI units named in the
header::

    # lindelta 0.1.0 time series; run=ctc; plant=rigid-rod; complete=true; SI units
    t_s,q1_m,q2_m,q3_m,qd1_m_s,...,f3_n,constraint_residual_m,...

The first, commented line is informative only: ``results.json`` (its
``"complete"`` flags) is the authority on whether a run finished. A run that
stopped early says ``complete=false`` there and gives the reason on a second
commented line. Files are written atomically (:mod:`lindelta.io`).
"""

from __future__ import annotations

import io

import numpy as np

from .._util import package_version as _version, provenance  # noqa: F401  (re-exported)
from ..errors import OutputError
from ..io import atomic_write_text

#: (result attribute, column stem, unit suffix) of the fixed CSV columns, in order.
COLUMNS = (
    ("q", "q{i}", "m"),
    ("qd", "qd{i}", "m_s"),
    ("q_ref", "q_ref{i}", "m"),
    ("qd_ref", "qd_ref{i}", "m_s"),
    ("qdd_ref", "qdd_ref{i}", "m_s2"),
    ("p", "p_{ax}", "m"),
    ("p_ref", "p_ref_{ax}", "m"),
    ("f", "f{i}", "n"),
)


def column_names(result) -> list[str]:
    """CSV column names for ``result``: fixed columns, then its extra columns."""
    names = ["t_s"]
    for _, stem, unit in COLUMNS:
        for i, ax in enumerate("xyz"):
            names.append(stem.format(i=i + 1, ax=ax) + "_" + unit)
    names += list((result.extra or {}).keys())
    return names


def timeseries_table(result) -> np.ndarray:
    """The samples of ``result`` as one (N, n_columns) array in CSV column order."""
    t = np.asarray(result.t, dtype=float).reshape(-1, 1)
    n = t.shape[0]
    parts = [t]
    for attr, _, _ in COLUMNS:
        a = np.asarray(getattr(result, attr), dtype=float).reshape(n, 3)
        parts.append(a)
    for key, col in (result.extra or {}).items():
        parts.append(np.asarray(col, dtype=float).reshape(n, 1))
    return np.hstack(parts)


def write_timeseries_csv(path, result, run: str = "", plant: str = "") -> None:
    """Write the time series of ``result`` to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
    result : SimResult
    run, plant : str
        Names recorded on the commented first line (informative only).
    """
    names = column_names(result)
    data = timeseries_table(result)
    buf = io.StringIO()
    lindelta_v = _version("lindelta") or "unknown"
    buf.write(f"# lindelta {lindelta_v} time series; run={run or '?'}; plant={plant or '?'}; "
              f"complete={'true' if result.complete else 'false'}; SI units "
              f"(m, m/s, m/s^2, N, rad); results.json is the authority on completeness\n")
    if not result.complete:
        msg = " ".join(str(result.message).split())
        buf.write(f"# INCOMPLETE: {msg}\n")
    buf.write(",".join(names) + "\n")
    if data.size:
        np.savetxt(buf, data, fmt="%.12g", delimiter=",")
    atomic_write_text(path, buf.getvalue())


def read_timeseries_csv(path) -> dict:
    """Read a time series CSV written by :func:`write_timeseries_csv`.

    Returns
    -------
    dict
        One (N,) float array per column, keyed by the column name
        (``"t_s"``, ``"q1_m"``, ...), plus ``"_comments"``: the list of
        commented header lines (without ``#``).
    """
    try:
        with open(path, encoding="utf-8") as fh:
            comments = []
            header = None
            for line in fh:
                if line.startswith("#"):
                    comments.append(line[1:].strip())
                    continue
                header = line.strip()
                break
            names = header.split(",") if header else None
            rows = fh.read()
    except UnicodeDecodeError:
        raise OutputError(f"{str(path)!r} is not a lindelta time series (not text)") from None
    except OSError as exc:
        raise OutputError(f"cannot read time series {str(path)!r}: {exc.strerror}") from None
    if not names:
        raise OutputError(f"{str(path)!r} is not a lindelta time series (no header line)")
    if rows.strip():
        try:
            data = np.loadtxt(io.StringIO(rows), delimiter=",", ndmin=2, dtype=float)
        except ValueError as exc:
            raise OutputError(f"{str(path)!r} is damaged: {exc}") from None
    else:
        data = np.empty((0, len(names)))
    if data.shape[1] != len(names):
        raise OutputError(f"{str(path)!r}: {data.shape[1]} values per row but "
                          f"{len(names)} column names")
    out = {name: data[:, k].copy() for k, name in enumerate(names)}
    out["_comments"] = comments
    return out


def stack(ts: dict, stem: str, unit: str, axes: bool = False) -> np.ndarray:
    """(N, 3) array of columns ``stem1_unit..stem3_unit`` (or ``stem_x_unit``...)."""
    keys = ([f"{stem}_{ax}_{unit}" for ax in "xyz"] if axes
            else [f"{stem}{i}_{unit}" for i in (1, 2, 3)])
    missing = [k for k in keys if k not in ts]
    if missing:
        raise OutputError(f"time series has no column {missing[0]!r}")
    return np.stack([ts[k] for k in keys], axis=1)
