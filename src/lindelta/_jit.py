"""One switch for compiling lindelta's numeric kernels.

Every kernel in :mod:`lindelta._kernels` is a plain Python function on float
arrays and scalars. :func:`kernel` compiles it with numba (``njit``, on-disk
cache) so the same source serves as the reference implementation and as the
fast one. Set ``LINDELTA_NO_JIT=1`` (or numba's own ``NUMBA_DISABLE_JIT=1``)
to run everything as plain Python/numpy, e.g. to check compiled against
reference results.
"""

from __future__ import annotations

import os
import time

JIT_ENABLED = os.environ.get("LINDELTA_NO_JIT", "0") not in ("1", "true", "yes")

if JIT_ENABLED:
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a hard dependency
        JIT_ENABLED = False

#: the file, in the package's __pycache__, that records which sources the
#: cached machine code was compiled from
CACHE_STAMP = "lindelta-sources.stamp"


def sources_stamp(package_dir) -> str:
    """A digest of the name, size and modification time of every ``.py``
    file of the package."""
    import hashlib
    from pathlib import Path

    root = Path(package_dir)
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(root).as_posix()}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def guard_cache(package_dir=None) -> bool:
    """Drop numba's cached machine code of lindelta when any of its sources
    changed since it was written; True if it did.

    numba keys a cached function on its own file only: a kernel of
    ``_kernels.py`` compiled into a loop of ``simulation.py`` stays in that
    loop's cache after ``_kernels.py`` is edited (numba documents this
    limit), so an edited checkout could run the old code. Only the cache
    next to the sources is guarded (the default for a writable tree, such as
    an editable install); a NUMBA_CACHE_DIR elsewhere is the user's to clear.
    """
    from pathlib import Path

    root = Path(package_dir or Path(__file__).resolve().parent)
    stamp_file = root / "__pycache__" / CACHE_STAMP
    try:
        stamp = sources_stamp(root)
        if stamp_file.is_file() and stamp_file.read_text() == stamp:
            return False
        dropped = False
        for cached in root.rglob("__pycache__/*.nb[ic]"):
            try:
                cached.unlink()
                dropped = True
            except FileNotFoundError:  # another process dropped it first
                pass
        stamp_file.parent.mkdir(exist_ok=True)
        tmp = stamp_file.with_name(f"{CACHE_STAMP}.{os.getpid()}")
        tmp.write_text(stamp)
        os.replace(tmp, stamp_file)
        return dropped
    except OSError:  # a read-only install: numba then caches elsewhere
        return False


if JIT_ENABLED and not os.environ.get("NUMBA_CACHE_DIR"):
    guard_cache()


class _CompileClock:
    """Seconds numba spent compiling in this process: the outermost
    ``numba:compile`` events only (a kernel compiled inside another's compile
    is counted once). Loading machine code from the on-disk cache is not a
    compile and is not counted (it takes milliseconds)."""

    def __init__(self):
        self.total = 0.0
        self._depth = 0
        self._t0 = 0.0

    def on_start(self, event) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1

    def on_end(self, event) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.total += time.perf_counter() - self._t0


_CLOCK = _CompileClock()

if JIT_ENABLED:
    from numba.core import event as _event

    class _Listener(_event.Listener):
        def on_start(self, event):
            _CLOCK.on_start(event)

        def on_end(self, event):
            _CLOCK.on_end(event)

    _event.register("numba:compile", _Listener())


def compile_seconds() -> float:
    """Seconds numba has spent compiling lindelta's (and any other) kernels in
    this process so far; the difference around a piece of work is the
    compile time inside it (what a first run after installation pays)."""
    return _CLOCK.total


def kernel(fn=None, *, inline: bool = False, signature=None):
    """Compile ``fn`` with numba (nopython, cached) unless JIT is disabled.

    ``@kernel(inline=True)`` inlines the function into its compiled callers
    (numba ``inline="always"``): for small functions called once per tick
    with many array arguments, whose call overhead (argument copies and
    reference counting) would exceed their work.

    ``@kernel(signature=SIG)`` compiles eagerly for one numba signature. A
    function with a fixed signature can be passed to other compiled code as
    a first-class function (a function pointer): that is how a control law
    or a plant step reaches :func:`lindelta.simulation.run_ticks`, which is
    then compiled (and cached) once for every law and plant.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline, signature=signature)
    if not JIT_ENABLED:
        fn.py_func = fn
        return fn
    opts = {"inline": "always"} if inline else {}
    d = numba.njit(cache=True, fastmath=False, **opts)(fn)
    if signature is not None:
        # compiled (or loaded from the cache) on first use, not at import
        d._lindelta_signature = signature
    return d


def ready(fn):
    """``fn`` compiled for its fixed signature (see :func:`kernel`), ready to
    be passed to compiled code as a function pointer; a no-op for plain
    Python functions and for kernels without a fixed signature."""
    sig = getattr(fn, "_lindelta_signature", None)
    if sig is not None and not getattr(fn, "_lindelta_ready", False):
        fn.compile(sig)
        # no other specialisation: a dispatcher passed where the signature
        # has a function type is then converted to a function pointer, instead
        # of numba compiling (uncached, per process) a variant for it
        fn.disable_compile()
        fn._lindelta_ready = True
    return fn


def pointer(fn):
    """``fn`` (a kernel with a fixed signature) as a first-class function
    value whose address is looked up once.

    Passed as it is, a dispatcher is converted to a function pointer on every
    call of the compiled code that receives it (numba looks up its compile
    result by signature each time: measured about 0.4 ms a call for the three
    functions of the loop, several per cent of a run that calls the loop once
    per chunk of ticks). The wrapper returned here is kept on the dispatcher
    and hands numba the address directly.
    """
    fn = ready(fn)
    wap = getattr(fn, "_lindelta_pointer", None)
    if wap is None:
        from numba.core.types.function_type import CompileResultWAP

        wap = CompileResultWAP(fn.overloads[fn.signatures[0]])
        fn._lindelta_pointer = wap
    return wap


if not JIT_ENABLED:  # pragma: no cover
    def ready(fn):  # noqa: F811
        return fn

    def pointer(fn):  # noqa: F811
        return fn
