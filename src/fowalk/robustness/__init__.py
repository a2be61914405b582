"""Robustness of the gaits to disturbances: how large a disturbance does each gait survive?

Modules: :mod:`fowalk.robustness.gsn` (the gait sensitivity norm, Hobbelen & Wisse 2007:
the H2 norm of the linearised stride map from per-step ground and push disturbances to
gait indicators), :mod:`fowalk.robustness.mfpt` (the mean first-passage time: how many
steps a walker takes on random ground before it falls, by Monte Carlo and by a Markov
chain on the section) and :mod:`fowalk.robustness.run` (both for one preset, with foot
placement on and frozen, in one resumable run). docs/robustness.md says why.
"""
