"""A model's flow, guards and resets as CasADi functions, for the sensitivity methods.

The saltation product (:mod:`fowalk.stability.saltation`) and multiple shooting
(:mod:`fowalk.stability.shooting`) need exact derivatives of a model's vector field, its
guards and its resets. A model module is written in the single-source style
(:mod:`fowalk.model.interface`): its functions read their math from module-level names, so
rebinding those names to CasADi's (``casadi.sin``, ``casadi.if_else`` for ``where``, ...)
turns the same code into expression graphs. :func:`casadi_function` takes a function of
the model (its ``flow``, a Guard's ``fn``, a Transition's ``reset``) from
:func:`fowalk.model.backend.build` of the function's own module, which follows the
functions it imports by name into their modules (the walker's ``flow`` calls
:func:`fowalk.model.equations.rhs`).

Only the first :func:`n_dyn` entries of the state are differentiated: the *dynamic*
entries, the ones the field, the guards and the resets read. The entries after them
(running integrals, ledgers, a foot position that only advances at impacts) never feed
back; they are passed to the model functions as zeros. A model declares the number as
``N_DYN`` (default: its ``N_ERR``, :attr:`fowalk.model.interface.Model.n_err`).

A reading's weight that is exactly 0 in the parameters must not change a graph: CasADi
chooses how it evaluates a Jacobian (forward or reverse sweeps, which columns share one)
from the graph's sparsity, so a term ``w * x`` with a symbolic ``w = 0`` changes the
rounding of the Jacobian's entries even though its value is 0. A model lists such slots
as ``GRAPH_ZERO_PARAMS``; the functions here build one graph per pattern of those slots
that are 0 in the numeric parameters, with the zero slots as the constant 0 (CasADi then
drops the terms they multiply), so at the default the graphs are those without the
reading, node for node.

Mode sequences come from a reference run's event log: an event names its guard by
``(name, leg)`` in the mode it left, and the model's transition table gives the reset and
the slots it writes (:func:`event_of`).
"""

from __future__ import annotations

import math
import re
import sys
import types
from collections.abc import Callable
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from fowalk.model.backend import build
from fowalk.model.interface import Guard, Model, Transition

__all__ = [
    "NoCasadiForm",
    "casadi_event",
    "casadi_function",
    "casadi_mode",
    "casadi_variational",
    "event_of",
    "graph_zeros",
    "n_dyn",
    "python_function",
]


class NoCasadiForm(NotImplementedError):
    """A model function has no CasADi form: it is not a module-level function of a
    single-source module, or it branches on a value (``if`` where the interface asks for
    ``where``)."""


def _bound(f: Callable, backend: str) -> Callable:
    """``f`` rebound by :func:`fowalk.model.backend.build` of its own module."""
    name = getattr(f, "__name__", None)
    mod = sys.modules.get(getattr(f, "__module__", None) or "")
    if not isinstance(f, types.FunctionType) or mod is None or getattr(mod, name, None) is not f:
        raise NoCasadiForm(
            f"{getattr(f, '__qualname__', f)!r} is not a module-level function of a "
            "single-source module; it cannot be rebound to CasADi"
        )
    try:
        ns = build(backend, mod)
    except Exception as exc:  # the binder's reason, whatever the module did wrong
        raise NoCasadiForm(f"module {mod.__name__} does not bind to {backend}: {exc}") from None
    return getattr(ns, name)


def casadi_function(f: Callable) -> Callable:
    """``f`` (a single-source model function) with CasADi math: it builds SX/MX graphs.

    Raises
    ------
    NoCasadiForm
        ``f`` is not single-source model code (e.g. a numba dispatcher or a library
        function), or, when the returned function is called, it branches on a value.
    """
    g = _bound(f, "casadi")

    def symbolic(*args: Any) -> Any:
        try:
            return g(*args)
        except RuntimeError as exc:  # CasADi: e.g. the truth value of a symbol
            last = str(exc).strip().splitlines()[-1] if str(exc).strip() else repr(exc)
            raise NoCasadiForm(
                f"{getattr(f, '__qualname__', f)!r} of {getattr(f, '__module__', '?')} has no "
                f"CasADi form ({last}); write value branches with where()"
            ) from None

    return symbolic


def python_function(f: Callable) -> Callable:
    """``f`` with the ``math`` module's functions and a Python conditional (scalar floats)."""
    return _bound(f, "python")


def n_dyn(model: Model) -> int:
    """Number of dynamic state entries (module doc): ``N_DYN`` of the model, else ``n_err``."""
    return int(getattr(model.module, "N_DYN", model.n_err))


# ---------------------------------------------------------------------------------------
# Event log
# ---------------------------------------------------------------------------------------
def event_of(
    model: Model, mode: int, name: str, leg: int, variant: int = 0
) -> tuple[Guard, Transition]:
    """The guard of event ``(name, leg)`` watched in ``mode`` and its table entry.

    Raises
    ------
    ValueError
        No guard of that name and leg is watched in ``mode``, or it ends the run.
    """
    for g in model.guards(mode, variant):
        if g.name == name and g.leg == leg:
            if g.kind != "transition":
                raise ValueError(f"{model.name}: event {name!r} ends the run ({g.kind})")
            return g, model.transition(mode, g, variant)
    raise ValueError(
        f"{model.name}: no guard {name!r} of leg {leg} is watched in mode {model.mode(mode).name}"
    )


# ---------------------------------------------------------------------------------------
# CasADi functions of one mode and one event
# ---------------------------------------------------------------------------------------
def _name(*parts: object) -> str:
    """A valid CasADi function name (letters, digits, single underscores) from ``parts``."""
    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", "_".join(str(x) for x in parts)))


def _symbols(model: Model, n_p: int) -> tuple[ca.SX, ca.SX, ca.SX, list]:
    nd = n_dyn(model)
    t = ca.SX.sym("t")
    y = ca.SX.sym("y", nd)
    p = ca.SX.sym("p", n_p)
    yfull = [y[i] for i in range(nd)] + [ca.SX(0.0)] * (model.n_state - nd)
    return t, y, p, yfull


def graph_zeros(model: Model, p: Any) -> tuple[int, ...]:
    """The model's ``GRAPH_ZERO_PARAMS`` slots that are exactly 0 in the numeric
    parameter vector ``p`` (module doc); ``()`` for a symbolic ``p``."""
    slots = getattr(model.module, "GRAPH_ZERO_PARAMS", ())
    if not slots or isinstance(p, ca.SX | ca.MX):
        return ()
    pv = np.asarray(p, dtype=float).ravel()
    return tuple(int(i) for i in slots if pv[int(i)] == 0.0)


def _with_zeros(p: ca.SX, zeros: tuple[int, ...]) -> ca.SX:
    """``p`` with the entries ``zeros`` replaced by the constant 0."""
    if not zeros:
        return p
    return ca.vertcat(*[ca.SX(0.0) if i in zeros else p[i] for i in range(p.shape[0])])


class _ByZeros:
    """A family of ``casadi.Function`` (one per :func:`graph_zeros` pattern), called
    like one: ``f(t, y, p)`` evaluates the graph built for the zero pattern of ``p``."""

    def __init__(self, model: Model, make: Callable[[tuple[int, ...]], ca.Function]) -> None:
        self._model = model
        self._make = cache(make)

    def function(self, zeros: tuple[int, ...] = ()) -> ca.Function:
        """The graph with the parameter slots ``zeros`` taken as the constant 0."""
        return self._make(tuple(zeros))

    def __call__(self, *args: Any) -> Any:
        return self._make(graph_zeros(self._model, args[-1]))(*args)


def flow_expr(model: Model, mode: int, t: Any, yfull: list, p: Any) -> ca.SX:
    """The first ``n_dyn`` entries of ``flow(t, y, p, mode)`` as one CasADi column."""
    f = casadi_function(model.module.flow)(t, yfull, p, int(mode))
    return ca.vertcat(*[_sx(fi) for fi in f[: n_dyn(model)]])


def _sx(v: Any) -> Any:
    """A constant entry (a float) as a CasADi scalar; expressions unchanged."""
    return v if isinstance(v, ca.SX | ca.MX) else ca.SX(float(v))


@cache
def casadi_mode(model: Model, mode: int, n_p: int) -> _ByZeros:
    """CasADi field of ``mode``.

    Returns
    -------
    callable
        ``(t [s], y (n_dyn,), p (n_p,)) -> (f (n_dyn,), A (n_dyn, n_dyn))`` with
        ``f = dy/dt`` and ``A = df/dy`` (a ``casadi.Function`` per zero pattern of
        ``p``, module doc).
    """

    def make(zeros: tuple[int, ...]) -> ca.Function:
        t, y, p, yf = _symbols(model, n_p)
        f = flow_expr(model, mode, t, yf, _with_zeros(p, zeros))
        return ca.Function(f"mode_{int(mode)}", [t, y, p], [f, ca.jacobian(f, y)],
                           ["t", "y", "p"], ["f", "A"])  # fmt: skip

    return _ByZeros(model, make)


@cache
def casadi_variational(model: Model, mode: int, n_p: int) -> _ByZeros:
    """Augmented field ``(t, w, p) -> dw/dt`` with ``w = [y; vec(Phi)]`` (column-major),
    shape ``(n_dyn + n_dyn**2,)`` (one graph per zero pattern of ``p``, module doc)."""
    nd = n_dyn(model)

    def make(zeros: tuple[int, ...]) -> ca.Function:
        t, y, p, _ = _symbols(model, n_p)
        phi = ca.SX.sym("phi", nd * nd)
        f, A = casadi_mode(model, mode, n_p).function(zeros)(t, y, p)
        dphi = ca.mtimes(A, ca.reshape(phi, nd, nd))
        return ca.Function(f"var_{int(mode)}", [t, ca.vertcat(y, phi), p],
                           [ca.vertcat(f, ca.reshape(dphi, nd * nd, 1))])  # fmt: skip

    return _ByZeros(model, make)


def guard_expr(guard: Guard, t: Any, yfull: list, p: Any) -> Any:
    """The guard's value ``fn(t, y, p, *args)`` as a CasADi expression."""
    return casadi_function(guard.fn)(t, yfull, p, *guard.args)


def reset_expr(model: Model, guard: Guard, tr: Transition, t: Any, y: Any, yfull: list,
               p: Any) -> ca.SX:  # fmt: skip
    """The post-event dynamic state: ``y`` (a CasADi column of ``n_dyn`` entries) with the
    Transition's ``slots`` replaced by its reset (slots past ``n_dyn`` are dropped: they do
    not feed back)."""
    nd = n_dyn(model)
    out = [y[i] for i in range(nd)]
    if tr.reset is not None and tr.slots:
        args = guard.args if tr.args is None else tr.args
        vals = casadi_function(tr.reset)(t, yfull, p, *args)
        if len(vals) != len(tr.slots):
            raise ValueError(
                f"{model.name}: the reset of {guard.name!r} returns {len(vals)} values for "
                f"{len(tr.slots)} slots"
            )
        for k, s in enumerate(tr.slots):
            if int(s) < nd:
                out[int(s)] = vals[k] + 0.0 * y[0]
    return ca.vertcat(*out)


@cache
def casadi_event(model: Model, mode: int, name: str, leg: int, variant: int,
                 n_p: int) -> _ByZeros:  # fmt: skip
    """CasADi guard and reset of event ``(name, leg)`` leaving ``mode``.

    Returns
    -------
    callable
        ``(t [s], y (n_dyn,), p) -> (g, g_t, g_y (1, n_dyn), R (n_dyn,), R_t (n_dyn,),
        R_y (n_dyn, n_dyn))``: guard value with its time and state derivatives, and the
        reset map (identity off the Transition's slots) with its derivatives (a
        ``casadi.Function`` per zero pattern of ``p``, module doc).
    """
    guard, tr = event_of(model, mode, name, leg, variant)

    def make(zeros: tuple[int, ...]) -> ca.Function:
        t, y, p, yf = _symbols(model, n_p)
        pz = _with_zeros(p, zeros)
        g = _sx(guard_expr(guard, t, yf, pz))
        R = reset_expr(model, guard, tr, t, y, yf, pz)
        return ca.Function(
            _name("event", name, "body" if leg < 0 else f"leg{leg}"),
            [t, y, p],
            [g, ca.jacobian(g, t), ca.jacobian(g, y), R, ca.jacobian(R, t), ca.jacobian(R, y)],
            ["t", "y", "p"],
            ["g", "g_t", "g_y", "R", "R_t", "R_y"],
        )

    return _ByZeros(model, make)


# ---------------------------------------------------------------------------------------
# Breakpoints
# ---------------------------------------------------------------------------------------
def break_function(model: Model, p: np.ndarray) -> Callable[[float, np.ndarray, int], float]:
    """``(t, y_full, mode) -> next breakpoint (s)`` from the model's ``next_break`` and
    ``breaks`` hooks (Python floats); ``inf`` (no splitting) for a model without them."""
    nb = model.hooks.get("next_break")
    if nb is None:
        return lambda t, y, mode: math.inf
    fn = python_function(nb)
    bk = model.hooks.get("breaks")
    breaks = np.asarray(bk(p) if bk is not None else np.zeros(0), dtype=float)
    return lambda t, y, mode: float(fn(t, y, p, int(mode), breaks))
