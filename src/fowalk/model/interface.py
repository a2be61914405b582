"""The model interface: what one Python module must define to be a fowalk model.

A model is one module written in the single-source style of :mod:`fowalk.model.equations`:
its functions read their math from the module-level names ``sin, cos, sqrt, atan2, asin,
floor, where, fmin, fmax`` (import them from here; :mod:`fowalk.model.backend` rebinds them
for Python floats, numpy, numba and CasADi), return floats or tuples of floats, and read
parameters from the flat vector ``p`` by the index enum :func:`param_index` makes.

Required module names
---------------------
``NAME`` : str
    The model's name (``"rimless-wheel"``).
``Params`` : frozen dataclass
    Its parameters; fields made by :func:`param`, :func:`choice` or :func:`flag` carry unit,
    valid range, source and description. Subclass :class:`ModelParams` for validation,
    ``vector()`` and ``describe()``.
``State`` : IntEnum
    Names of the state vector ``y`` (``len(State)`` entries).
``Mode`` : IntEnum
    The discrete modes (for a walker with two legs, one value per contact pair).
``flow(t, y, p, mode)``
    The vector field of mode ``mode`` (an int constant for CasADi, a runtime int for
    numba): a tuple of ``len(State)`` floats.
``GUARDS`` : dict ``{Mode: tuple of Guard}``
    The guards watched in each mode (:class:`Guard`: named after the physical event, with
    direction and kind).
``TRANSITIONS`` : dict ``{(Mode, event name): Transition}``
    The transition table: the next mode and the reset of each event in each mode.
``SECTIONS`` : dict ``{name: EventSection | StrobeSection | factory}``
    Poincaré sections of the return map; the first is the default. A factory
    ``factory(params) -> EventSection | StrobeSection`` builds a section whose coordinates
    depend on the parameters.
``start(params)``
    A state the model walks from: ``(t0, y0, mode0)``, used as the initial guess of orbit
    searches and as the default start of a simulation.

Optional module names
---------------------
``PRESETS`` : dict ``{name: Params}`` (default ``{NAME: Params()}``);
``measures(result)`` -> dict of float (speed ``speed_mps``, ``step_length_m``,
``step_time_s``, ...) over the result's last strides; ``STRIDE_EVENT`` (default: the
first section's event) with ``STRIDE_LEG``; ``N_ERR`` (state entries under error control,
default all); ``VARIANTS`` with ``VARIANT_PARAM`` (see :class:`Model`); ``decode(mode) ->
tuple of int`` and ``encode(parts) -> mode`` when a mode is a tuple of per-leg contact states
(default: the mode itself, ``(mode,)``); and the engine hooks
listed in :data:`HOOKS` (each a single-source function; absent hooks get neutral defaults).

Optional names for uneven ground (a model without them runs on flat ground only; see
docs/models.md "Uneven ground"): ``GROUND`` (tuple of :class:`GroundSlot`: the runtime
parameters that hold foothold heights, set by the engine), ``FOOTHOLDS`` (tuple of guard
names whose transitions land a foot on the next foothold) and ``foothold_x(t, y, p, leg)``
(m, the x of the landing point just before the reset; needed for terrain functions only).

Optional names read by the return map and the orbit tools (plain Python, listed in
:data:`MAP_HOOKS`): ``POSITION`` (index of the state entry that is the forward position, m;
mean speeds are its advance over the return time; default: no speed), ``starts(params)`` ->
dict ``{name: (t0, y0, mode0)}`` or ``(t0, y0, mode0, params)`` (the states orbit searches
walk from, tried in order; default ``{"start": start(params)}``), ``settle_periods(params)``
-> int (the section crossing from which the map no longer depends on a start-up schedule;
default 0), ``mirror(y) -> y`` with ``mirror_mode(mode) -> mode`` (the left/right mirror of a
symmetric biped: the step map), and ``freeze(params, events) -> (params, info)`` (the
model's feedback frozen at its values along one period of an orbit, ``events`` its event log;
without it the model has no feedback to switch off), and ``orbit_monitors(params, result)`` ->
dict ``{name: (type, value)}`` (grazing and admissibility monitors of one kept period of an
orbit, the special points a continuation locates where a value crosses zero).

Load a module with :func:`load_model`; a module that lacks a name, or defines it wrongly,
raises :class:`ModelError` naming it.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import importlib
import importlib.util
import inspect
import sys
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as _np

from fowalk.model.mathnames import asin, atan2, cos, floor, fmax, fmin, sin, sqrt, where
from fowalk.model.params import ParameterError, Range, describe_fields, validate_field

__all__ = [
    "HOOKS",
    "MAP_HOOKS",
    "REQUIRED",
    "EventSection",
    "Guard",
    "GroundSlot",
    "Model",
    "ModelError",
    "ModelParams",
    "StrobeSection",
    "Transition",
    "asin",
    "atan2",
    "choice",
    "cos",
    "flag",
    "floor",
    "fmax",
    "fmin",
    "load_model",
    "param",
    "param_index",
    "sin",
    "sqrt",
    "where",
]


class ModelError(ValueError):
    """A model module is missing a name the interface needs, or defines it wrongly."""


# ---------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------
def param(
    default: float,
    *,
    unit: str,
    range: tuple[float, float],  # noqa: A002 - the field's valid range, as in the docs
    doc: str,
    source: str = "",
    open_lo: bool = False,
    open_hi: bool = False,
    integer: bool = False,
) -> Any:
    """A numeric parameter field with unit, valid range (closed unless ``open_*``; an
    integer if ``integer``), a one-line description and the published source of its
    default."""
    lo, hi = range
    return field(
        default=default,
        metadata={"unit": unit, "range": (lo, hi), "open_lo": open_lo, "doc": doc,
                  "source": source, "valid": Range(lo, hi, unit, open_lo=open_lo,
                                                  open_hi=open_hi, integer=integer)},
    )  # fmt: skip


def choice(default: str, choices: tuple[str, ...], *, doc: str, source: str = "") -> Any:
    """A parameter that takes one of ``choices`` (its index goes into the vector)."""
    return field(default=default, metadata={"choices": choices, "doc": doc, "source": source})


def flag(default: bool, *, doc: str, source: str = "") -> Any:
    """A true/false parameter (1.0 / 0.0 in the vector)."""
    return field(default=default, metadata={"bool": True, "doc": doc, "source": source})


@dataclass(frozen=True)
class ModelParams:
    """Base of a model's frozen parameter dataclass.

    Every field is validated on construction (and by :func:`dataclasses.replace`); the flat
    runtime vector holds the fields in declaration order (choices as their index, flags as
    1.0 / 0.0), indexed by :func:`param_index`. Override ``check()`` for conditions that
    involve several fields (raise :class:`fowalk.model.params.ParameterError`).
    """

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            validate_field(f, getattr(self, f.name))
        self.check()

    def check(self) -> None:
        """Cross-field validation (none by default)."""

    @classmethod
    def describe(cls) -> list[tuple[str, str, str, str]]:
        """Rows ``(name, unit, valid range or choices, description)`` for every field."""
        return describe_fields(cls)

    def to_dict(self) -> dict[str, Any]:
        """All fields as plain JSON-serialisable values."""
        return dataclasses.asdict(self)

    def vector(self) -> _np.ndarray:
        """The flat runtime vector, shape ``(len(fields),)``, float64."""
        out = []
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if "choices" in f.metadata:
                out.append(float(f.metadata["choices"].index(v)))
            else:
                out.append(float(v))
        return _np.array(out, dtype=float)


def param_index(cls: type) -> type[enum.IntEnum]:
    """An IntEnum ``P`` with one member per field of ``cls``, named as the field, valued
    as its index in :meth:`ModelParams.vector` (equations read ``p[P.slope_rad]``)."""
    names = [f.name for f in dataclasses.fields(cls)]
    return enum.IntEnum("P", {n: i for i, n in enumerate(names)})


# ---------------------------------------------------------------------------------------
# Guards, transitions, sections
# ---------------------------------------------------------------------------------------
KINDS = ("transition", "fell", "nonphysical")


@dataclass(frozen=True)
class Guard:
    """A guard: the event fires when ``fn(t, y, p, *args)`` crosses zero from above.

    Parameters
    ----------
    name : str
        The physical event (``"touchdown"``, ``"heel_strike"``); the event log and the
        transition table use it.
    fn : callable
        Single-source function ``fn(t, y, p, *args) -> float`` of the model module.
    args : tuple of int
        Constant integer arguments (a leg index, a contact state).
    leg : int
        The leg the event belongs to (0 left, 1 right; -1 for the body or a model without
        leg identity); logged with the event.
    kind : {"transition", "fell", "nonphysical"}
        ``"transition"`` looks the event up in ``TRANSITIONS``; the other two end the run
        with that outcome.
    direction : int
        Only ``-1`` (positive to non-positive) is supported: write the guard so that it is
        positive while the mode lasts.
    chain : bool
        A unilateral-contact guard: if it is already clearly negative right after a reset,
        the contact cannot hold and the event fires at once.
    armed : callable, optional
        ``armed(t, y, p, *args) -> float``: the guard is watched only while this is > 0.5
        (a foot that must swing forward before it can land; scuffing at mid-swing does
        not count). ``None``: always armed. Both engines evaluate it at the start of each
        integration segment and, while it is off, at every accepted step end, so it may
        depend on the state: the guard is watched from the first step end at which it is
        on (its value there is the previous value of the crossing test), and a guard that
        arms already on or below zero fires at once, there. It turns off only at the start
        of a segment (a breakpoint of ``next_break`` or an event); an arming that turns on
        or off at a known time (the walker's) is best made exact by a breakpoint there.
    """

    name: str
    fn: Callable[..., Any]
    args: tuple[int, ...] = ()
    leg: int = -1
    kind: str = "transition"
    direction: int = -1
    chain: bool = False
    armed: Callable[..., Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ModelError(f"guard {self.name!r}: kind = {self.kind!r}; valid: {KINDS}")
        if self.direction != -1:
            raise ModelError(
                f"guard {self.name!r}: direction = {self.direction!r}; only -1 is supported "
                f"(write the guard positive while the mode lasts)"
            )
        if not callable(self.fn):
            raise ModelError(f"guard {self.name!r}: fn = {self.fn!r} is not a function")

    @property
    def key(self) -> tuple[str, int]:
        """``(name, leg)``: how the transition table and the event log name this guard."""
        return (self.name, self.leg)


@dataclass(frozen=True)
class Transition:
    """One entry of the transition table.

    ``reset(t, y, p, *args) -> tuple`` returns the new values of the state entries named in
    ``slots`` (in that order); every other entry is continuous through the event. ``args``
    are constant integers passed after ``p`` (default: the guard's ``args``).
    """

    next_mode: int
    reset: Callable[..., Any] | None = None
    slots: tuple[int, ...] = ()
    args: tuple[int, ...] | None = None


@dataclass(frozen=True)
class GroundSlot:
    """A runtime-parameter slot holding a foothold height (m), set by the engine.

    The ground is a sequence of flat footholds (:class:`fowalk.sim.ground.Ground`):
    foothold 0 is the start ground (height 0), the k-th foot landing after the start (a
    transition of a guard named in the module's ``FOOTHOLDS``) lands on foothold k. At the
    start an absolute slot holds 0 and a relative slot ``z_1 - z_0``; after each
    transition of a guard in ``assign_on`` (of leg ``leg``) the slot gets, after the reset,
    ``z_{k+1}`` (absolute) or ``z_{k+1} - z_k`` (relative), k the footholds landed so far.

    Attributes
    ----------
    param : str
        Name of a parameter field, or of a member of the module's runtime index enum ``P``
        (a runtime slot that is not a dataclass field, as the walker's ``GROUND_L``).
    assign_on : tuple of str
        Guard names whose transition assigns the slot (after the reset).
    leg : int
        Assign only when the firing guard's leg is this (-1: any leg).
    relative : bool
        ``False``: the absolute height of the leg's next foothold; ``True``: the next
        foothold's height relative to the current one.
    """

    param: str
    assign_on: tuple[str, ...]
    leg: int = -1
    relative: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.param, str) or not self.param:
            raise ModelError(f"GroundSlot: param = {self.param!r} must be a parameter name")
        if isinstance(self.assign_on, str) or not all(isinstance(n, str) for n in self.assign_on):
            raise ModelError(
                f"GroundSlot {self.param!r}: assign_on = {self.assign_on!r} must be a tuple "
                "of guard names"
            )


@dataclass(frozen=True)
class EventSection:
    """A Poincaré section at an event: the state just after ``event`` of ``leg`` (its reset
    applied).

    ``coords`` name the state entries that are the section coordinates ``z``; ``lift(z,
    params) -> (t, y, mode)`` rebuilds the full state after the event from them (the other
    entries follow from the event's constraint and the parameters). ``count``: the map
    returns at the ``count``-th firing (2 for a stride of a two-legged step map).

    The optional fields describe charts that are not a plain choice of state entries:
    ``project(t, y, params) -> z`` (then ``coords`` are free names: a clock phase, an
    energy, a position relative to the mass), ``units``, ``scales(params)`` (typical size of
    each coordinate: finite-difference steps), ``time(n, z, params)`` (the time of the
    crossing in period ``n``; default the lift's time), ``conserved`` (coordinates that
    are first integrals: Newton holds them, their multiplier 1 is structural),
    ``guard(t, y, p)`` (the section is not an engine event but the downward zero of this
    function in the lift's mode, located on the flow after the mode is entered),
    ``guess(params) -> z`` (a section point to start orbit searches from when no walk gets
    there), ``max_time(params)`` (s, the longest return time before the map gives up;
    default 10 s), ``mode`` (the mode on the section; default: the lift's) and ``info``
    (model-specific chart data, e.g. state indices).
    """

    name: str
    event: str
    coords: tuple[str, ...]
    lift: Callable[..., tuple[float, _np.ndarray, int]]
    leg: int = -1
    count: int = 1
    project: Callable[..., _np.ndarray] | None = None
    units: tuple[str, ...] = ()
    scales: Callable[[Any], _np.ndarray] | None = None
    time: Callable[..., float] | None = None
    conserved: tuple[str, ...] = ()
    guard: Callable[..., float] | None = None
    guess: Callable[[Any], _np.ndarray] | None = None
    max_time: Callable[[Any], float] | None = None
    mode: int | None = None
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class StrobeSection:
    """A stroboscopic section of a clock-driven model: the state at clock phase ``phase``
    of each period ``period(params)`` (s), in mode ``mode``; ``coords`` and ``lift`` as in
    :class:`EventSection` (``lift`` returns the section time), and the same optional
    fields (``project``, ``units``, ``scales``, ``time``, ``conserved``, ``mode``,
    ``info``)."""

    name: str
    period: Callable[[Any], float]
    phase: float
    coords: tuple[str, ...]
    lift: Callable[..., tuple[float, _np.ndarray, int]]
    project: Callable[..., _np.ndarray] | None = None
    units: tuple[str, ...] = ()
    scales: Callable[[Any], _np.ndarray] | None = None
    time: Callable[..., float] | None = None
    conserved: tuple[str, ...] = ()
    mode: int | None = None
    info: dict = field(default_factory=dict)


#: Names every model module must define.
REQUIRED = ("NAME", "Params", "State", "Mode", "flow", "GUARDS", "TRANSITIONS", "SECTIONS",
            "start")  # fmt: skip

#: Optional single-source engine hooks and what each does when absent.
HOOKS = {
    "next_break": "next_break(t, y, p, mode, breaks) -> float: the next time the field has a "
    "kink (a segment end for the integrator); default: none",
    "breaks": "breaks(p) -> ndarray: the constant array next_break reads; default: empty",
    "stored_energy": "stored_energy(t, y, p, mode) -> float: energy a reset may release, "
    "logged as Event.released_J; default: 0",
    "zeno_period": "zeno_period(p) -> float (s): the window of the Zeno test; default 1 s",
    "max_events": "max_events(p) -> float: more event batches within one window is Zeno; "
    "default 50",
    "switch_time": "switch_time(p) -> float (s): a scheduled parameter switch (logged as "
    "the event SWITCH_NAME); default: never",
    "switch_before": "switch_before(p, out): the parameters before the switch into out",
    "guard_values": "guard_values(t, y, p, mode, n, gids, out): the values of guards gids[:n] "
    "at once (a faster equal of evaluating each); default: each in turn",
}


#: Optional plain-Python names read by the return map and orbit tools (module doc).
MAP_HOOKS = {
    "POSITION": "int: index of the forward position (m) in the state; speeds are its advance",
    "starts": "starts(params) -> {name: (t0, y0, mode0) or (t0, y0, mode0, params)}: the "
    "states orbit searches walk from, in order; default {'start': start(params)}",
    "settle_periods": "settle_periods(params) -> int: the first section crossing after any "
    "start-up schedule (the map starts there); default 0",
    "mirror": "mirror(y) -> y: the state with the legs' roles swapped (symmetric bipeds)",
    "mirror_mode": "mirror_mode(mode) -> mode: the mode with the legs' roles swapped",
    "freeze": "freeze(params, events) -> (params, info): the feedback frozen at its values "
    "along one period of an orbit (events: that period's event log); default: no feedback",
    "orbit_monitors": "orbit_monitors(params, result) -> {name: (type, value)}: monitors of "
    "one kept period of an orbit (result: the SimResult of a stroboscopic stride or the Trace "
    "of an event-section return); type 'grazing' (value zero where a contact phase vanishes or "
    "a guard is grazed) or 'inadmissible' (value negative where the orbit is not physical); "
    "the value positive on the orbit's side; read by continuation; default: no monitors",
}


# ---------------------------------------------------------------------------------------
# The model object
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Model:
    """A loaded model: the module's declarations, checked, with derived tables.

    Attributes
    ----------
    name : str
    module : module
        The model module (its functions are what the backends bind).
    params_cls : type
        The parameter dataclass.
    presets : dict of str to params
    state, mode : IntEnum types
    sections : dict of str to EventSection or StrobeSection
    variants : tuple of str
        Names of the transition-table variants (``("default",)`` unless the module sets
        ``VARIANTS``); the variant of a parameter vector ``p`` is ``int(p[variant_param])``.
    ground_slots : tuple of GroundSlot
        The module's ``GROUND`` (empty: flat ground only).
    footholds : tuple of str
        The module's ``FOOTHOLDS``: guard names whose transitions land a foot.
    foothold_x : callable or None
        The module's ``foothold_x(t, y, p, leg)`` (m), or None.
    """

    name: str
    module: types.ModuleType
    params_cls: type
    presets: dict[str, Any]
    state: type[enum.IntEnum]
    mode: type[enum.IntEnum]
    sections: dict[str, Any]
    variants: tuple[str, ...] = ("default",)
    variant_param: int | None = None
    stride_event: str = ""
    stride_leg: int = -1
    n_err: int = 0
    hooks: dict[str, Callable[..., Any]] = field(default_factory=dict)
    ground_slots: tuple[GroundSlot, ...] = ()
    footholds: tuple[str, ...] = ()
    foothold_x: Callable[..., float] | None = None

    @property
    def has_ground(self) -> bool:
        """Whether the model declares ``GROUND`` (it can walk on uneven ground)."""
        return bool(self.ground_slots)

    def ground_slot_index(self, slot: GroundSlot) -> int:
        """Index of ``slot.param`` in the runtime vector: a member of the module's ``P``
        enum if it has one of that name, else the field's position in ``Params``."""
        penum = getattr(self.module, "P", None)
        if isinstance(penum, type) and issubclass(penum, enum.IntEnum):
            if slot.param in penum.__members__:
                return int(penum[slot.param])
        names = [f.name for f in dataclasses.fields(self.params_cls)]
        if slot.param in names:
            return names.index(slot.param)
        raise ModelError(
            f"{self.name}: GroundSlot param = {slot.param!r} is neither a field of "
            f"{self.params_cls.__name__} nor a member of P"
        )

    @property
    def n_state(self) -> int:
        """Number of entries of the state vector."""
        return len(self.state)

    def variant(self, p: _np.ndarray) -> int:
        """The transition-table variant of the parameter vector ``p``."""
        return 0 if self.variant_param is None else int(p[self.variant_param])

    def guards(self, mode: int, variant: int = 0) -> tuple[Guard, ...]:
        """The guards watched in ``mode`` (of ``variant``), in declaration order."""
        table = self.module.GUARDS
        if self.variant_param is not None:
            table = table[self.variants[variant]]
        return tuple(table.get(self.mode(mode), ()))

    def transitions(self, variant: int = 0) -> dict[tuple[int, tuple[str, int]], Transition]:
        """The transition table ``{(mode, (event, leg)): Transition}`` of ``variant``."""
        table = self.module.TRANSITIONS
        if self.variant_param is not None:
            table = table[self.variants[variant]]
        return dict(table)

    def transition(self, mode: int, guard: Guard, variant: int = 0) -> Transition:
        """The table entry of ``guard`` firing in ``mode`` (a named :class:`ModelError` if
        the table has none)."""
        table = self.transitions(variant)
        for key in ((self.mode(mode), guard.key), (self.mode(mode), guard.name)):
            if key in table:
                return table[key]
        raise ModelError(
            f"{self.name}: no transition for event {guard.name!r} (leg {guard.leg}) in mode "
            f"{self.mode(mode).name}"
        )

    def section(self, name: str | None, params: Any) -> EventSection | StrobeSection:
        """The section ``name`` (default: the first) for ``params`` (factories are called)."""
        key = next(iter(self.sections)) if name is None else name
        if key not in self.sections:
            raise ParameterError(
                f"section = {name!r} is not valid for model {self.name!r}; choose one of: "
                f"{', '.join(self.sections)}"
            )
        s = self.sections[key]
        return s if isinstance(s, EventSection | StrobeSection) else s(params)

    def decode(self, mode: int) -> tuple[int, ...]:
        """The parts of ``mode`` (per-leg contact states), or ``(mode,)``."""
        fn = getattr(self.module, "decode", None)
        return (int(mode),) if fn is None else tuple(int(c) for c in fn(int(mode)))

    def encode(self, parts: Any) -> int:
        """The mode of ``parts`` (an int mode is returned as is); a named ValueError if it
        is not a mode of this model."""
        fn = getattr(self.module, "encode", None)
        try:
            m = int(parts) if fn is None or isinstance(parts, int | _np.integer) else fn(parts)
            return int(self.mode(int(m)))
        except (TypeError, ValueError):
            valid = ", ".join(f"{x.name} ({int(x)})" for x in self.mode)
            raise ValueError(f"mode = {parts!r} is not valid for model {self.name!r}; valid: "
                             f"{valid}") from None  # fmt: skip

    def preset(self, name: str | None = None) -> Any:
        """The named preset (default: the first)."""
        if name is None:
            return next(iter(self.presets.values()))
        if name not in self.presets:
            raise ParameterError(
                f"preset = {name!r} is not valid for model {self.name!r}; choose one of: "
                f"{', '.join(self.presets)}"
            )
        return self.presets[name]

    def start(self, params: Any) -> tuple[float, _np.ndarray, int]:
        """The module's ``start(params)``: ``(t0, y0, mode0)``."""
        t0, y0, m0 = self.module.start(params)
        return float(t0), _np.asarray(y0, dtype=float), int(m0)

    def measures(self, result: Any) -> dict[str, float]:
        """The module's ``measures(result)`` (empty if it defines none)."""
        fn = getattr(self.module, "measures", None)
        return {} if fn is None else dict(fn(result))

    @property
    def source_key(self) -> str:
        """Hash (hex, 16 digits) of the model module's source: keys its compiled code."""
        try:
            src = inspect.getsource(self.module)
        except (OSError, TypeError):
            src = repr(sorted(vars(self.module)))
        return hashlib.sha256(src.encode()).hexdigest()[:16]


def _require(mod: types.ModuleType, where_: str) -> None:
    missing = [n for n in REQUIRED if not hasattr(mod, n)]
    if missing:
        raise ModelError(
            f"model {where_} does not define {', '.join(missing)} (a model module needs: "
            f"{', '.join(REQUIRED)}; see docs/models.md)"
        )


def _check_tables(m: Model) -> None:
    """Every guard of every mode is callable and has a table entry (or ends the run); every
    next mode is a mode; every section names a state entry and an event that exists."""
    for v in range(len(m.variants)):
        events = set()
        for mode in m.mode:
            for g in m.guards(mode, v):
                events.add(g.name)
                if g.kind == "transition":
                    tr = m.transition(mode, g, v)
                    if int(tr.next_mode) not in {int(x) for x in m.mode}:
                        raise ModelError(
                            f"{m.name}: transition of {g.name!r} in {mode.name} goes to "
                            f"{tr.next_mode!r}, which is not a Mode"
                        )
                    if tr.reset is not None and not callable(tr.reset):
                        raise ModelError(f"{m.name}: reset of {g.name!r} is not a function")
        for s in m.sections.values():
            if not isinstance(s, EventSection | StrobeSection):
                if callable(s):
                    continue  # a factory: checked when it is built
                raise ModelError(f"{m.name}: SECTIONS entry {s!r} is not a section")
            bad = [c for c in s.coords if c not in m.state.__members__]
            if bad and s.project is None:
                raise ModelError(
                    f"{m.name}: section {s.name!r} names state entries {bad} that are not in "
                    f"State ({', '.join(m.state.__members__)})"
                )
            if isinstance(s, EventSection) and s.guard is None and s.event not in events:
                raise ModelError(
                    f"{m.name}: section {s.name!r} is at event {s.event!r}, which no guard "
                    f"fires (events: {', '.join(sorted(events))})"
                )


def _from_module(mod: types.ModuleType, where_: str) -> Model:
    _require(mod, where_)
    name = mod.NAME
    if not isinstance(name, str) or not name:
        raise ModelError(f"model {where_}: NAME = {name!r} must be a non-empty string")
    for attr in ("State", "Mode"):
        t = getattr(mod, attr)
        if not (isinstance(t, type) and issubclass(t, enum.IntEnum) and len(t) > 0):
            raise ModelError(f"model {name!r}: {attr} must be a non-empty IntEnum")
    pc = mod.Params
    if not (dataclasses.is_dataclass(pc) and isinstance(pc, type)):
        raise ModelError(f"model {name!r}: Params must be a dataclass type")
    if not callable(getattr(pc, "vector", None)):
        raise ModelError(f"model {name!r}: Params has no vector(); subclass ModelParams")
    for fn in ("flow", "start"):
        if not callable(getattr(mod, fn)):
            raise ModelError(f"model {name!r}: {fn} must be a function")
    sections = dict(mod.SECTIONS)
    if not sections:
        raise ModelError(f"model {name!r}: SECTIONS is empty; define at least one section")
    presets = dict(getattr(mod, "PRESETS", None) or {name: pc()})
    variants = tuple(getattr(mod, "VARIANTS", ("default",)))
    vparam = getattr(mod, "VARIANT_PARAM", None)
    first = next(iter(sections.values()))
    stride_event = getattr(mod, "STRIDE_EVENT", getattr(first, "event", ""))
    hooks = {k: getattr(mod, k) for k in HOOKS if callable(getattr(mod, k, None))}
    m = Model(
        name=name,
        module=mod,
        params_cls=pc,
        presets=presets,
        state=mod.State,
        mode=mod.Mode,
        sections=sections,
        variants=variants,
        variant_param=None if vparam is None else int(vparam),
        stride_event=stride_event,
        stride_leg=int(getattr(mod, "STRIDE_LEG", getattr(first, "leg", -1))),
        n_err=int(getattr(mod, "N_ERR", len(mod.State))),
        hooks=hooks,
        ground_slots=tuple(getattr(mod, "GROUND", ())),
        footholds=tuple(getattr(mod, "FOOTHOLDS", ())),
        foothold_x=getattr(mod, "foothold_x", None),
    )
    _check_tables(m)
    _check_ground(m)
    return m


def _check_ground(m: Model) -> None:
    """``GROUND`` holds GroundSlots of existing parameters and guard names; ``FOOTHOLDS``
    names guards; ``foothold_x`` is a function."""
    slots = m.ground_slots
    if not all(isinstance(s, GroundSlot) for s in slots):
        raise ModelError(f"{m.name}: GROUND = {slots!r} must be a tuple of GroundSlot")
    names = {g.name for v in range(len(m.variants)) for mode in m.mode for g in m.guards(mode, v)}
    for s in slots:
        m.ground_slot_index(s)
        bad = [n for n in s.assign_on if n not in names]
        if bad:
            raise ModelError(f"{m.name}: GroundSlot {s.param!r} assign_on names {bad}, which "
                             f"no guard fires (guards: {', '.join(sorted(names))})")  # fmt: skip
    bad = [n for n in m.footholds if n not in names]
    if bad:
        raise ModelError(f"{m.name}: FOOTHOLDS names {bad}, which no guard fires (guards: "
                         f"{', '.join(sorted(names))})")  # fmt: skip
    if slots and not m.footholds:
        raise ModelError(f"{m.name}: GROUND is declared but FOOTHOLDS is empty")
    if m.foothold_x is not None and not callable(m.foothold_x):
        raise ModelError(f"{m.name}: foothold_x must be a function")


def load_model(source: str | Path | types.ModuleType) -> Model:
    """Load a model from a module, an importable module name or a ``.py`` file path.

    Raises
    ------
    ModelError
        The file does not exist or fails to import (the error is named), or the module
        lacks a name the interface needs or defines it wrongly.
    """
    if isinstance(source, types.ModuleType):
        return _from_module(source, source.__name__)
    text = str(source)
    if text.endswith(".py") or Path(text).suffix == ".py":
        path = Path(text)
        if not path.is_file():
            raise ModelError(f"model file {text!r} does not exist")
        # Named after its content, not its path: the compiled engine's on-disk cache is keyed
        # by the source and refers to the module by name, so a copy of the file elsewhere
        # (or a later process) must import under the same name.
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        key = f"fowalk_user_model_{digest}"
        spec = importlib.util.spec_from_file_location(key, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[key] = mod  # dataclasses and numba resolve the module by name
        try:
            spec.loader.exec_module(mod)
        except Exception as exc:  # any error in the user's module is a bad input
            sys.modules.pop(key, None)
            raise ModelError(
                f"model file {text!r} failed to import: {type(exc).__name__}: {exc}"
            ) from None
        return _from_module(mod, repr(text))
    try:
        mod = importlib.import_module(text)
    except Exception as exc:
        raise ModelError(f"model module {text!r} failed to import: {exc}") from None
    return _from_module(mod, repr(text))
