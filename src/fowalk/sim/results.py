"""Result types of a simulation: the outcome, the event log and the trajectory.

Every engine returns a :class:`SimResult`. A fall, a non-physical contact, a Zeno run or a
solver failure is an :class:`Outcome` with a message, never an exception. The event
tolerances shared by both engines live here, once.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from fowalk.model.interface import Model
from fowalk.model.registry import model_of

__all__ = [
    "EVENT_TIME_TOL",
    "ZERO_GUARD_TOL",
    "Event",
    "Outcome",
    "SimResult",
    "check_contacts",
    "event_text",
    "start_state",
]

EVENT_TIME_TOL = 1e-10  # s: events closer than this are simultaneous
ZERO_GUARD_TOL = 1e-9  # guard values within this (N or m) of zero count as "on the guard"


class Outcome(enum.Enum):
    """How a simulation ended. A fall is an outcome, not an exception."""

    OK = "ok"
    FELL = "fell"
    NONPHYSICAL = "nonphysical"
    ZENO = "zeno"
    SOLVER_FAILURE = "solver_failure"


@dataclass(frozen=True)
class Event:
    """One discrete transition (or the terminal event) in the log.

    ``contacts_before`` / ``contacts_after`` are the decoded parts of the modes (the
    walker: the contact pair ``(left, right)``; a one-mode model: ``(mode,)``);
    ``mode_before`` / ``mode_after`` the mode ints (filled from the contacts by the
    :class:`SimResult` that holds the event when not given).
    """

    t: float
    leg: int  # 0 left, 1 right, -1 body
    name: str
    contacts_before: tuple[int, ...]
    contacts_after: tuple[int, ...]
    y_before: np.ndarray
    y_after: np.ndarray
    guard_value: float  # guard at the located time (0 up to the root tolerance)
    released_J: float = 0.0  # stored energy the reset releases (model.stored_energy)
    mode_before: int | None = None
    mode_after: int | None = None
    #: the model's ground slots (``GROUND`` order, m) after the event; None on flat ground
    ground_slots: tuple[float, ...] | None = None


def event_text(bound: Any, name: str, leg: int) -> str:
    """What an event that ends a run says in the message: the model's ``EVENT_TEXT`` for
    it, else ``leg L: name`` (legs 0, 1 as L, R) or the name."""
    if name in bound.event_text:
        return bound.event_text[name]
    if leg < 0:
        return name
    return f"leg {'LR'[leg] if leg < 2 else leg}: {name}"


@dataclass(frozen=True)
class SimResult:
    """A simulated trajectory.

    Attributes
    ----------
    status, message
        Outcome and a human-readable reason.
    t : ndarray, shape (N,)
        Sample times (s): a uniform grid plus both sides of every event.
    y : ndarray, shape (N, n_state)
        States, indexed by the model's ``State`` (the walker: :class:`fowalk.model.equations.S`).
    contacts : ndarray of int, shape (N, k)
        The decoded parts of the mode at each sample (``k = len(model.decode(0))``; the
        walker: each leg's :class:`~fowalk.model.equations.Contact`, ``k = 2``).
    events : tuple of Event
        The event log.
    params : ModelParams
        The parameters; their model is :attr:`model`.
    modes : ndarray of int, shape (N,)
        The mode at each sample (encoded from ``contacts`` when not given).
    ground : Ground or None
        The ground of the run (:class:`fowalk.sim.ground.Ground`; None: flat).
    footholds : int
        Foothold transitions taken (feet landed, the model's ``FOOTHOLDS``): the last
        foothold reached.
    """

    status: Outcome
    message: str
    t: np.ndarray
    y: np.ndarray
    contacts: np.ndarray
    events: tuple[Event, ...]
    params: Any
    n_steps: int = 0
    engine: str = "reference"
    extra: dict = field(default_factory=dict)
    modes: np.ndarray | None = None
    ground: Any = None
    footholds: int = 0

    def __post_init__(self) -> None:
        if self.modes is None and self.contacts is not None:
            c = np.asarray(self.contacts)
            m = self.model
            rows = c.reshape(len(c), -1) if c.size else np.zeros((0, 1), int)
            table = {}
            for row in rows:
                key = tuple(int(x) for x in row)
                if key not in table:
                    table[key] = _encode(m, key)
            modes = np.array([table[tuple(int(x) for x in row)] for row in rows], np.int64)
            object.__setattr__(self, "modes", modes)
        for e in self.events:
            if e.mode_before is None:
                object.__setattr__(e, "mode_before", _encode(self.model, e.contacts_before))
            if e.mode_after is None:
                object.__setattr__(e, "mode_after", _encode(self.model, e.contacts_after))

    @property
    def model(self) -> Model:
        """The model of :attr:`params` (:func:`fowalk.model.registry.model_of`)."""
        return model_of(self.params)

    def events_of(self, name: str | tuple[str, ...], leg: int | None = None) -> tuple[Event, ...]:
        """The logged events named ``name`` (or any of the names in a tuple), in log order.

        Parameters
        ----------
        name : str or tuple of str
            Event name(s): ``"touchdown"``, ``"heel_off"``, ``"toe_off"``, ``"liftoff"``, ...
        leg : int, optional
            Only the events of this leg (0 left, 1 right, -1 body).

        Returns
        -------
        tuple of Event
        """
        names = (name,) if isinstance(name, str) else tuple(name)
        return tuple(e for e in self.events if e.name in names and (leg is None or e.leg == leg))

    def event_times(self, name: str | tuple[str, ...], leg: int | None = None) -> np.ndarray:
        """Times (s) of :meth:`events_of`, as an ndarray of shape (M,)."""
        return np.array([e.t for e in self.events_of(name, leg)], dtype=float)

    def pvec_after(self, event: Event | None = None) -> np.ndarray:
        """The runtime parameter vector in force after ``event`` (None: at the start): that
        of :attr:`params` with the ground slots of the run (uneven ground) set."""
        p = np.array(self.params.vector(), dtype=float)
        if self.ground is None:
            return p
        m = self.model
        if event is None or event.ground_slots is None:
            from fowalk.sim.ground import start_slot_values

            vals = start_slot_values(m, self.ground)
        else:
            vals = event.ground_slots
        for s, v in zip(m.ground_slots, vals, strict=True):
            p[m.ground_slot_index(s)] = v
        return p

    @property
    def ok(self) -> bool:
        return self.status is Outcome.OK

    @property
    def y_final(self) -> np.ndarray:
        return self.y[-1]

    @property
    def contacts_final(self) -> tuple:
        """The decoded parts of the final mode (the walker: ``(Contact, Contact)``)."""
        from fowalk.model.backend import bind

        return bind(self.model).decoded[int(self.modes[-1])]

    @property
    def mode_final(self) -> int:
        """The final mode."""
        return int(self.modes[-1])

    @cached_property
    def derived(self) -> dict[str, np.ndarray]:
        """Per-sample derived quantities (see :func:`fowalk.sim.measures.derived_series`)."""
        from fowalk.sim.measures import derived_series

        if self.ground is None:
            return derived_series(self.t, self.y, self.contacts, self.params.vector())
        # Uneven ground: the parameters change at events (the ground slots); a sample at
        # an event's time takes those before it (a slot changes at a lift-off, where its
        # leg's stance ends, or before a landing).
        seg = np.searchsorted([e.t for e in self.events], self.t, side="left")
        out: dict[str, np.ndarray] = {}
        for k in np.unique(seg):
            sel = seg == k
            p = self.pvec_after(self.events[k - 1] if k > 0 else None)
            part = derived_series(self.t[sel], self.y[sel], self.contacts[sel], p)
            for name, v in part.items():
                if name not in out:
                    out[name] = np.empty(self.t.shape, dtype=v.dtype)
                out[name][sel] = v
        return out


def _encode(model: Model, parts: Any) -> int:
    """``model.encode(parts)`` (-1 for parts that are not a mode: a synthetic log)."""
    try:
        return model.encode(tuple(int(x) for x in parts) if len(parts) > 1 else int(parts[0]))
    except (TypeError, ValueError):
        return -1


def check_contacts(c: Any, name: str = "contacts0", *, model: Model | None = None) -> int:
    """The mode of ``c`` (an int mode or what ``model.encode`` takes: the walker's contact
    pair), or a ``ValueError`` that names ``name`` and the valid modes. ``model``: default
    the first built-in model (the walker)."""
    m = _default_model() if model is None else model
    if getattr(m.module, "encode", None) is None and isinstance(c, tuple | list) and len(c) == 1:
        c = c[0]  # the parts of a mode that is its own only part, ``(mode,)``
    try:
        return m.encode(c)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


def _default_model() -> Model:
    from fowalk.model.registry import BUILTIN, get_model

    return get_model(next(iter(BUILTIN)))


def start_state(params: Any, y0: np.ndarray | None, mode0: Any) -> tuple[np.ndarray, int]:
    """The start of a run, as both engines take it: a copy of ``y0`` (default: the state of
    ``model.start(params)``; the walker: standing) checked for shape (n_state,), and the
    mode (default: that of ``model.start``; the walker: both feet down), given as an int or
    as what ``model.encode`` takes."""
    model = model_of(params)
    start = None
    if y0 is None or mode0 is None:
        start = model.start(params)
    y = start[1].copy() if y0 is None else np.array(y0, dtype=float)
    if y.shape != (model.n_state,):
        raise ValueError(f"y0 has shape {y.shape}; expected ({model.n_state},)")
    mode = start[2] if mode0 is None else check_contacts(mode0, "contacts0", model=model)
    return y, int(mode)
