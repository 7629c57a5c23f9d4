"""Push-recovery map: the largest impulse a policy survives while walking.

For every push *direction* in the horizontal plane and every *gait phase* at push
onset, :func:`run_push_map` finds by bisection the largest impulse [N·s] after
which the walk still completes. No other benchmark publishes such a map.

The push (documented choices):

- **Where and how.** A constant force on the waist (the paper's push body), in the
  world frame, horizontal (``F_z = 0``: the map isolates the balance problem in
  the ground plane; the paper's 300 N vertical component mostly unloads the legs),
  for ``duration_s`` = 0.1 s (the paper's duration). The impulse is
  ``J = |F| · duration_s``; a 40 N·s impulse is the paper's 400 N × 0.1 s.
- **Direction** θ: 0° = forward (+x), 90° = left (+y), 180° = backward, 270° =
  right; the force is ``|F| (cos θ, sin θ, 0)``. Default: the 8 directions 0°, 45°,
  …, 315°.
- **Phase** φ ∈ [0, 1): the push starts at ``t = 0.4 s + (k + φ) T`` in step ``k``
  (default ``k = 2``: the third step, the right foot swinging and the left foot
  supporting, the step of the paper's push at t = 1.4 s). With the paper's gait
  (T = 0.5 s, 5 % double support at the *end* of each step) the phases 0, 0.25,
  0.5 and 0.75 start the push at 1.4, 1.525, 1.65 and 1.775 s, all in single
  support (the 0.75 push ends at touch-down, 1.875 s). The robot is left/right
  symmetric and the walk is periodic in mid-walk, so the map of the next step
  (left foot swinging) is this map mirrored about the forward axis (θ → −θ).
- **The walk** is the paper's: ``flat_walk`` (10 steps of 0.2 m at 1.44 km/h,
  0.5 s steps, 5 % double support, μ = 0.7, the paper's sensor noise), reset
  with ``seed`` (the sensor noise draws) for every episode.
- **Survival** (``criterion``): ``"walk"`` (default) is
  :func:`biped_gym.tools.evaluate.episode_success`: no fall until the end of the
  episode (0.4 s + 10 T + 1.5 s = 6.9 s) and ≥ 90 % of the planned distance
  walked; ``"survive"`` asks only for no fall. The two differ for a controller
  that moves its footholds (or stops stepping) after a push: it may stand
  upright at the end but short of the plan.

The search (:func:`bisect_limit`): the impulses tested lie on a grid of step
``resolution_ns`` (default 2.5 N·s) in ``[0, impulse_max_ns]`` (default 80 N·s,
twice the paper's 40 N·s). The unpushed walk (J = 0) is run once per policy and
must succeed (otherwise the map is empty). ``impulse_max_ns`` is assumed to fail
and is only run when the search reaches the grid point below it; if it is
survived the limit is reported as censored (``≥ impulse_max_ns``). Bisection
assumes survival is monotone in the impulse, which it need not be (a push can
also *help* a step). As a check, one extra episode is run at half the limit
(on the grid, if not already run): if that one fails, the cell is flagged
``monotone: false`` and ``conservative_limit_ns`` is the bisection result below
that failure. The map's numbers are therefore exact to ``resolution_ns`` under
the monotonicity assumption, and the flag shows where it was seen to break.

Determinism: each cell depends only on (policy, cell, config), never on the
order in which cells run or the number of worker processes.

Nothing finished is lost (:func:`push_maps_to_folder`, ``biped-gym pushmap``): each
episode is appended to ``OUT/episodes.jsonl`` as it finishes; ``--resume`` replays the
logged episodes (keyed by map, cell and impulse) through the same bisection instead of
running them again, so the resumed map equals an uninterrupted one.

Example:
    >>> from biped_gym.tools.push_map import run_push_map, write_push_map
    >>> maps = {"paper-faithful": run_push_map("wbc", workers=2)}
    >>> write_push_map(maps, "reports/push_map")
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


from biped_gym.envs.scenario import INITIAL_STAND_S, load_scenario, scenario_dir
from biped_gym.errors import ConfigError
from biped_gym.safe_yaml import load_yaml
from biped_gym.tools.parallel import check_backend, parallel_map, start_backend
from biped_gym.tools.policy_spec import PolicySpec, cached_policy, make_policy, policy_spec_label
from biped_gym.tools.provenance import code_version
from biped_gym.tools.push_map_report import (
    CSV_COLUMNS,
    DIRECTION_NAMES,
    format_push_map_table,
    write_push_map,
)
from biped_gym.tools.rollout import episode_success, evaluate, walked_distance

#: Default push directions [deg]: 0 = forward (+x), 90 = left (+y).
DIRECTIONS_DEG: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
#: Default gait phases at push onset, as fractions of the step period.
PHASES: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75)

#: Survival criteria of a cell's episodes (see the module docstring).
CRITERIA: tuple[str, ...] = ("walk", "survive")

@dataclass(frozen=True)
class PushMapConfig:
    """What the map measures (all defaults are the documented ones above).

    Attributes:
        base_scenario: Scenario name/path/mapping of the walk (its ``push`` is replaced).
        step_index: Step ``k`` of the plan in which the push starts (0 = first step).
        phases: Gait phases φ ∈ [0, 1) at push onset [fraction of the step period].
        directions_deg: Push directions θ [deg], 0 = forward, 90 = left.
        duration_s: Push duration [s].
        impulse_max_ns: Upper end of the searched impulse range [N·s].
        resolution_ns: Grid step of the search [N·s]; must divide ``impulse_max_ns``.
        body: Robot body pushed.
        seed: Reset seed of every episode.
        verify: Run the extra half-limit episode of the monotonicity check.
        criterion: ``"walk"`` (no fall and ≥ 90 % of the planned distance) or
            ``"survive"`` (no fall).
    """

    base_scenario: Any = "flat_walk"
    step_index: int = 2
    phases: tuple[float, ...] = PHASES
    directions_deg: tuple[float, ...] = DIRECTIONS_DEG
    duration_s: float = 0.1
    impulse_max_ns: float = 80.0
    resolution_ns: float = 2.5
    body: str = "waist"
    seed: int = 0
    verify: bool = True
    criterion: str = "walk"

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ConfigError(
                f"criterion must be one of {list(CRITERIA)}, got {self.criterion!r}",
                key="criterion",
            )
        if not self.phases:
            raise ConfigError("phases: at least one phase is needed", key="phases")
        for p in self.phases:
            if not (isinstance(p, (int, float)) and 0.0 <= float(p) < 1.0):
                raise ConfigError(
                    f"phases: {p!r} is not in [0, 1) (a fraction of the step)",
                    key="phases",
                )
        if not self.directions_deg:
            raise ConfigError(
                "directions_deg: at least one direction is needed",
                key="directions_deg",
            )
        for d in self.directions_deg:
            if not (isinstance(d, (int, float)) and math.isfinite(float(d))):
                raise ConfigError(
                    f"directions_deg: {d!r} is not a finite angle in degrees",
                    key="directions_deg",
                )
        if isinstance(self.step_index, bool) or not isinstance(self.step_index, int):
            raise ConfigError(
                f"step_index must be an integer >= 0, got {self.step_index!r}",
                key="step_index",
            )
        if self.step_index < 0:
            raise ConfigError(
                f"step_index must be an integer >= 0, got {self.step_index!r}",
                key="step_index",
            )
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ConfigError(
                f"duration_s must be > 0 [s], got {self.duration_s!r}",
                key="duration_s",
            )
        _grid_size(self.impulse_max_ns, self.resolution_ns)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}", key="seed")


@dataclass
class BisectResult:
    """Outcome of :func:`bisect_limit` (impulses in N·s).

    Attributes:
        limit_ns: Largest impulse found survived (0 if every push tested failed).
        censored: ``limit_ns`` is the top of the range: the true limit may be larger.
        evaluations: ``[(impulse_ns, survived), ...]`` in the order they were run.
        monotone: ``False`` when the check episode below ``limit_ns`` failed.
        check_ns: Impulse of the check episode (``None``: no check run).
        conservative_limit_ns: Bisection result below a failed check (else ``limit_ns``).
    """

    limit_ns: float
    censored: bool
    evaluations: list[tuple[float, bool]] = field(default_factory=list)
    monotone: bool = True
    check_ns: float | None = None
    conservative_limit_ns: float = 0.0


def _grid_size(impulse_max_ns: float, resolution_ns: float) -> int:
    if not (isinstance(resolution_ns, (int, float)) and math.isfinite(resolution_ns)):
        raise ConfigError(
            f"resolution_ns must be a finite number > 0 [N·s], got {resolution_ns!r}",
            key="resolution_ns",
        )
    if resolution_ns <= 0:
        raise ConfigError(
            f"resolution_ns must be > 0 [N·s], got {resolution_ns!r}",
            key="resolution_ns",
        )
    if not (isinstance(impulse_max_ns, (int, float)) and math.isfinite(impulse_max_ns)):
        raise ConfigError(
            f"impulse_max_ns must be a finite number [N·s], got {impulse_max_ns!r}",
            key="impulse_max_ns",
        )
    n = impulse_max_ns / resolution_ns
    if impulse_max_ns <= 0 or abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ConfigError(
            f"impulse_max_ns ({impulse_max_ns!r}) must be a positive multiple of "
            f"resolution_ns ({resolution_ns!r})",
            key="impulse_max_ns",
        )
    return int(round(n))


def bisect_steps(
    impulse_max_ns: float, resolution_ns: float, *, verify: bool = True
) -> Generator[float, bool, BisectResult]:
    """:func:`bisect_limit` as a generator: yields each impulse to run and is sent whether
    it was survived; returns the :class:`BisectResult`. The push map drives many cells'
    searches at once this way (and replays recorded episodes on ``--resume``)."""
    n = _grid_size(impulse_max_ns, resolution_ns)
    seen: dict[int, bool] = {}
    order: list[tuple[float, bool]] = []

    def run(i: int) -> Generator[float, bool, bool]:
        if i not in seen:
            ok = bool((yield i * resolution_ns))
            seen[i] = ok
            order.append((i * resolution_ns, ok))
        return seen[i]

    def search(lo: int, hi: int) -> Generator[float, bool, int]:
        # invariant: lo survived (or is 0), hi failed (or is the untested top)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if (yield from run(mid)):
                lo = mid
            else:
                hi = mid
        return lo

    lo = yield from search(0, n)
    censored = False
    if lo == n - 1 and (yield from run(n)):
        lo, censored = n, True
    res = BisectResult(
        limit_ns=lo * resolution_ns, censored=censored, conservative_limit_ns=lo * resolution_ns
    )
    if verify and lo >= 2:
        check = lo // 2
        res.check_ns = check * resolution_ns
        if not (yield from run(check)):
            res.monotone = False
            res.conservative_limit_ns = (yield from search(0, check)) * resolution_ns
    res.evaluations = order
    return res


def bisect_limit(
    survives: Callable[[float], bool],
    impulse_max_ns: float,
    resolution_ns: float,
    *,
    verify: bool = True,
) -> BisectResult:
    """Largest impulse on the grid ``{0, r, 2r, …, impulse_max_ns}`` that ``survives``.

    The impulse 0 is assumed survived (the caller checks the unpushed walk once)
    and ``impulse_max_ns`` is assumed failed until the search reaches the grid
    point below it; then it is run, and a success gives a censored result.
    Survival is assumed monotone (see the module docstring); with ``verify`` one
    extra impulse at half the limit (rounded down to the grid) is run, and if it
    fails the result is flagged and ``conservative_limit_ns`` is searched below it.

    Args:
        survives: ``survives(impulse_ns) -> bool``; called at most once per impulse.
        impulse_max_ns: Top of the range [N·s].
        resolution_ns: Grid step [N·s]; must divide ``impulse_max_ns``.
        verify: Run the monotonicity check.

    Returns:
        A :class:`BisectResult`.

    Raises:
        ValueError: ``resolution_ns`` not > 0 or not a divisor of ``impulse_max_ns``.
    """
    steps = bisect_steps(impulse_max_ns, resolution_ns, verify=verify)
    try:
        impulse = next(steps)
        while True:
            impulse = steps.send(bool(survives(impulse)))
    except StopIteration as stop:
        return stop.value


# --------------------------------------------------------------------------- grids

#: The swing foot of a map and the step whose push onset gives it (the right foot swings
#: in the even steps: step 2 is the documented map's).
SWING_FOOT_STEP: dict[str, int] = {"right": 2, "left": 3}
#: Controller modes a grid may name, as policy specs.
GRID_MODES: dict[str, Any] = {
    "paper-faithful": "wbc",
    "footstep adjustment": {"footstep_adjustment": True},
}
#: Keys of a grid (``--grid PATH.yaml``); a key left out keeps the command line's value.
GRID_KEYS: tuple[str, ...] = (
    "directions", "phases", "swing_feet", "speeds_kmh", "resolution_ns", "impulse_max_ns",
    "modes",
)  # fmt: skip
#: Named grids of ``biped-gym pushmap --grid``: ``default`` is the documented map (the
#: command line's flags); ``fine`` is issue 18's big map: 16 directions × 8 phases × both
#: swing feet × 3 walking speeds (the paper's 1.44 km/h, 2.88 and 4.32 km/h on its 0.5 s
#: steps) bisected to 1 N·s, both controller modes.
GRIDS: dict[str, dict[str, Any]] = {
    "default": {},
    "fine": {
        "directions": 16,
        "phases": 8,
        "swing_feet": ["right", "left"],
        "speeds_kmh": [1.44, 2.88, 4.32],
        "resolution_ns": 1.0,
        "impulse_max_ns": 80.0,
        "modes": ["paper-faithful", "footstep adjustment"],
    },
}


@dataclass(frozen=True)
class PushGrid:
    """A push-map grid: one map per (walking speed, swing foot), each over ``directions_deg``
    × ``phases``, for each controller mode. ``None`` fields keep the command line's value
    (the walk's own speed, the ``--step`` foot, the given policies, ...)."""

    directions_deg: tuple[float, ...] | None = None
    phases: tuple[float, ...] | None = None
    swing_feet: tuple[str, ...] | None = None
    speeds_kmh: tuple[float, ...] | None = None
    resolution_ns: float | None = None
    impulse_max_ns: float | None = None
    modes: tuple[str, ...] | None = None


def _grid_values(key: str, value: Any, whole: float) -> tuple[float, ...]:
    """A count ``n`` (n evenly spaced values in [0, whole)) or a non-empty list of numbers."""
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ConfigError(f"grid.{key}: a count must be >= 1, got {value!r}", key=f"grid.{key}")
        return tuple(whole * i / value for i in range(value))
    if isinstance(value, (list, tuple)) and value and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        for v in value
    ):
        return tuple(float(v) for v in value)
    raise ConfigError(
        f"grid.{key}: expected a count (integer >= 1) or a list of numbers, got {value!r}",
        key=f"grid.{key}",
    )


def _grid_names(key: str, value: Any, allowed: Sequence[str]) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, (list, tuple)) and value):
        raise ConfigError(
            f"grid.{key}: expected a non-empty list of {list(allowed)}, got {value!r}",
            key=f"grid.{key}",
        )
    for v in value:
        if v not in allowed:
            raise ConfigError(
                f"grid.{key}: {v!r} is not one of {list(allowed)}", key=f"grid.{key}"
            )
    if len(set(value)) != len(value):
        raise ConfigError(f"grid.{key}: {list(value)} repeats a value", key=f"grid.{key}")
    return tuple(value)


def _grid_number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and value > 0
    ):
        raise ConfigError(
            f"grid.{key}: expected a number > 0 [N·s], got {value!r}", key=f"grid.{key}"
        )
    return float(value)


def load_grid(spec: str | os.PathLike[str] | Mapping[str, Any]) -> PushGrid:
    """The :class:`PushGrid` of a name of :data:`GRIDS`, a YAML file or a mapping.

    Keys (:data:`GRID_KEYS`): ``directions`` and ``phases`` (a count n: n evenly spaced
    directions from 0° or phases from 0, or a list), ``swing_feet`` (of ``right``,
    ``left``), ``speeds_kmh`` (the walk's commanded speeds), ``resolution_ns`` and
    ``impulse_max_ns`` (the bisection grid), ``modes`` (of :data:`GRID_MODES`).

    Raises:
        ConfigError: An unknown name or key (named, with the allowed ones) or a bad value
            (the key named ``grid.<key>``).
    """
    if isinstance(spec, Mapping):
        data, src = dict(spec), "grid"
    else:
        text = os.fspath(spec)
        if text in GRIDS:
            data, src = dict(GRIDS[text]), text
        elif text.endswith((".yaml", ".yml")):
            if not Path(text).is_file():
                raise ConfigError(f"--grid: no such file {text!r}", key="--grid")
            data, src = load_yaml(text), text
            if data is None:
                data = {}
            if not isinstance(data, Mapping):
                raise ConfigError(f"{text}: a grid file must hold a mapping", key="--grid")
            data = dict(data)
        else:
            raise ConfigError(
                f"--grid: {text!r} is neither a grid name {sorted(GRIDS)} nor a .yaml file",
                key="--grid",
            )
    for k in data:
        if k not in GRID_KEYS:
            raise ConfigError(
                f"{src}: unknown grid key {k!r}; allowed keys: {', '.join(GRID_KEYS)}",
                key=f"grid.{k}",
            )
    g: dict[str, Any] = {}
    if "directions" in data:
        g["directions_deg"] = _grid_values("directions", data["directions"], 360.0)
    if "phases" in data:
        g["phases"] = _grid_values("phases", data["phases"], 1.0)
    if "swing_feet" in data:
        g["swing_feet"] = _grid_names("swing_feet", data["swing_feet"], tuple(SWING_FOOT_STEP))
    if "speeds_kmh" in data:
        speeds = data["speeds_kmh"]
        if isinstance(speeds, (int, float)) and not isinstance(speeds, bool):
            speeds = [speeds]
        vals = _grid_values("speeds_kmh", speeds if isinstance(speeds, list) else [], 1.0)
        if any(v <= 0 for v in vals):
            raise ConfigError(
                f"grid.speeds_kmh: walking speeds must be > 0, got {list(vals)}",
                key="grid.speeds_kmh",
            )
        g["speeds_kmh"] = vals
    for k in ("resolution_ns", "impulse_max_ns"):
        if k in data:
            g[k] = _grid_number(k, data[k])
    if "modes" in data:
        g["modes"] = _grid_names("modes", data["modes"], tuple(GRID_MODES))
    return PushGrid(**g)


def grid_runs(
    grid: PushGrid, config: PushMapConfig, policies: Mapping[str, PolicySpec]
) -> list[tuple[str, PushMapConfig, dict[str, PolicySpec]]]:
    """The maps a grid asks for: ``(name, config, policies)`` per (speed, swing foot), the
    name ``""`` when the grid has one speed and one foot (the map goes to the report folder
    itself), else ``"<speed>kmh_<foot>"`` (a sub-folder). Every config is checked here."""
    feet = grid.swing_feet
    if feet is None:  # the --step foot
        feet = (next((f for f, k in SWING_FOOT_STEP.items() if k % 2 == config.step_index % 2)),)
    speeds: tuple[float | None, ...] = grid.speeds_kmh or (None,)
    pols = dict(policies) if grid.modes is None else {m: GRID_MODES[m] for m in grid.modes}
    base = base_scenario_mapping(config.base_scenario)
    runs = []
    for v in speeds:
        scen = copy.deepcopy(base)
        if v is not None:
            cmd = dict(scen.get("command") or {})
            cmd.pop("speed_mps", None)
            cmd["speed_kmh"] = float(v)
            scen["command"] = cmd
            scen["name"] = f"{base.get('name', 'walk')}@{v:g}kmh"
        for foot in feet:
            step = config.step_index
            if grid.swing_feet is not None:  # the foot's step nearest the --step one
                step = SWING_FOOT_STEP[foot] + 2 * max(0, (config.step_index - 2) // 2)
            cfg = dataclasses.replace(
                config,
                base_scenario=scen if v is not None else config.base_scenario,
                step_index=step,
                directions_deg=grid.directions_deg or config.directions_deg,
                phases=grid.phases or config.phases,
                resolution_ns=grid.resolution_ns or config.resolution_ns,
                impulse_max_ns=grid.impulse_max_ns or config.impulse_max_ns,
            )
            _checked(pols, cfg, 1)
            parts = ([f"{v:g}kmh"] if v is not None else []) + [foot]
            one = len(speeds) == 1 and len(feet) == 1
            runs.append(("" if one else "_".join(parts), cfg, pols))
    return runs


# --------------------------------------------------------------------------- scenarios


def base_scenario_mapping(base: Any = "flat_walk") -> dict[str, Any]:
    """The walk as a plain mapping: a scenario name, YAML path or mapping (copied)."""
    if isinstance(base, Mapping):
        return copy.deepcopy(dict(base))
    if isinstance(base, (str, os.PathLike)):
        text = os.fspath(base)
        path = Path(text)
        if not text.endswith((".yaml", ".yml")):
            load_scenario(text)  # raises a ValueError listing valid names
            path = scenario_dir() / f"{text}.yaml"
        data = load_yaml(path) or {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: a scenario file must hold a mapping")
        data = dict(data)
        data.setdefault("name", path.stem)
        return data
    raise ConfigError(
        f"base_scenario must be a scenario name, YAML path or mapping, got {type(base).__name__}",
        key="base_scenario",
    )


def push_onset_s(base: Mapping[str, Any], step_index: int, phase: float) -> float:
    """Push start ``0.4 s + (step_index + phase) · T`` [s] for the walk ``base``.

    Raises:
        ValueError: The step is not part of the walk (``step_index >= n_steps``) or
            the walk's command is random.
    """
    inst = load_scenario(base)
    if inst.is_random:
        raise ConfigError(
            "base_scenario: the walk must be fixed (no uniform/choice draws)",
            key="base_scenario",
        )
    cmd = inst.sample(None).command
    if step_index >= cmd.n_steps:
        raise ConfigError(
            f"step_index {step_index} is not a step of the walk; allowed: 0..{cmd.n_steps - 1}",
            key="step_index",
        )
    return INITIAL_STAND_S + (step_index + float(phase)) * cmd.step_period_s


def push_force(direction_deg: float, impulse_ns: float, duration_s: float) -> list[float]:
    """World-frame force ``J/T · (cos θ, sin θ, 0)`` [N] for an impulse ``J`` [N·s]."""
    mag = float(impulse_ns) / float(duration_s)
    th = math.radians(float(direction_deg))
    fx, fy = mag * math.cos(th), mag * math.sin(th)
    # exact zeros on the axes (cos 90° = 6e-17)
    return [
        0.0 if abs(fx) < 1e-9 * max(mag, 1.0) else fx,
        0.0 if abs(fy) < 1e-9 * max(mag, 1.0) else fy,
        0.0,
    ]


def push_scenario(
    base: Mapping[str, Any],
    direction_deg: float,
    impulse_ns: float,
    onset_s: float,
    duration_s: float = 0.1,
    body: str = "waist",
) -> dict[str, Any]:
    """The walk ``base`` with its pushes replaced by one horizontal push.

    Args:
        base: Scenario mapping (:func:`base_scenario_mapping`).
        direction_deg: θ [deg], 0 = forward, 90 = left.
        impulse_ns: ``|F| · duration_s`` [N·s]; 0 gives the unpushed walk.
        onset_s: Push start [s].
        duration_s: Push duration [s].
        body: Body pushed.
    """
    if not (math.isfinite(impulse_ns) and impulse_ns >= 0):
        raise ConfigError(f"impulse_ns must be >= 0 [N·s], got {impulse_ns!r}", key="impulse_ns")
    scen = copy.deepcopy(dict(base))
    label = scen.get("name", "walk")
    if impulse_ns > 0:
        scen["push"] = [
            {
                "t_s": float(onset_s),
                "duration_s": float(duration_s),
                "force_n": push_force(direction_deg, impulse_ns, duration_s),
                "body": body,
            }
        ]
        scen["name"] = f"{label}+push{direction_deg:g}deg_{impulse_ns:g}Ns@{onset_s:g}s"
    else:
        scen["push"] = []
    return scen


def cell_scenario(
    direction_deg: float, impulse_ns: float, phase: float, step_index: int = 2,
    base: Any = "flat_walk",
) -> dict[str, Any]:  # fmt: skip
    """One cell of the default map as a scenario: the walk ``base`` pushed (0.1 s, waist)
    at ``phase`` of step ``step_index`` (:func:`push_onset_s`)."""
    walk = base_scenario_mapping(base)
    return push_scenario(walk, direction_deg, impulse_ns, push_onset_s(walk, step_index, phase))


# --------------------------------------------------------------------------- running


#: The tools' policy-from-spec helper under its push-map name (a mapping is a config).
policy_from_spec = make_policy


def _episode(
    policy: Any, scenario: Mapping[str, Any], seed: int, criterion: str = "walk"
) -> dict[str, Any]:
    row = evaluate(policy, scenario, episodes=1, seed=seed)[0]
    ok = episode_success(row) if criterion == "walk" else bool(row.get("survived"))
    return {
        "success": ok,
        "survived": bool(row.get("survived")),
        "fall_reason": row.get("fall_reason"),
        "sim_time_s": float(row.get("sim_time_s", math.nan)),
        "distance_m": float(row.get("distance_m", math.nan)),
        "feet_distance_m": walked_distance(row),
        "robot_mass_kg": float(row.get("robot_mass_kg", math.nan)),
        "wall_s": float(row.get("wall_s", math.nan)),
    }


#: A map episode's key in ``episodes.jsonl``: (map label, direction [deg], phase, impulse
#: [N·s]); the unpushed walk has direction and phase ``None``.
EpisodeKey = tuple[str, float | None, float | None, float]
#: The keys a logged episode carries beside :func:`_episode`'s record.
_KEY_FIELDS = ("map", "direction_deg", "phase")

_Job = tuple[str, PolicySpec, Mapping[str, Any], float | None, float | None, float, PushMapConfig]


def episode_key(rec: Mapping[str, Any]) -> EpisodeKey:
    """The key of a logged map episode (see :data:`EpisodeKey`)."""
    d, ph = rec.get("direction_deg"), rec.get("phase")
    return (
        str(rec["map"]),
        None if d is None else float(d),
        None if ph is None else float(ph),
        float(rec["impulse_ns"]),
    )


def _job_key(job: _Job) -> EpisodeKey:
    label, _, _, d, ph, impulse, _ = job
    return (label, d, ph, float(impulse))


def _episode_job(job: _Job) -> dict[str, Any]:
    """One episode of a map (in a worker process): the walk pushed with ``impulse`` in cell
    (direction, phase), or unpushed (direction ``None``); its record with its key."""
    label, spec, base, direction, phase, impulse, cfg = job
    if direction is None or phase is None:
        scen = push_scenario(base, 0.0, 0.0, 0.0)
    else:
        onset = push_onset_s(base, cfg.step_index, phase)
        scen = push_scenario(base, direction, impulse, onset, cfg.duration_s, cfg.body)
    ep = _episode(cached_policy(spec), scen, cfg.seed, cfg.criterion)
    return {"map": label, "direction_deg": direction, "phase": phase, **ep,
            "impulse_ns": float(impulse)}  # fmt: skip


def _plain(rec: Mapping[str, Any]) -> dict[str, Any]:
    """A logged record as the map stores it (without its key fields)."""
    return {k: v for k, v in rec.items() if k not in _KEY_FIELDS}


class _Cell:
    """One (direction, phase) cell's bisection, driven one episode at a time."""

    def __init__(self, label: str, spec: PolicySpec, base: Mapping[str, Any], direction: float,
                 phase: float, cfg: PushMapConfig) -> None:  # fmt: skip
        self.label, self.spec, self.base, self.cfg = label, spec, base, cfg
        self.direction, self.phase = direction, phase
        self.onset = push_onset_s(base, cfg.step_index, phase)
        self.steps = bisect_steps(cfg.impulse_max_ns, cfg.resolution_ns, verify=cfg.verify)
        self.episodes: list[dict[str, Any]] = []
        self.result: BisectResult | None = None
        self.pending: float | None = next(self.steps)  # bisection always runs one at least

    def job(self) -> _Job:
        assert self.pending is not None
        return (self.label, self.spec, self.base, self.direction, self.phase, self.pending,
                self.cfg)  # fmt: skip

    def feed(self, ep: dict[str, Any]) -> None:
        """The pending episode's record: on to the next impulse, or the result."""
        self.episodes.append(ep)
        try:
            self.pending = self.steps.send(bool(ep["success"]))
        except StopIteration as stop:
            self.result, self.pending = stop.value, None

    def record(self) -> dict[str, Any]:
        res, cfg = self.result, self.cfg
        assert res is not None
        eps = self.episodes
        mass = next((e["robot_mass_kg"] for e in eps if math.isfinite(e["robot_mass_kg"])), None)
        return {
            "direction_deg": float(self.direction),
            "phase": float(self.phase),
            "onset_s": self.onset,
            "limit_ns": res.limit_ns,
            "censored": res.censored,
            "force_n": res.limit_ns / cfg.duration_s,
            "delta_v_mps": (res.limit_ns / mass) if mass else None,
            "monotone": res.monotone,
            "check_ns": res.check_ns,
            "conservative_limit_ns": res.conservative_limit_ns,
            "episodes": eps,
            "wall_s": sum(float(e["wall_s"]) for e in eps),  # its episodes' (so resume keeps it)
        }


def _checked(
    policies: Mapping[str, PolicySpec], config: PushMapConfig | None, workers: int
) -> tuple[PushMapConfig, dict[str, Any]]:
    """The config and base walk, every input checked (before any episode)."""
    cfg = config or PushMapConfig()
    if not policies:
        raise ConfigError("policies: at least one {label: spec} is needed", key="policies")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}", key="workers")
    base = base_scenario_mapping(cfg.base_scenario)
    for ph in cfg.phases:
        push_onset_s(base, cfg.step_index, ph)
    return cfg, base


def run_push_maps(
    policies: Mapping[str, PolicySpec],
    config: PushMapConfig | None = None,
    *,
    workers: int = 2,
    progress: bool = True,
    done: Mapping[EpisodeKey, Mapping[str, Any]] | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, dict[str, Any]]:
    """Push-recovery maps of several policies, their episodes sharing one process pool.

    The cells' bisections advance together, one episode per active cell a round, so each
    finished episode reaches ``on_episode`` (in this process) at once; an episode found in
    ``done`` (keyed by :func:`episode_key`) is replayed instead of run, so a resumed map
    is the one an uninterrupted run gives.

    Args:
        policies: ``{label: spec}``, e.g. ``{"paper-faithful": "wbc",
            "footstep adjustment": {"footstep_adjustment": True}}``. A spec that is
            an object (not a string or mapping) forces ``workers = 1``.
        config: What to measure (:class:`PushMapConfig`).
        workers: Worker processes (≥ 1); the result does not depend on it.
        progress: Show a tqdm bar over cells.
        done: Recorded episodes to replay (``--resume``).
        on_episode: Called with each episode run (its record and key fields).
        backend: ``"process"`` or ``"ray"`` (see :func:`~biped_gym.tools.parallel.parallel_map`;
            the result does not depend on it); an object spec runs in this process.
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).

    Returns:
        ``{label: map}`` with each map a JSON-ready dict: ``policy``, ``config``,
        ``unpushed`` (the J = 0 episode), ``cells`` (one per direction × phase, sorted
        by direction then phase: ``limit_ns``, ``censored``, ``force_n``,
        ``delta_v_mps``, ``monotone``, ``conservative_limit_ns``, ``episodes``...),
        ``min_over_phases_ns`` (``{direction: limit}``), ``n_episodes`` and ``wall_s``.

    Raises:
        ValueError: Empty ``policies``, bad ``workers``, ``backend`` or ``address``, or an
            invalid configuration.
    """
    cfg, base = _checked(policies, config, workers)
    check_backend(backend, address)
    t_start = time.perf_counter()
    done = done or {}
    picklable = all(isinstance(s, (str, os.PathLike, Mapping)) for s in policies.values())
    n_proc = workers if picklable else 1
    pool = backend if picklable else "process"

    def run_all(jobs: list[_Job], n: int, bk: str = pool) -> list[dict[str, Any]]:
        todo = [j for j in jobs if _job_key(j) not in done]
        new = parallel_map(_episode_job, todo, workers=n, on_result=on_episode, backend=bk,
                           address=address if bk == "ray" else None)  # fmt: skip
        got = {_job_key(j): r for j, r in zip(todo, new, strict=True)}
        return [_plain(done.get(_job_key(j)) or got[_job_key(j)]) for j in jobs]

    if pool == "ray":  # connect before the first episode: an unreachable cluster fails now
        start_backend("ray", n_proc, address)
    # The unpushed walk, once per policy, in this process (which builds each policy once;
    # the forked workers inherit them).
    first = run_all([(lb, sp, base, None, None, 0.0, cfg) for lb, sp in policies.items()], 1,
                    "process")  # fmt: skip
    unpushed = {lb: {k: v for k, v in ep.items() if k != "impulse_ns"}
                for lb, ep in zip(policies, first, strict=True)}  # fmt: skip
    cells = [
        _Cell(label, spec, base, float(d), float(ph), cfg)
        for label, spec in policies.items()
        if unpushed[label]["success"]
        for d in cfg.directions_deg
        for ph in cfg.phases
    ]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(cells), desc="push-map cells", unit="cell")
    try:
        while active := [c for c in cells if c.pending is not None]:
            for c, ep in zip(active, run_all([c.job() for c in active], n_proc), strict=True):
                c.feed(ep)
                if bar is not None and c.pending is None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_start
    version = code_version()
    out: dict[str, dict[str, Any]] = {}
    for label, spec in policies.items():
        recs = sorted(
            (c.record() for c in cells if c.label == label),
            key=lambda c: (c["direction_deg"], c["phase"]),
        )
        mins: dict[str, float | None] = {}
        for d in cfg.directions_deg:
            vals = [c["limit_ns"] for c in recs if c["direction_deg"] == float(d)]
            mins[f"{float(d):g}"] = min(vals) if vals else None
        out[label] = {
            "policy": policy_spec_label(spec),
            "config": _config_dict(cfg),
            "unpushed": unpushed[label],
            "cells": recs,
            "min_over_phases_ns": mins,
            "n_episodes": 1 + sum(len(c["episodes"]) for c in recs),
            "wall_s": wall,
            "workers": n_proc,
            "code": version,
        }
    return out


def push_maps_to_folder(
    policies: Mapping[str, PolicySpec],
    config: PushMapConfig | None = None,
    out: str | os.PathLike = "reports/push_map",
    *,
    workers: int = 2,
    progress: bool = True,
    plot_path: str | os.PathLike | None = None,
    overwrite: bool = False,
    resume: bool = False,
    stream: Any = None,
    backend: str = "process",
    address: str | None = None,
) -> tuple[dict[str, dict[str, Any]], dict[str, Path]]:
    """:func:`run_push_maps` + :func:`write_push_map` into the report folder ``out``, never
    losing a finished episode: each is appended to ``out/episodes.jsonl`` as it finishes
    (kept on Ctrl-C or a crash); ``resume`` replays them (same policies and config only),
    ``overwrite`` replaces an earlier report; without either an earlier one is refused.
    Everything is checked before the first episode. ``backend``/``address``: see
    :func:`run_push_maps`. Returns ``(maps, paths)``."""
    import sys

    from biped_gym.tools.outputs import EPISODES_FILE, EpisodeLog, check_out_dir, check_resume
    from biped_gym.tools.results import jsonable

    stream = stream or sys.stdout
    outp = check_out_dir(out, overwrite=overwrite, resume=resume)
    cfg, _ = _checked(policies, config, workers)
    check_backend(backend, address)
    run = {"policies": {lb: policy_spec_label(sp) for lb, sp in policies.items()},
           "config": _config_dict(cfg)}  # fmt: skip
    kept = check_resume(outp, jsonable(run), resume)
    if kept:
        print(f"resuming: {len(kept)} finished episodes kept", file=stream)
    n_done = [len(kept)]
    with EpisodeLog(outp / EPISODES_FILE) as log:

        def on_episode(rec: dict[str, Any]) -> None:
            log.append(jsonable(rec, keep_nonfinite=True))
            n_done[0] += 1

        try:
            maps = run_push_maps(policies, cfg, workers=workers, progress=progress,
                                 done={episode_key(r): r for r in kept},
                                 on_episode=on_episode, backend=backend,
                                 address=address)  # fmt: skip
        except KeyboardInterrupt:
            print(f"interrupted: {n_done[0]} finished episodes kept in {log.path}; "
                  "run again with --resume to finish the rest", file=stream)  # fmt: skip
            raise
    return maps, write_push_map(maps, outp, plot_path=plot_path)


def run_push_map(
    policy: PolicySpec = "wbc",
    config: PushMapConfig | None = None,
    *,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """The push-recovery map of one policy (see :func:`run_push_maps`)."""
    return run_push_maps({"policy": policy}, config, workers=workers, progress=progress)["policy"]


def _config_dict(cfg: PushMapConfig) -> dict[str, Any]:
    d = asdict(cfg)
    if not isinstance(cfg.base_scenario, (str, os.PathLike)):
        d["base_scenario"] = str(base_scenario_mapping(cfg.base_scenario).get("name", "custom"))
    else:
        d["base_scenario"] = os.fspath(cfg.base_scenario)
    d["phases"] = list(cfg.phases)
    d["directions_deg"] = list(cfg.directions_deg)
    return d


__all__ = [
    "cell_scenario",
    "DIRECTION_NAMES",
    "CSV_COLUMNS",
    "format_push_map_table",
    "write_push_map",
    "policy_spec_label",
    "DIRECTIONS_DEG",
    "GRIDS",
    "GRID_KEYS",
    "GRID_MODES",
    "PHASES",
    "PushGrid",
    "SWING_FOOT_STEP",
    "grid_runs",
    "load_grid",
    "BisectResult",
    "PushMapConfig",
    "base_scenario_mapping",
    "bisect_limit",
    "policy_from_spec",
    "push_force",
    "push_onset_s",
    "push_scenario",
    "bisect_steps",
    "episode_key",
    "push_maps_to_folder",
    "run_push_map",
    "run_push_maps",
]
