"""Parameter sweeps: one base experiment, many runs, results streamed to disk.

The package is split by concern:

* :mod:`.spec` parses, validates and expands the sweep file (no running);
* :mod:`.journal` is ``runs.jsonl`` (finished runs, resume) and the history
  of invocations kept in ``sweep.json``;
* :mod:`.executors` runs any list of picklable jobs ``fn(job) -> dict`` on
  local processes or a Dask cluster, streamed, resumable and with a progress
  bar (the API other analyses build on: read its docstring);
* :mod:`.report` writes summary.csv, summary.md and the heat map;
* :mod:`.run` runs a sweep with those (:func:`run_sweep`).

Output directory (:func:`run_sweep`)::

    sweep.json        the sweep (base experiment fully resolved, axes), its hash,
                      and the history of every invocation into the directory
    runs.jsonl        one JSON line per finished run, appended as batches finish,
                      each naming the invocation that computed it
    summary.csv       one row per run: overrides and metrics (at the end)
    summary.md        the best runs and the spread (at the end)
    heatmap_rmse.png  for a grid over exactly two keys (at the end)

Resume rule: a directory holding the ``sweep.json`` of the same sweep (same
hash: same resolved base experiment and same axes) is resumed: finished runs
(complete lines of ``runs.jsonl``; a torn last line is dropped) are kept and
only the others are run. A directory holding a different sweep is refused.
``force=True`` always starts the sweep over (only files lindelta wrote are
replaced or removed). A directory in use by another run is refused (the
lock of :class:`lindelta.io.OutputDir`).

Dask is optional: ``pip install "lindelta[cluster]"`` for ``scheduler=``.
"""

from .executors import DEFAULT_WORKER_TIMEOUT, ExecutionError
from .journal import Journal, read_runs
from .report import is_complete
from .run import OUTPUTS, SweepSummary, run_one, run_sweep, run_sweep_spec, sweep_metrics
from .spec import (FORMAT, MAX_RUNS, Axis, SweepSpec, load_sweep, run_id, sweep_from_dict,
                   validate_sweep_runs)

__all__ = ["Axis", "SweepSpec", "SweepSummary", "load_sweep", "sweep_from_dict", "run_sweep",
           "run_sweep_spec", "read_runs", "run_id", "run_one", "sweep_metrics",
           "validate_sweep_runs", "Journal", "ExecutionError", "is_complete", "FORMAT",
           "MAX_RUNS", "OUTPUTS", "DEFAULT_WORKER_TIMEOUT"]
