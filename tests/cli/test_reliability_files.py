"""Corrupt or unsupported input files: one message naming the file and what is wrong, exit 2.

Issue 14, class 4: every reader (mesh, nodes, record, TOML, checkpoint) goes through
dolfinx_meshfree.io.readers, so gmsh, numpy, tomllib or zipfile exceptions never surface.
"""

from __future__ import annotations

import numpy as np
import pytest

from dolfinx_meshfree.io.readers import CHECKPOINT_ARRAYS

BINARY = b"\x00\x01\x02\xff\xfe binary"


def _box3d(path):
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="domain")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 1.0)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


MESHES = {
    "empty.msh": (b"", "the file is empty"),
    "binary.msh": (BINARY, "not a gmsh .msh file"),
    "text.msh": (b"hello\nworld\n", "not a gmsh .msh file"),
    "broken.msh": (b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n3 x\n", "gmsh cannot read"),
    "box3d.msh": (None, "a 3-D mesh"),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_bad_mesh_file(cli, tmp_path, listing, name):
    data, message = MESHES[name]
    path = tmp_path / name
    _box3d(path) if data is None else path.write_bytes(data)
    err = cli("run", "patch5", "--set", f"mesh_file={path}", "--out", tmp_path / "res")
    assert message in err and str(path) in err
    assert listing(tmp_path) == [name]


NODES = {
    "few.csv": ("x,y\n0,0\n1,1\n", "2 node(s); a patch needs at least 4"),
    "line.csv": ("x,y\n0,0\n1,0\n2,0\n3,0\n4,0\n", "the nodes lie on one line"),
    "twice.csv": ("x,y\n0,0\n1,0\n1,1\n0,1\n0,1\n0.5,0.5\n", "1 duplicated node(s)"),
    "text.csv": ("x,y\n0,0\n1,0\nfoo,bar\n1,1\n0,1\n", "line 4: 'foo,bar' is not two numbers"),
    "three.csv": ("x,y\n0,0,0\n1,0,0\n1,1,0\n0,1,0\n", "line 2: 3 columns, expected x,y"),
    "nan.csv": ("x,y\n0,0\n1,0\n1,1\n0,nan\n", "non-finite coordinates"),
    "binary.csv": (BINARY, "binary data, expected a text file"),
    "missing.csv": (None, "not found"),
}


@pytest.mark.parametrize("name", sorted(NODES))
def test_bad_node_file(cli, tmp_path, name):
    data, message = NODES[name]
    path = tmp_path / name
    if isinstance(data, bytes):
        path.write_bytes(data)
    elif data is not None:
        path.write_text(data)
    err = cli("run", "patch15", "--method", "rkpm", "--set", f"nodes_file={path}")
    assert message in err and str(path) in err


def test_bad_toml_params(cli, tmp_path, listing):
    path = tmp_path / "p.toml"
    for data, message in [(BINARY, "binary data"), (b"E = = 3\n", "not valid TOML"),
                          (b"\xff\xfeE = 1\n", "not UTF-8 text")]:
        path.write_bytes(data)
        err = cli("study", "material", "triaxial-drained", "--law", "hooke", "--params", path,
                  "--out", tmp_path / "res")
        assert message in err and str(path) in err
    assert listing(tmp_path) == ["p.toml"]


RECORDS = {
    "binary.csv": (BINARY, "binary data"),
    "one.csv": (b"0 0.1\n", "needs at least two data rows"),
    "words.csv": (b"0 0.1\n0.02 abc\n", "the file must hold numbers"),
    "uneven.csv": (b"0 0\n0.01 0.1\n0.03 0.1\n0.04 0\n", "resample the file"),
    "back.csv": (b"0 0\n0.02 0.1\n0.01 0.1\n", "does not increase"),
}


@pytest.mark.parametrize("name", sorted(RECORDS))
def test_bad_record_file(cli, tmp_path, name):
    data, message = RECORDS[name]
    path = tmp_path / name
    path.write_bytes(data)
    err = cli("run", "infiernillo", "--set", f"record={path}", "--set", "law=elastic")
    assert message in err and str(path) in err
    assert "dt=<step>" not in err  # the record's step is not the `dt` key (the time step)


def _checkpoint(path, drop=(), U=None):
    arrays = {k: np.zeros(3) for k in CHECKPOINT_ARRAYS if k not in drop}
    arrays["signature"], arrays["info"] = np.array("{}"), np.array("{}")
    if U is not None:
        arrays["U"] = U
    np.savez(path, **arrays)


def test_bad_checkpoint(cli, tmp_path):
    cases = {
        "garbage.npz": "damaged or not a checkpoint",
        "cut.npz": "damaged or not a checkpoint",
        "pickled.npz": "damaged or not a checkpoint",
        "partial.npz": "incomplete, arrays sigma0, times missing",
        "nan.npz": "array U holds NaN/inf",
    }
    (tmp_path / "garbage.npz").write_bytes(b"garbage")
    _checkpoint(tmp_path / "full.npz")
    data = (tmp_path / "full.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])  # a run killed while writing
    _checkpoint(tmp_path / "pickled.npz", U=np.array([{"a": 1}], dtype=object))
    _checkpoint(tmp_path / "partial.npz", drop=("sigma0", "times"))
    _checkpoint(tmp_path / "nan.npz", U=np.array([np.nan]))
    for name, message in cases.items():
        path = tmp_path / name
        err = cli("run", "infiernillo", "--set", f"restart={path}", "--set", "law=elastic")
        assert message in err and str(path) in err, err
        assert "allow_pickle" not in err  # numpy's advice is not a fix for a checkpoint


def test_checkpoint_written_by_the_scene_passes_the_check(tmp_path):
    # the checker's list of arrays is the writer's (scenes/infiernillo/checkpoint.py)
    from types import SimpleNamespace

    from dolfinx_meshfree.io.readers import check_checkpoint
    from dolfinx_meshfree.scenes import infiernillo as dam
    from dolfinx_meshfree.scenes.infiernillo.checkpoint import save_checkpoint

    z = np.zeros((4, 2))
    state = SimpleNamespace(t=0.1, U=z, V=z, A=z, P=np.zeros(0), Pd=np.zeros(0),
                            sigma=np.zeros((3, 3, 3)), grad_u=np.zeros((3, 2, 2)),
                            law_state={"hujeux/r": np.ones(3)})
    path = tmp_path / "checkpoint_fem-q1.npz"
    save_checkpoint(path, state, np.zeros((3, 3, 3)), dam.Parameters(), "fem-q1",
                        [0.0, 0.1], [[0.0], [1.0]], {"steps": 5})
    assert check_checkpoint(path) == {"steps": 5}
