"""The experiment result table: plain text, Markdown, and the README's results block."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from biped_gym.errors import ConfigError
from biped_gym.tools.experiment_measures import Outcome
from biped_gym.tools.provenance import code_version_label

if TYPE_CHECKING:
    from biped_gym.tools.experiments import Experiment


def verdict(passed: bool | None) -> str:
    """``"PASS"``, ``"FAIL"`` or ``"n/a"``."""
    return "n/a" if passed is None else ("PASS" if passed else "FAIL")


#: Columns of the result table.
TABLE_HEAD: tuple[str, ...] = ("experiment", "paper's claim", "our measured figure", "pass/fail")


def _markdown_table(body: Sequence[Sequence[str]]) -> str:
    """A Markdown table of :data:`TABLE_HEAD` and ``body``; a ``|`` in a cell is escaped."""
    lines = ["| " + " | ".join(TABLE_HEAD) + " |", "|" + "---|" * len(TABLE_HEAD)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in body]
    return "\n".join(lines)


def format_table(results: Sequence[tuple[Experiment, Outcome]], markdown: bool = False) -> str:
    """The result table: experiment | paper's claim | our measured figure | pass/fail."""
    head = TABLE_HEAD
    body = [(e.name, e.claim, o.measured, verdict(o.passed)) for e, o in results]
    if markdown:
        return _markdown_table(body)
    import textwrap

    widths = (24, 44, 58, 9)
    sep = "+" + "+".join("-" * (w + 2) for w in widths) + "+"

    def fmt(cells: Sequence[str]) -> list[str]:
        wrapped = [textwrap.wrap(c, w) or [""] for c, w in zip(cells, widths, strict=True)]
        n = max(len(x) for x in wrapped)
        return [
            "| "
            + " | ".join(
                (wr[i] if i < len(wr) else "").ljust(w)
                for wr, w in zip(wrapped, widths, strict=True)
            )
            + " |"
            for i in range(n)
        ]

    lines = [sep, *fmt(head), sep.replace("-", "=")]
    for row in body:
        lines += fmt(row)
        lines.append(sep)
    n_pass = sum(1 for _, o in results if o.passed)
    lines.append(f"{n_pass}/{len(results)} experiments pass in the paper's terms")
    return "\n".join(lines)


#: Lines of the README between which :func:`write_readme_table` writes the results.
README_BEGIN = "<!-- results:begin -->"
README_END = "<!-- results:end -->"


def results_markdown(experiments: Sequence[Mapping[str, Any]], prov: Mapping[str, Any]) -> str:
    """The README's results block from a report's ``experiments.json`` and ``provenance.json``.

    Args:
        experiments: Rows with ``experiment``, ``claim``, ``measured``, ``verdict``.
        prov: :func:`biped_gym.tools.provenance.provenance` of the run.
    """
    body = [(e["experiment"], e["claim"], e["measured"], e["verdict"]) for e in experiments]
    lines = [_markdown_table(body)]
    n_pass = sum(1 for e in experiments if e["verdict"] == "PASS")
    pk = prov.get("packages", {})
    code = prov.get("code", {}) or {}
    commit = code_version_label(code, length=7, unknown="unknown")
    lines += [
        "",
        f"{n_pass}/{len(experiments)} pass. Measured at commit {commit} with mujoco "
        f"{pk.get('mujoco')}, pin {pk.get('pin')}, numpy {pk.get('numpy')}, daqp {pk.get('daqp')}, "
        f"Python {prov.get('python')}.",
    ]
    return "\n".join(lines)


def write_readme_table(report: str | os.PathLike, readme: str | os.PathLike) -> str:
    """Replace the README's results block with the one of the report folder ``report``.

    Returns:
        The new block. Raises ``ValueError`` if the markers or the report files are missing.
    """
    rep = Path(report)
    try:
        exps = json.loads((rep / "experiments.json").read_text(encoding="utf-8"))
        prov = json.loads((rep / "provenance.json").read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(
            f"report folder {rep}: {exc.filename} is missing (run the main job)", key="report"
        ) from exc
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        raise ConfigError(f"{path}: no {README_BEGIN} ... {README_END} block")
    block = results_markdown(exps, prov)
    new = text[: i + len(README_BEGIN)] + "\n" + block + "\n" + text[j:]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(new, encoding="utf-8")
    os.replace(tmp, path)
    return block


__all__ = [
    "README_BEGIN",
    "README_END",
    "TABLE_HEAD",
    "format_table",
    "results_markdown",
    "verdict",
    "write_readme_table",
]
