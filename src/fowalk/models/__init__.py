"""Built-in models written on the model interface (:mod:`fowalk.model.interface`), one module
each: the classic passive walkers, validated against their papers in ``docs/validation.md``.

May import: :mod:`fowalk.model` and :mod:`fowalk.util` only.
"""
