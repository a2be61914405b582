"""One entry point for Floquet multipliers: :func:`multipliers`, dispatching on ``method``.

:data:`METHODS` maps each method's name to its implementation:

``"fd"``
    :func:`fowalk.stability.floquet.fd_multipliers`: central finite differences of the
    stride map with a step study.
``"saltation"``
    :func:`fowalk.stability.saltation.saltation_multipliers`: the explicit product of flow
    Jacobians and saltation matrices.
``"shooting"``
    :func:`fowalk.stability.shooting.shooting_multipliers`: CasADi sensitivities of the
    multiple-shooting map (strobe sections, and event sections of models that do not read
    the clock).

Every method returns a :class:`fowalk.stability.results.MultiplierResult`, for any model of
:mod:`fowalk.model.interface`; a method that fails, or cannot run for the model (a hook
without a CasADi form, a section the formulation does not cover), returns one with its
failure :class:`~fowalk.stability.results.Status` and reason.
"""

from __future__ import annotations

from collections.abc import Callable

from fowalk.stability.floquet import fd_multipliers
from fowalk.stability.orbits import Orbit
from fowalk.stability.results import MultiplierResult, Status
from fowalk.stability.saltation import saltation_multipliers
from fowalk.stability.shooting import shooting_multipliers

__all__ = ["METHODS", "multipliers"]

#: Name -> implementation ``(orbit, *, feedback, **options) -> MultiplierResult``.
METHODS: dict[str, Callable[..., MultiplierResult]] = {
    "fd": fd_multipliers,
    "saltation": saltation_multipliers,
    "shooting": shooting_multipliers,
}


def multipliers(
    orbit: Orbit, *, method: str = "fd", feedback: bool = True, **options
) -> MultiplierResult:
    """Floquet multipliers of the stride map at ``orbit`` by ``method``.

    Parameters
    ----------
    orbit : Orbit
        A converged periodic gait (:func:`fowalk.stability.orbits.find_orbit`).
    method : {"fd", "saltation", "shooting"}
        A key of :data:`METHODS`.
    feedback : bool
        The model's feedback on, or frozen at its values along the orbit (the model's
        ``freeze`` declaration, :func:`fowalk.stability.orbits.frozen_placement`; the
        walker: foot placement at the orbit's own touchdown value). On a model without
        feedback ``feedback=False`` is a result with
        :attr:`~fowalk.stability.results.Status.NOT_AVAILABLE`.
    **options
        Keyword options of the implementation (e.g. ``steps`` and ``engine`` for ``"fd"``,
        ``rtol`` for all).

    Returns
    -------
    MultiplierResult
        Its ``status`` says whether the method succeeded; ``verdict`` is the stability
        verdict (:func:`fowalk.stability.results.verdict`).

    Raises
    ------
    ValueError
        If ``method`` is not a key of :data:`METHODS` (bad input, not a method failure).
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not valid; valid values: {', '.join(METHODS)}")
    try:
        return METHODS[method](orbit, feedback=feedback, **options)
    except NotImplementedError as exc:  # the method does not cover this model or section
        return MultiplierResult.failure(method, Status.NOT_AVAILABLE, str(exc), orbit.section,
                                        feedback)  # fmt: skip
