"""Codes and tables of the compiled engine: outcome and reason codes, the model's tables.

The kernels (:mod:`fowalk.sim.engine.kernels`) speak integers only. This module names the
integers of the engine itself (status codes into :data:`OUTCOMES`, the reasons a run ended,
guard kinds) and reads scipy's DOP853 tableau (:func:`dop853_tableau`); the guard sets of
each mode and the transition table of a model are generated from the model's declarations
by :func:`fowalk.model.backend.bind` (:func:`guard_tables`). Both are frozen into the
kernels when they are compiled.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fowalk.model.backend import KINDS
from fowalk.sim.results import Outcome

__all__ = ["KINDS", "OUTCOMES", "dop853_tableau", "guard_tables"]

#: Outcome codes used by the compiled engine: ``OUTCOMES[code]``.
OUTCOMES: tuple[Outcome, ...] = tuple(Outcome)
ST_OK, ST_FELL, ST_NONPHYSICAL, ST_ZENO, ST_SOLVER = range(5)
# Reasons (for the message): how the run ended.
R_END, R_STRIDES, R_ZENO_EVENTS, R_ZENO_CHAIN, R_SOLVER, R_GUARD = range(6)
# ... on uneven ground: a landing on a rising face of the terrain (a fall), a terrain
# landing height that did not converge (a solver failure); ``info`` is the landing x (m).
R_TERRAIN_FACE, R_TERRAIN_ITER = 6, 7
# The ground of a run (``_k_run``'s ``gmode``): none (flat: the parameters are not
# touched), foothold heights, a piecewise-linear terrain table.
G_NONE, G_HEIGHTS, G_TERRAIN = range(3)


def guard_tables(model: Any = None) -> dict[str, np.ndarray]:
    """The integer tables of ``model`` (default: the first built-in model, the walker) that
    the kernels freeze: ``G_N[variant, mode]``, ``G_ID``, ``G_LEG``, ``G_KIND``,
    ``G_CHAIN``, ``G_ARMED`` ``[variant, mode, i]``, ``IN_MODE``, ``TR_NEXT``,
    ``TR_RESET`` ``[variant, mode, gid]``, ``RS_N``, ``RS_SLOTS`` and ``IS_STRIDE`` (see
    :func:`fowalk.model.backend.bind`)."""
    from fowalk.model.backend import bind
    from fowalk.sim.results import _default_model

    b = bind(_default_model() if model is None else model, "python")
    names = ("G_N", "G_ID", "G_LEG", "G_KIND", "G_CHAIN", "G_ARMED", "IN_MODE", "TR_NEXT",
             "TR_RESET", "RS_N", "RS_SLOTS", "IS_STRIDE")  # fmt: skip
    return {k: getattr(b, k) for k in names}


def dop853_tableau() -> dict[str, np.ndarray]:
    """scipy's DOP853 Butcher tableau (``DA``, ``DB``, ``DC``), error weights (``DE3``,
    ``DE5``) and dense-output weights (``DD``), as contiguous float arrays."""
    from scipy.integrate._ivp import dop853_coefficients as d

    return {
        "DA": np.ascontiguousarray(d.A, dtype=float),  # (16, 16), rows 13..15: dense stages
        "DB": np.ascontiguousarray(d.B, dtype=float),  # (12,)
        "DC": np.ascontiguousarray(d.C, dtype=float),  # (16,)
        "DE3": np.ascontiguousarray(d.E3, dtype=float),  # (13,)
        "DE5": np.ascontiguousarray(d.E5, dtype=float),  # (13,)
        "DD": np.ascontiguousarray(d.D, dtype=float),  # (4, 16)
    }
