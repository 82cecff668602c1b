"""``study stability <scene>``: where methods fail.

Four sweeps, each a CSV (deterministic: errors, counts, condition numbers, status) and a PNG
on which failed runs are drawn as crosses, not omitted:

* ``stability-support``: support radius / nearest-node spacing from 1.0 to 4.0
  (``support=s, support_k=1``) per method: errors, the number of quadrature points whose
  moment / interpolation matrix is near-singular (Jacobi-scaled condition > 1e8) or singular,
  and the median / max condition number (RPIM and MLS/RBF: the RBF interpolation matrix);
* ``stability-quadrature``: Gauss degree 1..10 on the integration mesh;
* ``stability-irregularity``: patch36 layouts with interior nodes moved by up to
  ``a * spacing`` (a = 0 ... 0.45, seed ``--seed``), patch test with Nitsche;
* ``stability-modes``: spurious zero-energy modes of K on a small free patch (6 x 6 regular
  nodes on [0, 2]^2, no boundary condition): singular values below 1e-8 of the largest,
  minus the 3 rigid modes, per integration technique (gauss, grid, nodal, stress-points,
  scni, vci) and method, with the softest non-rigid mode (singular value / largest).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dolfinx_meshfree.errors import MeshfreeError
from dolfinx_meshfree.io.targets import study_outputs
from dolfinx_meshfree.studies._common import parse, plot_lines, run_case, write_csv

__all__ = ["main", "zero_energy_modes"]

SUPPORTS = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
DEGREES = tuple(range(1, 11))
AMOUNTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.45)
INTEGRATIONS = ("gauss", "grid", "nodal", "stress-points", "scni", "vci")


def _extra(p) -> None:  # noqa: ANN001
    p.add_argument("--seed", type=int, default=36, help="seed of the irregular layouts")
    p.add_argument("--error", default="e_energy")


def _conditions(scene_name: str, method: str, overrides: dict[str, str]) -> dict[str, float]:
    """Near-singular / singular point counts and condition statistics at the cell points."""
    from dolfinx_meshfree.meshfree import shape_functions
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.scenes import load_scene, split_overrides
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL, mesh_nodes

    scene = load_scene(scene_name)
    params, settings = split_overrides(scene, {k: str(v) for k, v in overrides.items()})
    if "kernel" not in overrides and method in RBF_DEFAULT_KERNEL:
        settings = dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[method])
    settings = dataclasses.replace(settings, method=method, max_condition=1e300)
    tm = scene.mesh(params)
    qdeg = (
        params.quad_degree
        if getattr(params, "quad_degree", 0) > 0
        else 2 * settings.basis_order + 2
    )
    q = cell_quadrature(tm.mesh, qdeg)
    try:
        sf = shape_functions(mesh_nodes(tm.mesh), q.x, settings, gradient=False)
    except MeshfreeError:  # points with no node in their support
        return {"near_singular": q.size, "singular": q.size, "cond_median": None, "cond_max": None}
    c = sf.condition
    fin = c[np.isfinite(c)]
    return {
        "near_singular": int(np.sum(~np.isfinite(c) & ~np.isnan(c)) + np.sum(fin > 1e8)),
        "singular": int(np.sum(np.isinf(c)) + np.sum(sf.neighbor_count == 0)),
        "cond_median": float(np.median(fin)) if fin.size else None,
        "cond_max": float(fin.max()) if fin.size else None,
    }


def zero_energy_modes(
    method: str, integration: str, overrides: dict[str, str] | None = None
) -> tuple[int, float]:
    """Spurious zero-energy modes of K on the free 6 x 6 patch, and the softest non-rigid mode.

    Returns the number of zero-energy modes beyond the 3 rigid modes, and the softest
    non-rigid mode as the 4th smallest singular value / largest.
    """
    from dolfinx_meshfree.assembly import assemble_matrix, sparsity
    from dolfinx_meshfree.integration import integration_operators
    from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
    from dolfinx_meshfree.scenes import load_scene, split_overrides
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL, make_space

    scene = load_scene("patch36")
    over = dict(overrides or {})
    params, settings = split_overrides(scene, over)
    if "kernel" not in over and method in RBF_DEFAULT_KERNEL:
        settings = dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[method])
    tm = scene.mesh(params)
    space = make_space(method, tm.mesh, settings)
    test, trial, q = integration_operators(integration, tm.mesh, space, 4)
    a = np.zeros((q.size, 2, 3, 2, 3))
    a[:, :, 1:, :, 1:] = isotropic_tensor(*lame_parameters(1.3, 0.3))[:2, :2, :2, :2]
    K = assemble_matrix(test, trial, a, sparsity(test, trial)).toarray()
    s = np.linalg.svd(K, compute_uv=False)
    return int(np.sum(s < 1e-8 * s[0])) - 3, float(s[-4] / s[0])


def main(argv: list[str]) -> int:
    """Run the four sweeps (see the module docstring)."""
    from dolfinx_meshfree.scenes._patch import grid_nodes, perturb_interior

    args = parse("stability", argv, "efgm,rkpm,rpim,mlsrbf,pim", _extra)
    err = args.error
    with study_outputs(args.out) as out:  # all-or-nothing (io/targets.py)
        # 1. support size
        rows = []
        for m in args.methods:
            for s in SUPPORTS:
                over = {**args.overrides, "support": s, "support_k": 1}
                r = run_case(args.scene, m, over)
                e = r["errors"] or {}
                rows.append(
                    {
                        "method": m,
                        "support": s,
                        "dofs": r["dofs"],
                        "e_u": e.get("e_u"),
                        "e_energy": e.get("e_energy"),
                        "status": r["status"],
                        **_conditions(args.scene, m, over),
                    }
                )
        write_csv(out / "stability-support.csv", rows)
        series = {
            m: (
                [r["support"] for r in rows if r["method"] == m],
                [r[err] for r in rows if r["method"] == m],
                [r["status"] != "ok" for r in rows if r["method"] == m],
            )
            for m in args.methods
        }
        plot_lines(
            out / "stability-support.png",
            series,
            "support radius / nearest-node spacing",
            f"{err} [%]",
            f"{args.scene}: support sweep (x = singular or diverged)",
            logx=False,
        )
        cond = {
            m: (
                [r["support"] for r in rows if r["method"] == m],
                [r["cond_max"] for r in rows if r["method"] == m],
                [r["cond_max"] is None for r in rows if r["method"] == m],
            )
            for m in args.methods
        }
        plot_lines(
            out / "stability-condition.png",
            cond,
            "support radius / nearest-node spacing",
            "max Jacobi-scaled condition number",
            f"{args.scene}: moment / RBF matrices",
            logx=False,
        )
        # 2. quadrature degree
        rows = []
        for m in args.methods:
            for q in DEGREES:
                r = run_case(args.scene, m, {**args.overrides, "quad_degree": q})
                e = r["errors"] or {}
                rows.append(
                    {
                        "method": m,
                        "quad_degree": q,
                        "e_u": e.get("e_u"),
                        "e_energy": e.get("e_energy"),
                        "status": r["status"],
                    }
                )
        write_csv(out / "stability-quadrature.csv", rows)
        series = {
            m: (
                [r["quad_degree"] for r in rows if r["method"] == m],
                [r[err] for r in rows if r["method"] == m],
                [r["status"] != "ok" for r in rows if r["method"] == m],
            )
            for m in args.methods
        }
        plot_lines(
            out / "stability-quadrature.png",
            series,
            "Gauss degree",
            f"{err} [%]",
            f"{args.scene}: quadrature sweep",
            logx=False,
        )
        # 3. irregularity (patch36 layouts, Nitsche: only the approximation and integration count)
        rows = []
        for a in AMOUNTS:
            nodes = perturb_interior(grid_nodes(0.0, 0.0, 2.0, 2.0, 6), 0.4, a, args.seed)
            path = out / f"layout-{a:.2f}.csv"
            np.savetxt(path, nodes, delimiter=",", header="x,y", comments="", fmt="%.17g")
            for m in args.methods:
                r = run_case("patch36", m, {"nodes_file": str(path), "dirichlet": "nitsche"})
                e = r["errors"] or {}
                rows.append(
                    {
                        "method": m,
                        "amount": a,
                        "e_u": e.get("e_u"),
                        "e_energy": e.get("e_energy"),
                        "status": r["status"],
                    }
                )
        write_csv(out / "stability-irregularity.csv", rows)
        series = {
            m: (
                [r["amount"] for r in rows if r["method"] == m],
                [r[err] for r in rows if r["method"] == m],
                [r["status"] != "ok" for r in rows if r["method"] == m],
            )
            for m in args.methods
        }
        plot_lines(
            out / "stability-irregularity.png",
            series,
            "interior displacement / spacing (uniform, seeded)",
            f"{err} [%] (patch test)",
            "patch36: irregularity sweep (Nitsche, Gauss)",
            logx=False,
        )
        # 4. zero-energy modes
        rows = []
        for m in [m for m in args.methods if not m.startswith("fem")]:
            for integ in INTEGRATIONS:
                try:
                    n, soft = zero_energy_modes(m, integ)
                    status = "ok"
                except (MeshfreeError, RuntimeError) as exc:
                    n, soft, status = None, None, f"failed: {type(exc).__name__}"
                rows.append(
                    {
                        "method": m,
                        "integration": integ,
                        "spurious_modes": n,
                        "softest_mode": soft,
                        "status": status,
                    }
                )
        write_csv(out / "stability-modes.csv", rows)
        _plot_modes(out / "stability-modes.png", rows)
        for r in rows:
            print(
                f"{r['method']:>8} {r['integration']:>14}: spurious zero-energy modes = "
                f"{r['spurious_modes']}, softest mode {r['softest_mode']} ({r['status']})"
            )
    return 0


def _plot_modes(path, rows) -> None:  # noqa: ANN001
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({r["method"] for r in rows}, key=[r["method"] for r in rows].index)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    width = 0.8 / max(len(methods), 1)
    for k, m in enumerate(methods):
        vals = [
            next(r for r in rows if r["method"] == m and r["integration"] == i)
            for i in INTEGRATIONS
        ]
        x = np.arange(len(INTEGRATIONS)) + k * width
        ax.bar(x, [v["spurious_modes"] or 0 for v in vals], width, label=m)
        for xi, v in zip(x, vals, strict=True):
            if v["spurious_modes"] is None:
                ax.plot(xi, 0.5, "rx", ms=9, mew=2)
    ax.set_xticks(np.arange(len(INTEGRATIONS)) + 0.4 - width / 2, INTEGRATIONS)
    ax.set_ylabel("spurious zero-energy modes of K")
    ax.set_title("free 6 x 6 patch: modes beyond the 3 rigid ones (x = failed)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
