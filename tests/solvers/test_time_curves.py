"""Load curves: constant, ramp, tabulated."""

import numpy as np
import pytest

from dolfinx_meshfree.solvers.time_curves import Constant, Ramp, Tabulated


def test_constant():
    assert Constant(2.5)(7.0) == 2.5
    assert np.allclose(Constant(2.5)(np.array([0.0, 1.0])), 2.5)


def test_ramp():
    r = Ramp(t_end=2.0, value=10.0, t_start=1.0)
    assert r(0.0) == 0.0 and r(1.5) == 5.0 and r(3.0) == 10.0
    assert np.allclose(r(np.array([1.0, 1.25, 2.0])), [0.0, 2.5, 10.0])
    with pytest.raises(ValueError, match="t_end > t_start"):
        Ramp(t_end=1.0, t_start=1.0)


def test_tabulated():
    c = Tabulated((0.0, 1.0, 3.0), (0.0, 2.0, -2.0))
    assert c(0.5) == 1.0 and c(2.0) == 0.0 and c(10.0) == -2.0 and c(-1.0) == 0.0
    assert np.allclose(c(np.array([1.0, 2.5])), [2.0, -1.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        Tabulated((0.0, 0.0), (1.0, 2.0))
    with pytest.raises(ValueError, match="equal length"):
        Tabulated((0.0, 1.0), (1.0,))
