"""The passive walkers on steps (``step_height_m`` / ``step_height``, docs/validation.md).

* rimless wheel: one step down onto a lower foothold against :func:`step_down` (energy
  through the stance, angular momentum through the impact), and a walk over a sequence of
  steps against the Markov step map :func:`step_map`, in both engines;
* simplest walker (Garcia et al. 1998) and compass gait (Goswami et al. 1998), for which no
  published behaviour on steps exists: invariants instead. Mechanical energy with the
  foothold heights is constant through every stance and never grows at an impact; the hip
  does not move at an impact, which holds only if the swing foot landed on the foothold at
  the prescribed height and the reset put the new stance leg there; both engines agree;
  steps shrinking to zero give the flat run (the general expressions reduce to the flat
  ones that ``step_height == 0`` selects).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fowalk.models import compass_gait as cg
from fowalk.models import rimless_wheel as rw
from fowalk.models import simplest_walker as sw
from fowalk.sim.api import simulate
from fowalk.sim.ground import Ground
from fowalk.sim.results import Outcome

TIGHT = dict(rtol=1e-12, atol=1e-12)
ENGINES = ("reference", pytest.param("fast", marks=pytest.mark.slow))


def _steps(params, field: str, y0, t0: float, m0: int, dz, engine: str, **kw):
    """Walk one step per entry of ``dz``, the field ``field`` set to that step's height
    (what an engine does on uneven ground); returns the heel strikes and the last run."""
    hits, r = [], None
    for h in dz:
        q = dataclasses.replace(params, **{field: float(h)})
        r = simulate(q, y0, m0, engine=engine, t0=t0, duration=20.0, max_strides=0, **kw)
        if r.status is not Outcome.OK:
            return hits, r
        (hit,) = r.events_of("heel_strike")
        hits.append(hit)
        t0, y0, m0 = hit.t, hit.y_after, hit.mode_after
    return hits, r


# ---------------------------------------------------------------------------------------
# Rimless wheel
# ---------------------------------------------------------------------------------------
RW = rw.Params()  # Drake's defaults: 8 spokes, slope 0.08 rad


def _omega_ref(params, y) -> float:
    """The spoke rate at ``theta_0 = gamma - alpha`` of the stance through state ``y``,
    by energy (the state of :func:`rimless_wheel.step_map`)."""
    g_l = params.gravity_mps2 / params.leg_length_m
    th0 = params.slope_rad - math.pi / params.n_spokes
    th, om = y[rw.State.THETA], y[rw.State.OMEGA]
    return math.sqrt(om**2 + 2.0 * g_l * (math.cos(th) - math.cos(th0)))


@pytest.mark.parametrize("engine", ENGINES)
def test_rimless_wheel_step_down_closed_form(engine: str) -> None:
    """One step from just after an impact on the slope onto a foothold h lower (h < 0: a
    step up) lands at the rate of :func:`step_down`, at the strike angle of the geometry."""
    a = math.pi / RW.n_spokes
    for omega in (1.2, 2.0):  # rad/s, above omega_1 = 0.975 (the wheel vaults)
        for h in (0.05, 0.01, -0.01, -0.05):  # m; the reach of a spoke is 0.77 m
            t0, y0, m0 = rw._lift([omega], RW)
            (hit,), _ = _steps(RW, "step_height_m", y0, t0, m0, [-h], engine, **TIGHT)
            # rad/s: DOP853 at rtol = atol = 1e-12 over a step of ~1 s and the strike
            # located to 1e-13 s leave ~1e-12; 1e-9 is the agreement SPEC15 asks for
            assert abs(hit.y_after[rw.State.OMEGA] - rw.step_down(RW, omega, h)) < 1e-9
            x = h * math.cos(RW.slope_rad) / (2.0 * RW.leg_length_m * math.sin(a))
            # rad: the strike angle, theta_s = gamma + alpha + asin(x), less the 2 alpha
            # of the support transfer; the guard is linear in theta, so located to ~1e-13
            assert abs(hit.y_after[rw.State.THETA] - (RW.slope_rad - a + math.asin(x))) < 1e-10


def test_rimless_wheel_step_down_flat_and_stall() -> None:
    """``h = 0`` is the classic closed-form map; below omega_1 the wheel cannot vault (NaN),
    and the simulation ends with the wheel rolling back."""
    k = 4.0 * RW.gravity_mps2 * math.sin(math.pi / 8) * math.sin(RW.slope_rad)
    w = np.array([1.0, 1.5, 2.5])
    flat = math.cos(math.pi / 4) * np.sqrt(w**2 + k)  # the published map (closed_form)
    np.testing.assert_allclose(rw.step_down(RW, w, 0.0), flat, rtol=1e-15, atol=0)
    w1 = rw.closed_form(RW)["omega_1"]
    assert np.isnan(rw.step_down(RW, 0.99 * w1, 0.05))
    t0, y0, m0 = rw._lift([0.99 * w1], RW)
    r = simulate(dataclasses.replace(RW, step_height_m=-0.05), y0, m0, engine="reference",
                 t0=t0, duration=20.0, **TIGHT)  # fmt: skip
    assert r.status is Outcome.FELL and r.events[-1].name == "rolled_back"


def test_rimless_wheel_step_map_vectorised() -> None:
    """:func:`step_map` broadcasts over arrays as over scalars, and with no step it is the
    published flat map (its state is then the post-impact rate)."""
    rng = np.random.default_rng(3)
    w = rng.uniform(1.0, 3.0, 20)
    dz = rng.normal(0.0, 0.03, 20)
    vec = rw.step_map(RW, w, dz)
    assert vec.shape == (20,)
    np.testing.assert_array_equal(vec, [rw.step_map(RW, a, b) for a, b in zip(w, dz, strict=True)])
    k = 4.0 * RW.gravity_mps2 * math.sin(math.pi / 8) * math.sin(RW.slope_rad)
    # rad/s: the flat map through the stance energy at theta_0 and back, ~1e-15 rounding
    np.testing.assert_allclose(rw.step_map(RW, w, 0.0), np.sqrt(w**2 + k) / math.sqrt(2.0),
                               rtol=1e-14, atol=0)  # fmt: skip
    assert rw.step_map(RW, np.full((2, 3), 1.5), np.zeros(3)).shape == (2, 3)


@pytest.mark.parametrize("engine", ENGINES)
def test_rimless_wheel_step_map_matches_walk(engine: str) -> None:
    """Walks over 12 random steps (sigma 1 cm) from the rolling fixed point: after every
    impact the stance's rate at theta_0 is the iterated :func:`step_map`, and a walk ends
    rolling back in the step where the map first gives NaN (seed 5 walks all 12 steps,
    seed 11 stalls in the fourth); a step after which the map gives 0 lands, and the walk
    stalls in the next."""
    for seed, n_ok in ((5, 12), (11, 3)):
        dz = np.random.default_rng(seed).normal(0.0, 0.01, 12)
        w = rw.closed_form(RW)["omega_star"]
        t0, y0, m0 = rw._lift([w], RW)
        hits, last = _steps(RW, "step_height_m", y0, t0, m0, dz, engine, **TIGHT)
        ws = []
        for h in dz:
            w = rw.step_map(RW, w, h)
            ws.append(w)
        assert len(hits) == n_ok == int(np.isfinite(ws).sum())
        for w, hit in zip(ws, hits, strict=False):
            # rad/s: as in the step-down test, ~1e-12 per step, accumulating over the walk
            assert abs(_omega_ref(RW, hit.y_after) - w) < 1e-9
        if n_ok < len(dz):
            assert last.status is Outcome.FELL and last.events[-1].name == "rolled_back"
    # Just above omega_1, an 8 cm step up lands, but the next stance starts too far back
    # to get back to theta_0: the map gives 0 for this step and NaN for the next, the
    # walk lands one foot and rolls back in the next stance.
    w0 = 1.05 * rw.closed_form(RW)["omega_1"]
    assert rw.step_map(RW, w0, 0.08) == 0.0 and np.isnan(rw.step_map(RW, 0.0, 0.0))
    t0, y0, m0 = rw._lift([w0], RW)
    hits, last = _steps(RW, "step_height_m", y0, t0, m0, [0.08, 0.0], engine, **TIGHT)
    assert len(hits) == 1 and last.status is Outcome.FELL
    assert last.events[-1].name == "rolled_back"


# ---------------------------------------------------------------------------------------
# Simplest walker and compass gait: invariants on steps
# ---------------------------------------------------------------------------------------
def _sw_energy(params, y, foot_n):
    """Energy per ``M g l`` and the hip position ``(s, n)`` (``l``, along and normal to
    the slope from foot 0), given the stance foot's normal offset ``foot_n``."""
    g = params.slope_rad
    th = y[..., sw.State.THETA]
    hip_s = y[..., sw.State.FOOT_S] - np.sin(th)
    hip_n = foot_n + np.cos(th)
    height = -hip_s * math.sin(g) + hip_n * math.cos(g)  # vertical, from (s, n)
    return 0.5 * y[..., sw.State.THETA_DOT] ** 2 + height, hip_s, hip_n


def _cg_energy(params, y, foot_n):
    """Energy (J) and the hip position ``(s, n)`` (m, along and normal to the slope from
    foot 0), given the stance foot's normal offset ``foot_n`` (m)."""
    m, mh, a, b, g0 = (params.leg_mass_kg, params.hip_mass_kg, params.a_m, params.b_m,
                       params.gravity_mps2)  # fmt: skip
    l, g = a + b, params.slope_rad  # noqa: E741
    st, swg = y[..., cg.State.STANCE], y[..., cg.State.SWING]
    vst, vsw = y[..., cg.State.STANCE_DOT], y[..., cg.State.SWING_DOT]
    c = np.cos(st - swg)
    kinetic = 0.5 * (((mh + m) * l * l + m * a * a) * vst**2 - 2.0 * m * l * b * c * vst * vsw
                     + m * b * b * vsw**2)  # fmt: skip
    foot_s = y[..., cg.State.FOOT_S]
    foot_z = -foot_s * math.sin(g) + foot_n * math.cos(g)  # the stance foot's height
    # Heights above the stance foot (angles from the vertical): leg mass, hip, swing mass.
    pot = g0 * ((m * a + mh * l + m * l) * np.cos(st) - m * b * np.cos(swg) + (mh + 2 * m) * foot_z)
    hip_s = foot_s + l * np.sin(st - g)
    hip_n = foot_n + l * np.cos(st - g)
    return kinetic + pot, hip_s, hip_n


_CASES = {
    # model, field, energy, steps (in the model's length unit), energy scale
    "simplest-walker": (sw, "step_height", _sw_energy, (0.0005, -0.0005, 0.0003, -0.0002), 1.0),
    "compass-gait": (cg, "step_height_m", _cg_energy, (0.003, -0.003, 0.002, 0.0, -0.002), 100.0),
}


def _walk(name: str, engine: str, dz):
    mod, field, _, _, _ = _CASES[name]
    p = mod.Params()
    t0, y0, m0 = mod.start(p)
    hits, segs = [], []
    for h in dz:  # one run per step, so that each stance's samples are kept
        q = dataclasses.replace(p, **{field: float(h)})
        r = simulate(q, y0, m0, engine=engine, t0=t0, duration=20.0, max_strides=0, **TIGHT)
        assert r.status is Outcome.OK, r.message
        (hit,) = r.events_of("heel_strike")
        hits.append(hit)
        segs.append(r)
        t0, y0, m0 = hit.t, hit.y_after, hit.mode_after
    return p, hits, segs


@pytest.mark.parametrize("name", sorted(_CASES))
@pytest.mark.parametrize("engine", ENGINES)
def test_energy_and_hip_through_steps(name: str, engine: str) -> None:
    """Energy with the foothold heights is constant through each stance and drops at each
    impact; the hip is where it was just before the impact, seen from the new foothold."""
    mod, _, energy, dz, scale = _CASES[name]
    p, hits, segs = _walk(name, engine, dz)
    foot_n = 0.0  # the stance foothold's offset along the slope normal
    for h, hit, r in zip(dz, hits, segs, strict=True):
        e, _, _ = energy(p, r.y[r.t < hit.t], foot_n)
        e_before, s0, n0 = energy(p, hit.y_before, foot_n)
        # The stance conserves energy: DOP853 at 1e-12 over one step (~1e-11 relative)
        assert np.ptp(np.append(e, e_before)) < 1e-9 * scale
        foot_n += h * math.cos(p.slope_rad)  # a vertical rise h is h cos(gamma) normal
        e_after, s1, n1 = energy(p, hit.y_after, foot_n)
        # The hip does not move (m or l): the guard's zero is located to ~1e-13 in the
        # angles, and the landing height and the reset must agree with it
        assert abs(s1 - s0) < 1e-10 and abs(n1 - n0) < 1e-10
        # An inelastic impact: energy is lost, never gained (the ~1e-12 allows rounding)
        assert e_after <= e_before + 1e-12 * scale


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(_CASES))
def test_engines_agree_on_steps(name: str) -> None:
    """The compiled and the reference engine log the same strikes on steps."""
    _, hits_ref, _ = _walk(name, "reference", _CASES[name][3])
    _, hits_fast, _ = _walk(name, "fast", _CASES[name][3])
    for a, b in zip(hits_ref, hits_fast, strict=True):
        # s and state: as the flat-ground agreement of the two DOP853 ports
        # (tests/test_model_engines.py), which take the same steps up to rounding
        assert abs(a.t - b.t) < 1e-9
        np.testing.assert_allclose(a.y_after, b.y_after, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", sorted(_CASES))
def test_small_steps_tend_to_flat(name: str) -> None:
    """Two steps of +h and two of -h (h = 1e-7) take the general (step) expressions; the
    flat run takes the flat ones. The strikes' times and states move with h linearly, the
    same on both sides of h = 0: the general guard and reset continue the flat ones
    smoothly (a mismatch of the two forms would be a jump, a quotient of order 1 / h)."""
    h = 1e-7
    _, flat, _ = _walk(name, "reference", (0.0, 0.0))
    _, up, _ = _walk(name, "reference", (h, h))
    _, down, _ = _walk(name, "reference", (-h, -h))
    for f, u, d in zip(flat, up, down, strict=True):
        qu = np.append(u.t - f.t, u.y_after - f.y_after) / h
        qd = np.append(f.t - d.t, f.y_after - d.y_after) / h
        # The quotients are at most a few hundred (the simplest walker's foot meets the
        # slope slowly); they differ by the curvature, O(h) relative, and by the event
        # location's ~1e-13 / h = 1e-6; 1e-3 of the largest leaves room for both
        assert np.abs(qu).max() < 1e3
        np.testing.assert_allclose(qu, qd, rtol=0, atol=1e-3 * np.abs(qu).max())


# ---------------------------------------------------------------------------------------
# Runs over a ground profile (the engines set the step field per step)
# ---------------------------------------------------------------------------------------
_MODELS = {
    "rimless-wheel": (rw, "step_height_m", (0.01, -0.004, 0.006, 0.0, -0.008)),
    "simplest-walker": (sw, "step_height", (0.0005, -0.0005, 0.0003, -0.0002)),
    "compass-gait": (cg, "step_height_m", (0.003, -0.003, 0.002, 0.0, -0.002)),
}


def _start(mod, p):
    if mod is rw:
        return rw._lift([rw.closed_form(p)["omega_star"]], p)
    return mod.start(p)


@pytest.mark.parametrize("name", sorted(_MODELS))
@pytest.mark.parametrize("engine", ENGINES)
def test_heights_profile_equals_steps_with_the_field(name: str, engine: str) -> None:
    """A run over ``Ground.steps(z)`` lands the same strikes as one run per step with the
    field set to that step's ``z_{k+1} - z_k``; a profile of zeros is no ground, bit for
    bit."""
    mod, field, dz = _MODELS[name]
    p = mod.Params()
    t0, y0, m0 = _start(mod, p)
    hits, _ = _steps(p, field, y0, t0, m0, dz, engine, **TIGHT)
    kw = dict(engine=engine, t0=t0, duration=40.0, max_strides=len(dz) - 1, **TIGHT)
    r = simulate(p, y0, m0, ground=Ground.steps(np.cumsum(dz)), **kw)
    assert r.status is Outcome.OK, r.message
    strikes = r.events_of("heel_strike")
    assert len(strikes) == len(dz) == r.footholds
    for a, b in zip(hits, strikes, strict=True):
        # s, state: a run restarts the integrator at each strike as the per-step runs
        # start theirs, but their first steps may differ; DOP853 at 1e-12 over a few
        # steps leaves ~1e-11
        assert abs(a.t - b.t) < 1e-9
        np.testing.assert_allclose(a.y_after, b.y_after, rtol=0, atol=1e-9)
    flat = simulate(p, y0, m0, **kw)
    zero = simulate(p, y0, m0, ground=Ground.steps(np.zeros(len(dz))), **kw)
    np.testing.assert_array_equal(zero.y, flat.y)
    assert [(e.t, e.name) for e in zero.events] == [(e.t, e.name) for e in flat.events]


def test_rimless_wheel_terrain_step_function_equals_heights() -> None:
    """A terrain that is a step function of the distance along the slope (each tread
    spanning one landing, edges half-way between landings) gives the run of the heights it
    holds (reference engine: any callable): ``foothold_x`` finds the landings."""
    dz = _MODELS["rimless-wheel"][2]
    z = np.cumsum(dz)
    t0, y0, m0 = _start(rw, RW)
    kw = dict(engine="reference", t0=t0, duration=40.0, max_strides=len(dz) - 1, **TIGHT)
    ref = simulate(RW, y0, m0, ground=Ground.steps(z), **kw)
    xs = np.array([e.y_after[rw.State.FOOT_S] for e in ref.events_of("heel_strike")])
    edges = np.append(0.5 * (xs[:-1] + xs[1:]), np.inf)  # m along the slope
    run = simulate(RW, y0, m0, ground=Ground.from_function(lambda x: z[np.argmax(x < edges)]),
                   **kw)  # fmt: skip
    assert run.status is Outcome.OK, run.message
    for a, b in zip(ref.events, run.events, strict=True):
        # s, state: the same landings once the iteration settled (1e-12 m in the height)
        assert a.name == b.name and abs(a.t - b.t) < 1e-9
        np.testing.assert_allclose(a.y_after, b.y_after, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------
# Staircases: a constant step field, periodic gaits through the section lifts
# ---------------------------------------------------------------------------------------
def test_rimless_wheel_staircase_gait_closed_form() -> None:
    """Down a staircase (every foothold 2 cm below the last) the rolling gait is the
    closed form of a slope whose drop per step is the staircase's: ``omega* = cot(2 alpha)
    sqrt(2 (g/l)(cos(theta_s - 2 alpha) - cos(theta_s)))``, multiplier ``cos^2(2 alpha)``;
    it is the fixed point of :func:`step_map` too."""
    from fowalk.stability.methods import multipliers
    from fowalk.stability.orbits import find_orbit

    h = 0.02
    p = dataclasses.replace(RW, step_height_m=-h)
    a, g_l = math.pi / 8, RW.gravity_mps2 / RW.leg_length_m
    th_s = RW.slope_rad + a + math.asin(h * math.cos(RW.slope_rad) / (2.0 * math.sin(a)))
    w_star = math.sqrt(2.0 * g_l * (math.cos(th_s - 2.0 * a) - math.cos(th_s))) / math.tan(2 * a)
    o = find_orbit(p, section="heel_strike", engine="reference", rtol=1e-12)
    assert o.converged, o.message
    # rad/s: Newton to residual 1e-10 on strides at rtol = 1e-12
    assert abs(o.z[0] - w_star) < 1e-9
    r = multipliers(o, method="fd", engine="reference")
    # the map in omega^2 is linear with slope cos^2(2 alpha): finite differences ~1e-9
    assert r.ok and abs(abs(r.multipliers[0]) - math.cos(2 * a) ** 2) < 1e-7
    w_ref = _omega_ref(RW, rw._lift(o.z, p)[1])
    assert abs(rw.step_map(RW, w_ref, -h) - w_ref) < 1e-9  # rad/s, closed forms only


@pytest.mark.parametrize("name", ["simplest-walker", "compass-gait"])
def test_staircase_gait_reduced_and_full_sections_agree(name: str) -> None:
    """On a staircase (the field held constant) the reduced section's lift puts the rear
    foot on the foothold below: the gait it finds is the full-state section's gait, the
    entries the lift derives included (with the slope's lift they are 2e-3 rad and 1e-2
    rad/s off)."""
    from fowalk.stability.orbits import find_orbit

    mod, field, dz = _MODELS[name]
    p = dataclasses.replace(mod.Params(), **{field: -abs(dz[0])})
    kw = dict(engine="reference", rtol=1e-12)
    red = find_orbit(p, section="heel_strike", **kw)
    # the full search starts 1e-3 off, to converge on its own
    full = find_orbit(p, section="heel_strike_full", z0=mod.lift(red.z, p)[1][:4] + 1e-3, **kw)
    assert red.converged and full.converged, (red.message, full.message)
    # rad, rad/s: two Newton solves to residual 1e-10 on the same strides
    np.testing.assert_allclose(mod.lift(red.z, p)[1][:4], full.z, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_rimless_wheel_batch_rows_are_walkers() -> None:
    """``simulate_batch`` with one heights row per run (as the first-passage estimates use
    it) gives each run's strikes and footholds as ``simulate`` over that row; a run that
    stalls counts the footholds it took (the rows of the step-map test: seed 11 stalls
    in the fourth step)."""
    from fowalk.sim.engine.api import simulate_batch

    rows = np.array([np.cumsum(np.random.default_rng(s).normal(0.0, 0.01, 12)) for s in (5, 11, 2)])
    t0, y0, m0 = rw._lift([rw.closed_form(RW)["omega_star"]], RW)
    b = simulate_batch(RW, np.tile(y0, (3, 1)), n_strides=12, n_jobs=1, rtol=1e-12, atol=1e-12,
                       ground=rows)  # fmt: skip
    for i, row in enumerate(rows):
        r = simulate(RW, y0, m0, engine="fast", t0=t0, duration=40.0, max_strides=11,
                     ground=Ground.steps(row), **TIGHT)  # fmt: skip
        strikes = r.events_of("heel_strike")
        assert b.footholds[i] == r.footholds == len(strikes)
        assert list(Outcome)[b.outcomes[i]] is r.status
        for k, e in enumerate(strikes, start=1):
            # rad/s, s: the same kernel stepping, the batch keeping only the sections
            assert abs(b.section_states[i, k, rw.State.OMEGA] - e.y_after[rw.State.OMEGA]) < 1e-9
            assert abs(b.section_times[i, k] - e.t) < 1e-9
    assert list(b.footholds) == [12, 3, int(b.footholds[2])]
