"""Parameter sweeps: one base experiment, many runs, results streamed to disk.

A sweep file (TOML) names a base experiment and the values to vary::

    name = "ctc-gains"                  # optional
    description = "..."                 # optional
    base = "paper_ctc.toml"             # an experiment file, relative to this file,
                                        # or an inline [base] table with the
                                        # experiment's own tables
    [sweep]
    mode = "grid"                       # or "random"
    batch_size = 16                     # optional: runs per worker task
    [sweep.set]                         # optional: fixed overrides of the base
    "plant.type" = "rigid-rod"
    [sweep.grid]                        # mode = "grid": the Cartesian product
    "controller.kp" = [500.0, 1000.0, 1500.0]
    "controller.kv" = {low = 50.0, high = 400.0, num = 8}   # inclusive linspace

    # mode = "random": samples = N, seed = S and
    # [sweep.random]
    # "robot.m_load" = {low = 0.0, high = 1.0}             # uniform
    # "controller.w" = {values = [0.3, 0.5, 0.7]}          # choice

Keys are the dotted keys of :meth:`lindelta.config.Experiment.with_overrides`;
every run's overrides are validated against the experiment schema before any
run starts, and every problem raises :class:`~lindelta.errors.ConfigError`
naming the file and the key.

Runs are numbered in expansion order (grid: the first key varies slowest;
random: run i draws from ``numpy.random.default_rng([seed, i])``, so a run's
values do not depend on ``samples``) and have the stable id
``r<index>-<hash of its overrides>``.

Output directory (:func:`run_sweep`)::

    sweep.json        the sweep (base experiment fully resolved, axes) and its hash
    runs.jsonl        one JSON line per finished run, appended as batches finish
    summary.csv       one row per run: overrides and metrics (at the end)
    summary.md        the best runs and the spread (at the end)
    heatmap_rmse.png  for a grid over exactly two keys (at the end)

Resume rule: a directory holding the ``sweep.json`` of the same sweep (same
hash: same resolved base experiment and same axes) is resumed: finished runs
(complete lines of ``runs.jsonl``; a torn last line is dropped) are kept and
only the others are run. A directory holding a different sweep is refused.
``force=True`` always starts the sweep over (only files lindelta wrote are
replaced or removed).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import datetime as _dt
import hashlib
import heapq
import itertools
import json
import math
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from ._util import is_real as _is_real, jsonable, nearest, read_toml, show as _show, suggest
from .errors import ConfigError, LindeltaError, OutputError, ParameterError, SimulationError
from .io import MARKER, OutputDir, atomic_open, atomic_savefig, atomic_write_json, atomic_write_text

__all__ = ["Axis", "SweepSpec", "SweepSummary", "load_sweep", "sweep_from_dict", "run_sweep",
           "run_sweep_spec", "read_runs", "FORMAT"]

FORMAT = "lindelta-sweep/1"
MAX_RUNS = 1_000_000

_TOP = ("name", "description", "base", "sweep")
_SWEEP = ("mode", "set", "grid", "random", "samples", "seed", "batch_size")
_GRID_LEAF = ("low", "high", "num", "scale")
_RANDOM_LEAF = ("low", "high", "values")
_OUTPUTS = ("sweep.json", "runs.jsonl", "summary.csv", "summary.md", "heatmap_rmse.png")


# --------------------------------------------------------------------------- #
def _canon(obj) -> str:
    """Canonical JSON (sorted keys, no spaces): the text that ids and hashes hash."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def _digest(obj, n: int = 64) -> str:
    return hashlib.sha256(_canon(obj).encode("utf-8")).hexdigest()[:n]


def run_id(index: int, overrides: dict) -> str:
    """Stable id of run ``index`` with ``overrides``: ``r000042-1a2b3c4d5e``."""
    return f"r{index:06d}-{_digest(overrides, 10)}"


# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class Axis:
    """One swept key.

    Attributes
    ----------
    key : str       dotted experiment key, e.g. ``"controller.kp"``
    kind : str      ``"list"`` (grid values), ``"uniform"`` or ``"choice"`` (random)
    values : tuple  grid values or the choices (empty for uniform)
    low, high : float or None   bounds of a uniform draw
    """

    key: str
    kind: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None

    def to_json(self) -> dict:
        d = {"key": self.key, "kind": self.kind}
        if self.kind == "uniform":
            d.update(low=self.low, high=self.high)
        else:
            d["values"] = list(self.values)
        return d


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base experiment and the axes.

    Attributes
    ----------
    source : str            the sweep file (or a name for an in-memory spec)
    base : Experiment       the base experiment with ``set`` applied
    mode : "grid" | "random"
    axes : tuple of Axis
    samples, seed : int or None (random mode)
    fixed : dict            the ``[sweep.set]`` overrides (already in ``base``)
    name, description : str
    batch_size : int or None   runs per worker task (None: automatic)
    """

    source: str
    base: object
    mode: str
    axes: tuple
    samples: int | None = None
    seed: int | None = None
    fixed: dict = field(default_factory=dict)
    name: str = ""
    description: str = ""
    batch_size: int | None = None

    @property
    def keys(self) -> tuple:
        return tuple(a.key for a in self.axes)

    @property
    def shape(self) -> tuple:
        """Grid shape (one entry per key); ``(samples,)`` for random."""
        if self.mode == "grid":
            return tuple(len(a.values) for a in self.axes)
        return (self.samples,)

    @property
    def n_runs(self) -> int:
        """Number of runs: the exact product of the shape (Python ints, no overflow)."""
        return math.prod(int(n) for n in self.shape)

    def overrides_at(self, index: int) -> dict:
        """The overrides of run ``index`` (0 <= index < n_runs), in O(1)."""
        if not 0 <= index < self.n_runs:
            raise IndexError(f"run index {index} outside [0, {self.n_runs})")
        if self.mode == "grid":
            out = {}
            rest = index
            idx = []
            for n in reversed(self.shape):
                idx.append(rest % n)
                rest //= n
            for a, i in zip(self.axes, reversed(idx)):
                out[a.key] = copy.deepcopy(a.values[i])
            return out
        rng = np.random.default_rng([self.seed, index])
        out = {}
        for a in self.axes:
            if a.kind == "uniform":
                out[a.key] = float(rng.uniform(a.low, a.high))
            else:
                out[a.key] = copy.deepcopy(a.values[int(rng.integers(len(a.values)))])
        return out

    def grid_index(self, index: int) -> tuple:
        """Position of run ``index`` in the grid (one index per key)."""
        return tuple(int(i) for i in np.unravel_index(index, self.shape))

    def runs(self, start: int = 0) -> Iterator[tuple]:
        """Yield ``(index, id, overrides)`` for every run, lazily."""
        for i in range(start, self.n_runs):
            ov = self.overrides_at(i)
            yield i, run_id(i, ov), ov

    def identity(self) -> dict:
        """What makes two sweeps the same (and the resume hash): the resolved
        base experiment, the mode, the axes, samples and seed."""
        return {"format": FORMAT, "base": self.base.resolved, "mode": self.mode,
                "axes": [a.to_json() for a in self.axes], "samples": self.samples,
                "seed": self.seed}

    @property
    def hash(self) -> str:
        return _digest(self.identity())

    def to_json(self) -> dict:
        d = self.identity()
        d.update(spec_hash=self.hash, source=self.source, name=self.name,
                 description=self.description, fixed=self.fixed, n_runs=self.n_runs,
                 base_source=self.base.source)
        return d


# --------------------------------------------------------------------------- #
def _err(source, where, msg) -> ConfigError:
    return ConfigError(f"{source}: {where}: {msg}" if where else f"{source}: {msg}")


def _flatten(source, table: str, raw, leaf_keys) -> dict:
    """Dotted keys -> leaf (a list or a table with one of ``leaf_keys``).

    Accepts ``"controller.kp" = [...]`` and ``controller.kp = [...]`` (nested
    tables) alike."""
    out: dict = {}

    def walk(prefix, node):
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict) and not any(x in v for x in leaf_keys):
                if not v:
                    raise _err(source, f"[{table}] {key}", "empty table: give a list of values "
                               f"or a table with {', '.join(leaf_keys)}")
                walk(key, v)
            else:
                if key in out:
                    raise _err(source, f"[{table}] {key}", "given twice")
                out[key] = v
    if not isinstance(raw, dict):
        raise _err(source, f"[{table}]", f"must be a table of dotted keys, got {_show(raw)}")
    walk("", raw)
    return out


def _finite(source, where, v, what) -> float:
    if not _is_real(v):
        raise _err(source, where, f"{what} must be a number, got {type(v).__name__} {_show(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise _err(source, where, f"{what} must be finite, got {_show(v)}")
    return x


def _plain_ok(v) -> bool:
    if isinstance(v, (bool, int, float, str)):
        return True
    return isinstance(v, list) and all(_plain_ok(x) for x in v)


def _finite_all(v) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return all(_finite_all(x) for x in v) if isinstance(v, list) else True


def _check_values(source, where, values) -> tuple:
    if not isinstance(values, list) or not values:
        raise _err(source, where, f"must be a non-empty list of values, got {_show(values)}")
    _check_count(source, where, len(values), "values")
    seen = set()
    out = []
    for i, v in enumerate(values):
        if not _plain_ok(v):
            raise _err(source, where, f"element {i} ({type(v).__name__} {_show(v)}): values "
                                      f"must be numbers, strings, booleans or lists of them")
        if not _finite_all(v):
            raise _err(source, where, f"element {i} must be finite, got {_show(v)}")
        c = _canon(v)
        if c in seen:
            raise _err(source, where, f"value {_show(v)} is given twice")
        seen.add(c)
        out.append(jsonable(v, unknown="keep"))
    return tuple(out)


def _grid_axis(source, key, leaf) -> Axis:
    where = f"[sweep.grid] {key}"
    if isinstance(leaf, list):
        return Axis(key, "list", _check_values(source, where, leaf))
    if not isinstance(leaf, dict):
        raise _err(source, where, f"must be a list of values or a table {{low, high, num}}, "
                                  f"got {type(leaf).__name__} {_show(leaf)}")
    for k in leaf:
        if k not in _GRID_LEAF:
            raise _err(source, f"{where}.{k}", f"unknown key"
                                               f"{suggest(k, _GRID_LEAF, none=';')} allowed keys: "
                                               f"{', '.join(_GRID_LEAF)}")
    for k in ("low", "high", "num"):
        if k not in leaf:
            raise _err(source, f"{where}.{k}", "missing required key (a grid range needs low, "
                                               "high and num: num values from low to high "
                                               "inclusive; scale = 'linear' or 'log')")
    lo = _finite(source, f"{where}.low", leaf["low"], "low")
    hi = _finite(source, f"{where}.high", leaf["high"], "high")
    num = leaf["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 2:
        raise _err(source, f"{where}.num", f"must be an integer >= 2, got {_show(num)}")
    _check_count(source, f"{where}.num", num, "values")  # before anything is allocated
    if not lo < hi:
        raise _err(source, where, f"low must be < high, got low = {lo:g}, high = {hi:g}")
    scale = leaf.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise _err(source, f"{where}.scale", f"must be 'linear' or 'log', got {_show(scale)}")
    if scale == "log":
        if lo <= 0:
            raise _err(source, f"{where}.low", f"must be > 0 for scale = 'log', got {lo:g}")
        vals = np.geomspace(lo, hi, num)
        vals[0], vals[-1] = lo, hi
    else:
        vals = np.linspace(lo, hi, num)
    return Axis(key, "list", tuple(float(x) for x in vals))


def _random_axis(source, key, leaf) -> Axis:
    where = f"[sweep.random] {key}"
    if not isinstance(leaf, dict):
        raise _err(source, where, f"must be a table {{low, high}} (uniform) or {{values = "
                                  f"[...]}} (choice), got {type(leaf).__name__} {_show(leaf)}")
    for k in leaf:
        if k not in _RANDOM_LEAF:
            raise _err(source, f"{where}.{k}", f"unknown key"
                                               f"{suggest(k, _RANDOM_LEAF, none=';')} "
                                               f"allowed keys: {', '.join(_RANDOM_LEAF)}")
    if "values" in leaf:
        if "low" in leaf or "high" in leaf:
            raise _err(source, where, "give either {low, high} (uniform) or {values} "
                                      "(choice), not both")
        return Axis(key, "choice", _check_values(source, f"{where}.values", leaf["values"]))
    for k in ("low", "high"):
        if k not in leaf:
            raise _err(source, f"{where}.{k}", "missing required key (a uniform draw needs "
                                               "low and high)")
    lo = _finite(source, f"{where}.low", leaf["low"], "low")
    hi = _finite(source, f"{where}.high", leaf["high"], "high")
    if not lo < hi:
        raise _err(source, where, f"low must be < high, got low = {lo:g}, high = {hi:g}")
    return Axis(key, "uniform", low=lo, high=hi)


def _check_count(source, where, n: int, what: str) -> None:
    """Refuse a count (Python int, any size) above MAX_RUNS, naming the key."""
    if n > MAX_RUNS:
        raise _err(source, where, f"{n} {what} is more than the limit of {MAX_RUNS} runs "
                                  f"of one sweep; split the sweep")


def _check_grid_size(source, axes) -> None:
    """Refuse a grid of more than MAX_RUNS runs (exact product of Python ints:
    no wrap-around, whatever the sizes), naming every key and its count."""
    n_runs = math.prod(len(a.values) for a in axes)
    if n_runs > MAX_RUNS:
        raise _err(source, "[sweep.grid]", " x ".join(f"{a.key} ({len(a.values)})" for a in axes)
                   + f" = {n_runs} runs is more than the limit of {MAX_RUNS}; split the sweep")


def _int_key(source, where, v, lo) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise _err(source, where, f"must be an integer >= {lo}, got {_show(v)}")
    return int(v)


def sweep_from_dict(d: dict, source: str = "<sweep>", base_dir=None,
                    validate_runs: bool = True) -> SweepSpec:
    """Validate a sweep given as nested dicts (the parsed TOML).

    Parameters
    ----------
    d : dict
        ``base`` (a path, or a dict of experiment tables; an Experiment is also
        accepted) and ``sweep``; optional ``name`` and ``description``.
    source : str
        Name for messages (the sweep file's path).
    base_dir : path, optional
        Directory a relative ``base`` path is taken from (default: the current one).
    validate_runs : bool
        Build every run's experiment (``Experiment.with_overrides``) now, so a
        bad value fails before anything runs.

    Raises
    ------
    ConfigError naming ``source`` and the key.
    """
    from .config import Experiment, load_experiment

    if not isinstance(d, dict):
        raise _err(source, None, f"a sweep must be a table, got {type(d).__name__}")
    for k in d:
        if k not in _TOP:
            raise _err(source, None, f"unknown top-level key {k!r}"
                                     f"{suggest(k, _TOP, none=';')} allowed: "
                                     + ", ".join(_TOP))
    for k in ("name", "description"):
        if k in d and not isinstance(d[k], str):
            raise _err(source, k, f"must be a string, got {_show(d[k])}")
    if "base" not in d:
        raise _err(source, "base", "missing required key: give base = \"experiment.toml\" "
                                   "(relative to the sweep file) or a [base] table with the "
                                   "experiment's tables")
    raw_base = d["base"]
    if isinstance(raw_base, Experiment):
        base = raw_base
    elif isinstance(raw_base, str):
        p = Path(raw_base)
        if not p.is_absolute():
            p = Path(base_dir or ".") / p
        try:
            base = load_experiment(p)
        except ConfigError as exc:
            raise ConfigError(f"{source}: base = {raw_base!r}: {exc}") from None
    elif isinstance(raw_base, dict):
        base = Experiment.from_dict(raw_base, source=f"{source} [base]")
    else:
        raise _err(source, "base", f"must be a file name or a table, got "
                                   f"{type(raw_base).__name__} {_show(raw_base)}")

    sw = d.get("sweep")
    if sw is None:
        raise _err(source, "[sweep]", "missing required table (mode = \"grid\" with "
                                      "[sweep.grid], or mode = \"random\" with samples, seed "
                                      "and [sweep.random])")
    if not isinstance(sw, dict):
        raise _err(source, "[sweep]", f"must be a table, got {_show(sw)}")
    for k in sw:
        if k not in _SWEEP:
            raise _err(source, f"[sweep] {k}", f"unknown key{suggest(k, _SWEEP, none=';')} "
                                               f"allowed keys: {', '.join(_SWEEP)}")
    mode = sw.get("mode")
    if mode not in ("grid", "random"):
        hint = ""
        if isinstance(mode, str):
            near = nearest(mode, ("grid", "random"))
            hint = f" (did you mean {near!r}?)" if near else ""
        raise _err(source, "[sweep] mode", ("missing required key" if mode is None else
                                            f"got {_show(mode)}{hint}")
                   + "; allowed: 'grid', 'random'")
    batch = None
    if "batch_size" in sw:
        batch = _int_key(source, "[sweep] batch_size", sw["batch_size"], 1)

    fixed = {}
    if "set" in sw:
        fixed = {k: jsonable(v, unknown="keep")
                 for k, v in _flatten(source, "sweep.set", sw["set"], ()).items()}
        for k, v in fixed.items():
            if not _plain_ok(v):
                raise _err(source, f"[sweep.set] {k}", f"must be a number, string, boolean or "
                                                       f"list, got {type(v).__name__} {_show(v)}")
            if not _finite_all(v):
                raise _err(source, f"[sweep.set] {k}", f"must be finite, got {_show(v)}")
        if fixed:
            try:
                base = base.with_overrides(fixed, source=f"{base.source} with [sweep.set] of "
                                                          f"{source}")
            except ConfigError as exc:
                raise ConfigError(f"{source}: [sweep.set]: {exc}") from None

    samples = seed = None
    if mode == "grid":
        for k in ("random", "samples", "seed"):
            if k in sw:
                raise _err(source, f"[sweep] {k}", "applies only to mode = 'random'")
        if "grid" not in sw:
            raise _err(source, "[sweep.grid]", "missing required table for mode = 'grid' "
                                               "(dotted keys -> lists of values)")
        leaves = _flatten(source, "sweep.grid", sw["grid"], _GRID_LEAF)
        axes = []
        for k, v in leaves.items():  # the run count checked as each axis comes
            axes.append(_grid_axis(source, k, v))
            _check_grid_size(source, axes)
        axes = tuple(axes)
    else:
        if "grid" in sw:
            raise _err(source, "[sweep.grid]", "applies only to mode = 'grid'")
        for k in ("samples", "seed"):
            if k not in sw:
                raise _err(source, f"[sweep] {k}", "missing required key for mode = 'random'"
                                                   " (samples >= 1 runs, seed >= 0)")
        samples = _int_key(source, "[sweep] samples", sw["samples"], 1)
        _check_count(source, "[sweep] samples", samples, "samples")
        seed = _int_key(source, "[sweep] seed", sw["seed"], 0)
        if "random" not in sw:
            raise _err(source, "[sweep.random]", "missing required table for mode = 'random' "
                                                 "(dotted keys -> {low, high} or {values})")
        leaves = _flatten(source, "sweep.random", sw["random"], _RANDOM_LEAF)
        axes = tuple(_random_axis(source, k, v) for k, v in leaves.items())
    table = f"sweep.{mode}"
    if not axes:
        raise _err(source, f"[{table}]", "no keys to vary")
    for a in axes:
        if a.key in fixed:
            raise _err(source, f"[{table}] {a.key}", "is also fixed in [sweep.set]")

    spec = SweepSpec(source=str(source), base=base, mode=mode, axes=axes, samples=samples,
                     seed=seed, fixed=fixed, name=d.get("name", ""),
                     description=d.get("description", ""), batch_size=batch)
    # each key on its own first (the message then names the key), then every run
    for a in axes:
        probe = a.values[0] if a.kind != "uniform" else a.low
        try:
            base.with_overrides({a.key: probe}, source=f"{source} [{table}] {a.key} = "
                                                        f"{_show(probe)}")
        except ConfigError as exc:
            raise ConfigError(f"{source}: [{table}] {a.key}: {_strip_source(exc, source)}") \
                from None
    if validate_runs:
        validate_sweep_runs(spec)
    return spec


def _strip_source(exc, source) -> str:
    """The message of a ConfigError from with_overrides without its repeated source."""
    msg = str(exc)
    head = msg.split(": ", 1)
    if len(head) == 2 and head[0].startswith(str(source)):
        return head[1]
    return msg


def validate_sweep_runs(spec: SweepSpec) -> None:
    """Build every run's experiment; raise ConfigError for the first bad one."""
    table = f"sweep.{spec.mode}"
    for i, rid, ov in spec.runs():
        try:
            spec.base.with_overrides(ov, source=f"{spec.source} run {rid}")
        except ConfigError as exc:
            shown = ", ".join(f"{k} = {_show(v)}" for k, v in ov.items())
            raise ConfigError(f"{spec.source}: [{table}] run {i} ({shown}) is not a valid "
                              f"experiment: {_strip_source(exc, spec.source)}") from None


def load_sweep(path, validate_runs: bool = True) -> SweepSpec:
    """Read and validate a sweep TOML file (see the module docstring)."""
    p = Path(path)
    data = read_toml(p, "sweep")
    return sweep_from_dict(data, source=str(p), base_dir=p.parent, validate_runs=validate_runs)


# --------------------------------------------------------------------------- #
# Worker side: top-level functions (spawn- and Dask-safe).
_WORKER_BASES: dict = {}


def _worker_init() -> None:
    """Import lindelta once per worker process."""
    from . import config  # noqa: F401
    from .experiments import metrics  # noqa: F401


def sweep_metrics(result) -> dict:
    """:func:`~lindelta.experiments.metrics.run_metrics` plus ``rmse_norm_m``:
    the RMSE of the 3-D position error |p_ref - p| = sqrt(rx^2 + ry^2 + rz^2), m."""
    from .experiments.metrics import run_metrics

    m = run_metrics(result)
    r = m["rmse_m"]
    m["rmse_norm_m"] = float(math.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2))
    return m


def _base_of(payload):
    h, base = payload
    cached = _WORKER_BASES.get(h)
    if cached is None:
        if len(_WORKER_BASES) > 8:
            _WORKER_BASES.clear()
        cached = _WORKER_BASES[h] = base
    return cached


def run_batch(payload, items) -> list:
    """Run a batch of a sweep (in a worker).

    Parameters
    ----------
    payload : (spec hash, base Experiment)
    items : list of (index, id, overrides)

    Returns
    -------
    list of dict, one record per run: id, index, overrides, metrics (None if
    the run could not start), complete, message, wall_s. A run that stops
    early (SimulationError) or that lindelta refuses (LindeltaError) is a
    finished run marked incomplete; any other exception propagates.
    """
    from .config import run_experiment

    base = _base_of(payload)
    out = []
    for index, rid, ov in items:
        t0 = time.perf_counter()
        metrics = None
        try:
            exp = base.with_overrides(ov, source=f"{base.source} run {rid}")
            res = run_experiment(exp, on_failure="return")
            metrics = sweep_metrics(res)
            complete, message = bool(res.complete), str(res.message or "")
            del res
        except SimulationError as exc:
            if exc.result is not None:
                metrics = sweep_metrics(exc.result)
            complete, message = False, str(exc)
        except LindeltaError as exc:
            complete, message = False, f"{type(exc).__name__}: {exc}"
        rec = {"id": rid, "index": int(index), "overrides": ov, "complete": complete,
               "message": message, "wall_s": time.perf_counter() - t0, "metrics": metrics}
        out.append(jsonable(rec, nonfinite="none"))
    return out


# --------------------------------------------------------------------------- #
@dataclass
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir : Path
    spec_hash : str
    n_runs : int            runs in the sweep
    n_resumed : int         runs found finished in runs.jsonl at start
    n_computed : int        runs computed by this call
    n_complete : int        runs that finished their whole duration
    n_failed : int          runs that stopped early or were refused
    wall_s : float          wall time of this call, s
    compute_s : float       sum of the per-run wall times of this call, s
    best : list of dict     the best complete runs (lowest rmse_norm_m), id/overrides/metrics
    files : dict            name -> Path of each output
    """

    out_dir: Path
    spec_hash: str
    n_runs: int
    n_resumed: int
    n_computed: int
    n_complete: int
    n_failed: int
    wall_s: float
    compute_s: float
    best: list
    files: dict


def _iso_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def read_runs(path, spec: SweepSpec | None = None, repair: bool = False):
    """Scan ``runs.jsonl``: byte offsets of the valid line of each run.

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
    path = Path(path)
    offsets = np.full(spec.n_runs, -1, dtype=np.int64) if spec is not None else {}
    if not path.exists():
        return offsets, 0
    torn = 0
    good_end = 0
    with open(path, "rb") as fh:
        pos = 0
        for line in fh:
            start, pos = pos, pos + len(line)
            if not line.endswith(b"\n"):
                torn = 1  # the last line, cut short
                break
            good_end = pos
            try:
                rec = json.loads(line)
                rid, idx = rec["id"], rec["index"]
            except (ValueError, KeyError, TypeError):
                continue
            if spec is None:
                offsets.setdefault(rid, start)
                continue
            if not (isinstance(idx, int) and 0 <= idx < spec.n_runs and offsets[idx] < 0):
                continue
            ov = spec.overrides_at(idx)
            if rid != run_id(idx, ov) or \
                    _canon(rec.get("overrides")) != _canon(jsonable(ov, nonfinite="none")):
                continue
            offsets[idx] = start
    if torn and repair:
        with open(path, "r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
    return offsets, torn


def _record_at(fh, off):
    fh.seek(int(off))
    return json.loads(fh.readline())


def _prepare_dir(spec: SweepSpec, out_dir, force: bool):
    """Open the output directory: new, resumable (same sweep) or refused."""
    p = Path(out_dir)
    sj = p / "sweep.json"
    ours = p / MARKER
    if sj.exists() and ours.exists() and "sweep.json" in ours.read_text().split():
        try:
            old = json.loads(sj.read_text())
        except (OSError, ValueError):
            old = {}
        if old.get("spec_hash") == spec.hash and not force:
            return OutputDir(p, force=True), True
        if not force:
            raise OutputError(
                f"output directory {str(p)!r} holds a different sweep (from "
                f"{old.get('source', '?')!r}, hash {str(old.get('spec_hash', '?'))[:12]}; this "
                f"sweep {spec.source!r} has hash {spec.hash[:12]}): its base experiment or "
                f"axes differ, so it cannot be resumed; choose another directory, or pass "
                f"--force (force=True) to start this sweep over there")
        out = OutputDir(p, force=True)
        for name in _OUTPUTS:  # start over: remove only what lindelta wrote
            if name in out.written:
                (p / name).unlink(missing_ok=True)
        return out, False
    return OutputDir(p, force=force), False


def _auto_batch(n_left: int, workers: int) -> int:
    """Runs in the next task: about a quarter of each worker's share of what
    is left, between 1 and 32."""
    return int(min(32, max(1, math.ceil(n_left / (4 * max(1, workers))))))


def run_sweep(path, out_dir, workers: int | None = None, scheduler: str | None = None,
              force: bool = False, progress: bool = True,
              batch_size: int | None = None) -> SweepSummary:
    """Run the sweep file ``path`` into ``out_dir`` (resuming if it was interrupted).

    See :func:`run_sweep_spec` for the arguments.
    """
    return run_sweep_spec(load_sweep(path), out_dir, workers=workers, scheduler=scheduler,
                          force=force, progress=progress, batch_size=batch_size)


def run_sweep_spec(spec: SweepSpec, out_dir, workers: int | None = None,
                   scheduler: str | None = None, force: bool = False, progress: bool = True,
                   batch_size: int | None = None) -> SweepSummary:
    """Run a sweep; results stream to ``out_dir/runs.jsonl`` as batches finish.

    Parameters
    ----------
    spec : SweepSpec (from :func:`load_sweep` or :func:`sweep_from_dict`)
    out_dir : path
        New or empty directory, or the directory of an interrupted run of the
        same sweep (resumed). A different sweep's directory is refused unless
        ``force``.
    workers : int, optional
        Local worker processes (default ``os.cpu_count()``); 0 runs in this
        process. Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``"tcp://host:8786"``); the
        batches run on its workers, which must have lindelta installed.
    force : bool
        Start over: discard the runs.jsonl and summaries that lindelta wrote
        in ``out_dir`` (of this or another sweep) instead of resuming; write
        beside files lindelta did not write (never deleting them).
    progress : bool
        tqdm progress bar on stderr.
    batch_size : int, optional
        Runs per task (default: ``[sweep] batch_size``, else automatic, at
        most 32, about four tasks per worker).

    Returns
    -------
    SweepSummary
    """
    t_start = time.perf_counter()
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ParameterError(f"workers must be an integer >= 0, got {workers!r}")
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int)
                                   or batch_size < 1):
        raise ParameterError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    out, resumable = _prepare_dir(spec, out_dir, force)
    # claim every output now: a name taken by a file lindelta did not write
    # is refused before anything runs, not after the sweep
    for name in _OUTPUTS:
        if name != "heatmap_rmse.png" or (spec.mode == "grid" and len(spec.axes) == 2):
            out.file(name)
    runs_path = out.file("runs.jsonl")
    n = spec.n_runs
    if resumable:
        offsets, _ = read_runs(runs_path, spec, repair=True)
        done = offsets >= 0
        del offsets
    else:
        runs_path.unlink(missing_ok=True)
        done = np.zeros(n, dtype=bool)
    n_resumed = int(done.sum())
    from .experiments.outputs import provenance

    atomic_write_json(out.file("sweep.json"), {**jsonable(spec.to_json(), nonfinite="none"),
                                               "created_utc": _iso_now(),
                                               "lindelta_version": _version(),
                                               "provenance": provenance()})
    out.start()

    todo = (r for r in spec.runs() if not done[r[0]])
    n_todo = n - n_resumed
    n_dask = []

    def n_dask_workers():
        return n_dask[0] if n_dask else 2

    if scheduler:
        n_workers = None
    else:
        n_workers = (os.cpu_count() or 1) if workers is None else workers
    fixed_bs = batch_size or spec.batch_size
    payload = (spec.hash, spec.base)

    def batches():
        """Batches of runs; without a fixed size, guided: large while much is
        left (little per-task overhead), smaller towards the end (no idle
        worker waiting for the last big batch)."""
        it = iter(todo)
        left = n_todo
        while True:
            size = fixed_bs or _auto_batch(left, n_workers or n_dask_workers())
            b = list(itertools.islice(it, size))
            if not b:
                return
            left -= len(b)
            yield b

    from tqdm import tqdm

    bar = tqdm(total=n, initial=n_resumed, file=sys.stderr, unit="run", disable=not progress,
               desc=spec.name or "sweep", dynamic_ncols=True, leave=True)
    stats = {"computed": 0, "compute_s": 0.0}
    with open(runs_path, "ab") as fh:
        def sink(records):
            fh.write(b"".join(json.dumps(r, allow_nan=False).encode() + b"\n" for r in records))
            fh.flush()
            os.fsync(fh.fileno())
            stats["computed"] += len(records)
            stats["compute_s"] += sum(r["wall_s"] for r in records)
            bar.update(len(records))

        try:
            if n_todo:
                if scheduler:
                    _run_dask(scheduler, payload, batches(), sink, n_dask)
                elif n_workers == 0:
                    _worker_init()
                    for b in batches():
                        sink(run_batch(payload, b))
                else:
                    # compile once here: the workers load numba's cache rather
                    # than all compiling (and writing it) at the same time
                    from .simulation import warm_up

                    warm_up((spec.base.plant_type,))
                    _run_local(n_workers, payload, batches(), sink)
        finally:
            bar.close()

    files = _write_summaries(spec, out, runs_path)
    out.finish()
    s = files.pop("_stats")
    return SweepSummary(out_dir=out.path, spec_hash=spec.hash, n_runs=n, n_resumed=n_resumed,
                        n_computed=stats["computed"], n_complete=s["n_complete"],
                        n_failed=s["n_failed"], wall_s=time.perf_counter() - t_start,
                        compute_s=stats["compute_s"], best=s["best"], files=files)


def _version() -> str:
    from . import __version__

    return __version__


def _run_local(n_workers, payload, batches, sink) -> None:
    """Batches on a pool of spawned local processes, a bounded number in flight."""
    ctx = multiprocessing.get_context("spawn")
    window = 2 * n_workers
    with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx,
                                initializer=_worker_init) as ex:
        pending = set()
        try:
            for b in itertools.islice(batches, window):
                pending.add(ex.submit(run_batch, payload, b))
            while pending:
                finished, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for f in finished:
                    try:
                        records = f.result()
                    except cf.process.BrokenProcessPool:
                        raise LindeltaError(
                            "a sweep worker process died (killed, out of memory, or the "
                            "calling script starts the sweep at import time: worker "
                            "processes are spawned and import the main module, so a script "
                            "must call run_sweep under 'if __name__ == \"__main__\":'); "
                            "finished runs are saved, run the sweep again to resume") from None
                    sink(records)
                for b in itertools.islice(batches, len(finished)):
                    pending.add(ex.submit(run_batch, payload, b))
        except BaseException:
            for f in pending:
                f.cancel()
            ex.shutdown(wait=True, cancel_futures=True)
            raise


def _run_dask(address, payload, batches, sink, n_threads_out) -> None:
    """Batches on a Dask distributed cluster, gathered as they complete."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise LindeltaError(f"--scheduler needs dask.distributed ({exc})") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise LindeltaError(f"cannot connect to the Dask scheduler at {address!r}: {exc}") \
            from None
    try:
        n_threads = max(1, sum(client.nthreads().values()))
        n_threads_out.append(n_threads)
        window = 2 * n_threads
        ac = as_completed()
        for b in itertools.islice(batches, window):
            ac.add(client.submit(run_batch, payload, b, pure=False))
        for fut in ac:
            records = fut.result()
            fut.release()
            sink(records)
            for b in itertools.islice(batches, 1):
                ac.add(client.submit(run_batch, payload, b, pure=False))
    finally:
        client.close()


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


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        v = json.dumps(v, separators=(",", ":"))
    s = str(v)
    if any(c in s for c in ',"\n\r'):
        s = '"' + s.replace('"', '""') + '"'
    return s


def _write_summaries(spec: SweepSpec, out: OutputDir, runs_path: Path) -> dict:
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
        cf_.write(",".join(header) + "\n")
        for i in range(n):
            off = offsets[i]
            if off < 0:
                continue
            rec = _record_at(rf, off)
            m = rec.get("metrics") or {}
            wall[i] = rec.get("wall_s") or np.nan
            if rec.get("complete"):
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
                   + [bool(rec.get("complete")), rec.get("wall_s")]
                   + [_get(m, pth) for _, pth in _CORE] + [m.get(c) for c in extra_cols]
                   + [rec.get("message", "")])
            cf_.write(",".join(_csv_cell(v) for v in row) + "\n")
        best_recs = []
        for neg, negi in sorted(best, reverse=True):
            r = _record_at(rf, offsets[-negi])
            best_recs.append({"id": r["id"], "index": r["index"], "overrides": r["overrides"],
                              "metrics": r["metrics"]})
    n_missing = int((offsets < 0).sum())
    files = {"sweep.json": out.path / "sweep.json", "runs.jsonl": runs_path,
             "summary.csv": csv_path}
    md = _summary_md(spec, best_recs, y, tot, wall, n_complete, n_failed, n_missing, failures)
    files["summary.md"] = atomic_write_text(out.file("summary.md"), md)
    if spec.mode == "grid" and len(spec.axes) == 2:
        files["heatmap_rmse.png"] = _heatmap(spec, y, tot, out.file("heatmap_rmse.png"))
    files["_stats"] = {"n_complete": n_complete, "n_failed": n_failed, "best": best_recs}
    return files


def _unit(spec: SweepSpec, key: str) -> str:
    """Unit of a dotted experiment key from the config schema ('' if none)."""
    from .config import SCHEMA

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


def _summary_md(spec, best, y, tot, wall, n_complete, n_failed, n_missing, failures) -> str:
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
          f"- runs: {spec.n_runs}; complete {n_complete}; stopped early or refused {n_failed}"
          + (f"; not run yet {n_missing}" if n_missing else ""),
          f"- median wall time per run: {np.nanmedian(wall):.3g} s" if np.isfinite(wall).any()
          else "- no run finished", ""]
    if spec.fixed:
        L += ["Fixed for every run: " + ", ".join(f"`{k} = {_fmt_v(v)}`"
                                                 for k, v in spec.fixed.items()), ""]
    L += ["RMSE is the paper's task-space RMSE over the whole run (the initial 25 mm error "
          "in Y included); `total` is the RMSE of the 3-D error |p_ref - p|. Only runs "
          "that completed are ranked.", "",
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
        L += ["", f"## Runs that stopped early or were refused ({n_failed}; the first "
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


def _heatmap(spec: SweepSpec, y, tot, path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.ticker import FuncFormatter

    a0, a1 = spec.axes
    x, xe, xlog, xt = _axis_geometry(a0.values)
    yy, ye, ylog, yt = _axis_geometry(a1.values)
    shape = spec.shape
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.2), constrained_layout=True)
    both = np.concatenate([y, tot]) * 1e3
    fin_all = both[np.isfinite(both)]
    log_c = bool(fin_all.size and fin_all.min() > 0 and fin_all.max() / fin_all.min() > 5)
    for ax, arr, title, long in ((axes[0], y, "Y RMSE", "Y RMSE"),
                                 (axes[1], tot, "total task RMSE",
                                  "total task RMSE (RMS of |p_ref - p|)")):
        Z = (arr.reshape(shape) * 1e3).T  # rows: second key, columns: first key
        fin = Z[np.isfinite(Z)]
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.75")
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
    plt.close(fig)
    return Path(path)
