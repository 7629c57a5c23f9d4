"""Every ```python block of README.md and docs/*.md runs (in the style of mink's test_docs).

Each block runs on its own, in a fresh namespace, from a temporary working directory, so a
block must hold its own imports and may not depend on files beside it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


def _blocks() -> list[tuple[str, str]]:
    out = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for m in _BLOCK.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append((f"{path.relative_to(ROOT)}:{line}", m.group(1)))
    return out


BLOCKS = _blocks()


def test_readme_has_python_blocks():
    names = [name for name, _ in BLOCKS if name.startswith("README.md")]
    assert len(names) >= 2, "README.md should show the env and WBCPolicy in Python"


def test_readme_results_markers():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.count("<!-- results:begin -->") == 1
    assert text.count("<!-- results:end -->") == 1
    assert text.index("<!-- results:begin -->") < text.index("<!-- results:end -->")


def test_doc_links_resolve():
    """Relative links of the docs point at files inside the repository."""
    link = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
    for path in DOCS:
        for target in link.findall(path.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            resolved = (path.parent / target).resolve()
            assert resolved.is_relative_to(ROOT), f"{path.name}: {target} leaves the repository"
            assert resolved.exists(), f"{path.name}: {target} does not exist"


@pytest.mark.parametrize(("name", "code"), BLOCKS, ids=[n for n, _ in BLOCKS])
def test_python_block_runs(name, code, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))  # headless rendering
    monkeypatch.chdir(tmp_path)
    exec(compile(code, name, "exec"), {"__name__": "__doc_block__"})


def test_yaml_scenario_blocks_validate():
    """The scenario YAML shown in the docs is a valid scenario."""
    import yaml

    from biped_gym.envs.scenario import validate_scenario

    yaml_block = re.compile(r"^```yaml[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)
    n = 0
    for path in DOCS:
        for m in yaml_block.finditer(path.read_text(encoding="utf-8")):
            validate_scenario(yaml.safe_load(m.group(1)))
            n += 1
    assert n >= 1
