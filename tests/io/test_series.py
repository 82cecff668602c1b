"""ParaView time series (io/output.py TimeSeries, scenes/_series.py) and the plastic views.

The .xdmf XML is parsed back (no HDF5 reader needed): the time steps, the field names, their
attribute types and sizes; values are checked in process (cell means, nodal evaluation).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dolfinx_meshfree._host import MPI, dolfinx
from dolfinx_meshfree.io.output import TimeSeries, cell_means, nodal_evaluator


def read_series(path: Path) -> dict[str, dict]:
    """Field name -> {"times", "type", "center", "dims"} from a dolfinx XDMF time series."""
    root = ET.parse(path).getroot()
    out = {}
    for g in root.iter("Grid"):
        if g.get("GridType") != "Collection":
            continue
        steps = [s for s in g if s.tag == "Grid"]
        a = steps[0].find("Attribute")
        out[g.get("Name")] = {
            "times": [float(s.find("Time").get("Value")) for s in steps],
            "type": a.get("AttributeType"), "center": a.get("Center"),
            "dims": tuple(int(v) for v in a.find("DataItem").get("Dimensions").split()),
        }
    mesh = next(g for g in root.iter("Grid") if g.find("Topology") is not None)
    out["_mesh"] = {"cells": int(mesh.find("Topology").get("NumberOfElements")),
                    "nodes": int(mesh.find("Geometry")[0].get("Dimensions").split()[0])}
    return out


@pytest.fixture(scope="module")
def square():
    return dolfinx.mesh.create_rectangle(MPI.COMM_WORLD, [[0, 0], [2, 1]], [4, 2],
                                         dolfinx.mesh.CellType.quadrilateral)


def test_cell_means_of_a_linear_field_are_the_centroid_values(square):
    from dolfinx_meshfree.quadrature import cell_quadrature

    quad = cell_quadrature(square, 2)
    f = 3.0 * quad.x[:, 0] - 2.0 * quad.x[:, 1] + 1.0
    n = square.topology.index_map(2).size_local
    got = cell_means(np.stack([f, 2 * f], axis=1), quad.cell, quad.w, n)
    mid = dolfinx.mesh.compute_midpoints(square, 2, np.arange(n, dtype=np.int32))
    want = 3.0 * mid[:, 0] - 2.0 * mid[:, 1] + 1.0
    assert np.allclose(got[:, 0], want, atol=1e-12) and np.allclose(got[:, 1], 2 * want)


@pytest.mark.parametrize("method", ["fem-q1", "fem-q2", "rkpm"])
def test_nodal_evaluator_reproduces_linear_fields(square, method):
    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.spaces import make_space

    settings = None if method.startswith("fem") else MeshfreeSettings(method=method, support=2.0)
    space = make_space(method, square, settings)
    V1 = dolfinx.fem.functionspace(square, ("Lagrange", 1, (2,)))
    X = space.node_coordinates()
    C = np.stack([X[:, 0] + 2 * X[:, 1], 1.0 - X[:, 0]], axis=1)
    if not method.startswith("fem"):  # meshfree: coefficients of the linear field
        from scipy.sparse.linalg import spsolve

        C = np.stack([spsolve(space.nodal_matrix().tocsc(), C[:, k]) for k in range(2)], 1)
    xs = V1.tabulate_dof_coordinates()[:, :2]
    got = nodal_evaluator(space, V1)(C)
    assert got.shape == (len(xs), 2)
    assert np.allclose(got[:, 0], xs[:, 0] + 2 * xs[:, 1], atol=1e-8)
    assert np.allclose(got[:, 1], 1.0 - xs[:, 0], atol=1e-8)


def test_time_series_writes_due_states_with_their_fields(square, tmp_path):
    n = square.topology.index_map(2).size_local
    with TimeSeries(tmp_path / "s.xdmf", square, 0.1) as ts:
        n1 = ts.V1.dofmap.index_map.size_local
        for t in np.arange(0, 0.31, 0.05):  # dt = interval / 2: every other state
            if ts.due(t):
                sig = np.zeros((n, 3, 3))
                sig[:, 0, 1] = np.arange(n) * t
                ts.write(t, {"u": np.full((n1, 2), t), "p": np.full(n1, t)},
                         {"sigma": sig, "r": np.arange(n, dtype=float)})
        f = ts._functions["sigma"]
        cells = f.function_space.dofmap.list[:n, 0]
        assert np.allclose(f.x.array.reshape(-1, 9)[cells, 1], np.arange(n) * t)
    assert np.allclose(ts.times, [0.0, 0.1, 0.2, 0.3])
    s = read_series(tmp_path / "s.xdmf")
    assert (tmp_path / "s.h5").stat().st_size > 0
    assert s["u"]["times"] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert (s["u"]["type"], s["u"]["center"], s["u"]["dims"]) == ("Vector", "Node", (15, 3))
    assert (s["p"]["type"], s["p"]["dims"]) == ("Scalar", (15, 1))
    assert (s["sigma"]["type"], s["sigma"]["center"], s["sigma"]["dims"]) == ("Tensor", "Cell",
                                                                                (8, 9))
    assert s["r"]["center"] == "Cell" and s["_mesh"] == {"cells": 8, "nodes": 15}


def test_plastic_scalars_of_zoned_hujeux_and_elastic():
    from dolfinx_meshfree.materials import Hooke, Hujeux, hujeux_data_path, load_hujeux_params
    from dolfinx_meshfree.materials.plastic import plastic_scalars
    from dolfinx_meshfree.materials.zoned import Zoned

    huj = load_hujeux_params(hujeux_data_path("hostun"), init_pc="harden")
    assert isinstance(huj, Hujeux)
    law = Zoned({"soil": huj, "rock": Hooke(1e9, 0.25)}, np.array([0, 1, 0, 1]))
    sigma0 = np.zeros((4, 3, 3))
    sigma0[:, [0, 1, 2], [0, 1, 2]] = -1e5
    got = plastic_scalars(law, law.initial_state(sigma0), 4)
    assert set(got) == {"r_dev_max", "r_iso", "eps_v_p"}
    assert np.all(got["r_iso"][[1, 3]] == 0) and np.all(got["r_iso"][[0, 2]] > 0)
    assert plastic_scalars(Hooke(1e9, 0.25), {}, 4) == {}


def _column_files(tmp_path, interval, method="fem-q1"):
    from dolfinx_meshfree.scenes import column_dynamic, split_overrides

    params, settings = split_overrides(column_dynamic, {"t_end": "0.3",
                                                        "output_interval": str(interval)})
    if method == "rpim":
        settings = replace(settings, kernel="wendland-c2")
    res, hist = column_dynamic.solve(params, method, settings, tmp_path)
    return res, hist, sorted(p.name for p in tmp_path.iterdir())


@pytest.mark.parametrize("method", ["fem-q1", "rpim"])
def test_column_dynamic_series(tmp_path, method):
    """t_end = 0.3, interval 0.1 (dt 0.01): 4 states of u, v, stress; u at the end = final."""
    res, hist, files = _column_files(tmp_path, 0.1, method)
    assert f"column_dynamic_{method}_series.xdmf" in files
    s = read_series(tmp_path / f"column_dynamic_{method}_series.xdmf")
    nodes, cells = s["_mesh"]["nodes"], s["_mesh"]["cells"]
    assert (nodes, cells) == (22, 10)  # 1 x 10 cells of 1 m
    for name in ("u", "v", "sigma_eff", "p_eff", "q"):
        assert s[name]["times"] == pytest.approx([0.0, 0.1, 0.2, 0.3]), name  # 0.3 / 0.1 + 1
    assert s["u"]["dims"] == s["v"]["dims"] == (nodes, 3)
    assert s["sigma_eff"]["dims"] == (cells, 9) and s["q"]["dims"] == (cells, 1)
    assert "p" not in s and "r_dev_max" not in s  # drained, elastic: no pressure, no plasticity


def test_output_interval_zero_writes_what_it_wrote_before(tmp_path):
    *_, files = _column_files(tmp_path, 0.0)
    assert files == ["column_dynamic_fem-q1_small_0.2kPa.png"]  # main's file list


def test_output_interval_needs_out_and_a_range():
    from dolfinx_meshfree.errors import InputError
    from dolfinx_meshfree.scenes import prepare_run

    with pytest.raises(InputError, match="--out"):
        prepare_run("column-dynamic", "fem-q1", {"output_interval": "0.1"}, has_out=False)
    with pytest.raises(InputError, match="output_interval"):
        prepare_run("column-dynamic", "fem-q1", {"output_interval": "-1"}, has_out=True)


def test_consolidation_series_has_the_pore_pressure(tmp_path):
    from dolfinx_meshfree.scenes import column_consolidation, split_overrides

    params, settings = split_overrides(column_consolidation, {
        "t_end": "0.2", "dt_first": "0.05", "dt": "0.05", "output_interval": "0.1"})
    column_consolidation.solve(params, "fem-q1", settings, tmp_path)
    s = read_series(tmp_path / "column_consolidation_fem-q1_series.xdmf")
    assert s["p"]["times"] == pytest.approx([0.0, 0.1, 0.2])
    assert (s["p"]["type"], s["p"]["dims"]) == ("Scalar", (s["_mesh"]["nodes"], 1))


def test_dam_series_has_stress_and_hujeux_state(tmp_path):
    """``--set duration=0.2 --set output_interval=0.1`` (Hujeux, FEM Q1): 3 states."""
    from dolfinx_meshfree.scenes import run_scene

    run_scene("infiernillo", "fem-q1", {"duration": "0.2", "output_interval": "0.1"}, tmp_path)
    s = read_series(tmp_path / "series_fem-q1.xdmf")
    assert s["_mesh"] == {"cells": 331, "nodes": 379}
    for name in ("u", "v", "sigma_eff", "p_eff", "q", "r_dev_max", "r_iso", "eps_v_p"):
        assert s[name]["times"] == pytest.approx([0.0, 0.1, 0.2]), name
    assert s["u"]["dims"] == (379, 3) and s["sigma_eff"]["dims"] == (331, 9)
    assert s["r_dev_max"]["dims"] == s["eps_v_p"]["dims"] == (331, 1)
    assert "p" not in s  # drained


def test_dam_output_interval_zero_writes_mains_files(tmp_path):
    from dolfinx_meshfree.scenes import run_scene

    run_scene("infiernillo", "fem-q1", {"duration": "0.06", "law": "elastic"}, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [  # main's file list
        "cpu_times.csv", "cpu_times.md", "displacement_fem-q1.h5", "displacement_fem-q1.png",
        "displacement_fem-q1.xdmf", "final_state_fem-q1.npz", "histories_fem-q1.csv",
        "histories_fem-q1.png", "spectra.png", "spectra_fem-q1.csv", "table43.csv",
        "table43.md"]


def test_progress_bar_names_the_phase(monkeypatch):
    import sys

    from dolfinx_meshfree.solvers import dynamic

    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    bar = dynamic._progress(3, False, "shaking")
    try:
        assert bar is not None and bar.desc.startswith("shaking")
    finally:
        bar.close()
    assert dynamic._progress(3, True, "shaking") is None  # --quiet


@pytest.mark.parametrize("method, sets", [
    ("rkpm", {"law": "elastic"}),  # interpolating meshfree: phi_J(x_I) from the space
    ("fem-q1", {"law": "elastic", "drainage": "coupled"}),  # + pore pressure
])
def test_dam_series_meshfree_and_coupled(tmp_path, method, sets):
    from dolfinx_meshfree.scenes import run_scene

    run_scene("infiernillo", method, {"duration": "0.04", "output_interval": "0.02", **sets},
              tmp_path)
    s = read_series(tmp_path / f"series_{method}.xdmf")
    assert s["u"]["times"] == pytest.approx([0.0, 0.02, 0.04])
    assert s["u"]["dims"] == (379, 3) and "r_dev_max" not in s  # elastic: no plastic state
    assert ("p" in s) == ("drainage" in sets)
    if "p" in s:
        assert s["p"]["dims"] == (379, 1) and s["p"]["times"] == s["u"]["times"]
