"""The robustness layer: how large a disturbance a gait rejects, and how long it survives.

:mod:`~fowalk.robustness.gsn` gives the gait sensitivity norm (Hobbelen & Wisse 2007) of
a periodic gait: the H2 norm of the stride map linearised in its disturbance inputs
(foothold heights, a push) and read through gait indicators (step time, step length,
speed), with a Monte-Carlo check on the batch engine. :mod:`~fowalk.robustness.mfpt`
gives the mean first-passage time: how many steps walkers take on random ground before
they fall, by Monte Carlo (and by a Markov chain on the section). :mod:`~fowalk.robustness.run`
runs both for one preset, with foot placement on and frozen, in one resumable run
(``fowalk robustness``); docs/robustness.md says why.

May import: :mod:`fowalk.continuation`, :mod:`fowalk.sweeps`, :mod:`fowalk.human`,
:mod:`fowalk.stability`, :mod:`fowalk.maps`, :mod:`fowalk.sim`, :mod:`fowalk.models`,
:mod:`fowalk.model`, :mod:`fowalk.util`.
"""
