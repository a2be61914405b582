"""One entry point for simulation, :func:`simulate`, dispatching through :data:`ENGINES`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fowalk.sim.engine import simulate_fast
from fowalk.sim.reference import simulate_reference
from fowalk.sim.results import SimResult

__all__ = ["ENGINES", "simulate"]


def _fast(params, y0, contacts0, *, progress: bool = False, **kw) -> SimResult:
    # The compiled engine shows no progress bar (a run takes a second or two).
    return simulate_fast(params, y0, contacts0, **kw)


#: The engines of :func:`simulate`, by name: the compiled engine
#: (:func:`fowalk.sim.engine.simulate_fast`) and the scipy reference engine
#: (:func:`fowalk.sim.reference.simulate_reference`).
ENGINES: dict[str, Callable[..., SimResult]] = {"fast": _fast, "reference": simulate_reference}


def simulate(
    params: Any,
    y0: np.ndarray | None = None,
    contacts0: Any = None,
    *,
    engine: str = "fast",
    t0: float = 0.0,
    duration: float = 10.0,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.02,
    sample_dt: float = 0.002,
    max_strides: int | None = None,
    progress: bool = False,
    ground: Any = None,
) -> SimResult:
    """Simulate a model of the interface from ``y0`` with the compiled or the reference
    engine.

    The model is :func:`fowalk.model.registry.model_of` of ``params`` (the walker family
    for :class:`~fowalk.model.params.WalkerParams`); ``contacts0`` is the start mode, an int
    or what ``model.encode`` takes (the walker: a contact pair), and both it and ``y0``
    default to ``model.start(params)`` (the walker: standing, both feet down).

    ``engine="fast"`` (default) runs :func:`fowalk.sim.engine.simulate_fast`, ``"reference"``
    runs :func:`fowalk.sim.reference.simulate_reference`; both take the same steps up to
    rounding and return the same :class:`fowalk.sim.results.SimResult` (``SimResult.engine``
    says which ran). ``progress`` (a progress bar on stderr) is shown by the reference engine
    only. ``ground`` (None: flat) is a :class:`fowalk.sim.ground.Ground` or what
    :func:`fowalk.sim.ground.as_ground` takes. The other arguments are those of
    :func:`fowalk.sim.reference.simulate_reference`.
    """
    kw = dict(t0=t0, duration=duration, rtol=rtol, atol=atol, max_step=max_step,
              sample_dt=sample_dt, max_strides=max_strides, ground=ground)  # fmt: skip
    try:
        run = ENGINES[engine]
    except (KeyError, TypeError):
        raise ValueError(
            f"engine = {engine!r} is not valid; valid values: {', '.join(ENGINES)}"
        ) from None
    return run(params, y0, contacts0, progress=progress, **kw)
