"""Hybrid modes, guards and the transition table.

Each leg has its own contact state (:class:`fowalk.model.equations.Contact`); the global phase
of the paper's Fig. 6 is the pair ``(left, right)``. The per-leg transition table

    ``{(contact, event): (next_contact, reset)}``

is the whole discrete dynamics. Resets are pure functions ``(t, y, p, leg) -> y_new``
built on the single-source reset formulas of :mod:`fowalk.model.equations`.

Guards follow ``solve_ivp``'s convention: a callable ``g(t, y, p)`` with attributes
``terminal`` and ``direction`` (-1: the event fires when ``g`` goes from positive to
non-positive).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fowalk.model.backend import build
from fowalk.model.equations import FLAT, N_STATE, STANCE, SWING, TOE, Contact, S, slot
from fowalk.model.params import P

__all__ = [
    "TRANSITIONS",
    "Guard",
    "active_guards",
    "initial_contacts",
    "leg_contacts",
    "transition",
]

_ns = build("python")


@dataclass(frozen=True)
class Guard:
    """An event function ``fn(t, y, p)`` of one leg (``leg = -1`` for the body).

    ``kind`` is ``"transition"`` (looked up in :data:`TRANSITIONS`), ``"fell"`` or
    ``"nonphysical"`` (ends the run with that outcome). ``chain`` marks unilateral-force
    guards: if such a guard is already clearly negative right after a reset, the contact
    cannot hold and the event fires at once (simultaneous events).
    """

    name: str
    leg: int
    fn: Callable[[float, np.ndarray, np.ndarray], float]
    kind: str = "transition"
    chain: bool = False
    terminal: bool = True
    direction: int = -1

    def __call__(self, t: float, y: np.ndarray, p: np.ndarray) -> float:
        return float(self.fn(t, y, p))


# ---------------------------------------------------------------------------------------
# Resets. Each returns a new state; only the leg's three slots change, so the mass
# position and velocity are continuous (massless legs and feet carry no momentum).
# ---------------------------------------------------------------------------------------
def _with_slots(y: np.ndarray, leg: int, values: tuple) -> np.ndarray:
    out = np.array(y, dtype=float, copy=True)
    for k in range(3):
        out[slot(leg, k)] = values[k]
    return out


def reset_touchdown(t: float, y: np.ndarray, p: np.ndarray, leg: int) -> np.ndarray:
    """Swing -> flat foot (or point stance): heel at the swing ankle, tau = 0."""
    return _with_slots(y, leg, _ns.reset_touchdown(t, y, p, leg))


def reset_heel_off(t: float, y: np.ndarray, p: np.ndarray, leg: int) -> np.ndarray:
    """Flat -> toe: the anchor moves L_f forward to the toe, the foot angle restarts."""
    return _with_slots(y, leg, _ns.reset_heel_off(t, y, p, leg))


def reset_toe_off(t: float, y: np.ndarray, p: np.ndarray, leg: int) -> np.ndarray:
    """Toe -> swing: the swing trajectory starts from the push-off leg angle."""
    return _with_slots(y, leg, _ns.reset_liftoff(t, y, p, leg, TOE))


def reset_liftoff(t: float, y: np.ndarray, p: np.ndarray, leg: int) -> np.ndarray:
    """Point stance -> swing: the swing trajectory starts from the lift-off leg angle."""
    return _with_slots(y, leg, _ns.reset_liftoff(t, y, p, leg, STANCE))


Reset = Callable[[float, np.ndarray, np.ndarray, int], np.ndarray]

#: Per-leg transition table of each model: ``{(contact, event): (next_contact, reset)}``.
TRANSITIONS: dict[str, dict[tuple[Contact, str], tuple[Contact, Reset]]] = {
    "ankle": {
        (SWING, "touchdown"): (FLAT, reset_touchdown),
        (FLAT, "heel_off"): (TOE, reset_heel_off),
        (TOE, "toe_off"): (SWING, reset_toe_off),
    },
    "point-foot": {
        (SWING, "touchdown"): (STANCE, reset_touchdown),
        (STANCE, "liftoff"): (SWING, reset_liftoff),
    },
}
TRANSITIONS["bslip"] = TRANSITIONS["point-foot"]


def leg_contacts(model: str) -> tuple[Contact, ...]:
    """The contact states a leg of ``model`` can be in."""
    return (SWING, FLAT, TOE) if model == "ankle" else (SWING, STANCE)


def initial_contacts(model: str) -> tuple[Contact, Contact]:
    """Both feet on the ground (standing start)."""
    c = FLAT if model == "ankle" else STANCE
    return (c, c)


def active_guards(contacts: tuple[int, int], p: np.ndarray, *, strict: bool) -> list[Guard]:
    """Guards of the current contact pair (and the body's fall guard)."""
    gs = [Guard("fell_floor", -1, lambda t, y, p: _ns.mass_height(t, y, p), kind="fell")]
    for leg, c in enumerate(contacts):
        o = int(contacts[1 - leg])  # the other leg's contact (contact-phase stiffness timing)
        if c == SWING:
            gs.append(Guard("touchdown", leg, _bind(_ns.touchdown, leg)))
            continue
        if c == FLAT:
            gs.append(Guard("heel_off", leg, _bind_c(_ns.heel_off, leg, o), chain=True))
            if strict:
                gs.append(Guard("toe_pull", leg, _bind_c(_ns.toe_pull, leg, o), kind="nonphysical"))
        elif c == TOE:
            gs.append(Guard("toe_off", leg, _bind_c(_ns.toe_off, leg, o), chain=True))
        elif c == STANCE:
            gs.append(Guard("liftoff", leg, _bind_c(_ns.liftoff, leg, o), chain=True))
        gs.append(Guard("overextended", leg, _bind_c(_ns.overextension, leg, c), kind="fell"))
    return gs


def _bind(fn: Callable, leg: int) -> Callable:
    return lambda t, y, p: fn(t, y, p, leg)


def _bind_c(fn: Callable, leg: int, c: int) -> Callable:
    return lambda t, y, p: fn(t, y, p, leg, c)


def transition(
    model: str,
    contacts: tuple[int, int],
    leg: int,
    event: str,
    t: float,
    y: np.ndarray,
    p: np.ndarray,
) -> tuple[tuple[Contact, Contact], np.ndarray]:
    """Apply the table entry for ``(contacts[leg], event)``; returns new contacts and state."""
    nxt, reset = TRANSITIONS[model][(Contact(contacts[leg]), event)]
    new = list(contacts)
    new[leg] = nxt
    return (Contact(new[0]), Contact(new[1])), reset(t, y, p, leg)


def standing_state(p: np.ndarray) -> np.ndarray:
    """Both feet flat under the mass, legs at rest length, at rest (paper Sec. III-B)."""
    y = np.zeros(N_STATE)
    y[S.Y] = p[P.L0]
    return y


def midstride_state(params) -> tuple[float, np.ndarray, tuple[Contact, Contact]]:
    """A mid-stride start: left foot flat (or point stance) under the mass at left-leg
    clock phase 0.25 (whatever ``clock_phase0`` is), right leg swinging; height 0.95 L0,
    forward speed 1.15 m/s (from it case 2 settles on its periodic gait at 1.195 m/s;
    ``docs/model.md`` §5.6).

    Returns ``(t0, y0, contacts0)``.
    """
    p = params.vector()
    y = np.zeros(N_STATE)
    y[S.Y] = 0.95 * p[P.L0]
    y[S.VX] = 1.15
    y[S.R_TAU] = 0.1
    y[S.R_ANGLE0] = -0.3
    if p[P.FP_V_W] > 0.0:  # the swinging leg's lift-off velocity sample (placement law)
        y[S.R_ANCHOR] = y[S.VX]
    c = FLAT if params.model == "ankle" else STANCE
    return ((0.25 - p[P.PHASE0]) % 1.0) * p[P.T], y, (c, SWING)
