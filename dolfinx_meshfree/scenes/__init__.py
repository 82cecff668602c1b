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

__all__ = [
    "SCENES", "Prepared", "check_plausible", "default_method", "load_scene", "meshfree_specs",
    "prepare_run", "run_scene", "scene_specs", "split_overrides",
]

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


def scene_specs(scene: ModuleType) -> dict[str, Any]:
    """Spec of every ``Parameters`` key of ``scene``.

    Precedence: the scene's ``SPECS`` dict (by field name), then the field metadata, then
    :data:`dolfinx_meshfree.params.COMMON`.
    """
    from dolfinx_meshfree.params import collect_specs

    return collect_specs(scene.Parameters, dict(getattr(scene, "SPECS", {}) or {}))


def meshfree_specs() -> dict[str, Any]:
    """Spec of every meshfree ``--set`` key (:data:`meshfree.api.MESHFREE_SPECS`)."""
    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.meshfree.settings import MESHFREE_SPECS
    from dolfinx_meshfree.params import collect_specs

    return collect_specs(MeshfreeSettings, MESHFREE_SPECS)


def _scene_check(scene: ModuleType, params: Any) -> None:
    """The scene's cross-key checks kept outside the dataclass (``check_inputs``), if any."""
    check = getattr(scene, "check_inputs", None)
    if callable(check):
        check(params)


def split_overrides(scene: ModuleType, overrides: dict[str, str]) -> tuple[Any, Any]:
    """Apply ``--set`` overrides to the scene Parameters and the meshfree settings.

    Every value is checked against its spec (:func:`scene_specs`) before any computation.
    """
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
        scene.Parameters(), {k: v for k, v in overrides.items() if k in scene_keys},
        scene_specs(scene),
    )
    _scene_check(scene, params)
    base = dataclasses.replace(MeshfreeSettings(), **getattr(scene, "MESHFREE_DEFAULTS", {}))
    settings = apply_overrides(
        base, {k: v for k, v in overrides.items() if k in mf_keys}, meshfree_specs()
    )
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
    mesh_file: str | None = None, petsc: dict[str, str] | None = None,
):
    """Mesh, space, solve and errors for a linear elastostatic scene; returns the JSON dict.

    On a mesh of more than one rank, or with ``petsc`` options (``--petsc``), the solve is the
    distributed one (:mod:`dolfinx_meshfree.distributed`); norms, DOF counts, the largest
    displacement and the timings (the slowest rank) are then reduced over the ranks.
    """
    from dolfinx_meshfree.metrics import elastic_error_indicators, scalar_error_indicators
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.solvers.static import solve_elasticity, solve_poisson
    from dolfinx_meshfree.spaces import make_space, quadrature_degree

    t_start = time.perf_counter()
    t0 = time.perf_counter()
    tm = scene_mesh(scene, params, mesh_file)
    t_mesh = time.perf_counter() - t0
    comm = tm.mesh.comm
    distributed = comm.size > 1 or petsc is not None
    t0 = time.perf_counter()
    space = make_space(method, tm.mesh, settings, distributed=distributed)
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
    if distributed:
        options["petsc_options"] = dict(petsc or {})
    if scalar:
        sol = solve_poisson(tm, space, dirichlet, tractions, **options)
    else:
        sol = solve_elasticity(tm, space, params.E, params.nu, dirichlet, tractions, **options)
    if getattr(scene, "PLAUSIBILITY", None):  # a displacement beyond the body: a mechanism
        import numpy as np

        umax = float(np.max(np.abs(sol.coefficients))) if sol.coefficients.size else 0.0
        if distributed:
            from dolfinx_meshfree.distributed import allreduce_max

            umax = allreduce_max(umax, comm)
        check_plausible(scene, params, {"metrics": {"max_displacement": umax}})
    errors = None
    if hasattr(scene, "exact_displacement"):
        quad_err = cell_quadrature(tm.mesh, qdeg + 2, distributed=distributed)
        op_err = sol.space.operators(quad_err)
        exact_u = lambda x: scene.exact_displacement(x, params)  # noqa: E731
        exact_g = lambda x: scene.exact_gradient(x, params)  # noqa: E731
        norm_comm = comm if distributed else None
        if scalar:
            errors = scalar_error_indicators(
                op_err, quad_err.x, sol.coefficients, exact_u, exact_g, norm_comm
            )
        else:
            errors = elastic_error_indicators(
                op_err, quad_err.x, sol.coefficients, exact_u, exact_g, params.E, params.nu,
                norm_comm,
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
    dofs = int(sol.coefficients.size)
    if distributed:
        from dolfinx_meshfree.distributed import allreduce_max, dof_layout

        dofs = dof_layout(sol.space, sol.coefficients.shape[1]).n_global
        timings = {k: v if v is None else allreduce_max(v, comm) for k, v in timings.items()}
    return {
        "dofs": dofs,
        "errors": errors,
        "metrics": metrics,
        "timings": timings,
    }


def default_method(name: str, overrides: dict[str, str] | None = None) -> str:
    """The FE method matching the scene's cell type: fem-q1 on quadrilaterals, else fem-p1."""
    scene = load_scene(name)
    cell = (overrides or {}).get("cell") or getattr(scene.Parameters(), "cell", "triangle")
    return "fem-q1" if cell == "quadrilateral" else "fem-p1"


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A validated run: the scene module, its parameters and meshfree settings."""

    name: str
    scene: ModuleType
    method: str
    params: Any
    settings: Any
    overrides: dict[str, str]
    mesh_file: str | None


def prepare_run(
    name: str, method: str, overrides: dict[str, str], has_out: bool = True
) -> Prepared:
    """Check the scene, method and every ``--set`` value (ranges, files) before computing.

    Raises:
        InputError: unknown scene, method or key; a value outside its range; an unreadable
            or unsuitable input file; a key that writes files (``needs_out``) without --out.
    """
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL, all_methods

    scene = load_scene(name)
    overrides = dict(overrides)
    mesh_file = overrides.pop("mesh_file", None) or None  # any scene: run on a given .msh
    if method not in all_methods():
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(all_methods())}")
    if mesh_file and getattr(scene, "run", None) is not None:
        raise InputError(f"scene {name} builds its own mesh; mesh_file is not supported")
    params, settings = split_overrides(scene, overrides)
    if mesh_file:
        from dolfinx_meshfree.meshing import check_msh

        check_msh(mesh_file)
    if not has_out:
        for key, s in scene_specs(scene).items():
            if s.needs_out and getattr(params, key):
                raise InputError(
                    f"{key}={getattr(params, key)}: {s.meaning}; it writes files, so give "
                    "--out DIR (or drop the key)"
                )
    if "kernel" not in overrides and method in RBF_DEFAULT_KERNEL:
        settings = dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[method])
    return Prepared(name, scene, method, params, settings, overrides, mesh_file)


def check_plausible(scene: ModuleType, params: Any, result: dict) -> None:
    """Refuse results no soil can show: a displacement larger than the body (a mechanism).

    A scene declares ``PLAUSIBILITY = {"size": KEY or metres, "load": KEY, "metrics":
    (names of displacement metrics [m])}`` (or in ``<module>_specs``); elastostatic runs
    report ``max_displacement`` themselves.

    Raises:
        InputError: the largest displacement exceeds the body size, naming the load to lower.
    """
    rule = getattr(scene, "PLAUSIBILITY", None)
    if not rule:
        return
    metrics = result.get("metrics") or {}
    values = [abs(float(metrics[k])) for k in rule["metrics"] if metrics.get(k) is not None]
    if not values:
        return
    size = rule["size"]
    size = float(getattr(params, size)) if isinstance(size, str) else float(size)
    worst = max(values)
    if not worst <= size:  # also NaN / inf
        load = rule["load"]
        unit = scene_specs(scene).get(load)
        shown = f"{getattr(params, load):g}" + (f" {unit.unit}" if unit and unit.unit != "-"
                                                else "")
        raise InputError(
            f"{scene.NAME}: computed displacement {worst:.4g} m exceeds the size of the body "
            f"({size:g} m): a mechanism or a run-away solution, not a result; lower "
            f"{load}={shown}{rule.get('hint', '')}"
        )


def run_scene(
    name: str, method: str, overrides: dict[str, str], out: Path | None,
    prepared: Prepared | None = None, petsc: dict[str, str] | None = None,
) -> dict:
    """Run scene ``name`` with ``method`` and ``--set`` overrides; the README.md ``--json`` dict.

    ``petsc``: PETSc options of the distributed solve (``--petsc``); it selects the
    distributed path also on one rank (:data:`dolfinx_meshfree.parallel.DISTRIBUTED_RUNS`).
    """
    from dolfinx_meshfree import __version__
    from dolfinx_meshfree._host import dolfinx
    from dolfinx_meshfree.parallel import require_distributed
    from dolfinx_meshfree.params import to_jsonable
    from dolfinx_meshfree.spaces import FE_METHODS

    pr = prepared or prepare_run(name, method, overrides, has_out=out is not None)
    scene, params, settings, mesh_file = pr.scene, pr.params, pr.settings, pr.mesh_file
    # > 1 rank or --petsc
    require_distributed(name, method, params, out is not None, petsc, settings=settings)
    runner = getattr(scene, "run", None)
    if runner is None:
        result = run_elastostatic(scene, params, method, settings, out, mesh_file, petsc)
    else:
        if petsc is not None:  # a scene's own driver (the u-p runs) reads no PETSc options
            raise InputError(
                f"--petsc: the run of {name} solves by its own driver (MUMPS when distributed) "
                "and reads no PETSc options; drop --petsc (mpiexec -n N alone runs it "
                "distributed where docs/parallel.md says so)"
            )
        result = runner(params, method, settings, out)
    check_plausible(scene, params, result)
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
