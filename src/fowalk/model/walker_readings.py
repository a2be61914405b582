"""The readings of the paper that the walker's parameters leave open, as data.

A *reading* is a choice the paper's text allows more than one way (docs/model.md §4, the
readings table): a named set of discrete options, each a dict of
:class:`fowalk.model.params.WalkerParams` field values, one of them today's default, and
optionally a float field (a *blend*) that moves continuously from the default option to
another one. An *open parameter* is a continuous field the paper gives one value for (or
none), with a range fixed a priori from physiology or from the paper's own numbers, never
from what the model does there.

Both lists are read by the claim atlas through the model module
(``fowalk.model.walker.READINGS``, ``OPEN_PARAMETERS``); a model without readings has no
such attributes.

Bounds of the open parameters: a Table 1 value (or the paper's tex source value) is given
the range "value divided or multiplied by :data:`TABLE1_FACTOR`", one factor for all, since
the paper gives single normative values and no spread; a phase or a length with a
physiological or timing statement in the paper takes that statement's range instead (each
``why`` says which).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "OPEN_PARAMETERS",
    "READINGS",
    "TABLE1_FACTOR",
    "OpenParameter",
    "Reading",
    "combinations",
    "open_parameter",
    "reading",
]

#: Factor either way of a Table 1 value for an open parameter's range (one for all).
TABLE1_FACTOR = 2.0


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: discrete options and an optional blend between them.

    Parameters
    ----------
    name : str
        Short name (``"ankle"``, ``"toe_contact"``, ...).
    options : tuple of (str, dict)
        ``(option name, {field: value, ...})``; the dicts are overrides of
        :class:`~fowalk.model.params.WalkerParams` fields.
    default : str
        The option that today's presets use.
    blend : str or None
        The float field (range [0, 1], 0 = the default option) that moves the model
        continuously from the default option towards another one, or ``None``.
    orbit_changing : bool
        ``False`` when only the frozen-placement map changes (the orbit with feedback is
        the same under every option).
    source : str
        The paper's sentence the reading interprets (short quote).
    """

    name: str
    options: tuple[tuple[str, dict], ...]
    default: str
    blend: str | None
    orbit_changing: bool
    source: str

    @property
    def option_names(self) -> tuple[str, ...]:
        """The options' names, in declaration order (the default first)."""
        return tuple(o for o, _ in self.options)

    def settings(self, option: str) -> dict:
        """The field overrides of ``option`` (a copy); ``KeyError`` naming the valid ones."""
        for o, s in self.options:
            if o == option:
                return dict(s)
        raise KeyError(
            f"reading {self.name!r} has no option {option!r}; valid: {', '.join(self.option_names)}"
        )


@dataclass(frozen=True)
class OpenParameter:
    """A continuous parameter the paper leaves open, with a range fixed a priori.

    Parameters
    ----------
    field : str
        The :class:`~fowalk.model.params.WalkerParams` field.
    lo, hi : float
        The range (in the field's unit) over which the atlas and the search may vary it.
    why : str
        Where the range comes from.
    """

    field: str
    lo: float
    hi: float
    why: str

    @property
    def width(self) -> float:
        """``hi - lo`` (the field's unit): the scale of a sensitivity."""
        return self.hi - self.lo


def _opts(field: str, *values: tuple[str, object]) -> tuple[tuple[str, dict], ...]:
    return tuple((name, {field: v}) for name, v in values)


#: The readings of the walker's open choices (docs/model.md §4, the readings table).
READINGS: tuple[Reading, ...] = (
    Reading(
        name="ankle",
        options=_opts(
            "ankle_reading",
            ("vertical-neutral", "vertical-neutral"),
            ("touchdown-neutral", "touchdown-neutral"),
        ),  # fmt: skip
        default="vertical-neutral",
        blend="ankle_neutral_blend",
        orbit_changing=True,
        source="The reason for small ankle moment right after touchdown was the small ankle "
        "stiffness adopted for this phase (and the tex comment k_a(pi/2 - theta_a))",
    ),
    Reading(
        name="toe_contact",
        options=_opts("toe_unilateral_blend", ("bilateral", 0.0), ("unilateral", 1.0)),
        default="bilateral",
        blend="toe_unilateral_blend",
        orbit_changing=True,
        source="a contact point (i.e., heel or toe) lifts off when its ground reaction force "
        "crosses zero; the ankle acts as a spring resisting the dorsiflexion motion",
    ),
    Reading(
        name="stiffness_timing",
        options=_opts("stiffness_timing_blend", ("clock", 0.0), ("contact-phase", 1.0)),
        default="clock",
        blend="stiffness_timing_blend",
        orbit_changing=True,
        source="Stiffness profiles of compliant leg and ankle joint for each case at their "
        "distinct modes (Fig. 7); constant stiffness values to each distinct phases",
    ),
    Reading(
        name="frozen_placement",
        options=_opts(
            "fp_frozen_reading",
            ("com", "com"),
            ("stance-foot", "stance-foot"),
            ("leg-angle", "leg-angle"),
        ),  # fmt: skip
        default="com",
        blend="fp_frozen_blend",
        orbit_changing=False,
        source="we switched to unregulated fixed foot placement (Sec. IV-C); the desired "
        "touchdown position of the swing foot relative to the CoM",
    ),
    # The law's velocity changes the feedback map. With the speed held by fp_offset_m the
    # orbit is the same under both options (the offset absorbs (kv + ke)(v_td - v_lo) on a
    # symmetric gait), so its frozen map is too; with another free parameter it moves.
    Reading(
        name="fp_velocity",
        options=_opts(
            "fp_velocity_reading", ("instantaneous", "instantaneous"), ("liftoff", "liftoff")
        ),
        default="instantaneous",
        blend="fp_velocity_blend",
        orbit_changing=True,
        source="there are a class of foot placement functions based on the mass velocity "
        "(Sec. II-B); a velocity-based foot placement scheme (Sec. IV-C)",
    ),
)

_F = TABLE1_FACTOR

#: The continuous open parameters with their a-priori ranges (not the blends: those are
#: [0, 1] by definition).
OPEN_PARAMETERS: tuple[OpenParameter, ...] = (
    OpenParameter(
        "foot_length_m",
        0.15,
        0.30,
        "not in Table 1; human foot length is about 0.152 x body height (Winter's "
        "anthropometric table), 0.23-0.30 m for adults of 1.5-1.95 m; the lower end is the "
        "shorter lever from the ankle to the metatarsal heads the foot rolls over in "
        "push-off (about 0.15 m), since the model hinges the ankle at the heel",
    ),  # fmt: skip
    OpenParameter(
        "pushoff_angle_deg",
        30.0 / _F,
        30.0 * _F,
        "Table 1 value 30 deg divided/multiplied by the factor 2 used for every Table 1 value",
    ),  # fmt: skip
    OpenParameter(
        "pushoff_duration_frac",
        0.2 / _F,
        0.2 * _F,
        "Table 1 value 20 % of the stride divided/multiplied by the factor 2 used for every "
        "Table 1 value (the paper's human timing, push-off from about 50 % to 65-70 %, "
        "lies inside)",
    ),  # fmt: skip
    OpenParameter(
        "pushoff_shape",
        -1.0,
        1.0,
        "the paper gives no formula for the foot-angle trajectory (Fig. 5 is 'an example'); "
        "the whole family of time warps for which the foot still rises monotonically from "
        "rest to theta_po in t_po (|kappa| <= 1)",
    ),  # fmt: skip
    OpenParameter(
        "ka_td_Nmprad",
        200.0 / _F,
        200.0 * _F,
        "Table 1 value 200 N m/rad divided/multiplied by the factor 2 used for every Table 1 value",
    ),  # fmt: skip
    OpenParameter(
        "ka_ss_Nmprad",
        400.0 / _F,
        440.0 * _F,
        "Table 1 values 400-440 N m/rad (cases 1-3) divided/multiplied by the factor 2 used "
        "for every Table 1 value",
    ),  # fmt: skip
    OpenParameter(
        "profile_ss_phase",
        0.05,
        0.30,
        "the paper: Case 2 stiffness rises from touchdown 'to a higher value in mid-stance', "
        "touchdown sub-phase the first 10-15 % of the cycle, mid-stance 35-40 % after it; "
        "from half the shortest loading (0.05) to the middle of mid-stance (0.30)",
    ),  # fmt: skip
    OpenParameter(
        "profile_po_phase",
        0.40,
        0.65,
        "the PO values are in place through push-off, which the paper puts from about 50 % "
        "to the start of swing at 65-70 %: from 0.40 (before the earliest heel-off of the "
        "atlas' 45-55 % band) to 0.65 (the earliest swing start)",
    ),  # fmt: skip
    OpenParameter(
        "retraction_m",
        0.2 / _F,
        0.2 * _F,
        "the tex source's value 0.2 m divided/multiplied by the factor 2 used for every "
        "Table 1 value",
    ),  # fmt: skip
    OpenParameter(
        "swing_end_phase",
        0.75,
        1.0,
        "the swing transfer must end after lift-off (the paper: swing starts at 65-70 % of "
        "the cycle, plus the shortest transfer) and not after the nominal touchdown (phase 1)",
    ),  # fmt: skip
)


def reading(name: str, readings: Iterable[Reading] = READINGS) -> Reading:
    """The reading called ``name``; ``KeyError`` naming the valid ones."""
    rs = tuple(readings)
    for r in rs:
        if r.name == name:
            return r
    raise KeyError(f"no reading {name!r}; valid: {', '.join(r.name for r in rs)}")


def open_parameter(field: str) -> OpenParameter:
    """The open parameter of ``field``; ``KeyError`` naming the valid ones."""
    for o in OPEN_PARAMETERS:
        if o.field == field:
            return o
    raise KeyError(
        f"no open parameter {field!r}; valid: {', '.join(o.field for o in OPEN_PARAMETERS)}"
    )


def combinations(
    readings: Iterable[Reading] = READINGS, *, orbit_changing_only: bool = False
) -> list[dict[str, object]]:
    """Every combination of the readings' discrete options, as one settings dict each.

    Parameters
    ----------
    readings : iterable of Reading
        The readings to combine (default :data:`READINGS`).
    orbit_changing_only : bool
        Combine only the readings that change the orbit (the frozen-placement readings
        share the orbit and are evaluated at every point instead).

    Returns
    -------
    list of dict
        ``{field: value}`` overrides, one per combination, each naming the fields of every
        combined reading (default options included); the first is the all-default
        combination, then the product in declaration order. Combinations that the
        parameters refuse are not produced (no two options of these readings conflict).
    """
    rs = [r for r in readings if r.orbit_changing or not orbit_changing_only]
    ordered = []
    for r in rs:
        first = [s for o, s in r.options if o == r.default]
        rest = [s for o, s in r.options if o != r.default]
        ordered.append(first + rest)
    out = []
    for combo in itertools.product(*ordered):
        settings: dict[str, object] = {}
        for s in combo:
            settings.update(s)
        out.append(settings)
    return out
