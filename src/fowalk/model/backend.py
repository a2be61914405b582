"""Build the model equations for a math backend from their single source.

:mod:`fowalk.model.equations` reads its math from module-level names. :func:`build` copies every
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
    Numba is imported only when this backend is asked for. The compiled code is cached on
    disk in a directory named after a hash of fowalk's source (:func:`numba_cache_dir`).
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import math
import os
import platform
import re
import shutil
import sys
import types
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

from fowalk.model import equations

__all__ = [
    "ENGINE_SOURCES",
    "MATH_NAMES",
    "build",
    "numba_cache_dir",
    "prune_numba_cache",
    "source_key",
]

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


#: The parts of the package (sub-packages and top-level modules) the compiled engine can
#: depend on: :mod:`fowalk.sim` and the layers below it (``pyproject.toml``'s contract).
ENGINE_SOURCES = ("sim", "models", "model", "util.py", "__init__.py", "_version.py")


def source_key(package: str | os.PathLike | None = None) -> str:
    """Hash (hex, 16 digits) of the modules the compiled engine can depend on and of the
    compiler's versions.

    numba's own cache keys a function by its file's time stamp only: an edit of a module
    the function calls (``equations.py`` for the engine), or of a constant it freezes (the
    guard tables generated from the model's declarations, the DOP853 tableau from scipy),
    would be served stale. Keying the cache directory by the content of those modules and
    by the numba, numpy, scipy and Python versions makes any such change select a fresh
    directory. The engine lives in :mod:`fowalk.sim`, which by the layer contract imports
    only :mod:`fowalk.models`, :mod:`fowalk.model` and :mod:`fowalk.util`; those, with the
    package's ``__init__`` and version, are :data:`ENGINE_SOURCES`, so an edit of a higher
    layer (maps, stability, the CLI) keeps the compiled engine. ``package``: the package
    directory to hash (default: this installed fowalk).
    """
    import numba
    import numpy
    import scipy

    h = hashlib.sha256()
    pkg = Path(package) if package is not None else Path(__file__).resolve().parents[1]
    files = [f for f in sorted(pkg.rglob("*.py"))
             if f.relative_to(pkg).parts[0] in ENGINE_SOURCES]  # fmt: skip
    for f in files:
        h.update(f.relative_to(pkg).as_posix().encode())
        h.update(f.read_bytes())
    for v in (numba.__version__, numpy.__version__, scipy.__version__,
              platform.python_version(), platform.machine()):  # fmt: skip
        h.update(v.encode())
    return h.hexdigest()[:16]


def numba_cache_dir() -> str | None:
    """Directory of the on-disk numba cache, or ``None`` when caching is off.

    ``$FOWALK_NUMBA_CACHE`` selects the root (default ``<user cache>/numba``, the
    platform's user cache directory of ``fowalk`` from :func:`platformdirs.user_cache_dir`:
    ``$XDG_CACHE_HOME/fowalk/numba`` or ``~/.cache/fowalk/numba`` on Linux);
    ``FOWALK_NUMBA_CACHE=off`` disables the cache. The directory is
    ``<root>/<source_key()>``; an unwritable root disables caching.
    """
    env = os.environ.get("FOWALK_NUMBA_CACHE", "")
    if env.lower() in ("0", "off", "no", "false"):
        return None
    if env:
        root = Path(env)
    else:
        from platformdirs import user_cache_dir

        root = Path(user_cache_dir("fowalk")) / "numba"
    path = root / source_key()
    try:
        new = not path.exists()
        path.mkdir(parents=True, exist_ok=True)
        (path / _STAMP).touch()
        if new:
            prune_numba_cache(root, keep=CACHE_KEEP)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


#: Cache directories (source versions) kept when a new one is made; see prune_numba_cache.
CACHE_KEEP = 4
_STAMP = "last_used"  # touched by every process that uses a cache directory


def prune_numba_cache(root: str | os.PathLike, *, keep: int = CACHE_KEEP) -> list[str]:
    """Delete all but the ``keep`` most recently used cache directories under ``root``.

    Every edit or upgrade of fowalk (and of numba, numpy, scipy or Python) makes a new
    directory of about 7 MB (:func:`numba_cache_dir`); this runs each time one is made. A
    directory counts as used when a process last asked for it (the time of its
    ``last_used`` stamp). Only directories named like a :func:`source_key` (16 hex digits)
    are touched. Returns the deleted paths.
    """
    if keep < 1:
        raise ValueError(f"keep = {keep!r} is not valid; expected an integer >= 1")
    root = Path(root)
    dirs = [d for d in root.iterdir() if d.is_dir() and re.fullmatch(r"[0-9a-f]{16}", d.name)]

    def last_used(d: Path) -> float:
        stamp = d / _STAMP
        return (stamp if stamp.exists() else d).stat().st_mtime

    dirs.sort(key=last_used, reverse=True)
    gone = []
    for d in dirs[keep:]:
        shutil.rmtree(d, ignore_errors=True)
        gone.append(str(d))
    return gone


@contextlib.contextmanager
def numba_caching(subdir: str | None = None) -> Iterator[bool]:
    """Context in which ``numba.njit(cache=True)`` writes to :func:`numba_cache_dir`
    (or its subdirectory ``subdir``: a model's own directory, see :func:`model_cache_dir`).

    numba's locator reads ``numba.config.CACHE_DIR`` when a cached dispatcher is created,
    so the directory is set for the decorations made inside the context and restored
    after (other numba code in the process keeps its own setting). Yields whether caching
    is on.
    """
    from numba.core import config

    path = numba_cache_dir() if subdir is None else model_cache_dir(subdir)
    old = config.CACHE_DIR
    if path is not None:
        config.CACHE_DIR = path
    try:
        yield path is not None
    finally:
        config.CACHE_DIR = old


def model_cache_dir(key: str) -> str | None:
    """``<numba_cache_dir()>/<key>``, made if needed (``None`` when caching is off).

    The compiled kernels of a model live in a directory of their own, keyed by the model
    module's source (:attr:`fowalk.model.interface.Model.source_key`): the kernels' code
    objects are shared between models (only their globals, the bound model, differ), and
    numba's cache index names a function by its code's file and name, so one directory
    per model is what keeps it from serving one model's machine code to another.
    """
    root = numba_cache_dir()
    if root is None:
        return None
    path = Path(root) / key
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


#: Functions of :mod:`fowalk.model.equations` the numba backend compiles as functions of their own
#: (the vector field, the stance-leg evaluation, guards, resets and the quantities the
#: engines call); every other function is a building block inlined into its callers.
_NUMBA_CALLS = frozenset(
    ("rhs", "stance_leg", "spring_energy", "swing_duration", "touchdown", "touchdown_armed",
     "heel_off", "toe_off", "liftoff", "toe_pull", "mass_height", "overextension",
     "reset_touchdown", "reset_heel_off", "reset_liftoff", "swing_ankle", "swing_angle")
)  # fmt: skip


def _rebind(f: types.FunctionType, glb: dict[str, Any]) -> types.FunctionType:
    """``f`` with its global names (math, other equations) looked up in ``glb``."""
    g = types.FunctionType(f.__code__, glb, f.__name__, f.__defaults__, f.__closure__)
    g.__doc__ = f.__doc__
    return g


def _is_single_source(mod: Any) -> bool:
    """Whether ``mod`` is written in the single-source style: it reads math names at module
    level (a model imports the ones it uses from :mod:`fowalk.model.interface`, which only
    supplies them and is not one itself; numpy and scipy are libraries, not models)."""
    return (
        isinstance(mod, types.ModuleType)
        and mod.__name__ != "fowalk.model.interface"
        and mod.__name__.split(".")[0] not in ("numpy", "scipy", "math", "casadi", "numba")
        and any(hasattr(mod, n) for n in MATH_NAMES)
    )


def _foreign(f: types.FunctionType, name: str) -> Any:
    """``f``, a function of another single-source module, bound to backend ``name`` with
    that module's own names (for numba: its inlined twin where there is one, so a caller
    compiles as one function, as the equations' own interface functions do)."""
    ns = build(name, sys.modules[f.__module__])
    if name == "numba" and hasattr(ns, "inline") and hasattr(ns.inline, f.__name__):
        return getattr(ns.inline, f.__name__)
    return getattr(ns, f.__name__)


def _globals_of(mod: types.ModuleType, name: str, ops: dict[str, Any]) -> dict[str, Any]:
    """The globals the rebound functions of ``mod`` read: its constants, the backend's
    math, and the functions it imported from other single-source modules, rebound."""
    glb: dict[str, Any] = {}
    for k, v in vars(mod).items():
        if k in ops:
            continue
        if isinstance(v, types.FunctionType):
            if v.__module__ != mod.__name__ and _is_single_source(sys.modules.get(v.__module__)):
                glb[k] = _foreign(v, name)
            elif v.__module__ != mod.__name__:
                glb[k] = v
        else:
            glb[k] = v
    glb.update(ops)
    return glb


def _own_functions(mod: types.ModuleType) -> dict[str, types.FunctionType]:
    return {
        k: v
        for k, v in vars(mod).items()
        if isinstance(v, types.FunctionType) and v.__module__ == mod.__name__
    }


@cache
def build(name: str, module: types.ModuleType | None = None) -> types.SimpleNamespace:
    """The functions of a single-source module bound to backend ``name``.

    Parameters
    ----------
    name : {"python", "numpy", "casadi", "numba"}
        The backend.
    module : module, optional
        The single-source module (default :mod:`fowalk.model.equations`). Its functions
        are copied with the math names rebound; a function it imported from another
        single-source module (``from fowalk.model.equations import rhs``) is that module's
        function bound to the same backend, with that module's own names.

    Returns
    -------
    types.SimpleNamespace
        Every function and constant of the module (``ns.rhs``, ``ns.stance_leg``,
        ``ns.S``, ...). Cached per backend and module. A numba build also has
        ``ns.inline``: ``inline="always"`` twins of the functions, for compiled callers on
        hot paths. A model module's numba functions are compiled lazily, cached on disk in
        the model's own directory (:func:`model_cache_dir`).
    """
    if module is None or module is equations:
        return _build_equations(name)
    ops = _ops(name)
    glb = _globals_of(module, name, ops)
    funcs = _own_functions(module)
    if name != "numba":
        for k, f in funcs.items():
            glb[k] = _rebind(f, glb)
        return types.SimpleNamespace(**glb)
    import numba

    with numba_caching(_module_key(module)) as cached:
        jit = numba.njit(cache=cached, error_model="numpy", boundscheck=False, _nrt=False)
        inline = numba.njit(error_model="numpy", boundscheck=False, inline="always")
        twins: dict[str, Any] = dict(glb)
        for k, f in funcs.items():
            glb[k] = jit(_rebind(f, glb))
            twins[k] = inline(_rebind(f, twins))
        glb["inline"] = types.SimpleNamespace(**{k: twins[k] for k in funcs})
    return types.SimpleNamespace(**glb)


def _module_key(module: types.ModuleType) -> str:
    """Hash (hex, 16 digits) of a module's source (the cache subdirectory of its code)."""
    try:
        src = inspect.getsource(module)
    except (OSError, TypeError):
        src = module.__name__
    return hashlib.sha256(src.encode()).hexdigest()[:16]


@cache
def _build_equations(name: str) -> types.SimpleNamespace:
    """:func:`build` of :mod:`fowalk.model.equations` (the walker's physics)."""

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
    if name != "numba":
        for k, f in funcs.items():
            glb[k] = _rebind(f, glb)
        return types.SimpleNamespace(**glb)
    import numba

    with numba_caching() as cached:
        # error_model="numpy": no zero-division checks in the compiled physics (a division
        # by zero gives inf/nan instead of raising ZeroDivisionError); no bounds checks.
        # _nrt=False: no reference counting. The equations take arrays and return floats
        # (the rule of equations.py, which this enforces at compile time), so the NRT
        # would only add an atomic incref/decref pair per array argument and call: about
        # a third of a double-support field evaluation, and contended between threads
        # that share the parameter array (docs/performance.md, "What changed between
        # 07e484f and 985ea88").
        jit = numba.njit(cache=cached, error_model="numpy", boundscheck=False, _nrt=False)
        # The building blocks are inlined (numba IR level) into the model interface
        # functions that call them; the interface (_NUMBA_CALLS) stays one compiled
        # function each, so callers compile fast.
        inline = numba.njit(error_model="numpy", boundscheck=False, inline="always")
        for k, f in funcs.items():
            if k != "rhs":  # compiled below, against the inlined twins
                glb[k] = (jit if k in _NUMBA_CALLS else inline)(_rebind(f, glb))
        # Inlined twins of the interface functions (ns.inline.<name>) for the hot paths:
        # a caller that inlines stance_leg lets LLVM drop the fields it does not read
        # (the leg angle where only forces are needed, the centre of pressure, ...; the
        # math functions are pure). The vector field, evaluated 12 times a step, is
        # compiled that way.
        twins: dict[str, Any] = dict(glb)
        for k in _NUMBA_CALLS:
            twins[k] = inline(_rebind(funcs[k], twins))
        glb["rhs"] = jit(_rebind(funcs["rhs"], twins))
        glb["inline"] = types.SimpleNamespace(**{k: twins[k] for k in _NUMBA_CALLS})
    return types.SimpleNamespace(**glb)


# ---------------------------------------------------------------------------------------
# Binding a model: the functions and integer tables the engines call
# ---------------------------------------------------------------------------------------
#: Guard kinds by code (the order of :data:`fowalk.model.interface.KINDS`).
KINDS = ("transition", "fell", "nonphysical")
K_TRANSITION, K_FELL, K_NONPHYSICAL = range(3)
#: Engine-facing hooks bound per backend (``breaks`` is plain Python and stays as it is).
_JIT_HOOKS = ("next_break", "stored_energy", "zeno_period", "max_events", "switch_time",
              "switch_before", "guard_values")  # fmt: skip


def ordered_guards(guards: dict, modes: Any, variants: Any = None) -> tuple[Any, ...]:
    """The distinct guards of a ``GUARDS`` table in order of first appearance: variants
    in ``variants`` order (``None``: the table is not split by variant), modes by value,
    guards in declaration order. A guard's index here is its global guard id."""
    tables = [guards] if variants is None else [guards[v] for v in variants]
    out: dict[Any, None] = {}
    for tab in tables:
        for m in sorted(modes, key=int):
            for g in tab.get(m, ()):
                out.setdefault(g, None)
    return tuple(out)


# Neutral defaults of the optional hooks (single-source, so every backend can bind them).
def _no_next_break(t, y, p, mode, breaks):
    return math.inf + 0.0 * t


def _no_stored_energy(t, y, p, mode):
    return 0.0 * t


def _default_zeno_period(p):
    return 1.0 + 0.0 * p[0]


def _default_max_events(p):
    return 50.0 + 0.0 * p[0]


def _no_foothold_x(t, y, p, leg):
    return 0.0 * t


def _no_switch_time(p):
    return math.inf + 0.0 * p[0]


def _same_params(p, out):
    for i in range(p.shape[0]):
        out[i] = p[i]


_DEFAULT_HOOKS = {
    "next_break": _no_next_break,
    "stored_energy": _no_stored_energy,
    "zeno_period": _default_zeno_period,
    "max_events": _default_max_events,
    "switch_time": _no_switch_time,
    "switch_before": _same_params,
}


def _no_breaks(p: Any) -> Any:
    import numpy as np

    return np.zeros(1)


def _bound(fn: Any, name: str) -> Any:
    """The single-source function ``fn`` bound to backend ``name`` (its own module's build)."""
    mod = sys.modules[fn.__module__]
    if mod is sys.modules[__name__]:
        return _bind_default(fn, name)
    return getattr(build(name, mod), fn.__name__)


@cache
def _bind_default(fn: Any, name: str) -> Any:
    if name != "numba":
        return _rebind(fn, {**vars(sys.modules[__name__]), **_ops(name)})
    import numba

    with numba_caching() as cached:  # same code and globals for every model: one copy
        return numba.njit(cache=cached, error_model="numpy", boundscheck=False, _nrt=False)(fn)


def _tables(model: Any, guards: tuple[Any, ...]) -> dict[str, Any]:
    """The integer tables of ``model`` (see :func:`bind`) and the list of its resets."""
    import numpy as np

    nv = len(model.variants)
    nm = max(int(m) for m in model.mode) + 1
    ng = len(guards)
    gid = {g: i for i, g in enumerate(guards)}
    per_mode = [[model.guards(m, v) if int(m) in {int(x) for x in model.mode} else ()
                 for m in range(nm)] for v in range(nv)]  # fmt: skip
    ng_max = max((len(gs) for row in per_mode for gs in row), default=0)
    shape = (nv, nm, max(ng_max, 1))
    t = {
        "G_N": np.zeros((nv, nm), np.int64),
        "G_ID": np.full(shape, -1, np.int64),
        "G_LEG": np.zeros(shape, np.int64),
        "G_KIND": np.zeros(shape, np.int64),
        "G_CHAIN": np.zeros(shape, np.int64),
        "G_ARMED": np.zeros(shape, np.int64),
        "IN_MODE": np.zeros((nv, nm, max(ng, 1)), np.int64),
        "TR_NEXT": np.full((nv, nm, max(ng, 1)), -1, np.int64),
        "TR_RESET": np.full((nv, nm, max(ng, 1)), -1, np.int64),
    }
    resets: dict[tuple, int] = {}
    for v in range(nv):
        for m in range(nm):
            gs = per_mode[v][m]
            t["G_N"][v, m] = len(gs)
            for i, g in enumerate(gs):
                j = gid[g]
                t["G_ID"][v, m, i] = j
                t["G_LEG"][v, m, i] = g.leg
                t["G_KIND"][v, m, i] = KINDS.index(g.kind)
                t["G_CHAIN"][v, m, i] = int(g.chain)
                t["G_ARMED"][v, m, i] = int(g.armed is not None)
                t["IN_MODE"][v, m, j] = 1
                if g.kind != "transition":
                    continue
                tr = model.transition(m, g, v)
                args = g.args if tr.args is None else tuple(tr.args)
                key = (tr.reset, tuple(int(a) for a in args) if tr.reset else (),
                       tuple(int(s) for s in tr.slots) if tr.reset else ())  # fmt: skip
                t["TR_NEXT"][v, m, j] = int(tr.next_mode)
                t["TR_RESET"][v, m, j] = resets.setdefault(key, len(resets))
    rlist = tuple(resets)
    n_slots = max((len(k[2]) for k in rlist), default=0)
    t["RS_N"] = np.array([len(k[2]) for k in rlist] or [0], np.int64)
    t["RS_SLOTS"] = np.full((max(len(rlist), 1), max(n_slots, 1)), -1, np.int64)
    for r, k in enumerate(rlist):
        t["RS_SLOTS"][r, : len(k[2])] = k[2]
    t["IS_STRIDE"] = np.array([int(g.name == model.stride_event and g.leg == model.stride_leg)
                               for g in guards] or [0], np.int64)  # fmt: skip
    t.update(_ground_tables(model, guards))
    return {"tables": t, "resets": rlist, "ng_max": max(ng_max, 1), "n_modes": nm}


def _ground_tables(model: Any, guards: tuple[Any, ...]) -> dict[str, Any]:
    """The uneven-ground tables (docs/models.md "Uneven ground"): ``IS_FOOTHOLD[gid]`` (a
    transition of a guard named in ``FOOTHOLDS``), and per slot ``j`` of ``GROUND`` its
    index ``GS_IDX[j]`` in the runtime vector, ``GS_LEG[j]``, ``GS_REL[j]`` (1: relative)
    and ``GS_ASSIGN[j, gid]`` (1: a transition of guard ``gid`` assigns it). At least one
    row each, so that a model without ground still has typed arrays (``GS_N`` slots)."""
    import numpy as np

    slots = model.ground_slots
    ng = max(len(guards), 1)
    fh = [int(g.name in model.footholds and g.kind == "transition") for g in guards]
    t = {"IS_FOOTHOLD": np.array(fh or [0], np.int64),
         "GS_N": np.array([len(slots)], np.int64),
         "GS_IDX": np.array([model.ground_slot_index(s) for s in slots] or [0], np.int64),
         "GS_LEG": np.array([s.leg for s in slots] or [-1], np.int64),
         "GS_REL": np.array([int(s.relative) for s in slots] or [0], np.int64),
         "GS_ASSIGN": np.zeros((max(len(slots), 1), ng), np.int64)}  # fmt: skip
    for j, s in enumerate(slots):
        for i, g in enumerate(guards):
            if g.name in s.assign_on and g.kind == "transition" and s.leg in (-1, g.leg):
                t["GS_ASSIGN"][j, i] = 1
    return t


def _decoded(model: Any, n_modes: int) -> tuple[tuple, Any]:
    """The module's decoded parts of every mode value (``(-1, ...)`` for a value that is
    not a mode) and the same as an int array of shape (n_modes, k)."""
    import numpy as np

    fn = getattr(model.module, "decode", None)
    valid = {int(m) for m in model.mode}
    k = len(model.decode(next(iter(model.mode))))
    rows = []
    for m in range(n_modes):
        if m not in valid:
            rows.append((-1,) * k)
        else:
            rows.append(tuple(fn(m)) if fn is not None else (m,))
    return tuple(rows), np.array([[int(c) for c in r] for r in rows], np.int64).reshape(-1, k)


def bind(model: Any, backend: str = "python") -> types.SimpleNamespace:
    """The functions and tables through which the engines run ``model``.

    Parameters
    ----------
    model : fowalk.model.interface.Model
    backend : {"python", "numba", "numpy", "casadi"}
        ``"python"`` for the reference engine, ``"numba"`` for the compiled engine (the
        dispatch over guard and reset ids is generated into a ``.py`` file of the model's
        cache directory and compiled there, so numba's on-disk cache keeps it).

    Returns
    -------
    types.SimpleNamespace
        ``flow(t, y, p, mode)``; ``guards`` (the :class:`~fowalk.model.interface.Guard`
        of each global guard id, :func:`ordered_guards`), ``guard_fns`` / ``armed_fns``
        (bound ``fn(t, y, p)`` with the guard's args, ``None`` if always armed; python and
        numpy backends), ``guard_value(gid, t, y, p, mode)``, ``guard_armed(gid, t, y,
        p)``, ``reset(rid, t, y, p)`` (the new slot values; python backends),
        ``reset_into(rid, t, y, p, out)`` (writes them into ``out``); the hooks
        (``next_break``, ``breaks``, ``stored_energy``, ``zeno_period``, ``max_events``,
        ``switch_time``, ``switch_before``, ``guard_values``), each the model's or its
        neutral default; the tables ``G_N[variant, mode]`` and ``G_ID``, ``G_LEG``,
        ``G_KIND``, ``G_CHAIN``, ``G_ARMED`` ``[variant, mode, i]`` (guard ``i`` of the
        mode), ``IN_MODE``, ``TR_NEXT`` (next mode, -1 none), ``TR_RESET`` (reset id)
        ``[variant, mode, gid]``, ``RS_N[rid]``, ``RS_SLOTS[rid, k]``, ``IS_STRIDE[gid]``
        (the stride event, ``model.stride_event`` of ``model.stride_leg``); ``names``,
        ``legs`` (per guard id), the uneven-ground tables ``IS_FOOTHOLD[gid]``, ``GS_N``,
        ``GS_IDX``, ``GS_LEG``, ``GS_REL`` ``[slot]`` and ``GS_ASSIGN[slot, gid]`` with the
        bound ``foothold_x(t, y, p, leg)`` (``_ground_tables``), ``switch_name``,
        ``event_text``, ``decoded`` (the parts of each mode value) and ``decode_table``
        (int array, shape (n_modes, k)),
        ``ng_max``, ``n_modes``, ``n_state``, ``variant_param`` (-1: none).

    Raises
    ------
    fowalk.model.interface.ModelError
        A function of the model does not compile for ``backend`` or fails on the model's
        start state (the message names the function and gives the compiler's message).
    """
    return _bind(model, backend)


@cache
def _bind(model: Any, backend: str) -> types.SimpleNamespace:
    from fowalk.model.interface import ModelError

    mod = model.module
    variants = model.variants if model.variant_param is not None else None
    guards = ordered_guards(mod.GUARDS, model.mode, variants)
    tb = _tables(model, guards)
    decoded, dec_table = _decoded(model, tb["n_modes"])
    ns: dict[str, Any] = dict(tb["tables"])
    ns.update(
        model=model, backend=backend, guards=guards, resets=tb["resets"], ng_max=tb["ng_max"],
        n_modes=tb["n_modes"], n_state=model.n_state, names=tuple(g.name for g in guards),
        legs=tuple(g.leg for g in guards), decoded=decoded, decode_table=dec_table,
        variant_param=-1 if model.variant_param is None else int(model.variant_param),
        switch_name=str(getattr(mod, "SWITCH_NAME", "switch")),
        event_text=dict(getattr(mod, "EVENT_TEXT", {})),
        breaks=model.hooks.get("breaks", _no_breaks),
    )  # fmt: skip

    def bound(fn: Any, what: str) -> Any:
        try:
            return _bound(fn, backend)
        except Exception as exc:
            raise ModelError(f"model {model.name!r}: {what} ({getattr(fn, '__name__', fn)}) "
                             f"does not bind for backend {backend}: {exc}") from None  # fmt: skip

    ns["flow"] = bound(mod.flow, "flow")
    if model.foothold_x is not None:
        ns["foothold_x"] = bound(model.foothold_x, "foothold_x")
    else:
        ns["foothold_x"] = _bind_default(_no_foothold_x, backend)
    for k in _JIT_HOOKS:
        if k in model.hooks:
            ns[k] = bound(model.hooks[k], f"hook {k}")
        elif k in _DEFAULT_HOOKS:
            ns[k] = _bind_default(_DEFAULT_HOOKS[k], backend)
    g_fns = [bound(g.fn, f"guard {g.name!r}") for g in guards]
    a_fns = [None if g.armed is None else bound(g.armed, f"armed of {g.name!r}") for g in guards]
    r_fns = [None if r[0] is None else bound(r[0], "reset") for r in tb["resets"]]
    if backend == "numba":
        _numba_dispatch(model, ns, guards, g_fns, a_fns, r_fns)
    else:
        _python_dispatch(ns, guards, g_fns, a_fns, r_fns)
    if backend == "python":
        _smoke_test(model, ns)
    return types.SimpleNamespace(**ns)


def _python_dispatch(ns: dict, guards: tuple, g_fns: list, a_fns: list, r_fns: list) -> None:
    """Guard, arming and reset dispatch of the interpreted backends (closures over ids)."""
    args = [g.args for g in guards]
    gf = tuple((lambda t, y, p, f=f, a=a: f(t, y, p, *a)) for f, a in zip(g_fns, args, strict=True))
    af = tuple(None if f is None else (lambda t, y, p, f=f, a=a: f(t, y, p, *a))
               for f, a in zip(a_fns, args, strict=True))  # fmt: skip
    resets = ns["resets"]

    def guard_value(gid: int, t: Any, y: Any, p: Any, mode: int = -1) -> Any:
        return gf[gid](t, y, p)

    def guard_armed(gid: int, t: Any, y: Any, p: Any) -> bool:
        f = af[gid]
        return True if f is None else bool(f(t, y, p) > 0.5)

    def reset(rid: int, t: Any, y: Any, p: Any) -> tuple:
        f = r_fns[rid]
        if f is None:
            return ()
        v = f(t, y, p, *resets[rid][1])
        return tuple(v) if isinstance(v, tuple | list) else (v,)

    def reset_into(rid: int, t: Any, y: Any, p: Any, out: Any) -> None:
        for s, v in zip(resets[rid][2], reset(rid, t, y, p), strict=True):
            out[s] = v

    def guard_values(t: Any, y: Any, p: Any, mode: int, n: int, gids: Any, out: Any) -> None:
        for j in range(n):
            out[j] = gf[gids[j]](t, y, p)

    ns.update(guard_fns=gf, armed_fns=af, guard_value=guard_value, guard_armed=guard_armed,
              reset=reset, reset_into=reset_into)  # fmt: skip
    ns.setdefault("guard_values", guard_values)


def _smoke_test(model: Any, ns: dict) -> None:
    """Evaluate the flow once at the model's start (first preset): a function that raises
    or returns the wrong number of entries is a named ModelError now, not a traceback in
    the middle of a run."""
    from fowalk.model.interface import ModelError

    try:
        params = model.preset()
        t0, y0, m0 = model.start(params)
        out = ns["flow"](t0, y0, params.vector(), m0)
    except Exception as exc:  # any error in the user's functions is a bad model
        raise ModelError(f"model {model.name!r}: flow fails at the start state: "
                         f"{type(exc).__name__}: {exc}") from None  # fmt: skip
    if len(out) != model.n_state:
        raise ModelError(f"model {model.name!r}: flow returns {len(out)} entries; expected "
                         f"len(State) = {model.n_state}")  # fmt: skip


def _dispatch_source(model: Any, guards: tuple, a_fns: list, ns: dict) -> str:
    """Python source of the compiled dispatch over guard and reset ids (an if-chain over
    the ids calling the bound functions with their constant arguments)."""
    lines = [f'"""Guard and reset dispatch of model {model.name!r} (source key '
             f'{model.source_key}), generated by fowalk.model.backend.bind."""', "", "",
             "def guard_value(gid, t, y, p, mode):"]  # fmt: skip
    for i, g in enumerate(guards):
        a = "".join(f", {int(x)}" for x in g.args)
        lines += [f"    if gid == {i}:", f"        return G{i}(t, y, p{a})"]
    lines += ["    return 0.0 * t", "", "", "def guard_armed(gid, t, y, p):"]
    for i, g in enumerate(guards):
        if a_fns[i] is not None:
            a = "".join(f", {int(x)}" for x in g.args)
            lines += [f"    if gid == {i}:", f"        return A{i}(t, y, p{a}) > 0.5"]
    lines += ["    return True", "", "", "def reset_into(rid, t, y, p, out):"]
    for r, (fn, args, slots) in enumerate(ns["resets"]):
        lines.append(f"    if rid == {r}:")
        if fn is None:
            lines.append("        return")
            continue
        a = "".join(f", {int(x)}" for x in args)
        lines.append(f"        v = R{r}(t, y, p{a})")
        lines += [f"        out[{s}] = v[{k}]" for k, s in enumerate(slots)]
        lines.append("        return")
    lines += ["", "", "def guard_values_default(t, y, p, mode, n, gids, out):",
              "    for j in range(n):", "        out[j] = guard_value(gids[j], t, y, p, mode)",
              ""]  # fmt: skip
    return "\n".join(lines)


def _numba_dispatch(model: Any, ns: dict, guards: tuple, g_fns: list, a_fns: list,
                    r_fns: list) -> None:  # fmt: skip
    """Write the dispatch source into the model's cache directory, import it with the bound
    functions as its globals and compile it (cached: an exec'd string could not be), and
    compile the model's functions now, so that one that numba cannot compile is a
    ModelError naming it."""
    import importlib.util
    import tempfile

    import numba

    from fowalk.model.interface import ModelError
    from fowalk.util import atomic_write_bytes

    key = model.source_key
    folder = model_cache_dir(key) or tempfile.mkdtemp(prefix="fowalk-dispatch-")
    path = Path(folder) / f"dispatch_{key}.py"
    text = _dispatch_source(model, guards, a_fns, ns).encode()
    if not path.is_file() or path.read_bytes() != text:
        atomic_write_bytes(path, text)  # only when it changed: numba keys its cache by mtime
    name = f"fowalk_dispatch_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    disp = importlib.util.module_from_spec(spec)
    sys.modules[name] = disp
    spec.loader.exec_module(disp)
    for i, f in enumerate(g_fns):
        setattr(disp, f"G{i}", f)
    for i, f in enumerate(a_fns):
        if f is not None:
            setattr(disp, f"A{i}", f)
    for r, f in enumerate(r_fns):
        if f is not None:
            setattr(disp, f"R{r}", f)
    from numba import types as nt

    f8, arr, i8 = nt.float64, nt.float64[::1], nt.int64
    todo = [("flow", ns["flow"], (f8, arr, arr, i8))]
    todo += [(f"guard {g.name!r}", f, (f8, arr, arr) + (i8,) * len(g.args))
             for g, f in zip(guards, g_fns, strict=True)]  # fmt: skip
    todo += [(f"armed of {g.name!r}", f, (f8, arr, arr) + (i8,) * len(g.args))
             for g, f in zip(guards, a_fns, strict=True) if f is not None]  # fmt: skip
    todo += [(f"reset {r[0].__name__}", f, (f8, arr, arr) + (i8,) * len(r[1]))
             for r, f in zip(ns["resets"], r_fns, strict=True) if f is not None]  # fmt: skip
    sigs = {"next_break": (f8, arr, arr, i8, arr), "stored_energy": (f8, arr, arr, i8),
            "zeno_period": (arr,), "max_events": (arr,), "switch_time": (arr,),
            "switch_before": (arr, arr), "guard_values": (f8, arr, arr, i8, i8, nt.int64[::1],
                                                          arr),
            "foothold_x": (f8, arr, arr, i8)}  # fmt: skip
    todo += [(f"hook {k}", ns[k], s) for k, s in sigs.items() if k in ns]
    for what, f, sig in todo:
        try:
            f.compile(sig)
        except Exception as exc:  # numba's typing and lowering errors: a bad model
            msg = " ".join(str(exc).strip().splitlines()[:6])
            fname = getattr(f, "__name__", "?")
            raise ModelError(f"model {model.name!r}: {what} ({fname}) does not compile for "
                             f"numba: {msg}") from None  # fmt: skip
    with numba_caching(key) as cached:
        jit = numba.njit(cache=cached, error_model="numpy", boundscheck=False, _nrt=False)
        for fname in ("guard_value", "guard_armed", "reset_into", "guard_values_default"):
            # the jitted function replaces its plain twin in the module, so the default
            # guard_values calls the compiled guard_value
            setattr(disp, fname, jit(getattr(disp, fname)))
            ns[fname] = getattr(disp, fname)
        ns.setdefault("guard_values", ns.pop("guard_values_default"))
        ns.pop("guard_values_default", None)
    ns["guard_fns"], ns["armed_fns"], ns["reset_fns"] = tuple(g_fns), tuple(a_fns), tuple(r_fns)
