"""Modal analysis against the closed-form P-wave modes of a constrained column."""

import numpy as np
import pytest

from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.solvers.modal import ElasticZone, natural_frequencies
from dolfinx_meshfree.spaces import make_space

E, NU, RHO, H = 1.0e6, 0.4, 1820.0, 10.0


def column_frequencies(method, mesh_size=0.5, n=3):
    tm = build(builders.column, height=H, width=1.0, mesh_size=mesh_size, cell="quadrilateral"
               if method.startswith("fem-q") else "triangle")
    space = make_space(method, tm.mesh)
    # rollers on the sides (u_x = 0), fixed base: pure 1D P-waves
    modes = natural_frequencies(
        tm, space, {"domain": ElasticZone(E, NU, RHO)},
        fixed=[("bottom", (0, 1)), ("left", (0,)), ("right", (0,))], n_modes=n, quad_degree=4,
    )
    return modes.frequencies


@pytest.mark.parametrize("method", ["fem-p2", "fem-q2", "rkpm", "rpim"])
def test_constrained_column_p_wave_modes(method):
    M = E * (1 - NU) / ((1 + NU) * (1 - 2 * NU))
    cp = np.sqrt(M / RHO)
    exact = np.array([(2 * k - 1) * cp / (4 * H) for k in (1, 2, 3)])  # 0.858 Hz first
    f = column_frequencies(method)
    tol = 2e-3 if method.startswith("fem") else 2e-2
    assert f[:3] == pytest.approx(exact, rel=tol)
