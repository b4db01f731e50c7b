"""Frames for rendering the environment (matplotlib, off-screen)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._files import save_figure


def env_frame(history: NDArray[np.float64], cfg: Any, size: tuple[int, int] = (960, 480)) -> NDArray[np.uint8]:
    """An RGB frame (H, W, 3) of the episode so far.

    ``history`` rows are (time s, surface speed rad/s, bit speed rad/s, surface
    torque N·m) per control interval. Left: surface and bit speed traces; right:
    the (surface torque, bit speed) phase plane, in which stick-slip is a wide loop.
    """
    # an off-screen canvas of its own: the process-wide matplotlib backend is left alone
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


def plot_stick_slip_maps(maps: list[Any], path: Any) -> None:
    """Heat maps of the severity index over (WOB, speed), one panel per drive, stuck cells outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, len(maps), figsize=(4.6 * len(maps), 4.2), squeeze=False)
    for ax, m in zip(axs[0], maps):
        ssi = np.where(np.isfinite(m.severity_index), m.severity_index, 3.0)
        im = ax.pcolormesh(m.wob_n / 1e3, m.speed_rad_s, ssi, vmin=0, vmax=2, cmap="magma_r", shading="nearest")
        ys, xs = np.nonzero(m.stick_fraction > 0)
        ax.plot(m.wob_n[xs] / 1e3, m.speed_rad_s[ys], "wx", ms=5, label="bit sticks")
        ax.set_xlabel("WOB (kN)")
        ax.set_ylabel("surface speed set-point (rad/s)")
        start = "warm-up at the cell's setting" if m.warm_from_setting else "the env's random start"
        ax.set_title(f"{m.drive_mode}, {start}:\nstick-slip in {m.stick_slip_share:.0%} of cells", fontsize=9)
        fig.colorbar(im, ax=ax, label="severity (max−min)/(2·mean)")
    axs[0][0].legend(loc="lower left", fontsize=7)
    fig.suptitle("Fixed settings held for an episode after a warm-up into stick-slip under the stiff PI drive")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_bars(rows: list[dict[str, Any]], path: Any) -> None:
    """Bar charts of the severity index and ROP per controller, with 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["controller"] for r in rows]
    fig, axs = plt.subplots(1, 3, figsize=(15, 0.45 * len(rows) + 2.2))
    for ax, (key, label, scale) in zip(
        axs,
        (("severity_index", "severity index (max−min)/(2·mean)", 1.0), ("stick_fraction", "stick fraction", 1.0),
         ("mean_rop_m_s", "ROP (m/h)", 3600.0)),
    ):
        m = np.array([r[key] for r in rows]) * scale
        lo = np.array([r[key + "_lo"] for r in rows]) * scale
        hi = np.array([r[key + "_hi"] for r in rows]) * scale
        err = np.vstack([np.clip(m - lo, 0, None), np.clip(hi - m, 0, None)])
        y = np.arange(len(rows))
        ax.barh(y, np.nan_to_num(m), xerr=np.nan_to_num(err), color="C0", alpha=0.8, capsize=3)
        ax.set_yticks(y, names if ax is axs[0] else [""] * len(rows), fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle("Held-out episodes: mean (IQM for agents over training seeds) with 95 % bootstrap intervals")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_traces(results: list[Any], path: Any) -> None:
    """Bit speed against time and the surface-torque / bit-speed phase plane of
    each controller's first evaluation episode (the same friction seed for all)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    fig, axs = plt.subplots(n, 2, figsize=(13, 2.3 * n + 0.6), squeeze=False, gridspec_kw={"width_ratios": [3, 1]})
    for (a, b), r in zip(axs, results):
        tr = r.trace
        t = tr["t_s"]
        a.fill_between(t, tr["bit_speed_min_rad_s"], tr["bit_speed_max_rad_s"], alpha=0.3, color="C1", lw=0)
        a.plot(t, tr["bit_speed_rad_s"], color="C1", lw=0.8, label="bit speed (mean, min–max)")
        a.plot(t, tr["surface_speed_rad_s"], color="C0", lw=1.0, label="surface speed")
        a.set_ylabel("rad/s")
        a.set_title(r.name, fontsize=9, loc="left")
        a.grid(alpha=0.3)
        b.plot(tr["surface_torque_nm"] / 1e3, tr["bit_speed_rad_s"], lw=0.6, color="C1")
        b.set_xlabel("surface torque (kN·m)", fontsize=8)
        b.set_ylabel("bit speed (rad/s)", fontsize=8)
        b.grid(alpha=0.3)
    axs[0][0].legend(loc="upper right", fontsize=7)
    axs[-1][0].set_xlabel("time in episode (s)")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
