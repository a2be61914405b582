"""Model parameters: frozen, validated dataclasses, presets, and their flat runtime vector.

Every field carries its unit and valid range in ``metadata`` and is checked in
``__post_init__``. Vary parameters with :func:`dataclasses.replace` (re-validated) or
:func:`with_overrides` (by name, from a file or ``key=value`` strings).

The model equations (:mod:`fowalk.model.equations`) never see the dataclass: they read a flat
``float64`` vector indexed by :class:`P`, built by :meth:`WalkerParams.vector`. The same
vector feeds the reference engine, the compiled engine and CasADi, so a parameter is
always a runtime value and never a compiled-in constant.

Presets cite their source; every value the paper leaves open is a field whose default
and source are listed in ``docs/model.md``.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "MODELS",
    "PRESETS",
    "P",
    "ParameterError",
    "Range",
    "WalkerParams",
    "load_overrides",
    "on_gait",
    "preset",
    "retraction_coefficients",
    "with_overrides",
]

#: Model kinds sharing one set of code paths.
MODELS = ("ankle", "point-foot", "bslip")
ANKLE_READINGS = ("vertical-neutral", "touchdown-neutral")
STARTUP_PROFILES = ("own", "case2")
#: What "fixed foot placement" holds fixed (docs/model.md §4): the swing-heel target ahead
#: of the mass (today's), the step from the stance leg's anchor, or the inter-leg angle.
FP_FROZEN_READINGS = ("com", "stance-foot", "leg-angle")
#: The forward velocity the placement law reads: the instantaneous one (today's) or the one
#: sampled at the swing leg's lift-off (kept in that leg's anchor slot through the swing).
FP_VELOCITY_READINGS = ("instantaneous", "liftoff")
#: The Case 2 start-up schedule: Table 1 Case 2 leg stiffness TD/SS/PO (N/m), damping ratio
#: TD/SS/PO, ankle stiffness TD/SS (N m/rad), and Case 2's placement gain k_v (s).
CASE2_PROFILES = (9000.0, 14000.0, 14000.0, 0.01, 0.08, 0.1, 200.0, 440.0, 0.30)


class ParameterError(ValueError):
    """A parameter value, key or file is invalid; the message names field, value and range."""


@dataclass(frozen=True)
class Range:
    """The valid values of one number: an interval, its unit, and whether it is an integer.

    One declaration serves the parameter fields (their ``metadata["valid"]``) and the
    command-line options (:class:`fowalk.cli.common.Option`), and :meth:`check` is the one
    test both go through, so a bad value gets the same message wherever it comes from.

    Parameters
    ----------
    lo, hi : float
        The ends of the interval (``math.inf`` for no upper end).
    unit : str
        Unit of the value (``""`` for a count).
    open_lo, open_hi : bool
        Whether ``lo`` and ``hi`` themselves are excluded (an infinite end always is).
    integer : bool
        The value must be an integer (``bool`` is not one).
    also : tuple of float
        Single valid values outside the interval (``--jobs -1``: all cores).
    """

    lo: float
    hi: float
    unit: str = ""
    open_lo: bool = False
    open_hi: bool = False
    integer: bool = False
    also: tuple[float, ...] = ()

    def __str__(self) -> str:
        """The interval as text, e.g. ``(0, 100000]`` or ``-1 or [1, inf)``."""
        lo = "(" if self.open_lo or math.isinf(self.lo) else "["
        hi = ")" if self.open_hi or math.isinf(self.hi) else "]"
        txt = f"{lo}{self.lo:g}, {self.hi:g}{hi}"
        return " or ".join([*(f"{v:g}" for v in self.also), txt])

    def contains(self, v: float) -> bool:
        """Whether the number ``v`` lies in the interval or is one of ``also``."""
        if v in self.also:
            return True
        above = v > self.lo if self.open_lo else v >= self.lo
        below = v < self.hi if self.open_hi else v <= self.hi
        return above and below

    def check(self, name: str, value: Any) -> Any:
        """Return ``value`` if it is valid, else raise :class:`ParameterError`.

        The message names ``name``, ``value`` (its ``repr``) and the valid range with unit.
        NaN, infinities, strings, ``None``, ``bool`` and (for an integer range) non-integers
        are refused.
        """
        unit = f" {self.unit}" if self.unit else ""
        if self.integer:
            ok_type = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
            kind = "an integer"
        else:
            ok_type = isinstance(value, int | float | np.floating | np.integer) and not isinstance(
                value, bool | np.bool_
            )
            kind = "a finite number"
        # a Python int may be too large for a float: compare it exactly, not via float()
        finite = ok_type and (isinstance(value, int) or math.isfinite(float(value)))
        if not finite:
            what = f" ({self.unit})" if self.unit else ""
            raise ParameterError(f"{name} = {value!r} is not {kind}{what}; valid range {self}")
        if not self.contains(value if isinstance(value, int) else float(value)):
            raise ParameterError(
                f"{name} = {value!r}{unit} is out of range; valid range {self}{unit}"
            )
        return value


def _f(
    default: float,
    unit: str,
    lo: float,
    hi: float,
    doc: str,
    *,
    open_lo: bool = False,
    source: str | None = None,
):
    """A float field with unit, closed range ``[lo, hi]`` (``(lo, hi]`` if ``open_lo``);
    ``source`` quotes the paper's sentence a reading interprets (``metadata["source"]``)."""
    md = {"unit": unit, "range": (lo, hi), "open_lo": open_lo, "doc": doc,
          "valid": Range(lo, hi, unit, open_lo=open_lo)}  # fmt: skip
    if source:
        md["source"] = source
    return field(default=default, metadata=md)


def _choice(default: str, choices: tuple[str, ...], doc: str, *, source: str | None = None):
    md = {"choices": choices, "doc": doc}
    if source:
        md["source"] = source
    return field(default=default, metadata=md)


def _flag(default: bool, doc: str):
    return field(default=default, metadata={"bool": True, "doc": doc})


@dataclass(frozen=True)
class WalkerParams:
    """Parameters of the forced-oscillation walker (ankle, point-foot) and the bipedal SLIP.

    Units are in each field's metadata (``WalkerParams.describe()`` lists them). Phases
    are fractions of a leg's clock period ``stride_time_s``; phase 0 is the nominal
    touchdown of that leg, the two legs' clocks are half a period apart.
    """

    model: str = _choice("ankle", MODELS, "model kind")
    # --- body and legs -------------------------------------------------------------
    mass_kg: float = _f(75.0, "kg", 0.0, 1e4, "point mass m (Table 1)", open_lo=True)
    gravity_mps2: float = _f(9.81, "m/s^2", 0.0, 100.0, "gravitational acceleration")
    leg_length_m: float = _f(1.0, "m", 0.0, 10.0, "rest leg length L0 (Table 1)", open_lo=True)
    # --- clock and rest-length oscillation (Eq. 1, Fig. 3) ---------------------------
    stride_time_s: float = _f(1.15, "s", 0.0, 10.0, "clock period T (Table 1)", open_lo=True)
    clock_phase0: float = _f(0.0, "1", 0.0, 1.0, "left leg's clock phase at t = 0")
    retraction_m: float = _f(0.2, "m", 0.0, 0.9, "max rest-length retraction a (tex source)")
    retraction_start_phase: float = _f(
        0.5, "1", 0.05, 0.95, "phase where retraction starts (paper: half period)"
    )
    retraction_stitch_phase: float = _f(
        0.75, "1", 0.06, 0.99, "phase of the C3 stitch = deepest retraction (half-sine: 0.75)"
    )
    # --- leg stiffness and damping through stance (Table 1, Fig. 7) -----------------
    k_td_Npm: float = _f(9000.0, "N/m", 0.0, 1e7, "leg stiffness at touchdown", open_lo=True)
    k_ss_Npm: float = _f(14000.0, "N/m", 0.0, 1e7, "leg stiffness in stance", open_lo=True)
    k_po_Npm: float = _f(14000.0, "N/m", 0.0, 1e7, "leg stiffness at push-off", open_lo=True)
    zeta_td: float = _f(0.01, "1", 0.0, 5.0, "leg damping ratio at touchdown")
    zeta_ss: float = _f(0.08, "1", 0.0, 5.0, "leg damping ratio in stance")
    zeta_po: float = _f(0.1, "1", 0.0, 5.0, "leg damping ratio at push-off")
    profile_ss_phase: float = _f(
        0.12, "1", 0.01, 0.45, "phase by which TD values have become SS values (end of loading)"
    )
    profile_po_phase: float = _f(
        0.5, "1", 0.05, 0.74, "phase by which SS values have become PO values (nominal heel-off)"
    )
    stiffness_timing_blend: float = _f(
        0.0,
        "1",
        0.0,
        1.0,
        "what times the TD/SS/PO values: 0 the clock-phase profiles, 1 the contact phases "
        "(TD in loading double support, SS after, PO from heel-off), mixed in between",
        source="the paper: 'constant stiffness values to each distinct phases'; Fig. 7: "
        "'stiffness profiles ... at their distinct modes'",
    )
    # --- foot and ankle (Eqs. 2-4, Fig. 5) ---------------------------------------------
    foot_length_m: float = _f(0.26, "m", 0.0, 1.0, "heel-to-toe foot length L_f", open_lo=True)
    ka_td_Nmprad: float = _f(200.0, "N m/rad", 0.0, 1e5, "ankle stiffness at touchdown")
    ka_ss_Nmprad: float = _f(440.0, "N m/rad", 0.0, 1e5, "ankle stiffness in stance")
    ankle_reading: str = _choice(
        "vertical-neutral",
        ANKLE_READINGS,
        "foot-flat ankle torque: tau = -k_a*theta (tex comment) or -k_a*(theta - theta_td)",
        source="the small ankle moment right after touchdown was the small ankle stiffness "
        "adopted for this phase",
    )
    # Under "vertical-neutral" the neutral angle is b theta_td, so b = 0 is the tex comment
    # and b = 1 is "touchdown-neutral" (same equation, same section slots): continuation
    # can travel from one reading into the other. "touchdown-neutral" is b = 1 itself, so
    # a blend is refused there rather than silently ignored.
    ankle_neutral_blend: float = _f(
        0.0,
        "1",
        0.0,
        1.0,
        "foot-flat ankle torque -k_a*(theta - b*theta_td) under vertical-neutral "
        "(0: tex comment, 1: touchdown-neutral)",
        source="the small ankle moment right after touchdown was the small ankle stiffness "
        "adopted for this phase",
    )
    # The ankle is at the heel, so a toe lifted by the spring moves neither ankle nor leg;
    # the massless foot then carries no moment about the heel (no ankle moment), and its
    # toe comes down exactly where the spring's moment changes sign. The paper's contact
    # rule applied to the toe is therefore the unilateral spring tau = max(tau_bil, 0),
    # and the blend scales only the pulling side: (1 - u) tau_bil where tau_bil < 0.
    toe_unilateral_blend: float = _f(
        0.0,
        "1",
        0.0,
        1.0,
        "foot-flat ankle moment where the toe would pull (tau < 0) scaled by 1 - u "
        "(0: bilateral spring, 1: the toe lifts, heel-only contact)",
        source="a contact point (i.e., heel or toe) lifts off when its ground reaction "
        "force crosses zero",
    )
    pushoff_angle_deg: float = _f(30.0, "deg", 0.0, 80.0, "final push-off foot angle (Table 1)")
    pushoff_duration_frac: float = _f(
        0.2,
        "1",
        0.0,
        1.0,
        "push-off foot-angle rise time as a fraction of T (Table 1)",
        open_lo=True,
    )
    # The foot angle is theta_po s(w(u)) with s the quintic smoothstep, u = tau / t_po and
    # the time warp w(u) = u + kappa u (1 - u): monotone with w(0) = 0, w(1) = 1 for
    # |kappa| <= 1, so the foot still rises from rest to theta_po in t_po; kappa > 0 brings
    # the rotation forward, kappa < 0 delays it. kappa = 0 is w(u) = u + 0 = u exactly.
    pushoff_shape: float = _f(
        0.0,
        "1",
        -1.0,
        1.0,
        "push-off foot-angle shape: time warp u + kappa u (1 - u) of the quintic smoothstep "
        "(0: the smoothstep, > 0 earlier rotation, < 0 later)",
        source='"An example of bio-inspired feedforward trajectory of foot tilting at '
        'push-off" (Fig. 5)',
    )
    # --- foot placement (Raibert-type, velocity based) --------------------------------
    fp_feedback: bool = _flag(
        True, "velocity feedback on; off freezes the target at fp_frozen_dx_m"
    )
    fp_kv: float = _f(0.3, "s", -5.0, 5.0, "gain on forward velocity: dX = kv v + ke (v - vd) + c")
    fp_ke: float = _f(0.2, "s", -5.0, 5.0, "gain on velocity error")
    fp_offset_m: float = _f(0.0, "m", -1.0, 1.0, "constant offset c of the placement law")
    fp_frozen_dx_m: float = _f(0.35, "m", -1.0, 1.0, "swing-heel target ahead of CoM when frozen")
    fp_frozen_reading: str = _choice(
        "com",
        FP_FROZEN_READINGS,
        "what frozen placement holds fixed: the target dX ahead of the CoM (fp_frozen_dx_m), "
        "the step from the stance anchor (fp_frozen_step_m) or the inter-leg angle "
        "(fp_frozen_interleg_rad)",
        source='"we switched to unregulated fixed foot placement" (Sec. IV-C)',
    )
    fp_frozen_blend: float = _f(
        0.0,
        "1",
        0.0,
        1.0,
        "with fp_frozen_reading = com: weight of the stance-foot target (0 CoM, 1 stance foot)",
        source='"the desired touchdown position ... of the swing foot relative to the CoM"',
    )
    fp_velocity_reading: str = _choice(
        "instantaneous",
        FP_VELOCITY_READINGS,
        "forward velocity v of the placement law: instantaneous, or sampled at the swing "
        "leg's lift-off",
        source='"a class of foot placement functions based on the mass velocity" (Sec. II-B)',
    )
    fp_velocity_blend: float = _f(
        0.0,
        "1",
        0.0,
        1.0,
        "with fp_velocity_reading = instantaneous: weight of the lift-off velocity in v "
        "(0 instantaneous, 1 lift-off)",
        source='"a class of foot placement functions based on the mass velocity" (Sec. II-B)',
    )
    fp_frozen_step_m: float = _f(
        0.7, "m", -2.0, 2.0, "frozen swing-heel target ahead of the stance leg's anchor"
    )
    fp_frozen_interleg_rad: float = _f(
        0.6, "rad", -1.5, 1.5, "frozen swing-leg angle minus the stance leg's angle"
    )
    speed_target_mps: float = _f(1.2, "m/s", 0.0, 5.0, "desired forward speed vd after start-up")
    startup_speed_mps: float = _f(1.2, "m/s", 0.0, 5.0, "desired speed at t = 0 (start-up ramp)")
    startup_hold_s: float = _f(0.0, "s", 0.0, 1e3, "time the start-up speed is held")
    startup_ramp_s: float = _f(0.0, "s", 0.0, 1e3, "duration of the linear ramp to the target")
    startup_profiles: str = _choice(
        "own",
        STARTUP_PROFILES,
        "stance profiles and placement gain kv until the start-up ramp ends: the "
        "preset's own, or Case 2's (a start-up gain schedule, docs/model.md)",
    )
    # --- swing leg -----------------------------------------------------------------------
    swing_end_phase: float = _f(
        0.85, "1", 0.5, 1.0, "clock phase at which the swing angle reaches its target"
    )
    swing_min_duration_s: float = _f(0.05, "s", 0.0, 1.0, "shortest swing-angle transfer")
    swing_instant: bool = _flag(False, "swing leg jumps to its target angle (SLIP convention)")
    arm_block_start_phase: float = _f(0.5, "1", 0.0, 1.0, "touchdown disarmed from this phase")
    arm_block_end_phase: float = _f(0.75, "1", 0.0, 1.0, "... until this phase")
    arm_delay_s: float = _f(0.05, "s", 0.0, 1.0, "touchdown disarmed this long after lift-off")
    # --- outcome limits ---------------------------------------------------------------------
    floor_height_m: float = _f(0.5, "m", 0.0, 10.0, "the walker fell if the mass drops below")
    max_leg_length_m: float = _f(1.3, "m", 0.0, 10.0, "fell if a stance leg is longer than")
    strict_contact: bool = _flag(False, "a pulling toe force in foot-flat ends the run")
    strict_tol_bw: float = _f(0.0, "BW", 0.0, 1.0, "pulling force tolerated under strict contact")
    max_events_per_stride: float = _f(40.0, "1", 4.0, 1e4, "more events in one T means Zeno")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            validate_field(f, getattr(self, f.name))
        if self.retraction_stitch_phase <= self.retraction_start_phase:
            raise ParameterError(
                f"retraction_stitch_phase = {self.retraction_stitch_phase} must be greater than "
                f"retraction_start_phase = {self.retraction_start_phase} (valid: "
                f"({self.retraction_start_phase}, 0.99])"
            )
        c1, c2 = retraction_coefficients(self.retraction_start_phase, self.retraction_stitch_phase)
        u = np.linspace(0.0, 1.0, 401)
        shape = np.concatenate([np.polyval(c1[::-1], u), np.polyval(c2[::-1], u)])
        if shape.min() < -1e-9 or shape.max() > 1.0 + 1e-9:
            mid = 0.5 * (1.0 + self.retraction_start_phase)
            raise ParameterError(
                f"retraction_stitch_phase = {self.retraction_stitch_phase} makes the quintic "
                f"rest length overshoot [L0 - a, L0] (shape range [{shape.min():.3g}, "
                f"{shape.max():.3g}]); choose a stitch phase nearer the midpoint {mid:g} of "
                f"the retraction (the half-sine's stitch)"
            )
        if self.profile_po_phase <= self.profile_ss_phase:
            raise ParameterError(
                f"profile_po_phase = {self.profile_po_phase} must be greater than "
                f"profile_ss_phase = {self.profile_ss_phase} "
                f"(valid: ({self.profile_ss_phase}, 0.74])"
            )
        if self.arm_block_end_phase < self.arm_block_start_phase:
            raise ParameterError(
                f"arm_block_end_phase = {self.arm_block_end_phase} must be >= "
                f"arm_block_start_phase = {self.arm_block_start_phase}"
            )
        if self.ankle_reading == "touchdown-neutral" and self.ankle_neutral_blend != 0.0:
            raise ParameterError(
                f"ankle_neutral_blend = {self.ankle_neutral_blend} applies under ankle_reading "
                "= 'vertical-neutral'; 'touchdown-neutral' is the blend 1 itself (valid: 0 "
                "with 'touchdown-neutral', [0, 1] with 'vertical-neutral')"
            )
        if self.fp_frozen_blend != 0.0 and self.fp_frozen_reading != "com":
            raise ParameterError(
                f"fp_frozen_blend = {self.fp_frozen_blend} blends the com and stance-foot "
                f"targets; it needs fp_frozen_reading = 'com' (got "
                f"{self.fp_frozen_reading!r}; valid: 0 for the other readings)"
            )
        if self.fp_velocity_blend != 0.0 and self.fp_velocity_reading != "instantaneous":
            raise ParameterError(
                f"fp_velocity_blend = {self.fp_velocity_blend} blends the instantaneous and "
                f"lift-off velocities; it needs fp_velocity_reading = 'instantaneous' (got "
                f"{self.fp_velocity_reading!r}; valid: 0 for the other readings)"
            )
        if self.retraction_m >= self.leg_length_m:
            raise ParameterError(
                f"retraction_m = {self.retraction_m} must be below leg_length_m = "
                f"{self.leg_length_m} (valid: [0, {self.leg_length_m}))"
            )

    # ------------------------------------------------------------------------------------
    @classmethod
    def describe(cls) -> list[tuple[str, str, str, str]]:
        """Rows ``(name, unit, valid range or choices, description)`` for every field."""
        return describe_fields(cls)

    def to_dict(self) -> dict[str, Any]:
        """All fields as plain JSON-serialisable values."""
        return dataclasses.asdict(self)

    def vector(self) -> np.ndarray:
        """The flat runtime vector read by the model equations, shape ``(N_PARAMS,)``."""
        return _vector_cached(self)

    @property
    def touchdown_neutral_weight(self) -> float:
        """The weight ``b`` of the touchdown angle in the foot-flat ankle's neutral angle,
        ``tau = -k_a (theta - b theta_td)``: 1 under ``touchdown-neutral``, else
        ``ankle_neutral_blend``. Where it is positive the stance leg's touchdown angle is a
        state the future reads (a section coordinate)."""
        if self.ankle_reading == "touchdown-neutral":
            return 1.0
        return float(self.ankle_neutral_blend)

    @property
    def weight_N(self) -> float:
        """Body weight m g (N)."""
        return self.mass_kg * self.gravity_mps2


def describe_fields(cls: type) -> list[tuple[str, str, str, str]]:
    """Rows ``(name, unit, valid range or choices, description)`` for every field of the
    parameter dataclass ``cls`` (fields declared with their metadata: ``valid``, ``choices``
    or ``bool``, ``unit``, ``doc``)."""
    rows = []
    for f in dataclasses.fields(cls):
        md = f.metadata
        if "choices" in md:
            rng = " | ".join(md["choices"])
        elif md.get("bool"):
            rng = "true | false"
        else:
            rng = str(md["valid"])
        rows.append((f.name, md.get("unit", ""), rng, md.get("doc", "")))
    return rows


def validate_field(f: dataclasses.Field, value: Any) -> None:
    """Raise :class:`ParameterError` (naming field, value and valid range or choices) if
    ``value`` is not valid for the parameter field ``f``."""
    md = f.metadata
    if "choices" in md:
        if value not in md["choices"]:
            raise ParameterError(
                f"{f.name} = {value!r} is not valid; choose one of: {', '.join(md['choices'])}"
            )
        return
    if md.get("bool"):
        if not isinstance(value, bool | np.bool_):
            raise ParameterError(f"{f.name} = {value!r} is not valid; expected true or false")
        return
    if "valid" in md:
        md["valid"].check(f.name, value)


# ---------------------------------------------------------------------------------------
# Flat runtime vector
# ---------------------------------------------------------------------------------------
class P(enum.IntEnum):
    """Index of the runtime parameter vector read by :mod:`fowalk.model.equations`."""

    MODEL = 0  # 0 ankle, 1 point-foot, 2 bslip
    M = enum.auto()
    G = enum.auto()
    L0 = enum.auto()
    T = enum.auto()
    PHASE0 = enum.auto()
    A = enum.auto()
    RET_START = enum.auto()
    RET_STITCH = enum.auto()
    K_TD = enum.auto()
    K_SS = enum.auto()
    K_PO = enum.auto()
    Z_TD = enum.auto()
    Z_SS = enum.auto()
    Z_PO = enum.auto()
    PH_SS = enum.auto()
    PH_PO = enum.auto()
    LF = enum.auto()
    KA_TD = enum.auto()
    KA_SS = enum.auto()
    ANKLE_TD_NEUTRAL = enum.auto()  # b in tau = -ka (theta - b theta_td): 0 vertical, 1 touchdown
    TH_PO = enum.auto()  # rad
    T_PO = enum.auto()  # s
    FP_ON = enum.auto()
    FP_KV = enum.auto()
    FP_KE = enum.auto()
    FP_C = enum.auto()
    FP_FROZEN = enum.auto()
    FP_FROZEN_W = enum.auto()  # weight of the stance-foot target in the frozen dX (0: CoM)
    FP_FROZEN_STEP = enum.auto()  # m, ahead of the stance anchor
    FP_FROZEN_ANGLE = enum.auto()  # 1: the frozen target is the inter-leg angle
    FP_FROZEN_INTERLEG = enum.auto()  # rad
    V_TARGET = enum.auto()
    V_START = enum.auto()
    V_HOLD = enum.auto()
    V_RAMP = enum.auto()
    SW_END = enum.auto()
    SW_MIN = enum.auto()
    SW_INSTANT = enum.auto()
    ARM_B0 = enum.auto()
    ARM_B1 = enum.auto()
    ARM_DELAY = enum.auto()
    FLOOR = enum.auto()
    LMAX = enum.auto()
    STRICT = enum.auto()
    STRICT_TOL = enum.auto()  # N
    MAX_EVENTS = enum.auto()
    STARTUP_C2 = enum.auto()  # 1: Case 2 stance profiles until the start-up ramp ends
    C2_K_TD = enum.auto()
    C2_K_SS = enum.auto()
    C2_K_PO = enum.auto()
    C2_Z_TD = enum.auto()
    C2_Z_SS = enum.auto()
    C2_Z_PO = enum.auto()
    C2_KA_TD = enum.auto()
    C2_KA_SS = enum.auto()
    C2_FP_KV = enum.auto()
    TOE_UNI = enum.auto()  # u: foot-flat tau = (1 - u) tau_bil where tau_bil < 0 (toe pull)
    TIMING_FSM = enum.auto()  # weight of the contact-phase (FSM) stiffness timing
    FP_V_W = enum.auto()  # weight of the lift-off velocity in the placement law's v
    PO_SHAPE = enum.auto()  # kappa of the push-off time warp u + kappa u (1 - u)
    RET1 = enum.auto()  # 6 coefficients of the first quintic, then 6 of the second
    RET2 = RET1 + 6
    # Runtime slots, not dataclass fields (0 in ``vector()``): the height (m) of the
    # foothold each leg stands on or will land on next, set by the engines on uneven
    # ground (fowalk.sim.ground; docs/model.md "Uneven ground").
    GROUND_L = RET2 + 6
    GROUND_R = GROUND_L + 1
    _END = GROUND_R + 1


N_PARAMS = int(P._END)


@cache
def retraction_coefficients(start: float, stitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of the two quintic retraction pieces (shape 0 -> 1 -> 0).

    The rest length is ``L0 - a * s(phase)`` with ``s = 0`` before ``start``. Piece 1 runs
    on ``u1 = (phase - start)/(stitch - start)``, piece 2 on ``u2 = (phase - stitch)/(1 -
    stitch)``; each is ``sum_k c_k u^k``. The twelve conditions: value, slope and curvature
    zero at ``start`` and at ``1`` (C2 with the constant part), value 1 and slope 0 on both
    sides of the stitch (deepest retraction ``a``), equal curvature and equal jerk there
    (C3 stitch, paper Sec. II-B-1). For ``stitch = 0.75`` the pieces mirror each other and
    piece 1 is ``(20 u^3 - 25 u^4 + 8 u^5)/3``.

    Returns
    -------
    c1, c2 : ndarray, shape (6,)
        Ascending-power coefficients in the local variables ``u1`` and ``u2``.
    """
    h1, h2 = stitch - start, 1.0 - stitch

    def row(u: float, d: int) -> np.ndarray:
        # d-th derivative of [1, u, ..., u^5] at u
        r = np.zeros(6)
        for k in range(d, 6):
            r[k] = math.factorial(k) / math.factorial(k - d) * u ** (k - d)
        return r

    A = np.zeros((12, 12))
    b = np.zeros(12)
    eqs = [
        (row(0, 0), None, 0.0),
        (row(0, 1), None, 0.0),
        (row(0, 2), None, 0.0),
        (row(1, 0), None, 1.0),
        (row(1, 1), None, 0.0),
        (None, row(0, 0), 1.0),
        (None, row(0, 1), 0.0),
        (row(1, 2) / h1**2, -row(0, 2) / h2**2, 0.0),
        (row(1, 3) / h1**3, -row(0, 3) / h2**3, 0.0),
        (None, row(1, 0), 0.0),
        (None, row(1, 1), 0.0),
        (None, row(1, 2), 0.0),
    ]
    for i, (r1, r2, rhs) in enumerate(eqs):
        if r1 is not None:
            A[i, :6] = r1
        if r2 is not None:
            A[i, 6:] = r2
        b[i] = rhs
    c = np.linalg.solve(A, b)
    return c[:6].copy(), c[6:].copy()


@cache
def _vector_cached(p: WalkerParams) -> np.ndarray:
    v = np.zeros(N_PARAMS)
    v[P.MODEL] = MODELS.index(p.model)
    v[P.M] = p.mass_kg
    v[P.G] = p.gravity_mps2
    v[P.L0] = p.leg_length_m
    v[P.T] = p.stride_time_s
    v[P.PHASE0] = p.clock_phase0
    v[P.A] = p.retraction_m
    v[P.RET_START] = p.retraction_start_phase
    v[P.RET_STITCH] = p.retraction_stitch_phase
    v[P.K_TD], v[P.K_SS], v[P.K_PO] = p.k_td_Npm, p.k_ss_Npm, p.k_po_Npm
    v[P.Z_TD], v[P.Z_SS], v[P.Z_PO] = p.zeta_td, p.zeta_ss, p.zeta_po
    v[P.PH_SS], v[P.PH_PO] = p.profile_ss_phase, p.profile_po_phase
    v[P.TIMING_FSM] = p.stiffness_timing_blend
    v[P.LF] = p.foot_length_m
    v[P.KA_TD], v[P.KA_SS] = p.ka_td_Nmprad, p.ka_ss_Nmprad
    v[P.ANKLE_TD_NEUTRAL] = p.touchdown_neutral_weight
    v[P.TOE_UNI] = p.toe_unilateral_blend
    v[P.TH_PO] = math.radians(p.pushoff_angle_deg)
    v[P.T_PO] = p.pushoff_duration_frac * p.stride_time_s
    v[P.PO_SHAPE] = p.pushoff_shape
    v[P.FP_ON] = float(p.fp_feedback)
    v[P.FP_KV], v[P.FP_KE], v[P.FP_C] = p.fp_kv, p.fp_ke, p.fp_offset_m
    v[P.FP_FROZEN] = p.fp_frozen_dx_m
    # "stance-foot" is the blend's end point 1 (the same runtime values, hence exactly equal)
    v[P.FP_FROZEN_W] = 1.0 if p.fp_frozen_reading == "stance-foot" else p.fp_frozen_blend
    v[P.FP_FROZEN_STEP] = p.fp_frozen_step_m
    v[P.FP_FROZEN_ANGLE] = float(p.fp_frozen_reading == "leg-angle")
    v[P.FP_FROZEN_INTERLEG] = p.fp_frozen_interleg_rad
    # "liftoff" is the blend's end point 1 (the same runtime values, hence exactly equal)
    v[P.FP_V_W] = 1.0 if p.fp_velocity_reading == "liftoff" else p.fp_velocity_blend
    v[P.V_TARGET], v[P.V_START] = p.speed_target_mps, p.startup_speed_mps
    v[P.V_HOLD], v[P.V_RAMP] = p.startup_hold_s, p.startup_ramp_s
    v[P.SW_END], v[P.SW_MIN] = p.swing_end_phase, p.swing_min_duration_s
    v[P.SW_INSTANT] = float(p.swing_instant)
    v[P.ARM_B0], v[P.ARM_B1] = p.arm_block_start_phase, p.arm_block_end_phase
    v[P.ARM_DELAY] = p.arm_delay_s
    v[P.FLOOR], v[P.LMAX] = p.floor_height_m, p.max_leg_length_m
    v[P.STRICT] = float(p.strict_contact)
    v[P.STRICT_TOL] = p.strict_tol_bw * p.weight_N
    v[P.MAX_EVENTS] = p.max_events_per_stride
    v[P.STARTUP_C2] = STARTUP_PROFILES.index(p.startup_profiles)
    v[P.C2_K_TD : P.C2_FP_KV + 1] = CASE2_PROFILES
    c1, c2 = retraction_coefficients(p.retraction_start_phase, p.retraction_stitch_phase)
    v[P.RET1 : P.RET1 + 6] = c1
    v[P.RET2 : P.RET2 + 6] = c2
    v.setflags(write=False)
    return v


# ---------------------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------------------
#: Start-up from standing shared by all presets (chosen here, docs/model.md "Walking from
#: standing"; the paper only says it started from standing and first reached ~0.8 m/s).
#: clock_phase0 = 0.95: the left leg starts re-extending (it lets go at t = 0 and lands at
#: once), the right leg in late stance; a slow desired-speed ramp 0.2 -> 1.2 m/s (held 5 s,
#: then 35 s linear) lets the walker track its slow gaits up to the 1.2 m/s gait without
#: flight. With clock_phase0 = 0 no flight-free start was found. For a run that starts
#: on the gait (mid-stride initial condition) override these with
#: ``clock_phase0=0, startup_speed_mps=1.2, startup_hold_s=0, startup_ramp_s=0``.
_STARTUP: dict[str, float] = dict(
    clock_phase0=0.95,
    speed_target_mps=1.2,
    startup_speed_mps=0.2,
    startup_hold_s=5.0,
    startup_ramp_s=35.0,
)

#: Foot-placement velocity gain kv per case (the paper: gains "manually tuned to stabilize
#: walking at ~1.2 m/s"). ke = 0.2 s and offset 0 for all cases (docs/model.md §4).
#: kv is the value on the grid 0.25, 0.26, ..., 0.30 s whose gait (mid-stride initial
#: condition, 30 s) is closest to 1.20 m/s: case 1 0.26 (1.197 m/s; 0.30 gives 1.111),
#: case 2 0.30 (1.195), case 3 0.28 (1.219; 0.30 falls).
_FP_KV = {1: 0.26, 2: 0.30, 3: 0.28}


def _table1(case: int, **kw: Any) -> WalkerParams:
    # Semasinghe & Rezazadeh, Table 1 (1.2 m/s): m, L0, T, theta_po, t_po, k TD/SS/PO,
    # zeta TD/SS/PO, ankle TD/SS. Everything else: field defaults (the readings of
    # docs/model.md §4, under which case 2 walks on a periodic gait) plus the start-up and
    # foot-placement choices above.
    k = {
        1: (14000.0, 14000.0, 14000.0),
        2: (9000.0, 14000.0, 14000.0),
        3: (14000.0, 10000.0, 14000.0),
    }
    ka_ss = {1: 400.0, 2: 440.0, 3: 420.0}
    base = dict(
        model="ankle",
        mass_kg=75.0,
        leg_length_m=1.0,
        stride_time_s=1.15,
        pushoff_angle_deg=30.0,
        pushoff_duration_frac=0.2,
        k_td_Npm=k[case][0],
        k_ss_Npm=k[case][1],
        k_po_Npm=k[case][2],
        zeta_td=0.01,
        zeta_ss=0.08,
        zeta_po=0.1,
        ka_td_Nmprad=200.0,
        ka_ss_Nmprad=ka_ss[case],
        fp_kv=_FP_KV[case],
        # start-up gain schedule: Case 2's profiles and k_v until the ramp ends (a no-op
        # for case 2); with their own, cases 1 and 3 fall during start-up (docs/model.md)
        startup_profiles="case2",
        fp_ke=0.2,
        fp_offset_m=0.0,
        **_STARTUP,
    )
    base.update(kw)
    return WalkerParams(**base)


def _bslip() -> WalkerParams:
    # Geyer, Seyfarth & Blickhan 2006, Proc. R. Soc. B 273:2861 (walking, Fig. 2/3):
    # m = 80 kg, L0 = 1 m, k = 13969 N/m (k L0/(m g) = 17.8), attack angle 69 deg from the
    # horizontal, so touchdown when y = L0 sin(69 deg), foot L0 cos(69 deg) ahead of the mass.
    alpha0 = math.radians(69.0)
    return WalkerParams(
        model="bslip",
        mass_kg=80.0,
        leg_length_m=1.0,
        retraction_m=0.0,
        k_td_Npm=13969.0,
        k_ss_Npm=13969.0,
        k_po_Npm=13969.0,
        zeta_td=0.0,
        zeta_ss=0.0,
        zeta_po=0.0,
        fp_feedback=False,
        fp_frozen_dx_m=math.cos(alpha0),
        swing_instant=True,
        arm_block_start_phase=0.0,
        arm_block_end_phase=0.0,
        arm_delay_s=0.0,
        max_leg_length_m=1.0 + 1e-9 + 0.3,
    )


def _point_foot() -> WalkerParams:
    # The paper's baseline: Case 2 mass, legs, clock and start-up with point feet (stance
    # ends when the leg force crosses zero). docs/model.md 5.7: under Table 1 damping the
    # 1.2 m/s gait exists but is unstable with feedback (|mu| 3.98 at kv 0.2, ke 0.05; at
    # least 1.49 for kv + ke in 0.15-0.5), so it cannot be reached from standing. This is
    # the nearest documented variant (docs/model.md 5.4): damping ratio 0.3 TD/SS/PO,
    # kv 0.2, ke 0.05; the offset c = -0.0163 m is the one free parameter, fixed by the
    # 1.2 m/s speed condition (design_gait, continued from the 0.99 m/s gait at c = 0.05;
    # |mu| 0.804 with feedback). The variant's own profiles from t = 0: the Case 2
    # start-up schedule would put Table 1 damping back for 40 s (4.1 s of flight).
    # Touchdown disarmed from phase 0.4 (not 0.5): the point foot lifts off at phase 0.41,
    # before retraction, and its swing foot dips below the ground; armed there it gave
    # zero-duration "scuff" contacts (no impulse, same gait); a foot should land only
    # once its leg is re-extending.
    return _table1(
        2, model="point-foot", zeta_td=0.3, zeta_ss=0.3, zeta_po=0.3,
        fp_kv=0.2, fp_ke=0.05, fp_offset_m=-0.0163, startup_profiles="own",
        arm_block_start_phase=0.4,
    )  # fmt: skip


#: Named presets: ``case1``-``case3`` (Table 1, ankle model), ``point-foot`` (the paper's
#: baseline with Case 2 values and the documented damping variant, see :func:`_point_foot`
#: and docs/model.md 5.7), ``bslip`` (Geyer et al. 2006). Status from standing
#: (docs/model.md 5.6): all of ``case1``-``case3`` and ``point-foot`` reach 1.20 +- 0.03 m/s.
PRESETS: dict[str, Any] = {
    "case1": lambda: _table1(1),
    "case2": lambda: _table1(2),
    "case3": lambda: _table1(3),
    "point-foot": _point_foot,
    "bslip": _bslip,
}


def on_gait(p: WalkerParams) -> WalkerParams:
    """``p`` without its start-up schedule: the desired speed is the target from t = 0 and
    the stance profiles are the preset's own (no start-up gain schedule).

    For runs that start on the gait (mid-stride) rather than from standing; the clock
    phase is kept, so the gait is the same up to a shift in time.
    """
    return dataclasses.replace(
        p,
        startup_speed_mps=p.speed_target_mps,
        startup_hold_s=0.0,
        startup_ramp_s=0.0,
        startup_profiles="own",
    )


def preset(name: str) -> WalkerParams:
    """Return the named preset (see :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ParameterError(f"preset = {name!r} is not valid; choose one of: {', '.join(PRESETS)}")
    return PRESETS[name]()


# ---------------------------------------------------------------------------------------
# Overrides from files and key=value strings
# ---------------------------------------------------------------------------------------
def _coerce(cls: type, name: str, raw: Any) -> Any:
    """The value of field ``name`` of the parameter dataclass ``cls`` read from ``raw``: text
    (``--set``) is parsed by the field's kind (its metadata: ``bool``, ``choices``, or a
    ``Range``, integer or not); a whole number from a file becomes a float unless the
    field is an integer. The value is validated later, by the dataclass."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    md = f.metadata
    integer = "valid" in md and md["valid"].integer
    if not isinstance(raw, str):
        if isinstance(raw, int) and not isinstance(raw, bool) and "range" in md and not integer:
            return float(raw)
        return raw
    s = raw.strip()
    if md.get("bool"):
        if s.lower() in ("true", "1", "yes", "on"):
            return True
        if s.lower() in ("false", "0", "no", "off"):
            return False
        raise ParameterError(f"{name} = {raw!r} is not valid; expected true or false")
    if "choices" in md:
        return s
    try:
        return int(s) if integer else float(s)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise ParameterError(
            f"{name} = {raw!r} is not {kind}; valid range {md['valid']} {md.get('unit', '')}"
        ) from None


def with_overrides(p: Any, overrides: Mapping[str, Any]) -> Any:
    """Return ``p`` with fields replaced by name; unknown names raise :class:`ParameterError`.

    ``p`` is a parameter dataclass of any model (:class:`WalkerParams`, a
    :class:`fowalk.model.interface.ModelParams` subclass): the fields' metadata says how
    text is read, and the dataclass validates the new values (the message names field,
    value and valid range).
    """
    cls = type(p)
    names = {f.name for f in dataclasses.fields(cls)}
    clean = {}
    for key, raw in overrides.items():
        if key not in names:
            raise ParameterError(
                f"unknown parameter {key!r}; valid names: {', '.join(sorted(names))}"
            )
        clean[key] = _coerce(cls, key, raw)
    return dataclasses.replace(p, **clean)


def load_overrides(path: str | Path) -> dict[str, Any]:
    """Read a flat TOML or JSON table of parameter overrides."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"params file {str(path)!r} does not exist")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
        elif path.suffix.lower() == ".toml":
            data = tomllib.loads(path.read_text())
        else:
            raise ParameterError(
                f"params file {str(path)!r} has suffix {path.suffix!r}; valid: .toml, .json"
            )
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"params file {str(path)!r} could not be parsed: {exc}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"params file {str(path)!r} must hold a table of name = value")
    return data


def parse_set(items: Iterable[str]) -> dict[str, str]:
    """Parse ``key=value`` strings (the CLI's ``--set``)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(f"--set {item!r} is not of the form key=value")
        k, v = item.split("=", 1)
        out[k.strip()] = v
    return out
