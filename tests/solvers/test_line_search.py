"""Backtracking line search of the dynamic driver (solvers/dynamic.py, ``Options.line_search``).

Newton on R(x) = arctan(x) from x0 = 1.5 is the textbook divergent case (|x0| > 1.39: every
full step overshoots further); the backtracking of :func:`_line_search` must turn it into a
convergent iteration, and leave a step that already lowers the residual untouched.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.solvers import dynamic as dyn
from dolfinx_meshfree.solvers import newton


def _fake_setup(line_search: int):
    options = SimpleNamespace(line_search=line_search, newton="full")
    return SimpleNamespace(options=options, nu_dofs=1, opu=SimpleNamespace(gdim=1))


@pytest.fixture
def arctan_residual(monkeypatch):
    def evaluate(s, state, U, P, dt, t, predictor, tangent=True):
        x = U.reshape(-1)
        return dyn.Evaluation(np.arctan(x), None, None, None)

    monkeypatch.setattr(newton, "evaluate", evaluate)


def _newton(line_search: int, iterations: int = 12) -> list[float]:
    s = _fake_setup(line_search)
    free, is_u = np.array([0]), np.array([True])
    x = np.array([1.5])
    r0 = np.array([abs(np.arctan(1.5)), 0.0])
    path = [float(x[0])]
    for _ in range(iterations):
        r = np.array([abs(np.arctan(x[0])), 0.0])
        dx = -np.arctan(x) * (1.0 + x**2)  # -R / R'
        x, _ = newton.line_search(s, None, x, dx, free, is_u, r, r0, 1.0, 0.0, {})
        path.append(float(x[0]))
    return path


def test_full_newton_diverges_on_arctan(arctan_residual):
    path = _newton(line_search=0, iterations=5)
    assert abs(path[-1]) > 100.0  # 1.5, -1.69, 2.32, -5.11, 32.3, -1575


def test_backtracking_converges_on_arctan(arctan_residual):
    path = _newton(line_search=3)
    assert abs(path[-1]) < 1e-10
    assert all(abs(b) < abs(a) for a, b in zip(path[:-1], path[1:], strict=True) if abs(a) > 1e-12)


def test_descent_step_is_kept_whole(arctan_residual):
    s = _fake_setup(3)
    x = np.array([0.5])  # Newton from 0.5 converges: the full step lowers |R|
    dx = -np.arctan(x) * (1.0 + x**2)
    r = np.array([abs(np.arctan(0.5)), 0.0])
    xn, _ = newton.line_search(s, None, x, dx, np.array([0]), np.array([True]), r, r, 1.0, 0.0, {})
    assert xn[0] == pytest.approx(0.5 + dx[0], rel=1e-15)


def test_negative_line_search_is_refused():
    with pytest.raises(InputError, match="line_search"):
        dyn.Options(line_search=-1)


def test_scales_restrict_equals_restrict():
    """Scales.restrict (cached positions) equals restrict, also after a structure change."""
    import scipy.sparse as sp

    from dolfinx_meshfree.solvers.newton import Scales, restrict

    rng = np.random.default_rng(0)
    scales = Scales()
    free = np.array([0, 2, 3, 5, 6])
    for density in (0.4, 0.4, 0.7):  # the same structure twice, then another one
        K = sp.random_array((8, 8), density=density, format="csr", rng=rng)
        for _ in range(2):
            K = sp.csr_array((rng.standard_normal(K.nnz), K.indices, K.indptr), shape=K.shape)
            ours, ref = scales.restrict(K, free), restrict(K, free)
            assert np.array_equal(ours.toarray(), ref.toarray())
            assert np.array_equal(ours.indices, ref.indices)
