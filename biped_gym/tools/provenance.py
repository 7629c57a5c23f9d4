"""Where a result came from: the source commit and the versions of the engine and solvers.

Every report folder records :func:`provenance` (``provenance.json``), so that a
measurement can be traced to the MuJoCo release and the commit that produced it.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

#: Distributions whose versions decide the numbers (engine, dynamics, solvers, RL).
TRACKED_PACKAGES: tuple[str, ...] = (
    "biped_gym",
    "mujoco",
    "pin",
    "numpy",
    "numba",
    "daqp",
    "piqp",
    "gymnasium",
    "stable-baselines3",
    "torch",
)


def package_versions(names: tuple[str, ...] = TRACKED_PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution (``None`` if it is not installed)."""
    out: dict[str, str | None] = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def code_version() -> dict[str, Any]:
    """``{"commit": str | None, "dirty": bool | None}`` of the biped_gym source.

    ``$BIPED_GYM_GIT_COMMIT`` names the commit of a copy without ``.git`` (e.g. a wheel).
    """
    env = os.environ.get("BIPED_GYM_GIT_COMMIT")
    if env:
        return {"commit": env, "dirty": None}
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit or None, "dirty": bool(status.strip()) if commit else None}


def code_version_label(
    version: dict[str, Any] | None = None,
    *,
    length: int | None = None,
    unknown: str | None = None,
) -> str | None:
    """The commit as one string, ``"<sha>+dirty"`` for uncommitted changes.

    Args:
        version: A :func:`code_version` (default: this source's).
        length: Keep this many characters of the commit (default: all).
        unknown: Text for a missing commit (default: return ``None``).
    """
    v = code_version() if version is None else version
    commit = v.get("commit")
    if not commit:
        if unknown is None:
            return None
        commit = unknown
    text = str(commit)[:length] if length else str(commit)
    return text + ("+dirty" if v.get("dirty") else "")


def provenance() -> dict[str, Any]:
    """Commit, Python and platform, and :data:`TRACKED_PACKAGES` versions."""
    return {
        "code": code_version(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": package_versions(),
    }


__all__ = [
    "TRACKED_PACKAGES",
    "code_version",
    "code_version_label",
    "package_versions",
    "provenance",
]
