"""Hardening (issue 9): saved models load weights-only: nothing in a model file is unpickled.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stickslip.sb3 import DrillStringVecEnv

from _helpers import ROOT, TINY

# ---------------------------------------------------------------- untrusted models: weights-only loading


class _Payload:
    """Unpickling this creates a marker file: stands for arbitrary code in a model file."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _saved_model(tmp_path: Path, algo: str, policy_kwargs: Any = None) -> Path:
    import torch

    import stickslip.training.train as tr

    torch.set_num_threads(1)
    hp = tr.load_hyperparams(ROOT / "envs/stickslip/training/configs" / f"{algo}.yaml")  # the real configs' policies
    if policy_kwargs is not None:
        hp["policy_kwargs"] = policy_kwargs
    hp.pop("buffer_size", None)
    if algo == "sac":
        hp["buffer_size"] = 100
    env = DrillStringVecEnv(2, **TINY)
    model = tr.make_model(algo, hp, env, seed=3, tb=None)
    path = tmp_path / f"{algo}.zip"
    model.save(path)
    return path


def _rewrite_zip(src: Path, dst: Path, replace: dict[str, bytes]) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, replace.get(item.filename, zin.read(item.filename)))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_weights_only_load_predicts_exactly_as_sb3_load(tmp_path, algo):
    from stable_baselines3 import PPO, SAC

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, algo)
    name, policy = ev.load_agent(path)
    assert name == algo
    ref = {"ppo": PPO, "sac": SAC}[algo].load(str(path), device="cpu")
    obs = np.random.default_rng(4).uniform(-3, 3, (64, 10)).astype(np.float32)
    a, _ = policy.predict(obs, deterministic=True)
    b, _ = ref.predict(obs, deterministic=True)
    assert a.shape == (64, 2) and np.array_equal(a, b)
    # and with allow_pickle, SB3's own load
    name2, model = ev.load_agent(path, allow_pickle=True)
    assert name2 == algo and np.array_equal(model.predict(obs, deterministic=True)[0], b)


def test_weights_only_load_never_unpickles_the_model_data(tmp_path):
    import base64

    import cloudpickle

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "ppo")
    marker = tmp_path / "pwned"
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    evil = base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode()
    for key in ("policy_class", "observation_space", "action_space", "lr_schedule", "clip_range"):
        data[key][":serialized:"] = evil
    bad = tmp_path / "evil.zip"
    _rewrite_zip(path, bad, {"data": json.dumps(data).encode()})
    name, policy = ev.load_agent(bad)  # still loads: the pickles are never read
    assert name == "ppo" and not marker.exists()
    obs = np.zeros((3, 10), np.float32)
    assert np.array_equal(policy.predict(obs, deterministic=True)[0], ev.load_agent(path)[1].predict(obs, deterministic=True)[0])
    # the payload is real: SB3's full load runs it (this is why a model file is code)
    try:
        ev.load_agent(bad, allow_pickle=True)
    except Exception:  # noqa: BLE001 (the payload is not a policy class; the damage is done anyway)
        pass
    assert marker.exists()


def test_weights_only_load_refuses_a_pickle_in_the_weights(tmp_path):
    import io

    import torch

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "sac")
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"actor.latent_pi.0.weight": _Payload(marker)}, buf)
    bad = tmp_path / "evil.zip"
    _rewrite_zip(path, bad, {"policy.pth": buf.getvalue()})
    with pytest.raises(ValueError, match=r"policy.pth could not be loaded weights-only"):
        ev.load_agent(bad)
    assert not marker.exists()


def test_weights_only_load_refuses_pickled_policy_kwargs_and_foreign_files(tmp_path):
    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "ppo", "dict(net_arch=[8, 8], activation_fn=nn.Tanh)")
    with pytest.raises(ValueError, match=r"policy_kwargs are pickled.*--allow-pickle"):
        ev.load_agent(path)
    assert ev.load_agent(path, allow_pickle=True)[0] == "ppo"  # trusted: SB3's load
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip"):
        ev.load_agent(junk)
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="not an SB3 model"):
        ev.load_agent(empty)
    good = _saved_model(tmp_path, "sac")
    with zipfile.ZipFile(good) as z:
        data = json.loads(z.read("data"))
    data["observation_space"]["_shape"] = [5]
    other = tmp_path / "other.zip"
    _rewrite_zip(good, other, {"data": json.dumps(data).encode()})
    with pytest.raises(ValueError, match="not a model of a stickslip environment"):
        ev.load_agent(other)
    with pytest.raises(FileNotFoundError):
        ev.load_agent(tmp_path / "missing.zip")


def test_docs_and_help_say_a_model_file_is_code():
    import stickslip.training.evaluate as ev

    r = subprocess.run([sys.executable, "-m", "stickslip.training.evaluate", "--help"], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    text = " ".join(r.stdout.split())
    assert "A model file is code" in text and "pickles" in text and "only model files you trust" in text
    assert "--allow-pickle" in text and "weights_only=True" in text
    doc = " ".join(ev.__doc__.split())
    assert "A model file is code." in doc and "Load only model files you trust" in doc
