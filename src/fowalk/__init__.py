"""fowalk: stability analysis of reduced-order walking models.

Layers, one module each: :mod:`~fowalk.params` (parameters) -> :mod:`~fowalk.equations`
(model equations, written once) -> :mod:`~fowalk.backend` (the equations bound to
python / numpy / numba / CasADi math) -> :mod:`~fowalk.hybrid` (contact modes, guards,
transition table) -> :mod:`~fowalk.simulate` (event-driven simulation) ->
:mod:`~fowalk.measures` (gait measures, energy ledger) -> :mod:`~fowalk.plots`.
"""

from .hybrid import Outcome
from .params import ParameterError, WalkerParams, preset
from .simulate import SimResult, simulate

__version__ = "0.1.0"

__all__ = [
    "Outcome",
    "ParameterError",
    "SimResult",
    "WalkerParams",
    "__version__",
    "preset",
    "simulate",
]
