"""Python API of the compiled engine: argument checks, the kernel calls, the result types.

Every function takes the parameters of any model of the interface (the model is
:func:`fowalk.model.registry.model_of` of them) and modes as ints or as what the model's
``encode`` takes (the walker: a contact pair).

:func:`simulate_fast` returns the same :class:`~fowalk.sim.results.SimResult` as the
reference engine (``engine="fast"``); :func:`strides_fast` returns the Poincare-section
states of one run only, :func:`simulate_batch` those of many initial conditions and/or
parameter sets in parallel threads; :func:`compile_engine` compiles (or loads from the disk
cache) the kernels of :mod:`fowalk.sim.engine.kernels` now rather than on first use.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from fowalk.model.backend import bind
from fowalk.model.interface import Model, ModelParams
from fowalk.model.registry import model_of
from fowalk.sim.engine.kernels import compiled_kernels
from fowalk.sim.engine.tables import (
    G_HEIGHTS,
    G_NONE,
    G_TERRAIN,
    OUTCOMES,
    R_END,
    R_SOLVER,
    R_STRIDES,
    R_TERRAIN_FACE,
    R_TERRAIN_ITER,
    R_ZENO_CHAIN,
    R_ZENO_EVENTS,
)
from fowalk.sim.ground import TERRAIN_MAX_ITER, Ground, GroundError, batch_heights, ground_for
from fowalk.sim.results import (
    Event,
    Outcome,
    SimResult,
    _default_model,
    check_contacts,
    event_text,
    start_state,
)

__all__ = [
    "BatchResult",
    "StridesResult",
    "compile_engine",
    "simulate_batch",
    "simulate_fast",
    "strides_fast",
]


def compile_engine(batch: bool = True, *, params: Any = None) -> float:
    """Compile the engine for a model now (normally done on first use); returns the
    seconds taken.

    Parameters
    ----------
    batch : bool
        Also compile the parallel batch kernel.
    params : ModelParams, optional
        Parameters of the model to compile for (default: the first preset of the first
        built-in model, the walker). Kernels are compiled once per model, whatever the
        parameter values.
    """
    t = time.perf_counter()
    p = _default_model().preset() if params is None else params
    model = model_of(p)
    t0, y0, m0 = model.start(p)
    strides_fast(p, model.variant(p.vector()), y0, m0, t0, 1, max_time=0.01)
    simulate_fast(p, y0, m0, t0=t0, duration=0.01)
    if batch:
        simulate_batch(p, y0[None, :], m0, t0=t0, n_strides=1, max_time=0.01)
    return time.perf_counter() - t


def _is_params(x: Any) -> bool:
    """Whether ``x`` is a parameter object (a dataclass instance with ``vector()``)."""
    return dataclasses.is_dataclass(x) and not isinstance(x, type) and hasattr(x, "vector")


def _breaks(b: Any, pvec: np.ndarray) -> np.ndarray:
    """The model's ``breaks`` array of ``pvec``, as a contiguous float array."""
    return np.ascontiguousarray(b.breaks(pvec), dtype=float)


@cache
def _n_params(model: Model) -> int:
    """Length of the model's runtime parameter vector (``len(P)``)."""
    return int(np.asarray(model.preset().vector()).shape[0])


def _pvec(pvec: Any, model: Model) -> np.ndarray:
    v = np.array(pvec, dtype=float, order="C")  # a writable copy: one compiled signature
    n = _n_params(model)
    if v.shape != (n,):
        raise ValueError(f"pvec has shape {v.shape}; expected ({n},) (len(P))")
    return v


def _ground_args(g: Ground | None) -> tuple[int, np.ndarray, np.ndarray]:
    """``_k_run``'s ground arguments ``(gmode, gx, gz)`` for a ground of
    :func:`~fowalk.sim.ground.ground_for` (None: flat)."""
    if g is None:
        return G_NONE, np.zeros(1), np.zeros(1)
    if g.heights is not None:
        return G_HEIGHTS, np.zeros(1), np.concatenate([[0.0], g.heights])
    if g.table is None:
        raise GroundError(
            "ground is a Python function z = f(x), which the compiled engine cannot call; give "
            "it as a table (Ground.from_profile(xs, zs)) or use engine='reference'"
        )
    return G_TERRAIN, np.ascontiguousarray(g.table[0]), np.ascontiguousarray(g.table[1])


def _message(reason: int, status: Outcome, t: float, t_end: float, info: float,
             max_strides: Any, events: list[Event], b: Any) -> str:  # fmt: skip
    """The run's message, as the reference engine words it."""
    if reason == R_END:
        return f"reached t = {t_end:g} s"
    if reason == R_STRIDES:
        return f"stopped after {max_strides} strides at t = {t:.6f} s"
    if reason == R_ZENO_EVENTS:
        return f"zeno at t = {t:.6f} s: {int(info)} events within one stride time"
    if reason == R_ZENO_CHAIN:
        return f"zeno at t = {t:.6f} s: endless chain of simultaneous events"
    if reason == R_TERRAIN_FACE:
        return (f"fell at t = {t:.6f} s: the swing foot met the terrain at x = {info:.6f} m "
                "below its height")  # fmt: skip
    if reason == R_TERRAIN_ITER:
        return (f"solver failure at t = {t:.6f} s: the terrain landing height did not converge "
                f"in {TERRAIN_MAX_ITER} iterations (x = {info:.6f} m)")  # fmt: skip
    if reason == R_SOLVER:
        return f"solver failure at t = {info}: Required step size is less than spacing " + (
            "between numbers."
        )
    ev = events[-1]
    return f"{status.value} at t = {ev.t:.6f} s: {event_text(b, ev.name, ev.leg)}"


def simulate_fast(
    params: ModelParams,
    y0: np.ndarray | None = None,
    contacts0: Any = None,
    *,
    t0: float = 0.0,
    duration: float = 10.0,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.02,
    sample_dt: float = 0.002,
    max_strides: int | None = None,
    ground: Any = None,
) -> SimResult:
    """Simulate a model with the compiled engine; same contract as
    :func:`fowalk.sim.api.simulate`.

    Parameters
    ----------
    params : ModelParams
        The parameters (the model is :func:`fowalk.model.registry.model_of` of them).
    y0 : ndarray, shape (n_state,), optional
        Initial state (default: that of ``model.start(params)``; the walker: standing).
    contacts0 : int or parts, optional
        Initial mode, an int or what ``model.encode`` takes (the walker: a contact pair);
        default: that of ``model.start(params)``.
    t0, duration : float
        Start time and length (s) of the run (absolute clock).
    rtol, atol : float
        DOP853 tolerances.
    max_step : float
        Largest step (s).
    sample_dt : float
        Spacing (s) of the uniform output grid (events are added to it).
    max_strides : int, optional
        Stop (status ``ok``) once more than this many stride events (the walker: left
        touchdowns) happened, exactly as the reference engine does.
    ground : Ground, array-like or callable, optional
        The ground (:func:`fowalk.sim.ground.as_ground`); None or flat: flat ground, run
        exactly as without. A terrain must be a table (:meth:`Ground.from_profile
        <fowalk.sim.ground.Ground.from_profile>`).

    Returns
    -------
    SimResult
        With ``engine="fast"``; ``t`` shape (N,), ``y`` shape (N, n_state), ``modes``
        shape (N,), ``contacts`` shape (N, k), ``events`` a tuple of
        :class:`~fowalk.sim.results.Event`.

    Raises
    ------
    GroundError
        ``ground`` is not a valid profile, or a terrain function without a table.
    ModelError
        ``ground`` is not flat and the model declares no ``GROUND``.
    """
    model = model_of(params)
    g = ground_for(model, ground)
    gargs = _ground_args(g)
    k = compiled_kernels(model)
    b = k.bound
    p = np.array(params.vector(), dtype=float)  # writable copy: one compiled signature
    y, mode = start_state(params, y0, contacts0)
    t_end = float(t0) + float(duration)
    res = k._k_run(p, _breaks(b, p), y, mode, float(t0), t_end, float(rtol), float(atol),
                   float(max_step), float(sample_dt), -1 if max_strides is None
                   else int(max_strides), True, 0, model.n_state, *gargs)  # fmt: skip
    (st, reason, t, _, _, n_steps, _, info, s_t, s_y, s_m, e_t, e_i, e_yb, e_ya, e_v) = res[:16]
    status = OUTCOMES[st]
    # Python-side conversion in bulk (tolist, decoded modes by index, row views of the
    # kernel's fresh arrays): converting each number on its own took about 10 % of the
    # whole call.
    names = (*b.names, b.switch_name)
    dec = b.decoded
    events = [
        Event(te, leg, names[gi], dec[mb], dec[ma], yb, ya, gv, rel, mb, ma)
        for te, (leg, gi, mb, ma), yb, ya, (gv, rel) in zip(
            e_t.tolist(), e_i.tolist(), e_yb, e_ya, e_v.tolist(), strict=True
        )
    ]
    if g is not None:  # the ground slots after each event
        for e, row in zip(events, res[20].tolist(), strict=True):
            object.__setattr__(e, "ground_slots", tuple(row))
    message = _message(reason, status, t, t_end, info, max_strides, events, b)
    modes = s_m.copy()
    return SimResult(status, message, s_t.copy(), s_y.copy(),
                     b.decode_table[modes].astype(np.int8), tuple(events), params, int(n_steps),
                     engine="fast", modes=modes, ground=g, footholds=int(res[19]))  # fmt: skip


def _speed_index(model: Model) -> int | None:
    """The state entry named ``X`` (forward position, m), if the model has one."""
    x = model.state.__members__.get("X")
    return None if x is None else int(x)


@dataclass(frozen=True)
class StridesResult:
    """Section states of one run of :func:`strides_fast`.

    Attributes
    ----------
    section_states : ndarray, shape (M, n_state)
        ``[0]`` the initial state, ``[k]`` the state just after the k-th stride event
        (``model.stride_event`` of ``model.stride_leg``, the walker: left touchdown; after
        the reset). ``M <= n_strides + 1``; fewer if the run ended early.
    section_times : ndarray, shape (M,)
        Their times (s).
    section_modes : ndarray of int, shape (M,)
        The mode right after each section.
    section_contacts : ndarray of int, shape (M, k)
        Its decoded parts (the walker: the contact pair).
    event_times : ndarray, shape (E,)
        Times (s) of all events (the terminal one included).
    event_codes : ndarray of int, shape (E, 2)
        ``(leg, guard id)``; the guard name is ``event_names[i]``.
    outcome : int
        Index into :data:`~fowalk.sim.engine.tables.OUTCOMES` (0 ok, 1 fell, 2 nonphysical,
        3 zeno, 4 solver failure).
    stride_speeds : ndarray, shape (M - 1,)
        Mean forward speed (m/s) between consecutive sections (of the state entry ``X``;
        NaN for a model without one).
    stride_times : ndarray, shape (M - 1,)
        Durations (s) between consecutive sections.
    n_steps : int
        Integrator steps taken.
    event_names : tuple of str
        The name of each event.
    footholds : int
        Foothold transitions taken (feet landed; the model's ``FOOTHOLDS``).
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
    section_modes: np.ndarray | None = None
    event_names: tuple[str, ...] = ()
    footholds: int = 0

    @property
    def status(self) -> Outcome:
        return OUTCOMES[self.outcome]


def _model_and_pvec(params: Any, model: Any) -> tuple[Model, np.ndarray]:
    if _is_params(params):
        return model_of(params), np.array(params.vector(), dtype=float, order="C")
    if model is None:
        m = _default_model()
    elif isinstance(model, Model):
        m = model
    else:
        from fowalk.model.registry import get_model

        m = get_model(model)
    return m, _pvec(params, m)


def strides_fast(
    pvec: Any,
    model_code: int | str | None,
    y0: np.ndarray,
    contacts0: Any,
    t0: float,
    n_strides: int,
    *,
    model: Model | str | None = None,
    rtol: float = 1e-10,
    atol: float | None = None,
    max_step: float = 0.02,
    max_time: float | None = None,
    ledger: bool = False,
    ground: Any = None,
) -> StridesResult:
    """Run until ``n_strides`` stride events and return only the section states.

    No time series is stored (this is the kernel of batches and return maps).

    Parameters
    ----------
    pvec : ModelParams or ndarray, shape (len(P),)
        The parameters, or their runtime vector (:meth:`ModelParams.vector`) of ``model``.
    model_code : int, str or None
        The table variant (the walker: 0 ankle, 1 point-foot, 2 bslip, or the name); must
        match the variant of ``pvec`` (``None``: not checked).
    y0 : ndarray, shape (n_state,)
        Initial state at ``t0``.
    contacts0 : int or parts
        Initial mode, an int or what ``model.encode`` takes (the walker: a contact pair).
    t0 : float
        Start time (s).
    n_strides : int
        Number of stride events (the walker: left touchdowns) to record after the start.
    model : Model or str, optional
        The model of a runtime vector (default: the first built-in model, the walker);
        ignored when ``pvec`` is a parameter object.
    rtol, atol : float
        Tolerances (``atol`` defaults to ``rtol``).
    max_step : float
        Largest step (s).
    max_time : float, optional
        Longest simulated time (s); default three Zeno windows (the walker: stride times)
        per stride, ``3 T (n_strides + 2)``. A run that reaches it has outcome ok and fewer
        sections.
    ledger : bool
        Keep every state entry under error control, as :func:`simulate_fast` and the
        reference engine do. Default ``False``: only the model's dynamic entries
        (``N_DYN``, default ``N_ERR``; the walker: without the energy-ledger and impulse
        integrals ``W_*``, ``IMP_*``) are. They do not feed back into the dynamics, and
        controlling them sets the step: case2 takes 64 instead of 96 steps per stride at
        rtol 1e-9, with the same mechanical state to 2e-10. Their values in the returned
        states are then rough (about 1e-3 of a stride's work); use :func:`simulate_fast`
        for the ledger.
    ground : Ground or array-like, optional
        The ground (:func:`fowalk.sim.ground.as_ground`; a terrain must be a table); None
        or flat: flat ground, run exactly as without.

    Returns
    -------
    StridesResult
    """
    m, p = _model_and_pvec(pvec, model)
    gargs = _ground_args(ground_for(m, ground))
    if model_code is not None:
        code = m.variants.index(model_code) if isinstance(model_code, str) else int(model_code)
        if code != m.variant(p):
            raise ValueError(
                f"model_code = {model_code!r} does not match the variant of pvec "
                f"({m.variants[m.variant(p)]!r} = {m.variant(p)})"
            )
    y = np.array(y0, dtype=float)
    if y.shape != (m.n_state,):
        raise ValueError(f"y0 has shape {y.shape}; expected ({m.n_state},)")
    if int(n_strides) < 1:
        raise ValueError(f"n_strides = {n_strides!r}; expected an integer >= 1")
    mode = check_contacts(contacts0, "contacts0", model=m)
    atol = rtol if atol is None else atol
    k = compiled_kernels(m)
    b = k.bound
    if max_time is None:
        max_time = 3.0 * float(bind(m).zeno_period(p)) * (int(n_strides) + 2)
    res = k._k_run(p, _breaks(b, p), y, mode, float(t0), float(t0) + float(max_time),
                   float(rtol), float(atol), float(max_step), 1.0, -1, False,
                   int(n_strides) + 1, m.n_state if ledger else _n_dyn(m), *gargs)  # fmt: skip
    sec_t, sec_y, sec_m = res[16], res[17], res[18]
    dt = np.diff(sec_t)
    xi = _speed_index(m)
    speeds = np.diff(sec_y[:, xi]) / dt if xi is not None else np.full(dt.shape, np.nan)
    names = (*b.names, b.switch_name)
    return StridesResult(
        section_states=sec_y.copy(),
        section_times=sec_t.copy(),
        section_contacts=b.decode_table[sec_m],
        event_times=res[11].copy(),
        event_codes=res[12][:, :2].copy(),
        outcome=int(res[0]),
        stride_speeds=speeds,
        stride_times=dt,
        n_steps=int(res[5]),
        section_modes=sec_m.copy(),
        event_names=tuple(names[g] for g in res[12][:, 1].tolist()),
        footholds=int(res[19]),
    )


def _n_dyn(model: Model) -> int:
    """The state entries under error control in a section run: the model's dynamic entries
    (``N_DYN``), else ``N_ERR``."""
    return int(getattr(model.module, "N_DYN", model.n_err))


@dataclass(frozen=True)
class BatchResult:
    """Section states of N runs (:func:`simulate_batch`); ``K = n_strides``.

    Attributes
    ----------
    section_states : ndarray, shape (N, K + 1, n_state)
        ``[:, 0]`` the initial states, ``[:, k]`` the state just after the k-th stride
        event (the walker: left touchdown; post-reset). NaN after a run ended early.
    outcomes : ndarray of int, shape (N,)
        Index into :data:`~fowalk.sim.engine.tables.OUTCOMES` (``list(Outcome)``): 0 ok,
        1 fell, 2 nonphysical, 3 zeno, 4 solver failure.
    stride_speeds : ndarray, shape (N, K)
        Mean forward speed (m/s) between sections ``k`` and ``k + 1`` (NaN if missing, or
        for a model without a state entry ``X``).
    stride_times : ndarray, shape (N, K)
        Time (s) between sections ``k`` and ``k + 1`` (NaN if missing).
    section_times : ndarray, shape (N, K + 1)
        Times (s) of the sections.
    section_contacts : ndarray of int, shape (N, K + 1, k)
        Decoded modes right after each section (the walker: contact pairs; -1 if missing).
    n_sections : ndarray of int, shape (N,)
        Sections stored (``K + 1`` for a complete run).
    section_modes : ndarray of int, shape (N, K + 1)
        Modes right after each section (-1 if missing).
    footholds : ndarray of int, shape (N,)
        Foothold transitions each run took (feet landed; the model's ``FOOTHOLDS``).
    """

    section_states: np.ndarray
    outcomes: np.ndarray
    stride_speeds: np.ndarray
    stride_times: np.ndarray
    section_times: np.ndarray
    section_contacts: np.ndarray
    n_sections: np.ndarray
    section_modes: np.ndarray | None = None
    footholds: np.ndarray | None = None

    def status(self, i: int) -> Outcome:
        """Outcome of run ``i``."""
        return OUTCOMES[int(self.outcomes[i])]


def _param_matrix(params_or_list: Any, nb: int) -> tuple[Model, np.ndarray]:
    """The model and the runtime parameter vectors (1 or N rows) of ``simulate_batch``."""
    if _is_params(params_or_list):
        return model_of(params_or_list), params_or_list.vector()[None, :]
    if isinstance(params_or_list, np.ndarray):
        m = _default_model()
        n_p = _n_params(m)
        pmat = np.atleast_2d(np.asarray(params_or_list, dtype=float))
        if pmat.ndim != 2 or pmat.shape[1] != n_p or pmat.shape[0] not in (1, nb):
            raise ValueError(
                f"params_or_list has shape {params_or_list.shape}; expected ({n_p},), "
                f"(1, {n_p}) or ({nb}, {n_p}) (N = len(y0s) = {nb}, len(P) = {n_p})"
            )
        return m, pmat
    plist = list(params_or_list)
    cls = type(plist[0]) if plist else None
    if len(plist) not in (1, nb) or not all(_is_params(q) and type(q) is cls for q in plist):
        raise ValueError(
            f"params_or_list has {len(plist)} entries; expected 1 or N = len(y0s) = {nb} "
            "parameter sets of one model"
        )
    return model_of(plist[0]), np.stack([q.vector() for q in plist])


def _batch_modes(contacts0: Any, m: Model, nb: int, first: Any) -> np.ndarray:
    """The start mode of each run, shape (N,), from ``contacts0`` (see simulate_batch)."""
    if contacts0 is None:
        return np.full(nb, int(m.start(first)[2]), np.int64)
    k = len(m.decode(next(iter(m.mode))))
    c0 = np.asarray(contacts0)
    if c0.ndim == 0:
        rows = [c0.item()] * nb
    elif c0.shape == (k,) and k > 1:
        rows = [tuple(c0.tolist())] * nb
    elif c0.shape == (nb, k):
        rows = [tuple(r) if k > 1 else r[0] for r in c0.tolist()]
    elif c0.shape == (nb,):
        rows = c0.tolist()
    else:
        raise ValueError(
            f"contacts0 has shape {np.shape(contacts0)}; expected ({k},) or ({nb}, {k}) "
            f"(N = {nb}), or modes of shape () or ({nb},)"
        )
    try:
        return np.array([m.encode(r) for r in rows], np.int64)
    except ValueError as exc:
        raise ValueError(f"contacts0 holds invalid modes: {exc}") from None


def simulate_batch(
    params_or_list: ModelParams | Sequence[ModelParams] | np.ndarray,
    y0s: np.ndarray,
    contacts0: Any = None,
    *,
    t0: float = 0.0,
    n_strides: int,
    n_jobs: int = -1,
    rtol: float = 1e-9,
    atol: float | None = None,
    max_step: float = 0.02,
    max_time: float | None = None,
    ledger: bool = False,
    ground: Any = None,
) -> BatchResult:
    """Simulate N initial conditions (and optionally N parameter sets) in parallel.

    The compiled kernel releases the GIL (``nogil``); ``n_jobs`` threads run blocks of
    initial conditions in parallel. Only the section states at each stride event (the
    walker: left touchdown) are kept (no time series).

    Parameters
    ----------
    params_or_list : ModelParams, sequence of N ModelParams, or ndarray
        One parameter set for all runs, one per run (of one model), or runtime vectors of
        shape ``(len(P),)`` or ``(N, len(P))`` of the first built-in model (the walker).
    y0s : ndarray, shape (N, n_state)
        Initial states at ``t0``.
    contacts0 : int, parts, or ndarray, optional
        Initial modes, shared (an int mode or what ``model.encode`` takes, the walker: a
        contact pair, shape (2,)) or per run (shape (N,) of modes, or (N, k) of parts);
        default: the mode of ``model.start`` of the first parameter set.
    t0 : float
        Start time (s) of every run.
    n_strides : int
        ``K``: stride events recorded per run.
    n_jobs : int
        Threads (-1: ``os.cpu_count()``).
    rtol, atol : float
        Tolerances (``atol`` defaults to ``rtol``).
    max_step : float
        Largest step (s).
    max_time : float, optional
        Longest simulated time per run (s); default three Zeno windows (the walker: stride
        times) per stride with the longest window, ``3 T (K + 2)``.
    ledger : bool
        Keep every state entry under error control (see :func:`strides_fast`; default
        ``False``: the model's dynamic entries only).
    ground : ndarray, shape (M,) or (N, M), or Ground, optional
        Foothold heights ``z_1 .. z_M`` (m) shared by all runs or one row per run (a
        :class:`~fowalk.sim.ground.Ground` with heights is shared); None or all zero: flat
        ground, run exactly as without.

    Returns
    -------
    BatchResult
        ``section_states`` (N, K+1, n_state), ``outcomes`` (N,), ``stride_speeds`` (N, K),
        ``stride_times`` (N, K), ``section_times`` (N, K+1), ``section_contacts``
        (N, K+1, k), ``n_sections`` (N,), ``section_modes`` (N, K+1).

    Raises
    ------
    ValueError
        If an argument has the wrong shape (the message names the argument, the shape
        given and the shape expected); :class:`~fowalk.sim.ground.GroundError` for
        ``ground``.
    ModelError
        ``ground`` is not flat and the model declares no ``GROUND``.
    """
    y0s = np.asarray(y0s, dtype=float)
    m0 = model_of(params_or_list) if _is_params(params_or_list) else None
    n_state = (m0 or _first_model(params_or_list)).n_state
    if y0s.ndim != 2 or y0s.shape[1] != n_state:
        raise ValueError(f"y0s has shape {y0s.shape}; expected (N, {n_state})")
    nb = y0s.shape[0]
    if nb == 0:
        raise ValueError(f"y0s has shape {y0s.shape}; expected (N, {n_state}) with N >= 1")
    m, pmat = _param_matrix(params_or_list, nb)
    gmat = batch_heights(ground, nb, m)
    if gmat is None:
        gmode, gmat = G_NONE, np.zeros((1, 1))
    else:  # (0, z_1, .., z_M) per run
        gmode = G_HEIGHTS
        gmat = np.ascontiguousarray(np.concatenate([np.zeros((nb, 1)), gmat], axis=1))
    pmat = np.array(pmat, dtype=float, order="C")
    k = compiled_kernels(m)
    b = k.bound
    bmat = np.stack([_breaks(b, row) for row in pmat])
    first = params_or_list if _is_params(params_or_list) else None
    if first is None and not isinstance(params_or_list, np.ndarray):
        first = list(params_or_list)[0]
    if first is None:
        first = m.params_cls()
    c0 = _batch_modes(contacts0, m, nb, first)
    K = int(n_strides)
    if K < 1:
        raise ValueError(f"n_strides = {n_strides!r}; expected an integer >= 1")
    atol = rtol if atol is None else atol
    if max_time is None:
        zp = bind(m).zeno_period
        max_time = 3.0 * max(float(zp(row)) for row in pmat) * (K + 2)
    out_t = np.full((nb, K + 1), np.nan)
    out_y = np.full((nb, K + 1, n_state), np.nan)
    out_m = np.full((nb, K + 1), -1, dtype=np.int64)
    out_status = np.zeros(nb, dtype=np.int64)
    out_n = np.zeros(nb, dtype=np.int64)
    out_fh = np.zeros(nb, dtype=np.int64)
    args = (pmat, bmat, np.ascontiguousarray(y0s), c0, float(t0), float(t0) + float(max_time),
            float(rtol), float(atol), float(max_step), K + 1,
            m.n_state if ledger else _n_dyn(m), out_t, out_y, out_m, out_status, out_n, gmode,
            gmat, out_fh)  # fmt: skip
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
            list(pool.map(lambda blk: k._k_batch(*args, blk[0], blk[1]), blocks))
    dt = np.diff(out_t, axis=1)
    xi = _speed_index(m)
    speeds = np.diff(out_y[:, :, xi], axis=1) / dt if xi is not None else np.full(dt.shape, np.nan)
    dec = np.concatenate([b.decode_table, np.full((1, b.decode_table.shape[1]), -1)])
    contacts = dec[out_m]  # a missing section (-1) reads the last row: -1
    return BatchResult(out_y, out_status, speeds, dt, out_t, contacts, out_n, out_m, out_fh)


def _first_model(params_or_list: Any) -> Model:
    if isinstance(params_or_list, np.ndarray):
        return _default_model()
    plist = list(params_or_list)
    return model_of(plist[0]) if plist and _is_params(plist[0]) else _default_model()
