"""Rendering: rgb_array frames, the matplotlib backend kept, RecordVideo (issue 3).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from stickslip import DrillStringEnv

from _helpers import FAST, ID, run_python

# ---------------------------------------------------------------- 10. rendering


def test_rgb_array_frames():
    env = gym.make(ID, render_mode="rgb_array", **FAST)
    env.reset(seed=0)
    f0 = env.render()
    assert isinstance(f0, np.ndarray) and f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3
    for _ in range(20):
        env.step(env.action_space.sample())
    f1 = env.render()
    assert f1.shape == f0.shape and f1.dtype == np.uint8
    assert not np.array_equal(f0, f1)  # the traces grew
    assert f1.std() > 0
    env.close()
    no_mode = DrillStringEnv(**FAST)
    no_mode.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert no_mode.render() is None


def test_rendering_keeps_the_matplotlib_backend():
    out = run_python(
        """
        import matplotlib, matplotlib.pyplot as plt, stickslip
        before = matplotlib.get_backend()
        env = stickslip.DrillStringEnv(render_mode="rgb_array", episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0)
        env.reset(seed=0)
        env.render()
        print(before, matplotlib.get_backend())
        """,
        env={"MPLBACKEND": "svg"},
    )
    before, after = out.split()
    assert after == before


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make(ID, render_mode="rgb_array", **FAST), str(tmp_path / "videos"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000
