"""u-p integrands (3.115), (3.117): simple states and derivatives vs finite differences."""

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.physics.biot import (
    BiotParameters,
    darcy_mobility,
    mass_forms,
    momentum_forms,
)
from dolfinx_meshfree.physics.stress_update import update_stress

C_MASS, C_DAMP, C_STOR = 4.0, 2.0, 3.0


def _setup(d, nq=4, seed=0):
    rng = np.random.default_rng(seed)
    x = dict(
        u=0.01 * rng.standard_normal((nq, d)),
        gu=0.2 * rng.standard_normal((nq, d, d)),
        p=rng.standard_normal(nq),
        gp=rng.standard_normal((nq, d)),
    )
    ref = {k: v + 0.01 * np.abs(v).max() * rng.standard_normal(v.shape) for k, v in x.items()}
    sig = rng.standard_normal((nq, 3, 3))
    sig = sig + sig.transpose(0, 2, 1)
    if d == 2:
        sig[:, 2, :2] = sig[:, :2, 2] = 0.0
    # O(1) values in consistent units, so that every term is visible to the difference test
    gravity = (0.3, -1.0) if d == 2 else (0.3, 0.2, -1.0)
    params = BiotParameters(rho=2.0, gravity=gravity, n0=0.3, beta_w=0.5, mobility=0.7, rho_w=1.3)
    return x, ref, sig, params


def _forms(x, ref, sig, params, finite, rate):
    """Momentum and mass forms with Newmark-like linear maps a(u), v(u), pdot(p)."""
    law = Hooke(10.0, 0.2)
    st = update_stress(ref["gu"], x["gu"], sig, {}, law, rate)
    accel = 1.0 + C_MASS * (x["u"] - ref["u"])
    grad_v = 0.5 + C_DAMP * (x["gu"] - ref["gu"])
    pdot = 3.0 + C_STOR * (x["p"] - ref["p"])
    mom = momentum_forms(st, params, p=x["p"], accel=accel, c_mass=C_MASS, finite=finite)
    mass = mass_forms(x["gu"], grad_v, x["p"], pdot, x["gp"], params, C_DAMP, C_STOR, finite=finite)
    return mom, mass


# (trial variable, FieldTangent attribute of the value integrand, of the flux integrand)
_VARS = [("u", "d0", "d1"), ("gu", "d0g", "d1g"), ("p", "d0", "d1"), ("gp", "d0g", "d1g")]


@pytest.mark.parametrize("rate", ["jaumann", "small"])
@pytest.mark.parametrize("d", [2, 3])
def test_biot_derivatives_match_finite_differences(d, rate):
    finite = rate != "small"
    x, ref, sig, params = _setup(d)
    mom, mass = _forms(x, ref, sig, params, finite, rate)
    for var, a0, a1 in _VARS:
        field = "dp" if var in ("p", "gp") else "du"
        shape = x[var].shape[1:]
        h = 1e-6
        for idx in np.ndindex(*shape):
            xp = {k: v.copy() for k, v in x.items()}
            xm = {k: v.copy() for k, v in x.items()}
            xp[var][(slice(None),) + idx] += h
            xm[var][(slice(None),) + idx] -= h
            fp, fm = (
                _forms(xp, ref, sig, params, finite, rate),
                _forms(xm, ref, sig, params, finite, rate),
            )
            for eq, (plus, minus, forms) in enumerate(zip(fp, fm, (mom, mass), strict=True)):
                tan = getattr(forms, field)
                for attr, key in ((a0, "f0"), (a1, "f1")):
                    fd = (getattr(plus, key) - getattr(minus, key)) / (2 * h)
                    an = getattr(tan, attr) if tan is not None else None
                    # trial index of the analytic array: component j (and L for gradients)
                    if an is None:
                        an_slice = np.zeros_like(fd)
                    else:
                        sel = idx if var in ("u", "gu") else ((0,) + idx if var == "gp" else (0,))
                        an_slice = an[(Ellipsis,) + tuple(sel)]
                    err = np.abs(fd - an_slice).max()
                    assert err < 1e-7 * (1.0 + np.abs(an_slice).max()), (eq, var, idx, attr, err)


def test_hydrostatic_column_has_no_flux():
    """p = rho_w |g| depth, undeformed: Darcy flux vanishes; momentum sees P_total = -p 1."""
    nq, d = 3, 2
    params = BiotParameters(rho=2000.0, gravity=(0.0, -9.81), n0=0.3, beta_w=0.0, mobility=1e-9)
    z = np.array([0.0, -1.0, -5.0])
    p = -1000.0 * 9.81 * z
    gp = np.tile([0.0, -1000.0 * 9.81], (nq, 1))
    zero = np.zeros((nq, d, d))
    mass = mass_forms(zero, zero, p, np.zeros(nq), gp, params)
    assert np.allclose(mass.f1, 0.0, atol=1e-20) and np.allclose(mass.f0, 0.0)
    st = update_stress(zero, zero, np.zeros((nq, 3, 3)), {}, Hooke(1e6, 0.3), "jaumann")
    mom = momentum_forms(st, params, p=p)
    assert np.allclose(mom.f1, -p[:, None, None] * np.eye(2))
    assert np.allclose(mom.f0, [0.0, 2000.0 * 9.81])


def test_storage_uses_current_porosity():
    """J n^ = J - 1 + n0 (n^ = 1 - (1 - n0)/J): a 10 % volume loss with n0 = 0.3."""
    params = BiotParameters(rho=1.0, gravity=(0.0, 0.0), n0=0.3, beta_w=1.0, mobility=0.0)
    gu = np.array([[[-0.1, 0.0], [0.0, 0.0]]])
    m = mass_forms(gu, np.zeros((1, 2, 2)), np.zeros(1), np.ones(1), np.zeros((1, 2)), params)
    J = 0.9
    assert np.isclose(m.f0[0, 0], J * (1 - (1 - 0.3) / J))


def test_drained_static_momentum_has_no_pressure_or_inertia():
    st = update_stress(
        np.zeros((2, 3, 3)),
        0.01 * np.ones((2, 3, 3)),
        np.zeros((2, 3, 3)),
        {},
        Hooke(1e6, 0.3),
        "jaumann",
    )
    params = BiotParameters(rho=1800.0, gravity=(0.0, 0.0, 0.0))
    mom = momentum_forms(st, params)
    assert mom.dp is None and mom.du.d0 is None
    assert np.array_equal(mom.f1, st.P) and np.allclose(mom.f0, 0.0)


def test_darcy_mobility_conversion():
    assert np.isclose(darcy_mobility(hydraulic_conductivity=1e-6), 1e-6 / (1000.0 * 9.81))
    assert darcy_mobility(intrinsic_mobility=1e-10) == 1e-10
    with pytest.raises(ValueError, match="exactly one"):
        darcy_mobility()
    with pytest.raises(ValueError, match="exactly one"):
        darcy_mobility(hydraulic_conductivity=1.0, intrinsic_mobility=1.0)


def test_packed_layout_matches_the_assembler_slots():
    x, ref, sig, params = _setup(2)
    mom, mass = _forms(x, ref, sig, params, True, "jaumann")
    f = mass.packed()
    assert f.shape == (4, 1, 3) and np.array_equal(f[:, :, 0], mass.f0)
    a = mom.packed_tangent("u")
    assert a.shape == (4, 2, 3, 2, 3)
    assert np.array_equal(a[:, :, 0, :, 0], mom.du.d0)
    assert np.array_equal(a[:, :, 1:, :, 1:], mom.du.d1g)
    b = mass.packed_tangent("u")
    assert np.array_equal(b[:, :, 0, :, 1:], mass.du.d0g)
    c = mom.packed_tangent("p")
    assert c.shape == (4, 2, 3, 1, 3) and np.array_equal(c[:, :, 1:, :, 0], mom.dp.d1)


@pytest.mark.parametrize("rate", ["jaumann", "small"])
@pytest.mark.parametrize("d", [2, 3])
def test_compiled_momentum_packing_equals_numpy(d, rate):
    """momentum_packed: the numba kernels equal momentum_forms + packed / packed_tangent."""
    from dolfinx_meshfree.physics.biot import momentum_packed

    finite = rate != "small"
    x, ref, sig, params = _setup(d, nq=7)
    st = update_stress(ref["gu"], x["gu"], sig, {}, Hooke(10.0, 0.2), rate)
    rho_q = np.linspace(1.5, 2.5, 7)  # per-point density, as the zoned dam has
    zoned = BiotParameters(rho=rho_q, gravity=params.gravity)
    for prm in (params, zoned):
        for p, accel in ((None, None), (x["p"], None), (None, x["u"]), (x["p"], x["u"])):
            kw = dict(p=p, accel=accel, c_mass=C_MASS, finite=finite)
            f, tan = momentum_packed(st, prm, **kw)
            f_ref, tan_ref = momentum_packed(st, prm, backend="numpy", **kw)
            exact = p is None  # drained: the same operations; coupled: F^-1 closed form
            for ours, theirs in ((f, f_ref), (tan("u"), tan_ref("u")), (tan("p"), tan_ref("p"))):
                assert ours.shape == theirs.shape
                if exact:
                    assert np.array_equal(ours, theirs)
                else:
                    assert np.allclose(ours, theirs, rtol=1e-13, atol=1e-13 * np.abs(theirs).max())


@pytest.mark.parametrize("rate", ["jaumann", "small"])
@pytest.mark.parametrize("d", [2, 3])
def test_compiled_mass_packing_equals_numpy(d, rate):
    """mass_packed: the numba kernel equals mass_forms + packed / packed_tangent."""
    from dolfinx_meshfree.physics.biot import mass_packed

    finite = rate != "small"
    x, ref, _, params = _setup(d, nq=7)
    rng = np.random.default_rng(3)
    grad_v, pdot = rng.standard_normal((7, d, d)), rng.standard_normal(7)
    zoned = BiotParameters(  # per-point fields, as the zoned dam has
        rho=2.0, gravity=params.gravity, n0=np.linspace(0.2, 0.4, 7), beta_w=0.5,
        mobility=np.linspace(0.5, 0.9, 7), rho_w=np.linspace(1.0, 1.5, 7),
    )
    for prm in (params, zoned):
        args = (x["gu"], grad_v, x["p"], pdot, x["gp"], prm, C_DAMP, C_STOR, finite)
        f, tan = mass_packed(*args)
        f_ref, tan_ref = mass_packed(*args, backend="numpy")
        for ours, theirs in ((f, f_ref), (tan("u"), tan_ref("u")), (tan("p"), tan_ref("p"))):
            assert ours.shape == theirs.shape
            assert np.allclose(ours, theirs, rtol=1e-13, atol=1e-13 * np.abs(theirs).max())
