"""Uneven ground (fowalk.sim.ground; docs/model.md "Uneven ground").

Flat ground is no ground, bit for bit, in every engine; the two engines agree on uneven
ground as they do on flat ground; a ball bouncing elastically on footholds lands at the
times of the closed form (absolute and relative slots); the walker's energy ledger closes
on uneven ground; a step-function terrain gives the run of the equivalent heights; a
rising face is a fall; bad input is a named error.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from fowalk.model.equations import N_PHYS, slot
from fowalk.model.hybrid import midstride_state
from fowalk.model.interface import ModelError
from fowalk.model.params import on_gait, preset
from fowalk.model.registry import get_model
from fowalk.sim.api import simulate
from fowalk.sim.engine import simulate_batch, strides_fast
from fowalk.sim.ground import Ground, GroundError, as_ground, gaussian_heights
from fowalk.sim.measures import stride_measures
from fowalk.sim.results import Outcome

ENGINES = ("reference", "fast")
# The engines' agreement on flat ground, as the bench checks it (docs/performance.md):
STATE_TOL = 1e-8  # m, m/s, rad: the dynamic state entries (N_PHYS) after each event
TIME_TOL = 1e-9  # s: event times


# ---------------------------------------------------------------------------------------
# Profiles and bad input (no simulation)
# ---------------------------------------------------------------------------------------
def test_gaussian_rows_do_not_depend_on_the_number_of_walkers() -> None:
    """Walker i's heights come from its own spawned seed: a block drawn from walker 3 on
    equals rows 3.. of a block drawn from walker 0, and each row is Ground.gaussian."""
    big = gaussian_heights(0.005, 6, 20, seed=7)
    part = gaussian_heights(0.005, 3, 20, seed=7, first_walker=3)
    np.testing.assert_array_equal(big[3:], part)
    np.testing.assert_array_equal(big[1], Ground.gaussian(0.005, 20, seed=7, walker=1).heights)
    # sigma 0 is flat ground
    assert Ground.gaussian(0.0, 5, seed=1).is_flat
    assert Ground.flat().is_flat and not Ground.steps([0.0, 0.01]).is_flat


def test_profile_heights_beyond_the_end_stay_at_the_last() -> None:
    g = Ground.steps([0.01, -0.02])
    assert [g.height(k) for k in range(5)] == [0.0, 0.01, -0.02, -0.02, -0.02]
    assert as_ground(None) is None and as_ground(g) is g
    assert as_ground([0.1]).heights.tolist() == [0.1]
    assert as_ground(math.sin).is_terrain


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Ground.steps([0.0, math.nan]), "ground"),
        (lambda: Ground.steps([[0.0, 0.1]]), "ground"),
        (lambda: Ground.steps("abc"), "ground"),
        (lambda: Ground.gaussian(-0.001, 5, seed=0), "sigma"),
        (lambda: Ground.gaussian(math.inf, 5, seed=0), "sigma"),
        (lambda: gaussian_heights(-1.0, 2, 5, seed=0), "sigma"),
        (lambda: Ground.from_profile([0.0, 0.0], [1.0, 2.0]), "ground.xs"),
        (lambda: Ground.from_function(3.0), "ground"),
    ],
)
def test_bad_profiles_are_named_errors(make, field: str) -> None:
    with pytest.raises(GroundError, match=rf"^{field}\b"):
        make()


@pytest.fixture(scope="module")
def case2():
    """case2 on its gait from the mid-stride state (docs/model.md 5.6)."""
    p = on_gait(preset("case2"))
    t0, y0, c0 = midstride_state(p)
    return p, t0, y0, c0


@pytest.mark.parametrize(
    ("ground", "text"),
    [
        (np.zeros((3, 4)), r"ground has shape \(3, 4\); expected \(M,\) or \(2, M\)"),
        (np.zeros((2, 2, 2)), r"ground has shape \(2, 2, 2\)"),
        (np.array([0.0, np.nan]), r"ground holds nan"),
        (Ground.from_function(math.sin), r"ground is a terrain"),
    ],
)
def test_bad_batch_ground_is_a_named_error(case2, ground, text: str) -> None:
    p, t0, y0, c0 = case2
    with pytest.raises(GroundError, match=text):
        simulate_batch(p, np.stack([y0, y0]), c0, t0=t0, n_strides=1, ground=ground)


def test_compiled_engine_needs_a_terrain_table(case2) -> None:
    p, t0, y0, c0 = case2
    with pytest.raises(GroundError, match="Ground.from_profile"):
        simulate(p, y0, c0, t0=t0, duration=0.1, ground=lambda x: 0.0)


# ---------------------------------------------------------------------------------------
# A ball bouncing on footholds: the semantics against a closed form
# ---------------------------------------------------------------------------------------
_BALL = """
import enum

import numpy as np

from fowalk.model.interface import (EventSection, GroundSlot, Guard, ModelParams,
                                    Transition, param, param_index)

NAME = "{name}"


from dataclasses import dataclass


@dataclass(frozen=True)
class Params(ModelParams):
    gravity: float = param(1.0, unit="m/s^2", range=(0.1, 10.0), doc="gravity")
    drop: float = param(1.0, unit="m", range=(0.1, 10.0), doc="start height")
    floor: float = param(0.0, unit="m", range=(-1.0, 1.0), doc="{floor_doc}")


P = param_index(Params)


class State(enum.IntEnum):
    Y = 0
    VY = 1
    FLOOR = 2  # height of the foothold the ball last landed on (m)


class Mode(enum.IntEnum):
    FLIGHT = 0


def flow(t, y, p, mode):
    return (y[State.VY], -p[P.gravity] + 0.0 * y[State.Y], 0.0 * y[State.Y])


def hit(t, y, p):
    return y[State.Y] - ({guard})


def bounce(t, y, p):
    return (-y[State.VY], {landed})


GUARDS = {{Mode.FLIGHT: (Guard("hit", hit),)}}
TRANSITIONS = {{(Mode.FLIGHT, "hit"): Transition(Mode.FLIGHT, bounce, (1, 2))}}
GROUND = (GroundSlot("floor", ("hit",), relative={relative}),)
FOOTHOLDS = ("hit",)


def foothold_x(t, y, p, leg):
    return t  # the ball moves at 1 m/s sideways: x = t


def _lift(z, params):
    return 0.0, np.array([float(z[0]), float(z[1]), 0.0]), Mode.FLIGHT


SECTIONS = {{"hit": EventSection("hit", "hit", ("Y", "VY"), _lift)}}


def start(params):
    return _lift([params.drop, 0.0], params)
"""


def _ball(tmp_path, relative: bool):
    name = "toy-ball-relative" if relative else "toy-ball-absolute"
    guard = "y[State.FLOOR] + p[P.floor]" if relative else "p[P.floor]"
    landed = "y[State.FLOOR] + p[P.floor]" if relative else "p[P.floor]"
    doc = "next foothold relative to the last" if relative else "next foothold height"
    text = _BALL.format(name=name, guard=guard, landed=landed, relative=relative,
                        floor_doc=doc)  # fmt: skip
    path = tmp_path / f"{name.replace('-', '_')}.py"
    path.write_text(textwrap.dedent(text))
    return get_model(str(path))


def _landing_times(z: list[float], drop: float, g: float) -> list[float]:
    """Elastic bounces keep the apex at ``drop``: landing k on ``z_k`` comes
    ``sqrt(2 (drop - z_k) / g)`` after the apex, which is ``v_{k-1} / g`` after landing
    k - 1."""
    out, t, v = [], 0.0, 0.0
    for zk in z:
        t += v / g + math.sqrt(2.0 * (drop - zk) / g)
        v = math.sqrt(2.0 * g * (drop - zk))
        out.append(t)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("relative", [False, True])
@pytest.mark.parametrize("engine", ENGINES)
def test_ball_lands_on_each_foothold_at_the_closed_form_time(tmp_path, engine, relative):
    """A ball dropped from 1 m (g = 1) bounces elastically on footholds 0.1, -0.2, 0.3
    (then 0.3 for ever): the k-th landing is on z_k, at the closed-form time, for an
    absolute slot and for a relative one (the ball keeps the landed height in its state);
    the foothold count is the number of landings; flat ground changes nothing.

    An absolute slot starts at 0, the start ground (the height of a foot standing at the
    start, the walker's case); the ball is in the air at the start, so its first landing
    is at 0 whatever z_1. A relative slot starts at z_1 - z_0."""
    m = _ball(tmp_path, relative)
    z = [0.1, -0.2, 0.3, 0.3, 0.3]
    r = simulate(m.preset(), engine=engine, duration=12.5, rtol=1e-12, atol=1e-12,
                 ground=z[:3])  # fmt: skip
    if not relative:
        z[0] = 0.0
    assert r.status is Outcome.OK, r.message
    times = [e.t for e in r.events]
    assert len(times) == len(z) and r.footholds == len(z)
    # s: brentq locates to 1e-13 s on a dense output exact for a parabola up to rounding
    np.testing.assert_allclose(times, _landing_times(z, 1.0, 1.0), rtol=0.0, atol=1e-9)
    # m: each landing is at its foothold's height
    np.testing.assert_allclose([e.y_before[0] for e in r.events], z, rtol=0.0, atol=1e-9)
    flat = simulate(m.preset(), engine=engine, duration=11.0, ground=Ground.flat())
    plain = simulate(m.preset(), engine=engine, duration=11.0)
    np.testing.assert_array_equal(flat.y, plain.y)
    assert flat.ground is None and plain.footholds == flat.footholds > 0


@pytest.mark.slow
def test_ball_on_a_terrain_lands_where_the_terrain_is(tmp_path) -> None:
    """A slope down, z = -0.02 x, with x = t: each landing height is f at the landing x
    (to the iteration's 1e-12 m plus the located time's rounding), in both engines (the
    reference one on the function, the compiled one on its table)."""
    m = _ball(tmp_path, relative=False)
    tab = Ground.from_profile([0.0, 20.0], [0.0, -0.4])
    for engine, g in (("reference", tab.terrain), ("fast", tab)):
        r = simulate(m.preset(), engine=engine, duration=10.0, rtol=1e-12, atol=1e-12,
                     ground=g)  # fmt: skip
        assert r.status is Outcome.OK, r.message
        assert r.footholds >= 3
        for e in r.events:
            # m: the landing height against the table at the landing x = t
            assert abs(e.y_before[0] - tab.terrain(e.t)) < 1e-9


def test_model_without_ground_declaration_refuses_uneven_ground(tmp_path) -> None:
    path = tmp_path / "toy_plain.py"
    src = _BALL.format(name="toy-plain", guard="p[P.floor]", landed="p[P.floor]",
                       relative=False, floor_doc="floor")  # fmt: skip
    src = src.replace('GROUND = (GroundSlot("floor", ("hit",), relative=False),)\n', "")
    path.write_text(textwrap.dedent(src.replace('FOOTHOLDS = ("hit",)\n', "")))
    m = get_model(str(path))
    assert not m.has_ground
    for engine in ENGINES:
        with pytest.raises(ModelError, match="toy-plain.*declares no GROUND"):
            simulate(m.preset(), engine=engine, duration=1.0, ground=[0.01])
    # flat ground is fine for any model
    assert simulate(m.preset(), engine="reference", duration=0.5, ground=[0.0]).ok


# ---------------------------------------------------------------------------------------
# The walker
# ---------------------------------------------------------------------------------------
def _same_events(a, b) -> None:
    assert [(e.name, e.leg) for e in a.events] == [(e.name, e.leg) for e in b.events]
    dt = max(abs(x.t - y.t) for x, y in zip(a.events, b.events, strict=True))
    dy = max(np.max(np.abs(x.y_after[:N_PHYS] - y.y_after[:N_PHYS]))
             for x, y in zip(a.events, b.events, strict=True))  # fmt: skip
    assert dt < TIME_TOL and dy < STATE_TOL, (dt, dy)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_flat_ground_is_no_ground(case2, engine: str) -> None:
    """``ground`` flat (zeros, Ground.flat(), sigma 0) runs bit for bit as without."""
    p, t0, y0, c0 = case2
    plain = simulate(p, y0, c0, engine=engine, t0=t0, duration=3.0)
    for g in (np.zeros(7), Ground.flat(), Ground.gaussian(0.0, 9, seed=1)):
        r = simulate(p, y0, c0, engine=engine, t0=t0, duration=3.0, ground=g)
        np.testing.assert_array_equal(r.t, plain.t)
        np.testing.assert_array_equal(r.y, plain.y)
        assert [e.t for e in r.events] == [e.t for e in plain.events]
        assert r.footholds == plain.footholds == len(plain.events_of("touchdown"))
        assert r.ground is None


@pytest.mark.slow
def test_flat_ground_batch_is_no_ground(case2) -> None:
    p, t0, y0, c0 = case2
    y0s = np.stack([y0, y0 + 1e-3])
    plain = simulate_batch(p, y0s, c0, t0=t0, n_strides=3, n_jobs=1)
    for g in (np.zeros(5), np.zeros((2, 5)), Ground.flat()):
        r = simulate_batch(p, y0s, c0, t0=t0, n_strides=3, n_jobs=1, ground=g)
        np.testing.assert_array_equal(r.section_states, plain.section_states)
        np.testing.assert_array_equal(r.footholds, plain.footholds)
    assert np.all(plain.footholds == 6)  # two touchdowns per stride, the start mid-stride


@pytest.fixture(scope="module")
def gaussian_runs(case2):
    """case2 over 10 strides on sigma = 5 mm footholds, in both engines."""
    p, t0, y0, c0 = case2
    g = Ground.gaussian(0.005, 30, seed=11)
    return {e: simulate(p, y0, c0, engine=e, t0=t0, duration=15.0, max_strides=10, ground=g)
            for e in ENGINES}  # fmt: skip


@pytest.mark.slow
def test_engines_agree_on_gaussian_ground(gaussian_runs) -> None:
    """Same events, and states to the engines' flat-ground agreement (bench)."""
    ref, fast = gaussian_runs["reference"], gaussian_runs["fast"]
    assert ref.status is fast.status is Outcome.OK, (ref.message, fast.message)
    assert ref.footholds == fast.footholds >= 20
    _same_events(ref, fast)
    # the feet stood on their footholds: each touchdown's slot is its foothold height
    # (the first landing, of the foot swinging at the start, is on the start ground)
    hs = ref.ground.heights
    for k, e in enumerate(ref.events_of("touchdown"), start=1):
        assert e.ground_slots[e.leg] == (hs[k - 1] if k > 1 else 0.0)
    assert any(abs(x) > 1e-3 for x in ref.events[-1].ground_slots)


@pytest.mark.slow
def test_batch_rows_are_runs_on_their_own_ground(case2) -> None:
    """Per-run rows (N, M) give each run its own ground, as strides_fast does with that
    row; a shared (M,) row gives every run the same."""
    p, t0, y0, c0 = case2
    hs = gaussian_heights(0.005, 2, 12, seed=5)
    y0s = np.stack([y0, y0])
    r = simulate_batch(p, y0s, c0, t0=t0, n_strides=4, n_jobs=1, rtol=1e-9, ground=hs)
    shared = simulate_batch(p, y0s, c0, t0=t0, n_strides=4, n_jobs=1, rtol=1e-9, ground=hs[1])
    for i in range(2):
        one = strides_fast(p, None, y0, c0, t0, 4, rtol=1e-9, ground=hs[i])
        np.testing.assert_array_equal(r.section_states[i], one.section_states)
        assert r.footholds[i] == one.footholds
    np.testing.assert_array_equal(shared.section_states[0], r.section_states[1])
    assert not np.array_equal(r.section_states[0], r.section_states[1])


@pytest.mark.slow
def test_energy_ledger_closes_on_uneven_ground(case2) -> None:
    """The ledger of every stride (tests/test_steady_gait.py) on sigma = 5 mm footholds:
    the potential energy uses the absolute height of the mass and the springs stand on
    their footholds, so the balance closes as on flat ground."""
    p, t0, y0, c0 = case2
    g = Ground.gaussian(0.005, 40, seed=3)
    r = simulate(p, y0, c0, engine="reference", t0=t0, duration=14.0, rtol=1e-11, atol=1e-11,
                 ground=g)  # fmt: skip
    assert r.status is Outcome.OK, r.message
    sm = stride_measures(r)
    assert len(sm) >= 10
    worst = max(s.ledger_residual for s in sm)
    assert worst < 1e-6  # relative to the stride's energy scale, as on flat ground
    # the ground did change the energy from stride to stride
    assert max(abs(s.dE_mech_J) for s in sm) > 1e-3


@pytest.fixture(scope="module")
def staircase(case2):
    """A descending staircase as heights and the same steps as a terrain function of x
    (the edges half-way between the landing points of the heights run)."""
    p, t0, y0, c0 = case2
    z = np.array([0.0] + [-0.002 * k for k in range(1, 16)])
    heights = simulate(p, y0, c0, engine="reference", t0=t0, duration=8.0, ground=z)
    xs = np.array([e.y_after[slot(e.leg, 0)] for e in heights.events_of("touchdown")])
    return heights, z, xs


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_step_terrain_is_the_heights_run(case2, staircase, engine: str) -> None:
    """Each landing on the terrain is found at the guess (the current foothold), moved
    down to the step below and located again in the same step: the run equals the one on
    the equivalent heights (footholds 1.. at the touchdowns' anchors)."""
    p, t0, y0, c0 = case2
    heights, z, xs = staircase
    edges = 0.5 * (xs[:-1] + xs[1:])
    levels = z[: len(xs)]

    def f(x: float) -> float:
        return float(levels[np.searchsorted(edges, x)])

    # a table of the same steps: flat between near-vertical ramps at the edges
    tx = np.ravel(np.column_stack([edges - 1e-7, edges + 1e-7]))
    tz = np.ravel(np.column_stack([levels[:-1], levels[1:]]))
    ground = Ground.from_function(f) if engine == "reference" else Ground.from_profile(tx, tz)
    ref = heights if engine == "reference" else simulate(p, y0, c0, t0=t0, duration=8.0,
                                                         ground=z)  # fmt: skip
    r = simulate(p, y0, c0, engine=engine, t0=t0, duration=8.0, ground=ground)
    assert r.status is Outcome.OK, r.message
    assert [(e.name, e.leg) for e in r.events] == [(e.name, e.leg) for e in ref.events]
    # s and m: the same steps on both grounds (the relocation repeats the heights run's
    # search of the step), up to the located times' rounding
    assert max(abs(a.t - b.t) for a, b in zip(r.events, ref.events, strict=True)) < 1e-12
    np.testing.assert_allclose(r.y, ref.y, rtol=0.0, atol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_rising_face_is_a_fall(case2, engine: str) -> None:
    """A 5 cm wall ahead: the foot swinging towards it was already below its top at the
    start of the step in which it crossed the guess, so it met the face: a fall."""
    p, t0, y0, c0 = case2
    xs = np.array([0.0, 0.9, 0.9 + 1e-6, 50.0])
    zs = np.array([0.0, 0.0, 0.05, 0.05])
    g = Ground.from_profile(xs, zs)
    r = simulate(p, y0, c0, engine=engine, t0=t0, duration=8.0,
                 ground=g if engine == "fast" else g.terrain)  # fmt: skip
    assert r.status is Outcome.FELL
    assert "the swing foot met the terrain at x = " in r.message
    assert r.message.endswith("m below its height")


def test_run_file_keeps_the_ground(case2, tmp_path) -> None:
    """A saved run on uneven ground loads with its profile, its foothold count and each
    event's ground slots, so the ledger of the loaded run is that of the run."""
    from fowalk.sim.runfile import load_run, save_run

    p, t0, y0, c0 = case2
    g = Ground.gaussian(0.005, 10, seed=2)
    r = simulate(p, y0, c0, engine="reference", t0=t0, duration=2.5, ground=g)
    save_run(tmp_path / "run.npz", r)
    back = load_run(tmp_path / "run.npz")
    np.testing.assert_array_equal(back.ground.heights, g.heights)
    assert back.footholds == r.footholds >= 3
    assert [e.ground_slots for e in back.events] == [e.ground_slots for e in r.events]
    np.testing.assert_array_equal(back.pvec_after(back.events[-1]), r.pvec_after(r.events[-1]))
