"""The forced-oscillation walker family on the model interface: the ankle model, its
point-foot baseline and the bipedal SLIP.

The three share one state vector (:class:`fowalk.model.equations.S`), one parameter vector
(:class:`fowalk.model.params.P`) and one set of equations (:mod:`fowalk.model.equations`); they
differ in the contact states a leg can take, hence in their guards and transition table. They
are therefore one model with three table variants, selected by the ``model`` parameter
(``VARIANT_PARAM = P.MODEL``).

A mode is the pair of the legs' contact states ``(left, right)``
(:class:`fowalk.model.equations.Contact`), encoded as ``4 left + right`` (:func:`encode`,
:func:`decode`). Per leg the table is the paper's Fig. 6:

* ankle: swing --touchdown--> flat --heel_off--> toe --toe_off--> swing;
* point-foot and bslip: swing --touchdown--> stance --liftoff--> swing.

Each reset changes only the three slots of its leg (anchor, tau, angle0): the massless legs
and feet carry no momentum, so the mass's position and velocity are continuous.
"""

from __future__ import annotations

import enum
import itertools
import math

import numpy as np

from fowalk.model import equations as eq
from fowalk.model.equations import FLAT, STANCE, SWING, TOE, Contact, rhs, slot, swing_duration
from fowalk.model.interface import Guard, Transition, floor, where
from fowalk.model.params import MODELS, P, WalkerParams, on_gait
from fowalk.model.params import PRESETS as _PRESET_FACTORIES
from fowalk.model.walker_sections import SECTIONS, start

NAME = "walker"
Params = WalkerParams
PRESETS = {name: make() for name, make in _PRESET_FACTORIES.items()}
State = eq.S
N_ERR = len(eq.S)  # the ledger quadratures too, as the reference engine always did
VARIANTS = MODELS
VARIANT_PARAM = int(P.MODEL)
STRIDE_EVENT = "touchdown"
STRIDE_LEG = 0

_NC = len(Contact)
Mode = enum.IntEnum(
    "Mode",
    {f"{a.name}_{b.name}": _NC * int(a) + int(b) for a, b in itertools.product(Contact, Contact)},
)
Mode.__doc__ = "Contact pair ``(left, right)`` as ``4 left + right``; e.g. ``FLAT_SWING``."


def encode(contacts) -> int:
    """The mode of the contact pair ``(left, right)``."""
    cl, cr = (Contact(int(c)) for c in contacts)
    return _NC * int(cl) + int(cr)


def decode(mode: int) -> tuple[Contact, Contact]:
    """The contact pair ``(left, right)`` of ``mode``."""
    return Contact(int(mode) // _NC), Contact(int(mode) % _NC)


def flow(t, y, p, mode):
    """The vector field of :func:`fowalk.model.equations.rhs` for the mode's contact pair."""
    return rhs(t, y, p, mode // 4, mode % 4)


def strict_armed(t, y, p, leg):
    """The pulling-toe guard is watched only under strict contact."""
    return where(p[P.STRICT] > 0.5, 1.0, 0.0)


def _leg_guards(leg: int, c: Contact) -> list[Guard]:
    """The guards of one leg in contact state ``c`` (order: as the engines always used)."""
    if c == SWING:
        return [Guard("touchdown", eq.touchdown, (leg,), leg, armed=eq.touchdown_armed)]
    gs = []
    if c == FLAT:
        gs.append(Guard("heel_off", eq.heel_off, (leg,), leg, chain=True))
        gs.append(Guard("toe_pull", eq.toe_pull, (leg,), leg, kind="nonphysical",
                        armed=strict_armed))  # fmt: skip
    elif c == TOE:
        gs.append(Guard("toe_off", eq.toe_off, (leg,), leg, chain=True))
    elif c == STANCE:
        gs.append(Guard("liftoff", eq.liftoff, (leg,), leg, chain=True))
    gs.append(Guard("overextended", eq.overextension, (leg, int(c)), leg, kind="fell"))
    return gs


def _variant_tables(contacts: tuple[Contact, ...]) -> tuple[dict, dict]:
    floor = Guard("fell_floor", eq.mass_height, (), -1, kind="fell")
    guards, table = {}, {}
    for cl, cr in itertools.product(contacts, contacts):
        m = Mode(encode((cl, cr)))
        guards[m] = (floor, *_leg_guards(0, cl), *_leg_guards(1, cr))
        for leg, c in enumerate((cl, cr)):
            other = cr if leg == 0 else cl
            slots = tuple(slot(leg, k) for k in range(3))

            def to(nxt, leg=leg, other=other):
                return Mode(encode((nxt, other) if leg == 0 else (other, nxt)))

            if c == SWING:
                stance = FLAT if FLAT in contacts else STANCE
                table[(m, ("touchdown", leg))] = Transition(to(stance), eq.reset_touchdown, slots)
            elif c == FLAT:
                table[(m, ("heel_off", leg))] = Transition(to(TOE), eq.reset_heel_off, slots)
            elif c == TOE:
                table[(m, ("toe_off", leg))] = Transition(
                    to(SWING), eq.reset_liftoff, slots, (leg, int(TOE))
                )
            elif c == STANCE:
                table[(m, ("liftoff", leg))] = Transition(
                    to(SWING), eq.reset_liftoff, slots, (leg, int(STANCE))
                )
    return guards, table


_TABLES = {
    "ankle": _variant_tables((SWING, FLAT, TOE)),
    "point-foot": _variant_tables((SWING, STANCE)),
    "bslip": _variant_tables((SWING, STANCE)),
}
GUARDS = {v: g for v, (g, _) in _TABLES.items()}
TRANSITIONS = {v: t for v, (_, t) in _TABLES.items()}


# ---------------------------------------------------------------------------------------
# Declarations for the sensitivity methods (saltation product, multiple shooting)
# ---------------------------------------------------------------------------------------
#: The dynamic entries of the state (mass position and velocity, both legs' slots): the
#: ledger quadratures W_*/IMP_* after them never feed back into the field, guards or resets.
N_DYN = eq.N_PHYS


def breaks(p):
    """Clock phases of one leg at which the field or the arming is not smooth."""
    ph = [0.0, p[P.RET_START], p[P.RET_STITCH], p[P.ARM_B0], p[P.ARM_B1], p[P.SW_END],
          0.75, p[P.PH_SS], p[P.PH_PO]]  # fmt: skip
    return np.array(sorted({float(x) % 1.0 for x in ph}))


def next_break(t, y, p, mode, breaks):
    """The next time after ``t`` (s) at which the field of ``mode`` is not smooth: both
    legs' clock-phase knots ``breaks``, the end of push-off (``T_PO`` after heel-off), the
    touchdown arming delay and the swing transfer of a swinging leg, the ends of the
    desired-speed ramp."""
    T = p[P.T]
    best = math.inf
    contacts = (mode // 4, mode % 4)
    for leg in (0, 1):
        s = t / T + p[P.PHASE0] + 0.5 * leg
        s -= floor(s)
        for b in breaks:
            dt = ((b - s) % 1.0) * T
            if dt <= 1e-12 * max(1.0, t):
                dt += T
            best = min(best, t + dt)
        tau = y[slot(leg, 1)]
        cands = []
        if contacts[leg] == TOE:
            cands.append(p[P.T_PO] - tau)
        elif contacts[leg] == SWING:
            cands.append(p[P.ARM_DELAY] - tau)
            cands.append(swing_duration(t, y, p, leg) - tau)
        for dt in cands:
            if dt > 1e-12:
                best = min(best, t + dt)
    for tb in (p[P.V_HOLD], p[P.V_HOLD] + p[P.V_RAMP]):
        if tb > t + 1e-12:
            best = min(best, tb)
    return best


def fixed_breaks(t_a, t_b, y_a, p, mode):
    """The breakpoints in ``(t_a, t_b)`` (s) of a segment of ``mode`` that are fixed times
    (both legs' clock-phase knots and the ramp ends), sorted; closer than 1e-9 s to a
    segment end they are dropped (the piece would be empty).

    The end of push-off is ``T_PO`` after heel-off, a time that moves with the state: a
    segment in push-off for longer than ``T_PO`` raises ``NotImplementedError`` (multiple
    shooting holds breakpoints fixed; toe-off comes first on every gait of the presets).
    """
    T = p[P.T]
    for leg, c in enumerate((mode // 4, mode % 4)):
        if c == TOE and t_b - t_a >= p[P.T_PO]:
            raise NotImplementedError(
                f"leg {'LR'[leg]} is in push-off for longer than T_PO; the foot-angle "
                "breakpoint is not handled by the shooting formulation"
            )
    out = set()
    for leg in (0, 1):
        for b in breaks(p):
            # phase(t) = t/T + PHASE0 + 0.5 leg = b (mod 1)
            base = (b - p[P.PHASE0] - 0.5 * leg) * T
            n = math.ceil((t_a - base) / T)
            tb = base + n * T
            while tb < t_b:
                out.add(tb)
                tb += T
    for tb in (p[P.V_HOLD], p[P.V_HOLD] + p[P.V_RAMP]):
        out.add(float(tb))
    return sorted(tb for tb in out if t_a + 1e-9 < tb < t_b - 1e-9)


def guard_scale(name, p):
    """Size of a guard's value (m for touchdown, N for the contact forces): the shooting
    residuals divide the event conditions by it, so every block is dimensionless."""
    return float(p[P.L0]) if name == "touchdown" else float(p[P.M] * p[P.G])


def steady(params):
    """The parameters of the steady gait: without the start-up schedule
    (:func:`fowalk.model.params.on_gait`); the orbit solvers then start at small absolute
    times, which keeps event residuals resolvable to 1e-13."""
    return on_gait(params)


__all__ = ["GUARDS", "NAME", "PRESETS", "SECTIONS", "TRANSITIONS", "Mode", "decode", "encode",
           "flow", "start"]  # fmt: skip
