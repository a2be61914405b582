"""Walking and classifying the cells of a basin sweep (runs in the worker processes).

Every cell is a start on the sweep's section (any section of any model): the fixed point
with the swept coordinates replaced by the cell's values, lifted to a full state
(``Section.lift``). Where the model has a section at its stride event (the walker's left
touchdown, the rimless wheel's heel strike) the cells of a block run together through the
compiled batch engine (:func:`fowalk.sim.engine.simulate_batch`: nogil kernels, ``threads``
threads), which records the state just after every stride event, for ``K`` returns' stride
events, and each cell is classified by its last stride-event states against the orbit's
state at the same event (:func:`classify`, in the coordinates of :class:`StrideChart`). A
model without such a section walks each cell through ``K`` returns to the sweep's section
and is classified at its crossings. The classes are described in
:mod:`fowalk.sweeps.basins`. :class:`BasinCells` is the picklable ``evaluate`` that
:func:`fowalk.sweeps.grid.run_grid` sends to the workers: plain data only (the model's name
or file, parameter dict, section name and options, orbit reference, axis values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fowalk.sim.results import Outcome
from fowalk.sweeps.grid import Grid

__all__ = [
    "CLASSES",
    "MAX_PERIOD",
    "BasinCells",
    "StrideChart",
    "classify",
    "stride_events_per_return",
    "walk_cells",
    "warm_up",
]

#: Cell classes, by code (``-1``: not computed yet).
CLASSES = ("converged", "other_gait", "fell", "undecided")
C_CONVERGED, C_OTHER, C_FELL, C_UNDECIDED = range(4)
#: Longest period (returns) looked for in another gait.
MAX_PERIOD = 4
#: Engine outcomes by code (the ``failure`` variable).
OUTCOME_CODES = tuple(Outcome)


def _crossing_coords(t: np.ndarray, y: np.ndarray, t_ref: float, T: float) -> np.ndarray:
    """``(time offset, *coordinates)`` of crossings at times ``t`` (...) with coordinates
    ``y`` (..., n). The time offset is the crossing time's distance from ``t_ref`` modulo
    the clock period ``T`` (s), wrapped to ``[-T/2, T/2)``; 0 for a model without a clock
    (``T`` not finite), whose crossing time does not matter."""
    if math.isfinite(T):
        ph = (t - t_ref) / T
        ph = (ph + 0.5) % 1.0 - 0.5
        dt = ph * T
    else:
        dt = np.zeros_like(np.asarray(t, dtype=float))
    return np.concatenate([np.asarray(dt, dtype=float)[..., None], y], axis=-1)


def classify(
    td_t: np.ndarray,
    td_y: np.ndarray,
    td_c: np.ndarray,
    outcomes: np.ndarray,
    speeds: np.ndarray,
    times: np.ndarray,
    ref: dict,
    period: float,
    strides: int,
    tol: float,
) -> dict[str, np.ndarray]:
    """Classify M walks from their crossings 1..K of the section.

    A crossing is compared by its time offset in the clock period (if the model has a
    clock) and its coordinates, in the max-norm, and by its mode's parts.

    Parameters
    ----------
    td_t : ndarray, shape (M, K)
        Times (s) of the crossings 1..K (NaN where missing).
    td_y : ndarray, shape (M, K, n)
        Their coordinates (the section's; any vectors compared entry by entry).
    td_c : ndarray of int, shape (M, K, k)
        The parts of the mode at each crossing (-1 where missing).
    outcomes : ndarray of int, shape (M,)
        Engine outcome codes (0 ok, in the order of :class:`fowalk.sim.results.Outcome`).
    speeds, times : ndarray, shape (M, K)
        Mean forward speed (m/s) and duration (s) of each return.
    ref : dict
        The orbit's crossings in one period: ``t`` (list), ``y`` (list of coordinate
        vectors), ``contacts`` (list of mode parts); one entry or lists of one are both
        accepted.
    period : float
        Clock period T (s); nan for a model without a clock (the time offset is then 0).
    strides, tol
        K, tolerance (section units).

    Returns
    -------
    dict of ndarray, shape (M,)
        ``outcome`` (class code), ``failure`` (outcome code), ``speed`` (m/s, the mean over
        the last period: ``sum dx / sum dt``), ``distance`` (max-norm distance of the last
        crossing from the nearest of the orbit's), ``period`` (1 to 4 for other gaits,
        else 0), ``strides_done``.
    """
    M, K = td_t.shape
    rt = np.atleast_1d(np.asarray(ref["t"], dtype=float))
    ry = np.asarray(ref["y"], dtype=float).reshape(rt.size, -1)
    rc = np.asarray(ref["contacts"], dtype=np.int64).reshape(rt.size, -1)
    t_ref = float(rt[0])
    period = float(period)
    g_refs = _crossing_coords(rt, ry, t_ref, period)  # (R, 1 + n)
    n_done = np.sum(np.isfinite(td_t), axis=1)
    g = _crossing_coords(td_t, td_y, t_ref, period)  # (M, K, 1 + n)

    def dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = a - b
        if math.isfinite(period):
            d[..., 0] = (d[..., 0] / period + 0.5) % 1.0 * period - 0.5 * period
        out = np.max(np.abs(d), axis=-1)
        return np.where(np.isfinite(out), out, np.inf)

    def same_c(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.all(a == b, axis=-1)

    def mean_speed(n: int) -> np.ndarray:
        dt = times[:, K - n : K]
        return np.sum(speeds[:, K - n : K] * dt, axis=1) / np.sum(dt, axis=1)

    cls = np.full(M, C_UNDECIDED, dtype=np.int8)
    per = np.zeros(M, dtype=np.int8)
    full = (outcomes == 0) & (n_done >= K)
    # distance to the nearest of the orbit's crossings (the mode's parts must match)
    d_all = np.stack([np.where(same_c(td_c[:, K - 1], rc[r]), dist(g[:, K - 1], g_refs[r]),
                               np.inf) for r in range(rt.size)])  # fmt: skip
    d_last = np.where(full, d_all.min(axis=0), np.inf)
    cls[full & (d_last <= tol)] = C_CONVERGED
    speed = np.where(full, mean_speed(min(K, rt.size)), np.nan)
    for p in range(1, MAX_PERIOD + 1):
        if K < 3 * p:
            break
        # two full periods repeat: crossing K-1-j equals crossing K-1-j-p, j < 2p
        rep = np.ones(M, dtype=bool)
        for j in range(2 * p):
            a, b = K - 1 - j, K - 1 - j - p
            rep &= (dist(g[:, a], g[:, b]) <= tol) & same_c(td_c[:, a], td_c[:, b])
        new = full & (cls == C_UNDECIDED) & rep & (d_last > 10 * tol)
        cls[new] = C_OTHER
        per[new] = p
        speed = np.where(new, mean_speed(p), speed)
    fell = outcomes != 0
    cls[fell] = C_FELL
    return {
        "outcome": cls,
        "failure": outcomes.astype(np.int8),
        "speed": speed,
        "distance": np.where(np.isfinite(d_last), d_last, np.nan),
        "period": per,
        "strides_done": n_done.astype(np.int16),
    }


def _walk_one(model, params, sec, z, K, engine, rtol, max_step):
    """Crossings 1..K of one walk from section state ``z``: times (K,), coordinates
    (K, dim), mode parts (K, k), speeds and durations (K,), and the outcome code."""
    from fowalk.maps.returnmap import (
        _one_crossing,
        _run,
        section_start,
        speed,
    )
    from fowalk.maps.section import EventSection

    k = len(sec.contacts)
    t_k = np.full(K, np.nan)
    z_k = np.full((K, sec.dim), np.nan)
    c_k = np.full((K, k), -1, dtype=np.int64)
    v_k = np.full(K, np.nan)
    dt_k = np.full(K, np.nan)
    try:
        t0, y0 = section_start(z, params, sec)
    except ValueError:  # no state has these coordinates: counted as a failed start
        return t_k, z_k, c_k, v_k, dt_k, OUTCOME_CODES.index(Outcome.NONPHYSICAL)
    if not isinstance(sec, EventSection):
        # one run of K periods, read at the section's crossings (samples every period)
        T = sec.period
        r = _run(params, y0, sec.mode, t0, K * T, engine, rtol, None, T, max_step=max_step)
        t_prev, y_prev = t0, y0
        for j in range(K):
            tj = t0 + (j + 1) * T
            i = int(np.argmin(np.abs(r.t - tj)))
            if abs(r.t[i] - tj) > 1e-9 * max(1.0, abs(tj)) or r.t[i] <= t_prev:
                break
            yj = r.y[i]
            # the sample's mode: the mode after the last event before it
            modes = getattr(r, "modes", None)
            mj = int(modes[i]) if modes is not None else model.encode(tuple(r.contacts[i]))
            t_k[j], z_k[j], c_k[j] = r.t[i], sec.from_state(yj, r.t[i]), model.decode(mj)
            dt_k[j] = r.t[i] - t_prev
            v_k[j] = speed(model, y_prev, yj, dt_k[j])
            t_prev, y_prev = r.t[i], yj
        return t_k, z_k, c_k, v_k, dt_k, OUTCOME_CODES.index(r.status)
    t, y, mode = t0, y0, sec.mode
    for j in range(K):
        tr, status, _ = _one_crossing(y, t, mode, params, sec, engine, rtol)
        if tr is None:
            return t_k, z_k, c_k, v_k, dt_k, OUTCOME_CODES.index(status)
        t_k[j], z_k[j], c_k[j] = tr.t1, sec.coords(tr.t1, tr.y1), model.decode(tr.mode1)
        dt_k[j] = tr.t1 - t
        v_k[j] = speed(model, y, tr.y1, dt_k[j])
        t, y, mode = tr.t1, tr.y1, tr.mode1
    return t_k, z_k, c_k, v_k, dt_k, 0


def _on_stride_event(model, sec) -> bool:
    """Whether ``sec`` is an engine-event section at the model's stride event."""
    from fowalk.maps.section import EventSection

    return (isinstance(sec, EventSection) and sec.guard is None
            and (sec.event, sec.leg) == (model.stride_event, model.stride_leg))  # fmt: skip


class StrideChart:
    """Coordinates of states just after the model's stride event (``model.stride_event`` of
    ``model.stride_leg``, after its reset): the chart of the model's own section at that
    event.

    The section is the sweep's section if it sits on the stride event (the rimless
    wheel's and the simplest walker's heel strike), else the first of the model's
    sections that does (the walker's ``touchdown``, under a stroboscopic sweep). A state
    is read in that section built for the state's mode (option ``mode``), so crossings in
    another mode get that mode's coordinates; a mode the section cannot take gets none
    (NaN: never the orbit's, never periodic).

    Parameters
    ----------
    model : Model
    params : ModelParams
    sec : Section
        The sweep's section.
    """

    def __init__(self, model, params, sec) -> None:
        from fowalk.maps.section import Section

        self.model, self.params = model, params
        self.name, self.options = None, {}
        if _on_stride_event(model, sec):
            self.name, self.options = sec.name, dict(sec.options)
        else:
            for name in model.sections:
                try:
                    s = Section.from_model(model, name, params)
                except (ValueError, TypeError):  # not valid for these parameters
                    continue
                if _on_stride_event(model, s):
                    self.name = name
                    break
        self._by_mode: dict[int, object] = {}

    @property
    def available(self) -> bool:
        """The model has a section at its stride event (valid for the parameters)."""
        return self.name is not None

    def section(self, mode: int):
        """The chart's section in ``mode``, or None if it has none in that mode."""
        from fowalk.maps.section import Section

        mode = int(mode)
        if mode not in self._by_mode:
            sec = None
            for opts in ({**self.options, "mode": mode}, self.options):
                try:
                    s = Section.from_model(self.model, self.name, self.params, **opts)
                except (ValueError, TypeError):
                    continue
                if s.mode == mode:
                    sec = s
                    break
            self._by_mode[mode] = sec
        return self._by_mode[mode]

    def coords(self, t: np.ndarray, y: np.ndarray, modes: np.ndarray, dim: int = 0) -> np.ndarray:
        """Coordinates, shape (..., max(dim, widest mode's)), of states ``y`` (...,
        n_state) at times ``t`` (...) in ``modes`` (..., -1 where missing).

        A mode with fewer coordinates is padded with zeros (two states of one mode have
        the same coordinates, so padding never differs between states that are compared);
        a missing state, or one in a mode the chart cannot take, is NaN throughout.
        """
        t, y, modes = np.asarray(t), np.asarray(y), np.asarray(modes)
        flat = [(i, int(m)) for i, m in enumerate(modes.reshape(-1)) if m >= 0]
        secs = {m: self.section(m) for m in {m for _, m in flat}}
        dim = max([dim] + [s.dim for s in secs.values() if s is not None])
        out = np.full((modes.size, max(dim, 1)), np.nan)
        tf, yf = t.reshape(-1), y.reshape(-1, y.shape[-1])
        for i, m in flat:
            s = secs[m]
            if s is not None and np.isfinite(yf[i]).all():
                out[i] = 0.0
                out[i, : s.dim] = s.from_state(yf[i], float(tf[i]))
        return out.reshape(*modes.shape, out.shape[-1])


def stride_events_per_return(sec, n_ref: int) -> int:
    """Stride events walked per return of the sweep: one per period on a stroboscopic
    section (the walker's K strides), else the orbit's stride events in one return."""
    return 1 if sec.stroboscopic else max(1, int(n_ref))


def _lifted_starts(model, params, sec, Z):
    """Start time, state and mode of every cell (``Section.lift`` at the crossing of
    :func:`fowalk.maps.returnmap.section_start`); ``ok`` False where no state has the
    cell's coordinates."""
    from fowalk.maps.returnmap import crossing_index
    from fowalk.maps.section import EventSection

    n0 = crossing_index(params) + (1 if isinstance(sec, EventSection) else 0)
    M = Z.shape[0]
    t0 = np.zeros(M)
    y0 = np.zeros((M, model.n_state))
    m0 = np.zeros(M, dtype=np.int64)
    ok = np.ones(M, dtype=bool)
    for m in range(M):
        try:
            t0[m], y0[m], m0[m] = sec.lift(Z[m], n0)
        except ValueError:  # no state has these coordinates: counted as a failed start
            ok[m] = False
    return t0, y0, m0, ok


def _max_time(sec, n: int, K: int) -> tuple[float, float]:
    """Longest simulated time (s) of a walk of ``n`` stride events (``K`` returns), and the
    time scale it is made of: three periods per stride and two more on a stroboscopic
    section (the walker: ``3 T (K + 2)``, as before), the section's time limit per return
    and two more on an event section."""
    if sec.stroboscopic:
        T = sec.period
        return 3.0 * T * (n + 2), T
    return sec.max_time * (K + 2), sec.max_time


def _reference_walk(model, params, t0, y0, m0, n, rtol, max_step, max_time, sample_dt):
    """Stride events 1..n of one run of the reference engine: times, states, modes and
    the outcome code (as the compiled batch records them)."""
    from fowalk.maps.returnmap import mode_after
    from fowalk.sim.api import simulate

    r = simulate(params, y0, int(m0), engine="reference", t0=t0, duration=max_time, rtol=rtol,
                 atol=rtol, sample_dt=sample_dt, max_strides=n - 1,
                 max_step=max_step)  # fmt: skip
    evs = r.events_of(model.stride_event, leg=model.stride_leg)[:n]
    t = np.full(n, np.nan)
    y = np.full((n, model.n_state), np.nan)
    modes = np.full(n, -1, dtype=np.int64)
    for k, e in enumerate(evs):
        t[k], y[k], modes[k] = e.t, e.y_after, mode_after(model, e)
    return t, y, modes, OUTCOME_CODES.index(r.status)


def _stride_event_walks(model, params, sec, Z, n, task):
    """Walk the cells ``Z`` through ``n`` stride events: start and event times (M, n + 1),
    states (M, n + 1, n_state), modes after the events (M, n) and outcome codes (M,)."""
    M = Z.shape[0]
    t0, y0, m0, ok = _lifted_starts(model, params, sec, Z)
    t = np.full((M, n + 1), np.nan)
    y = np.full((M, n + 1, model.n_state), np.nan)
    modes = np.full((M, n), -1, dtype=np.int64)
    outcomes = np.zeros(M, dtype=np.int64)
    outcomes[~ok] = OUTCOME_CODES.index(Outcome.NONPHYSICAL)
    t[:, 0], y[:, 0] = t0, y0
    rtol, max_step = float(task["rtol"]), float(task["max_step"])
    max_time, sample_dt = _max_time(sec, n, int(task["strides"]))
    threads = max(1, int(task.get("threads", 1)))
    # one batch per start time (a stroboscopic section: one for all cells)
    for ts in np.unique(t0[ok]):
        idx = np.flatnonzero(ok & (t0 == ts))
        if task["engine"] == "fast":
            from fowalk.sim.engine import simulate_batch

            parts = np.array([model.decode(int(m)) for m in m0[idx]], dtype=np.int64)
            b = simulate_batch(params, y0[idx], parts, t0=float(ts), n_strides=n,
                               n_jobs=threads, rtol=rtol, max_step=max_step,
                               max_time=max_time)  # fmt: skip
            t[idx, 1:] = b.section_times[:, 1:]
            y[idx, 1:] = b.section_states[:, 1:]
            modes[idx] = b.section_modes[:, 1:]
            outcomes[idx] = b.outcomes
            continue

        def walk(i: int, ts=ts):
            return _reference_walk(model, params, float(ts), y0[i], m0[i], n, rtol, max_step,
                                   max_time, sample_dt)  # fmt: skip

        if threads > 1 and idx.size > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(min(threads, idx.size)) as pool:
                walks = list(pool.map(walk, idx))
        else:
            walks = [walk(i) for i in idx]
        for i, (ti, yi, mi, oi) in zip(idx, walks, strict=True):
            t[i, 1:], y[i, 1:], modes[i], outcomes[i] = ti, yi, mi, oi
    return t, y, modes, outcomes


def _walk_stride_events(model, params, sec, Z, task) -> dict[str, np.ndarray]:
    """The stride-event classification of the cells ``Z`` (:func:`walk_cells`)."""
    ref = task["ref"]
    rt = np.atleast_1d(np.asarray(ref["t"], dtype=float))
    ry = np.asarray(ref["y"], dtype=float).reshape(rt.size, -1)
    rm = np.atleast_1d(np.asarray(ref["modes"], dtype=np.int64))
    n = int(task["strides"]) * stride_events_per_return(sec, rt.size)
    t, y, modes, outcomes = _stride_event_walks(model, params, sec, Z, n, task)
    # speeds as the batch kernel words them: the advance of the model's POSITION between
    # consecutive stride events (the walker: x between left touchdowns)
    times = np.diff(t, axis=1)
    pos = getattr(model.module, "POSITION", None)
    speeds = np.diff(y[:, :, int(pos)], axis=1) / times if pos is not None else times * np.nan
    td_t, td_y = t[:, 1:], y[:, 1:]
    chart = StrideChart(model, params, sec)
    # only the last 3 MAX_PERIOD events are compared (classify); the others stay NaN
    tail = slice(max(0, n - 3 * MAX_PERIOD), n)
    ref_g = chart.coords(rt, ry, rm)
    g_tail = chart.coords(td_t[:, tail], td_y[:, tail], modes[:, tail], ref_g.shape[-1])
    if g_tail.shape[-1] > ref_g.shape[-1]:
        ref_g = chart.coords(rt, ry, rm, g_tail.shape[-1])
    g = np.full((Z.shape[0], n, g_tail.shape[-1]), np.nan)
    g[:, tail] = g_tail
    k = len(model.decode(int(rm[0])))
    dec = np.array([model.decode(int(m)) if m >= 0 else (-1,) * k for m in modes.reshape(-1)],
                   dtype=np.int64).reshape(*modes.shape, k)  # fmt: skip
    cref = {"t": list(rt), "y": ref_g.tolist(), "contacts": ref["contacts"]}
    return classify(td_t, g, dec, outcomes, speeds, times, cref, _clock_period(sec), n,
                    float(task["tol"]))  # fmt: skip


def _clock_period(sec) -> float:
    """The period (s) modulo which crossing times are compared: the stroboscopic period,
    an event section's declared clock period, nan for a model without a clock."""
    return float(sec.period)


def walk_cells(task: dict, Z: np.ndarray) -> dict[str, np.ndarray]:
    """Walk the section states ``Z`` (cells x dim) and classify them (:func:`classify`).

    Every cell starts from its section state lifted to a full state (``Section.lift``).
    With a stride-event reference (``task["ref"]["kind"] == "stride_event"``: the model
    has a section at its stride event) the cells run through the compiled batch engine
    (or the reference engine) to their ``K`` returns' stride events and are compared
    there with the orbit's state at the same event, in that section's coordinates
    (:class:`StrideChart`): on a stroboscopic sweep the classification is made at the
    stride events between the section's crossings, not at the crossings themselves,
    which a walk started on the section reaches alike. Otherwise each cell is walked
    through ``K`` returns to the sweep's section and compared at its crossings.

    ``task`` holds plain data only: ``model`` (a registry name or a model file),
    ``params`` (effective parameter dict), ``section`` and ``section_options``,
    ``strides``, ``engine``, ``rtol``, ``max_step``, ``tol``, ``ref`` and ``threads``.
    """
    from fowalk.maps.section import Section
    from fowalk.model.registry import get_model

    model = get_model(task["model"])
    params = model.params_cls(**task["params"])
    sec = Section.from_model(model, task["section"], params, **task.get("section_options", {}))
    Z = np.asarray(Z, dtype=float)
    if task["ref"].get("kind") == "stride_event":
        return _walk_stride_events(model, params, sec, Z, task)
    return _walk_section_crossings(model, params, sec, Z, task)


def _walk_section_crossings(model, params, sec, Z, task) -> dict[str, np.ndarray]:
    """The section-crossing classification of the cells ``Z`` (:func:`walk_cells`)."""
    M, K = Z.shape[0], int(task["strides"])
    k = len(sec.contacts)
    td_t = np.full((M, K), np.nan)
    td_y = np.full((M, K, sec.dim), np.nan)
    td_c = np.full((M, K, k), -1, dtype=np.int64)
    outcomes = np.zeros(M, dtype=np.int64)
    speeds = np.full((M, K), np.nan)
    times = np.full((M, K), np.nan)

    def walk(m: int):
        return _walk_one(model, params, sec, Z[m], K, task["engine"], float(task["rtol"]),
                         float(task["max_step"]))  # fmt: skip

    n_threads = max(1, int(task.get("threads", 1)))
    if n_threads > 1 and M > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(n_threads, M)) as pool:
            walks = list(pool.map(walk, range(M)))
    else:
        walks = [walk(m) for m in range(M)]
    for m, w in enumerate(walks):
        td_t[m], td_y[m], td_c[m], speeds[m], times[m], outcomes[m] = w
    # the crossing time matters modulo a stroboscopic period (on an event section any
    # clock phase the model has is a coordinate of the section)
    period = sec.period if sec.stroboscopic else math.nan
    return classify(td_t, td_y, td_c, outcomes, speeds, times, task["ref"], period, K,
                    float(task["tol"]))  # fmt: skip


@dataclass(frozen=True)
class BasinCells:
    """The ``evaluate`` of a basin sweep: flat cells of ``grid`` to their classification.

    Attributes
    ----------
    task : dict
        The settings of :func:`walk_cells` (plain data).
    grid : Grid
        The two swept axes.
    z_star : ndarray, shape (dim,)
        The fixed point; a cell replaces its coordinates ``axes`` by the cell's values.
    axes : tuple of int
        Indices of the swept coordinates in the section state (one or two).
    """

    task: dict
    grid: Grid
    z_star: np.ndarray
    axes: tuple[int, ...]

    def states(self, cells: np.ndarray) -> np.ndarray:
        """Section states (len(cells), dim) of flat cells ``cells``."""
        Z = np.tile(self.z_star, (len(cells), 1))
        for i, v in zip(self.axes, self.grid.coords(cells), strict=True):
            Z[:, i] = v
        return Z

    def __call__(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        return walk_cells(self.task, self.states(cells))


def warm_up(_: int = 0) -> float:
    """Compile the fast engine in this worker process (seconds taken)."""
    from fowalk.sim.engine import compile_engine

    return compile_engine(batch=True)
