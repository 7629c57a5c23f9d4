"""The paper's experiments under the locked versions: every verdict as committed.

``tests/data/paper_verdicts.json`` is the expected table (experiment -> PASS/FAIL).
The full set is the main job (``python scripts/evaluate_baseline.py``, about 5 min
on 2 cores); a verdict that differs from the committed one fails, whichever way
it flips, so a new engine release or a controller change that moves a row is seen.
The README's results block must show the same verdicts.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from biped_gym.tools.experiments import (
    README_BEGIN,
    README_END,
    default_experiments,
    run_experiments,
    verdict,
)

ROOT = Path(__file__).resolve().parents[1]
EXPECTED: dict[str, str] = json.loads(
    (ROOT / "tests" / "data" / "paper_verdicts.json").read_text(encoding="utf-8")
)


def test_expected_table_names_every_experiment():
    assert list(EXPECTED) == [e.name for e in default_experiments()]
    assert set(EXPECTED.values()) <= {"PASS", "FAIL"}


def test_readme_block_shows_the_expected_verdicts():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    i, j = text.find(README_BEGIN), text.find(README_END)
    assert 0 <= i < j, "README has no results block"
    shown = {}
    for line in text[i:j].splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if len(cells) == 4 and cells[3] in ("PASS", "FAIL", "n/a"):
            shown[cells[0]] = cells[3]
    assert shown == EXPECTED, "README results block differs: run the main job, then readme-table"
    assert re.search(r"mujoco \d", text[i:j]), "the block names the engine version"


@pytest.mark.slow
def test_paper_verdicts_as_committed():
    results, _ = run_experiments(workers=2, progress=False)
    got = {e.name: verdict(o.passed) for e, o in results}
    diff = {
        e.name: f"expected {EXPECTED.get(e.name)}, got {got[e.name]}: {o.measured}"
        for e, o in results
        if got[e.name] != EXPECTED.get(e.name)
    }
    assert not diff, "verdicts differ from tests/data/paper_verdicts.json:\n" + "\n".join(
        f"- {k}: {v}" for k, v in diff.items()
    )
