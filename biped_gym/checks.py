"""Value checks shared by every config (controller, env kwargs, CLI): each raises
:class:`~biped_gym.errors.ConfigError` naming the dotted key, what is allowed and the value."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from biped_gym.errors import ConfigError


def config_error(key: str, expected: str, got: Any) -> ConfigError:
    return ConfigError(f"{key}: expected {expected}, got {got!r}", key=key)


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)


def check_num(
    v: Any,
    key: str,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    none: bool = False,
) -> None:
    """``v`` a finite number in the range (``lo``/``hi`` open or closed), or ``None`` if allowed."""
    if none and v is None:
        return
    ok = is_number(v) and math.isfinite(float(v))
    if ok:
        x = float(v)
        ok = (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
    if not ok:
        left = "(" if lo_open or lo == -math.inf else "["
        right = ")" if hi_open or hi == math.inf else "]"
        rng = f"{left}{lo}, {hi}{right}"
        raise config_error(key, f"{'None or ' if none else ''}a finite number in {rng}", v)


def check_int(v: Any, key: str, lo: int, *, none: bool = False) -> None:
    if none and v is None:
        return
    if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo):
        raise config_error(key, f"{'None or ' if none else ''}an integer >= {lo}", v)


def check_bool(v: Any, key: str) -> None:
    if not isinstance(v, (bool, np.bool_)):
        raise config_error(key, "true or false", v)
