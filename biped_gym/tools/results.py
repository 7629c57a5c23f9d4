"""Result files of an evaluation: rows as JSON and CSV, numpy values made plain."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.tools.outputs import atomic_write_text

#: Keys of a row that are not episode metrics of the env.
ROW_META_KEYS: tuple[str, ...] = (
    "scenario",
    "policy",
    "episode",
    "seed",
    "n_steps",
    "sim_time_s",
    "wall_s",
    "return",
)


def jsonable(value: Any, keep_nonfinite: bool = False) -> Any:
    """Convert numpy scalars/arrays (recursively) to plain Python for JSON; NaN and inf
    become ``None`` unless ``keep_nonfinite`` (the episode log keeps them, to resume)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, keep_nonfinite) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, keep_nonfinite) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), keep_nonfinite)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if keep_nonfinite or math.isfinite(f) else None
    return value


_jsonable = jsonable  # the name the tools used before


def _flat_scalars(row: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        if k in ("trace", "diagnostics"):
            continue
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flat_scalars(v, prefix=f"{key}."))
        elif isinstance(v, (list, tuple, np.ndarray)):
            out[key] = json.dumps(jsonable(v))
        else:
            out[key] = jsonable(v)
    return out


def rows_for_json(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows without traces/diagnostics, converted to plain JSON types (NaN -> null)."""
    return [
        jsonable({k: v for k, v in r.items() if k not in ("trace", "diagnostics")}) for r in rows
    ]


def write_results(rows: Sequence[Mapping[str, Any]], out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``results.json`` and ``results.csv`` (one line per episode) to ``out_dir``.

    Nested metrics are flattened with dotted names in the CSV; lists (e.g.
    ``pushes``) are stored as JSON text. Returns ``{"json": path, "csv": path}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jpath = out / "results.json"
    atomic_write_text(jpath, json.dumps(rows_for_json(rows), indent=2))
    flat = [_flat_scalars(r) for r in rows]
    cols: list[str] = []
    for key in ROW_META_KEYS:
        if any(key in f for f in flat):
            cols.append(key)
    for f in flat:
        for k in f:
            if k not in cols:
                cols.append(k)
    cpath = out / "results.csv"
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for f in flat:
        w.writerow({k: ("" if f.get(k) is None else f.get(k)) for k in cols})
    atomic_write_text(cpath, buf.getvalue())
    return {"json": jpath, "csv": cpath}


def table_lines(
    head: Sequence[str], body: Sequence[Sequence[str]], markdown: bool = False
) -> list[str]:
    """A table's lines: Markdown (``| a | b |``), or plain text in columns two spaces apart
    under a ``---`` rule."""
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        return lines + ["| " + " | ".join(r) + " |" for r in body]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    return lines + ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in body]


__all__ = ["ROW_META_KEYS", "jsonable", "rows_for_json", "table_lines", "write_results"]
