"""Fast compiled simulation engine: the reference engine's hybrid logic in numba, for any
model of the interface.

The physics is not copied: the vector field, guards, resets and hooks are the model
module's single-source functions compiled by ``backend.bind(model, "numba")`` (the walker:
those of :mod:`fowalk.model.equations` and :mod:`fowalk.model.walker`). This package adds
only the numerics and the bookkeeping of the reference engine
(:class:`fowalk.sim.reference.ReferenceRun`), mirrored step for step (helper for helper, see
:mod:`~fowalk.sim.engine.kernels`):

* the integrator is a numba port of scipy's ``DOP853`` (same Butcher tableau, read from
  ``scipy.integrate._ivp.dop853_coefficients``; same error norm, step-size controller,
  initial step and 7th-order dense output), so both engines take nearly the same steps;
* integration stops at the same breakpoints (the model's ``next_break`` hook on its
  ``breaks`` array; the walker: :func:`fowalk.model.walker.next_break`);
* guard crossings are looked for at the step end and three interior points and located on
  the dense output with a port of scipy's ``brentq`` (``xtol = 1e-13`` s); the interior
  points are screened on the step's cubic Hermite interpolant first, and the dense output
  (3 more field evaluations) is built only when a step has output samples or a guard looks
  like crossing (see ``kernels._k_run``);
* the guard set of each mode (global guard ids, legs, kinds, ``chain`` and arming flags)
  and the transition table (next mode and reset id per variant, mode and guard) are integer
  arrays generated from the model's declarations (:func:`fowalk.model.backend.bind`); the
  dispatch over guard and reset ids is generated source, compiled and cached;
* simultaneous events, chained events after a reset and at the start, an armed
  nonphysical guard right after a reset, arming (evaluated at each segment start and,
  for the guards disarmed there, at every accepted step end; a guard that arms already
  below zero fires at once), the Zeno rule and the outcomes follow the reference exactly;
* the guards of a step's check points are evaluated by the model's ``guard_values`` hook
  (the walker: one ``stance_leg`` call per stance leg and point);
* the section-only runs (:func:`strides_fast`, :func:`simulate_batch`) keep only the
  model's dynamic entries (``N_DYN``) in the error norm unless ``ledger=True`` (the
  walker's ledger quadratures ``W_*``, ``IMP_*`` do not feed back into the dynamics, and
  controlling them set the step size);
* the kernels that allocate nothing are compiled without numba's reference counting
  (``_nrt=False``, like the equations; ``_NRT_KERNELS`` lists the others), and the guard
  screen inlines ``stance_leg`` (``build("numba").inline``) so that the fields it does
  not read are never computed.

Parameters reach the compiled code only as the runtime vector ``params.vector()``;
nothing about a parameter set is compiled in (a model's tables are: one compiled copy of
the kernels per model, cached in the model's own directory). Compilation happens on the
first call of :func:`simulate_fast`, :func:`strides_fast` or :func:`simulate_batch` (about 70 s, see
``docs/performance.md``) and is cached on disk in a directory keyed by a hash of the whole
package source (:func:`fowalk.model.backend.numba_cache_dir`), so an edit of ``equations.py``
can never be served stale; ``import fowalk.sim.engine`` itself does not import numba.

Modules: :mod:`~fowalk.sim.engine.tables` (outcome and other integer codes, the model's
guard and transition tables),
:mod:`~fowalk.sim.engine.kernels` (the numba kernels and their compilation) and
:mod:`~fowalk.sim.engine.api` (the Python API re-exported here).

Public API: :func:`simulate_fast` (same :class:`~fowalk.sim.results.SimResult` as the reference
engine, ``engine="fast"``), :func:`strides_fast` (Poincare-section states only) and
:func:`simulate_batch` (many initial conditions and/or parameter sets in parallel).
"""

from fowalk.sim.engine.api import (
    BatchResult,
    StridesResult,
    compile_engine,
    simulate_batch,
    simulate_fast,
    strides_fast,
)
from fowalk.sim.engine.tables import OUTCOMES

__all__ = [
    "OUTCOMES",
    "BatchResult",
    "StridesResult",
    "compile_engine",
    "simulate_batch",
    "simulate_fast",
    "strides_fast",
]
