"""Model cards: a ``README.md`` beside every committed agent, generated from its ``run.json`` and the leaderboard.

    python -m stickslip.training.cards [--models models] [--leaderboard docs/benchmark/leaderboard.json]
        [--episodes docs/benchmark/suite] [--check]

A card says what the agent is (library and algorithm, the env id and its options,
the package versions it was trained with, the training budget and the
hyperparameters), how it ranks (its rows of the leaderboard: the algorithm's runs
pooled, and this run alone from the per-episode metrics of ``--episodes``), where
those figures come from (the commit that measured them, from the leaderboard's
``provenance``: the committed figures are older than the code), and how to load it
with the weights-only loader :func:`stickslip.training.evaluate.load_agent` (nothing in
the model file is unpickled). The front matter is the Hugging Face model-card
metadata (``library_name``, ``tags``, ``model-index``), so hub tools can read it.
``--check`` writes nothing and fails if a card differs from what would be generated.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from stickslip._files import atomic_write_text
from stickslip.training import zoo
from stickslip.training.benchmark import GENERALIST
from stickslip.training.report import COLUMNS, fmt_cell

#: The files of the leaderboard beside each other: the leaderboard and the suite's per-episode metrics.
LEADERBOARD = Path("docs/benchmark/leaderboard.json")
EPISODES = Path("docs/benchmark/suite")
LIBRARY = {"ppo": ("stable-baselines3", "PPO"), "sac": ("stable-baselines3", "SAC")}


def provenance_text(leaderboard: dict[str, Any]) -> str:
    """Where the leaderboard's figures come from, in one sentence (from its ``provenance`` entry)."""
    p = leaderboard.get("provenance") or {}
    if not p:
        return ("The leaderboard records no provenance: the commit that measured these figures is not known; "
                "they may be older than this card.")
    s = f"Measured by `{p['command']}` at commit `{p['measured_at']}`" if p.get("command") else (
        f"Measured at commit `{p.get('measured_at', 'unknown')}`")
    if p.get("written_at"):
        s += f", the leaderboard written at commit `{p['written_at']}`"
    return s + (". These figures are older than the code of this card's commit: run "
                "`python -m stickslip.training.benchmark` to measure the current code.")


def run_metrics(episodes: dict[str, Any] | None, label: str, run: str) -> dict[str, list[float]] | None:
    """This run's IQM [95 % interval] of every leaderboard column from a scenario's per-episode
    metrics (``<Scenario>_episodes.json``), or None if the run is not in it."""
    from stickslip.evaluation import iqm_ci

    if episodes is None:
        return None
    cs = [c for c in episodes["controllers"] if c["name"] == label and c["run"] == run]
    if not cs:
        return None
    m = {k: [float("inf") if v is None else v for v in vs] for k, vs in cs[0]["metrics"].items()}
    return {key: list(iqm_ci(m[key])) for key, *_ in COLUMNS}


def _row_cells(vals: dict[str, Any]) -> list[str]:
    # leaderboard.json writes a non-finite value as null: here an infinite one (e.g. never suppressed)
    return [fmt_cell([float("inf") if x is None else x for x in vals[k]], s) for k, _, s, _ in COLUMNS]


def card(run_json: dict[str, Any], run_dir: str, leaderboard: dict[str, Any],
         episodes: dict[str, dict[str, Any]] | None = None) -> str:
    """The model card (markdown) of the agent whose ``run.json`` is ``run_json``, committed at
    ``run_dir`` (repository-relative, e.g. ``models/Paper/ppo_s0``), with its figures from
    ``leaderboard`` (``leaderboard.json``) and ``episodes`` (scenario name -> its per-episode
    metrics document, for this run's own figures; optional)."""
    algo, seed, env_id = run_json["algo"], int(run_json["seed"]), run_json["env_id"]
    library, algo_name = LIBRARY[algo]
    scenario = env_id.split("/", 1)[1].rsplit("-v", 1)[0]
    run = f"{algo}_s{seed}"
    v = run_json.get("versions", {})
    hp = run_json.get("hyperparams", {})
    kwargs = run_json.get("env_kwargs") or {}
    sc = leaderboard.get("scenarios", {})
    # where this agent is on the leaderboard: its own scenario, and every other one for the generalist
    places = [(scenario, algo.upper())]
    if scenario == GENERALIST and algo == "ppo":  # the generalist: evaluated on every other scenario too
        places += [(name, "generalist PPO") for name in sc if name != scenario]
    head = ["scenario", "controller", "rank", "n"] + [f"{lab} ({u})" if u else lab for _, lab, _, u in COLUMNS]
    table = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    results = []
    for name, label in places:
        if name not in sc:
            continue
        rows = sc[name]["rows"]
        row = next((r for r in rows if r["controller"] == label), None)
        if row is None:
            continue
        n = f"{row['runs']}×{row['episodes'] // row['runs']}"
        table.append("| " + " | ".join([sc[name]["id"], f"{label} ({row['runs']} runs pooled)",
                                         f"{row['rank']} of {len(rows)}", n] + _row_cells(row)) + " |")
        mine = run_metrics((episodes or {}).get(name), label, run)
        if mine is not None:
            table.append("| " + " | ".join([sc[name]["id"], f"{label}, this run ({run})", "–",
                                             str(row["episodes"] // row["runs"])] + _row_cells(mine)) + " |")
            results.append((sc[name]["id"], mine))
        best = rows[0]
        table.append("| " + " | ".join([sc[name]["id"], f"best: {best['controller']}", "1",
                                         str(best["episodes"])] + _row_cells(best)) + " |")
    front = ["---", f"library_name: {library}", "tags:", "- reinforcement-learning", f"- {library}",
             "- deep-reinforcement-learning", f"- {env_id}", "model-index:", f"- name: {algo_name}-{scenario}-s{seed}",
             "  results:"]
    for eid, mine in results:
        front += ["  - task:", "      type: reinforcement-learning", "      name: reinforcement-learning", "    dataset:",
                  f"      name: {eid}", "      type: gymnasium", "    metrics:",
                  "    - type: steady_severity_index_iqm", f"      value: {mine['severity_index'][0]:.4f}",
                  f"      name: steady severity index (IQM of the held-out episodes, 95 % [{mine['severity_index'][1]:.4f}, "
                  f"{mine['severity_index'][2]:.4f}])",
                  "    - type: steady_rop_m_h_iqm", f"      value: {mine['mean_rop_m_s'][0] * 3600:.3f}",
                  "      name: steady ROP, m/h (IQM of the held-out episodes)"]
    front += ["---"]
    zip_path = f"{run_dir}/best_model.zip"
    zoo_root = f"{run_dir.rsplit('/', 2)[0]}/{zoo.ZOO}" if run_dir.count("/") >= 2 else zoo.ZOO
    vtab = ["| package | version |", "|---|---|"] + [f"| {k} | `{x}` |" for k, x in v.items()]
    htab = ["| hyperparameter | value |", "|---|---|"] + [f"| `{k}` | `{x}` |" for k, x in hp.items()]
    steps = run_json.get("num_timesteps")
    secs = run_json.get("train_seconds")
    budget = (f"{int(run_json['timesteps']):,} env steps requested, {int(steps):,} taken" if steps is not None
              else f"{int(run_json['timesteps']):,} env steps requested (the run did not finish)")
    if secs is not None:
        budget += f", in {secs:.0f} s on {run_json.get('torch_threads', '?')} torch thread(s)"
    md = front + [
        "",
        f"# {algo_name} on `{env_id}` (training seed {seed})",
        "",
        f"A {algo_name} controller (**{library}** {v.get('stable_baselines3', '')}, `{hp.get('policy', 'MlpPolicy')}`) "
        f"for the top drive of the drill string of `{env_id}`: it sets the surface speed and the WOB every control "
        "interval to suppress torsional stick-slip while drilling fast. Generated by "
        "`python -m stickslip.training.cards` from the `run.json` beside it and the leaderboard: do not edit by hand.",
        "",
        f"* **Env**: `{env_id}` with `env_kwargs` `{json.dumps(kwargs)}` "
        f"(the full configuration is `env_config` in [`run.json`](run.json)).",
        f"* **Training**: {budget}; {hp.get('n_envs', '?')} envs, training seed {seed}; "
        f"the model is `best_model.zip`, the best of the periodic evaluations on the validation episodes.",
        f"* **Trained** {run_json.get('started', '?')} – {run_json.get('finished', '?')} at commit "
        f"`{v.get('git_commit', '?')}` by `{' '.join(run_json.get('command', []))}` "
        f"(hyperparameters from `{run_json.get('config_file', '?')}`).",
        "",
        "## Versions",
        "",
        *vtab,
        "",
        "## Hyperparameters",
        "",
        *htab,
        "",
        "## Leaderboard",
        "",
        provenance_text(leaderboard),
        "",
        "Every value is the interquartile mean over the held-out episodes [95 % interval: a two-level bootstrap over "
        "training runs, then episodes, for the pooled runs; a percentile bootstrap over the episodes for this run "
        "alone]; *steady* metrics "
        "cover each episode from the scenario's `metrics_start_s` on. See the "
        "[leaderboard](../../../docs/benchmark/leaderboard.md) for every controller.",
        "",
        *table,
        "",
        "## Load and run",
        "",
        "The weights-only loader rebuilds the policy and reads its weights with `torch.load(weights_only=True)`: "
        "nothing in the model file is unpickled (an SB3 `.zip` holds pickles, and unpickling runs code).",
        "",
        "```python",
        "import gymnasium as gym",
        "import stickslip  # registers the env ids",
        "from stickslip.training.evaluate import load_agent, run_config",
        "",
        f'algo, policy = load_agent("{zip_path}")  # weights only',
        f'env = gym.make("{env_id}"{"".join(f", {k}={v!r}" for k, v in kwargs.items())})',
        f'assert env.unwrapped.config == run_config("{zip_path}")  # the env it was trained on',
        "obs, info = env.reset(seed=1_000_000)  # the first held-out seed",
        "action, _ = policy.predict(obs, deterministic=True)",
        "```",
        "",
        "Held-out evaluation against the baselines (writes a report):",
        "",
        "```sh",
        f"python -m stickslip.training.evaluate {zip_path} all --episodes 100 --out report",
        "```",
        "",
        f"With rl_zoo3 (the log layout `{zoo_root}`, written by `python -m stickslip.training.zoo`):",
        "",
        "```sh",
        f"python -m rl_zoo3.enjoy --algo {algo} --env {env_id} --gym-packages stickslip -f {zoo_root} "
        f"--exp-id {zoo.exp_id(seed)} --load-best -n 1000 --no-render  # SB3's full load: unpickles the file",
        "```",
        "",
    ]
    return "\n".join(md)


def _leaderboard_agents(models: Path) -> list[Path]:
    return sorted(p.parent for p in models.glob("*/*/run.json") if p.parent.parent.name != zoo.ZOO)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stickslip.training.cards", description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, default=Path("models"), help="the folder of the agents (<Scenario>/<algo>_s<seed>)")
    ap.add_argument("--leaderboard", type=Path, default=LEADERBOARD)
    ap.add_argument("--episodes", type=Path, default=EPISODES,
                    help="the folder of the suite's per-episode metrics (<Scenario>_episodes.json)")
    ap.add_argument("--measured-at", default=None,
                    help="the commit that measured the leaderboard, where leaderboard.json does not record it")
    ap.add_argument("--command", default=None, help="the command that measured it, likewise")
    ap.add_argument("--written-at", default=None, help="the commit that wrote the leaderboard, likewise")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a card is not what would be generated")
    a = ap.parse_args(argv)
    if not a.leaderboard.is_file():
        ap.error(f"--leaderboard {a.leaderboard} does not exist")
    lb = json.loads(a.leaderboard.read_text())
    if not lb.get("provenance") and a.measured_at:
        lb["provenance"] = {"measured_at": a.measured_at, "command": a.command or "", "written_at": a.written_at or ""}
    eps = {p.name.removesuffix("_episodes.json"): json.loads(p.read_text())
           for p in sorted(a.episodes.glob("*_episodes.json"))} if a.episodes.is_dir() else {}
    agents = _leaderboard_agents(a.models)
    if not agents:
        ap.error(f"no run.json under {a.models}/<Scenario>/<run>/")
    stale = []
    for d in agents:
        rel = d.as_posix() if not d.is_absolute() else f"models/{d.parent.name}/{d.name}"
        text = card(json.loads((d / "run.json").read_text()), rel, lb, eps)
        path = d / "README.md"
        if a.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
        else:
            atomic_write_text(path, text)
    if a.check:
        if stale:
            print(f"{len(stale)} model cards are not what `python -m stickslip.training.cards` generates: "
                  + ", ".join(stale[:5]), file=sys.stderr)
            return 1
        print(f"{len(agents)} model cards up to date")
        return 0
    print(f"wrote {len(agents)} model cards under {a.models}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
