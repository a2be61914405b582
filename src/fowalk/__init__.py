"""fowalk: stability analysis of reduced-order walking models.

The package is one sub-package per layer; a layer imports only the layers below it
(checked by ``lint-imports``, see ``docs/architecture.md``)::

    cli -> report, bench -> viz -> sweeps | human -> stability -> maps -> sim -> models
        -> model -> util

:mod:`fowalk.model`
    the model interface (a model is one module) and its registry, the backend binder, and
    the walker family: parameters and presets, the single-source equations, the hybrid
    modes and transition table.
:mod:`fowalk.models`
    the classic passive walkers as built-in models on the interface.
:mod:`fowalk.sim`
    result types, the reference and compiled engines behind one :func:`simulate`,
    measures, run files.
:mod:`fowalk.maps`
    sections and return maps.
:mod:`fowalk.stability`
    orbits, Floquet multipliers (three methods, one entry point), the stability verdict.
:mod:`fowalk.sweeps`
    basins of attraction and the switch-off experiment on a model-agnostic grid executor.
:mod:`fowalk.human`
    the human gait data and the comparison.
:mod:`fowalk.viz`
    every figure, drawn into an ``ax`` passed in.
:mod:`fowalk.report`, :mod:`fowalk.cli`
    the stability report and the command line.
"""

from fowalk._version import __version__
from fowalk.model.interface import ModelError, load_model
from fowalk.model.params import ParameterError, WalkerParams
from fowalk.model.registry import get_model, preset
from fowalk.sim.api import simulate
from fowalk.sim.results import Outcome, SimResult

__all__ = [
    "ModelError",
    "Outcome",
    "ParameterError",
    "SimResult",
    "WalkerParams",
    "__version__",
    "get_model",
    "load_model",
    "preset",
    "simulate",
]
