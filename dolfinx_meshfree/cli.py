"""Command line: ``dolfinx-meshfree list | mesh | run | study`` (the contract of README.md).

Bad input (unknown scene, method or key, malformed value, missing mesh or physical group,
singular moment matrix, Newton divergence) prints one message naming the problem and the fix
and exits with status 2; no partial result file is left behind.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import shutil
import sys
import tempfile
from pathlib import Path

from dolfinx_meshfree.errors import InputError, MeshfreeError, NewtonDivergence
from dolfinx_meshfree.parallel import SerialOnlyError, require_serial

__all__ = ["main"]

log = logging.getLogger("dolfinx_meshfree")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="dolfinx-meshfree",
        description="FEM and meshfree Galerkin methods for finite-strain u-p problems (FEniCSx).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="scenes, methods, kernels and studies")
    m = sub.add_parser("mesh", help="write a scene's gmsh .msh")
    m.add_argument("scene")
    m.add_argument("-o", "--output", type=Path, help="output path (default meshes/<scene>.msh)")
    m.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    r = sub.add_parser("run", help="run a scene with one method")
    r.add_argument("scene")
    r.add_argument("--method", default="fem-p1")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    r.add_argument("--out", type=Path, help="directory for XDMF/PNG/CSV results")
    r.add_argument("--json", type=Path, help="write the result JSON object here")
    r.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    s = sub.add_parser("study", help="sweeps and charts: study NAME --help", add_help=False)
    s.add_argument("study")
    s.add_argument("args", nargs=argparse.REMAINDER)
    return p


def _studies() -> list[str]:
    import dolfinx_meshfree.studies as studies

    mods = pkgutil.iter_modules(studies.__path__)
    return sorted(m.name.replace("_", "-") for m in mods if not m.name.startswith("_"))


def _cmd_list() -> int:
    from dolfinx_meshfree.meshfree import KERNELS
    from dolfinx_meshfree.scenes import SCENES, load_scene
    from dolfinx_meshfree.spaces import all_methods

    print("scenes:")
    for name in sorted(SCENES):
        print(f"  {name:22s} {load_scene(name).SUMMARY}")
    print("methods: " + " ".join(all_methods()))
    print("kernels: " + " ".join(KERNELS))
    print("studies: " + " ".join(_studies()))
    return 0


def _cmd_mesh(args: argparse.Namespace) -> int:
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import load_scene, split_overrides

    scene = load_scene(args.scene)
    params, _ = split_overrides(scene, parse_set_items(args.set))
    path = args.output or Path("meshes") / f"{args.scene}.msh"
    if path.suffix != ".msh":
        raise InputError(f"output {str(path)!r} must end in .msh")
    with tempfile.TemporaryDirectory(dir=path.parent if path.parent.exists() else None) as tmp:
        tmp_path = Path(tmp) / path.name
        tm = scene.mesh(params, msh_path=tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(tmp_path, path)
    ncells = tm.mesh.topology.index_map(tm.mesh.topology.dim).size_global
    print(f"wrote {path}: {tm.mesh.geometry.index_map().size_global} nodes, {ncells} cells, "
          f"groups {', '.join(sorted(tm.groups))}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from dolfinx_meshfree.io.output import write_json_atomic
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import run_scene

    overrides = parse_set_items(args.set)
    if args.quiet:  # progress bars (tqdm, the dynamic driver) stay off for this process
        os.environ["TQDM_DISABLE"] = "1"
    if args.json is not None and args.json.is_dir():
        raise InputError(f"--json {args.json} is a directory; give a file path")
    out_tmp = None
    if args.out is not None:  # write into a temporary sibling, move into place on success
        args.out.parent.mkdir(parents=True, exist_ok=True)
        out_tmp = Path(tempfile.mkdtemp(dir=args.out.parent, prefix=f".{args.out.name}."))
    try:
        result = run_scene(args.scene, args.method, overrides, out_tmp)
        if out_tmp is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            for f in out_tmp.iterdir():
                shutil.move(str(f), args.out / f.name)
    finally:
        if out_tmp is not None:
            shutil.rmtree(out_tmp, ignore_errors=True)
    if args.json is not None:
        write_json_atomic(args.json, result)
    if not args.quiet:
        errs = result.get("errors") or {}
        summary = ", ".join(f"{k}={v:.4g}%" for k, v in errs.items() if v is not None)
        print(
            f"{args.scene} / {args.method}: {result['dofs']} dofs; "
            f"{summary or 'no exact solution'}; total {result['timings']['total']:.2f} s"
        )
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    names = _studies()
    if args.study not in names:
        raise InputError(f"unknown study {args.study!r}; choose one of {', '.join(names)}")
    module = importlib.import_module(f"dolfinx_meshfree.studies.{args.study.replace('-', '_')}")
    return int(module.main(list(args.args)) or 0)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for bad input or numerical failure)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            return _cmd_list()
        require_serial(f"dolfinx-meshfree {args.command}")  # before any work or output
        if args.command == "mesh":
            return _cmd_mesh(args)
        if args.command == "run":
            return _cmd_run(args)
        return _cmd_study(args)
    except SerialOnlyError as exc:  # one message, from rank 0
        from dolfinx_meshfree._host import MPI

        if MPI.COMM_WORLD.rank == 0:
            print(f"dolfinx-meshfree: error: {exc}", file=sys.stderr)
        return 2
    except (InputError, MeshfreeError, NewtonDivergence) as exc:
        print(f"dolfinx-meshfree: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
