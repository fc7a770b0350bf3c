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


def kernel(fn=None, *, inline: bool = False):
    """Compile ``fn`` with numba (nopython, cached) unless JIT is disabled.

    ``@kernel(inline=True)`` inlines the function into its compiled callers
    (numba ``inline="always"``): for small functions called once per tick
    with many array arguments, whose call overhead (argument copies and
    reference counting) would exceed their work.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    if not JIT_ENABLED:
        fn.py_func = fn
        return fn
    opts = {"inline": "always"} if inline else {}
    return numba.njit(cache=True, fastmath=False, nogil=True, **opts)(fn)
