"""``dolfinx-meshfree study shapes``: draw meshfree shape functions and derivatives to PNG.

The thesis's Figs 1.6-1.25 kind of pictures, so a user sees what a method, a kernel and a
support do:

* ``<out>/shapes_<method>_<kernel>_kernel.png``: the window W(r) and dW/dr on r in [-1, 1]
  (Fig. 1.6);
* ``<out>/shapes_<method>_<kernel>_1d.png``: all 1D shape functions of 11 nodes on [-1, 1]
  and their derivatives (Figs 1.7, 1.17; the end nodes show boundary effects, e.g. SPH's
  deficiency of Fig. 1.18, printed in the title as min/max of sum phi);
* ``<out>/shapes_<method>_<kernel>_2d.png``: the centre node's function on an 11 x 11 grid
  and its x-derivative (Figs 1.8, 1.9).

Example::

    dolfinx-meshfree study shapes --method rkpm --kernel spline2 --support 2 --out out_shapes
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree import KERNELS, METHODS, MeshfreeSettings, shape_functions
from dolfinx_meshfree.meshfree.kernels import get_kernel
from dolfinx_meshfree.params import apply_overrides, parse_set_items

__all__ = ["main", "plot_shapes"]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="dolfinx-meshfree study shapes", description="Draw meshfree shape functions."
    )
    ap.add_argument("--method", default="rkpm", help=f"one of {', '.join(METHODS)}")
    ap.add_argument("--kernel", default="spline2", help=f"one of {', '.join(KERNELS)}")
    ap.add_argument("--support", type=float, default=2.0, help="radius factor (h_I = S c_I)")
    ap.add_argument("--basis-order", type=int, default=1, help="0, 1 or 2")
    ap.add_argument("--interpolating", action="store_true", help="modified weights (1.44)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other MeshfreeSettings field",
    )
    ap.add_argument("--out", type=Path, default=Path("out_shapes"), help="output folder")
    return ap


def _node_columns(sf, nodes_count: int):  # noqa: ANN001, ANN202
    """Column of each node's primary DOF (h-p clouds have several DOFs per node)."""
    per = sf.ndof // nodes_count
    return np.arange(nodes_count) * per


def plot_shapes(settings: MeshfreeSettings, out: Path) -> list[Path]:
    """Write the three PNGs for ``settings`` into ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    stem = f"shapes_{settings.method}_{settings.kernel}"
    paths = []

    # window (Fig. 1.6)
    r = np.linspace(-1.0, 1.0, 801)
    kernel = get_kernel(settings.kernel, settings, 1)
    w, dw = kernel(np.abs(r))
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].plot(r, w)
    ax[0].set(title=f"{settings.kernel}: W(r)", xlabel="r")
    ax[1].plot(r, dw * np.sign(r))
    ax[1].set(title="dW/dr", xlabel="r")
    fig.tight_layout()
    paths.append(out / f"{stem}_kernel.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # 1D (Figs 1.7, 1.17)
    nodes = np.linspace(-1.0, 1.0, 11)[:, None]
    x = np.linspace(-1.0, 1.0, 801)[:, None]
    sf = shape_functions(nodes, x, settings)
    cols = _node_columns(sf, len(nodes))
    phi, dphi = sf.phi.toarray()[:, cols], sf.dphi[0].toarray()[:, cols]
    total = sf.phi.toarray()[:, cols].sum(axis=1)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(x[:, 0], phi)
    ax[0].plot(nodes[:, 0], 0 * nodes[:, 0], "k.")
    ax[0].set(
        title=f"{settings.method}: phi_I (sum in [{total.min():.3f}, {total.max():.3f}])",
        xlabel="x",
    )
    ax[1].plot(x[:, 0], dphi)
    ax[1].set(title="d phi_I / dx", xlabel="x")
    fig.tight_layout()
    paths.append(out / f"{stem}_1d.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # 2D (Figs 1.8, 1.9)
    g = np.linspace(-1.0, 1.0, 11)
    nodes2 = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    t = np.linspace(-1.0, 1.0, 121)
    X, Y = np.meshgrid(t, t, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    sf2 = shape_functions(nodes2, pts, settings)
    centre = int(np.argmin(np.linalg.norm(nodes2, axis=1))) * (sf2.ndof // len(nodes2))
    phi_c = sf2.phi[:, [centre]].toarray().reshape(X.shape)
    dphi_c = sf2.dphi[0][:, [centre]].toarray().reshape(X.shape)
    fig = plt.figure(figsize=(11, 4.5))
    for i, (field, name) in enumerate([(phi_c, "phi_I"), (dphi_c, "d phi_I / dx")]):
        ax3 = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax3.plot_surface(X, Y, field, cmap="viridis", linewidth=0, antialiased=True)
        ax3.set(title=f"{settings.method}, centre node: {name}", xlabel="x", ylabel="y")
    fig.tight_layout()
    paths.append(out / f"{stem}_2d.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def main(argv: list[str]) -> int:
    """Parse the options, draw the pictures, print where they are."""
    args = _parser().parse_args(argv)
    from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

    check_study_folder(args.out)  # before any computation
    base = MeshfreeSettings(
        method=args.method,
        kernel=args.kernel,
        support=args.support,
        basis_order=args.basis_order,
        interpolating=args.interpolating,
    )
    settings = apply_overrides(base, parse_set_items(args.set))
    settings.check()
    if args.basis_order not in (0, 1, 2):
        raise InputError(f"--basis-order {args.basis_order}: choose 0, 1 or 2")
    with study_outputs(args.out) as out:  # all-or-nothing (io/targets.py)
        paths = plot_shapes(settings, out)
    for path in paths:
        print(args.out / Path(path).name)
    return 0
