"""Frames for rendering the environment (matplotlib, off-screen)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def env_frame(history: NDArray[np.float64], cfg: Any, size: tuple[int, int] = (960, 480)) -> NDArray[np.uint8]:
    """An RGB frame (H, W, 3) of the episode so far.

    ``history`` rows are (time s, surface speed rad/s, bit speed rad/s, surface
    torque N·m) per control interval. Left: surface and bit speed traces; right:
    the (surface torque, bit speed) phase plane, in which stick-slip is a wide loop.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = size
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    a, b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    hist = np.asarray(history, dtype=float).reshape(-1, 4)
    t, ws, wb, ts = hist.T
    a.plot(t, ws, label="surface speed", lw=1.2)
    a.plot(t, wb, label="bit speed (interval mean)", lw=1.0)
    a.set_xlabel("time in episode (s)")
    a.set_ylabel("rotary speed (rad/s)")
    a.set_ylim(-1, max(2.5 * cfg.speed_max_rad_s, 1))
    a.legend(loc="upper right", fontsize=8)
    a.grid(alpha=0.3)
    b.plot(ts / 1e3, wb, lw=0.8, color="C1")
    if len(t):
        b.plot(ts[-1:] / 1e3, wb[-1:], "o", color="C3")
    b.set_xlabel("surface torque (kN·m)")
    b.set_ylabel("bit speed (rad/s)")
    b.set_ylim(-1, max(2.5 * cfg.speed_max_rad_s, 1))
    b.grid(alpha=0.3)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def show_frame(frame: NDArray[np.uint8], fig: Any = None) -> Any:
    """Show a frame in a window (render_mode="human"); returns the figure to reuse."""
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(frame.shape[1] / 100, frame.shape[0] / 100))
        fig.add_axes((0, 0, 1, 1)).axis("off")
    ax = fig.axes[0]
    ax.clear()
    ax.axis("off")
    ax.imshow(frame)
    plt.pause(0.001)
    return fig
