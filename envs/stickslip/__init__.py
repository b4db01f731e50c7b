"""stickslip: a fast finite-element simulator of drill-string torsional stick-slip
with random bit-rock friction.

The physics runs in Rust (``stickslip._native``); this package is its Python API:

* :mod:`stickslip.model`: parameters (:class:`Params` and its parts, with the
  paper's defaults), :func:`simulate`, :func:`monte_carlo`,
  :func:`natural_frequencies`, :func:`stability_limit`.
* :mod:`stickslip.metrics`: stick-slip statistics of paths and events.
* :mod:`stickslip.paper`: ``python -m stickslip.paper --out DIR`` reproduces the
  figures of Qiu, Yang & Butt (2016).
* :mod:`stickslip.env`: the Gymnasium environment ``stickslip/DrillString-v0``
  (registered on import) and its :class:`EnvConfig`; :mod:`stickslip.scenarios`:
  the benchmark suite's scenarios, registered as ``stickslip/<Name>-v<version>``; :mod:`stickslip.vector`:
  the native vector env; :mod:`stickslip.sb3`: its stable-baselines3 adapter.
"""

import gymnasium as _gym

from ._native import __version__
from .env import DrillStringEnv, EnvConfig, RateOfPenetration, RewardWeights, Sensors, TopDrive, make_config
from .model import (
    PAPER_STICK_BAND_RAD_S,
    AxialString,
    AxialTrack,
    BitRock,
    DragBit,
    DrillString,
    Events,
    Hook,
    InvalidParameterError,
    Modes,
    MonteCarloResult,
    NumericalError,
    PanicError,
    Params,
    PdfGrid,
    Section,
    SimulationDiverged,
    StickslipError,
    Trajectory,
    UnstableTimeStepError,
    monte_carlo,
    natural_frequencies,
    simulate,
    stability_limit,
)

ENV_ID = "stickslip/DrillString-v0"

if ENV_ID not in _gym.registry:
    _gym.register(
        id=ENV_ID,
        entry_point="stickslip.env:DrillStringEnv",
        vector_entry_point="stickslip.vector:DrillStringVectorEnv",
        max_episode_steps=EnvConfig().max_episode_steps,
    )

from .scenarios import SCENARIOS, Scenario  # noqa: E402
from .scenarios import register as _register_scenarios  # noqa: E402

_register_scenarios()

__all__ = [
    "__version__",
    "ENV_ID",
    "SCENARIOS",
    "Scenario",
    "DrillStringEnv",
    "EnvConfig",
    "make_config",
    "RateOfPenetration",
    "RewardWeights",
    "Sensors",
    "TopDrive",
    "PAPER_STICK_BAND_RAD_S",
    "BitRock",
    "DragBit",
    "AxialString",
    "AxialTrack",
    "Hook",
    "DrillString",
    "Events",
    "Modes",
    "MonteCarloResult",
    "Params",
    "PdfGrid",
    "Section",
    "StickslipError",
    "SimulationDiverged",
    "InvalidParameterError",
    "UnstableTimeStepError",
    "NumericalError",
    "PanicError",
    "Trajectory",
    "monte_carlo",
    "natural_frequencies",
    "simulate",
    "stability_limit",
]

from .rllib import _install_ray_hook  # noqa: E402  (RLlib env names; never imports ray)

_install_ray_hook()
