"""Distributed runs: the FE static path equals serial; every serial-only path refuses at once.

A distributed run that solved each partition as the whole domain used to exit 0 with a wrong
answer (plate-hole: 220 of 406 DOFs, e_u = 108 %). The static FE path of
``parallel.DISTRIBUTED_RUNS`` is distributed (dolfinx_meshfree/distributed.py): under
``mpiexec -n 2`` and ``-n 3`` it gives the serial JSON numbers; every other path exits 2 with
one message and writes nothing. These tests start real MPI jobs (CI has 2 cores).
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dolfinx_meshfree.parallel import SerialOnlyError, require_serial

MPIEXEC = Path(sys.executable).with_name("mpiexec")
ROOT = Path(__file__).resolve().parents[1]
needs_mpiexec = pytest.mark.skipif(
    not MPIEXEC.exists() and shutil.which("mpiexec") is None, reason="no mpiexec"
)


def _mpi(*args, cwd, n=2):
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    return subprocess.run(
        [exe, "-n", str(n), sys.executable, *args], capture_output=True, text=True, cwd=cwd,
        timeout=300,
    )


def _serial(*args, cwd):
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


@pytest.fixture(scope="module")
def serial_json(tmp_path_factory):
    """The serial CLI's JSON of a scene with a method, run once per pair and module."""
    results: dict[tuple[str, ...], dict] = {}

    def get(method: str, scene: str = "plate-hole", sets: tuple[str, ...] = ()) -> dict:
        key = (scene, method, *sets)
        if key not in results:
            cwd = tmp_path_factory.mktemp(f"serial-{scene}-{method}")
            r = _serial("-m", "dolfinx_meshfree", "run", scene, "--method", method, *sets,
                        "-q", "--json", "s.json", cwd=cwd)
            assert r.returncode == 0, r.stderr
            results[key] = json.loads((cwd / "s.json").read_text())
        return results[key]

    return get


def _relative_gap(a: dict, b: dict) -> float:
    """Largest relative difference of the error indicators and metrics of two JSON results."""
    pairs = [(a["errors"][k], b["errors"][k]) for k in a["errors"]]
    pairs += [(a["metrics"][k], b["metrics"][k]) for k in a["metrics"] if a["metrics"][k]]
    return max(abs(x - y) / abs(x) for x, y in pairs)


class _Comm:
    size = 2


def test_require_serial_names_the_path_and_the_fix():
    with pytest.raises(SerialOnlyError, match="assembly of X is serial-only.*without mpiexec"):
        require_serial("assembly of X", _Comm())


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    "command",
    [
        ["run", "plate-hole", "--method", "sph", "--json", "r.json", "--out", "out"],
        ["run", "plate-hole", "--set", "dirichlet=lagrange", "--json", "r.json"],
        ["run", "plate-hole", "--method", "rkpm", "--set", "neighbor_mode=nearest", "--json",
         "r.json"],
        ["run", "patch36", "--method", "fem-p1", "--json", "r.json"],
        ["run", "patch36", "--method", "efgm", "--set", "integration=scni", "--json", "r.json"],
        ["run", "column-consolidation", "--method", "mlsrk", "--json", "r.json"],
        ["mesh", "plate-hole", "-o", "m.msh"],
        ["study", "convergence", "plate-hole", "--out", "out"],
    ],
)
def test_cli_refuses_under_mpi(tmp_path, command):
    r = _mpi("-m", "dolfinx_meshfree", *command, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("serial-only") == 1 and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written, not even an empty folder


@pytest.mark.parametrize(
    ("scene", "method", "overrides", "named"),
    [
        ("plate-hole", "rkpm", {"dirichlet": "lagrange"}, "dirichlet=lagrange"),
        ("plate-hole", "efgm", {"auto_enlarge": "true"}, "auto_enlarge=true"),
        ("cantilever", "rpim", {"support_shape": "rectangular"}, "support_shape=rectangular"),
        ("plate-hole", "efgm", {"singular_weights": "laouar"}, "singular_weights=laouar"),
        ("cantilever", "efgm", {"integration": "nodal"}, "integration=nodal"),
        ("plate-hole", "rkpm", {"neighbor_mode": "nearest"}, "neighbor_mode=nearest"),
        ("plate-hole", "sph", {}, "--method sph"),
        ("patch36", "fem-p1", {}, "--method fem-p1"),
    ],
)
def test_distributed_refusal_names_the_key(scene, method, overrides, named):
    """What the distributed path does not cover is named (the CLI then exits 2 under MPI)."""
    from dolfinx_meshfree.parallel import distributed_refusal
    from dolfinx_meshfree.scenes import prepare_run

    pr = prepare_run(scene, method, overrides)
    reason = distributed_refusal(scene, method, pr.params, False, pr.settings)
    assert reason is not None and named in reason
    pr = prepare_run(scene, "rkpm" if scene != "patch36" else "efgm", {})
    assert distributed_refusal(scene, pr.method, pr.params, False, pr.settings) is None


_SINGULAR_SCRIPT = '''
import numpy as np
from dolfinx_meshfree._host import MPI, dolfinx
from dolfinx_meshfree.errors import SingularMomentError
from dolfinx_meshfree.integration import point_quadrature
from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.spaces import make_space

comm = MPI.COMM_WORLD
m = dolfinx.mesh.create_unit_square(comm, 6, 6, dolfinx.mesh.CellType.triangle)
space = make_space("rkpm", m, MeshfreeSettings(method="rkpm"), distributed=True)
# rank 1 asks for a point out of every support; rank 0's points are fine
x = np.array([[5.0, 5.0]]) if comm.rank == 1 else np.array([[0.5, 0.5]])
try:
    space.operators(point_quadrature(x, np.ones(1)))
    line = f"RANK {comm.rank} no error"
except SingularMomentError as exc:
    line = f"RANK {comm.rank} raised {'[5.' in str(exc)}"
lines = comm.gather(line, root=0)  # one writer: two ranks' prints can interleave
if comm.rank == 0:
    print("\\n".join(lines), flush=True)
'''


@needs_mpiexec
@pytest.mark.mpi
def test_singular_point_on_one_rank_is_raised_on_all(tmp_path):
    """A singular moment matrix on one rank: every rank raises it (none waits in a collective)."""
    script = tmp_path / "singular.py"
    script.write_text(_SINGULAR_SCRIPT)
    r = _mpi(str(script), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(r.stdout.split("\n")[:2]) == ["RANK 0 raised True", "RANK 1 raised True"]


@needs_mpiexec
@pytest.mark.mpi
def test_api_refuses_on_a_distributed_mesh(tmp_path):
    """The Python API (no CLI) stops at the quadrature stage every assembly path goes through."""
    script = tmp_path / "api.py"
    script.write_text(
        "from dolfinx_meshfree.meshing import build, builders\n"
        "from dolfinx_meshfree.quadrature import cell_quadrature\n"
        "from dolfinx_meshfree.parallel import SerialOnlyError\n"
        "tm = build(builders.rectangle, lx=1.0, ly=1.0, nx=4, ny=4, cell='triangle')\n"
        "try:\n"
        "    cell_quadrature(tm.mesh, 2)\n"
        "except SerialOnlyError:\n"
        "    raise SystemExit(3)\n"
    )
    r = _mpi(str(script), cwd=tmp_path)
    assert r.returncode == 3, (r.stdout, r.stderr)


CG_GAMG = ("--petsc", "ksp_type=cg", "--petsc", "pc_type=gamg", "--petsc", "ksp_rtol=1e-13")


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("scene", "method", "ranks", "sets", "extra"),
    [
        ("plate-hole", "fem-p1", 2, (), ()),
        ("plate-hole", "fem-p2", 2, (), ()),
        ("plate-hole", "fem-p1", 3, (), ()),
        ("plate-hole", "fem-p1", 2, (), CG_GAMG),
        ("plate-hole", "fem-p1", 2, ("--set", "dirichlet=nitsche"), ()),
        ("cantilever", "fem-p1", 2, (), ()),
        # meshfree: EFGM / RKPM by Nitsche (auto), RPIM strong (interpolating)
        ("plate-hole", "efgm", 2, (), ()),
        ("plate-hole", "rkpm", 2, (), ()),
        ("plate-hole", "rpim", 2, (), ()),
        ("plate-hole", "rpim", 3, (), ()),
        ("cantilever", "rkpm", 2, (), ()),
        ("plate-hole", "rkpm", 2, ("--set", "integration=vci"), ()),
    ],
)
def test_distributed_run_equals_serial(tmp_path, serial_json, scene, method, ranks, sets, extra):
    """mpiexec -n 2 / -n 3 give the serial DOF count, errors and metrics to 1e-8 relative."""
    run = ["-m", "dolfinx_meshfree", "run", scene, "--method", method, *sets, "-q"]
    r = _mpi(*run, "--json", "p.json", *extra, cwd=tmp_path, n=ranks)
    assert r.returncode == 0, r.stderr
    serial = serial_json(method, scene, sets)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"]
    assert _relative_gap(serial, parallel) <= 1e-8, (serial["errors"], parallel["errors"])
    assert [f.name for f in tmp_path.iterdir()] == ["p.json"]  # rank 0 alone writes


PATCH_VCI = ("--set", "layout=irregular", "--set", "integration=vci", "--set",
             "dirichlet=nitsche")


@needs_mpiexec
@pytest.mark.mpi
def test_distributed_vci_passes_the_patch_test(tmp_path, serial_json):
    """patch36 irregular, EFGM, VCI + Nitsche on 2 ranks: the patch test passes as in serial.

    Its errors are round-off (~1e-13 %), so they are compared with a floor, not relatively;
    the test can fail: without VCI's per-node sums over the ranks (or with plain Gauss
    integration) the errors are ~0.08 %.
    """
    r = _mpi("-m", "dolfinx_meshfree", "run", "patch36", "--method", "efgm", *PATCH_VCI, "-q",
             "--json", "p.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    serial = serial_json("efgm", "patch36", PATCH_VCI)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"] == 72
    assert max(serial["errors"].values()) < 1e-10
    assert max(parallel["errors"].values()) < 1e-10, parallel["errors"]


@needs_mpiexec
@pytest.mark.mpi
def test_distributed_out_writes_the_xdmf_once(tmp_path):
    """--out under MPI: rank 0 stages and commits, every rank writes its part of the XDMF."""
    r = _mpi("-m", "dolfinx_meshfree", "run", "plate-hole", "--method", "fem-p1", "-q",
             "--out", "out", "--json", "r.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(f.name for f in tmp_path.iterdir()) == ["out", "r.json"]  # no staging left
    out = tmp_path / "out"
    assert sorted(f.name for f in out.iterdir()) == ["plate-hole_fem-p1.h5",
                                                     "plate-hole_fem-p1.xdmf"]
    xdmf = (out / "plate-hole_fem-p1.xdmf").read_text()
    assert 'Attribute Name="u"' in xdmf
    assert json.loads((tmp_path / "r.json").read_text())["dofs"] == 406


@needs_mpiexec
@pytest.mark.mpi
def test_internal_error_on_one_rank_ends_the_job(tmp_path):
    """A bug on one rank while the others wait in a collective: message, abort, no hang."""
    script = tmp_path / "bug.py"
    script.write_text(
        "import sys\n"
        "import dolfinx_meshfree.scenes as scenes\n"
        "from dolfinx_meshfree import cli\n"
        "from dolfinx_meshfree._host import MPI\n"
        "def run_scene(*args, **kwargs):\n"
        "    if MPI.COMM_WORLD.rank == 1:\n"
        "        raise RuntimeError('boom on rank 1')\n"
        "    MPI.COMM_WORLD.barrier()  # rank 0 waits for rank 1 forever without the abort\n"
        "scenes.run_scene = run_scene\n"
        "sys.exit(cli.main(['run', 'plate-hole', '--json', 'r.json', '--out', 'out']))\n"
    )
    r = _mpi(str(script), cwd=tmp_path)
    assert r.returncode != 0 and "internal error RuntimeError: boom on rank 1" in r.stderr, (
        r.returncode, r.stderr)
    # no result, and rank 0's hidden staging file and lock are gone: rank 1 removed them
    # before aborting the job
    assert sorted(f.name for f in tmp_path.iterdir()) == ["bug.py"], r.stderr


_HALO_SCRIPT = '''
import numpy as np
from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.meshfree.halo import halo_index_map, support_halo
comm = MPI.COMM_WORLD
rng = np.random.default_rng(7)
X = rng.random((400, 2)); R = 0.05 + 0.15 * rng.random(400)
slab = np.minimum((X[:, 0] * comm.size).astype(int), comm.size - 1)
mine = np.flatnonzero(slab == comm.rank)
counts = np.bincount(slab, minlength=comm.size)
gid = np.empty(400, np.int64)
for r in range(comm.size):
    gid[slab == r] = counts[:r].sum() + np.arange(counts[r])
pts = np.random.default_rng(comm.rank).random((300, 2))
pts[:, 0] = (comm.rank + pts[:, 0]) / comm.size
halo = support_halo(comm, X[mine], R[mine], pts)
dist = np.linalg.norm(X[:, None, :] - pts[None], axis=2).min(axis=1)
want = np.sort(gid[(dist < R) & (slab != comm.rank)])
ok = np.array_equal(halo.global_index, want)
ok = ok and np.allclose(X[np.argsort(gid)][halo.global_index], halo.x)
im = halo_index_map(comm, len(mine), halo)
ok = ok and im.size_global == 400 and np.array_equal(im.ghosts, halo.global_index)
ok = comm.allreduce(int(ok), op=MPI.MIN)
if comm.rank == 0:
    print("HALO", "ok" if ok else "FAIL", len(want), len(halo.global_index))
'''


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_support_halo_equals_brute_force(tmp_path, ranks):
    """The bounding-box halo holds exactly the other ranks' nodes whose support reaches a point.

    400 nodes with radii in [0.05, 0.2] owned by x-slabs, 300 points per rank in its slab;
    brute force: every node against every point (the test knows the whole cloud).
    """
    script = tmp_path / "halo.py"
    script.write_text(_HALO_SCRIPT)
    r = _mpi(str(script), cwd=tmp_path, n=ranks)
    assert r.returncode == 0, r.stderr
    assert "HALO ok" in r.stdout, r.stdout


def test_box_distance():
    from dolfinx_meshfree.meshfree.halo import box_distance

    x = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 3.0]])
    d = box_distance(x, np.array([0.0, 0.0]), np.array([1.0, 1.0]))
    assert np.allclose(d, [0.0, 1.0, np.hypot(1.0, 2.0)])
    assert np.all(np.isinf(box_distance(x, np.array([1.0, 1.0]), np.array([0.0, 0.0]))))


_MATRIX_SCRIPT = '''
import numpy as np
import ufl
from dolfinx_meshfree._host import MPI, PETSc, dolfinx
from dolfinx_meshfree import distributed as dist
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.physics.elastic import elasticity_tangent
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.spaces.fe import FESpace

E, NU, DEG = 1000.0, 0.3, 2
m = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 6, 5, dolfinx.mesh.CellType.triangle)
x = m.geometry.x
x[:, 0] += 0.07 * np.sin(3.0 * x[:, 1]) * x[:, 0]
V = dolfinx.fem.functionspace(m, ("Lagrange", DEG, (2,)))
S = FESpace(dolfinx.fem.functionspace(m, ("Lagrange", DEG)))
dx = ufl.Measure("dx", domain=m, metadata={"quadrature_degree": 2 * DEG})
u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
lm, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
eps = lambda w: ufl.sym(ufl.grad(w))
sig = lambda w: lm * ufl.tr(eps(w)) * ufl.Identity(2) + 2 * mu * eps(w)
xs = ufl.SpatialCoordinate(m)
a_form = dolfinx.fem.form(ufl.inner(sig(u), eps(v)) * dx)
L_form = dolfinx.fem.form(ufl.inner(ufl.as_vector((xs[1], 1.0)), v) * dx)
m.topology.create_connectivity(1, 2)
facets = dolfinx.mesh.locate_entities_boundary(m, 1, lambda p: np.isclose(p[0], 0.0))
dofs = dolfinx.fem.locate_dofs_topological(V, 1, facets)
g = dolfinx.fem.Function(V)
g.interpolate(lambda p: np.stack([0.01 + 0.0 * p[0], 0.02 * p[1]]))
bc = dolfinx.fem.dirichletbc(g, dofs)
A_ref = dolfinx.fem.petsc.assemble_matrix(a_form, bcs=[bc])
A_ref.assemble()
b_ref = dolfinx.fem.petsc.assemble_vector(L_form)
dolfinx.fem.petsc.apply_lifting(b_ref, [a_form], bcs=[[bc]])
b_ref.ghostUpdate(addv=PETSc.InsertMode.ADD_VALUES, mode=PETSc.ScatterMode.REVERSE)
dolfinx.fem.petsc.set_bc(b_ref, [bc])

quad = cell_quadrature(m, 2 * DEG, distributed=True)
op = S.operators(quad)
K = assemble_matrix(op, op, elasticity_tangent(quad.size, 2, E, NU))
f = np.zeros((quad.size, 2, 3))
f[:, :, 0] = np.stack([quad.x[:, 1], np.ones(quad.size)], axis=1)
layout = dist.dof_layout(S, 2)
nodes = dolfinx.fem.locate_dofs_topological(S.V, 1, facets).astype(np.int64)
bdofs = np.sort(np.concatenate([2 * nodes, 2 * nodes + 1]))
gvals = g.x.array[bdofs]
A, b = dist.global_system(K, assemble_vector(op, f), layout, bdofs, gvals)
A.axpy(-1.0, A_ref)
b.axpy(-1.0, b_ref)
gap = (A.norm() / A_ref.norm(), b.norm() / b_ref.norm())
if MPI.COMM_WORLD.rank == 0:
    print(f"GAP {gap[0]:.3e} {gap[1]:.3e}")
'''


@needs_mpiexec
@pytest.mark.mpi
def test_global_system_equals_dolfinx_under_mpi(tmp_path):
    """The one assembler's local output, made global, equals dolfinx's own parallel assembly.

    Matrix and right-hand side of P2 plane-strain elasticity on 2 ranks with Dirichlet data
    on x = 0 (dolfinx: assemble_matrix(bcs), apply_lifting, set_bc) to round-off.
    """
    script = tmp_path / "matrix.py"
    script.write_text(_MATRIX_SCRIPT)
    r = _mpi(str(script), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    gaps = [float(t) for t in r.stdout.split("GAP")[1].split()]
    assert max(gaps) <= 1e-12, gaps


def test_petsc_path_on_one_rank_equals_serial():
    """--petsc (the distributed path on one rank) equals the serial path; options are removed."""
    from dolfinx_meshfree._host import PETSc
    from dolfinx_meshfree.scenes import run_scene

    serial = run_scene("plate-hole", "fem-p1", {}, None)
    lu = run_scene("plate-hole", "fem-p1", {}, None, petsc={})
    cg = run_scene("plate-hole", "fem-p1", {}, None,
                   petsc={"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": "1e-13"})
    assert lu["dofs"] == cg["dofs"] == serial["dofs"] == 406
    assert _relative_gap(serial, lu) <= 1e-10
    assert _relative_gap(serial, cg) <= 1e-8
    assert not PETSc.Options().hasName("dmf_ksp_type")


def test_petsc_refused_where_there_is_no_distributed_path(tmp_path):
    r = _serial("-m", "dolfinx_meshfree", "run", "plate-hole", "--method", "sph",
                "--petsc", "ksp_type=cg", "--json", "r.json", cwd=tmp_path)
    assert r.returncode == 2 and "--petsc" in r.stderr and "drop --petsc" in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_meshfree_petsc_path_on_one_rank_equals_serial():
    """The distributed meshfree space on one rank (--petsc) gives the serial answer."""
    from dolfinx_meshfree.scenes import run_scene

    serial = run_scene("plate-hole", "rkpm", {}, None)
    lu = run_scene("plate-hole", "rkpm", {}, None, petsc={})
    assert lu["dofs"] == serial["dofs"] == 406
    assert _relative_gap(serial, lu) <= 1e-10


def test_polygon_distance():
    from dolfinx_meshfree.meshfree.halo import polygon_distance

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    x = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 3.0], [0.5, -0.25]])
    d = polygon_distance(x, np.repeat(square[None], 4, axis=0))
    assert np.allclose(d, [0.0, 1.0, np.hypot(1.0, 2.0), 0.25])
    clockwise = square[::-1]
    assert polygon_distance(x[:1], clockwise[None])[0] == 0.0


_SPACE_SCRIPT = r'''
import sys
import numpy as np
from dolfinx_meshfree._host import MPI, dolfinx
from dolfinx_meshfree.integration import cell_vertices
from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
from dolfinx_meshfree.meshfree.halo import node_spacing, polygon_distance
from dolfinx_meshfree.meshfree.neighbors import node_spacing as serial_spacing
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.solvers.boundary import _distributed_boundary_nodes
from dolfinx_meshfree.spaces.meshfree_space import distributed_meshfree_space

comm = MPI.COMM_WORLD
cell, method, cloud = sys.argv[1], sys.argv[2], sys.argv[3] == "cloud"
m = dolfinx.mesh.create_unit_square(comm, 9, 7, getattr(dolfinx.mesh.CellType, cell))
x = m.geometry.x
x[:, 0] += 0.04 * np.sin(5.0 * x[:, 1]) * x[:, 0] * (1 - x[:, 0])  # variable spacing
support = 3.0 if cloud else 2.3
s = MeshfreeSettings(method=method, support=support,
                     kernel="wendland-c2" if method == "rpim" else "spline2")
nodes = None
if cloud:  # a user cloud, the same on every rank: random interior + points on the sides
    # (on the left, right and bottom at the mesh vertices: shared by the ranks' cells there)
    t, u = np.linspace(0.0, 1.0, 8), np.linspace(0.0, 1.0, 10)[1:-1]
    sides = np.vstack([np.c_[0 * t, t], np.c_[0 * t + 1, t], np.c_[u, 0 * u],
                       np.c_[u, 0 * u + 1]])
    nodes = np.vstack([0.02 + 0.96 * np.random.default_rng(5).random((150, 2)), sides])
space = distributed_meshfree_space(m, s, nodes)
n = space.n_owned
own = space.nodes[:n]
allx = np.vstack(comm.allgather(own))  # rank-contiguous global numbering (the test only)
off = comm.exscan(n) or 0
checks = {}
known = None if cloud else x[m.geometry.index_map().size_local:, :2]
c = node_spacing(comm, own, 3, known)
checks["spacing"] = np.allclose(c, serial_spacing(allx, 3)[off:off + n], rtol=0, atol=1e-15)
if cloud:
    checks["partition"] = comm.allreduce(n) == len(nodes)
R = support * serial_spacing(allx, 3)
dm, xg = cell_vertices(m)
cells = xg[dm][:, :, :2]
gap = np.array([polygon_distance(np.repeat(p[None], len(cells), 0), cells).min() for p in allx])
reach = np.flatnonzero(gap < R)  # brute force: every node against every owned cell
checks["halo"] = np.array_equal(np.asarray(space.index_map.ghosts),
                                reach[(reach < off) | (reach >= off + n)])
q = cell_quadrature(m, 4, distributed=True)
op = space.operators(q)
ref = shape_functions(allx, q.x, s)  # the serial shape functions on the whole cloud
gid = space.index_map.local_to_global(np.arange(space.n, dtype=np.int32))
err = 0.0
for mine, full in zip((op.phi, *op.dphi), (ref.phi, *ref.dphi)):
    dense = np.zeros((q.size, len(allx)))
    dense[:, gid] = mine.toarray()
    err = max(err, np.abs(dense - full.toarray()).max() / np.abs(full.toarray()).max())
checks["shape"] = err < 1e-12


def on_segments(p, seg):  # brute force: nodes p within 1e-12 of a segment (a, b)
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    t = np.clip(np.einsum("nfk,fk->nf", p[:, None] - a, ab) / (ab * ab).sum(1), 0, 1)
    dist = np.linalg.norm(p[:, None] - a - t[..., None] * ab, axis=2)
    return np.flatnonzero(dist.min(axis=1) < 1e-12) if len(seg) else np.zeros(0, int)


m.topology.create_connectivity(1, 2)
facets = dolfinx.mesh.locate_entities_boundary(m, 1, lambda p: np.isclose(p[0], 0.0))
found = _distributed_boundary_nodes(m, space, facets)
checks["boundary"] = np.array_equal(found[found < n], np.flatnonzero(np.isclose(own[:, 0], 0)))
# completion: only one rank holds the facets; their other owners must find their nodes. The
# holder is chosen so that some of its facet nodes are owned elsewhere: dolfinx gave shared
# vertices to a higher rank here, cloud_partition gives a shared node to the lowest rank
last = comm.size - 1 if cloud else 0
every = dolfinx.mesh.exterior_facet_indices(m.topology)
part = every if comm.rank == last else every[:0]
seg = x[dolfinx.mesh.entities_to_geometry(m, 1, part)][:, :, :2]
seg = comm.bcast(seg if comm.rank == last else None, root=last)
found = _distributed_boundary_nodes(m, space, part)
hit = on_segments(own, seg)
checks["completion"] = np.array_equal(found[found < n], hit)
remote = comm.allreduce(int(hit.size) if comm.rank != last else 0)
bad = [k for k, v in checks.items() if not comm.allreduce(int(v), op=MPI.MIN)]
ghosts = comm.allreduce(space.index_map.num_ghosts)
if comm.rank == 0:
    print("SPACE", "ok" if not bad else "FAIL " + " ".join(bad), f"{err:.1e}", ghosts, remote)
'''


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("cell", "method", "ranks", "cloud"),
    [
        ("triangle", "rkpm", 3, "vertices"),
        ("quadrilateral", "efgm", 2, "vertices"),
        ("triangle", "rpim", 2, "vertices"),
        ("triangle", "rkpm", 3, "cloud"),
    ],
)
def test_distributed_meshfree_space_equals_serial(tmp_path, cell, method, ranks, cloud):
    """Supports, halo, shape functions and boundary nodes of the distributed space.

    A perturbed 9 x 7 grid (variable supports): c_I equals the serial k-th-neighbour
    distance; the halo holds exactly the other ranks' nodes whose support reaches an owned
    cell (brute force); phi and grad phi at the owned cells' quadrature points equal the
    serial ones on the whole cloud; boundary nodes are found by their owners, also when only
    another rank holds the facets (on 3 ranks the triangle mesh has such nodes). ``cloud``:
    a user cloud (not the vertices), partitioned by the owned cells.
    """
    script = tmp_path / "space.py"
    script.write_text(_SPACE_SCRIPT)
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    r = subprocess.run([exe, "-n", str(ranks), sys.executable, str(script), cell, method, cloud],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "SPACE ok" in r.stdout, r.stdout
    if ranks == 3:
        assert int(r.stdout.split()[-1]) > 0  # the completion was exercised


_NODAL_SCRIPT = r'''
import numpy as np
from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.io.output import nodal_displacement_function
from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.scenes import plate_hole
from dolfinx_meshfree.solvers.static import solve_elasticity
from dolfinx_meshfree.spaces import make_space

comm = MPI.COMM_WORLD
p = plate_hole.Parameters(mesh_size=0.8)  # coarse: a fast test
tm = plate_hole.mesh(p)
distributed = comm.size > 1
space = make_space("rkpm", tm.mesh, MeshfreeSettings(method="rkpm"), distributed=distributed)
dirichlet, tractions = plate_hole.problem(p)
sol = solve_elasticity(tm, space, p.E, p.nu, dirichlet, tractions, quad_degree=4,
                       petsc_options={} if distributed else None)
u1 = nodal_displacement_function(tm, sol)  # u(x_I) = sum_J phi_J(x_I) d_J at the vertices
V1 = u1.function_space
n1 = V1.dofmap.index_map.size_local
rows = np.c_[V1.tabulate_dof_coordinates()[:n1, :2], u1.x.array.reshape(-1, 2)[:n1]]
parts = comm.gather(rows, root=0)
if comm.rank == 0:
    rows = np.vstack(parts)
    key = np.round(rows[:, :2], 9) + 0.0  # + 0.0: -0.0 -> 0.0
    np.save(f"u{comm.size}.npy", rows[np.lexsort((key[:, 1], key[:, 0]))])
'''


@needs_mpiexec
@pytest.mark.mpi
def test_distributed_meshfree_nodal_values_equal_serial(tmp_path):
    """u(x_I) = sum_J phi_J(x_I) d_J at the vertices (the --out field) on 2 ranks = serial.

    RKPM coefficients are not nodal values: each owned vertex needs its halo's
    coefficients; the ghosts come from their owners (forward scatter).
    """
    script = tmp_path / "nodal.py"
    script.write_text(_NODAL_SCRIPT)
    assert _serial(str(script), cwd=tmp_path).returncode == 0
    r = _mpi(str(script), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    serial, parallel = np.load(tmp_path / "u1.npy"), np.load(tmp_path / "u2.npy")
    assert serial.shape == parallel.shape and len(serial) > 50
    assert np.allclose(serial[:, :2], parallel[:, :2], rtol=0, atol=1e-12)
    assert np.abs(serial[:, 2:] - parallel[:, 2:]).max() <= 1e-10 * np.abs(serial[:, 2:]).max()


def test_misspelt_petsc_option_is_an_error():
    from dolfinx_meshfree.errors import InputError
    from dolfinx_meshfree.scenes import run_scene

    with pytest.raises(InputError, match="ksp_tpye"):
        run_scene("plate-hole", "fem-p1", {}, None, petsc={"ksp_tpye": "cg"})


def test_failed_krylov_solve_names_the_fix():
    from dolfinx_meshfree.scenes import run_scene

    with pytest.raises(RuntimeError, match="ksp_max_it"):
        run_scene("plate-hole", "fem-p1", {}, None,
                  petsc={"ksp_type": "cg", "pc_type": "none", "ksp_max_it": "2",
                         "ksp_error_if_not_converged": "0"})


def test_rigid_body_modes_span_the_kernel():
    """The near null space of GAMG: K times each rigid-body mode vanishes (free body)."""
    from dolfinx_meshfree import distributed as dist
    from dolfinx_meshfree.assembly import assemble_matrix
    from dolfinx_meshfree.meshing import build, builders
    from dolfinx_meshfree.physics.elastic import elasticity_tangent
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.spaces import fe_space

    tm = build(builders.rectangle, lx=2.0, ly=1.0, nx=4, ny=3, cell="triangle")
    space = fe_space(tm.mesh, "fem-p1")
    quad = cell_quadrature(tm.mesh, 2)
    op = space.operators(quad)
    K = assemble_matrix(op, op, elasticity_tangent(quad.size, 2, 1000.0, 0.3))
    layout = dist.dof_layout(space, 2)
    ns = dist.rigid_body_modes(space.node_coordinates(), layout)
    vecs = ns.getVecs()
    assert len(vecs) == 3
    for v in vecs:
        assert np.abs(K @ v.array_r).max() <= 1e-10 * abs(K).max()
    ns.destroy()
