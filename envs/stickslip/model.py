"""Parameters and simulations of the paper's stochastic finite-element drill string.

The model is that of Qiu, Yang & Butt, "Stick-slip analysis of a drill string
subjected to deterministic excitation and stochastic excitation", Shock and
Vibration (2016): two-node torsional finite elements (eq. 1), Rayleigh damping
(eq. 3), a bit-rock torque of cutting, friction and Gaussian white noise
(eqs. 4-8, 13), the central difference method (eqs. 9-12) and Monte Carlo
statistics (eqs. 14-15). Everything is SI: m, kg, s, rad, N, N·m, Pa.

**Frame.** As in the paper, the top of the string is clamped and the rock turns
at the constant speed ``rock_speed_rad_s`` (ω). The bit *displacement* ``q`` is
the twist of the string at the bit (rad) and the bit *relative velocity*
``u = ω − q̇_bit`` is its speed relative to the rock (rad/s), which is the bit's
rotary speed in the earth frame: ``u = 0`` means the bit is stuck.

The parameter classes are frozen dataclasses validated on construction, in
Rust: a value of the wrong type raises :class:`TypeError` and a value out of
range :class:`InvalidParameterError` (a :class:`ValueError`), both naming the
field; an unstable time step raises :class:`UnstableTimeStepError`, which
states the stability limit. Change a field with :func:`dataclasses.replace`
(which validates again). The defaults are read from the Rust core
(``_native.DEFAULTS``), the one place they are written.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from . import _native

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    "Section",
    "DrillString",
    "BitRock",
    "DragBit",
    "AxialString",
    "Hook",
    "Params",
    "AxialTrack",
    "PdfGrid",
    "Events",
    "Trajectory",
    "MonteCarloResult",
    "Modes",
    "simulate",
    "monte_carlo",
    "natural_frequencies",
    "stability_limit",
    "StickslipError",
    "SimulationDiverged",
    "InvalidParameterError",
    "UnstableTimeStepError",
    "NumericalError",
    "PanicError",
    "PAPER_STICK_BAND_RAD_S",
]

#: The error kinds (made in Rust, module ``stickslip._native``, so they pickle):
#: every one is a :class:`StickslipError`.
StickslipError = _native.StickslipError
SimulationDiverged = _native.SimulationDiverged
InvalidParameterError = _native.InvalidParameterError
UnstableTimeStepError = _native.UnstableTimeStepError
NumericalError = _native.NumericalError
PanicError = _native.PanicError
#: A stick law's name (for type checkers; a test checks it against ``_native.STICK_LAWS``).
StickLaw = Literal["paper", "karnopp"]
#: A bit model's name (checked against ``_native.BIT_MODELS``): the paper's torsional bit-rock
#: law, or the coupled axial–torsional string with the Richard–Germay–Detournay drag bit.
BitModel = Literal["paper", "rgd"]
#: A hook's kind (checked against ``_native.HOOK_KINDS``).
HookKind = Literal["speed", "load"]
#: The Monte Carlo's limits (exported by Rust, where they are checked): samples, PDF bins per axis, ...
MC_LIMITS: dict[str, float] = dict(_native.MC_LIMITS)

_D = _native.DEFAULTS
_SEC, _STR, _BIT, _PAR = _D["Section"], _D["DrillString"], _D["BitRock"], _D["Params"]
_SIM, _MC = _D["simulate"], _D["monte_carlo"]
_DB, _AX, _HK = _D["DragBit"], _D["AxialString"], _D["Hook"]

#: Default band of the paper law's stick indicator (mean |u| over ``min_phase_s``), rad/s.
PAPER_STICK_BAND_RAD_S: float = _SIM["paper_stick_band_rad_s"]


@dataclass(frozen=True)
class Section:
    """A uniform section of the string. Defaults: the paper's steel."""

    length_m: float
    """Length, m."""
    outer_diameter_m: float
    """Outer diameter, m."""
    inner_diameter_m: float
    """Inner (bore) diameter, m (0 for a solid shaft); must be below the outer diameter."""
    density_kg_m3: float = _SEC["density_kg_m3"]
    """Density, kg/m³."""
    shear_modulus_pa: float = _SEC["shear_modulus_pa"]
    """Shear modulus G, Pa."""
    n_elements: int = _SEC["n_elements"]
    """Number of equal two-node finite elements."""

    def __post_init__(self) -> None:
        _native.check_section(self)

    @property
    def polar_moment_m4(self) -> float:
        """J = π(D⁴ − d⁴)/32, m⁴."""
        return float(np.pi / 32.0 * (self.outer_diameter_m**4 - self.inner_diameter_m**4))

    @property
    def stiffness_nm_per_rad(self) -> float:
        """Torsional stiffness of the whole section GJ/L, N·m/rad."""
        return self.shear_modulus_pa * self.polar_moment_m4 / self.length_m

    @property
    def inertia_kg_m2(self) -> float:
        """Mass moment of inertia of the whole section ρJL, kg·m²."""
        return self.density_kg_m3 * self.polar_moment_m4 * self.length_m

    @property
    def wave_speed_m_s(self) -> float:
        """Torsional wave speed sqrt(G/ρ), m/s."""
        return float(np.sqrt(self.shear_modulus_pa / self.density_kg_m3))

    @property
    def impedance_nms_per_rad(self) -> float:
        """Characteristic torsional impedance J·sqrt(Gρ), N·m·s/rad."""
        return self.polar_moment_m4 * float(np.sqrt(self.shear_modulus_pa * self.density_kg_m3))


#: Table 1: 1000 m of 5" drill pipe (3.74" bore) in 20 elements.
PAPER_PIPE = Section(**_STR["sections"][0])
#: Table 1: 200 m of 9" drill collars (3" bore) in 10 elements.
PAPER_COLLAR = Section(**_STR["sections"][1])


@dataclass(frozen=True)
class DrillString:
    """The string, sections listed from the top to the bit. Default: Table 1 of the paper."""

    sections: tuple[Section, ...] = (PAPER_PIPE, PAPER_COLLAR)
    """The sections from the top to the bit (by default Table 1's drill pipe over its collars)."""
    tip_inertia_kg_m2: float = _STR["tip_inertia_kg_m2"]
    """A lumped inertia at the bit node, kg·m² (0 in the paper)."""

    def __post_init__(self) -> None:
        if isinstance(self.sections, (str, bytes)) or not hasattr(self.sections, "__iter__"):
            raise TypeError(f"sections must be a sequence of stickslip.Section, got {self.sections!r} "
                            f"({type(self.sections).__name__})")
        object.__setattr__(self, "sections", tuple(self.sections))
        for i, s in enumerate(self.sections):
            if not isinstance(s, Section):
                raise TypeError(f"sections[{i}] must be a stickslip.Section, got {s!r}")
        _native.check_string(self)

    @property
    def length_m(self) -> float:
        return float(sum(s.length_m for s in self.sections))

    @property
    def n_elements(self) -> int:
        return sum(s.n_elements for s in self.sections)

    @property
    def compliance_rad_per_nm(self) -> float:
        """Static torsional compliance from top to bit, Σ L/(GJ), rad/(N·m)."""
        return float(sum(1.0 / s.stiffness_nm_per_rad for s in self.sections))


@dataclass(frozen=True)
class BitRock:
    """The bit-rock interaction, eqs. 4-7 and 13. Defaults: Table 2 as reconstructed.

    Bit torque ``T = a + b sin(Nωt) + T1 + ξ``; ``T1 = W r_b μ`` is the friction
    torque with the kinetic law ``μ2 = μ_cb + (μ_sb − μ_cb) exp(−γ_b |u|)`` and
    the static coefficient ``μ1`` in the stick band ``|u| ≤ e``;
    ``ξ_i = sqrt(2πS/Δt) U_i``, ``U_i`` standard normal.

    ``stick_law`` chooses what happens inside the band:

    * ``"paper"``: eqs. 5-6 as written, a constant torque ``W r_b μ1``. One step of
      that torque moves the bit by more than ``e``, so the paper's "stick" is a
      step-scale chatter of ``u`` between 0 and a few rad/s that creeps; compare
      it with other runs only statistically.
    * ``"karnopp"``: the bit is held at the rock's speed (``u = 0`` exactly) by
      whatever torque that takes, as long as it is within ``W r_b μ1``; beyond
      that it slips. Converges with Δt; the physical choice.
    """

    cutting_torque_nm: float = _BIT['cutting_torque_nm']
    """a: mean cutting torque, N·m."""
    cutting_ripple_nm: float = _BIT['cutting_ripple_nm']
    """b: amplitude of the cutting ripple, N·m."""
    n_cutters: float = _BIT['n_cutters']
    """N: number of cutters (ripple frequency Nω)."""
    wob_n: float = _BIT['wob_n']
    """W: weight on bit, N."""
    bit_radius_m: float = _BIT['bit_radius_m']
    """r_b: effective bit radius, m."""
    mu_static: float = _BIT['mu_static']
    """μ1: static friction coefficient."""
    mu_sb: float = _BIT['mu_sb']
    """μ_sb of eq. 7 (μ2 at u = 0)."""
    mu_cb: float = _BIT['mu_cb']
    """μ_cb of eq. 7 (Coulomb level)."""
    gamma_b_s_per_rad: float = _BIT['gamma_b_s_per_rad']
    """γ_b of eq. 7, s/rad."""
    stick_band_rad_s: float = _BIT['stick_band_rad_s']
    """e of eq. 6: half-width of the stick band, rad/s."""
    noise_intensity: float = _BIT['noise_intensity']
    """S of eq. 13: spectral intensity of the white-noise torque, (N·m)²·s/rad."""
    stick_law: StickLaw = _BIT["stick_law"]
    """"paper" or "karnopp" (see the class docstring)."""

    def __post_init__(self) -> None:
        _native.check_bit(self)

    def mu_kinetic(self, u_rad_s: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Kinetic friction coefficient μ2 of eq. 7 at relative speed ``u_rad_s``."""
        return self.mu_cb + (self.mu_sb - self.mu_cb) * np.exp(-self.gamma_b_s_per_rad * np.abs(u_rad_s))


@dataclass(frozen=True)
class DragBit:
    """The drag bit of Richard, Germay & Detournay (2007) for ``bit_model="rgd"`` (see
    ``docs/rgd.md``): cutting forces ``W_c = aζε d``, ``T_c = ½a²ε d`` from the depth of cut per
    revolution ``d = n d_n`` (``d_n`` the bit's advance in one blade passage, a state-dependent
    delay), and wear-flat contact ``W_f ≤ n a ℓ σ``, ``T_f = ½μγa W_f`` while the bit advances.
    Defaults: a typical drag bit in a moderately strong rock."""

    n_blades: int = _DB["n_blades"]
    """n: number of blades."""
    bit_radius_m: float = _DB["bit_radius_m"]
    """a: bit radius, m."""
    intrinsic_specific_energy_pa: float = _DB["intrinsic_specific_energy_pa"]
    """ε: intrinsic specific energy of the rock, Pa (60–100 MPa typical)."""
    cutting_force_ratio: float = _DB["cutting_force_ratio"]
    """ζ: ratio of the vertical to the horizontal cutting force (0.6–0.8)."""
    wear_flat_length_m: float = _DB["wear_flat_length_m"]
    """ℓ: wear-flat length of one blade, m."""
    contact_stress_pa: float = _DB["contact_stress_pa"]
    """σ: contact stress on the wear flats, Pa."""
    friction_coefficient: float = _DB["friction_coefficient"]
    """μ: friction coefficient at the wear flats (constant: no velocity weakening)."""
    bit_geometry_factor: float = _DB["bit_geometry_factor"]
    """γ: bit geometry factor of the friction torque."""
    history_points: int = _DB["history_points"]
    """Points of the rock-surface history per blade sector (the delay buffer: 8·(points + 2)
    bytes per sample or environment)."""

    def __post_init__(self) -> None:
        _native.check_drag_bit(self)


@dataclass(frozen=True)
class AxialString:
    """The string's axial properties for ``bit_model="rgd"``: axial finite elements on the
    torsional mesh (consistent mass, or mixed with lumped mass by :attr:`mass_lumping`; stiffness EA/l), gravity, Rayleigh damping
    ``C_a = α_a M_a + β_a K_a``."""

    young_modulus_pa: float = _AX["young_modulus_pa"]
    """E of every section, Pa."""
    gravity_m_s2: float = _AX["gravity_m_s2"]
    """g along the (vertical) string, m/s²."""
    alpha_per_s: float = _AX["alpha_per_s"]
    """α_a of the axial damping, 1/s."""
    beta_s: float = _AX["beta_s"]
    """β_a of the axial damping, s."""
    mass_lumping: float = _AX["mass_lumping"]
    """The share λ of lumped mass in each element's mass matrix, ``(1 − λ) M_consistent + λ M_lumped``,
    in [0, 1]: 0 the consistent mass (frequencies high by ``(kh)²/24``), ½ the mixed mass whose leading
    error cancels (``docs/rgd.md``)."""

    def __post_init__(self) -> None:
        _native.check_axial(self)


@dataclass(frozen=True)
class Hook:
    """The top's axial boundary condition in the paper frame with ``bit_model="rgd"``:
    ``kind="speed"``, the top moves down at ``speed_m_s`` (the hoisting speed); ``kind="load"``,
    the top is free and carries the hook load ``load_n`` (upward). The WOB is a result."""

    kind: HookKind = _HK["kind"]
    speed_m_s: float = _HK["speed_m_s"]
    """The top's downward speed with ``kind="speed"``, m/s."""
    load_n: float = _HK["load_n"]
    """The hook load with ``kind="load"``, N."""

    def __post_init__(self) -> None:
        _native.check_hook(self)


@dataclass(frozen=True)
class Params:
    """Everything a simulation needs. Defaults: the paper's Tables 1-2 (as reconstructed)."""

    string: DrillString = field(default_factory=DrillString)
    """The drill string (default: Table 1)."""
    bit: BitRock = field(default_factory=BitRock)
    """The bit-rock law (default: Table 2, the paper's stick law)."""
    rock_speed_rad_s: float = _PAR['rock_speed_rad_s']
    """ω: the rock's rotary speed in the paper's frame, rad/s."""
    alpha_per_s: float = _PAR['alpha_per_s']
    """α of C = αM + βK, 1/s."""
    beta_s: float = _PAR['beta_s']
    """β of C = αM + βK, s."""
    dt_s: float = _PAR['dt_s']
    """Time step Δt, s; must be below the stability limit 2/ω_max (see :func:`stability_limit`)."""
    duration_s: float = _PAR['duration_s']
    """Simulated time, s."""
    bit_model: BitModel = _PAR["bit_model"]
    """The bit law: ``"paper"`` (the default: :attr:`bit`) or ``"rgd"``, the coupled
    axial–torsional string with the drag bit (:attr:`drag_bit`, :attr:`axial`, :attr:`hook`; of
    :attr:`bit` only ``noise_intensity`` is used, on the wear-flat friction). With ``"rgd"``,
    :func:`simulate` also returns :attr:`Trajectory.axial`; :func:`monte_carlo` runs one coupled
    path per sample (its twist at the bit and rotary speed Ω in the same statistics; sample 0
    is :func:`simulate`'s path with the same seed)."""
    drag_bit: DragBit = field(default_factory=DragBit)
    """The drag bit of ``bit_model="rgd"``."""
    axial: AxialString = field(default_factory=AxialString)
    """The axial string of ``bit_model="rgd"``."""
    hook: Hook = field(default_factory=Hook)
    """The hook of ``bit_model="rgd"`` (by default the top moves down at a constant speed)."""

    def __post_init__(self) -> None:
        for name, cls in (("string", DrillString), ("bit", BitRock), ("drag_bit", DragBit),
                          ("axial", AxialString), ("hook", Hook)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"{name} must be a stickslip.{cls.__name__}, got {getattr(self, name)!r}")
        _native.check_params(self)

    @property
    def n_steps(self) -> int:
        """Number of time steps, round(duration_s / dt_s)."""
        return max(1, math.floor(self.duration_s / self.dt_s + 0.5))  # as the core: half away from zero

    def with_bit(self, **changes: object) -> Params:
        """A copy with fields of :attr:`bit` changed, e.g. ``p.with_bit(stick_law="karnopp")``."""
        return dataclasses.replace(self, bit=dataclasses.replace(self.bit, **changes))  # type: ignore[arg-type]


@dataclass(frozen=True)
class PdfGrid:
    """The (q, u) grid of the densities of eqs. 14-15."""

    q_min_rad: float
    q_max_rad: float
    n_q: int
    u_min_rad_s: float
    u_max_rad_s: float
    n_u: int

    @property
    def q_edges_rad(self) -> NDArray[np.float64]:
        return np.linspace(self.q_min_rad, self.q_max_rad, self.n_q + 1)

    @property
    def u_edges_rad_s(self) -> NDArray[np.float64]:
        return np.linspace(self.u_min_rad_s, self.u_max_rad_s, self.n_u + 1)


@dataclass(frozen=True)
class Events:
    """Stick-phase boundaries, ordered by sample then time.

    A phase change counts once it has lasted ``min_phase_s`` and is dated at
    its first step. ``entering`` is True where the bit enters stick (slip → stick).
    """

    sample: NDArray[np.uint32]
    entering: NDArray[np.bool_]
    time_s: NDArray[np.float64]
    displacement_rad: NDArray[np.float64]
    """Bit displacement q at the event, rad."""

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def of_sample(self, i: int) -> Events:
        m = self.sample == i
        return Events(self.sample[m], self.entering[m], self.time_s[m], self.displacement_rad[m])


_R = TypeVar("_R", bound="DataclassInstance")


def _from_native(cls: type[_R], d: dict[str, Any], prefix: str = "", **given: Any) -> _R:
    """A result dataclass from a native result dictionary: each field not ``given`` is the
    entry of its own name (after ``prefix``), as the Rust core names it."""
    return cls(**given, **{f.name: d[prefix + f.name] for f in dataclasses.fields(cls) if f.name not in given})


def _events(d: dict[str, Any]) -> Events:
    return _from_native(Events, d, "event_")


@dataclass(frozen=True)
class Trajectory:
    """One sample path, recorded at ``t_s = i·Δt`` for every ``record_every``-th step."""

    t_s: NDArray[np.float64]
    bit_displacement_rad: NDArray[np.float64]
    """q_bit: twist of the string at the bit, rad."""
    bit_relative_velocity_rad_s: NDArray[np.float64]
    """u = ω − q̇_bit (backward difference, as the friction law reads it), rad/s."""
    stuck: NDArray[np.bool_]
    """The stick indicator: Karnopp's stick decision, or for the paper law a mean |u|
    over ``min_phase_s`` (|mean u|) of at most ``paper_stick_band_rad_s``."""
    bit_torque_nm: NDArray[np.float64]
    """Total bit torque T applied over the step, N·m."""
    surface_torque_nm: NDArray[np.float64]
    """Elastic torque in the top element (what a surface sensor reads), N·m."""
    events: Events
    """Stick-phase boundaries detected at every step (not only the recorded ones)."""
    params: Params
    seed: int
    axial: AxialTrack | None = None
    """The axial side with ``bit_model="rgd"`` (``u`` is then the bit's rotary speed Ω and the
    events are the drag bit's exact stick decisions), else None."""


@dataclass(frozen=True)
class AxialTrack:
    """The axial side of a path with ``bit_model="rgd"``, at the same records as the trajectory."""

    bit_depth_m: NDArray[np.float64]
    """U: the bit's depth (downwards), m."""
    bit_axial_speed_m_s: NDArray[np.float64]
    """U̇: the bit's axial speed (downwards), m/s."""
    depth_of_cut_m: NDArray[np.float64]
    """d = n d_n: the depth of cut per revolution (negative: off bottom), m."""
    wob_n: NDArray[np.float64]
    """W: the weight on bit the bit law returns, N."""
    hook_load_n: NDArray[np.float64]
    """The hook load (prescribed, or the top element's tension plus the top node's weight), N."""
    contact: NDArray[np.bool_]
    """Whether the bit touches the rock."""
    contact_loss_time_s: NDArray[np.float64]
    """Every loss of contact (bit bounce), from every step, s."""

    def rop_m_s(self, t_s: NDArray[np.float64], from_s: float = 0.0) -> float:
        """The ROP, the bit's mean axial advance rate from ``from_s`` on, m/s."""
        i = int(np.searchsorted(t_s, from_s))
        return float((self.bit_depth_m[-1] - self.bit_depth_m[i]) / (t_s[-1] - t_s[i]))


@dataclass(frozen=True)
class MonteCarloResult:
    """Statistics of ``n_samples`` independent sample paths (Figs. 5-9 of the paper)."""

    n_samples: int
    t_s: NDArray[np.float64]
    mean_displacement_rad: NDArray[np.float64]
    std_displacement_rad: NDArray[np.float64]
    mean_relative_velocity_rad_s: NDArray[np.float64]
    std_relative_velocity_rad_s: NDArray[np.float64]
    stuck_fraction: NDArray[np.float64]
    """Share of samples stuck at each time."""
    snapshot_t_s: NDArray[np.float64]
    snapshot_displacement_rad: NDArray[np.float64]
    """[snapshot, sample]."""
    snapshot_relative_velocity_rad_s: NDArray[np.float64]
    snapshot_stuck: NDArray[np.bool_]
    pdf_grid: PdfGrid | None
    pdf_slip: NDArray[np.float64] | None
    """Eq. 14: [snapshot, q bin, u bin], density per rad·(rad/s)."""
    pdf_stick: NDArray[np.float64] | None
    """Eq. 15: [snapshot, q bin], density per rad."""
    events: Events
    path_t_s: NDArray[np.float64]
    path_displacement_rad: NDArray[np.float64]
    """[sample, path time] (empty unless ``path_window_s`` was given)."""
    path_relative_velocity_rad_s: NDArray[np.float64]
    rop_m_s: NDArray[np.float64]
    """[sample] with ``bit_model="rgd"``: the ROP, the bit's mean axial advance rate over the run
    ``(U(t_end) − U(0))/t_end``, m/s (empty with the paper's law, which has no axial motion)."""
    mean_wob_n: NDArray[np.float64]
    """[sample] with ``bit_model="rgd"``: the weight on bit averaged over every step, N."""
    contact_loss_count: NDArray[np.uint64]
    """[sample] with ``bit_model="rgd"``: how often the bit lost contact with the rock (bounce)."""
    off_bottom_fraction: NDArray[np.float64]
    """[sample] with ``bit_model="rgd"``: the share of the steps the bit spent off bottom."""
    params: Params
    seed: int


@dataclass(frozen=True)
class Modes:
    """Natural frequencies and mass-normalised mode shapes of the string clamped at the top."""

    omega_rad_s: NDArray[np.float64]
    shapes: NDArray[np.float64]
    """[node below the top, mode]; the largest entry of each mode is positive."""
    node_depth_m: NDArray[np.float64]
    """Depth of every node including the top (0) m; shapes start at the second node."""

    @property
    def frequency_hz(self) -> NDArray[np.float64]:
        return self.omega_rad_s / (2.0 * np.pi)


def invalid_parameter(field: str, value: float, allowed: str) -> InvalidParameterError:
    """An :class:`InvalidParameterError` with its ``field``, ``value`` and ``allowed`` attributes."""
    e = InvalidParameterError(f"{field} = {value!r} is invalid: {allowed}")
    e.field, e.value, e.allowed = field, value, allowed
    return e


def _check_int(name: str, v: object, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {v!r} ({type(v).__name__})")
    iv = int(v)
    if not lo <= iv <= hi:
        raise invalid_parameter(name, iv, f"must be an integer in [{lo}, {hi}]")
    return iv


def _check_float(name: str, v: object, lo: float = 0.0) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {v!r} ({type(v).__name__})")
    fv = float(v)
    if not np.isfinite(fv) or fv < lo:
        raise invalid_parameter(name, fv, f"must be a finite number >= {lo}")
    return fv


_SEED_MAX = 2**64 - 1
#: The ranges of a density grid's fields that have a row (its bin counts), as the core checks them.
_GRID_BOUNDS: dict[str, dict[str, Any]] = _native.FIELD_BOUNDS["PdfGrid"]
#: ``record_every``'s range (the same row for ``simulate`` and ``monte_carlo``).
_RECORD_EVERY = tuple(int(_native.FIELD_BOUNDS["simulate"]["record_every"][k]) for k in ("min", "max"))


def simulate(
    params: Params | None = None,
    *,
    seed: int = 0,
    record_every: int = _SIM["record_every"],
    min_phase_s: float = _SIM["min_phase_s"],
    paper_stick_band_rad_s: float = PAPER_STICK_BAND_RAD_S,
) -> Trajectory:
    """Simulate one sample path from rest (q = 0, q̇ = 0: the bit first slides at ω).

    ``seed`` selects the noise stream: the path equals sample 0 of
    :func:`monte_carlo` with the same seed, bit for bit. Set
    ``params.bit.noise_intensity = 0`` for the deterministic case. The GIL is
    released while it runs.
    """
    p = params if params is not None else Params()
    seed = _check_int("seed", seed, 0, _SEED_MAX)
    record_every = _check_int("record_every", record_every, *_RECORD_EVERY)
    min_phase_s = _check_float("min_phase_s", min_phase_s)
    band = _check_float("paper_stick_band_rad_s", paper_stick_band_rad_s)
    d = _native.simulate(p, seed, record_every, min_phase_s, band)
    axial = _from_native(AxialTrack, d) if p.bit_model == "rgd" else None
    return _from_native(Trajectory, d, events=_events(d), params=p, seed=seed, axial=axial)


def monte_carlo(
    params: Params | None = None,
    *,
    n_samples: int = _MC["n_samples"],
    seed: int = 0,
    record_every: int = _MC["record_every"],
    snapshot_times_s: Sequence[float] = (),
    pdf_grid: PdfGrid | None = None,
    path_window_s: tuple[float, float] | None = None,
    min_phase_s: float = _MC["min_phase_s"],
    paper_stick_band_rad_s: float = _MC["paper_stick_band_rad_s"],
    progress: bool | Callable[[int], object] = False,
) -> MonteCarloResult:
    """Run ``n_samples`` independent sample paths in parallel and reduce them.

    Sample ``s`` draws its noise from its own stream ``(seed, s)``; the results
    are bit-identical whatever the number of threads (set ``RAYON_NUM_THREADS``
    to choose it). Statistics are taken every ``record_every`` steps; every
    sample's state is kept at ``snapshot_times_s`` (s, increasing) and, with a
    ``pdf_grid``, turned into the densities of eqs. 14-15; with
    ``path_window_s = (t0, t1)`` every sample's path inside that window is kept.
    ``progress=True`` shows a progress bar; a callable receives the number of
    finished samples. Ctrl-C cancels the run (KeyboardInterrupt).

    With ``bit_model="rgd"`` every sample is the coupled axial–torsional path of
    :func:`simulate` on stream ``(seed, s)`` (one scalar path per sample, samples in parallel
    over chunks; ``docs/rgd.md``): ``u`` is the bit's rotary speed Ω and the stick indicator the
    drag bit's exact decision. The axial side (ROP, WOB, contact losses) is per path, in
    :func:`simulate`.
    """
    p = params if params is not None else Params()
    args = _mc_args(p, n_samples, seed, record_every, snapshot_times_s, pdf_grid, path_window_s, min_phase_s,
                    paper_stick_band_rad_s)
    bar = None
    callback: Callable[[int], object] | None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_samples, unit="sample", desc=f"Monte Carlo ω={p.rock_speed_rad_s:g} rad/s")

        def callback(done: int) -> None:
            bar.n = done
            bar.refresh()

    elif callable(progress):
        callback = progress
    else:
        callback = None
    try:
        d = _native.monte_carlo(p, args, callback)
    finally:
        if bar is not None:
            bar.close()
    return _mc_result(d, p, args[1], pdf_grid)


_McArgs = tuple[
    int, int, int, list[float], "tuple[float, float, int, float, float, int] | None", "tuple[float, float] | None",
    float, float,
]


def _mc_args(
    p: Params,
    n_samples: int,
    seed: int,
    record_every: int,
    snapshot_times_s: Sequence[float],
    pdf_grid: PdfGrid | None,
    path_window_s: tuple[float, float] | None,
    min_phase_s: float,
    paper_stick_band_rad_s: float,
) -> _McArgs:
    """The checked positional arguments of the native Monte Carlo functions (after ``params``)."""
    n_samples = _check_int("n_samples", n_samples, 1, int(MC_LIMITS["n_samples"]))
    seed = _check_int("seed", seed, 0, _SEED_MAX)
    record_every = _check_int("record_every", record_every, *_RECORD_EVERY)
    if isinstance(snapshot_times_s, (str, bytes)) or not hasattr(snapshot_times_s, "__iter__"):
        raise TypeError(f"snapshot_times_s must be a sequence of times in s, got {snapshot_times_s!r}")
    snaps = [_check_float(f"snapshot_times_s[{i}]", t) for i, t in enumerate(snapshot_times_s)]
    grid = None
    if pdf_grid is not None:
        if not isinstance(pdf_grid, PdfGrid):
            raise TypeError(f"pdf_grid must be a stickslip.PdfGrid, got {pdf_grid!r}")
        # in the order of the fields: the bin counts in the ranges of their rows, the edges any finite value
        checked: list[float] = []
        for f in dataclasses.fields(PdfGrid):
            name, v, b = f"pdf_grid.{f.name}", getattr(pdf_grid, f.name), _GRID_BOUNDS.get(f.name)
            if b is None:
                checked.append(_check_float(name, v, -math.inf))
            else:
                checked.append(_check_int(name, v, int(b["min"]), int(b["max"])))
        grid = cast("tuple[float, float, int, float, float, int]", tuple(checked))
    window = None
    if path_window_s is not None:
        try:
            t0, t1 = path_window_s
        except (TypeError, ValueError):
            raise TypeError(f"path_window_s must be a pair (t0, t1) in s, got {path_window_s!r}") from None
        window = (_check_float("path_window_s[0]", t0), _check_float("path_window_s[1]", t1))
    min_phase_s = _check_float("min_phase_s", min_phase_s)
    band = _check_float("paper_stick_band_rad_s", paper_stick_band_rad_s)

    return (n_samples, seed, record_every, snaps, grid, window, min_phase_s, band)


def _mc_result(d: dict[str, Any], p: Params, seed: int, pdf_grid: PdfGrid | None) -> MonteCarloResult:
    """The native result dictionary as a :class:`MonteCarloResult`."""
    # the densities only with a grid
    return _from_native(MonteCarloResult, d, pdf_grid=pdf_grid, pdf_slip=d.get("pdf_slip"),
                        pdf_stick=d.get("pdf_stick"), events=_events(d), params=p, seed=seed)


def natural_frequencies(string: DrillString | None = None) -> Modes:
    """Natural frequencies (rad/s, ascending) and mode shapes of the string clamped at the top
    and free at the bit: the generalised eigenproblem K φ = ω² M φ of the FE model."""
    s = string if string is not None else DrillString()
    d = _native.modes(s)
    return Modes(omega_rad_s=d["omega_rad_s"], shapes=d["shapes"], node_depth_m=d["node_depth_m"])


def stability_limit(params: Params | DrillString | None = None) -> float:
    """The central-difference stability limit 2/ω_max of eq. 10, s (Δt must be below it)."""
    if isinstance(params, DrillString):
        return 2.0 / float(_native.omega_max(params))
    p = params if params is not None else Params()
    return float(_native.stability_limit(p)[0])
