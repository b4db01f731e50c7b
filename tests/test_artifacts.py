"""The artifacts beside the committed agents: run.json paths, model cards, the rl_zoo3 layout, datasets."""

from __future__ import annotations

from pathlib import Path

from stickslip.training import paths

ROOT = Path(__file__).resolve().parents[1]
RUNS = sorted((ROOT / "models").glob("*/*/run.json"))


def test_portable_paths_are_repository_relative():
    cfg = paths.PACKAGE / "training" / "configs" / "ppo.yaml"
    assert paths.portable(cfg) == "envs/stickslip/training/configs/ppo.yaml"
    assert paths.resolve(paths.portable(cfg)) == cfg
    assert paths.portable("/somewhere/else/my.yaml") == "my.yaml"  # outside the repository: the name alone
    assert paths.portable("runs/ppo_s0") == "runs/ppo_s0"  # relative: kept as given
    assert paths.portable(ROOT / "README.md") == "README.md"
    cmd = paths.portable_command([str(paths.PACKAGE / "training" / "benchmark.py"), "--out", "/tmp/x/suite",
                                  "--models=/tmp/y/models", "--seeds", "5"])
    assert cmd == ["python", "-m", "stickslip.training.benchmark", "--out", "suite", "--models=models", "--seeds", "5"]
    assert paths.portable_command(["/usr/bin/stickslip-train", "--algo", "ppo"]) == ["stickslip-train", "--algo", "ppo"]
    assert paths.portable_command(["", "--x"], "stickslip.training.train") == ["python", "-m", "stickslip.training.train", "--x"]
    # a file moved since it was recorded, and an absolute path written before paths were relative
    assert paths.resolve("training/configs/sac.yaml") == paths.PACKAGE / "training" / "configs" / "sac.yaml"
    assert paths.resolve("/old/checkout/training/configs/sac.yaml") == paths.PACKAGE / "training" / "configs" / "sac.yaml"
    assert paths.resolve("my.yaml") is None and paths.resolve(None) is None


def test_committed_run_json_hold_no_absolute_path_and_resolve():
    from stickslip.training.evaluate import load_run

    assert len(RUNS) == 60
    for path in RUNS:
        text = path.read_text()
        assert '"/' not in text, path  # no string starts with "/"
        run = load_run(path.parent / "best_model.zip")
        assert run is not None and run["config_path"] is not None and run["config_path"].is_file(), path
        assert run["config_path"].name == f"{run['algo']}.yaml"
