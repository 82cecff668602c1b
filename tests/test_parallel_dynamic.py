"""Distributed u-p runs: the column scenes (FE and meshfree) under mpiexec give the serial JSON.

The time-dependent driver (solvers.dynamic) reaches its vectors and matrices through the
algebra of solvers/algebra.py; on a mesh of more than one rank it is the distributed one
(ghost accumulation, MPI-reduced norms and decisions, MUMPS on an MPIAIJ). These tests run
real MPI jobs (CI has 2 cores) on a shortened consolidation (t_end = 2 s: 57 steps of the
grid) and compare with the serial CLI; what stays serial refuses with exit 2.
"""

import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

MPIEXEC = Path(sys.executable).with_name("mpiexec")
needs_mpiexec = pytest.mark.skipif(
    not MPIEXEC.exists() and shutil.which("mpiexec") is None, reason="no mpiexec"
)
SCENE = "column-consolidation"
#: a short consolidation: t_end = 2 s, steps from 1 ms growing by 1.3 to 0.1 s (34 steps)
SHORT = {"t_end": "2", "dt_growth": "1.3"}
SETS = tuple(x for k, v in SHORT.items() for x in ("--set", f"{k}={v}"))
#: metrics of the physics and of the step control: equal to 1e-8 relative (the counts exactly)
COMPARED = ("terzaghi_error", "oscillation", "steps", "newton_iterations", "halvings")
#: below this a metric is round-off (the short run's oscillation index is ~1e-16): absolute
FLOOR = 1e-12


def _run(*args, cwd, n=0):
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    head = [exe, "-n", str(n), sys.executable] if n else [sys.executable]
    return subprocess.run([*head, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def serial_json():
    """The serial run of the short column with ``overrides`` (in this process), once each."""
    from dolfinx_meshfree.scenes import run_scene

    results: dict[tuple, dict] = {}

    def get(method: str, overrides: dict[str, str]) -> dict:
        key = (method, *sorted(overrides.items()))
        if key not in results:
            results[key] = run_scene(SCENE, method, {**SHORT, **overrides}, None)
        return results[key]

    return get


def _gaps(a: dict, b: dict, keys: tuple[str, ...] = COMPARED) -> dict[str, float]:
    """Relative differences of the compared metrics (absolute below FLOOR)."""
    out = {}
    for k in keys:
        x, y = a["metrics"][k], b["metrics"][k]
        out[k] = abs(x - y) / max(abs(x), FLOOR)
        if abs(x) < FLOOR and abs(y) < FLOOR:
            out[k] = 0.0
    return out


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("method", "ranks", "overrides"),
    [
        ("fem-q1", 2, {}),
        ("fem-q1", 2, {"solver": "newton"}),
        ("fem-q1", 3, {"t_end": "0.6", "dt_first": "0.01"}),  # 10 steps: 3 ranks, 2 cores
    ],
)
def test_distributed_consolidation_equals_serial(tmp_path, serial_json, method, ranks,
                                                 overrides):
    """mpiexec -n 2 / -n 3: the serial DOF count, Terzaghi error, oscillation and step counts.

    The worst accepted relative residual is a round-off quantity (1e-15 .. 1e-11, different
    on every partition): it is checked against the tolerance, not compared.
    """
    sets = [x for k, v in overrides.items() for x in ("--set", f"{k}={v}")]
    r = _run("-m", "dolfinx_meshfree", "run", SCENE, "--method", method, *SETS, *sets, "-q",
             "--json", "p.json", cwd=tmp_path, n=ranks)
    assert r.returncode == 0, r.stderr
    serial = serial_json(method, overrides)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"]
    gaps = _gaps(serial, parallel)
    assert max(gaps.values()) <= 1e-8, (gaps, serial["metrics"], parallel["metrics"])
    assert parallel["metrics"]["worst_relative_residual"] <= 1e-8
    assert [f.name for f in tmp_path.iterdir()] == ["p.json"]  # rank 0 alone writes


P_WAVE = {"t_end": "1.5", "dt": "0.02"}
SETS_P = tuple(x for k, v in P_WAVE.items() for x in ("--set", f"{k}={v}"))


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_distributed_column_dynamic_equals_serial(tmp_path, mass):
    """The P wave (Newmark GN22, initial acceleration from equilibrium) on 2 ranks = serial.

    75 steps of 0.02 s (the first period and the arrival at mid-height), consistent or
    row-sum lumped mass (summed over the ranks like any matrix). With --out, rank 0 draws
    the serial run's chart from the reduced histories.
    """
    from dolfinx_meshfree.scenes import run_scene

    r = _run("-m", "dolfinx_meshfree", "run", "column-dynamic", "--method", "fem-q1", *SETS_P,
             "--set", f"mass={mass}", "-q", "--json", "p.json", "--out", "out", cwd=tmp_path,
             n=2)
    assert r.returncode == 0, r.stderr
    assert sorted(f.name for f in tmp_path.iterdir()) == ["out", "p.json"]  # no staging left
    assert [f.name for f in (tmp_path / "out").iterdir()] == [
        "column_dynamic_fem-q1_small_0.2kPa.png"
    ]
    serial = run_scene("column-dynamic", "fem-q1", {**P_WAVE, "mass": mass}, None)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"] == 44
    keys = ("period_error", "arrival_error", "steps", "newton_iterations", "halvings")
    gaps = _gaps(serial, parallel, keys)
    assert max(gaps.values()) <= 1e-8, (gaps, serial["metrics"], parallel["metrics"])


_PLASTIC_SCRIPT = """
import json
import numpy as np
from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.materials.drucker_prager import DruckerPrager
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.spaces import make_space

tm = build(builders.column, height=4.0, width=2.0, mesh_size=0.5, cell="quadrilateral")
su = make_space("fem-q1", tm.mesh, None)
law = DruckerPrager(E=30e6, nu=0.3, phi=10.0, c=1e3)
model = Model(tm, su, law, BiotParameters(rho=2000.0, gravity=(0.0, -9.81)),
              displacements=_column.oedometric_supports(),
              tractions=[_column.surface_load(400e3, ramp=1.0)])
opt = Options(mode="static", newton="full", quad_degree=2, quiet=True)
top, _ = _column.probe_nodes(su, np.array([[1.0, 4.0]]))
res = simulate(model, opt, np.linspace(0.1, 1.0, 10),
               record=lambda st, s: _column.take(st.U[:, 1], top)[0])
u = _column.sum_ranks(np.array(res.records), tm.mesh.comm)
if MPI.COMM_WORLD.rank == 0:
    print("RESULT", json.dumps({"u": u.tolist(), "it": res.iterations}))
"""


@needs_mpiexec
@pytest.mark.mpi
def test_plastic_column_on_two_ranks_equals_serial(tmp_path, capsys):
    """A nonlinear law's state on the rank of its points: Drucker-Prager, Newton, 2 ranks.

    Drained column (gravity, oedometric supports) under a surface load ramped to 400 kPa in
    10 steps, yielding (settlement increments 4.7 mm per 40 kPa against 4.0 mm elastic):
    the top settlement history and the Newton iterations equal the serial run's.
    """
    script = tmp_path / "plastic.py"
    script.write_text(_PLASTIC_SCRIPT)
    r = _run(str(script), cwd=tmp_path, n=2)
    assert r.returncode == 0, r.stderr
    parallel = json.loads(r.stdout.split("RESULT")[1])
    exec(compile(_PLASTIC_SCRIPT, "plastic", "exec"), {})  # serial, in this process
    serial = json.loads(capsys.readouterr().out.split("RESULT")[1])
    assert parallel["it"] == serial["it"]
    assert max(abs(a - b) / abs(a) for a, b in zip(serial["u"][1:], parallel["u"][1:],
                                                   strict=True)) <= 1e-10
    steps = -np.diff(serial["u"][1:])
    assert steps.min() > 4.5e-3  # plastic: the elastic oedometric increment is 4.0 mm


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("scene", "method", "ranks", "overrides"),
    [
        # strong data at the RPIM boundary nodes (halo nodes on the group included), the
        # projection stabilisation, the three depth probes by the owners' nodal rows
        (SCENE, "rpim", 2, SHORT),
        (SCENE, "rpim", 3, {"t_end": "0.6", "dt_first": "0.01"}),
        # Nitsche u data on the owned boundary facets (h of the whole mesh); the top
        # displacement u(x_I) = sum_J phi_J(x_I) d_J, not the coefficients (RKPM)
        ("column-dynamic", "rkpm", 2, P_WAVE),
        ("column-dynamic", "efgm", 2, P_WAVE),
        ("column-dynamic", "rpim", 2, P_WAVE),  # strong data in the dynamic run
        # Nitsche data of u (bottom, sides) and of p (the drained top) on the owned facets
        (SCENE, "rkpm", 2, SHORT),
    ],
)
def test_distributed_meshfree_columns_equal_serial(tmp_path, scene, method, ranks, overrides):
    """Meshfree u-p columns on 2 / 3 ranks: owned nodes + halo, the serial metrics to 1e-8."""
    from dolfinx_meshfree.scenes import run_scene

    sets = [x for k, v in overrides.items() for x in ("--set", f"{k}={v}")]
    r = _run("-m", "dolfinx_meshfree", "run", scene, "--method", method, *sets, "-q",
             "--json", "p.json", cwd=tmp_path, n=ranks)
    assert r.returncode == 0, r.stderr
    serial = run_scene(scene, method, dict(overrides), None)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"]
    keys = (("terzaghi_error", "oscillation") if scene == SCENE
            else ("period_error", "arrival_error")) + ("steps", "newton_iterations", "halvings")
    gaps = _gaps(serial, parallel, keys)
    assert max(gaps.values()) <= 1e-8, (gaps, serial["metrics"], parallel["metrics"])


#: u-p runs that stay serial; each must exit 2 under MPI with one message
REFUSED = [
    ["run", SCENE, "--method", "mlsrk", "--json", "r.json"],
    ["run", SCENE, "--method", "rpim", "--set", "p_method=fem-q1", "--json", "r.json"],
    ["run", SCENE, "--method", "rpim", "--set", "p_method=rkpm", "--json", "r.json"],
    ["run", SCENE, "--method", "rpim", "--set", "dirichlet=nitsche", "--json", "r.json"],
    ["run", SCENE, "--method", "fem-q1", "--set", "p_method=rkpm", "--json", "r.json"],
    ["run", SCENE, "--method", "fem-q1", "--set", "p_method=rpim", "--json", "r.json"],
    ["run", SCENE, "--method", "fem-q1", "--set", "dirichlet=nitsche", "--json", "r.json"],
    ["run", SCENE, "--method", "fem-q1", "--set", "assembler=dolfinx", "--json", "r.json"],
    ["run", SCENE, "--method", "fem-q1", "--set", "output_interval=1", "--out", "out"],
    ["run", "column-dynamic", "--method", "rki", "--json", "r.json"],
    ["run", "column-dynamic", "--method", "rkpm", "--set", "dirichlet=penalty", "--json",
     "r.json"],
    ["run", "column-dynamic", "--method", "rkpm", "--set", "neighbor_mode=nearest", "--json",
     "r.json"],
    ["run", "simple-shear", "--json", "r.json"],
    ["run", "footing", "--json", "r.json"],
    # the dam: what docs/parallel.md lists as serial-only (elastic, drained, rigid base, one method)
    ["run", "infiernillo", "--json", "r.json"],  # law=hujeux: not reproducible (unconverged)
    ["run", "infiernillo", "--set", "law=elastic", "--method", "efgm", "--json", "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--method", "fem-q2", "--json", "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "drainage=coupled", "--json", "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "base=compliant", "--json", "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "reservoir=true", "--json", "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "methods=fem-q1,rpim", "--json",
     "r.json"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "checkpoint=0.02", "--out", "out"],
    ["run", "infiernillo", "--set", "law=elastic", "--set", "output_interval=0.1", "--out", "out"],
]

_REFUSAL_SCRIPT = """
import contextlib, io, json, sys
from dolfinx_meshfree import cli
from dolfinx_meshfree._host import MPI
out = []
for command in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = cli.main(command)
    out.append((rc, err.getvalue()))
if MPI.COMM_WORLD.rank == 0:
    print(json.dumps(out))
"""


@needs_mpiexec
@pytest.mark.mpi
def test_serial_only_up_runs_refuse_under_mpi(tmp_path):
    """Every u-p run outside DISTRIBUTED_DYNAMIC_RUNS ends at once with exit 2, writing nothing.

    (one MPI job runs all the commands through cli.main: a job start costs ~8 s here)
    """
    script = tmp_path / "refuse.py"
    script.write_text(_REFUSAL_SCRIPT)
    work = tmp_path / "work"
    work.mkdir()
    r = _run(str(script), json.dumps(REFUSED), cwd=work, n=2)
    assert r.returncode == 0, r.stderr
    results = json.loads(r.stdout.strip().splitlines()[-1])
    for command, (rc, err) in zip(REFUSED, results, strict=True):
        assert rc == 2, (command, err)
        assert err.count("serial-only") == 1 and "Traceback" not in err, (command, err)
    assert list(work.iterdir()) == []


def test_petsc_option_refused_for_the_up_driver():
    """--petsc would be ignored by the u-p driver (MUMPS): refused (exit 2) before any work."""
    from dolfinx_meshfree.errors import InputError
    from dolfinx_meshfree.scenes import run_scene

    with pytest.raises(InputError, match="drop --petsc"):
        run_scene(SCENE, "fem-q1", {}, None, petsc={"ksp_type": "cg"})


def test_distributed_algebra_on_one_rank_equals_serial(monkeypatch):
    """Options(distributed=True) on one rank (the MPI code path, no MPI job) = the serial run."""
    from dolfinx_meshfree.scenes import column_consolidation as cc
    from dolfinx_meshfree.solvers.dynamic import Options

    p = cc.Parameters(t_end=0.5)
    serial = cc.run(p, "fem-q1", None, None)
    monkeypatch.setattr(cc, "Options", functools.partial(Options, distributed=True))
    dist = cc.run(p, "fem-q1", None, None)
    assert dist["dofs"] == serial["dofs"]
    gaps = _gaps(serial, dist)
    assert max(gaps.values()) <= 1e-10, (gaps, serial["metrics"], dist["metrics"])


def test_distributed_driver_takes_a_law_with_step_decisions():
    """A law with per-step decisions (Hujeux, zoned) runs distributed: its counts are summed
    over the ranks (``algebra.counts``; tests/test_parallel_infiernillo.py); the rest of
    what the driver lacks is still refused."""
    from dolfinx_meshfree.parallel import SerialOnlyError
    from dolfinx_meshfree.solvers.dynamic_model import check_distributed

    class Decides:
        def check_step(self, state):
            return {}

    class M:
        u_space = p_space = None
        displacements = pressures = ()
        law = Decides()
        nodal_loads = None

    from dolfinx_meshfree.solvers.dynamic import Options

    check_distributed(M(), Options())
    M.nodal_loads = np.zeros(4)
    with pytest.raises(SerialOnlyError, match="nodal loads"):
        check_distributed(M(), Options())


def _model(u_space, law, displacements=()):
    class M:
        p_space = None
        pressures = ()
        nodal_loads = None

    m = M()
    m.u_space, m.law, m.displacements = u_space, law, displacements
    return m


def test_distributed_driver_refuses_a_serial_meshfree_space():
    """A meshfree space without an index map (built serially) cannot be distributed."""
    from dolfinx_meshfree.meshing import build, builders
    from dolfinx_meshfree.parallel import SerialOnlyError
    from dolfinx_meshfree.solvers.dynamic import Options
    from dolfinx_meshfree.solvers.dynamic_model import check_distributed
    from dolfinx_meshfree.spaces import make_space

    tm = build(builders.column, height=2.0, width=1.0, mesh_size=0.5, cell="quadrilateral")
    law = type("Hooke", (), {"C": 1.0})()
    with pytest.raises(SerialOnlyError, match="serial meshfree u space"):
        check_distributed(_model(make_space("rpim", tm.mesh), law), Options())
    check_distributed(_model(make_space("rpim", tm.mesh, distributed=True), law), Options())


def test_distributed_driver_refuses_nitsche_without_a_constant_tensor():
    """Nitsche's scale from the mean initial tangent would be each rank's own: refused."""
    from dolfinx_meshfree.parallel import SerialOnlyError
    from dolfinx_meshfree.scenes import _column
    from dolfinx_meshfree.solvers.dynamic import Options
    from dolfinx_meshfree.solvers.dynamic_model import check_distributed

    space = type("Cloud", (), {})()  # stands for a distributed (index map) RKPM space
    space.index_map = object()
    space.settings = type("S", (), {"method": "rkpm", "interpolating": False})()
    supports = _column.oedometric_supports()
    with pytest.raises(SerialOnlyError, match="dirichlet=nitsche on u"):
        check_distributed(_model(space, object(), supports), Options())
    check_distributed(_model(space, type("L", (), {"C": 1.0})(), supports), Options())
    with pytest.raises(SerialOnlyError, match="dirichlet=penalty on u"):
        check_distributed(_model(space, object(), supports), Options(dirichlet="penalty"))
