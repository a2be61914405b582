"""The math names of the single-source style, with their numpy defaults.

A model module imports these (through :mod:`fowalk.model.interface`) and reads its math from
them only; :mod:`fowalk.model.backend` rebinds the names in each module for plain Python
floats, numpy, numba and CasADi. numpy's ufuncs also work on Python floats, so an unbound
module runs as it is.
"""

import numpy as _np

__all__ = ["asin", "atan2", "cos", "floor", "fmax", "fmin", "sin", "sqrt", "where"]

sin = _np.sin
cos = _np.cos
sqrt = _np.sqrt
atan2 = _np.arctan2
asin = _np.arcsin
floor = _np.floor
where = _np.where
fmin = _np.minimum
fmax = _np.maximum
