"""stickslip: a fast finite-element simulator of drill-string torsional stick-slip
with random bit-rock friction.

The physics runs in Rust (``stickslip._native``); this package is its Python API:

* :mod:`stickslip.model`: parameters (:class:`Params` and its parts, with the
  paper's defaults), :func:`simulate`, :func:`monte_carlo`,
  :func:`natural_frequencies`, :func:`stability_limit`.
* :mod:`stickslip.metrics`: stick-slip statistics of paths and events.
* :mod:`stickslip.paper`: ``python -m stickslip.paper --out DIR`` reproduces the
  figures of Qiu, Yang & Butt (2016).
"""

from ._native import __version__
from .model import (
    PAPER_STICK_BAND_RAD_S,
    BitRock,
    DrillString,
    Events,
    Modes,
    MonteCarloResult,
    Params,
    PdfGrid,
    Section,
    SimulationDiverged,
    Trajectory,
    monte_carlo,
    natural_frequencies,
    simulate,
    stability_limit,
)

__all__ = [
    "__version__",
    "PAPER_STICK_BAND_RAD_S",
    "BitRock",
    "DrillString",
    "Events",
    "Modes",
    "MonteCarloResult",
    "Params",
    "PdfGrid",
    "Section",
    "SimulationDiverged",
    "Trajectory",
    "monte_carlo",
    "natural_frequencies",
    "simulate",
    "stability_limit",
]
