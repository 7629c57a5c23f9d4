"""Scenarios of ``BipedWBC-v0``: loading, validation and sampling (the schema itself is in
:mod:`biped_gym.envs.scenario_schema`).

A scenario is a mapping (usually a YAML file in ``biped_gym/configs/scenarios/``,
package data; see :func:`scenario_dir`); every
key is optional::

    duration_s: 8.0                 # episode length [s]; default 0.4 + n_steps*step_period + 1.5
    command:                        # the gait the controller is asked to walk
      speed_kmh: 1.44               # forward speed [km/h]
      step_period_s: 0.5            # duration of one step [s]
      double_support_ratio: 0.05    # double-support share of a step [-]
      n_steps: 10                   # number of steps [-]
    push:                           # forces on a body's CoM, world frame (x fwd, y left, z up)
      - {t_s: 1.4, duration_s: 0.1, force_n: [400, -20, 300], body: waist}
    terrain: {kind: flat}           # or stairs / slope / rocking, see below
    friction: 0.7                   # ground friction coefficient mu [-]
    model_error: {mass_pct: 15, inertia_pct: 15}   # per-link factors drawn in +-pct
    sensors: paper                  # preset name, or a mapping of noise/lag keys

Terrain kinds and keys (defaults in brackets):

* ``flat``
* ``stairs``: ``step_height_m`` [0.04], ``tread_m`` [0.4], ``n_up`` [2],
  ``n_down`` [2] (<= n_up), ``start_x_m`` [0.47]
* ``slope``: ``angle_deg`` [10] (negative = downhill), ``start_x_m`` [0.5], ``length_m`` [3]
* ``rocking``: ``amplitude_deg`` [5], ``period_s`` [2.5], ``axis`` pitch|roll [pitch],
  ``center_x_m`` [0] (x of the hinge axis)

Any value may instead be ``{uniform: [lo, hi]}`` (numbers; integers for integer
keys, drawn inclusive) or ``{choice: [a, b, ...]}`` (any value valid for that key,
including whole mappings or lists), drawn at each reset from the env's
``np_random`` in a fixed order. Invalid scenarios raise ``ValueError`` naming the
dotted key (e.g. ``push[0].force_n``) and what is allowed.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.envs.sensors import SENSOR_PRESETS, SensorConfig
from biped_gym.envs.terrain import (
    TERRAIN_KINDS,
    FlatTerrain,
    RockingTerrain,
    SlopeTerrain,
    StairsTerrain,
    Terrain,
)
from biped_gym.envs.scenario_schema import (
    Uniform,
    Choice,
    _schema,
)
from biped_gym.errors import ConfigError, ScenarioError
from biped_gym.safe_yaml import load_yaml

#: The named scenarios shipped as package data (``biped_gym/configs/scenarios``).
SCENARIO_DIR: Path = Path(str(resources.files("biped_gym") / "configs" / "scenarios"))
#: Time [s] the gait plan stands in double support before the first step.
INITIAL_STAND_S: float = 0.4
#: Time [s] added after the last step in the default episode duration.
FINAL_STAND_S: float = 1.5
MAX_DURATION_S: float = 3600.0  #: longest episode, and longest implied walk [s]


# --------------------------------------------------------------------------- concrete values


@dataclass(frozen=True, kw_only=True)
class Command:
    """Walking command. The plan stands 0.4 s, then step k occupies
    ``[0.4 + k*T, 0.4 + (k+1)*T]``; the right foot swings first."""

    speed_kmh: float = 1.44  #: forward speed [km/h]
    step_period_s: float = 0.5  #: step duration T [s]
    double_support_ratio: float = 0.05  #: double-support share of a step [-]
    n_steps: int = 10  #: number of steps [-]

    @property
    def speed_mps(self) -> float:
        """Forward speed [m/s]."""
        return self.speed_kmh / 3.6

    @property
    def step_length_m(self) -> float:
        """Distance between successive footholds [m]."""
        return self.speed_mps * self.step_period_s

    @property
    def walk_start_s(self) -> float:
        """Start of the first step [s]."""
        return INITIAL_STAND_S

    @property
    def walk_end_s(self) -> float:
        """End of the last step [s]."""
        return INITIAL_STAND_S + self.n_steps * self.step_period_s

    def speed_at(self, t: float) -> float:
        """Commanded forward speed [m/s] at time ``t`` [s] (0 outside the steps)."""
        if self.n_steps > 0 and self.walk_start_s <= t < self.walk_end_s:
            return self.speed_mps
        return 0.0


@dataclass(frozen=True, kw_only=True)
class Push:
    """A constant world-frame force on a body's CoM during ``[t_s, t_s + duration_s)``."""

    t_s: float  #: start time [s]
    duration_s: float  #: duration [s]
    force_n: tuple[float, float, float]  #: force (x fwd, y left, z up) [N]
    body: str = "waist"  #: robot body it acts on

    @property
    def impulse_ns(self) -> tuple[float, float, float]:
        """Nominal impulse F*T [N*s]."""
        return tuple(f * self.duration_s for f in self.force_n)  # type: ignore[return-value]


@dataclass(frozen=True, kw_only=True)
class ModelError:
    """Per-link mass and inertia factors are drawn uniformly in ``1 +- pct/100``."""

    mass_pct: float = 0.0  #: mass error bound [%]
    inertia_pct: float = 0.0  #: inertia error bound [%]


@dataclass(frozen=True, kw_only=True)
class ScenarioInstance:
    """A concrete scenario (every distribution drawn), as used for one episode."""

    name: str = "custom"
    duration_s: float = 7.9  #: episode length [s] (truncation)
    command: Command = field(default_factory=Command)
    pushes: tuple[Push, ...] = ()
    terrain: Terrain = field(default_factory=FlatTerrain)
    friction: float = 0.7  #: ground friction coefficient [-]
    model_error: ModelError = field(default_factory=ModelError)
    sensors: SensorConfig = field(default_factory=SensorConfig)


def _resolve(value: Any, rng: np.random.Generator | None) -> Any:
    """Draw every distribution in a normalized tree (depth first, in schema order)."""
    if isinstance(value, (Uniform, Choice)):
        if rng is None:
            raise ScenarioError("a random scenario needs a random generator to be sampled")
        return _resolve(value.draw(rng), rng)
    if isinstance(value, dict):
        return {k: _resolve(v, rng) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, rng) for v in value]
    return value


def _is_random(value: Any) -> bool:
    if isinstance(value, (Uniform, Choice)):
        return True
    if isinstance(value, dict):
        return any(_is_random(v) for v in value.values())
    if isinstance(value, list):
        return any(_is_random(v) for v in value)
    return False


def _sensor_config(d: Mapping[str, Any]) -> SensorConfig:
    values = dict(SENSOR_PRESETS[d.get("preset", "ideal")])
    values.update({k: v for k, v in d.items() if k != "preset"})
    return SensorConfig(**values)


def _instance(name: str, d: Mapping[str, Any]) -> ScenarioInstance:
    """Build a :class:`ScenarioInstance` from a resolved, validated mapping."""
    cmd = Command(**d.get("command", {}))
    pushes = tuple(
        Push(
            t_s=p["t_s"],
            duration_s=p["duration_s"],
            force_n=tuple(p["force_n"]),
            body=p.get("body", "waist"),
        )
        for p in d.get("push", [])
    )
    t = dict(d.get("terrain", {"kind": "flat"}))
    terrain = TERRAIN_KINDS[t.pop("kind")](**t)
    if isinstance(terrain, StairsTerrain) and terrain.n_down > terrain.n_up:
        raise ScenarioError(
            f"terrain.n_down: {terrain.n_down} steps down exceed terrain.n_up = {terrain.n_up}; "
            "allowed: n_down <= n_up",
            key="terrain.n_down",
        )
    duration = d.get("duration_s")
    if duration is None:
        duration = cmd.walk_end_s + FINAL_STAND_S
    return ScenarioInstance(
        name=d.get("name", name),
        duration_s=float(duration),
        command=cmd,
        pushes=pushes,
        terrain=terrain,
        friction=d.get("friction", 0.7),
        model_error=ModelError(**d.get("model_error", {})),
        sensors=_sensor_config(d.get("sensors", {})),
    )


# --------------------------------------------------------------------------- public API


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, possibly with distributions.

    Attributes:
        name: Scenario name (file stem, the ``name`` key, or ``"custom"``).
        spec: Normalized tree with :class:`Uniform`/:class:`Choice` leaves.
        source: Where it came from (file path or ``"<mapping>"``).
    """

    name: str
    spec: dict[str, Any]
    source: str = "<mapping>"

    @property
    def is_random(self) -> bool:
        """True when at least one value is drawn at reset."""
        return _is_random(self.spec)

    def sample(self, rng: np.random.Generator | None = None) -> ScenarioInstance:
        """Draw every distribution from ``rng`` and return the concrete scenario."""
        return _instance(self.name, _resolve(self.spec, rng))


def scenario_dir() -> Path:
    """Folder of the named scenario files.

    ``$BIPED_GYM_SCENARIO_DIR`` if set, else :data:`SCENARIO_DIR` (the scenarios
    shipped inside the package, ``biped_gym/configs/scenarios``).
    """
    env = os.environ.get("BIPED_GYM_SCENARIO_DIR")
    if env:
        return Path(env)
    return SCENARIO_DIR


def list_scenarios() -> list[str]:
    """Names of the scenario files in :func:`scenario_dir`, sorted."""
    d = scenario_dir()
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.yaml"))


def validate_scenario(mapping: Mapping[str, Any], name: str = "custom") -> Scenario:
    """Validate a scenario mapping; raises ``ValueError`` naming the bad key."""
    if not isinstance(mapping, Mapping):
        raise ScenarioError(f"a scenario must be a mapping, got {type(mapping).__name__}")
    spec = _schema().check(mapping, "")
    scen = Scenario(name=str(spec.get("name", name)), spec=spec)
    _check_whole_range(spec)  # cross-field rules hold for every draw
    if not scen.is_random:
        scen.sample(None)  # cross-field checks (e.g. stairs n_down <= n_up) at load time
    return scen


def _bounds(v: Any) -> tuple[float, float]:
    """Smallest and largest value a (possibly random) number can take."""
    if isinstance(v, Uniform):
        return float(v.lo), float(v.hi)
    if isinstance(v, Choice):
        b = [_bounds(o) for o in v.options]
        return min(x[0] for x in b), max(x[1] for x in b)
    return float(v), float(v)


def _check_whole_range(spec: Mapping[str, Any]) -> None:
    """The cross-field rules over every value a random scenario can draw: stairs
    ``n_down <= n_up``; the walk's implied length (its plan's cost) within 3,600 s."""
    ter = spec.get("terrain")
    for t in ter.options if isinstance(ter, Choice) else (ter,):  # each terrain it can draw
        if not (isinstance(t, Mapping) and t.get("kind") == "stairs"):
            continue
        up = _bounds(t.get("n_up", StairsTerrain.n_up))
        down = _bounds(t.get("n_down", StairsTerrain.n_down))
        if down[1] > up[0]:
            raise ScenarioError(
                f"terrain.n_down: up to {down[1]:g} steps down can exceed n_up = {up[0]:g} "
                "(over the ranges drawn); allowed: n_down <= n_up for every draw",
                key="terrain.n_down",
            )
    cmd = spec.get("command", {})
    n = _bounds(cmd.get("n_steps", Command.n_steps))[1]
    period = _bounds(cmd.get("step_period_s", Command.step_period_s))[1]
    implied = INITIAL_STAND_S + n * period + FINAL_STAND_S
    if implied > MAX_DURATION_S:
        raise ScenarioError(
            f"command: n_steps × step_period_s = {n:g} × {period:g} s implies a {implied:g} s "
            f"walk; allowed: at most {MAX_DURATION_S:g} s",
            key="command.n_steps",
        )


def load_scenario(scenario: str | os.PathLike | Mapping[str, Any] | Scenario | None) -> Scenario:
    """Load and validate a scenario.

    Args:
        scenario: A name of a file in :func:`scenario_dir` (``"push_walk"``), a path
            to a YAML file, a mapping, an already loaded :class:`Scenario`, or
            ``None`` (the defaults: flat ground, 1.44 km/h walk, no disturbance).

    Returns:
        The validated :class:`Scenario`; call ``.sample(rng)`` for an episode's values.

    Raises:
        ValueError: Unknown name (the message lists valid names), unreadable
            file, unknown key, wrong type or out-of-range value.
    """
    if scenario is None:
        return validate_scenario({}, "default")
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        return validate_scenario(scenario)
    if not isinstance(scenario, (str, os.PathLike)):
        raise ScenarioError(
            "scenario must be a name, a path to a YAML file or a mapping, "
            f"got {type(scenario).__name__}"
        )
    text = os.fspath(scenario)
    path = Path(text)
    is_path = text.endswith((".yaml", ".yml")) or os.sep in text or "/" in text
    if not is_path:
        path = scenario_dir() / f"{text}.yaml"
        if not path.is_file():
            valid = ", ".join(list_scenarios()) or "(none found)"
            raise ScenarioError(
                f"unknown scenario {text!r}; valid names: {valid} "
                f"(looked in {scenario_dir()}); or pass a YAML path or a mapping",
                key="scenario",
            )
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist")
    try:
        data = load_yaml(path)
    except ConfigError as exc:
        raise ScenarioError(f"scenario file {exc}", key="scenario") from None
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario file {str(path)!r} must hold a mapping at the top level")
    try:
        scen = validate_scenario(data, name=path.stem)
    except ValueError as exc:
        raise ScenarioError(f"{path.name}: {exc}", key=getattr(exc, "key", "")) from None
    return Scenario(name=scen.name, spec=scen.spec, source=str(path))


__all__ = [
    "Choice",
    "Command",
    "FlatTerrain",
    "ModelError",
    "Push",
    "RockingTerrain",
    "Scenario",
    "ScenarioInstance",
    "SensorConfig",
    "SlopeTerrain",
    "StairsTerrain",
    "Uniform",
    "list_scenarios",
    "load_scenario",
    "scenario_dir",
    "SCENARIO_DIR",
    "validate_scenario",
]
