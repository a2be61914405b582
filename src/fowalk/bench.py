"""Benchmark of the compiled engine against the reference engine (``fowalk bench``).

:func:`bench_engine` measures, in one run and for one preset of any model and tolerance, the
reference engine's and the fast engine's wall time per stride, their ratio, the batch
throughput on all cores and the largest difference between the two engines' states.
:func:`bench_continuation` measures the continuation of a branch of gaits: accepted
points per second with both multiplier sets at every point. :func:`bench_atlas` measures a
two-parameter atlas map: cells per second and the total time.
"""

from __future__ import annotations

import math
import os
import platform
import time
from typing import Any

import numpy as np

from fowalk.model.backend import bind
from fowalk.model.registry import get_model, model_of
from fowalk.model.registry import preset as get_preset

__all__ = ["bench_atlas", "bench_continuation", "bench_engine", "machine_info", "walking_start"]


def walking_start(
    name: str | None, model: str | None = None
) -> tuple[Any, np.ndarray, tuple[int, ...], float]:
    """A walking initial condition ``(params, y0, contacts0, t0)`` for preset ``name`` of
    any built-in model, or of ``model`` (a model name or ``.py`` file; ``name=None``: its
    first preset); ``contacts0``: the decoded parts of the start mode.

    The model's ``walking_start(params)`` if it declares one (the walker: mid-stride with
    the on-gait start-up, or mid-stance for the bslip, :func:`fowalk.model.walker.walking_start`),
    else its ``start(params)``.
    """
    params = get_model(model).preset() if name is None else get_preset(name, model)
    model = model_of(params)
    fn = getattr(model.module, "walking_start", None)
    if fn is not None:
        p, t0, y0, m0 = fn(params)
    else:
        p = params
        t0, y0, m0 = model.start(params)
    return p, np.asarray(y0, dtype=float), model.decode(m0), float(t0)


def machine_info() -> dict[str, Any]:
    """The machine and library versions a timing was taken on, and the load average."""
    import numba
    import scipy

    try:
        load = os.getloadavg()
    except OSError:  # pragma: no cover - not on every platform
        load = (math.nan, math.nan, math.nan)
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numba_version": numba.__version__,
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "load_average_1min": load[0],
    }


def _agreement(fast: Any, ref: Any, n: int) -> tuple[bool, float, float]:
    """Whether two runs log the same events (leg, name), and the largest differences of the
    first ``n`` state entries (the walker: X, Y, VX, VY, m and m/s) over the event states
    after the reset and the final state, and of the event times (s); only the final state
    when the event logs differ."""
    same = [(e.leg, e.name) for e in fast.events] == [(e.leg, e.name) for e in ref.events]
    dy = [np.abs(fast.y_final[:n] - ref.y_final[:n]).max()]
    dt = [0.0]
    if same:
        for a, b in zip(fast.events, ref.events, strict=True):
            dy.append(np.abs(a.y_after[:n] - b.y_after[:n]).max())
            dt.append(abs(a.t - b.t))
    return same, float(max(dy)), float(max(dt))


def _n_compared(model: Any) -> int:
    """State entries the agreement compares: the first four (the walker: its mass position
    and velocity X, Y, VX, VY), or every dynamic entry (``N_DYN``, else ``N_ERR``) if a
    model has fewer."""
    return min(4, int(getattr(model.module, "N_DYN", model.n_err)))


def _perturbed(model: Any, y: np.ndarray, n_batch: int, seed: int) -> np.ndarray:
    """``n_batch`` seeded perturbations of ``y``: the model's ``BENCH_PERTURB`` (standard
    deviation by state entry; the walker: VX 0.02 m/s, Y 0.002 m), else 1e-3 (1 + |y_i|)
    on each coordinate of the model's first section."""
    rng = np.random.default_rng(seed)
    ys = np.tile(y, (n_batch, 1))
    spec = getattr(model.module, "BENCH_PERTURB", None)
    if spec is None:
        sec = next(iter(model.sections.values()))
        coords = getattr(sec, "coords", ())
        spec = {c: 1e-3 * (1.0 + abs(y[model.state[c]])) for c in coords}
    for name, sd in spec.items():
        ys[:, model.state[name]] += rng.normal(0.0, sd, n_batch)
    return ys


def _time_batch(
    p: Any,
    sec: Any,
    n_batch: int,
    strides: int,
    *,
    n_jobs: int,
    seed: int,
    rtol: float,
    max_step: float,
    repeats: int,
    T: float,
) -> tuple[list[float], list[float], float, Any]:
    """Time :func:`~fowalk.sim.engine.simulate_batch` on ``n_jobs`` threads and on one.

    The batch: ``n_batch`` perturbed copies (seeded, :func:`_perturbed`) of the state just
    after the first stride event (the walker: left touchdown) of the section run ``sec``.
    Returns the wall times (s) of the repeats on ``n_jobs`` threads and on one, the strides
    actually simulated (falls end early; ``T`` s of simulated time each) and the last
    batch result.
    """
    from fowalk.sim import engine

    ys = _perturbed(model_of(p), sec.section_states[1], n_batch, seed)
    c_sec = int(sec.section_modes[1])
    t_sec = float(sec.section_times[1])

    def timed(jobs: int) -> tuple[list[float], Any]:
        runs = []
        for _ in range(repeats):
            t = time.perf_counter()
            res = engine.simulate_batch(p, ys, c_sec, t0=t_sec, n_strides=strides, n_jobs=jobs,
                                        rtol=rtol, max_step=max_step)  # fmt: skip
            runs.append(time.perf_counter() - t)
        return runs, res

    runs, batch = timed(n_jobs)
    done = np.nansum(batch.stride_times) / T
    runs1, _ = timed(1)  # the same batch on one thread: the parallel speed-up obtained
    return runs, runs1, done, batch


def bench_engine(
    preset: str | None = "case2",
    rtol: float = 1e-9,
    n_batch: int = 1000,
    strides: int = 10,
    *,
    repeats: int = 5,
    slow_repeats: int = 3,
    n_jobs: int = -1,
    seed: int = 0,
    max_step: float = 0.02,
    section_max_step: float | None = None,
    model: str | None = None,
) -> dict[str, Any]:
    """Time both engines on the same preset and tolerance.

    Parameters
    ----------
    preset : str or None
        Preset name of any built-in model (:func:`fowalk.model.registry.preset`), or of
        ``model``; ``None`` with a ``model``: its first preset. The start is
        :func:`walking_start`.
    rtol : float
        Relative and absolute tolerance of both engines.
    n_batch : int
        Initial conditions in the batch run (perturbed copies of the first left-touchdown
        state, seeded).
    strides : int
        Strides per run (``max_strides`` of the single runs, ``n_strides`` of the batch).
    repeats : int
        The fast single runs are timed this many times.
    slow_repeats : int
        The reference run and each batch run are timed this many times. Every time
        reported is the minimum over its repeats (the estimator of :mod:`timeit`: on a
        shared machine the noise only ever adds time), and the ratios are ratios of
        minima; the individual repeats are reported too (``*_runs``).
    n_jobs : int
        Threads of the batch run (-1: all cores).
    seed : int
        Seed of the batch perturbations.
    max_step : float
        Largest step (s) of every run, the same for both engines (default 0.02 s, the
        default of ``simulate`` and of the engine; with it a 1.15 s stride takes at least
        58 steps, so the step count is dominated by it at rtol 1e-9).
    section_max_step : float, optional
        Largest step (s) of the section-only runs (``strides_fast`` and the batch) alone;
        default ``max_step``. For measuring what a larger step buys there (the accuracy it
        costs: ``analysis/max_step_study.py``); the agreement of the two engines does not
        depend on it.
    model : str, optional
        A built-in or installed model's name, or a model module's ``.py`` file, whose
        preset ``preset`` is timed.

    Returns
    -------
    dict
        ``reference_s_per_stride``, ``engine_s_per_stride`` (``simulate_fast``, full output),
        ``sections_s_per_stride`` (``strides_fast``), ``ratio`` (reference / engine),
        ``ratio_sections``, ``batch_strides_per_s`` (``n_jobs`` threads),
        ``batch_1thread_strides_per_s`` and ``batch_speedup`` (the same batch on one thread),
        ``reference_s_runs``, ``batch_strides_per_s_runs``,
        ``batch_1thread_strides_per_s_runs`` (every repeat), ``batch_n``, ``batch_outcomes``
        (counts by outcome), ``max_state_diff`` (largest absolute difference of X, Y, VX, VY
        over all event states and the final state; m and m/s), ``max_event_time_diff`` (s),
        ``same_events``, ``reference_steps``, ``engine_steps`` (integrator steps of the
        single runs) and the steps per stride, ``compile_s`` (first-compile cost in this
        process; 0 if the engine was already compiled), the settings and machine information.

    Notes
    -----
    A stride is one Zeno window of simulated time (the model's ``zeno_period`` hook; the
    walker: one clock period ``T``), or, for a model without the hook, the mean time
    between the reference run's stride events: seconds per stride = wall time /
    (simulated time / T), for both engines on the same run.
    """
    from fowalk.sim import engine
    from fowalk.sim.engine.kernels import compiled_kernels
    from fowalk.sim.reference import simulate_reference

    if preset is None:  # the model's first preset, by name
        preset = next(iter(get_model(model).presets))
    p, y0, c0, t0 = walking_start(preset, model)
    model = model_of(p)
    pv = p.vector()
    T = float(bind(model).zeno_period(pv)) if "zeno_period" in model.hooks else None
    if T is None:  # the mean stride time of a short reference run
        probe = simulate_reference(p, y0, c0, t0=t0, duration=60.0, max_strides=3, rtol=rtol,
                                   atol=rtol, max_step=max_step)  # fmt: skip
        ts = probe.event_times(model.stride_event, leg=model.stride_leg)
        T = float(np.diff(ts).mean()) if len(ts) > 1 else 1.0
    kw = dict(t0=t0, duration=60.0 * T, max_strides=strides, rtol=rtol, atol=rtol,
              max_step=max_step)  # fmt: skip

    compiled = compiled_kernels.cache_info().currsize > 0
    t = time.perf_counter()
    engine.compile_engine(params=p)
    compile_s = 0.0 if compiled else time.perf_counter() - t

    ref_runs = []
    for _ in range(slow_repeats):
        t = time.perf_counter()
        ref = simulate_reference(p, y0, c0, **kw)
        ref_runs.append(time.perf_counter() - t)
    ref_wall = min(ref_runs)
    n_ref = (ref.t[-1] - t0) / T

    fast_wall = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fast = engine.simulate_fast(p, y0, c0, **kw)
        fast_wall = min(fast_wall, time.perf_counter() - t)
    n_fast = (fast.t[-1] - t0) / T

    sec_step = max_step if section_max_step is None else float(section_max_step)
    sec_wall = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        sec = engine.strides_fast(p, None, y0, c0, t0, strides + 1, rtol=rtol,
                                  max_step=sec_step)  # fmt: skip
        sec_wall = min(sec_wall, time.perf_counter() - t)
    n_sec = (sec.section_times[-1] - t0) / T

    same, max_dy, max_dt = _agreement(fast, ref, _n_compared(model))

    batch_runs, batch1_runs, done, batch = _time_batch(p, sec, n_batch, strides, n_jobs=n_jobs,
                                                       seed=seed, rtol=rtol, max_step=sec_step,
                                                       repeats=slow_repeats, T=T)  # fmt: skip
    batch_wall = min(batch_runs)
    batch1_wall = min(batch1_runs)

    out: dict[str, Any] = {
        "preset": preset,
        "model": model.name,
        "rtol": rtol,
        "strides": strides,
        "max_step": max_step,
        "section_max_step": sec_step,
        "reference_s_per_stride": ref_wall / n_ref,
        "engine_s_per_stride": fast_wall / n_fast,
        "sections_s_per_stride": sec_wall / n_sec,
        "ratio": (ref_wall / n_ref) / (fast_wall / n_fast),
        "ratio_sections": (ref_wall / n_ref) / (sec_wall / n_sec),
        "batch_n": n_batch,
        "batch_wall_s": batch_wall,
        "batch_strides_per_s": done / batch_wall,
        "batch_1thread_strides_per_s": done / batch1_wall,
        "batch_speedup": batch1_wall / batch_wall,
        "reference_s_runs": ref_runs,
        "batch_strides_per_s_runs": [done / w for w in batch_runs],
        "batch_1thread_strides_per_s_runs": [done / w for w in batch1_runs],
        "batch_outcomes": {
            o.value: int((batch.outcomes == i).sum()) for i, o in enumerate(engine.OUTCOMES)
        },
        "max_state_diff": max_dy,
        "max_event_time_diff": max_dt,
        "same_events": bool(same),
        "reference_steps": int(ref.n_steps),
        "engine_steps": int(fast.n_steps),
        "reference_steps_per_stride": ref.n_steps / n_ref,
        "engine_steps_per_stride": fast.n_steps / n_fast,
        "compile_s": compile_s,
    }
    out.update(machine_info())
    return out


def bench_continuation(
    preset: str = "case2",
    param: str = "fp_kv",
    p_to: float = 0.80,
    *,
    n_points: int = 40,
    ds: float = 0.05,
    jacobian: str = "fd",
    repeats: int = 1,
) -> dict[str, Any]:
    """Time the continuation of a branch of gaits (``fowalk bench --continuation``).

    The branch: preset ``preset`` on its default section (the walker: stroboscopic at
    phase 0.3) continued in ``param`` from the preset's value toward ``p_to``, fast engine,
    the map Jacobian by ``jacobian``, both multiplier sets (feedback on and frozen) and the
    monitors at every point, ``n_points`` points at most (the branch may end earlier: at
    ``p_to``, a fall, a step below the minimum).

    Parameters
    ----------
    preset, param, p_to
        The branch.
    n_points : int
        Largest number of points.
    ds : float
        First step (scaled arclength).
    jacobian : str
        ``"fd"``, ``"saltation"`` or ``"shooting"``
        (:data:`fowalk.continuation.gaits.JACOBIANS`).
    repeats : int
        The continuation is timed this many times; the minimum counts.

    Returns
    -------
    dict
        ``points_per_s`` (accepted points / wall time of the continuation, the start orbit
        excluded), ``points``, ``continuation_s`` (minimum over the repeats) and
        ``continuation_s_runs``, ``start_s`` (the start orbit's search), ``evaluations``
        (calls of the problem's ``evaluate``) and ``evaluations_per_point``, ``branch_end``,
        ``special_points`` (types), ``p_first`` / ``p_last``, ``max_residual``, the settings
        and the machine (:func:`machine_info`).
    """
    from fowalk.continuation.arclength import continue_branch
    from fowalk.continuation.gaits import GaitProblem, start_point
    from fowalk.sim import engine

    p = get_preset(preset)
    t = time.perf_counter()
    engine.compile_engine(params=p)  # excluded: a first compile, or the disk cache's load
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    prob = GaitProblem(p, param, jacobian=jacobian)
    x0, p0, _ = start_point(prob)
    start_s = time.perf_counter() - t
    counter = _CountingProblem(prob)
    p_lo, p_hi = sorted((float(p0), float(p_to)))
    runs, branch = [], None
    for _ in range(repeats):
        counter.calls = 0
        t = time.perf_counter()
        branch = continue_branch(counter, x0, p0, p_range=(p_lo, p_hi),
                                 direction=1 if p_to > p0 else -1, ds=ds,
                                 max_points=n_points)  # fmt: skip
        runs.append(time.perf_counter() - t)
    wall = min(runs)
    n = len(branch.points)
    out: dict[str, Any] = {
        "preset": preset,
        "param": param,
        "p_to": p_to,
        "jacobian": jacobian,
        "max_points": n_points,
        "ds": ds,
        "points": n,
        "points_per_s": n / wall,
        "continuation_s": wall,
        "continuation_s_runs": runs,
        "start_s": start_s,
        "compile_s": compile_s,
        "evaluations": counter.calls,
        "evaluations_per_point": counter.calls / max(n, 1),
        "unknowns": len(prob.names),
        "frozen_multipliers": bool(n and branch.points[0].frozen_multipliers.size),
        "branch_end": {"status": branch.end.value, "message": branch.end_message},
        "special_points": [s.type for s in branch.special],
        "p_first": float(branch.points[0].p) if n else None,
        "p_last": float(branch.points[-1].p) if n else None,
        "max_residual": float(branch.max_residual) if n else None,
    }
    out.update(machine_info())
    return out


#: The atlas map's target: 64 x 64 cells on 2 cores within this many seconds.
ATLAS_TARGET_S = 300.0


def bench_atlas(
    preset: str = "case2",
    map: str = "pushoff",  # noqa: A002 - the map's name, as in fowalk atlas --maps
    *,
    n: int = 64,
    backend: str = "loky",
    n_jobs: int | None = 2,
    out: str | None = None,
) -> dict[str, Any]:
    """Time an atlas map (``fowalk bench --atlas``): :func:`fowalk.atlas.maps.run_map`.

    The whole map is timed: the serial seed column (its first cell by the homotopy from
    the preset's gait), then the rows on ``backend`` with ``n_jobs`` workers (their start,
    and each worker's load of the engine from the disk cache, included). The first numba
    compile in this process is excluded.

    Parameters
    ----------
    preset : str
        The base preset.
    map : str
        A name of :data:`fowalk.atlas.maps.MAPS`.
    n : int
        Cells along each axis.
    backend : {"loky", "serial", "dask"}
    n_jobs : int, optional
        Workers (default 2: the target is for 2 cores).
    out : str, optional
        Map file to write (default: none; an existing file would be resumed, so a timing
        writes a new one).

    Returns
    -------
    dict
        ``total_s`` (the map's wall time), ``cells``, ``cells_per_s``, ``seed_column_s``,
        ``s_per_cell_per_worker`` (wall time x workers / cells), ``target_s``,
        ``target_met``, the cell counts by status and of admissible and frozen-stable
        cells (per frozen reading), the settings and the machine (:func:`machine_info`).
    """
    from fowalk.atlas.maps import STATUSES, run_map
    from fowalk.sim import engine
    from fowalk.sweeps.grid import n_workers

    p = get_preset(preset)
    t = time.perf_counter()
    engine.compile_engine(params=p)  # excluded: a first compile, or the disk cache's load
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    ds = run_map(preset, map, n=n, backend=backend, n_jobs=n_jobs, out=out, resume=False)
    wall = time.perf_counter() - t
    status = np.asarray(ds["status"].values)
    ok = status == STATUSES.index("ok")
    fz = np.asarray(ds["frozen_max_modulus"].values)
    adm = ok & (np.asarray(ds["admissible"].values) == 1)
    readings = [str(r) for r in ds["frozen_reading"].values]
    workers = 1 if backend == "serial" else n_workers(n_jobs)
    out_d: dict[str, Any] = {
        "preset": preset,
        "map": map,
        "x_field": ds.attrs["x_field"],
        "y_field": ds.attrs["y_field"],
        "n": int(n),
        "backend": backend,
        "workers": workers,
        "cells": int(status.size),
        "total_s": wall,
        "cells_per_s": status.size / wall,
        "seed_column_s": float(ds.attrs["seed_column_s"]),
        "s_per_cell_per_worker": wall * workers / status.size,
        "target_s": ATLAS_TARGET_S,
        "target_met": bool(int(n) >= 64 and wall <= ATLAS_TARGET_S),
        "compile_s": compile_s,
        "status_counts": {s: int((status == k).sum()) for k, s in enumerate(STATUSES)},
        "admissible_cells": int(adm.sum()),
        "frozen_stable_cells": {
            r: int((ok & (fz[..., i] < 1.0)).sum()) for i, r in enumerate(readings)
        },  # fmt: skip
        "admissible_frozen_stable_cells": {
            r: int((adm & (fz[..., i] < 1.0)).sum()) for i, r in enumerate(readings)
        },  # fmt: skip
        "feedback_stable_cells": int((ok & (np.asarray(ds["max_modulus"].values) < 1)).sum()),
    }
    out_d.update(machine_info())
    return out_d


class _CountingProblem:
    """A branch problem that counts the calls of ``evaluate`` of the problem it wraps
    (every other attribute is the wrapped problem's)."""

    def __init__(self, problem: Any) -> None:
        self._problem = problem
        self.calls = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._problem, name)

    def evaluate(self, x: np.ndarray, p: float, **kw: Any) -> Any:
        """The wrapped problem's ``evaluate``, counted."""
        self.calls += 1
        return self._problem.evaluate(x, p, **kw)
