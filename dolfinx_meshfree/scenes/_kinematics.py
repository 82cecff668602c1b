"""Shared run of the finite-strain kinematics scenes (thesis §4.2): a homogeneous motion.

The unit square (one integration cell, 2x2 Gauss points, thesis L10758-11037) is driven by a
prescribed homogeneous motion x = F(t) X on its whole boundary; the one interior node is free.
Static, drained, hypoelastic Hooke (E = 250 kPa, nu = 0 by default), dt = 0.02 s. The
numerical Cauchy stress at the Gauss points and the displacements at the nodes are compared
with the closed forms of :mod:`dolfinx_meshfree.physics.closed_forms`:

* ``stress_error`` = max over time and points of max_ij |sigma_ij - sigma_ij^exact| / E,
* ``displacement_error`` = max over time and nodes of |u - u^exact| / max |u^exact|.

Meshfree spaces use the 3 x 3 node grid of the thesis (support h_max = 1.2 node spacings by
default: the meshfree ``support`` key),
boundary displacements imposed at the nodes (``dirichlet=strong``; exact here for every
linearly complete space because the motion is linear in X).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.solvers.boundary import Displacement
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate

REQUIRED_GROUPS = ("domain", "bottom", "top", "left", "right")
MESHFREE_DEFAULTS = {"support": 1.2}  # thesis h_max = 1.2 (node spacings)


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys) of the kinematics scenes; thesis values."""

    size: float = spec(1.0, "m", "(0, 1e5]", "side of the square")
    mesh_size: float = spec(1.0, "m", "(0, inf)", "integration cell size (= size: one cell)")
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    nodes_per_side: int = spec(3, "-", "[2, 300]", "meshfree node grid per side (thesis: 3 x 3)")
    quad_degree: int = spec(2, "-", "0 or [1, 30]", "Gauss degree (2: 2 x 2 on quadrilaterals)")
    E: float = spec(250.0, "kPa", "(0, 1e10]", "Young's modulus")
    nu: float = 0.0
    rate: str = "jaumann"
    newton: Literal["full", "modified"] = "full"
    dt: float = 0.02  # [s]
    t_end: float = 1.0  # [s]
SIDES = ("bottom", "right", "top", "left")


def mesh(p: Any, msh_path: str | None = None):
    """The unit square [0, size]^2 with cells of ``mesh_size`` (default: one cell)."""
    return build(
        builders.column, height=p.size, width=p.size, mesh_size=p.mesh_size, cell=p.cell,
        msh_path=msh_path,
    )


def _nodes(p: Any) -> np.ndarray:
    s = np.linspace(0.0, p.size, p.nodes_per_side)
    X, Y = np.meshgrid(s, s, indexing="xy")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def run_motion(
    p: Any,
    method: str,
    settings: Any,
    out: Path | None,
    F_of_t: Callable[[np.ndarray], np.ndarray],
    stress_of_t: Callable[[np.ndarray], np.ndarray] | None,
    name: str,
    component: tuple[int, int] = (0, 0),
) -> dict:
    """Drive the square with x = F(t) X and compare with ``stress_of_t`` (None: no reference)."""
    from dolfinx_meshfree.spaces import FE_METHODS, make_space

    t_all = time.perf_counter()
    t0 = time.perf_counter()
    tm = mesh(p)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    if method in FE_METHODS:
        space = make_space(method, tm.mesh)
    else:
        space = make_space(method, tm.mesh, settings, nodes=_nodes(p))
    t_space = time.perf_counter() - t0

    def exact_u(X: np.ndarray, t: float) -> np.ndarray:
        F = F_of_t(np.array([t]))[0, :2, :2]
        return X @ (F - np.eye(2)).T

    bcs = [Displacement(side, (0, 1), exact_u) for side in SIDES]
    model = Model(tm, space, Hooke(p.E * 1e3, p.nu), BiotParameters(rho=0.0, gravity=(0.0, 0.0)),
                  displacements=bcs)
    opt = Options(mode="static", rate=p.rate, newton=p.newton, quad_degree=p.quad_degree,
                  dirichlet="strong", quiet=True)
    coords = space.node_coordinates()
    nodal = space.nodal_matrix()

    def record(state, s):
        u = nodal @ state.U
        return state.t, u, state.sigma.copy()

    n = int(round(p.t_end / p.dt))
    res = simulate(model, opt, p.dt * np.arange(1, n + 1), record=record)
    t = np.array([r[0] for r in res.records])
    u = np.array([r[1] for r in res.records])
    sig = np.array([r[2] for r in res.records])  # (nt, nq, 3, 3)
    u_ex = np.array([exact_u(coords, tk) for tk in t])
    u_scale = np.abs(u_ex).max()
    metrics: dict[str, Any] = {
        "displacement_error": float(np.abs(u - u_ex).max() / u_scale) if u_scale > 0 else None,
        "stress_error": None,
        "newton_iterations": res.newton_iterations,
        "steps": len(res.iterations),
    }
    E = p.E * 1e3
    if stress_of_t is not None:
        ref = stress_of_t(t)  # (nt, 3, 3)
        metrics["stress_error"] = float(np.abs(sig - ref[:, None]).max() / E)
    i, j = component
    metrics["final_stress"] = float(sig[-1, :, i, j].mean())
    if out is not None:
        _chart(out, name, method, p, t, sig[:, :, i, j].mean(axis=1),
               None if stress_of_t is None else stress_of_t(t)[:, i, j], component)
    timings = {
        "mesh": t_mesh, "neighbors": None, "shape_functions": t_space + res.timings.get(
            "shape_functions", 0.0), "assembly": res.timings.get("assembly_setup", 0.0),
        "solve": res.timings["steps"], "total": time.perf_counter() - t_all,
    }
    return {"dofs": int(space.n * 2), "errors": None, "metrics": metrics, "timings": timings}


def _chart(out, name, method, p, t, num, ref, component) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    lab = f"sigma_{'xyz'[component[0]]}{'xyz'[component[1]]}"
    ax.plot(t, num / 1e3, "o", ms=3, label=f"{method}, {p.rate}")
    if ref is not None:
        ax.plot(t, ref / 1e3, "-", label="closed form")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{lab} [kPa]")
    ax.set_title(name)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / f"{name}_{method}_{p.rate}.png", dpi=120)
    plt.close(fig)
