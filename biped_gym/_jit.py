"""Kernels bound once to the exact types of their (construction-time) arguments."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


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
