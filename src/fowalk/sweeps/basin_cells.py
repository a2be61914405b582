"""Walking and classifying the cells of a basin sweep (runs in the worker processes).

Every cell is a start on the sweep's section (any section of any model): the fixed point
with the two swept coordinates replaced by the cell's values. It is walked through ``K``
returns to the section and classified by the section coordinates of its last crossings
(:func:`classify`; the classes are described in :mod:`fowalk.sweeps.basins`).
:class:`BasinCells` is the picklable ``evaluate`` that :func:`fowalk.sweeps.grid.run_grid`
sends to the workers: plain data only (the model's name or file, parameter dict, section
name and options, orbit reference, axis values).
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
    "classify",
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


def walk_cells(task: dict, Z: np.ndarray) -> dict[str, np.ndarray]:
    """Walk the section states ``Z`` (cells x dim) and classify them (:func:`classify`).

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

    # threads: the compiled engine's kernels release the GIL; every walk is independent
    # and deterministic, so the results do not depend on the number of threads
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
