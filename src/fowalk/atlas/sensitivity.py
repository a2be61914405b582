"""How fast does the frozen map's dominant multiplier move with each open parameter?

For a gait at an imposed mean speed (the field ``free`` holds it), each parameter ``p`` is
moved by a small step, the gait is solved again there (Newton at fixed ``p``, speed held),
and the frozen-placement map's Jacobian ``A(p)`` is taken at each solved gait. Its
dominant multiplier ``lambda`` (largest modulus) then has two estimates of
``d|lambda|/dp``:

- ``eig``, the eigenvalue perturbation ``dlambda = w^H A' v / (w^H v)`` (``v``, ``w`` the
  right and left eigenvectors of ``A(p)`` for ``lambda``; Wilkinson, *The Algebraic
  Eigenvalue Problem*, 1965, ch. 2), with ``A'`` by a second-order finite-difference
  stencil of the Jacobians and ``d|lambda| = Re(conj(lambda) dlambda) / |lambda|``;
- ``fd``, the same stencil applied to ``|lambda_dom(A)|`` itself.

Both are second order in the step ``h``: ``D(h) = D + c h^2 + noise / h``, with
different constants ``c``. The same stencil at ``2 h`` gives ``D(2 h) - D(h) = 3 c h^2``
plus the noise, so :attr:`Sensitivity.error`, ``|fd(h) - fd(2h)| + |eig(h) - eig(2h)|``,
bounds ``|eig - fd| ~ |c_fd - c_eig| h^2`` (with a factor 3 to spare) and contains the
noise of the finite-difference Jacobians (about ``rtol / step`` of the map's sensitivity,
divided by ``h`` here). The default relative step ``1e-3`` of the parameter's range keeps
that noise (about ``1e-7`` in the multipliers of a walker, see
:mod:`fowalk.continuation.gaits`) near ``1e-4`` of the scaled value.

The stencil is central (``p +- h``, ``p +- 2 h``) inside the field's range, one-sided
second order (``-3 f(p) + 4 f(p + h) - f(p + 2 h)`` over ``2 h``, and its mirror) where
the range ends within ``4 h`` (a blend at 0).

The scaled value is ``eig`` times the width of the parameter's atlas range (its
:class:`~fowalk.model.walker_readings.OpenParameter` bounds; 1 for a blend): the change of
``|lambda|`` across that range if it were linear, which ranks the parameters in a common
unit.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fowalk.continuation.corrector import correct
from fowalk.continuation.gaits import GaitProblem, start_point
from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.stability.orbits import guess_section

__all__ = [
    "DEFAULT_STEP",
    "Sensitivity",
    "SensitivityStatus",
    "atlas_fields",
    "sensitivities",
    "sensitivity_of",
]

#: Default step, relative to the width of the parameter's atlas range (module doc).
DEFAULT_STEP = 1e-3
#: Newton tolerance of the re-solved gaits (scaled residual).
TOL = 1e-10

_ERRORS = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError, NotImplementedError)


class SensitivityStatus(enum.Enum):
    """Outcome of one sensitivity; ``value`` is the code written to JSON."""

    OK = "ok"
    NO_GAIT = "no_gait"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the record's ``message`` gives the particular reason)."""
        return _MESSAGES[self]


_MESSAGES = {
    SensitivityStatus.OK: "both estimates computed",
    SensitivityStatus.NO_GAIT: "no gait at the parameters or at a step of the stencil",
    SensitivityStatus.FAILED: "a solver or a method failed",
}


@dataclass(frozen=True)
class Sensitivity:
    """``d|lambda_dom|/dp`` of the frozen map at one gait, for one parameter (module doc).

    Attributes
    ----------
    field : str
        The parameter ``p``.
    value : float
        Its value at the gait.
    step : float
        The stencil's step ``h`` (unit of ``p``).
    stencil : str
        ``"central"``, ``"forward"`` or ``"backward"``.
    multiplier : complex
        The frozen map's dominant multiplier at the gait.
    gap : float
        ``|lambda_dom|`` minus the next modulus (a conjugate partner skipped): where it is
        near 0 the dominant multiplier changes and ``max|lambda|`` has a kink.
    eig : float
        Eigenvalue-perturbation estimate of ``d|lambda|/dp`` (1 / unit of ``p``).
    fd : float
        Finite difference of ``|lambda_dom|`` (same unit).
    error : float
        ``|fd(h) - fd(2h)| + |eig(h) - eig(2h)|``: bounds ``|eig - fd|`` and the error of
        either (module doc).
    width : float
        Width of the parameter's atlas range (nan if it has none).
    scaled : float
        ``eig * width``: change of ``|lambda|`` across the range, to first order.
    rank : int or None
        1 for the largest ``|scaled|`` among the records of one call (None if not ranked).
    frozen_reading : str
        Whose frozen map (the gait's ``fp_frozen_reading``; ``"frozen"`` for a model
        without readings).
    status : SensitivityStatus
    message : str
    """

    field: str
    value: float
    step: float
    stencil: str
    multiplier: complex
    gap: float
    eig: float
    fd: float
    error: float
    width: float
    scaled: float
    rank: int | None
    frozen_reading: str
    status: SensitivityStatus
    message: str

    @property
    def ok(self) -> bool:
        """Both estimates were computed."""
        return self.status is SensitivityStatus.OK

    def to_dict(self) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`)."""
        return {"field": self.field, "value": self.value, "step": self.step,
                "stencil": self.stencil, "multiplier": self.multiplier,
                "modulus": abs(self.multiplier), "gap": self.gap, "eig": self.eig,
                "fd": self.fd, "error": self.error, "width": self.width,
                "scaled": self.scaled, "rank": self.rank,
                "frozen_reading": self.frozen_reading, "status": self.status.value,
                "message": self.message}  # fmt: skip


# --------------------------------------------------------------------------- the maths
def _dominant(A: np.ndarray) -> tuple[complex, np.ndarray, np.ndarray, float]:
    """``(lambda, v, w, gap)``: the largest-modulus eigenvalue of ``A``, its right and left
    eigenvectors, and its modulus minus the next one (a conjugate partner skipped)."""
    lam, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    order = np.argsort(-np.abs(lam), kind="stable")
    k = int(order[0])
    mod = np.abs(lam[order])
    rest = [m for i, m in zip(order[1:], mod[1:], strict=True)
            if not np.isclose(lam[i], np.conj(lam[k]), rtol=1e-9, atol=1e-12)]  # fmt: skip
    gap = float(mod[0] - rest[0]) if rest else math.inf
    return complex(lam[k]), vr[:, k], vl[:, k], gap


def _d_modulus(lam: complex, v: np.ndarray, w: np.ndarray, dA: np.ndarray) -> float:
    """``d|lambda|`` for ``dA``: ``Re(conj(lambda) w^H dA v / (w^H v)) / |lambda|``."""
    dlam = (np.conj(w) @ dA @ v) / (np.conj(w) @ v)
    return float(np.real(np.conj(lam) * dlam) / abs(lam))


#: Second-order stencils: offsets (in steps) and weights (over the step).
_STENCILS = {
    "central": ((-1.0, 1.0), (-0.5, 0.5)),
    "forward": ((0.0, 1.0, 2.0), (-1.5, 2.0, -0.5)),
    "backward": ((0.0, -1.0, -2.0), (1.5, -2.0, 0.5)),
}


def _stencil(p0: float, h: float, lo: float, hi: float) -> str:
    """The stencil whose points at steps ``h`` and ``2 h`` stay in ``[lo, hi]``."""
    if p0 - 2 * h >= lo and p0 + 2 * h <= hi:
        return "central"
    if p0 + 4 * h <= hi:
        return "forward"
    if p0 - 4 * h >= lo:
        return "backward"
    raise ParameterError(f"step = {h!r} is too large for the range [{lo:g}, {hi:g}] at {p0:g}")


class _Fail(Exception):
    def __init__(self, status: SensitivityStatus, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


def _solve(problem, x0: np.ndarray, p: float, frozen: bool):
    """Newton at fixed ``p`` from ``x0``; ``(x, A)`` with ``A`` the frozen (or feedback)
    map Jacobian at the solution."""
    u0 = np.append(np.asarray(x0, dtype=float) / problem.scales, p / problem.param_scale)
    e_p = np.zeros(u0.size)
    e_p[-1] = 1.0
    c = correct(problem, u0, e_p, tol=TOL)
    if not c.converged:
        kind = SensitivityStatus.NO_GAIT if c.failure.kind != "failed" or c.diverged else (
            SensitivityStatus.FAILED)  # fmt: skip
        raise _Fail(kind, f"Newton at {problem.param} = {p:.10g}: {c.failure.message}")
    ev = problem.evaluate(c.x, p, jacobian=False, stability=True)
    if not ev.ok:
        raise _Fail(
            SensitivityStatus.FAILED, f"at {problem.param} = {p:.10g}: {ev.failure.message}"
        )
    A = ev.frozen_jacobian if frozen else ev.map_jacobian
    if A is None:
        raise _Fail(SensitivityStatus.FAILED, f"no {'frozen ' * frozen}map Jacobian at "
                    f"{problem.param} = {p:.10g}")  # fmt: skip
    return np.asarray(c.x, dtype=float), np.asarray(A, dtype=float)


def sensitivity_of(
    problem,
    x0: np.ndarray,
    p0: float,
    step: float,
    *,
    bounds: tuple[float, float] = (-math.inf, math.inf),
    frozen: bool = True,
    width: float = math.nan,
    frozen_reading: str = "",
) -> Sensitivity:
    """``d|lambda_dom|/dp`` of one branch problem's fixed point (module doc).

    Parameters
    ----------
    problem : BranchProblem
        A fixed-point problem in its parameter ``p`` (:class:`GaitProblem`,
        :class:`~fowalk.continuation.maps.MapProblem`), whose evaluation gives the map
        Jacobians.
    x0 : ndarray, shape (n,)
        The fixed point at ``p0`` (or a guess: it is corrected first).
    p0 : float
        The parameter's value.
    step : float
        The stencil's step ``h`` (unit of ``p``), > 0.
    bounds : (float, float)
        The parameter's valid range (the stencil stays inside).
    frozen : bool
        The frozen map's Jacobian (else the map's own).
    width : float
        Width of the parameter's atlas range (for :attr:`Sensitivity.scaled`).
    frozen_reading : str
        Recorded in the result.

    Returns
    -------
    Sensitivity
        ``rank`` None; a failure is a status with a message, never an exception.

    Raises
    ------
    ParameterError
        ``step`` not positive, or too large for ``bounds``.
    """
    if not (math.isfinite(step) and step > 0):
        raise ParameterError(f"step = {step!r} is not valid; a step > 0")
    kind = _stencil(float(p0), float(step), *bounds)
    offsets, weights = _STENCILS[kind]
    nan = math.nan

    def out(status, message, lam=complex(nan), gap=nan, eig=nan, fd=nan, err=nan):
        scaled = eig * width if math.isfinite(width) else nan
        return Sensitivity(problem.param, float(p0), float(step), kind, lam, gap, eig, fd,
                           err, float(width), scaled, None, frozen_reading, status,
                           message)  # fmt: skip

    try:
        x_base, A0 = _solve(problem, x0, float(p0), frozen)
        lam, v, w, gap = _dominant(A0)
        est = {}
        for hh in (step, 2 * step):
            dA = np.zeros_like(A0)
            dmod = 0.0
            for o, c in zip(offsets, weights, strict=True):
                A = A0 if o == 0.0 else _solve(problem, x_base, p0 + o * hh, frozen)[1]
                dA += c * A
                dmod += c * float(np.abs(np.linalg.eigvals(A)).max())
            est[hh] = (_d_modulus(lam, v, w, dA / hh), dmod / hh)
    except _Fail as f:
        return out(f.status, f.message)
    except _ERRORS as exc:
        return out(SensitivityStatus.FAILED, f"{type(exc).__name__}: {exc}")
    (eig, fd), (eig2, fd2) = est[step], est[2 * step]
    err = abs(fd - fd2) + abs(eig - eig2)
    msg = f"{kind} differences, step {step:.4g}; |eig - fd| = {abs(eig - fd):.3g}"
    # the stencil reaches 2 h: within 2 h |d|lambda|/dp| (twice, to spare) the next
    # multiplier may overtake the dominant one, where max|lambda| has a kink
    if gap < 8 * step * abs(fd):
        msg += f"; the dominant multiplier is within {gap:.3g} of the next: max|lambda| may kink"
    if err >= abs(eig):
        msg += f"; not resolved: the error bound {err:.3g} is not below |eig| (zero within it)"
    elif err > 0.1 * abs(eig):
        msg += f"; resolved only to {100 * err / abs(eig):.0f} % (the error bound over |eig|)"
    return out(SensitivityStatus.OK, msg, lam, gap, eig, fd, err)


# ----------------------------------------------------------------------- the walker
def atlas_fields(params) -> dict[str, float]:
    """The atlas's continuous parameters of ``params``'s model and their range widths:
    every ``OpenParameter`` (``hi - lo``) and every reading's blend (1), in registry order;
    empty for a model without readings."""
    mod = model_of(params).module
    out = {op.field: float(op.hi - op.lo) for op in getattr(mod, "OPEN_PARAMETERS", ())}
    for r in getattr(mod, "READINGS", ()):
        if r.blend is not None:
            out.setdefault(r.blend, 1.0)
    return out


def _field_range(params, name: str) -> tuple[float, float]:
    fields = {f.name: f for f in dataclasses.fields(type(params))}
    f = fields.get(name)
    r = None if f is None else f.metadata.get("valid")
    if r is None or "choices" in f.metadata or f.metadata.get("bool") or r.integer:
        raise ParameterError(f"fields: {name!r} is not a continuous parameter of "
                             f"{type(params).__name__}")  # fmt: skip
    eps = 1e-9 * (r.hi - r.lo if math.isfinite(r.hi - r.lo) else 1.0)
    return (r.lo + eps if r.open_lo else r.lo), (r.hi - eps if r.open_hi else r.hi)


def _onto(names_to, names_from, x_from) -> np.ndarray:
    src = dict(zip(names_from, np.asarray(x_from, dtype=float), strict=False))
    return np.array([src.get(n, 0.0) for n in names_to])


def _base(point_or_params, free: str, speed: float, param: str, engine: str):
    """``(params, section, x, names)`` of the gait to differentiate at."""
    if hasattr(point_or_params, "status") and hasattr(point_or_params, "names"):
        pt = point_or_params
        if not pt.ok:
            raise _Fail(SensitivityStatus.NO_GAIT, f"the point has no gait: {pt.message}")
        from fowalk.maps.section import Section

        prm = dataclasses.replace(pt.params(), **{pt.free: pt.free_value})
        sec = pt.section
        section = (Section.from_model(model_of(prm), sec["name"], prm, **sec.get("options", {}))
                   if sec.get("name") else None)  # fmt: skip
        return prm, section, np.asarray(pt.x, dtype=float), tuple(pt.names)
    prm = point_or_params
    try:
        section, _ = guess_section(prm, None, engine=engine)
        prob = GaitProblem(prm, param, section=section, free=free, speed=speed, engine=engine,
                           frozen=False, rechart=False, monitors=False)  # fmt: skip
        x0, _, orbit = start_point(prob)
    except RuntimeError as exc:
        raise _Fail(SensitivityStatus.NO_GAIT, str(exc)) from None
    prm = dataclasses.replace(prm, **{free: float(x0[-1])})
    return prm, orbit.section, x0, prob.names


def sensitivities(
    point_or_params,
    *,
    fields: tuple[str, ...] | None = None,
    speed: float = 1.2,
    free: str = "fp_offset_m",
    h: float | None = None,
    engine: str = "fast",
) -> tuple[Sensitivity, ...]:
    """``d|lambda_dom|/dp`` of the frozen map's dominant multiplier for each field.

    Parameters
    ----------
    point_or_params : AtlasPoint or WalkerParams
        The gait (an :class:`~fowalk.atlas.point.AtlasPoint` with a gait), or parameters
        whose gait at ``speed`` is found from the model's starts
        (:func:`~fowalk.continuation.gaits.start_point`).
    fields : tuple of str, optional
        The parameters (default: :func:`atlas_fields`).
    speed : float
        Imposed mean speed (m/s), held at every step by ``free``.
    free : str
        The field that holds the speed.
    h : float, optional
        Step relative to each field's atlas width (default :data:`DEFAULT_STEP`; a field
        without one: relative to ``max(|p|, 1e-2)``).
    engine : {"fast", "reference"}

    Returns
    -------
    tuple of Sensitivity
        In the order of ``fields``, ranked by ``|scaled|`` among those computed. A failure
        is a status and a message in its record.

    Raises
    ------
    ParameterError
        A field that is not a continuous parameter, ``free`` among the fields, a bad step.
    """
    base_params = getattr(point_or_params, "params", None)
    base_params = base_params() if callable(base_params) else point_or_params
    widths = atlas_fields(base_params)
    fields = tuple(widths) if fields is None else tuple(fields)
    if free in fields:
        raise ParameterError(f"fields: {free!r} holds the speed (free); leave it out")
    ranges = {f: _field_range(base_params, f) for f in fields}
    rel = DEFAULT_STEP if h is None else float(h)
    if not (math.isfinite(rel) and 0 < rel < 0.1):
        raise ParameterError(f"h = {h!r} is not valid; valid range (0, 0.1)")
    reading = str(getattr(base_params, "fp_frozen_reading", "frozen"))
    if not fields:
        return ()
    try:
        prm, section, xb, names = _base(point_or_params, free, speed, fields[0], engine)
        base_fail = None
    except _Fail as f:
        base_fail = f
    except _ERRORS as exc:
        base_fail = _Fail(SensitivityStatus.FAILED, f"{type(exc).__name__}: {exc}")
    out = []
    for name in fields:
        width = widths.get(name, math.nan)
        p0 = float(getattr(base_params, name))
        step = rel * (width if math.isfinite(width) else max(abs(p0), 1e-2))

        def failed(status: SensitivityStatus, message: str, name=name, p0=p0, step=step,
                   width=width) -> Sensitivity:  # fmt: skip
            nan = math.nan
            return Sensitivity(name, p0, step, "", complex(nan), nan, nan, nan, nan, width, nan,
                               None, reading, status, message)  # fmt: skip

        if base_fail is not None:
            out.append(failed(base_fail.status, base_fail.message))
            continue
        try:
            prob = GaitProblem(prm, name, section=section, free=free, speed=speed,
                               engine=engine, rechart=False, monitors=False)  # fmt: skip
            x0 = _onto(prob.names, names, xb)
            out.append(sensitivity_of(prob, x0, p0, step, bounds=ranges[name], width=width,
                                      frozen_reading=reading))  # fmt: skip
        except (ParameterError, ValueError) as exc:  # e.g. no room for the stencil
            out.append(failed(SensitivityStatus.FAILED, str(exc)))
    ranked = sorted((s for s in out if s.ok and math.isfinite(s.scaled)),
                    key=lambda s: -abs(s.scaled))  # fmt: skip
    rank = {s.field: i + 1 for i, s in enumerate(ranked)}
    return tuple(dataclasses.replace(s, rank=rank.get(s.field)) for s in out)
