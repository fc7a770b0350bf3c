"""Two numba intrinsics that let compiled code use memory and functions of a
C library by address: how the compiled loop drives MuJoCo's ``mj_step`` on
the very ``MjData`` that the Python bindings own.

Addresses travel as int64 (in a plant's integer parameter vector), so every
function that uses them keeps a fixed numba signature and stays in numba's
on-disk cache (a ctypes function passed as an argument or global would not).
With JIT disabled these are plain-Python equivalents through ctypes.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ._jit import JIT_ENABLED

if JIT_ENABLED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def f8_ptr(typingctx, addr):
        """int64 address -> float64* (for ``numba.carray``)."""
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, sig, args):
            return builder.inttoptr(args[0], context.get_value_type(sig.return_type))
        return sig, codegen

    @intrinsic
    def i32_ptr(typingctx, addr):
        """int64 address -> int32* (for ``numba.carray``)."""
        sig = types.CPointer(types.int32)(types.int64)

        def codegen(context, builder, sig, args):
            return builder.inttoptr(args[0], context.get_value_type(sig.return_type))
        return sig, codegen

    @intrinsic
    def call_void2(typingctx, fn, a, b):
        """Call the C function ``void fn(void*, void*)`` at address ``fn``."""
        sig = types.void(types.int64, types.int64, types.int64)

        def codegen(context, builder, sig, args):
            fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
            fp = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(fp, [args[1], args[2]])
            return context.get_dummy_value()
        return sig, codegen

    from numba import carray  # noqa: E402
else:
    def f8_ptr(addr):
        return ctypes.cast(int(addr), ctypes.POINTER(ctypes.c_double))

    def i32_ptr(addr):
        return ctypes.cast(int(addr), ctypes.POINTER(ctypes.c_int32))

    _VOID2 = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

    def call_void2(fn, a, b):
        _VOID2(int(fn))(int(a), int(b))

    def carray(ptr, n):
        return np.ctypeslib.as_array(ptr, shape=(int(n),))
