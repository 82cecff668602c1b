"""Pointwise integrands of the total-Lagrangian u-p weak forms (3.115) and (3.117).

An assembler turns the arrays returned here into a residual and a tangent::

    R_a = Phi_a^T (w f0) + sum_K dPhi_K^T (w f1[:, :, K])
    K_ab = Phi_a^T (w d0) Phi_b + Phi_a^T (w d0g_L) dPhi_L + dPhi_K^T (w d1_K) Phi_b
           + dPhi_K^T (w d1g_KL) dPhi_L

(test field a, trial field b, components contracted per point; see :class:`FieldTangent`).
All arrays have a leading quadrature axis; ``d`` is the space dimension (2: plane strain,
3D tensors embedded with F_zz = 1); gradients are with respect to X on Omega_0.

Sign conventions (README.md): compression negative, p > 0 in compression, sigma = sigma' - p 1.
Units: SI; pore pressure in Pa, permeability as the mobility K^ = k/mu [m^2/(Pa s)] made once
by :func:`darcy_mobility`.

Momentum (3.115), test function u^ (components i, reference gradient index K)::

    f0_i  = rho0 (a_i - g_i)
    f1_iK = P'_iK - p J F^-T_iK                   (total first Piola-Kirchhoff stress)

Mass (3.117), test function p^ (one component)::

    f0 = J F^-T : Grad v + J n^ beta_w pdot,      J n^ = J - 1 + n0   (n^ = 1 - (1 - n0)/J)
    f1_K = J K^ (C^-1 Grad p - rho_w F^-1 g)_K    (minus the Lagrangian Darcy flux Q)

The boundary terms (total traction T, inflow Phi = -Q.N) are the assembler's. The time
derivatives come from Newmark: a = a(u), v = v(u), pdot = pdot(p) with d a/du = c_mass,
d v/du = c_damping, d pdot/dp = c_storage (:func:`~dolfinx_meshfree.solvers.newmark.
tangent_coefficients`); the derivatives below are total derivatives through those relations,
i.e. the full Newton tangent (3.146) plus the U-derivatives the thesis's modified Newton drops.
``finite=False`` gives the small-strain u-p model (F = 1 in every geometric factor).
The mass equation is not multiplied by the thesis's -beta dt/gamma (apply
:func:`~dolfinx_meshfree.solvers.newmark.mass_equation_scale` to both f and its derivatives if a
symmetric Jacobian is wanted).

**Per-point material fields.** ``rho``, ``n0``, ``beta_w``, ``mobility`` and ``rho_w`` of
:class:`BiotParameters` are each a scalar (the whole mesh) or an array of shape (nq,) holding
one value per cell quadrature point (zoned materials, e.g. the dam's core and shells). The
forms below multiply point by point; a scalar gives the same floating-point operations as
before the fields existed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.physics.kinematics import deformation_gradient
from dolfinx_meshfree.physics.stress_update import StressUpdate

try:  # numba is a declared dependency; without it momentum_packed runs the numpy reference
    from dolfinx_meshfree.physics import _biot_jit
except ImportError:  # pragma: no cover
    _biot_jit = None

__all__ = [
    "POINT_FIELDS",
    "BiotParameters",
    "FieldTangent",
    "PointForms",
    "darcy_mobility",
    "mass_forms",
    "momentum_forms",
    "mass_packed",
    "momentum_packed",
]

Array = npt.NDArray[np.float64]

_I3 = np.eye(3)


def darcy_mobility(
    *,
    hydraulic_conductivity: float | None = None,
    intrinsic_mobility: float | None = None,
    rho_w: float = 1000.0,
    g: float = 9.81,
) -> float:
    """Darcy mobility K^ = k/mu [m^2/(Pa s)] of (3.11)/(3.117), from exactly one input.

    Args:
        hydraulic_conductivity: k_h [m/s]; converted as K^ = k_h / (rho_w g).
        intrinsic_mobility: k/mu [m^2/(Pa s)], returned unchanged.
        rho_w: Water density [kg/m^3] (conversion only).
        g: Gravity magnitude [m/s^2] (conversion only).

    Raises:
        ValueError: Not exactly one of the two inputs, or a negative value.
    """
    if (hydraulic_conductivity is None) == (intrinsic_mobility is None):
        raise ValueError(
            "darcy_mobility: give exactly one of hydraulic_conductivity [m/s] or "
            "intrinsic_mobility = k/mu [m^2/(Pa s)]."
        )
    value = hydraulic_conductivity if intrinsic_mobility is None else intrinsic_mobility
    if value < 0:
        raise ValueError(f"darcy_mobility: permeability must be >= 0, got {value}.")
    if intrinsic_mobility is not None:
        return float(intrinsic_mobility)
    return float(hydraulic_conductivity) / (rho_w * g)


#: BiotParameters fields that may be per-point arrays (nq,): name -> (lower bound, upper bound,
#: upper bound excluded) and unit, for the validation messages.
POINT_FIELDS = {
    "rho": (0.0, np.inf, False, "kg/m^3"),
    "n0": (0.0, 1.0, True, "-"),
    "beta_w": (0.0, np.inf, False, "1/Pa"),
    "mobility": (0.0, np.inf, False, "m^2/(Pa s)"),
    "rho_w": (0.0, np.inf, False, "kg/m^3"),
}


@dataclass(frozen=True, eq=False)
class BiotParameters:
    """Material data of the u-p model (SI).

    Each of ``rho``, ``n0``, ``beta_w``, ``mobility`` and ``rho_w`` is a scalar (the whole mesh)
    or an array of shape (nq,) with one value per cell quadrature point, in the order of
    :func:`~dolfinx_meshfree.quadrature.cell_quadrature` at the driver's ``quad_degree``
    (the driver checks the length). Arrays are copied once and made read-only.

    Attributes:
        rho: Reference mixture density rho_sat (saturated) or rho (drained) [kg/m^3]; the TL
            inertia and gravity use it unchanged (3.17), (3.127).
        gravity: Body acceleration g in reference coordinates [m/s^2], length d (zeros: none).
        n0: Initial porosity [-].
        beta_w: Fluid compressibility [1/Pa] (water at 20 C: 4.6e-10 1/Pa).
        mobility: K^ = k/mu [m^2/(Pa s)], see :func:`darcy_mobility`.
        rho_w: Fluid density [kg/m^3] of the Darcy weight term rho_w g of (3.117).

    Raises:
        InputError (a ValueError): a field is not a scalar or a 1-D array, is not finite, is
            out of range (rho, beta_w, mobility, rho_w >= 0; 0 <= n0 < 1), or arrays of
            different lengths are given; gravity has not 2 or 3 components.
    """

    rho: float | Array
    gravity: tuple[float, ...]
    n0: float | Array = 0.0
    beta_w: float | Array = 0.0
    mobility: float | Array = 0.0
    rho_w: float | Array = 1000.0

    def __post_init__(self) -> None:
        if len(self.gravity) not in (2, 3):
            raise InputError(
                f"BiotParameters: gravity must have 2 or 3 components, got {self.gravity}."
            )
        sizes = {}
        for name, (lo, hi, open_hi, unit) in POINT_FIELDS.items():
            value = getattr(self, name)
            if np.ndim(value) == 0:
                try:
                    x = float(value)
                except (TypeError, ValueError):
                    raise InputError(
                        f"BiotParameters: {name}={value!r} is not a number [{unit}]."
                    ) from None
                bad = not np.isfinite(x) or x < lo or (x >= hi if open_hi else x > hi)
                if bad:
                    raise InputError(
                        f"BiotParameters: {name}={value} [{unit}] is out of range; need "
                        f"{lo:g} <= {name} {'<' if open_hi else '<='} {hi:g} (finite)."
                    )
                continue
            arr = value
            if not (isinstance(arr, np.ndarray) and arr.dtype == np.float64
                    and not arr.flags.writeable):
                try:
                    arr = np.array(value, dtype=np.float64)
                except (TypeError, ValueError):
                    raise InputError(
                        f"BiotParameters: {name} must be a number or an array of numbers "
                        f"[{unit}]."
                    ) from None
                arr.setflags(write=False)
            if arr.ndim != 1 or arr.size == 0:
                raise InputError(
                    f"BiotParameters: {name} must be a scalar or an array of shape (nq,) (one "
                    f"value per cell quadrature point), got shape {np.shape(value)}."
                )
            finite = np.isfinite(arr)
            if not finite.all():
                i = int(np.flatnonzero(~finite)[0])
                raise InputError(
                    f"BiotParameters: {name} has {int((~finite).sum())} non-finite values "
                    f"(first at point {i}: {arr[i]})."
                )
            out = (arr < lo) | ((arr >= hi) if open_hi else (arr > hi))
            if out.any():
                i = int(np.flatnonzero(out)[0])
                raise InputError(
                    f"BiotParameters: {name} [{unit}] must satisfy {lo:g} <= {name} "
                    f"{'<' if open_hi else '<='} {hi:g}; {int(out.sum())} points do not (first: "
                    f"point {i}, {name} = {arr[i]:g})."
                )
            object.__setattr__(self, name, arr)
            sizes[name] = arr.size
        if len(set(sizes.values())) > 1:
            raise InputError(
                f"BiotParameters: per-point fields of different lengths {sizes}; give one value "
                "per cell quadrature point for each."
            )

    @property
    def npoints(self) -> int | None:
        """Length of the per-point fields, None if every field is a scalar."""
        for name in POINT_FIELDS:
            value = getattr(self, name)
            if np.ndim(value) == 1:
                return int(value.size)
        return None

    @property
    def pointwise(self) -> bool:
        """True when at least one field is a per-point array."""
        return self.npoints is not None

    def check_points(self, nq: int, where: str = "") -> None:
        """InputError unless the per-point fields (if any) have ``nq`` values."""
        n = self.npoints
        if n is not None and n != nq:
            raise InputError(
                f"BiotParameters: the per-point fields have {n} values but {where or 'there are'}"
                f" {nq} quadrature points; give one value per point of "
                "cell_quadrature(mesh, quad_degree) (same quad_degree as the run)."
            )

    def at_points(self, name: str, nq: int) -> Array:
        """Field ``name`` as an array (nq,) (a scalar broadcast, read-only)."""
        if name not in POINT_FIELDS:
            raise KeyError(name)
        self.check_points(nq)
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (nq,))


def _pt(value: float | Array, ndim: int) -> float | Array:
    """A scalar unchanged, a per-point array (nq,) shaped (nq, 1, ..., 1) for ``ndim`` axes."""
    if np.ndim(value) == 0:
        return value
    return np.reshape(value, (-1,) + (1,) * ndim)


@dataclass(frozen=True)
class FieldTangent:
    """Derivatives of one equation's (f0, f1) with respect to one trial field b.

    ``ci``/``cb`` are the component counts of the test/trial fields (d for u, 1 for p).
    ``None`` means identically zero.

    Attributes:
        d0: df0_i / db_j, (nq, ci, cb).
        d0g: df0_i / d(Grad b)_jL, (nq, ci, cb, d).
        d1: df1_iK / db_j, (nq, ci, d, cb).
        d1g: df1_iK / d(Grad b)_jL, (nq, ci, d, cb, d).
    """

    d0: Array | None = None
    d0g: Array | None = None
    d1: Array | None = None
    d1g: Array | None = None


@dataclass(frozen=True)
class PointForms:
    """Integrands of one equation and their derivatives with respect to u and p.

    Attributes:
        f0: Value integrand, (nq, ci).
        f1: Gradient integrand, (nq, ci, d).
        du: :class:`FieldTangent` with respect to u (cb = d).
        dp: :class:`FieldTangent` with respect to p (cb = 1), None in drained mode.
    """

    f0: Array
    f1: Array
    du: FieldTangent
    dp: FieldTangent | None

    def packed(self) -> Array:
        """Integrands in the assembler's slot layout ``f (nq, c, 1 + d)``: [f0, f1]."""
        return np.concatenate([self.f0[:, :, None], self.f1], axis=2)

    def packed_tangent(self, field: str) -> Array:
        """Tangent block in the assembler's layout ``a (nq, c_test, 1 + d, c_trial, 1 + d)``.

        Slot 0 is the value, slots 1..d the reference gradient, on both sides
        (:mod:`dolfinx_meshfree.assembly`).

        Args:
            field: ``"u"`` (c_trial = d) or ``"p"`` (c_trial = 1).
        """
        if field not in ("u", "p"):
            raise ValueError(f"packed_tangent: field must be 'u' or 'p', got {field!r}.")
        nq, ci, d = self.f1.shape
        cb = d if field == "u" else 1
        a = np.zeros((nq, ci, 1 + d, cb, 1 + d))
        t = self.du if field == "u" else self.dp
        if t is None:
            return a
        if t.d0 is not None:
            a[:, :, 0, :, 0] = t.d0
        if t.d0g is not None:
            a[:, :, 0, :, 1:] = t.d0g
        if t.d1 is not None:
            a[:, :, 1:, :, 0] = t.d1
        if t.d1g is not None:
            a[:, :, 1:, :, 1:] = t.d1g
        return a


def _embed_vector(x: Array, nq: int) -> Array:
    v = np.zeros((nq, 3))
    x = np.broadcast_to(np.asarray(x, dtype=np.float64), (nq, np.shape(x)[-1]))
    v[:, : x.shape[1]] = x
    return v


def _d_JFiT(J: Array, Fi: Array) -> Array:
    """d(J F^-T)_iJ / dH_kL = J (Fi_Lk Fi_Ji - Fi_Jk Fi_Li), (nq, 3, 3, 3, 3)."""
    return J[:, None, None, None, None] * (
        np.einsum("qlk,qji->qijkl", Fi, Fi) - np.einsum("qjk,qli->qijkl", Fi, Fi)
    )


def momentum_forms(
    stress: StressUpdate,
    params: BiotParameters,
    p: Array | None = None,
    accel: Array | None = None,
    c_mass: float = 0.0,
    finite: bool = True,
) -> PointForms:
    """Momentum integrands of (3.115) and their derivatives.

    Args:
        stress: Result of :func:`~dolfinx_meshfree.physics.stress_update.update_stress`
            (P' and A = dP'/dGrad u; its F is used for the pressure term).
        params: Material data (rho, gravity); rho scalar or per point (nq,).
        p: Pore pressure at the points, (nq,) [Pa]; None: drained / single phase.
        accel: Acceleration a at the points, (nq, d) [m/s^2]; None: static (no inertia).
        c_mass: d a / d u of the time scheme (1/(beta dt^2)); ignored when accel is None.
        finite: False: small-strain model (pressure term -p 1).

    Returns:
        :class:`PointForms` with f0 (nq, d), f1 (nq, d, d).
    """
    d = len(params.gravity)
    nq = stress.P.shape[0]
    params.check_points(nq, "the stress update has")
    g = np.asarray(params.gravity, dtype=np.float64)
    rho = params.rho
    f0 = np.broadcast_to(-_pt(rho, 1) * g, (nq, d)).copy()
    d0 = None
    if accel is not None:
        f0 += _pt(rho, 1) * np.asarray(accel)
        d0 = np.broadcast_to(_pt(rho * c_mass, 2) * np.eye(d), (nq, d, d)).copy()
    f1 = stress.P[:, :d, :d].copy()
    d1g = stress.A[:, :d, :d, :d, :d].copy()
    dp = None
    if p is not None:
        p = np.asarray(p, dtype=np.float64)
        if finite:
            F = stress.F
            Fi = np.linalg.inv(F)
            J = np.linalg.det(F)
            JFiT = J[:, None, None] * np.swapaxes(Fi, 1, 2)
            d1g -= p[:, None, None, None, None] * _d_JFiT(J, Fi)[:, :d, :d, :d, :d]
        else:
            JFiT = np.broadcast_to(_I3, (nq, 3, 3))
        f1 -= p[:, None, None] * JFiT[:, :d, :d]
        dp = FieldTangent(d1=-JFiT[:, :d, :d, None].copy())
    return PointForms(f0, f1, FieldTangent(d0=d0, d1g=d1g), dp)


def momentum_packed(
    stress: StressUpdate,
    params: BiotParameters,
    p: Array | None = None,
    accel: Array | None = None,
    c_mass: float = 0.0,
    finite: bool = True,
    backend: str = "numba",
) -> tuple[Array, Callable[[str], Array]]:
    """Momentum integrands (3.115) in the assembler's layout, the tangent on demand.

    The same terms as :func:`momentum_forms` (same arguments) followed by
    :meth:`PointForms.packed` and :meth:`PointForms.packed_tangent`, which are the numpy
    reference (``backend="numpy"``); ``"numba"`` (default) writes them point by point with the
    kernels of :mod:`~dolfinx_meshfree.physics._biot_jit`.

    Returns:
        ``f`` (nq, d, 1 + d) and ``tangent(field)``, which returns the block
        ``a (nq, d, 1 + d, c, 1 + d)`` for ``field`` = ``"u"`` (c = d) or ``"p"`` (c = 1);
        called only when a tangent is assembled.
    """
    if backend not in ("numba", "numpy"):
        raise ValueError(f"Unknown backend {backend!r}; choose numba or numpy.")
    if backend == "numpy" or _biot_jit is None:
        forms = momentum_forms(stress, params, p=p, accel=accel, c_mass=c_mass, finite=finite)
        return forms.packed(), forms.packed_tangent
    d = len(params.gravity)
    nq = stress.P.shape[0]
    params.check_points(nq, "the stress update has")
    g = np.asarray(params.gravity, dtype=np.float64)
    rho = np.broadcast_to(np.asarray(params.rho, dtype=np.float64), (nq,))
    use_accel, use_p = accel is not None, p is not None
    accel_q = np.ascontiguousarray(accel, dtype=np.float64) if use_accel else np.zeros((1, d))
    p_q = np.ascontiguousarray(p, dtype=np.float64) if use_p else np.zeros(1)
    P, F = np.ascontiguousarray(stress.P), np.ascontiguousarray(stress.F)
    f = np.empty((nq, d, 1 + d))
    _biot_jit.momentum_residual(P, F, rho, g, accel_q, use_accel, p_q, use_p, finite, f)

    def tangent(field: str) -> Array:
        if field not in ("u", "p"):
            raise ValueError(f"tangent: field must be 'u' or 'p', got {field!r}.")
        a_u = np.zeros((nq, d, 1 + d, d, 1 + d))
        a_p = np.zeros((nq, d, 1 + d, 1, 1 + d) if use_p else (1, d, 1 + d, 1, 1 + d))
        rho_c = rho * c_mass if use_accel else rho
        _biot_jit.momentum_tangent(
            np.ascontiguousarray(stress.A), F, rho_c, use_accel, p_q, use_p, finite, a_u, a_p
        )
        if field == "u":
            return a_u
        return a_p if use_p else np.zeros((nq, d, 1 + d, 1, 1 + d))

    return f, tangent


def mass_forms(
    grad_u: Array,
    grad_v: Array,
    p: Array,
    pdot: Array,
    grad_p: Array,
    params: BiotParameters,
    c_damping: float = 0.0,
    c_storage: float = 0.0,
    finite: bool = True,
) -> PointForms:
    """Fluid mass integrands of (3.117) and their derivatives.

    Args:
        grad_u: Grad u, (nq, d, d).
        grad_v: Grad of the solid velocity, (nq, d, d) [1/s] (from GN22, or GN11 on u in
            quasi-static runs).
        p: Pore pressure, (nq,) [Pa] (kept in the signature for symmetry; f does not depend on p
            itself).
        pdot: dp/dt, (nq,) [Pa/s].
        grad_p: Grad p, (nq, d) [Pa/m].
        params: Material data (n0, beta_w, mobility, rho_w: scalars or per point (nq,);
            gravity).
        c_damping: d v / d u of the time scheme (gamma/(beta dt)).
        c_storage: d pdot / d p of the time scheme (1/(theta dt)).
        finite: False: small-strain model (F = 1: div v + n0 beta_w pdot, K^ (Grad p - rho_w g)).

    Returns:
        :class:`PointForms` with f0 (nq, 1), f1 (nq, 1, d).
    """
    grad_u = np.asarray(grad_u, dtype=np.float64)
    nq, d = grad_u.shape[0], grad_u.shape[1]
    params.check_points(nq, "grad_u has")
    n0, beta_w, K, rho_w = params.n0, params.beta_w, params.mobility, params.rho_w
    F = deformation_gradient(grad_u) if finite else np.broadcast_to(_I3, (nq, 3, 3))
    Gv = deformation_gradient(grad_v) - _I3
    Gp = _embed_vector(grad_p, nq)
    g = _embed_vector(params.gravity, nq)
    pdot = np.asarray(pdot, dtype=np.float64)
    Fi = np.linalg.inv(F)
    J = np.linalg.det(F)
    Ci = Fi @ np.swapaxes(Fi, 1, 2)
    JFiT = J[:, None, None] * np.swapaxes(Fi, 1, 2)
    Jn = J - 1.0 + n0  # J n^ with n^ = 1 - (1 - n0)/J
    f0 = np.einsum("qij,qij->q", JFiT, Gv) + Jn * beta_w * pdot
    w = Ci @ Gp[..., None]  # C^-1 Grad p
    flux = J[:, None] * _pt(K, 1) * (w[..., 0] - _pt(rho_w, 1) * (Fi @ g[..., None])[..., 0])
    # derivatives with respect to u (through Grad u and, via Newmark, Grad v)
    d0g_u = c_damping * JFiT
    if finite:
        d0g_u = d0g_u + _pt(beta_w, 2) * pdot[:, None, None] * JFiT  # d(J n^) = dJ
        d0g_u += np.einsum("qij,qijkl->qkl", Gv, _d_JFiT(J, Fi))
        # d(J C^-1)_IJ/dH_kL = J Fi_Lk Ci_IJ - J (Fi_Ik Ci_LJ + Ci_IL Fi_Jk), contracted with Grad p
        dJCi_gp = (
            np.einsum("qlk,qi->qikl", Fi, w[..., 0])
            - np.einsum("qik,ql->qikl", Fi, w[..., 0])
            - np.einsum("qil,qjk,qj->qikl", Ci, Fi, Gp)
        )
        # d(J F^-1)_Ij/dH_kL = J (Fi_Lk Fi_Ij - Fi_Ik Fi_Lj), contracted with g
        Fig = (Fi @ g[..., None])[..., 0]
        dJFi_g = np.einsum("qlk,qi->qikl", Fi, Fig) - np.einsum("qik,ql->qikl", Fi, Fig)
        d1g_u = (K * J)[:, None, None, None] * (dJCi_gp - _pt(rho_w, 3) * dJFi_g)
    else:
        d1g_u = np.zeros((nq, 3, 3, 3))
    du = FieldTangent(d0g=d0g_u[:, None, :d, :d].copy(), d1g=d1g_u[:, None, :d, :d, :d].copy())
    dp = FieldTangent(
        d0=(Jn * beta_w * c_storage)[:, None, None],
        d1g=(K * J)[:, None, None, None, None] * Ci[:, None, :d, None, :d],
    )
    return PointForms(f0[:, None], flux[:, None, :d], du, dp)


def mass_packed(
    grad_u: Array,
    grad_v: Array,
    p: Array,
    pdot: Array,
    grad_p: Array,
    params: BiotParameters,
    c_damping: float = 0.0,
    c_storage: float = 0.0,
    finite: bool = True,
    backend: str = "numba",
) -> tuple[Array, Callable[[str], Array]]:
    """Fluid mass integrands (3.117) in the assembler's layout, the tangent on demand.

    The same terms as :func:`mass_forms` (same arguments) followed by
    :meth:`PointForms.packed` / :meth:`PointForms.packed_tangent` (the numpy reference,
    ``backend="numpy"``); ``"numba"`` (default) evaluates them point by point with
    :func:`~dolfinx_meshfree.physics._biot_jit.mass_point` (equal to round-off).

    Returns:
        ``f`` (nq, 1, 1 + d) and ``tangent(field)``, the block ``a (nq, 1, 1 + d, c, 1 + d)``
        for ``field`` = ``"u"`` (c = d) or ``"p"`` (c = 1).
    """
    if backend not in ("numba", "numpy"):
        raise ValueError(f"Unknown backend {backend!r}; choose numba or numpy.")
    if backend == "numpy" or _biot_jit is None:
        forms = mass_forms(grad_u, grad_v, p, pdot, grad_p, params, c_damping, c_storage, finite)
        return forms.packed(), forms.packed_tangent
    grad_u = np.asarray(grad_u, dtype=np.float64)
    nq, d = grad_u.shape[0], grad_u.shape[1]
    params.check_points(nq, "grad_u has")
    fields = [
        np.broadcast_to(np.asarray(getattr(params, k), dtype=np.float64), (nq,))
        for k in ("n0", "beta_w", "mobility", "rho_w")
    ]
    args = (
        grad_u,
        np.asarray(grad_v, dtype=np.float64),
        np.asarray(grad_p, dtype=np.float64),
        np.asarray(pdot, dtype=np.float64),
        *fields,
        np.asarray(params.gravity, dtype=np.float64),
        float(c_damping),
        float(c_storage),
        bool(finite),
    )
    f = np.empty((nq, 1, 1 + d))
    none = np.zeros((1, 1, 1 + d, 1, 1 + d))
    _biot_jit.mass_point(*args, False, f, none, none)
    blocks: dict[str, Array] = {}

    def tangent(field: str) -> Array:
        if field not in ("u", "p"):
            raise ValueError(f"tangent: field must be 'u' or 'p', got {field!r}.")
        if not blocks:  # both blocks in one pass, on the first request
            blocks["u"] = np.zeros((nq, 1, 1 + d, d, 1 + d))
            blocks["p"] = np.zeros((nq, 1, 1 + d, 1, 1 + d))
            _biot_jit.mass_point(*args, True, np.empty((nq, 1, 1 + d)), blocks["u"], blocks["p"])
        return blocks[field]

    return f, tangent

