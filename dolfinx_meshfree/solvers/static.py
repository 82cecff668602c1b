"""Linear static problems on any space: elasticity and Poisson; assemble, impose data, solve.

Both are ``-div(D : grad u) = b`` with a constant flux tensor D (c, d, c, d): the isotropic
elasticity tensor (c = d) or the identity (Poisson, c = 1).

Essential data are imposed

* ``strong``: by elimination at the nodes of the boundary group, exact for interpolating
  spaces (FE, RKI, PIM, RPIM, CSRBF, modified-weight MLS); for non-interpolating spaces this
  is the thesis's inexact nodal imposition, available on request to measure its error;
* ``nitsche``: symmetric Nitsche terms on the facet quadrature, for every space:
  ``-<Pr sigma(u) n, v> - <Pr sigma(v) n, u - g> + beta <Pr (u - g), v>``,
  beta = ``nitsche_alpha * E / h`` (Pr projects onto the constrained components;
  :mod:`dolfinx_meshfree.solvers.nitsche`);
* ``penalty``: the last term alone;
* ``lagrange``: multipliers on the Dirichlet facets (P1 / Q1 line elements), saddle-point
  system (:func:`dolfinx_meshfree.solvers.lagrange.lagrange_system`);
* ``fe-line`` / ``fe-row``: coupling with finite elements at the Dirichlet boundary, thesis
  (1.46)-(1.53) (:mod:`dolfinx_meshfree.spaces.coupled`), then strong imposition at the FE nodes.

``auto`` picks strong for interpolating spaces and Nitsche otherwise. The integration
technique (``integration=``) is any of :mod:`dolfinx_meshfree.integration`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.assembly import (
    apply_dirichlet,
    assemble_matrix,
    assemble_vector,
    sparsity,
)
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.integration import (
    integration_operators,
    scni_points,
    split_facet_quadrature,
)
from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
from dolfinx_meshfree.meshing import TaggedMesh
from dolfinx_meshfree.quadrature import facet_quadrature
from dolfinx_meshfree.solvers.boundary import Displacement, Traction, boundary_nodes
from dolfinx_meshfree.solvers.lagrange import lagrange_system, solve_saddle
from dolfinx_meshfree.solvers.linear import solve
from dolfinx_meshfree.solvers.nitsche import nitsche_terms
from dolfinx_meshfree.spaces import is_interpolating
from dolfinx_meshfree.spaces.base import PointOperators
from dolfinx_meshfree.spaces.coupled import COUPLINGS, coupled_space

__all__ = [
    "ElasticSolution",
    "solve_elasticity",
    "solve_linear",
    "solve_poisson",
]

Array = npt.NDArray[np.float64]
TECHNIQUES = ("auto", "strong", "nitsche", "penalty", "lagrange", "fe-line", "fe-row")


@dataclass(frozen=True)
class ElasticSolution:
    """Coefficients, the space, and the cell operators of a solved problem."""

    coefficients: Array  # (N, d)
    space: Any
    operators: PointOperators
    timings: dict[str, float] = field(default_factory=dict)


def solve_elasticity(
    tm: TaggedMesh,
    space: Any,
    E: float,
    nu: float,
    dirichlet: Sequence[Displacement],
    tractions: Sequence[Traction] = (),
    **kwargs: Any,
) -> ElasticSolution:
    """Small-strain elastostatics (plane strain for d = 2); see :func:`solve_linear`."""
    d = tm.mesh.geometry.dim
    C = isotropic_tensor(*lame_parameters(E, nu))[:d, :d, :d, :d]
    return solve_linear(tm, space, C, E, dirichlet, tractions, **kwargs)


def solve_poisson(
    tm: TaggedMesh,
    space: Any,
    dirichlet: Sequence[Displacement],
    fluxes: Sequence[Traction] = (),
    **kwargs: Any,
) -> ElasticSolution:
    """-Laplace(u) = b with u = g on Dirichlet groups and grad u . n = q on flux groups."""
    d = tm.mesh.geometry.dim
    D = np.eye(d)[None, :, None, :]  # (1, d, 1, d)
    return solve_linear(tm, space, D, 1.0, dirichlet, fluxes, **kwargs)


def solve_linear(
    tm: TaggedMesh,
    space: Any,
    D: Array,
    stiffness: float,
    dirichlet: Sequence[Displacement],
    tractions: Sequence[Traction] = (),
    quad_degree: int = 2,
    technique: str = "auto",
    nitsche_alpha: float = 100.0,
    body: Callable[[Array], Array] | None = None,
    integration: str = "gauss",
    grid_cells: tuple[int, ...] = (),
    ramp: str = "smooth",
    fe_exclude: bool = False,
    petsc_options: Mapping[str, str] | None = None,
) -> ElasticSolution:
    """Solve -div(D : grad u) = b with the one assembler.

    Args:
        tm: Tagged integration mesh.
        space: Scalar space (FE or meshfree); the field has c = D.shape[0] components.
        D: Flux tensor (c, d, c, d): flux_ik = D_ikjl du_j/dx_l.
        stiffness: Scale of D for the Nitsche parameter beta = alpha * stiffness / h.
        dirichlet: Essential data (:class:`~dolfinx_meshfree.solvers.boundary.Displacement`);
            ``value(x, t)`` returns (n, c), evaluated at t = 0.
        tractions: Natural data (:class:`~dolfinx_meshfree.solvers.boundary.Traction`: flux . n =
            value(x, n, t) at t = 0, (n, c)), by facet quadrature.
        quad_degree: Cell quadrature degree (facets: + 1); per grid cell for ``grid``.
        technique: ``auto``, ``strong``, ``nitsche``, ``penalty``, ``lagrange``, ``fe-line``
            or ``fe-row`` (module docstring).
        nitsche_alpha: Nitsche / penalty factor.
        body: Source b(x) (n, c).
        integration: ``gauss``, ``grid``, ``nodal``, ``stress-points``, ``scni`` or ``vci``
            (:mod:`dolfinx_meshfree.integration`).
        grid_cells: Background-grid cells per direction (``grid``; () = about the node spacing).
        ramp: ``linear`` (1.48) or ``smooth`` (1.52) ramp of the FE couplings.
        fe_exclude: FE couplings: exclude FE nodes from the meshfree neighbourhoods.
        petsc_options: None: the serial path (scipy, MUMPS on one rank). A mapping (may be
            empty): the distributed path of :mod:`dolfinx_meshfree.distributed` on the mesh's
            communicator (FE spaces and distributed meshfree spaces, strong / Nitsche /
            penalty data, ``gauss`` or ``vci`` integration),
            with these PETSc
            options (e.g. ``{"ksp_type": "cg", "pc_type": "gamg"}``); the coefficients are
            then this rank's owned and ghost DOFs.

    Returns:
        The solution coefficients (N, c) (nodal values only for interpolating spaces); its
        ``space`` is the coupled space for the FE couplings.
    """
    if technique not in TECHNIQUES:
        raise InputError(f"dirichlet={technique!r}: choose one of {', '.join(TECHNIQUES)}")
    if ramp not in ("linear", "smooth"):
        raise InputError(f"ramp={ramp!r}: choose linear or smooth")
    distributed = petsc_options is not None
    if distributed:  # before any collective
        _check_distributed(space, technique, integration)
    mesh = tm.mesh
    d = mesh.geometry.dim
    c = D.shape[0]
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if technique in COUPLINGS:
        space = coupled_space(
            tm,
            space,
            [bc.group for bc in dirichlet],
            technique,
            smooth=ramp == "smooth",
            exclude=fe_exclude,
        )
    strong_like = technique in ("strong", *COUPLINGS) or (
        technique == "auto" and is_interpolating(space)
    )
    # VCI: the test functions of strongly imposed (all-component) Dirichlet facets vanish there
    full = [tm.facets(bc.group) for bc in dirichlet if len(bc.components) == c]
    vci_exclude = np.concatenate(full) if strong_like and full else ()
    test_op, op, quad = integration_operators(
        integration, mesh, space, quad_degree, grid_cells, vci_exclude, distributed
    )
    timings["shape_functions"] = time.perf_counter() - t0
    if integration == "scni":  # boundary terms at the dual cells' boundary points
        npts = scni_points(quad_degree)
        boundary_rule = lambda f: split_facet_quadrature(mesh, f, npts)  # noqa: E731
    else:
        boundary_rule = lambda f: facet_quadrature(mesh, f, quad_degree + 1)  # noqa: E731

    t0 = time.perf_counter()
    a = np.zeros((quad.size, c, 1 + d, c, 1 + d))
    a[:, :, 1:, :, 1:] = D
    K = assemble_matrix(test_op, op, a, sparsity(test_op, op))
    b = np.zeros(space.n * c)
    if body is not None:
        f = np.zeros((quad.size, c, 1 + d))
        f[:, :, 0] = body(quad.x)
        b += assemble_vector(test_op, f)
    for tr in tractions:
        if integration == "nodal":  # boundary nodal weights (2.7)
            from dolfinx_meshfree.integration import nodal_boundary_quadrature
            from dolfinx_meshfree.meshfree import settings_radii

            X = space.node_coordinates()
            fq = nodal_boundary_quadrature(
                mesh, tm.facets(tr.group), X, settings_radii(X, X, space.settings)
            )
        else:
            fq = boundary_rule(tm.facets(tr.group))
        fop = space.operators(fq)
        f = np.zeros((fq.size, c, 1 + d))
        f[:, :, 0] = tr.value(fq.x, fq.normal, 0.0)
        b += assemble_vector(fop, f)
    if technique == "auto":
        technique = "strong" if is_interpolating(space) else "nitsche"
    strong_dofs: list[np.ndarray] = []
    strong_vals: list[np.ndarray] = []
    n_lagrange = 0
    if technique in ("strong", *COUPLINGS):
        coords = space.node_coordinates()
        for bc in dirichlet:
            nodes = boundary_nodes(tm, space, bc.group)
            vals = bc.value(coords[nodes], 0.0)
            for i in bc.components:
                strong_dofs.append(nodes * c + i)
                strong_vals.append(vals[:, i])
    elif technique == "lagrange":
        K, b, n_lagrange = lagrange_system(K, b, tm, space, dirichlet, c, boundary_rule)
    else:
        ncells = mesh.topology.index_map(mesh.topology.dim).size_local
        h = (quad.w.sum() / ncells) ** (1.0 / d)
        if distributed:  # the mean cell size of the whole mesh, as in serial
            area = mesh.comm.allreduce(float(quad.w.sum()))
            h = (area / mesh.topology.index_map(mesh.topology.dim).size_global) ** (1.0 / d)
        beta = nitsche_alpha * stiffness / h
        for bc in dirichlet:
            fq = boundary_rule(tm.facets(bc.group))
            fop = space.operators(fq)
            a, f = nitsche_terms(
                fop, fq.normal, D, bc.components, bc.value(fq.x, 0.0), beta, technique == "penalty"
            )
            K = K + assemble_matrix(fop, fop, a, sparsity(fop, fop))
            b += assemble_vector(fop, f)
    if distributed:  # the same local K and b, made global by PETSc
        return _solve_distributed(
            K, b, space, c, op, strong_dofs, strong_vals, petsc_options, timings, t0
        )
    if strong_dofs:
        dofs, idx = np.unique(np.concatenate(strong_dofs), return_index=True)
        K, b = apply_dirichlet(K, b, dofs, np.concatenate(strong_vals)[idx])
    timings["assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    x = solve_saddle(K, b) if technique == "lagrange" else solve(K, b)
    timings["solve"] = time.perf_counter() - t0
    x = x[: space.n * c]
    return ElasticSolution(x.reshape(-1, c), space, op, timings)


def _check_distributed(space: Any, technique: str, integration: str) -> None:
    """Refuse, before any collective, what the distributed path does not cover yet."""
    from dolfinx_meshfree.parallel import SerialOnlyError
    from dolfinx_meshfree.spaces import FESpace

    if not isinstance(space, FESpace) and getattr(space, "index_map", None) is None:
        what = "a serial meshfree or coupled space (no index map)"
    elif technique not in ("auto", "strong", "nitsche", "penalty"):
        what = f"dirichlet={technique}"
    elif integration not in ("gauss", "vci"):
        what = f"integration={integration}"
    else:
        return
    raise SerialOnlyError(
        f"the distributed static solve (mpiexec -n > 1 or --petsc) covers FE and distributed "
        f"meshfree spaces with dirichlet=auto/strong/nitsche/penalty and integration=gauss "
        f"or vci; "
        f"{what} is serial-only in this version: run it without mpiexec and without --petsc"
    )


def _solve_distributed(
    K: Any,
    b: Array,
    space: Any,
    c: int,
    op: PointOperators,
    strong_dofs: list[np.ndarray],
    strong_vals: list[np.ndarray],
    petsc_options: Mapping[str, str],
    timings: dict[str, float],
    t0: float,
) -> ElasticSolution:
    """Global PETSc system from the local K, b; eliminate, solve (docs/parallel.md)."""
    from dolfinx_meshfree import distributed as dist

    layout = dist.dof_layout(space, c)
    if strong_dofs:
        dofs, idx = np.unique(np.concatenate(strong_dofs), return_index=True)
        vals = np.concatenate(strong_vals)[idx]
    else:
        dofs, vals = np.zeros(0, dtype=np.int64), np.zeros(0)
    A, bv = dist.global_system(K, b, layout, dofs, vals)
    try:
        timings["assembly"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = dist.solve_local(A, bv, layout, petsc_options, space.node_coordinates())
        timings["solve"] = time.perf_counter() - t0
    finally:
        A.destroy()
        bv.destroy()
    return ElasticSolution(x.reshape(-1, c), space, op, timings)
