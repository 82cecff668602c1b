# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Timoshenko cantilever beam (classic meshfree benchmark)
#
# This scene illustrates how to:
# - solve plane-strain elasticity on a rectangle with any space (FE, meshfree, coupled),
# - impose the exact displacements on the clamped edge with any essential-BC technique,
# - load the free end with the exact parabolic shear traction by facet quadrature,
# - compare the tip deflection with the closed form.
#
# A beam of length $L$ and height $D$ (unit thickness) on $[0, L] \times [-D/2, D/2]$,
# clamped at $x = 0$, with a shear load $P$ [N/m] at $x = L$. The closed form of Timoshenko &
# Goodier (Theory of Elasticity, §21), with $I = D^3/12$ and, in plane strain,
# $\bar E = E/(1-\nu^2)$, $\bar\nu = \nu/(1-\nu)$:
#
# $$u_x = -\frac{P y}{6 \bar E I}\left[(6L - 3x)x + (2 + \bar\nu)(y^2 - D^2/4)\right],\quad
#   u_y = \frac{P}{6 \bar E I}\left[3\bar\nu y^2 (L - x) + (4 + 5\bar\nu)\frac{D^2 x}{4}
#   + (3L - x)x^2\right],$$
# $$\sigma_{xx} = -\frac{P (L - x) y}{I},\quad \sigma_{yy} = 0,\quad
#   \sigma_{xy} = \frac{P}{2I}\left(\frac{D^2}{4} - y^2\right).$$
#
# The load $t = \sigma n$ on $x = L$ points in $+y$ (resultant $P$), so the tip rises by
# $u_y(L, 0) = P L^3/(3 \bar E I) + (4 + 5\bar\nu) P D^2 L/(24 \bar E I)$. The exact
# displacements are imposed on the whole clamped edge (as in Belytschko et al. 1994), so the
# discrete problem has the closed form as its limit. Defaults: $L = 48$ m, $D = 12$ m,
# $E = 3\times10^7$ Pa, $\nu = 0.3$, $P = 1000$ N/m.

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.scenes._patch import Dirichlet, Integration
from dolfinx_meshfree.scenes._patch import solver_options as _solver_options

NAME = "cantilever"
SUMMARY = "Timoshenko cantilever, clamped at x = 0, parabolic shear at x = L, plane strain"
REQUIRED_GROUPS = ("domain", "bottom", "right", "top", "left")
#: A deflection beyond the beam length is not a small-strain result (scenes.check_plausible).
PLAUSIBILITY = {"size": "length", "load": "load", "metrics": ("max_displacement",),
                "hint": " or raise E"}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    length: float = spec(48.0, "m", "(0, 1e5]", "beam length L")
    height: float = spec(12.0, "m", "(0, 1e5]", "beam height D (unit thickness)")
    load: float = spec(1000.0, "N/m", "[-1e12, 1e12]", "end shear resultant P")
    E: float = 3.0e7  # Young's modulus [Pa]
    nu: float = 0.3  # Poisson's ratio
    mesh_size: float = spec(2.0, "m", "(0, inf)", "cell size (structured, <= height)")
    cell: Literal["triangle", "quadrilateral"] = "triangle"
    quad_degree: int = 0  # 0: 2 * FE degree (meshfree: 2 * basis order + 2)
    dirichlet: Dirichlet = "auto"  # essential-BC technique (solvers/static.py)
    nitsche_alpha: float = 100.0  # Nitsche/penalty factor: beta = alpha E / h
    integration: Integration = "gauss"
    grid_cells: tuple[int, ...] = ()  # background grid cells per direction (integration=grid)
    ramp: Literal["linear", "smooth"] = "smooth"  # FE-coupling ramp
    fe_exclude: bool = False  # FE couplings: exclude FE nodes from meshfree neighbourhoods

    def check(self) -> None:
        """Validate values."""
        if not (self.E > 0 and -1 < self.nu < 0.5 and self.length > 0 and self.height > 0):
            raise InputError("cantilever: need E > 0, -1 < nu < 0.5, length > 0, height > 0")
        if not 0 < self.mesh_size <= self.height:
            raise InputError(f"mesh_size={self.mesh_size}: give 0 < mesh_size <= height")


def _plane_strain(p: Parameters) -> tuple[float, float, float]:
    """(E_bar, nu_bar, I) of the plane-strain closed form."""
    return p.E / (1 - p.nu**2), p.nu / (1 - p.nu), p.height**3 / 12.0


def exact_displacement(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Closed-form displacements (n, 2) [m]."""
    E, nu, inertia = _plane_strain(p)
    L, D, P = p.length, p.height, p.load
    X, Y = x[:, 0], x[:, 1]
    ux = -P * Y / (6 * E * inertia) * ((6 * L - 3 * X) * X + (2 + nu) * (Y**2 - D**2 / 4))
    uy = (
        P
        / (6 * E * inertia)
        * (3 * nu * Y**2 * (L - X) + (4 + 5 * nu) * D**2 * X / 4 + (3 * L - X) * X**2)
    )
    return np.stack([ux, uy], axis=1)


def exact_gradient(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Closed-form displacement gradient (n, 2, 2), analytic derivatives of the above."""
    E, nu, inertia = _plane_strain(p)
    L, D, P = p.length, p.height, p.load
    X, Y = x[:, 0], x[:, 1]
    c = P / (6 * E * inertia)
    g = np.empty((len(x), 2, 2))
    g[:, 0, 0] = -c * Y * (6 * L - 6 * X)
    g[:, 0, 1] = -c * ((6 * L - 3 * X) * X + (2 + nu) * (3 * Y**2 - D**2 / 4))
    g[:, 1, 0] = c * (-3 * nu * Y**2 + (4 + 5 * nu) * D**2 / 4 + 6 * L * X - 3 * X**2)
    g[:, 1, 1] = c * 6 * nu * Y * (L - X)
    return g


def exact_stress(x: np.ndarray, p: Parameters) -> np.ndarray:
    """Closed-form stresses (n, 2, 2) [Pa]."""
    _, _, inertia = _plane_strain(p)
    X, Y = x[:, 0], x[:, 1]
    s = np.zeros((len(x), 2, 2))
    s[:, 0, 0] = -p.load * (p.length - X) * Y / inertia
    s[:, 0, 1] = s[:, 1, 0] = p.load / (2 * inertia) * (p.height**2 / 4 - Y**2)
    return s


def tip_deflection_exact(p: Parameters) -> float:
    """u_y(L, 0) of the closed form [m]."""
    return float(exact_displacement(np.array([[p.length, 0.0]]), p)[0, 1])


def mesh(p: Parameters, msh_path=None):
    """Structured rectangle [0, L] x [-D/2, D/2]."""
    nx = max(1, round(p.length / p.mesh_size))
    ny = max(1, round(p.height / p.mesh_size))
    return build(
        builders.rectangle,
        lx=p.length,
        ly=p.height,
        nx=nx,
        ny=ny,
        cell=p.cell,
        origin=(0.0, -p.height / 2),
        msh_path=msh_path,
    )


def problem(p: Parameters):
    """Exact displacements on x = 0, exact traction on x = L; top and bottom traction-free."""
    from dolfinx_meshfree.solvers.boundary import Displacement, Traction

    clamp = lambda x, t: exact_displacement(x, p)  # noqa: E731
    shear = lambda x, n, t: np.einsum("qij,qj->qi", exact_stress(x, p), n)  # noqa: E731
    return [Displacement("left", (0, 1), clamp)], [Traction("right", shear)]


def solver_options(p: Parameters, method: str) -> dict:
    """Issue-4 solver keys."""
    return _solver_options(p, method)


def metrics(p: Parameters, tm, sol) -> dict[str, float]:
    """Tip deflection u_y(L, 0) [m], its closed form, and the relative error [%]."""
    from dolfinx_meshfree.distributed import probe_values

    u = probe_values(tm.mesh, sol.space, sol.coefficients, np.array([[p.length, 0.0]]))
    exact = tip_deflection_exact(p)
    tip = float(u[0, 1])
    return {
        "tip_deflection": tip,
        "tip_deflection_exact": exact,
        "tip_error": 100.0 * abs(tip - exact) / abs(exact),
    }
