"""The scenario schema: typed nodes that validate a scenario mapping key by key, and the
``uniform``/``choice`` distributions a value may be instead (drawn by
:mod:`biped_gym.envs.scenario` at each reset). Errors name the dotted key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from biped_gym.envs.sensors import SENSOR_KEYS, SENSOR_PRESETS
from biped_gym.errors import ScenarioError

# --------------------------------------------------------------------------- distributions


@dataclass(frozen=True)
class Uniform:
    """``{uniform: [lo, hi]}``; integer keys draw integers in ``[lo, hi]`` inclusive."""

    lo: float
    hi: float
    integer: bool = False

    def draw(self, rng: np.random.Generator) -> float | int:
        if self.integer:
            return int(rng.integers(int(self.lo), int(self.hi) + 1))
        return float(rng.uniform(self.lo, self.hi))


@dataclass(frozen=True)
class Choice:
    """``{choice: [...]}``; each option is already validated."""

    options: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        return self.options[int(rng.integers(len(self.options)))]


# --------------------------------------------------------------------------- schema nodes


class _Node:
    """A schema node: validates a value and returns its normalized form."""

    allows_uniform = False

    def check(self, value: Any, path: str) -> Any:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


@dataclass
class _Num(_Node):
    lo: float
    hi: float
    integer: bool = False
    lo_open: bool = False
    nullable: bool = False
    allows_uniform = True

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        left = "(" if self.lo_open else "["
        return f"{kind} in {left}{self.lo:g}, {self.hi:g}]"

    def check(self, value: Any, path: str) -> Any:
        if value is None and self.nullable:
            return None
        ok_type = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
            value, bool
        )
        if self.integer and ok_type and float(value) != int(value):
            ok_type = False
        if not ok_type:
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        v = int(value) if self.integer else float(value)
        if not math.isfinite(v) or v > self.hi or v < self.lo or (self.lo_open and v == self.lo):
            raise ScenarioError(
                f"{path}: {v!r} is out of range; allowed: {self.describe()}",
                key=path,
            )
        return v


@dataclass
class _Str(_Node):
    choices: tuple[str, ...] | None = None

    def describe(self) -> str:
        if self.choices is None:
            return "a string"
        return "one of " + ", ".join(repr(c) for c in self.choices)

    def check(self, value: Any, path: str) -> Any:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        if self.choices is not None and value not in self.choices:
            raise ScenarioError(
                f"{path}: {value!r} is not allowed; allowed: {self.describe()}",
                key=path,
            )
        return value


@dataclass
class _Vec(_Node):
    item: _Node
    length: int

    def describe(self) -> str:
        return f"a list of {self.length} values, each {self.item.describe()}"

    def check(self, value: Any, path: str) -> Any:
        if isinstance(value, (str, Mapping)) or not isinstance(value, Sequence):
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        if len(value) != self.length:
            raise ScenarioError(
                f"{path}: expected {self.describe()}, got {len(value)} values",
                key=path,
            )
        return [_check(self.item, v, f"{path}[{i}]") for i, v in enumerate(value)]


@dataclass
class _List(_Node):
    item: _Node
    max_len: int = 100

    def describe(self) -> str:
        return f"a list (at most {self.max_len}) of {self.item.describe()}"

    def check(self, value: Any, path: str) -> Any:
        if isinstance(value, Mapping):
            value = [value]  # a single push may be written without the list
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        if len(value) > self.max_len:
            raise ScenarioError(
                f"{path}: at most {self.max_len} entries allowed, got {len(value)}",
                key=path,
            )
        return [_check(self.item, v, f"{path}[{i}]") for i, v in enumerate(value)]


@dataclass
class _Map(_Node):
    fields: dict[str, _Node]
    required: tuple[str, ...] = ()

    def describe(self) -> str:
        return "a mapping with keys " + ", ".join(self.fields)

    def check(self, value: Any, path: str) -> Any:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        for k in value:
            if k not in self.fields:
                raise ScenarioError(
                    f"{_join(path, str(k))}: unknown key; allowed keys: {', '.join(self.fields)}",
                    key=_join(path, str(k)),
                )
        for k in self.required:
            if k not in value:
                raise ScenarioError(
                    f"{_join(path, k)}: required key is missing",
                    key=_join(path, k),
                )
        return {
            k: _check(n, value[k], _join(path, k)) for k, n in self.fields.items() if k in value
        }


class _Terrain(_Node):
    def __init__(self) -> None:
        self.kinds: dict[str, _Map] = {
            "flat": _Map({}),
            "stairs": _Map(
                {
                    "step_height_m": _Num(0.0, 0.3),
                    "tread_m": _Num(0.1, 5.0),
                    "n_up": _Num(0, 20, integer=True),
                    "n_down": _Num(0, 20, integer=True),
                    "start_x_m": _Num(0.2, 50.0),
                }
            ),
            "slope": _Map(
                {
                    "angle_deg": _Num(-25.0, 25.0),
                    "start_x_m": _Num(0.2, 50.0),
                    "length_m": _Num(0.0, 50.0, lo_open=True),
                }
            ),
            "rocking": _Map(
                {
                    "amplitude_deg": _Num(0.0, 15.0),
                    "period_s": _Num(0.2, 60.0),
                    "axis": _Str(("pitch", "roll")),
                    "center_x_m": _Num(-3.0, 6.0),
                }
            ),
        }

    def describe(self) -> str:
        return "a mapping with 'kind' one of " + ", ".join(self.kinds)

    def check(self, value: Any, path: str) -> Any:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{path}: expected {self.describe()}, got {value!r}", key=path)
        kind = value.get("kind", "flat")
        if not isinstance(kind, str) or kind not in self.kinds:
            raise ScenarioError(
                f"{_join(path, 'kind')}: {kind!r} is not allowed; allowed: "
                f"{', '.join(self.kinds)} (to randomize the kind, use "
                "terrain: {choice: [{kind: ...}, ...]})",
                key=_join(path, "kind"),
            )
        rest = {k: v for k, v in value.items() if k != "kind"}
        schema = self.kinds[kind]
        for k in rest:
            if k not in schema.fields:
                allowed = ", ".join(["kind", *schema.fields])
                raise ScenarioError(
                    f"{_join(path, str(k))}: unknown key for terrain kind {kind!r}; "
                    f"allowed keys: {allowed}",
                    key=_join(path, str(k)),
                )
        return {"kind": kind, **schema.check(rest, path)}


class _Sensors(_Node):
    def __init__(self) -> None:
        fields_: dict[str, _Node] = {"preset": _Str(tuple(SENSOR_PRESETS))}
        for k in SENSOR_KEYS:
            fields_[k] = _Num(0.0, 10.0 if k.endswith("_s") else 1000.0)
        self.map = _Map(fields_)

    def describe(self) -> str:
        return f"a preset name ({', '.join(SENSOR_PRESETS)}) or {self.map.describe()}"

    def check(self, value: Any, path: str) -> Any:
        if isinstance(value, str):
            return {"preset": _Str(tuple(SENSOR_PRESETS)).check(value, path)}
        if value is None:
            return {}
        return self.map.check(value, path)


def _robot_bodies() -> tuple[str, ...]:
    import mujoco

    from biped_gym import robot

    m = robot.load_model()
    return tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody))


_SCHEMA_CACHE: dict[str, _Map] = {}


def _schema() -> _Map:
    if "root" not in _SCHEMA_CACHE:
        push = _Map(
            {
                "t_s": _Num(0.0, 3600.0),
                "duration_s": _Num(0.0, 60.0, lo_open=True),
                "force_n": _Vec(_Num(-5000.0, 5000.0), 3),
                "body": _Str(_robot_bodies()),
            },
            required=("t_s", "duration_s", "force_n"),
        )
        _SCHEMA_CACHE["root"] = _Map(
            {
                "name": _Str(),
                "description": _Str(),
                "duration_s": _Num(0.0, 3600.0, lo_open=True, nullable=True),
                "command": _Map(
                    {
                        # backwards walking is not planned: a negative speed is refused here
                        "speed_kmh": _Num(0.0, 15.0),
                        "step_period_s": _Num(0.05, 5.0),
                        "double_support_ratio": _Num(0.0, 0.9),
                        "n_steps": _Num(0, 1000, integer=True),
                    }
                ),
                "push": _List(push),
                "terrain": _Terrain(),
                "friction": _Num(0.05, 3.0),
                "model_error": _Map({"mass_pct": _Num(0.0, 50.0), "inertia_pct": _Num(0.0, 50.0)}),
                "sensors": _Sensors(),
            }
        )
    return _SCHEMA_CACHE["root"]


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _check(node: _Node, value: Any, path: str) -> Any:
    """Validate ``value`` against ``node``, allowing ``uniform``/``choice`` distributions."""
    if isinstance(value, Mapping) and len(value) == 1:
        (key,) = value.keys()
        if key == "uniform":
            if not node.allows_uniform:
                raise ScenarioError(
                    f"{path}: 'uniform' is only allowed for numbers; expected {node.describe()}",
                    key=path,
                )
            bounds = value["uniform"]
            if (
                isinstance(bounds, (str, Mapping))
                or not isinstance(bounds, Sequence)
                or len(bounds) != 2
            ):
                raise ScenarioError(
                    f"{path}.uniform: expected [lo, hi], got {bounds!r}",
                    key=_join(path, "uniform"),
                )
            lo = node.check(bounds[0], f"{path}.uniform[0]")
            hi = node.check(bounds[1], f"{path}.uniform[1]")
            if lo is None or hi is None or lo > hi:
                raise ScenarioError(
                    f"{path}.uniform: expected lo <= hi, got {bounds!r}",
                    key=_join(path, "uniform"),
                )
            return Uniform(lo, hi, integer=isinstance(node, _Num) and node.integer)
        if key == "choice":
            opts = value["choice"]
            if isinstance(opts, (str, Mapping)) or not isinstance(opts, Sequence) or not opts:
                raise ScenarioError(
                    f"{path}.choice: expected a non-empty list, got {opts!r}",
                    key=_join(path, "choice"),
                )
            return Choice(tuple(_check(node, o, f"{path}.choice[{i}]") for i, o in enumerate(opts)))
    return node.check(value, path)
