"""Sections and start states of the walker family (:mod:`fowalk.model.walker`).

Placeholder: the sections are built by :mod:`fowalk.maps.section` until they move here.
"""

from __future__ import annotations

from fowalk.model.hybrid import initial_contacts, standing_state


def _not_yet(params):
    raise NotImplementedError("walker sections are still built by fowalk.maps.section")


SECTIONS = {"strobe": _not_yet, "touchdown": _not_yet, "apex": _not_yet}


def start(params):
    """Standing: both feet down under the mass, at rest (the default start of a run)."""
    cl, cr = initial_contacts(params.model)
    return 0.0, standing_state(params.vector()), 4 * int(cl) + int(cr)
