"""Continuation of the periodic gaits of any model: fixed points of its return map.

:class:`GaitProblem` is the :class:`~fowalk.continuation.problem.BranchProblem` of a fixed
point of a model's return map (:func:`fowalk.maps.returnmap.stride_map` on one of its
sections, or the half-stride :func:`~fowalk.maps.returnmap.step_map` of a symmetric biped)
in one continuous parameter: ``r(x, p) = P(z(x); params(p)) - z(x)``. The unknowns ``x``
are the section coordinates without the section's first integrals (``Section.conserved``,
held at their starting value: the orbits of a conservative model form a family), plus the
field ``free`` when a mean ``speed`` is imposed (the extra row ``(v - speed) / speed``,
times the unknown's scale so that the continuation's ``|r| / scales`` is the relative
speed error). The parameter is a continuous field of the model's parameters, or the
homotopy coordinate ``s`` in ``[0, 1]`` between the parameters and a target
(``toward``).

Jacobians. ``[r_x, r_p]`` by central differences of the map on the chosen engine (steps
``step * scales``; for ``p``, ``step * max(|p|, param_scale)``), or with ``r_x`` from the
saltation product or the shooting sensitivities (:data:`JACOBIANS`). The map Jacobian
``P_z`` (all section coordinates) gives the multipliers; the frozen-feedback map's
(:func:`fowalk.stability.orbits.frozen_placement`, here on the compiled engine) is the
same orbit's Jacobian with the model's feedback frozen at its values along the orbit.
The FD error of a multiplier is the truncation error, ``O(step^2)``, plus the noise,
about ``rtol / step`` times the map's sensitivity, so the best step is the model's. Against
the saltation product (rtol 1e-11, measured): case 2 at ka_ss = 440 / 455 / 470 N m/rad
is off by 3.3e-7 / 1.5e-7 / 1.3e-6 at step 1e-6 (noise), 8.6e-8 / 1.4e-7 / 2.6e-7 at
3e-6, 3.9e-8 / 5.3e-8 / 1.4e-7 at 1e-5; the simplest walker (truncation) by 7.3e-9 at
1e-6, 6.9e-8 at 3e-6, 7.7e-7 at 1e-5; the point-foot model by 2e-8 at 3e-6. The default
3e-6 keeps all of them below 3e-7; ``step`` may be set per problem.

At each accepted point (``stability=True``) one stride is kept: its events give the
signature ``((name, leg), ...)`` whose change is a grazing, the model's optional
``orbit_monitors(params, result)`` hook gives continuous monitors (grazing and
admissibility), and the frozen values. A stroboscopic section that an event of the
orbit approaches (within 3 % of the period) is moved (:meth:`GaitProblem.rechart`) to the
middle of the longest event-free interval of the period; the multipliers of a
stroboscopic stride map do not depend on its phase (a similarity transform).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Mapping

import numpy as np

from fowalk.continuation.branch import Branch
from fowalk.continuation.problem import STANDARD_TESTS, Evaluation
from fowalk.maps.returnmap import (
    crossing_index,
    final_mode,
    mode_after,
    section_start,
    step_map,
    stride_map,
)
from fowalk.maps.section import Section, _accepts, make_section
from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.sim.api import simulate
from fowalk.sim.results import Outcome
from fowalk.stability.orbits import (
    NoFeedback,
    Orbit,
    StrideFailed,
    design_gait,
    find_orbit,
    frozen_placement,
    guess_section,
)

__all__ = ["JACOBIANS", "GaitProblem", "continue_gait", "prepare_gait", "start_point"]

#: Distance (fraction of the period) from the section time to the nearest event of the
#: orbit below which :meth:`GaitProblem.rechart` moves a stroboscopic section.
RECHART_MARGIN = 0.03
#: Samples per period of the run the model's ``orbit_monitors`` read on a stroboscopic
#: section (case 2's late-stance heel-force valley: 0.1143 BW at T/100 and T/400 alike,
#: 0.370 BW from the stride's ends and events only).
MONITOR_SAMPLES = 100


def _events(m) -> tuple | None:
    """The ``(name, leg)`` events of a kept stride (None if not kept)."""
    res = getattr(m, "result", None)
    return None if res is None else tuple((e.name, int(e.leg)) for e in res.events)


def _fd_pz(problem: GaitProblem, z: np.ndarray, params, section: Section) -> np.ndarray:
    return problem._fd_columns(z, params, section, range(section.dim))[0]


def _saltation_pz(problem: GaitProblem, z: np.ndarray, params, section: Section) -> np.ndarray:
    from fowalk.stability.saltation import saltation_jacobian

    return problem._chain(z, params, section,
                          lambda zz: saltation_jacobian(zz, params, section)[0])  # fmt: skip


def _shooting_pz(problem: GaitProblem, z: np.ndarray, params, section: Section) -> np.ndarray:
    from fowalk.stability.shooting import shooting_jacobian

    return problem._chain(z, params, section, lambda zz: shooting_jacobian(zz, params, section))


#: Methods of the map Jacobian ``P_z`` (shape ``(dim, dim)``, all section coordinates):
#: ``(problem, z, params, section) -> ndarray``. ``"fd"``: central differences on the
#: problem's engine; ``"saltation"``: :func:`fowalk.stability.saltation.saltation_jacobian`;
#: ``"shooting"``: :func:`fowalk.stability.shooting.shooting_jacobian` (both per stride,
#: chained over the strides of an iterated map).
JACOBIANS: dict[str, Callable[..., np.ndarray]] = {
    "fd": _fd_pz,
    "saltation": _saltation_pz,
    "shooting": _shooting_pz,
}

_FAIL_KIND = {Outcome.FELL: "fell"}


def _field(params, name: str, what: str) -> dataclasses.Field:
    """The continuous float field ``name`` of ``params`` (else :class:`ParameterError`)."""
    fields = {f.name: f for f in dataclasses.fields(type(params))}
    if name not in fields:
        raise ParameterError(f"{what} = {name!r} is not a parameter of {type(params).__name__}; "
                             f"valid: {', '.join(fields)}")  # fmt: skip
    f = fields[name]
    if not _continuous(f):
        md = f.metadata
        kind = ("a choice of " + " | ".join(md["choices"]) if "choices" in md
                else "a flag" if md.get("bool")
                else "an integer" if "valid" in md else "not a number")  # fmt: skip
        cont = [n for n, g in fields.items() if _continuous(g)]
        raise ParameterError(f"{what} = {name!r} is {kind}, not a continuous parameter; "
                             f"continuous ones: {', '.join(cont)}")  # fmt: skip
    return f


def _continuous(f: dataclasses.Field) -> bool:
    md, r = f.metadata, f.metadata.get("valid")
    return not ("choices" in md or md.get("bool") or r is None or r.integer)


def _bounds(f: dataclasses.Field) -> tuple[float, float]:
    """The closed interval of valid values of a continuous field (open ends moved in by a
    relative 1e-9 of the width)."""
    r = f.metadata["valid"]
    lo, hi = float(r.lo), float(r.hi)
    eps = 1e-9 * (hi - lo if math.isfinite(hi - lo) else max(abs(lo), 1.0))
    return (lo + eps if r.open_lo else lo), (hi - eps if r.open_hi else hi)


class GaitProblem:
    """The fixed point of a model's return map continued in one parameter (module doc).

    Parameters
    ----------
    params : ModelParams
        The parameters (of any model of :mod:`fowalk.model.interface`).
    param : str or None
        The continuation parameter: a continuous float field of ``params``, or ``"s"`` /
        None with ``toward``.
    section : Section or str, optional
        The section (default: the model's first valid one, :func:`make_section`).
    map : {"stride", "step"}
        The return map: one crossing of the section, or the step map of a symmetric biped
        (a stroboscopic section; on an event section the crossing is already what the
        model declares: the simplest walker's ``heel_strike`` section is its step map).
    free : str, optional
        A float field freed as an unknown, with ``speed``.
    speed : float, optional
        Mean speed (m/s) imposed on the gait (needs ``free``).
    toward : Mapping of str to float, optional
        Target values; the parameter is then the homotopy coordinate ``s`` in [0, 1].
    jacobian : {"fd", "saltation", "shooting"}
        Method of ``P_z`` (:data:`JACOBIANS`); ``P_p`` (and ``free``) by central
        differences.
    frozen : bool
        Compute the frozen-feedback map's Jacobian (models that declare ``freeze``).
    engine : {"fast", "reference"}
        Engine of the map.
    rtol : float
        Integrator tolerance of the strides.
    step : float
        Relative finite-difference step (module doc: its truncation and noise errors).
    rechart : bool
        Move a stroboscopic section away from the events of the orbit (:meth:`rechart`).
    monitors : bool
        Evaluate the model's ``orbit_monitors`` hook at accepted points.

    Attributes
    ----------
    names : tuple of str
        The unknowns: section coordinates (conserved ones left out), then ``free``.
    scales : ndarray, shape (n,)
        The section's scales, then ``max(|free|, 0.01)``.
    param : str
        The continuation parameter (``"s"`` for a homotopy).
    param_scale : float
        ``|value|`` of the parameter (1 % of its range at 0; 1 for ``s``).
    tests : tuple of str
        The standard tests; ``frozen_boundary`` only with a frozen map.
    monitor_types : dict of str to str
        Each monitor's special-point type, filled as the model's hook names them.
    held : dict of str to float
        The conserved coordinates' values (:func:`start_point` sets them).
    section : Section
        The section at the base parameters.
    strides : int
        Map applications per return (:meth:`iterated`).

    Raises
    ------
    ParameterError
        ``param``, ``free`` or a ``toward`` field is not a continuous parameter, a value is
        out of its range, an option is not valid, or a map the section or model does not
        have.
    """

    def __init__(
        self,
        params,
        param: str | None,
        *,
        section: Section | str | None = None,
        map: str = "stride",  # noqa: A002 - the option's name in the CLI and docs
        free: str | None = None,
        speed: float | None = None,
        toward: Mapping[str, float] | None = None,
        jacobian: str = "fd",
        frozen: bool = True,
        engine: str = "fast",
        rtol: float = 1e-11,
        step: float = 3e-6,
        rechart: bool = True,
        monitors: bool = True,
    ) -> None:
        self.model = model_of(params)
        if jacobian not in JACOBIANS:
            raise ParameterError(f"jacobian = {jacobian!r} is not valid; valid: "
                                 f"{', '.join(JACOBIANS)}")  # fmt: skip
        if map not in ("stride", "step"):
            raise ParameterError(f"map = {map!r} is not valid; valid: stride, step")
        self.base = params
        self.toward = dict(toward or {})
        if self.toward:
            if param not in (None, "s"):
                raise ParameterError(f"param = {param!r}: with toward the parameter is the "
                                     "homotopy coordinate 's'")  # fmt: skip
            for k, v in self.toward.items():
                _field(params, k, "toward")
                dataclasses.replace(params, **{k: v})  # validates the target value
            self.param, self._range = "s", (0.0, 1.0)
            self.param_scale = 1.0
        else:
            if param is None:
                raise ParameterError("param = None: name a continuous parameter (or give toward)")
            f = _field(params, param, "param")
            self.param, self._range = param, _bounds(f)
            v = float(getattr(params, param))
            self.param_scale = abs(v) if v != 0.0 else 0.01 * (self._range[1] - self._range[0])
        if (free is None) != (speed is None):
            raise ParameterError("free and speed go together: give both or neither")
        if free is not None:
            _field(params, free, "free")
            if free == self.param or free in self.toward:
                raise ParameterError(f"free = {free!r} is also the continuation parameter")
            if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
                raise ParameterError(f"speed = {speed!r} is not valid; a speed > 0 m/s")
        self.free, self.speed = free, None if speed is None else float(speed)
        if jacobian != "fd" and (map == "step" or free is not None):
            raise ParameterError(f"jacobian = {jacobian!r} covers the stride map at fixed "
                                 "parameters; use jacobian = 'fd' with map = 'step' or a "
                                 "speed condition")  # fmt: skip
        if isinstance(section, Section):
            self._sec_name, self._sec_opts = section.name, dict(section.options)
        else:
            sec = make_section(params, section)
            self._sec_name, self._sec_opts = sec.name, dict(sec.options)
        self.section = self._section(params)
        if map == "step" and (not self.section.stroboscopic or
                              getattr(self.model.module, "mirror", None) is None):  # fmt: skip
            raise ParameterError(
                f"map = 'step' needs a stroboscopic section and a model that declares "
                f"mirror(y): section {self.section.name!r} of model {self.model.name!r} "
                "(an event section's crossing is already the model's step or stride)"
            )
        self.map, self.jacobian, self.engine = map, jacobian, engine
        self.rtol, self.step = rtol, step
        self.strides = 1
        self.do_rechart, self.do_monitors = rechart, monitors
        self.has_frozen = bool(frozen) and getattr(self.model.module, "freeze", None) is not None
        self.tests = tuple(t for t in STANDARD_TESTS
                           if self.has_frozen or t != "frozen_boundary")  # fmt: skip
        self.monitor_types: dict[str, str] = {}
        v = float(getattr(params, free)) if free is not None else 0.0
        self._coordinates(abs(v) if abs(v) > 0.01 else 0.01)
        self._kept: tuple | None = None

    def _coordinates(self, free_scale: float) -> None:
        """The unknowns' names, scales and columns of the section (and ``free``)."""
        sec = self.section
        self._cols = [k for k, n in enumerate(sec.names) if n not in sec.conserved]
        guess = sec.guess() if sec.conserved else None
        self.held = {n: (float(guess[k]) if guess is not None else math.nan)
                     for k, n in enumerate(sec.names) if n in sec.conserved}  # fmt: skip
        names = [sec.names[k] for k in self._cols]
        scales = list(sec.scales[self._cols])
        if self.free is not None:
            names.append(self.free)
            scales.append(free_scale)
        self.names = tuple(names)
        self.scales = np.asarray(scales, dtype=float)

    # -- parameters ----------------------------------------------------------------
    @property
    def p_range(self) -> tuple[float, float]:
        """The valid interval of the continuation parameter."""
        return self._range

    def params_at(self, p: float, x: np.ndarray | None = None):
        """The parameters at ``p`` (and the ``free`` value of ``x``).

        Raises
        ------
        ParameterError
            ``p`` (or the value) out of range.
        """
        if self.toward:
            if not 0.0 <= p <= 1.0:
                raise ParameterError(f"s = {p!r} is out of range; valid range [0, 1]")
            vals = {k: float(getattr(self.base, k)) + p * (v - float(getattr(self.base, k)))
                    for k, v in self.toward.items()}  # fmt: skip
        else:
            vals = {self.param: float(p)}
        if self.free is not None and x is not None:
            vals[self.free] = float(x[-1])
        return dataclasses.replace(self.base, **vals)

    def value(self, name: str) -> float:
        """The value of parameter ``name`` in the base parameters."""
        return float(getattr(self.base, name))

    def at(self, **values: float) -> GaitProblem:
        """The same problem with other base parameters (validated: ParameterError)."""
        for k in values:
            _field(self.base, k, "parameter")
            if k == self.param or k in self.toward:
                raise ParameterError(f"{k!r} is the continuation parameter of this problem")
        new = self._copy(base=dataclasses.replace(self.base, **values))
        new.section = new._section(new.base)
        return new

    def iterated(self, k: int) -> GaitProblem:
        """The ``k``-times iterated map's problem (period-``k`` orbits)."""
        if int(k) < 1:
            raise ValueError(f"k = {k!r}; expected an integer >= 1")
        return self._copy(strides=self.strides * int(k))

    def _copy(self, **attrs) -> GaitProblem:
        new = copy.copy(self)
        new.__dict__.update(attrs, monitor_types=dict(self.monitor_types), _kept=None)
        return new

    def _section(self, params) -> Section:
        sec = Section.from_model(self.model, self._sec_name, params, **self._sec_opts)
        # A path into a reading that reads more of the state (the walker's
        # ankle_neutral_blend > 0 reads the stance leg's touchdown angle) needs those slots
        # on the section over the whole path, or the lift would set them to zero: build it
        # at the end of the path where it has more coordinates. At the start the extra
        # ones are not read (multipliers 0) and the fixed point is the same.
        try:
            if self.toward:
                end = dataclasses.replace(params, **self.toward)
            else:
                hi = self._range[1]
                end = dataclasses.replace(params, **{self.param: hi}) if math.isfinite(hi) else None
        except ValueError:  # the end of the range is not valid with the other fields
            end = None
        if end is not None:
            wide = Section.from_model(self.model, self._sec_name, end, **self._sec_opts)
            if set(sec.names) < set(wide.names):
                return wide
        return sec

    # -- coordinates ---------------------------------------------------------------
    def z_of(self, x: np.ndarray) -> np.ndarray:
        """Section coordinates, shape ``(dim,)``, of the unknowns ``x`` (held ones set)."""
        sec = self.section
        z = np.empty(sec.dim)
        z[self._cols] = np.asarray(x, dtype=float)[: len(self._cols)]
        for k, n in enumerate(sec.names):
            if n in self.held:
                z[k] = self.held[n]
        return z

    def x_of(self, z: np.ndarray, params=None) -> np.ndarray:
        """The unknowns of section state ``z`` (and the ``free`` value of ``params``)."""
        x = np.asarray(z, dtype=float)[self._cols]
        if self.free is not None:
            x = np.append(x, float(getattr(params or self.base, self.free)))
        return x

    # -- the map -------------------------------------------------------------------
    def _apply(self, z, params, section, keep=False):
        if self.map == "step":
            m = None
            for _ in range(self.strides):
                m = step_map(z, params, section, engine=self.engine, rtol=self.rtol)
                if not m.ok:
                    return m
                z = m.z
            return m
        return stride_map(z, params, section, strides=self.strides, engine=self.engine,
                          rtol=self.rtol, keep=keep)  # fmt: skip

    @staticmethod
    def _failure_kind(m) -> str:
        return "undefined" if m.status is Outcome.OK else _FAIL_KIND.get(m.status, "failed")

    def _rows(self, z, m) -> np.ndarray:
        r = (m.z - z)[self._cols]
        if self.speed is not None:
            r = np.append(r, (m.speed_mps - self.speed) / self.speed * self.scales[-1])
        return r

    def _fd_columns(self, z, params, section, cols, rows=False, centre=None):
        """Central differences of the map along section coordinates ``cols``: ``P_z``
        columns (shape ``(dim, len(cols))``) and, with ``rows``, the residual's.
        ``centre``: the kept stride from ``z`` with these parameters, if the caller has it."""
        out = np.empty((section.dim, len(cols)))
        res = []
        h0 = self.step * section.scales
        # Stroboscopic strides are kept to compare their events with the centre's: a
        # perturbed stride with other events (a grazed guard that fires inside the stride,
        # whose end stays in the section's mode) is on the other side of a grazing, where
        # the map has another derivative (or a jump): then the difference is one-sided.
        keep = self.map == "stride" and section.stroboscopic and self.strides == 1
        if keep:
            has = centre is not None and centre.result is not None
            m0 = centre if has else self._apply(z, params, section, keep=True)
        else:
            m0 = None
        sig0 = _events(m0)
        for c, j in enumerate(cols):
            e = np.zeros(section.dim)
            e[j] = h0[j]
            mp = self._apply(z + e, params, section, keep=keep)
            mm = self._apply(z - e, params, section, keep=keep)
            bad = [m for m in (mp, mm) if not m.ok]
            if keep and m0.ok and not bad:
                bad = [m for m in (mp, mm) if _events(m) != sig0]
                bad = bad if len(bad) == 1 else []
                if bad:
                    bad = [dataclasses.replace(bad[0], on_section=False)]
                    mp, mm = (bad[0], mm) if _events(mp) != sig0 else (mp, bad[0])
            if bad and len(bad) == 1 and bad[0].status is Outcome.OK:
                # Within a step of a grazing the stride perturbed towards it may end in
                # another mode (the grazed event fires): then the derivative is the one-sided
                # one of the side still in this chart, O(step) instead of O(step^2).
                m0 = self._apply(z, params, section) if m0 is None else m0
                if m0.ok:
                    if bad[0] is mp:  # a backward difference
                        (zh, mh), (zl, ml) = (z, m0), (z - e, mm)
                    else:
                        (zh, mh), (zl, ml) = (z + e, mp), (z, m0)
                    out[:, c] = (mh.z - ml.z) / h0[j]
                    if rows:
                        res.append((self._rows(zh, mh) - self._rows(zl, ml)) / h0[j])
                    continue
            for m in bad:
                raise StrideFailed(f"{self._failure_kind(m)}: a stride differentiating "
                                   f"along {section.names[j]} failed: {m.message}")  # fmt: skip
            out[:, c] = (mp.z - mm.z) / (2.0 * h0[j])
            if rows:
                res.append((self._rows(z + e, mp) - self._rows(z - e, mm)) / (2.0 * h0[j]))
        return out, (np.array(res).T if rows else None)

    def _chain(self, z, params, section, one: Callable) -> np.ndarray:
        """The Jacobian of ``strides`` applications from the per-stride ``one(z)``."""
        J = np.eye(section.dim)
        for i in range(self.strides):
            J = one(z) @ J
            if i + 1 < self.strides:
                m = stride_map(z, params, section, engine=self.engine, rtol=self.rtol)
                if not m.ok:
                    raise StrideFailed(f"{self._failure_kind(m)}: {m.message}")
                z = m.z
        return J

    def _param_column(self, x, p, z, section) -> np.ndarray:
        """``dr/dp`` by central differences (one-sided at the ends of the range)."""
        h = self.step * max(abs(p), self.param_scale)
        lo, hi = self._range
        a, b = max(p - h, lo), min(p + h, hi)
        try:
            ra = self._residual_at(x, a, z)
        except StrideFailed as exc:  # one-sided within a step of a grazing (_fd_columns)
            if not str(exc).startswith("undefined"):
                raise
            a, ra = p, self._residual_at(x, p, z)
        try:
            rb = self._residual_at(x, b, z)
        except StrideFailed as exc:
            if a == p or not str(exc).startswith("undefined"):
                raise
            b, rb = p, self._residual_at(x, p, z)
        return (rb - ra) / (b - a)

    def _residual_at(self, x, p, z) -> np.ndarray:
        prm = self.params_at(p, x)
        try:
            sec = self._section(prm)
        except ValueError as exc:
            raise StrideFailed(f"undefined: {exc}") from None
        m = self._apply(z, prm, sec)
        if not m.ok:
            raise StrideFailed(f"{self._failure_kind(m)}: a stride differentiating along "
                               f"{self.param} failed: {m.message}")  # fmt: skip
        return self._rows(z, m)

    def evaluate(
        self, x: np.ndarray, p: float, *, jacobian: bool = True, stability: bool = True
    ) -> Evaluation:
        """Residual, Jacobian ``(n, n + 1)``, map Jacobians, outputs, monitors and
        signature at ``(x, p)`` (:class:`~fowalk.continuation.problem.Evaluation`; a stride
        that falls, a map that is undefined or a method that fails is its ``failure``)."""
        n = len(self.names)
        x = np.asarray(x, dtype=float)
        try:
            prm = self.params_at(p, x)
        except ParameterError as exc:
            return Evaluation.failed(n, "undefined", str(exc))
        try:
            sec = self._section(prm)
        except ValueError as exc:  # the section is not valid there: the map is undefined
            return Evaluation.failed(n, "undefined", str(exc))
        z = self.z_of(x)
        m = self._apply(z, prm, sec, keep=stability)
        if not m.ok:
            return Evaluation.failed(n, self._failure_kind(m), m.message)
        r = self._rows(z, m)
        outputs = {"speed_mps": float(m.speed_mps), "period_s": float(m.return_time)}
        if self.free is not None:
            outputs[self.free] = float(x[-1])
        J = A = Af = None
        monitors: dict = {}
        signature: tuple = ()
        try:
            if jacobian or stability:
                J, A = self._jacobians(x, p, z, prm, sec, jacobian, stability, m)
            if stability:
                Af = self._frozen(z, prm, sec)
                signature, monitors = self._kept_info(x, p, z, prm, sec, m)
        except StrideFailed as exc:
            kind, _, msg = str(exc).partition(": ")
            if kind not in ("fell", "undefined"):
                kind, msg = "failed", str(exc)
            return Evaluation.failed(n, kind, msg)
        except (NotImplementedError, RuntimeError, ValueError) as exc:  # a Jacobian method
            return Evaluation.failed(n, "failed", f"{self.jacobian}: {exc}")
        return Evaluation(r, J, A, Af, outputs, monitors, signature)

    def _jacobians(self, x, p, z, prm, sec, jacobian, stability, m):
        """``[r_x, r_p]`` (or None) and ``P_z`` (all coordinates; or None); ``m`` is the
        stride from ``z`` that :meth:`evaluate` ran (its centre, not run again)."""
        n = len(self.names)
        A = None
        if self.jacobian == "fd":
            Pz, Rz = self._fd_columns(z, prm, sec, self._cols, rows=True, centre=m)
            if stability:
                A = np.empty((sec.dim, sec.dim))
                A[:, self._cols] = Pz
                rest = [k for k in range(sec.dim) if k not in self._cols]
                if rest:
                    A[:, rest] = self._fd_columns(z, prm, sec, rest, centre=m)[0]
        else:
            A = JACOBIANS[self.jacobian](self, z, prm, sec)
            Rz = A[np.ix_(self._cols, self._cols)] - np.eye(len(self._cols))
        if not jacobian:
            return None, A
        J = np.empty((n, n + 1))
        J[:, : len(self._cols)] = Rz
        if self.free is not None:
            hf = self.step * self.scales[-1]
            xp, xm = x.copy(), x.copy()
            xp[-1] += hf
            xm[-1] -= hf
            J[:, n - 1] = (self._residual_at(xp, p, z) - self._residual_at(xm, p, z)) / (2 * hf)
        J[:, n] = self._param_column(x, p, z, sec)
        return J, (A if stability else None)

    def _frozen(self, z, prm, sec) -> np.ndarray | None:
        """The frozen-feedback map's Jacobian at the orbit (None without feedback)."""
        if not self.has_frozen:
            return None
        orbit = Orbit(z, sec, prm, True, 0.0, 0, math.nan, "continuation point")
        try:
            pf, _ = frozen_placement(orbit, rtol=self.rtol, events_from=self.engine)
        except NoFeedback:
            return None
        return self._fd_columns(z, pf, self._section(pf), range(sec.dim))[0]

    def _kept_info(self, x, p, z, prm, sec, m) -> tuple[tuple, dict]:
        """Signature and monitors of the kept stride (kept for :meth:`rechart`).

        The monitors read a period sampled at ``T / MONITOR_SAMPLES`` on a stroboscopic
        section (the kept stride has only its ends and events, too coarse for the minimum
        of a contact force inside a phase), the kept return on an event section.
        """
        res = m.result
        events = list(getattr(res, "events", ()) or ())
        if not sec.stroboscopic and self.strides > 1:
            # an event map keeps its last return only: the period's events, return by return
            events, zi = [], z
            for _ in range(self.strides):
                mi = stride_map(zi, prm, sec, engine=self.engine, rtol=self.rtol, keep=True)
                events += list(getattr(mi.result, "events", ()) or ())
                zi = mi.z
        signature = tuple((e.name, int(e.leg)) for e in events)
        self._kept = (np.array(x, dtype=float), float(p), res)
        hook = getattr(self.model.module, "orbit_monitors", None)
        if not (self.do_monitors and hook is not None and res is not None):
            return signature, {}
        if sec.stroboscopic:
            T = sec.period * self.strides
            t0, y0 = section_start(z, prm, sec)
            dt = T / MONITOR_SAMPLES
            res = simulate(prm, y0, int(sec.mode), engine=self.engine, t0=t0, duration=T,
                           rtol=self.rtol, atol=self.rtol, sample_dt=dt)  # fmt: skip
        out = {}
        for name, (kind, value) in dict(hook(prm, res)).items():
            self.monitor_types[name] = kind
            out[name] = float(value)
        return signature, out

    # -- a new chart ---------------------------------------------------------------
    def rechart(self, x: np.ndarray, p: float, evaluation: Evaluation):
        """A stroboscopic section away from the orbit's events, or None (module doc).

        If the nearest event of the period is within :data:`RECHART_MARGIN` of the period
        of the section time, the section moves to the middle of the longest event-free
        interval (in the mode the orbit is in there, where the section's factory takes a
        ``mode``; else the longest interval in the section's own mode), with ``x``
        projected from the orbit there.

        Returns
        -------
        tuple of (GaitProblem, ndarray) or None
        """
        sec = self.section
        if not (self.do_rechart and sec.stroboscopic and self.map == "stride"):
            return None
        factory = self.model.sections.get(self._sec_name)
        if not (callable(factory) and _accepts(factory, "phase")):
            return None
        prm = self.params_at(p, x)
        sec = self._section(prm)
        res = None
        if self._kept is not None and self._kept[1] == p and np.array_equal(self._kept[0], x):
            res = self._kept[2]
        if res is None or not hasattr(res, "events"):
            res = self._apply(self.z_of(x), prm, sec, keep=True).result
        if res is None:
            return None
        T = sec.period * self.strides
        t0 = sec.time(crossing_index(prm))
        te = np.array([e.t - t0 for e in res.events])
        if te.size == 0:
            return None
        d = np.minimum(te % T, T - te % T)
        if d.min() >= RECHART_MARGIN * sec.period:
            return None
        takes_mode = _accepts(factory, "mode")
        bounds = np.concatenate([[0.0], np.sort(te), [T]])
        order = sorted(res.events, key=lambda e: e.t)
        modes = [sec.mode] + [mode_after(self.model, e) for e in order]
        # the intervals wrap: the last and first form one interval in the section's mode
        gaps = np.diff(bounds)
        gaps[0] += gaps[-1]
        gaps, modes = gaps[:-1], modes[:-1]
        ok = [k for k in range(len(gaps)) if takes_mode or modes[k] == sec.mode]
        k = max(ok, key=lambda i: gaps[i])
        mid = bounds[k] + 0.5 * gaps[k] if k > 0 else (bounds[-2] + 0.5 * gaps[0]) - T
        mid %= T
        out = self._strobe_chart(x, prm, sec, float(mid), modes[k] if takes_mode else None)
        return out if isinstance(out, tuple) else None

    def _strobe_chart(self, x, prm, sec, mid: float, mode: int | None):
        """The strobe section ``mid`` seconds after this section's time (in ``mode`` if
        given) and ``x`` projected onto it; or a sentence saying why not."""
        phase = (sec.phase + mid / sec.period) % 1.0
        opts = dict(self._sec_opts, phase=float(phase))
        if mode is not None:
            opts["mode"] = int(mode)
        y0 = sec.to_state(self.z_of(x))
        t0 = sec.time(crossing_index(prm))
        if mid > 0.0:
            r = simulate(prm, y0, int(sec.mode), engine=self.engine, t0=t0, duration=mid,
                         rtol=self.rtol, atol=self.rtol, sample_dt=mid)  # fmt: skip
            if not r.ok:
                return f"the run to phase {phase:.4g} failed: {r.message}"
            y, t, m_end = r.y_final, float(r.t[-1]), final_mode(self.model, r)
        else:
            y, t, m_end = y0, t0, int(sec.mode)
        new = self._copy(_sec_opts=opts)
        try:
            new.section = new._section(self.base)
            nsec = new._section(prm)
        except (ValueError, TypeError) as exc:
            return f"no section at phase {phase:.4g}: {exc}"
        new._coordinates(float(self.scales[-1]))  # another mode: maybe other coordinates
        if m_end != nsec.mode:
            return f"the orbit is in mode {m_end} at phase {phase:.4g}, not {int(nsec.mode)}"
        return new, new.x_of(nsec.from_state(y, t), prm)

    def charts(self, x: np.ndarray, p: float, *, past=None) -> list:
        """Other charts of the orbit at ``(x, p)``: where this section's map ends.

        The strobe sections at the middle of each event-free interval of the orbit's period,
        in the mode the orbit is in there, and, with ``past = (x_past, p_past)`` (a point
        just beyond the edge, whose stride ends in another mode), the section at this
        section's phase in the mode that stride ended in, from its end state. The engine
        (:func:`~fowalk.continuation.arclength.continue_branch`) tries them in this order
        when the branch reaches such an edge.

        Parameters
        ----------
        x : ndarray, shape (n,)
        p : float
        past : (ndarray, float), optional

        Returns
        -------
        list of (GaitProblem, ndarray, float, str)
            ``(problem, x_new, p, label)`` for each chart that could be built.
        """
        sec = self.section
        factory = self.model.sections.get(self._sec_name)
        if not (sec.stroboscopic and self.map == "stride" and callable(factory)
                and _accepts(factory, "phase") and _accepts(factory, "mode")):  # fmt: skip
            return []
        prm = self.params_at(p, x)
        sec = self._section(prm)
        m = self._apply(self.z_of(x), prm, sec, keep=True)
        if not m.ok or m.result is None:
            return []
        T = sec.period * self.strides
        t0 = sec.time(crossing_index(prm))
        order = sorted(m.result.events, key=lambda e: e.t)
        bounds = np.array([0.0, *[e.t - t0 for e in order], T])
        modes = [int(sec.mode)] + [mode_after(self.model, e) for e in order]
        out = []
        for k in range(len(bounds) - 1):
            mid = 0.5 * (bounds[k] + bounds[k + 1])
            c = self._strobe_chart(x, prm, sec, float(mid), modes[k])
            if isinstance(c, tuple):
                phase = c[0].section.phase
                out.append((*c, p, f"strobe phase {phase:.4g} in mode {modes[k]}"))
        if past is not None:
            c = self._past_chart(np.asarray(past[0], dtype=float), float(past[1]))
            if c is not None:
                out.append(c)
        return out

    def _past_chart(self, x, p):
        """The section at this phase in the mode the stride from ``(x, p)`` ends in."""
        prm = self.params_at(p, x)
        sec = self._section(prm)
        m = stride_map(self.z_of(x), prm, sec, strides=self.strides, engine=self.engine,
                       rtol=self.rtol, keep=True)  # fmt: skip
        if m.status is not Outcome.OK or m.on_section or m.result is None:
            return None
        mode = final_mode(self.model, m.result)
        new = self._copy(_sec_opts=dict(self._sec_opts, phase=float(sec.phase), mode=mode))
        try:
            new.section = new._section(self.base)
            nsec = new._section(prm)
            z = nsec.from_state(m.result.y_final, float(m.result.t[-1]))
        except (ValueError, TypeError):
            return None
        new._coordinates(float(self.scales[-1]))
        label = (
            f"strobe phase {sec.phase:.4g} in mode {mode} (where the stride past the edge ended)"
        )
        return new, new.x_of(z, prm), p, label

    @property
    def info(self) -> dict:
        """What is continued, JSON-able (the engine stores it in ``Branch.info``)."""
        return {
            "model": self.model.name, "section": self._sec_name,
            "section_options": dict(self._sec_opts), "map": self.map, "strides": self.strides,
            "param": self.param, "toward": dict(self.toward), "free": self.free,
            "speed": self.speed, "jacobian": self.jacobian, "engine": self.engine,
            "rtol": self.rtol, "step": self.step, "held": dict(self.held),
            "frozen": self.has_frozen, "monitor_types": dict(self.monitor_types),
        }  # fmt: skip


def start_point(
    problem: GaitProblem, z0: np.ndarray | None = None, *, start: str = "auto"
) -> tuple[np.ndarray, float, Orbit]:
    """The orbit at the start of ``problem``: ``(x0, p0, orbit)``.

    :func:`fowalk.stability.orbits.find_orbit` on the problem's section (from ``z0`` or the
    model's starts), or :func:`~fowalk.stability.orbits.design_gait` with the problem's
    ``free`` field and ``speed``. The held (conserved) coordinates take the orbit's values.

    Raises
    ------
    RuntimeError
        No orbit (the reason).
    """
    p0 = 0.0 if problem.toward else float(getattr(problem.base, problem.param))
    prm = problem.params_at(p0)
    sec = problem._section(prm)
    try:
        if problem.free is not None:
            orbit, _ = design_gait(prm, problem.free, problem.speed, sec, z0, step=problem.step,
                                   engine=problem.engine, rtol=problem.rtol)  # fmt: skip
        else:
            orbit = find_orbit(prm, sec, z0, engine=problem.engine, rtol=problem.rtol,
                               start=start)  # fmt: skip
    except (StrideFailed, ValueError) as exc:
        raise RuntimeError(f"no start orbit: {exc}") from None
    if not orbit.converged:
        raise RuntimeError(f"no start orbit: {orbit.message}")
    for k, n in enumerate(sec.names):
        if n in problem.held:
            problem.held[n] = float(orbit.z[k])
    x0 = problem.x_of(orbit.z, orbit.params)
    if problem.do_monitors and getattr(problem.model.module, "orbit_monitors", None):
        problem.evaluate(x0, p0, jacobian=False)  # declares the monitors' types
    return x0, p0, orbit


def prepare_gait(
    params,
    param: str | None,
    p_to: float,
    *,
    p_from: float | None = None,
    fp: str = "both",
    free: str | None = None,
    speed: float | None = None,
    toward: Mapping[str, float] | None = None,
    section: Section | str | None = None,
    map: str = "stride",  # noqa: A002 - the option's name in the CLI and docs
    jacobian: str = "fd",
    z0: np.ndarray | None = None,
    **options,
) -> tuple[GaitProblem, np.ndarray, float, Orbit]:
    """The problem of :func:`continue_gait` and its start, without continuing.

    Validates the parameter and the interval, guesses the section (rebuilt for the mode
    the walk crosses it in), finds the start orbit (:func:`start_point`) and, for
    ``fp="off"``, makes the frozen map the map.

    Parameters
    ----------
    params : ModelParams
    param : str or None
        A continuous field (or ``"s"`` / None with ``toward``, then ``p_to`` in [0, 1]).
    p_to : float
        The other end of the interval (inside the field's range).
    p_from : float, optional
        The start (default: the value in ``params``; 0 with ``toward``).
    fp : {"both", "on", "off"}
        ``"both"``: multipliers of the map with feedback (tested for fold, flip and
        Neimark-Sacker) and of the frozen map (its boundary); ``"on"``: the feedback map's
        only; ``"off"``: the frozen map IS the map (feedback frozen at the start orbit's
        values, :func:`fowalk.stability.orbits.frozen_placement`). A model without feedback
        records one set whatever ``fp`` is.
    free, speed, toward, section, map, jacobian
        As for :class:`GaitProblem`.
    z0 : ndarray, optional
        Initial guess of the start orbit on the section.
    **options
        :class:`GaitProblem` options: ``engine``, ``rtol``, ``step``, ``rechart``,
        ``monitors``.

    Returns
    -------
    problem : GaitProblem
    x0 : ndarray, shape (n,)
        The start point's unknowns.
    p0 : float
        The start value of the parameter (``p_to`` is the other end of the interval).
    orbit : Orbit
        The start orbit (with feedback).

    Raises
    ------
    ParameterError
        A bad parameter, value, interval or option.
    RuntimeError
        No orbit at the start.
    """
    if fp not in ("both", "on", "off"):
        raise ParameterError(f"fp = {fp!r} is not valid; valid: both, on, off")
    bad = set(options) - {"engine", "rtol", "step", "rechart", "monitors"}
    if bad:
        raise ParameterError(f"options {sorted(bad)} are not valid; valid: engine, rtol, "
                             "step, rechart, monitors")  # fmt: skip
    if p_from is not None and not toward:
        _field(params, param, "param")
        params = dataclasses.replace(params, **{param: float(p_from)})
    if (section is None or isinstance(section, str)) and z0 is None:
        try:
            section, _ = guess_section(params, section, engine=options.get("engine", "fast"))
        except RuntimeError as exc:
            raise RuntimeError(f"no start orbit: {exc}") from None
    kw = dict(map=map, free=free, speed=speed, toward=toward, jacobian=jacobian, **options)
    prob = GaitProblem(params, param, section=section, frozen=fp == "both", **kw)
    p0 = 0.0 if prob.toward else float(getattr(params, prob.param))
    lo, hi = prob.p_range
    if not (lo <= p_to <= hi) or p_to == p0:
        what = "s" if prob.toward else prob.param
        raise ParameterError(f"p_to = {p_to!r} is not valid for {what}: the interval must be "
                             f"non-empty, inside [{lo:g}, {hi:g}] and start at {p0:g}")  # fmt: skip
    x0, p0, orbit = start_point(prob, z0)
    if fp == "off" and getattr(prob.model.module, "freeze", None) is not None:
        frozen_params, _ = frozen_placement(orbit, rtol=prob.rtol, events_from=prob.engine)
        held = dict(prob.held)
        prob = GaitProblem(frozen_params, param, section=orbit.section, frozen=False, **kw)
        prob.held.update(held)
        x0 = prob.x_of(orbit.z, frozen_params)
    return prob, x0, p0, orbit


def continue_gait(
    params,
    param: str | None,
    p_to: float,
    *,
    p_from: float | None = None,
    fp: str = "both",
    free: str | None = None,
    speed: float | None = None,
    toward: Mapping[str, float] | None = None,
    section: Section | str | None = None,
    map: str = "stride",  # noqa: A002 - the option's name in the CLI and docs
    jacobian: str = "fd",
    z0: np.ndarray | None = None,
    max_points: int = 200,
    callback: Callable | None = None,
    progress: bool = False,
    **options,
) -> Branch:
    """Continue a model's gait in ``param`` from ``p_from`` (default: its value) to ``p_to``.

    :func:`prepare_gait` (the problem, its start orbit), then
    :func:`fowalk.continuation.arclength.continue_branch` on ``[p0, p_to]``.

    Parameters
    ----------
    params, param, p_to, p_from, fp, free, speed, toward, section, map, jacobian, z0
        As for :func:`prepare_gait`.
    max_points : int
    callback, progress
        Passed to :func:`~fowalk.continuation.arclength.continue_branch`.
    **options
        :class:`GaitProblem` options (``engine``, ``rtol``, ``step``, ``rechart``,
        ``monitors``) and the continuation's (``ds``, ``ds_max``, ``tol``, ...).

    Returns
    -------
    Branch
        ``info["problem"]`` describes the problem (:attr:`GaitProblem.info`).

    Raises
    ------
    ParameterError
        A bad parameter, value, interval or option.
    RuntimeError
        No orbit at the start.
    """
    from fowalk.continuation.arclength import continue_branch

    gopts = {k: options.pop(k) for k in ("engine", "rtol", "step", "rechart", "monitors")
             if k in options}  # fmt: skip
    prob, x0, p0, _ = prepare_gait(params, param, p_to, p_from=p_from, fp=fp, free=free,
                                   speed=speed, toward=toward, section=section, map=map,
                                   jacobian=jacobian, z0=z0, **gopts)  # fmt: skip
    return continue_branch(prob, x0, p0, p_range=(min(p0, p_to), max(p0, p_to)),
                           direction=1 if p_to > p0 else -1, max_points=max_points,
                           callback=callback, progress=progress, **options)  # fmt: skip
