"""The simulation layer: event-driven integration of any hybrid model of the interface
(:mod:`fowalk.model.interface`; the walker family and the built-in models).

:func:`~fowalk.sim.api.simulate` is the one entry point; it dispatches through the
:data:`~fowalk.sim.api.ENGINES` registry to the compiled engine (:mod:`~fowalk.sim.engine`,
numba) or the scipy reference engine (:mod:`~fowalk.sim.reference`). Both return the
result types of :mod:`~fowalk.sim.results` and stop at the model's breakpoints (its
``next_break`` hook; :mod:`~fowalk.sim.breakpoints` keeps the walker's call signature).
:mod:`~fowalk.sim.measures` turns a walker's trajectory into gait measures and the energy
ledger; :mod:`~fowalk.sim.runfile` saves and loads runs; :mod:`~fowalk.sim.ground` holds the
uneven-ground profiles (foothold heights, terrain functions) that every engine entry point
takes as ``ground=``.

May import: :mod:`fowalk.models`, :mod:`fowalk.model`, :mod:`fowalk.util`.
"""
