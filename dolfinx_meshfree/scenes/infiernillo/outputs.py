"""El Infiernillo outputs: metrics, spectra, histories and tables (thesis Tables 4.2, 4.3).

Every file goes through :mod:`dolfinx_meshfree.io.output` (one CSV writer, one XDMF writer):
``histories_<method>.csv`` / ``.png``, ``spectra_<method>.csv``, ``spectra.png``,
``displacement_<method>.png`` / ``.xdmf``, ``cpu_times.md`` / ``.csv`` (Table 4.2 form),
``table43.md`` / ``.csv`` (Table 4.3 form) and ``final_state_<method>.npz``; with
``output_interval`` > 0 the run (:func:`.run.run_method`) also writes the ParaView time
series ``series_<method>.xdmf`` / ``.h5`` (``scenes/_series.py``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.io.output import write_csv, write_text_atomic, write_xdmf
from dolfinx_meshfree.scenes.infiernillo.case import G_STD, THESIS_CPU, THESIS_T43, Parameters

__all__ = [
    "FREQS", "history_metrics", "pore_metrics", "save_final_state", "spectra", "write_outputs",
]

Array = npt.NDArray[np.float64]


def pore_metrics(hist: dict, state: Any, P0: Array, core_nodes: Any, p_space: Any, quad: Any,
                 sigma0: Array) -> dict[str, float]:
    """Excess pore pressures in the core [Pa] and the largest ratio to the initial p' there."""
    from scipy.spatial import cKDTree

    dp = state.P[core_nodes] - P0[core_nodes]
    _, iq = cKDTree(quad.x).query(p_space.node_coordinates()[core_nodes])
    p_eff = -np.trace(sigma0[iq], axis1=1, axis2=2) / 3.0  # mean effective stress, > 0
    return {
        "core_excess_pore_pressure_max": float(np.max(hist["core_dp_max"])),
        "core_excess_pore_pressure_min": float(np.min(hist["core_dp_min"])),
        "core_excess_pore_pressure_final_max": float(dp.max()),
        "core_excess_pore_pressure_final_mean": float(dp.mean()),
        "core_excess_pore_pressure_mean_max": float(np.max(hist["core_dp_mean"])),
        # excess / initial mean effective stress (floored at 50 kPa: not the crest's few kPa)
        "core_excess_ratio_final_max": float(np.max(dp / np.maximum(p_eff, 5.0e4))),
        "probe_excess_pore_pressure_final": float(hist["probe_dp"][-1]),
        "probe_excess_pore_pressure_peak": float(np.max(np.abs(hist["probe_dp"]))),
    }


# ## Spectra and metrics

FREQS = np.logspace(np.log10(0.1), np.log10(20.0), 400)  # spectral frequencies [Hz]


# ## Spectra and metrics

FREQS = np.logspace(np.log10(0.1), np.log10(20.0), 400)  # spectral frequencies [Hz]


def spectra(hist: dict[str, Array]) -> dict[str, Array]:
    """5 %-damped pseudo-acceleration spectra [g] of base and crest (horizontal, vertical)."""
    from dolfinx_meshfree.seismic import response_spectrum

    t = hist["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    T = 1.0 / FREQS
    out = {"f": FREQS, "T": T}
    for key in ("ab_x", "ab_y", "cc_ax", "cc_ay"):
        out[key] = response_spectrum(hist[key], dt, T, 0.05) / G_STD
    return out


def history_metrics(p: Parameters, hist: dict[str, Array]) -> dict[str, float]:
    """Crest and DM displacements [m], peak frequencies [Hz], PGAs [g] from the histories."""
    from dolfinx_meshfree.seismic import peak_frequency

    sp = spectra(hist)
    crest = sp["cc_ax"] if p.component != "vertical" else sp["cc_ay"]
    base = sp["ab_x"] if p.component != "vertical" else sp["ab_y"]
    key = "cc_ax" if p.component != "vertical" else "cc_ay"
    bkey = "ab_x" if p.component != "vertical" else "ab_y"
    pga_base = float(np.max(np.abs(hist[bkey])))
    pga = float(np.max(np.abs(hist[key])))
    # displacements relative to the base (rigid: the unknowns; compliant: minus the mean
    # displacement of the base nodes, the unknowns being total)
    bx, by = (hist["base_ux"][-1], hist["base_uy"][-1]) if "base_ux" in hist else (0.0, 0.0)
    extra = {}
    if "base_ux" in hist:  # compliant: the base moves; base_pga is the outcrop record's
        a_base = hist["base_ax" if bkey == "ab_x" else "base_ay"]
        extra = {"crest_settlement_total": float(-hist["cc_uy"][-1]),
                 "crest_horizontal_total": float(hist["cc_ux"][-1]),
                 "base_horizontal": float(bx), "base_vertical": float(by),
                 "base_node_pga": float(np.max(np.abs(a_base))) / G_STD}
    return {
        "crest_settlement": float(-(hist["cc_uy"][-1] - by)),  # [m], positive downward
        "dm_horizontal": float(hist["dm_ux"][-1] - bx),  # [m], positive downstream
        "crest_horizontal": float(hist["cc_ux"][-1] - bx),
        "crest_peak_frequency": peak_frequency(sp["f"], crest, band=(0.2, 15.0)),
        "base_peak_frequency": peak_frequency(sp["f"], base, band=(0.2, 15.0)),
        "crest_pga": pga / G_STD,  # [g]
        "base_pga": pga_base / G_STD,
        "crest_amplification": pga / pga_base if pga_base > 0 else None,
        "crest_psa_peak": float(np.max(crest)),  # [g], the likely reading of Table 4.3's "PGA"
        "finite": bool(all(np.all(np.isfinite(v)) for v in hist.values())),
        **extra,
    }


# ## Outputs


def write_outputs(out: Path, runs: list[dict[str, Any]], p: Parameters) -> list[Path]:
    """Histories, spectra (CSV, PNG), displacement field (PNG, XDMF), Tables 4.2 and 4.3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dolfinx_meshfree.parallel import root_first

    out.mkdir(parents=True, exist_ok=True)
    comm = runs[0]["tm"].mesh.comm
    # collective: every rank writes its part of the XDMF; the field's arrays on rank 0
    xdmf = [_write_xdmf(out, r) for r in runs]
    fields = [_field_arrays(r) for r in runs]
    # rank 0 alone writes the rest, from the reduced histories; its failure is every rank's
    written = root_first(comm, lambda: _write_root(out, runs, fields, p, plt), share=False)
    return xdmf + (written or [])


def _write_root(out: Path, runs: list[dict[str, Any]], fields: list, p: Parameters, plt: Any
                ) -> list[Path]:
    """The CSV, PNG and table files of :func:`write_outputs` (rank 0 of a distributed run)."""
    written = []
    for r, field in zip(runs, fields, strict=True):
        m, h = r["method"], r["history"]
        keys = list(h)
        path = out / f"histories_{m}.csv"
        written.append(write_csv(
            path, np.column_stack([h[k] for k in keys]), fmt="%.18e",
            comment="t [s], a_base_x, a_base_y [m/s^2] (the input record), CC ux, uy, DM ux,"
            " uy [m] (rigid base: relative to it; compliant: total), CC ax, ay, DM ax, ay "
            "(absolute) [m/s^2]; coupled: core_dp_max/min/mean, probe_dp = p - p0 [Pa]; "
            "compliant: base_ux, base_uy [m], base_ax, base_ay [m/s^2] (mean of the base "
            "nodes, total); columns: " + ",".join(keys),
        ))
        sp = spectra(h)
        written.append(write_csv(
            out / f"spectra_{m}.csv", np.column_stack([sp[k] for k in sp]), fmt="%.18e",
            comment="5%-damped PSA [g]; columns: " + ",".join(sp),
        ))
        written += _plot_histories(out, r, plt)
        written += _plot_field(out, r["method"], field, plt)
    written.append(_plot_spectra(out, runs, plt))
    written += _tables(out, runs, p)
    return written


def _plot_histories(out: Path, r: dict, plt: Any) -> list[Path]:
    h, m = r["history"], r["method"]
    pore = "core_dp_max" in h
    fig, ax = plt.subplots(4 if pore else 3, 1, figsize=(8, 12 if pore else 9), sharex=True,
                           constrained_layout=True)
    bx, by = (h["base_ux"], h["base_uy"]) if "base_ux" in h else (0.0, 0.0)
    ref = "the mean base displacement" if "base_ux" in h else "the base"
    ax[0].plot(h["t"], (h["cc_uy"] - by) * 100, label="CC vertical (settlement < 0)")
    ax[0].plot(h["t"], (h["dm_uy"] - by) * 100, label="DM vertical")
    ax[0].set(ylabel="u_y [cm]", title=f"El Infiernillo, {m}: displacements relative to {ref}")
    ax[1].plot(h["t"], (h["cc_ux"] - bx) * 100, label="CC horizontal")
    ax[1].plot(h["t"], (h["dm_ux"] - bx) * 100, label="DM horizontal (+ downstream)")
    ax[1].set(ylabel="u_x [cm]")
    if pore:
        ax[3].plot(h["t"], h["core_dp_max"] / 1e3, label="core, largest")
        ax[3].plot(h["t"], h["core_dp_mean"] / 1e3, label="core, mean over nodes")
        ax[3].plot(h["t"], h["core_dp_min"] / 1e3, label="core, smallest")
        ax[3].plot(h["t"], h["probe_dp"] / 1e3, label="core probe (0, 50 m)")
        ax[3].set(ylabel="p - p0 [kPa]")
    ax[2].plot(h["t"], h["cc_ax"] / G_STD, lw=0.7, label="crest CC, horizontal (absolute)")
    ax[2].plot(h["t"], h["ab_x"] / G_STD, lw=0.7, label="base input, horizontal")
    ax[2].set(ylabel="a [g]")
    ax[-1].set(xlabel="t [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    path = out / f"histories_{m}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def _field_arrays(r: dict) -> tuple[Array, Array, list[Array]] | None:
    """Geometry nodes x (N, 2), the final displacement there (N, 2) and the cell outlines.

    More than one rank (collective): the owned nodes and the owned cells of every rank,
    gathered on rank 0 (the other ranks get None).
    """
    from dolfinx_meshfree._host import dolfinx

    mesh = r["tm"].mesh
    x = mesh.geometry.x[:, :2]
    u = _nodal_values(r, x)  # at geometry nodes (N, 2)
    conn = dolfinx.mesh.entities_to_geometry(
        mesh, 2, np.arange(mesh.topology.index_map(2).size_local, dtype=np.int32)
    )
    polys = []
    for c in conn:
        if len(c) == 4:
            c = c[[0, 1, 3, 2]]  # dolfinx quadrilateral order -> polygon order
        polys.append(x[np.r_[c, c[0]]])
    comm = mesh.comm
    if comm.size == 1:
        return x, u, polys
    n = mesh.geometry.index_map().size_local  # owned geometry nodes: each node once
    parts = comm.gather((x[:n], u[:n], polys), root=0)
    if comm.rank != 0:
        return None
    return (np.concatenate([a for a, _, _ in parts]), np.concatenate([b for _, b, _ in parts]),
            [q for _, _, c in parts for q in c])


def _plot_field(out: Path, m: str, field: tuple[Array, Array, list[Array]], plt: Any
                ) -> list[Path]:
    x, u, polys = field
    fig, ax = plt.subplots(figsize=(11, 4), constrained_layout=True)
    for xy in polys:
        ax.plot(xy[:, 0], xy[:, 1], color="0.75", lw=0.4)
    mag = np.linalg.norm(u, axis=1)
    q = ax.quiver(x[:, 0], x[:, 1], u[:, 0], u[:, 1], mag * 100, cmap="viridis",
                  angles="xy", scale_units="xy", scale=max(mag.max(), 1e-12) / 25.0, width=0.002)
    fig.colorbar(q, ax=ax, label="|u| [cm]")
    ax.set_aspect("equal")
    ax.set(xlabel="x [m] (downstream +)", ylabel="y [m]",
           title=f"{m}: displacement at the end of shaking "
           f"(arrows x {25.0 / max(mag.max(), 1e-12):.3g})")
    path = out / f"displacement_{m}.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


def _nodal_values(r: dict, x: Array) -> Array:
    """Final displacement (n, 2) at points ``x`` that are nodes of the (interpolating) space."""
    from scipy.spatial import cKDTree

    nc = r["space"].node_coordinates()[:, :2]
    _, idx = cKDTree(nc).query(x[:, :2])
    return np.asarray(r["state"].U)[idx]


def _write_xdmf(out: Path, r: dict) -> Path:
    """The final displacement as a P1 field on the mesh (XDMF, for ParaView)."""
    from dolfinx_meshfree._host import dolfinx

    mesh = r["tm"].mesh
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (2,)))
    u = dolfinx.fem.Function(V, name="u")
    u.x.array[:] = _nodal_values(r, V.tabulate_dof_coordinates()).ravel()
    return write_xdmf(out / f"displacement_{r['method']}.xdmf", mesh, u)


def _plot_spectra(out: Path, runs: list[dict], plt: Any) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    sp0 = spectra(runs[0]["history"])
    ax.semilogx(sp0["f"], sp0["ab_x"], "k--", label="base input (horizontal)")
    for r in runs:
        sp = spectra(r["history"])
        ax.semilogx(sp["f"], sp["cc_ax"],
                    label=f"crest CC, {r['method']} "
                    f"(peak {r['metrics']['crest_peak_frequency']:.2f} Hz)")
    ax.axvline(1.3, color="0.5", ls=":", label="recorded crest peak 1.3 Hz")
    ax.set(xlabel="f [Hz]", ylabel="PSA (5 %) [g]", title="El Infiernillo: response spectra")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    path = out / "spectra.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _thesis_key(m: str) -> str:
    return "fem" if m.startswith("fem") else m


def _tables(out: Path, runs: list[dict], p: Parameters) -> list[Path]:
    """Tables 4.2 (CPU time) and 4.3 (crest peak frequency, PGA) of the runs, .md and .csv."""
    fastest = min(r["metrics"]["cpu_time"] for r in runs)
    lines = ["| method | dofs | steps | CPU [s] | wall [s] | extra vs fastest | thesis CPU [s] "
             "| thesis / ours (same steps) |", "|---|---|---|---|---|---|---|---|"]
    rows = []
    for r in runs:
        mt = r["metrics"]
        th = THESIS_CPU.get(_thesis_key(r["method"]))
        # thesis time per 1000 steps, scaled to the steps run here
        ratio = th * mt["steps"] / 1000.0 / mt["cpu_time"] if th and mt["steps"] else None
        extra = mt["cpu_time"] / fastest - 1.0
        lines.append(f"| {r['method']} | {r['dofs']} | {mt['steps']} | {mt['cpu_time']:.1f} | "
                     f"{mt['wall_time']:.1f} | {100 * extra:.1f} % | {th or '-'} | "
                     f"{f'{ratio:.0f}' if ratio else '-'} |")
        rows.append([r["method"], r["dofs"], mt["steps"], f"{mt['cpu_time']:.3f}",
                     f"{mt['wall_time']:.3f}", f"{extra:.4f}", th or "", ratio or ""])
    t42 = write_text_atomic(
        out / "cpu_times.md",
        "Table 4.2 form (CPU seconds; thesis: AMD Athlon 1.2 GHz, 1000 steps of 0.02 s; "
        "ratio: thesis time scaled to our number of steps / our CPU time)\n\n"
        + "\n".join(lines) + "\n",
    )
    c42 = write_csv(out / "cpu_times.csv", rows, header=(
        "method", "dofs", "steps", "cpu_s", "wall_s", "extra_vs_fastest", "thesis_cpu_s",
        "thesis_over_ours"))
    lines = ["| method | crest peak frequency [Hz] | crest PGA [g] | crest PSA peak [g] | "
             "thesis peak [Hz] | thesis 'PGA - CC' [g] |", "|---|---|---|---|---|---|",
             "| recorded | - | - | - | {} | {} |".format(*THESIS_T43["recorded"])]
    rows = []
    for r in runs:
        mt = r["metrics"]
        th = THESIS_T43.get(_thesis_key(r["method"]), ("-", "-"))
        lines.append(f"| {r['method']} | {mt['crest_peak_frequency']:.2f} | {mt['crest_pga']:.3f} "
                     f"| {mt['crest_psa_peak']:.3f} | {th[0]} | {th[1]} |")
        rows.append([r["method"], f"{mt['crest_peak_frequency']:.4f}", f"{mt['crest_pga']:.5f}",
                     f"{mt['crest_psa_peak']:.5f}", th[0], th[1]])
    t43 = write_text_atomic(
        out / "table43.md",
        "Table 4.3 form (5 %-damped spectra of the absolute crest acceleration)\n\n"
        + "\n".join(lines) + "\n",
    )
    c43 = write_csv(out / "table43.csv", rows, header=(
        "method", "crest_peak_frequency_hz", "crest_pga_g", "crest_psa_peak_g", "thesis_peak_hz",
        "thesis_pga_g"))
    return [t42, t43, c42, c43]


def save_final_state(out: Path, r: dict) -> Path:
    """Final committed state (U, V, A, sigma) of a method as .npz (restart comparisons).

    More than one rank (collective; rank 0 writes): the owned nodes of every rank, rank
    after rank, with their coordinates ``X``, and every rank's points with ``xq``; the
    serial file has the serial order and no coordinates (docs/parallel.md, the dam).
    """
    path = out / f"final_state_{r['method']}.npz"
    st = r["state"]
    comm = r["tm"].mesh.comm
    if comm.size == 1:
        np.savez(path, t=st.t, U=st.U, V=st.V, A=st.A, sigma=st.sigma)
        return path
    from dolfinx_meshfree.scenes._column import owned_nodes

    n = owned_nodes(r["space"], np.ones(r["space"].n, dtype=bool)).size  # owned: the first n
    X = r["space"].node_coordinates()[:n]
    mine = (X, st.U[:n], st.V[:n], st.A[:n], st.sigma, r["quad_x"])
    parts = comm.gather(mine, root=0)

    def write() -> None:
        X, U, V, A, sigma, xq = (np.concatenate([q[k] for q in parts]) for k in range(6))
        np.savez(path, t=st.t, U=U, V=V, A=A, sigma=sigma, X=X, xq=xq)

    from dolfinx_meshfree.parallel import root_first

    root_first(comm, write, share=False)  # rank 0 writes; its failure is every rank's
    return path


# ## The scene entry point
