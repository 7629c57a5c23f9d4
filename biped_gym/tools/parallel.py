"""The tools' one parallel map: a process pool, a progress bar, results in input order.

:func:`parallel_map` runs ``fn(item)`` for every item, in worker processes when
``workers > 1``, and returns the results in the order of ``items`` whatever the number
of workers or the order in which they finish. Each item's result must depend on the
item only (every tool builds its env, and its policy from a spec, inside ``fn``), so
the results are the same for any number of workers.

Start method: ``fork`` (``spawn`` on Windows), as the tools always used. ``backend``
names the executor; ``"process"`` (the multiprocessing pool; in this process when
``workers == 1``) is the only one today.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Generic, TypeVar

from biped_gym.errors import ConfigError

T = TypeVar("T")
R = TypeVar("R")

#: Executors :func:`parallel_map` can use.
BACKENDS: tuple[str, ...] = ("process",)


def start_method() -> str:
    """The multiprocessing start method of the pool: ``fork`` (``spawn`` on Windows)."""
    return "spawn" if os.name == "nt" else "fork"


class _Indexed(Generic[T, R]):
    """``(i, item) -> (i, fn(item))``: picklable when ``fn`` is (a module-level function)."""

    def __init__(self, fn: Callable[[T], R]) -> None:
        self.fn = fn

    def __call__(self, job: tuple[int, T]) -> tuple[int, R]:
        i, item = job
        return i, self.fn(item)


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    workers: int = 1,
    progress: bool = False,
    desc: str | None = None,
    unit: str = "it",
    postfix: Callable[[R], str] | None = None,
    backend: str = "process",
    on_result: Callable[[R], None] | None = None,
) -> list[R]:
    """``[fn(item) for item in items]``, in ``workers`` processes, with a tqdm bar.

    Args:
        fn: A picklable callable (a module-level function) when ``workers > 1``.
        items: The inputs; picklable when ``workers > 1``.
        workers: Processes (>= 1); 1 (or a single item) runs in this process.
        progress: Show a tqdm bar over the items (updated as results arrive).
        desc: The bar's label.
        unit: The bar's unit (``"ep"``, ``"cell"``).
        postfix: ``postfix(result)`` is shown beside the bar after each result.
        backend: The executor (:data:`BACKENDS`).
        on_result: Called with each result as it arrives (in this process), e.g. to log it.

    Returns:
        The results, in the order of ``items``.

    Raises:
        ConfigError: A bad ``workers`` or ``backend``.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}", key="workers")
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r}; allowed: {list(BACKENDS)}", key="backend")
    jobs: Sequence[T] = list(items)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc=desc, unit=unit)

    def done(res: R) -> None:
        if on_result is not None:
            on_result(res)
        if bar is not None:
            bar.update(1)
            if postfix is not None:
                bar.set_postfix_str(postfix(res))

    out: list[Any] = [None] * len(jobs)
    try:
        if workers > 1 and len(jobs) > 1:
            import multiprocessing as mp

            ctx = mp.get_context(start_method())
            with ctx.Pool(min(workers, len(jobs))) as pool:
                for i, res in pool.imap_unordered(_Indexed(fn), enumerate(jobs), chunksize=1):
                    out[i] = res
                    done(res)
        else:
            for i, item in enumerate(jobs):
                out[i] = fn(item)
                done(out[i])
    finally:
        if bar is not None:
            bar.close()
    return out


__all__ = ["BACKENDS", "parallel_map", "start_method"]
