"""Plug-ins: the registries of named classes, and loading code by name.

A *plug-in* is a module that defines controllers, plants or trajectories
(subclasses of :class:`~lindelta.controllers.Controller`,
:class:`~lindelta.plants.Plant`, :class:`~lindelta.trajectories.Trajectory`
with a ``name``); defining a class registers it. lindelta loads plug-ins in
three ways (``docs/plugins.md``):

* a top-level key of any input file, ``plugins = ["my_pkg.pd",
  "./belt_plant.py"]``: a module name is imported, a path (relative to the
  file) is loaded as a module (:func:`load_document`);
* the command line's ``--plugin MODULE_OR_FILE`` (repeatable);
* the entry-point group ``lindelta.plugins`` of an installed distribution,
  each entry naming a module (``my_pd = "my_pkg.pd"``): imported the first
  time a registry is asked for a name (:func:`load_installed`).

Every plug-in loaded in this process is recorded (:func:`record`, written
into each result's provenance), and the job functions that run on worker
processes carry the list (:func:`carry`): a worker, local or on a Dask
cluster, loads the same plug-ins before its first job.

A :class:`Registry` maps names to classes. A built-in name is declared with
the module that defines it and imported when the name is first resolved
(``PLANTS["mujoco"]`` imports MuJoCo), so listing the names costs nothing.

This module is a leaf of the stack: it imports nothing of lindelta but
:mod:`lindelta.errors`, and nothing heavy.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
import threading
from collections.abc import Mapping
from pathlib import Path

from .errors import LindeltaError

__all__ = ["Registry", "PluginError", "registry", "load", "load_all", "load_document",
           "load_installed", "record", "specs", "carry", "carry_jobs", "ENTRY_POINT_GROUP"]

#: the entry-point group of installed plug-ins
ENTRY_POINT_GROUP = "lindelta.plugins"
#: the package under which plug-in files are loaded (``_lindelta_plugins.<stem>_<digest>``)
FILE_PACKAGE = "_lindelta_plugins"

_LOCK = threading.RLock()


class PluginError(LindeltaError):
    """A plug-in cannot be loaded: the message names it and says why."""


# --------------------------------------------------------------------------- #
# the registries
class Registry(Mapping):
    """``name -> class`` for one kind of plug-in ("controller", "plant",
    "trajectory").

    An entry is a class (registered by defining it) or, for a name declared
    ahead (:meth:`declare`), the module that defines it, imported when the
    name is first looked up. ``in``, ``len()`` and iteration see every name
    without importing anything but the installed plug-ins (once per process);
    ``reg[name]``, ``.get``, ``.items()`` and ``.values()`` give classes.
    """

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict = {}

    def __repr__(self) -> str:
        return f"<lindelta {self.kind} registry: {', '.join(self._entries)}>"

    # -- filling it ---------------------------------------------------------- #
    def declare(self, name: str, module: str) -> None:
        """Name ``name`` as defined by ``module``, imported on first use."""
        with _LOCK:
            self._entries.setdefault(name, module)
            VERSION[0] += 1

    def register(self, cls) -> None:
        """Register ``cls`` under ``cls.name`` (called when the class is defined).

        Raises TypeError when the name belongs to another class, or was
        declared for another module."""
        name = cls.__dict__["name"]
        with _LOCK:
            old = self._entries.get(name)
            if isinstance(old, str):
                if old != cls.__module__:
                    raise TypeError(f"{self.kind} name {name!r} is taken by {old}")
            elif old is not None and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                            cls.__qualname__):
                raise TypeError(f"{self.kind} name {name!r} is taken by {old.__module__}."
                                f"{old.__qualname__}")
            self._entries[name] = cls
            VERSION[0] += 1
            _note_module(cls.__module__)

    def remove(self, name: str) -> None:
        """Forget ``name`` if it is registered (e.g. a test's own plug-in)."""
        with _LOCK:
            self._entries.pop(name, None)
            VERSION[0] += 1

    def clear(self) -> None:
        """Forget every entry (with :meth:`update`: put back a saved state, e.g.
        ``old = dict(reg)`` ... ``reg.clear(); reg.update(old)`` in a test)."""
        with _LOCK:
            self._entries.clear()
            VERSION[0] += 1

    def update(self, entries) -> None:
        """Set entries ``name -> class`` (or ``name -> module``) as given."""
        with _LOCK:
            self._entries.update(dict(entries))
            VERSION[0] += 1

    # -- reading it ---------------------------------------------------------- #
    def declared(self) -> list:
        """The names known now, without importing anything (for ``--help``)."""
        return list(self._entries)

    def __contains__(self, name) -> bool:
        if name not in self._entries:
            load_installed()
        return name in self._entries

    def __iter__(self):
        load_installed()
        return iter(list(self._entries))

    def __len__(self) -> int:
        load_installed()
        return len(self._entries)

    def __getitem__(self, name):
        entry = self._entries.get(name) if isinstance(name, str) else None
        if entry is None:
            load_installed()
            entry = self._entries.get(name) if isinstance(name, str) else None
            if entry is None:
                raise KeyError(name)
        if isinstance(entry, str):
            try:
                importlib.import_module(entry)
            except ImportError as exc:
                raise PluginError(f"{self.kind} {name!r}: cannot import its module {entry}: "
                                  f"{_reason(exc)}") from None
            entry = self._entries[name]
            if isinstance(entry, str):
                raise PluginError(f"{self.kind} {name!r}: module {entry} was imported but does "
                                  f"not define it")
        return entry

    def module_of(self, name: str) -> str:
        """The module that defines (or will define) ``name``."""
        entry = self._entries[name]
        return entry if isinstance(entry, str) else entry.__module__


_REGISTRIES: dict = {}

#: Count of changes to any registry (a class registered, a name declared,
#: entries removed or restored): the configuration schema built from the
#: registries is kept while it is unchanged (``schema.REGISTRY_VERSION`` is
#: this list).
VERSION = [0]


def registry(kind: str) -> Registry:
    """The one registry of ``kind`` in this process."""
    with _LOCK:
        reg = _REGISTRIES.get(kind)
        if reg is None:
            reg = _REGISTRIES[kind] = Registry(kind)
        return reg


# --------------------------------------------------------------------------- #
# what is loaded: spec (as given) -> record
_LOADED: dict = {}          # module name -> {"module", "path", "sha256", "spec"}
_INSTALLED_DONE = [False]


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _sha256(path) -> str | None:
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return None


def _module_file(mod) -> str | None:
    f = getattr(mod, "__file__", None)
    return str(Path(f).resolve()) if f else None


def _note_module(name: str, spec: str | None = None) -> None:
    """Record a module that defines plug-in classes (lindelta's own are not
    plug-ins; ``__main__`` cannot be imported by a worker)."""
    if name in _LOADED or name == "lindelta" or name.startswith("lindelta.") \
            or name in ("__main__", "__mp_main__"):
        return
    mod = sys.modules.get(name)
    path = _module_file(mod) if mod is not None else None
    _LOADED[name] = {"module": name, "path": path,
                     "sha256": _sha256(path) if path else None,
                     "spec": spec if spec is not None else name}


def _is_path(spec: str) -> bool:
    return spec.endswith(".py") or "/" in spec or os.sep in spec


def _file_module_name(path: Path) -> str:
    """A stable module name for a plug-in file: the same file gives the same
    name in every process (so that pickled instances of its classes resolve
    in the workers)."""
    stem = "".join(c if c.isalnum() or c == "_" else "_" for c in path.stem) or "plugin"
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    return f"{FILE_PACKAGE}.{stem}_{digest}"


def _ensure_file_package() -> None:
    if FILE_PACKAGE not in sys.modules:
        spec = importlib.util.spec_from_loader(FILE_PACKAGE, loader=None, is_package=True)
        pkg = importlib.util.module_from_spec(spec)
        pkg.__path__ = []
        sys.modules[FILE_PACKAGE] = pkg


def load(spec: str, base_dir=None, what: str = "plug-in") -> dict:
    """Load one plug-in: a module name (imported) or a ``.py`` file (relative
    to ``base_dir``, default the working directory). Returns its record.

    Raises PluginError naming the plug-in and the reason (no such module or
    file, or the exception its import raised)."""
    if not isinstance(spec, str) or not spec.strip():
        raise PluginError(f"{what} must be a module name or a .py file, got {spec!r}")
    spec = spec.strip()
    with _LOCK:
        if _is_path(spec):
            path = Path(spec).expanduser()
            if not path.is_absolute():
                path = Path(base_dir or ".") / path
            path = path.resolve()
            name = _file_module_name(path)
            if name in _LOADED:
                return _LOADED[name]
            if not path.is_file():
                raise PluginError(f"{what} {spec!r}: no such file ({path})")
            if path.suffix != ".py":
                raise PluginError(f"{what} {spec!r}: a plug-in file must be a .py file")
            _ensure_file_package()
            mspec = importlib.util.spec_from_file_location(name, path)
            mod = importlib.util.module_from_spec(mspec)
            sys.modules[name] = mod
            try:
                mspec.loader.exec_module(mod)
            except BaseException as exc:
                sys.modules.pop(name, None)
                if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                    raise
                raise PluginError(f"{what} {spec!r} ({path}) cannot be loaded: "
                                  f"{_reason(exc)}") from None
            _LOADED.pop(name, None)  # its classes noted it already: record it as given
            _LOADED[name] = {"module": name, "path": str(path), "sha256": _sha256(path),
                             "spec": str(path), "explicit": True}
            return _LOADED[name]
        name = spec
        if name in _LOADED:
            return _LOADED[name]
        try:
            importlib.import_module(name)
        except BaseException as exc:
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            if isinstance(exc, ModuleNotFoundError) and exc.name and \
                    (name == exc.name or name.startswith(exc.name + ".")):
                why = "no such module on the Python path"
            else:
                why = _reason(exc)
            raise PluginError(f"{what} {spec!r} cannot be imported: {why}") from None
        _LOADED.pop(name, None)
        _note_module(name, spec)
        _LOADED[name]["explicit"] = True
        return _LOADED[name]


def load_all(items, base_dir=None, what: str = "plug-in") -> list:
    """:func:`load` each of ``items`` (module names or files), in order."""
    return [load(s, base_dir, what) for s in items]


def load_document(doc: dict, path=None) -> list:
    """Load and remove the top-level ``plugins`` key of a parsed input file.

    ``plugins`` is a list of module names and ``.py`` paths (relative to the
    file's directory). Returns their records; raises PluginError (a
    LindeltaError) naming the file and the plug-in."""
    if not isinstance(doc, dict) or "plugins" not in doc:
        return []
    items = doc.pop("plugins")
    src = str(path) if path is not None else "<input>"
    if isinstance(items, str):
        items = [items]
    if not isinstance(items, list) or not all(isinstance(s, str) and s.strip() for s in items):
        raise PluginError(f"{src}: plugins must be a list of module names or .py files, e.g. "
                          f"plugins = [\"my_pkg.pd\", \"./belt_plant.py\"], got {items!r:.80}")
    base = Path(path).parent if path is not None else None
    return load_all(items, base, what=f"{src}: plug-in")


def load_installed() -> None:
    """Import the modules of the ``lindelta.plugins`` entry points (once per
    process). A plug-in that fails to import raises PluginError naming the
    entry point and its distribution."""
    if _INSTALLED_DONE[0]:
        return
    with _LOCK:
        if _INSTALLED_DONE[0]:
            return
        _INSTALLED_DONE[0] = True
        from importlib.metadata import entry_points

        for ep in entry_points(group=ENTRY_POINT_GROUP):
            dist = getattr(getattr(ep, "dist", None), "name", None)
            what = f"installed plug-in {ep.name!r}" + (f" (distribution {dist})" if dist else "")
            load(ep.module, what=what)


def _current() -> list:
    """The plug-in modules of this process now: every one loaded by name or
    file (a ``plugins`` key, ``--plugin``, an entry point), and every other
    module that defines a class still registered (one imported by the user's
    own code; a test that unregisters its classes takes its module off)."""
    registered = {e.__module__ for reg in _REGISTRIES.values()
                  for e in reg._entries.values() if not isinstance(e, str)}
    return [r for r in _LOADED.values() if r.get("explicit") or r["module"] in registered]


def record() -> list:
    """The plug-ins of this process, for provenance: a list of
    ``{"module", "path", "sha256"}`` (path and digest of the module's file,
    None for a module without one)."""
    with _LOCK:
        return [{k: r[k] for k in ("module", "path", "sha256")} for r in _current()]


def specs() -> tuple:
    """How to load this process's plug-ins elsewhere: module names and file paths."""
    with _LOCK:
        return tuple(r["spec"] for r in _current())


# --------------------------------------------------------------------------- #
# workers
def _in_worker(items) -> None:
    try:
        load_installed()
        load_all(items)
    except PluginError as exc:
        import socket

        raise PluginError(f"a worker process (pid {os.getpid()} on {socket.gethostname()}) "
                          f"cannot load the run's plug-ins: {exc}") from None


class Carried:
    """A job function with the plug-ins it needs, for a worker.

    Pickled, it is the plug-ins' list and the function's own pickle; in the
    worker the first call loads the plug-ins, then unpickles the function
    (which may hold instances of the plug-ins' classes) and calls it. Nothing
    is loaded or unpickled on the way (a Dask scheduler unpickles the tasks it
    forwards), and a plug-in the worker cannot load is a PluginError naming
    the worker, raised by the call, so by the command in the parent (an
    exception while a local worker unpickles its task would end the worker
    without a word)."""

    def __init__(self, fn, items, blob: bytes | None = None):
        self.fn = fn
        self.items = tuple(items)
        self.blob = blob

    def __reduce__(self):
        import pickle

        blob = self.blob if self.fn is None else pickle.dumps(self.fn)
        return Carried, (None, self.items, blob)

    def __call__(self, *args, **kwargs):
        if self.fn is None:
            import pickle

            _in_worker(self.items)
            self.fn = pickle.loads(self.blob)
        return self.fn(*args, **kwargs)


class CarriedJobs:
    """A batch of jobs with the plug-ins they need, for a worker: the same
    as :class:`Carried`, for the jobs (a job may hold an instance of a
    plug-in's class); iterating it in the worker loads the plug-ins, then
    unpickles the jobs. In this process it is the list it was given."""

    def __init__(self, jobs, items, blob: bytes | None = None):
        self.jobs = jobs
        self.items = tuple(items)
        self.blob = blob

    def __reduce__(self):
        import pickle

        blob = self.blob if self.jobs is None else pickle.dumps(list(self.jobs))
        return CarriedJobs, (None, self.items, blob)

    def _list(self) -> list:
        if self.jobs is None:
            import pickle

            _in_worker(self.items)
            self.jobs = pickle.loads(self.blob)
        return self.jobs

    def __iter__(self):
        return iter(self._list())

    def __len__(self):
        return len(self._list())

    def __getitem__(self, i):
        return self._list()[i]


def carry(fn):
    """``fn`` with the plug-ins of this process (:func:`specs`), to be sent to
    workers; ``fn`` itself when there are none."""
    items = specs()
    if not items or isinstance(fn, Carried):
        return fn
    return Carried(fn, items)


def carry_jobs(jobs: list):
    """A batch of jobs (a list) with the plug-ins of this process, to be
    sent to workers (:class:`CarriedJobs`); the list itself when there are none."""
    items = specs()
    return CarriedJobs(jobs, items) if items else jobs
