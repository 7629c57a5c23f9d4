"""Output paths checked before any work, atomic writes, and the per-episode JSON-lines log.

A sweep appends each finished episode to ``episodes.jsonl`` (one JSON object a line,
flushed and synced), so Ctrl-C or a crash keeps every finished episode; ``--resume`` reads
them back and skips them. Final files are written to a temporary file and renamed.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from biped_gym.errors import ConfigError

EPISODES_FILE = "episodes.jsonl"  #: the per-episode log of a report folder
RUN_FILE = "run.json"  #: what the episodes of a report folder were run with
#: Files that mark a folder as an earlier report (replaced only with --overwrite/--resume).
RESULT_MARKERS = (
    "results.json", EPISODES_FILE, "robustness.json", "push_map.json", "head_to_head.json"
)


def _writable_ancestor(path: Path, key: str) -> None:
    """The nearest existing folder at or above ``path`` must be a writable folder."""
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{key}: {p} is a file, not a folder; allowed: a folder path", key=key)
    if not os.access(p, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}: {p} is not writable; allowed: a writable folder", key=key)


def check_out_dir(
    out: str | os.PathLike[str], *, overwrite: bool = False, resume: bool = False,
    key: str = "--out",
) -> Path:  # fmt: skip
    """Check a report folder before any episode runs: not a file, writable, and not an
    earlier report unless ``overwrite`` or ``resume``. Returns it (not created)."""
    if overwrite and resume:
        raise ConfigError(f"{key}: --overwrite and --resume exclude each other", key=key)
    outp = Path(out)
    if outp.exists() and not outp.is_dir():
        raise ConfigError(f"{key}: {outp} is a file; allowed: a report folder", key=key)
    _writable_ancestor(outp, key)
    old = [m for m in RESULT_MARKERS if (outp / m).exists()]
    if old and not (overwrite or resume):
        raise ConfigError(
            f"{key}: {outp} holds earlier results ({', '.join(old)}); allowed: a new folder, "
            "--overwrite (replace them) or --resume (keep finished episodes)",
            key=key,
        )
    return outp


def check_out_file(out: str | os.PathLike[str], key: str = "--out") -> Path:
    """Check an output file path before any work: not a folder, its folder writable."""
    p = Path(out)
    if p.is_dir():
        raise ConfigError(f"{key}: {p} is a folder; allowed: a file path", key=key)
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{key}: {p} is not writable", key=key)
    _writable_ancestor(p.parent, key)
    return p


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in its folder and a rename, so a
    reader (or a crash) never sees half a file."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, for writers that infer the format)
    to write to; renamed onto ``path`` when the block succeeds, removed otherwise."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)


class EpisodeLog:
    """Append-only JSON-lines log of finished episodes (``append`` flushes and syncs)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("a", encoding="utf-8")

    def append(self, record: Mapping[str, Any]) -> None:
        """One record (NaN kept as ``NaN``, which Python's json reads back)."""
        self._fh.write(json.dumps(record) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def save_trace(
    outp: Path, n: int, trace: Mapping[str, Any], diagnostics: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Write an episode's trace (and the arrays of its controller diagnostics) to
    ``outp/traces/NNNNN.npz`` atomically; returns the record's keys that point to it."""
    import numpy as np

    rel = f"traces/{n:05d}.npz"
    arrays = {f"trace/{k}": np.asarray(v) for k, v in trace.items()}
    meta: dict[str, Any] | None = None
    if diagnostics is not None:
        arrays.update({f"diag/{k}": v for k, v in diagnostics.items() if isinstance(v, np.ndarray)})
        meta = {k: v for k, v in diagnostics.items() if not isinstance(v, np.ndarray)}
    p = outp / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".trace.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    out: dict[str, Any] = {"trace_file": rel}
    if meta is not None:
        out["diagnostics_meta"] = meta
    return out


def load_trace(outp: Path, rel: str, meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``{"trace": ..., "diagnostics": ...}`` of :func:`save_trace` (plain arrays, no pickles)."""
    import numpy as np

    with np.load(outp / rel, allow_pickle=False) as z:
        got = {k: z[k] for k in z.files}
    out: dict[str, Any] = {"trace": {k[6:]: v for k, v in got.items() if k.startswith("trace/")}}
    if meta is not None:
        diag = {k[5:]: v for k, v in got.items() if k.startswith("diag/")}
        out["diagnostics"] = {**meta, **diag}
    return out


def _clear_traces(outp: Path) -> None:
    """Remove the traces of an earlier run (only files this module names)."""
    d = outp / "traces"
    if d.is_dir():
        for f in d.glob("[0-9][0-9][0-9][0-9][0-9].npz"):
            f.unlink()


def read_episodes(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of a JSON-lines log; a last line cut short by a crash is dropped."""
    p = Path(path)
    if not p.exists():
        return []
    out: list[dict[str, Any]] = []
    lines = p.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                break  # an interrupted append
            raise ConfigError(f"{p}: line {i + 1} is not a JSON record") from None
        out.append(rec)
    return out


def check_resume(outp: Path, run: Mapping[str, Any], resume: bool) -> list[dict[str, Any]]:
    """The finished episodes to keep (``resume``; they must come from the same ``run``
    settings), or none (the log and run file started afresh)."""
    log, meta = outp / EPISODES_FILE, outp / RUN_FILE
    if resume and log.exists():
        old = json.loads(meta.read_text(encoding="utf-8")) if meta.exists() else None
        new = json.loads(json.dumps(run))
        if old is not None and old != new:
            diff = "; ".join(f"{k}: {a!r} there, {b!r} now" for k, a, b in _differences(old, new))
            raise ConfigError(
                f"--resume: {outp} was run with other settings ({diff}); allowed: the same "
                "settings, or --overwrite",
                key="--resume",
            )
        kept = read_episodes(log)
        _rewrite(log, kept)  # drop a line cut short, so appends start on a new line
        return kept
    outp.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    _clear_traces(outp)
    atomic_write_text(meta, json.dumps(run, indent=2))
    return []


def _differences(old: Any, new: Any, key: str = "") -> list[tuple[str, Any, Any]]:
    """``(dotted key, old, new)`` of each setting that differs (``key`` names the level)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[tuple[str, Any, Any]] = []
        for k in [*old, *(k for k in new if k not in old)]:
            out += _differences(old.get(k), new.get(k), f"{key}.{k}" if key else str(k))
        return out
    return [] if old == new else [(key or "settings", old, new)]


def _rewrite(path: Path, records: Iterable[Mapping[str, Any]]) -> None:
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in records))
