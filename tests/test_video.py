"""Video conventions: render_fps, the rgb_array_list mode and real-time recordings.

Gymnasium's ``RecordVideo`` and SB3's ``VecVideoRecorder`` call ``render()`` once per
step; a 1 s episode must give a video of about ``render_fps`` frames played at
``render_fps``, i.e. 1 s long.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.wrappers import ResidualWBC

#: A 1 s episode that the test PD holds upright (no fall: it runs to the time limit).
ONE_SECOND = {"duration_s": 1.0, "command": {"n_steps": 0, "speed_kmh": 0.0}}
SIZE = {"width": 64, "height": 48}


class HoldBase:
    """The test PD as a base policy of ResidualWBC (SB3-style predict)."""

    def __init__(self, hold) -> None:
        self.hold = hold

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.hold()[None].astype(np.float32), state


def _video_frames(folder, fps):
    """Frames of the one .mp4 in ``folder``, checking that it plays at ``fps``, in real time:
    the 1 s episode lasts 1 s of video, to within the one frame of the reset."""
    import imageio_ffmpeg

    (path,) = folder.glob("*.mp4")
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert secs == pytest.approx(frames / fps, abs=1e-3)
    assert abs(secs - 1.0) <= 1.0 / fps + 1e-3
    return frames


def _run_episode(env, act) -> tuple[int, bool, bool]:
    """Step ``env`` with ``act()`` until the episode ends: (steps, terminated, truncated)."""
    n = 0
    while True:
        *_, term, trunc, _ = env.step(act())
        n += 1
        if term or trunc:
            return n, term, trunc


def test_render_fps_metadata_and_validation():
    assert BipedWBCEnv().metadata["render_fps"] == 50
    assert BipedWBCEnv(render_fps=200).metadata["render_fps"] == 200
    assert gym.make("BipedWBC-v0", frame_skip=2).metadata["render_fps"] == 50
    allowed = "allowed: 1, 2, 4, 5, 8, 10, 20, 25, 40, 50, 100, 125, 200, 250, 500, 1000; got 30"
    with pytest.raises(ValueError, match=f"render_fps: .*1000 Hz.*{allowed}"):
        BipedWBCEnv(render_mode="rgb_array", render_fps=30)
    with pytest.raises(ValueError, match="render_fps: .*got 0"):
        BipedWBCEnv(render_fps=0)
    for bad in (50.0, True, "50"):
        with pytest.raises(ValueError, match="render_fps: must be a positive integer"):
            BipedWBCEnv(render_fps=bad)
    # an odd control rate is fine headless, an error when rendering
    assert BipedWBCEnv(frame_skip=3).metadata["render_fps"] == 50
    with pytest.raises(ValueError, match="render_fps: .*333.333 Hz.*none at this dt"):
        BipedWBCEnv(frame_skip=3, render_mode="rgb_array")
    assert BipedWBCEnv(frame_skip=2, render_mode="rgb_array", render_fps=250)
    with pytest.raises(ValueError, match="render_mode: 'rgb'.*'rgb_array_list'"):
        BipedWBCEnv(render_mode="rgb")


def test_wrapper_render_fps_is_the_agent_rate():
    assert ResidualWBC(BipedWBCEnv(), base_policy=None).metadata["render_fps"] == 50
    assert ResidualWBC(BipedWBCEnv(), None, decimation=10).metadata["render_fps"] == 100
    env = BipedWBCEnv(frame_skip=2)
    assert ResidualWBC(env, None, decimation=10).metadata["render_fps"] == 50
    assert ResidualWBC(BipedWBCEnv(), None, decimation=3).metadata["render_fps"] == (
        pytest.approx(1000 / 3)
    )
    # the inner env keeps its own
    assert env.metadata["render_fps"] == 50


def test_rgb_array_list_frames_are_due_every_1_over_dt_fps_steps():
    env = BipedWBCEnv(ONE_SECOND, render_mode="rgb_array_list", render_fps=50, **SIZE)
    env.reset(seed=0)
    (first,) = env.render()  # the reset frame
    assert first.shape == (48, 64, 3) and first.dtype == np.uint8
    assert env.render() == []  # render() pops
    for _ in range(19):
        env.step(np.zeros(12))
    assert env.render() == []
    env.step(np.zeros(12))
    assert len(env.render()) == 1  # step 20
    for _ in range(40):
        env.step(np.zeros(12))
    assert len(env.render()) == 2  # steps 40 and 60
    env.reset(seed=0)  # reset starts a new list and a new count
    for _ in range(10):
        env.step(np.zeros(12))
    assert len(env.render()) == 1
    env.close()


def test_rendering_leaves_the_trajectory_bit_identical():
    def rollout(mode):
        env = BipedWBCEnv("push_walk", render_mode=mode, **SIZE)
        obs = [env.reset(seed=3)[0]]
        for i in range(60):
            obs.append(env.step(np.full(12, 0.05))[0])
            if mode is not None and i % 20 == 0:
                env.render()
        env.close()
        return np.array(obs)

    ref = rollout(None)
    assert np.array_equal(ref, rollout("rgb_array_list"))
    assert np.array_equal(ref, rollout("rgb_array"))


@pytest.mark.filterwarnings("ignore:.*env.render\\(\\)' has just been called")
def test_record_video_of_the_env_is_real_time(tmp_path, hold_pd):
    pytest.importorskip("moviepy")
    # render_fps 20 (not the default) keeps the test short: software GL is slow
    env = gym.make(
        "BipedWBC-v0", scenario=ONE_SECOND, render_mode="rgb_array_list", render_fps=20, **SIZE
    )
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "v"), episode_trigger=lambda e: True)
    hold = hold_pd(env)
    env.reset(seed=0)
    n, term, trunc = _run_episode(env, hold)
    assert trunc and not term and n == 1000  # 1 s of 1 ms steps
    env.close()  # writes the video
    assert _video_frames(tmp_path / "v", 20) in (20, 21)  # reset + one every 50 steps


def test_record_video_of_the_wrapper_is_real_time(tmp_path, hold_pd):
    pytest.importorskip("moviepy")
    inner = gym.make("BipedWBC-v0", scenario=ONE_SECOND, render_mode="rgb_array", **SIZE)
    # decimation 50: the agent rate (20 Hz) differs from the inner env's render_fps (50)
    env = ResidualWBC(inner, base_policy=HoldBase(hold_pd(inner)), decimation=50)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "v"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    n, term, trunc = _run_episode(env, lambda: np.zeros(12))
    assert trunc and n == 20  # 20 agent steps of 50 ms
    env.close()
    assert _video_frames(tmp_path / "v", 20) in (20, 21)  # reset + one per agent step


def test_vec_video_recorder_of_the_wrapper_is_real_time(tmp_path, hold_pd):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecVideoRecorder

    def make():
        inner = gym.make("BipedWBC-v0", scenario=ONE_SECOND, render_mode="rgb_array", **SIZE)
        return ResidualWBC(inner, base_policy=HoldBase(hold_pd(inner)), decimation=50)

    venv = VecVideoRecorder(
        DummyVecEnv([make]), str(tmp_path), record_video_trigger=lambda s: s == 0, video_length=20
    )
    assert venv.frames_per_sec == 20
    venv.reset()
    for _ in range(20):  # one 1 s episode
        venv.step(np.zeros((1, 12), dtype=np.float32))
    venv.close()
    assert _video_frames(tmp_path, 20) in (20, 21)
