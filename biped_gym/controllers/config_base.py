"""Building blocks of the controller config (:mod:`biped_gym.controllers.config`).

Value checks that raise :class:`~biped_gym.errors.ConfigError` naming the dotted key, the
allowed range and the value; :class:`Section`, the base of every config section; and the
generic mapping -> section builder (nested dicts from JSON/YAML, lists -> tuples).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from biped_gym.checks import (  # noqa: F401  (re-exported for the config modules)
    check_bool,
    check_int,
    check_num,
    config_error,
    is_number,
)
from biped_gym.errors import ConfigError

Pair = tuple[float, float]
Vec3 = tuple[float, float, float]


def as_vec(values: Any) -> np.ndarray:
    return np.asarray(values, dtype=float)


# ------------------------------------------------------------------ checks
def check_pair(
    v: Any, key: str, lo: float, hi: float, *, strict: bool = True, none: bool = False
) -> None:
    """``v`` = (a, b) with lo <= a < b <= hi (``strict``) or a <= b."""
    if none and v is None:
        return
    try:
        a, b = (float(x) for x in v)
        ok = all(is_number(x) for x in v) and lo <= a and b <= hi and (a < b if strict else a <= b)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        order = "a < b" if strict else "a <= b"
        opt = "None or " if none else ""
        raise config_error(key, f"{opt}(a, b) with {lo} <= {order} <= {hi}", v)


def check_array(v: Any, key: str, n: int) -> None:
    """``v`` an array of ``n`` finite numbers >= 0."""
    a = np.asarray(v)
    ok = a.shape == (n,) and a.dtype.kind in "fiu" and bool(np.all(np.isfinite(a)))
    if not (ok and np.all(a >= 0.0)):
        raise config_error(key, f"{n} finite numbers >= 0", v)


class Section:
    """Base of the config sections: validation on creation, dotted key of the section."""

    #: Dotted key of this section in :class:`ControllerConfig` ("" for the root).
    KEY: ClassVar[str] = ""
    #: Fields that are not keys of the nested config (set by another section).
    DERIVED: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        self.validate()

    def _k(self, name: str) -> str:
        return f"{self.KEY}.{name}" if self.KEY else name

    def validate(self) -> None:
        """Raise :class:`ConfigError` (dotted key, allowed range, value) on a bad value."""



def section_fields(cls: type) -> dict[str, dataclasses.Field[Any]]:
    derived = getattr(cls, "DERIVED", ())
    return {f.name: f for f in dataclasses.fields(cls) if f.name not in derived}


def subsection(f: dataclasses.Field[Any]) -> type | None:
    """The section class of a field holding a section, else None."""
    factory = f.default_factory
    return factory if isinstance(factory, type) and issubclass(factory, Section) else None


def merge(tree: dict[str, Any], path: list[str], value: Any) -> None:
    """Set ``tree[path]``; mappings (and section instances) are merged key by key."""
    node = tree
    for p in path[:-1]:
        cur = node.get(p)
        if isinstance(cur, Section):
            cur = fields_of(cur)
        node[p] = cur = dict(cur) if isinstance(cur, Mapping) else {}
        node = cur
    last = path[-1]
    old = node.get(last)
    if isinstance(value, Section) and old is None:
        node[last] = value
        return
    if isinstance(value, (Mapping, Section)) and isinstance(old, (Mapping, Section)):
        merged = dict(fields_of(old)) if isinstance(old, Section) else dict(old)
        for k, v in (fields_of(value) if isinstance(value, Section) else value).items():
            merge(merged, [k], v)
        node[last] = merged
    else:
        node[last] = value


def fields_of(section: Section) -> dict[str, Any]:
    return {name: getattr(section, name) for name in section_fields(type(section))}


def from_json(v: Any) -> Any:
    """JSON/YAML lists -> tuples (arrays are made by the sections that hold them)."""
    if isinstance(v, list):
        return tuple(from_json(x) for x in v)
    return v


def build_section(cls: type, data: Any, prefix: str, defaults: bool = False) -> Any:
    """Section ``cls`` from a mapping (or an instance); ``defaults``: the root's field dict."""
    if isinstance(data, cls) and not defaults:
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{prefix}: expected a mapping of {sorted(section_fields(cls))}, got {data!r}",
            key=prefix,
        )
    fields = section_fields(cls)
    kw: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if name not in fields:
            raise ConfigError(
                f"{key}: unknown WBCPolicy config keys [{key!r}]; allowed in "
                f"{prefix or 'the controller config'}: {sorted(fields)}",
                key=key,
            )
        sub = subsection(fields[name])
        kw[name] = build_section(sub, value, key) if sub is not None else from_json(value)
    if defaults:  # the root: every field, defaults where not given
        for name, f in fields.items():
            if name not in kw:
                kw[name] = f.default_factory() if callable(f.default_factory) else f.default
        return kw
    try:
        return cls(**kw)
    except TypeError as e:  # e.g. a list where a section's array is expected
        raise ConfigError(f"{prefix}: {e}", key=prefix) from None


def plain(v: Any) -> Any:
    if isinstance(v, Section):
        return {name: plain(getattr(v, name)) for name in section_fields(type(v))}
    if isinstance(v, np.ndarray):
        return [float(x) for x in v]
    if isinstance(v, (tuple, list)):
        return [plain(x) for x in v]
    return v


def get_path(cfg: Any, path: str) -> Any:
    """The value at dotted ``path`` of a config (``get_path(cfg, "qp.limits.mu")``)."""
    for p in path.split("."):
        cfg = getattr(cfg, p)
    return cfg
