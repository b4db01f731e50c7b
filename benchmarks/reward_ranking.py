"""Does the episode return order the suite's controllers the way the leaderboard does?

    python benchmarks/reward_ranking.py [--scenario Paper] [--episodes 8] [--severity-weights 0,1,5]

The committed suite's tuned baselines of a scenario (``docs/benchmark/suite/<S>_tuning.json``) and
every drive family at each gain of its grid at its tuned set-point, evaluated on the held-out
episodes of the scenario's ranking configuration once per weight of the reward's steady-severity
term (``RewardWeights.severity``; the other weights the scenario's). For each weight: the rank
correlation (Spearman's ρ, Kendall's τ: :func:`stickslip.training.report.return_rank_correlation`)
between the leaderboard's order of these controllers and the order of their episode returns. The
leaderboard's order does not depend on the reward; the returns do. Prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from stickslip import evaluation as E
from stickslip import scenarios
from stickslip.training.report import return_rank_correlation

SUITE = Path(__file__).resolve().parents[1] / "docs" / "benchmark" / "suite"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="Paper")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--severity-weights", default="0,1,5")
    a = ap.parse_args()
    name = scenarios.scenario(a.scenario).name
    tuning = json.loads((SUITE / f"{name}_tuning.json").read_text())
    print(f"{name}: {a.episodes} held-out episodes per controller; ranking window "
          f"{scenarios.ranking_config(name).metrics_start_s:g}–{scenarios.ranking_config(name).episode_s:g} s\n")
    print("| severity weight | controllers | Spearman ρ (p) | Kendall τ (p) | return of the leaderboard's #1 (its rank by return) |")
    print("|---|---|---|---|---|")
    for w in (float(x) for x in a.severity_weights.split(",")):
        cfg = scenarios.ranking_config(name, reward={"severity": w})
        ctrls = []
        for fam, ch in tuning["families"].items():
            ctrls.append(E.tuned_controller(ch, cfg, f"{fam}: {ch['label'].split(' ', 1)[1]}"))
            for field, values in E.DRIVE_GAIN_GRIDS.get(fam, {}).items():
                for v in values:
                    if float(ch["params"].get(field, np.nan)) != v:
                        alt = dict(ch, params=dict(ch["params"], **{field: v}))
                        ctrls.append(E.tuned_controller(alt, cfg, f"{fam}: {field} {v:g} at the tuned set-point"))
        t0 = time.perf_counter()
        res = E.evaluate(ctrls, cfg, a.episodes)
        doc = {"controllers": [{"name": r.name, "run": "", "metrics": r.metrics} for r in res]}
        rc = return_rank_correlation(doc)
        by_ret = sorted(range(len(rc["rank"])), key=lambda i: -rc["episode_return"][i])
        top = by_ret.index(0) + 1
        print(f"| {w:g} | {len(ctrls)} | {rc['spearman_rho']:.2f} ({rc['spearman_p']:.2g}) | "
              f"{rc['kendall_tau']:.2f} ({rc['kendall_p']:.2g}) | {rc['episode_return'][0]:.1f} (#{top}) |", flush=True)
        print(f"<!-- {time.perf_counter() - t0:.0f} s; order: " + "; ".join(
            f"{r}. {c} ({x:.1f})" for r, c, x in zip(rc["rank"], rc["controllers"], rc["episode_return"])) + " -->")


if __name__ == "__main__":
    main()
