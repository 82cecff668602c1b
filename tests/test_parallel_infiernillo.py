"""The dam (infiernillo) under mpiexec: the serial JSON, to round-off or to the law's own limit.

docs/parallel.md ("The dam under MPI"): the staged construction on the driver's distributed
algebra (MUMPS), each rank's Hujeux / zoned state at its own points, the law's counts summed
over the ranks, the probes recorded by their owners, the outputs written by rank 0 (the
XDMF by dolfinx's parallel writer). With the linear elastic zones the 2-rank run equals the
serial one to 1e-8 (round-off). With Hujeux the serial run itself is not reproducible to
round-off: a relative perturbation of 1e-15 of the construction stress moves the crest PGA of
the short record by 5e-5 (fem-q1) to 2e-4 (rpim) with the explicit sub-stepping, by 5e-8
(fem-q1, implicit); the 2-rank gaps measured are of that size, so they are bounded by it here
and the discrete counts (tension points, steps, Newton iterations, halvings) are exact.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dolfinx_meshfree.parallel import UNREPRODUCIBLE_ENV

MPIEXEC = Path(sys.executable).with_name("mpiexec")
needs_mpiexec = pytest.mark.skipif(
    not MPIEXEC.exists() and shutil.which("mpiexec") is None, reason="no mpiexec"
)
SCENE = "infiernillo"
#: not results: times, memory, the rank count; and round-off quantities (the construction's
#: equilibrium residual, 1e-14 of the weight; the worst accepted Newton residual, within tol)
UNCOMPARED = {"cpu_time", "wall_time", "peak_memory_mb", "cpu_time_per_rank", "ranks",
              "construction_residual", "worst_relative_residual"}
#: counts: equal exactly on every partition (every rank takes the same decisions)
COUNTS = ("tension_points", "inadmissible_points", "steps", "newton_iterations", "halvings",
          "redecided_points", "halvings_per_second", "halving_reasons")
#: displacements [m] at the end of the record
DISPLACEMENTS = ("crest_settlement", "dm_horizontal", "crest_horizontal")
#: crest accelerations and spectra (second derivatives of the unknowns: the most sensitive)
ACCELERATIONS = ("crest_pga", "crest_psa_peak", "crest_amplification", "crest_peak_frequency")


def _run(*args, cwd, n=0, unreproducible=False):
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    head = [exe, "-n", str(n), sys.executable] if n else [sys.executable]
    env = dict(os.environ, **({UNREPRODUCIBLE_ENV: "1"} if unreproducible else {}))
    return subprocess.run([*head, *args], capture_output=True, text=True, cwd=cwd, timeout=600,
                          env=env)


def _sets(overrides: dict[str, str]) -> list[str]:
    return [x for k, v in overrides.items() for x in ("--set", f"{k}={v}")]


def _gap(x: float, y: float) -> float:
    return 0.0 if x == y else abs(x - y) / max(abs(x), 1e-300)


def _mpi_json(tmp_path: Path, method: str, overrides: dict[str, str], *extra: str) -> dict:
    unreproducible = overrides.get("law", "hujeux") != "elastic"  # the developers' switch
    r = _run("-m", "dolfinx_meshfree", "run", SCENE, "--method", method, *_sets(overrides),
             "-q", "--json", "p.json", *extra, cwd=tmp_path, n=2, unreproducible=unreproducible)
    assert r.returncode == 0, r.stderr
    return json.loads((tmp_path / "p.json").read_text())


def compare(serial: dict, parallel: dict, tol_u: float, tol_a: float) -> dict[str, float]:
    """Check DOFs, counts, every other metric; returns the relative gaps of the metrics."""
    assert parallel["dofs"] == serial["dofs"]
    a, b = serial["metrics"], parallel["metrics"]
    assert set(a) - UNCOMPARED == set(b) - UNCOMPARED
    for k in COUNTS:
        assert a.get(k) == b.get(k), (k, a.get(k), b.get(k))
    gaps = {k: _gap(a[k], b[k]) for k in a if k not in UNCOMPARED and k not in COUNTS
            and isinstance(a[k], float)}
    bounds = {k: tol_u for k in DISPLACEMENTS} | {k: tol_a for k in ACCELERATIONS}
    for k, g in gaps.items():
        assert g <= bounds.get(k, 1e-8), (k, a[k], b[k], gaps)
    assert a["finite"] and b["finite"]
    return gaps


SHORT = {"duration": "0.2"}  # 10 steps of the record, level 0 (379 nodes)


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize("method", ["fem-q1", "rpim"])
def test_elastic_dam_on_two_ranks_equals_serial(tmp_path, method):
    """Linear elastic zones: construction, Rayleigh damping, base input, probes to 1e-8.

    Measured gaps (0.2 s): 1.5e-9 for the crest PGA (fem-q1), 5e-12 for the displacements.
    """
    from dolfinx_meshfree.scenes import run_scene

    overrides = {**SHORT, "law": "elastic"}
    parallel = _mpi_json(tmp_path, method, overrides)
    serial = run_scene(SCENE, method, dict(overrides), None)
    compare(serial, parallel, 1e-8, 1e-8)
    assert [f.name for f in tmp_path.iterdir()] == ["p.json"]  # rank 0 alone writes


@needs_mpiexec
@pytest.mark.mpi
@pytest.mark.parametrize(
    ("method", "overrides", "tol_u", "tol_a"),
    [
        ("fem-q1", {}, 1e-5, 1e-3),  # measured 2.7e-7 and 7.5e-5 (serial perturbed: 8e-5)
        ("rpim", {}, 1e-4, 2e-3),  # measured 8.6e-6 and 1.6e-4 (serial perturbed: 2.3e-4)
        # implicit Hujeux: decisions frozen, check_step counts summed over the ranks
        ("fem-q1", {"law_integration": "implicit"}, 1e-8, 1e-6),  # 1.3e-11 and 8.3e-8
    ],
)
def test_hujeux_dam_on_two_ranks_equals_serial(tmp_path, method, overrides, tol_u, tol_a):
    """Zoned Hujeux (the scene's default) on 2 ranks: the serial counts, metrics to the law's
    own round-off sensitivity (module docstring); the tension cap's 59 points found alike.

    Users' runs of it refuse on > 1 rank (the 2 s record moves with round-off: parallel.py,
    ``_dam_refusal``); the developers' switch UNREPRODUCIBLE_ENV lets this short record run.
    """
    from dolfinx_meshfree.scenes import run_scene

    overrides = {**SHORT, **overrides}
    parallel = _mpi_json(tmp_path, method, overrides)
    serial = run_scene(SCENE, method, dict(overrides), None)
    compare(serial, parallel, tol_u, tol_a)
    assert serial["metrics"]["tension_points"] > 0


@needs_mpiexec
@pytest.mark.mpi
def test_dam_outputs_on_two_ranks_are_the_serial_files(tmp_path):
    """--out on 2 ranks: the serial file set, histories equal to round-off, no staging left.

    The final state's .npz holds the owned nodes of every rank with their coordinates.
    """
    import numpy as np

    from dolfinx_meshfree import cli

    overrides = {"duration": "0.1", "law": "elastic"}
    r = _run("-m", "dolfinx_meshfree", "run", SCENE, "--method", "rpim", *_sets(overrides),
             "-q", "--out", "out", cwd=tmp_path, n=2)
    assert r.returncode == 0, r.stderr
    assert cli.main(["run", SCENE, "--method", "rpim", *_sets(overrides), "-q", "--out",
                     str(tmp_path / "serial")]) == 0
    assert sorted(f.name for f in tmp_path.iterdir()) == ["out", "serial"]
    names = sorted(f.name for f in (tmp_path / "serial").iterdir())
    assert sorted(f.name for f in (tmp_path / "out").iterdir()) == names
    a = np.loadtxt(tmp_path / "serial" / "histories_rpim.csv", delimiter=",")
    b = np.loadtxt(tmp_path / "out" / "histories_rpim.csv", delimiter=",")
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-8 * np.abs(a).max()
    s, p = (np.load(tmp_path / d / "final_state_rpim.npz") for d in ("serial", "out"))
    assert p["U"].shape == s["U"].shape and p["sigma"].shape == s["sigma"].shape
    # the same nodes: the serial node order from the coordinates
    from scipy.spatial import cKDTree

    from dolfinx_meshfree.scenes.infiernillo import mesh as dam_mesh
    from dolfinx_meshfree.scenes.infiernillo.case import Parameters
    from dolfinx_meshfree.spaces import make_space

    X = make_space("fem-q1", dam_mesh(Parameters()).mesh).node_coordinates()[:, :2]
    dist, idx = cKDTree(p["X"][:, :2]).query(X)
    assert dist.max() < 1e-9
    assert np.abs(p["U"][idx] - s["U"]).max() <= 1e-8 * np.abs(s["U"]).max()


_COUNTS_SCRIPT = """
import json
import numpy as np
from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.distributed import dof_layout
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.solvers.algebra import DistributedAlgebra
from dolfinx_meshfree.spaces import make_space

tm = build(builders.column, height=2.0, width=1.0, mesh_size=0.5, cell="quadrilateral")
la = DistributedAlgebra(dof_layout(make_space("fem-q1", tm.mesh), 2))
r = MPI.COMM_WORLD.rank
counts = la.counts({"points": r + 1, f"only_{r}": 1})
rows = la.count_rows(np.array([[r, 2 * r + 1], [0, 1]]), max_columns=(0,))
odd = la.count_rows(np.zeros((r + 1, 2), dtype=np.int64))
if r == 0:
    print("RESULT", json.dumps({"counts": counts, "rows": rows.tolist(), "odd": odd is None}))
"""


@needs_mpiexec
@pytest.mark.mpi
def test_law_counts_are_summed_over_the_ranks(tmp_path):
    """algebra.counts / count_rows: the keys of every rank summed, flag columns by MAX."""
    script = tmp_path / "counts.py"
    script.write_text(_COUNTS_SCRIPT)
    r = _run(str(script), cwd=tmp_path, n=2)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.split("RESULT")[1])
    assert out["counts"] == {"points": 3, "only_0": 1, "only_1": 1}
    assert out["rows"] == [[1, 4], [0, 2]]  # column 0 the largest, column 1 the sum
    assert out["odd"]  # different shapes on the ranks: left out on every rank


#: the 2 s comparison (100 steps, the strong motion's start). The Hujeux dam is left out: its
#: serial run moves by 1-40 % under a 1e-15 perturbation of the construction stress over 2 s
#: (docs/parallel.md, "The dam under MPI"), so no partition can match it to a bound
LONG = {"duration": "2"}


@needs_mpiexec
@pytest.mark.validate
@pytest.mark.parametrize("method", ["fem-q1", "rpim"])
def test_elastic_dam_two_seconds_on_two_ranks(tmp_path, method):
    """2 s of the record, elastic zones, on 2 ranks against serial: 1e-8 (measured 4e-11)."""
    from dolfinx_meshfree.scenes import run_scene

    overrides = {**LONG, "law": "elastic"}
    parallel = _mpi_json(tmp_path, method, overrides)
    serial = run_scene(SCENE, method, dict(overrides), None)
    compare(serial, parallel, 1e-8, 1e-8)
