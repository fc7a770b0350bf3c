"""The configuration schema, declared by the classes it configures.

A controller, plant, trajectory or sensor model declares its parameters once,
as a :class:`Schema` of :class:`Field` (check, default, unit, meaning) in the
module that defines it; so does every table of every input file (experiment,
sweep, compare, tune, cycle and geometry files). The same schema validates
keyword arguments from Python and tables from a TOML file
(:meth:`Schema.resolve`, the one resolver; :class:`Tagged` for a table whose
``type`` names the schema), and ``docs/configuration.md`` lists it
(:meth:`Schema.markdown`, written by ``python -m lindelta.schema_docs``).
Errors carry the offending field as data (``ParameterError.keys``), so the
configuration layer reports file, table and key without reading messages.

Why not pydantic: every value check here was written for its message (what
is wrong, what is allowed, a suggestion for a typo), and those messages are
tested; pydantic's own messages would have to be translated back into them
key by key. The whole mechanism is this module (about 600 lines), has no
dependency, and yields plain floats, lists and numpy arrays that the
compiled kernels take as they are.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from . import plugins as _plugins
from ._util import is_real, nearest, show, suggest
from .errors import ParameterError

REQUIRED = object()  #: sentinel: a field without a default

#: Count of changes to the plug-in registries (controllers, plants,
#: trajectories; :data:`lindelta.plugins.VERSION`, which every change bumps):
#: the configuration schema built from the registries is kept while it is
#: unchanged.
REGISTRY_VERSION = _plugins.VERSION


def registered() -> None:
    """Note that a registry changed (called when a plug-in class is defined)."""
    REGISTRY_VERSION[0] += 1


# --------------------------------------------------------------------------- #
# Value checks. Each returns the normalised value or raises Invalid(what is wrong).
class Invalid(Exception):
    """A value failed a check; the message says what is wrong and what is allowed."""


def finite_real(v, what="a number") -> float:
    if not is_real(v):
        raise Invalid(f"must be {what}, got {type(v).__name__} {show(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise Invalid(f"must be a finite number, got an integer of {len(str(abs(v)))} digits") from None
    if not math.isfinite(x):
        raise Invalid(f"must be a finite number, got {show(v)}")
    return x


def real(positive=False, nonneg=False, lo=None, hi=None, hi_open=False):
    """A finite real number (TOML integer or float), optionally bounded."""
    low = 0.0 if positive or nonneg else lo
    left = "(" if positive else "["
    right = ")" if hi_open else "]"
    if low is not None and hi is not None:
        span = f"in {left}{low:g}, {hi:g}{right}"
    elif low is not None:
        span = f"{'>' if positive else '>='} {low:g}"
    elif hi is not None:
        span = f"{'<' if hi_open else '<='} {hi:g}"
    else:
        span = ""

    def check(v):
        x = finite_real(v)
        if (positive and x <= 0 or nonneg and x < 0 or lo is not None and x < lo
                or hi is not None and (x >= hi if hi_open else x > hi)):
            raise Invalid(f"must be {span}, got {show(v)}")
        return x
    check.kind = f"number {span}" if span else "number"
    return check


def integer(nonneg=True):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, int):
            if isinstance(v, float) and math.isfinite(v) and v.is_integer():
                v = int(v)
            else:
                raise Invalid(f"must be an integer, got {type(v).__name__} {show(v)}")
        if nonneg and v < 0:
            raise Invalid(f"must be an integer >= 0, got {v}")
        return int(v)
    check.kind = "integer >= 0" if nonneg else "integer"
    return check


def int_range(lo: int, hi: int | None = None):
    """An integer in [lo, hi] (no upper bound when hi is None)."""
    base = integer(nonneg=False)

    def check(v):
        n = base(v)
        if n < lo or hi is not None and n > hi:
            raise Invalid(f"must be an integer in [{lo}, {hi}], got {n}" if hi is not None
                          else f"must be an integer >= {lo}, got {n}")
        return n
    check.kind = f"integer in [{lo}, {hi}]" if hi is not None else f"integer >= {lo}"
    return check


def choice(*options):
    def check(v):
        if not isinstance(v, str):
            raise Invalid(f"must be one of {', '.join(map(repr, options))}, got "
                       f"{type(v).__name__} {show(v)}")
        if v not in options:
            near = nearest(v, options)
            hint = f" (did you mean {near!r}?)" if near else ""
            raise Invalid(f"must be one of {', '.join(map(repr, options))}, got {v!r}{hint}")
        return v
    check.kind = " | ".join(map(repr, options))
    return check


def text():
    def check(v):
        if not isinstance(v, str):
            raise Invalid(f"must be a string, got {type(v).__name__} {show(v)}")
        return v
    check.kind = "string"
    return check


def vec3(positive=False, nonneg=False):
    def check(v):
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise Invalid(f"must be a list of 3 numbers, got {show(v)}")
        out = []
        for k, x in enumerate(v):
            try:
                out.append(real(positive=positive, nonneg=nonneg)(x))
            except Invalid as exc:
                raise Invalid(f"element {k} {exc}") from None
        return out
    check.kind = "list of 3 numbers" + (" > 0" if positive else " >= 0" if nonneg else "")
    return check


def scalar_or_vec3(positive=False, nonneg=False):
    """One number (the same for the three actuators) or a list of 3."""
    one, three = real(positive=positive, nonneg=nonneg), vec3(positive=positive, nonneg=nonneg)

    def check(v):
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, (list, tuple)):
            return three(v)
        if not is_real(v):
            raise Invalid(f"must be a number or a list of 3 numbers, got {type(v).__name__} "
                       f"{show(v)}")
        return one(v)
    check.kind = "number or list of 3 numbers" + (" > 0" if positive else
                                                   " >= 0" if nonneg else "")
    return check


def gain(allow_zero=False):
    """A gain: a number, a list of 3 (diagonal) or a 3x3 list, symmetric
    positive definite (semi-definite with ``allow_zero``)."""
    def check(v):
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, (list, tuple)) and v and all(isinstance(r, (list, tuple)) for r in v):
            if len(v) != 3 or any(len(r) != 3 for r in v):
                raise Invalid(f"a matrix gain must be 3x3, got {show(v)}")
            val = []
            for i, r in enumerate(v):
                row = []
                for j, x in enumerate(r):
                    try:
                        row.append(finite_real(x))
                    except Invalid as exc:
                        raise Invalid(f"element [{i}][{j}] {exc}") from None
                val.append(row)
        elif isinstance(v, (list, tuple)):
            if len(v) != 3:
                raise Invalid(f"must be a number, a list of 3 numbers or a 3x3 list, got {show(v)}")
            val = vec3()(v)
        elif is_real(v):
            val = finite_real(v)
        else:
            raise Invalid(f"must be a number, a list of 3 numbers or a 3x3 list, got "
                       f"{type(v).__name__} {show(v)}")
        G = np.diag(val) if isinstance(val, list) and not isinstance(val[0], list) else \
            np.eye(3) * val if isinstance(val, float) else np.array(val)
        if not np.allclose(G, G.T, rtol=1e-12, atol=1e-12):
            raise Invalid(f"must be symmetric, got {show(v)}")
        eig = np.linalg.eigvalsh(G)
        if allow_zero and eig.min() < 0:
            raise Invalid(f"must be positive semi-definite (eigenvalues >= 0), got {show(v)}"
                       + ("" if is_real(v) else f" (eigenvalues {np.round(eig, 6).tolist()})"))
        if not allow_zero and eig.min() <= 0:
            raise Invalid(f"must be positive definite (eigenvalues > 0), got {show(v)}"
                       + ("" if is_real(v) else f" (eigenvalues {np.round(eig, 6).tolist()})"))
        return val
    check.kind = ("number, list of 3 or 3x3 list, positive " +
                  ("semi-definite" if allow_zero else "definite"))
    return check


def optional(check_fn):
    """None (TOML: key omitted) or a value that passes ``check_fn``."""
    def check(v):
        return None if v is None else check_fn(v)
    check.kind = check_fn.kind + " (omit for none)"
    return check


def start_value():
    mode = choice("paper", "reference")
    point = vec3()

    def check(v):
        if isinstance(v, str):
            return mode(v)
        if isinstance(v, (list, tuple)):
            return point(v)
        raise Invalid(f"must be 'paper', 'reference' or a point [x, y, z] in m, got "
                   f"{type(v).__name__} {show(v)}")
    check.kind = "'paper' | 'reference' | [x, y, z]"
    return check


def any_table(what: str = "table", must: str = "a table"):
    """Any table (its keys are another schema's business); ``what``: its kind
    in the reference, ``must``: what the message says it must be."""
    def check(v):
        if not isinstance(v, dict):
            raise Invalid(f"must be {must}, got {show(v)}")
        return v
    check.kind = what
    return check


def boolean():
    def check(v):
        if not isinstance(v, bool):
            raise Invalid(f"must be true or false, got {type(v).__name__} {show(v)}")
        return v
    check.kind = "true | false"
    return check


def points(min_rows: int = 1, cols: int = 3):
    """An array of shape (N, cols), N >= min_rows, of finite numbers (a TOML
    list of lists, or a numpy array), e.g. waypoints or a recorded path."""
    def check(v):
        if isinstance(v, np.ndarray):
            rows = v.tolist()
        elif isinstance(v, (list, tuple)):
            rows = list(v)
        else:
            raise Invalid(f"must be a list of [{', '.join('xyzabc'[:cols])}] lists, got "
                          f"{type(v).__name__} {show(v)}")
        if len(rows) < min_rows:
            raise Invalid(f"must have at least {min_rows} rows, got {len(rows)}")
        out = np.empty((len(rows), cols))
        for i, r in enumerate(rows):
            if not isinstance(r, (list, tuple)) or len(r) != cols:
                raise Invalid(f"row {i} must be a list of {cols} numbers, got {show(r)}")
            for j, x in enumerate(r):
                try:
                    out[i, j] = finite_real(x)
                except Invalid as exc:
                    raise Invalid(f"row {i} element {j} {exc}") from None
        return out
    check.kind = f"list of [{', '.join('xyzabc'[:cols])}] rows (at least {min_rows})"
    return check


def array(shape=None, positive=False, nonneg=False):
    """A float array of a given number of elements (1-D), finite."""
    def check(v):
        seq = v.tolist() if isinstance(v, np.ndarray) else v
        if not isinstance(seq, (list, tuple)):
            raise Invalid(f"must be a list of numbers, got {type(v).__name__} {show(v)}")
        if shape is not None and len(seq) != shape:
            raise Invalid(f"must be a list of {shape} numbers, got {len(seq)}")
        out = []
        for k, x in enumerate(seq):
            try:
                out.append(real(positive=positive, nonneg=nonneg)(x))
            except Invalid as exc:
                raise Invalid(f"element {k} {exc}") from None
        return np.array(out)
    check.kind = "list of numbers" if shape is None else f"list of {shape} numbers"
    return check


# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class Field:
    """One parameter: its check, default, unit and meaning.

    ``default=REQUIRED`` makes it required; ``default=None`` with an
    ``optional(...)`` check makes "omitted" mean "none".
    """

    check: Callable
    default: Any = REQUIRED
    unit: str = ""
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def kind(self) -> str:
        return getattr(self.check, "kind", "value")


def _table_error(owner: str, key, reason: str, table: tuple = ()) -> ParameterError:
    """A ParameterError of a table: ``keys`` the key (None: the table itself),
    ``table`` the path of sub-tables below the resolved one, as data."""
    head = f"{owner}: " if owner else ""
    exc = ParameterError(f"{head}{key}: {reason}" if key is not None else f"{head}{reason}",
                         keys=() if key is None else key, reason=reason)
    exc.table = tuple(table)
    return exc


def table_path(exc: ParameterError) -> tuple:
    """The sub-table path an error of :meth:`Schema.resolve` is in (() for the
    resolved table itself)."""
    return getattr(exc, "table", ())


class Schema:
    """An ordered set of named :class:`Field`, the keys of one table.

    ``Schema(kp=Field(gain(), REQUIRED, "1/s^2", "..."), ...)``

    Options, set by :meth:`with_options` (they are not fields):

    * ``tables``: name -> Schema of a nested table (``[controller.model_robot]``),
      resolved with it (``partial`` for a table of overrides);
    * ``hint``: ``hint(key) -> str | None``, a sentence for an unknown key that
      is another program's name of a known one (the robot's ``m_rod``);
    * ``doc``: one line on what the table is, for the reference;
    * ``partial``: as a nested table, only the keys given are resolved.
    """

    def __init__(self, **fields: Field):
        for k, f in fields.items():
            if not isinstance(f, Field):
                raise TypeError(f"schema field {k!r} must be a Field, got {type(f).__name__}")
        self.fields = dict(fields)
        self.tables: dict = {}
        self.hint = None
        self.doc = ""
        self.partial = False

    def with_options(self, tables=None, hint=None, doc=None, partial=None) -> "Schema":
        """A copy of this schema with the given options (see the class docstring)."""
        out = Schema(**self.fields)
        out.tables, out.hint, out.doc, out.partial = dict(self.tables), self.hint, self.doc, \
            self.partial
        if tables is not None:
            out.tables.update(tables)
        if hint is not None:
            out.hint = hint
        if doc is not None:
            out.doc = doc
        if partial is not None:
            out.partial = partial
        return out

    def __iter__(self):
        return iter(self.fields)

    def __contains__(self, key):
        return key in self.fields

    def __getitem__(self, key) -> Field:
        return self.fields[key]

    def items(self):
        return self.fields.items()

    def __or__(self, other: "Schema") -> "Schema":
        out = Schema(**self.fields, **{k: v for k, v in other.fields.items()
                                       if k not in self.fields})
        out.tables = {**other.tables, **self.tables}
        out.hint, out.doc = self.hint or other.hint, self.doc or other.doc
        return out

    def required(self) -> list:
        return [k for k, f in self.fields.items() if f.required]

    def defaults(self) -> dict:
        return {k: copy.deepcopy(f.default) for k, f in self.fields.items() if not f.required}

    def check(self, key: str, value, owner: str = ""):
        """One value checked against its field; ParameterError(keys=key) if bad."""
        try:
            return self.fields[key].check(value)
        except Invalid as exc:
            where = f"{owner}.{key}" if owner else key
            raise ParameterError(f"{where} {exc}", keys=key, reason=str(exc)) from None

    def unknown(self, key, allowed, owner: str = "", other: str | None = None,
                tag: str | None = None) -> ParameterError:
        """The error of an unknown key: the nearest known key (or what the
        schema's ``hint`` says it is called here), and the allowed keys."""
        allowed = list(allowed)
        if other is not None:
            reason = (f"is not a key of type = {tag!r} (it belongs to type = {other!r}); "
                      f"allowed keys: {', '.join(allowed)}")
        else:
            named = self.hint(key) if self.hint is not None else None
            hint = f"; {named}" if named else suggest(key, allowed)
            reason = f"unknown key{hint or ';'} allowed keys: {', '.join(allowed)}"
        return _table_error(owner, key, reason)

    def resolve(self, values: dict, owner: str = "", ignore=(),
                partial: bool | None = None) -> dict:
        """All fields from ``values`` (checked) and the defaults.

        Raises ParameterError naming the key: an unknown key (with the
        nearest known one suggested), a missing required key, or a bad value;
        in a nested table, ``table_path(exc)`` names it. ``ignore`` lists
        keys that are allowed but not part of this schema. ``partial``
        resolves only the keys given (no defaults, nothing required).
        """
        partial = self.partial if partial is None else partial
        if values is None:
            values = {}
        if not isinstance(values, dict):
            raise _table_error(owner, None, f"must be a table, got {type(values).__name__} "
                                            f"{show(values)}")
        allowed = list(self.fields) + list(self.tables) + [k for k in ignore
                                                           if k not in self.fields]
        for k in values:
            if k not in self.fields and k not in self.tables and k not in ignore:
                raise self.unknown(k, allowed, owner)
        out = {}
        for k, f in self.fields.items():
            if k in values:
                out[k] = self.check(k, values[k], owner)
            elif partial:
                continue
            elif f.required:
                missing = [m for m in self.required() if m not in values]
                reason = (f"missing required key ({f.kind}, {f.unit or '-'}); requires: "
                          f"{', '.join(self.required())}"
                          + (f" (missing: {', '.join(missing)})" if len(missing) > 1 else ""))
                raise _table_error(owner, k, reason)
            else:
                out[k] = copy.deepcopy(f.default)
        for k, sub in self.tables.items():
            if k in values or not (partial or sub.partial):
                try:
                    out[k] = sub.resolve(values.get(k), owner=f"{owner}.{k}" if owner else k)
                except ParameterError as exc:
                    if table_path(exc) == () and not exc.keys:  # the sub-table is not a table
                        raise _table_error(owner, k, exc.reason) from None
                    exc.table = (k,) + table_path(exc)
                    raise
        return out

    def markdown(self, skip=()) -> str:
        """The schema as a Markdown table: key, unit, default, allowed values,
        meaning (``skip``: keys left out)."""
        rows = ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
        for k, f in self.fields.items():
            if k not in skip:
                rows.append(f"| `{k}` | {_md(f.unit) or '-'} | {_default_text(f)} | "
                            f"{_md(f.kind)} | {_md(f.doc)} |")
        return "\n".join(rows)


def _default_text(f: Field) -> str:
    """A default as the reference shows it: TOML-like JSON in backticks."""
    import json

    if f.required:
        return "**required**"
    if f.default is None:
        return "none (omit the key)"
    try:
        return f"`{json.dumps(_plain(f.default))}`"
    except (TypeError, ValueError):
        return f"`{_md(show(f.default))}`"


def _md(text) -> str:
    """Text for a Markdown table cell (a ``|`` would end the cell)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


class Tagged:
    """A table whose ``tag`` key (``type``) names one of several schemas:
    ``[controller] type = "pid"`` is resolved as the PID's schema.

    The tag is resolved first (its field's check: a choice of the names),
    then the named schema joined with ``common``; a key of another option
    is reported as such. ``options`` is name -> Schema.
    """

    def __init__(self, tag_field: Field, options: dict, common: Schema | None = None,
                 tag: str = "type", tables: dict | None = None, doc: str = "",
                 summaries: dict | None = None):
        self.tag, self.tag_field = tag, tag_field
        self.summaries = dict(summaries or {})
        self.options = dict(options)
        self.common = (common or Schema()).with_options(tables=tables or {})
        self.doc = doc

    def schema_of(self, name: str) -> Schema:
        """The whole schema of option ``name`` (the tag, the common fields, its own)."""
        sch = Schema(**{self.tag: self.tag_field}) | self.common | self.options[name]
        return sch.with_options(tables=self.common.tables, hint=self.common.hint)

    def tag_of(self, values, owner: str = "") -> str:
        """The option a table names (its tag, checked; the default when
        omitted); ParameterError naming the tag otherwise."""
        if not isinstance(values, dict):
            raise _table_error(owner, None, f"must be a table, got {type(values).__name__} "
                                            f"{show(values)}")
        f = self.tag_field
        if self.tag in values:
            try:
                return f.check(values[self.tag])
            except Invalid as exc:
                raise _table_error(owner, self.tag, str(exc)) from None
        if f.required:
            needs = "; ".join(f"type = {t!r} needs "
                              + (", ".join(s.required()) or "nothing else")
                              for t, s in self.options.items())
            raise _table_error(owner, self.tag, f"missing required key; allowed: {f.kind} "
                                                f"({needs})")
        return f.default

    def resolve(self, values, owner: str = "") -> dict:
        """The tag and every field of its schema from ``values`` (checked),
        defaults filled; ParameterError naming the key otherwise."""
        if values is None:
            values = {}
        if not isinstance(values, dict):
            raise _table_error(owner, None, f"must be a table, got {type(values).__name__} "
                                            f"{show(values)}")
        name = self.tag_of(values, owner)
        sch = self.schema_of(name)
        for k in values:
            if k not in sch.fields and k not in sch.tables:
                other = next((t for t, s in self.options.items() if k in s and t != name), None)
                if other is not None:
                    raise sch.unknown(k, list(sch.fields) + list(sch.tables), owner, other, name)
        try:
            out = sch.resolve(values, owner)
        except ParameterError as exc:
            if exc.keys and exc.reason.startswith("missing required key") and not table_path(exc):
                own = [k for k in sch.required() if k != self.tag]
                missing = [k for k in own if k not in values]
                fld = sch[exc.keys[0]]
                reason = (f"missing required key ({fld.kind}, {fld.unit or '-'}); type = "
                          f"{name!r} requires: {', '.join(own)}"
                          + (f" (missing: {', '.join(missing)})" if len(missing) > 1 else ""))
                raise _table_error(owner, exc.keys[0], reason) from None
            raise
        out[self.tag] = name
        return {self.tag: name, **{k: v for k, v in out.items() if k != self.tag}}

    def markdown(self) -> str:
        """The tag and the common keys in one table, then each option's own
        keys (``With type = "name" (summary):``)."""
        f = self.tag_field
        shown = Field(f.check, f.default, f.unit, f.doc.split(" (")[0] + " (the keys of each "
                                                                         "type are below)")
        parts = [(Schema(**{self.tag: shown}) | self.common).markdown()]
        for name, sch in self.options.items():
            what = self.summaries.get(name)
            head = f'With {self.tag} = "{name}"' + (f" ({what})" if what else "")
            own = [k for k in sch if k not in self.common]
            parts.append(f"{head}: no keys of its own." if not own else
                         f"{head}:\n\n" + sch.markdown(skip=self.common.fields))
        return "\n\n".join(parts)


# --------------------------------------------------------------------------- #
def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


class Configurable:
    """An immutable object whose fields are its class's ``schema``: set by
    keyword (or positionally, in schema order), checked, defaults filled;
    ``config()`` gives them back as plain values."""

    schema: Schema = Schema()

    def __init__(self, *args, **values):
        names = list(self.schema)
        if len(args) > len(names):
            raise ParameterError(f"{type(self).__name__} takes at most {len(names)} positional "
                                 f"values ({', '.join(names)}), got {len(args)}")
        for k, v in zip(names, args):
            if k in values:
                raise ParameterError(f"{type(self).__name__}: {k} given twice", keys=k)
            values[k] = v
        self._assign(self.schema.resolve(values, owner=type(self).__name__))
        self.validate()

    def _assign(self, vals: dict) -> None:
        for k, v in vals.items():
            if isinstance(v, np.ndarray):
                v = v.copy()
                v.setflags(write=False)
            object.__setattr__(self, k, v)

    @classmethod
    def from_resolved(cls, values: dict):
        """An instance from values that ``cls.schema`` has already resolved
        (a configuration table): set as they are, not checked a second time;
        :meth:`validate` runs."""
        obj = cls.__new__(cls)
        obj._assign({k: values[k] for k in cls.schema})
        obj.validate()
        return obj

    def __setattr__(self, key, value):
        raise AttributeError(f"{type(self).__name__} is immutable; build a new one")

    def validate(self) -> None:
        """Checks across fields (override); raise ParameterError(keys=...)."""

    def config(self) -> dict:
        """The fields as plain values (with ``type`` where the class has a
        registered name): what a config file holds."""
        vals = {k: _plain(getattr(self, k)) for k in self.schema}
        name = getattr(type(self), "name", None)
        return {"type": name, **vals} if isinstance(name, str) else vals

    def __eq__(self, other):
        return type(other) is type(self) and self.config() == other.config()

    def __hash__(self):
        return hash(repr(self))

    def __repr__(self):
        vals = ", ".join(f"{k}={_plain(getattr(self, k))!r}" for k in self.schema)
        return f"{type(self).__name__}({vals})"
