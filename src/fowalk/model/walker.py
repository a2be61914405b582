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
from fowalk.model.backend import ordered_guards
from fowalk.model.equations import (
    FLAT,
    STANCE,
    STANCE_FIELDS,
    SWING,
    TOE,
    Contact,
    mass_height,
    rhs,
    slot,
    spring_energy,
    stance_leg,
    swing_duration,
    touchdown,
)
from fowalk.model.interface import GroundSlot, Guard, Transition, floor, fmax, fmin, where
from fowalk.model.params import MODELS, P, WalkerParams, on_gait
from fowalk.model.params import PRESETS as _PRESET_FACTORIES
from fowalk.model.walker_readings import OPEN_PARAMETERS, READINGS
from fowalk.model.walker_sections import SECTIONS, start

NAME = "walker"
Params = WalkerParams
PRESETS = {name: make() for name, make in _PRESET_FACTORIES.items()}
State = eq.S
N_ERR = len(eq.S)  # the ledger quadratures too, as the reference engine always did
#: The dynamic entries of the state (mass position and velocity, both legs' slots): the
#: ledger quadratures W_*/IMP_* after them never feed back into the field, guards or resets.
N_DYN = eq.N_PHYS
VARIANTS = MODELS
VARIANT_PARAM = int(P.MODEL)
#: Weights of readings whose value 0 must leave the CasADi graphs as they are without the
#: reading (fowalk.stability.casadi_model builds them with the slot as the constant 0):
#: the lift-off placement velocity adds a dependence of the touchdown on the swing leg's
#: anchor slot, which would change the rounding of CasADi's Jacobians at weight 0.
#: The ground slots too: at 0 (flat ground) the graphs are those without uneven ground.
GRAPH_ZERO_PARAMS = (int(P.FP_V_W), int(P.GROUND_L), int(P.GROUND_R))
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


def strict_armed(t, y, p, leg, other=0):
    """The pulling-toe guard is watched only under strict contact (``other``: the guard's
    second argument, the other leg's contact, immaterial here)."""
    return where(p[P.STRICT] > 0.5, 1.0, 0.0)


def _leg_guards(leg: int, c: Contact, other: Contact) -> list[Guard]:
    """The guards of one leg in contact state ``c``, the other leg in ``other`` (the
    contact forces depend on it through the contact-phase stiffness timing; order: as the
    engines always used)."""
    if c == SWING:
        return [Guard("touchdown", eq.touchdown, (leg,), leg, armed=eq.touchdown_armed)]
    gs = []
    o = int(other)
    if c == FLAT:
        gs.append(Guard("heel_off", eq.heel_off, (leg, o), leg, chain=True))
        gs.append(Guard("toe_pull", eq.toe_pull, (leg, o), leg, kind="nonphysical",
                        armed=strict_armed))  # fmt: skip
    elif c == TOE:
        gs.append(Guard("toe_off", eq.toe_off, (leg, o), leg, chain=True))
    elif c == STANCE:
        gs.append(Guard("liftoff", eq.liftoff, (leg, o), leg, chain=True))
    gs.append(Guard("overextended", eq.overextension, (leg, int(c)), leg, kind="fell"))
    return gs


def _variant_tables(contacts: tuple[Contact, ...]) -> tuple[dict, dict]:
    floor = Guard("fell_floor", eq.mass_height, (), -1, kind="fell")
    guards, table = {}, {}
    for cl, cr in itertools.product(contacts, contacts):
        m = Mode(encode((cl, cr)))
        guards[m] = (floor, *_leg_guards(0, cl, cr), *_leg_guards(1, cr, cl))
        for leg, c in enumerate((cl, cr)):
            other = cr if leg == 0 else cl
            slots = tuple(slot(leg, k) for k in range(3))

            def to(nxt, leg=leg, other=other):
                return Mode(encode((nxt, other) if leg == 0 else (other, nxt)))

            if c == SWING:
                stance = FLAT if FLAT in contacts else STANCE
                table[(m, ("touchdown", leg))] = Transition(to(stance), eq.reset_touchdown, slots)
            elif c == FLAT:
                table[(m, ("heel_off", leg))] = Transition(
                    to(TOE), eq.reset_heel_off, slots, (leg,)
                )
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

# Uneven ground (docs/model.md "Uneven ground"): each leg's foothold height is a runtime
# slot; a leg's slot gets the height of its next foothold when the foot leaves the ground
# (toe-off, or lift-off of a point foot), so the stance foot stays where it stood and the
# swing foot lands on the next foothold; a touchdown lands a foot (advances the foothold).
GROUND = (
    GroundSlot("GROUND_L", ("toe_off", "liftoff"), leg=0),
    GroundSlot("GROUND_R", ("toe_off", "liftoff"), leg=1),
)
FOOTHOLDS = ("touchdown",)
foothold_x = eq.foothold_x

SWITCH_NAME = "startup_switch"  # the logged end of the start-up gain schedule (leg -1)
EVENT_TEXT = {"fell_floor": "the mass fell below the floor"}


# ---------------------------------------------------------------------------------------
# Engine hooks (single-source for the python and numba backends; both engines run them)
# ---------------------------------------------------------------------------------------
def phase_breaks(p) -> list[float]:
    """Clock phases of one leg at which the vector field or the arming is not smooth."""
    ph = [
        0.0,
        p[P.RET_START],
        p[P.RET_STITCH],
        p[P.ARM_B0],
        p[P.ARM_B1],
        p[P.SW_END],
        0.75,  # wrap of the stance phase used by the stiffness profiles
        p[P.PH_SS],
        p[P.PH_PO],
    ]
    return sorted({float(x) % 1.0 for x in ph})


def breaks(p) -> np.ndarray:
    """:func:`phase_breaks` padded to 9 entries (one array shape for every parameter set,
    so a batch stacks them; the duplicates do not change the next breakpoint)."""
    b = phase_breaks(p)
    return np.array(b + [b[-1]] * (9 - len(b)), dtype=float)


INF = math.inf


def next_break(t, y, p, mode, breaks):
    """The next time after ``t`` at which the field is not smooth: the clock-phase knots
    ``breaks`` of either leg, the end of the push-off foot trajectory, the arming delay
    and the end of the swing transfer of a swinging leg, the start and end of the speed
    ramp. (Engine-only: it branches on values, which the CasADi backend cannot.)"""
    T = p[P.T]
    best = INF
    for leg in range(2):
        s = t / T + p[P.PHASE0] + 0.5 * leg
        s -= floor(s)
        for b in breaks:
            dt = ((b - s) % 1.0) * T
            if dt <= 1e-12 * fmax(1.0, t):
                dt += T
            best = fmin(best, t + dt)
        c = mode // 4 if leg == 0 else mode % 4
        tau = y[slot(leg, 1)]
        if c == TOE:
            dt = p[P.T_PO] - tau
            if dt > 1e-12:
                best = fmin(best, t + dt)
        elif c == SWING:
            dt = p[P.ARM_DELAY] - tau
            if dt > 1e-12:
                best = fmin(best, t + dt)
            dt = swing_duration(t, y, p, leg) - tau
            if dt > 1e-12:
                best = fmin(best, t + dt)
    tb = p[P.V_HOLD]
    if tb > t + 1e-12:
        best = fmin(best, tb)
    tb = p[P.V_HOLD] + p[P.V_RAMP]
    if tb > t + 1e-12:
        best = fmin(best, tb)
    return best


def stored_energy(t, y, p, mode):
    """Elastic energy (J) stored in both legs' springs (a reset releases the difference)."""
    cl, cr = mode // 4, mode % 4
    return spring_energy(t, y, p, 0, cl, cr) + spring_energy(t, y, p, 1, cr, cl)


def zeno_period(p):
    """The Zeno window: one stride time ``T`` (s)."""
    return p[P.T]


def max_events(p):
    """Event batches allowed within one stride time."""
    return p[P.MAX_EVENTS]


def switch_time(p):
    """The end of the speed ramp, where the start-up gain schedule (Case 2's profiles)
    switches to the preset's own (``startup_profiles = "case2"``); never otherwise."""
    return where(p[P.STARTUP_C2] > 0.5, p[P.V_HOLD] + p[P.V_RAMP], INF)


def switch_before(p, out):
    """The parameters with the switch not yet made: the ramp one second longer."""
    for i in range(p.shape[0]):
        out[i] = p[i]
    out[P.V_RAMP] += 1.0


# The guard values of a mode from one stance_leg evaluation per stance leg: each force and
# length guard of equations.py is a single field of stance_leg (heel_off = F_heel, toe_off
# = F_toe, toe_pull = F_toe + STRICT_TOL, liftoff = F, overextension = LMAX - L). The
# guard ids are the binder's (backend.ordered_guards); _GV_FIELD and _GV_LEG name each.
_GV_FLOOR, _GV_TOUCHDOWN, _GV_HEEL_OFF, _GV_TOE_PULL, _GV_TOE_OFF, _GV_LIFTOFF, _GV_OVEREXT = range(
    7
)
_GV_OF = {eq.mass_height: _GV_FLOOR, eq.touchdown: _GV_TOUCHDOWN, eq.heel_off: _GV_HEEL_OFF,
          eq.toe_pull: _GV_TOE_PULL, eq.toe_off: _GV_TOE_OFF, eq.liftoff: _GV_LIFTOFF,
          eq.overextension: _GV_OVEREXT}  # fmt: skip
I_F = STANCE_FIELDS.index("F")
I_L = STANCE_FIELDS.index("L")
I_F_HEEL = STANCE_FIELDS.index("F_heel")
I_F_TOE = STANCE_FIELDS.index("F_toe")


def guard_values(t, y, p, mode, n, gids, out):
    """Values of the guards ``gids[:n]`` in ``mode`` at ``(t, y)`` into ``out``: the same
    numbers as each guard function, with every stance leg evaluated once."""
    for j in range(n):
        f = _GV_FIELD[gids[j]]
        if f == _GV_FLOOR:
            out[j] = mass_height(t, y, p)
        elif f == _GV_TOUCHDOWN:
            out[j] = touchdown(t, y, p, _GV_LEG[gids[j]])
    for leg in range(2):
        c = mode // 4 if leg == 0 else mode % 4
        o = mode % 4 if leg == 0 else mode // 4
        if c == SWING:
            continue
        r = stance_leg(t, y, p, leg, c, o)
        for j in range(n):
            g = gids[j]
            if _GV_LEG[g] != leg:
                continue
            f = _GV_FIELD[g]
            if f == _GV_HEEL_OFF:
                out[j] = r[I_F_HEEL]
            elif f == _GV_TOE_PULL:
                out[j] = r[I_F_TOE] + p[P.STRICT_TOL]
            elif f == _GV_TOE_OFF:
                out[j] = r[I_F_TOE]
            elif f == _GV_LIFTOFF:
                out[j] = r[I_F]
            elif f == _GV_OVEREXT:
                out[j] = p[P.LMAX] - r[I_L]


# ---------------------------------------------------------------------------------------
# The walking start of the benchmark and the engine tests (fowalk.bench)
# ---------------------------------------------------------------------------------------
#: Overrides of the presets' standing start-up for a run that starts on the gait (the
#: mid-stride initial condition), as prescribed next to ``params._STARTUP``: no clock
#: phase offset, the desired speed at its target from t = 0 and no start-up gain schedule
#: (it would end at t = 0 anyway).
ON_GAIT = dict(
    clock_phase0=0.0,
    startup_speed_mps=1.2,
    startup_hold_s=0.0,
    startup_ramp_s=0.0,
    startup_profiles="own",
)
#: Seeded perturbations (standard deviations by state entry, m/s and m) of the benchmark's
#: batch around the state after the first stride event.
BENCH_PERTURB = {"VX": 0.02, "Y": 0.002}


def walking_start(params) -> tuple:
    """A walking initial condition ``(params, t0, y0, mode0)`` of ``params``' variant.

    Ankle and point-foot: mid-stride with the left foot flat (point stance) and the start-up
    overrides :data:`ON_GAIT` (case2 walks periodically at 1.195 m/s from it). bslip
    (no clock): single support at mid-stance, ``Y = 0.99`` m, ``vx = 1.1`` m/s.
    """
    import dataclasses

    y0 = np.zeros(len(eq.S))
    if params.model == "bslip":
        y0[eq.S.Y] = 0.99
        y0[eq.S.VX] = 1.1
        return params, 0.0, y0, encode((STANCE, SWING))
    p = dataclasses.replace(params, **ON_GAIT)
    y0[eq.S.Y] = 0.95
    y0[eq.S.VX] = 1.15
    y0[eq.S.R_TAU] = 0.1
    y0[eq.S.R_ANGLE0] = -0.3
    if p.vector()[P.FP_V_W] > 0.0:  # the swinging leg's lift-off velocity sample
        y0[eq.S.R_ANCHOR] = y0[eq.S.VX]
    c = FLAT if p.model == "ankle" else STANCE
    return p, 0.25 * p.stride_time_s, y0, encode((c, SWING))


_ALL_GUARDS = ordered_guards(GUARDS, Mode, VARIANTS)
_GV_FIELD = np.array([_GV_OF[g.fn] for g in _ALL_GUARDS], np.int64)
_GV_LEG = np.array([g.leg for g in _ALL_GUARDS], np.int64)


# ---------------------------------------------------------------------------------------
# Declarations for the sensitivity methods (saltation product, multiple shooting)
# ---------------------------------------------------------------------------------------
# (N_DYN, the dynamic entries the methods differentiate, is declared with the state above)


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
        for b in phase_breaks(p):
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


__all__ = ["EVENT_TEXT", "FOOTHOLDS", "GROUND", "GUARDS", "NAME", "OPEN_PARAMETERS", "PRESETS",
           "READINGS", "SECTIONS", "SWITCH_NAME", "TRANSITIONS", "Mode", "breaks", "decode",
           "encode", "flow",
           "guard_values", "max_events", "next_break", "phase_breaks", "start",
           "stored_energy", "switch_before", "switch_time", "walking_start",
           "zeno_period"]  # fmt: skip

# ---------------------------------------------------------------------------------------
# Return-map declarations: the forward position, the starts of orbit searches, the
# settling of the start-up ramp, the leg mirror, the foot-placement freeze and the orbit
# monitors (fowalk.model.walker_sections; read by fowalk.maps, fowalk.stability and
# fowalk.continuation)
# ---------------------------------------------------------------------------------------
from fowalk.model.walker_sections import freeze as freeze  # noqa: E402
from fowalk.model.walker_sections import mirror as mirror  # noqa: E402
from fowalk.model.walker_sections import mirror_mode as mirror_mode  # noqa: E402
from fowalk.model.walker_sections import orbit_monitors as orbit_monitors  # noqa: E402
from fowalk.model.walker_sections import settle_periods as settle_periods  # noqa: E402
from fowalk.model.walker_sections import starts as starts  # noqa: E402

POSITION = int(eq.S.X)
