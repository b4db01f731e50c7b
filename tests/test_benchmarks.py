"""The benchmark scripts' bookkeeping (not their speed): the ratios' direction, the sweep's
invariants, the callgrind file reader. Each runs in milliseconds."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCH / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_compare_ratios_are_speedups():
    cb = load("compare_builds")
    runs = {
        "today": [{"mc_s": 2.0, "mc_duration_s": 200.0, "batch": {"1": 300.0}, "single": 10.0},
                  {"mc_s": 4.0, "mc_duration_s": 200.0, "batch": {"1": 100.0}, "single": 30.0}],
        "baseline": [{"mc_s": 6.0, "batch": {"1": 100.0}, "single": 20.0}, {"mc_s": 6.0, "batch": {"1": 100.0}, "single": 20.0}],
    }
    rows = {r["figure"]: r for r in cb.figure_rows(runs, ["today", "baseline"])}
    assert set(rows) == {"mc", "batch1", "single"}  # figures without data are left out
    assert rows["mc"]["speedup"] == pytest.approx(6.0 / 3.0)  # a time: baseline / today
    assert rows["batch1"]["speedup"] == pytest.approx(200.0 / 100.0)  # a rate: today / baseline
    assert rows["single"]["speedup"] == pytest.approx(1.0)
    assert rows["mc"]["today"]["min"] == 2.0 and rows["mc"]["today"]["max"] == 4.0
    assert "200" in rows["mc"]["label"]


def test_compare_reads_rustflags(tmp_path):
    cb = load("compare_builds")
    cfg = tmp_path / "config.toml"
    cfg.write_text('# no `target-cpu=native` here\n[build]\n')
    assert cb.rustflags(cfg) == [] and cb.config_flags(cb.rustflags(cfg)) == []
    cfg.write_text('[build]\nrustflags = ["-C", "target-cpu=native"]\n')
    assert cb.config_flags(cb.rustflags(cfg)) == ["-C", "target-cpu=native"]
    assert cb.rustflags(tmp_path / "missing.toml") == []


def test_compare_baseline_simd():
    cb = load("compare_builds")
    # `same` (the default): the baseline runs the path given to today's build
    assert cb.baseline_simd("avx2", "same") == "avx2"
    assert cb.baseline_simd("", "same") == ""
    assert cb.baseline_simd("avx2", "none") == "" and cb.baseline_simd("avx2", "scalar") == "scalar"
    run = {"simd": {"path": "avx2", "available": ["scalar", "avx2", "avx512"]}}
    assert "STICKSLIP_SIMD=avx2" in cb.simd_label({}, run, "avx2")
    assert "its own choice" in cb.simd_label({}, run)
    # a build compiled for fixed features says the variable was ignored, and which flags replaced its own
    old = {"simd": {"path": None, "available": []}}
    rec = {"target_features": ["avx2", "fma"],
           "rustflags": ["RUSTFLAGS=-C target-cpu=x86-64-v3 (replaces ['rustflags = [\"-C\", \"target-cpu=native\"]'])"]}
    label = cb.simd_label(rec, old, "avx2")
    assert "avx2+fma" in label and "target-cpu=x86-64-v3" in label and "native" not in label and "ignored" in label


def test_training_sweep_keeps_what_is_learned_per_sample():
    bt = load("bench_training")
    ppo = {"n_envs": 16, "n_steps": 256, "batch_size": 512, "n_epochs": 5}
    rows = bt.sweep_settings("ppo", ppo)
    assert rows[0] == ("suite", {})
    same = [s for kind, s in rows if kind == "same per sample"]
    assert same and all(s["n_envs"] * s["n_steps"] == 16 * 256 and "n_epochs" not in s for s in same)
    sac = {"n_envs": 4, "train_freq": 4, "gradient_steps": 2, "batch_size": 256}
    same = [s for kind, s in bt.sweep_settings("sac", sac) if kind == "same per transition"]
    assert same and all(s["gradient_steps"] / (s["train_freq"] * s["n_envs"]) == pytest.approx(2 / 16) for s in same)
    assert bt.parse_settings("n_envs=32,n_steps=128") == {"n_envs": 32, "n_steps": 128}
    with pytest.raises(ValueError, match="key=value"):
        bt.parse_settings("n_envs")


def test_callgrind_reader_counts_self_cost_only(tmp_path):
    ps = load("profile_step")
    f = tmp_path / "callgrind.out"
    f.write_text("\n".join([
        "events: Ir", "ob=/x/_native.abi3.so", "fl=a.rs", "fn=kernel", "10 100", "11 50",
        "cfn=helper", "calls=2 20", "12 999",  # a call's inclusive cost: not kernel's self cost
        "fn=helper", "20 30", "ob=/usr/lib/libpython3.11.so", "fn=eval", "1 7", "totals: 187",
    ]) + "\n")
    c = ps.self_costs(f)
    assert c[("/x/_native.abi3.so", "kernel")] == 150
    assert c[("/x/_native.abi3.so", "helper")] == 30
    assert c[("/usr/lib/libpython3.11.so", "eval")] == 7
    assert ps.group("/x/_native.abi3.so") == "_native (binding + core)"
    assert ps.group("/usr/lib/libpython3.11.so") == "Python interpreter"


def test_race_ablation_quick(tmp_path):
    """The ablation's bookkeeping on tiny episodes and rollouts: every figure from the runs' own
    per-episode values, the paired difference on the same episodes, the records, the page, resuming."""
    import json
    import re

    import numpy as np

    from stickslip import evaluation as E

    ra = load("race_ablation")
    page = tmp_path / "page.md"
    page.write_text("before\n<!-- ablation:begin -->\nOLD-TEXT\n<!-- ablation:end -->\nafter\n")
    work, out = tmp_path / "work", tmp_path / "out"
    args = ["--quick", "--cells", "base,recurrent,boxed", "--work", str(work), "--out", str(out), "--page", str(page)]
    assert ra.main(args) == 0
    doc = json.loads((out / "ablation.json").read_text())
    s = doc["summary"]
    base = doc["baselines"]["shared"]
    assert set(base["families"]) == set(E.FAMILIES) and s["baselines"]["shared"]["bar"] != "startup"
    drive = ra.residual_drive(base)
    cells = {c["cell"]: c for c in s["cells"]}
    assert set(cells) == {"base", "recurrent", "boxed"} and all(c["runs"] == 1 for c in cells.values())
    for name, algo in (("base", "ppo"), ("recurrent", "ppo_lstm")):
        (rec,) = doc["runs"][name]
        assert rec["algo"] == algo and rec["torch_threads"] == 1 and re.fullmatch(r"[0-9a-f]{40}", rec["commit"])
        kw = rec["env_kwargs"]
        # the residual interface on the tuned drive, at its tuned set-point
        assert kw["action_interface"] == "residual" and kw["drive"]["mode"] == drive["family"]
        assert kw["residual_speed_set_rad_s"] == drive["speed_rad_s"] and kw["residual_wob_set_n"] == drive["wob_n"]
        sev = np.array(rec["held_out"]["severity_index"], dtype=float)
        assert sev.size == len(base["eval_seeds"]) == 3
        # the paired difference is per episode, against the bar on the same episodes
        bar = np.array(base["families"][s["baselines"]["shared"]["bar"]]["held_out"]["severity_index"], dtype=float)
        assert cells[name]["paired_vs_bar"] == pytest.approx(list(E.iqm([sev - bar])), nan_ok=True)
        assert cells[name]["severity_index"] == pytest.approx(list(E.iqm([sev])), nan_ok=True)
        # its own drive alone at its own mean set-point, paired on the same episodes
        m = json.loads((work / "runs" / f"{name}_s0" / "matched.json").read_text())
        assert (m["speed_rad_s"], m["wob_n"]) == ra.own_setpoint(rec) and m["drive"] == kw["drive"]
        msev = np.array(m["held_out"]["severity_index"], dtype=float)
        assert cells[name]["paired_vs_matched"] == pytest.approx(list(E.iqm([sev - msev])), nan_ok=True)
    assert cells["recurrent"]["algo"] == "ppo_lstm" and cells["base"]["budget_steps"] == 64
    # the boxed residual cannot command more than the drives' action box
    (boxed,) = doc["runs"]["boxed"]
    kw, box = boxed["env_kwargs"], ra.scenarios.config("stickslip/RealisticSensing-v1")
    assert kw["residual_speed_set_rad_s"] + kw["residual_speed_bound_rad_s"] <= box.speed_max_rad_s
    assert kw["residual_wob_set_n"] + kw["residual_wob_bound_n"] <= box.wob_max_n
    assert cells["boxed"]["inside_box"]
    text = page.read_text()
    assert text.startswith("before\n<!-- ablation:begin -->\n**Tuned baselines") and text.endswith("<!-- ablation:end -->\nafter\n")
    assert "OLD-TEXT" not in text and "| base | base |" in text and (out / "severity.png").stat().st_size > 0
    # a second call resumes from the cache: nothing is trained again
    stamp = (work / "runs" / "base_s0" / "ablation.json").stat().st_mtime_ns
    assert ra.main([*args, "--report-only"]) == 0
    assert (work / "runs" / "base_s0" / "ablation.json").stat().st_mtime_ns == stamp
    with pytest.raises(ValueError, match="markers"):
        ra.update_page(tmp_path / "out" / "tables.md.txt", "x")
    # a cached run or tuning made under other sources is not reused silently: the run (here: no
    # fingerprint, as before the residual's clip) is set aside and run again; the tuning is kept because
    # its held-out figures reproduce bit for bit under today's sources
    rec_path = work / "runs" / "base_s0" / "ablation.json"
    old = json.loads(rec_path.read_text())
    assert old["fingerprint"] == ra.sources_fingerprint()
    old.pop("fingerprint")
    rec_path.write_text(json.dumps(old))
    bpath = work / "baselines_shared.json"
    bdoc = json.loads(bpath.read_text())
    bdoc["fingerprint"] = {"core": "an earlier commit's"}
    bpath.write_text(json.dumps(bdoc))
    assert ra.main(["--quick", "--cells", "base", "--work", str(work), "--out", str(out)]) == 0
    assert [p.name.split("-")[0] for p in (work / "stale").iterdir()] == ["runs"]
    assert json.loads(rec_path.read_text())["fingerprint"] == ra.sources_fingerprint()
    kept = json.loads(bpath.read_text())
    assert kept["fingerprint"] == ra.sources_fingerprint() and kept["revalidated"][-1]["from_fingerprint"]
    assert kept["families"] == bdoc["families"]
    # another scenario on the shared sensors: its own tunings and runs under --work/<scenario>, and the
    # per-scenario table in the page's second marked part
    page.write_text(text + "\n<!-- ablation-scenarios:begin -->\n<!-- ablation-scenarios:end -->\n")
    args2 = ["--quick", "--cells", "base", "--scenario", "RealisticSensing,Telemetry", "--scenario-cells", "base"]
    assert ra.main([*args2, "--work", str(work), "--out", str(out), "--page", str(page)]) == 0
    doc = json.loads((out / "ablation.json").read_text())
    assert (work / "Telemetry" / "runs" / "base_s0" / "ablation.json").is_file()
    (tel,) = doc["scenarios"]["Telemetry"]["runs"]["base"]
    assert tel["env_id"] == "stickslip/Telemetry-v1" and tel["scenario"] == "Telemetry"
    rows = {(r["scenario"], r["cell"]): r for r in doc["scenario_rows"]}
    assert set(rows) == {("RealisticSensing", "base"), ("Telemetry", "base")}
    tb = doc["scenarios"]["Telemetry"]["baselines"]["shared"]
    sev = np.array(tel["held_out"]["severity_index"], dtype=float)
    bar_t = np.array(tb["families"][rows["Telemetry", "base"]["bar"]]["held_out"]["severity_index"], dtype=float)
    assert rows["Telemetry", "base"]["paired_vs_bar"] == pytest.approx(list(E.iqm([sev - bar_t])), nan_ok=True)
    assert "| Telemetry | " in page.read_text() and (out / "scenarios.png").stat().st_size > 0
    with pytest.raises(SystemExit):
        ra.main(["--quick", "--scenario", "Paper", "--work", str(work), "--out", str(out)])  # ideal sensors only


def test_learning_curves_quick(tmp_path):
    """The learning curves' bookkeeping on tiny episodes and rollouts: a record per run from its own
    run.json and validation log, a curve per algorithm, the suite's budget read from the config,
    resuming without training again."""
    import json
    import re

    import numpy as np

    from stickslip import evaluation as E

    lc = load("learning_curves")
    work, out, page = tmp_path / "work", tmp_path / "out", tmp_path / "page.md"
    page.write_text("before\n<!-- curves:begin -->\nOLD-TEXT\n<!-- curves:end -->\nafter\n")
    args = ["--quick", "--work", str(work), "--out", str(out), "--page", str(page)]
    assert lc.main(args) == 0
    doc = json.loads((out / "runs.json").read_text())
    assert [(r["algo"], r["seed"]) for r in doc["runs"]] == [("ppo", 0), ("ppo", 1), ("sac", 0), ("sac", 1)]
    for r in doc["runs"]:
        run = json.loads((work / "runs" / r["run"] / "run.json").read_text())
        assert r["finished"] and r["torch_threads"] == 1 and re.fullmatch(r"[0-9a-f]{40}", r["commit"])
        assert r["num_timesteps"] == run["num_timesteps"] >= doc["settings"]["steps"][r["algo"]]
        assert r["steps_per_s"] == pytest.approx(r["num_timesteps"] / run["train_seconds"])
        with np.load(work / "runs" / r["run"] / "eval" / "evaluations.npz") as z:
            means = z["results"].mean(axis=1)
            assert r["evaluations"] == len(z["timesteps"]) >= 2
            assert r["best_mean_reward"] == pytest.approx(means.max())
            assert r["best_at_timestep"] == z["timesteps"][int(np.argmax(means))]
        assert r["final_mean_reward"] == pytest.approx(run["validation"]["final_mean_reward"])
        # the best checkpoint and the final model on the same held-out episodes, as the suite ranks
        ho = r["held_out"]
        assert ho["episodes"] == 2 and ho["seeds"] == E.eval_seeds(2)
        for k in ("best", "final"):
            assert len(ho[k]["severity_index"]) == 2
            assert ho[k]["severity_index_iqm"] == pytest.approx(E.iqm_of(ho[k]["severity_index"]))
    fab = doc["final_against_best"]
    assert fab["finished_runs"] == 4 and set(fab["ppo"]) == {"best", "final"}
    for algo in ("ppo", "sac"):
        (g,) = json.loads((out / f"{algo}.json").read_text()).values()
        assert g["seeds"] == [0, 1] and (out / f"{algo}.png").stat().st_size > 0
        c = doc["curves"][f"stickslip/RealisticSensing-v1 {algo}"]
        # the suite's budget is the config's, far beyond the tiny runs: no value there
        assert c["suite_steps"] >= 60_000 and c["mean_at_suite_steps"] is None
        assert c["mean_at_end"] == pytest.approx(g["mean"][-1]) and c["best_mean"] == pytest.approx(max(g["mean"]))
    text = page.read_text()
    assert text.startswith("before\n<!-- curves:begin -->\n| curve") and text.endswith("<!-- curves:end -->\nafter\n")
    assert "OLD-TEXT" not in text and "| ppo_s0 | yes | 96 |" in text and "| sac_s1 | yes |" in text
    summary = lc.budget_summary({"steps": [0, 10, 20, 30], "mean": [-4.0, -2.0, -1.0, 0.0]}, 10)
    assert summary["mean_at_suite_steps"] == -2.0 and summary["share_of_rise_after_suite_steps"] == pytest.approx(0.5)
    # a second call resumes: nothing is trained again
    stamp = (work / "runs" / "ppo_s0" / "run.json").stat().st_mtime_ns
    assert lc.main(args) == 0
    assert (work / "runs" / "ppo_s0" / "run.json").stat().st_mtime_ns == stamp
