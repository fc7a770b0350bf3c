"""The sweep file: parse, validate and expand it (no running, no output).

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
every run's overrides are validated by the experiment schema itself (through
``with_overrides``) before any run starts. Every problem raises
:class:`~lindelta.errors.ConfigError` naming the file and the key, with
``source``, ``table``, ``key`` and ``reason`` as data; a problem the schema
finds is reported from the schema error's own fields.

Runs are numbered in expansion order (grid: the first key varies slowest;
random: run i draws from ``numpy.random.default_rng([seed, i])``, so a run's
values do not depend on ``samples``) and have the stable id
``r<index>-<hash of its overrides>``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from .. import plugins
from .._util import jsonable, nearest, read_toml, show as _show, suggest  # noqa: F401
from ..errors import ConfigError
from ..schema import (REQUIRED, Field, Invalid, Schema, any_table, choice, int_range, optional,
                      real, text)

__all__ = ["Axis", "SweepSpec", "load_sweep", "sweep_from_dict", "validate_sweep_runs", "run_id",
           "FORMAT", "MAX_RUNS"]

FORMAT = "lindelta-sweep/1"
MAX_RUNS = 1_000_000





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
def _where(where) -> str:
    table, key = where if where else (None, None)
    text = f"[{table}]" if table else ""
    if key:
        text += (" " if text else "") + str(key)
    return text


def _sub(where, k) -> tuple:
    """The key ``k`` inside the leaf table ``where`` = (table, key)."""
    return (where[0], f"{where[1]}.{k}")


def _err(source, where, msg) -> ConfigError:
    """ConfigError at ``where`` = (table, key) (either may be None) of ``source``,
    with ``source``, ``table``, ``key`` and ``reason`` as data."""
    table, key = where if where else (None, None)
    text = _where(where)
    return ConfigError(f"{source}: {text}: {msg}" if text else f"{source}: {msg}",
                       source=str(source), table=table, key=key, reason=msg)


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
                    raise _err(source, (table, key), "empty table: give a list of values "
                               f"or a table with {', '.join(leaf_keys)}")
                walk(key, v)
            else:
                if key in out:
                    raise _err(source, (table, key), "given twice")
                out[key] = v
    if not isinstance(raw, dict):
        raise _err(source, (table, None), f"must be a table of dotted keys, got {_show(raw)}")
    walk("", raw)
    return out


def _plain_ok(v) -> bool:
    if isinstance(v, (bool, int, float, str)):
        return True
    return isinstance(v, list) and all(_plain_ok(x) for x in v)


def _finite_all(v) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return all(_finite_all(x) for x in v) if isinstance(v, list) else True


def _values(values) -> tuple:
    """A non-empty list of distinct, finite plain values (numbers, strings,
    booleans or lists of them)."""
    if not isinstance(values, list) or not values:
        raise Invalid(f"must be a non-empty list of values, got {_show(values)}")
    if len(values) > MAX_RUNS:
        raise Invalid(_count_text(len(values), "values"))
    seen = set()
    out = []
    for i, v in enumerate(values):
        if not _plain_ok(v):
            raise Invalid(f"element {i} ({type(v).__name__} {_show(v)}): values must be "
                          f"numbers, strings, booleans or lists of them")
        if not _finite_all(v):
            raise Invalid(f"element {i} must be finite, got {_show(v)}")
        c = _canon(v)
        if c in seen:
            raise Invalid(f"value {_show(v)} is given twice")
        seen.add(c)
        out.append(jsonable(v, unknown="keep"))
    return tuple(out)


_values.kind = "non-empty list of values"


def _any_table(what: str):
    return any_table(what, must="a table of dotted keys")


def _base_value(v):
    from ..config import Experiment

    if isinstance(v, (str, dict, Experiment)):
        return v
    raise Invalid(f"must be a file name or a table, got {type(v).__name__} {_show(v)}")


_base_value.kind = "file name | table"

#: the top level of a sweep file
TOP = Schema(
    name=Field(text(), "", "", "name of the sweep"),
    description=Field(text(), "", "", "free text describing the sweep"),
    base=Field(_base_value, REQUIRED, "",
               "the base experiment: a file relative to the sweep file, or a [base] table "
               "with the experiment's tables"),
    sweep=Field(_any_table("table"), REQUIRED, "", "what to vary: the [sweep] table"),
).with_options(doc="a sweep file (lindelta sweep)")
#: the [sweep] table
SWEEP = Schema(
    mode=Field(choice("grid", "random"), REQUIRED, "",
               "'grid': the Cartesian product of [sweep.grid]; 'random': samples draws from "
               "[sweep.random]"),
    set=Field(_any_table("table of dotted keys"), {}, "",
              "fixed overrides of the base experiment, e.g. \"plant.type\" = \"rigid-rod\""),
    grid=Field(optional(_any_table("table of dotted keys")), None, "",
               "mode = 'grid': dotted keys -> a list of values or {low, high, num, scale}"),
    random=Field(optional(_any_table("table of dotted keys")), None, "",
                 "mode = 'random': dotted keys -> {low, high} (uniform) or {values} (choice)"),
    samples=Field(optional(int_range(1)), None, "", "mode = 'random': the number of runs"),
    seed=Field(optional(int_range(0)), None, "",
               "mode = 'random': run i draws from numpy.random.default_rng([seed, i])"),
    batch_size=Field(optional(int_range(1)), None, "runs",
                     "runs per worker task (omitted: automatic)"),
).with_options(doc="the sweep: its mode and the values to vary")
#: a range of [sweep.grid]: num values from low to high inclusive
GRID_RANGE = Schema(
    low=Field(real(), REQUIRED, "", "first value"),
    high=Field(real(), REQUIRED, "", "last value (> low)"),
    num=Field(int_range(2), REQUIRED, "", "number of values"),
    scale=Field(choice("linear", "log"), "linear", "",
                "'linear': evenly spaced; 'log': evenly spaced in log (low > 0)"),
).with_options(doc="a range of [sweep.grid] (instead of a list of values)")
#: a draw of [sweep.random]: uniform in [low, high] or a choice among values
RANDOM_DRAW = Schema(
    low=Field(optional(real()), None, "", "uniform draw: lower bound"),
    high=Field(optional(real()), None, "", "uniform draw: upper bound (> low)"),
    values=Field(optional(_values), None, "",
                 "choice: a list of values, each drawn with the same probability"),
).with_options(doc="a draw of [sweep.random]: {low, high} or {values}")


def _leaf(source, table: str, key: str, schema: Schema, leaf) -> dict:
    from ..config import resolve_table
    return resolve_table(schema, leaf, source, table, key_prefix=f"{key}.")


def _grid_axis(source, key, leaf) -> Axis:
    where = ("sweep.grid", key)
    if isinstance(leaf, list):
        try:
            return Axis(key, "list", _values(leaf))
        except Invalid as exc:
            raise _err(source, where, str(exc)) from None
    if not isinstance(leaf, dict):
        raise _err(source, where, f"must be a list of values or a table {{low, high, num}}, "
                                  f"got {type(leaf).__name__} {_show(leaf)}")
    r = _leaf(source, "sweep.grid", key, GRID_RANGE, leaf)
    lo, hi, num = r["low"], r["high"], r["num"]
    _check_count(source, _sub(where, "num"), num, "values")  # before anything is allocated
    if not lo < hi:
        raise _err(source, where, f"low must be < high, got low = {lo:g}, high = {hi:g}")
    _check_span(source, where, lo, hi)
    if r["scale"] == "log":
        if lo <= 0:
            raise _err(source, _sub(where, "low"), f"must be > 0 for scale = 'log', got {lo:g}")
        vals = np.geomspace(lo, hi, num)
        vals[0], vals[-1] = lo, hi
    else:
        vals = np.linspace(lo, hi, num)
    return Axis(key, "list", tuple(float(x) for x in vals))


def _random_axis(source, key, leaf) -> Axis:
    where = ("sweep.random", key)
    if not isinstance(leaf, dict):
        raise _err(source, where, f"must be a table {{low, high}} (uniform) or {{values = "
                                  f"[...]}} (choice), got {type(leaf).__name__} {_show(leaf)}")
    r = _leaf(source, "sweep.random", key, RANDOM_DRAW, leaf)
    if "values" in leaf:
        if "low" in leaf or "high" in leaf:
            raise _err(source, where, "give either {low, high} (uniform) or {values} "
                                      "(choice), not both")
        return Axis(key, "choice", r["values"])
    for k in ("low", "high"):
        if k not in leaf:
            raise _err(source, _sub(where, k), "missing required key (a uniform draw needs "
                                               "low and high)")
    lo, hi = r["low"], r["high"]
    if not lo < hi:
        raise _err(source, where, f"low must be < high, got low = {lo:g}, high = {hi:g}")
    _check_span(source, where, lo, hi)
    return Axis(key, "uniform", low=lo, high=hi)


def _check_span(source, where, lo: float, hi: float) -> None:
    """Refuse a range whose width high - low is not a finite double (values
    between them would be computed as inf or nan)."""
    if not math.isfinite(hi - lo):
        raise _err(source, where, f"the range from low = {lo:g} to high = {hi:g} is wider than "
                                  f"the largest double ({sys.float_info.max:.4g}): high - low "
                                  f"overflows; give a narrower range")


def _count_text(n: int, what: str) -> str:
    return f"{n} {what} is more than the limit of {MAX_RUNS} runs of one sweep; split the sweep"


def _check_count(source, where, n: int, what: str) -> None:
    """Refuse a count (Python int, any size) above MAX_RUNS, naming the key."""
    if n > MAX_RUNS:
        raise _err(source, where, _count_text(n, what))


def _check_grid_size(source, axes) -> None:
    """Refuse a grid of more than MAX_RUNS runs (exact product of Python ints:
    no wrap-around, whatever the sizes), naming every key and its count."""
    n_runs = math.prod(len(a.values) for a in axes)
    if n_runs > MAX_RUNS:
        raise _err(source, ("sweep.grid", None), " x ".join(f"{a.key} ({len(a.values)})" for a in axes)
                   + f" = {n_runs} runs is more than the limit of {MAX_RUNS}; split the sweep")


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
    from ..config import Experiment, load_experiment, resolve_table

    if not isinstance(d, dict):
        raise _err(source, None, f"a sweep must be a table, got {type(d).__name__}")
    top = resolve_table(TOP, d, source, None)
    raw_base = top["base"]
    if isinstance(raw_base, Experiment):
        base = raw_base
    elif isinstance(raw_base, str):
        p = Path(raw_base)
        if not p.is_absolute():
            p = Path(base_dir or ".") / p
        try:
            base = load_experiment(p)
        except ConfigError as exc:  # the base file's own message names it and the key
            raise ConfigError(f"{source}: base = {raw_base!r}: {exc}", source=str(source),
                              table=exc.table, key=exc.key, reason=exc.reason) from None
    elif isinstance(raw_base, dict):
        base = Experiment.from_dict(raw_base, source=f"{source} [base]")

    sw = d["sweep"]
    opts = resolve_table(SWEEP, sw, source, "sweep")
    mode, batch = opts["mode"], opts["batch_size"]

    fixed = {}
    if "set" in sw:
        fixed = {k: jsonable(v, unknown="keep")
                 for k, v in _flatten(source, "sweep.set", sw["set"], ()).items()}
        for k, v in fixed.items():
            if not _plain_ok(v):
                raise _err(source, ("sweep.set", k), f"must be a number, string, boolean or "
                                                       f"list, got {type(v).__name__} {_show(v)}")
            if not _finite_all(v):
                raise _err(source, ("sweep.set", k), f"must be finite, got {_show(v)}")
        if fixed:
            try:
                base = base.with_overrides(fixed, source=f"{base.source} with [sweep.set] of "
                                                          f"{source}")
            except ConfigError as exc:
                raise _err(source, ("sweep.set", None), _inner(exc)) from None

    samples = seed = None
    if mode == "grid":
        for k in ("random", "samples", "seed"):
            if k in sw:
                raise _err(source, ("sweep", k), "applies only to mode = 'random'")
        if "grid" not in sw:
            raise _err(source, ("sweep.grid", None), "missing required table for mode = 'grid' "
                                               "(dotted keys -> lists of values)")
        leaves = _flatten(source, "sweep.grid", sw["grid"], tuple(GRID_RANGE))
        axes = []
        for k, v in leaves.items():  # the run count checked as each axis comes
            axes.append(_grid_axis(source, k, v))
            _check_grid_size(source, axes)
        axes = tuple(axes)
    else:
        if "grid" in sw:
            raise _err(source, ("sweep.grid", None), "applies only to mode = 'grid'")
        for k in ("samples", "seed"):
            if k not in sw:
                raise _err(source, ("sweep", k), "missing required key for mode = 'random'"
                                                   " (samples >= 1 runs, seed >= 0)")
        samples, seed = opts["samples"], opts["seed"]
        _check_count(source, ("sweep", "samples"), samples, "samples")
        if "random" not in sw:
            raise _err(source, ("sweep.random", None), "missing required table for mode = 'random' "
                                                 "(dotted keys -> {low, high} or {values})")
        leaves = _flatten(source, "sweep.random", sw["random"], tuple(RANDOM_DRAW))
        axes = tuple(_random_axis(source, k, v) for k, v in leaves.items())
    table = f"sweep.{mode}"
    if not axes:
        raise _err(source, (table, None), "no keys to vary")
    for a in axes:
        if a.key in fixed:
            raise _err(source, (table, a.key), "is also fixed in [sweep.set]")

    spec = SweepSpec(source=str(source), base=base, mode=mode, axes=axes, samples=samples,
                     seed=seed, fixed=fixed, name=top["name"],
                     description=top["description"], batch_size=batch)
    # each key on its own first (the message then names the key), then every run
    for a in axes:
        probe = a.values[0] if a.kind != "uniform" else a.low
        try:
            base.with_overrides({a.key: probe}, source=f"{source} [{table}] {a.key} = "
                                                        f"{_show(probe)}")
        except ConfigError as exc:
            raise _err(source, (table, a.key), _inner(exc)) from None
    if validate_runs:
        validate_sweep_runs(spec)
    return spec


def _inner(exc: ConfigError) -> str:
    """``[table] key: reason`` of a ConfigError of the experiment schema, from
    its fields (never from its message text)."""
    where = _where((getattr(exc, "table", None), getattr(exc, "key", None)))
    reason = getattr(exc, "reason", None) or str(exc)
    return f"{where}: {reason}" if where else str(reason)


def validate_sweep_runs(spec: SweepSpec) -> None:
    """Build every run's experiment; raise ConfigError for the first bad one."""
    table = f"sweep.{spec.mode}"
    for i, rid, ov in spec.runs():
        try:
            spec.base.with_overrides(ov, source=f"{spec.source} run {rid}")
        except ConfigError as exc:
            shown = ", ".join(f"{k} = {_show(v)}" for k, v in ov.items())
            reason = f"run {i} ({shown}) is not a valid experiment: {_inner(exc)}"
            raise ConfigError(f"{spec.source}: [{table}] {reason}", source=str(spec.source),
                              table=table, key=None, reason=reason) from None


def load_sweep(path, validate_runs: bool = True) -> SweepSpec:
    """Read and validate a sweep TOML file (see the module docstring)."""
    p = Path(path)
    data = read_toml(p, "sweep")
    plugins.load_document(data, p)
    return sweep_from_dict(data, source=str(p), base_dir=p.parent, validate_runs=validate_runs)


