"""The robustness layer: how large a disturbance a gait rejects, and how long it survives
on uneven ground.

:mod:`~fowalk.robustness.gsn` gives the gait sensitivity norm (Hobbelen & Wisse 2007) of
a periodic gait: the H2 norm of the stride map linearised in its disturbance inputs
(foothold heights, a push) and read through gait indicators (step time, step length,
speed), with a Monte-Carlo check on the batch engine. :mod:`~fowalk.robustness.mfpt`
estimates how many steps a gait survives on random ground by Monte Carlo (censored
walks, Kaplan-Meier survival, a constant-hazard MLE with an exact Poisson interval) and
:mod:`~fowalk.robustness.markov` computes it from a transition matrix on a mesh of a
one-dimensional section (Byl & Tedrake 2009), the independent cross-check.
:mod:`~fowalk.robustness.run` runs the GSN and the MFPT of one preset, foot placement on
and frozen, in one resumable run (``fowalk robustness``); docs/robustness.md says why.
The names are imported from their modules.

May import: :mod:`fowalk.continuation` and everything below it. Not :mod:`fowalk.atlas`.
"""
