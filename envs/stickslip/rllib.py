"""Ray RLlib support: every stickslip Gymnasium id is also an RLlib env name.

After ``import stickslip`` (before or after importing Ray)::

    from ray.rllib.algorithms.ppo import PPOConfig
    config = (PPOConfig().environment("stickslip/RealisticSensing-v0", env_config={"episode_s": 60.0})
              .env_runners(num_env_runners=2, num_envs_per_env_runner=16,
                           gym_env_vectorize_mode="vector_entry_point"))

works with remote env runners. Without help it would not: RLlib's env runners are
other processes that never ``import stickslip``, so ``gym.make("stickslip/...")``
there fails with ``NamespaceNotFound``. RLlib looks a string env up in Ray Tune's
registry first (which Ray shares with every process of the job), and only then in
Gymnasium's; :func:`register_envs` puts each stickslip id into Tune's registry
with :func:`make_env` as its creator, which imports stickslip in the runner and
builds the env there.

``import stickslip`` never imports Ray (Ray is the optional extra
``pip install stickslip[ray]``): it calls :func:`_install_ray_hook`, which
registers at once if ``ray.tune.registry`` is already imported and otherwise
waits for its first import (a ``sys.meta_path`` finder that registers right after
that module has run, then removes itself). The registration is repeated after
each ``ray.init`` (a new Ray session starts with an empty registry).

``env_config`` (RLlib's :class:`~ray.rllib.env.env_context.EnvContext`) holds the
keyword arguments of ``gymnasium.make(env_id, **env_config)``: any
:class:`~stickslip.EnvConfig` field (JSON/YAML values as
:func:`stickslip.scenarios.env_config` reads them: lists for pairs, a dict for
``bit``, ``drive``, ``rop`` or ``reward`` replacing some of that part's fields),
or ``config`` (a whole :class:`~stickslip.EnvConfig`), plus ``render_mode``,
``reward_fn`` and, for the vector env, ``autoreset_mode``.

With ``gym_env_vectorize_mode="vector_entry_point"`` each env runner steps its
``num_envs_per_env_runner`` environments as one native
:class:`~stickslip.vector.DrillStringVectorEnv` (one Rust call per step) instead
of RLlib's default ``"sync"`` ``SyncVectorEnv`` of single envs.
"""

from __future__ import annotations

import functools
import importlib.abc
import importlib.machinery
import logging
import sys
from collections.abc import Mapping, Sequence
from types import ModuleType
from typing import Any

from .scenarios import ENV_ARGS

__all__ = ["env_ids", "make_env", "register_envs", "VECTORIZE_MODE"]

logger = logging.getLogger(__name__)

#: The module whose first import triggers the registration.
_REGISTRY_MODULE = "ray.tune.registry"
#: RLlib's ``gym_env_vectorize_mode`` that runs the native vector env in each env runner.
VECTORIZE_MODE = "vector_entry_point"
#: Keyword arguments that are not EnvConfig fields: the envs' own, and the vector env's autoreset mode.
_ENV_ARGS = (*ENV_ARGS, "autoreset_mode")
_post_init_hook_installed = False


def env_ids() -> list[str]:
    """Every Gymnasium id stickslip registers: ``stickslip/DrillString-v0`` and the scenarios' ids
    (their older versions too)."""
    from . import ENV_ID, SCENARIOS
    from .scenarios import SUPERSEDED

    return [ENV_ID] + [s.id for s in SCENARIOS.values()] + [s.id for s in SUPERSEDED]


def make_env(env_id: str, env_context: Mapping[str, Any] | None = None) -> Any:
    """Build ``env_id`` from an RLlib ``EnvContext`` (or any mapping of ``gymnasium.make`` kwargs).

    With ``num_envs`` in the context (RLlib adds it when its ``gym_env_vectorize_mode`` is
    ``"vector_entry_point"``) the result is the native vector env of that many environments,
    otherwise one :class:`~stickslip.DrillStringEnv` wrapped as ``gymnasium.make`` wraps it.
    Raises ValueError for an id stickslip does not register.
    """
    import gymnasium as gym

    from stickslip.scenarios import env_config

    ids = env_ids()
    if env_id not in ids:
        raise ValueError(f"env_id = {env_id!r} is invalid: must be one of {ids}")
    kw = dict(env_context or {})
    num_envs = kw.pop("num_envs", None)
    extra = {k: kw.pop(k) for k in _ENV_ARGS if k in kw}
    cfg = env_config(env_id, kw)  # the one path of gymnasium.make: config= (an EnvConfig or a mapping) and fields
    if num_envs is None:
        if "autoreset_mode" in extra:
            raise ValueError("autoreset_mode belongs to the vector env: use gym_env_vectorize_mode='vector_entry_point'")
        return gym.make(env_id, config=cfg, **extra)
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=VECTORIZE_MODE, config=cfg, **extra)


def register_envs(ids: Sequence[str] | None = None) -> list[str]:
    """Register ``ids`` (default: :func:`env_ids`) with ``ray.tune.registry.register_env``
    under the same names, the creator being :func:`make_env`; returns the names.

    ``import stickslip`` does this by itself once Ray Tune's registry is imported; call it
    yourself only to register again (it is idempotent)."""
    from ray.tune.registry import register_env

    names = list(env_ids() if ids is None else ids)
    for env_id in names:
        # a partial of a module-level function pickles by reference: the runner imports stickslip.rllib
        register_env(env_id, functools.partial(make_env, env_id))
    _add_post_init_hook()
    return names


def _add_post_init_hook() -> None:
    """Register again after every later ``ray.init`` (its session's registry starts empty)."""
    global _post_init_hook_installed
    if _post_init_hook_installed:
        return
    try:
        from ray._private import worker
    except ImportError:  # pragma: no cover - a Ray without the private module: one session only
        return
    hooks = getattr(worker, "_post_init_hooks", None)
    if isinstance(hooks, list):
        hooks.append(_register_quietly)
    _post_init_hook_installed = True


def _register_quietly() -> None:
    try:
        register_envs()
    except Exception as err:  # never break `import ray.tune` / `ray.init` because of stickslip
        logger.warning("stickslip: registering the envs with Ray Tune failed: %r", err)


class _Loader(importlib.abc.Loader):
    """Runs the real loader of ``ray.tune.registry``, then registers the envs."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        _remove_finder()
        _register_quietly()

    def __getattr__(self, name: str) -> Any:  # get_source, get_filename, ... of the real loader
        return getattr(self._loader, name)


class _RayRegistryFinder(importlib.abc.MetaPathFinder):
    """A ``sys.meta_path`` entry that only wraps the loader of ``ray.tune.registry``."""

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname != _REGISTRY_MODULE:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _Loader(spec.loader)
        return spec


def _remove_finder() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RayRegistryFinder)]


def _install_ray_hook() -> None:
    """Called by ``import stickslip``: register with Ray Tune now if its registry is
    imported, else when it first is. Never imports Ray."""
    if _REGISTRY_MODULE in sys.modules:
        _register_quietly()
    elif not any(isinstance(f, _RayRegistryFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _RayRegistryFinder())
