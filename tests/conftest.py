"""Shared fixtures."""

import numpy as np
import pytest

from fowalk import preset
from fowalk.orbits import find_orbit

# case-2 fixed point on the strobe section at phase 0.3 (8 digits; Newton polishes it)
CASE2_Z_STAR = [0.95583532, 1.12984015, -0.56160105, -0.14829878, 0.27849123, -0.54553819]


@pytest.fixture(scope="session")
def orbit():
    """The case-2 periodic gait on the stroboscopic section (a module may override it)."""
    o = find_orbit(preset("case2"), z0=np.array(CASE2_Z_STAR))
    assert o.converged
    return o
