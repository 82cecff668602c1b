"""Under ``mpiexec -n 2`` every serial-only path refuses at once (exit 2, one message, no file).

A distributed run that solved each partition as the whole domain used to exit 0 with a wrong
answer (plate-hole: 220 of 406 DOFs, e_u = 108 %). These tests start real MPI jobs (CI has
2 cores).
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dolfinx_meshfree.parallel import SerialOnlyError, require_serial

MPIEXEC = Path(sys.executable).with_name("mpiexec")
pytestmark = pytest.mark.skipif(
    not MPIEXEC.exists() and shutil.which("mpiexec") is None, reason="no mpiexec"
)


def _mpi(*args, cwd):
    exe = str(MPIEXEC) if MPIEXEC.exists() else "mpiexec"
    return subprocess.run(
        [exe, "-n", "2", sys.executable, *args], capture_output=True, text=True, cwd=cwd,
        timeout=300,
    )


class _Comm:
    size = 2


def test_require_serial_names_the_path_and_the_fix():
    with pytest.raises(SerialOnlyError, match="assembly of X is serial-only.*without mpiexec"):
        require_serial("assembly of X", _Comm())


@pytest.mark.mpi
@pytest.mark.parametrize(
    "command",
    [
        ["run", "plate-hole", "--method", "fem-p1", "--json", "r.json", "--out", "out"],
        ["run", "column-consolidation", "--method", "rpim", "--json", "r.json"],
        ["mesh", "plate-hole", "-o", "m.msh"],
        ["study", "convergence", "plate-hole", "--out", "out"],
    ],
)
def test_cli_refuses_under_mpi(tmp_path, command):
    r = _mpi("-m", "dolfinx_meshfree", *command, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("serial-only") == 1 and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written, not even an empty folder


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
