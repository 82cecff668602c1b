"""Command line: ``dolfinx-meshfree list | mesh | run | study`` (the contract of README.md).

Exit status: 0 success; 2 bad input or numerical failure (one message naming the problem and
a fix that exists); 1 an internal error (one line; ``--verbose`` shows the traceback); 130 /
143 interrupted by SIGINT / SIGTERM. Output targets are checked before any computation and
the whole result set (``--out`` folder, ``--json`` file, checkpoints) is committed at the end
or not at all (:mod:`dolfinx_meshfree.io.targets`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
import traceback
from pathlib import Path

from dolfinx_meshfree import interrupt
from dolfinx_meshfree.errors import InputError, MeshfreeError, NewtonDivergence
from dolfinx_meshfree.parallel import require_serial

__all__ = ["main"]

log = logging.getLogger("dolfinx_meshfree")

PROG = "dolfinx-meshfree"


def _verbosity(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bar, summary or warnings (errors still print)")
    g.add_argument("--verbose", "-v", action="store_true",
                   help="phase messages, and the traceback of an internal error")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="FEM and meshfree Galerkin methods for finite-strain u-p problems (FEniCSx).",
        epilog="First steps: `dolfinx-meshfree list`, then `dolfinx-meshfree list SCENE` for "
               "its keys, then `dolfinx-meshfree run SCENE --out DIR`.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    li = sub.add_parser("list", help="scenes, methods, kernels, studies; `list SCENE`: its keys")
    li.add_argument("scene", nargs="?", help="print every key of this scene (default, unit, "
                    "range, meaning) and the meshfree keys")
    m = sub.add_parser("mesh", help="write a scene's gmsh .msh")
    m.add_argument("scene")
    m.add_argument("-o", "--output", type=Path,
                   help="output .msh file (default meshes/<scene>.msh)")
    m.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    _verbosity(m)
    r = sub.add_parser("run", help="run a scene with one method (`run SCENE --help`: its keys)")
    r.add_argument("scene")
    r.add_argument("--method", default=None,
                   help="method name (default: fem-q1 on quadrilateral scenes, else fem-p1)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key (`dolfinx-meshfree list SCENE` shows them)")
    r.add_argument("--out", type=Path, help="new or empty folder for XDMF/PNG/CSV results")
    r.add_argument("--json", type=Path, help="write the result JSON object to this file")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the contents of an existing non-empty --out folder")
    r.add_argument("--petsc", action="append", default=None, metavar="KEY=VALUE",
                   help="PETSc option of the distributed solve, e.g. --petsc ksp_type=cg "
                        "--petsc pc_type=gamg (default MUMPS LU); selects the distributed path "
                        "also on one rank (docs/parallel.md)")
    _verbosity(r)
    s = sub.add_parser("study", help="sweeps and charts: study NAME --help", add_help=False)
    s.add_argument("study")
    s.add_argument("args", nargs=argparse.REMAINDER)
    return p


def _studies() -> list[str]:
    import dolfinx_meshfree.studies as studies

    mods = pkgutil.iter_modules(studies.__path__)
    return sorted(m.name.replace("_", "-") for m in mods if not m.name.startswith("_"))


def _scene_keys(name: str) -> list[str]:
    """The ``list SCENE`` text: every scene key, then every meshfree key."""
    import dataclasses

    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.params import describe
    from dolfinx_meshfree.scenes import default_method, load_scene, meshfree_specs, scene_specs

    scene = load_scene(name)
    lines = [f"{name}: {scene.SUMMARY}", "",
             f"scene keys (--set KEY=VALUE; default method {default_method(name)}); "
             "columns: key, default, [unit], admissible values -- meaning:"]
    lines += describe(scene.Parameters, scene_specs(scene))
    if getattr(scene, "run", None) is None:
        lines.append("  mesh_file  ''  [-]  path  run on this .msh (it must have the groups "
                     f"{', '.join(scene.REQUIRED_GROUPS)})")
    base = dataclasses.replace(MeshfreeSettings(), **getattr(scene, "MESHFREE_DEFAULTS", {}))
    lines += ["meshfree keys (any meshfree --method):"]
    lines += describe(MeshfreeSettings, meshfree_specs(), base)
    return lines


def _cmd_list(args: argparse.Namespace) -> int:
    if args.scene:
        print("\n".join(_scene_keys(args.scene)))
        return 0
    from dolfinx_meshfree.meshfree import KERNELS
    from dolfinx_meshfree.scenes import SCENES, load_scene
    from dolfinx_meshfree.spaces import all_methods

    print("scenes (`dolfinx-meshfree list SCENE` prints its keys):")
    for name in sorted(SCENES):
        print(f"  {name:22s} {load_scene(name).SUMMARY}")
    print("methods: " + " ".join(all_methods()))
    print("kernels: " + " ".join(KERNELS))
    print("studies: " + " ".join(_studies()))
    return 0


def _set_verbosity(args: argparse.Namespace) -> None:
    if getattr(args, "quiet", False):  # progress bars (tqdm, the dynamic driver) stay off
        os.environ["TQDM_DISABLE"] = "1"
        logging.getLogger().setLevel(logging.ERROR)
    elif getattr(args, "verbose", False):
        logging.getLogger().setLevel(logging.INFO)


def _cmd_mesh(args: argparse.Namespace) -> int:
    from dolfinx_meshfree.io.targets import ResultSet, check_file_target
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import load_scene, split_overrides

    scene = load_scene(args.scene)
    params, _ = split_overrides(scene, parse_set_items(args.set))
    path = check_file_target(args.output or Path("meshes") / f"{args.scene}.msh", "-o", ".msh")
    result = ResultSet(None, {"msh": path})
    try:
        log.info("meshing %s", args.scene)
        tm = scene.mesh(params, msh_path=result.file("msh"))
        result.commit()
    except BaseException:
        result.discard()
        raise
    ncells = tm.mesh.topology.index_map(tm.mesh.topology.dim).size_global
    if not args.quiet:
        print(f"wrote {path}: {tm.mesh.geometry.index_map().size_global} nodes, {ncells} cells, "
              f"groups {', '.join(sorted(tm.groups))}")
    return 0


def _petsc_options(items: list[str] | None) -> dict[str, str] | None:
    """``--petsc KEY=VALUE`` items as a dict (None: no --petsc given)."""
    if items is None:
        return None
    options = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip().lstrip("-")
        if not key or any(ch.isspace() for ch in key):
            raise InputError(f"--petsc {item!r}: expected KEY=VALUE, e.g. --petsc ksp_type=cg")
        options[key] = value.strip() if sep else ""
    return options


def _cmd_run(args: argparse.Namespace) -> int:
    from dolfinx_meshfree._host import MPI
    from dolfinx_meshfree.io.output import write_json_to
    from dolfinx_meshfree.io.targets import (
        ResultSet,
        check_file_target,
        check_folder_target,
        discard_paths,
    )
    from dolfinx_meshfree.parallel import require_distributed, root_first
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import default_method, prepare_run, run_scene

    comm = MPI.COMM_WORLD
    root = comm.rank == 0
    overrides = parse_set_items(args.set)
    petsc = _petsc_options(args.petsc)
    method = args.method or default_method(args.scene, overrides)
    # 1. every value and input file, 2. the process count, 3. every output target: before
    # any computation (targets on rank 0 only: it alone writes)
    prepared = prepare_run(args.scene, method, overrides, has_out=args.out is not None)
    require_distributed(args.scene, method, prepared.params, args.out is not None, petsc,
                        settings=prepared.settings)

    def targets() -> tuple[Path | None, dict[str, Path]]:
        folder = check_folder_target(args.out, args.overwrite) if args.out is not None else None
        files = {"json": check_file_target(args.json, "--json")} if args.json is not None else {}
        if folder is not None and files and files["json"].is_relative_to(folder):
            raise InputError(f"--json {files['json']} lies inside --out {folder}; put it beside")
        return folder, files

    folder, files = root_first(comm, targets)
    log.info("inputs and output targets checked; running %s with %s", args.scene, method)
    result_set = root_first(
        comm, lambda: ResultSet(folder, files, overwrite=args.overwrite), share=False
    )
    # every rank knows rank 0's staging paths: a rank that fails alone aborts the job, rank 0
    # included, before rank 0 could discard them
    staged = comm.bcast(result_set.staged_paths() if root else None, root=0) if comm.size > 1 \
        else []
    try:
        out = result_set.out if root else None  # the staging folder, made by rank 0
        if comm.size > 1 and folder is not None:  # every rank writes its part (XDMF)
            out = Path(comm.bcast(str(out) if root else None, root=0))
        result = run_scene(args.scene, method, overrides, out, prepared, petsc)
        log.info("run finished in %.2f s; committing the results", result["timings"]["total"])
        _check_finite(result)  # the errors are reduced: every rank decides alike
        comm.Barrier()  # every rank's files are closed before rank 0 moves them
        if root:
            if files:
                write_json_to(result_set.file("json"), result)
            interrupt.check()
            result_set.commit()
    except BaseException:
        if root:
            result_set.discard()
        else:
            discard_paths(staged)
        raise
    if not args.quiet and root:
        errs = result.get("errors") or {}
        summary = ", ".join(f"{k}={v:.4g}%" for k, v in errs.items() if v is not None)
        print(
            f"{args.scene} / {method}: {result['dofs']} dofs; "
            f"{summary or 'no exact solution'}; total {result['timings']['total']:.2f} s"
        )
        if folder is not None:
            print(f"results in {folder}")
        if files:
            print(f"JSON in {files['json']}")
    return 0


def _check_finite(result: dict) -> None:
    """A NaN or infinite error indicator is a failed run, not a result (exit 2)."""
    import math

    bad = {k: v for k, v in (result.get("errors") or {}).items()
           if isinstance(v, float) and not math.isfinite(v)}
    if bad:
        shown = ", ".join(f"{k}={v}" for k, v in bad.items())
        raise NewtonDivergence(
            f"the solution is not finite ({shown}): the discrete system is singular or "
            "overflows; nothing was written"
        )


def _cmd_study(args: argparse.Namespace) -> int:
    names = _studies()
    if args.study not in names:
        raise InputError(f"unknown study {args.study!r}; choose one of {', '.join(names)}")
    module = importlib.import_module(f"dolfinx_meshfree.studies.{args.study.replace('-', '_')}")
    return int(module.main(list(args.args)) or 0)


def _scene_help(argv: list[str]) -> bool:
    """``run SCENE --help``: the run options, then every key of SCENE."""
    if len(argv) < 3 or argv[0] != "run" or argv[1].startswith("-"):
        return False
    if not ({"-h", "--help"} & set(argv[2:])):
        return False
    from dolfinx_meshfree.scenes import SCENES

    if argv[1] not in SCENES:
        return False
    sub = _parser()._subparsers._group_actions[0].choices["run"]  # type: ignore[union-attr]
    sub.print_help()
    print()
    print("\n".join(_scene_keys(argv[1])))
    return True


def _error(message: str) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (see the module docstring)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    argv = list(sys.argv[1:] if argv is None else argv)
    interrupt.install()
    verbose = "--verbose" in argv or "-v" in argv
    try:
        import dolfinx_meshfree._host  # noqa: F401  (PETSc, told -no_signal_handler, and MPI
        interrupt.install()  # may still set C handlers at import: ours go in again after them)
        if _scene_help(argv):
            return 0
        args = _parser().parse_args(argv)
        _set_verbosity(args)
        if args.command == "list":
            return _cmd_list(args)
        if args.command == "run":  # refuses by itself the runs that are not distributed
            return _cmd_run(args)
        require_serial(f"dolfinx-meshfree {args.command}")  # before any work or output
        if args.command == "mesh":
            return _cmd_mesh(args)
        return _cmd_study(args)
    except (interrupt.Interrupted, KeyboardInterrupt) as exc:
        signum = getattr(exc, "signum", None) or interrupt.received() or 2
        return _interrupted(signum)
    except BaseException as exc:
        # a signal's exception raised inside numba or a ctypes callback comes back as another
        # error (SystemError, RuntimeError "no compiled object"): it is still the interruption
        if interrupt.received() and not isinstance(exc, SystemExit):
            return _interrupted(interrupt.received())
        return _failure(exc, verbose)
    finally:
        interrupt.restore()


def _failure(exc: BaseException, verbose: bool) -> int:
    """Exit status and one message for an exception that is not an interruption."""
    if isinstance(exc, InputError | MeshfreeError | NewtonDivergence):
        # under MPI every rank meets these alike (inputs are checked on all ranks, results are
        # reduced): one message, from rank 0
        from dolfinx_meshfree._host import MPI

        if MPI.COMM_WORLD.rank == 0:
            _error(str(exc))
        return 2
    if isinstance(exc, OSError):
        _error(f"cannot write or read {exc.filename or 'a file'}: {exc.strerror or exc}; "
               "check free space and permissions (nothing was committed)")
        return 1
    if isinstance(exc, Exception):  # a bug: one line, the traceback with --verbose
        return _internal(exc, verbose)
    raise exc  # SystemExit (argparse, --help), GeneratorExit


def _interrupted(signum: int) -> int:
    import signal

    name = signal.Signals(signum).name
    print(f"{PROG}: interrupted ({name}); no result written", file=sys.stderr)
    return interrupt.exit_status(signum)


def _internal(exc: BaseException, verbose: bool) -> int:
    if verbose:
        traceback.print_exception(exc)
    _error(f"internal error {type(exc).__name__}: {exc} (a bug: rerun with --verbose for the "
           "traceback and report it; nothing was committed)")
    from dolfinx_meshfree._host import MPI

    if MPI.COMM_WORLD.size > 1:  # the other ranks may wait in a collective: end them all
        sys.stderr.flush()
        MPI.COMM_WORLD.Abort(1)
    return 1


if __name__ == "__main__":
    sys.exit(main())
