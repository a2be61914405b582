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

from fowalk.model import equations as eq
from fowalk.model.equations import FLAT, STANCE, SWING, TOE, Contact, rhs, slot
from fowalk.model.interface import Guard, Transition, where
from fowalk.model.params import MODELS, P, WalkerParams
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

__all__ = ["GUARDS", "NAME", "PRESETS", "SECTIONS", "TRANSITIONS", "Mode", "decode", "encode",
           "flow", "start"]  # fmt: skip

# ---------------------------------------------------------------------------------------
# Return-map declarations: the forward position, the starts of orbit searches, the
# settling of the start-up ramp, the leg mirror and the foot-placement freeze
# (fowalk.model.walker_sections; read by fowalk.maps and fowalk.stability)
# ---------------------------------------------------------------------------------------
from fowalk.model.walker_sections import freeze as freeze  # noqa: E402
from fowalk.model.walker_sections import mirror as mirror  # noqa: E402
from fowalk.model.walker_sections import mirror_mode as mirror_mode  # noqa: E402
from fowalk.model.walker_sections import settle_periods as settle_periods  # noqa: E402
from fowalk.model.walker_sections import starts as starts  # noqa: E402

POSITION = int(eq.S.X)
