"""Headless rendering of an episode: MP4 (imageio-ffmpeg), GIF and a PNG strip.

The env's ``rgb_array`` renderer tracks the waist and draws an active push as
a red arrow (2 mm per N, pointing at the pushed body). Set ``MUJOCO_GL=egl``
(or ``osmesa``) before MuJoCo is imported on a machine without a display;
:func:`render_episode` sets ``egl`` when nothing is set.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.errors import ConfigError
from biped_gym.tools.outputs import atomic_path

#: Output extensions accepted for the video.
VIDEO_EXTS: tuple[str, ...] = (".mp4", ".gif")


def _strip_times(pushes: Sequence[dict[str, Any]], duration: float, n: int) -> list[float]:
    """Times [s] of the strip frames: around the first push if any, else evenly spaced."""
    if pushes:
        t0 = float(pushes[0]["t_s"])
        d = float(pushes[0]["duration_s"])
        cand = [t0 - 0.3, t0 + 0.02, t0 + d, t0 + d + 0.15, t0 + d + 0.4, t0 + d + 1.0]
        return [t for t in cand if 0.0 <= t <= duration][:n]
    return [duration * (i + 0.5) / n for i in range(n)]


def render_episode(
    policy: Any = "wbc",
    scenario: Any = "push_walk",
    out: str | os.PathLike = "reports/render/push_walk.mp4",
    *,
    seed: int = 0,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    strip: str | os.PathLike | None = None,
    gif: str | os.PathLike | None = None,
    strip_frames: int = 6,
    max_steps: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run one episode with rendering and write the video (and a GIF / PNG strip).

    Args:
        policy: Policy object or spec (``"wbc"``, ``"zero"``, SB3 ``.zip``).
        scenario: Scenario name, YAML path or mapping.
        out: Output ``.mp4`` (or ``.gif``) path.
        seed: Reset seed.
        fps: Frames per second of the video (frames are taken every ``1/fps`` s of sim time).
        width: Frame width [px].
        height: Frame height [px].
        strip: PNG strip path (default: ``out`` with ``_strip.png``); ``""`` disables it.
        gif: GIF path (default: ``out`` with ``.gif``, at half size); ``""`` disables it.
        strip_frames: Number of frames in the strip.
        max_steps: Cap on episode steps.
        progress: Show a tqdm bar over the episode's control steps.

    Returns:
        ``{"video": path, "gif": path|None, "strip": path|None, "row": episode row}``.

    Raises:
        ValueError: Bad extension, fps or size.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    outp = Path(out)
    if outp.suffix.lower() not in VIDEO_EXTS:
        raise ConfigError(f"out must end with one of {VIDEO_EXTS}, got {str(outp)!r}", key="out")
    if not (isinstance(fps, int) and 1 <= fps <= 120):
        raise ConfigError(f"fps must be an integer in [1, 120], got {fps!r}", key="fps")
    if width < 16 or height < 16:
        raise ConfigError(f"width and height must be >= 16 px, got {width}x{height}", key="width")
    from biped_gym._optional import optional_import

    with optional_import("video"):
        import imageio.v2 as imageio

    from biped_gym.tools.evaluate import make_env, make_policy, run_episode

    pol = make_policy(policy)
    env = make_env(scenario, render_mode="rgb_array", width=width, height=height)
    frames: list[np.ndarray] = []
    times: list[float] = []
    dt = float(env.unwrapped.dt)
    every = max(1, int(round(1.0 / (fps * dt))))
    counter = {"n": 0}
    bar: Any = None

    def grab(e: Any, info: Mapping[str, Any]) -> None:
        nonlocal bar
        if progress and bar is None:  # the episode length is known once reset has run
            from tqdm.auto import tqdm

            n = int(round(e.unwrapped.scenario.duration_s / dt))
            total = min(n, max_steps) if max_steps else n
            bar = tqdm(total=total, desc=f"render {outp.name}", unit="step")
        if counter["n"] % every == 0:
            frames.append(np.asarray(e.render()).copy())
            times.append(float(info.get("sim_time", counter["n"] * dt)))
        counter["n"] += 1
        if bar is not None:
            bar.update(1)

    try:
        row = run_episode(env, pol, seed, max_steps=max_steps, step_callback=grab)
    finally:
        env.close()
        if bar is not None:
            bar.close()
    with atomic_path(outp) as tmp:  # a crash or Ctrl-C never leaves half a video
        if outp.suffix.lower() == ".mp4":
            imageio.mimwrite(tmp, frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)  # type: ignore[arg-type]  # imageio: ims is typed list (invariant), not Sequence
        else:
            imageio.mimwrite(tmp, [f[::2, ::2] for f in frames], duration=1000.0 / fps, loop=0)
    gif_path = None
    if gif != "" and outp.suffix.lower() == ".mp4":
        gif_path = Path(gif) if gif else outp.with_suffix(".gif")
        step = max(1, fps // 10)
        with atomic_path(gif_path) as tmp:
            imageio.mimwrite(
                tmp, [f[::2, ::2] for f in frames[::step]], duration=100.0 * step, loop=0
            )
    strip_path = None
    if strip != "" and frames:
        strip_path = Path(strip) if strip else outp.with_name(outp.stem + "_strip.png")
        want = _strip_times(row.get("pushes") or [], times[-1], strip_frames)
        tarr = np.asarray(times)
        idx = [int(np.argmin(np.abs(tarr - t))) for t in want] or [len(frames) - 1]
        with atomic_path(strip_path) as tmp:
            imageio.imwrite(tmp, np.concatenate([frames[i] for i in idx], axis=1))
    return {
        "video": outp,
        "gif": gif_path,
        "strip": strip_path,
        "row": row,
        "n_frames": len(frames),
    }


__all__ = ["render_episode", "VIDEO_EXTS"]
