"""Floquet multipliers of a periodic gait of any model by finite differences of its
return map.

The Jacobian comes from central finite differences of the return map with a step-size
study: the multipliers are computed for several steps and the step whose result agrees
best with its neighbours is reported, with the spread as the error estimate.

"With feedback" is the model's own map (the walker: with its foot-placement law);
"without" freezes the feedback at its values along the orbit (the model's ``freeze``
declaration, :func:`fowalk.stability.orbits.frozen_placement`): the same orbit, a
different map. A model without feedback gives :attr:`Status.NOT_AVAILABLE` for
``feedback=False``.
"""

from __future__ import annotations

import numpy as np

from fowalk.stability.orbits import (
    NoFeedback,
    Orbit,
    StrideFailed,
    frozen_placement,
    map_jacobian,
)
from fowalk.stability.results import MultiplierResult, Status, _sorted_eigs, pairing_distance

__all__ = ["fd_multipliers"]


def fd_multipliers(
    orbit: Orbit,
    *,
    feedback: bool = True,
    steps: tuple[float, ...] = (1e-4, 1e-5, 1e-6, 1e-7),
    engine: str = "fast",
    rtol: float = 1e-11,
) -> MultiplierResult:
    """Floquet multipliers of the stride map at ``orbit`` by central finite differences.

    Registered as ``"fd"`` in :data:`fowalk.stability.METHODS`.

    Parameters
    ----------
    orbit : Orbit
    feedback : bool
        The model's feedback on, or frozen at its values along the orbit (the walker's
        foot placement at the orbit's touchdown value).
    steps : tuple of float
        Relative steps of the study (scaled by :attr:`Section.scales`).
    engine : str
        Engine of the strides (:data:`fowalk.sim.api.ENGINES`).
    rtol : float
        Integration tolerance of the strides.

    Returns
    -------
    MultiplierResult
        ``step``, ``step_study`` and ``spread`` describe the step study; a stride that
        fails gives :attr:`Status.STRIDE_FAILED`, ``feedback=False`` on a model without
        feedback :attr:`Status.NOT_AVAILABLE`.
    """
    params, info = orbit.params, {}
    try:
        if not feedback:
            params, info = frozen_placement(orbit, rtol=rtol)
        jacs = {
            h: map_jacobian(orbit.z, params, orbit.section, step=h, engine=engine, rtol=rtol)
            for h in steps
        }
    except NoFeedback as exc:
        return MultiplierResult.failure("fd", Status.NOT_AVAILABLE, str(exc), orbit.section,
                                        feedback, info=info)  # fmt: skip
    except StrideFailed as exc:
        return MultiplierResult.failure("fd", Status.STRIDE_FAILED, str(exc), orbit.section,
                                        feedback, info=info)  # fmt: skip
    eig = {h: _sorted_eigs(J) for h, J in jacs.items()}
    hs = list(steps)
    diffs = [pairing_distance(eig[hs[i]][0], eig[hs[i + 1]][0]) for i in range(len(hs) - 1)]
    # the step between the two most consistent neighbour pairs
    if len(hs) > 2:
        score = [max(diffs[i - 1], diffs[i]) for i in range(1, len(hs) - 1)]
        best = 1 + int(np.argmin(score))
        spread = float(score[best - 1])
    else:
        best, spread = 0, float(diffs[0]) if diffs else 0.0
    h = hs[best]
    study = {k: float(np.max(np.abs(e[0]))) for k, e in eig.items()}
    return MultiplierResult.from_jacobian("fd", jacs[h], orbit.section, feedback, step=h,
                                          step_study=study, spread=spread, info=info)  # fmt: skip
