"""Process-count guard: which paths run distributed, and the refusal of all the others.

A distributed run needs each stage to know about the other ranks (the mesh partition, the
halo of meshfree supports, global DOF numbers, MPI-reduced norms). The static FE and
meshfree paths of the runs in :data:`DISTRIBUTED_RUNS` do (:mod:`dolfinx_meshfree.distributed`,
:mod:`dolfinx_meshfree.meshfree.halo`, docs/parallel.md);
every other path, run with more than one MPI rank, must refuse at once: each rank would
otherwise solve its own partition as if it were the whole domain and return a wrong answer
with exit status 0. (The time-dependent u-p runs of :data:`DISTRIBUTED_DYNAMIC_RUNS` are
distributed too: :mod:`dolfinx_meshfree.solvers.algebra`.)
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from dolfinx_meshfree.errors import InputError

__all__ = [
    "DISTRIBUTED_DYNAMIC_RUNS",
    "DISTRIBUTED_RUNS",
    "SerialOnlyError",
    "distributed_refusal",
    "on_every_rank",
    "require_distributed",
    "require_serial",
    "root_first",
]

#: Scenes whose linear static run is distributed, and the methods (with the keys
#: dirichlet=auto/strong/nitsche/penalty, integration=gauss or vci; meshfree: the mesh
#: vertices as nodes, radial supports from the cloud, spaces/meshfree_space.py).
DISTRIBUTED_RUNS: dict[str, tuple[str, ...]] = {
    "cantilever": ("fem-p1", "fem-p2", "fem-q1", "fem-q2", "efgm", "rkpm", "rpim"),
    "plate-hole": ("fem-p1", "fem-p2", "fem-q1", "fem-q2", "efgm", "rkpm", "rpim"),
    "patch36": ("efgm", "rkpm", "rpim"),
}

_COVERED = (
    "the distributed runs of this version are "
    + "; ".join(f"{s} with {', '.join(m)}" for s, m in DISTRIBUTED_RUNS.items())
    + " (dirichlet=auto, strong, nitsche or penalty; integration=gauss or vci; meshfree: radial "
    "supports, neighbor_mode=radius, no auto_enlarge or singular_weights)"
)


class SerialOnlyError(InputError):
    """A serial-only path was started on more than one MPI rank (exit status 2)."""


#: Scenes whose time-dependent u-p run (solvers.dynamic with the distributed algebra of
#: solvers.algebra) is distributed, and the methods (keys: see :func:`_dynamic_refusal`).
DISTRIBUTED_DYNAMIC_RUNS: dict[str, tuple[str, ...]] = {
    "column-consolidation": ("fem-p1", "fem-p2", "fem-q1", "fem-q2", "efgm", "rkpm", "rpim"),
    "column-dynamic": ("fem-p1", "fem-p2", "fem-q1", "fem-q2", "efgm", "rkpm", "rpim"),
    "infiernillo": ("fem-q1", "rpim"),
}

#: the dam's keys whose paths stay serial: (key, the value that runs distributed)
_DAM_SERIAL_KEYS = (("drainage", "drained"), ("base", "rigid"), ("reservoir", False),
                    ("checkpoint", 0.0), ("restart", ""))

#: what runs distributed, named by a refusal: the static runs and the u-p runs
_COVERED_ALL = (
    _COVERED + "; "
    + "; ".join(f"{s} with {', '.join(m)}" for s, m in DISTRIBUTED_DYNAMIC_RUNS.items())
    + " (FE: an FE p_method, dirichlet=auto or strong; meshfree: p_method the same, "
    "dirichlet=auto, radial supports; "
    "assembler=custom, output_interval=0; --out: the charts; infiernillo: law=elastic, "
    "drainage=drained, base=rigid, reservoir=false, one method, no checkpoint or restart)"
)


#: developers only: lets the Hujeux dam run on > 1 rank although its answer is not the serial
#: one (the tests of the distributed law state, over records short enough to reproduce)
UNREPRODUCIBLE_ENV = "DOLFINX_MESHFREE_MPI_UNREPRODUCIBLE"


def _dam_refusal(method: str, params: Any) -> str | None:
    """The infiernillo keys whose paths are serial-only (docs/parallel.md, the dam).

    ``law=hujeux`` refuses too: its result is not converged (it moves with round-off; a serial
    run whose construction stress is perturbed by 1e-15 moves the 2 s crest motion by 1-50 %),
    so 2 ranks cannot give the serial answer; ``law=elastic`` runs distributed.
    """
    for key, value in _DAM_SERIAL_KEYS:
        if getattr(params, key, value) != value:
            return f"dolfinx-meshfree run infiernillo with {key}={getattr(params, key)}"
    law = getattr(params, "law", "elastic")
    if law != "elastic" and os.environ.get(UNREPRODUCIBLE_ENV) != "1":
        return (f"dolfinx-meshfree run infiernillo with law={law} (the Hujeux dam's result "
                "moves with round-off until the law converges, docs/parallel.md, so more ranks "
                "cannot reproduce the serial run)")
    methods = tuple(getattr(params, "methods", ()) or ())
    if methods and methods != (method,):
        return f"dolfinx-meshfree run infiernillo with methods={','.join(methods)}"
    return None


def _dynamic_refusal(
    scene: str, method: str, params: Any, out: bool, settings: Any = None
) -> str | None:
    """What keeps a u-p run of :data:`DISTRIBUTED_DYNAMIC_RUNS` from the distributed path.

    Meshfree methods: the distributed space of the mesh vertices with radial supports
    (the keys of ``meshfree_space.distributed_settings_refusal``), their serial
    ``dirichlet=auto`` (strong for RPIM, Nitsche for RKPM) and the pressure on the same
    method (equal order).
    """
    methods = DISTRIBUTED_DYNAMIC_RUNS[scene]
    if method not in methods:
        return f"dolfinx-meshfree run {scene} --method {method}"
    if scene == "infiernillo":
        reason = _dam_refusal(method, params)
        if reason is not None:
            return reason
    meshfree = not method.startswith("fem-")
    p_method = getattr(params, "p_method", "") or method
    if p_method not in methods or (p_method != method and (
            meshfree or not p_method.startswith("fem-"))):  # meshfree: equal order only
        return f"dolfinx-meshfree run {scene} --method {method} with p_method={p_method}"
    dirichlet = getattr(params, "dirichlet", "auto")
    if dirichlet not in (("auto",) if meshfree else ("auto", "strong")):
        return f"dolfinx-meshfree run {scene} --method {method} with dirichlet={dirichlet}"
    if meshfree and settings is not None:
        from dolfinx_meshfree.spaces.meshfree_space import distributed_settings_refusal

        key = distributed_settings_refusal(settings)
        if key is not None:
            return f"dolfinx-meshfree run {scene} --method {method} with {key}"
    assembler = getattr(params, "assembler", "custom")
    if assembler != "custom":
        return f"dolfinx-meshfree run {scene} with assembler={assembler}"
    if getattr(params, "output_interval", 0.0) > 0:  # the ParaView series: serial runs only
        return f"dolfinx-meshfree run {scene} with output_interval={params.output_interval}"
    return None


def _world(comm: Any) -> Any:
    if comm is None:
        from dolfinx_meshfree._host import MPI

        return MPI.COMM_WORLD
    return comm


def require_serial(what: str, comm: Any = None, covered: str = "") -> None:
    """Raise :class:`SerialOnlyError` if ``comm`` (default MPI.COMM_WORLD) has > 1 rank.

    Args:
        what: The path that was started (named in the message).
        comm: An mpi4py communicator, e.g. ``mesh.comm``.
        covered: What does run distributed (appended to the message).
    """
    comm = _world(comm)
    if comm.size > 1:
        raise SerialOnlyError(
            f"{what} is serial-only in this version and was started on {comm.size} MPI ranks "
            "(no distributed path of it gives the serial answer); run it without "
            "mpiexec, or with mpiexec -n 1" + (f"; {covered}" if covered else "")
        )


def distributed_refusal(
    scene: str, method: str, params: Any, out: bool, settings: Any = None
) -> str | None:
    """What keeps a ``run`` from the distributed path (None: it has one).

    Args:
        scene: Scene name.
        method: Method name.
        params: The scene's Parameters (its ``dirichlet`` and ``integration`` keys are read).
        out: ``--out`` was given (distributed runs write the XDMF with dolfinx's parallel
            writer; the PNG chart is drawn in serial runs only).
        settings: The run's MeshfreeSettings (meshfree methods: keys whose supports depend on
            more than the cloud are serial-only, ``meshfree_space.distributed_settings_refusal``).
    """
    if scene in DISTRIBUTED_DYNAMIC_RUNS:  # the u-p driver's own keys
        return _dynamic_refusal(scene, method, params, out, settings)
    if method not in DISTRIBUTED_RUNS.get(scene, ()):
        return f"dolfinx-meshfree run {scene} --method {method}"
    dirichlet = getattr(params, "dirichlet", "auto")
    if dirichlet not in ("auto", "strong", "nitsche", "penalty"):
        return f"dolfinx-meshfree run {scene} with dirichlet={dirichlet}"
    integration = getattr(params, "integration", "gauss")
    if integration not in ("gauss", "vci", "auto"):  # auto: gauss (scenes._patch)
        return f"dolfinx-meshfree run {scene} with integration={integration}"
    if settings is not None and not method.startswith("fem-"):
        from dolfinx_meshfree.spaces.meshfree_space import distributed_settings_refusal

        key = distributed_settings_refusal(settings)
        if key is not None:
            return f"dolfinx-meshfree run {scene} --method {method} with {key}"
    return None


def require_distributed(
    scene: str, method: str, params: Any, out: bool, petsc: Any = None, comm: Any = None,
    settings: Any = None,
) -> None:
    """Refuse a ``run`` that needs the distributed path (> 1 rank, or ``--petsc``) and has none.

    Raises:
        SerialOnlyError: more than one rank and no distributed path.
        InputError: ``petsc`` options (``--petsc``) for a run without a distributed path.
    """
    reason = distributed_refusal(scene, method, params, out, settings)
    if reason is None:
        return
    require_serial(reason, comm, _COVERED_ALL)
    if petsc is not None:
        raise InputError(
            f"--petsc sets the options of the distributed solve, which {reason} does not have; "
            f"drop --petsc ({_COVERED})"
        )


def root_first[T](comm: Any, task: Callable[[], T], share: bool = True) -> T | None:
    """Run ``task`` on rank 0 only; its InputError or OSError is raised on every rank.

    All ranks leave together: the others learn of rank 0's failure (as an InputError with
    its message) instead of waiting for it in a later collective.

    Args:
        comm: The communicator.
        task: What rank 0 does (checks of output targets, opening them).
        share: Broadcast the result to every rank; False: the other ranks get None.
    """
    if comm.size == 1:
        return task()
    result, error = None, None
    if comm.rank == 0:
        try:
            result = task()
        except (InputError, OSError) as exc:
            error = str(exc)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise InputError(error)
    if share:
        result = comm.bcast(result, root=0)
    return result


def on_every_rank[T](comm: Any, task: Callable[[], T]) -> T:
    """Run ``task`` (a local computation) on every rank; an InputError on one is every rank's.

    :func:`root_first` for work that every rank does on its own part (e.g. a law that refuses
    the start of a point it owns): the first failing rank's message ends all ranks alike
    (exit 2), none is left waiting in a later collective.
    """
    if comm is None or comm.size == 1:
        return task()
    result, error = None, None
    try:
        result = task()
    except InputError as exc:
        error = str(exc)
    first = next((e for e in comm.allgather(error) if e is not None), None)
    if first is not None:
        raise InputError(first)
    return result  # type: ignore[return-value]
