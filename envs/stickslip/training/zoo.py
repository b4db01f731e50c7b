"""The rl_zoo3 log layout of the committed agents, so that ``rl_zoo3.enjoy`` (and the tools that read its logs) run them.

    python -m stickslip.training.zoo [--models models] [--out models/rl_zoo3] [--check]
    python -m rl_zoo3.enjoy --algo ppo --env stickslip/Paper-v0 --gym-packages stickslip \\
        -f models/rl_zoo3 --exp-id 1 --load-best -n 1000 --no-render

rl_zoo3 reads ``<folder>/<algo>/<env name>_<exp id>/`` with the model as ``<env
name>.zip`` (``best_model.zip`` with ``--load-best``) and the saved settings in
``<env name>/config.yml`` (the hyperparameters, with ``env_kwargs`` and ``normalize``)
and ``<env name>/args.yml`` (the training command's arguments); the env name is the
id with ``/`` as ``-`` (``stickslip-Paper-v0``). Here the experiment id is the
training seed + 1 (rl_zoo3 counts from 1), and both model names are relative
symbolic links to the run's ``best_model.zip`` (the only model committed), so the
layout adds two small YAML files per agent and no copy of a model. The YAML files
are plain data (no Python tags), written from each ``run.json``.

rl_zoo3 loads a model with SB3's full ``load``, which unpickles the file: a model
file is code, use only files you trust (:func:`stickslip.training.evaluate.load_agent`
loads weights only).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import yaml

from stickslip._files import atomic_write_text

#: The default folder of the layout, beside the agents.
ZOO = "rl_zoo3"


def env_name(env_id: str) -> str:
    """rl_zoo3's (huggingface_sb3's) file name of an env id: ``/`` as ``-``."""
    return env_id.replace("/", "-")


def exp_id(seed: int) -> int:
    """The rl_zoo3 experiment id of a training seed (rl_zoo3 counts from 1)."""
    return int(seed) + 1


def layout(run: dict[str, Any]) -> tuple[str, dict[str, str]]:
    """(the experiment folder relative to the layout's root, {file in it: its YAML text}) of one run."""
    name = env_name(run["env_id"])
    hp = dict(run.get("hyperparams") or {})
    hp.setdefault("normalize", False)
    hp["env_kwargs"] = dict(run.get("env_kwargs") or {})
    args = {
        "algo": run["algo"],
        "env": run["env_id"],
        "env_kwargs": dict(run.get("env_kwargs") or {}),
        "gym_packages": ["stickslip"],
        "seed": int(run["seed"]),
        "n_timesteps": int(run["timesteps"]),
        "conf_file": run.get("config_file"),
        "trained_by": run.get("command"),
    }
    files = {f"{name}/config.yml": yaml.safe_dump(hp, sort_keys=True),
             f"{name}/args.yml": yaml.safe_dump(args, sort_keys=True)}
    return f"{run['algo']}/{name}_{exp_id(run['seed'])}", files


def write(models: Path, out: Path | None = None, check: bool = False) -> list[str]:
    """Write the layout of every agent ``models/<Scenario>/<run>/`` into ``out`` (default
    ``models/rl_zoo3``). Returns the files that differ from what would be written (with
    ``check``: nothing written)."""
    models = Path(models)
    out = Path(out) if out is not None else models / ZOO
    stale: list[str] = []
    for rj in sorted(models.glob("*/*/run.json")):
        if rj.parent.parent.name == ZOO:
            continue
        run = json.loads(rj.read_text())
        folder, files = layout(run)
        exp = out / folder
        target = os.path.relpath(rj.parent / "best_model.zip", exp)
        for link in ("best_model.zip", f"{env_name(run['env_id'])}.zip"):
            p = exp / link
            if not (p.is_symlink() and os.readlink(p) == target):
                stale.append(str(p))
                if not check:
                    exp.mkdir(parents=True, exist_ok=True)
                    if p.is_symlink() or p.exists():
                        p.unlink()
                    p.symlink_to(target)
        for rel, text in files.items():
            p = exp / rel
            if not (p.is_file() and p.read_text() == text):
                stale.append(str(p))
                if not check:
                    p.parent.mkdir(parents=True, exist_ok=True)
                    atomic_write_text(p, text)
    return stale


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stickslip.training.zoo", description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, default=Path("models"), help="the agents: <models>/<Scenario>/<algo>_s<seed>/")
    ap.add_argument("--out", type=Path, default=None, help="the layout's root (default <models>/rl_zoo3)")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if the layout is not what would be written")
    a = ap.parse_args(argv)
    if not any(a.models.glob("*/*/run.json")):
        ap.error(f"no run.json under {a.models}/<Scenario>/<run>/")
    stale = write(a.models, a.out, check=a.check)
    if a.check and stale:
        print(f"{len(stale)} files of the rl_zoo3 layout are out of date: {', '.join(stale[:5])}", file=sys.stderr)
        return 1
    print(f"rl_zoo3 layout {'up to date' if a.check or not stale else f'written ({len(stale)} files)'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
