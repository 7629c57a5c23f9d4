"""Output of the push-recovery map: the direction × phase table, JSON, CSV and the plot."""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from biped_gym.errors import ConfigError
from biped_gym.tools.outputs import atomic_write_text
from biped_gym.tools.results import jsonable, table_lines

#: Readable direction names for the table.
DIRECTION_NAMES: dict[float, str] = {
    0.0: "forward",
    45.0: "fwd-left",
    90.0: "left",
    135.0: "back-left",
    180.0: "backward",
    225.0: "back-right",
    270.0: "right",
    315.0: "fwd-right",
}


def _fmt_cell(cell: Mapping[str, Any] | None) -> str:
    if cell is None:
        return "—"
    txt = f"{cell['limit_ns']:g}"
    if cell.get("censored"):
        txt = "≥" + txt
    if not cell.get("monotone", True):
        txt += "*"
    return txt


def _cell(m: Mapping[str, Any], direction: float, phase: float) -> Mapping[str, Any] | None:
    for c in m["cells"]:
        if c["direction_deg"] == direction and c["phase"] == phase:
            return c
    return None


def _fmt_min(m: Mapping[str, Any], direction: float) -> str:
    cells = [c for c in m["cells"] if c["direction_deg"] == direction]
    if not cells:
        return "—"
    low = min(cells, key=lambda c: c["limit_ns"])
    return _fmt_cell(low)


def format_push_map_table(maps: Mapping[str, Mapping[str, Any]], markdown: bool = False) -> str:
    """Direction × phase → largest impulse survived [N·s], and the min over phases.

    Several maps are shown side by side (one group of columns each). ``≥`` marks a
    censored cell (the top of the searched range survived), ``*`` a cell whose
    monotonicity check failed; ``—`` a map whose unpushed walk already fails.
    """
    if not maps:
        raise ConfigError("maps: nothing to format")
    first = next(iter(maps.values()))
    cfg = first["config"]
    dirs = [float(d) for d in cfg["directions_deg"]]
    phases = [float(p) for p in cfg["phases"]]
    head = ["direction"]
    for label, m in maps.items():
        ph = [float(p) for p in m["config"]["phases"]]
        if ph != phases or [float(d) for d in m["config"]["directions_deg"]] != dirs:
            raise ConfigError(f"maps: {label!r} has other directions/phases than the first map")
        tag = f"{label}: " if len(maps) > 1 else ""
        head += [f"{tag}φ={100 * p:g} %" for p in phases] + [f"{tag}min"]
    body = []
    for d in dirs:
        row = [f"{d:g}° {DIRECTION_NAMES.get(d % 360.0, '')}".strip()]
        for m in maps.values():
            row += [_fmt_cell(_cell(m, d, p)) for p in phases] + [_fmt_min(m, d)]
        body.append(row)
    lines = table_lines(head, body, markdown)
    if markdown:
        return "\n".join(lines)
    lines.append(
        f"largest impulse survived [N·s] (0.1 s horizontal push on the waist, step "
        f"{cfg['step_index']}; grid {cfg['resolution_ns']:g} N·s in 0–{cfg['impulse_max_ns']:g}; "
        f"criterion {cfg.get('criterion', 'walk')}; ≥ censored, * monotonicity check failed)"
    )
    return "\n".join(lines)


#: Columns of the push-map CSV.
CSV_COLUMNS: tuple[str, ...] = (
    "map",
    "direction_deg",
    "phase",
    "onset_s",
    "limit_ns",
    "censored",
    "force_n",
    "delta_v_mps",
    "monotone",
    "check_ns",
    "conservative_limit_ns",
    "n_episodes",
    "wall_s",
)


def write_push_map(
    maps: Mapping[str, Mapping[str, Any]],
    out: str | os.PathLike,
    *,
    plot: bool = True,
    plot_path: str | os.PathLike | None = None,
) -> dict[str, Path]:
    """Write ``push_map.json``, ``push_map.csv``, ``push_map.md`` and ``push_map.png``.

    Args:
        maps: ``{label: map}`` from :func:`run_push_maps`.
        out: Report folder (created).
        plot: Also write the polar plot.
        plot_path: Where to write the plot (default ``out/push_map.png``).

    Returns:
        ``{"json", "csv", "md"[, "png"]: path}``.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": folder / "push_map.json",
        "csv": folder / "push_map.csv",
        "md": folder / "push_map.md",
    }
    atomic_write_text(paths["json"], json.dumps(jsonable(dict(maps)), indent=2, allow_nan=False))
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(CSV_COLUMNS)
    for label, m in maps.items():
        for c in m["cells"]:
            vals = {**c, "map": label, "n_episodes": len(c["episodes"])}
            w.writerow(["" if vals.get(k) is None else vals[k] for k in CSV_COLUMNS])
    atomic_write_text(paths["csv"], buf.getvalue())
    atomic_write_text(paths["md"], format_push_map_table(maps, markdown=True) + "\n")
    if plot:
        from biped_gym.tools.plots import plot_push_map

        paths["png"] = plot_push_map(maps, plot_path or folder / "push_map.png")
    return paths



__all__ = ["CSV_COLUMNS", "format_push_map_table", "write_push_map"]
