"""Build the model equations for a math backend from their single source.

:mod:`fowalk.equations` reads its math from module-level names. :func:`build` copies every
function of that module with those names rebound, so the physics exists once:

``"python"``
    ``math`` functions and a Python conditional: fastest on scalars, used by the
    reference engine (scipy) and by the hybrid layer.
``"numpy"``
    numpy ufuncs and ``np.where``: the same functions broadcast over arrays (time
    series, batches of parameter sets).
``"casadi"``
    ``casadi.sin`` ... and ``casadi.if_else``: the functions build SX/MX expression
    graphs for the orbit solvers and exact sensitivities. (``math.sin`` applied to a
    CasADi symbol would silently give NaN, which is why the backend supplies the math.)
``"numba"``
    ``math`` functions and a jitted select, every function wrapped in ``numba.njit``.
    Numba is imported only when this backend is asked for.
"""

from __future__ import annotations

import math
import types
from functools import cache
from typing import Any

from . import equations

__all__ = ["MATH_NAMES", "build"]

MATH_NAMES = ("sin", "cos", "sqrt", "atan2", "asin", "floor", "where", "fmin", "fmax")


def _py_where(c: Any, a: Any, b: Any) -> Any:
    return a if c else b


def _ops(name: str) -> dict[str, Any]:
    if name in ("python", "numba"):
        ops: dict[str, Any] = {
            "sin": math.sin,
            "cos": math.cos,
            "sqrt": math.sqrt,
            "atan2": math.atan2,
            "asin": math.asin,
            "floor": math.floor,
            "where": _py_where,
            "fmin": min,
            "fmax": max,
        }
        if name == "numba":
            import numba

            ops["where"] = numba.njit(inline="always")(_py_where)
            ops["fmin"] = numba.njit(inline="always")(lambda a, b: a if a < b else b)
            ops["fmax"] = numba.njit(inline="always")(lambda a, b: a if a > b else b)
            ops["floor"] = numba.njit(inline="always")(lambda a: float(math.floor(a)))
        return ops
    if name == "numpy":
        import numpy as np

        return {
            "sin": np.sin,
            "cos": np.cos,
            "sqrt": np.sqrt,
            "atan2": np.arctan2,
            "asin": np.arcsin,
            "floor": np.floor,
            "where": np.where,
            "fmin": np.minimum,
            "fmax": np.maximum,
        }
    if name == "casadi":
        import casadi as ca

        return {
            "sin": ca.sin,
            "cos": ca.cos,
            "sqrt": ca.sqrt,
            "atan2": ca.atan2,
            "asin": ca.asin,
            "floor": ca.floor,
            "where": ca.if_else,
            "fmin": ca.fmin,
            "fmax": ca.fmax,
        }
    raise ValueError(
        f"backend = {name!r} is not valid; choose one of: python, numpy, casadi, numba"
    )


#: Functions of :mod:`fowalk.equations` the numba backend compiles as functions of their own
#: (the vector field, the stance-leg evaluation, guards, resets and the quantities the
#: engines call); every other function is a building block inlined into its callers.
_NUMBA_CALLS = frozenset(
    ("rhs", "stance_leg", "spring_energy", "swing_duration", "touchdown", "touchdown_armed",
     "heel_off", "toe_off", "liftoff", "toe_pull", "mass_height", "overextension",
     "reset_touchdown", "reset_heel_off", "reset_liftoff", "swing_ankle", "swing_angle")
)  # fmt: skip


@cache
def build(name: str) -> types.SimpleNamespace:
    """The functions of :mod:`fowalk.equations` bound to backend ``name``.

    Returns a namespace with every public function and constant of the module
    (``ns.rhs``, ``ns.stance_leg``, ``ns.S``, ...). Cached per backend.
    """
    ops = _ops(name)
    src = vars(equations)
    glb: dict[str, Any] = {
        k: v for k, v in src.items() if not isinstance(v, types.FunctionType) and k not in ops
    }
    glb.update(ops)
    funcs = {
        k: v
        for k, v in src.items()
        if isinstance(v, types.FunctionType) and v.__module__ == equations.__name__
    }
    jit = inline = None
    if name == "numba":
        import numba

        # error_model="numpy": no zero-division checks in the compiled physics (a division
        # by zero gives inf/nan instead of raising ZeroDivisionError); no bounds checks.
        jit = numba.njit(cache=False, error_model="numpy", boundscheck=False)
        # The building blocks are inlined (numba IR level) into the model interface
        # functions that call them; the interface (_NUMBA_CALLS) stays one compiled
        # function each, so callers compile fast.
        inline = numba.njit(cache=False, error_model="numpy", boundscheck=False,
                            inline="always")  # fmt: skip
    for k, f in funcs.items():
        g = types.FunctionType(f.__code__, glb, k, f.__defaults__, f.__closure__)
        g.__doc__ = f.__doc__
        if jit is None:
            glb[k] = g
        else:
            glb[k] = jit(g) if k in _NUMBA_CALLS else inline(g)
    return types.SimpleNamespace(**glb)
