"""Safe output: atomic writes and output directories that never lose user files.

* Every file is written to a temporary name in the same directory and then
  renamed (``os.replace``), so a killed run leaves the old file or the new one,
  never a half-written file under the final name.
* An output directory is marked with ``.lindelta-output`` listing the files
  lindelta wrote there and which command wrote each (its manifest). A
  directory that already holds results is refused unless ``force=True``; even
  then only files lindelta wrote are replaced, and a run removes only the
  files of an earlier run *of the same command* that it did not write again:
  never another command's files, never the command's own input
  (:func:`protect_inputs`). The manifest is trusted only within the
  directory: an entry that is not a plain file name there (``../x``, an
  absolute path, a symbolic link) is ignored with a warning, never
  replaced or removed. Output names are plain file names
  (:func:`safe_name` makes one from a user-given name).
* A run that raises before it wrote any output (:meth:`OutputDir.abort`)
  leaves the directory as it found it: no ``RUNNING``, lock or new manifest
  entries, and no directory at all if the run created it.
* Temporary files are recorded too: while an :class:`OutputDir` is open, each
  temporary that an atomic write into it creates is appended to
  ``.lindelta-temps`` (its name and inode number) and struck off when it is
  renamed or removed. A later run removes only the temporaries recorded there
  whose inode still matches, i.e. those a killed lindelta run left. No file is
  ever removed because its name looks like a temporary.
* An open :class:`OutputDir` holds an exclusive lock on the directory
  (``fcntl.flock`` on ``.lindelta-lock``, which names the holder: pid, host,
  command, start time). A second run into the same directory, from any
  process, is refused with a message naming the holder. The kernel drops the
  lock when the holder exits, however it exits, so a killed run never leaves a
  stale lock. Within one process, a later OutputDir of the same directory in
  the same thread takes the lock over from an earlier one that was never
  finished (a run that raised); another thread is refused.
* A run writes ``RUNNING`` first and removes it when all outputs are complete,
  so a directory with ``RUNNING`` (or ``"complete": false`` in results.json)
  is visibly incomplete. :meth:`OutputDir.finish` also releases the lock and
  removes ``.lindelta-lock`` and ``.lindelta-temps``.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import re
import socket
import stat
import sys
import tempfile
import threading
import warnings
import weakref
from pathlib import Path

from .errors import OutputError

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

MARKER = ".lindelta-output"
RUNNING = "RUNNING"
LOCK = ".lindelta-lock"
TEMPS = ".lindelta-temps"
_INTERNAL = frozenset({MARKER, LOCK, TEMPS})
_LOCK_HEAD = "lindelta output-directory lock"
_TEMPS_HEAD = "# lindelta temporary files: one JSON line each, +created / -renamed or removed"
_MARKER_HEAD = ("# lindelta output manifest 2: one line per file lindelta wrote here, "
                "<file name><TAB><the command that wrote it>")
#: the writer recorded for an OutputDir opened outside the command line
API_WRITER = "python"
_COMMAND = [API_WRITER]
#: (st_dev, st_ino) and realpath of the files the running command reads
_INPUTS: dict = {}
#: characters allowed in a file name made from a user-given name
_NAME_OK = re.compile(r"[^A-Za-z0-9._+-]+")


def set_command(name: str) -> None:
    """Name the command that later OutputDirs of this process record as the
    writer of their files (the CLI sets it: "simulate", "plot", ...)."""
    _COMMAND[0] = str(name) if name else API_WRITER


def protect_inputs(*paths) -> None:
    """Record files the running command reads: no OutputDir of this process
    writes over them or removes them (``--force`` into the directory that
    holds the command's input). Paths that are not existing files are
    skipped."""
    for path in paths:
        try:
            st = os.stat(path)
        except (OSError, TypeError, ValueError):
            continue
        if stat.S_ISREG(st.st_mode):
            _INPUTS[(st.st_dev, st.st_ino)] = os.path.realpath(path)


def clear_inputs() -> None:
    """Forget the inputs recorded by :func:`protect_inputs`."""
    _INPUTS.clear()


def _file_key(path):
    try:
        st = os.stat(path)
    except (OSError, TypeError, ValueError):
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISREG(st.st_mode) else None


def _is_input(path: Path, own=()) -> bool:
    key = _file_key(path)
    return key is not None and (key in _INPUTS or key in own)


def safe_name(text) -> str:
    """A plain file name made from a user-given name (a scenario, a run):
    letters, digits and ``._+-`` kept, every other run of characters
    replaced by ``_``, no leading dot; when anything was changed, 8 hex
    digits of the name's SHA-256 are appended so that two names never give
    the same file. ``safe_name("../../../evil") == "evil-<8 hex>"``."""
    text = str(text)
    s = _NAME_OK.sub("_", text).lstrip("._")[:80] or "_"
    if s != text:
        s = s.rstrip("_") or "_"
        s += "-" + hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return s


def _plain_name_problem(name) -> str | None:
    """Why ``name`` is not a plain file name (one path component), or None."""
    if not isinstance(name, str) or not name:
        return "an empty name"
    if name in (".", "..") or "/" in name or "\\" in name or (os.altsep and os.altsep in name):
        return "not a plain file name (it has a directory part)"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "a name with control characters"
    return None


def read_marker(directory) -> dict:
    """The manifest of an output directory: file name -> the command that
    wrote it (None for a manifest of lindelta <= 0.1, which did not say), in
    the order written; {} when there is none. Entries are as recorded:
    :class:`OutputDir` checks them before trusting them."""
    path = Path(directory) / MARKER
    try:
        text = path.read_bytes()[:10_000_000].decode("utf-8", "replace")
    except FileNotFoundError:
        return {}
    lines = text.splitlines()
    out: dict = {}
    if lines and lines[0].startswith("# lindelta output manifest"):
        for ln in lines[1:]:
            if not ln or ln.startswith("#"):
                continue
            name, tab, by = ln.partition("\t")
            out[name] = by if tab and by and by != "?" else None
    else:
        for ln in lines:
            if ln:
                out[ln] = None
    return out


def marker_names(directory) -> list:
    """The file names the manifest of ``directory`` lists (see :func:`read_marker`)."""
    return list(read_marker(directory))


def _marker_text(entries: dict) -> str:
    return _MARKER_HEAD + "\n" + "".join(f"{n}\t{b or '?'}\n" for n, b in entries.items())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()

#: realpath of a directory -> the OutputDir of this process that holds its lock
_TRACKED: dict = {}
_TRACKED_LOCK = threading.Lock()
# realpath -> [number of the start, thread, path, finished] for each output
# directory this process has started a run in (OutputDir.start): what a
# Ctrl-C that reaches the CLI has left incomplete or complete (one entry a
# directory: it grows with the directories, not with the runs)
_RUNS: dict = {}
_STARTS = [0]
_OPENED = [0]


def _tracker(directory: Path):
    with _TRACKED_LOCK:
        ref = _TRACKED.get(os.path.realpath(directory))
    return None if ref is None else ref()


def _tmp_path(path: Path) -> Path:
    """A new temporary file beside ``path`` with the mode a plain open() would give
    (mkstemp makes 0600 files), recorded in the directory's temporaries journal
    when an OutputDir of that directory is open."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, _MODE)
        od = _tracker(path.parent)
        if od is not None:
            od._temp_created(Path(tmp).name, os.fstat(fd))
    finally:
        os.close(fd)
    return Path(tmp)


def _tmp_gone(tmp: Path) -> None:
    od = _tracker(tmp.parent)
    if od is not None:
        od._temp_gone(tmp.name)


def atomic_write_bytes(path, data: bytes) -> Path:
    path = Path(path)
    tmp = _tmp_path(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        _tmp_gone(tmp)
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def strict_json(obj) -> str:
    """``obj`` as strict JSON text (RFC 8259: no bare NaN or Infinity, which
    most JSON readers refuse): numpy values become Python ones and a
    non-finite number becomes null; the writer's report says what a null
    stands for."""
    from ._util import jsonable

    return json.dumps(jsonable(obj, nonfinite="none"), indent=2, allow_nan=False) + "\n"


def atomic_write_json(path, obj) -> Path:
    """Write ``obj`` as strict JSON (:func:`strict_json`), atomically."""
    return atomic_write_text(path, strict_json(obj))


@contextlib.contextmanager
def atomic_open(path):
    """Stream text to ``path`` atomically: write to the yielded file object;
    on success it is renamed over ``path``, on an exception removed."""
    path = Path(path)
    tmp = _tmp_path(path)
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        _tmp_gone(tmp)


def atomic_savefig(fig, path, **kwargs) -> Path:
    """Save a matplotlib figure atomically (format from the final suffix)."""
    path = Path(path)
    tmp = _tmp_path(path)
    try:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kwargs)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        _tmp_gone(tmp)
    return path


# --------------------------------------------------------------------------- #
def _iso_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _holder_text(info: dict) -> str:
    if not info:
        return "another lindelta run (it did not say which)"
    cmd = " ".join(str(info.get("command", "")).split())
    if len(cmd) > 120:
        cmd = cmd[:117] + "..."
    s = f"pid {info.get('pid', '?')} on host {info.get('host', '?')!r}"
    if cmd:
        s += f" ({cmd})"
    if info.get("started_utc"):
        s += f", since {info['started_utc']}"
    return s


def _read_lock_info(fd: int) -> tuple[str, dict]:
    """(raw text, parsed holder) of an open lock file."""
    try:
        raw = os.pread(fd, 4096, 0).decode("utf-8", "replace")
    except OSError:
        return "", {}
    info = {}
    if raw.startswith(_LOCK_HEAD):
        try:
            info = json.loads(raw.split("\n", 1)[1])
        except (ValueError, IndexError):
            info = {}
    return raw, info if isinstance(info, dict) else {}


#: realpath of a directory -> (weak reference to the DirLock, thread id) of this process
_HELD: dict = {}


def _close_cell(cell) -> None:
    if cell[0] is not None:
        with contextlib.suppress(OSError):
            os.close(cell[0])
        cell[0] = None


class DirLock:
    """An exclusive lock on an output directory (see the module docstring).

    Parameters
    ----------
    directory : path of an existing directory

    Raises
    ------
    OutputError
        The directory is locked by another run (the message names it), or
        ``.lindelta-lock`` there is not a lock file lindelta wrote.
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self.path = self.directory / LOCK
        self._key = os.path.realpath(self.directory)
        self._cell = [None]  # the lock file's descriptor; closed when this object dies
        weakref.finalize(self, _close_cell, self._cell)
        self._acquire()

    def _register(self) -> None:
        with _TRACKED_LOCK:
            _HELD[self._key] = (weakref.ref(self), threading.get_ident())

    def _acquire(self) -> None:
        if fcntl is None:  # pragma: no cover - no flock on this system: no lock
            return
        with _TRACKED_LOCK:
            ref, tid = _HELD.get(self._key, (lambda: None, None))
        old = ref()
        if old is not None and old.held:
            if tid != threading.get_ident():
                raise OutputError(
                    f"output directory {str(self.directory)!r} is in use by another thread "
                    f"of this process (an OutputDir that is not finished); wait for it or "
                    f"choose another directory")
            # the same thread: an earlier run here that raised before finishing
            self._cell[0] = old._take()
            self._write_info()
            self._register()
            return
        for _ in range(20):
            flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | \
                getattr(os, "O_NOFOLLOW", 0)
            try:
                fd = os.open(self.path, flags, 0o644)
            except OSError as exc:
                raise OutputError(f"cannot open the lock file {str(self.path)!r}: "
                                  f"{exc.strerror or exc} (lindelta keeps its directory lock "
                                  f"there; move it away)") from None
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                os.close(fd)
                raise OutputError(f"{str(self.path)!r} is not a regular file; lindelta keeps its "
                                  f"directory lock there: move it away")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                _, info = _read_lock_info(fd)
                os.close(fd)
                raise OutputError(
                    f"output directory {str(self.directory)!r} is in use by another lindelta "
                    f"run: {_holder_text(info)}; wait for it to finish, or choose another "
                    f"directory") from None
            try:  # the holder may have released (removed) it between our open and flock
                now = os.stat(self.path, follow_symlinks=False)
            except FileNotFoundError:
                os.close(fd)
                continue
            if (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
                os.close(fd)
                continue
            raw, _ = _read_lock_info(fd)
            if raw and not raw.startswith(_LOCK_HEAD):
                os.close(fd)
                raise OutputError(f"{str(self.path)!r} exists and lindelta did not write it "
                                  f"(lindelta keeps its directory lock under that name); move "
                                  f"it away or choose another directory")
            self._cell[0] = fd
            self._write_info()
            self._register()
            return
        raise OutputError(f"cannot lock output directory {str(self.directory)!r}: the lock "
                          f"file keeps changing (another run is starting there)")

    def _write_info(self) -> None:
        argv = sys.argv or ["python"]
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started_utc": _iso_now(),
                "command": " ".join([Path(argv[0]).name or "python"] + argv[1:])}
        data = (_LOCK_HEAD + "\n" + json.dumps(info) + "\n").encode()
        os.ftruncate(self._cell[0], 0)
        os.pwrite(self._cell[0], data, 0)

    @property
    def held(self) -> bool:
        return self._cell[0] is not None or fcntl is None

    def _take(self) -> int:
        fd, self._cell[0] = self._cell[0], None
        return fd

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        fd = self._cell[0]
        if fd is None:
            return
        with contextlib.suppress(OSError):
            st = os.fstat(fd)
            now = os.stat(self.path, follow_symlinks=False)
            if (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino):
                self.path.unlink()  # ours: we hold it
        _close_cell(self._cell)
        with _TRACKED_LOCK:
            ref, _ = _HELD.get(self._key, (lambda: None, None))
            if ref() is self:
                del _HELD[self._key]


_FRESH = "in a directory it found new or empty, by: "


def fresh_run(directory) -> str | None:
    """The command whose interrupted run left ``directory`` marked
    ``RUNNING`` after finding it new or empty (it may redo the run there
    without ``force``), or None."""
    f = Path(directory) / RUNNING
    try:
        if f.is_symlink() or not f.is_file():
            return None
        text = f.read_bytes()[:4096].decode("utf-8", "replace")
    except OSError:
        return None
    for ln in text.splitlines():
        if ln.startswith(_FRESH):
            return ln[len(_FRESH):].strip() or None
    return None


def starts() -> int:
    """How many runs this process has started in output directories so far:
    pass it to :func:`unfinished_outputs` to ask about the later ones."""
    with _TRACKED_LOCK:
        return _STARTS[0]


def unfinished_outputs(after: int = 0) -> list[Path]:
    """The output directories this thread started a run in (after the
    ``after``-th start of the process, see :func:`starts`) and did not
    finish, that are still marked ``RUNNING``: after a Ctrl-C, the ones it
    left incomplete."""
    return [p for p in _runs(after, finished=False) if (p / RUNNING).exists()]


def finished_outputs(after: int = 0) -> list[Path]:
    """The output directories this thread started a run in (after the
    ``after``-th start) and finished: complete, whatever came after."""
    return _runs(after, finished=True)


def _runs(after: int, finished: bool) -> list[Path]:
    me = threading.get_ident()
    with _TRACKED_LOCK:
        return [p for n, tid, p, done in _RUNS.values()
                if n > after and tid == me and done == finished]


class OutputDir:
    """An output directory that lindelta owns.

    Parameters
    ----------
    path : str or Path
    force : bool
        Allow writing into a directory that already holds lindelta results,
        or beside other files. Only files lindelta wrote are ever replaced;
        an output whose name is taken by a file lindelta did not write is
        refused. :meth:`finish` removes only the files of an earlier run of
        the same command (``writer``) that this run did not write again.
        Temporary files recorded by a killed lindelta run are removed.
    lock : DirLock, optional
        A lock on ``path`` already taken (by a caller that must look at the
        directory before deciding ``force``); default: take one now.
    writer : str, optional
        The command recorded as the writer of this run's files (default:
        the one named by :func:`set_command`, "python" outside the CLI).
    inputs : paths, optional
        Files this run reads (besides those of :func:`protect_inputs`):
        never written over or removed.

    Raises
    ------
    OutputError
        Not a directory, not writable, in use by another run (naming it), or
        holding results or other files without ``force``.
    """

    def __init__(self, path, force: bool = False, lock: DirLock | None = None,
                 writer: str | None = None, inputs=()):
        self.path = Path(path)
        self.writer = str(writer) if writer else _COMMAND[0]
        self._thread = threading.get_ident()
        self._inputs = {k for k in (_file_key(i) for i in inputs) if k is not None}
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(f"output path {str(p)!r} exists and is not a directory")
        #: the directory did not exist before this run (abort() removes it again)
        self.created = not p.exists()
        self._redo = False
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create output directory {str(p)!r}: {exc.strerror}") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"output directory {str(p)!r} is not writable")
        self._lock = lock if lock is not None else DirLock(p)
        try:
            self._open(force)
        except BaseException:
            if lock is None:
                self._lock.release()
            raise

    def _trusted(self, entries: dict) -> dict:
        """The manifest entries that name a plain file in this directory
        (after resolving symbolic links); the others are ignored with a
        warning: the manifest is never trusted beyond the directory."""
        real = os.path.realpath(self.path)
        good, bad = {}, []
        for name, by in entries.items():
            why = _plain_name_problem(name) or (
                "a lindelta-internal name" if name in _INTERNAL else None)
            if why is None:
                f = self.path / name
                if f.is_symlink():
                    why = "a symbolic link (lindelta writes none)"
                elif os.path.dirname(os.path.realpath(f)) != real:
                    why = "outside the directory"
            if why is None:
                good[name] = by
            else:
                bad.append((name, why))
        if bad:
            shown = "; ".join(f"{n!r} ({w})" for n, w in bad[:3])
            one = len(bad) == 1
            warnings.warn(f"{str(self.path / MARKER)!r} lists {len(bad)} entr"
                          f"{'y that is' if one else 'ies that are'}"
                          f" not a file lindelta wrote in this directory: {shown}"
                          f"{'; ...' if len(bad) > 3 else ''}; ignored (never replaced or removed)",
                          stacklevel=4)
        return good

    def _open(self, force: bool) -> None:
        p = self.path
        existing = [x.name for x in p.iterdir() if x.name not in (LOCK, TEMPS)]
        self._found_empty = not existing
        marker = p / MARKER
        if marker.exists() and (marker.is_symlink() or not marker.is_file()):
            raise OutputError(f"{str(marker)!r} is not a regular file; lindelta keeps its record "
                              f"of the files it wrote there: move it away")
        self._marker_existed = marker.exists()
        #: name -> writer of the files lindelta wrote here (the manifest)
        self.owners: dict = self._trusted(read_marker(p)) if marker.exists() else {}
        self._orig_owners = dict(self.owners)
        self._running_before = (p / RUNNING).exists()
        if marker.exists():
            # a run refused or interrupted before it wrote any output left only
            # its marks (RUNNING, the marker): with nothing else there, nothing
            # to protect, and the directory is reusable without --force
            outputs = [n for n in self.owners if n != RUNNING and (p / n).exists()]
            others = [n for n in existing if n not in (MARKER, RUNNING)]
            # an interrupted run of this same command, in a directory that
            # run found new or empty, left only its own files: redo it there
            # without --force (nothing in it is anyone else's)
            self._redo = fresh_run(p) == self.writer and \
                all(self.owners.get(n) == self.writer for n in existing if n != MARKER)
            if not force and (outputs or others) and not self._redo:
                raise OutputError(
                    f"output directory {str(p)!r} already holds lindelta results; pass --force "
                    f"(force=True) to overwrite them, or choose another directory")
        elif existing and not force:
            raise OutputError(
                f"output directory {str(p)!r} is not empty ({len(existing)} entries, e.g. "
                f"{sorted(existing)[0]!r}); choose an empty or new directory, or pass --force "
                f"to write beside those files (lindelta never deletes files it did not write)")
        # what this run writes; finish() removes this command's files of an
        # earlier run that this one did not write again (so no stale output survives)
        self.claimed: set = set()
        self._before: dict = {}  # name -> the file's identity when claimed (abort())
        self._live_temps: dict = {}
        self._temps_fd = None
        self._remove_recorded_temps()
        # files that were here and that lindelta did not write: never replaced
        self.foreign = {x.name for x in p.iterdir()} - set(self.owners) - _INTERNAL
        self._temps_fd = os.open(p / TEMPS, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND
                                 | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0),
                                 0o644)
        os.write(self._temps_fd, (_TEMPS_HEAD + "\n").encode())
        self._ref = weakref.ref(self)
        self._temps_cell = [self._temps_fd]
        with _TRACKED_LOCK:
            _TRACKED[os.path.realpath(p)] = self._ref
            _OPENED[0] += 1
            self._serial = _OPENED[0]
        weakref.finalize(self, OutputDir._untrack, os.path.realpath(p), self._ref,
                         self._temps_cell)
        try:
            self._write_marker()
        except OSError as exc:
            raise OutputError(f"output directory {str(p)!r} is not writable: {exc.strerror}") from None

    @property
    def written(self) -> list:
        """The file names the manifest lists (any writer), in order."""
        return list(self.owners)

    def _write_marker(self) -> None:
        atomic_write_text(self.path / MARKER, _marker_text(self.owners))

    @staticmethod
    def _untrack(key, ref, cell) -> None:
        with _TRACKED_LOCK:
            if _TRACKED.get(key) is ref:
                del _TRACKED[key]
        _close_cell(cell)

    # -- the temporaries journal ------------------------------------------- #
    def _remove_recorded_temps(self) -> None:
        """Remove the temporaries a killed lindelta run recorded in TEMPS and
        left behind: by recorded name and inode only."""
        j = self.path / TEMPS
        try:
            st = os.stat(j, follow_symlinks=False)
        except FileNotFoundError:
            return
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{str(j)!r} is not a regular file; lindelta keeps its record of "
                              f"temporary files there: move it away")
        text = j.read_bytes()[:10_000_000].decode("utf-8", "replace")
        if text and not text.startswith(_TEMPS_HEAD):
            raise OutputError(f"{str(j)!r} exists and lindelta did not write it (lindelta "
                              f"records its temporary files under that name); move it away")
        live: dict = {}
        for line in text.splitlines()[1:]:
            try:
                rec = json.loads(line)
            except ValueError:
                continue  # a torn last line
            if not isinstance(rec, dict):
                continue
            if "+" in rec:
                live[rec["+"]] = (rec.get("dev"), rec.get("ino"))
            elif "-" in rec:
                live.pop(rec["-"], None)
        for name, (dev, ino) in live.items():
            if not isinstance(name, str) or "/" in name or os.sep in name or \
                    not name.startswith("."):
                continue
            f = self.path / name
            try:
                now = os.stat(f, follow_symlinks=False)
            except OSError:
                continue
            if stat.S_ISREG(now.st_mode) and (now.st_dev, now.st_ino) == (dev, ino):
                f.unlink(missing_ok=True)

    def _temp_created(self, name: str, st) -> None:
        if self._temps_fd is None:
            return
        self._live_temps[name] = True
        os.write(self._temps_fd, (json.dumps({"+": name, "dev": st.st_dev, "ino": st.st_ino})
                                  + "\n").encode())

    def _temp_gone(self, name: str) -> None:
        if self._temps_fd is None or self._live_temps.pop(name, None) is None:
            return
        os.write(self._temps_fd, (json.dumps({"-": name}) + "\n").encode())

    # ----------------------------------------------------------------------- #
    def file(self, name: str) -> Path:
        """Path of output ``name``, recorded as this command's own.

        Raises OutputError if ``name`` is not a plain file name (make one
        with :func:`safe_name`), if a file of that name was already in the
        directory and lindelta did not write it (even with force), or if it
        is an input of the running command."""
        why = _plain_name_problem(name)
        if why is not None:
            raise OutputError(f"output name {name!r} is {why}; lindelta writes only plain file "
                              f"names inside {str(self.path)!r}")
        if name in self.foreign or name in _INTERNAL or (self.path / name).is_symlink():
            raise OutputError(
                f"refusing to overwrite {str(self.path / name)!r}: lindelta did not write it; "
                f"move it away or choose another output directory")
        if _is_input(self.path / name, self._inputs):
            raise OutputError(
                f"refusing to write {str(self.path / name)!r}: it is an input of this command "
                f"(lindelta never writes over its own input); choose another --out")
        if name not in self.claimed:
            self.claimed.add(name)
            self._before[name] = _identity(self.path / name)
        # a RUNNING that another command left stays that command's (its run
        # is incomplete whatever this one does)
        by = self._running_owner() if name == RUNNING else self.writer
        if self.owners.get(name, object()) != by or name not in self.owners:
            self.owners[name] = by
            self._write_marker()
        return self.path / name

    def _running_owner(self) -> str:
        """Who owns RUNNING: the command that left one (a manifest of
        lindelta <= 0.1 did not say: this one), else this one."""
        if self._running_before and self._orig_owners.get(RUNNING):
            return self._orig_owners[RUNNING]
        return self.writer

    def start(self) -> None:
        """Mark the directory as holding an incomplete run. ``RUNNING`` says
        whether this run found the directory new or empty (then the same
        command may redo an interrupted run there without ``force``)."""
        fresh = self.created or self._redo or self._found_empty
        running = self.file(RUNNING)
        if self._running_owner() == self.writer:  # another command's RUNNING stays as it is
            atomic_write_text(running, "lindelta run in progress or interrupted\n"
                              + (f"{_FRESH}{self.writer}\n" if fresh else ""))
        with _TRACKED_LOCK:
            _STARTS[0] += 1
            _RUNS[os.path.realpath(self.path)] = [_STARTS[0], threading.get_ident(), self.path,
                                                  False]

    def finish(self) -> None:
        """Mark the run complete, remove this command's outputs of an earlier
        run in this directory that this run did not write again (never
        another command's files, never an input), and release the directory
        (:meth:`close`). A ``RUNNING`` that another command left (its run
        is still incomplete) stays."""
        if self._running_owner() == self.writer:
            (self.path / RUNNING).unlink(missing_ok=True)
            self.owners.pop(RUNNING, None)
        for name, by in list(self.owners.items()):
            if name == RUNNING or name in self.claimed or by != self.writer:
                continue
            f = self.path / name
            if not _is_input(f, self._inputs):
                f.unlink(missing_ok=True)
                del self.owners[name]
        self._write_marker()
        with _TRACKED_LOCK:  # complete only now that the earlier run's leftovers are gone
            run = _RUNS.get(os.path.realpath(self.path))
            if run is not None:
                run[3] = True
        self.close()

    def abort(self) -> bool:
        """Release the directory after an error. If this run wrote none of
        its outputs, leave the directory as it was found: the manifest
        restored, no ``RUNNING`` of this run, and the directory removed if
        this run created it and it is empty; returns True. Otherwise keep
        ``RUNNING`` (the directory is incomplete), record only the outputs
        really written, and return False. Idempotent."""
        if getattr(self, "_temps_fd", None) is None:
            return False
        p = self.path
        changed = [n for n in self.claimed
                   if n != RUNNING and _identity(p / n) != self._before.get(n)]
        if not changed:
            if not self._running_before:
                (p / RUNNING).unlink(missing_ok=True)
            self.owners = dict(self._orig_owners)
        else:
            self.owners = {**self._orig_owners,
                           **{n: self.writer for n in changed},
                           **({RUNNING: self.owners.get(RUNNING, self.writer)}
                              if (p / RUNNING).exists() else {})}
        with contextlib.suppress(OSError):
            if self.owners or self._marker_existed:
                self._write_marker()
            else:
                (p / MARKER).unlink(missing_ok=True)
        with _TRACKED_LOCK:
            run = _RUNS.get(os.path.realpath(p))
            if run is not None and not changed:
                del _RUNS[os.path.realpath(p)]
        self.close()
        if not changed and self.created:
            with contextlib.suppress(OSError):
                p.rmdir()  # only if empty
        return not changed

    def close(self) -> None:
        """Release the directory: stop recording temporaries (removing the
        journal when none is left open) and drop the lock. RUNNING, if
        written, stays. Idempotent."""
        if getattr(self, "_temps_fd", None) is not None:
            self._temps_fd = None
            OutputDir._untrack(os.path.realpath(self.path), self._ref, self._temps_cell)
            if not self._live_temps:
                (self.path / TEMPS).unlink(missing_ok=True)
        self._lock.release()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None:
            self.abort()
        else:
            self.close()


def _identity(path: Path):
    """What tells whether a file was written since: None if it is missing."""
    try:
        st = os.stat(path, follow_symlinks=False)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def open_serial() -> int:
    """How many OutputDirs this process has opened so far (pass it to
    :func:`abort_open_outputs` to act on the later ones only)."""
    with _TRACKED_LOCK:
        return _OPENED[0]


def open_outputs(after: int = 0) -> list:
    """The OutputDirs of this thread that are open (not finished or
    closed), of those opened after the ``after``-th (:func:`open_serial`)."""
    with _TRACKED_LOCK:
        refs = list(_TRACKED.values())
    me = threading.get_ident()
    return [od for od in (r() for r in refs)
            if od is not None and od._thread == me and od._serial > after]


def abort_open_outputs(after: int = 0) -> list:
    """:meth:`OutputDir.abort` every open OutputDir of this thread opened
    after the ``after``-th: what the CLI does when a command ends with an
    error or a Ctrl-C. Returns the paths left as they were found."""
    return [od.path for od in open_outputs(after) if od.abort()]
