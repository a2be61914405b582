"""The return-map layer: Poincaré sections of any model and the return maps on them.

:mod:`~fowalk.maps.section` builds a model's declared sections (stroboscopic or event, with
named coordinates, ``to_state``/``from_state`` and the crossing time) for a parameter set;
:mod:`~fowalk.maps.returnmap` runs the model from a section point to its next crossing (and
the step map of a symmetric biped, from the model's leg mirror).

May import: :mod:`fowalk.sim`, :mod:`fowalk.model`, :mod:`fowalk.util`.
"""
