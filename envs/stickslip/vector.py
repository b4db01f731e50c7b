"""The native vector environment: N drill strings stepped by one Rust call.

:class:`DrillStringVectorEnv` is a Gymnasium 1.x ``VectorEnv`` (next-step
autoreset); :class:`stickslip.sb3.DrillStringVecEnv` adapts the same engine to
stable-baselines3. All N environments advance together in Rust (SIMD lanes and
rayon threads, the GIL released), writing into preallocated numpy arrays; there
is no Python object per environment. With the same seeds every sub-environment
follows exactly the trajectory of a single :class:`~stickslip.env.DrillStringEnv`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from . import _native
from .env import EPISODE_KEYS, INFO_KEYS, OBS_BOUND, EnvConfig, draw_reset

__all__ = ["DrillStringVectorEnv", "NativeBatch"]


class NativeBatch:
    """The engine shared by both vector APIs: N environments, their seeded
    generators and step counters, and the reset/step logic without autoreset."""

    def __init__(self, num_envs: int, config: EnvConfig | None, max_episode_steps: int | None, overrides: dict[str, Any]):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= int(num_envs) <= 1_000_000:
            raise ValueError(f"num_envs = {num_envs!r} is invalid: must be an integer in [1, 1000000]")
        cfg = config if config is not None else EnvConfig()
        if not isinstance(cfg, EnvConfig):
            raise ValueError(f"config = {cfg!r} is invalid: must be a stickslip.EnvConfig")
        if overrides:
            cfg = dataclasses.replace(cfg, **overrides)
        steps = cfg.max_episode_steps
        if max_episode_steps is not None:
            if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
                raise ValueError(f"max_episode_steps = {max_episode_steps!r} is invalid: must be an integer >= 1")
            # as gymnasium.make does: the env ends at episode_s, a TimeLimit may end it sooner
            steps = min(steps, int(max_episode_steps))
        self.config = cfg
        self.n = n = int(num_envs)
        self.max_steps = steps
        self.engine = _native.EnvBatch(cfg, n)
        self.obs = np.zeros((n, cfg.obs_dim), np.float32)
        self.reward = np.zeros(n)
        self.info = np.zeros((n, len(INFO_KEYS)))
        self.clipped = np.zeros(n, np.uint8)
        self.t = np.zeros(n, np.int64)
        self.warm = np.zeros((n, 2))
        self.rngs: list[np.random.Generator | None] = [None] * n

    def reset(self, idx: NDArray[np.int64], seeds: Sequence[int | None], options: Sequence[dict[str, Any] | None]) -> None:
        """Reset environments ``idx`` (seeding a sub-env's generator where its seed is given)."""
        k = len(idx)
        seed_col = np.zeros(k, np.uint64)
        warm = np.zeros((k, 2))
        fric = np.zeros((k, 4))
        for j, i in enumerate(idx):
            s = seeds[j]
            if s is not None or self.rngs[i] is None:
                self.rngs[i], _ = seeding.np_random(s)
            seed_col[j], warm[j], fric[j] = draw_reset(self.rngs[i], self.config, options[j])
        self.engine.reset(np.asarray(idx, np.int64), seed_col, warm, fric, self.obs, self.info)
        self.t[idx] = 0
        self.clipped[idx] = 0
        self.warm[idx] = warm

    def step(self, actions: Any) -> None:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.n, 2):
            raise ValueError(f"actions have shape {a.shape}, expected ({self.n}, 2)")
        self.engine.step(a, self.obs, self.reward, self.info, self.clipped)  # ValueError if not finite
        self.t += 1

    def episode(self, i: int) -> list[float]:
        return self.engine.episode(int(i))


def _seed_list(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed list has length {len(seeds)}, expected num_envs = {n}")
    return seeds


class DrillStringVectorEnv(VectorEnv):
    """N :class:`~stickslip.env.DrillStringEnv` in one native batch (Gymnasium ``VectorEnv``).

    ``gymnasium.make_vec("stickslip/DrillString-v0", num_envs=16)`` gives one.
    Spaces, rewards and infos are those of the single env, batched; infos are a
    dict of arrays with a boolean ``_key`` mask beside each key. Autoreset is
    ``NEXT_STEP``: the step after a sub-environment's episode ends resets it,
    ignores its action and returns its first observation with reward 0 and both
    flags False. ``reset(seed=s)`` seeds sub-env i with ``s + i``, exactly as
    ``SyncVectorEnv`` does, so sub-env i equals ``DrillStringEnv`` reset with seed ``s + i``.
    ``options["reset_mask"]`` resets only the masked sub-environments.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 16,
        config: EnvConfig | None = None,
        max_episode_steps: int | None = None,
        **overrides: Any,
    ) -> None:
        self._b = NativeBatch(num_envs, config, max_episode_steps, overrides)
        cfg = self._b.config
        self.config = cfg
        self.num_envs = self._b.n
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (cfg.obs_dim,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._autoreset = np.zeros(self.num_envs, np.bool_)
        self._ready = False

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        seeds = _seed_list(seed, n)
        opts = dict(options or {})
        mask = opts.pop("reset_mask", None)
        if mask is None:
            idx = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a boolean array of shape ({n},) with a True value")
            idx = np.flatnonzero(mask)
        self._b.reset(idx, [seeds[i] for i in idx], [opts] * len(idx))
        self._autoreset[idx] = False
        self._ready = True
        have = np.isin(np.arange(n), idx)
        infos = self._infos(have, np.zeros(n, np.bool_))
        infos["warm_action"] = self._b.warm.copy()
        infos["_warm_action"] = have
        return self._b.obs.copy(), infos

    def step(self, actions: Any):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        b = self._b
        b.step(actions)
        restart = np.flatnonzero(self._autoreset)
        if restart.size:
            b.reset(restart, [None] * restart.size, [None] * restart.size)
            b.reward[restart] = 0.0
        truncated = b.t >= b.max_steps
        truncated[restart] = False
        self._autoreset = truncated.copy()
        infos = self._infos(np.ones(self.num_envs, np.bool_), truncated)
        if restart.size:
            mask = np.zeros(self.num_envs, np.bool_)
            mask[restart] = True
            infos["warm_action"] = b.warm.copy()
            infos["_warm_action"] = mask
        terminated = np.zeros(self.num_envs, np.bool_)
        return b.obs.copy(), b.reward.copy(), terminated, truncated, infos

    def _infos(self, have: NDArray[np.bool_], ended: NDArray[np.bool_]) -> dict[str, Any]:
        # one copy of the info block; every key is a row of it, and all the
        # per-step keys share one (fresh) mask array
        b = self._b
        cols = b.info.T.copy()
        infos: dict[str, Any] = {}
        for c, k in enumerate(INFO_KEYS):
            infos[k] = cols[c]
            infos["_" + k] = have
        infos["action_clipped"] = b.clipped.astype(np.int64)
        infos["_action_clipped"] = have
        if ended.any():
            ep = np.zeros((self.num_envs, len(EPISODE_KEYS)))
            for i in np.flatnonzero(ended):
                ep[i] = b.episode(i)
            for c, k in enumerate(EPISODE_KEYS):
                infos["episode_" + k] = ep[:, c]
                infos["_episode_" + k] = ended.copy()
        return infos

    def close_extras(self, **kwargs: Any) -> None:
        self._ready = False


@dataclasses.dataclass(frozen=True)
class StickSlipMap:
    """Fixed-setting outcomes over the action box (one episode per cell, same seed)."""

    drive_mode: str
    warm_from_setting: bool
    """True: each cell warmed up at its own setting; False: the env's standard random start."""
    speed_rad_s: NDArray[np.float64]
    """[n_speed] surface-speed set-points, rad/s."""
    wob_n: NDArray[np.float64]
    """[n_wob] WOB commands, N."""
    stick_fraction: NDArray[np.float64]
    """[n_speed, n_wob] share of FE steps with the bit stuck over the episode."""
    severity_index: NDArray[np.float64]
    """[n_speed, n_wob] (max−min)/(2·mean) of the bit speed over the episode."""
    mean_rop_m_s: NDArray[np.float64]

    @property
    def stick_slip_share(self) -> float:
        """Share of the cells whose episode has any stuck time."""
        return float(np.mean(self.stick_fraction > 0.0))


def stick_slip_map(
    config: EnvConfig | None = None, n_speed: int = 9, n_wob: int = 9, seed: int = 0, warm_from_setting: bool = True
) -> StickSlipMap:
    """Run every cell of an ``n_speed × n_wob`` grid of fixed actions for one
    episode, all cells at once in the native vector env. With
    ``warm_from_setting`` each cell's warm-up runs at its own setting (the
    question "does this setting stick-slip?"); otherwise at the env's random
    reset setting (the question "does holding this setting cure it?")."""
    cfg = config if config is not None else EnvConfig()
    sp = np.linspace(-1.0, 1.0, n_speed)
    wb = np.linspace(-1.0, 1.0, n_wob)
    grid = np.array([[a, b] for a in sp for b in wb])
    v = DrillStringVectorEnv(len(grid), config=cfg)
    b = v._b
    opts = [{"warm_action": g} if warm_from_setting else None for g in grid]
    b.reset(np.arange(len(grid)), [seed] * len(grid), opts)
    for _ in range(b.max_steps):
        b.step(grid)
    ep = np.array([b.episode(i) for i in range(len(grid))])
    col = {k: i for i, k in enumerate(EPISODE_KEYS)}
    shape = (n_speed, n_wob)
    return StickSlipMap(
        drive_mode=cfg.drive.mode,
        warm_from_setting=warm_from_setting,
        speed_rad_s=np.array([cfg.setpoints((a, 0.0))[0] for a in sp]),
        wob_n=np.array([cfg.setpoints((0.0, x))[1] for x in wb]),
        stick_fraction=ep[:, col["stick_fraction"]].reshape(shape),
        severity_index=ep[:, col["severity_index"]].reshape(shape),
        mean_rop_m_s=ep[:, col["mean_rop_m_s"]].reshape(shape),
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m stickslip.vector --out DIR``: the fixed-setting stick-slip map of every drive."""
    import argparse
    import json
    from pathlib import Path

    from .env import DRIVE_MODES, TopDrive
    from .plotting import plot_stick_slip_maps

    ap = argparse.ArgumentParser(prog="python -m stickslip.vector", description=main.__doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--n", type=int, default=9, help="grid points per axis (default 9)")
    a = ap.parse_args(argv)
    if a.n < 2:
        ap.error(f"--n = {a.n} is invalid: must be at least 2")
    a.out.mkdir(parents=True, exist_ok=True)
    maps = [stick_slip_map(EnvConfig(drive=TopDrive(mode=m)), a.n, a.n) for m in DRIVE_MODES]  # type: ignore[arg-type]
    plot_stick_slip_maps(maps, a.out / "stick_slip_map.png")
    doc = {
        m.drive_mode: {
            "speed_rad_s": m.speed_rad_s.tolist(),
            "wob_n": m.wob_n.tolist(),
            "stick_fraction": m.stick_fraction.tolist(),
            "severity_index": m.severity_index.tolist(),
            "stick_slip_share": m.stick_slip_share,
        }
        for m in maps
    }
    (a.out / "stick_slip_map.json").write_text(json.dumps(doc, indent=1))
    for m in maps:
        print(f"{m.drive_mode:16s} cells with stick-slip: {m.stick_slip_share:.0%}")
    print(f"wrote {a.out / 'stick_slip_map.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
