"""Poincaré sections of any model, built from the model's own declarations.

A model declares its sections in ``SECTIONS`` (:class:`fowalk.model.interface.EventSection`,
:class:`fowalk.model.interface.StrobeSection`, or factories ``params -> spec``);
:class:`Section` is one of them bound to a parameter set: the named coordinates, the chart
between coordinates and full state (``to_state``, ``from_state``), the mode on the section,
the event (name, leg, count) or the stroboscopic period and phase, and the crossing time.
Nothing here knows a model: what a coordinate means is the model's declaration.

Build one with :meth:`Section.from_model` or :func:`make_section` (by name; default: the
model's first section valid for the parameters); :func:`valid_sections` lists the names
valid for a parameter set, :func:`strobe_section` gives the first stroboscopic one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from fowalk.model import interface as _if
from fowalk.model.interface import Model
from fowalk.model.params import ParameterError

__all__ = [
    "EventSection",
    "Section",
    "make_section",
    "strobe_section",
    "valid_sections",
]

#: Longest return time (s) of an event section that declares none.
DEFAULT_MAX_TIME = 10.0


def _accepts(fn, name: str) -> bool:
    import inspect

    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True, eq=False)
class Section:
    """A model's section bound to a parameter set.

    Attributes
    ----------
    model : Model
    params : ModelParams
    spec : fowalk.model.interface.StrobeSection or fowalk.model.interface.EventSection
        The model's declaration (for ``params``).
    options : dict
        The options its factory was called with (to build it again elsewhere).

    Model-specific chart data the model put in ``spec.info`` (the walker: ``index``,
    ``relative``, ``phase0``) are readable as attributes too.
    """

    model: Model
    params: Any
    spec: Any
    options: dict = dataclasses.field(default_factory=dict)

    # -- construction --------------------------------------------------------------
    @staticmethod
    def from_model(model: Model, name: str | None, params: Any, **options: Any) -> Section:
        """Section ``name`` of ``model`` (default: its first) for ``params``.

        ``options`` go to the model's section factory (e.g. ``phase`` of a stroboscopic
        section, ``mode`` of an event section whose coordinates depend on the mode); on a
        declared spec they replace its fields.

        Raises
        ------
        ParameterError
            If the model has no section ``name``.
        ValueError
            If the section is not valid for ``params`` (the model's reason).
        """
        key = next(iter(model.sections)) if name is None else name
        if key not in model.sections:
            raise ParameterError(
                f"section = {name!r} is not valid for model {model.name!r}; choose one of: "
                f"{', '.join(model.sections)}"
            )
        s = model.sections[key]
        if isinstance(s, _if.EventSection | _if.StrobeSection):
            spec = dataclasses.replace(s, **options) if options else s
        else:
            spec = s(params, **options)
        if not isinstance(spec, _if.EventSection | _if.StrobeSection):
            raise _if.ModelError(f"{model.name}: section factory {key!r} returned {spec!r}")
        cls = EventSection if isinstance(spec, _if.EventSection) else Section
        sec = cls(model, params, spec, dict(options))
        sec._check()
        return sec

    def _check(self) -> None:
        spec, m = self.spec, self.model
        if spec.project is None:
            bad = [c for c in spec.coords if c not in m.state.__members__]
            if bad:
                raise _if.ModelError(
                    f"{m.name}: section {spec.name!r} names state entries {bad} that are not "
                    f"in State and declares no project()"
                )
        if spec.units and len(spec.units) != len(spec.coords):
            raise _if.ModelError(f"{m.name}: section {spec.name!r} has {len(spec.units)} units "
                                 f"for {len(spec.coords)} coordinates")  # fmt: skip

    def __getattr__(self, name: str) -> Any:
        # model-specific chart data (spec.info); dataclass fields never get here
        if name.startswith("__") or name in ("model", "params", "spec", "options"):
            raise AttributeError(name)
        info = self.spec.info
        if name in info:
            return info[name]
        raise AttributeError(f"{type(self).__name__!r} of model {self.model.name!r} has no "
                             f"attribute {name!r}")  # fmt: skip

    # -- description ---------------------------------------------------------------
    @property
    def name(self) -> str:
        """The section's name in the model's ``SECTIONS``."""
        return self.spec.name

    @property
    def kind(self) -> str:
        """The section's name (``"strobe"``, ``"touchdown"``, ...), as written to JSON."""
        return self.spec.name

    @property
    def stroboscopic(self) -> bool:
        """True for a stroboscopic section (fixed return time)."""
        return isinstance(self.spec, _if.StrobeSection)

    @property
    def names(self) -> tuple[str, ...]:
        """Coordinate names, shape ``(dim,)``."""
        return tuple(self.spec.coords)

    @property
    def units(self) -> tuple[str, ...]:
        """Units of the coordinates (empty strings where the model gives none)."""
        return tuple(self.spec.units) or ("",) * self.dim

    @property
    def dim(self) -> int:
        """Number of section coordinates."""
        return len(self.spec.coords)

    @property
    def scales(self) -> np.ndarray:
        """Typical size of each coordinate, shape ``(dim,)`` (finite-difference steps are
        scaled by it; residuals are divided by it)."""
        fn = self.spec.scales
        return np.ones(self.dim) if fn is None else np.asarray(fn(self.params), dtype=float)

    @property
    def conserved(self) -> tuple[str, ...]:
        """Coordinates that are first integrals of the model (Newton holds them fixed)."""
        return tuple(self.spec.conserved)

    @property
    def derived(self) -> tuple[str, ...]:
        """Quantities the chart rebuilds from the event condition (the model's ``info``)."""
        return tuple(self.spec.info.get("derived", ()))

    @property
    def mode(self) -> int:
        """The mode on the section."""
        m = self.spec.mode
        if m is None:
            m = self.spec.lift(np.zeros(self.dim), self.params)[2]
        return int(m)

    @property
    def contacts(self) -> tuple[int, ...]:
        """The parts of :attr:`mode` (``model.decode``: per-leg contacts of a walker)."""
        return self.model.decode(self.mode)

    @property
    def period(self) -> float:
        """Stroboscopic period (s); on an event section the model's clock period if it
        declares one (``info["period"]``), else nan."""
        if self.stroboscopic:
            return float(self.spec.period(self.params))
        return float(self.spec.info.get("period", np.nan))

    @property
    def phase(self) -> float:
        """Stroboscopic phase (fraction of the period); nan on an event section."""
        return float(self.spec.phase) if self.stroboscopic else float("nan")

    @property
    def max_time(self) -> float:
        """Longest return time (s) before the map gives up."""
        if self.stroboscopic:
            return self.period
        fn = self.spec.max_time
        return DEFAULT_MAX_TIME if fn is None else float(fn(self.params))

    def describe(self, z: np.ndarray) -> dict[str, float]:
        """``{name: value}`` of section state ``z``."""
        return {n: float(v) for n, v in zip(self.names, z, strict=True)}

    # -- the chart -----------------------------------------------------------------
    def time(self, n: int = 0, z: np.ndarray | None = None) -> float:
        """Time (s) of the crossing in period ``n`` (with coordinates ``z`` where the
        crossing time depends on them)."""
        fn = self.spec.time
        if fn is not None:
            return float(fn(n, z, self.params))
        if self.stroboscopic:
            return (float(self.spec.phase) + n) * self.period
        return 0.0 if z is None else float(self._lift(z, 0.0)[0])

    def _lift(self, z: np.ndarray, x: float) -> tuple[float, np.ndarray, int]:
        z = np.asarray(z, dtype=float)
        if z.shape != (self.dim,):
            raise ValueError(f"z has shape {z.shape}; expected ({self.dim},) for {self.names}")
        lift = self.spec.lift
        if x != 0.0:
            if not _accepts(lift, "x"):
                raise ValueError(f"section {self.name!r} of model {self.model.name!r} has no "
                                 "cyclic position: x must be 0")  # fmt: skip
            t, y, m = lift(z, self.params, x=x)
        else:
            t, y, m = lift(z, self.params)
        return float(t), np.array(y, dtype=float), int(m)

    def lift(self, z: np.ndarray, n: int = 0, x: float = 0.0) -> tuple[float, np.ndarray, int]:
        """``(t, y, mode)`` of the crossing in period ``n`` with coordinates ``z``
        (``y`` shape ``(n_state,)``; ``x``: the model's cyclic position, if it has one)."""
        _, y, m = self._lift(z, x)
        return self.time(n, z), y, m

    def to_state(self, z: np.ndarray, x: float = 0.0) -> np.ndarray:
        """The full state, shape ``(n_state,)``, with section coordinates ``z`` (slots the
        section leaves out are the model's choice, zero for the walker)."""
        return self._lift(z, x)[1]

    def start(self, z: np.ndarray, n: int = 0, x: float = 0.0) -> tuple[float, np.ndarray]:
        """Time (s) of the crossing in period ``n`` and the full state for coordinates ``z``."""
        return self.time(n, z), self.to_state(z, x)

    def from_state(self, y: np.ndarray, t: float | None = None) -> np.ndarray:
        """Section coordinates, shape ``(dim,)``, of state ``y`` at time ``t`` (s)."""
        fn = self.spec.project
        if fn is None:
            y = np.asarray(y, dtype=float)
            return y[[int(self.model.state[c]) for c in self.names]].copy()
        return np.asarray(fn(t, y, self.params), dtype=float)

    def coords(self, t: float, y: np.ndarray) -> np.ndarray:
        """Section coordinates of state ``y`` at time ``t``."""
        return self.from_state(y, t)

    def guess(self) -> np.ndarray | None:
        """The model's section point to start orbit searches from, if it declares one."""
        fn = getattr(self.spec, "guess", None)
        return None if fn is None else np.asarray(fn(self.params), dtype=float)


@dataclass(frozen=True, eq=False)
class EventSection(Section):
    """A :class:`Section` on an event: the state just after the ``count``-th firing of
    ``event`` of ``leg`` (or, with a section ``guard``, its downward zero in :attr:`mode`)."""

    @property
    def event(self) -> str:
        return self.spec.event

    @property
    def leg(self) -> int:
        return int(self.spec.leg)

    @property
    def count(self) -> int:
        return int(self.spec.count)

    @property
    def guard(self):
        """The section's own guard ``guard(t, y, params) -> float`` or None (an engine event)."""
        return self.spec.guard


def _model(params: Any) -> Model:
    from fowalk.model.registry import model_of

    return model_of(params)


def valid_sections(params: Any) -> tuple[str, ...]:
    """Names of the model's sections that are valid for ``params``, in declaration order."""
    model = _model(params)
    out = []
    for name in model.sections:
        try:
            Section.from_model(model, name, params)
        except ValueError:
            continue
        out.append(name)
    return tuple(out)


def make_section(params: Any, kind: str | None = None, **options: Any) -> Section:
    """Section ``kind`` of the model of ``params``; default: its first section valid for
    ``params``. ``options`` go to the model's section factory.

    Raises
    ------
    ValueError
        ``kind`` is not a section of the model, or not valid for ``params`` (the model's
        reason), or no section is.
    """
    model = _model(params)
    if kind is not None:
        return Section.from_model(model, kind, params, **options)
    errors = []
    for name in model.sections:
        try:
            return Section.from_model(model, name, params, **options)
        except ParameterError:
            raise
        except (ValueError, TypeError) as exc:  # not valid here, or not for these options
            errors.append(f"{name}: {exc}")
    raise ValueError(f"no section of model {model.name!r} is valid: " + "; ".join(errors))


def strobe_section(params: Any, *, phase: float | None = None) -> Section:
    """The model's first stroboscopic section valid for ``params`` (at clock ``phase`` if
    given, a fraction of the period).

    Raises
    ------
    ValueError
        The model has no stroboscopic section valid for ``params`` (the model's reason).
    """
    model = _model(params)
    options = {} if phase is None else {"phase": phase}
    errors = []
    for name, s in model.sections.items():
        if isinstance(s, _if.EventSection):
            continue
        try:
            sec = Section.from_model(model, name, params, **options)
        except ParameterError:
            raise
        except (ValueError, TypeError) as exc:
            errors.append(str(exc))
            continue
        if sec.stroboscopic:
            return sec
    raise ValueError(errors[0] if errors else f"model {model.name!r} has no stroboscopic "
                     "section (a clock-driven model declares a StrobeSection)")  # fmt: skip
