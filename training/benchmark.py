"""The full benchmark: PPO and SAC over several training seeds against every baseline.

    python -m training.benchmark [--seeds 3] [--ppo-steps 1000000] [--sac-steps 100000] [--episodes 100] [--out out/benchmark]

Trains each algorithm with each seed (runs in ``OUT/runs``), then evaluates the
best validation model of every run with the baselines on the held-out seeds and
writes the report into ``OUT`` (agents as interquartile means over their seeds).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from training.evaluate import run as evaluate_run
from training.train import train

CONFIGS = Path(__file__).parent / "configs"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ppo-steps", type=int, default=1_000_000)
    ap.add_argument("--sac-steps", type=int, default=100_000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--algos", default="ppo,sac")
    ap.add_argument("--out", type=Path, default=Path("out/benchmark"))
    a = ap.parse_args(argv)
    if a.seeds < 1:
        ap.error(f"--seeds = {a.seeds} is invalid: must be at least 1")
    algos = [x for x in a.algos.split(",") if x]
    for x in algos:
        if x not in ("ppo", "sac"):
            ap.error(f"--algos: {x!r} is not ppo or sac")
    models: list[str] = []
    for algo in algos:
        steps = a.ppo_steps if algo == "ppo" else a.sac_steps
        for s in range(a.seeds):
            out = a.out / "runs" / f"{algo}_s{s}"
            print(f"training {algo} seed {s} for {steps} steps -> {out}", flush=True)
            train(algo, CONFIGS / f"{algo}.yaml", out, seed=s, timesteps=steps)
            models.append(str(out / "best_model.zip"))
    evaluate_run(models + ["all"], a.out, a.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
