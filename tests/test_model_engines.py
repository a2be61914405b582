"""Both engines run any model of the interface (fowalk.model.backend.bind).

The rimless wheel (fowalk.models.rimless_wheel) against its closed-form step map and the
two engines against each other; toy models written here for the outcomes that must end a
run without hanging (an endless chain of events, a guard that never fires) and for a model
that numba cannot compile. Each compiled model is compiled once (about 20 s on a loaded
2-core machine, then loaded from the disk cache), hence the slow marks.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from fowalk.model.backend import bind
from fowalk.model.interface import ModelError
from fowalk.model.registry import get_model
from fowalk.models import rimless_wheel as rw
from fowalk.sim.api import simulate
from fowalk.sim.results import Outcome

TIGHT = dict(rtol=1e-12, atol=1e-12)
ENGINES = ("reference", "fast")


def _one_step(params, omega: float, engine: str) -> float:
    """Spoke speed just after the next impact, from just after one with speed ``omega``."""
    t0, y0, m0 = rw._lift([omega], params)
    r = simulate(params, y0, m0, engine=engine, t0=t0, duration=10.0, max_strides=0, **TIGHT)
    (hit,) = r.events_of("heel_strike")
    return float(hit.y_after[rw.State.OMEGA])


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_rimless_wheel_step_map_closed_form(engine: str) -> None:
    """omega_{n+1} = cos(2a) sqrt(omega_n^2 + 4 (g/l) sin a sin gamma) (the module
    docstring: energy over the step, angular momentum through the impact)."""
    params = rw.Params(slope_rad=0.1, n_spokes=6)
    a = math.pi / params.n_spokes
    g_l = params.gravity_mps2 / params.leg_length_m
    for omega in (1.5, 2.0, 2.5):  # rad/s, above omega_1 = 1.32 (the wheel vaults)
        exact = math.cos(2 * a) * math.sqrt(omega**2 + 4 * g_l * math.sin(a) * math.sin(0.1))
        # rad/s: DOP853 at rtol = atol = 1e-12 over a step of ~0.5 s and the event located
        # to 1e-13 s leave ~1e-12 in omega; 1e-10 is the claimed agreement with room
        assert abs(_one_step(params, omega, engine) - exact) < 1e-10


@pytest.mark.slow
def test_rimless_wheel_engines_agree() -> None:
    """Reference and compiled engines log the same events at the same times and states."""
    m = get_model("rimless-wheel")
    params = m.preset()
    t0, y0, m0 = m.start(params)
    kw = dict(t0=t0, duration=8.0, rtol=1e-10, atol=1e-10)
    ref = simulate(params, y0, m0, engine="reference", **kw)
    fast = simulate(params, y0, m0, engine="fast", **kw)
    assert ref.status is fast.status is Outcome.OK
    assert ref.message == fast.message
    assert [(e.name, e.leg, e.mode_after) for e in ref.events] == [
        (e.name, e.leg, e.mode_after) for e in fast.events
    ]
    assert len(ref.events) >= 8
    for a, b in zip(ref.events, fast.events, strict=True):
        # s: both locate with brentq to 1e-13 s on dense outputs that agree to ~1e-10
        assert abs(a.t - b.t) < 1e-9
        # rad, rad/s, m: the two DOP853 ports take the same steps up to rounding
        np.testing.assert_allclose(a.y_after, b.y_after, rtol=0, atol=1e-8)
    np.testing.assert_allclose(ref.y_final, fast.y_final, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(fast.modes, 0)
    assert fast.contacts.shape == (len(fast.t), 1)


# ---------------------------------------------------------------------------------------
# Toy models, one module each (written to a file and loaded as a user's model would be)
# ---------------------------------------------------------------------------------------
_TOY = """
import enum
from dataclasses import dataclass

import numpy as np

from fowalk.model.interface import (EventSection, Guard, ModelParams, Transition, param,
                                    param_index, sin)

NAME = "{name}"


@dataclass(frozen=True)
class Params(ModelParams):
    rate: float = param(1.0, unit="1/s", range=(0.0, 10.0), doc="growth rate of x")


P = param_index(Params)


class State(enum.IntEnum):
    X = 0


class Mode(enum.IntEnum):
    ONLY = 0

{body}

def _lift(z, params):
    return 0.0, np.array([float(z[0])]), Mode.ONLY


SECTIONS = {{"hit": EventSection("hit", "hit", ("X",), _lift)}}


def start(params):
    return _lift([0.0], params)
"""

_CHAIN = '''
def flow(t, y, p, mode):
    return (p[P.rate] + 0.0 * y[State.X],)


def hit(t, y, p):
    """Positive until x reaches 1."""
    return 1.0 - y[State.X]


def jump(t, y, p):
    """x jumps past the threshold: the (unilateral, chained) guard is negative at once."""
    return (y[State.X] + 0.5,)


GUARDS = {Mode.ONLY: (Guard("hit", hit, chain=True),)}
TRANSITIONS = {(Mode.ONLY, "hit"): Transition(Mode.ONLY, jump, slots=(State.X,))}
'''

_NEVER = '''
def flow(t, y, p, mode):
    return (p[P.rate] * sin(t),)


def hit(t, y, p):
    """Never reaches zero."""
    return 1.0 + y[State.X] * y[State.X]


GUARDS = {Mode.ONLY: (Guard("hit", hit),)}
TRANSITIONS = {(Mode.ONLY, "hit"): Transition(Mode.ONLY)}
'''

_BAD_FLOW = """
_TABLE = {"scale": 1.0}  # a dict: the python backend reads it, numba cannot type it


def flow(t, y, p, mode):
    return (_TABLE["scale"] * p[P.rate] + 0.0 * y[State.X],)


def hit(t, y, p):
    return 1.0 - y[State.X]


GUARDS = {Mode.ONLY: (Guard("hit", hit),)}
TRANSITIONS = {(Mode.ONLY, "hit"): Transition(Mode.ONLY)}
"""


def _toy(tmp_path, name: str, body: str):
    path = tmp_path / f"{name.replace('-', '_')}.py"
    path.write_text(textwrap.dedent(_TOY.format(name=name, body=body)))
    return get_model(str(path))


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_guard_that_fires_again_at_once_is_zeno(tmp_path, engine: str) -> None:
    """A reset that leaves its chained guard clearly negative: the chain of events at one
    instant ends the run as ZENO with a message, in both engines (no hang)."""
    m = _toy(tmp_path, "toy-chain", _CHAIN)
    r = simulate(m.preset(), engine=engine, duration=5.0)
    assert r.status is Outcome.ZENO
    assert r.message == "zeno at t = 1.000000 s: endless chain of simultaneous events"
    assert all(e.name == "hit" and e.t == pytest.approx(1.0, abs=1e-12) for e in r.events)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_guard_that_never_fires_runs_to_the_end(tmp_path, engine: str) -> None:
    """No event: the run is OK and ends at the end time."""
    m = _toy(tmp_path, "toy-never", _NEVER)
    r = simulate(m.preset(), engine=engine, duration=5.0, rtol=1e-10, atol=1e-10)
    assert r.status is Outcome.OK and r.message == "reached t = 5 s"
    assert r.events == ()
    assert r.t[-1] == 5.0
    # x' = sin t: x(5) = 1 - cos 5; the tolerance is DOP853's at rtol = atol = 1e-10
    assert abs(r.y_final[0] - (1.0 - math.cos(5.0))) < 1e-8


def test_flow_that_numba_cannot_compile_is_a_model_error(tmp_path) -> None:
    """The compiled binding names the function and carries numba's message; the python
    binding of the same model works."""
    m = _toy(tmp_path, "toy-bad-flow", _BAD_FLOW)
    assert bind(m, "python").flow(0.0, [0.0], m.preset().vector(), 0) == (1.0,)
    with pytest.raises(ModelError, match=r"toy-bad-flow.*flow \(flow\) does not compile for numba"):
        bind(m, "numba")


# ---------------------------------------------------------------------------------------
# A guard whose arming depends on the state (no breakpoints: one integration segment)
# ---------------------------------------------------------------------------------------
_BALL = '''
import enum
from dataclasses import dataclass

import numpy as np

from fowalk.model.interface import (EventSection, Guard, ModelParams, Transition, param,
                                    param_index, where)

NAME = "{name}"


@dataclass(frozen=True)
class Params(ModelParams):
    gravity: float = param(1.0, unit="m/s^2", range=(0.1, 10.0), doc="gravity")
    speed: float = param(2.0, unit="m/s", range=(0.0, 10.0), doc="launch speed (upward)")


P = param_index(Params)


class State(enum.IntEnum):
    Y = 0
    VY = 1


class Mode(enum.IntEnum):
    FLIGHT = 0


def flow(t, y, p, mode):
    return (y[State.VY], -p[P.gravity] + 0.0 * y[State.Y])


def band(t, y, p):
    """(y - 0.5)(y - 1): falls through zero at y = 0.5 on the way up (disarmed) and at
    y = 1 on the way down (armed)."""
    return (y[State.Y] - 0.5) * (y[State.Y] - 1.0)


def falling(t, y, p):
    return where(y[State.VY] < 0.0, 1.0, 0.0)


GUARDS = {{Mode.FLIGHT: (Guard("band", band, armed=falling),)}}
TRANSITIONS = {{(Mode.FLIGHT, "band"): Transition(Mode.FLIGHT)}}


def _lift(z, params):
    return 0.0, np.array([float(z[0]), float(z[1])]), Mode.FLIGHT


SECTIONS = {{"band": EventSection("band", "band", ("Y", "VY"), _lift)}}


def start(params):
    return _lift([0.0, params.speed], params)
'''


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    path = tmp_path_factory.mktemp("ball") / "toy_ball.py"
    path.write_text(textwrap.dedent(_BALL.format(name="toy-ball")))
    return get_model(str(path))


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_state_dependent_arming_turns_on_mid_segment(ball, engine: str) -> None:
    """A ball thrown up at v0 = 2 m/s (g = 1 m/s^2) with the guard (y - 0.5)(y - 1) armed
    only while it falls: the guard's zero at y = 0.5 on the way up (t = 2 - sqrt 3) comes
    before the arming and is ignored; the arming turns on at the apex (t = 2, y = 2, the
    guard positive) inside the one segment of the run, and the event is the fall through
    y = 1 at t = 2 + sqrt 2 (y = v0 t - g t^2 / 2)."""
    r = simulate(ball.preset(), engine=engine, duration=3.6, **TIGHT)
    assert r.status is Outcome.OK
    assert [e.name for e in r.events] == ["band"]
    # s: brentq locates to 1e-13 s on a dense output exact for a parabola up to rounding
    assert abs(r.events[0].t - (2.0 + math.sqrt(2.0))) < 1e-9
    # m: the same closed form, y(t) = 1 at the event
    assert abs(r.events[0].y_before[0] - 1.0) < 1e-9


@pytest.mark.slow
def test_guard_armed_below_zero_fires_at_once_at_the_step_end(ball) -> None:
    """Launched at sqrt 1.5 m/s the ball peaks at y = 0.75, inside the band, so the guard
    arms already negative: it fires at once at the end of the step in which the arming is
    seen (after the apex t = sqrt 1.5 s, at most one step of max_step later), at the same
    time in both engines."""
    params = ball.params_cls(speed=math.sqrt(1.5))
    kw = dict(duration=1.5, max_step=0.02, **TIGHT)
    runs = [simulate(params, engine=e, **kw) for e in ENGINES]
    t_apex = math.sqrt(1.5)
    for r in runs:
        assert r.status is Outcome.OK
        assert [e.name for e in r.events] == ["band"]
        assert r.events[0].guard_value < 0.0
        assert t_apex < r.events[0].t <= t_apex + 0.02
    # s: both engines take the same DOP853 steps up to rounding (~1e-15 s per step)
    assert abs(runs[0].events[0].t - runs[1].events[0].t) < 1e-9
