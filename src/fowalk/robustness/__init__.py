"""Robustness of a gait to disturbances: the gait sensitivity norm and the mean
first-passage time on uneven ground.

:mod:`~fowalk.robustness.mfpt` estimates how many steps a gait survives on random ground
by Monte Carlo (censored walks, Kaplan-Meier survival, a constant-hazard MLE with an exact
Poisson interval) and :mod:`~fowalk.robustness.markov` computes it from a transition matrix
on a mesh of a one-dimensional section (Byl & Tedrake 2009), the independent cross-check.
They are imported from their modules.

May import: :mod:`fowalk.continuation` and everything below it. Not :mod:`fowalk.atlas`.
"""
