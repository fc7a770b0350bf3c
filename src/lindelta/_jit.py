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

JIT_ENABLED = os.environ.get("LINDELTA_NO_JIT", "0") not in ("1", "true", "yes")

if JIT_ENABLED:
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a hard dependency
        JIT_ENABLED = False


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
