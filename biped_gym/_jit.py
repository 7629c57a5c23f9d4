"""Kernels bound once to the exact types of their (construction-time) arguments, and
:func:`fma` (a fused multiply-add the kernels can call)."""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload


def bind(kernel: Any, *args: Any) -> Callable[..., Any]:
    """The compiled entry point of the Numba ``kernel`` for the types of ``args`` (compiled,
    or loaded from the disk cache, now).

    Calling it skips the dispatcher's per-call typing of every argument (for a tuple of
    arrays that costs about 0.3 µs per array), so it must only ever get arguments of these
    same types: the same bundle objects, built once. With ``NUMBA_DISABLE_JIT=1`` the
    kernel is a plain function and is returned as it is.
    """
    if not hasattr(kernel, "compile"):
        return kernel  # type: ignore[no-any-return]
    from numba import typeof

    return kernel.compile(tuple(typeof(a) for a in args))  # type: ignore[no-any-return]


#: With Numba 0.68 every call to an njit function of exactly this many positional
#: arguments leaked about 200 B (measured with tracemalloc; 19 and 21 did not). The controller's
#: kernels take bundles; the env's still take long positional lists (envs/_kernels.py
#: step_info: 19) and keep clear of it (tests/test_stages.py checks).
LEAKY_ARG_COUNT = 20


def fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once (IEEE fused multiply-add): LLVM's ``llvm.fma`` in a
    compiled kernel; in plain Python (``NUMBA_DISABLE_JIT=1``) exact rationals, rounded."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    r = Fraction(a) * Fraction(b) + Fraction(c)
    return float(r) if r != 0 else a * b + c  # a zero keeps IEEE's sign rules


@intrinsic
def _llvm_fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """``llvm.fma.f64(a, b, c)``: one rounding, on any target (hardware or libm)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d] * 3))
        return builder.call(fn, args)

    return sig, codegen


@overload(fma)
def _fma(a: Any, b: Any, c: Any) -> Any:
    """Compiled calls to :func:`fma` use the intrinsic."""

    def impl(a: Any, b: Any, c: Any) -> Any:
        return _llvm_fma(a, b, c)  # type: ignore[call-arg]

    return impl
