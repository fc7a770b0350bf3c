"""Safe output: atomic writes and output directories that never lose user files.

* Every file is written to a temporary name in the same directory and then
  renamed (``os.replace``), so a killed run leaves the old file or the new one,
  never a half-written file under the final name.
* An output directory is marked with ``.lindelta-output`` listing the files
  lindelta wrote there. A directory that already holds results is refused
  unless ``force=True``; even then only files lindelta wrote are replaced, and
  nothing else is deleted.
* A run writes ``RUNNING`` first and removes it when all outputs are complete,
  so a directory with ``RUNNING`` (or ``"complete": false`` in results.json)
  is visibly incomplete.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

from .errors import OutputError

MARKER = ".lindelta-output"
RUNNING = "RUNNING"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()


def _tmp_path(path: Path) -> Path:
    """A new temporary file beside ``path`` with the mode a plain open() would give
    (mkstemp makes 0600 files)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, _MODE)
    return Path(tmp)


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
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=True) + "\n")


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
    return path


def _is_own_temp(name: str, written) -> bool:
    """Whether ``name`` is a temporary file of :func:`atomic_write_bytes` for one of
    lindelta's outputs (``.<output>.<random>.tmp``)."""
    if not (name.startswith(".") and name.endswith(".tmp")):
        return False
    stem = name[1:-4]
    return any(stem.startswith(w + ".") and "." not in stem[len(w) + 1:] for w in written)


class OutputDir:
    """An output directory that lindelta owns.

    Parameters
    ----------
    path : str or Path
    force : bool
        Allow writing into a directory that already holds lindelta results,
        or beside other files. Only files lindelta wrote are ever replaced;
        an output whose name is taken by a file lindelta did not write is
        refused. Temporary files left by a killed lindelta run are removed.
    """

    def __init__(self, path, force: bool = False):
        self.path = Path(path)
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(f"output path {str(p)!r} exists and is not a directory")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create output directory {str(p)!r}: {exc.strerror}") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"output directory {str(p)!r} is not writable")
        existing = [x.name for x in p.iterdir()]
        marker = p / MARKER
        self.written: list[str] = []
        if marker.exists():
            self.written = [ln for ln in marker.read_text().splitlines() if ln]
            if not force:
                raise OutputError(
                    f"output directory {str(p)!r} already holds lindelta results; pass --force "
                    f"(force=True) to overwrite them, or choose another directory")
        elif existing and not force:
            raise OutputError(
                f"output directory {str(p)!r} is not empty ({len(existing)} entries, e.g. "
                f"{sorted(existing)[0]!r}); choose an empty or new directory, or pass --force "
                f"to write beside those files (lindelta never deletes files it did not write)")
        # files that were here and that lindelta did not write: never replaced
        self.foreign = set(existing) - set(self.written) - {MARKER}
        # what this run writes; finish() removes lindelta's files of an earlier
        # run that this one did not write again (so no stale output survives)
        self.claimed: set = set()
        for name in list(self.foreign):
            if _is_own_temp(name, self.written):  # left by a killed lindelta run
                (p / name).unlink(missing_ok=True)
                self.foreign.discard(name)
        try:
            atomic_write_text(marker, "\n".join(self.written) + ("\n" if self.written else ""))
        except OSError as exc:
            raise OutputError(f"output directory {str(p)!r} is not writable: {exc.strerror}") from None

    def file(self, name: str) -> Path:
        """Path of output ``name``, recorded as lindelta's own.

        Raises OutputError if a file of that name was already in the directory
        and lindelta did not write it (even with force)."""
        if name in self.foreign:
            raise OutputError(
                f"refusing to overwrite {str(self.path / name)!r}: lindelta did not write it; "
                f"move it away or choose another output directory")
        self.claimed.add(name)
        if name not in self.written:
            self.written.append(name)
            atomic_write_text(self.path / MARKER, "\n".join(self.written) + "\n")
        return self.path / name

    def start(self) -> None:
        """Mark the directory as holding an incomplete run."""
        atomic_write_text(self.file(RUNNING), "lindelta run in progress or interrupted\n")

    def finish(self) -> None:
        """Mark the run complete, and remove lindelta's outputs of an earlier
        run in this directory that this run did not write again."""
        (self.path / RUNNING).unlink(missing_ok=True)
        stale = [n for n in self.written if n not in self.claimed or n == RUNNING]
        for name in stale:
            if name != RUNNING:
                (self.path / name).unlink(missing_ok=True)
            self.written.remove(name)
        atomic_write_text(self.path / MARKER, "\n".join(self.written) + ("\n" if self.written else ""))
