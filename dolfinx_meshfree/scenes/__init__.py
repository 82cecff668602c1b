"""Scenes: named problems with parameters (``--set`` keys), a mesh and a run.

A scene module defines ``NAME``, ``SUMMARY``, ``REQUIRED_GROUPS``, a frozen dataclass
``Parameters`` (fields = ``--set`` keys, units in comments), ``mesh(params, msh_path)`` and
either ``problem(params)`` (linear elastostatic scenes, run by :func:`run_elastostatic`) or its
own ``run(params, method, settings, out)``. Meshfree keys (``kernel``, ``support``, ...) are
the fields of :class:`~dolfinx_meshfree.meshfree.MeshfreeSettings` and apply to every scene.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from dolfinx_meshfree.errors import InputError

__all__ = ["SCENES", "load_scene", "run_scene", "split_overrides"]

SCENES = {
    "footing": "dolfinx_meshfree.scenes.footing",
    "cantilever": "dolfinx_meshfree.scenes.cantilever",
    "biaxial": "dolfinx_meshfree.scenes.biaxial",
    "column-consolidation": "dolfinx_meshfree.scenes.column_consolidation",
    "column-dynamic": "dolfinx_meshfree.scenes.column_dynamic",
    "infiernillo": "dolfinx_meshfree.scenes.infiernillo",
    "isochoric": "dolfinx_meshfree.scenes.isochoric",
    "patch5": "dolfinx_meshfree.scenes.patch5",
    "patch15": "dolfinx_meshfree.scenes.patch15",
    "patch36": "dolfinx_meshfree.scenes.patch36",
    "plate-hole": "dolfinx_meshfree.scenes.plate_hole",
    "rotation": "dolfinx_meshfree.scenes.rotation",
    "simple-shear": "dolfinx_meshfree.scenes.simple_shear",
}


def load_scene(name: str) -> ModuleType:
    """Import the module of scene ``name``; InputError lists the scenes if unknown."""
    if name not in SCENES:
        raise InputError(f"unknown scene {name!r}; choose one of {', '.join(sorted(SCENES))}")
    return importlib.import_module(SCENES[name])


def split_overrides(scene: ModuleType, overrides: dict[str, str]) -> tuple[Any, Any]:
    """Apply ``--set`` overrides to the scene Parameters and the meshfree settings."""
    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.params import apply_overrides

    scene_keys = {f.name for f in dataclasses.fields(scene.Parameters)}
    mf_keys = {f.name for f in dataclasses.fields(MeshfreeSettings)} - {"method"}
    unknown = sorted(set(overrides) - scene_keys - mf_keys)
    if unknown:
        raise InputError(
            f"unknown parameter(s) {', '.join(unknown)} for scene {scene.NAME}; scene keys: "
            f"{', '.join(sorted(scene_keys))}; meshfree keys: {', '.join(sorted(mf_keys))}"
        )
    params = apply_overrides(
        scene.Parameters(), {k: v for k, v in overrides.items() if k in scene_keys}
    )
    base = dataclasses.replace(MeshfreeSettings(), **getattr(scene, "MESHFREE_DEFAULTS", {}))
    settings = apply_overrides(base, {k: v for k, v in overrides.items() if k in mf_keys})
    return params, settings


def scene_mesh(scene: ModuleType, params: Any, mesh_file: str | None):
    """The scene's own mesh, or ``mesh_file`` (a .msh with the scene's physical groups)."""
    from dolfinx_meshfree.meshing import read_msh

    if mesh_file:
        return read_msh(mesh_file, required=scene.REQUIRED_GROUPS)
    tm = scene.mesh(params)
    tm.require(scene.REQUIRED_GROUPS)
    return tm


def run_elastostatic(
    scene: ModuleType, params: Any, method: str, settings: Any, out: Path | None,
    mesh_file: str | None = None,
):
    """Mesh, space, solve and errors for a linear elastostatic scene; returns the JSON dict."""
    from dolfinx_meshfree.metrics import elastic_error_indicators, scalar_error_indicators
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.solvers.static import solve_elasticity, solve_poisson
    from dolfinx_meshfree.spaces import make_space, quadrature_degree

    t_start = time.perf_counter()
    t0 = time.perf_counter()
    tm = scene_mesh(scene, params, mesh_file)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    space = make_space(method, tm.mesh, settings)
    t_space = time.perf_counter() - t0
    dirichlet, tractions = scene.problem(params)
    # meshfree: 2 x basis order + 2 (the linear patch tests pass to round-off with it)
    meshfree = 2 * settings.basis_order + 2 if settings is not None else 0  # FE: no settings
    qdeg = quadrature_degree(method, getattr(params, "quad_degree", 0), meshfree=meshfree)
    scalar = getattr(params, "field", "elasticity") == "poisson"
    options = {
        "quad_degree": qdeg, "technique": params.dirichlet, "nitsche_alpha": params.nitsche_alpha
    }
    # optional solver keys of issue 4 (integration, grid_cells, ramp, fe_exclude)
    options.update(scene.solver_options(params, method) if hasattr(scene, "solver_options") else {})
    if scalar:
        sol = solve_poisson(tm, space, dirichlet, tractions, **options)
    else:
        sol = solve_elasticity(tm, space, params.E, params.nu, dirichlet, tractions, **options)
    errors = None
    if hasattr(scene, "exact_displacement"):
        quad_err = cell_quadrature(tm.mesh, qdeg + 2)
        op_err = sol.space.operators(quad_err)
        exact_u = lambda x: scene.exact_displacement(x, params)  # noqa: E731
        exact_g = lambda x: scene.exact_gradient(x, params)  # noqa: E731
        if scalar:
            errors = scalar_error_indicators(op_err, quad_err.x, sol.coefficients, exact_u, exact_g)
        else:
            errors = elastic_error_indicators(
                op_err, quad_err.x, sol.coefficients, exact_u, exact_g, params.E, params.nu
            )
    metrics = scene.metrics(params, tm, sol) if hasattr(scene, "metrics") else {}
    if out is not None:
        from dolfinx_meshfree.io.output import write_elastic_results

        write_elastic_results(out, scene.NAME, method, tm, sol, params)
    timings = {
        "mesh": t_mesh,
        "neighbors": None,
        "shape_functions": t_space + sol.timings["shape_functions"],
        "assembly": sol.timings["assembly"],
        "solve": sol.timings["solve"],
        "total": time.perf_counter() - t_start,
    }
    return {
        "dofs": int(sol.coefficients.size),
        "errors": errors,
        "metrics": metrics,
        "timings": timings,
    }


def run_scene(name: str, method: str, overrides: dict[str, str], out: Path | None) -> dict:
    """Run scene ``name`` with ``method`` and ``--set`` overrides; the README.md ``--json`` dict."""
    from dolfinx_meshfree import __version__
    from dolfinx_meshfree._host import dolfinx
    from dolfinx_meshfree.params import to_jsonable
    from dolfinx_meshfree.spaces import FE_METHODS, all_methods

    scene = load_scene(name)
    overrides = dict(overrides)
    mesh_file = overrides.pop("mesh_file", None)  # any scene: run on a given .msh
    if method not in all_methods():
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(all_methods())}")
    params, settings = split_overrides(scene, overrides)
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL

    if "kernel" not in overrides and method in RBF_DEFAULT_KERNEL:
        settings = dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[method])
    runner = getattr(scene, "run", None)
    if runner is None:
        result = run_elastostatic(scene, params, method, settings, out, mesh_file)
    elif mesh_file:
        raise InputError(f"scene {name} builds its own mesh; mesh_file is not supported")
    else:
        result = runner(params, method, settings, out)
    parameters = to_jsonable(params)
    if mesh_file:
        parameters["mesh_file"] = mesh_file
    if method not in FE_METHODS:
        parameters.update({k: v for k, v in to_jsonable(settings).items() if k != "method"})
    return {
        "scene": name,
        "method": method,
        "parameters": parameters,
        **result,
        "versions": {"dolfinx_meshfree": __version__, "dolfinx": dolfinx.__version__},
    }
