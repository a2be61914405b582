"""Python API of the compiled engine: argument checks, the kernel calls, the result types.

:func:`simulate_fast` returns the same :class:`~fowalk.sim.results.SimResult` as the
reference engine (``engine="fast"``); :func:`strides_fast` returns the Poincare-section
states of one run only, :func:`simulate_batch` those of many initial conditions and/or
parameter sets in parallel threads; :func:`compile_engine` compiles (or loads from the disk
cache) the kernels of :mod:`fowalk.sim.engine.kernels` now rather than on first use.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from fowalk.model.equations import N_PHYS, N_STATE, Contact, S
from fowalk.model.hybrid import initial_contacts, standing_state
from fowalk.model.params import N_PARAMS, P, WalkerParams, preset
from fowalk.model.registry import model_of
from fowalk.sim.breakpoints import phase_breaks
from fowalk.sim.engine.kernels import compiled_kernels
from fowalk.sim.engine.tables import (
    GUARD_NAMES,
    MODEL_NAMES,
    OUTCOMES,
    R_END,
    R_SOLVER,
    R_STRIDES,
    R_ZENO_CHAIN,
    R_ZENO_EVENTS,
)
from fowalk.sim.results import Event, Outcome, SimResult, check_contacts, start_state

__all__ = [
    "BatchResult",
    "StridesResult",
    "compile_engine",
    "simulate_batch",
    "simulate_fast",
    "strides_fast",
]


def compile_engine(batch: bool = True) -> float:
    """Compile the engine now (normally done on first use); returns the seconds taken.

    Parameters
    ----------
    batch : bool
        Also compile the parallel batch kernel.
    """
    t = time.perf_counter()
    p = preset("case2")
    y0 = standing_state(p.vector())
    strides_fast(p.vector(), "ankle", y0, (1, 1), 0.0, 1, max_time=0.01)
    simulate_fast(p, y0, duration=0.01)
    if batch:
        simulate_batch(p, y0[None, :], (1, 1), t0=0.0, n_strides=1, max_time=0.01)
    return time.perf_counter() - t


def _breaks(pvec: np.ndarray) -> np.ndarray:
    """The reference engine's phase knots, padded to 9 entries (duplicates are harmless)."""
    b = phase_breaks(pvec)
    return np.array(b + [b[-1]] * (9 - len(b)), dtype=float)


def _pvec(pvec: Any) -> np.ndarray:
    v = np.array(pvec, dtype=float, order="C")  # a writable copy: one compiled signature
    if v.shape != (N_PARAMS,):
        raise ValueError(f"pvec has shape {v.shape}; expected ({N_PARAMS},) (len(P))")
    return v


def simulate_fast(
    params: WalkerParams,
    y0: np.ndarray | None = None,
    contacts0: tuple[int, int] | None = None,
    *,
    t0: float = 0.0,
    duration: float = 10.0,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.02,
    sample_dt: float = 0.002,
    max_strides: int | None = None,
) -> SimResult:
    """Simulate the walker with the compiled engine; same contract as
    :func:`fowalk.sim.api.simulate`.

    Parameters
    ----------
    params : WalkerParams
    y0 : ndarray, shape (N_STATE,), optional
        Initial state (default: standing, :func:`fowalk.model.hybrid.standing_state`).
    contacts0 : (int, int), optional
        Initial contact states (default: both feet on the ground).
    t0, duration : float
        Start time and length (s) of the run (absolute clock).
    rtol, atol : float
        DOP853 tolerances.
    max_step : float
        Largest step (s).
    sample_dt : float
        Spacing (s) of the uniform output grid (events are added to it).
    max_strides : int, optional
        Stop (status ``ok``) once more than this many left touchdowns happened, exactly as
        the reference engine does.

    Returns
    -------
    SimResult
        With ``engine="fast"``; ``t`` shape (N,), ``y`` shape (N, N_STATE), ``contacts``
        shape (N, 2), ``events`` a tuple of :class:`~fowalk.sim.results.Event`.
    """
    p = np.array(params.vector(), dtype=float)  # writable copy: one compiled signature
    y, mode = start_state(params, y0, contacts0)
    cl, cr = (int(c) for c in model_of(params).decode(mode))
    k = compiled_kernels()
    t_end = float(t0) + float(duration)
    res = k._k_run(p, _breaks(p), y, cl, cr, float(t0), t_end, float(rtol), float(atol),
                   float(max_step), float(sample_dt), -1 if max_strides is None
                   else int(max_strides), True, 0, N_STATE)  # fmt: skip
    (st, reason, t, _, _, _, n_steps, _, info, s_t, s_y, s_c, e_t, e_i, e_yb, e_ya, e_v) = res[:17]
    status = OUTCOMES[st]
    # Python-side conversion in bulk (tolist, enum members by index, row views of the
    # kernel's fresh arrays): converting each number on its own took about 10 % of the
    # whole call.
    cs = tuple(Contact)
    events = [
        Event(te, leg, GUARD_NAMES[code], (cs[b0], cs[b1]), (cs[a0], cs[a1]), yb, ya, gv, rel)
        for te, (leg, code, b0, b1, a0, a1), yb, ya, (gv, rel) in zip(
            e_t.tolist(), e_i.tolist(), e_yb, e_ya, e_v.tolist(), strict=True
        )
    ]
    if reason == R_END:
        message = f"reached t = {t_end:g} s"
    elif reason == R_STRIDES:
        message = f"stopped after {max_strides} strides at t = {t:.6f} s"
    elif reason == R_ZENO_EVENTS:
        message = f"zeno at t = {t:.6f} s: {int(info)} events within one stride time"
    elif reason == R_ZENO_CHAIN:
        message = f"zeno at t = {t:.6f} s: endless chain of simultaneous events"
    elif reason == R_SOLVER:
        message = f"solver failure at t = {info}: Required step size is less than spacing " + (
            "between numbers."
        )
    else:
        ev = events[-1]
        what = "the mass fell below the floor" if ev.leg < 0 else f"leg {'LR'[ev.leg]}: {ev.name}"
        message = f"{status.value} at t = {ev.t:.6f} s: {what}"
    return SimResult(status, message, s_t.copy(), s_y.copy(), s_c.astype(np.int8), tuple(events),
                     params, int(n_steps), engine="fast")  # fmt: skip


@dataclass(frozen=True)
class StridesResult:
    """Section states of one run of :func:`strides_fast`.

    Attributes
    ----------
    section_states : ndarray, shape (M, N_STATE)
        ``[0]`` the initial state, ``[k]`` the state just after the k-th left touchdown
        (after the reset). ``M <= n_strides + 1``; fewer if the run ended early.
    section_times : ndarray, shape (M,)
        Their times (s).
    section_contacts : ndarray of int, shape (M, 2)
        Contacts right after each section.
    event_times : ndarray, shape (E,)
        Times (s) of all events (the terminal one included).
    event_codes : ndarray of int, shape (E, 2)
        ``(leg, guard code)``; the guard name is ``GUARD_NAMES[code]``.
    outcome : int
        Index into :data:`~fowalk.sim.engine.tables.OUTCOMES` (0 ok, 1 fell, 2 nonphysical,
        3 zeno, 4 solver failure).
    stride_speeds : ndarray, shape (M - 1,)
        Mean forward speed (m/s) between consecutive sections.
    stride_times : ndarray, shape (M - 1,)
        Durations (s) between consecutive sections.
    n_steps : int
        Integrator steps taken.
    """

    section_states: np.ndarray
    section_times: np.ndarray
    section_contacts: np.ndarray
    event_times: np.ndarray
    event_codes: np.ndarray
    outcome: int
    stride_speeds: np.ndarray
    stride_times: np.ndarray
    n_steps: int

    @property
    def status(self) -> Outcome:
        return OUTCOMES[self.outcome]


def strides_fast(
    pvec: np.ndarray,
    model_code: int | str,
    y0: np.ndarray,
    contacts0: tuple[int, int],
    t0: float,
    n_strides: int,
    *,
    rtol: float = 1e-10,
    atol: float | None = None,
    max_step: float = 0.02,
    max_time: float | None = None,
    ledger: bool = False,
) -> StridesResult:
    """Run until ``n_strides`` left touchdowns and return only the section states.

    No time series is stored (this is the kernel of batches and return maps).

    Parameters
    ----------
    pvec : ndarray, shape (len(P),)
        Runtime parameter vector (:meth:`WalkerParams.vector`).
    model_code : int or str
        Model (0 ankle, 1 point-foot, 2 bslip, or the name); must match ``pvec[P.MODEL]``.
    y0 : ndarray, shape (N_STATE,)
        Initial state at ``t0`` (s).
    contacts0 : (int, int)
        Initial contacts.
    t0 : float
        Start time (s).
    n_strides : int
        Number of left touchdowns to record after the start.
    rtol, atol : float
        Tolerances (``atol`` defaults to ``rtol``).
    max_step : float
        Largest step (s).
    max_time : float, optional
        Longest simulated time (s); default ``3 T (n_strides + 2)``. A run that reaches it
        has outcome ok and fewer sections.
    ledger : bool
        Keep the energy-ledger and impulse integrals (``W_*``, ``IMP_*``) under error
        control, as :func:`simulate_fast` and the reference engine do. Default ``False``:
        they are integrated but left out of the error norm. They do not feed back into the
        dynamics, and controlling them sets the step: case2 takes 64 instead of 96 steps
        per stride at rtol 1e-9, with the same mechanical state to 2e-10. Their values in
        the returned states are then rough (about 1e-3 of a stride's work); use
        :func:`simulate_fast` for the ledger.

    Returns
    -------
    StridesResult
    """
    p = _pvec(pvec)
    code = MODEL_NAMES.index(model_code) if isinstance(model_code, str) else int(model_code)
    if code != int(p[P.MODEL]):
        raise ValueError(
            f"model_code = {model_code!r} does not match pvec[P.MODEL] = {int(p[P.MODEL])}"
        )
    y = np.array(y0, dtype=float)
    if y.shape != (N_STATE,):
        raise ValueError(f"y0 has shape {y.shape}; expected ({N_STATE},)")
    if int(n_strides) < 1:
        raise ValueError(f"n_strides = {n_strides!r}; expected an integer >= 1")
    cl, cr = divmod(check_contacts(contacts0), len(Contact))
    atol = rtol if atol is None else atol
    if max_time is None:
        max_time = 3.0 * p[P.T] * (int(n_strides) + 2)
    k = compiled_kernels()
    res = k._k_run(p, _breaks(p), y, cl, cr, float(t0), float(t0) + float(max_time),
                   float(rtol), float(atol), float(max_step), 1.0, -1, False,
                   int(n_strides) + 1, N_STATE if ledger else N_PHYS)  # fmt: skip
    sec_t, sec_y, sec_c = res[17], res[18], res[19]
    dt = np.diff(sec_t)
    dx = np.diff(sec_y[:, S.X])
    return StridesResult(
        section_states=sec_y.copy(),
        section_times=sec_t.copy(),
        section_contacts=sec_c.copy(),
        event_times=res[12].copy(),
        event_codes=res[13][:, :2].copy(),
        outcome=int(res[0]),
        stride_speeds=dx / dt,
        stride_times=dt,
        n_steps=int(res[6]),
    )


@dataclass(frozen=True)
class BatchResult:
    """Section states of N runs (:func:`simulate_batch`); ``K = n_strides``.

    Attributes
    ----------
    section_states : ndarray, shape (N, K + 1, N_STATE)
        ``[:, 0]`` the initial states, ``[:, k]`` the state just after the k-th left
        touchdown (post-reset). NaN after a run ended early.
    outcomes : ndarray of int, shape (N,)
        Index into :data:`~fowalk.sim.engine.tables.OUTCOMES` (``list(Outcome)``): 0 ok,
        1 fell, 2 nonphysical, 3 zeno, 4 solver failure.
    stride_speeds : ndarray, shape (N, K)
        Mean forward speed (m/s) between sections ``k`` and ``k + 1`` (NaN if missing).
    stride_times : ndarray, shape (N, K)
        Time (s) between sections ``k`` and ``k + 1`` (NaN if missing).
    section_times : ndarray, shape (N, K + 1)
        Times (s) of the sections.
    section_contacts : ndarray of int, shape (N, K + 1, 2)
        Contacts right after each section (-1 if missing).
    n_sections : ndarray of int, shape (N,)
        Sections stored (``K + 1`` for a complete run).
    """

    section_states: np.ndarray
    outcomes: np.ndarray
    stride_speeds: np.ndarray
    stride_times: np.ndarray
    section_times: np.ndarray
    section_contacts: np.ndarray
    n_sections: np.ndarray

    def status(self, i: int) -> Outcome:
        """Outcome of run ``i``."""
        return OUTCOMES[int(self.outcomes[i])]


def simulate_batch(
    params_or_list: WalkerParams | Sequence[WalkerParams] | np.ndarray,
    y0s: np.ndarray,
    contacts0: tuple[int, int] | np.ndarray | None = None,
    *,
    t0: float = 0.0,
    n_strides: int,
    n_jobs: int = -1,
    rtol: float = 1e-9,
    atol: float | None = None,
    max_step: float = 0.02,
    max_time: float | None = None,
    ledger: bool = False,
) -> BatchResult:
    """Simulate N initial conditions (and optionally N parameter sets) in parallel.

    The compiled kernel releases the GIL (``nogil``); ``n_jobs`` threads run blocks of
    initial conditions in parallel. Only the section states at each left touchdown are
    kept (no time series).

    Parameters
    ----------
    params_or_list : WalkerParams, sequence of N WalkerParams, or ndarray
        One parameter set for all runs, one per run, or runtime vectors of shape
        ``(len(P),)`` or ``(N, len(P))`` (:meth:`WalkerParams.vector`).
    y0s : ndarray, shape (N, N_STATE)
        Initial states at ``t0``.
    contacts0 : (int, int) or ndarray of int, shape (N, 2), optional
        Initial contacts, shared or per run (default: both feet on the ground, from
        the model of the first parameter set).
    t0 : float
        Start time (s) of every run.
    n_strides : int
        ``K``: left touchdowns recorded per run.
    n_jobs : int
        Threads (-1: ``os.cpu_count()``).
    rtol, atol : float
        Tolerances (``atol`` defaults to ``rtol``).
    max_step : float
        Largest step (s).
    max_time : float, optional
        Longest simulated time per run (s); default ``3 T (K + 2)`` with the largest T.
    ledger : bool
        Keep the ledger integrals under error control (see :func:`strides_fast`; default
        ``False``: left out, and their values in ``section_states`` are rough).

    Returns
    -------
    BatchResult
        ``section_states`` (N, K+1, N_STATE), ``outcomes`` (N,), ``stride_speeds`` (N, K),
        ``stride_times`` (N, K), ``section_times`` (N, K+1), ``section_contacts``
        (N, K+1, 2), ``n_sections`` (N,).

    Raises
    ------
    ValueError
        If an argument has the wrong shape (the message names the argument, the shape
        given and the shape expected).
    """
    y0s = np.asarray(y0s, dtype=float)
    if y0s.ndim != 2 or y0s.shape[1] != N_STATE:
        raise ValueError(f"y0s has shape {y0s.shape}; expected (N, {N_STATE})")
    nb = y0s.shape[0]
    if nb == 0:
        raise ValueError(f"y0s has shape {y0s.shape}; expected (N, {N_STATE}) with N >= 1")
    if isinstance(params_or_list, WalkerParams):
        pmat = params_or_list.vector()[None, :]
    elif isinstance(params_or_list, np.ndarray):
        pmat = np.atleast_2d(np.asarray(params_or_list, dtype=float))
        if pmat.ndim != 2 or pmat.shape[1] != N_PARAMS or pmat.shape[0] not in (1, nb):
            raise ValueError(
                f"params_or_list has shape {params_or_list.shape}; expected ({N_PARAMS},), "
                f"(1, {N_PARAMS}) or ({nb}, {N_PARAMS}) (N = len(y0s) = {nb}, len(P) = "
                f"{N_PARAMS})"
            )
    else:
        plist = list(params_or_list)
        if len(plist) not in (1, nb) or not all(isinstance(q, WalkerParams) for q in plist):
            raise ValueError(
                f"params_or_list has {len(plist)} entries; expected 1 or N = len(y0s) = {nb} "
                "WalkerParams"
            )
        pmat = np.stack([q.vector() for q in plist])
    pmat = np.array(pmat, dtype=float, order="C")
    bmat = np.stack([_breaks(row) for row in pmat])
    if contacts0 is None:
        contacts0 = tuple(int(c) for c in initial_contacts(MODEL_NAMES[int(pmat[0, P.MODEL])]))
    c0 = np.asarray(contacts0, dtype=np.int64)
    if c0.shape == (2,):
        c0 = np.tile(c0, (nb, 1))
    if c0.shape != (nb, 2):
        raise ValueError(
            f"contacts0 has shape {np.shape(contacts0)}; expected (2,) or ({nb}, 2) (N = {nb})"
        )
    if not np.isin(c0, [int(c) for c in Contact]).all():
        raise ValueError(
            f"contacts0 holds invalid contact codes; valid: {[int(c) for c in Contact]}"
        )
    K = int(n_strides)
    if K < 1:
        raise ValueError(f"n_strides = {n_strides!r}; expected an integer >= 1")
    atol = rtol if atol is None else atol
    if max_time is None:
        max_time = 3.0 * float(pmat[:, P.T].max()) * (K + 2)
    out_t = np.full((nb, K + 1), np.nan)
    out_y = np.full((nb, K + 1, N_STATE), np.nan)
    out_c = np.full((nb, K + 1, 2), -1, dtype=np.int64)
    out_status = np.zeros(nb, dtype=np.int64)
    out_n = np.zeros(nb, dtype=np.int64)
    k = compiled_kernels()
    args = (pmat, bmat, np.ascontiguousarray(y0s), c0, float(t0), float(t0) + float(max_time),
            float(rtol), float(atol), float(max_step), K + 1, N_STATE if ledger else N_PHYS,
            out_t, out_y, out_c, out_status, out_n)  # fmt: skip
    n_threads = (os.cpu_count() or 1) if n_jobs in (-1, None) else max(1, int(n_jobs))
    n_threads = min(n_threads, nb)
    if n_threads == 1:
        k._k_batch(*args, 0, nb)
    else:
        # blocks of a few runs, handed out dynamically (runs differ in cost: falls end
        # early); at least 16 blocks per thread, so the last block leaves a thread idle
        # for little of the run
        size = max(1, min(16, nb // (16 * n_threads)))
        blocks = [(lo, min(lo + size, nb)) for lo in range(0, nb, size)]
        with ThreadPoolExecutor(max_workers=n_threads) as pool:
            list(pool.map(lambda b: k._k_batch(*args, b[0], b[1]), blocks))
    dt = np.diff(out_t, axis=1)
    speeds = np.diff(out_y[:, :, S.X], axis=1) / dt
    return BatchResult(out_y, out_status, speeds, dt, out_t, out_c, out_n)
