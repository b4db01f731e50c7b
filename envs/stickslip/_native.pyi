"""Type stubs of the Rust extension module (kept by hand, checked by mypy.stubtest in CI)."""

from collections.abc import Callable, Sequence
from typing import Any, final

import numpy as np
from numpy.typing import NDArray

__version__: str
__all__ = [
    "ACTION_DIMS",
    "ACTION_INTERFACES",
    "ACTION_INTERFACE_TABLE",
    "DEFAULTS",
    "DRIVE_MODES",
    "DRIVE_MODE_TABLE",
    "EPISODE_KEYS",
    "EnvBatch",
    "INFO_KEYS",
    "InvalidParameterError",
    "NumericalError",
    "PanicError",
    "OBSERVATIONS",
    "OBSERVATION_ENTRIES",
    "OBSERVATION_TABLE",
    "FIELD_BOUNDS",
    "OBS_DIMS",
    "OBS_BASE_DIM",
    "OBSERVATION_HISTORY_MAX",
    "OBS_BOUND",
    "MC_CHUNK_SAMPLES",
    "MC_LIMITS",
    "STICK_LAWS",
    "BIT_MODELS",
    "HOOK_KINDS",
    "RGD_LIMITS",
    "SimulationDiverged",
    "StickslipError",
    "UnstableTimeStepError",
    "__version__",
    "_panic_for_tests",
    "check_bit",
    "check_drag_bit",
    "check_axial",
    "check_hook",
    "check_env_config",
    "episode_pipe_lengths",
    "check_params",
    "check_section",
    "check_string",
    "layout",
    "modes",
    "monte_carlo",
    "monte_carlo_chunks",
    "monte_carlo_merge",
    "simd_path",
    "omega_max",
    "severity_index",
    "simulate",
    "stability_limit",
]

class StickslipError(Exception):
    """The base of every error stickslip raises for a kind of core error."""

class InvalidParameterError(StickslipError, ValueError):
    """A parameter outside its allowed range."""

    field: str
    value: float
    allowed: str

class UnstableTimeStepError(InvalidParameterError):
    """The time step is at or above the central-difference stability limit."""

    limit_s: float
    omega_max_rad_s: float

class SimulationDiverged(StickslipError, RuntimeError):
    """The simulation state became non-finite."""

    time_s: float

class NumericalError(StickslipError, RuntimeError):
    """A numerical failure (factorisation, eigen-solution)."""

class PanicError(StickslipError, RuntimeError):
    """An internal error: the Rust core panicked (a bug)."""

DEFAULTS: dict[str, dict[str, Any]]
INFO_KEYS: list[str]
EPISODE_KEYS: list[str]
OBS_BOUND: float
MC_CHUNK_SAMPLES: int
MC_LIMITS: dict[str, float]
OBS_BASE_DIM: int
#: The most control intervals an observation stacks (``EnvConfig.observation_history``).
OBSERVATION_HISTORY_MAX: int
DRIVE_MODES: list[str]
STICK_LAWS: list[str]
BIT_MODELS: list[str]
HOOK_KINDS: list[str]
RGD_LIMITS: dict[str, float]
OBSERVATIONS: list[str]
OBS_DIMS: dict[str, int]
#: Per drive mode: name, doc, gains and tuning (lists of dicts with field, unit, min, max,
#: doc: the ``TopDrive`` fields it reads), inner_stiff_pi (bool), state (list of names).
DRIVE_MODE_TABLE: list[dict[str, Any]]
#: Per observation kind: name, doc, entries (dicts with name, normalised_by, doc, in order).
OBSERVATION_TABLE: list[dict[str, Any]]
FIELD_BOUNDS: dict[str, dict[str, dict[str, Any]]]
#: The entry names of each observation kind, in order (``len`` is ``OBS_DIMS[kind]``).
OBSERVATION_ENTRIES: dict[str, list[str]]
ACTION_INTERFACES: list[str]
ACTION_DIMS: dict[str, int]
#: Per action interface: name, doc, entries (dicts with name, unit, maps_to, doc, in order) and
#: scheduled_gain (for "gains": each drive mode's TopDrive field it sets, None for stiff_pi).
ACTION_INTERFACE_TABLE: list[dict[str, Any]]

def _panic_for_tests() -> None:
    """Panic inside the bindings' panic guard (raises PanicError; for the tests)."""

def check_section(section: Any) -> None: ...
def check_string(string: Any) -> None: ...
def check_bit(bit: Any) -> None: ...
def check_drag_bit(drag_bit: Any) -> None: ...
def check_axial(axial: Any) -> None: ...
def check_hook(hook: Any) -> None: ...
def check_params(params: Any) -> None: ...
def check_env_config(config: Any) -> None: ...
def episode_pipe_lengths(config: Any) -> list[float]: ...
def stability_limit(params: Any) -> tuple[float, float]:
    """(2/omega_max in s, omega_max in rad/s)."""

def omega_max(string: Any) -> float:
    """omega_max (rad/s) of the string clamped at the top, O(n)."""

def modes(string: Any) -> dict[str, NDArray[np.float64]]:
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

# options: (n_samples, seed, record_every, snapshot_times_s, pdf_grid, path_window_s, min_phase_s, paper_stick_band_rad_s)
def monte_carlo(
    params: Any,
    options: tuple[int, int, int, list[float], tuple[float, float, int, float, float, int] | None, tuple[float, float] | None, float, float],
    progress: Callable[[int], object] | None = None,
) -> dict[str, Any]:
    """Keys: n_samples, t_s, mean/std_displacement_rad, mean/std_relative_velocity_rad_s,
    stuck_fraction, snapshot_* [snapshot, sample], pdf_slip [snapshot, q, u] and
    pdf_stick [snapshot, q] (with a grid), event_*, path_t_s, path_* [sample, time];
    with bit_model="rgd" the axial side per sample: rop_m_s, mean_wob_n,
    contact_loss_count, off_bottom_fraction [sample] (empty with the paper's law)."""

def monte_carlo_chunks(
    params: Any,
    options: tuple[int, int, int, list[float], tuple[float, float, int, float, float, int] | None, tuple[float, float] | None, float, float],
    first_chunk: int,
    end_chunk: int,
    progress: Callable[[int], object] | None = None,
) -> list[bytes]:
    """Chunks [first_chunk, end_chunk) of MC_CHUNK_SAMPLES samples: the reduction tree's nodes tiling them."""

def monte_carlo_merge(
    params: Any,
    options: tuple[int, int, int, list[float], tuple[float, float, int, float, float, int] | None, tuple[float, float] | None, float, float],
    parts: Sequence[bytes],
) -> dict[str, Any]:
    """The nodes of every shard (bytes, borrowed) checked and combined in the tree's order: monte_carlo's dictionary."""

def simd_path() -> tuple[str, list[str]]:
    """(the path the kernels run on, the paths this CPU supports)."""

def severity_index(
    bit_speed_min_rad_s: float, bit_speed_max_rad_s: float, bit_speed_mean_rad_s: float
) -> tuple[float, float]:
    """((max - min)/(2 mean), (max - min)/mean); infinite when the mean is not positive."""

def layout() -> tuple[int, int]:
    """(SIMD lanes, samples per parallel task)."""

@final
class EnvBatch:
    """`num_envs` drilling environments stepped in Rust (see stickslip.env / stickslip.vector)."""

    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int:
        """The length of an action (the configured action interface's, `ACTION_DIMS`)."""
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def steps_per_interval(self) -> int: ...
    def __new__(cls, config: Any, num_envs: Any) -> EnvBatch: ...
    def setpoints(self, a0: float, a1: float) -> tuple[float, float]:
        """(speed rad/s, WOB N) commanded by an action."""
    def reset(
        self,
        idx: NDArray[np.int64],
        resets: Sequence[Any],
        obs: NDArray[np.float32],
        info: NDArray[np.float64],
    ) -> None:
        """Reset envs `idx`, `resets[j]` read by attribute as `stickslip.env.Reset` has them (seed,
        warm_action, friction, warmup_intervals, warmup_drive, cutting_scale, formations); writes
        their obs and info rows."""
    def step(
        self,
        actions: NDArray[np.float64],
        obs: NDArray[np.float32],
        reward: NDArray[np.float64],
        info: NDArray[np.float64],
        clipped: NDArray[np.uint8],
    ) -> None:
        """One control interval of every env; actions (num_envs, action_dim) finite, clipped to [-1, 1]; writes in place."""
    def step_one(
        self, a0: float, a1: float, a2: float | None = None
    ) -> tuple[NDArray[np.float32], float, int, dict[str, float]]:
        """The single-env fast path: (obs, reward, clipped entries, info dict)."""
    def formation(self, i: int) -> dict[str, float]:
        """The friction coefficients and cutting-torque factor env `i` drills with now."""
    def string_index(self, i: int) -> int: ...
    def episode(self, i: int) -> dict[str, float]:
        """The episode metrics of env `i` by name (see EPISODE_KEYS)."""
