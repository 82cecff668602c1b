"""Linear modal analysis: natural frequencies of a (multi-zone) elastic body on any space.

Solves K phi = omega^2 M phi with K the small-strain elasticity matrix and M the consistent
mass matrix (or the lumped one of :mod:`dolfinx_meshfree.solvers.mass`), both from the one
assembler, zone by zone (cell physical groups). Fixed
boundaries are eliminated for interpolating spaces (FE, RKI, PIM, RPIM, ...) and imposed by a
boundary penalty beta * int u.v ds (beta = ``penalty_alpha`` E_max / h) for the others; the
penalty stiffens the constrained modes only slightly for the low modes that matter here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.assembly import assemble_matrix, matrix_plan
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import TaggedMesh
from dolfinx_meshfree.physics.elastic import elasticity_tangent
from dolfinx_meshfree.quadrature import cell_quadrature, facet_quadrature
from dolfinx_meshfree.solvers.mass import MASSES, blocked_diagonal, lumped_mass, lumping_rule
from dolfinx_meshfree.spaces import FESpace, is_interpolating

__all__ = ["ElasticZone", "Modes", "natural_frequencies", "zone_tangents"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ElasticZone:
    """Linear elastic stand-in of a material zone: E [Pa], nu [-], rho [kg/m^3]."""

    E: float
    nu: float
    rho: float


@dataclass(frozen=True)
class Modes:
    """Natural frequencies [Hz] (ascending) and mode-shape coefficients (n_modes, N, d)."""

    frequencies: Array
    shapes: Array


def zone_tangents(
    tm: TaggedMesh, cell_of_point: npt.NDArray[np.int32], zones: Mapping[str, ElasticZone]
) -> tuple[Array, Array]:
    """Pointwise stiffness (nq, d, 1+d, d, 1+d) and mass (same shape) tangents by zone."""
    d = tm.mesh.geometry.dim
    nq = len(cell_of_point)
    ncells = tm.mesh.topology.index_map(tm.mesh.topology.dim).size_local
    zone_of_cell = np.full(ncells, -1)
    for z, name in enumerate(zones):
        cells = tm.cells(name)
        zone_of_cell[cells[cells < ncells]] = z
    zq = zone_of_cell[cell_of_point]
    if np.any(zq < 0):
        raise InputError(
            f"{int(np.sum(zq < 0))} quadrature points lie in cells of no listed zone "
            f"({', '.join(zones)}); list every material group of the mesh"
        )
    a_k = np.zeros((nq, d, 1 + d, d, 1 + d))
    a_m = np.zeros_like(a_k)
    for z, zone in enumerate(zones.values()):  # a handful of zones: a small fixed axis
        sel = zq == z
        a_k[sel] = elasticity_tangent(1, d, zone.E, zone.nu)[0]
        for i in range(d):
            a_m[sel, i, 0, i, 0] = zone.rho
    return a_k, a_m


def natural_frequencies(
    tm: TaggedMesh,
    space: object,
    zones: Mapping[str, ElasticZone],
    fixed: Sequence[tuple[str, tuple[int, ...]]],
    n_modes: int = 6,
    quad_degree: int = 2,
    technique: str = "auto",
    penalty_alpha: float = 1.0e3,
    mass: str = "consistent",
) -> Modes:
    """The ``n_modes`` lowest natural frequencies [Hz] of the body.

    Args:
        tm: Tagged mesh; ``zones`` keys are its 2D cell groups.
        space: Scalar space (FE or meshfree); the displacement has d components.
        zones: Group name -> elastic stand-in.
        fixed: (boundary group, constrained components) pairs, e.g. ``[("base", (0, 1))]``.
        n_modes: Number of modes.
        quad_degree: Cell quadrature degree.
        technique: ``auto`` (elimination if interpolating, else penalty), ``strong``, ``penalty``.
        penalty_alpha: Penalty factor.
        mass: ``consistent``, ``lumped`` (row sum; HRZ for quadratic FE) or ``lumped-hrz``.
    """
    mesh = tm.mesh
    d = mesh.geometry.dim
    quad = cell_quadrature(mesh, quad_degree)
    op = space.operators(quad)
    a_k, a_m = zone_tangents(tm, quad.cell, zones)
    pattern = matrix_plan(op, op)
    K = assemble_matrix(op, op, a_k, pattern)
    if mass == "consistent":
        M = assemble_matrix(op, op, a_m, pattern)
    elif mass in MASSES:
        rho = a_m[:, 0, 0, 0, 0]
        M = blocked_diagonal(lumped_mass(op, quad.cell, rho, lumping_rule(space, mass)), d)
    else:
        raise InputError(f"mass={mass!r}: choose one of {', '.join(MASSES)}")
    ndof = K.shape[0]
    if technique == "auto":
        technique = "strong" if is_interpolating(space) else "penalty"
    fdim = mesh.topology.dim - 1
    free = np.ones(ndof, dtype=bool)
    if technique == "strong":
        for group, comps in fixed:
            facets = tm.facets(group)
            if isinstance(space, FESpace):
                nodes = dolfinx.fem.locate_dofs_topological(space.V, fdim, facets)
            else:
                nodes = np.unique(dolfinx.mesh.entities_to_geometry(mesh, fdim, facets))
            for i in comps:
                free[np.asarray(nodes) * d + i] = False
    elif technique == "penalty":
        ncells = mesh.topology.index_map(mesh.topology.dim).size_local
        h = (quad.w.sum() / ncells) ** (1.0 / d)
        beta = penalty_alpha * max(z.E for z in zones.values()) / h
        for group, comps in fixed:
            fq = facet_quadrature(mesh, tm.facets(group), quad_degree + 1)
            fop = space.operators(fq)
            a = np.zeros((fq.size, d, 1 + d, d, 1 + d))
            for i in comps:
                a[:, i, 0, i, 0] = beta
            K = K + assemble_matrix(fop, fop, a)
    else:
        raise InputError(f"technique={technique!r}: choose auto, strong or penalty")
    Kf = sp.csr_array(K[free][:, free])
    Mf = sp.csr_array(M[free][:, free])
    k = min(n_modes, Kf.shape[0] - 2)
    w2, vecs = spla.eigsh(Kf, k=k, M=Mf, sigma=0.0, which="LM")
    order = np.argsort(w2)
    w2, vecs = np.clip(w2[order], 0.0, None), vecs[:, order]
    shapes = np.zeros((k, ndof))
    shapes[:, free] = vecs.T
    return Modes(np.sqrt(w2) / (2.0 * np.pi), shapes.reshape(k, -1, d))
