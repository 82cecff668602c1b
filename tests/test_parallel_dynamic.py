"""Distributed u-p runs: column-consolidation FE under mpiexec gives the serial JSON metrics.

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

import pytest

MPIEXEC = Path(sys.executable).with_name("mpiexec")
needs_mpiexec = pytest.mark.skipif(
    not MPIEXEC.exists() and shutil.which("mpiexec") is None, reason="no mpiexec"
)
SCENE = "column-consolidation"
SHORT = ("--set", "t_end=2")
#: metrics of the physics and of the step control: equal to 1e-8 relative (the counts exactly)
COMPARED = ("terzaghi_error", "oscillation", "steps", "newton_iterations", "halvings")


def _run(*args, cwd, n=0):
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    head = [exe, "-n", str(n), sys.executable] if n else [sys.executable]
    return subprocess.run([*head, "-m", "dolfinx_meshfree", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def serial_json(tmp_path_factory):
    """The serial CLI's JSON of the shortened column with ``sets``, run once per module."""
    results: dict[tuple[str, ...], dict] = {}

    def get(method: str, sets: tuple[str, ...] = ()) -> dict:
        key = (method, *sets)
        if key not in results:
            cwd = tmp_path_factory.mktemp("serial")
            r = _run("run", SCENE, "--method", method, *SHORT, *sets, "-q", "--json", "s.json",
                     cwd=cwd)
            assert r.returncode == 0, r.stderr
            results[key] = json.loads((cwd / "s.json").read_text())
        return results[key]

    return get


def _gaps(a: dict, b: dict) -> dict[str, float]:
    """Relative differences of the compared metrics of two JSON results."""
    out = {}
    for k in COMPARED:
        x, y = a["metrics"][k], b["metrics"][k]
        out[k] = abs(x - y) / abs(x) if x else abs(y)
    return out


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("method", "ranks", "sets"),
    [
        ("fem-q1", 2, ()),
        ("fem-q1", 2, ("--set", "solver=newton")),
        ("fem-q1", 3, ()),
    ],
)
def test_distributed_consolidation_equals_serial(tmp_path, serial_json, method, ranks, sets):
    """mpiexec -n 2 / -n 3: the serial DOF count, Terzaghi error, oscillation and step counts.

    The worst accepted relative residual is a round-off quantity (1e-15 .. 1e-11, different
    on every partition): it is checked against the tolerance, not compared.
    """
    r = _run("run", SCENE, "--method", method, *SHORT, *sets, "-q", "--json", "p.json",
             cwd=tmp_path, n=ranks)
    assert r.returncode == 0, r.stderr
    serial = serial_json(method, sets)
    parallel = json.loads((tmp_path / "p.json").read_text())
    assert parallel["dofs"] == serial["dofs"]
    gaps = _gaps(serial, parallel)
    assert max(gaps.values()) <= 1e-8, (gaps, serial["metrics"], parallel["metrics"])
    assert parallel["metrics"]["worst_relative_residual"] <= 1e-8
    assert [f.name for f in tmp_path.iterdir()] == ["p.json"]  # rank 0 alone writes


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    "command",
    [
        ["run", SCENE, "--method", "rpim", *SHORT, "--json", "r.json"],
        ["run", SCENE, "--method", "fem-q1", "--set", "p_method=rkpm", "--json", "r.json"],
        ["run", SCENE, "--method", "fem-q1", "--set", "dirichlet=nitsche", "--json", "r.json"],
        ["run", SCENE, "--method", "fem-q1", "--set", "assembler=dolfinx", "--json", "r.json"],
        ["run", SCENE, "--method", "fem-q1", "--json", "r.json", "--out", "out"],
        ["run", "column-dynamic", "--method", "rkpm", "--json", "r.json"],
        ["run", "column-dynamic", "--method", "fem-q1", "--set", "mass=lumped", "--json", "r.json"],
        ["run", "footing", "--json", "r.json"],
    ],
)
def test_serial_only_up_runs_refuse_under_mpi(tmp_path, command):
    """Every u-p run outside DISTRIBUTED_DYNAMIC_RUNS ends at once with exit 2, writing nothing."""
    r = _run(*command, cwd=tmp_path, n=2)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("serial-only") == 1 and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_petsc_option_refused_for_the_up_driver(tmp_path):
    """--petsc would be ignored by the u-p driver (MUMPS): refused, exit 2, nothing written."""
    r = _run("run", SCENE, "--method", "fem-q1", "--petsc", "ksp_type=cg", "--json", "r.json",
             cwd=tmp_path)
    assert r.returncode == 2 and "drop --petsc" in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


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


def test_distributed_driver_refuses_a_law_with_step_decisions():
    """A law whose per-step decisions would be counted per rank (Hujeux, zoned) is refused."""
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

    with pytest.raises(SerialOnlyError, match="per-step decisions"):
        check_distributed(M(), Options())
