"""Type stubs of the Rust extension module (kept by hand; see crates/stickslip-py)."""

from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

__version__: str

class SimulationDiverged(RuntimeError):
    """The simulation state became non-finite."""

def check_section(section: Any, /) -> None: ...
def check_string(string: Any, /) -> None: ...
def check_bit(bit: Any, /) -> None: ...
def check_params(params: Any, /) -> None: ...
def stability_limit(params: Any, /) -> tuple[float, float]:
    """(2/omega_max in s, omega_max in rad/s)."""

def modes(string: Any, /) -> dict[str, NDArray[np.float64]]:
    """Keys: omega_rad_s [n], shapes [n, n] (dof, mode), node_depth_m [n + 1]."""

def simulate(
    params: Any,
    seed: int,
    record_every: int,
    min_phase_s: float,
    paper_stick_band_rad_s: float,
) -> dict[str, NDArray[Any]]:
    """Keys: t_s, bit_displacement_rad, bit_relative_velocity_rad_s, stuck,
    bit_torque_nm, surface_torque_nm, event_sample, event_entering,
    event_time_s, event_displacement_rad."""

def monte_carlo(
    params: Any,
    n_samples: int,
    seed: int,
    record_every: int,
    snapshot_times_s: list[float],
    pdf_grid: tuple[float, float, int, float, float, int] | None,
    path_window_s: tuple[float, float] | None,
    min_phase_s: float,
    paper_stick_band_rad_s: float,
    progress: Callable[[int], object] | None = None,
) -> dict[str, Any]:
    """Keys: n_samples, t_s, mean/std_displacement_rad, mean/std_relative_velocity_rad_s,
    stuck_fraction, snapshot_* [snapshot, sample], pdf_slip [snapshot, q, u] and
    pdf_stick [snapshot, q] (with a grid), event_*, path_t_s, path_* [sample, time]."""

def layout() -> tuple[int, int]:
    """(SIMD lanes, samples per parallel task)."""
