"""The tools' one parallel map: a process pool or Ray, a progress bar, results in input order.

:func:`parallel_map` runs ``fn(item)`` for every item, in worker processes when
``workers > 1``, and returns the results in the order of ``items`` whatever the number
of workers or the order in which they finish. Each item's result must depend on the
item only (every tool builds its env, and its policy from a spec, inside ``fn``), so
the results are the same for any number of workers.

``backend`` names the executor:

* ``"process"``: the multiprocessing pool (in this process when ``workers == 1``); start
  method ``fork`` on Linux, ``spawn`` elsewhere (:func:`start_method`).
* ``"ray"`` (extra ``biped_gym[ray]``): one Ray task per item, on a private local Ray
  instance of ``workers`` CPUs (``address=None``) or on a running cluster
  (``address="auto"`` or ``"HOST:PORT"``, whose CPUs are used; ``workers`` is then
  ignored). A task whose worker process crashed or whose node was lost is re-run (up to
  :data:`RAY_MAX_RETRIES` times), so no result is lost; Ctrl-C cancels the tasks not yet
  delivered. Ray stays initialised for the rest of the process (a push map calls
  :func:`parallel_map` once per bisection round); ``ray.shutdown()`` ends it.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Generic, TypeVar

from biped_gym._optional import MissingExtraError, optional_import
from biped_gym.errors import ConfigError

T = TypeVar("T")
R = TypeVar("R")

#: Executors :func:`parallel_map` can use.
BACKENDS: tuple[str, ...] = ("process", "ray")

#: Re-runs of a Ray task whose worker crashed or whose node died (Ray's ``max_retries``).
RAY_MAX_RETRIES = 3


def start_method(platform: str | None = None) -> str:
    """The multiprocessing start method of the pool on ``platform`` (default
    ``sys.platform``): ``fork`` on Linux (workers start at once, with the modules the parent
    has imported), ``spawn`` elsewhere: Windows has no fork, and on macOS a forked child of a
    process that has started system threads can crash (Python's own default there since
    3.8). Results do not depend on it: each item builds its env and policy inside ``fn``."""
    plat = sys.platform if platform is None else platform
    return "fork" if plat.startswith("linux") else "spawn"


class _Indexed(Generic[T, R]):
    """``(i, item) -> (i, fn(item))``: picklable when ``fn`` is (a module-level function)."""

    def __init__(self, fn: Callable[[T], R]) -> None:
        self.fn = fn

    def __call__(self, job: tuple[int, T]) -> tuple[int, R]:
        i, item = job
        return i, self.fn(item)


def _import_ray() -> Any:
    """The ``ray`` module; :class:`MissingExtraError` naming ``biped_gym[ray]`` if absent."""
    with optional_import("ray"):
        import ray
    return ray


def _valid_address(address: str) -> bool:
    """``"auto"`` or ``HOST:PORT`` (port 1..65535)."""
    if address == "auto":
        return True
    host, sep, port = address.rpartition(":")
    return bool(sep and host and "/" not in host and port.isdigit() and 0 < int(port) < 65536)


def check_backend(backend: str, address: str | None = None, *, flags: bool = False) -> None:
    """Check ``backend`` and ``address`` before any work (and that ray imports for "ray").

    Args:
        backend: One of :data:`BACKENDS`.
        address: ``None`` (a local Ray instance), ``"auto"`` or ``"HOST:PORT"``; only
            with ``backend="ray"``.
        flags: Name the CLI flags (``--backend``, ``--address``) in the messages.

    Raises:
        ConfigError: A bad ``backend`` or ``address`` (``key`` names it).
        MissingExtraError: ``backend="ray"`` and ray is not installed.
    """
    kb, ka = ("--backend", "--address") if flags else ("backend", "address")
    if backend not in BACKENDS:
        raise ConfigError(f"{kb} {backend!r}; allowed: {list(BACKENDS)}", key=kb)
    if address is not None:
        if backend != "ray":
            raise ConfigError(f"{ka} {address!r} needs {kb} ray", key=ka)
        if not isinstance(address, str) or not _valid_address(address):
            raise ConfigError(
                f"{ka} {address!r}; allowed: 'auto' (the running cluster) or HOST:PORT "
                "(e.g. 10.0.0.1:6379), or none for a local Ray instance",
                key=ka,
            )
    if backend == "ray":
        try:
            _import_ray()
        except MissingExtraError as exc:
            raise MissingExtraError(f"{kb} ray: {exc}", name="ray") from exc


def start_backend(backend: str, workers: int = 1, address: str | None = None) -> Any:
    """Start (or connect to) Ray for ``backend="ray"`` unless this process already has; a
    no-op for ``"process"``. Called by :func:`parallel_map`; a tool calls it before its
    first episode so that an unreachable cluster is an error before any work.

    Returns:
        The ``ray`` module (``None`` for ``"process"``).

    Raises:
        ConfigError: No Ray cluster at ``address`` (``key="address"``).
    """
    check_backend(backend, address)
    if backend != "ray":
        return None
    ray = _import_ray()
    if not ray.is_initialized():
        # address None: a private local instance ("local"), never another user's cluster
        local = address is None
        try:
            ray.init(
                address="local" if local else address,
                num_cpus=workers if local else None,
                ignore_reinit_error=True,
                include_dashboard=False,
                log_to_driver=False,
                logging_level=logging.WARNING,
            )
        except ConnectionError as exc:
            raise ConfigError(
                f"address {address!r}: no Ray cluster to connect to ({exc}); start one with "
                "'ray start --head', or leave the address out for a local Ray instance",
                key="address",
            ) from exc
    return ray


def _ray_call(fn: Callable[[T], R], item: T) -> R:
    """The body of every Ray task (module level, so Ray pickles it by reference)."""
    return fn(item)


_RAY_TASK: Any = None  # ray.remote(_ray_call), made once


def _ray_map(
    fn: Callable[[T], R],
    jobs: Sequence[T],
    out: list[Any],
    done: Callable[[R], None],
    workers: int,
    address: str | None,
) -> None:
    """Fill ``out`` (input order) with ``fn(job)`` run as Ray tasks, ``done`` as each arrives."""
    global _RAY_TASK
    ray = start_backend("ray", workers, address)
    if _RAY_TASK is None:
        _RAY_TASK = ray.remote(max_retries=RAY_MAX_RETRIES, retry_exceptions=False)(_ray_call)
    fn_ref = ray.put(fn)  # shipped once, not once per task
    refs = [_RAY_TASK.remote(fn_ref, job) for job in jobs]
    index = {ref: i for i, ref in enumerate(refs)}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    res = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:  # fn raised: re-raise its error
                    cause = getattr(exc, "cause", None)
                    if isinstance(cause, BaseException):
                        raise cause from exc
                    raise
                out[index[ref]] = res
                done(res)
    except BaseException:  # Ctrl-C, an error: the undelivered tasks are not wanted
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - already finished or gone: nothing to cancel
                pass
        raise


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
    address: str | None = None,
) -> list[R]:
    """``[fn(item) for item in items]``, in ``workers`` processes or Ray tasks, with a tqdm bar.

    Args:
        fn: A picklable callable (a module-level function) when ``workers > 1`` or
            ``backend="ray"``.
        items: The inputs; picklable when ``workers > 1`` or ``backend="ray"``.
        workers: Processes (>= 1); 1 (or a single item) runs in this process with the
            process backend. With ``"ray"``: the CPUs of the local Ray instance it starts.
        progress: Show a tqdm bar over the items (updated as results arrive).
        desc: The bar's label.
        unit: The bar's unit (``"ep"``, ``"cell"``).
        postfix: ``postfix(result)`` is shown beside the bar after each result.
        backend: The executor (:data:`BACKENDS`).
        on_result: Called with each result as it arrives (in this process), e.g. to log it.
        address: With ``backend="ray"``: ``None`` (a local instance), ``"auto"`` or
            ``"HOST:PORT"`` of a running Ray cluster.

    Returns:
        The results, in the order of ``items``.

    Raises:
        ConfigError: A bad ``workers``, ``backend`` or ``address``.
        MissingExtraError: ``backend="ray"`` without ray installed.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}", key="workers")
    check_backend(backend, address)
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
        if backend == "ray" and jobs:
            _ray_map(fn, jobs, out, done, workers, address)
        elif workers > 1 and len(jobs) > 1:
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


__all__ = [
    "BACKENDS",
    "RAY_MAX_RETRIES",
    "check_backend",
    "parallel_map",
    "start_backend",
    "start_method",
]
