"""The claim atlas: over the readings the paper leaves open, where is the ankle model's
1.2 m/s gait admissible, stable with foot placement frozen, and through the switch-off?

:mod:`~fowalk.atlas.admissible` (is a gait admissible: a pure function of its orbit
monitors) and :mod:`~fowalk.atlas.point` (one gait of the atlas: reached, evaluated, its
multipliers with and without foot placement under every frozen-placement reading) are the
base the others build on: :mod:`~fowalk.atlas.branches` (a branch along every reading blend
and open parameter), :mod:`~fowalk.atlas.maps` (two-parameter maps through the sweep
machinery), :mod:`~fowalk.atlas.search` (differential evolution over the open
parameters), :mod:`~fowalk.atlas.sensitivity` (the frozen multiplier's sensitivities),
:mod:`~fowalk.atlas.switchoff` (the switch-off check) and :mod:`~fowalk.atlas.run` (the
driver, ``fowalk atlas``). They are imported from their modules (the maps need xarray).

May import: :mod:`fowalk.continuation` and everything below it. Not :mod:`fowalk.viz`.
"""

from fowalk.atlas.admissible import (
    BANDS,
    CRITERIA,
    PUSHOFF_ANGLE_TOL_DEG,
    Admissibility,
    Criterion,
    admissibility,
    human_measures,
)
from fowalk.atlas.point import FALLBACKS, FROZEN_READINGS, AtlasPoint, PointStatus, evaluate_point

__all__ = [
    "BANDS",
    "CRITERIA",
    "FALLBACKS",
    "FROZEN_READINGS",
    "PUSHOFF_ANGLE_TOL_DEG",
    "Admissibility",
    "AtlasPoint",
    "Criterion",
    "PointStatus",
    "admissibility",
    "evaluate_point",
    "human_measures",
]
