# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Infinite plate with a circular hole (Kirsch), quarter model
#
# This scene illustrates how to:
# - build a graded gmsh mesh with named boundaries,
# - solve plane-strain linear elasticity with any space (FE or meshfree) through the one
#   assembler, with Neumann tractions from the exact solution,
# - measure the thesis's error indicators (2.27)-(2.29) and the energy-norm error.
#
# A plate under uniaxial traction $T_x$ with a hole of radius $a$; by symmetry the quarter
# $[0, L]^2 \setminus B(0, a)$ with $u_x = 0$ on $x = 0$ and $u_y = 0$ on $y = 0$, tractions
# $\sigma n$ of the exact solution on $x = L$ and $y = L$, the hole traction-free (thesis §2.3.3,
# eq. (2.30)-(2.31)). Defaults (the thesis leaves them to a figure): $a = 1$, $L = 5$,
# $T_x = 1$ Pa, $E = 1000$ Pa, $\nu = 0.3$, plane strain ($\kappa = 3 - 4\nu$).

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.scenes._patch import Dirichlet, Integration
from dolfinx_meshfree.scenes._patch import solver_options as _solver_options

NAME = "plate-hole"
SUMMARY = "Kirsch plate with a hole, quarter model, plane strain (thesis §2.3.3)"
REQUIRED_GROUPS = ("domain", "left", "bottom", "right", "top", "hole")
#: A displacement beyond the plate side is not a small-strain result (scenes.check_plausible).
PLAUSIBILITY = {"size": "length", "load": "traction", "metrics": ("max_displacement",),
                "hint": " or raise E"}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    mesh_size: float = spec(
        0.5, "m", "(0, inf)", "element size at the outer edges (1/3 at the hole)")
    cell: Literal["triangle", "quadrilateral"] = "triangle"
    quad_degree: int = 0  # 0: 2 * FE degree (meshfree: 2 * basis order + 2)
    hole_radius: float = spec(1.0, "m", "(0, 1e5]", "hole radius a (< length)")
    length: float = spec(5.0, "m", "(0, 1e5]", "quarter-plate side L")
    traction: float = spec(1.0, "Pa", "[-1e12, 1e12]", "far-field traction T_x")
    E: float = 1000.0  # Young's modulus [Pa]
    nu: float = 0.3  # Poisson's ratio
    dirichlet: Dirichlet = "auto"  # essential-BC technique (solvers/static.py)
    nitsche_alpha: float = 100.0  # Nitsche/penalty factor: beta = alpha E / h
    integration: Integration = "gauss"  # integration technique (dolfinx_meshfree/integration.py)
    grid_cells: tuple[int, ...] = ()  # background grid cells per direction (integration=grid)
    ramp: Literal["linear", "smooth"] = "smooth"  # FE-coupling ramp
    fe_exclude: bool = False  # FE couplings: exclude FE nodes from meshfree neighbourhoods

    def check(self) -> None:
        """Validate values."""
        if not (self.E > 0 and -1 < self.nu < 0.5):
            raise InputError(f"E={self.E}, nu={self.nu}: need E > 0 and -1 < nu < 0.5")
        if not 0 < self.hole_radius < self.length:
            raise InputError("need 0 < hole_radius < length")


def kirsch_stress(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Exact stresses (n, 2, 2), thesis (2.30)."""
    r = np.hypot(x[:, 0], x[:, 1])
    th = np.arctan2(x[:, 1], x[:, 0])
    a2, a4 = (p.hole_radius / r) ** 2, (p.hole_radius / r) ** 4
    c2, c4, s2, s4 = np.cos(2 * th), np.cos(4 * th), np.sin(2 * th), np.sin(4 * th)
    T = p.traction
    sxx = T * (1 - a2 * (1.5 * c2 + c4) + 1.5 * a4 * c4)
    syy = -T * (a2 * (0.5 * c2 - c4) + 1.5 * a4 * c4)
    sxy = -T * (a2 * (0.5 * s2 + s4) - 1.5 * a4 * s4)
    return np.stack([np.stack([sxx, sxy], -1), np.stack([sxy, syy], -1)], -2)


def kirsch_displacement(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Exact displacements (n, 2), thesis (2.31) read as polar components (digest §7.5)."""
    mu = p.E / (2 * (1 + p.nu))
    kappa = 3 - 4 * p.nu
    a = p.hole_radius
    r = np.hypot(x[:, 0], x[:, 1])
    th = np.arctan2(x[:, 1], x[:, 0])
    k = p.traction * a / (8 * mu)
    ux = k * (
        (r / a) * (kappa + 1) * np.cos(th)
        + (2 * a / r) * ((1 + kappa) * np.cos(th) + np.cos(3 * th))
        - (2 * a**3 / r**3) * np.cos(3 * th)
    )
    uy = k * (
        (r / a) * (kappa - 3) * np.sin(th)
        + (2 * a / r) * ((1 - kappa) * np.sin(th) + np.sin(3 * th))
        - (2 * a**3 / r**3) * np.sin(3 * th)
    )
    return np.stack([ux, uy], axis=1)


def kirsch_gradient(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Exact displacement gradient (n, 2, 2): central differences of (2.31) (error ~1e-10)."""
    h = 1e-5 * p.hole_radius
    g = np.empty((len(x), 2, 2))
    for k in range(2):  # d = 2 directions: a fixed small axis
        e = np.zeros(2)
        e[k] = h
        g[:, :, k] = (kirsch_displacement(x + e, p) - kirsch_displacement(x - e, p)) / (2 * h)
    return g


def mesh(p: Parameters, msh_path=None):
    """The graded quarter-plate mesh with groups ``REQUIRED_GROUPS``."""
    return build(
        builders.plate_hole,
        radius=p.hole_radius,
        length=p.length,
        mesh_size=p.mesh_size,
        cell=p.cell,
        msh_path=msh_path,
    )


def problem(p: Parameters):
    """Boundary data: symmetry on the axes, exact tractions on x = L and y = L."""
    from dolfinx_meshfree.solvers.boundary import Displacement, Traction

    zero = lambda x, t: np.zeros((len(x), 2))  # noqa: E731
    traction = lambda x, n, t: np.einsum("qij,qj->qi", kirsch_stress(x, p), n)  # noqa: E731
    dirichlet = [Displacement("left", (0,), zero), Displacement("bottom", (1,), zero)]
    tractions = [Traction("right", traction), Traction("top", traction)]
    return dirichlet, tractions


def solver_options(p: Parameters, method: str) -> dict:
    """Issue-4 solver keys."""
    return _solver_options(p, method)


def exact_displacement(x, p: Parameters):
    """Exact field for the error indicators."""
    return kirsch_displacement(x, p)


def exact_gradient(x, p: Parameters):
    """Exact gradient for the error indicators."""
    return kirsch_gradient(x, p)


def metrics(p: Parameters, tm, sol) -> dict[str, float]:
    """Stress concentration sigma_xx at (0, a) (exact 3 T_x), from the nearest quadrature point.

    Distributed: each rank's nearest point of its owned cells, the nearest over the ranks.
    """
    from dolfinx_meshfree.distributed import nearest_value
    from dolfinx_meshfree.physics.elastic import plane_strain_stress
    from dolfinx_meshfree.quadrature import cell_quadrature

    q = cell_quadrature(tm.mesh, 1, distributed=True)  # reduced below
    op1 = sol.space.operators(q)
    _, g1 = op1.interpolate(sol.coefficients)
    dist = np.hypot(q.x[:, 0], q.x[:, 1] - p.hole_radius)
    k = int(np.argmin(dist)) if dist.size else -1
    s = plane_strain_stress(g1[k : k + 1], p.E, p.nu)[0, 0, 0] if k >= 0 else np.nan
    sxx = nearest_value(dist[k] if k >= 0 else np.inf, float(s), tm.mesh.comm)
    return {"sigma_xx_at_hole_top": sxx, "sigma_xx_exact": 3.0 * p.traction}
