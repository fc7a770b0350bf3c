"""The journal of finished runs (``runs.jsonl``) and the history of a sweep's
invocations (``sweep.json``): what makes a sweep resumable.

``runs.jsonl`` holds one JSON object per line, one line per finished run,
appended (and fsynced) as batches finish. A killed writer can leave only a
torn *last* line; :meth:`Journal.scan` drops it (and, with ``repair``, cuts it
off the file so that the next line starts on a line of its own). Nothing else
of a line is ever rewritten.

``sweep.json`` keeps the sweep (its resolved base experiment and axes, whose
hash decides whether a directory can be resumed) and ``invocations``: one
entry per ``lindelta sweep`` call into the directory, in order, each with its
start and end time, lindelta and library versions, machine, executor, and
what it did (runs found finished, runs computed, outcome). Every run line
records the ``invocation`` (its index in that list) that computed it, so a
resumed sweep does not lose the provenance of its earlier runs. ``--force``
starts the sweep and its history over.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
from pathlib import Path

import numpy as np

from .._util import jsonable
from .spec import _canon, run_id

__all__ = ["Journal", "read_runs", "record_at", "new_invocation", "invocation_history"]


class Journal:
    """A JSON-lines file of finished jobs, keyed by their ``"id"``.

    Parameters
    ----------
    path : path of the file (it need not exist yet)
    """

    def __init__(self, path):
        self.path = Path(path)

    def lines(self, repair: bool = False):
        """Yield ``(byte offset, parsed object or None)`` of every complete
        line; a torn last line is dropped (and cut off with ``repair``)."""
        if not self.path.exists():
            return
        good_end = 0
        torn = False
        with open(self.path, "rb") as fh:
            pos = 0
            for line in fh:
                start, pos = pos, pos + len(line)
                if not line.endswith(b"\n"):
                    torn = True  # the last line, cut short
                    break
                good_end = pos
                try:
                    rec = json.loads(line)
                except ValueError:
                    rec = None
                yield start, rec if isinstance(rec, dict) else None
        self.torn = torn
        if torn and repair:
            with open(self.path, "r+b") as fh:
                fh.truncate(good_end)
                fh.flush()
                os.fsync(fh.fileno())

    def scan(self, valid=None, repair: bool = False) -> dict:
        """``{id: byte offset}`` of the first valid line of each id.
        ``valid(record) -> bool`` filters lines (default: any with a str id)."""
        out: dict = {}
        for off, rec in self.lines(repair=repair):
            if rec is None or not isinstance(rec.get("id"), str):
                continue
            if valid is not None and not valid(rec):
                continue
            out.setdefault(rec["id"], off)
        return out

    def read_at(self, fh, offset: int) -> dict:
        """The record at ``offset`` of the open (binary) file ``fh``."""
        return record_at(fh, offset)


def record_at(fh, off) -> dict:
    fh.seek(int(off))
    return json.loads(fh.readline())


def read_runs(path, spec=None, repair: bool = False):
    """Scan a sweep's ``runs.jsonl``: byte offsets of the valid line of each run.

    Parameters
    ----------
    path : path of runs.jsonl
    spec : SweepSpec, optional
        Lines whose index, id and overrides do not match a run of ``spec`` are
        ignored (they cannot come from this sweep).
    repair : bool
        Cut a torn last line (a write interrupted mid-line) off the file so
        that appended lines start on a line of their own.

    Returns
    -------
    offsets : (n_runs,) int64 array, -1 where the run has no line (spec given),
        or a dict id -> offset (no spec)
    n_torn : int  1 if a torn last line was dropped
    """
    j = Journal(path)
    j.torn = False
    if spec is None:
        offsets = {}
        for off, rec in j.lines(repair=repair):
            if rec is not None and "id" in rec and "index" in rec:
                offsets.setdefault(rec["id"], off)
        return offsets, int(j.torn)
    offsets = np.full(spec.n_runs, -1, dtype=np.int64)
    for off, rec in j.lines(repair=repair):
        if rec is None:
            continue
        rid, idx = rec.get("id"), rec.get("index")
        if not (isinstance(idx, int) and not isinstance(idx, bool) and 0 <= idx < spec.n_runs
                and offsets[idx] < 0):
            continue
        ov = spec.overrides_at(idx)
        if rid != run_id(idx, ov) or \
                _canon(rec.get("overrides")) != _canon(jsonable(ov, nonfinite="none")):
            continue
        offsets[idx] = off
    return offsets, int(j.torn)


# --------------------------------------------------------------------------- #
def _iso_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def new_invocation(executor: str, n_resumed: int, force: bool) -> dict:
    """The provenance of this invocation (its end is filled in later)."""
    import sys

    from ..experiments.outputs import provenance

    from .. import __version__

    return {"started_utc": _iso_now(), "finished_utc": None, "outcome": "running",
            "lindelta_version": __version__, "provenance": provenance(),
            "host": socket.gethostname(), "pid": os.getpid(),
            "command": " ".join([Path(sys.argv[0]).name if sys.argv and sys.argv[0]
                                 else "python"] + sys.argv[1:]),
            "executor": executor, "forced": bool(force), "n_found_finished": int(n_resumed),
            "n_computed": 0}


def invocation_history(old_sweep_json: dict | None, resumed: bool) -> list:
    """The earlier invocations to keep: those of the sweep being resumed (a
    sweep.json written before histories were kept counts as one invocation)."""
    if not resumed or not isinstance(old_sweep_json, dict):
        return []
    hist = old_sweep_json.get("invocations")
    if isinstance(hist, list):
        return [h for h in hist if isinstance(h, dict)]
    legacy = {k: old_sweep_json.get(k) for k in ("created_utc", "lindelta_version",
                                                 "provenance")}
    return [{"started_utc": legacy["created_utc"], "finished_utc": None, "outcome": "unknown",
             "lindelta_version": legacy["lindelta_version"],
             "provenance": legacy["provenance"]}]
