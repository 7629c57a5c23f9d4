"""Optional dependencies: a missing extra is a clear error naming what to install.

Every import of an optional package goes through :func:`optional_import`::

    with optional_import("rl"):
        from stable_baselines3 import PPO

A missing ``stable_baselines3`` (or ``torch``, which it imports) then raises
:class:`MissingExtraError` ``"this needs stable-baselines3: install biped_gym[rl]"``
instead of a bare ``ModuleNotFoundError``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

#: Extras of ``pyproject.toml``: top-level module -> distribution that provides it.
EXTRAS: dict[str, dict[str, str]] = {
    "rl": {
        "stable_baselines3": "stable-baselines3",
        "torch": "torch",
        "rich": "rich",
        "tensorboard": "tensorboard",
    },
    "video": {"imageio": "imageio", "imageio_ffmpeg": "imageio-ffmpeg", "moviepy": "moviepy"},
    "ray": {"ray": "ray"},
}


class MissingExtraError(ModuleNotFoundError):
    """An optional dependency is not installed; the message names the extra to install."""


def missing_extra_message(dist: str, extra: str) -> str:
    """``"this needs <dist>: install biped_gym[<extra>]"`` (with the pip command)."""
    return f"this needs {dist}: install biped_gym[{extra}] (pip install 'biped_gym[{extra}]')"


@contextmanager
def optional_import(extra: str) -> Iterator[None]:
    """Turn a ``ModuleNotFoundError`` for a module of ``extra`` into :class:`MissingExtraError`.

    Other missing modules (a real bug, or a core dependency) propagate unchanged.

    Raises:
        ValueError: ``extra`` is not one of :data:`EXTRAS`.
    """
    if extra not in EXTRAS:
        raise ValueError(f"extra: unknown extra {extra!r}; allowed: {sorted(EXTRAS)}")
    try:
        yield
    except MissingExtraError:
        raise
    except ModuleNotFoundError as exc:
        top = (exc.name or "").partition(".")[0]
        dist = EXTRAS[extra].get(top)
        if dist is None:
            raise
        raise MissingExtraError(missing_extra_message(dist, extra), name=top) from exc


__all__ = ["EXTRAS", "MissingExtraError", "missing_extra_message", "optional_import"]
