"""The paper's experiments (Sun et al., Sensors 2020, §2.2 and §4) as data.

The experiment table is ``biped_gym/configs/experiments.yaml`` (package data): each row
names the scenario runs it needs, the paper's claim, the pass/fail criterion and the
measure (:data:`biped_gym.tools.experiment_measures.MEASURES`) that turns the per-episode
rows of :func:`biped_gym.tools.evaluate.evaluate` (with traces) into our measured figure
and a verdict in the paper's own terms. :func:`load_experiments` reads and validates it;
:func:`run_experiments` runs the needed episodes (in parallel, one env and one policy per
worker process) and :func:`format_table` prints the result table.

A fail is a valid outcome: the verdicts are computed from the measurements
only, never adjusted to match the paper.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any


from biped_gym.errors import ConfigError
from biped_gym.safe_yaml import load_yaml
from biped_gym.tools.experiment_measures import (
    CRITERION_FIELDS,
    FIG3_R_VALUES,
    FRICTION_SCENARIOS,
    MEASURES,
    PUSH_WINDOW_AFTER_S,
    SEED_FRACTION,
    WALK_FRACTION,
    ZMP_SETTLE_FRACTION,
    Outcome,
    Rows,
    com_error,
    fig3_simulation,
    footholds,
    settle_time,
)
from biped_gym.tools.experiment_report import (
    README_BEGIN,
    README_END,
    TABLE_HEAD,
    format_table,
    results_markdown,
    verdict,
    write_readme_table,
)
from biped_gym.tools.parallel import check_backend, parallel_map
from biped_gym.tools.policy_spec import make_policy
from biped_gym.tools.rollout import evaluate, scenario_label

#: The experiment table shipped as package data.
EXPERIMENTS_FILE: Path = Path(str(resources.files("biped_gym") / "configs" / "experiments.yaml"))


@dataclass(frozen=True)
class Run:
    """Episodes of one scenario that an experiment needs.

    Attributes:
        scenario: Scenario name (see ``scenario_dir()``), path or mapping.
        seeds: Reset seeds, one episode each.
    """

    scenario: Any
    seeds: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class Experiment:
    """One row of the paper's experiment table.

    Attributes:
        name: Short identifier.
        claim: The paper's claim, in its words and units.
        criterion: The pass/fail rule applied to our measurement.
        runs: Scenario runs needed (empty for the MPC-only simulation).
        measure: ``measure(rows_by_scenario) -> Outcome``; ``rows_by_scenario`` maps
            a scenario label to its rows, each with a ``"trace"``.
        figure: Paper figure it reproduces (``""`` if none).
    """

    name: str
    claim: str
    criterion: str
    runs: tuple[Run, ...]
    measure: Callable[[Rows], Outcome]
    figure: str = ""


# --------------------------------------------------------------------------- the table

_ENTRY_KEYS = ("name", "claim", "criterion", "runs", "measure", "measure_args", "figure")
_REQUIRED = ("name", "claim", "criterion", "runs", "measure")


def _seeds(value: Any, seed_sets: Mapping[str, tuple[int, ...]], key: str) -> tuple[int, ...]:
    if isinstance(value, str):
        if value not in seed_sets:
            raise ConfigError(
                f"{key}: unknown seed set {value!r}; allowed: {', '.join(seed_sets)} "
                "or a list of integers >= 0",
                key=key,
            )
        return seed_sets[value]
    if (
        not isinstance(value, list)
        or not value
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        raise ConfigError(
            f"{key}: expected a seed set name or a non-empty list of integers >= 0, "
            f"got {value!r}",
            key=key,
        )
    return tuple(value)


def _text(entry: Mapping[str, Any], k: str, key: str) -> str:
    v = entry[k]
    if not isinstance(v, str) or not v.strip():
        raise ConfigError(f"{key}.{k}: expected a non-empty string, got {v!r}", key=f"{key}.{k}")
    return v


def _experiment(entry: Any, i: int, seed_sets: Mapping[str, tuple[int, ...]]) -> Experiment:
    key = f"experiments[{i}]"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{key}: expected a mapping, got {entry!r}", key=key)
    for k in entry:
        if k not in _ENTRY_KEYS:
            raise ConfigError(
                f"{key}.{k}: unknown key; allowed keys: {', '.join(_ENTRY_KEYS)}", key=f"{key}.{k}"
            )
    for k in _REQUIRED:
        if k not in entry:
            raise ConfigError(f"{key}.{k}: required key is missing", key=f"{key}.{k}")
    name = _text(entry, "name", key)
    key = f"experiments[{i}] ({name})"
    claim = _text(entry, "claim", key)
    try:
        criterion = _text(entry, "criterion", key).format(**CRITERION_FIELDS)
    except (KeyError, ValueError, IndexError) as exc:
        raise ConfigError(
            f"{key}.criterion: bad format field {exc}; allowed: "
            + ", ".join("{" + f + "}" for f in CRITERION_FIELDS),
            key=f"{key}.criterion",
        ) from None
    runs_raw = entry["runs"]
    if not isinstance(runs_raw, list):
        raise ConfigError(f"{key}.runs: expected a list, got {runs_raw!r}", key=f"{key}.runs")
    runs = []
    for r_i, r in enumerate(runs_raw):
        rk = f"{key}.runs[{r_i}]"
        if not isinstance(r, Mapping) or "scenario" not in r or set(r) - {"scenario", "seeds"}:
            raise ConfigError(
                f"{rk}: expected {{scenario: NAME, seeds: SET}} (seeds optional), got {r!r}",
                key=rk,
            )
        if not isinstance(r["scenario"], str):
            raise ConfigError(f"{rk}.scenario: expected a scenario name", key=f"{rk}.scenario")
        runs.append(Run(r["scenario"], _seeds(r.get("seeds", "single"), seed_sets, f"{rk}.seeds")))
    m_name = entry["measure"]
    if m_name not in MEASURES:
        raise ConfigError(
            f"{key}.measure: unknown measure {m_name!r}; allowed: {', '.join(MEASURES)}",
            key=f"{key}.measure",
        )
    args = entry.get("measure_args") or {}
    factory = MEASURES[m_name]
    allowed = list(inspect.signature(factory).parameters)
    if not isinstance(args, Mapping) or set(args) - set(allowed):
        raise ConfigError(
            f"{key}.measure_args: {args!r}; allowed keys for {m_name!r}: {allowed or 'none'}",
            key=f"{key}.measure_args",
        )
    figure = entry.get("figure", "")
    if not isinstance(figure, str):
        raise ConfigError(f"{key}.figure: expected a string, got {figure!r}", key=f"{key}.figure")
    return Experiment(name, claim, criterion, tuple(runs), factory(**args), figure)


def load_experiments(path: str | os.PathLike | None = None) -> list[Experiment]:
    """The experiment table of ``path`` (default :data:`EXPERIMENTS_FILE`), validated.

    Raises:
        ConfigError: A missing or unknown key, a wrong type, an unknown measure or seed
            set; the message names the entry and the key.
    """
    src = Path(path) if path is not None else EXPERIMENTS_FILE
    try:
        data = load_yaml(src)
    except ConfigError as exc:
        raise ConfigError(f"experiment table {exc}") from None
    if not isinstance(data, Mapping) or set(data) != {"seed_sets", "experiments"}:
        raise ConfigError(
            f"{src.name}: expected a mapping with the keys seed_sets and experiments", key=""
        )
    sets_raw = data["seed_sets"]
    if not isinstance(sets_raw, Mapping):
        raise ConfigError(f"{src.name}: seed_sets must be a mapping", key="seed_sets")
    seed_sets: dict[str, tuple[int, ...]] = {}
    for k, v in sets_raw.items():
        seed_sets[str(k)] = _seeds(v, {}, f"seed_sets.{k}")
    entries = data["experiments"]
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{src.name}: experiments must be a non-empty list", key="experiments")
    exps = [_experiment(e, i, seed_sets) for i, e in enumerate(entries)]
    names = [e.name for e in exps]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{src.name}: experiment names must be unique, repeated: {dup}")
    return exps


def _walking_seeds() -> tuple[int, ...]:
    data = load_yaml(EXPERIMENTS_FILE)
    return tuple(int(s) for s in data["seed_sets"]["walking"])


#: Reset seeds of the walking experiments (the table's ``walking`` seed set).
SEEDS: tuple[int, ...] = _walking_seeds()


def default_experiments() -> list[Experiment]:
    """The paper's experiments (DESIGN §6) in the order of the paper's table."""
    return load_experiments()


def select_experiments(names: Sequence[str] | None) -> list[Experiment]:
    """Experiments whose name starts with one of ``names`` (all when ``None``/empty)."""
    exps = default_experiments()
    if not names:
        return exps
    out: list[Experiment] = []
    for n in names:
        hit = [e for e in exps if e.name.split()[0] == n or e.name.startswith(n)]
        if not hit:
            valid = ", ".join(sorted({e.name.split()[0] for e in exps}))
            raise ConfigError(f"unknown experiment {n!r}; valid: {valid}", key="experiments")
        out.extend(h for h in hit if h not in out)
    return out


# --------------------------------------------------------------------------- running


def _job(args: tuple[Any, Any, int, int | None]) -> tuple[str, dict[str, Any]]:
    policy, scenario, seed, max_steps = args
    row = evaluate(policy, scenario, episodes=1, seed=seed, record=True, max_steps=max_steps)[0]
    row["seed"] = seed
    return scenario_label(scenario), row


def _label_of(result: tuple[str, dict[str, Any]]) -> str:
    return result[0]


def run_jobs(
    jobs: Sequence[tuple[Any, int]],
    policy: Any = "wbc",
    *,
    workers: int = 2,
    progress: bool = True,
    max_steps: int | None = None,
    on_row: Callable[[str, dict[str, Any]], None] | None = None,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run (scenario, seed) episodes, in a process pool when ``workers > 1`` (or as Ray
    tasks with ``backend="ray"``, see :func:`~biped_gym.tools.parallel.parallel_map`);
    ``on_row(label, row)`` sees each episode as it finishes.

    Each worker builds its own env and policy from ``policy`` (which must then be a
    spec string such as ``"wbc"``, ``"zero"`` or a ``.zip`` path; a policy *object*
    is run in this process, whatever the backend). Results are deterministic per seed.

    Returns:
        ``{scenario label: [row, ...]}`` sorted by seed, each row with its trace.
    """
    args = [(policy, s, int(seed), max_steps) for s, seed in jobs]
    each = None if on_row is None else (lambda res: on_row(*res))
    check_backend(backend, address)
    picklable = isinstance(policy, (str, os.PathLike))
    # each worker builds its env and policy from the spec
    if (workers > 1 or backend == "ray") and picklable:
        results = parallel_map(
            _job,
            args,
            workers=workers,
            progress=progress,
            desc="episodes",
            unit="ep",
            postfix=_label_of,
            on_result=each,
            backend=backend,
            address=address,
        )
    else:
        pol = make_policy(policy)
        name = scenario_label(policy) if isinstance(policy, str) else type(pol).__name__

        def job(a: tuple[Any, Any, int, int | None]) -> tuple[str, dict[str, Any]]:
            label, row = _job((pol, a[1], a[2], a[3]))
            row["policy"] = name
            return label, row

        results = parallel_map(
            job, args, progress=progress, desc="episodes", unit="ep", postfix=_label_of,
            on_result=each,
        )  # fmt: skip
    out: dict[str, list[dict[str, Any]]] = {}
    for label, row in results:
        out.setdefault(label, []).append(row)
    for rows in out.values():
        rows.sort(key=lambda r: r["seed"])
        for i, r in enumerate(rows):
            r["episode"] = i
    return out


def jobs_for(experiments: Sequence[Experiment]) -> list[tuple[Any, int]]:
    """Unique (scenario, seed) episodes the experiments need, in first-use order."""
    seen: dict[tuple[str, int], tuple[Any, int]] = {}
    for e in experiments:
        for run in e.runs:
            for s in run.seeds:
                seen.setdefault((scenario_label(run.scenario), s), (run.scenario, s))
    return list(seen.values())


def run_experiments(
    experiments: Sequence[Experiment] | None = None,
    policy: Any = "wbc",
    *,
    workers: int = 2,
    progress: bool = True,
) -> tuple[list[tuple[Experiment, Outcome]], dict[str, list[dict[str, Any]]]]:
    """Run the experiments' episodes and measure each experiment.

    Returns:
        ``([(experiment, outcome), ...], rows_by_scenario)``.
    """
    exps = list(experiments) if experiments is not None else default_experiments()
    rows = run_jobs(jobs_for(exps), policy, workers=workers, progress=progress)
    return measure_all(exps, rows), rows


def measure_all(experiments: Sequence[Experiment], rows: Rows) -> list[tuple[Experiment, Outcome]]:
    """Apply each experiment's measure; an error becomes an unmeasured outcome."""
    out = []
    for e in experiments:
        try:
            oc = e.measure(rows)
        except Exception as exc:  # noqa: BLE001 - report, don't crash the table
            oc = Outcome(f"not measured: {type(exc).__name__}: {exc}", None)
        out.append((e, oc))
    return out


__all__ = [
    "EXPERIMENTS_FILE",
    "FIG3_R_VALUES",
    "FRICTION_SCENARIOS",
    "PUSH_WINDOW_AFTER_S",
    "README_BEGIN",
    "README_END",
    "TABLE_HEAD",
    "WALK_FRACTION",
    "ZMP_SETTLE_FRACTION",
    "Experiment",
    "Outcome",
    "Rows",
    "Run",
    "SEEDS",
    "SEED_FRACTION",
    "com_error",
    "default_experiments",
    "fig3_simulation",
    "footholds",
    "format_table",
    "jobs_for",
    "load_experiments",
    "measure_all",
    "results_markdown",
    "run_experiments",
    "run_jobs",
    "select_experiments",
    "settle_time",
    "verdict",
    "write_readme_table",
]
