"""Small helpers shared by the config loader, the sweep runner and the CLI.

Messages (:func:`show`, :func:`is_real`, :func:`suggest`) and one JSON
sanitiser (:func:`jsonable`) with the few policies its callers need. Private
to lindelta: no stability promise.
"""

from __future__ import annotations

import difflib
import math

import numpy as np

__all__ = ["show", "is_real", "nearest", "suggest", "jsonable", "NotJSONError", "read_toml", "real_number",
           "read_bounded", "provenance", "package_version", "Layout"]


def show(v) -> str:
    """A value for an error message: ``repr``, ``nan``/``inf`` spelt plainly
    (also for numpy floats), cut to 80 characters."""
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    s = repr(v)
    return s if len(s) <= 80 else s[:77] + "..."


def is_real(v) -> bool:
    """A Python int or float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def nearest(name, allowed):
    """The element of ``allowed`` nearest to ``name`` (close spelling, else the
    same name in another case), or None. The one place lindelta calls difflib."""
    allowed = list(allowed)
    by_text = {str(a): a for a in allowed}
    near = difflib.get_close_matches(str(name), list(by_text), n=1, cutoff=0.6)
    if near:
        return by_text[near[0]]
    same = [a for a in allowed if str(a).lower() == str(name).lower()]
    return same[0] if same else None


def suggest(name, allowed, none: str = "") -> str:
    """``"; did you mean 'x'?"`` for the :func:`nearest` of ``allowed`` to
    ``name``, else ``none``."""
    near = nearest(name, allowed)
    return f"; did you mean {near!r}?" if near is not None else none


class NotJSONError(ValueError):
    """A value has no JSON form under the policy asked for."""


def jsonable(x, nonfinite: str = "keep", unknown: str = "repr"):
    """Plain JSON types from nested dicts, lists, tuples and numpy values.

    Parameters
    ----------
    x : any
    nonfinite : "keep" | "none" | "raise"
        NaN and +-inf floats: kept (JSON written with ``allow_nan``), turned
        into None (strict JSON), or refused with :class:`NotJSONError`.
    unknown : "repr" | "keep" | "raise"
        Objects that are not str, int, float, bool, None, dict, list, tuple or
        numpy: their ``repr``, themselves unchanged, or :class:`NotJSONError`.

    Returns
    -------
    The same structure with dict keys as str, tuples and arrays as lists and
    numpy scalars as Python scalars.
    """
    def walk(v):
        if isinstance(v, dict):
            return {str(k): walk(w) for k, w in v.items()}
        if isinstance(v, (list, tuple)):
            return [walk(w) for w in v]
        if isinstance(v, np.ndarray):
            return walk(v.tolist())
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            if nonfinite == "none":
                return None
            if nonfinite == "raise":
                raise NotJSONError(f"non-finite number {show(v)}")
            return v
        if v is None or isinstance(v, (str, int, float, bool)):
            return v
        if unknown == "keep":
            return v
        if unknown == "raise":
            raise NotJSONError(f"{type(v).__name__} {show(v)} has no JSON form")
        return repr(v)

    if nonfinite not in ("keep", "none", "raise") or unknown not in ("repr", "keep", "raise"):
        raise ValueError(f"jsonable: bad policy nonfinite={nonfinite!r}, unknown={unknown!r}")
    return walk(x)


#: The largest config or sweep file lindelta reads, bytes.
MAX_TOML_BYTES = 1_000_000
#: The deepest nesting of tables and arrays lindelta accepts in such a file.
MAX_TOML_DEPTH = 32
_BOM = b"\xef\xbb\xbf"


def _toml_depth(v, limit: int, path: str = ""):
    """The dotted path of the first value nested deeper than ``limit`` levels, or None."""
    stack = [(v, 0, path)]
    while stack:
        node, depth, where = stack.pop()
        if depth > limit:
            return where or "(top level)"
        if isinstance(node, dict):
            stack.extend((w, depth + 1, f"{where}.{k}" if where else str(k))
                         for k, w in node.items())
        elif isinstance(node, list):
            stack.extend((w, depth + 1, f"{where}[{i}]") for i, w in enumerate(node))
    return None


def read_bounded(path, limit: int, what: str, too_large) -> bytes:
    """The bytes of the file ``path``, read in a bounded way: never more than
    ``limit`` + 1 bytes (a huge file or a device such as ``/dev/zero`` is
    refused before it fills the memory).

    ConfigError ``"PATH: REASON"`` (``source`` the path, ``reason`` the
    reason) when the file is missing, a directory, not readable, or larger
    than ``limit``; ``what`` names the file in the reasons ("config file",
    "log file") and ``too_large(size)`` gives the reason for a file larger
    than ``limit`` (``size`` its size in bytes, or None when it is no
    regular file and the read stopped at the limit)."""
    from pathlib import Path

    from .errors import ConfigError

    p = Path(path)

    def fail(reason):
        return ConfigError(f"{p}: {reason}", source=str(p), reason=reason)

    try:
        with open(p, "rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise fail(f"{what} does not exist") from None
    except IsADirectoryError:
        raise fail(f"is a directory, not a {what}") from None
    except PermissionError:
        raise fail(f"{what} is not readable (permission denied)") from None
    except OSError as exc:
        raise fail(f"cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        try:
            size = p.stat().st_size if p.is_file() else None
        except OSError:
            size = None
        raise fail(too_large(size))
    return data


def read_toml(path, what: str = "config") -> dict:
    """The parsed TOML file ``path``; ConfigError naming the file for anything
    unreadable (missing, a directory, no permission, not UTF-8, not TOML,
    larger than :data:`MAX_TOML_BYTES` or nested deeper than
    :data:`MAX_TOML_DEPTH`). A UTF-8 byte-order mark at the start is accepted
    (some editors on Windows write one). ``what`` names the kind of file in
    the message ("config", "sweep")."""
    import tomllib
    from pathlib import Path

    from .errors import ConfigError

    p = Path(path)
    data = read_bounded(p, MAX_TOML_BYTES, f"{what} file", lambda size: (
        f"{what} file is larger than {MAX_TOML_BYTES:,} bytes, the limit for a {what} file (is "
        f"it the right file?)"))

    def fail(reason):
        return ConfigError(f"{p}: {reason}", source=str(p), reason=reason)

    if data.startswith(_BOM):
        data = data[len(_BOM):]
    elif data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise fail("not a TOML file: it is UTF-16 text (it starts with a UTF-16 byte-order "
                   "mark); save it as UTF-8")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise fail(f"not a TOML file: not valid UTF-8 text ({exc.reason} at byte "
                   f"{exc.start})") from None
    try:
        parsed = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise fail(f"not a valid TOML file: {exc}") from None
    except RecursionError:
        raise fail(f"tables or arrays are nested too deeply (the limit is {MAX_TOML_DEPTH} "
                   f"levels)") from None
    deep = _toml_depth(parsed, MAX_TOML_DEPTH)
    if deep is not None:
        shown = deep if len(deep) <= 80 else deep[:77] + "..."
        raise fail(f"tables or arrays are nested more than {MAX_TOML_DEPTH} levels deep, "
                   f"at {shown}")
    return parsed


def real_number(name: str, value, positive: bool = False, nonneg: bool = False,
                key: str | None = None) -> float:
    """``value`` as a finite float; ParameterError naming ``name`` otherwise
    (not a number, NaN or infinite, and <= 0 or < 0 when asked). ``key`` (the
    field the value belongs to) is attached to the error as data."""
    from .errors import ParameterError as _PE
    import functools
    ParameterError = functools.partial(_PE, keys=(key,) if key else ())

    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a real number, got {show(value)}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {show(value)}")
    if positive and x <= 0:
        raise ParameterError(f"{name} must be > 0, got {show(value)}")
    if nonneg and x < 0:
        raise ParameterError(f"{name} must be >= 0, got {show(value)}")
    return x


def package_version(pkg: str):
    """The installed version of distribution ``pkg``, None when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(pkg)
    except PackageNotFoundError:
        return None


def provenance() -> dict:
    """What produced a result: package versions, Python, machine and time.

    Returns
    -------
    dict with "lindelta", "python", "numpy", "numba", "mujoco", "matplotlib"
    (version strings, None when not installed), "platform", "machine",
    "processor_count", "created_utc" (ISO 8601) and "plugins" (the plug-ins
    loaded: module, file, sha256 of the file; :func:`lindelta.plugins.record`).
    """
    import datetime as _dt
    import os
    import platform
    import sys

    from . import plugins

    return {
        "lindelta": package_version("lindelta"),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "numba": package_version("numba"),
        "mujoco": package_version("mujoco"),
        "matplotlib": package_version("matplotlib"),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor_count": os.cpu_count(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "plugins": plugins.record(),
    }


class Layout:
    """The fields of a packed float vector (a control law's ``params``, a
    plant's ``pf``), declared once by name and size, in order.

    ``bounds`` holds each field's offset and then the total size, for
    module-level constants that the compiled kernels index with (numba
    freezes module globals into the machine code, as it did the numbers
    written by hand), and :meth:`pack` builds the vector from the values.

    >>> L = Layout(rp=17, coef=5, kp=9)
    >>> L.bounds
    (0, 17, 22, 31)
    """

    def __init__(self, **sizes: int):
        self.sizes = {k: int(n) for k, n in sizes.items()}
        bounds = [0]
        for n in self.sizes.values():
            bounds.append(bounds[-1] + n)
        self.bounds = tuple(bounds)
        self.size = bounds[-1]

    def pack(self, *values) -> np.ndarray:
        """The float vector of the fields' ``values``, in the layout's order;
        ValueError when a value's size is not its field's."""
        if len(values) != len(self.sizes):
            raise ValueError(f"{len(values)} values for the {len(self.sizes)} fields "
                             f"{', '.join(self.sizes)}")
        out = np.empty(self.size)
        for (name, n), start, v in zip(self.sizes.items(), self.bounds, values):
            v = np.asarray(v, dtype=float).ravel()
            if v.size != n:
                raise ValueError(f"packed field {name!r}: {v.size} values, the layout has {n}")
            out[start:start + n] = v
        return out

    def __repr__(self):
        return "Layout(" + ", ".join(f"{k}={n}" for k, n in self.sizes.items()) + ")"
